//! The whole job, and the only place that chains the stages:
//!
//! ```text
//! recordings ─ skeleton::read_recording ─► prep (gaps, repetitions, resampling) ─► ArmDemo
//!   ─ correction::correct (two-loop BLF-DMP) ─► Corrected (Skeleton<Trajectory>)
//!   ─ retarget::retarget ─► PerArm<ik::ArmTarget> per sample
//!   ─ ik::track (one QP per step, both arms) ─► ik::Tracked
//!   ─ trajectory::JointTrajectory (timing, velocity limits) ─► Report with its Verdict
//! ```
//!
//! A [`Job`] says what to run (recordings, robot, settings); it deserialises from TOML or
//! JSON, with every field optional. [`run`] returns the typed result of every stage
//! ([`JobResult`]); [`human`] runs the human side alone; [`write_outputs`] writes the files of
//! `bimanual retarget`. Settings are validated before any work ([`Job::validate`]).
//!
//! ```
//! use bimanual::pipeline::{run, Job};
//!
//! // The bundled demonstrations onto the bundled anthropomorphic dual arm.
//! let result = run(&Job::default())?;
//! assert!(result.report.robot.verdict.ok, "{:?}", result.report.robot.verdict);
//! // Timed along its path at 100 Hz, rest to rest, and checked from its positions.
//! assert!(result.report.robot.trajectory.check.ok);
//! # Ok::<(), bimanual::pipeline::PipelineError>(())
//! ```

mod approach;
mod around;
mod fidelity;
mod generate;
mod grip;
mod placement;
mod report;
mod slower;
mod write;

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::arms::{Links, PerArm, Side, Skeleton};
use crate::correction::{correct, Corrected, CorrectionError, CorrectionSettings, HumanReport};
use crate::dmp::Trajectory;
use crate::ik::{ArmTarget, Start, StepSettings, TrackError, TrackSettings, Tracked};
use crate::output::OutputError;
pub use crate::retarget::Mapping;
use crate::retarget::{placed_skeleton, retarget, RetargetSettings, RobotArmGeometry};
use crate::robot::{BundledRobot, CollisionModel, DualArm, RetargetConfig, RobotError};
use crate::settings::{self, InvalidSetting};
use crate::skeleton::prep::{
    complete_stretch, estimate_lengths, raw_link_lengths, resample, segment_repetitions, ArmDemo,
    PrepSettings,
};
use crate::skeleton::{read_recording, synth, Format, Recording, SkeletonError};
use crate::spline::{resample_paths, ResampleError};
use crate::trajectory::param::{self, JointPath, Timed, TimingOptions};
use crate::trajectory::{JointTrajectory, TrajectoryError};
use crate::Real;

pub use around::Detour;
pub use fidelity::{
    Fidelity, ReversalCount, Reversals, FIDELITY_WARN_ERROR, FIDELITY_WARN_TRAVEL, REVERSAL_HYSTERESIS,
};
pub use generate::{
    check_feasibility, generate, generate_cancellable, generate_with, object_csv, Checked, EndCheck,
    Feasibility, GenerateJob, GenerateReport, Generated, ObjectFigures, ObjectPose, ObjectPoseError,
    ObstacleClearance, ObstacleReport, Request, SkillSummary,
};
pub use placement::{Grip, PlacementReport, PlainMiss, SCALE_FLOOR};
pub use report::{
    EeDistance, ErrorStats, EstimatedLengths, FacingYield, FailureReport, InputReport, InputsReport, Miss,
    MissKind, RefusalReport, RefusedRobot, Report, RobotReport, TimingReport, Verdict, MAX_BOX_ROTATION,
    YIELD_ANGLE,
};
pub use slower::{LostTime, Slower, SLOWER_WARN};
pub use write::{
    replay_of_run, replay_steps, write_generated, write_generated_with, write_human, write_outputs,
    write_outputs_with, write_refusal, WriteOptions,
};

/// Where the robot comes from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RobotSource {
    /// One that ships inside the crate.
    Bundled(BundledRobot),
    /// A TOML arm configuration beside its URDF.
    File(PathBuf),
}

impl Default for RobotSource {
    fn default() -> Self {
        Self::Bundled(BundledRobot::default())
    }
}

impl RobotSource {
    /// Loads the robot.
    ///
    /// # Errors
    /// [`RobotError`].
    pub fn load(&self) -> Result<DualArm, RobotError> {
        match self {
            Self::Bundled(b) => b.load(),
            Self::File(p) => DualArm::from_config_file(p),
        }
    }

    /// `bundled:<name>` or the TOML's path (made absolute when it exists), as
    /// `report.json`'s `robot.config` gives it and [`Self::parse`] reads it back.
    pub fn describe(&self) -> String {
        match self {
            Self::Bundled(b) => format!("bundled:{}", b.name()),
            Self::File(p) => std::fs::canonicalize(p)
                .unwrap_or_else(|_| p.clone())
                .display()
                .to_string(),
        }
    }

    /// Reads `bundled:<name>` or a TOML path (relative paths are taken relative to `base`).
    ///
    /// # Errors
    /// [`UnknownBundledRobot`], which names the robots there are.
    pub fn parse(base: &Path, text: &str) -> Result<Self, UnknownBundledRobot> {
        let text = text.trim();
        match text.strip_prefix("bundled:") {
            Some(name) => BundledRobot::ALL
                .into_iter()
                .find(|b| b.name() == name)
                .map(Self::Bundled)
                .ok_or_else(|| UnknownBundledRobot { name: name.into() }),
            None => {
                let p = Path::new(text);
                Ok(Self::File(if p.is_absolute() {
                    p.to_path_buf()
                } else {
                    base.join(p)
                }))
            }
        }
    }
}

/// A `bundled:<name>` that names no bundled robot.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown bundled robot `{name}` ({})", BundledRobot::ALL.map(BundledRobot::name).join(", "))]
pub struct UnknownBundledRobot {
    /// The name given.
    pub name: String,
}

/// The link lengths the correction holds. As text (`--links`, a manifest's `links`):
/// `auto`, or `UPPER,FOREARM` in metres (`UPPER/FOREARM` is read too, so that a CSV manifest
/// needs no quotes); [`std::fmt::Display`] writes what [`std::str::FromStr`] reads.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LinkLengths {
    /// Medians of the recordings (per arm).
    Auto,
    /// Given, the same for both arms (m).
    Given {
        /// Shoulder to elbow.
        upper_arm: Real,
        /// Elbow to wrist.
        forearm: Real,
    },
}

/// The human side's settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HumanSettings {
    /// Distance between the wrists while holding the object (m); `None` (or `"none"`) for no
    /// object.
    #[serde(deserialize_with = "box_width_or_none")]
    pub box_width: Option<Real>,
    /// Margin `h` (m).
    pub margin: Real,
    /// Link lengths.
    pub links: LinkLengths,
    /// Gap filling, repetitions and resampling of the recordings.
    pub prep: PrepSettings,
}

impl Default for HumanSettings {
    /// The bundled demonstrations' box and links ([`crate::skeleton::synth`]), margin 1 cm.
    fn default() -> Self {
        use crate::skeleton::synth::{BOX_WIDTH, FOREARM, UPPER_ARM};
        Self {
            box_width: Some(BOX_WIDTH),
            margin: 0.01,
            links: LinkLengths::Given {
                upper_arm: UPPER_ARM,
                forearm: FOREARM,
            },
            prep: PrepSettings::default(),
        }
    }
}

/// [`HumanSettings::box_width`] as text (`--box-width`, a manifest's `box_width`, a job
/// TOML's string): metres, or `none` for no object. [`std::fmt::Display`] writes what
/// [`std::str::FromStr`] reads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxWidth(pub Option<Real>);

impl Default for BoxWidth {
    fn default() -> Self {
        Self(HumanSettings::default().box_width)
    }
}

impl std::str::FromStr for BoxWidth {
    type Err = InvalidSetting;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let s = s.trim();
        if s == "none" {
            return Ok(Self(None));
        }
        s.parse::<Real>()
            .ok()
            .filter(|v| v.is_finite())
            .map(|v| Self(Some(v)))
            .ok_or_else(|| InvalidSetting::new("box width", s, "a number of metres or `none`"))
    }
}

impl std::fmt::Display for BoxWidth {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.0 {
            Some(v) => write!(f, "{v}"),
            None => f.write_str("none"),
        }
    }
}

impl std::str::FromStr for LinkLengths {
    type Err = InvalidSetting;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let s = s.trim();
        if s == "auto" {
            return Ok(Self::Auto);
        }
        let bad = || InvalidSetting::new("links", s, "`auto` or `UPPER,FOREARM` in metres");
        let (u, f) = s.split_once(',').or_else(|| s.split_once('/')).ok_or_else(bad)?;
        let length = |t: &str| t.trim().parse::<Real>().ok().filter(|v| v.is_finite());
        Ok(Self::Given {
            upper_arm: length(u).ok_or_else(bad)?,
            forearm: length(f).ok_or_else(bad)?,
        })
    }
}

impl std::fmt::Display for LinkLengths {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Auto => f.write_str("auto"),
            Self::Given { upper_arm, forearm } => write!(f, "{upper_arm},{forearm}"),
        }
    }
}

impl std::str::FromStr for Orientation {
    type Err = InvalidSetting;

    /// `auto`, `facing` or `free` (as in a job TOML).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim() {
            "auto" => Ok(Self::Auto),
            "facing" => Ok(Self::Facing),
            "free" => Ok(Self::Free),
            other => Err(InvalidSetting::new(
                "orientation",
                other,
                "`auto`, `facing` or `free`",
            )),
        }
    }
}

impl std::fmt::Display for Orientation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Auto => "auto",
            Self::Facing => "facing",
            Self::Free => "free",
        })
    }
}

/// A number, or text as [`BoxWidth`] reads it (`"none"`), or null.
fn box_width_or_none<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<Real>, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Raw {
        Number(Real),
        Text(String),
        Null(()),
    }
    match Raw::deserialize(d)? {
        Raw::Number(v) => Ok(Some(v)),
        Raw::Text(t) => t
            .parse::<BoxWidth>()
            .map(|b| b.0)
            .map_err(serde::de::Error::custom),
        Raw::Null(()) => Ok(None),
    }
}

/// Orientation targets of the tips.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Orientation {
    /// `Facing` when a box is carried, `Free` otherwise.
    #[default]
    Auto,
    /// Palms facing each other along the hand-to-hand axis.
    Facing,
    /// Position only.
    Free,
}

/// The IK's weights and limits that a user sets.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IkSettings {
    /// Orientation targets.
    pub orientation: Orientation,
    /// Weight of the orientation task relative to the position task (1).
    pub orientation_weight: Real,
    /// Weight of the posture task (towards the rest posture).
    pub posture_weight: Real,
    /// Weight of the elbow task.
    pub elbow_weight: Real,
    /// Weight of the smoothness task (the step's end posture towards the previous step's
    /// motion continued): keeps the redundant joints from reversing at every step.
    pub smoothness_weight: Real,
    /// Weight of the step's motion in the damped pass ([`DampedPass`]): the run's path is
    /// tracked again with it, and that pass written where it holds what the first held (0:
    /// no damped pass).
    pub motion_weight: Real,
    /// Arm–arm distance kept by the linearised collision constraint (m).
    pub safety_distance: Real,
    /// Closest arm–arm body pairs constrained per QP (0: no constraint).
    pub max_pairs: usize,
    /// QP iterations per time step at most.
    pub iterations: usize,
}

impl Default for IkSettings {
    fn default() -> Self {
        Self {
            orientation: Orientation::Auto,
            orientation_weight: 0.1,
            posture_weight: 1e-5,
            elbow_weight: 1e-4,
            smoothness_weight: 1e-3,
            motion_weight: MOTION_WEIGHT,
            safety_distance: 0.02,
            max_pairs: 4,
            iterations: 10,
        }
    }
}

/// How the trajectory is timed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Timing {
    /// The demonstration's clock, slowed down uniformly (by factors of 1.25, up to
    /// `max_slowdown`) while the robot lags the human at its velocity limits.
    #[default]
    Auto,
    /// The demonstration's clock.
    Demo,
}

/// Timing settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TimingSettings {
    /// The clock.
    pub mode: Timing,
    /// The largest slow-down `Auto` may apply.
    pub max_slowdown: Real,
    /// Rate of the written trajectory (Hz), after all timing; the corrected paths are
    /// resampled to it for the tracking too. `None`: [`TimingSettings::DEFAULT_RATE`].
    pub rate: Option<Real>,
}

impl TimingSettings {
    /// The written rate when none is given (Hz): fine enough that a controller needs no
    /// interpolation of its own and that the positions' differences match the stated
    /// velocities to a small fraction of the limits (at a Kinect's 30 Hz they need not).
    pub const DEFAULT_RATE: Real = 100.0;
}

impl Default for TimingSettings {
    fn default() -> Self {
        Self {
            mode: Timing::Auto,
            max_slowdown: 4.0,
            rate: None,
        }
    }
}

/// One whole job: recordings → trajectory.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Job {
    /// Recording files; empty (and no `recordings`): the bundled demonstrations.
    pub demos: Vec<PathBuf>,
    /// Recordings already read (used instead of `demos` when not empty).
    #[serde(skip)]
    pub recordings: Vec<Recording>,
    /// Force the format instead of detecting it.
    pub format: Option<Format>,
    /// Body to read (NTU body id, PKU person 0/1) instead of the main one.
    pub body: Option<u64>,
    /// The robot.
    pub robot: RobotSource,
    /// The human side.
    pub human: HumanSettings,
    /// The IK.
    pub ik: IkSettings,
    /// The timing of the written trajectory.
    pub timing: TimingSettings,
    /// Search the placement of the human motion on the robot and the palm axes (where the
    /// robot TOML does not give them).
    pub placement: Placement,
    /// How the human motion is mapped onto the robot (body-relative by default).
    pub mapping: Mapping,
}

/// Whether the placement is searched.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Placement {
    /// Searched (module `placement`), unless the robot TOML's `[retarget]` gives it.
    #[default]
    Auto,
    /// The plain automatic scale at the robot's shoulders, and the TOML's tool axes (z).
    Off,
}

