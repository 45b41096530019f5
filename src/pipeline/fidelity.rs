//! Fidelity: how much the robot's motion resembles the human's, beside the tolerances.
//!
//! Every figure compares the robot with the corrected human at the same demonstration time,
//! each relative to the midpoint of its own shoulders and divided by its own arm length (the
//! human's upper arm + forearm; the robot's reach, [`RobotArmGeometry::length`]); the `_m`
//! figures are the same in metres. The human's points are taken in their body frame
//! ([`crate::retarget::body_frame`]), the robot's in its root frame (x forward, z up).
//!
//! - `height_error`: mean |robot − human| of the hands' midpoint height above the shoulders'
//!   midpoint;
//! - `reach_error`: mean |robot − human| of the distance hands' midpoint – shoulders' midpoint;
//! - `travel_ratio`: the largest distance of the hands' midpoint from where it started, robot
//!   over human;
//! - `elbow_angle_error_deg`: mean angle between the robot's and the human's shoulder → elbow
//!   directions (where the robot's elbow link moves with its arm);
//! - `duration_ratio`: the written trajectory's duration over the demonstration's;
//! - `reversals`: how often the motion turns back ([`Reversals`]): the written joints, and
//!   like for like the arms' directions of the robot (at the written samples) and of the
//!   human (at the corrected samples).
//!
//! [`Fidelity::of_written`] computes them at every sample of the written trajectory (the
//! crate's FK of its positions), the means over the demonstration's time (each sample weighs
//! the demonstration time it stands for: where the timing slows a stretch down, its samples
//! are denser, not heavier); [`step_series`] per tracked step, for `tracking.csv`.

use serde::{Deserialize, Serialize};

use crate::arms::{PerArm, Side, Skeleton};
use crate::dmp::Trajectory;
use crate::retarget::{body_frame, human_arm_length, robot_body, RobotArmGeometry};
use crate::robot::{ChainState, DualArm, LinkAnchor};
use crate::{Real, Vector3};

/// Height or reach error above which a warning is given (arm lengths).
pub const FIDELITY_WARN_ERROR: Real = 0.2;
/// The travel ratio outside which a warning is given.
pub const FIDELITY_WARN_TRAVEL: (Real, Real) = (0.6, 1.6);

/// The hysteresis of [`Reversals`]: a value has turned back once it has come back by this much
/// from its last extreme (rad; for a unit direction's component, about the angle turned).
pub const REVERSAL_HYSTERESIS: Real = 0.02;

/// `report.json` → `robot.fidelity.reversals`: how often the motion turns back, counted with
/// a hysteresis of [`REVERSAL_HYSTERESIS`] per series. A wobble the tips do not show (motion
/// in an arm's redundant directions) shows in the joints; a like-for-like comparison with the
/// human, whose joints are not recorded, is in the arms' directions: the upper arm's
/// (shoulder → elbow) and the forearm's (elbow → hand, the robot's tip) unit vectors, each
/// component a series (12: `left_upper_arm_x` … `right_forearm_z`), in the body frame (the
/// human's, [`crate::retarget::body_frame`]; the robot's root frame).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Reversals {
    /// The hysteresis ([`REVERSAL_HYSTERESIS`]).
    pub hysteresis: Real,
    /// The written trajectory's joints.
    pub joints: ReversalCount,
    /// The robot's arms' directions at the written samples; `None` where an arm has no
    /// moving elbow link.
    pub robot_arms: Option<ReversalCount>,
    /// The human's arms' directions at the corrected samples (`skeleton_corrected.csv`).
    pub human_arms: ReversalCount,
}

/// Reversals over a set of series.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ReversalCount {
    /// Series counted.
    pub series: usize,
    /// Reversals over all of them.
    pub total: usize,
    /// Reversals of the series that reverses most, and its name (the first of equals).
    pub worst: usize,
    pub worst_series: String,
}

impl ReversalCount {
    fn of<'n>(names: impl IntoIterator<Item = &'n str>, counters: &[Reverser]) -> Self {
        let mut out = Self {
            series: counters.len(),
            total: 0,
            worst: 0,
            worst_series: String::new(),
        };
        for (name, c) in names.into_iter().zip(counters) {
            out.total += c.count;
            if c.count > out.worst || out.worst_series.is_empty() {
                out.worst = c.count;
                out.worst_series = name.to_owned();
            }
        }
        out
    }
}

