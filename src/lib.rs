#![doc = include_str!("../README.md")]

pub mod arms;
pub mod batch;
pub mod bench;
pub mod numeric;
pub mod robot;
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
/// Translation.
pub type Translation3 = nalgebra::Translation3<Real>;
/// Unit-norm wrapper.
pub type Unit<T> = nalgebra::Unit<T>;
pub mod blf;
pub mod correction;
pub mod dmp;
pub mod ik;
pub mod obstacle;
pub mod output;
pub mod pipeline;
pub mod replay;
pub mod retarget;
pub mod skeleton;
pub mod trajectory;
