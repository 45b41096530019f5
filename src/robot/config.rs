//! The arm configuration (TOML) beside a URDF, and the dual-arm robot built from it.
//!
//! ```toml
//! name = "dual_panda"
//! urdf = "dual_panda.urdf"      # relative to this file, or absolute
//! [left]
//! base = "torso"                # link where the arm's chain starts
//! tip = "left_hand"             # end-effector link
//! shoulder = "left_link2"       # optional: the link that plays the human shoulder
//! rest = { left_joint4 = -1.5 } # optional: rest posture, joints not named are 0
//! [right]
//! base = "torso"
//! tip = "right_hand"
//! [collision]
//! ignore = [["left_link0", "right_link0"]]   # optional: link pairs never checked
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use serde::{Deserialize, Serialize};

use crate::arms::Side;
use crate::robot::chain::KinematicChain;
use crate::robot::error::RobotError;
use crate::robot::model::RobotModel;
use crate::Real;

/// One arm of the configuration.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ArmConfig {
    /// Link where the arm's chain starts.
    pub base: String,
    /// End-effector link.
    pub tip: String,
    /// The link that plays the human shoulder (optional; default: the child link of the arm's
    /// first movable joint).
    #[serde(default)]
    pub shoulder: Option<String>,
    /// The link that plays the human elbow (optional).
    #[serde(default)]
    pub elbow: Option<String>,
    /// Rest posture, joint name → value (radians or metres); joints not named are 0, or the
    /// nearer limit when 0 is outside their limits.
    #[serde(default)]
    pub rest: BTreeMap<String, Real>,
    /// The tip's tool axis in the tip frame (optional; used for orientation targets).
    #[serde(default)]
    pub tool_axis: Option<[Real; 3]>,
}

/// Collision settings.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CollisionConfig {
    /// Link pairs that are never checked against each other.
    #[serde(default)]
    pub ignore: Vec<[String; 2]>,
    /// A MoveIt SRDF whose `<disable_collisions link1 link2>` pairs are never checked either
    /// (relative to the TOML file, or absolute).
    #[serde(default)]
    pub srdf: Option<PathBuf>,
    /// The pairs read from `srdf`.
    #[serde(skip)]
    pub srdf_pairs: Vec<[String; 2]>,
}

/// The `<disable_collisions link1="…" link2="…"/>` pairs of an SRDF file.
///
/// # Errors
/// A missing file or malformed XML.
pub fn read_srdf_pairs(path: &Path) -> Result<Vec<[String; 2]>, RobotError> {
    let text = std::fs::read_to_string(path).map_err(|source| RobotError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let doc = roxmltree::Document::parse(&text).map_err(|e| RobotError::Config {
        path: path.to_path_buf(),
        message: format!("cannot parse the SRDF: {e}"),
    })?;
    Ok(doc
        .descendants()
        .filter(|n| n.has_tag_name("disable_collisions"))
        .filter_map(|n| Some([n.attribute("link1")?.to_owned(), n.attribute("link2")?.to_owned()]))
        .collect())
}

/// How human motion is placed on this robot (optional `[retarget]` table).
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RetargetConfig {
    /// Scale of the human arm motion (default: robot arm length / human arm length).
    #[serde(default)]
    pub scale: Option<Real>,
    /// Offset added to both arms' targets, in the robot's root frame (m): for robots whose
    /// comfortable workspace is not where a human's hands are relative to the shoulders.
    #[serde(default)]
    pub offset: Option<[Real; 3]>,
    /// With the automatic scale, the fraction of the robot's reach (the largest shoulder–tip
    /// distance within its joint limits) that a fully stretched human arm maps to (default
    /// [`Self::DEFAULT_REACH`], 1: the body-relative mapping). Below 1 for a robot whose
    /// comfortable workspace is smaller than its reach.
    #[serde(default)]
    pub reach: Option<Real>,
    /// Turn of the placed motion about the root's vertical through the shoulders' midpoint
    /// (rad, counter-clockwise from above; default 0: the human's heading).
    #[serde(default)]
    pub yaw: Option<Real>,
}

impl RetargetConfig {
    /// Default of `reach`.
    pub const DEFAULT_REACH: Real = 1.0;

    /// Whether the TOML places the motion itself (any of `scale`, `offset`, `reach`, `yaw`):
    /// then the automatic placement search is skipped.
    pub fn is_given(&self) -> bool {
        self.scale.is_some() || self.offset.is_some() || self.reach.is_some() || self.yaw.is_some()
    }

    /// Where given: a scale within (0, 100], a reach within [0.05, 1.5], an offset within
    /// ±100 m per axis, a yaw within ±π (the ranges [`crate::retarget::RetargetSettings::validate`] holds the
    /// job's placement to).
    ///
    /// # Errors
    /// The first value out of range, named as its key.
    pub fn validate(&self) -> Result<(), crate::settings::InvalidSetting> {
        use crate::settings::within;
        if let Some(v) = self.scale {
            within("[retarget] scale", v, 1e-6, 100.0, "within (0, 100]")?;
        }
        if let Some(v) = self.reach {
            within("[retarget] reach", v, 0.05, 1.5, "within [0.05, 1.5]")?;
        }
        for (axis, v) in ["x", "y", "z"].iter().zip(self.offset.unwrap_or_default()) {
            within(
                &format!("[retarget] offset {axis}"),
                v,
                -100.0,
                100.0,
                "within [-100, 100] m",
            )?;
        }
        if let Some(v) = self.yaw {
            let pi = std::f64::consts::PI;
            within("[retarget] yaw", v, -pi, pi, "within [-pi, pi] rad")?;
        }
        Ok(())
    }
}

/// One joint's entry in `[limits.joints]`: any of velocity (only tighter than the URDF's is
/// useful; used where the URDF gives none), acceleration, jerk.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct JointLimitConfig {
    /// Velocity limit (rad/s or m/s).
    #[serde(default)]
    pub velocity: Option<Real>,
    /// Acceleration limit (rad/s² or m/s²).
    #[serde(default)]
    pub acceleration: Option<Real>,
    /// Jerk limit (rad/s³ or m/s³).
    #[serde(default)]
    pub jerk: Option<Real>,
}