/// Counts the reversals of one series, a value at a time: the direction is set once the
/// value has moved by more than the hysteresis from its first, and a reversal counts once it
/// has come back by more than that from the last extreme. (A state machine of a few lines;
/// no crate counts this.)
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Reverser {
    extreme: Option<Real>,
    direction: i8,
    count: usize,
}

impl Reverser {
    /// The next value (a NaN is skipped).
    pub(crate) fn push(&mut self, v: Real) {
        let h = REVERSAL_HYSTERESIS;
        if v.is_nan() {
            return;
        }
        let Some(e) = self.extreme else {
            self.extreme = Some(v);
            return;
        };
        match self.direction {
            0 if (v - e).abs() > h => (self.direction, self.extreme) = (if v > e { 1 } else { -1 }, Some(v)),
            1 if v > e => self.extreme = Some(v),
            -1 if v < e => self.extreme = Some(v),
            1 if e - v > h => (self.count, self.direction, self.extreme) = (self.count + 1, -1, Some(v)),
            -1 if v - e > h => (self.count, self.direction, self.extreme) = (self.count + 1, 1, Some(v)),
            _ => {}
        }
    }
}

/// Each joint's counter over `positions` (`rows × joints`, row-major).
fn joint_counters(positions: &[Real], joints: usize) -> Vec<Reverser> {
    let mut counters = vec![Reverser::default(); joints];
    for row in positions.chunks_exact(joints.max(1)) {
        for (c, &v) in counters.iter_mut().zip(row) {
            c.push(v);
        }
    }
    counters
}

/// Reversals over all joints of `positions` (`rows × joints`, row-major).
pub(crate) fn joint_reversals(positions: &[Real], joints: usize) -> usize {
    joint_counters(positions, joints).iter().map(|c| c.count).sum()
}

/// The names of the arms' direction series, in the order [`push_arms`] feeds them.
fn arm_series_names() -> Vec<String> {
    let mut names = Vec::with_capacity(12);
    for side in Side::BOTH {
        for part in ["upper_arm", "forearm"] {
            for axis in ["x", "y", "z"] {
                names.push(format!("{}_{part}_{axis}", side.name()));
            }
        }
    }
    names
}

/// Feeds a pose's arm directions into the 12 counters; false (nothing fed) where an arm has
/// no direction.
fn push_arms(pose: &Pose, counters: &mut [Reverser; 12]) -> bool {
    let dirs = Side::BOTH.map(|side| pose.upper[side].zip(pose.fore[side]));
    let [Some(l), Some(r)] = dirs else {
        return false;
    };
    for (k, v) in [l.0, l.1, r.0, r.1].iter().enumerate() {
        for axis in 0..3 {
            counters[3 * k + axis].push(v[axis]);
        }
    }
    true
}

/// `report.json` → `robot.fidelity`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fidelity {
    /// Samples compared (the written trajectory's).
    pub samples: usize,
    /// Mean |robot − human| hands' height above the shoulders (arm lengths).
    pub height_error: Real,
    /// Mean |robot − human| hands' distance from the shoulders (arm lengths).
    pub reach_error: Real,
    /// Largest travel of the hands' midpoint from its start, robot / human (in arm lengths).
    pub travel_ratio: Real,
    /// Mean angle between the upper arms' directions (degrees); `None` where an arm has no
    /// moving elbow link.
    pub elbow_angle_error_deg: Option<Real>,
    /// Duration of the written trajectory over the demonstration's.
    pub duration_ratio: Real,
    /// How often the motion turns back, robot and human ([`Reversals`]).
    pub reversals: Reversals,
    /// `height_error` in metres.
    pub height_error_m: Real,
    /// `reach_error` in metres.
    pub reach_error_m: Real,
    /// `travel_ratio` in metres.
    pub travel_ratio_m: Real,
    /// The robot's arm length (its reach, m).
    pub robot_arm_length: Real,
    /// The human's arm length (upper arm + forearm, m).
    pub human_arm_length: Real,
    /// Warnings (height or reach error above 0.2, travel ratio outside [0.6, 1.6]).
    pub warnings: Vec<String>,
}

