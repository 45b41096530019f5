//! `bimanual check`: the kinematic consistency report of a model.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use bimanual::robot::{check_dual_arm, check_model, CheckReport, DualArm, RobotModel};

use super::CliError;

#[derive(Debug, clap::Args)]
#[command(group = clap::ArgGroup::new("model").args(["urdf", "robot"]))]
pub(crate) struct CheckArgs {
    /// A URDF file: every root-to-leaf chain is checked.
    #[arg(long)]
    urdf: Option<PathBuf>,
    /// A dual-arm TOML configuration: both arms and the rest posture are checked (default,
    /// with neither flag: the bundled anthropomorphic dual arm).
    #[arg(long)]
    robot: Option<PathBuf>,
    /// Print the report as JSON on stdout.
    #[arg(long)]
    json: bool,
    /// Random configurations per chain.
    #[arg(long, default_value_t = 200)]
    samples: usize,
    /// Seed of the random configurations.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Instead of the model: check a written trajectory (ROS JointTrajectory JSON, as
    /// `trajectory.json` or `approach.json`) against the limits of `--robot` (default: the
    /// bundled anthropomorphic pair): velocity, acceleration and jerk recomputed from the
    /// positions, rest at both ends, the rate, stated velocities against the positions. Exit 0
    /// when all hold, 3 when not.
    #[arg(long, conflicts_with = "urdf")]
    trajectory: Option<PathBuf>,
    /// With `--trajectory`: the rate the file must have (Hz).
    #[arg(long, requires = "trajectory")]
    rate: Option<f64>,
}

pub(crate) fn run(a: CheckArgs) -> Result<ExitCode, CliError> {
    if let Some(file) = &a.trajectory {
        return super::check_trajectory::run(file, a.robot.as_deref(), a.rate, a.json);
    }
    let report = match (&a.robot, &a.urdf) {
        (Some(toml), _) => check_dual_arm(&DualArm::from_config_file(toml)?, a.samples, a.seed)?,
        (None, Some(urdf)) => check_model(&RobotModel::from_file(urdf)?, a.samples, a.seed)?,
        (None, None) => check_dual_arm(
            &bimanual::robot::BundledRobot::default().load()?,
            a.samples,
            a.seed,
        )?,
    };
    let mut out = std::io::stdout().lock();
    if a.json {
        serde_json::to_writer_pretty(&mut out, &report).map_err(std::io::Error::other)?;
        writeln!(out)?;
    } else {
        print_report(&mut out, &report)?;
    }
    Ok(if report.ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

fn fmt_opt(v: Option<f64>) -> String {
    v.map_or_else(|| "-".into(), |v| format!("{v:.4}"))
}

fn print_report(out: &mut impl Write, r: &CheckReport) -> std::io::Result<()> {
    writeln!(
        out,
        "robot {} ({}): {} links, {} joints",
        r.robot, r.urdf, r.links, r.joints
    )?;
    for c in &r.chains {
        writeln!(out, "\nchain {}: {} → {}, {} DoF", c.name, c.base, c.tip, c.dof)?;
        writeln!(
            out,
            "  {:<28} {:<10} {:>9} {:>9} {:>8} {:>8}",
            "joint", "type", "lower", "upper", "vel", "effort"
        )?;
        for j in &c.joints {
            writeln!(
                out,
                "  {:<28} {:<10} {:>9} {:>9} {:>8} {:>8}",
                j.name,
                j.kind,
                fmt_opt(j.lower),
                fmt_opt(j.upper),
                fmt_opt(j.velocity),
                fmt_opt(j.effort)
            )?;
        }
        writeln!(
            out,
            "  Jacobian vs finite differences: max |ΔJ| = {:.2e}  (tolerance {:.0e}, {} configurations)",
            c.jacobian_max_error, r.tolerances.jacobian, r.samples
        )?;
        writeln!(
            out,
            "  compiled chain vs k: {:.2e} m, {:.2e} rad",
            c.k_position_max_error, c.k_rotation_max_error
        )?;
    }
    writeln!(
        out,
        "\ntree walk vs k, every link: {:.2e} m, {:.2e} rad",
        r.tree_position_max_error, r.tree_rotation_max_error
    )?;
    writeln!(out, "collision bodies: {}", r.collision_bodies)?;
    if let Some(d) = r.rest_min_arm_distance {
        writeln!(out, "arm–arm distance at rest: {d:.4} m")?;
    }
    if r.rest_collisions.is_empty() {
        writeln!(out, "self-collision at rest: none")?;
    }
    // Missing meshes come by the dozen in real URDFs: name a few, count the rest.
    let (meshes, others): (Vec<&String>, Vec<&String>) =
        r.warnings.iter().partition(|w| w.contains("not on disk"));
    for w in others {
        writeln!(out, "warning: {w}")?;
    }
    for w in meshes.iter().take(3) {
        writeln!(out, "warning: {w}")?;
    }
    if meshes.len() > 3 {
        writeln!(
            out,
            "warning: ... and {} more collision meshes not on disk (--json lists them)",
            meshes.len() - 3
        )?;
    }
    for f in &r.failures {
        writeln!(out, "FAIL: {f}")?;
    }
    writeln!(out, "{}", if r.ok { "consistent" } else { "INCONSISTENT" })
}
