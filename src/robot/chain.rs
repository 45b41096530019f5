//! Compiled serial chains: a flat, allocation-free representation of one arm (base link → tip
//! link) for forward kinematics and the geometric Jacobian, the inner loop of the IK.
//!
//! A chain is compiled once from the [`RobotModel`]: fixed joints are folded into the origin of
//! the next movable joint (or into a tip offset), and each movable joint keeps its axis and the
//! independent variable it depends on (`q_joint = multiplier * q_var + offset`, so mimic
//! followers add their motion to their leader's column). The Jacobian is computed from the
//! world joint frames, `J_i = [a_i × (p_tip − p_i); a_i]` for a revolute joint and
//! `[a_i; 0]` for a prismatic one, never from `k`'s sub-chain Jacobian (which is wrong when the
//! base is off the world origin).

use crate::robot::error::{short_list, RobotError};
use crate::robot::model::{JointKind, JointLimits, RobotModel};
use crate::{Isometry3, Matrix3, Matrix6xX, Real, Rotation3, Translation3, UnitQuaternion, Vector3};

/// One independent joint variable of a chain.
#[derive(Debug, Clone)]
pub struct ChainJoint {
    /// The URDF joint name.
    pub name: String,
    /// Index in [`RobotModel::joints`].
    pub model_index: usize,
    /// Revolute, continuous or prismatic.
    pub kind: JointKind,
    /// Its limits.
    pub limits: JointLimits,
}

#[derive(Debug, Clone, Copy)]
struct Segment {
    /// Rotation and translation of the joint frame in the previous segment's child frame.
    rot: Matrix3,
    trans: Vector3,
    axis: Vector3,
    prismatic: bool,
    var: usize,
    multiplier: Real,
    offset: Real,
}

/// Where a link of the model sits on a chain: after segment `segment` (or on the base when
/// `None`), at a fixed `offset`.
#[derive(Debug, Clone, Copy)]
pub struct LinkAnchor {
    /// Index in [`RobotModel::links`].
    pub link: usize,
    /// The movable segment whose child frame carries the link; `None` for the base.
    pub segment: Option<usize>,
    /// Pose of the link in that frame.
    pub offset: Isometry3,
}

/// A serial chain compiled from a URDF tree.
#[derive(Debug, Clone)]
pub struct KinematicChain {
    base_link: String,
    tip_link: String,
    origin: Isometry3,
    segments: Vec<Segment>,
    tip_offset: Isometry3,
    joints: Vec<ChainJoint>,
    /// For each segment, the model index of its joint's child link.
    segment_links: Vec<usize>,
}

/// Reusable workspace of a chain: frames of every segment, the tip pose and the Jacobian.
/// Build it once with [`KinematicChain::state`] and pass it to every call; nothing is allocated
/// after that.
#[derive(Debug, Clone)]
pub struct ChainState {
    frame_rot: Vec<Matrix3>,
    frame_pos: Vec<Vector3>,
    axes: Vec<Vector3>,
    tip_rot: Matrix3,
    tip_pos: Vector3,
    /// Geometric Jacobian of the tip (6 × dof): rows vx, vy, vz, wx, wy, wz in the chain's frame.
    pub jacobian: Matrix6xX,
}

impl ChainState {
    /// Tip pose in the chain's frame (the world, or the base when built relative to it).
    pub fn tip_pose(&self) -> Isometry3 {
        Isometry3::from_parts(
            Translation3::from(self.tip_pos),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(self.tip_rot)),
        )
    }

    /// Tip position.
    pub fn tip_position(&self) -> Vector3 {
        self.tip_pos
    }

    /// Tip rotation matrix.
    pub fn tip_rotation(&self) -> &Matrix3 {
        &self.tip_rot
    }

    /// World position of a point given in the child frame of movable segment `i`.
    pub fn segment_point(&self, i: usize, local: &Vector3) -> Vector3 {
        self.frame_pos[i] + self.frame_rot[i] * local
    }

    /// World direction (unit) of movable segment `i`'s joint axis; its line passes through
    /// [`Self::segment_pose`]`(i)`'s origin for a revolute joint.
    pub fn segment_axis(&self, i: usize) -> Vector3 {
        self.axes[i]
    }

    /// Pose of the child frame of movable segment `i`.
    pub fn segment_pose(&self, i: usize) -> Isometry3 {
        Isometry3::from_parts(
            Translation3::from(self.frame_pos[i]),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(self.frame_rot[i])),
        )
    }
}