/// One side of the comparison at one instant: the hands' midpoint relative to the
/// shoulders' midpoint (m, body or root frame), the upper arms' and the forearms' unit
/// directions.
#[derive(Debug, Clone, Copy)]
pub(super) struct Pose {
    pub(super) hands: Vector3,
    upper: PerArm<Option<Vector3>>,
    fore: PerArm<Option<Vector3>>,
}

/// The human's [`Pose`] at every sample of the corrected paths (`None`: no body frame).
pub(super) fn human_poses(paths: &Skeleton<Trajectory>) -> Vec<Option<Pose>> {
    let n = paths.points().map(|(_, _, t)| t.len()).min().unwrap_or(0);
    let v = |p: &[Real]| Vector3::new(p[0], p[1], p[2]);
    (0..n)
        .map(|k| {
            let (rot, mid) = body_frame(paths.left.shoulder.position(k), paths.right.shoulder.position(k))?;
            let to_body = rot.transpose();
            let hands = (v(paths.left.wrist.position(k)) + v(paths.right.wrist.position(k))) * 0.5;
            Some(Pose {
                hands: to_body * (hands - mid),
                upper: PerArm::from_fn(|side| {
                    let a = &paths[side];
                    (to_body * (v(a.elbow.position(k)) - v(a.shoulder.position(k)))).try_normalize(1e-9)
                }),
                fore: PerArm::from_fn(|side| {
                    let a = &paths[side];
                    (to_body * (v(a.wrist.position(k)) - v(a.elbow.position(k)))).try_normalize(1e-9)
                }),
            })
        })
        .collect()
}

/// The robot's forward kinematics for the figures: both chains' workspaces and elbow anchors.
struct RobotFk<'a> {
    robot: &'a DualArm,
    states: PerArm<ChainState>,
    elbows: PerArm<Option<LinkAnchor>>,
    shoulders: PerArm<Vector3>,
    mid: Vector3,
}

impl<'a> RobotFk<'a> {
    fn new(robot: &'a DualArm, geometry: &PerArm<RobotArmGeometry>) -> Self {
        Self {
            robot,
            states: PerArm::from_fn(|side| robot.arm(side).chain.state()),
            elbows: PerArm::from_fn(|side| {
                robot
                    .anchor(side, robot.elbow_link(side))
                    .ok()
                    .flatten()
                    .filter(|a| a.segment.is_some())
            }),
            shoulders: PerArm::from_fn(|side| geometry[side].shoulder),
            mid: robot_body(geometry).0,
        }
    }

    /// The robot's [`Pose`] at the joint values `q` (left arm then right), `None` if FK fails.
    fn pose(&mut self, q: &[Real]) -> Option<Pose> {
        let nl = self.robot.left.chain.dof();
        let (ql, qr) = q.split_at(nl);
        self.robot.left.chain.forward(ql, &mut self.states.left).ok()?;
        self.robot.right.chain.forward(qr, &mut self.states.right).ok()?;
        let hands = (self.states.left.tip_position() + self.states.right.tip_position()) * 0.5;
        let elbows = PerArm::from_fn(|side| {
            let a = self.elbows[side]?;
            Some(
                (self.states[side].segment_pose(a.segment?) * a.offset)
                    .translation
                    .vector,
            )
        });
        Some(Pose {
            hands: hands - self.mid,
            upper: PerArm::from_fn(|side| (elbows[side]? - self.shoulders[side]).try_normalize(1e-9)),
            fore: PerArm::from_fn(|side| {
                (self.states[side].tip_position() - elbows[side]?).try_normalize(1e-9)
            }),
        })
    }
}

