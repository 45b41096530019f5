//! Retargeting: corrected human arm paths (camera frame) to robot-frame targets for both tips
//! and elbows ([`crate::ik::ArmTarget`]), which [`crate::ik::track`] follows.
//!
//! Per sample:
//! 1. a body frame from the skeleton: origin between the shoulders, lateral axis `y` from the
//!    right shoulder to the left, `z` the camera's vertical made orthogonal to it, `x = y × z`
//!    (forward, towards the sensor for a subject facing it) — the robot convention (REP-103:
//!    x forward, y left, z up);
//! 2. body-relative mapping ([`Mapping::BodyRelative`], the default): every arm point relative
//!    to the midpoint of the human's shoulders, in that frame, divided by the human's arm length
//!    (upper arm + forearm), placed relative to the midpoint of the robot's shoulder points
//!    ([`RobotArmGeometry::shoulder`]) times the robot's arm length (its reach within the joint
//!    limits, [`reach`]), times `reach` × `scale_factor` of the settings (1 unless the placement
//!    search deviates), plus the offset. [`Mapping::Metric`] keeps the human's metres instead.
//!    The elbow target keeps the human upper arm's direction from the robot's shoulder at the
//!    robot's upper-arm length;
//! 3. cooperative carrying: the two wrist targets are put back at the object's real width
//!    along their own axis around their midpoint (the object is not scaled);
//! 4. orientation (optional): palms facing each other — each tip's tool axis along the line to
//!    the other tip ([`crate::ik::Align`]: two degrees of freedom, the roll about the axis free).

use serde::{Deserialize, Serialize};

use crate::arms::{PerArm, Side, Skeleton};
use crate::dmp::Trajectory;
use crate::ik::{Align, ArmTarget};
use crate::robot::{DualArm, RobotError};
use crate::settings::{self, InvalidSetting};
use crate::{Matrix3, Real, UnitQuaternion, Vector3};

/// Where the robot's arms are and how long they are, in its world (root) frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotArmGeometry {
    /// The shoulder point: the TOML's `shoulder` link, else where the arm's first two revolute
    /// joint axes come closest at the rest posture (a spherical shoulder's centre).
    pub shoulder: Vector3,
    /// The arm's length for the mapping: its reach, the largest shoulder–tip distance within
    /// the joint limits (m).
    pub length: Real,
    /// Shoulder-to-elbow length at rest (m).
    pub upper_length: Real,
    /// The tip's rest orientation (the palm-axis inference mirrors rest directions).
    pub rest_rotation: UnitQuaternion,
    /// The tip's rest position (world): the palm-axis inference keeps axes that face the
    /// other tip at rest.
    pub rest_tip: Vector3,
    /// The tool axis in the tip frame (the palm normal for carrying).
    pub tool_axis: Vector3,
}

/// Random postures sampled for an arm's reach (then refined by a local search).
const REACH_SAMPLES: usize = 2048;

impl RobotArmGeometry {
    /// The geometry of one arm of `robot`: its shoulder point (the TOML's `shoulder` link, else
    /// by geometry: [`shoulder_point`]), its reach ([`reach`]), the shoulder-to-elbow length at
    /// the rest posture, the tip's rest orientation and the TOML's tool axis (default z).
    ///
    /// # Errors
    /// Unknown shoulder or elbow links.
    pub fn of(robot: &DualArm, side: Side) -> Result<Self, RobotError> {
        let model = &robot.model;
        let arm = robot.arm(side);
        let link_pos = |name: &str| -> Result<Vector3, RobotError> {
            let l = model.link(name)?;
            Ok(model
                .pose_between(model.root, l, |j| robot.held_value(j))?
                .translation
                .vector)
        };
        let mut st = arm.chain.state();
        arm.chain.forward(&arm.rest, &mut st)?;
        let shoulder = match &arm.config.shoulder {
            Some(name) => link_pos(name)?,
            None => match shoulder_point(&arm.chain, &st) {
                Some(p) => p,
                None => link_pos(robot.shoulder_link(side))?,
            },
        };
        let elbow = link_pos(robot.elbow_link(side))?;
        let axis = arm.config.tool_axis.unwrap_or([0.0, 0.0, 1.0]);
        let rest_rotation = st.tip_pose().rotation;
        let rest_tip = st.tip_position();
        let length = reach(&arm.chain, &arm.rest, &shoulder, &mut st)?;
        Ok(Self {
            shoulder,
            length,
            upper_length: (elbow - shoulder).norm(),
            rest_rotation,
            rest_tip,
            tool_axis: Vector3::new(axis[0], axis[1], axis[2]).normalize(),
        })
    }
}

