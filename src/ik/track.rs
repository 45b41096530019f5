//! Tracking a whole path: one QP per time step (iterated within the step up to a budget),
//! both arms at once, from the rest posture.
//!
//! Sample 0 is approached without velocity bounds (the robot is placed at the first target
//! before the clock starts), in iterations of at most 0.1 rad per joint. From then on the motion of each joint over a step stays within
//! `v_max dt`, and — because the exported velocities are the three-point differences of
//! [`crate::numeric::differentiate`], whose one-sided end formulas weigh two steps as
//! `(3Δ₁ − Δ₂) / 2dt` — the first, second and last steps get the narrower windows that keep
//! those end velocities within the limits too (`|Δ₁| ≤ ⅔ v dt`, `|3Δ₁ − Δ₂| ≤ 2 v dt`,
//! `|3Δₙ − Δₙ₋₁| ≤ 2 v dt`; all contain 0, so holding still is always allowed). Interior
//! velocities are means of two steps, hence within the limits.
//!
//! A step whose QP has no solution with the relative-position equality is solved again with
//! that equality as a heavily weighted cost instead, and counted; a step Clarabel cannot solve
//! at all is recorded with its status, and the joints stay where they are.

use std::time::Instant;

use serde::Serialize;

use crate::retarget::{target_pose, ArmTarget};
use crate::robot::{ArmPair, CollisionModel, DualArm, RobotError};
use crate::{Real, Vector3};

use super::step::{DualArmProblem, StepInput, StepSettings};
use super::{FailReason, StepPath, StepSolver, StepStatus};

/// Slack of the arm–arm distance check after an increment (m).
const DISTANCE_SLACK: Real = 1e-4;
/// Largest joint motion per QP iteration while approaching the first target (rad or m).
const APPROACH_STEP: Real = 0.1;
/// Halvings of an increment before it is dropped.
const BACKTRACKS: usize = 8;

/// Settings of a tracking run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrackSettings {
    /// The per-step QP (its `dt` is replaced by each step's time increment).
    pub step: StepSettings,
    /// QP iterations per time step at most.
    pub iterations: usize,
    /// QP iterations for the approach to the first target.
    pub first_iterations: usize,
    /// A tip farther than this from its target after a step counts as unreachable (m).
    pub unreachable_distance: Real,
    /// Weight of the relative position as a cost when the equality is relaxed.
    pub relaxed_weight: Real,
}

impl Default for TrackSettings {
    fn default() -> Self {
        Self {
            step: StepSettings::default(),
            iterations: 10,
            first_iterations: 200,
            unreachable_distance: 0.01,
            relaxed_weight: 100.0,
        }
    }
}

/// What happened at one sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StepRecord {
    /// Time stamp (s).
    pub time: Real,
    /// Status of the last QP of the step.
    pub status: StepStatus,
    /// QPs solved.
    pub iterations: usize,
    /// Whether the relative-position equality had to be relaxed.
    pub relaxed: bool,
    /// Whether a QP increment was shortened because parry's distance after it fell below the
    /// safety distance (the linearised rows let it through).
    pub backtracked: bool,
    /// Tip position errors after the step (left, right), m.
    pub tip_error: [Real; 2],
    /// Distance between the tips after the step, m.
    pub tip_distance: Real,
    /// Angle between the tips' relative rotation `R_lᵀR_r` and the targets' (rad): how far the
    /// held box turned in the hands.
    pub relative_rotation_error: Real,
    /// Minimum arm–arm distance after the step (`None`: no collision shapes).
    pub min_arm_distance: Option<Real>,
    /// Whether some joint ended the step at the edge of its velocity window (the robot moved
    /// as fast as it may: where the tips also miss their targets, the robot lags the human).
    pub velocity_limited: bool,
    /// Wall time of the step's FK + Jacobians + QPs (µs).
    pub micros: Real,
}

/// A tracked path.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Tracked {
    /// Joint values per sample (`samples × joints`, left then right).
    pub positions: Vec<Real>,
    /// One record per sample.
    pub steps: Vec<StepRecord>,
    /// QPs solved in closed form.
    pub closed_form: usize,
    /// QPs solved by Clarabel.
    pub clarabel: usize,
}