/// The human's pose at demonstration time `t`: linear between the samples of `times`.
fn human_at(poses: &[Option<Pose>], times: &[Real], t: Real) -> Option<Pose> {
    let n = poses.len().min(times.len());
    if n == 0 {
        return None;
    }
    let k = times[..n].partition_point(|&x| x <= t).clamp(1, n) - 1;
    let (a, b) = (poses[k]?, poses[(k + 1).min(n - 1)]?);
    let span = times[(k + 1).min(n - 1)] - times[k];
    let w = if span > 0.0 {
        ((t - times[k]) / span).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let direction = |x: Option<Vector3>, y: Option<Vector3>| (x? * (1.0 - w) + y? * w).try_normalize(1e-9);
    Some(Pose {
        hands: a.hands * (1.0 - w) + b.hands * w,
        upper: PerArm::from_fn(|side| direction(a.upper[side], b.upper[side])),
        fore: PerArm::from_fn(|side| direction(a.fore[side], b.fore[side])),
    })
}

/// Running sums of the figures.
#[derive(Default)]
struct Sums {
    samples: usize,
    height: [Real; 2],
    reach: [Real; 2],
    travel_robot: [Real; 2],
    travel_human: [Real; 2],
    angle: Real,
    /// The weight of the samples with an elbow angle, and of all.
    angles: Real,
    weight: Real,
    first: Option<(Vector3, Vector3)>,
}

impl Sums {
    /// Adds a pair of poses with weight `w` (the demonstration time the sample stands for);
    /// `lengths` = (robot, human) arm lengths.
    fn add(&mut self, robot: &Pose, human: &Pose, lengths: (Real, Real), w: Real) {
        let (first_r, first_h) = *self.first.get_or_insert((robot.hands, human.hands));
        for (i, (lr, lh)) in [(lengths.0, lengths.1), (1.0, 1.0)].into_iter().enumerate() {
            let (r, h) = (robot.hands / lr, human.hands / lh);
            self.height[i] += w * (r.z - h.z).abs();
            self.reach[i] += w * (r.norm() - h.norm()).abs();
            self.travel_robot[i] = self.travel_robot[i].max(((robot.hands - first_r) / lr).norm());
            self.travel_human[i] = self.travel_human[i].max(((human.hands - first_h) / lh).norm());
        }
        for side in Side::BOTH {
            if let (Some(r), Some(h)) = (robot.upper[side], human.upper[side]) {
                self.angle += w * r.dot(&h).clamp(-1.0, 1.0).acos();
                self.angles += w;
            }
        }
        self.weight += w;
        self.samples += 1;
    }
}

/// The ratio `a / b`, infinite where only `b` is zero and 1 where both are.
fn ratio(a: Real, b: Real) -> Real {
    if b > 1e-12 {
        a / b
    } else if a > 1e-12 {
        Real::INFINITY
    } else {
        1.0
    }
}

/// What the figures are computed from.
pub(crate) struct FidelityInput<'a> {
    pub(crate) robot: &'a DualArm,
    pub(crate) geometry: &'a PerArm<RobotArmGeometry>,
    /// The corrected human paths, at the tracking's samples.
    pub(crate) paths: &'a Skeleton<Trajectory>,
    /// The corrected human paths at their own samples (`skeleton_corrected.csv`): the
    /// human's reversals are counted there.
    pub(crate) corrected: &'a Skeleton<Trajectory>,
    /// Joint values, `rows × joints`.
    pub(crate) positions: &'a [Real],
    /// The demonstration time of each row.
    pub(crate) demo_times: &'a [Real],
    pub(crate) duration_ratio: Real,
}

