//! Skills: a carrying skill learned once from demonstrations, in an object-centred form that
//! generalises to new object poses and durations (the paper's Section IV).
//!
//! **The form.** Each demonstration is expressed in its subject's body frame at its first
//! sample ([`crate::retarget::body_frame`]: x forward, y left, z up, the origin between the
//! shoulders) — the frame a robot's root frame plays. Per sample, the carried object is the
//! wrists' midpoint `c` (its centre) and its heading `ψ` about the vertical, the angle of the
//! right-to-left hand axis (`ψ = 0`: along +y; unwrapped along the path); the hands and the
//! elbows are kept relative to the object, in the object frame (`R_z(−ψ)(p − c)`). These 16
//! values per sample — [`FEATURES`] — are learned as one DMP from all demonstrations (one
//! phase for all, so that the hands stay in step with the object), each sample weighted by
//! the least confident joint it uses.
//!
//! **Generalisation.** [`Skill::rollout`] runs the DMP to a new start and goal of the object
//! (centre and heading) and a new duration; the hand and elbow offsets start and end where the
//! demonstrations did (they are the grip, not the task). The constraints the skill was
//! learned under (box width, margin, link lengths) travel with it.
//!
//! **The file.** `bimanual learn` writes a skill as JSON: `"format": "bimanual-skill"`,
//! `"version": 1`, the DMP, the constraints, the demonstrated start, goal and duration, and
//! the provenance (crate version, the inputs' hash, the settings). [`Skill::from_json`] reads it
//! back exactly (floats round-trip) and refuses another format or version, or a damaged file,
//! with a message that says which.

use serde::{Deserialize, Serialize};

use crate::arms::{ArmPoint, PerArm, Side};
use crate::correction::CorrectionSettings;
use crate::dmp::{Demo, Dmp, DmpError, Rollout, Trajectory};
use crate::skeleton::prep::ArmDemo;
use crate::{Matrix3, Real, Vector3};

/// The skill file's `format`.
pub const FORMAT: &str = "bimanual-skill";
/// The skill file's `version` this crate writes and reads.
pub const VERSION: u32 = 1;

/// The skill DMP's dimensions, in order: the object's centre (m) and heading (rad), then per
/// arm the hand and the elbow relative to the object, in its frame (m).
pub const FEATURES: [&str; 16] = [
    "centre_x",
    "centre_y",
    "centre_z",
    "heading",
    "left_hand_x",
    "left_hand_y",
    "left_hand_z",
    "right_hand_x",
    "right_hand_y",
    "right_hand_z",
    "left_elbow_x",
    "left_elbow_y",
    "left_elbow_z",
    "right_elbow_x",
    "right_elbow_y",
    "right_elbow_z",
];

/// The object's pose dimensions of [`FEATURES`] (centre and heading): what a new start and
/// goal give.
pub const POSE_DIMS: usize = 4;

/// A learned carrying skill.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Skill {
    /// Always [`FORMAT`].
    pub format: String,
    /// Always [`VERSION`].
    pub version: u32,
    /// The DMP's dimensions ([`FEATURES`]).
    pub features: Vec<String>,
    /// The DMP over [`FEATURES`], learned from all demonstrations.
    pub dmp: Dmp,
    /// What the skill holds while it runs.
    pub constraints: SkillConstraints,
    /// Where, and how long, the demonstrations carried the object.
    pub demonstrated: Demonstrated,
    /// Where the skill comes from.
    pub provenance: Provenance,
}

/// The constraints a skill was learned under.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SkillConstraints {
    /// Distance between the hands while holding the object (m); `None` for no object.
    pub box_width: Option<Real>,
    /// The margin `h` every constrained distance is held within (m).
    pub margin: Real,
    /// Upper-arm length per arm (m).
    pub upper_arm: PerArm<Real>,
    /// Forearm length per arm (m).
    pub forearm: PerArm<Real>,
}

