//! `bimanual retarget`: the main job — demonstrations in, robot joint trajectory and report out.
//!
//! skeleton → correction → retarget → one QP per time step (iterated within the step up to a
//! budget) → trajectory. Progress on stderr.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use bimanual::ik::{dual_arm_step, StepPath, StepSettings, StepStatus};
use bimanual::report::{plot_robot, write_atomic, write_json, RobotSeries};
use bimanual::retarget::{retarget, target_pose, RetargetSettings, RobotArmGeometry};
use bimanual::robot::{CollisionModel, DualArm, Side};
use bimanual::trajectory::JointTrajectory;
use bimanual::{Real, Vector3};
use serde_json::json;

use super::correct::{human_side, print_human, write_human, HumanArgs};
use super::CliError;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Orientation {
    /// Palms facing each other along the hand-to-hand axis.
    Facing,
    /// Position only.
    Free,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Timing {
    /// Follow the path, then slow time uniformly until every joint is within its velocity limit.
    Path,
    /// Keep the demonstration's time stamps; the velocity limits bound each step (the robot
    /// lags where the human was faster).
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
    #[arg(long, value_enum, default_value = "facing")]
    orientation: Orientation,
    /// Weight of the orientation task relative to the position task (1).
    #[arg(long, default_value_t = 0.1)]
    orientation_weight: f64,
    /// Weight of the posture task (towards the rest posture). It pulls the tips off their
    /// targets by about weight × |q − q_rest|: at 1e-3 that is ~5 mm here, at 1e-5 0.1 mm.
    #[arg(long, default_value_t = 1e-5)]
    posture_weight: f64,
    /// Timing of the trajectory (`path` is experimental: on the Panda pair it lets the IK jump).
    #[arg(long, value_enum, default_value = "demo")]
    timing: Timing,
    /// QP iterations per time step at most.
    #[arg(long, default_value_t = 10)]
    iterations: usize,
    /// Output folder.
    #[arg(long, default_value = "out")]
    out: PathBuf,
}

fn geometry(robot: &DualArm, side: Side) -> Result<RobotArmGeometry, CliError> {
    let model = &robot.model;
    let arm = robot.arm(side);
    let held = |j: usize| robot.held_value(j);
    let link_pos = |name: &str| -> Result<Vector3, CliError> {
        let l = model.link(name)?;
        Ok(model.pose_between(model.root, l, held)?.translation.vector)
    };
    let segs = arm.chain.segment_links();
    let first = segs
        .first()
        .map(|&l| model.links[l].name.clone())
        .unwrap_or_else(|| arm.chain.base_link().to_owned());
    let middle = segs
        .get(segs.len() / 2)
        .map(|&l| model.links[l].name.clone())
        .unwrap_or_else(|| first.clone());
    let shoulder = link_pos(arm.config.shoulder.as_deref().unwrap_or(&first))?;
    let elbow = link_pos(arm.config.elbow.as_deref().unwrap_or(&middle))?;
    let mut st = arm.chain.state();
    arm.chain.forward(&arm.rest, &mut st)?;
    let tip = st.tip_position();
    let axis = arm.config.tool_axis.unwrap_or([0.0, 0.0, 1.0]);
    let o = robot.config.retarget.offset;
    Ok(RobotArmGeometry {
        shoulder: shoulder + Vector3::new(o[0], o[1], o[2]),
        length: (elbow - shoulder).norm() + (tip - elbow).norm(),
        rest_rotation: st.tip_pose().rotation,
        tool_axis: Vector3::new(axis[0], axis[1], axis[2]).normalize(),
    })
}

pub(crate) fn run(a: RetargetArgs) -> Result<ExitCode, CliError> {
    let start = Instant::now();
    let robot_path = a.robot.clone().unwrap_or_else(|| {
        PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("robots")
            .join("dual_anthro.toml")
    });
    let robot = DualArm::from_config_file(&robot_path)?;
    let h = human_side(&a.human)?;
    let box_width = h.result.settings.box_width;
    let margin = h.result.settings.margin;
    let geo = [geometry(&robot, Side::Left)?, geometry(&robot, Side::Right)?];
    let rs = RetargetSettings {
        box_width,
        facing: a.orientation == Orientation::Facing,
        scale: [robot.config.retarget.scale; 2],
    };
    let targets = retarget(&h.result.corrected, geo, &rs);
    let times = h.result.corrected[0].times.clone();
    let dt = if times.len() > 1 {
        times[1] - times[0]
    } else {
        0.01
    };
    let settings = StepSettings {
        dt,
        orientation_weight: if rs.facing { a.orientation_weight } else { 0.0 },
        posture_weight: a.posture_weight,
        hold_relative: box_width.is_some(),
        ..StepSettings::default()
    };
    let (nl, nr) = (robot.left.chain.dof(), robot.right.chain.dof());
    let mut q: Vec<Real> = robot.left.rest.iter().chain(&robot.right.rest).copied().collect();
    let mut st = [robot.left.chain.state(), robot.right.chain.state()];
    let shapes = CollisionModel::new(&robot);
    let (mut positions, mut failures, mut unreachable) = (Vec::new(), Vec::new(), 0usize);
    let (mut err_l, mut err_r, mut dist, mut min_arm) = (Vec::new(), Vec::new(), Vec::new(), Real::INFINITY);
    let (mut closed, mut clarabel, mut relaxed) = (0usize, 0usize, 0usize);
    let mut step_us = Vec::new();
    // Reach the first target before the clock starts (no velocity limit on this approach).
    for (k, target) in targets.iter().enumerate() {
        let Some(t) = target else {
            failures.push(json!({"time": times[k], "status": "no body frame (shoulders coincide)"}));
            positions.extend_from_slice(&q);
            continue;
        };
        let poses = [target_pose(&t[0]), target_pose(&t[1])];
        let budget = if k == 0 { 200 } else { a.iterations };
        // Following the path first (velocity bounds lifted) and slowing time afterwards keeps a
        // fast human gesture on its path; `--timing demo` keeps the demonstration's clock.
        let step_settings = if k == 0 || a.timing == Timing::Path {
            StepSettings { dt: 1e3, ..settings }
        } else {
            settings
        };
        let q_start = q.clone();
        let t0 = Instant::now();
        for _ in 0..budget {
            let (ql, qr) = q.split_at(nl);
            robot.left.chain.forward_with_jacobian(ql, &mut st[0])?;
            robot.right.chain.forward_with_jacobian(qr, &mut st[1])?;
            let step = |s: &StepSettings, q: &[Real]| {
                dual_arm_step(&robot, &q_start, q, [&st[0], &st[1]], [&poses[0], &poses[1]], s).solve()
            };
            let (mut status, mut dq) = step(&step_settings, &q);
            if matches!(status, StepStatus::Failed(_)) && step_settings.hold_relative {
                // The equality cannot be met within this step's bounds: hold the relative
                // position as a heavily weighted cost instead, and count it.
                let soft = StepSettings {
                    hold_relative: false,
                    relative_weight: 100.0,
                    ..step_settings
                };
                (status, dq) = step(&soft, &q);
                relaxed += 1;
            }
            match status {
                StepStatus::Solved(StepPath::ClosedForm) => closed += 1,
                StepStatus::Solved(StepPath::Clarabel) => clarabel += 1,
                StepStatus::Failed(why) => {
                    failures.push(json!({"time": times[k], "status": why}));
                    break;
                }
            }
            for (qi, d) in q.iter_mut().zip(dq.iter()) {
                *qi += d;
            }
            if dq.amax() < 1e-9 {
                break;
            }
        }
        step_us.push(t0.elapsed().as_secs_f64() * 1e6);
        let (ql, qr) = q.split_at(nl);
        robot.left.chain.forward(ql, &mut st[0])?;
        robot.right.chain.forward(qr, &mut st[1])?;
        let (el, er) = (
            (poses[0].translation.vector - st[0].tip_position()).norm(),
            (poses[1].translation.vector - st[1].tip_position()).norm(),
        );
        if el.max(er) > 0.01 {
            unreachable += 1;
        }
        err_l.push(el);
        err_r.push(er);
        dist.push((st[0].tip_position() - st[1].tip_position()).norm());
        if let Some(d) = shapes.min_arm_distance(&st[0], &st[1]) {
            min_arm = min_arm.min(d.distance);
        }
        positions.extend_from_slice(&q);
        if k % 20 == 0 {
            eprintln!("step {k}/{}: tip errors {:.4} / {:.4} m", targets.len(), el, er);
        }
    }
    let names: Vec<String> = robot
        .left
        .chain
        .joint_names()
        .chain(robot.right.chain.joint_names())
        .map(String::from)
        .collect();
    let mut traj = JointTrajectory::from_positions(names, times.clone(), positions)
        .map_err(|e| CliError::Usage(e.to_string()))?;
    let joints: Vec<_> = robot.joints().collect();
    let vlim: Vec<Option<Real>> = joints.iter().map(|j| j.limits.velocity).collect();
    let time_scale = traj.scale_to_velocity_limits(&vlim);
    let velocity_violations = traj.velocity_violations(&vlim).len();
    let joint_limit_violations = (0..traj.len())
        .map(|k| {
            joints
                .iter()
                .enumerate()
                .filter(|(j, jd)| {
                    let v = traj.positions[k * (nl + nr) + j];
                    jd.limits.lower.is_some_and(|l| v < l - 1e-9)
                        || jd.limits.upper.is_some_and(|u| v > u + 1e-9)
                })
                .count()
        })
        .sum::<usize>();
    let stats = |v: &[Real]| json!({"max": v.iter().copied().fold(0.0, Real::max), "rms": (v.iter().map(|x| x * x).sum::<Real>() / v.len().max(1) as Real).sqrt()});
    let mut sorted = step_us.clone();
    sorted.sort_by(Real::total_cmp);
    let median_us = sorted.get(sorted.len() / 2).copied().unwrap_or(0.0);
    let report = json!({
        "human": h.human,
        "robot": {
            "urdf": robot.model.path.display().to_string(),
            "steps": traj.len(),
            "solver_failures": failures.len(),
            "failures": failures,
            "qp_closed_form": closed,
            "qp_clarabel": clarabel,
            "qp_relaxed_relative": relaxed,
            "joint_limit_violations": joint_limit_violations,
            "velocity_limit_violations": velocity_violations,
            "time_scale": time_scale,
            "ee_position_error": {"left": stats(&err_l), "right": stats(&err_r)},
            "ee_distance": box_width.map(|d| json!({"target": d, "tolerance": margin,
                "min": dist.iter().copied().fold(Real::INFINITY, Real::min), "max": dist.iter().copied().fold(0.0, Real::max)})),
            "min_arm_distance": min_arm.is_finite().then_some(min_arm),
            "unreachable_steps": unreachable,
        },
        "timing": {"total_s": start.elapsed().as_secs_f64(), "ik_step_us_median": median_us},
        "inputs": h.inputs,
    });
    write_human(&a.out, &h)?;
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
    write_json(&a.out.join("report.json"), &report)?;
    let limits: Vec<(Option<Real>, Option<Real>)> =
        joints.iter().map(|j| (j.limits.lower, j.limits.upper)).collect();
    plot_robot(
        &RobotSeries {
            times: &traj.times,
            names: &traj.joint_names,
            positions: &traj.positions,
            limits: &limits,
            tip_errors: [&err_l, &err_r],
            tip_distance: &dist,
            box_band: box_width.map(|w| (w, margin)),
        },
        &a.out.join("robot.png"),
    )?;
    print_human(&h.human);
    println!(
        "robot {}: {} steps, {} solver failures, {} unreachable, tip error rms {:.4} / {:.4} m, tip distance [{:.4}, {:.4}] m, time scale {:.3}",
        robot.config.name,
        traj.len(),
        report["robot"]["solver_failures"],
        unreachable,
        report["robot"]["ee_position_error"]["left"]["rms"].as_f64().unwrap_or(f64::NAN),
        report["robot"]["ee_position_error"]["right"]["rms"].as_f64().unwrap_or(f64::NAN),
        dist.iter().copied().fold(Real::INFINITY, Real::min),
        dist.iter().copied().fold(0.0, Real::max),
        time_scale
    );
    println!(
        "wrote {}/trajectory.csv, trajectory.json, report.json, ...",
        a.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
