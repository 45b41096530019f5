//! Skeletons from real Kinect recordings: the shoulders, elbows, wrists and hands of both arms
//! over time, with each joint's tracking state.
//!
//! Readers ([`read_recording`], with [`Format::detect`] by extension and content):
//! NTU RGB+D `.skeleton` (Kinect v2, 25 joints), MSRC-12 (Kinect v1, 20 joints, a timestamp per
//! line), MSR Daily Activity 3D (Kinect v1, two rows per joint), PKU-MMD (Kinect v2, two
//! persons per line), Azure Kinect Body Tracking JSON (32 joints, millimetres) and plain CSV
//! (long `time,joint,x,y,z[,confidence]` or wide `time,<joint>_x,<joint>_y,<joint>_z,...`).
//!
//! Joint sides are the subject's own, as the Kinect SDKs name them: camera space is a mirror of
//! the subject (the subject's left shoulder has the smaller x when facing the sensor), so the
//! SDK's `ShoulderLeft` is the subject's left shoulder and is kept as the left arm. Units are
//! metres in the camera's frame (y up, z away from the sensor).
//!
//! Tracking: `Tracked` (2), `Inferred` (1: a position of lower confidence, kept and weighted
//! less), and not tracked (0: a gap, stored as `None`). Formats without tracking states give
//! `Tracked` for every joint they hold; all-zero positions are gaps.

pub mod prep;
mod readers;
pub mod synth;

use std::path::{Path, PathBuf};

use serde::Serialize;

pub use readers::{read_recording, read_recording_text, Format};

use crate::arms::{ArmPoint, Side};
use crate::Real;

/// The arm joints this crate uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ArmJoint {
    /// Subject's left shoulder.
    ShoulderLeft,
    /// Subject's left elbow.
    ElbowLeft,
    /// Subject's left wrist.
    WristLeft,
    /// Subject's left hand.
    HandLeft,
    /// Subject's right shoulder.
    ShoulderRight,
    /// Subject's right elbow.
    ElbowRight,
    /// Subject's right wrist.
    WristRight,
    /// Subject's right hand.
    HandRight,
}

impl ArmJoint {
    /// All eight, left arm first, proximal to distal.
    pub const ALL: [ArmJoint; 8] = [
        ArmJoint::ShoulderLeft,
        ArmJoint::ElbowLeft,
        ArmJoint::WristLeft,
        ArmJoint::HandLeft,
        ArmJoint::ShoulderRight,
        ArmJoint::ElbowRight,
        ArmJoint::WristRight,
        ArmJoint::HandRight,
    ];

    /// The joint of one arm's point.
    pub fn of(side: Side, point: ArmPoint) -> Self {
        match (side, point) {
            (Side::Left, ArmPoint::Shoulder) => ArmJoint::ShoulderLeft,
            (Side::Left, ArmPoint::Elbow) => ArmJoint::ElbowLeft,
            (Side::Left, ArmPoint::Wrist) => ArmJoint::WristLeft,
            (Side::Right, ArmPoint::Shoulder) => ArmJoint::ShoulderRight,
            (Side::Right, ArmPoint::Elbow) => ArmJoint::ElbowRight,
            (Side::Right, ArmPoint::Wrist) => ArmJoint::WristRight,
        }
    }

