#![doc = include_str!("../README.md")]

// The modules in the order of the pipeline, then what stands beside it (a blank line between
// them keeps rustfmt from sorting them); each one's own `//!` doc says more.

// Both arms' values side by side: `PerArm`, `Side`, `Skeleton` (shoulder, elbow, wrist).
pub mod arms;

// Readers of Kinect recordings (NTU, MSRC-12, PKU-MMD, MSR Daily, Azure, CSV, BVH) and the synthetic demonstrations.
pub mod skeleton;

// Dynamic Movement Primitives: learning, rollout, trajectories.
pub mod dmp;

// Cubic splines and the resampling of paths to a rate.
pub mod spline;

// The barrier-Lyapunov-function term and the referring paths of the constrained DMPs.
pub mod blf;

// The human side's two-loop correction: link lengths and the held box within the margin.
pub mod correction;

// Dual-arm robots from URDF and TOML: kinematics, limits, collision shapes, checks.
pub mod robot;

// From the human's arm points to the robot's tip targets (body-relative or metric mapping).
pub mod retarget;

// One QP per time step (closed form, active set, Clarabel) and the tracking loop.
pub mod ik;

// The timing of the joint path within the limits, its check, and the written formats.
pub mod trajectory;

// The whole job: settings, stages, placement, report.
pub mod pipeline;

// Carrying skills: learned once in an object-centred form, generalised to new poses and durations.
pub mod skill;

// Obstacles in 3-D for generated carries (`scene.toml`) and the carried object.
pub mod scene;

// Files and plots of a finished job.
pub mod output;

// The 3-D replay page.
pub mod replay;

// Many jobs at once: manifests, shards, summaries.
pub mod batch;

// The paper's obstacle experiments.
pub mod obstacle;

// Speed figures (`bimanual bench`).
pub mod bench;

// Finite differences shared by the checks, and the stable hash of folders and skills.
pub mod numeric;

// Validation of settings.
pub mod settings;

/// The nalgebra of `k` (0.30), re-exported: it is the math of this crate's public API.
pub use k::nalgebra;

/// The scalar type everywhere in the crate.
pub type Real = f64;

/// 3-vector.
pub type Vector3 = nalgebra::Vector3<Real>;
/// 3-D point.
pub type Point3 = nalgebra::Point3<Real>;
/// 3 × 3 matrix.
pub type Matrix3 = nalgebra::Matrix3<Real>;
/// 6 × n matrix (Jacobians).
pub type Matrix6xX = nalgebra::Matrix6xX<Real>;
/// 3 × n matrix (point Jacobians).
pub type Matrix3xX = nalgebra::Matrix3xX<Real>;
/// Rigid transform.
pub type Isometry3 = nalgebra::Isometry3<Real>;
/// Unit quaternion.
pub type UnitQuaternion = nalgebra::UnitQuaternion<Real>;
/// Rotation matrix.
pub type Rotation3 = nalgebra::Rotation3<Real>;
/// Translation vector.
pub type Translation3 = nalgebra::Translation3<Real>;
/// Unit-norm wrapper.
pub type Unit<T> = nalgebra::Unit<T>;