/// Where the chain's first two revolute joint axes come closest, at the posture of `state`'s
/// last `forward`: the midpoint of the shortest segment between the two lines (a spherical or
/// offset shoulder's centre). `None` when the chain has fewer than two revolute joints, when
/// the axes are parallel, or when the point is farther from the joints than the arm is long
/// (nearly parallel axes), where the caller falls back to the shoulder link.
pub fn shoulder_point(
    chain: &crate::robot::KinematicChain,
    state: &crate::robot::ChainState,
) -> Option<Vector3> {
    let revolute: Vec<usize> = (0..chain.segment_links().len())
        .filter(|&i| !chain.segment_is_prismatic(i))
        .take(2)
        .collect();
    let [a, b] = revolute[..] else {
        return None;
    };
    let (p1, d1) = (state.segment_pose(a).translation.vector, state.segment_axis(a));
    let (p2, d2) = (state.segment_pose(b).translation.vector, state.segment_axis(b));
    // Closest points p1 + s d1, p2 + t d2 of two lines (unit directions).
    let w = p1 - p2;
    let c = d1.dot(&d2);
    let denom = 1.0 - c * c;
    if denom < 1e-6 {
        return None;
    }
    let (e, f) = (d1.dot(&w), d2.dot(&w));
    let s = (c * f - e) / denom;
    let t = (f - c * e) / denom;
    let point = 0.5 * ((p1 + d1 * s) + (p2 + d2 * t));
    let arm = (state.tip_position() - p1).norm().max(1e-3);
    ((point - p1).norm() <= arm && (point - p2).norm() <= arm).then_some(point)
}

/// The arm's reach from `shoulder`: the largest shoulder–tip distance over postures within the
/// joint limits (±π for a joint without limits), by 2048 postures drawn with a
/// fixed seed and a local search from the best of them (a lower bound of the true maximum;
/// not proven tight). `state` is the chain's workspace.
///
/// The sampling is a fixed function of its inputs, so a process remembers its last
/// [`REMEMBERED`] answers: a batch, a bench or a program carrying many times with one robot
/// samples each arm once (2,448 FKs per arm: a tenth of a generated carry's work).
///
/// # Errors
/// [`RobotError::Dimension`] when `rest` does not fit the chain.
pub fn reach(
    chain: &crate::robot::KinematicChain,
    rest: &[Real],
    shoulder: &Vector3,
    state: &mut crate::robot::ChainState,
) -> Result<Real, RobotError> {
    // Every input as exact text: `Debug` prints each f64 so that it reads back to the same
    // bits (and the chain's names and joint types); the rest and shoulder as their bits. Equal
    // keys, equal inputs: the same answer to the bit.
    let mut key = format!("{chain:?}");
    for v in rest.iter().chain(shoulder.iter()) {
        key.push_str(&format!(" {:x}", v.to_bits()));
    }
    let remembered = || REACHES.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    if let Some(&(_, r)) = remembered().iter().find(|(k, _)| *k == key) {
        return Ok(r);
    }
    let r = sampled_reach(chain, rest, shoulder, state)?;
    let mut known = remembered();
    if !known.iter().any(|(k, _)| *k == key) {
        if known.len() >= REMEMBERED {
            known.remove(0);
        }
        known.push((key, r));
    }
    Ok(r)
}

/// How many arms' reaches a process remembers ([`reach`]).
pub const REMEMBERED: usize = 32;

/// The reaches sampled so far, by their inputs' text, oldest first.
static REACHES: std::sync::Mutex<Vec<(String, Real)>> = std::sync::Mutex::new(Vec::new());

