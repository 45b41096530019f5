//! Errors of the robot layer: loading a URDF or an arm configuration, and naming joints or links.

use std::path::PathBuf;

/// Why a robot model or an arm configuration could not be loaded or used.
///
/// Each variant names the file, joint or link at fault so the message says exactly what to fix.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RobotError {
    /// A file could not be read. Check the path and its permissions.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file that could not be read.
        path: PathBuf,
        /// The underlying I/O error.
        source: std::io::Error,
    },
    /// The file is a xacro macro file, or a URDF that still holds `xacro:` elements.
    /// Expand it first: `xacro model.urdf.xacro > model.urdf`.
    #[error("{path} is xacro, not plain URDF: expand it first (`xacro {name} > model.urdf`)")]
    Xacro {
        /// The offending file.
        path: PathBuf,
        /// The file name, for the suggested command.
        name: String,
    },
    /// The URDF's XML could not be parsed. The message of the parser says where.
    #[error("cannot parse URDF {path}: {message}")]
    UrdfParse {
        /// The offending file.
        path: PathBuf,
        /// What the parser reported.
        message: String,
    },
    /// The URDF parsed, but its kinematic tree is not valid (a joint names a link that does not
    /// exist, a link has two parents, there is a cycle or more than one root, ...).
    #[error("invalid kinematic tree in {path}: {message}")]
    InvalidTree {
        /// The offending file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The arm configuration (TOML) could not be parsed or is inconsistent.
    #[error("invalid arm configuration {path}: {message}")]
    Config {
        /// The offending file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A link name that the model does not have.
    #[error("unknown link `{link}` (the model has: {known})")]
    UnknownLink {
        /// The name asked for.
        link: String,
        /// A short list of the names the model does have.
        known: String,
    },
    /// A joint name that the model (or the chain in question) does not have.
    #[error("unknown joint `{joint}` (movable joints here: {known})")]
    UnknownJoint {
        /// The name asked for.
        joint: String,
        /// A short list of the names that are known.
        known: String,
    },
    /// The base link asked for is not an ancestor of the tip link, so there is no serial chain
    /// from one to the other.
    #[error("link `{base}` is not an ancestor of `{tip}`: no serial chain joins them")]
    NotAncestor {
        /// The base link asked for.
        base: String,
        /// The tip link asked for.
        tip: String,
    },
    /// A chain contains a joint type this crate cannot move (floating or planar).
    #[error("joint `{joint}` of type {kind} lies on the chain `{base}` → `{tip}`; only revolute, continuous, prismatic and fixed joints are supported in an arm")]
    UnsupportedJoint {
        /// The joint.
        joint: String,
        /// Its URDF type.
        kind: String,
        /// Chain base.
        base: String,
        /// Chain tip.
        tip: String,
    },
    /// A joint value that is NaN or infinite.
    #[error("joint `{joint}` has a non-finite value {value}")]
    NonFinite {
        /// The joint.
        joint: String,
        /// The value given.
        value: f64,
    },
    /// A vector of joint values of the wrong length.
    #[error("expected {expected} joint values, got {got}")]
    Dimension {
        /// What the chain needs.
        expected: usize,
        /// What was given.
        got: usize,
    },
}

/// Lists at most a dozen names, for error messages.
pub(crate) fn short_list<'a>(names: impl Iterator<Item = &'a str>) -> String {
    let mut out: Vec<&str> = names.take(13).collect();
    let more = out.len() > 12;
    out.truncate(12);
    let mut s = out.join(", ");
    if more {
        s.push_str(", ...");
    }
    if s.is_empty() {
        s.push_str("none");
    }
    s
}

impl RobotError {
    /// [`RobotError::Xacro`] for `path`.
    pub(crate) fn xacro(path: &std::path::Path) -> Self {
        RobotError::Xacro {
            path: path.to_path_buf(),
            name: path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
        }
    }
}