/// The optional `[limits]` table: what a written trajectory must stay within besides the
/// URDF's positions and velocities.
///
/// ```toml
/// [limits]
/// acceleration = 10.0          # every arm joint without its own entry
/// jerk = 5000.0
/// [limits.joints]
/// left_joint1 = { acceleration = 15.0, jerk = 7500.0 }
/// ```
///
/// Without a value: [`crate::trajectory::Limits::DEFAULT_REVOLUTE`] (and `_PRISMATIC`).
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LimitsConfig {
    /// Acceleration limit of every joint without its own.
    #[serde(default)]
    pub acceleration: Option<Real>,
    /// Jerk limit of every joint without its own.
    #[serde(default)]
    pub jerk: Option<Real>,
    /// Velocity limit of every joint whose URDF gives none and that has no entry of its own.
    #[serde(default)]
    pub velocity: Option<Real>,
    /// Per joint.
    #[serde(default)]
    pub joints: std::collections::BTreeMap<String, JointLimitConfig>,
}

/// The TOML arm configuration.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// Robot name.
    pub name: String,
    /// URDF path, relative to the TOML file or absolute.
    pub urdf: PathBuf,
    /// Left arm.
    pub left: ArmConfig,
    /// Right arm.
    pub right: ArmConfig,
    /// Collision settings.
    #[serde(default)]
    pub collision: CollisionConfig,
    /// Retargeting placement.
    #[serde(default)]
    pub retarget: RetargetConfig,
    /// Acceleration and jerk limits of the trajectories.
    #[serde(default)]
    pub limits: LimitsConfig,
}

impl RobotConfig {
    /// Parses a configuration; a relative URDF path is resolved against `path`'s folder
    /// (`path` also names the file in messages).
    ///
    /// # Errors
    /// Malformed TOML.
    pub fn from_str_at(text: &str, path: &Path) -> Result<Self, RobotError> {
        let mut cfg: RobotConfig = toml::from_str(text).map_err(|e| RobotError::Config {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let folder = path.parent().unwrap_or(Path::new("."));
        if cfg.urdf.is_relative() {
            cfg.urdf = folder.join(&cfg.urdf);
        }
        if let Some(srdf) = &mut cfg.collision.srdf {
            if srdf.is_relative() {
                *srdf = folder.join(&*srdf);
            }
            cfg.collision.srdf_pairs = read_srdf_pairs(srdf)?;
        }
        Ok(cfg)
    }

    /// Reads a configuration; the URDF path is resolved against the TOML's folder.
    ///
    /// # Errors
    /// A missing file or malformed TOML.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, RobotError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| RobotError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_str_at(&text, path)
    }
}

/// The robots that ship inside the crate (their TOML and URDF are compiled in, so an
/// installed binary needs no files beside it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BundledRobot {
    /// The anthropomorphic dual arm (`robots/dual_anthro.*`): 7 DoF per arm, upper arm
    /// 0.22 m, forearm 0.28 m — the default robot of every command.
    #[default]
    DualAnthro,
    /// Two Franka Emika Panda arms on a torso (`robots/dual_panda.*`).
    DualPanda,
}