    /// Index in [`ArmJoint::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// The snake-case name (`shoulder_left`, ...).
    pub fn name(self) -> &'static str {
        match self {
            ArmJoint::ShoulderLeft => "shoulder_left",
            ArmJoint::ElbowLeft => "elbow_left",
            ArmJoint::WristLeft => "wrist_left",
            ArmJoint::HandLeft => "hand_left",
            ArmJoint::ShoulderRight => "shoulder_right",
            ArmJoint::ElbowRight => "elbow_right",
            ArmJoint::WristRight => "wrist_right",
            ArmJoint::HandRight => "hand_right",
        }
    }

    /// Parses a joint name as CSV headers and SDKs write it: `shoulder_left`, `ShoulderLeft`,
    /// `SHOULDER_LEFT`, `left_shoulder`, ... (case and separators ignored).
    pub fn parse(name: &str) -> Option<Self> {
        let key: String = name
            .chars()
            .filter(|c| c.is_ascii_alphanumeric())
            .collect::<String>()
            .to_ascii_lowercase();
        ArmJoint::ALL.into_iter().find(|j| {
            let (part, side) = j.name().split_once('_').unwrap_or((j.name(), ""));
            key == format!("{part}{side}") || key == format!("{side}{part}")
        })
    }
}

/// How well a joint was seen in a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Tracking {
    /// Measured by the sensor.
    Tracked,
    /// Estimated by the tracker from the other joints: lower confidence.
    Inferred,
}

/// One joint in one frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct JointSample {
    /// Position (m), camera frame.
    pub position: [Real; 3],
    /// Tracking state.
    pub tracking: Tracking,
}

/// One frame: each arm joint, or `None` where it was not tracked.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Frame {
    /// Indexed by [`ArmJoint::index`].
    pub joints: [Option<JointSample>; 8],
}

impl Frame {
    /// A joint's sample.
    pub fn get(&self, j: ArmJoint) -> Option<&JointSample> {
        self.joints[j.index()].as_ref()
    }
}

/// A recording: frames at their time stamps.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Recording {
    /// The file it came from.
    pub source: PathBuf,
    /// Its format.
    pub format: Format,
    /// Time stamps (s), from 0.
    pub times: Vec<Real>,
    /// The frames, in time order (one per time stamp).
    pub frames: Vec<Frame>,
}

/// Per-joint tracking fractions of a recording.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrackingStats {
    /// Frames where the joint is tracked.
    pub tracked: Real,
    /// Frames where it is inferred.
    pub inferred: Real,
    /// Frames where it is missing.
    pub missing: Real,
}

impl Recording {
    /// Number of frames.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Whether it has no frame.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Tracking fractions of one joint.
    pub fn tracking(&self, j: ArmJoint) -> TrackingStats {
        let n = self.frames.len().max(1) as Real;
        let (mut t, mut i) = (0usize, 0usize);
        for f in &self.frames {
            match f.get(j).map(|s| s.tracking) {
                Some(Tracking::Tracked) => t += 1,
                Some(Tracking::Inferred) => i += 1,
                None => {}
            }
        }
        TrackingStats {
            tracked: t as Real / n,
            inferred: i as Real / n,
            missing: (self.frames.len() - t - i) as Real / n,
        }
    }

    /// Distances between two joints in the frames where both are present.
    pub fn distances(&self, a: ArmJoint, b: ArmJoint) -> Vec<Real> {
        self.frames
            .iter()
            .filter_map(|f| {
                let (p, q) = (f.get(a)?.position, f.get(b)?.position);
                Some(((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt())
            })
            .collect()
    }
}

/// Why a recording could not be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SkeletonError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is not in the format it claims (or was detected) to be.
    #[error("{path}:{line}: {message}")]
    Malformed {
        /// The file.
        path: PathBuf,
        /// 1-based line (0 when not line-based).
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The format could not be recognised. Give it with `--format`.
    #[error("cannot tell the format of {path}: {why}; give it with --format")]
    UnknownFormat {
        /// The file.
        path: PathBuf,
        /// Why detection failed.
        why: String,
    },
    /// No frame has a tracked arm joint.
    #[error("{path}: no frame with tracked arm joints")]
    NoArmFrames {
        /// The file.
        path: PathBuf,
    },
}

pub(crate) fn malformed(path: &Path, line: usize, message: impl Into<String>) -> SkeletonError {
    SkeletonError::Malformed {
        path: path.to_path_buf(),
        line,
        message: message.into(),
    }
}
