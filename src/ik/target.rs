//! What the IK follows: per arm and sample, a tip position, optionally a tip orientation, and
//! an elbow position (a low-weight task). [`crate::retarget`] produces these.

use crate::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// A tool axis to align: 2 degrees of freedom, the roll about the axis left free.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Align {
    /// The axis in the tip frame (unit).
    pub tool: Vector3,
    /// Where it should point, in the world frame (unit).
    pub direction: Vector3,
}

/// The targets of one arm at one sample, in the robot's world (root) frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmTarget {
    /// Tip position (m).
    pub position: Vector3,
    /// Full tip orientation (3 degrees of freedom), when tracked.
    pub orientation: Option<UnitQuaternion>,
    /// A tool axis to align (2 degrees of freedom), when tracked: palms facing. Takes the place
    /// of `orientation` in the orientation task when both are given.
    pub align: Option<Align>,
    /// Elbow position (m), for the elbow task.
    pub elbow: Vector3,
}

impl ArmTarget {
    /// The tip pose (identity rotation when orientation is not tracked).
    ///
    /// ```
    /// use bimanual::ik::ArmTarget;
    /// use bimanual::Vector3;
    ///
    /// let t = ArmTarget { position: Vector3::new(0.3, 0.1, 1.0), orientation: None, align: None, elbow: Vector3::zeros() };
    /// assert_eq!(t.pose().translation.vector, t.position);
    /// assert_eq!(t.pose().rotation.angle(), 0.0);
    /// ```
    pub fn pose(&self) -> Isometry3 {
        Isometry3::from_parts(
            Translation3::from(self.position),
            self.orientation.unwrap_or_else(UnitQuaternion::identity),
        )
    }
}