/// The demonstrations' object path, as the DMP learned it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Demonstrated {
    /// The object's mean start: centre (m, body frame) and heading (rad).
    pub start: [Real; POSE_DIMS],
    /// Its mean goal.
    pub goal: [Real; POSE_DIMS],
    /// The demonstrations' mean duration (s): the default duration of a generated carry.
    pub duration: Real,
    /// The demonstrations (repetitions) learned from.
    pub demonstrations: usize,
}

/// Where a skill comes from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// The crate version that learned it.
    pub crate_version: String,
    /// The recordings read (as the report names them).
    pub inputs: Vec<String>,
    /// FNV-1a 64 (hex) of the aligned demonstrations' values: the same recordings and
    /// preprocessing give the same hash.
    pub demonstrations_hash: String,
    /// The correction's settings (DMP, gains, box, margin, links).
    pub settings: CorrectionSettings,
}

/// Why a skill cannot be learned, read or rolled out.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SkillError {
    /// A damaged file: not JSON, or JSON that is not a skill of this version's shape.
    #[error("not a readable skill file: {message} (line {line}, column {column})")]
    Damaged {
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What the JSON reader says.
        message: String,
    },
    /// JSON of another kind (its `format` is not [`FORMAT`]).
    #[error(
        "not a bimanual skill: its format is {found:?}, not \"{FORMAT}\" (write one with `bimanual learn`)"
    )]
    NotASkill {
        /// The `format` found (empty when there is none).
        found: String,
    },
    /// A skill of another version.
    #[error(
        "skill version {found}: this bimanual reads version {VERSION}; learn it again with this version"
    )]
    Version {
        /// The version found.
        found: u32,
    },
    /// A skill whose parts do not fit together (its DMP's dimensions, non-finite values).
    #[error("an inconsistent skill: {0}")]
    Inconsistent(String),
    /// No demonstration, or one without a body frame (the shoulders coincide).
    #[error("cannot learn a skill: {0}")]
    Demonstrations(String),
    /// The DMP refused (learning or rollout).
    #[error(transparent)]
    Dmp(#[from] DmpError),
}

/// A generated carry: the skill's features over time, in the frame the start and goal were
/// given in.
#[derive(Debug, Clone, PartialEq)]
pub struct SkillPath {
    /// The DMP rollout over [`FEATURES`].
    pub trajectory: Trajectory,
}

impl SkillPath {
    /// The object's centre and heading at sample `k`.
    pub fn object(&self, k: usize) -> (Vector3, Real) {
        let x = self.trajectory.position(k);
        (Vector3::new(x[0], x[1], x[2]), x[3])
    }

    /// The hands and elbows at sample `k` in the frame of the start and goal: the object's
    /// pose applied to the offsets. With a box width, the hands are placed symmetrically about
    /// their midpoint at exactly that distance along their axis (the grip is rigid).
    pub fn arms(&self, k: usize, box_width: Option<Real>) -> PerArm<(Vector3, Vector3)> {
        let x = self.trajectory.position(k);
        let (c, psi) = self.object(k);
        let r = yaw(psi);
        let at = |i: usize| c + r * Vector3::new(x[i], x[i + 1], x[i + 2]);
        let mut hands = PerArm::new(at(4), at(7));
        if let Some(w) = box_width {
            let m = (hands.left + hands.right) * 0.5;
            let u = (hands.left - hands.right)
                .try_normalize(1e-9)
                .unwrap_or_else(|| r * Vector3::y());
            hands = PerArm::new(m + u * (0.5 * w), m - u * (0.5 * w));
        }
        let elbows = PerArm::new(at(10), at(13));
        PerArm::from_fn(|side| (hands[side], elbows[side]))
    }
}

