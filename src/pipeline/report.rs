//! `report.json` as typed structs, and the verdict: whether the written trajectory holds its
//! tolerances, and if not, which miss is worst and what could help.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::arms::{PerArm, Side};
use crate::correction::{CorrectionSettings, HumanReport};
use crate::ik::{TrackSettings, Tracked};
use crate::retarget::RetargetSettings;
use crate::robot::DualArm;
use crate::robot::{ChainState, CollisionModel};
use crate::skeleton::prep::PrepReport;
use crate::skeleton::{ArmJoint, Format, Recording, TrackingStats};
use crate::trajectory::check::TrajectoryCheck;
use crate::trajectory::param::{Slowed, Timed};
use crate::trajectory::JointTrajectory;
use crate::Real;

/// The largest relative rotation of the held box allowed between the two hands (rad).
pub const MAX_BOX_ROTATION: Real = 1e-3;
/// An arm–arm distance within this of the safety distance counts as held there (m).
const BLOCKED_SLACK: Real = 2e-3;
/// Slack on joint limits when checking the written positions (rad or m).
const LIMIT_SLACK: Real = 1e-9;

/// The whole `report.json` of `bimanual retarget`.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// The human side (paper Figs. 9–10 figures).
    pub human: HumanReport,
    /// The robot side, with its verdict.
    pub robot: RobotReport,
    /// Wall times.
    pub timing: TimingReport,
    /// What was read.
    pub inputs: InputsReport,
}

/// What was read from one recording.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InputReport {
    /// The file (bundled ones are named `bundled/...`).
    pub file: String,
    /// Its format.
    pub format: Format,
    /// Frames in the file.
    pub frames: usize,
    /// Frames kept (the longest stretch with all six arm joints).
    pub frames_kept: usize,
    /// Gaps filled by interpolation.
    pub filled_gaps: usize,
    /// Gaps too long to fill.
    pub long_gaps: usize,
    /// Repetitions it was cut into.
    pub repetitions: usize,
    /// Tracking fractions per arm joint.
    pub tracking: BTreeMap<&'static str, TrackingStats>,
}

impl InputReport {
    pub(crate) fn of(r: &Recording, prep: &PrepReport, repetitions: usize) -> Self {
        Self {
            file: r.source.display().to_string(),
            format: r.format,
            frames: r.len(),
            frames_kept: prep.frames_kept,
            filled_gaps: prep.filled_gaps,
            long_gaps: prep.long_gaps,
            repetitions,
            tracking: crate::arms::Skeleton::from_points(ArmJoint::of)
                .points()
                .map(|(_, _, j)| (j.name(), r.tracking(*j)))
                .collect(),
        }
    }
}

/// Link lengths and the wrist distance estimated from the recordings (medians).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EstimatedLengths {
    /// m.
    pub left_upper_arm: Option<Real>,
    /// m.
    pub left_forearm: Option<Real>,
    /// m.
    pub right_upper_arm: Option<Real>,
    /// m.
    pub right_forearm: Option<Real>,
    /// m.
    pub wrist_distance: Option<Real>,
}

/// The `inputs` section.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InputsReport {
    /// Per recording.
    pub inputs: Vec<InputReport>,
    /// Demonstrations (repetitions) learned from.
    pub demonstrations: usize,
    /// Estimated lengths.
    pub estimated_lengths: EstimatedLengths,
    /// The correction's settings.
    pub settings: CorrectionSettings,
}

/// Largest and root-mean-square value of a series.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ErrorStats {
    /// Largest distance between the tips (m).
    pub max: Real,
    /// Root mean square.
    pub rms: Real,
}

impl ErrorStats {
    fn of(v: &[Real]) -> Self {
        Self {
            max: v.iter().copied().fold(0.0, Real::max),
            rms: (v.iter().map(|x| x * x).sum::<Real>() / v.len().max(1) as Real).sqrt(),
        }
    }
}

/// The distance between the tips against the box width.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EeDistance {
    /// Box width (m).
    pub target: Real,
    /// Allowed deviation (the margin `h`, m).
    pub tolerance: Real,
    /// Smallest distance over the samples (m).
    pub min: Real,
    /// Largest (m).
    pub max: Real,
}

/// A failed step.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FailureReport {
    /// Its time (s).
    pub time: Real,
    /// Its status.
    pub status: String,
}

/// What a result missed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MissKind {
    /// A QP failed, or a sample had no target.
    SolverFailure,
    /// A tip ended a step farther from its target than the unreachable distance.
    Unreachable,
    /// The distance between the tips left the box width's band.
    BoxWidth,
    /// The box turned in the hands.
    BoxRotation,
    /// The relative-pose equality had to be relaxed to a cost on the clock.
    Relaxed,
    /// A written position is outside its joint's limits.
    JointLimit,
    /// A written velocity exceeds its joint's limit.
    VelocityLimit,
    /// The written trajectory (or its approach) fails the trajectory check: acceleration or
    /// jerk over a limit, not at rest at an end, a rate other than the one asked for, or stated
    /// velocities that are not the positions' derivatives.
    TrajectoryCheck,
    /// A link or the carried object came closer to an obstacle than the scene's margin.
    ObstacleClearance,
    /// A hand of the requested carry is beyond its arm's reach from its shoulder: the carry
    /// was refused before tracking, and nothing but the report is written.
    OutOfReach,
}