impl KinematicChain {
    /// Compiles the chain from `base` down to `tip`. Joints above the base are held at the
    /// values `held(joint index)` (zero, or a rest posture) to place the base in the world.
    ///
    /// # Errors
    /// Unknown links, a base that is not an ancestor of the tip, or a floating/planar joint on
    /// the chain.
    pub fn new(
        model: &RobotModel,
        base: &str,
        tip: &str,
        held: impl Fn(usize) -> Real,
    ) -> Result<Self, RobotError> {
        let base_i = model.link(base)?;
        let tip_i = model.link(tip)?;
        let path = model.path(base_i, tip_i)?;
        let origin = model.pose_between(model.root, base_i, &held)?;
        let mut joints: Vec<ChainJoint> = Vec::new();
        let mut segments = Vec::new();
        let mut segment_links = Vec::new();
        let mut pending = Isometry3::identity();
        for &j in &path {
            let jd = &model.joints[j];
            match jd.kind {
                JointKind::Unsupported => {
                    return Err(RobotError::UnsupportedJoint {
                        joint: jd.name.clone(),
                        kind: jd.urdf_type.to_owned(),
                        base: base.to_owned(),
                        tip: tip.to_owned(),
                    })
                }
                JointKind::Fixed => pending *= jd.origin,
                JointKind::Revolute | JointKind::Continuous | JointKind::Prismatic => {
                    let o = pending * jd.origin;
                    pending = Isometry3::identity();
                    // A joint can only be resolved to a cycle-free leader: validated on load.
                    let (leader, multiplier, offset) = model.resolve_mimic(j).unwrap_or((j, 1.0, 0.0));
                    let var = match joints.iter().position(|c| c.model_index == leader) {
                        Some(v) => v,
                        None => {
                            let ld = &model.joints[leader];
                            joints.push(ChainJoint {
                                name: ld.name.clone(),
                                model_index: leader,
                                kind: ld.kind,
                                limits: ld.limits,
                            });
                            joints.len() - 1
                        }
                    };
                    segments.push(Segment {
                        rot: *o.rotation.to_rotation_matrix().matrix(),
                        trans: o.translation.vector,
                        axis: jd.axis.into_inner(),
                        prismatic: jd.kind == JointKind::Prismatic,
                        var,
                        multiplier,
                        offset,
                    });
                    segment_links.push(jd.child);
                }
            }
        }
        Ok(Self {
            base_link: base.to_owned(),
            tip_link: tip.to_owned(),
            origin,
            segments,
            tip_offset: pending,
            joints,
            segment_links,
        })
    }

    /// The same chain with its frame at the base link (pose and Jacobian relative to the base).
    pub fn relative_to_base(&self) -> Self {
        let mut c = self.clone();
        c.origin = Isometry3::identity();
        c
    }

    /// Pose of the base link in the world (root) frame, as used by this chain.
    pub fn origin(&self) -> &Isometry3 {
        &self.origin
    }

    /// Base link name.
    pub fn base_link(&self) -> &str {
        &self.base_link
    }

    /// Tip link name.
    pub fn tip_link(&self) -> &str {
        &self.tip_link
    }

    /// Independent joint variables, in chain order (base to tip).
    pub fn joints(&self) -> &[ChainJoint] {
        &self.joints
    }

    /// Number of independent joint variables.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// Joint names, in chain order.
    pub fn joint_names(&self) -> impl Iterator<Item = &str> {
        self.joints.iter().map(|j| j.name.as_str())
    }

    /// The position of a joint variable by name.
    ///
    /// # Errors
    /// [`RobotError::UnknownJoint`].
    pub fn joint_index(&self, name: &str) -> Result<usize, RobotError> {
        self.joints
            .iter()
            .position(|j| j.name == name)
            .ok_or_else(|| RobotError::UnknownJoint {
                joint: name.to_owned(),
                known: short_list(self.joint_names()),
            })
    }