impl Tracked {
    /// Steps whose last QP failed.
    pub fn failures(&self) -> impl Iterator<Item = &StepRecord> {
        self.steps
            .iter()
            .filter(|s| matches!(s.status, StepStatus::Failed(_)))
    }

    /// The tip position error of one arm (0 left, 1 right) at every sample.
    pub fn tip_errors(&self, arm: usize) -> Vec<Real> {
        self.steps.iter().map(|s| s.tip_error[arm]).collect()
    }

    /// The distance between the tips at every sample.
    pub fn tip_distances(&self) -> Vec<Real> {
        self.steps.iter().map(|s| s.tip_distance).collect()
    }

    /// Steps where the relative-position equality was relaxed.
    pub fn relaxed(&self) -> usize {
        self.steps.iter().filter(|s| s.relaxed).count()
    }

    /// Steps where the robot lags: velocity-limited and a tip farther than `distance` from
    /// its target.
    pub fn lagging(&self, distance: Real) -> usize {
        self.steps
            .iter()
            .filter(|s| s.velocity_limited && s.tip_error[0].max(s.tip_error[1]) > distance)
            .count()
    }

    /// Steps ending with a tip farther than `distance` from its target.
    pub fn unreachable(&self, distance: Real) -> usize {
        self.steps
            .iter()
            .filter(|s| s.tip_error[0].max(s.tip_error[1]) > distance)
            .count()
    }
}

/// Why a path could not be tracked.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TrackError {
    /// Times and targets do not match, or times do not increase.
    #[error("cannot track: {0}")]
    Input(String),
    /// The robot model (FK) failed.
    #[error(transparent)]
    Robot(#[from] RobotError),
}