/// [`reach`]'s sampling, every time.
fn sampled_reach(
    chain: &crate::robot::KinematicChain,
    rest: &[Real],
    shoulder: &Vector3,
    state: &mut crate::robot::ChainState,
) -> Result<Real, RobotError> {
    let bounds: Vec<(Real, Real)> = chain
        .joints()
        .iter()
        .map(|j| {
            let lo = j.limits.lower.unwrap_or(-std::f64::consts::PI);
            let hi = j.limits.upper.unwrap_or(std::f64::consts::PI);
            (
                lo.max(-std::f64::consts::PI * 2.0),
                hi.min(std::f64::consts::PI * 2.0),
            )
        })
        .collect();
    // A small xorshift generator: a fixed sequence, no dependency for a one-off sampling.
    let mut seed: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut uniform = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as Real / (1u64 << 53) as Real
    };
    let distance = |q: &[Real], st: &mut crate::robot::ChainState| -> Result<Real, RobotError> {
        chain.forward(q, st)?;
        Ok((st.tip_position() - shoulder).norm())
    };
    let mut best_q = rest.to_vec();
    let mut best = distance(&best_q, state)?;
    let mut q = rest.to_vec();
    for _ in 0..REACH_SAMPLES {
        for (v, &(lo, hi)) in q.iter_mut().zip(&bounds) {
            *v = lo + (hi - lo) * uniform();
        }
        let d = distance(&q, state)?;
        if d > best {
            best = d;
            best_q.copy_from_slice(&q);
        }
    }
    // Local search: random moves of shrinking size, kept when they reach farther.
    let mut radius = 0.3;
    for round in 0..400 {
        if round % 100 == 99 {
            radius *= 0.3;
        }
        for ((v, &b), &(lo, hi)) in q.iter_mut().zip(&best_q).zip(&bounds) {
            *v = (b + radius * (2.0 * uniform() - 1.0)).clamp(lo, hi);
        }
        let d = distance(&q, state)?;
        if d > best {
            best = d;
            best_q.copy_from_slice(&q);
        }
    }
    Ok(best)
}

/// How the human motion is mapped onto the robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mapping {
    /// The human's arm points relative to the midpoint of their shoulders, in their body
    /// frame, divided by their arm length (upper arm + forearm), placed relative to the
    /// midpoint of the robot's shoulder points times the robot's arm length (its reach).
    #[default]
    BodyRelative,
    /// The human's displacements from the midpoint of their shoulders in metres, placed at the
    /// midpoint of the robot's shoulder points (the object's absolute path kept).
    Metric,
}

impl Mapping {
    /// The name used on the command line and in `report.json`.
    pub fn name(self) -> &'static str {
        match self {
            Self::BodyRelative => "body_relative",
            Self::Metric => "metric",
        }
    }
}

impl std::str::FromStr for Mapping {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim() {
            "body_relative" | "body-relative" => Ok(Self::BodyRelative),
            "metric" => Ok(Self::Metric),
            other => Err(format!(
                "mapping: expected `body-relative` or `metric`, got {other:?}"
            )),
        }
    }
}

/// The robot's body for the mapping: the midpoint of its shoulder points and its arm length
/// (the mean of both arms' reach).
pub fn robot_body(robot: &PerArm<RobotArmGeometry>) -> (Vector3, Real) {
    (
        (robot.left.shoulder + robot.right.shoulder) * 0.5,
        0.5 * (robot.left.length + robot.right.length),
    )
}

/// Retargeting settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RetargetSettings {
    /// Object width kept between the tips (m); `None` for no object.
    pub box_width: Option<Real>,
    /// Track the palms-facing orientation (else position only).
    pub facing: bool,
    /// Scale per arm; `None` = `reach` × robot arm length / human arm length.
    pub scale: PerArm<Option<Real>>,
    /// Fraction of the robot arm's length a straight human arm maps to (automatic scale).
    pub reach: Real,
    /// Factor on the automatic scale (the placement search's choice; 1 otherwise).
    pub scale_factor: Real,
    /// Added to both arms' targets, in the robot's root frame (m).
    pub offset: [Real; 3],
    /// Turn of the placed motion about the robot root's vertical (+z) through the shoulders'
    /// midpoint (rad, counter-clockwise from above): the human's heading is kept where this is 0
    /// (the placement search turns it only where the motion does not reach at that heading).
    pub yaw: Real,
    /// Body-relative (default) or metric.
    pub mapping: Mapping,
}

impl Default for RetargetSettings {
    fn default() -> Self {
        Self {
            box_width: None,
            facing: false,
            scale: PerArm::both(None),
            reach: crate::robot::RetargetConfig::DEFAULT_REACH,
            scale_factor: 1.0,
            offset: [0.0; 3],
            yaw: 0.0,
            mapping: Mapping::BodyRelative,
        }
    }
}