    /// A workspace sized for this chain.
    pub fn state(&self) -> ChainState {
        let n = self.segments.len();
        ChainState {
            frame_rot: vec![Matrix3::identity(); n],
            frame_pos: vec![Vector3::zeros(); n],
            axes: vec![Vector3::zeros(); n],
            tip_rot: Matrix3::identity(),
            tip_pos: Vector3::zeros(),
            jacobian: Matrix6xX::zeros(self.dof()),
        }
    }

    /// Forward kinematics: fills every segment frame and the tip pose of `state`.
    ///
    /// # Errors
    /// [`RobotError::Dimension`] when `q` does not have [`Self::dof`] values.
    pub fn forward(&self, q: &[Real], state: &mut ChainState) -> Result<(), RobotError> {
        if q.len() != self.joints.len() || state.frame_rot.len() != self.segments.len() {
            return Err(RobotError::Dimension {
                expected: self.joints.len(),
                got: q.len(),
            });
        }
        let mut rot = *self.origin.rotation.to_rotation_matrix().matrix();
        let mut pos = self.origin.translation.vector;
        for (i, s) in self.segments.iter().enumerate() {
            pos += rot * s.trans;
            rot *= s.rot;
            let a = rot * s.axis;
            let qi = s.multiplier * q[s.var] + s.offset;
            if s.prismatic {
                pos += a * qi;
            } else {
                rot *= axis_angle(&s.axis, qi);
            }
            state.axes[i] = a;
            state.frame_rot[i] = rot;
            state.frame_pos[i] = pos;
        }
        state.tip_pos = pos + rot * self.tip_offset.translation.vector;
        state.tip_rot = rot * self.tip_offset.rotation.to_rotation_matrix().matrix();
        Ok(())
    }

    /// An upper bound on the distance from any joint's axis point to the tip whatever the
    /// joint values: the sum of the offsets after the first joint and the tip's. `None` where a joint is
    /// prismatic (the curvature bound it serves, [`Self::motion_sum`], holds for revolute
    /// joints).
    pub fn lever_bound(&self) -> Option<Real> {
        if self.segments.iter().any(|s| s.prismatic) {
            return None;
        }
        // Joint j's axis point is the offsets after it away from the tip; the first joint's
        // own offset (from the base) is on no such way.
        let after_first: Real = self.segments.iter().skip(1).map(|s| s.trans.norm()).sum();
        Some(after_first + self.tip_offset.translation.vector.norm())
    }

    /// `Σ |multiplier · dq[var]|` over the chain's joints: how fast the joint angles turn along
    /// `dq` in all. With `L` = [`Self::lever_bound`], the tip along `q + t dq` is within
    /// `t² L S²` (`S` this sum) of its first-order prediction `p + t J dq`: each second
    /// derivative of the tip by two revolute angles is at most `2 L` long.
    pub fn motion_sum(&self, dq: &[Real]) -> Real {
        self.segments
            .iter()
            .map(|s| (s.multiplier * dq[s.var]).abs())
            .sum()
    }

    /// Forward kinematics and the geometric Jacobian of the tip (in `state.jacobian`).
    ///
    /// # Errors
    /// [`RobotError::Dimension`].
    pub fn forward_with_jacobian(&self, q: &[Real], state: &mut ChainState) -> Result<(), RobotError> {
        self.forward(q, state)?;
        self.jacobian_of(state);
        Ok(())
    }

    /// The geometric Jacobian of the tip (in `state.jacobian`) from the frames of the last
    /// [`Self::forward`] in `state`: the second half of [`Self::forward_with_jacobian`], for
    /// a state whose forward kinematics are already computed.
    pub fn jacobian_of(&self, state: &mut ChainState) {
        state.jacobian.fill(0.0);
        for (i, s) in self.segments.iter().enumerate() {
            let a = state.axes[i];
            let (lin, ang) = if s.prismatic {
                (a, Vector3::zeros())
            } else {
                // The joint's origin is the frame position *before* a prismatic shift, but for a
                // revolute joint the rotation does not move it: frame_pos[i] is on the axis.
                (a.cross(&(state.tip_pos - state.frame_pos[i])), a)
            };
            let mut col = state.jacobian.column_mut(s.var);
            for r in 0..3 {
                col[r] += s.multiplier * lin[r];
                col[r + 3] += s.multiplier * ang[r];
            }
        }
    }