/// One way the result misses its tolerances.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Miss {
    /// What was missed.
    pub kind: MissKind,
    /// At how many samples (or joints × samples, for limits).
    pub count: usize,
    /// The worst value (m, rad, or the first failing time in s for solver failures).
    pub worst: Real,
    /// One line for a person.
    pub message: String,
    /// What could help.
    pub hint: String,
}

/// Whether the written trajectory holds its tolerances.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Verdict {
    /// No miss.
    pub ok: bool,
    /// The misses, the most serious first.
    pub misses: Vec<Miss>,
}

impl Verdict {
    /// The first (most serious) miss.
    pub fn worst(&self) -> Option<&Miss> {
        self.misses.first()
    }
}

/// The `robot` section.
#[derive(Debug, Clone, Serialize)]
pub struct RobotReport {
    /// Robot name (TOML).
    pub name: String,
    /// Its URDF.
    pub urdf: String,
    /// The robot as the job named it: `bundled:<name>` or the TOML's absolute path (what
    /// `bimanual view` loads).
    pub config: String,
    /// Samples of the trajectory.
    pub steps: usize,
    /// Steps whose last QP failed (or without a target).
    pub solver_failures: usize,
    /// Those steps.
    pub failures: Vec<FailureReport>,
    /// QPs solved in closed form.
    pub qp_closed_form: usize,
    /// QPs solved in closed form with an active set of bounds.
    pub qp_active_set: usize,
    /// QPs solved by Clarabel.
    pub qp_clarabel: usize,
    /// Steps where the relative-pose equality was relaxed (the approach included).
    pub qp_relaxed_relative: usize,
    /// Joint values outside their limits, over joints × samples of the written trajectory.
    pub joint_limit_violations: usize,
    /// Velocities over their limits, over joints × samples of the written trajectory.
    pub velocity_limit_violations: usize,
    /// Clock slow-down of `timing = auto` while tracking.
    pub slowdown: Real,
    /// The path tracked again with the step's motion damped, and whether it was written.
    pub damped_pass: super::DampedPass,
    /// Steps where the robot lagged at its velocity limits.
    pub lagging_steps: usize,
    /// Uniform stretch of the timing after the parameterisation along the path (1: none).
    pub time_scale: Real,
    /// The written trajectory's timing, and its check from the positions alone.
    pub trajectory: TrajectoryReport,
    /// Tip position errors per arm (m).
    pub ee_position_error: PerArm<ErrorStats>,
    /// Tip distance against the box width, when a box is carried.
    pub ee_distance: Option<EeDistance>,
    /// How far the box turned in the hands (rad), with palms facing.
    pub ee_relative_rotation_error_max: Option<Real>,
    /// With palms facing: samples where a palm axis stays more than [`YIELD_ANGLE`] from facing
    /// (the alignment gave way to the tips' positions and the box), and the worst angle (rad).
    pub facing_yielded: Option<FacingYield>,
    /// Smallest arm–arm distance (m), when both arms have collision shapes.
    pub min_arm_distance: Option<Real>,
    /// What the robot's collision shapes were made of (primitives, meshes' convex hulls,
    /// elements without a shape).
    pub collision_shapes: crate::robot::ShapeSummary,
    /// The safety distance kept, when the constraint is on.
    pub safety_distance: Option<Real>,
    /// Steps with a tip farther than the unreachable distance from its target.
    pub unreachable_steps: usize,
    /// `facing` or `free`.
    pub orientation: &'static str,
    /// The reach factor of the automatic scale.
    pub reach: Real,
    /// The placement and scale used.
    pub placement: RetargetSettings,
    /// How the placement and the palm axes were found (`None`: not searched).
    pub placement_search: Option<super::PlacementReport>,
    /// How much the written motion resembles the human's ([`super::Fidelity`]); `None` where
    /// there is no human (`bimanual generate`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fidelity: Option<super::Fidelity>,
    /// The tracker's settings.
    pub settings: TrackSettings,
    /// Whether the result holds its tolerances.
    pub verdict: Verdict,
}

/// A palm axis this far from facing (rad) counts as having given way.
pub const YIELD_ANGLE: Real = 0.05;

/// Where palms facing gave way.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FacingYield {
    /// Samples with either palm axis more than [`YIELD_ANGLE`] from facing.
    pub steps: usize,
    /// The largest angle between a palm axis and the line to the other hand (rad).
    pub worst_angle: Real,
}