impl BundledRobot {
    /// Every bundled robot.
    pub const ALL: [Self; 2] = [Self::DualAnthro, Self::DualPanda];

    /// The TOML's and the URDF's text, and the names they are known by.
    pub(crate) fn files(self) -> (&'static str, &'static str, &'static str) {
        match self {
            Self::DualAnthro => (
                include_str!("../../robots/dual_anthro.toml"),
                include_str!("../../robots/dual_anthro.urdf"),
                "dual_anthro",
            ),
            Self::DualPanda => (
                include_str!("../../robots/dual_panda.toml"),
                include_str!("../../robots/dual_panda.urdf"),
                "dual_panda",
            ),
        }
    }

    /// Its name: `dual_anthro` or `dual_panda`.
    pub fn name(self) -> &'static str {
        self.files().2
    }

    /// The name a path of this robot is given in messages and reports: `bundled/<name>.toml`.
    pub fn path(self) -> PathBuf {
        PathBuf::from(format!("bundled/{}.toml", self.files().2))
    }

    /// Loads the robot from the compiled-in files.
    ///
    /// ```
    /// use bimanual::robot::BundledRobot;
    ///
    /// let robot = BundledRobot::DualAnthro.load()?;
    /// assert_eq!(robot.left.chain.dof(), 7);
    /// # Ok::<(), bimanual::robot::RobotError>(())
    /// ```
    ///
    /// # Errors
    /// None for the files as shipped (a test loads both); the type is that of any robot.
    pub fn load(self) -> Result<DualArm, RobotError> {
        // The compiled-in files never change: parsed once per process, then copied (a
        // URDF's XML parse is most of a robot's loading; a batch or a bench loads it per job).
        static LOADED: [OnceLock<DualArm>; 2] = [OnceLock::new(), OnceLock::new()];
        let cell = &LOADED[match self {
            Self::DualAnthro => 0,
            Self::DualPanda => 1,
        }];
        if let Some(robot) = cell.get() {
            return Ok(robot.clone());
        }
        let robot = self.parse()?;
        Ok(cell.get_or_init(|| robot).clone())
    }

    /// [`Self::load`]'s parse of the files.
    fn parse(self) -> Result<DualArm, RobotError> {
        let (toml_text, urdf_text, name) = self.files();
        let path = self.path();
        let config = RobotConfig::from_str_at(toml_text, &path)?;
        let model = RobotModel::from_str_at(urdf_text, Path::new(&format!("bundled/{name}.urdf")))?;
        DualArm::new(model, config, &path)
    }
}

/// One arm of a dual-arm robot: its compiled chain and its rest posture.
#[derive(Debug, Clone)]
pub struct Arm {
    /// The compiled chain, base → tip, in the world (root) frame.
    pub chain: KinematicChain,
    /// Rest posture, one value per chain joint.
    pub rest: Vec<Real>,
    /// The configuration it was built from.
    pub config: ArmConfig,
}

/// A dual-arm robot: the URDF tree, the two arms and the configuration.
#[derive(Debug, Clone)]
pub struct DualArm {
    /// The URDF tree.
    pub model: RobotModel,
    /// The configuration.
    pub config: RobotConfig,
    /// The left arm.
    pub left: Arm,
    /// The right arm.
    pub right: Arm,
    held: Vec<Real>,
    limits: Vec<crate::trajectory::Limits>,
}

impl DualArm {
    /// Loads the configuration, its URDF, and compiles both arms.
    ///
    /// # Errors
    /// Any loading error, an unknown link or joint in the configuration, arms that share a
    /// joint, or a rest posture outside the joint limits.
    pub fn from_config_file(path: impl AsRef<Path>) -> Result<Self, RobotError> {
        let path = path.as_ref();
        let config = RobotConfig::from_file(path)?;
        let model = RobotModel::from_file(&config.urdf)?;
        Self::new(model, config, path)
    }