impl Fidelity {
    /// The figures over the rows of `input` (module docs).
    pub(crate) fn of_written(input: &FidelityInput<'_>) -> Self {
        let human = human_poses(input.paths);
        let times = &input.paths.left.shoulder.times;
        let m = input.robot.joints().count();
        let mut fk = RobotFk::new(input.robot, input.geometry);
        let robot_length = robot_body(input.geometry).1;
        let human_length = if human.is_empty() {
            1.0
        } else {
            human_arm_length(input.paths, 0)
        };
        let mut sums = Sums::default();
        let (mut robot_arms, mut robot_arms_fed) = ([Reverser::default(); 12], true);
        // Each written sample weighs the demonstration time it stands for (half the spans to
        // its neighbours): a stretch the timing slows down has more samples, not more weight,
        // so that the figures are the motion's, not its timing's.
        let dt = input.demo_times;
        let weight = |k: usize| {
            let before = k.checked_sub(1).map_or(dt[k], |p| dt[p]);
            let after = dt.get(k + 1).copied().unwrap_or(dt[k]);
            (0.5 * (after - before)).max(0.0)
        };
        // (A single sample, or no demonstration time between the first and the last: each
        // sample weighs the same.)
        let uniform = !(dt.len() >= 2 && dt[dt.len() - 1] - dt[0] > 0.0);
        for (k, (q, &t)) in input.positions.chunks_exact(m.max(1)).zip(dt).enumerate() {
            let r = fk.pose(q);
            robot_arms_fed &= r.is_some_and(|r| push_arms(&r, &mut robot_arms));
            if let (Some(r), Some(h)) = (r, human_at(&human, times, t)) {
                let w = if uniform { 1.0 } else { weight(k) };
                sums.add(&r, &h, (robot_length, human_length), w);
            }
        }
        let mut human_arms = [Reverser::default(); 12];
        for pose in human_poses(input.corrected).iter().flatten() {
            push_arms(pose, &mut human_arms);
        }
        let names = arm_series_names();
        let reversals = Reversals {
            hysteresis: REVERSAL_HYSTERESIS,
            joints: ReversalCount::of(
                input.robot.joints().map(|j| j.name.as_str()),
                &joint_counters(input.positions, m),
            ),
            robot_arms: robot_arms_fed
                .then(|| ReversalCount::of(names.iter().map(String::as_str), &robot_arms)),
            human_arms: ReversalCount::of(names.iter().map(String::as_str), &human_arms),
        };
        let n = if sums.weight > 0.0 { sums.weight } else { 1.0 };
        let mut out = Self {
            samples: sums.samples,
            height_error: sums.height[0] / n,
            reach_error: sums.reach[0] / n,
            travel_ratio: ratio(sums.travel_robot[0], sums.travel_human[0]),
            elbow_angle_error_deg: (sums.angles > 0.0).then(|| (sums.angle / sums.angles).to_degrees()),
            duration_ratio: input.duration_ratio,
            reversals,
            height_error_m: sums.height[1] / n,
            reach_error_m: sums.reach[1] / n,
            travel_ratio_m: ratio(sums.travel_robot[1], sums.travel_human[1]),
            robot_arm_length: robot_length,
            human_arm_length: human_length,
            warnings: Vec::new(),
        };
        out.warnings = out.warn();
        out
    }

    /// The warnings of the figures (module docs).
    fn warn(&self) -> Vec<String> {
        let mut w = Vec::new();
        for (name, v) in [("height", self.height_error), ("reach", self.reach_error)] {
            if v.is_nan() || v > FIDELITY_WARN_ERROR {
                w.push(format!(
                    "the hands' {name} relative to the shoulders differs from the human's by {v:.2} arm lengths on average (more than {FIDELITY_WARN_ERROR})"
                ));
            }
        }
        let (lo, hi) = FIDELITY_WARN_TRAVEL;
        if !(lo..=hi).contains(&self.travel_ratio) {
            w.push(format!(
                "the hands travel {:.2}× as far as the human's (in arm lengths; outside [{lo}, {hi}])",
                self.travel_ratio
            ));
        }
        w
    }
}

/// Per tracked step, for `tracking.csv`: the hands' height above and distance from the
/// shoulders' midpoint, robot and human, in arm lengths (`None` where there is no body frame
/// or FK fails).
pub(crate) fn step_series(
    robot: &DualArm,
    geometry: &PerArm<RobotArmGeometry>,
    paths: &Skeleton<Trajectory>,
    positions: &[Real],
) -> Vec<Option<[Real; 4]>> {
    let human = human_poses(paths);
    let m = robot.joints().count();
    let mut fk = RobotFk::new(robot, geometry);
    let robot_length = robot_body(geometry).1;
    positions
        .chunks_exact(m.max(1))
        .enumerate()
        .map(|(k, q)| {
            let h = human.get(k).copied().flatten()?;
            let r = fk.pose(q)?;
            let hl = human_arm_length(paths, k);
            let (r, h) = (r.hands / robot_length, h.hands / hl);
            Some([r.z, h.z, r.norm(), h.norm()])
        })
        .collect()
}