/// How the written trajectory is timed, and what the trajectory check finds in it.
#[derive(Debug, Clone, Serialize)]
pub struct TrajectoryReport {
    /// Samples written.
    pub samples: usize,
    /// Its rate (Hz).
    pub rate: Real,
    /// The rate the path was tracked at (Hz): `rate`, or twice it where the grip between
    /// the postures tracked at `rate` did not hold at the written samples.
    pub tracking_rate: Real,
    /// Its duration (s), rests at the ends included.
    pub duration: Real,
    /// The demonstration's duration (s).
    pub demo_duration: Real,
    /// `duration / demo_duration`.
    pub duration_ratio: Real,
    /// Width of the jerk filter (s).
    pub filter_width: Real,
    /// Where the robot moves slower than the human, and what binds there (at most 20).
    pub slowed: Vec<Slowed>,
    /// The limit that made the trajectory slower than the human, at which joint, and how
    /// much time it cost ([`super::slower`]); `None` when it is not slower (ratio ≤ 1.01).
    pub slower: Option<super::slower::Slower>,
    /// Where the joint path was too rough to time within the limits in a writable number of
    /// samples: the duration that timing would need at least (s; the timing is abandoned once
    /// it is known to be too long). The trajectory is then written at
    /// the demonstration's clock, past the limits (a miss).
    pub too_long: Option<Real>,
    /// How many such intervals in all.
    pub slowed_count: usize,
    /// Peak differenced velocity, acceleration and jerk as fractions of their limits.
    pub peak_velocity: Real,
    /// See `peak_velocity`.
    pub peak_acceleration: Real,
    /// See `peak_velocity`.
    pub peak_jerk: Real,
    /// The joint of each peak: velocity, acceleration, jerk.
    pub peak_joints: [String; 3],
    /// The check of the written trajectory (as `bimanual check --trajectory` prints it),
    /// per-joint peaks and the first violations included.
    pub check: TrajectoryCheck,
    /// The approach from the rest posture (`approach.json`): duration and check.
    pub approach: ApproachReport,
    /// The tips of the written samples (the crate's FK of the file's positions, which are
    /// interpolated between the tracked postures).
    pub written: WrittenTips,
}

/// Both arms' forward kinematics at every sample of `t`, handed to `f` (samples whose FK
/// fails are skipped).
fn for_each_posture(robot: &DualArm, t: &JointTrajectory, mut f: impl FnMut(&ChainState, &ChainState)) {
    let nl = robot.left.chain.dof();
    let m = t.joint_names.len();
    let mut st = [robot.left.chain.state(), robot.right.chain.state()];
    for q in t.positions.chunks_exact(m) {
        if robot.left.chain.forward(&q[..nl], &mut st[0]).is_ok()
            && robot.right.chain.forward(&q[nl..], &mut st[1]).is_ok()
        {
            f(&st[0], &st[1]);
        }
    }
}

/// The smallest arm–arm distance over the samples of `t` (`None`: no pair has shapes).
pub(crate) fn min_arm_distance(
    robot: &DualArm,
    shapes: &CollisionModel,
    t: &JointTrajectory,
) -> Option<Real> {
    let mut best: Option<Real> = None;
    let mut poses = Vec::with_capacity(shapes.arm_bodies());
    // Each sample's search starts at the last one's nearest pair (the same distances).
    let mut nearest = None;
    for_each_posture(robot, t, |left, right| {
        if let Some(d) = shapes.arm_distance_from((left, right), &mut poses, &mut nearest) {
            best = Some(best.map_or(d, |b: Real| b.min(d)));
        }
    });
    best
}

/// What the tips do at the written samples.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WrittenTips {
    /// Smallest distance between the tips (m).
    pub tip_distance_min: Real,
    /// Largest distance between the tips (m).
    pub tip_distance_max: Real,
    /// Largest rotation of the right tip's frame relative to the left's since the first
    /// sample (rad): how far a held box would turn.
    pub relative_rotation_max: Real,
    /// Samples whose tip distance is outside the box width's band (0 without a box).
    pub outside_band: usize,
    /// Samples whose relative rotation exceeds [`MAX_BOX_ROTATION`] (0 unless palms face).
    pub over_rotation: usize,
}

impl WrittenTips {
    pub(crate) fn of(robot: &DualArm, t: &JointTrajectory, band: Option<(Real, Real)>, facing: bool) -> Self {
        let mut out = Self {
            tip_distance_min: Real::INFINITY,
            tip_distance_max: 0.0,
            relative_rotation_max: 0.0,
            outside_band: 0,
            over_rotation: 0,
        };
        let mut first = None;
        for_each_posture(robot, t, |left, right| {
            let d = (left.tip_position() - right.tip_position()).norm();
            out.tip_distance_min = out.tip_distance_min.min(d);
            out.tip_distance_max = out.tip_distance_max.max(d);
            if band.is_some_and(|(w, h)| d.is_nan() || (d - w).abs() > h) {
                out.outside_band += 1;
            }
            let rel = left.tip_pose().rotation.inverse() * right.tip_pose().rotation;
            let turn = first.get_or_insert(rel).angle_to(&rel);
            out.relative_rotation_max = out.relative_rotation_max.max(turn);
            if facing && (turn.is_nan() || turn > MAX_BOX_ROTATION) {
                out.over_rotation += 1;
            }
        });
        out
    }
}