    /// Builds from a loaded model and configuration (`config_path` is for messages).
    ///
    /// Kept whole: the TOML's fields checked against the model in the order a user reads the
    /// file (rest posture, held joints, both arms, shoulders and elbows, limits), each refusal
    /// naming its field; the parts share the held values and the error constructor.
    ///
    /// # Errors
    /// As [`Self::from_config_file`].
    pub fn new(model: RobotModel, config: RobotConfig, config_path: &Path) -> Result<Self, RobotError> {
        let bad = |message: String| RobotError::Config {
            path: config_path.to_path_buf(),
            message,
        };
        config.retarget.validate().map_err(|e| bad(e.to_string()))?;
        // Joints named in either rest posture hold those values everywhere (for instance a
        // torso joint above both bases); others are 0, or the middle of their range when 0 is
        // at or outside a limit (a Panda's joint 4 cannot be straight, and a joint parked at
        // its limit cannot move one way: TIAGo++'s elbow stayed at its lower limit).
        let mut held: Vec<Real> = model
            .joints
            .iter()
            .map(|j| match (j.limits.lower, j.limits.upper) {
                (Some(lo), Some(hi)) if lo >= 0.0 || hi <= 0.0 => 0.5 * (lo + hi),
                _ => 0.0,
            })
            .collect();
        for arm in [&config.left, &config.right] {
            for (name, &v) in &arm.rest {
                let j = model.joint(name).ok_or_else(|| RobotError::UnknownJoint {
                    joint: name.clone(),
                    known: crate::robot::error::short_list(
                        model.independent_joints().map(|j| model.joints[j].name.as_str()),
                    ),
                })?;
                if !v.is_finite() {
                    return Err(RobotError::NonFinite {
                        joint: name.clone(),
                        value: v,
                    });
                }
                // Every named joint, not only the arms': a held torso joint outside its range
                // would place both arms where the robot cannot be.
                if let (Some(lo), Some(hi)) = (model.joints[j].limits.lower, model.joints[j].limits.upper) {
                    if v < lo || v > hi {
                        return Err(bad(format!(
                            "rest position {v} of joint `{name}` is outside its limits [{lo}, {hi}]"
                        )));
                    }
                }
                held[j] = v;
            }
        }
        let build = |side: Side, arm: &ArmConfig| -> Result<Arm, RobotError> {
            let chain = KinematicChain::new(&model, &arm.base, &arm.tip, |j| held[j])?;
            if chain.dof() == 0 {
                return Err(bad(format!(
                    "the {} arm `{}` → `{}` has no movable joint",
                    side.name(),
                    arm.base,
                    arm.tip
                )));
            }
            let on_path = |l: usize| -> Result<bool, RobotError> {
                let (base, tip) = (model.link(&arm.base)?, model.link(&arm.tip)?);
                Ok(model.path(base, l).is_ok() && model.path(l, tip).is_ok())
            };
            for (key, link) in [("shoulder", &arm.shoulder), ("elbow", &arm.elbow)] {
                let Some(link) = link else { continue };
                // On the arm (between its base and tip), or fixed to a link that is: a link
                // of the other arm, or beyond a joint the arm does not move, does not move
                // with this arm's joints.
                let mut l = model.link(link)?;
                while !on_path(l)? {
                    match model.links[l].parent_joint {
                        Some(j) if !model.joints[j].kind.is_movable() => l = model.joints[j].parent,
                        _ => {
                            return Err(bad(format!(
                                "[{}] {key} = \"{link}\" is not a link of the {} arm (between `{}` and `{}`, or fixed to one)",
                                side.name(),
                                side.name(),
                                arm.base,
                                arm.tip
                            )))
                        }
                    }
                }
            }
            if let Some(a) = arm.tool_axis {
                let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
                if !(n.is_finite() && n > 1e-9) {
                    return Err(bad(format!(
                        "the {} arm's tool_axis {a:?} is not a direction (finite, not zero)",
                        side.name()
                    )));
                }
            }
            let rest: Vec<Real> = chain.joints().iter().map(|j| held[j.model_index]).collect();
            for (j, &v) in chain.joints().iter().zip(&rest) {
                if let (Some(lo), Some(hi)) = (j.limits.lower, j.limits.upper) {
                    if v < lo || v > hi {
                        return Err(bad(format!(
                            "rest position {v} of joint `{}` is outside its limits [{lo}, {hi}]",
                            j.name
                        )));
                    }
                }
            }
            Ok(Arm {
                chain,
                rest,
                config: arm.clone(),
            })
        };
        let left = build(Side::Left, &config.left)?;
        let right = build(Side::Right, &config.right)?;
        if let Some(shared) = left
            .chain
            .joints()
            .iter()
            .find(|j| right.chain.joint_index(&j.name).is_ok())
        {
            return Err(bad(format!(
                "joint `{}` is on both arms; choose bases below the shared part (a torso joint belongs to neither arm)",
                shared.name
            )));
        }
        for pair in &config.collision.ignore {
            for l in pair {
                model.link(l)?;
            }
        }
        let limits = timing_limits(
            &config.limits,
            left.chain.joints().iter().chain(right.chain.joints()),
        )
        .map_err(|m| bad(format!("[limits]: {m}")))?;
        Ok(Self {
            model,
            config,
            left,
            right,
            held,
            limits,
        })
    }