/// Rotation by `psi` about +z.
fn yaw(psi: Real) -> Matrix3 {
    let (s, c) = psi.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// The 16 features of one demonstration, `samples × 16`, and the per-sample weights.
fn features(d: &ArmDemo) -> Result<(Vec<Real>, Vec<Real>), SkillError> {
    let point = |side: Side, p: ArmPoint, k: usize| {
        let v = &d.joints[side][p][3 * k..3 * k + 3];
        Vector3::new(v[0], v[1], v[2])
    };
    let n = d.times.len();
    let s0 = |side| point(side, ArmPoint::Shoulder, 0);
    let (frame, origin) = crate::retarget::body_frame(s0(Side::Left).as_slice(), s0(Side::Right).as_slice())
        .ok_or_else(|| {
            SkillError::Demonstrations("a demonstration's shoulders coincide at its start".into())
        })?;
    let body = |v: Vector3| frame.transpose() * (v - origin);
    let mut out = Vec::with_capacity(n * FEATURES.len());
    let mut weights = Vec::with_capacity(n);
    let mut last_heading: Option<Real> = None;
    for k in 0..n {
        let w = PerArm::from_fn(|side| body(point(side, ArmPoint::Wrist, k)));
        let e = PerArm::from_fn(|side| body(point(side, ArmPoint::Elbow, k)));
        let c = (w.left + w.right) * 0.5;
        let axis = w.left - w.right;
        let mut psi = (-axis.x).atan2(axis.y);
        if let Some(prev) = last_heading {
            // Unwrapped: the nearest turn of the angle to the previous sample's.
            psi += std::f64::consts::TAU * ((prev - psi) / std::f64::consts::TAU).round();
        }
        last_heading = Some(psi);
        let back = yaw(-psi);
        out.extend([c.x, c.y, c.z, psi]);
        for v in [w.left, w.right, e.left, e.right] {
            let o = back * (v - c);
            out.extend([o.x, o.y, o.z]);
        }
        let weight = [ArmPoint::Elbow, ArmPoint::Wrist]
            .iter()
            .flat_map(|&p| Side::BOTH.map(|side| d.weights[side][p][k]))
            .fold(1.0, Real::min);
        weights.push(weight);
    }
    Ok((out, weights))
}

/// The longest duration a skill's DMP may have (s): `bimanual generate`'s longest carry.
pub const MAX_SKILL_DURATION: Real = 3600.0;

impl Skill {
    /// Learns a skill from aligned demonstrations (the human side's
    /// [`crate::pipeline::HumanStage::demonstrations`]), under the correction's `settings`;
    /// `inputs` names the recordings for the provenance.
    ///
    /// # Errors
    /// [`SkillError::Demonstrations`] without demonstrations or a body frame, or the DMP's
    /// refusal.
    pub fn learn(
        demos: &[ArmDemo],
        settings: &CorrectionSettings,
        inputs: Vec<String>,
    ) -> Result<Self, SkillError> {
        if demos.is_empty() {
            return Err(SkillError::Demonstrations("no demonstration".into()));
        }
        let rows: Vec<(Vec<Real>, Vec<Real>)> = demos.iter().map(features).collect::<Result<_, _>>()?;
        let set: Vec<Demo<'_>> = demos
            .iter()
            .zip(&rows)
            .map(|(d, (x, w))| Demo {
                times: &d.times,
                positions: x,
                weights: Some(w),
            })
            .collect();
        let dmp = Dmp::learn(&set, FEATURES.len(), settings.dmp)?;
        let mut hash = crate::numeric::Fnv::new();
        for d in demos {
            for v in d
                .times
                .iter()
                .chain(d.joints.points().flat_map(|(_, _, p)| p.iter()))
            {
                hash = hash.bytes(&v.to_le_bytes());
            }
        }
        let pose = |v: &[Real]| [v[0], v[1], v[2], v[3]];
        Ok(Self {
            format: FORMAT.into(),
            version: VERSION,
            features: FEATURES.iter().map(|f| f.to_string()).collect(),
            demonstrated: Demonstrated {
                start: pose(&dmp.start),
                goal: pose(&dmp.goal),
                duration: dmp.tau,
                demonstrations: demos.len(),
            },
            constraints: SkillConstraints {
                box_width: settings.box_width,
                margin: settings.margin,
                upper_arm: settings.upper_arm,
                forearm: settings.forearm,
            },
            provenance: Provenance {
                crate_version: env!("CARGO_PKG_VERSION").into(),
                inputs,
                demonstrations_hash: format!("{:016x}", hash.0),
                settings: *settings,
            },
            dmp,
        })
    }

    /// The skill as JSON (pretty, floats written to round-trip).
    ///
    /// # Errors
    /// Never for a skill this crate built (serde_json's own failure otherwise).
    pub fn to_json(&self) -> Result<String, serde_json::Error> {
        serde_json::to_string_pretty(self)
    }

    /// Reads a skill: its `format` and `version` first, so that another kind of file or
    /// version says so instead of a field error; then the whole, checked.
    ///
    /// # Errors
    /// [`SkillError::Damaged`], [`SkillError::NotASkill`], [`SkillError::Version`],
    /// [`SkillError::Inconsistent`].
    pub fn from_json(text: &str) -> Result<Self, SkillError> {
        #[derive(Deserialize)]
        struct Header {
            #[serde(default)]
            format: String,
            #[serde(default)]
            version: u32,
        }
        let damaged = |e: serde_json::Error| SkillError::Damaged {
            line: e.line(),
            column: e.column(),
            message: e.to_string(),
        };
        let header: Header = serde_json::from_str(text).map_err(damaged)?;
        if header.format != FORMAT {
            return Err(SkillError::NotASkill { found: header.format });
        }
        if header.version != VERSION {
            return Err(SkillError::Version {
                found: header.version,
            });
        }
        let skill: Self = serde_json::from_str(text).map_err(damaged)?;
        skill.check()?;
        Ok(skill)
    }

    /// The parts fit together: the features are [`FEATURES`], the DMP's sizes match, every
    /// number is finite.
    fn check(&self) -> Result<(), SkillError> {
        let bad = |m: String| Err(SkillError::Inconsistent(m));
        if self.features.iter().map(String::as_str).ne(FEATURES) {
            return bad(format!("its features are {:?}, not {FEATURES:?}", self.features));
        }
        let d = &self.dmp;
        d.settings.validate()?;
        // The one basis the crate builds for these settings (a file cannot bring another).
        if d.basis != crate::dmp::Basis::new(d.settings.n_basis, d.settings.gamma) {
            return bad("its DMP's basis is not the one its settings give".into());
        }
        if d.dim != FEATURES.len() || d.start.len() != d.dim || d.goal.len() != d.dim {
            return bad(format!(
                "its DMP has {} dimensions ({} start, {} goal values) for {} features",
                d.dim,
                d.start.len(),
                d.goal.len(),
                FEATURES.len()
            ));
        }
        if d.weights.len() != d.basis.len() * d.dim {
            return bad(format!(
                "its DMP has {} weights for {} basis functions × {} dimensions",
                d.weights.len(),
                d.basis.len(),
                d.dim
            ));
        }
        let numbers = d
            .weights
            .iter()
            .chain(&d.start)
            .chain(&d.goal)
            .chain(&self.demonstrated.start)
            .chain(&self.demonstrated.goal);
        if numbers
            .chain([&d.tau, &self.demonstrated.duration])
            .any(|v| !v.is_finite())
            || d.tau <= 0.0
        {
            return bad("a value that is not finite, or a duration that is not positive".into());
        }
        // `bimanual generate` carries at most an hour; a longer demonstration is no skill
        // this crate learned (a damaged file: its rollout would not fit in memory).
        if d.tau > MAX_SKILL_DURATION {
            return bad(format!(
                "its DMP's duration (tau) is {:.4e} s, beyond {MAX_SKILL_DURATION} s",
                d.tau
            ));
        }
        Ok(())
    }

    /// The DMP's plan for a carry from `start` to `goal` in `duration` s (default: the
    /// demonstrations'), sampled every `dt` s: the grip's dimensions start and end as learned.
    pub fn plan(
        &self,
        start: [Real; POSE_DIMS],
        goal: [Real; POSE_DIMS],
        duration: Option<Real>,
        dt: Real,
    ) -> Rollout {
        let tau = duration.unwrap_or(self.dmp.tau);
        let mut s = self.dmp.start.clone();
        let mut g = self.dmp.goal.clone();
        s[..POSE_DIMS].copy_from_slice(&start);
        g[..POSE_DIMS].copy_from_slice(&goal);
        Rollout {
            start: s,
            goal: g,
            tau,
            dt,
            duration: tau,
        }
    }

    /// The skill carried from `start` to `goal` (object centre in m and heading in rad, in the
    /// frame they are given in) in `duration` s (default: the demonstrations'), sampled every
    /// `dt` s. The grip (the hands' and elbows' offsets) starts and ends as demonstrated.
    ///
    /// The DMP ends at `τ = duration` at the goal only up to how closely it fits the
    /// demonstrations' ends (the bundled skill: 2 cm, 0.05 rad), and it does not settle after
    /// `τ` (with the paper's `γ = 0.7` the forcing term is still active there). The object's
    /// pose is therefore brought to the goal exactly by removing that end error smoothly:
    /// `x(t) − e·φ(t/τ)` with the quintic smoothstep `φ(u) = 10u³ − 15u⁴ + 6u⁵` (0 at the start,
    /// 1 at the end, zero slope and curvature at both), and its velocity and acceleration
    /// with it. The start is untouched; the shape is the DMP's up to that correction. Without
    /// the forcing term's scaling (the default DMP settings) the rollout is linear in the start
    /// and the goal, so the correction is the same for every goal.
    ///
    /// # Errors
    /// The DMP's refusal of the plan (a non-positive or non-finite duration or step);
    /// [`SkillError::Inconsistent`] where the rollout is not finite (a skill file with absurd
    /// settings or weights).
    pub fn rollout(
        &self,
        start: [Real; POSE_DIMS],
        goal: [Real; POSE_DIMS],
        duration: Option<Real>,
        dt: Real,
    ) -> Result<SkillPath, SkillError> {
        let mut trajectory = self.dmp.rollout(&self.plan(start, goal, duration, dt))?;
        if trajectory
            .positions
            .iter()
            .chain(&trajectory.velocities)
            .any(|v| !v.is_finite())
        {
            return Err(SkillError::Inconsistent(
                "its DMP's rollout leaves the finite numbers (its settings or weights are out of any sensible range)".into(),
            ));
        }
        end_corrected(&mut trajectory, &goal);
        Ok(SkillPath { trajectory })
    }
}

/// Brings the object's pose dimensions of `trajectory` to `goal` at its last sample by removing
/// their end error smoothly (see [`Skill::rollout`]): `x(t) − e·φ(t/τ)`, and the velocities
/// and accelerations with it.
pub(crate) fn end_corrected(trajectory: &mut Trajectory, goal: &[Real; POSE_DIMS]) {
    let (n, dim) = (trajectory.len(), trajectory.dim);
    if n == 0 {
        return;
    }
    let end: [Real; POSE_DIMS] = std::array::from_fn(|i| trajectory.positions[(n - 1) * dim + i] - goal[i]);
    let t0 = trajectory.times[0];
    let span = trajectory.times[n - 1] - t0;
    for k in 0..n {
        let u = if span > 0.0 {
            (trajectory.times[k] - t0) / span
        } else {
            1.0
        };
        let phi = u * u * u * (10.0 + u * (-15.0 + 6.0 * u));
        let dphi = 30.0 * u * u * (1.0 - u) * (1.0 - u) / span.max(Real::MIN_POSITIVE);
        let ddphi = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / (span * span).max(Real::MIN_POSITIVE);
        for (i, e) in end.iter().enumerate() {
            trajectory.positions[k * dim + i] -= e * phi;
            trajectory.velocities[k * dim + i] -= e * dphi;
            trajectory.accelerations[k * dim + i] -= e * ddphi;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yaw_turns_y_to_the_heading() {
        // ψ = 0: the hand axis along +y; ψ = π/2: along −x (a quarter turn to the left).
        let a = yaw(std::f64::consts::FRAC_PI_2) * Vector3::y();
        assert!((a - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-15);
        let axis = a;
        assert!(((-axis.x).atan2(axis.y) - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    }
}