impl RetargetSettings {
    /// A box width within (0, 10] m, scales within (0, 100], a reach within [0.05, 1.5], an
    /// offset within ±100 m per axis, a yaw within ±π.
    ///
    /// # Errors
    /// The first value out of range.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        if let Some(d) = self.box_width {
            settings::within("box width", d, 1e-3, 10.0, "within [0.001, 10] m")?;
        }
        for (side, v) in self.scale.iter() {
            if let Some(v) = v {
                settings::within(
                    &format!("{} scale", side.name()),
                    *v,
                    1e-6,
                    100.0,
                    "within (0, 100]",
                )?;
            }
        }
        settings::within("reach", self.reach, 0.05, 1.5, "within [0.05, 1.5]")?;
        settings::within("scale_factor", self.scale_factor, 0.01, 10.0, "within [0.01, 10]")?;
        for (axis, v) in ["x", "y", "z"].iter().zip(self.offset) {
            settings::within(
                &format!("offset {axis}"),
                v,
                -100.0,
                100.0,
                "within [-100, 100] m",
            )?;
        }
        let pi = std::f64::consts::PI;
        settings::within("yaw", self.yaw, -pi, pi, "within [-pi, pi] rad")?;
        Ok(())
    }
}

/// The body frame of one sample: rotation (columns x, y, z in camera coordinates) and origin.
///
/// ```
/// use bimanual::retarget::body_frame;
/// use bimanual::Vector3;
///
/// // A subject facing the sensor: their left shoulder has the smaller camera x.
/// let (r, origin) = body_frame(&[-0.2, 0.5, 2.5], &[0.2, 0.5, 2.5]).unwrap();
/// assert_eq!(r.column(0), Vector3::new(0.0, 0.0, -1.0)); // forward: towards the sensor
/// assert_eq!(r.column(2), Vector3::new(0.0, 1.0, 0.0)); // up: camera y
/// assert_eq!(origin, Vector3::new(0.0, 0.5, 2.5));
/// ```
pub fn body_frame(shoulder_left: &[Real], shoulder_right: &[Real]) -> Option<(Matrix3, Vector3)> {
    let sl = Vector3::new(shoulder_left[0], shoulder_left[1], shoulder_left[2]);
    let sr = Vector3::new(shoulder_right[0], shoulder_right[1], shoulder_right[2]);
    let y = (sl - sr).try_normalize(1e-9)?;
    let up = Vector3::y();
    let z = (up - y * up.dot(&y)).try_normalize(1e-9)?;
    let x = y.cross(&z);
    Some((Matrix3::from_columns(&[x, y, z]), (sl + sr) * 0.5))
}

fn v3(p: &[Real]) -> Vector3 {
    Vector3::new(p[0], p[1], p[2])
}

/// One arm of the corrected human at sample `k` as the retargeting places it on the robot
/// (module docs): shoulder, elbow and wrist relative to the midpoint of the human's shoulders,
/// turned into the robot's frame, scaled and placed at the midpoint of the robot's shoulders
/// (plus the offset); and the elbow target (the human upper arm's direction from the robot's
/// shoulder at the robot's upper-arm length).
struct PlacedArm {
    shoulder: Vector3,
    elbow: Vector3,
    wrist: Vector3,
    elbow_target: Vector3,
}

/// The scale of the mapping for one arm: the TOML's, else `scale_factor` × `reach` × robot /
/// human arm length (body-relative) or `scale_factor` (metric).
pub fn mapping_scale(s: &RetargetSettings, side: Side, robot_length: Real, human_length: Real) -> Real {
    s.scale[side].unwrap_or_else(|| match s.mapping {
        Mapping::BodyRelative => s.scale_factor * s.reach * robot_length / human_length.max(1e-9),
        Mapping::Metric => s.scale_factor,
    })
}

/// The human's arm length at sample `k`: upper arm + forearm, the mean of both arms.
pub fn human_arm_length(joints: &Skeleton<Trajectory>, k: usize) -> Real {
    let len = |side: Side| {
        let arm = &joints[side];
        let (sh, el, wr) = (
            v3(arm.shoulder.position(k)),
            v3(arm.elbow.position(k)),
            v3(arm.wrist.position(k)),
        );
        (el - sh).norm() + (wr - el).norm()
    };
    0.5 * (len(Side::Left) + len(Side::Right))
}