    /// Per joint of [`Self::joints`], the limits a written trajectory stays within: positions
    /// and velocities of the URDF, accelerations and jerks of the TOML's `[limits]` (else the
    /// documented defaults).
    pub fn timing_limits(&self) -> &[crate::trajectory::Limits] {
        &self.limits
    }

    /// [`Self::timing_limits`] of the joints `names`, in that order (a written trajectory's
    /// columns).
    ///
    /// # Errors
    /// [`RobotError::UnknownJoint`] for a name that is not an arm joint of this robot.
    pub fn timing_limits_of(&self, names: &[String]) -> Result<Vec<crate::trajectory::Limits>, RobotError> {
        let arm: Vec<&str> = self.joints().map(|j| j.name.as_str()).collect();
        names
            .iter()
            .map(|n| {
                arm.iter()
                    .position(|a| a == n)
                    .map(|i| self.limits[i])
                    .ok_or_else(|| RobotError::UnknownJoint {
                        joint: n.clone(),
                        known: format!("the arm joints of robot {}: {}", self.config.name, arm.join(", ")),
                    })
            })
            .collect()
    }

    /// Whether joint `j`'s (in the order of [`Self::joints`]) `"velocity"`, `"acceleration"`
    /// or `"jerk"` limit is the crate's default ([`crate::trajectory::Limits::DEFAULT_REVOLUTE`]
    /// and the prismatic one): neither the URDF nor the TOML's `[limits]` gives it.
    pub fn limit_is_default(&self, j: usize, limit: &str) -> bool {
        let Some(joint) = self.joints().nth(j) else {
            return false;
        };
        let c = &self.config.limits;
        let own = c.joints.get(&joint.name);
        match limit {
            "velocity" => {
                joint.limits.velocity.is_none() && own.and_then(|o| o.velocity).or(c.velocity).is_none()
            }
            "acceleration" => own.and_then(|o| o.acceleration).or(c.acceleration).is_none(),
            "jerk" => own.and_then(|o| o.jerk).or(c.jerk).is_none(),
            _ => false,
        }
    }

    /// The rest posture of both arms, in the order of [`Self::joints`].
    pub fn rest_posture(&self) -> Vec<Real> {
        self.left.rest.iter().chain(&self.right.rest).copied().collect()
    }

    /// One arm.
    pub fn arm(&self, side: Side) -> &Arm {
        match side {
            Side::Left => &self.left,
            Side::Right => &self.right,
        }
    }

    /// The joints of both arms, left then right, in chain order: the column order of the
    /// IK's variables and of the trajectories.
    pub fn joints(&self) -> impl Iterator<Item = &crate::robot::ChainJoint> {
        self.left.chain.joints().iter().chain(self.right.chain.joints())
    }

    /// The value at which joint `j` of the model is held when it is on neither arm (and the
    /// rest value of arm joints).
    pub fn held_value(&self, j: usize) -> Real {
        self.held[j]
    }

    /// The link that plays the arm's shoulder: `shoulder` of its TOML, else the child link of
    /// its first movable joint (else its base).
    pub fn shoulder_link(&self, side: Side) -> &str {
        let arm = self.arm(side);
        arm.config.shoulder.as_deref().unwrap_or_else(|| {
            arm.chain
                .segment_links()
                .first()
                .map_or(arm.chain.base_link(), |&l| self.model.links[l].name.as_str())
        })
    }