/// Tracks `targets` (one per time stamp) with `robot` from its rest posture. `shapes` gives
/// the arm–arm distance (reported, and constrained when `settings.step.max_pairs > 0`).
/// `progress(k)` is called after each sample.
///
/// # Errors
/// [`TrackError`]; a failing QP is not an error but a recorded step.
pub fn track(
    robot: &DualArm,
    shapes: Option<&CollisionModel>,
    targets: &[Option<[ArmTarget; 2]>],
    times: &[Real],
    settings: &TrackSettings,
    mut progress: impl FnMut(usize),
) -> Result<Tracked, TrackError> {
    if targets.len() != times.len() {
        return Err(TrackError::Input(format!(
            "{} targets for {} time stamps",
            targets.len(),
            times.len()
        )));
    }
    if let Some(k) = (0..times.len()).find(|&k| !times[k].is_finite() || (k > 0 && times[k] <= times[k - 1]))
    {
        return Err(TrackError::Input(format!(
            "time stamps must increase (sample {k})"
        )));
    }
    let nl = robot.left.chain.dof();
    let joints: Vec<_> = robot.joints().collect();
    let n = joints.len();
    let strict = settings.step;
    let relaxed_settings = StepSettings {
        hold_relative: false,
        hold_relative_orientation: false,
        relative_weight: settings.relaxed_weight,
        restore_distance: false,
        ..strict
    };
    let mut problem = DualArmProblem::new(robot, &strict)?;
    let mut solver = StepSolver::new(n, strict.equality_rows(), strict.max_pairs);
    let mut relaxed_problem = DualArmProblem::new(robot, &relaxed_settings)?;
    let mut relaxed_solver = StepSolver::new(n, 0, relaxed_settings.max_pairs);

    let mut q: Vec<Real> = robot.left.rest.iter().chain(&robot.right.rest).copied().collect();
    let mut q_start = q.clone();
    let mut last_motion = vec![0.0; n];
    let mut window = vec![(0.0, 0.0); n];
    let mut st = [robot.left.chain.state(), robot.right.chain.state()];
    let mut pairs: Vec<ArmPair> = Vec::new();
    let mut trial_pairs: Vec<ArmPair> = Vec::new();
    let constrained = shapes.filter(|_| strict.max_pairs > 0);
    let mut q_trial = vec![0.0; n];
    let mut st_trial = [robot.left.chain.state(), robot.right.chain.state()];
    let mut out = Tracked {
        positions: Vec::with_capacity(targets.len() * n),
        steps: Vec::with_capacity(targets.len()),
        closed_form: 0,
        clarabel: 0,
    };
    let count = targets.len();
    for (k, target) in targets.iter().enumerate() {
        let Some(t) = target else {
            out.positions.extend_from_slice(&q);
            out.steps.push(StepRecord {
                time: times[k],
                status: StepStatus::Failed(FailReason::NoTarget),
                iterations: 0,
                relaxed: false,
                backtracked: false,
                tip_error: [Real::NAN; 2],
                tip_distance: Real::NAN,
                relative_rotation_error: Real::NAN,
                min_arm_distance: None,
                velocity_limited: false,
                micros: 0.0,
            });
            last_motion.fill(0.0);
            progress(k);
            continue;
        };
        let poses = [target_pose(&t[0]), target_pose(&t[1])];
        let elbows = Some([Vector3::from(t[0].elbow), Vector3::from(t[1].elbow)]);
        let dt = if k == 0 {
            Real::INFINITY
        } else {
            times[k] - times[k - 1]
        };
        for (i, jd) in joints.iter().enumerate() {
            // The approach to the first target has no clock: each of its iterations may move
            // a joint by APPROACH_STEP at most (a trust region, so that the linearised steps
            // walk there instead of jumping into the limits).
            let v = if k == 0 {
                APPROACH_STEP
            } else {
                jd.limits.velocity.map_or(Real::INFINITY, |v| v * dt)
            };
            let (mut lo, mut hi) = (-v, v);
            if v.is_finite() {
                let d = last_motion[i];
                if k == 1 {
                    (lo, hi) = (-2.0 / 3.0 * v, 2.0 / 3.0 * v);
                }
                if k == 2 {
                    (lo, hi) = (lo.max(3.0 * d - 2.0 * v), hi.min(3.0 * d + 2.0 * v));
                }
                if k >= 2 && k == count - 1 {
                    (lo, hi) = (lo.max((d - 2.0 * v) / 3.0), hi.min((d + 2.0 * v) / 3.0));
                }
            }
            window[i] = (lo, hi);
        }
        let step_s = StepSettings {
            dt: if dt.is_finite() { dt } else { 1.0 },
            ..strict
        };
        let relaxed_s = StepSettings {
            dt: step_s.dt,
            ..relaxed_settings
        };
        let budget = if k == 0 {
            settings.first_iterations
        } else {
            settings.iterations
        };
        q_start.copy_from_slice(&q);
        let clock = Instant::now();
        let mut status = StepStatus::Solved(StepPath::ClosedForm);
        let (mut iterations, mut relaxed, mut backtracked) = (0, false, false);
        for _ in 0..budget {
            if k == 0 {
                q_start.copy_from_slice(&q);
            }
            let (ql, qr) = q.split_at(nl);
            robot.left.chain.forward_with_jacobian(ql, &mut st[0])?;
            robot.right.chain.forward_with_jacobian(qr, &mut st[1])?;
            pairs.clear();
            if let Some(shapes) = constrained {
                shapes.arm_pairs(&st[0], &st[1], strict.influence_distance, &mut pairs);
                pairs.sort_unstable_by(|a, b| a.distance.total_cmp(&b.distance));
            }
            let input = StepInput {
                window: Some(&window),
                elbows,
                pairs: &pairs,
                ..StepInput::tips(&q_start, &q, [&st[0], &st[1]], [&poses[0], &poses[1]])
            };
            problem.fill(robot, &input, &step_s);
            status = solver.solve(&problem.qp);
            if matches!(status, StepStatus::Failed(_)) && !pairs.is_empty() && strict.restore_distance {
                // Pushing the arms back out to the safety distance may not fit this step's
                // bounds: only forbid them to get closer.
                problem.fill(
                    robot,
                    &input,
                    &StepSettings {
                        restore_distance: false,
                        ..step_s
                    },
                );
                status = solver.solve(&problem.qp);
            }
            let mut dq = solver.solution();
            if matches!(status, StepStatus::Failed(_)) && strict.hold_relative {
                relaxed_problem.fill(robot, &input, &relaxed_s);
                status = relaxed_solver.solve(&relaxed_problem.qp);
                dq = relaxed_solver.solution();
                relaxed = true;
            }
            iterations += 1;
            match status {
                StepStatus::Solved(StepPath::ClosedForm) => out.closed_form += 1,
                StepStatus::Solved(StepPath::Clarabel) => out.clarabel += 1,
                StepStatus::Failed(_) => break,
            }
            // The distance rows are first-order: a rotating face can bring its corner closer
            // than the witness point predicts. Check the step against parry's distance and
            // halve it until the arms stay at the safety distance (or no closer than they were).
            let mut alpha = 1.0;
            if let Some(shapes) = constrained {
                // Down to the safety distance (less a rounding slack); below it, no closer. With
                // no pair in range now, a long increment (the approach to the first target) may
                // still carry the arms into each other: it is checked too.
                let floor = match pairs.first() {
                    Some(closest) if closest.distance < strict.safety_distance => closest.distance,
                    _ => strict.safety_distance - DISTANCE_SLACK,
                };
                alpha = 0.0;
                let mut trial = 1.0;
                for _ in 0..BACKTRACKS {
                    for i in 0..n {
                        q_trial[i] = q[i] + trial * dq[i];
                    }
                    robot.left.chain.forward(&q_trial[..nl], &mut st_trial[0])?;
                    robot.right.chain.forward(&q_trial[nl..], &mut st_trial[1])?;
                    shapes.arm_pairs(
                        &st_trial[0],
                        &st_trial[1],
                        strict.influence_distance,
                        &mut trial_pairs,
                    );
                    let after = trial_pairs
                        .iter()
                        .map(|p| p.distance)
                        .fold(Real::INFINITY, Real::min);
                    if after >= floor {
                        alpha = trial;
                        break;
                    }
                    trial *= 0.5;
                }
                backtracked |= alpha < 1.0;
            }
            for (qi, d) in q.iter_mut().zip(dq.iter()) {
                *qi += alpha * d;
            }
            if alpha * dq.amax() < 1e-9 {
                break;
            }
        }
        let micros = clock.elapsed().as_secs_f64() * 1e6;
        let (ql, qr) = q.split_at(nl);
        robot.left.chain.forward(ql, &mut st[0])?;
        robot.right.chain.forward(qr, &mut st[1])?;
        let min_arm_distance = shapes.and_then(|s| {
            s.arm_pairs(&st[0], &st[1], Real::INFINITY, &mut pairs);
            pairs.iter().map(|p| p.distance).min_by(Real::total_cmp)
        });
        let mut velocity_limited = false;
        for i in 0..n {
            last_motion[i] = q[i] - q_start[i];
            let (lo, hi) = window[i];
            let edge = 1e-9 * (1.0 + hi.abs().max(lo.abs()).min(1.0));
            velocity_limited |= k > 0 && (last_motion[i] <= lo + edge || last_motion[i] >= hi - edge);
        }
        out.positions.extend_from_slice(&q);
        out.steps.push(StepRecord {
            time: times[k],
            status,
            iterations,
            relaxed,
            backtracked,
            tip_error: [0, 1].map(|a| (poses[a].translation.vector - st[a].tip_position()).norm()),
            tip_distance: (st[0].tip_position() - st[1].tip_position()).norm(),
            relative_rotation_error: {
                let want = poses[0].rotation.inverse() * poses[1].rotation;
                let have = st[0].tip_pose().rotation.inverse() * st[1].tip_pose().rotation;
                want.angle_to(&have)
            },
            min_arm_distance,
            velocity_limited,
            micros,
        });
        progress(k);
    }
    Ok(out)
}