/// The approach segment.
#[derive(Debug, Clone, Serialize)]
pub struct ApproachReport {
    /// Smallest arm–arm distance over its samples (m; negative: the arms collide), when both
    /// arms have collision shapes. The approach is a straight line in joint space, or, where
    /// the arms would collide on it, one arm's line after the other's (not planned further).
    pub min_arm_distance: Option<Real>,
    /// Samples of the approach written.
    pub samples: usize,
    /// Duration (s).
    pub duration: Real,
    /// Largest joint move (rad or m).
    pub largest_move: Real,
    /// Its check.
    pub check: TrajectoryCheck,
}

impl TrajectoryReport {
    fn new(f: &RobotFigures<'_>) -> Self {
        // The checks the parameterisation ran last on what it returned, with the rate asked.
        let approach = f.approach.check.clone();
        let check = f.timed.check.clone();
        let a = &f.approach.trajectory;
        let m = a.joint_names.len();
        let last = a.len() - 1;
        let largest_move = (0..m)
            .map(|j| (a.positions[last * m + j] - a.positions[j]).abs())
            .fold(0.0, Real::max);
        let peak_joint = |key: fn(&crate::trajectory::check::JointPeaks) -> Real| {
            check
                .joints
                .iter()
                .max_by(|x, y| key(x).total_cmp(&key(y)))
                .map(|p| p.joint.clone())
                .unwrap_or_default()
        };
        Self {
            samples: check.samples,
            rate: f.rate,
            tracking_rate: f.rate,
            duration: f.timed.duration,
            demo_duration: f.demo_duration,
            duration_ratio: f.timed.duration / f.demo_duration,
            filter_width: f.timed.filter_width,
            slowed: f.timed.slowed.iter().take(20).cloned().collect(),
            slower: super::slower::Slower::of(f.robot, f.timed, f.demo_duration),
            too_long: f.too_long,
            slowed_count: f.timed.slowed.len(),
            peak_velocity: check.peak_velocity,
            peak_acceleration: check.peak_acceleration,
            peak_jerk: check.peak_jerk,
            peak_joints: [
                peak_joint(|p| p.velocity),
                peak_joint(|p| p.acceleration),
                peak_joint(|p| p.jerk),
            ],
            approach: ApproachReport {
                min_arm_distance: f
                    .shapes
                    .and_then(|c| min_arm_distance(f.robot, c, &f.approach.trajectory)),
                samples: approach.samples,
                duration: f.approach.duration,
                largest_move,
                check: approach,
            },
            check,
            written: WrittenTips::of(
                f.robot,
                &f.timed.trajectory,
                f.retarget.box_width.map(|w| (w, f.margin)),
                f.retarget.facing,
            ),
        }
    }
}

/// What [`RobotReport::new`] is computed from.
pub(crate) struct RobotFigures<'a> {
    pub(crate) robot: &'a DualArm,
    pub(crate) source: &'a super::RobotSource,
    pub(crate) tracked: &'a Tracked,
    pub(crate) timed: &'a Timed,
    pub(crate) approach: &'a Timed,
    pub(crate) rate: Real,
    pub(crate) demo_duration: Real,
    pub(crate) fidelity: Option<super::Fidelity>,
    pub(crate) settings: &'a TrackSettings,
    pub(crate) retarget: &'a RetargetSettings,
    pub(crate) margin: Real,
    pub(crate) has_shapes: bool,
    pub(crate) shapes: Option<&'a CollisionModel>,
    /// What the robot's collision shapes were made of (whether used or not).
    pub(crate) collision: crate::robot::ShapeSummary,
    pub(crate) safety_distance: Real,
    pub(crate) slowdown: Real,
    pub(crate) damped: &'a super::DampedPass,
    pub(crate) placement: Option<super::PlacementReport>,
    /// Where the timing within the limits was too long to write: the duration it would need.
    pub(crate) too_long: Option<Real>,
}

/// Joint values of the trajectory outside their limits (joints × samples).
pub(crate) fn joint_limit_violations(robot: &DualArm, trajectory: &JointTrajectory) -> usize {
    let joints: Vec<_> = robot.joints().collect();
    let n = joints.len();
    (0..trajectory.len())
        .map(|k| {
            joints
                .iter()
                .enumerate()
                .filter(|(j, jd)| {
                    let v = trajectory.positions[k * n + j];
                    jd.limits.lower.is_some_and(|l| v < l - LIMIT_SLACK)
                        || jd.limits.upper.is_some_and(|u| v > u + LIMIT_SLACK)
                })
                .count()
        })
        .sum()
}