    /// The link that plays the arm's elbow: `elbow` of its TOML, else, by geometry at the rest
    /// posture, the chain link between the shoulder and the tip that best splits the arm: the
    /// one farthest from the nearer of the two (the first such link, where several sit at the
    /// elbow). A joint count would pick PR2's upper-arm roll link (0.10 m from the shoulder).
    pub fn elbow_link(&self, side: Side) -> &str {
        let arm = self.arm(side);
        if let Some(e) = arm.config.elbow.as_deref() {
            return e;
        }
        let segs = arm.chain.segment_links();
        let at = |l: usize| {
            self.model
                .pose_between(self.model.root, l, |j| self.held[j])
                .map(|p| p.translation.vector)
                .ok()
        };
        let shoulder = self.model.link(self.shoulder_link(side)).ok().and_then(at);
        let tip = self.model.link(arm.chain.tip_link()).ok().and_then(at);
        let best = match (shoulder, tip) {
            (Some(s), Some(t)) => segs
                .iter()
                .filter_map(|&l| at(l).map(|p| (l, (p - s).norm().min((t - p).norm()))))
                .fold(None, |best: Option<(usize, Real)>, (l, d)| match best {
                    Some((_, bd)) if bd >= d - 1e-9 => best,
                    _ => Some((l, d)),
                })
                .map(|(l, _)| l),
            _ => None,
        };
        best.or_else(|| segs.get(segs.len() / 2).copied())
            .map_or(arm.chain.base_link(), |l| self.model.links[l].name.as_str())
    }

    /// Where link `name` sits on the arm's chain (segment and offset), if it moves with it.
    ///
    /// # Errors
    /// [`RobotError::UnknownLink`] for a name not in the model.
    pub fn anchor(&self, side: Side, name: &str) -> Result<Option<crate::robot::LinkAnchor>, RobotError> {
        let link = self.model.link(name)?;
        Ok(self
            .arm(side)
            .chain
            .anchors(&self.model, |j| self.held_value(j))
            .into_iter()
            .find(|a| a.link == link))
    }
}

/// The limits of the arm joints from the URDF and `[limits]`; an entry for a joint on neither
/// arm, or a value that is not finite and positive, is an error naming it.
fn timing_limits<'a>(
    config: &LimitsConfig,
    joints: impl Iterator<Item = &'a crate::robot::ChainJoint>,
) -> Result<Vec<crate::trajectory::Limits>, String> {
    use crate::robot::JointKind;
    use crate::trajectory::Limits;
    let joints: Vec<_> = joints.collect();
    for (what, value) in [
        ("velocity", config.velocity),
        ("acceleration", config.acceleration),
        ("jerk", config.jerk),
    ] {
        if let Some(v) = value.filter(|v| !(v.is_finite() && *v > 0.0 && *v < 1e12)) {
            return Err(format!("{what} = {v} must be finite and positive"));
        }
    }
    if let Some(unknown) = config
        .joints
        .keys()
        .find(|n| !joints.iter().any(|j| &j.name == *n))
    {
        return Err(format!(
            "`{unknown}` is not a joint of either arm (arm joints: {})",
            crate::robot::error::short_list(joints.iter().map(|j| j.name.as_str()))
        ));
    }
    joints
        .iter()
        .map(|j| {
            let own = config.joints.get(&j.name).copied().unwrap_or_default();
            let [v, a, k] = if j.kind == JointKind::Prismatic {
                Limits::DEFAULT_PRISMATIC
            } else {
                Limits::DEFAULT_REVOLUTE
            };
            let urdf_velocity = j.limits.velocity;
            let limits = Limits {
                lower: j.limits.lower,
                upper: j.limits.upper,
                velocity: match (own.velocity, urdf_velocity) {
                    (Some(o), Some(u)) => o.min(u),
                    (Some(o), None) => o,
                    (None, Some(u)) => u,
                    (None, None) => config.velocity.unwrap_or(v),
                },
                acceleration: own.acceleration.or(config.acceleration).unwrap_or(a),
                jerk: own.jerk.or(config.jerk).unwrap_or(k),
            };
            limits.validate(&j.name).map_err(|e| e.to_string())?;
            Ok(limits)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bundled_robot_loaded_again_is_its_files_parsed_anew() {
        // Every load after the first copies the process's parse: each must be what parsing
        // the compiled-in files gives (all fields, through Debug, which prints every f64 so
        // that it reads back to the same bits).
        for robot in BundledRobot::ALL {
            let fresh = format!("{:?}", robot.parse().unwrap());
            for _ in 0..2 {
                assert_eq!(format!("{:?}", robot.load().unwrap()), fresh, "{robot:?}");
            }
        }
    }
}