impl Job {
    /// Every setting in range (the robot's `[retarget]` table is checked once it is loaded).
    ///
    /// # Errors
    /// The first value out of range, by name.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        self.correction_settings(None)?.validate()?;
        self.human.prep.validate()?;
        self.track_settings(true, true).validate()?;
        settings::non_negative("motion_weight", self.ik.motion_weight)?;
        settings::within(
            "max_slowdown",
            self.timing.max_slowdown,
            1.0,
            100.0,
            "within [1, 100]",
        )?;
        if let Some(rate) = self.timing.rate {
            settings::within("rate", rate, 1e-3, 10_000.0, "within (0, 10000] Hz")?;
        }
        Ok(())
    }

    /// The correction's settings (`estimated` fills `LinkLengths::Auto`; `None`: the defaults,
    /// for validation).
    fn correction_settings(
        &self,
        estimated: Option<(PerArm<Real>, PerArm<Real>)>,
    ) -> Result<CorrectionSettings, InvalidSetting> {
        let (upper_arm, forearm) = match (self.human.links, estimated) {
            (LinkLengths::Given { upper_arm, forearm }, _) => {
                (PerArm::both(upper_arm), PerArm::both(forearm))
            }
            (LinkLengths::Auto, Some(e)) => e,
            (LinkLengths::Auto, None) => {
                let d = CorrectionSettings::default();
                (d.upper_arm, d.forearm)
            }
        };
        Ok(CorrectionSettings {
            margin: self.human.margin,
            upper_arm,
            forearm,
            box_width: self.human.box_width,
            ..CorrectionSettings::default()
        })
    }

    /// Whether the tips track the palms-facing orientation.
    fn facing(&self) -> bool {
        match self.ik.orientation {
            Orientation::Auto => self.human.box_width.is_some(),
            Orientation::Facing => true,
            Orientation::Free => false,
        }
    }

    /// The tracker's settings for this job.
    fn track_settings(&self, facing: bool, holding: bool) -> TrackSettings {
        let ik = &self.ik;
        TrackSettings {
            step: StepSettings {
                orientation_weight: if facing { ik.orientation_weight } else { 0.0 },
                posture_weight: ik.posture_weight,
                elbow_weight: ik.elbow_weight,
                smoothness_weight: ik.smoothness_weight,
                hold_relative: holding,
                hold_relative_orientation: holding && facing,
                safety_distance: ik.safety_distance,
                max_pairs: ik.max_pairs,
                ..StepSettings::default()
            },
            iterations: ik.iterations,
            ..TrackSettings::default()
        }
    }
}

/// A job's cancellation, shared between the thread that runs it and any other: after
/// [`Self::cancel`] the job stops at its next tracked step (of the run or of a placement
/// candidate) or its next stage, and returns [`PipelineError::Cancelled`]; nothing else
/// changes. Clones share the flag.
#[derive(Debug, Clone, Default)]
pub struct Cancel(std::sync::Arc<std::sync::atomic::AtomicBool>);

impl Cancel {
    /// Asks the job to stop.
    pub fn cancel(&self) {
        self.0.store(true, std::sync::atomic::Ordering::Relaxed);
    }

