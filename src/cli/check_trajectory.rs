//! `bimanual check --trajectory`: a written trajectory against the robot's limits.

use std::io::Write;
use std::path::Path;
use std::process::ExitCode;

use bimanual::robot::DualArm;

use super::CliError;

/// `check --trajectory FILE [--robot TOML] [--rate HZ] [--json]`.
pub(crate) fn run(
    file: &Path,
    robot: Option<&Path>,
    rate: Option<f64>,
    json: bool,
) -> Result<ExitCode, CliError> {
    use bimanual::trajectory::check::{check, CheckOptions};
    use bimanual::trajectory::JointTrajectory;
    let robot = match robot {
        Some(toml) => DualArm::from_config_file(toml)?,
        None => bimanual::robot::BundledRobot::default().load()?,
    };
    let text = std::fs::read_to_string(file).map_err(|source| CliError::Read {
        path: file.to_path_buf(),
        source,
    })?;
    let input = |message: String| CliError::Input {
        path: file.to_path_buf(),
        message,
    };
    let trajectory = JointTrajectory::from_ros_json(&text).map_err(|e| input(e.to_string()))?;
    if let Some(rate) = rate {
        bimanual::settings::positive("--rate", rate)?;
    }
    let limits = robot
        .timing_limits_of(&trajectory.joint_names)
        .map_err(|e| input(e.to_string()))?;
    let report = check(
        &trajectory,
        &limits,
        &CheckOptions {
            rate,
            ..CheckOptions::default()
        },
    );
    let mut out = std::io::stdout().lock();
    if json {
        serde_json::to_writer_pretty(&mut out, &report).map_err(std::io::Error::other)?;
        writeln!(out)?;
    } else {
        writeln!(
            out,
            "{}: {} samples of {} joints, {:.3} s at {:.3} Hz (steps within {:.1e} s)",
            file.display(),
            report.samples,
            trajectory.joint_names.len(),
            report.duration,
            report.rate,
            report.step_deviation
        )?;
        writeln!(
            out,
            "peaks as fractions of the limits (from the positions): velocity {:.3}, acceleration {:.3}, jerk {:.3}; stated velocities off by {:.4} of the limit",
            report.peak_velocity, report.peak_acceleration, report.peak_jerk, report.stated_velocity_error
        )?;
        writeln!(
            out,
            "rest: first sample |v| {:.1e} |a| {:.1e}, last sample |v| {:.1e} |a| {:.1e}",
            report.start.velocity, report.start.acceleration, report.end.velocity, report.end.acceleration
        )?;
        for v in report.violations.iter().take(10) {
            writeln!(
                out,
                "  {} at t = {:.4} s: {} {:.4} (limit {:.4})",
                v.joint, v.time, v.kind, v.value, v.limit
            )?;
        }
        if report.ok {
            writeln!(out, "ok: within every limit, at rest at both ends")?;
        } else {
            for f in &report.failures {
                writeln!(out, "FAIL: {f}")?;
            }
        }
    }
    Ok(if report.ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(3)
    })
}