impl RobotReport {
    /// Whether the one miss is the grip between the tracked postures, at the written samples
    /// (the box's width outside its band or its rotation over the limit there): what tracking
    /// at a finer rate mends.
    pub(crate) fn only_written_grip_misses(&self) -> bool {
        let w = &self.trajectory.written;
        self.verdict.misses.len() == 1 && (w.outside_band > 0 || w.over_rotation > 0)
    }

    pub(crate) fn new(f: &RobotFigures<'_>) -> Self {
        let (robot, tracked, trajectory) = (f.robot, f.tracked, &f.timed.trajectory);
        let steps = &tracked.steps;
        let velocity_limits: Vec<Option<Real>> = robot.joints().map(|j| j.limits.velocity).collect();
        let dist = tracked.tip_distances();
        let failures: Vec<FailureReport> = tracked
            .failures()
            .map(|s| FailureReport {
                time: s.time,
                status: s.status.to_string(),
            })
            .collect();
        let facing = f.retarget.facing;
        let box_width = f.retarget.box_width;
        let unreachable = f.settings.unreachable_distance;
        let mut report = Self {
            name: robot.config.name.clone(),
            urdf: robot.model.path.display().to_string(),
            config: f.source.describe(),
            steps: tracked.steps.len(),
            solver_failures: failures.len(),
            failures,
            qp_closed_form: tracked.closed_form,
            qp_active_set: tracked.active_set,
            qp_clarabel: tracked.clarabel,
            qp_relaxed_relative: tracked.relaxed(),
            joint_limit_violations: joint_limit_violations(robot, trajectory),
            velocity_limit_violations: trajectory.velocity_violations(&velocity_limits).len(),
            slowdown: f.slowdown,
            damped_pass: f.damped.clone(),
            lagging_steps: tracked.lagging(unreachable),
            time_scale: f.timed.stretch,
            trajectory: TrajectoryReport::new(f),
            ee_position_error: PerArm::from_fn(|side| ErrorStats::of(&tracked.tip_errors(side))),
            ee_distance: box_width.map(|d| EeDistance {
                target: d,
                tolerance: f.margin,
                min: dist.iter().copied().fold(Real::INFINITY, Real::min),
                max: dist.iter().copied().fold(0.0, Real::max),
            }),
            ee_relative_rotation_error_max: facing.then(|| {
                steps
                    .iter()
                    .map(|s| s.relative_rotation_error)
                    .fold(0.0, Real::max)
            }),
            facing_yielded: facing.then(|| {
                let worst = |s: &crate::ik::StepRecord| s.align_error.left.max(s.align_error.right);
                FacingYield {
                    steps: steps.iter().filter(|s| worst(s) > YIELD_ANGLE).count(),
                    worst_angle: steps
                        .iter()
                        .map(worst)
                        .filter(|a| a.is_finite())
                        .fold(0.0, Real::max),
                }
            }),
            min_arm_distance: steps
                .iter()
                .filter_map(|s| s.min_arm_distance)
                .min_by(Real::total_cmp),
            collision_shapes: f.collision,
            safety_distance: (f.settings.step.max_pairs > 0 && f.has_shapes).then_some(f.safety_distance),
            unreachable_steps: tracked.unreachable(unreachable),
            orientation: if facing { "facing" } else { "free" },
            reach: f.retarget.reach,
            placement: *f.retarget,
            placement_search: f.placement.clone(),
            fidelity: f.fidelity.clone(),
            settings: *f.settings,
            verdict: Verdict {
                ok: true,
                misses: Vec::new(),
            },
        };
        report.verdict = verdict(&report, tracked, f.margin, unreachable);
        report
    }
}

/// The verdict on a robot report: every miss, the most serious first.
///
/// Relaxing the relative-pose equality during the approach to the first target (sample 0,
/// before the clock starts) is not a miss by itself: only where the tips end matters there,
/// and that is checked by the box-width and rotation criteria like every other sample.
fn verdict(r: &RobotReport, tracked: &Tracked, margin: Real, unreachable: Real) -> Verdict {
    let misses: Vec<Miss> = [
        solver_miss(r, tracked),
        unreachable_miss(r, tracked, unreachable),
        box_width_miss(r, tracked, margin),
        box_rotation_miss(r, tracked),
        relaxed_miss(tracked),
        limit_miss(
            MissKind::JointLimit,
            r.joint_limit_violations,
            "written joint values are outside their limits",
            r.trajectory.too_long,
        ),
        limit_miss(
            MissKind::VelocityLimit,
            r.velocity_limit_violations,
            "written velocities exceed their limits",
            r.trajectory.too_long,
        ),
        trajectory_miss(&r.trajectory),
        written_miss(r),
    ]
    .into_iter()
    .flatten()
    .collect();
    Verdict {
        ok: misses.is_empty(),
        misses,
    }
}

