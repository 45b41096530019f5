//! `bimanual retarget`: the main job — demonstrations in, robot joint trajectory and report out.
//!
//! skeleton → correction → retarget → one QP per time step ([`bimanual::ik::track`]) →
//! trajectory. Progress on stderr.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use bimanual::ik::{track, StepSettings, StepStatus, TrackSettings, Tracked};
use bimanual::report::{plot_robot, write_atomic, write_json, RobotSeries};
use bimanual::retarget::{resample_paths, retarget, RetargetSettings, RobotArmGeometry};
use bimanual::robot::{CollisionModel, DualArm, RetargetConfig, Side};
use bimanual::trajectory::JointTrajectory;
use bimanual::Real;
use serde_json::{json, Value};

use super::correct::{human_side, print_human, write_human, Human, HumanArgs};
use super::CliError;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Orientation {
    /// `facing` when a box is carried, `free` otherwise.
    Auto,
    /// Palms facing each other along the hand-to-hand axis.
    Facing,
    /// Position only.
    Free,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Timing {
    /// The demonstration's clock, slowed down uniformly (by factors of 1.25, up to
    /// `--max-slowdown`) while the robot lags the human: a tip misses its target at a step
    /// where a joint moves at its velocity limit.
    Auto,
    /// The demonstration's clock: where the human is faster than the robot may move, the tips
    /// lag (counted as unreachable steps).
    Demo,
}

#[derive(Debug, clap::Args)]
pub(crate) struct RetargetArgs {
    #[command(flatten)]
    human: HumanArgs,
    /// The robot's arm configuration (default: the bundled anthropomorphic dual arm, onto which
    /// a human demonstration maps most directly).
    #[arg(long)]
    robot: Option<PathBuf>,
    /// Orientation targets of the tips.
    #[arg(long, value_enum, default_value = "auto")]
    orientation: Orientation,
    /// Weight of the orientation task relative to the position task (1).
    #[arg(long, default_value_t = 0.1)]
    orientation_weight: f64,
    /// Weight of the posture task (towards the rest posture). It pulls the tips off their
    /// targets by about weight × |q − q_rest|: at 1e-3 that is ~5 mm here, at 1e-5 0.1 mm.
    #[arg(long, default_value_t = 1e-5)]
    posture_weight: f64,
    /// Weight of the elbow task (the robot's elbows towards the scaled human elbows).
    #[arg(long, default_value_t = 1e-4)]
    elbow_weight: f64,
    /// Arm–arm distance kept by the linearised collision constraint (m); `--max-pairs 0`
    /// turns the constraint off.
    #[arg(long, default_value_t = 0.02)]
    safety_distance: f64,
    /// Closest arm–arm body pairs constrained per QP.
    #[arg(long, default_value_t = 4)]
    max_pairs: usize,
    /// Sample rate of the trajectory (Hz), e.g. the robot controller's; default: the
    /// corrected demonstration's.
    #[arg(long)]
    rate: Option<f64>,
    /// Timing of the trajectory.
    #[arg(long, value_enum, default_value = "auto")]
    timing: Timing,
    /// The largest slow-down `--timing auto` may apply.
    #[arg(long, default_value_t = 4.0)]
    max_slowdown: f64,
    /// QP iterations per time step at most.
    #[arg(long, default_value_t = 10)]
    iterations: usize,
    /// Output folder.
    #[arg(long, default_value = "out")]
    out: PathBuf,
}

impl RetargetArgs {
    /// The defaults, as `bimanual retarget` with no arguments.
    pub(crate) fn defaults() -> Self {
        use clap::{Args, FromArgMatches};
        let cmd = Self::augment_args(clap::Command::new("retarget"));
        let m = cmd.get_matches_from(["retarget"]);
        // The defaults parse by construction (a test runs them).
        Self::from_arg_matches(&m).expect("default retarget arguments")
    }
}

/// Everything the main job computes, before anything is written.
pub(crate) struct Run {
    robot: DualArm,
    human: Human,
    tracked: Tracked,
    trajectory: JointTrajectory,
    time_scale: Real,
    slowdown: Real,
    report: Value,
}

/// The computing part of the main job (no files, no plots); `progress` sees each sample.
pub(crate) fn compute(a: &RetargetArgs, quiet: bool) -> Result<Run, CliError> {
    let start = Instant::now();
    let robot_path = a.robot.clone().unwrap_or_else(|| {
        PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("robots")
            .join("dual_anthro.toml")
    });
    let robot = DualArm::from_config_file(&robot_path)?;
    let h = human_side(&a.human, quiet)?;
    let box_width = h.result.settings.box_width;
    let margin = h.result.settings.margin;
    let geo = [
        RobotArmGeometry::of(&robot, Side::Left)?,
        RobotArmGeometry::of(&robot, Side::Right)?,
    ];
    let facing = match a.orientation {
        Orientation::Auto => box_width.is_some(),
        Orientation::Facing => true,
        Orientation::Free => false,
    };
    let rs = RetargetSettings {
        box_width,
        facing,
        scale: [robot.config.retarget.scale; 2],
        reach: robot
            .config
            .retarget
            .reach
            .unwrap_or(RetargetConfig::DEFAULT_REACH),
    };
    let resampled;
    let paths = match a.rate {
        Some(rate) => {
            resampled = resample_paths(&h.result.corrected, rate)
                .map_err(|e| CliError::Usage(format!("--rate: {e}")))?;
            &resampled
        }
        None => &h.result.corrected,
    };
    let targets = retarget(paths, geo, &rs);
    let times = paths[0].times.clone();
    let settings = TrackSettings {
        step: StepSettings {
            orientation_weight: if facing { a.orientation_weight } else { 0.0 },
            posture_weight: a.posture_weight,
            elbow_weight: a.elbow_weight,
            hold_relative: box_width.is_some(),
            hold_relative_orientation: box_width.is_some() && facing,
            safety_distance: a.safety_distance,
            max_pairs: a.max_pairs,
            ..StepSettings::default()
        },
        iterations: a.iterations,
        ..TrackSettings::default()
    };
    let shapes = CollisionModel::new(&robot);
    let has_shapes = shapes.has_arm_shapes(Side::Left) && shapes.has_arm_shapes(Side::Right);
    let mut slowdown: Real = 1.0;
    let (tracked, times) = loop {
        let bar = if quiet {
            indicatif::ProgressBar::hidden()
        } else {
            indicatif::ProgressBar::new(targets.len() as u64)
        };
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "tracking (clock ×{msg}) {bar:30} {pos}/{len} steps {elapsed}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar.set_message(format!("{slowdown:.3}"));
        let scaled: Vec<Real> = times.iter().map(|t| t * slowdown).collect();
        let tracked = track(
            &robot,
            has_shapes.then_some(&shapes),
            &targets,
            &scaled,
            &settings,
            |_| bar.inc(1),
        )
        .map_err(|e| CliError::Usage(e.to_string()))?;
        bar.finish_and_clear();
        let lagging = tracked.lagging(settings.unreachable_distance);
        if a.timing == Timing::Demo || lagging == 0 || slowdown * 1.25 > a.max_slowdown * (1.0 + 1e-12) {
            break (tracked, scaled);
        }
        if !quiet {
            eprintln!("{lagging} steps lag the human at clock ×{slowdown:.3}: slowing down");
        }
        slowdown *= 1.25;
    };

    let names: Vec<String> = robot.joints().map(|j| j.name.clone()).collect();
    let n = names.len();
    let mut trajectory = JointTrajectory::from_positions(names, times, tracked.positions.clone())
        .map_err(|e| CliError::Usage(e.to_string()))?;
    let joints: Vec<_> = robot.joints().collect();
    let vlim: Vec<Option<Real>> = joints.iter().map(|j| j.limits.velocity).collect();
    let time_scale = trajectory.scale_to_velocity_limits(&vlim);
    let velocity_violations = trajectory.velocity_violations(&vlim).len();
    let joint_limit_violations = (0..trajectory.len())
        .map(|k| {
            joints
                .iter()
                .enumerate()
                .filter(|(j, jd)| {
                    let v = trajectory.positions[k * n + j];
                    jd.limits.lower.is_some_and(|l| v < l - 1e-9)
                        || jd.limits.upper.is_some_and(|u| v > u + 1e-9)
                })
                .count()
        })
        .sum::<usize>();
    let steps = &tracked.steps;
    let stats = |v: &[Real]| {
        json!({"max": v.iter().copied().fold(0.0, Real::max),
               "rms": (v.iter().map(|x| x * x).sum::<Real>() / v.len().max(1) as Real).sqrt()})
    };
    let dist = tracked.tip_distances();
    let min_arm = steps
        .iter()
        .filter_map(|s| s.min_arm_distance)
        .min_by(Real::total_cmp);
    let mut micros: Vec<Real> = steps.iter().skip(1).map(|s| s.micros).collect();
    micros.sort_by(Real::total_cmp);
    let median_us = micros.get(micros.len() / 2).copied().unwrap_or(0.0);
    let failures: Vec<Value> = tracked
        .failures()
        .map(|s| json!({"time": s.time, "status": s.status.to_string()}))
        .collect();
    let report = json!({
        "human": h.human,
        "robot": {
            "name": robot.config.name,
            "urdf": robot.model.path.display().to_string(),
            "steps": trajectory.len(),
            "solver_failures": failures.len(),
            "failures": failures,
            "qp_closed_form": tracked.closed_form,
            "qp_clarabel": tracked.clarabel,
            "qp_relaxed_relative": tracked.relaxed(),
            "joint_limit_violations": joint_limit_violations,
            "velocity_limit_violations": velocity_violations,
            "slowdown": slowdown,
            "lagging_steps": tracked.lagging(settings.unreachable_distance),
            "time_scale": time_scale,
            "ee_position_error": {"left": stats(&tracked.tip_errors(0)), "right": stats(&tracked.tip_errors(1))},
            "ee_distance": box_width.map(|d| json!({"target": d, "tolerance": margin,
                "min": dist.iter().copied().fold(Real::INFINITY, Real::min),
                "max": dist.iter().copied().fold(0.0, Real::max)})),
            "ee_relative_rotation_error_max": facing.then(|| steps.iter().map(|s| s.relative_rotation_error).fold(0.0, Real::max)),
            "min_arm_distance": min_arm,
            "safety_distance": (a.max_pairs > 0 && has_shapes).then_some(a.safety_distance),
            "unreachable_steps": tracked.unreachable(settings.unreachable_distance),
            "orientation": if facing { "facing" } else { "free" },
            "reach": rs.reach,
            "settings": settings,
        },
        "timing": {"total_s": start.elapsed().as_secs_f64(), "ik_step_us_median": median_us},
        "inputs": h.inputs,
    });
    Ok(Run {
        robot,
        human: h,
        tracked,
        trajectory,
        time_scale,
        slowdown,
        report,
    })
}

pub(crate) fn run(a: RetargetArgs) -> Result<ExitCode, CliError> {
    let r = compute(&a, false)?;
    let (traj, report) = (&r.trajectory, &r.report);
    write_human(&a.out, &r.human)?;
    write_atomic(&a.out.join("trajectory.csv"), traj.positions_csv().as_bytes())?;
    write_atomic(
        &a.out.join("trajectory_velocities.csv"),
        traj.velocities_csv().as_bytes(),
    )?;
    write_atomic(
        &a.out.join("trajectory_accelerations.csv"),
        traj.accelerations_csv().as_bytes(),
    )?;
    write_json(&a.out.join("trajectory.json"), &traj.to_ros_json())?;
    write_json(&a.out.join("report.json"), report)?;
    let limits: Vec<(Option<Real>, Option<Real>)> = r
        .robot
        .joints()
        .map(|j| (j.limits.lower, j.limits.upper))
        .collect();
    let dist = r.tracked.tip_distances();
    let box_band = r
        .human
        .result
        .settings
        .box_width
        .map(|w| (w, r.human.result.settings.margin));
    plot_robot(
        &RobotSeries {
            times: &traj.times,
            names: &traj.joint_names,
            positions: &traj.positions,
            limits: &limits,
            tip_errors: [&r.tracked.tip_errors(0), &r.tracked.tip_errors(1)],
            tip_distance: &dist,
            box_band,
        },
        &a.out.join("robot.png"),
    )?;
    print_human(&r.human.human);
    let rb = &report["robot"];
    let num = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
    println!(
        "robot {}: {} steps, {} solver failures, {} unreachable, {} relaxed, tip error rms {:.4} / {:.4} m, \
         tip distance [{:.4}, {:.4}] m, min arm distance {}, clock ×{:.3}",
        r.robot.config.name,
        traj.len(),
        rb["solver_failures"],
        rb["unreachable_steps"],
        rb["qp_relaxed_relative"],
        num(&rb["ee_position_error"]["left"]["rms"]),
        num(&rb["ee_position_error"]["right"]["rms"]),
        dist.iter().copied().fold(Real::INFINITY, Real::min),
        dist.iter().copied().fold(0.0, Real::max),
        rb["min_arm_distance"]
            .as_f64()
            .map_or("n/a".into(), |d| format!("{d:.4} m")),
        r.slowdown * r.time_scale
    );
    if let Some(first) = r.tracked.failures().next() {
        if first.status != StepStatus::Failed(bimanual::ik::FailReason::NoTarget) {
            eprintln!(
                "warning: {} steps failed, the first at t = {:.3} s ({}); see report.json",
                rb["solver_failures"], first.time, first.status
            );
        }
    }
    println!(
        "wrote {}/trajectory.csv, trajectory.json, report.json, ...",
        a.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