    /// Whether [`Self::cancel`] was called.
    pub fn is_cancelled(&self) -> bool {
        self.0.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// The flag itself, for the tracking's approach ([`crate::ik::Start::stop`]).
    pub(crate) fn flag(&self) -> &std::sync::atomic::AtomicBool {
        &self.0
    }

    /// [`PipelineError::Cancelled`] once cancelled.
    pub(crate) fn check(&self) -> Result<(), PipelineError> {
        if self.is_cancelled() {
            Err(PipelineError::Cancelled)
        } else {
            Ok(())
        }
    }
}

/// Why a job could not run. [`Self::is_bad_input`] tells bad input (exit status 2) from an
/// internal failure (1).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PipelineError {
    /// A recording could not be read.
    #[error(transparent)]
    Skeleton(#[from] SkeletonError),
    /// The robot could not be loaded.
    #[error(transparent)]
    Robot(#[from] RobotError),
    /// A setting out of range.
    #[error("invalid setting: {0}")]
    Settings(#[from] InvalidSetting),
    /// A recording with too few complete frames. Give a longer recording, or one where both
    /// arms are seen.
    #[error("{file}: {frames} frames with all six arm joints; at least 10 are needed")]
    TooShort {
        /// The recording.
        file: PathBuf,
        /// Complete frames found.
        frames: usize,
    },
    /// `links = auto` but a link is never seen. Give the lengths.
    #[error("links auto: no frame with both joints of the {link} tracked; give the lengths instead")]
    NoLinkEstimate {
        /// The link.
        link: &'static str,
    },
    /// The box is wider than the robot's two arms can span at all: no placement can hold it.
    /// Give a narrower box (`--box-width`), or none.
    #[error(
        "the box is {width:.3} m wide, but {robot}'s tips are at most {span:.3} m apart (shoulders {shoulders:.3} m apart, reaches {left_reach:.3} + {right_reach:.3} m): no placement can hold it; give a narrower --box-width, or none"
    )]
    BoxTooWide {
        /// The robot.
        robot: String,
        /// The box width asked (m).
        width: Real,
        /// The largest possible distance between the tips (m).
        span: Real,
        /// Distance between the shoulder points (m).
        shoulders: Real,
        /// The left arm's reach (m).
        left_reach: Real,
        /// The right arm's reach (m).
        right_reach: Real,
    },
    /// The correction failed.
    #[error(transparent)]
    Correction(#[from] CorrectionError),
    /// The paths could not be resampled to the rate.
    #[error("rate: {0}")]
    Resample(#[from] ResampleError),
    /// The tracker failed.
    #[error(transparent)]
    Track(#[from] TrackError),
    /// The trajectory could not be built.
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
    /// An output could not be written.
    #[error(transparent)]
    Write(#[from] OutputError),
    /// The replay page could not be built.
    #[error("replay: {0}")]
    Replay(#[from] crate::replay::ReplayError),
    /// A generated carry puts a hand beyond its arm's reach (`bimanual generate`): no
    /// tracking can hold it. Give a start and goal nearer the robot's shoulders.
    #[error(
        "the carry cannot work on {robot}: at t = {time:.2} s the {arm} hand is {distance:.3} m from its shoulder, beyond the arm's reach of {reach:.3} m; give a start and goal nearer the robot's shoulders (its root frame)"
    )]
    OutOfReach {
        /// The robot.
        robot: String,
        /// The sample where a hand is farthest beyond its reach (s from the start).
        time: Real,
        /// The arm.
        arm: &'static str,
        /// The hand's distance from its shoulder point (m).
        distance: Real,
        /// The arm's reach (m).
        reach: Real,
    },
    /// A skill could not be rolled out (`bimanual generate`).
    #[error("skill: {0}")]
    Skill(crate::skill::SkillError),
    /// The job was cancelled ([`Cancel`]).
    #[error("cancelled")]
    Cancelled,
}

impl PipelineError {
    /// A request the robot cannot carry out ([`Self::OutOfReach`]): a miss with a report
    /// ([`RefusalReport`]; exit status 3), neither bad input nor a failure.
    pub fn is_miss(&self) -> bool {
        matches!(self, Self::OutOfReach { .. })
    }

    /// Bad input or usage (exit status 2) rather than an internal failure (1).
    pub fn is_bad_input(&self) -> bool {
        match self {
            Self::Skeleton(_)
            | Self::Robot(_)
            | Self::Settings(_)
            | Self::TooShort { .. }
            | Self::NoLinkEstimate { .. }
            | Self::BoxTooWide { .. }
            | Self::Resample(_)
            | Self::Write(_)
            | Self::Replay(_) => true,
            Self::Correction(e) => matches!(e, CorrectionError::Settings(_)),
            Self::Track(e) => matches!(e, TrackError::Settings(_)),
            // Not bad input but a request the robot cannot carry out: a miss (exit 3).
            Self::Trajectory(_) | Self::Cancelled | Self::OutOfReach { .. } => false,
            Self::Skill(e) => generate::skill_is_bad_input(e),
        }
    }
}

/// What a running job reports, for a progress display.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Progress<'a> {
    /// A recording was read.
    Read {
        /// Its file.
        file: &'a Path,
        /// Its format.
        format: Format,
        /// Its frames.
        frames: usize,
    },
    /// The correction starts.
    Correcting {
        /// Demonstrations (repetitions) in all.
        demonstrations: usize,
        /// Recordings they came from.
        recordings: usize,
    },
    /// The placement search starts.
    Placing,
    /// A tracking pass starts at a clock factor.
    Tracking {
        /// Samples to track.
        steps: usize,
        /// The clock's slow-down factor.
        slowdown: Real,
    },
    /// The damped pass ([`DampedPass`]) starts: the same samples, at the clock chosen.
    Damping {
        /// Samples to track.
        steps: usize,
    },
    /// A sample was tracked.
    Tracked {
        /// Its index.
        step: usize,
    },
    /// The tracked path is being timed along itself.
    Timing,
    /// The robot lagged at its velocity limits: the clock is slowed and tracking starts again.
    SlowingDown {
        /// Steps that lagged.
        lagging: usize,
        /// The factor tried next.
        slowdown: Real,
    },
}

/// The human side: what was read, the demonstrations, the correction and its figures.
#[derive(Debug, Clone)]
pub struct HumanStage {
    /// Per recording: what was read and kept.
    pub inputs: Vec<InputReport>,
    /// The aligned demonstrations (repetitions) the DMPs learned from.
    pub demonstrations: Vec<ArmDemo>,
    /// Link lengths and wrist distance estimated from the recordings.
    pub estimated: Links<Option<Real>>,
    /// Each link's raw lengths over the recordings' frames.
    pub raw: Links<Vec<Real>>,
    /// Plain and corrected paths, and the settings used.
    pub corrected: Corrected,
    /// The `human` section of the report.
    pub report: HumanReport,
}

impl HumanStage {
    /// The `inputs` section of the report.
    pub fn inputs_report(&self) -> InputsReport {
        let e = &self.estimated;
        InputsReport {
            inputs: self.inputs.clone(),
            demonstrations: self.demonstrations.len(),
            estimated_lengths: EstimatedLengths {
                left_upper_arm: e.upper_arm.left,
                left_forearm: e.forearm.left,
                right_upper_arm: e.upper_arm.right,
                right_forearm: e.forearm.right,
                wrist_distance: e.wrists,
            },
            settings: self.corrected.settings,
        }
    }
}

/// Everything a job computes.
#[derive(Debug, Clone)]
pub struct JobResult {
    /// The human side.
    pub human: HumanStage,
    /// The robot.
    pub robot: DualArm,
    /// The corrected paths the targets come from, resampled to the job's rate.
    pub paths: Skeleton<Trajectory>,
    /// The retargeting settings used (after the robot's `[retarget]` table).
    pub retarget: RetargetSettings,
    /// Both arms' targets per sample (`None`: no body frame at that sample).
    pub targets: Vec<Option<PerArm<ArmTarget>>>,
    /// The tracked steps and joint values, at the clock finally used.
    pub tracked: Tracked,
    /// The joint trajectory, timed along its path, rest to rest, at the job's rate.
    pub trajectory: JointTrajectory,
    /// Where along the tracked clock each sample of [`Self::trajectory`] is (s).
    pub path_times: Vec<Real>,
    /// The corrected human as the retargeting placed it on the robot, per tracked step:
    /// shoulder, elbow, wrist of each arm (`None`: no body frame).
    pub placed_human: Vec<Option<PerArm<[crate::Vector3; 3]>>>,
    /// Per tracked step: the hands' height above and distance from the shoulders' midpoint,
    /// robot and human, in arm lengths (`[height robot, height human, reach robot, reach
    /// human]`; `None` without a body frame). `tracking.csv`'s `height_robot`, `height_human`,
    /// `reach_robot`, `reach_human` columns.
    pub fidelity_steps: Vec<Option<[Real; 4]>>,
    /// The move from the robot's rest posture to the trajectory's first posture (a straight
    /// line in joint space, timed the same way).
    pub approach: JointTrajectory,
    /// The report, with its verdict.
    pub report: Report,
}

/// The recordings of a job: given, read from its files, or the bundled ones.
fn recordings(job: &Job, progress: &mut dyn FnMut(Progress<'_>)) -> Result<Vec<Recording>, PipelineError> {
    let recs = if !job.recordings.is_empty() {
        job.recordings.clone()
    } else if job.demos.is_empty() {
        synth::bundled_recordings()?
    } else {
        job.demos
            .iter()
            .map(|f| read_recording(f, job.format, job.body))
            .collect::<Result<_, _>>()?
    };
    for r in &recs {
        progress(Progress::Read {
            file: &r.source,
            format: r.format,
            frames: r.len(),
        });
    }
    Ok(recs)
}

/// The human side of a job: read, prepare, correct.
///
/// ```
/// use bimanual::pipeline::{human, Job};
///
/// let h = human(&Job::default(), &mut |_| {})?;
/// let d = &h.report.wrist_distance.unwrap();
/// // The corrected wrist distance stays within the margin of the box width.
/// assert!((d.constrained.unwrap().min - 0.33).abs() <= 0.01);
/// # Ok::<(), bimanual::pipeline::PipelineError>(())
/// ```
///
/// # Errors
/// [`PipelineError`].
pub fn human(job: &Job, progress: &mut dyn FnMut(Progress<'_>)) -> Result<HumanStage, PipelineError> {
    job.validate()?;
    let recs = recordings(job, progress)?;
    let prep = job.human.prep;
    let mut demonstrations = Vec::new();
    let mut inputs = Vec::new();
    for r in &recs {
        let st = complete_stretch(r, &prep);
        if st.times.len() < 10 {
            return Err(PipelineError::TooShort {
                file: r.source.clone(),
                frames: st.times.len(),
            });
        }
        let segments = segment_repetitions(&st.times, &st.joints);
        for &(s, e) in &segments {
            demonstrations.push(resample(&st.times, &st.joints, &st.weights, s, e, prep.samples));
        }
        inputs.push(InputReport::of(r, &st.report, segments.len()));
    }
    let refs: Vec<&Recording> = recs.iter().collect();
    let estimated = estimate_lengths(&refs);
    let lengths = match job.human.links {
        LinkLengths::Auto => {
            let need = |v: Option<Real>, link: &'static str| v.ok_or(PipelineError::NoLinkEstimate { link });
            Some((
                PerArm::new(
                    need(estimated.upper_arm.left, "left upper arm")?,
                    need(estimated.upper_arm.right, "right upper arm")?,
                ),
                PerArm::new(
                    need(estimated.forearm.left, "left forearm")?,
                    need(estimated.forearm.right, "right forearm")?,
                ),
            ))
        }
        LinkLengths::Given { .. } => None,
    };
    let settings = job.correction_settings(lengths)?;
    progress(Progress::Correcting {
        demonstrations: demonstrations.len(),
        recordings: recs.len(),
    });
    let corrected = correct(&demonstrations, &settings)?;
    let raw = raw_link_lengths(&refs);
    let report = corrected.report(&raw);
    Ok(HumanStage {
        inputs,
        demonstrations,
        estimated,
        raw,
        corrected,
        report,
    })
}

/// [`run_with`] without progress.
///
/// # Errors
/// [`PipelineError`].
pub fn run(job: &Job) -> Result<JobResult, PipelineError> {
    run_with(job, &mut |_| {})
}

/// Runs the whole job; `progress` sees each stage and each tracked sample.
///
/// Kept whole: the stages in order, one call each, their wall times taken between them and
/// the report assembled from their outputs — the one place to read the pipeline from.
///
/// # Errors
/// [`PipelineError`]; a result that misses its tolerances is not an error but a report whose
/// verdict says so.
pub fn run_with(job: &Job, progress: &mut dyn FnMut(Progress<'_>)) -> Result<JobResult, PipelineError> {
    run_cancellable(job, progress, &Cancel::default())
}

/// [`run_with`] that stops once `cancel` is cancelled ([`Cancel`]).
///
/// # Errors
/// As [`run_with`], and [`PipelineError::Cancelled`].
pub fn run_cancellable(
    job: &Job,
    progress: &mut dyn FnMut(Progress<'_>),
    cancel: &Cancel,
) -> Result<JobResult, PipelineError> {
    let start = Instant::now();
    job.validate()?;
    let robot = job.robot.load()?;
    let retarget_settings = retarget_settings(job, &robot.config.retarget);
    retarget_settings.validate()?;
    let human = human(job, progress)?;
    cancel.check()?;
    let rate = job.timing.rate.unwrap_or(TimingSettings::DEFAULT_RATE);
    let paths = resample_paths(&human.corrected.corrected, rate)?;
    let mut stages = report::StageTimes::default();
    let mut lap = Instant::now();
    stages.human_s = start.elapsed().as_secs_f64();
    let geometry = PerArm::try_from_fn(|side| RobotArmGeometry::of(&robot, side))?;
    if let Some(width) = job.human.box_width {
        // Each tip is at most its reach from its shoulder point: the tips at most the
        // shoulders' distance plus both reaches apart. The reach is sampled (a lower bound
        // of the true one, by well under 5 %): refused only beyond 5 % more.
        let shoulders = (geometry.left.shoulder - geometry.right.shoulder).norm();
        let span = shoulders + geometry.left.length + geometry.right.length;
        if width - job.human.margin > 1.05 * span {
            return Err(PipelineError::BoxTooWide {
                robot: robot.config.name.clone(),
                width,
                span,
                shoulders,
                left_reach: geometry.left.length,
                right_reach: geometry.right.length,
            });
        }
    }
    let facing = retarget_settings.facing;
    let settings = job.track_settings(facing, job.human.box_width.is_some());
    let shapes = CollisionModel::new(&robot);
    let has_shapes =
        shapes.has_arm_shapes(crate::arms::Side::Left) && shapes.has_arm_shapes(crate::arms::Side::Right);
    stages.robot_s = lap_seconds(&mut lap);
    let axes_given = robot.left.config.tool_axis.is_some() && robot.right.config.tool_axis.is_some();
    let search = matches!(job.placement, Placement::Auto).then(|| {
        placement::Search::new(
            &robot,
            has_shapes.then_some(&shapes),
            &human.corrected.corrected,
            &paths,
            &settings,
            cancel,
        )
    });
    // A placement as the run takes it: the settings, the arms' geometry with its tool axes, the
    // report, and the search's check as run of it (the tracking run's first pass).
    let placing = |search: &placement::Search<'_>, placed: placement::Placed| -> Placing {
        let mut g = geometry;
        for side in crate::arms::Side::BOTH {
            g[side].tool_axis = placed.tool_axes[side];
        }
        // The search's check of the winner as run is the tracking run's first pass: its
        // time is the tracking's, not the search's.
        let mut report = placed.report;
        let searched = search
            .take_run(&placed.settings, &placed.tool_axes)
            .map(|(t, s)| {
                report.first_pass_seconds = s;
                t
            });
        Placing {
            settings: placed.settings,
            geometry: g,
            report: Some(report),
            searched,
        }
    };
    let (mut excused, mut kept_lagging, mut kept_mapping) = (false, false, false);
    let base = retarget_settings;
    let place = |search: &placement::Search<'_>,
                 base: &RetargetSettings,
                 lag: placement::Lag,
                 grip: placement::Grip| {
        placement::place(
            search,
            &geometry,
            base,
            robot.config.retarget.is_given(),
            axes_given,
            lag,
            grip,
        )
    };
    let first = match &search {
        Some(search) => {
            progress(Progress::Placing);
            let placed = place(search, &base, placement::Lag::First, placement::Grip::Mirrored)
                .expect("the mirrored grip always places");
            cancel.check()?;
            excused = placed.excused;
            kept_lagging = placed.lagging;
            kept_mapping = placed.kept_mapping;
            placing(search, placed)
        }
        None => Placing {
            settings: retarget_settings,
            geometry,
            report: None,
            searched: None,
        },
    };
    let geometry = first.geometry;
    let mut first_pass_s = first.report.as_ref().map_or(0.0, |p| p.first_pass_seconds);
    stages.placement_s = lap_seconds(&mut lap) - first_pass_s;
    // The robot half at a tracking rate: the targets, their tracking and timing, the figures.
    let robot_half = |paths: Skeleton<Trajectory>,
                      placing: &Placing,
                      searched: Option<Tracked>,
                      stages: &mut report::StageTimes,
                      progress: &mut dyn FnMut(Progress<'_>)|
     -> Result<RobotPass, PipelineError> {
        let Placing {
            settings: retarget_settings,
            geometry,
            report: placement,
            ..
        } = placing;
        let targets = retarget(&paths, geometry, retarget_settings);
        let placed_human = placed_skeleton(&paths, geometry, retarget_settings);
        let times = &paths.left.shoulder.times;
        let done = track_and_time(
            &RobotHalf {
                end_distance: None,
                job,
                robot: &robot,
                shapes: has_shapes.then_some(&shapes),
                targets: &targets,
                times,
                settings: &settings,
                rate,
                facing,
                cancel,
            },
            searched,
            None,
            stages,
            progress,
        )?;
        let mut lap = Instant::now();
        let demo_duration = times[times.len() - 1] - times[0];
        let fidelity = Fidelity::of_written(&fidelity::FidelityInput {
            robot: &robot,
            geometry,
            paths: &paths,
            corrected: &human.corrected.corrected,
            positions: &done.timed.trajectory.positions,
            demo_times: &done.timed.path_times,
            duration_ratio: done.timed.duration / demo_duration,
        });
        let fidelity_steps = fidelity::step_series(&robot, geometry, &paths, &done.tracked.positions);
        let report = RobotReport::new(&report::RobotFigures {
            robot: &robot,
            source: &job.robot,
            tracked: &done.tracked,
            timed: &done.timed,
            approach: &done.approach,
            rate,
            demo_duration,
            fidelity: Some(fidelity),
            settings: &settings,
            retarget: retarget_settings,
            margin: job.human.margin,
            has_shapes,
            collision: shapes.summary,
            shapes: has_shapes.then_some(&shapes),
            safety_distance: job.ik.safety_distance,
            slowdown: done.slowdown,
            damped: &done.damped,
            placement: placement.clone(),
            too_long: done.too_long,
        });
        stages.report_s += lap_seconds(&mut lap);
        Ok(RobotPass {
            paths,
            retarget: *retarget_settings,
            targets,
            placed_human,
            fidelity_steps,
            done,
            report,
        })
    };
    // A placement's pass at the job's rate, and where the grip held at every tracked posture
    // but not between them at the written samples (the spline through closed-chain postures
    // does not close the chain between them), again at twice the rate, so that the spline
    // interpolates half as far (its deviation shrinks about fourfold), written at the job's
    // rate; kept where its verdict holds. A retry that cannot be made (a rate too fine to
    // resample, a timing that fails) leaves the first pass and its miss; only a cancellation
    // ends the job.
    let placed_pass = |mut placing: Placing,
                       stages: &mut report::StageTimes,
                       progress: &mut dyn FnMut(Progress<'_>)|
     -> Result<RobotPass, PipelineError> {
        let searched = placing.searched.take();
        let mut pass = robot_half(paths.clone(), &placing, searched, stages, progress)?;
        if pass.only_written_grip_misses() {
            let mut retry_stages = report::StageTimes::default();
            let retry = resample_paths(&human.corrected.corrected, 2.0 * rate)
                .map_err(PipelineError::from)
                .and_then(|finer| robot_half(finer, &placing, None, &mut retry_stages, progress));
            stages.tracking_s += retry_stages.tracking_s;
            stages.timing_s += retry_stages.timing_s;
            stages.report_s += retry_stages.report_s;
            match retry {
                Ok(retry) if retry.report.verdict.ok => {
                    pass = retry;
                    pass.report.trajectory.tracking_rate = 2.0 * rate;
                }
                Err(PipelineError::Cancelled) => return Err(PipelineError::Cancelled),
                _ => {}
            }
        }
        Ok(pass)
    };
    let mut pass = placed_pass(first, &mut stages, progress)?;
    // Second choices, tried in turn while the run still leaves a tip beyond its unreachable
    // distance, the first whose verdict holds kept (where it lasts more than
    // `SLOW_SECOND_CHOICE` times the demonstration, the later ones are tried too, and the one
    // most like the demonstration that holds kept):
    // - the mapping kept for its lag (the search ranks at the human's clock), where the slower
    //   clock did not mend it: the grid with the lagging steps excused, without the mapping
    //   (`Lag::Grid`; TIAGo++ s1 #07: the mapping lags at 44 steps at any clock, 7 cm higher
    //   it holds at ×3.05, where choosing with the lag counted shrank the motion to ×0.30);
    // - inferred palm axes that held as run only because their misses lag (a velocity window
    //   binding) were kept for the slower clock to mend; they are chosen again with those
    //   misses counted against them (TIAGo++: −x/−x lags at every placement and no clock mends
    //   it, +z/−z reaches);
    // - then, where the TOML does not place the motion, the motion turned about the vertical
    //   (`YAWS`): a human who turns the box as they lift it asks for more wrist yaw on one side
    //   than the other, and turning the whole motion shares it out (Romeo's wrists turn ±0.44 rad);
    // - last, where the palm axes are inferred and the TOML does not place the motion, pairs
    //   that are not mirror images — one wrist turned by about π from rest (Romeo's hands'
    //   edges hold box turns its palms cannot follow, whatever the placement, heading or
    //   clock) — at the human's heading, then at the turns.
    let first_axes = PerArm::from_fn(|side| geometry[side].tool_axis);
    let mirrored = placement::Grip::Mirrored;
    let mut tries: Vec<(RetargetSettings, placement::Lag, placement::Grip)> = Vec::new();
    if kept_mapping {
        tries.push((base, placement::Lag::Grid, mirrored));
    }
    if excused {
        tries.push((base, placement::Lag::Counts, mirrored));
    }
    // Whether the turns are still to be ranked (not where the TOML places the motion), and
    // whether the grip with one wrist turned is still to be tried.
    let mut turn = !robot.config.retarget.is_given();
    // The turned grip is the automatic placement's last resort: where the TOML places the
    // motion (a scale too large for any grip, say), a miss is the TOML's to mend, and the
    // miss's hint names the palm axes.
    let mut turned_grip = facing
        && !axes_given
        && !robot.config.retarget.is_given()
        && !placement::turned_axes(&geometry).is_empty();
    // The turns in the order searched (where they are).
    let mut yaws: Vec<Real> = Vec::new();
    // The job's time when the first turn or turned grip started (the budget's measure).
    let mut turns_from: Option<Real> = None;
    // Of the second choices that did not hold, the one that left the fewest steps out of
    // reach, where it left fewer than the first.
    let mut fewest: Option<RobotPass> = None;
    // Of those that held, the one most like the demonstration ([`unlikeness`]): the first that
    // held ends the search unless it lasts more than `SLOW_SECOND_CHOICE` times the
    // demonstration.
    let mut held: Option<RobotPass> = None;
    // Those that held but were passed over for one more like the demonstration, in words.
    let mut passed_over: Vec<String> = Vec::new();
    if let Some(search) = &search {
        for k in 0.. {
            // (The mapping kept for its lag is chosen again whatever its run missed: the
            // box between written samples, too.)
            let again = kept_lagging && k == 0;
            let done = match &held {
                Some(h) => h.report.trajectory.duration_ratio <= SLOW_SECOND_CHOICE,
                None => pass.report.verdict.ok || (pass.report.unreachable_steps == 0 && !again),
            };
            if done {
                break;
            }
            if k == tries.len() {
                if std::mem::take(&mut turn) {
                    // The turns ranked at the first choice's placement (cheap), then searched
                    // in full in that order: the ranking does not tell well which turn a whole
                    // search makes reach (searching only the best two lost Romeo s1/10), only
                    // which to try first.
                    yaws = placement::rank_yaws(search, &geometry, &pass.retarget, &YAWS);
                    tries.extend(yaws.iter().map(|&yaw| {
                        (
                            RetargetSettings { yaw, ..base },
                            placement::Lag::Mendable,
                            mirrored,
                        )
                    }));
                } else if std::mem::take(&mut turned_grip) {
                    // The human's heading first, then the turns in the same order.
                    let turned = placement::Grip::OneWristTurned;
                    tries.push((base, placement::Lag::Mendable, turned));
                    tries
                        .extend(yaws.iter().map(|&yaw| {
                            (RetargetSettings { yaw, ..base }, placement::Lag::Mendable, turned)
                        }));
                } else {
                    break;
                }
            }
            let (settings_try, lag, grip) = tries[k];
            // A turn, or a grip with one wrist turned, is started only within the budget: a
            // motion out of reach at every heading and grip (a long gesture on Romeo) is not
            // searched many times more. The budget counts from the first of them: the
            // choices before it (the first, and the same again with its lag counted) are
            // the job's time it is measured by.
            if settings_try.yaw != 0.0 || grip == placement::Grip::OneWristTurned {
                let now = start.elapsed().as_secs_f64();
                let from = *turns_from.get_or_insert(now);
                if now - from > TURN_BUDGET * from {
                    continue;
                }
            }
            let mut lap = Instant::now();
            let placed = place(search, &settings_try, lag, grip);
            cancel.check()?;
            // No pair of that grip is worth a search here (each misses at every sample).
            let Some(placed) = placed else {
                stages.placement_s += lap_seconds(&mut lap);
                continue;
            };
            let changed = placed.tool_axes != first_axes || placed.settings != pass.retarget;
            let second = placing(search, placed);
            // Its check as run is the second pass's first tracking (where it is tracked).
            let second_pass_s = second
                .report
                .as_ref()
                .filter(|_| changed)
                .map_or(0.0, |p| p.first_pass_seconds);
            stages.placement_s += lap_seconds(&mut lap) - second_pass_s;
            if !changed {
                continue;
            }
            let mut retry_stages = report::StageTimes::default();
            let retry = placed_pass(second, &mut retry_stages, progress)?;
            stages.tracking_s += retry_stages.tracking_s;
            stages.timing_s += retry_stages.timing_s;
            stages.report_s += retry_stages.report_s;
            first_pass_s += second_pass_s;
            if retry.report.verdict.ok {
                let closer = held.as_ref().is_none_or(|h| unlikeness(&retry) < unlikeness(h));
                let (kept, passed) = if closer {
                    (Some(retry), held.take())
                } else {
                    (held.take(), Some(retry))
                };
                held = kept;
                passed_over.extend(passed.as_ref().map(held_choice));
            } else if retry.report.unreachable_steps
                < fewest.as_ref().unwrap_or(&pass).report.unreachable_steps
            {
                fewest = Some(retry);
            }
        }
    }
    // Where no choice held, the one that left the fewest steps out of reach is the miss
    // reported (the first where none left fewer).
    if let Some(h) = held {
        pass = second_choice(&pass, h);
        if let Some(q) = pass
            .report
            .placement_search
            .as_mut()
            .filter(|_| !passed_over.is_empty())
        {
            q.why = format!(
                "{}; a second choice held but lasted more than {SLOW_SECOND_CHOICE}× the demonstration, so \
                 the later ones were tried too and the one most like the demonstration kept (the least unlikeness: \
                 height + reach error + |ln travel|, arm lengths, + {TIME_WEIGHT} ln(duration ratio / {SLOW_SECOND_CHOICE}) where \
                 positive); passed over: {}",
                q.why,
                passed_over.join(", ")
            );
        }
    } else if let Some(f) = fewest.filter(|_| !pass.report.verdict.ok) {
        pass = second_choice(&pass, f);
    }
    stages.tracking_s += first_pass_s;
    lap = Instant::now();
    let RobotPass {
        paths,
        retarget: retarget_settings,
        targets,
        placed_human,
        fidelity_steps,
        done:
            RobotDone {
                tracked,
                timed,
                approach,
                ..
            },
        report: robot_report,
    } = pass;
    stages.report_s += lap_seconds(&mut lap);
    let report = Report {
        human: human.report.clone(),
        robot: robot_report,
        timing: TimingReport::new(&tracked, start.elapsed().as_secs_f64(), stages),
        inputs: human.inputs_report(),
    };
    Ok(JobResult {
        human,
        robot,
        paths,
        retarget: retarget_settings,
        targets,
        tracked,
        trajectory: timed.trajectory,
        path_times: timed.path_times,
        placed_human,
        fidelity_steps,
        approach: approach.trajectory,
        report,
    })
}

/// The turns of the placed motion about the vertical (rad) tried, in order, where the human's
/// heading leaves tips out of reach ([`run_cancellable`]): a little either way, then more.
const YAWS: [Real; 4] = [0.15, -0.15, 0.3, -0.3];
/// Turns (and grips with one wrist turned) are started only while they have taken at most
/// this many times the job's time before the first of them ([`run_cancellable`]).
const TURN_BUDGET: Real = 8.0;

/// `retry`, a second choice of placement whose verdict holds where `first`'s did not, with
/// `first`'s placement in its report (`first_choice`; the seconds and candidates of both
/// searches counted), and why it deviates.
/// How unlike the demonstration a pass's written trajectory is: the placement search's fidelity
/// rank (height + reach error + |ln travel|, in arm lengths, from the written samples) with
/// half the log of its duration beyond `SLOW_SECOND_CHOICE` times the demonstration's. Within
/// that allowance time does not count, and beyond it a doubling of the duration weighs as a
/// motion √2 times as large: a motion is not shrunk much for speed, nor slowed much for a
/// little faithfulness. Of the 275 cases tried (11 robots × the bundled lift, MSRC-12 p06, p19,
/// p21, p22 and 20 single recordings): TIAGo++ with `demo --seed 1`'s recording 07 keeps the
/// human's size at ×3.19 (rank 0.12, 0.36 with the time) over ×0.7 turned by −0.3 rad at ×1.59
/// (0.57: with the whole log it would have won, 0.59); Romeo with `--seed 3`'s recording 10
/// keeps ×2.24 (rank 1.14, 1.20) over a choice at ×4.16 (0.97, 1.33: time not counted, it
/// would have won).
fn unlikeness(p: &RobotPass) -> Real {
    let time = TIME_WEIGHT
        * (p.report.trajectory.duration_ratio / SLOW_SECOND_CHOICE)
            .ln()
            .max(0.0);
    p.report.fidelity.as_ref().map_or(Real::INFINITY, |f| {
        f.height_error + f.reach_error + f.travel_ratio.ln().abs() + time
    })
}

/// The weight of [`unlikeness`]'s time: of ln(duration ratio / `SLOW_SECOND_CHOICE`), where
/// positive.
const TIME_WEIGHT: Real = 0.5;

/// A second choice that held, in words: its placement, how long its trajectory lasts and
/// [`unlikeness`].
fn held_choice(p: &RobotPass) -> String {
    let ratio = p.report.trajectory.duration_ratio;
    let unlike = unlikeness(p);
    // (+ 0.0: no "-0".)
    let axis = |a: &[Real; 3]| format!("[{}, {}, {}]", a[0] + 0.0, a[1] + 0.0, a[2] + 0.0);
    match &p.report.placement_search {
        Some(q) => format!(
            "scale ×{:.3}, yaw {:+.2} rad, tool axes {} / {} (×{ratio:.2} the demonstration's duration, \
             unlikeness {unlike:.2})",
            q.scale_factor,
            q.yaw,
            axis(&q.tool_axis.left),
            axis(&q.tool_axis.right)
        ),
        None => format!("a placement (×{ratio:.2} the demonstration's duration, unlikeness {unlike:.2})"),
    }
}

fn second_choice(first: &RobotPass, mut retry: RobotPass) -> RobotPass {
    let report = &first.report;
    if let (Some(p), Some(q)) = (&report.placement_search, &mut retry.report.placement_search) {
        q.first_choice = Some(placement::FirstChoice {
            scale_factor: p.scale_factor,
            offset: p.offset,
            yaw: p.yaw,
            tool_axis: p.tool_axis,
            unreachable_steps: report.unreachable_steps,
            slowdown: report.slowdown,
        });
        q.seconds += p.seconds;
        q.candidates += p.candidates;
        if q.yaw != p.yaw {
            let turned = format!(
                "turned by {:+.2} rad about the vertical: at the human's heading the run left {} steps out of reach",
                q.yaw, report.unreachable_steps
            );
            q.why = if q.why.is_empty() {
                turned
            } else {
                format!("{}; {turned}", q.why)
            };
        }
    }
    retry
}

/// A placement as the run takes it ([`run_cancellable`]).
struct Placing {
    settings: RetargetSettings,
    /// The arms' geometry with the placement's tool axes.
    geometry: PerArm<RobotArmGeometry>,
    /// The search's report (`None`: placement off).
    report: Option<placement::PlacementReport>,
    /// The search's check as run of the winner: the tracking run's first pass.
    searched: Option<Tracked>,
}

/// One tracking rate's robot half of a job ([`run_cancellable`]).
struct RobotPass {
    paths: Skeleton<Trajectory>,
    /// The placement's settings it tracked.
    retarget: RetargetSettings,
    targets: Vec<Option<PerArm<ArmTarget>>>,
    placed_human: Vec<Option<PerArm<[crate::Vector3; 3]>>>,
    fidelity_steps: Vec<Option<[Real; 4]>>,
    done: RobotDone,
    report: RobotReport,
}

impl RobotPass {
    /// Whether the verdict's only miss is the grip between the tracked postures (the written
    /// samples' box width or rotation).
    fn only_written_grip_misses(&self) -> bool {
        self.report.only_written_grip_misses()
    }
}

/// The seconds since `lap`, which restarts.
fn lap_seconds(lap: &mut Instant) -> Real {
    let s = lap.elapsed().as_secs_f64();
    *lap = Instant::now();
    s
}

/// The robot half of a job, on targets already placed in the robot's root frame: what
/// [`track_and_time`] needs (the retargeting's and `bimanual generate`'s alike).
pub(crate) struct RobotHalf<'a> {
    /// The job's IK and timing settings.
    pub(crate) job: &'a Job,
    pub(crate) robot: &'a DualArm,
    /// The collision shapes, where both arms have some.
    pub(crate) shapes: Option<&'a CollisionModel>,
    /// Both arms' targets per sample.
    pub(crate) targets: &'a [Option<PerArm<ArmTarget>>],
    /// The samples' times (s).
    pub(crate) times: &'a [Real],
    pub(crate) settings: &'a TrackSettings,
    /// The written trajectory's rate (Hz).
    pub(crate) rate: Real,
    /// The palms face each other (the box's relative rotation is held at every written
    /// sample too).
    pub(crate) facing: bool,
    /// Stops the tracking.
    pub(crate) cancel: &'a Cancel,
    /// Where the last sample must come closer than the run's unreachable distance (m): a
    /// generated carry puts the object down at its goal ([`END_DISTANCE`]). A last sample
    /// that lags beyond it counts as a lagging step, which a slower clock mends.
    pub(crate) end_distance: Option<Real>,
}

/// How close a generated carry's tips must end at their last targets (m) before the clock
/// is slowed for them: the goal is where the object is put down.
pub(crate) const END_DISTANCE: Real = 2e-3;

/// The box a timed path holds, for [`time_path`]'s projections onto the closed chain.
#[derive(Debug, Clone, Copy)]
struct HeldBox {
    /// The palms face each other: the relative rotation is held too.
    orientation: bool,
    /// The box width and the band's half width around it (m): the verdict's tolerance.
    band: (Real, Real),
    /// The tracking left a tip beyond its unreachable distance (the job misses anyway).
    missed: bool,
}

/// What [`track_and_time`] gives.
pub(crate) struct RobotDone {
    pub(crate) tracked: Tracked,
    /// The tracking clock's slowdown.
    pub(crate) slowdown: Real,
    /// Whether the tracked path is the damped pass's.
    pub(crate) damped: DampedPass,
    pub(crate) timed: Timed,
    pub(crate) approach: Timed,
    /// Where the timing within the limits was too long to write, the duration it needs.
    pub(crate) too_long: Option<Real>,
}

/// Tracks the targets (the clock slowed where the robot lags; `searched`: a check as run of
/// the same targets, the first pass), then times the path and the approach; the stages'
/// seconds into `stages`.
///
/// # Errors
/// [`PipelineError`] from the tracker or the timing.
pub(crate) fn track_and_time(
    h: &RobotHalf<'_>,
    searched: Option<Tracked>,
    damped_ahead: Option<Tracked>,
    stages: &mut report::StageTimes,
    progress: &mut dyn FnMut(Progress<'_>),
) -> Result<RobotDone, PipelineError> {
    let mut lap = Instant::now();
    let complete = searched
        .as_ref()
        .is_some_and(|s| !h.targets.is_empty() && s.steps.len() == h.targets.len());
    let (first, slowdown, beside) = track_with_clock(h, searched, progress)?;
    // The damped pass tracked alongside the search is this one's where the first pass is the
    // search's (complete); else the one tracked alongside the first pass here, if any. Either
    // is at the demonstration's clock.
    let mut damped_ahead = if complete { damped_ahead } else { beside }.filter(|_| slowdown == 1.0);
    h.cancel.check()?;
    let grip = |tracked: &Tracked| {
        h.job.human.box_width.map(|width| HeldBox {
            orientation: h.facing,
            band: (width, h.job.human.margin),
            missed: tracked.unreachable(h.settings.unreachable_distance) > 0,
        })
    };
    // The damped pass timed, and kept where its written trajectory holds everything the
    // verdict checks on written samples; where the damper's pass holds less than the first, a
    // pass at a lighter one ([`LIGHTER_DAMPER`]); else the first pass is timed and written.
    let weight = h.job.ik.motion_weight;
    let mut damped_pass_report = DampedPass {
        motion_weight: weight,
        written_weight: None,
        kept: false,
        why: None,
    };
    let (mut whys, mut kept, mut damped_timing_s) = (Vec::new(), None, 0.0);
    for w in [weight, weight * LIGHTER_DAMPER] {
        let ahead = if w == weight { damped_ahead.take() } else { None };
        let d = match damped_pass(h, &first, slowdown, w, ahead, progress)? {
            Damped::NotTried(why) => {
                whys.push(why);
                break;
            }
            Damped::HeldLess(why) => {
                whys.push(format!("at {w:.0e}, {why}"));
                continue;
            }
            Damped::Tracked(d) => d,
        };
        let timed_at = Instant::now();
        let timing = time_path(h.robot, h.shapes, &d, h.times, h.rate, grip(&d))?;
        damped_timing_s += timed_at.elapsed().as_secs_f64();
        match written_fault(h, &timing) {
            None => {
                kept = Some((d, timing));
                damped_pass_report.written_weight = Some(w);
                break;
            }
            Some(why) => whys.push(format!("at {w:.0e}, {why}")),
        }
    }
    damped_pass_report.kept = kept.is_some();
    damped_pass_report.why = (!whys.is_empty()).then(|| whys.join("; "));
    stages.tracking_s = lap_seconds(&mut lap) - damped_timing_s;
    progress(Progress::Timing);
    let (tracked, (timed, approach, too_long)) = match kept {
        Some(k) => k,
        None => {
            let timing = time_path(h.robot, h.shapes, &first, h.times, h.rate, grip(&first))?;
            (first, timing)
        }
    };
    stages.timing_s = lap_seconds(&mut lap) + damped_timing_s;
    Ok(RobotDone {
        tracked,
        slowdown,
        damped: damped_pass_report,
        timed,
        approach,
        too_long,
    })
}

/// The default [`IkSettings::motion_weight`]: about the critical damping `2√(w_s w_k)` of the
/// oscillator the smoothness task (`w_s` = 10⁻³) and the elbow and posture springs of the
/// arms' redundant directions (`w_k` ≈ 2·10⁻⁵) make. On the 55 cases of robots × recordings
/// (issue 22's table) and 220 single recordings, the damped pass kept where it holds: joint
/// reversals by 0.02 rad −34 % and −23 %, durations −10 % and −13 %, the tips' RMS error the
/// same to 0.01 mm; a heavier damper gains little more (TIAGo++'s box lift: 86 reversals
/// undamped, 57 at 3·10⁻⁴, 49 at 3·10⁻²).
pub const MOTION_WEIGHT: Real = 3e-4;

/// `report.json` → `robot.damped_pass`: the path tracked again with the step's motion damped
/// ([`IkSettings::motion_weight`]), at the clock the first passes chose. The smoothness task
/// with the posture and elbow springs is a lightly damped oscillator in the arms' redundant
/// directions: the joints wobble (reversals of 0.05–0.2 rad every half second) where the
/// tips follow their targets. Damped in every pass, the placement search's choices would
/// change with it (each pass decides on its own tracking); so the decisions are made on the
/// undamped passes, and the damped pass is written only where it holds what the first held:
/// no step fails, leaves a tip beyond the unreachable distance or relaxes the box where the
/// first did not, its joints reverse no more often than the first's, and its timed trajectory
/// passes every check the verdict makes on written samples (the timing, the joint limits, the
/// box between the tracked postures); where the pass does not hold, it is tracked again at
/// [`LIGHTER_DAMPER`] times the weight. A job that misses is tracked again as well (a step
/// beyond the unreachable distance in the first pass may be anywhere in the damped one); a
/// carry past a moving obstacle is not (the passes meet it at their written times).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DampedPass {
    /// The damper's weight (0: off).
    pub motion_weight: Real,
    /// The weight of the damped pass written: `motion_weight`, or [`LIGHTER_DAMPER`] times it
    /// where the pass at `motion_weight` held less than the first; `None` where neither was
    /// written.
    pub written_weight: Option<Real>,
    /// Whether the written trajectory is a damped pass's.
    pub kept: bool,
    /// Why a pass was not written, per weight tried (`None` where the first tried was).
    pub why: Option<String>,
}

/// Where the damped pass at [`IkSettings::motion_weight`] holds less than the first, the pass
/// is tracked again at this share of it. A step that lags past the unreachable distance damped
/// does so where the motion is fast, and a lighter damper follows it there: at a third
/// (10⁻⁴), the pass holds on YuMi's box lift (10.1 mm at one step at 3·10⁻⁴; joint reversals
/// 104 → 79) and on TIAGo++ with MSR Daily Activity a03 (10.0 mm at one step; 260 → 121).
pub const LIGHTER_DAMPER: Real = 1.0 / 3.0;

/// What [`damped_pass`] did.
enum Damped {
    /// Not tried, and why (no lighter damper would be tried either).
    NotTried(String),
    /// Tracked, but it holds less than the first pass (why, in words).
    HeldLess(String),
    /// Tracked and holds what the first held, step by step.
    Tracked(Tracked),
}

/// The damped pass ([`DampedPass`]) at `weight` over `first`, tracked at `slowdown` from the
/// posture `first` starts at (`ahead`: that pass, tracked already).
///
/// # Errors
/// The tracker's, or a cancellation.
fn damped_pass(
    h: &RobotHalf<'_>,
    first: &Tracked,
    slowdown: Real,
    weight: Real,
    ahead: Option<Tracked>,
    progress: &mut dyn FnMut(Progress<'_>),
) -> Result<Damped, PipelineError> {
    if weight == 0.0 {
        return Ok(Damped::NotTried("off (motion_weight = 0)".into()));
    }
    // A moving obstacle is met where it is at each step's written time, which the passes
    // tracked for (`generate`'s moving passes settle those times); a damped pass, timed
    // anew, would meet it elsewhere (tried: the Panda pair's carry past the moving sphere
    // then kept 7 mm of its 30 mm clearance).
    if h.shapes
        .and_then(CollisionModel::scene)
        .is_some_and(crate::scene::Scene::moves)
    {
        let why = "a moving obstacle: the passes meet it at the written times they were tracked for, \
                   which a damped pass, timed anew, would change";
        return Ok(Damped::NotTried(why.into()));
    }
    // A miss is tracked again too: out of reach the tips lag and the joints wobble all the
    // more (the bundled pair placed 25 cm forward: joint reversals 68 → 60, the trajectory
    // 8.66 → 7.31 s), and a first pass that lagged only where the motion is fast can reach
    // everywhere damped (Baxter with MSRC-12 p19 at scale 0.9: 80 steps out of reach
    // undamped, none damped). It costs one pass more of a job that misses, which a spare core
    // tracks alongside the first pass ([`with_damped_beside`]; the bundled miss: `bench`'s
    // `miss_ratio` 2.2 → 1.8).
    let far = h.settings.unreachable_distance;
    let n = h.robot.joints().count();
    if first.steps.len() != h.targets.len() || first.positions.len() < n {
        let why = format!(
            "the first pass tracked {} of {} steps",
            first.steps.len(),
            h.targets.len()
        );
        return Ok(Damped::NotTried(why));
    }
    let mut settings = *h.settings;
    settings.step.motion_weight = weight;
    let scaled: Vec<Real> = h.times.iter().map(|t| t * slowdown).collect();
    // From the first pass's start: its approach's choice among the seeds stands.
    let seed = [first.positions[..n].to_vec()];
    let start = Start {
        seeds: &seed,
        box_width: crate::ik::approach_width(&settings, h.targets),
        stop: Some(h.cancel.flag()),
    };
    progress(Progress::Damping {
        steps: h.targets.len(),
    });
    let damped = if let Some(damped) = ahead {
        test_hooks::count_damped_ahead();
        progress(Progress::Tracked {
            step: h.targets.len().saturating_sub(1),
        });
        damped
    } else {
        crate::ik::track_while(
            h.robot,
            h.shapes,
            h.targets,
            &scaled,
            &settings,
            &start,
            |step, _, _| {
                progress(Progress::Tracked { step });
                if h.cancel.is_cancelled() {
                    ControlFlow::Break(())
                } else {
                    ControlFlow::Continue(())
                }
            },
        )?
    };
    h.cancel.check()?;
    if let Some(why) = worse_step(first, &damped, far) {
        return Ok(Damped::HeldLess(why));
    }
    Ok(match more_reversals(first, &damped, n) {
        Some(why) => Damped::HeldLess(why),
        None => Damped::Tracked(damped),
    })
}

/// Where `damped`'s joints (`n` of them) reverse more often than `first`'s over the tracked
/// postures, in words. What the damped pass is for: on some paths the damper makes the joints
/// wobble more, not less (of the 220 single recordings of `demo --seed 1` and `--seed 3` on
/// the eleven robots: Romeo with seed 3's recording 03, 131 reversals at 3·10⁻⁴ against the
/// first pass's 119, 115 at 10⁻⁴; G1 with its recording 08, 104 and 105 against 102).
fn more_reversals(first: &Tracked, damped: &Tracked, n: usize) -> Option<String> {
    let (a, b) = (
        fidelity::joint_reversals(&first.positions, n),
        fidelity::joint_reversals(&damped.positions, n),
    );
    (b > a).then(|| {
        format!(
            "its joints reverse {b} times (by {} rad) against the first pass's {a}",
            fidelity::REVERSAL_HYSTERESIS
        )
    })
}

/// What of the verdict's checks on the written samples a timed path misses, in words (`None`:
/// none): too rough to time, the trajectory's or the approach's check, a joint beyond its
/// limits, the box's width or rotation between the tracked postures.
fn written_fault(
    h: &RobotHalf<'_>,
    (timed, approach, too_long): &(Timed, Timed, Option<Real>),
) -> Option<String> {
    if too_long.is_some() {
        return Some("its timing within the limits would be too long to write".into());
    }
    if let Some(f) = timed.check.failures.first().or(approach.check.failures.first()) {
        return Some(format!("its written trajectory fails its check: {f}"));
    }
    let outside = report::joint_limit_violations(h.robot, &timed.trajectory);
    if outside > 0 {
        return Some(format!("{outside} written joint values are outside their limits"));
    }
    let band = h.job.human.box_width.map(|w| (w, h.job.human.margin));
    let w = report::WrittenTips::of(h.robot, &timed.trajectory, band, h.facing && band.is_some());
    if w.outside_band > 0 || w.over_rotation > 0 {
        return Some(format!(
            "between its tracked postures the written box is {:.4}–{:.4} m wide and turns by up to {:.4} rad (at {} and {} samples outside the verdict's tolerances)",
            w.tip_distance_min, w.tip_distance_max, w.relative_rotation_max, w.outside_band, w.over_rotation
        ));
    }
    None
}

/// Where `damped` holds less than `first` (module docs of [`DampedPass`]): the first step that
/// fails, leaves a tip beyond `far` or relaxes the box where `first` did not, in words.
fn worse_step(first: &Tracked, damped: &Tracked, far: Real) -> Option<String> {
    if damped.steps.len() != first.steps.len() {
        return Some(format!(
            "it tracked {} of {} steps",
            damped.steps.len(),
            first.steps.len()
        ));
    }
    let failed = |r: &crate::ik::StepRecord| matches!(r.status, crate::ik::StepStatus::Failed(_));
    // A NaN error (no target, a failed FK) counts as beyond: where both are, no difference.
    let beyond = |e: Real| e.is_nan() || e > far;
    for (k, (a, b)) in first.steps.iter().zip(&damped.steps).enumerate() {
        let at = || format!("step {k} (t = {:.3} s)", b.time);
        if failed(b) && !failed(a) {
            return Some(format!("its QP failed at {}", at()));
        }
        if b.relaxed && !a.relaxed {
            return Some(format!("it relaxed the box at {}", at()));
        }
        for side in Side::BOTH {
            let (ea, eb) = (a.tip_error[side], b.tip_error[side]);
            if beyond(eb) && !beyond(ea) {
                return Some(format!(
                    "the {} tip ends {:.1} mm from its target at {}, beyond the {:.1} mm the first pass held",
                    side.name(),
                    eb * 1e3,
                    at(),
                    far * 1e3
                ));
            }
        }
    }
    None
}

/// Times the tracked path along itself under the robot's limits, never faster than the
/// demonstration (`s` is the demonstration's clock, the speed cap `ṡ ≤ 1`), and the approach
/// from the rest posture as fast as the limits allow; both at `rate`.
///
/// `grip`: with a box held, every written sample is projected onto the closed chain
/// ([`grip::hold`]) and the trajectory checked again — except in a miss whose written samples
/// already hold the box within the verdict's tolerances (see [`HeldBox`]).
/// The third value: where the timing within the limits would be too long to write, the
/// duration it would need (s); the trajectory is then at the demonstration's clock.
fn time_path(
    robot: &DualArm,
    shapes: Option<&CollisionModel>,
    tracked: &Tracked,
    times: &[Real],
    rate: Real,
    grip: Option<HeldBox>,
) -> Result<(Timed, Timed, Option<Real>), PipelineError> {
    let names: Vec<String> = robot.joints().map(|j| j.name.clone()).collect();
    let m = names.len();
    let limits = robot.timing_limits();
    let path = JointPath::within_limits(times, &tracked.positions, m, limits)?;
    let check_options = crate::trajectory::check::CheckOptions {
        rate: Some(rate),
        ..Default::default()
    };
    // A timing slower than the path's own clock by more than MAX_SLOWER is too long to write
    // too (a jittery path's timing would write hours of samples: a generated carry out of
    // reach, ×2,240).
    let span = times.last().copied().unwrap_or(0.0) - times.first().copied().unwrap_or(0.0);
    let bound = span * MAX_SLOWER;
    // Timed under a share of each limit (1: the limits themselves).
    let time_at = |share: Real| {
        let tighter: Vec<crate::trajectory::Limits> = limits
            .iter()
            .map(|l| crate::trajectory::Limits {
                velocity: l.velocity * share,
                acceleration: l.acceleration * share,
                jerk: l.jerk * share,
                ..*l
            })
            .collect();
        param::parameterize(
            &path,
            names.clone(),
            &tighter,
            &TimingOptions {
                rate,
                speed_cap: Some(1.0),
                // Abandoned as soon as it is known to be too long (below), before its samples
                // are written: a rough path's timing of minutes took seconds to sample.
                max_duration: (span > 0.0).then_some(bound),
            },
        )
    };
    // A path too rough to time within the limits in a writable number of samples (the
    // timing would last days) is written at the demonstration's clock instead, past its
    // limits, and reported as a miss (`too_long`): the user gets the files and the reason.
    let mut too_long = None;
    let timed_at_limits = match time_at(1.0) {
        Ok(t) if span > 0.0 && t.duration > bound => Err(crate::trajectory::TrajectoryError::TooLong {
            duration: t.duration,
            samples: t.trajectory.len() as Real,
            rate,
        }),
        other => other,
    };
    let mut timed = match timed_at_limits {
        Ok(t) => t,
        Err(crate::trajectory::TrajectoryError::TooLong { duration, .. }) => {
            too_long = Some(duration);
            // Limits a million times looser: the speed cap (the demonstration's clock) binds.
            let mut t = time_at(1e6)?;
            t.check = crate::trajectory::check::check(&t.trajectory, limits, &check_options);
            t
        }
        Err(e) => return Err(e.into()),
    };
    // Where the timing within the limits was too long, the trajectory is written at the
    // demonstration's clock, past its limits, and the grip's retimings would be at that clock
    // too: none of them can come within the limits the projection is checked against, so none
    // would be kept (the bundled pair's miss tried all ten, 16 % of its job's instructions, for
    // the unprojected trajectory it writes anyway).
    // A miss (a tip beyond the unreachable distance at some step) is exit 3 whatever its grip;
    // where its written samples already hold the box within the verdict's band and rotation,
    // the projections (and the slower timings they may need) would only refine a grip that
    // passes: on the bundled pair's miss all ten were tried and none kept, half of its job's
    // instructions.
    let held = |g: &HeldBox| {
        g.missed && {
            let w = report::WrittenTips::of(robot, &timed.trajectory, Some(g.band), g.orientation);
            w.outside_band == 0 && w.over_rotation == 0
        }
    };
    if let Some(orientation) = grip
        .filter(|g| too_long.is_none() && !held(g))
        .map(|g| g.orientation)
    {
        // The projection's corrections carry the tracked path's roughness between its
        // postures; where the trajectory is timed at a limit they can push it past. Timing
        // under 90 % down to 35 % of the limits leaves them room where it binds (locally: a
        // time-optimal timing slows only there). Where none does, the unprojected trajectory
        // is kept and the box's deviation between the postures is reported (the verdict's
        // written-sample misses).
        // Full corrections first, at the limits as they are or smoothed, then under tighter
        // limits where needed (the fastest first: smoothed ones at the limits were tried after
        // those at 70 %, and a trajectory the smoothed corrections held at the limits was then
        // written up to ×1.2 slower); then full ones under half or a third of the limits
        // (slower, but the grip holds); then, at the limits themselves, 80 % or 60 % of each
        // (the verdict judges what is left).
        for (share, factor, smooth) in [
            (1.0, 1.0, false),
            (1.0, 1.0, true),
            (0.9, 1.0, false),
            (0.8, 1.0, false),
            (0.7, 1.0, false),
            (0.8, 1.0, true),
            (0.5, 1.0, false),
            (0.35, 1.0, false),
            (1.0, 0.8, true),
            (1.0, 0.6, true),
        ] {
            let mut candidate = if share == 1.0 {
                timed.clone()
            } else {
                match time_at(share) {
                    Ok(t) => t,
                    Err(_) => continue,
                }
            };
            let moved = grip::hold(
                robot,
                &tracked.positions,
                times,
                &candidate.path_times,
                &mut candidate.trajectory,
                grip::Hold {
                    orientation,
                    factor,
                    smooth,
                },
            );
            if moved == 0.0 {
                break;
            }
            candidate.check = crate::trajectory::check::check(&candidate.trajectory, limits, &check_options);
            if candidate.check.ok {
                timed = candidate;
                break;
            }
        }
    }
    let approach = approach::approach(
        robot,
        shapes,
        &names,
        &timed.trajectory.positions[..m],
        rate,
        &check_options,
    )?;
    Ok((timed, approach, too_long))
}

/// The retargeting settings of a job on a robot: the job's box and orientation, the robot
/// TOML's `[retarget]` placement.
fn retarget_settings(job: &Job, placement: &RetargetConfig) -> RetargetSettings {
    RetargetSettings {
        box_width: job.human.box_width,
        facing: job.facing(),
        scale: PerArm::both(placement.scale),
        reach: placement.reach.unwrap_or(RetargetConfig::DEFAULT_REACH),
        scale_factor: 1.0,
        offset: placement.offset.unwrap_or([0.0; 3]),
        yaw: placement.yaw.unwrap_or(0.0),
        mapping: job.mapping,
    }
}

/// A timing within the limits longer than this many times the path's own duration is too
/// long to write ([`time_path`]).
const MAX_SLOWER: Real = 20.0;

/// Lagging steps [`reachable_lag`] solves without a clock, at most.
const LAG_PROBES: usize = 12;
/// The step length of such a solve (s): no velocity window binds over it.
const LAG_PROBE_SECONDS: Real = 100.0;
/// Steps of such a solve (each of the run's QP iterations).
const LAG_PROBE_STEPS: usize = 5;

/// Whether any of (up to `LAG_PROBES`, evenly spaced) lagging steps of `tracked` is within
/// reach at all: its target solved from the posture the run had there, with the grip the run
/// held, in steps too long for a velocity window to bind (`LAG_PROBE_STEPS` of them). A step
/// that lags only because it is out of reach stays out of reach at any clock; where none of
/// them is within reach, a slower clock cannot make the job reach, and slowing it would only
/// make its miss slower and its trajectory longer (the bundled pair placed 25 cm forward:
/// ×3.8, 1.05 s and 2.2× the demonstration, for the same miss).
fn reachable_lag(
    robot: &DualArm,
    shapes: Option<&CollisionModel>,
    targets: &[Option<PerArm<ArmTarget>>],
    tracked: &Tracked,
    settings: &TrackSettings,
) -> Result<bool, PipelineError> {
    let distance = settings.unreachable_distance;
    let lagging: Vec<usize> = tracked.lagging_steps(distance).filter(|&k| k > 0).collect();
    if lagging.is_empty() {
        return Ok(false);
    }
    let n = robot.left.chain.dof() + robot.right.chain.dof();
    let probes = lagging.len().min(LAG_PROBES);
    let mut tracker = crate::ik::Tracker::new(robot, shapes, settings)?;
    for i in 0..probes {
        let k = lagging[i * lagging.len() / probes];
        let (Some(target), Some(q)) = (
            targets.get(k).and_then(Option::as_ref),
            tracked.positions.get(k * n..(k + 1) * n),
        ) else {
            continue;
        };
        // The grip the run held there, and a step long enough for no velocity window to
        // bind (at the step's own index and time: moving obstacles are where they were),
        // solved again until it settles.
        tracker.hold_at(q)?;
        let time = tracked.steps[k].time;
        let clock = crate::ik::StepClock::new(k, usize::MAX, time, Some(time - LAG_PROBE_SECONDS));
        for _ in 0..LAG_PROBE_STEPS {
            let r = tracker.step(&clock, Some(target))?;
            if r.tip_error.left.max(r.tip_error.right) <= distance {
                return Ok(true);
            }
        }
    }
    Ok(false)
}

/// How many threads one job may use: one inside a batch's rayon pool (its jobs already fill
/// the cores), else the machine's cores.
pub(crate) fn job_threads() -> usize {
    if rayon::current_thread_index().is_some() {
        1
    } else {
        std::thread::available_parallelism().map_or(1, std::num::NonZero::get)
    }
}

/// The settings of the damped pass ([`damped_pass`] at the job's motion weight) where it can
/// be tracked alongside the first pass on a spare core: a core is spare, the damper is on,
/// and no obstacle moves (a moving obstacle is met at the written times, which only
/// `track_and_time` knows).
pub(crate) fn damped_beside(
    job: &Job,
    shapes: Option<&CollisionModel>,
    settings: &TrackSettings,
) -> Option<TrackSettings> {
    let moving = shapes
        .and_then(CollisionModel::scene)
        .is_some_and(crate::scene::Scene::moves);
    (job_threads() > 1 && job.ik.motion_weight > 0.0 && !moving).then(|| {
        let mut d = *settings;
        d.step.motion_weight = job.ik.motion_weight;
        d
    })
}

/// `first` on this thread and, where `damped` is given, the damped pass of the same targets
/// and times on another meanwhile: the pass [`damped_pass`] makes at the demonstration's clock,
/// from the posture `first` sends through the channel it is given (its first sample's; the
/// damped pass waits for it, and does not start where none comes). The damped pass is `None`
/// where it did not start or the tracker failed in it: that error is the damped pass's own to
/// report, and `damped_pass` meets it where it tracks the pass itself.
#[allow(clippy::too_many_arguments)]
pub(crate) fn with_damped_beside<T>(
    damped: Option<&TrackSettings>,
    robot: &DualArm,
    shapes: Option<&CollisionModel>,
    targets: &[Option<PerArm<ArmTarget>>],
    times: &[Real],
    cancel: &Cancel,
    first: impl FnOnce(Option<std::sync::mpsc::Sender<Vec<Real>>>) -> T,
) -> (T, Option<Tracked>) {
    let Some(settings) = damped else {
        return (first(None), None);
    };
    std::thread::scope(|scope| {
        let (to, from) = std::sync::mpsc::channel::<Vec<Real>>();
        let damped = scope.spawn(move || {
            let seed = [from.recv().ok()?];
            let start = Start {
                seeds: &seed,
                box_width: crate::ik::approach_width(settings, targets),
                stop: Some(cancel.flag()),
            };
            crate::ik::track_while(robot, shapes, targets, times, settings, &start, |_, _, _| {
                if cancel.is_cancelled() {
                    ControlFlow::Break(())
                } else {
                    ControlFlow::Continue(())
                }
            })
            .ok()
        });
        let out = first(Some(to));
        (
            out,
            damped.join().unwrap_or_else(|e| std::panic::resume_unwind(e)),
        )
    })
}

/// Counts, on the job's thread, of the passes taken from those run alongside on a spare core
/// (the slower clocks two at a time, `generate`'s damped pass): the tests check the parallel
/// paths were taken.
#[cfg(test)]
pub(crate) mod test_hooks {
    use std::cell::Cell;

    thread_local! {
        static AHEAD: Cell<[usize; 2]> = const { Cell::new([0; 2]) };
    }

    fn count(which: usize) {
        AHEAD.with(|c| {
            let mut v = c.get();
            v[which] += 1;
            c.set(v);
        });
    }

    pub(crate) fn count_clock_ahead() {
        count(0);
    }

    pub(crate) fn count_damped_ahead() {
        count(1);
    }

    /// (slower clocks, damped passes) taken from a pass run alongside, on this thread.
    pub(crate) fn counts() -> [usize; 2] {
        AHEAD.with(Cell::get)
    }
}

#[cfg(not(test))]
mod test_hooks {
    #[inline(always)]
    pub(super) fn count_clock_ahead() {}

    #[inline(always)]
    pub(super) fn count_damped_ahead() {}
}

/// A pass of [`track_with_clock`]: the tracked path and its lagging steps.
type PassResult = Result<(Tracked, usize), PipelineError>;

/// A second choice of placement that holds but whose trajectory lasts more than this many
/// times the demonstration does not end the search for one: the later choices are tried too,
/// and of those that hold the one most like the demonstration ([`unlikeness`]) is kept
/// (Baxter with `demo --seed 3`'s recording 06: the palm axes chosen again held at ×6.93,
/// the wrists spinning at their velocity limits; the motion turned about the vertical holds
/// at ×1.77).
const SLOW_SECOND_CHOICE: Real = 2.0;

/// The factor by which `Timing::Auto` slows the tracking clock at each try.
const SLOWDOWN_STEP: Real = 1.25;
/// The share of the lagging steps a slower clock must remove to be kept.
const MIN_LAG_GAIN: Real = 0.1;

/// Tracks the targets, slowing the clock (`Timing::Auto`) by factors of 1.25 while the robot
/// lags the human at its velocity limits, where some lagging step is within reach at all
/// ([`reachable_lag`]). A slow-down is kept only when it reduces the lag by a tenth at least:
/// targets out of reach lag at any speed, and are not a reason to slow down. Returns the
/// tracked path, the slow-down and, where the first pass was tracked here and kept, its damped
/// pass tracked alongside ([`with_damped_beside`]). `searched`: the placement search's check of
/// these targets as run, taken as the first pass.
fn track_with_clock(
    h: &RobotHalf<'_>,
    searched: Option<Tracked>,
    progress: &mut dyn FnMut(Progress<'_>),
) -> Result<(Tracked, Real, Option<Tracked>), PipelineError> {
    let RobotHalf {
        job,
        robot,
        shapes,
        targets,
        times,
        settings,
        cancel,
        ..
    } = *h;
    // Whether the last step lags beyond `end_distance` but not beyond the unreachable distance
    // (where `lagging` counts it already); the lagging steps with it.
    let end_lag = |tracked: &Tracked| {
        tracked.steps.len().checked_sub(1).is_some_and(|k| {
            h.end_distance.is_some_and(|e| tracked.lags_at(k, e))
                && !tracked.lags_at(k, settings.unreachable_distance)
        })
    };
    let lagging =
        |tracked: &Tracked| tracked.lagging(settings.unreachable_distance) + usize::from(end_lag(tracked));
    let start_seeds = crate::ik::seeds(robot, settings.random_seeds);
    let start = Start {
        seeds: &start_seeds,
        box_width: crate::ik::approach_width(settings, targets),
        stop: None,
    };
    // A pass at `slowdown`; its first sample's posture goes to `first_posture` (the damped
    // pass alongside waits for it).
    let pass = |slowdown: Real,
                progress: &mut dyn FnMut(Progress<'_>),
                mut first_posture: Option<std::sync::mpsc::Sender<Vec<Real>>>|
     -> PassResult {
        progress(Progress::Tracking {
            steps: targets.len(),
            slowdown,
        });
        let scaled: Vec<Real> = times.iter().map(|t| t * slowdown).collect();
        // Stopped where the job is cancelled.
        let tracked =
            crate::ik::track_while(robot, shapes, targets, &scaled, settings, &start, |step, _, q| {
                if let Some(to) = first_posture.take() {
                    // A send fails only where the damped pass is gone.
                    to.send(q.to_vec()).ok();
                }
                progress(Progress::Tracked { step });
                if cancel.is_cancelled() {
                    std::ops::ControlFlow::Break(())
                } else {
                    std::ops::ControlFlow::Continue(())
                }
            })?;
        cancel.check()?;
        let lagging = lagging(&tracked);
        Ok((tracked, lagging))
    };
    // The first pass at the demonstration's clock: the placement search's check of the
    // chosen placement as run where it made one (the same tracker, targets, clock, seeds and
    // shapes: the same result), else tracked here.
    let mut damped_ahead = None;
    let (mut best, mut lagging) = match searched {
        Some(tracked) if !targets.is_empty() && tracked.steps.len() == targets.len() => {
            progress(Progress::Tracking {
                steps: targets.len(),
                slowdown: 1.0,
            });
            progress(Progress::Tracked {
                step: targets.len() - 1,
            });
            let lagging = lagging(&tracked);
            (tracked, lagging)
        }
        // Tracked here, with the damped pass of it alongside where a core is spare (taken
        // where this pass is the one kept).
        _ => {
            let damped = damped_beside(job, shapes, settings);
            let (first, beside) =
                with_damped_beside(damped.as_ref(), robot, shapes, targets, times, cancel, |to| {
                    pass(1.0, progress, to)
                });
            damped_ahead = beside;
            first?
        }
    };
    let (mut slowdown, mut tried) = (1.0, 1.0);
    // Two factors in a row that do not reduce the lag end the search.
    let mut no_gain = 0;
    // Only where some lagging step is within reach at all (out of reach, it lags at any
    // clock).
    // (The last target of a generated carry is the goal, checked reachable by its feasibility.)
    let worth_it = job.timing.mode == Timing::Auto
        && lagging > 0
        && (end_lag(&best) || reachable_lag(robot, shapes, targets, &best, settings)?);
    let limit = job.timing.max_slowdown * (1.0 + 1e-12);
    // Where a core is spare, the passes go two clocks at a time (the second for the next
    // round; TIAGo++ at twice the human's size tries five clocks).
    let spare = job_threads() > 1;
    let mut ahead: Option<(Real, PassResult)> = None;
    while worth_it && lagging > 0 && no_gain < 2 {
        let next = tried * SLOWDOWN_STEP;
        if next > limit {
            break;
        }
        progress(Progress::SlowingDown {
            lagging,
            slowdown: next,
        });
        let result = match ahead.take() {
            Some((clock, tracked)) if clock == next => {
                test_hooks::count_clock_ahead();
                progress(Progress::Tracking {
                    steps: targets.len(),
                    slowdown: next,
                });
                if let Some(step) = targets.len().checked_sub(1) {
                    progress(Progress::Tracked { step });
                }
                tracked
            }
            _ => {
                // The clock after this one on a spare core, for the next round: the passes
                // at the clocks are independent, so the loop's decisions are the same.
                let after = next * SLOWDOWN_STEP;
                if spare && after <= limit {
                    let (tracked, later) = std::thread::scope(|scope| {
                        let later = scope.spawn(|| pass(after, &mut |_| {}, None));
                        let tracked = pass(next, progress, None);
                        (tracked, later.join())
                    });
                    ahead = Some((after, later.unwrap_or_else(|e| std::panic::resume_unwind(e))));
                    tracked
                } else {
                    pass(next, progress, None)
                }
            }
        };
        let (tracked, l) = result?;
        tried = next;
        // A slower clock must remove a tenth of the lag at least: targets out of reach lag
        // at any speed, and a step or two less is not worth a slower trajectory.
        if (l as Real) < (1.0 - MIN_LAG_GAIN) * lagging as Real {
            (best, lagging, slowdown, no_gain) = (tracked, l, next, 0);
        } else {
            no_gain += 1;
        }
    }
    // The damped pass alongside is of the pass at the demonstration's clock.
    Ok((best, slowdown, damped_ahead.filter(|_| slowdown == 1.0)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ik::track;

    #[test]
    fn a_cancelled_job_stops_where_it_is_and_says_so() {
        // Cancelled before it starts: no stage runs.
        let cancel = Cancel::default();
        cancel.cancel();
        let e = run_cancellable(&Job::default(), &mut |_| {}, &cancel).unwrap_err();
        assert!(matches!(e, PipelineError::Cancelled) && !e.is_bad_input(), "{e}");
        // Cancelled at the 10th step of the run's tracking (no placement search: the run
        // tracks from its first step): no step after it is tracked.
        let job = Job {
            placement: Placement::Off,
            ..Job::default()
        };
        let cancel = Cancel::default();
        let (asked, mut last) = (cancel.clone(), 0);
        let e = run_cancellable(
            &job,
            &mut |p| {
                if let Progress::Tracked { step } = p {
                    last = step;
                    if step == 10 {
                        asked.cancel();
                    }
                }
            },
            &cancel,
        )
        .unwrap_err();
        assert!(matches!(e, PipelineError::Cancelled), "{e}");
        assert_eq!(last, 10);
        // Cancelled when the placement search starts: its candidates stop at their first step.
        let cancel = Cancel::default();
        let asked = cancel.clone();
        let e = run_cancellable(
            &Job::default(),
            &mut |p| {
                if matches!(p, Progress::Placing) {
                    asked.cancel();
                }
            },
            &cancel,
        )
        .unwrap_err();
        assert!(matches!(e, PipelineError::Cancelled), "{e}");
        // And a generated carry, cancelled when its run's tracking starts.
        let h = human(&Job::default(), &mut |_| {}).unwrap();
        let skill = crate::skill::Skill::learn(&h.demonstrations, &h.corrected.settings, Vec::new()).unwrap();
        let g = GenerateJob::new(skill, "test", RobotSource::default());
        let cancel = Cancel::default();
        let asked = cancel.clone();
        let r = generate_cancellable(
            &g,
            &mut |p| {
                if matches!(p, Progress::Tracking { .. }) {
                    asked.cancel();
                }
            },
            &cancel,
        );
        assert!(matches!(r, Err(PipelineError::Cancelled)), "{:?}", r.err());
        // Not cancelled: the same result as without a token.
        let plain = run(&job).unwrap();
        let with = run_cancellable(&job, &mut |_| {}, &Cancel::default()).unwrap();
        assert_eq!(plain.trajectory.positions, with.trajectory.positions);
    }

    /// The tracked joints, the written joints and the time stamps of two results, bit for bit;
    /// a difference is reported by its first index, not as two long lists.
    fn assert_same_bits(
        what: &str,
        fast: (&Tracked, &JointTrajectory),
        reference: (&Tracked, &JointTrajectory),
    ) {
        fn parts<'a>(
            (tracked, written): (&'a Tracked, &'a JointTrajectory),
        ) -> [(&'static str, &'a [Real]); 3] {
            [
                ("tracked joints", &tracked.positions),
                ("written joints", &written.positions),
                ("time stamps", &written.times),
            ]
        }
        for ((part, a), (_, b)) in parts(fast).into_iter().zip(parts(reference)) {
            assert_eq!(a.len(), b.len(), "{what}, {part}: lengths");
            let first = a.iter().zip(b).position(|(x, y)| x.to_bits() != y.to_bits());
            assert_eq!(
                first, None,
                "{what}: {part} differ from the reference first at index {first:?}"
            );
        }
    }

    /// The bundled anthropomorphic pair with `extra` appended to its TOML (written into `dir`
    /// beside its URDF), as a job with default settings.
    fn bundled_anthro_with(dir: &std::path::Path, extra: &str) -> Job {
        let (toml, urdf, name) = BundledRobot::DualAnthro.files();
        std::fs::write(dir.join(format!("{name}.urdf")), urdf).unwrap();
        let path = dir.join("extra.toml");
        std::fs::write(&path, format!("{toml}\n{extra}")).unwrap();
        Job {
            robot: RobotSource::File(path),
            ..Job::default()
        }
    }

    /// `run` once with the tracking's shortcuts (the reuse of trial FKs and distances, the
    /// backtracking's shares failed by the miss's bound) and once without (the reference), and
    /// the shortcuts' counts over the first.
    fn with_and_without_shortcuts<T>(run: impl Fn() -> Result<T, PipelineError>) -> (T, T, [usize; 4]) {
        use crate::ik::track_test_hooks as hooks;
        let before = hooks::counts();
        let fast = run().unwrap();
        let after = hooks::counts();
        hooks::set_reference(true);
        let reference = run();
        hooks::set_reference(false);
        (
            fast,
            reference.unwrap(),
            [0, 1, 2, 3].map(|i| after[i] - before[i]),
        )
    }

    #[test]
    fn the_tracking_shortcuts_change_no_written_value() {
        // Three shortcuts of the tracking, each against the tracking without it: an iteration
        // whose posture is the last increment's accepted share takes that trial's FK and
        // distances (arm–arm pairs, obstacle rows) instead of computing them again; out of
        // reach, a backtracking share whose miss is provably larger than now (the curvature
        // bound of `KinematicChain::motion_sum`) fails without its FK; and a QP whose box
        // equalities provably cannot be met within its bounds (`StepQp::equalities_beyond_bounds`:
        // the miss's approach from seeds far from the box width) is infeasible without asking
        // Clarabel. The same bits either
        // way, and each shortcut was taken (else the test would compare a path with itself;
        // other tests running meanwhile can only add to the counts).
        //
        // The bundled job placed 25 cm forward and 15 cm up (out of reach at every step, as
        // `bench`'s miss): its trials are checked against the arm–arm distance and the tips'
        // miss.
        let dir = tempfile::tempdir().unwrap();
        let job = bundled_anthro_with(dir.path(), "[retarget]\noffset = [0.25, 0.0, 0.15]\n");
        let (fast, reference, [reuses, _, bounded, certified]) = with_and_without_shortcuts(|| run(&job));
        assert!(
            reuses > 0 && bounded > 0 && certified > 0,
            "in the miss {reuses} FKs reused, {bounded} shares failed by the bound, {certified} QPs \
             proved infeasible without Clarabel"
        );
        assert!(fast
            .report
            .robot
            .verdict
            .misses
            .iter()
            .any(|m| m.kind == report::MissKind::Unreachable));
        assert_same_bits(
            "the bundled miss",
            (&fast.tracked, &fast.trajectory),
            (&reference.tracked, &reference.trajectory),
        );
        // The bundled box lift with the hands 12 cm apart: the grippers within the arm–arm
        // rows' reach, whose pairs are reused.
        let close = Job {
            human: HumanSettings {
                box_width: Some(0.12),
                ..HumanSettings::default()
            },
            ..Job::default()
        };
        let (fast, reference, [reuses, ..]) = with_and_without_shortcuts(|| run(&close));
        assert!(reuses > 0, "no FK reused in the close grip");
        let pairs = fast
            .tracked
            .steps
            .iter()
            .filter_map(|s| s.min_arm_distance)
            .fold(Real::INFINITY, Real::min);
        assert!(
            pairs < 0.10,
            "the arms never came within the rows' reach: {pairs} m"
        );
        assert_same_bits(
            "the close grip",
            (&fast.tracked, &fast.trajectory),
            (&reference.tracked, &reference.trajectory),
        );
        // A carry of the bundled Panda pair (the README's start and goal) with a sphere 10 cm
        // beyond the right hand halfway through (clear of the object, within the obstacle
        // rows' reach of the hand's links): the obstacle rows' reuse too.
        let h = human(&Job::default(), &mut |_| {}).unwrap();
        let skill = crate::skill::Skill::learn(&h.demonstrations, &h.corrected.settings, Vec::new()).unwrap();
        let pose = |c: [Real; 3]| ObjectPose { centre: c, yaw: 0.0 };
        let mut carry = GenerateJob {
            start: Some(pose([0.46, 0.0, 0.86])),
            goal: Some(pose([0.47, -0.22, 0.86])),
            ..GenerateJob::new(skill, "bundled", RobotSource::Bundled(BundledRobot::DualPanda))
        };
        let plain = generate(&carry).unwrap();
        let hands = plain.path.arms(plain.targets.len() / 2, Some(0.33));
        let (left, right) = (hands.left.0, hands.right.0);
        let at = right + (right - left).normalize() * 0.10;
        carry.scene = Some(
            crate::scene::Scene::from_toml(
                &format!(
                    "[[sphere]]\ncenter = [{}, {}, {}]\nradius = 0.04\n",
                    at.x, at.y, at.z
                ),
                "test",
            )
            .unwrap(),
        );
        let (fast, reference, [reuses, rows, ..]) = with_and_without_shortcuts(|| generate(&carry));
        assert!(
            reuses > 0 && rows > 0,
            "reused {reuses} FKs and {rows} obstacle rows in the carry"
        );
        assert_same_bits(
            "the carry around a sphere",
            (&fast.tracked, &fast.trajectory),
            (&reference.tracked, &reference.trajectory),
        );
    }

    /// A tracked path of `robot` over 1 s at 100 Hz: joint `j` at sample `k` (time `t`) is its
    /// rest value plus `offset(k, t, j)`; no step records.
    fn path_around_rest(
        robot: &DualArm,
        offset: impl Fn(usize, Real, usize) -> Real,
    ) -> (Vec<Real>, Tracked) {
        let rest = robot.rest_posture();
        let times: Vec<Real> = (0..101).map(|k| k as Real * 0.01).collect();
        let offset = &offset;
        let positions: Vec<Real> = times
            .iter()
            .enumerate()
            .flat_map(|(k, &t)| rest.iter().enumerate().map(move |(j, q)| q + offset(k, t, j)))
            .collect();
        assert_eq!(positions.len(), rest.len() * times.len());
        let tracked = Tracked {
            positions,
            steps: Vec::new(),
            closed_form: 0,
            active_set: 0,
            clarabel: 0,
        };
        (times, tracked)
    }

    #[test]
    fn a_miss_that_holds_the_box_is_written_unprojected_and_a_reach_projected() {
        // A smooth path of the bundled robot (every joint ±0.05 rad around rest over 1 s): the
        // spline between its postures does not keep the tips' relative pose the interpolated
        // one, so a projection moves the written samples. As a miss (`missed`) whose samples
        // hold the band (the first posture's tip distance ± 1 m, no rotation held), it is
        // written as timed: the same positions as timed without a box. As a reaching job, it
        // is projected: other positions, whose tip distances (this test's own FK) keep to the
        // ones interpolated between the tracked postures within half the unprojected samples'
        // largest deviation (2.4e-11 m against 2.8e-5 m when written).
        let robot = BundledRobot::DualAnthro.load().unwrap();
        let m = robot.joints().count();
        let (times, tracked) = path_around_rest(&robot, |_, t, j| {
            0.05 * (std::f64::consts::TAU * t + j as Real).sin()
        });
        let nl = robot.left.chain.dof();
        let width = |q: &[Real]| {
            let mut st = [robot.left.chain.state(), robot.right.chain.state()];
            robot.left.chain.forward(&q[..nl], &mut st[0]).unwrap();
            robot.right.chain.forward(&q[nl..m], &mut st[1]).unwrap();
            (st[0].tip_position() - st[1].tip_position()).norm()
        };
        let w0 = width(&tracked.positions[..m]);
        let held = |missed| HeldBox {
            orientation: false,
            band: (w0, 1.0),
            missed,
        };
        let time = |grip| time_path(&robot, None, &tracked, &times, 100.0, grip).unwrap().0;
        let plain = time(None);
        let miss = time(Some(held(true)));
        let reach = time(Some(held(false)));
        assert_eq!(miss.trajectory.positions, plain.trajectory.positions);
        assert_ne!(reach.trajectory.positions, plain.trajectory.positions);
        assert!(reach.check.ok, "{:?}", reach.check.failures);
        // The projection holds each written sample's tip distance at the one interpolated
        // between the two tracked postures around it: compare the largest deviation from the
        // tracked postures' distances, linearly interpolated in time.
        let tracked_w: Vec<Real> = tracked.positions.chunks(m).map(width).collect();
        let deviation = |t: &Timed| {
            t.trajectory
                .positions
                .chunks(m)
                .zip(&t.path_times)
                .map(|(q, &s)| {
                    let k = ((s / 0.01).floor() as usize).min(times.len() - 2);
                    let f = (s - times[k]) / 0.01;
                    let want = tracked_w[k] * (1.0 - f) + tracked_w[k + 1] * f;
                    (width(q) - want).abs()
                })
                .fold(0.0, Real::max)
        };
        assert!(
            deviation(&reach) < 0.5 * deviation(&plain),
            "projected {} vs unprojected {}",
            deviation(&reach),
            deviation(&plain)
        );
    }

    #[test]
    fn a_timing_more_than_twenty_times_slower_than_the_path_is_written_at_its_clock() {
        // The bundled robot's joints zig-zag by ±0.2 rad at every 10 ms sample for 1 s (the
        // path of a tracker 2-cycling at out-of-reach targets): within the default limits
        // (7.5 rad/s², 3,750 rad/s³) each reversal takes ~0.3 s, a timing of minutes. It is
        // reported as too long (with the duration it would need, > 20 s) and the trajectory
        // written at the path's own clock: ~1 s, not minutes.
        let robot = BundledRobot::DualAnthro.load().unwrap();
        let (times, tracked) = path_around_rest(&robot, |k, _, _| if k % 2 == 0 { 0.2 } else { -0.2 });
        let (timed, _, too_long) = time_path(&robot, None, &tracked, &times, 100.0, None).unwrap();
        let needed = too_long.expect("reported as too long");
        assert!(needed > MAX_SLOWER * 1.0, "{needed}");
        assert!(timed.duration < 1.5, "written over {} s", timed.duration);
    }

    #[test]
    fn a_job_reads_from_toml_with_every_field_optional() {
        let job: Job = toml::from_str(
            "demos = [\"a.skeleton\"]\nrobot = { file = \"r.toml\" }\n[human]\nbox_width = \"none\"\nlinks = \"auto\"\n[timing]\nrate = 250.0\n",
        )
        .unwrap();
        assert_eq!(job.human.box_width, None);
        assert_eq!(job.human.links, LinkLengths::Auto);
        assert_eq!(job.robot, RobotSource::File("r.toml".into()));
        assert_eq!(job.timing.rate, Some(250.0));
        assert_eq!(job.ik, IkSettings::default());
        let default: Job = toml::from_str("").unwrap();
        assert_eq!(default, Job::default());
        let given: Job = toml::from_str(
            "[human]\nbox_width = 0.4\nlinks = { given = { upper_arm = 0.3, forearm = 0.25 } }",
        )
        .unwrap();
        assert_eq!(given.human.box_width, Some(0.4));
        assert!(toml::from_str::<Job>("[human]\nbox_width = \"wide\"").is_err());
        assert!(toml::from_str::<Job>("unknown = 1").is_err());
    }

    #[test]
    fn settings_out_of_range_are_refused_before_any_work() {
        let bad = |f: &dyn Fn(&mut Job)| {
            let mut job = Job::default();
            f(&mut job);
            job.validate().unwrap_err()
        };
        assert_eq!(bad(&|j| j.ik.iterations = 0).name, "iterations");
        assert_eq!(bad(&|j| j.ik.posture_weight = Real::NAN).name, "posture_weight");
        assert_eq!(bad(&|j| j.ik.elbow_weight = -1.0).name, "elbow_weight");
        assert_eq!(
            bad(&|j| j.ik.safety_distance = Real::INFINITY).name,
            "safety_distance"
        );
        assert_eq!(bad(&|j| j.timing.max_slowdown = -1.0).name, "max_slowdown");
        assert_eq!(bad(&|j| j.timing.rate = Some(1e9)).name, "rate");
        assert_eq!(bad(&|j| j.human.margin = 0.0).name, "margin");
        assert_eq!(bad(&|j| j.human.box_width = Some(-0.3)).name, "box width");
        // run() refuses as well, before reading anything.
        let job = Job {
            demos: vec!["/nonexistent".into()],
            ik: IkSettings {
                iterations: 0,
                ..IkSettings::default()
            },
            ..Job::default()
        };
        let e = run(&job).unwrap_err();
        assert!(matches!(e, PipelineError::Settings(_)) && e.is_bad_input(), "{e}");
    }

    #[test]
    fn a_written_trajectory_that_misses_a_verdict_check_is_a_fault() {
        // The default job holds its verdict (exit 0): its tracked path, timed again here as the
        // damped pass is, has no fault. Each of the verdict's checks on written samples broken
        // by hand is named: a timing too long to write, a failed trajectory check, a joint
        // beyond its limit, the right arm turned 0.05 rad at one written sample (the box then
        // millimetres off its width and turned ~0.05 rad, beyond the 1 cm and 1e-3 rad).
        let job = Job::default();
        let r = run(&job).unwrap();
        assert!(r.report.robot.verdict.ok);
        let shapes = CollisionModel::new(&r.robot);
        let settings = job.track_settings(r.retarget.facing, true);
        let cancel = Cancel::default();
        let h = RobotHalf {
            job: &job,
            robot: &r.robot,
            shapes: Some(&shapes),
            targets: &r.targets,
            times: &r.paths.left.shoulder.times,
            settings: &settings,
            rate: 100.0,
            facing: r.retarget.facing,
            cancel: &cancel,
            end_distance: None,
        };
        let grip = Some(HeldBox {
            orientation: r.retarget.facing,
            band: (0.33, job.human.margin),
            missed: false,
        });
        let timing = time_path(&r.robot, Some(&shapes), &r.tracked, h.times, 100.0, grip).unwrap();
        assert_eq!(written_fault(&h, &timing), None);
        let mut long = timing.clone();
        long.2 = Some(1e6);
        assert!(written_fault(&h, &long).unwrap().contains("too long"));
        let mut failed = timing.clone();
        failed.0.check.failures.push("a jerk over its limit".into());
        assert!(written_fault(&h, &failed)
            .unwrap()
            .contains("fails its check: a jerk over its limit"));
        let n = r.robot.joints().count();
        let upper = r.robot.joints().next().unwrap().limits.upper.unwrap();
        let mut beyond = timing.clone();
        beyond.0.trajectory.positions[5 * n] = upper + 0.1;
        assert!(written_fault(&h, &beyond)
            .unwrap()
            .contains("1 written joint values are outside"));
        let mut turned = timing.clone();
        let k = turned.0.trajectory.times.len() / 2;
        turned.0.trajectory.positions[k * n + n - 2] += 0.05;
        let why = written_fault(&h, &turned).unwrap();
        assert!(
            why.starts_with("between its tracked postures the written box"),
            "{why}"
        );
    }

    #[test]
    fn a_damped_pass_that_holds_less_than_the_first_is_not_written() {
        use crate::ik::{FailReason, StepPath, StepRecord, StepStatus};
        // Records by hand: three steps, the tips 1 mm off (the second step's left tip
        // 9 mm), no QP failed, nothing relaxed; the unreachable distance 1 cm.
        let record = |time: Real, left: Real| StepRecord {
            time,
            status: StepStatus::Solved(StepPath::ClosedForm),
            iterations: 2,
            relaxed: false,
            backtracked: false,
            tip_error: PerArm::new(left, 1e-3),
            tip_distance: 0.33,
            relative_rotation_error: 0.0,
            yielded: false,
            align_error: PerArm::both(0.0),
            min_arm_distance: None,
            velocity_limited: false,
            micros: 0.0,
        };
        let tracked = |steps: Vec<StepRecord>| Tracked {
            positions: vec![0.0; 3 * steps.len()],
            steps,
            closed_form: 0,
            active_set: 0,
            clarabel: 0,
        };
        let first = tracked(vec![record(0.0, 1e-3), record(0.01, 9e-3), record(0.02, 1e-3)]);
        let far = 0.01;
        // Worse within the distance (9 mm → 9.9 mm, 1 → 5 mm) is still held: kept.
        let within = tracked(vec![record(0.0, 5e-3), record(0.01, 9.9e-3), record(0.02, 1e-3)]);
        assert_eq!(worse_step(&first, &within, far), None);
        // A tip beyond the distance where the first held it.
        let beyond = tracked(vec![record(0.0, 1e-3), record(0.01, 1.01e-2), record(0.02, 1e-3)]);
        let why = worse_step(&first, &beyond, far).unwrap();
        assert!(
            why.contains("left tip ends 10.1 mm") && why.contains("step 1 (t = 0.010 s)"),
            "{why}"
        );
        // A NaN error where the first had a number is beyond too.
        let nan = tracked(vec![
            record(0.0, 1e-3),
            record(0.01, 9e-3),
            record(0.02, Real::NAN),
        ]);
        assert!(worse_step(&first, &nan, far).unwrap().contains("step 2"));
        // A failed QP, a relaxed box, a shorter pass.
        let mut failed = within.clone();
        failed.steps[2].status = StepStatus::Failed(FailReason::Numerical);
        assert!(worse_step(&first, &failed, far)
            .unwrap()
            .contains("QP failed at step 2"));
        let mut relaxed = within.clone();
        relaxed.steps[0].relaxed = true;
        assert!(worse_step(&first, &relaxed, far)
            .unwrap()
            .contains("relaxed the box at step 0"));
        let mut short = within.clone();
        short.steps.pop();
        assert!(worse_step(&first, &short, far).unwrap().contains("2 of 3 steps"));
        // Where the first pass failed or was beyond the distance already, the damped pass may too.
        let mut first_bad = beyond.clone();
        first_bad.steps[2].status = StepStatus::Failed(FailReason::Numerical);
        assert_eq!(worse_step(&first_bad, &failed, far), None);
    }

    #[test]
    fn a_damped_pass_that_reverses_more_than_the_first_is_not_written() {
        // Two joints over six postures, by hand. The first pass: joint 0 rises 0.1 rad a
        // step, joint 1 goes up 0.05 and back (one reversal by more than 0.02 rad). Damped:
        // joint 0 zig-zags by 0.03 (0, 0.03, 0, 0.03, 0, 0.03: four reversals), joint 1 still.
        let tracked = |positions: Vec<Real>| Tracked {
            positions,
            steps: Vec::new(),
            closed_form: 0,
            active_set: 0,
            clarabel: 0,
        };
        let interleave = |a: [Real; 6], b: [Real; 6]| -> Vec<Real> {
            a.iter().zip(&b).flat_map(|(x, y)| [*x, *y]).collect()
        };
        let first = tracked(interleave(
            [0.0, 0.1, 0.2, 0.3, 0.4, 0.5],
            [0.0, 0.05, 0.05, 0.0, 0.0, 0.0],
        ));
        let zigzag = tracked(interleave([0.0, 0.03, 0.0, 0.03, 0.0, 0.03], [0.0; 6]));
        let why = more_reversals(&first, &zigzag, 2).unwrap();
        assert!(
            why.contains("reverse 4 times") && why.contains("first pass's 1"),
            "{why}"
        );
        // As many as the first (one) or fewer: no reason.
        let calm = tracked(interleave(
            [0.0, 0.1, 0.2, 0.3, 0.4, 0.5],
            [0.0, 0.03, 0.0, 0.0, 0.0, 0.0],
        ));
        assert_eq!(more_reversals(&first, &calm, 2), None);
        assert_eq!(more_reversals(&first, &tracked(vec![0.0; 12]), 2), None);
        // Reversals within the hysteresis (0.01 rad) do not count.
        let small = tracked(interleave([0.0, 0.01, 0.0, 0.01, 0.0, 0.01], [0.0; 6]));
        assert_eq!(more_reversals(&first, &small, 2), None);
    }

    #[test]
    fn the_search_check_reused_as_the_first_pass_is_what_tracking_gives() {
        // The bundled Panda pair's box lift: the mapping misses, the search checks placements
        // as run, and the run takes the winner's check instead of tracking again. Tracking
        // the job's own targets afresh must give the same joints to the last bit (the same
        // deterministic computation), and the search must have left a check to take.
        // Without the damped pass: the written path is then the first pass.
        let job = Job {
            robot: RobotSource::Bundled(BundledRobot::DualPanda),
            ik: IkSettings {
                motion_weight: 0.0,
                ..IkSettings::default()
            },
            ..Job::default()
        };
        // A pass tracked here reports every sample; the reused one reports its end only.
        let mut reported = 0;
        let result = run_with(&job, &mut |p| {
            if matches!(p, Progress::Tracked { .. }) {
                reported += 1;
            }
        })
        .unwrap();
        let search = result.report.robot.placement_search.as_ref().unwrap();
        assert!(
            search.plain_miss.is_some(),
            "the mapping reached: no search to test"
        );
        assert_eq!(result.report.robot.slowdown, 1.0);
        assert_eq!(reported, 1, "the first pass was tracked again");
        let facing = result.retarget.facing;
        let settings = job.track_settings(facing, job.human.box_width.is_some());
        let shapes = CollisionModel::new(&result.robot);
        let fresh = track(
            &result.robot,
            Some(&shapes),
            &result.targets,
            &result.paths.left.shoulder.times,
            &settings,
            |_| {},
        )
        .unwrap();
        assert_eq!(fresh.positions.len(), result.tracked.positions.len());
        assert!(
            fresh.positions == result.tracked.positions,
            "the reused pass differs"
        );
    }

    /// What [`the_passes_run_alongside_give_what_one_core_gives`] compares of a job: the
    /// tracked and written joints, the clock's slowdown and the damped pass's report.
    type Passes = (Tracked, JointTrajectory, Real, DampedPass);

    /// `job` run as it is and in `one` (a one-thread pool, where it does everything in turn):
    /// the same bits. Returns the first run's slowdown and damped pass, and the passes it took
    /// from those run alongside (slower clocks, damped passes).
    fn alongside_and_in_turn(
        what: &str,
        one: &rayon::ThreadPool,
        job: impl Fn() -> Passes + Send + Sync,
    ) -> (Real, DampedPass, [usize; 2]) {
        let before = test_hooks::counts();
        let both = job();
        let after = test_hooks::counts();
        let single = one.install(&job);
        assert_eq!(both.2, single.2, "{what}: slowdown");
        assert_eq!(both.3, single.3, "{what}: damped pass");
        assert_same_bits(what, (&both.0, &both.1), (&single.0, &single.1));
        (both.2, both.3, [after[0] - before[0], after[1] - before[1]])
    }

    #[test]
    fn the_passes_run_alongside_give_what_one_core_gives() {
        // Where a job tracks a pass on a spare core before it knows it needs it: the slower
        // clocks two at a time, the damped pass beside a first pass tracked outside the
        // placement search, and `generate`'s damped pass beside the first pair's. Each job
        // against itself run in a one-thread rayon pool (where a job does everything in turn,
        // as inside a batch): the same bits, and the passes run alongside were taken (counted
        // on the job's thread).
        if job_threads() < 2 {
            panic!("one core here: the passes alongside cannot be tested");
        }
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let dir = tempfile::tempdir().unwrap();
        let retarget = |extra: &str| {
            let job = bundled_anthro_with(dir.path(), extra);
            move || {
                let r = run(&job).unwrap();
                (
                    r.tracked,
                    r.trajectory,
                    r.report.robot.slowdown,
                    r.report.robot.damped_pass,
                )
            }
        };
        // The bundled pair at 1.6 times the human's size: it lags at its velocity limits and
        // slows the clock six times (to ×3.8; ×3.05 is kept), out of reach at the end.
        let what = "the pair at 1.6 times the human's size";
        let (slowdown, _, [clocks, _]) =
            alongside_and_in_turn(what, &one, retarget("[retarget]\nscale = 1.6\n"));
        assert!(slowdown > 2.0, "slowdown ×{slowdown}");
        assert!(clocks >= 2, "{clocks} slower clocks taken from a pass alongside");
        // The bundled pair placed 25 cm forward (no placement search; out of reach all the
        // way, at the demonstration's clock): the damped pass beside the first pass tracked
        // here.
        let what = "the pair placed 25 cm forward";
        let (slowdown, damped, [_, taken]) =
            alongside_and_in_turn(what, &one, retarget("[retarget]\noffset = [0.25, 0, 0.15]\n"));
        assert_eq!(slowdown, 1.0);
        assert!(damped.kept);
        assert_eq!(
            taken, 1,
            "{what}: the damped pass was not taken from the one run alongside"
        );
        // `bench`'s carry to a new goal around a sphere on the bundled Panda pair.
        let human = human(&Job::default(), &mut |_| {}).unwrap();
        let skill =
            crate::skill::Skill::learn(&human.demonstrations, &human.corrected.settings, Vec::new()).unwrap();
        let carry =
            crate::bench::sphere_carry(GenerateJob::new(skill, "bundled", RobotSource::default())).unwrap();
        let what = "the generated carry around a sphere";
        let (_, damped, [_, taken]) = alongside_and_in_turn(what, &one, || {
            let r = generate(&carry).unwrap();
            (
                r.tracked,
                r.trajectory,
                r.report.robot.slowdown,
                r.report.robot.damped_pass,
            )
        });
        assert!(damped.kept);
        assert_eq!(
            taken, 1,
            "{what}: the damped pass was not taken from the one run alongside"
        );
    }

    #[test]
    fn each_setting_has_one_text_form_read_back_exactly() {
        // Display writes what FromStr reads (f64's Display is the shortest round trip), so
        // the batch CLI can hand its typed values to the manifest's parsers.
        for w in [Some(0.33), Some(0.1 + 0.2), Some(5.0), None] {
            assert_eq!(BoxWidth(w).to_string().parse::<BoxWidth>().unwrap(), BoxWidth(w));
        }
        assert_eq!(" none ".parse::<BoxWidth>().unwrap(), BoxWidth(None));
        for bad in ["wide", "", "nan", "inf", "0.3m"] {
            let e = bad.parse::<BoxWidth>().unwrap_err();
            assert_eq!(e.name, "box width", "{bad}");
        }
        let given = |upper_arm, forearm| LinkLengths::Given { upper_arm, forearm };
        assert_eq!("auto".parse::<LinkLengths>().unwrap(), LinkLengths::Auto);
        assert_eq!("0.22,0.28".parse::<LinkLengths>().unwrap(), given(0.22, 0.28));
        assert_eq!(" 0.3 / 0.25 ".parse::<LinkLengths>().unwrap(), given(0.3, 0.25));
        for l in [LinkLengths::Auto, given(0.22, 0.28), given(0.1 + 0.2, 1e-3)] {
            assert_eq!(l.to_string().parse::<LinkLengths>().unwrap(), l);
        }
        for bad in ["0.22", "a,b", "0.22,", "0.22;0.28", "nan,0.2"] {
            assert_eq!(bad.parse::<LinkLengths>().unwrap_err().name, "links", "{bad}");
        }
        for o in [Orientation::Auto, Orientation::Facing, Orientation::Free] {
            assert_eq!(o.to_string().parse::<Orientation>().unwrap(), o);
            // The same spelling as the job TOML's (serde).
            let toml: IkSettings = toml::from_str(&format!("orientation = \"{o}\"")).unwrap();
            assert_eq!(toml.orientation, o);
        }
        assert!("sideways".parse::<Orientation>().is_err());
        // The job TOML reads the box width's text through the same parser.
        let e = toml::from_str::<Job>("[human]\nbox_width = \"wide\"").unwrap_err();
        assert!(e.to_string().contains("box width = wide"), "{e}");
        // The defaults are the bundled demonstrations' box and links.
        use crate::skeleton::synth::{BOX_WIDTH, FOREARM, UPPER_ARM};
        assert_eq!(BoxWidth::default(), BoxWidth(Some(BOX_WIDTH)));
        assert_eq!(HumanSettings::default().links, given(UPPER_ARM, FOREARM));
    }
}