/// The box held at the tracked postures but not between them, at the written samples.
fn written_miss(r: &RobotReport) -> Option<Miss> {
    let w = &r.trajectory.written;
    if let Some(d) = r.ee_distance.as_ref().filter(|_| w.outside_band > 0) {
        return Some(Miss {
            kind: MissKind::BoxWidth,
            count: w.outside_band,
            worst: (w.tip_distance_min - d.target).abs().max((w.tip_distance_max - d.target).abs()),
            message: format!(
                "between the tracked postures the written hands are {:.4}–{:.4} m apart, outside {:.3} ± {:.3} m at {} samples",
                w.tip_distance_min, w.tip_distance_max, d.target, d.tolerance, w.outside_band
            ),
            hint: "a finer --rate tracks more postures and interpolates less between them".into(),
        });
    }
    (r.ee_relative_rotation_error_max.is_some() && w.over_rotation > 0).then(|| Miss {
        kind: MissKind::BoxRotation,
        count: w.over_rotation,
        worst: w.relative_rotation_max,
        message: format!(
            "between the tracked postures the written box turns by up to {:.4} rad (allowed {MAX_BOX_ROTATION} rad) at {} samples",
            w.relative_rotation_max, w.over_rotation
        ),
        hint: "a finer --rate tracks more postures and interpolates less between them".into(),
    })
}

fn trajectory_miss(t: &TrajectoryReport) -> Option<Miss> {
    let collides = t
        .approach
        .min_arm_distance
        .filter(|d| d.is_nan() || *d <= 0.0)
        .map(|d| format!("approach: the arms collide on the way from the rest posture (distance {d:.4} m)"));
    let too_long = t.too_long.map(|d| {
        format!(
            "the joint path is too rough to time within the limits: that timing would last {d:.0} s or more; written at the demonstration's clock instead, past the limits"
        )
    });
    let failures: Vec<String> = too_long
        .into_iter()
        .chain(t.check.failures.iter().map(|f| format!("trajectory: {f}")))
        .chain(t.approach.check.failures.iter().map(|f| format!("approach: {f}")))
        .chain(collides)
        .collect();
    if failures.is_empty() {
        return None;
    }
    let c = &t.check;
    Some(Miss {
        kind: MissKind::TrajectoryCheck,
        count: failures.len(),
        worst: c
            .peak_velocity
            .max(c.peak_acceleration)
            .max(c.peak_jerk)
            .max(c.stated_velocity_error),
        message: failures.join("; "),
        hint: "run `bimanual check --trajectory trajectory.json --robot X.toml` for every violation; acceleration and jerk limits come from the robot TOML's [limits] table".into(),
    })
}

fn solver_miss(r: &RobotReport, tracked: &Tracked) -> Option<Miss> {
    let first = tracked.failures().next()?;
    Some(Miss {
        kind: MissKind::SolverFailure,
        count: r.solver_failures,
        worst: first.time,
        message: format!(
            "{} of {} steps failed, the first at t = {:.3} s ({})",
            r.solver_failures, r.steps, first.time, first.status
        ),
        hint: "see robot.failures in report.json; a step without a target means the skeleton's shoulders coincide"
            .into(),
    })
}

fn unreachable_miss(r: &RobotReport, tracked: &Tracked, unreachable: Real) -> Option<Miss> {
    if r.unreachable_steps == 0 {
        return None;
    }
    let worst_step = tracked
        .steps
        .iter()
        .filter(|s| s.tip_error.left.max(s.tip_error.right).is_finite())
        .max_by(|a, b| {
            let (ea, eb) = (
                a.tip_error.left.max(a.tip_error.right),
                b.tip_error.left.max(b.tip_error.right),
            );
            ea.total_cmp(&eb)
        })?;
    let side = if worst_step.tip_error.left >= worst_step.tip_error.right {
        Side::Left
    } else {
        Side::Right
    };
    let worst = worst_step.tip_error[side];
    // Steps that miss while the arms are held at the safety distance: the constraint between
    // the arms, not the reach, is what stops them.
    let blocked = r.safety_distance.map_or(0, |safety| {
        tracked
            .steps
            .iter()
            .filter(|s| {
                s.tip_error.left.max(s.tip_error.right) > unreachable
                    && s.min_arm_distance.is_some_and(|d| d <= safety + BLOCKED_SLACK)
            })
            .count()
    });
    let mut message = format!(
        "{} of {} steps leave a tip more than {unreachable:.3} m from its target; worst {worst:.3} m ({} tip, t = {:.3} s)",
        r.unreachable_steps,
        r.steps,
        side.name(),
        worst_step.time
    );
    let hint = if 2 * blocked >= r.unreachable_steps {
        message.push_str(&format!(
            "; at {blocked} of them the arms are held at the {:.3} m safety distance: the human's hands come closer than the robot's arms may",
            r.safety_distance.unwrap_or(0.0)
        ));
        "a smaller --safety-distance lets the arms come closer (or --max-pairs 0 turns the constraint off)"
            .to_string()
    } else {
        let hint =
            "the targets are out of the arms' reach: try [retarget] scale/offset/reach in the robot TOML";
        let inferred = r
            .placement_search
            .as_ref()
            .filter(|p| p.tool_axis_inferred)
            .map(|p| other_axes_hint(&p.tool_axis))
            .unwrap_or_default();
        if r.orientation == "facing" {
            format!("{hint}{inferred}, or --orientation free")
        } else {
            hint.into()
        }
    };
    Some(Miss {
        kind: MissKind::Unreachable,
        count: r.unreachable_steps,
        worst,
        message,
        hint,
    })
}

