//! The robot layer: URDF loading (urdf-rs), the two arm chains compiled for fast forward
//! kinematics and Jacobians, joint limits, collision shapes (parry3d) and the consistency check.
//!
//! Entry points: [`DualArm::from_config_file`] (a TOML arm configuration and its URDF),
//! [`RobotModel::from_file`] (any URDF), [`KinematicChain`] with its [`ChainState`] workspace,
//! [`CollisionModel`], and [`check_dual_arm`] / [`check_model`]. It hands the IK the chains,
//! their limits and the arm–arm distance.

mod chain;
mod check;
mod collision;
mod config;
mod error;
mod joint_map;
mod mesh;
mod model;
mod urdf_xml;

pub use chain::{ChainJoint, ChainState, KinematicChain, LinkAnchor};
pub use check::{
    check_dual_arm, check_model, jacobian_fd_error, random_joint_value, rotation_vector, ChainReport,
    CheckReport, CheckTolerances, JointReport, LISTED_COLLISIONS,
};
pub use collision::{
    to_pose, ArmPair, Clearance, CollisionModel, LinkDistance, ObstacleRow, Owner, RowBody, ShapeSummary,
};
pub use config::{
    read_srdf_pairs, Arm, ArmConfig, BundledRobot, CollisionConfig, DualArm, RetargetConfig, RobotConfig,
};
pub use error::RobotError;
pub use joint_map::{joint_vector, parse_joint_maps, JointMapError};
pub use mesh::{read_mesh, MeshError, TriangleMesh};
pub(crate) use model::{geometry, pose_from_urdf};
pub use model::{
    CollisionElement, CollisionGeometry, JointData, JointKind, JointLimits, LinkData, Mimic, RobotModel,
};