    /// Linear Jacobian (3 × dof) of a world point rigidly attached to the child frame of segment
    /// `segment` (`None`: the base, so all zero), from the frames of the last `forward` in
    /// `state`: column of joint `i ≤ segment` is `a_i × (p − p_i)` (revolute) or `a_i`
    /// (prismatic). `out` must be 3 × [`Self::dof`]; nothing is allocated.
    pub fn point_jacobian(
        &self,
        state: &ChainState,
        segment: Option<usize>,
        point: &Vector3,
        out: &mut crate::Matrix3xX,
    ) {
        out.fill(0.0);
        let Some(last) = segment else {
            return;
        };
        for (i, s) in self.segments.iter().enumerate().take(last + 1) {
            let a = state.axes[i];
            let lin = if s.prismatic {
                a
            } else {
                a.cross(&(point - state.frame_pos[i]))
            };
            let mut col = out.column_mut(s.var);
            col += lin * s.multiplier;
        }
    }

    /// Whether movable segment `i` is a prismatic joint (else revolute or continuous).
    pub fn segment_is_prismatic(&self, i: usize) -> bool {
        self.segments[i].prismatic
    }

    /// Model link indices of each movable segment's child link.
    pub fn segment_links(&self) -> &[usize] {
        &self.segment_links
    }

    /// Where every link of `model` that moves with this chain is attached: links on the chain
    /// and every link hanging below them (fingers, flanges, tools), with joints not on the chain
    /// held at `held(joint)`. Links that do not move with the chain are not listed.
    pub fn anchors(&self, model: &RobotModel, held: impl Fn(usize) -> Real) -> Vec<LinkAnchor> {
        let Ok(base) = model.link(&self.base_link) else {
            return Vec::new();
        };
        let mut out = Vec::new();
        for link in model.descendants(base) {
            // Walk up from `link` to the nearest chain segment link (or to the base).
            let mut offset = Isometry3::identity();
            let mut l = link;
            let anchor = loop {
                if let Some(seg) = self.segment_links.iter().position(|&s| s == l) {
                    break Some(seg);
                }
                if l == base {
                    break None;
                }
                let Some(j) = model.links[l].parent_joint else {
                    break None;
                };
                let q = model
                    .resolve_mimic(j)
                    .map_or(0.0, |(leader, m, o)| m * held(leader) + o);
                offset = model.joints[j].origin * model.joint_motion(j, q) * offset;
                l = model.joints[j].parent;
            };
            if let Some(seg) = anchor {
                out.push(LinkAnchor {
                    link,
                    segment: Some(seg),
                    offset,
                });
            }
        }
        out
    }
}

/// Rotation matrix of angle `q` about unit axis `a` (Rodrigues' formula).
#[inline]
fn axis_angle(a: &Vector3, q: Real) -> Matrix3 {
    let (s, c) = q.sin_cos();
    let t = 1.0 - c;
    let (x, y, z) = (a.x, a.y, a.z);
    Matrix3::new(
        t * x * x + c,
        t * x * y - s * z,
        t * x * z + s * y,
        t * x * y + s * z,
        t * y * y + c,
        t * y * z - s * x,
        t * x * z - s * y,
        t * y * z + s * x,
        t * z * z + c,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn rodrigues_matches_nalgebra() {
        let axis = Vector3::new(0.3, -0.5, 0.8).normalize();
        let q = 1.234;
        let ours = axis_angle(&axis, q);
        let theirs = Rotation3::from_axis_angle(&crate::Unit::new_normalize(axis), q);
        // Both are exact formulas in f64: agreement to a few ulps.
        assert_relative_eq!(ours, *theirs.matrix(), epsilon = 1e-14);
    }
}