/// The unreachable miss's words on palm axes the search inferred (`axes`): those are only
/// the pairs that face at rest with neither wrist turned by more than 90°, and another side of
/// the hands, given in the TOML, may reach where they cannot (Romeo: its hands' edges, one
/// wrist turned by π, reach three recordings its palms miss).
fn other_axes_hint(axes: &PerArm<[Real; 3]>) -> String {
    // `+ 0.0` writes a negative zero as 0.
    let axis = |a: [Real; 3]| format!("[{}, {}, {}]", a[0] + 0.0, a[1] + 0.0, a[2] + 0.0);
    format!(
        ", other palm axes ([left]/[right] tool_axis; the inferred ones, {} / {}, face at rest)",
        axis(axes.left),
        axis(axes.right)
    )
}

/// `report.json` of a carry refused before tracking ([`super::PipelineError::OutOfReach`]):
/// the robot, what failed and the verdict with its one miss; no trajectory is written.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RefusalReport {
    /// Always true: nothing was tracked.
    pub refused: bool,
    /// The robot and the verdict.
    pub robot: RefusedRobot,
}

/// See [`RefusalReport`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RefusedRobot {
    /// The robot's name (TOML).
    pub name: String,
    /// The arm whose hand is out of reach (`left` or `right`).
    pub arm: String,
    /// The sample where a hand is farthest beyond its reach (s from the start).
    pub time: Real,
    /// The hand's distance from its shoulder point there (m).
    pub distance: Real,
    /// The arm's reach (m).
    pub reach: Real,
    /// Not ok, with one `out_of_reach` miss.
    pub verdict: Verdict,
}

impl RefusalReport {
    /// The refusal of `e`, where it is one ([`super::PipelineError::OutOfReach`]).
    pub fn of(e: &super::PipelineError) -> Option<Self> {
        let super::PipelineError::OutOfReach {
            robot,
            time,
            arm,
            distance,
            reach,
        } = e
        else {
            return None;
        };
        Some(Self {
            refused: true,
            robot: RefusedRobot {
                name: robot.clone(),
                arm: (*arm).to_string(),
                time: *time,
                distance: *distance,
                reach: *reach,
                verdict: Verdict {
                    ok: false,
                    misses: vec![Miss {
                        kind: MissKind::OutOfReach,
                        count: 1,
                        worst: distance - reach,
                        message: e.to_string(),
                        hint: "give a start and goal nearer the robot's shoulders (its root frame), or check them first with --check-only".into(),
                    }],
                },
            },
        })
    }
}

/// The hints of a generated carry's misses (`bimanual generate`): what a user changes there is
/// the request, not a placement.
pub(crate) fn hints_for_generated(verdict: &mut Verdict) {
    for m in &mut verdict.misses {
        match m.kind {
            MissKind::Unreachable if !m.hint.contains("--safety-distance") => {
                m.hint = "the carry leaves the arms' reach: give a start and goal nearer the robot's shoulders, a longer --duration, or --orientation free".into();
            }
            MissKind::BoxWidth => {
                m.hint = "the box cannot be held along this carry: give a start and goal nearer the robot's shoulders".into();
            }
            _ => {}
        }
    }
}

fn box_width_miss(r: &RobotReport, tracked: &Tracked, margin: Real) -> Option<Miss> {
    let d = r.ee_distance.as_ref()?;
    let off: Vec<Real> = tracked
        .steps
        .iter()
        .map(|s| (s.tip_distance - d.target).abs())
        .filter(|e| e.is_nan() || *e > margin)
        .collect();
    if off.is_empty() {
        return None;
    }
    Some(Miss {
        kind: MissKind::BoxWidth,
        count: off.len(),
        worst: off.iter().copied().fold(0.0, Real::max),
        message: format!(
            "the hands are {:.4}–{:.4} m apart, outside {:.3} ± {margin:.3} m at {} samples",
            d.min,
            d.max,
            d.target,
            off.len()
        ),
        hint: "the box cannot be held at this placement: try [retarget] scale/offset in the robot TOML"
            .into(),
    })
}

fn box_rotation_miss(r: &RobotReport, tracked: &Tracked) -> Option<Miss> {
    let rot = r.ee_relative_rotation_error_max?;
    let count = tracked
        .steps
        .iter()
        .filter(|s| s.relative_rotation_error.is_nan() || s.relative_rotation_error > MAX_BOX_ROTATION)
        .count();
    (count > 0).then(|| Miss {
        kind: MissKind::BoxRotation,
        count,
        worst: rot,
        message: format!(
            "the box turns in the hands by up to {rot:.4} rad (allowed {MAX_BOX_ROTATION} rad) at {count} samples"
        ),
        hint: "palms facing is beyond the wrists here: give tool_axis in the robot TOML, or --orientation free".into(),
    })
}