fn place(
    joints: &Skeleton<Trajectory>,
    robot: &PerArm<RobotArmGeometry>,
    s: &RetargetSettings,
    k: usize,
) -> Option<PerArm<PlacedArm>> {
    let (rot, mid_human) = body_frame(
        joints.left.shoulder.position(k),
        joints.right.shoulder.position(k),
    )?;
    // The human's body frame onto the robot's root frame, turned by the placement's yaw.
    let to_body = if s.yaw == 0.0 {
        rot.transpose()
    } else {
        crate::Rotation3::from_axis_angle(&Vector3::z_axis(), s.yaw).matrix() * rot.transpose()
    };
    let offset = Vector3::from(s.offset);
    let (mid_robot, robot_length) = robot_body(robot);
    let human_length = human_arm_length(joints, k);
    Some(PerArm::from_fn(|side| {
        let (arm, geo) = (&joints[side], &robot[side]);
        let (sh, el, wr) = (
            v3(arm.shoulder.position(k)),
            v3(arm.elbow.position(k)),
            v3(arm.wrist.position(k)),
        );
        let scale = mapping_scale(s, side, robot_length, human_length);
        let at = |p: Vector3| mid_robot + offset + to_body * (p - mid_human) * scale;
        // The elbow target keeps the human upper arm's direction at the robot's upper-arm
        // length (robot and human proportions differ, so scaling the elbow like the wrist
        // would ask for an elbow the robot cannot have).
        let upper = (el - sh).try_normalize(1e-9).unwrap_or_else(|| -Vector3::y());
        PlacedArm {
            shoulder: at(sh),
            elbow: at(el),
            wrist: at(wr),
            elbow_target: geo.shoulder + offset + to_body * upper * geo.upper_length,
        }
    }))
}

/// Targets for both arms at every sample of the corrected paths.
///
/// Returns `None` for samples where the shoulders coincide (no body frame).
pub fn retarget(
    joints: &Skeleton<Trajectory>,
    robot: &PerArm<RobotArmGeometry>,
    s: &RetargetSettings,
) -> Vec<Option<PerArm<ArmTarget>>> {
    let n = joints.points().map(|(_, _, t)| t.len()).min().unwrap_or(0);
    (0..n)
        .map(|k| {
            let placed = place(joints, robot, s, k)?;
            let mut tips = PerArm::from_fn(|side| placed[side].wrist);
            if let Some(d) = s.box_width {
                let m = (tips.left + tips.right) * 0.5;
                let u = (tips.left - tips.right)
                    .try_normalize(1e-9)
                    .unwrap_or_else(Vector3::y);
                tips.left = m + u * (0.5 * d);
                tips.right = m - u * (0.5 * d);
            }
            Some(PerArm::from_fn(|side| {
                // Palms facing: the tool axis along the line to the other hand (2 DoF; the roll
                // about it is free).
                let align = s.facing.then(|| Align {
                    tool: robot[side].tool_axis,
                    direction: (tips[side.other()] - tips[side])
                        .try_normalize(1e-9)
                        .unwrap_or_else(Vector3::y),
                });
                ArmTarget {
                    position: tips[side],
                    orientation: None,
                    align,
                    elbow: placed[side].elbow_target,
                }
            }))
        })
        .collect()
}