fn relaxed_miss(tracked: &Tracked) -> Option<Miss> {
    let relaxed = tracked.steps.iter().skip(1).filter(|s| s.relaxed).count();
    (relaxed > 0).then(|| Miss {
        kind: MissKind::Relaxed,
        count: relaxed,
        worst: relaxed as Real,
        message: format!("the box's relative pose was relaxed to a cost at {relaxed} steps"),
        hint: "the box cannot be held within the joints' limits at those steps: try another placement".into(),
    })
}

/// Written values past the joints' limits: a bug where the timing kept them within (it
/// should), the expected consequence where the path was too rough to time within them and
/// was written at the demonstration's clock instead (`too_long`, its own miss).
fn limit_miss(kind: MissKind, count: usize, what: &str, too_long: Option<Real>) -> Option<Miss> {
    (count > 0).then(|| Miss {
        kind,
        count,
        worst: count as Real,
        message: match too_long {
            Some(_) => format!("{count} {what}: the path is written at the demonstration's clock, past the limits"),
            None => format!("{count} {what}"),
        },
        hint: match too_long {
            Some(_) => "the joint path is too rough to time within the limits (see the trajectory_check miss); where the targets are out of reach, a placement that reaches them mends it".into(),
            None => "this is a bug: please report it with the robot and the recording".into(),
        },
    })
}

/// Wall times of the job.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TimingReport {
    /// The whole job, files not included (s).
    pub total_s: Real,
    /// Wall time of each stage (s), in the order they run.
    pub stages: StageTimes,
    /// Median wall time of one time step (FK, pair search, up to `iterations` QPs, distance
    /// checks; µs), the approach excluded.
    pub ik_step_us_median: Real,
}

/// Wall time of each stage of a job (s).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct StageTimes {
    /// Reading the robot and the recordings, and the human side (correction).
    pub human_s: Real,
    /// The robot's arm geometry (shoulder points, sampled reach) and collision shapes.
    pub robot_s: Real,
    /// The placement search (0 without one), less its check as run of the chosen placement:
    /// that is the tracking run's first pass, counted in `tracking_s`. For `generate`: the
    /// rollout, the detour and the palm axes' tracking, the first pass with it, and the damped
    /// pass where it ran alongside the first on a spare core.
    pub placement_s: Real,
    /// Tracking, with every clock slowdown tried (the first pass too where the search made it;
    /// where a core is spare, two clocks at a time, and the damped pass beside a first pass
    /// tracked here) and the damped passes.
    pub tracking_s: Real,
    /// Timing, the grip at the written samples and the approach.
    pub timing_s: Real,
    /// Fidelity figures and the report's checks of the written trajectory.
    pub report_s: Real,
}

impl TimingReport {
    pub(crate) fn new(tracked: &Tracked, total_s: Real, stages: StageTimes) -> Self {
        let mut micros: Vec<Real> = tracked.steps.iter().skip(1).map(|s| s.micros).collect();
        micros.sort_by(Real::total_cmp);
        Self {
            total_s,
            stages,
            ik_step_us_median: micros.get(micros.len() / 2).copied().unwrap_or(0.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_reach_hint_names_the_inferred_palm_axes_without_negative_zeros() {
        // Romeo's inferred pair as the search writes it (its right axis mirrored: −0 entries).
        let axes = PerArm {
            left: [0.0, 0.0, 1.0],
            right: [-0.0, -0.0, -1.0],
        };
        let hint = other_axes_hint(&axes);
        assert!(hint.contains("tool_axis"), "{hint}");
        assert!(hint.contains("[0, 0, 1] / [0, 0, -1]"), "{hint}");
        assert!(!hint.contains("-0,"), "{hint}");
    }

    #[test]
    fn a_limit_excess_is_a_bug_unless_the_path_was_written_at_the_demonstrations_clock() {
        // The bundled pair's miss wrote this until its timing's deep brakes were mended (the
        // timing, too long, left the trajectory at the demonstration's clock): the excess is
        // then expected, not a bug.
        let past = limit_miss(
            MissKind::VelocityLimit,
            2,
            "written velocities exceed their limits",
            Some(3e5),
        )
        .unwrap();
        assert!(past.message.contains("past the limits"), "{}", past.message);
        assert!(!past.hint.contains("bug"), "{}", past.hint);
        let bug = limit_miss(
            MissKind::VelocityLimit,
            2,
            "written velocities exceed their limits",
            None,
        )
        .unwrap();
        assert!(bug.hint.contains("bug"), "{}", bug.hint);
        assert!(limit_miss(MissKind::JointLimit, 0, "positions", None).is_none());
    }
}