/// The corrected human skeleton as [`retarget`] places it on the robot, per sample: each
/// arm's shoulder, elbow and wrist in the robot's frame (`None` where there is no body
/// frame). The wrists are the tip targets before the box width is imposed.
pub fn placed_skeleton(
    joints: &Skeleton<Trajectory>,
    robot: &PerArm<RobotArmGeometry>,
    s: &RetargetSettings,
) -> Vec<Option<PerArm<[Vector3; 3]>>> {
    let n = joints.points().map(|(_, _, t)| t.len()).min().unwrap_or(0);
    (0..n)
        .map(|k| {
            let placed = place(joints, robot, s, k)?;
            Some(PerArm::from_fn(|side| {
                let a = &placed[side];
                [a.shoulder, a.elbow, a.wrist]
            }))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn traj(points: &[[Real; 3]]) -> Trajectory {
        Trajectory {
            dim: 3,
            times: (0..points.len()).map(|k| k as Real).collect(),
            positions: points.iter().flatten().copied().collect(),
            ..Trajectory::default()
        }
    }

    #[test]
    fn a_remembered_reach_is_the_sampled_one_and_other_inputs_are_sampled_again() {
        // Both bundled robots' left arms: the answer remembered from the first call is the
        // sampling's (bits), and a shoulder moved by 5 cm, or the other robot's arm, is not
        // served the remembered answer (each against its own sampling, which differs).
        for robot in crate::robot::BundledRobot::ALL {
            let dual = robot.load().unwrap();
            let arm = &dual.left;
            let mut st = arm.chain.state();
            arm.chain.forward(&arm.rest, &mut st).unwrap();
            let shoulder = st.tip_position() + Vector3::new(0.0, 0.0, 0.3);
            let moved = shoulder + Vector3::new(0.05, 0.0, 0.0);
            let first = reach(&arm.chain, &arm.rest, &shoulder, &mut st).unwrap();
            let again = reach(&arm.chain, &arm.rest, &shoulder, &mut st).unwrap();
            let other = reach(&arm.chain, &arm.rest, &moved, &mut st).unwrap();
            let sampled = sampled_reach(&arm.chain, &arm.rest, &shoulder, &mut st).unwrap();
            let sampled_moved = sampled_reach(&arm.chain, &arm.rest, &moved, &mut st).unwrap();
            assert_eq!(first.to_bits(), sampled.to_bits(), "{robot:?}");
            assert_eq!(again.to_bits(), sampled.to_bits(), "{robot:?}");
            assert_eq!(other.to_bits(), sampled_moved.to_bits(), "{robot:?}");
            assert_ne!(sampled.to_bits(), sampled_moved.to_bits(), "{robot:?}");
        }
    }

    #[test]
    fn body_frame_of_a_subject_facing_the_sensor() {
        // Camera space: the subject's left shoulder has the smaller x; y up; z away.
        let (r, o) = body_frame(&[-0.2, 0.5, 2.5], &[0.2, 0.5, 2.5]).unwrap();
        // Forward (x) points at the sensor (−z), left (y) is camera −x, up (z) is camera y.
        assert!((r.column(0) - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-15);
        assert!((r.column(1) - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-15);
        assert!((r.column(2) - Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-15);
        assert!((o - Vector3::new(0.0, 0.5, 2.5)).norm() < 1e-15);
    }

    #[test]
    fn arms_reaching_forward_map_forward_and_the_box_keeps_its_width() {
        // Both arms straight towards the sensor, 0.5 m long, hands 0.4 m apart.
        let (sl, sr) = ([-0.2, 0.5, 2.5], [0.2, 0.5, 2.5]);
        let arm = |s: [Real; 3], e: [Real; 3], w: [Real; 3]| crate::arms::ArmPoints {
            shoulder: traj(&[s]),
            elbow: traj(&[e]),
            wrist: traj(&[w]),
        };
        let joints = PerArm::new(
            arm(sl, [-0.2, 0.5, 2.28], [-0.2, 0.5, 2.0]),
            arm(sr, [0.2, 0.5, 2.28], [0.2, 0.5, 2.0]),
        );
        let geom = |y: Real| RobotArmGeometry {
            shoulder: Vector3::new(0.0, y, 1.0),
            length: 1.0,
            upper_length: 0.44,
            rest_rotation: UnitQuaternion::identity(),
            rest_tip: Vector3::new(0.5, y, 1.0),
            tool_axis: Vector3::z(),
        };
        let settings = RetargetSettings {
            box_width: Some(0.33),
            facing: true,
            reach: 1.0,
            ..RetargetSettings::default()
        };
        let t = retarget(&joints, &PerArm::new(geom(0.25), geom(-0.25)), &settings)[0].unwrap();
        // Scale 1.0/0.5 = 2: each hand 1.0 m forward of its robot shoulder, then pulled to the
        // box width along the hand-to-hand axis (y) around the midpoint (y = 0).
        assert!(
            (t.left.position - Vector3::new(1.0, 0.165, 1.0)).norm() < 1e-12,
            "{:?}",
            t.left.position
        );
        assert!((t.right.position - Vector3::new(1.0, -0.165, 1.0)).norm() < 1e-12);
        assert!((t.left.elbow - Vector3::new(0.44, 0.25, 1.0)).norm() < 1e-12);
        // Palms facing: the left tool axis points at the right hand (−y), the right one at +y.
        let (al, ar) = (t.left.align.unwrap(), t.right.align.unwrap());
        assert_eq!(al.tool, Vector3::z());
        assert!((al.direction - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-12);
        assert!((ar.direction - Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-12);
        assert!(RetargetSettings {
            reach: 0.0,
            ..settings
        }
        .validate()
        .is_err());
        assert!(RetargetSettings {
            offset: [Real::NAN, 0.0, 0.0],
            ..settings
        }
        .validate()
        .is_err());
    }
}
