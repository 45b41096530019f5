//! URDF loading: the whole kinematic tree of a robot, validated, with each joint's fixed origin,
//! axis, limits and mimic relation, and each link's collision geometry.
//!
//! Real URDFs are messy. Before parsing, the text is checked for leftover xacro and empty
//! `<texture/>` elements are removed (urdf-rs 0.9 rejects them). `<gazebo>` and
//! `<transmission>` blocks are ignored by the parser. Joints may appear in any order: the
//! tree is built from the parent/child links, never from the order or names of the joints.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use crate::robot::error::{short_list, RobotError};
use crate::{Isometry3, Real, Translation3, Unit, UnitQuaternion, Vector3};

/// The motion a URDF joint allows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// No motion.
    Fixed,
    /// Rotation about the axis, with position limits.
    Revolute,
    /// Rotation about the axis, without position limits.
    Continuous,
    /// Translation along the axis.
    Prismatic,
    /// Floating or planar: kept fixed at its origin by this crate.
    Unsupported,
}

impl JointKind {
    /// Whether the joint has a position variable.
    pub fn is_movable(self) -> bool {
        matches!(self, Self::Revolute | Self::Continuous | Self::Prismatic)
    }
}

/// Limits of one joint, in radians or metres (and per second).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointLimits {
    /// Lower position limit; `None` for continuous joints (or a URDF that gives none).
    pub lower: Option<Real>,
    /// Upper position limit.
    pub upper: Option<Real>,
    /// Velocity limit; `None` when the URDF gives 0 or nothing.
    pub velocity: Option<Real>,
    /// Effort limit; `None` when the URDF gives 0 or nothing.
    pub effort: Option<Real>,
}

/// `follower = multiplier * leader + offset`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mimic {
    /// Index of the leader joint in [`RobotModel::joints`].
    pub leader: usize,
    /// The follower moves by `multiplier × leader + offset`.
    pub multiplier: Real,
    /// Offset, in radians or metres.
    pub offset: Real,
}

/// One joint of the tree.
#[derive(Debug, Clone)]
pub struct JointData {
    /// The URDF name.
    pub name: String,
    /// Its kind.
    pub kind: JointKind,
    /// The URDF type as written, for messages.
    pub urdf_type: &'static str,
    /// Pose of the joint frame in the parent link's frame.
    pub origin: Isometry3,
    /// Unit axis in the joint frame.
    pub axis: Unit<Vector3>,
    /// Position, velocity and effort limits from the URDF.
    pub limits: JointLimits,
    /// Index of the parent link.
    pub parent: usize,
    /// Index of the child link.
    pub child: usize,
    /// The mimic relation, when this joint follows another.
    pub mimic: Option<Mimic>,
}

/// A primitive or mesh collision shape of a link, as the URDF describes it.
#[derive(Debug, Clone, PartialEq)]
pub enum CollisionGeometry {
    /// Box with full side lengths.
    Box {
        /// Full side lengths along x, y, z.
        size: Vector3,
    },
    /// Cylinder along the local z axis.
    Cylinder {
        /// Radius (m).
        radius: Real,
        /// Full length.
        length: Real,
    },
    /// Capsule along the local z axis (`length` between the centres of the end spheres).
    Capsule {
        /// Radius (m).
        radius: Real,
        /// Length of the cylindrical part.
        length: Real,
    },
    /// A sphere about the link frame's origin.
    Sphere {
        /// Radius (m).
        radius: Real,
    },
    /// A mesh file, resolved to a path on disk when it exists.
    Mesh {
        /// The file name as the URDF writes it.
        filename: String,
        /// The resolved path, when the file is on disk.
        resolved: Option<PathBuf>,
        /// Scale along x, y, z.
        scale: Vector3,
    },
}

/// One collision element of a link.
#[derive(Debug, Clone)]
pub struct CollisionElement {
    /// Pose of the shape in the link frame.
    pub origin: Isometry3,
    /// The shape.
    pub geometry: CollisionGeometry,
}

/// One link of the tree.
#[derive(Debug, Clone)]
pub struct LinkData {
    /// The URDF name.
    pub name: String,
    /// Index of the joint whose child this link is; `None` for the root.
    pub parent_joint: Option<usize>,
    /// Indices of the joints whose parent this link is.
    pub child_joints: Vec<usize>,
    /// Collision elements.
    pub collisions: Vec<CollisionElement>,
}

/// A validated URDF kinematic tree.
#[derive(Debug, Clone)]
pub struct RobotModel {
    /// The robot's name from the URDF.
    pub name: String,
    /// The file it was read from.
    pub path: PathBuf,
    /// All links.
    pub links: Vec<LinkData>,
    /// All joints.
    pub joints: Vec<JointData>,
    /// Index of the root link.
    pub root: usize,
    /// Problems that did not stop loading (missing meshes, revolute joints without limits, ...).
    pub warnings: Vec<String>,
    urdf: urdf_rs::Robot,
}

/// Joint limits and mimic factors beyond this are not a position a joint takes (rad or m).
const MAX_LIMIT: Real = 1e4;

impl RobotModel {
    /// Reads and validates a URDF file.
    ///
    /// # Errors
    /// A missing file, xacro, malformed XML or an invalid tree.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, RobotError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| RobotError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_str_at(&text, path)
    }

    /// Parses URDF text; `path` is used for messages and to resolve relative mesh files.
    ///
    /// # Errors
    /// Xacro, malformed XML or an invalid tree.
    pub fn from_str_at(text: &str, path: &Path) -> Result<Self, RobotError> {
        let is_xacro_name = path
            .file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.ends_with(".xacro"));
        if is_xacro_name {
            return Err(RobotError::xacro(path));
        }
        let (cleaned, pre_warnings) = super::urdf_xml::clean(text, path)?;
        let urdf = urdf_rs::read_from_string(&cleaned).map_err(|e| RobotError::UrdfParse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let mut model = Self::from_urdf(urdf, path)?;
        model.warnings.splice(0..0, pre_warnings);
        Ok(model)
    }

    /// Validates the parsed tree and builds the model.
    ///
    /// Kept whole: a sequence of checks in the order urdfdom makes them
    /// (names, parents, cycles, root, limits, mimics), each a few lines with its own error;
    /// read top to bottom it is the list of what a URDF must satisfy.
    fn from_urdf(urdf: urdf_rs::Robot, path: &Path) -> Result<Self, RobotError> {
        let invalid = |message: String| RobotError::InvalidTree {
            path: path.to_path_buf(),
            message,
        };
        let mut warnings = Vec::new();
        let mut link_index = HashMap::new();
        let mut links = Vec::with_capacity(urdf.links.len());
        for l in &urdf.links {
            if link_index.insert(l.name.clone(), links.len()).is_some() {
                return Err(invalid(format!("link `{}` is defined twice", l.name)));
            }
            let collisions = l
                .collision
                .iter()
                .map(|c| CollisionElement {
                    origin: pose_from_urdf(&c.origin),
                    geometry: geometry_from_urdf(&c.geometry, path, &mut warnings, &l.name),
                })
                .collect();
            links.push(LinkData {
                name: l.name.clone(),
                parent_joint: None,
                child_joints: Vec::new(),
                collisions,
            });
        }
        let mut joint_index = HashMap::new();
        for (i, j) in urdf.joints.iter().enumerate() {
            if joint_index.insert(j.name.clone(), i).is_some() {
                return Err(invalid(format!("joint `{}` is defined twice", j.name)));
            }
        }
        let mut joints = Vec::with_capacity(urdf.joints.len());
        for (i, j) in urdf.joints.iter().enumerate() {
            let find = |name: &str| {
                link_index.get(name).copied().ok_or_else(|| {
                    invalid(format!(
                        "joint `{}` names link `{name}`, which does not exist",
                        j.name
                    ))
                })
            };
            let parent = find(&j.parent.link)?;
            let child = find(&j.child.link)?;
            if parent == child {
                return Err(invalid(format!(
                    "joint `{}` joins link `{}` to itself",
                    j.name, j.parent.link
                )));
            }
            if let Some(other) = links[child].parent_joint {
                return Err(invalid(format!(
                    "link `{}` is the child of two joints, `{}` and `{}`",
                    j.child.link, urdf.joints[other].name, j.name
                )));
            }
            links[child].parent_joint = Some(i);
            links[parent].child_joints.push(i);
            let (kind, urdf_type) = match j.joint_type {
                urdf_rs::JointType::Fixed => (JointKind::Fixed, "fixed"),
                urdf_rs::JointType::Revolute => (JointKind::Revolute, "revolute"),
                urdf_rs::JointType::Continuous => (JointKind::Continuous, "continuous"),
                urdf_rs::JointType::Prismatic => (JointKind::Prismatic, "prismatic"),
                urdf_rs::JointType::Floating => (JointKind::Unsupported, "floating"),
                urdf_rs::JointType::Planar => (JointKind::Unsupported, "planar"),
                urdf_rs::JointType::Spherical => (JointKind::Unsupported, "spherical"),
            };
            let axis_raw = Vector3::new(j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2]);
            let norm = axis_raw.norm();
            if kind.is_movable() && !(norm.is_finite() && norm > 1e-12) {
                return Err(invalid(format!(
                    "joint `{}` has a zero or non-finite axis",
                    j.name
                )));
            }
            let axis = if norm > 1e-12 {
                Unit::new_normalize(axis_raw)
            } else {
                Vector3::x_axis()
            };
            let origin = pose_from_urdf(&j.origin);
            if !origin.translation.vector.iter().all(|v| v.is_finite())
                || !origin.rotation.coords.iter().all(|v| v.is_finite())
            {
                return Err(invalid(format!("joint `{}` has a non-finite origin", j.name)));
            }
            let lim = &j.limit;
            // Limits are checked here, before anything (k, the random samples of `check`, the
            // QP's bounds) sees them: NaN and crossed limits are errors naming the joint;
            // limits beyond ±1e4 (±inf, 1e308: "no limit" written as a number) are no limit.
            if lim.lower.is_nan() || lim.upper.is_nan() {
                return Err(invalid(format!(
                    "joint `{}` has a NaN limit (lower {}, upper {})",
                    j.name, lim.lower, lim.upper
                )));
            }
            if kind != JointKind::Continuous && lim.lower > lim.upper {
                return Err(invalid(format!(
                    "joint `{}` has lower limit {} above its upper limit {}",
                    j.name, lim.lower, lim.upper
                )));
            }
            let plausible = lim.lower.abs() <= MAX_LIMIT && lim.upper.abs() <= MAX_LIMIT;
            if !plausible && kind != JointKind::Continuous {
                warnings.push(format!(
                    "joint `{}` has limits [{}, {}] beyond ±{MAX_LIMIT}: treated as unlimited",
                    j.name, lim.lower, lim.upper
                ));
            }
            let has_position_limits = kind != JointKind::Continuous && lim.upper > lim.lower && plausible;
            if kind == JointKind::Revolute && !has_position_limits {
                warnings.push(format!(
                    "revolute joint `{}` has no position limits (lower {} ≥ upper {}): treated as unlimited",
                    j.name, lim.lower, lim.upper
                ));
            }
            if kind == JointKind::Unsupported {
                warnings.push(format!(
                    "joint `{}` is {urdf_type}: held fixed at its origin",
                    j.name
                ));
            }
            let positive = |v: f64| (v.is_finite() && v > 0.0).then_some(v);
            let limits = JointLimits {
                lower: has_position_limits.then_some(lim.lower),
                upper: has_position_limits.then_some(lim.upper),
                velocity: positive(lim.velocity),
                effort: positive(lim.effort),
            };
            let mimic = match &j.mimic {
                None => None,
                Some(m) => {
                    let leader = *joint_index.get(&m.joint).ok_or_else(|| {
                        invalid(format!(
                            "joint `{}` mimics `{}`, which does not exist",
                            j.name, m.joint
                        ))
                    })?;
                    if leader == i {
                        return Err(invalid(format!("joint `{}` mimics itself", j.name)));
                    }
                    for (what, v) in [("multiplier", m.multiplier), ("offset", m.offset)] {
                        if v.is_some_and(|v| !v.is_finite() || v.abs() > MAX_LIMIT) {
                            return Err(invalid(format!(
                                "joint `{}` has a mimic {what} of {} (must be finite, within ±{MAX_LIMIT})",
                                j.name,
                                v.unwrap_or_default()
                            )));
                        }
                    }
                    Some(Mimic {
                        leader,
                        multiplier: m.multiplier.unwrap_or(1.0),
                        offset: m.offset.unwrap_or(0.0),
                    })
                }
            };
            joints.push(JointData {
                name: j.name.clone(),
                kind,
                urdf_type,
                origin,
                axis,
                limits,
                parent,
                child,
                mimic,
            });
        }
        let roots: Vec<usize> = (0..links.len())
            .filter(|&l| links[l].parent_joint.is_none())
            .collect();
        let root = match roots.as_slice() {
            [r] => *r,
            [] => return Err(invalid("no root link (the joints form a cycle)".into())),
            many => {
                return Err(invalid(format!(
                    "more than one root link: {}",
                    short_list(many.iter().map(|&l| links[l].name.as_str()))
                )))
            }
        };
        let model = RobotModel {
            name: urdf.name.clone(),
            path: path.to_path_buf(),
            links,
            joints,
            root,
            warnings,
            urdf,
        };
        // Every link must be reachable from the root (a cycle elsewhere would leave some out).
        let reached = model.descendants(root).len() + 1;
        if reached != model.links.len() {
            return Err(invalid(
                "the joints form a cycle: some links cannot be reached from the root".into(),
            ));
        }
        // Mimic chains must end at an independent joint.
        for j in 0..model.joints.len() {
            model.resolve_mimic(j).ok_or_else(|| {
                invalid(format!(
                    "the mimic relations of joint `{}` form a cycle",
                    model.joints[j].name
                ))
            })?;
        }
        Ok(model)
    }

    /// The parsed urdf-rs robot (to build a `k` chain from, for instance).
    pub fn urdf(&self) -> &urdf_rs::Robot {
        &self.urdf
    }

    /// The index of a link by name.
    ///
    /// # Errors
    /// [`RobotError::UnknownLink`].
    pub fn link(&self, name: &str) -> Result<usize, RobotError> {
        self.links
            .iter()
            .position(|l| l.name == name)
            .ok_or_else(|| RobotError::UnknownLink {
                link: name.to_owned(),
                known: short_list(self.links.iter().map(|l| l.name.as_str())),
            })
    }

    /// The index of a joint by name, if it exists.
    pub fn joint(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Joints from `base` (exclusive) down to `tip`, in chain order.
    ///
    /// # Errors
    /// [`RobotError::NotAncestor`] when `base` is not above `tip`.
    pub fn path(&self, base: usize, tip: usize) -> Result<Vec<usize>, RobotError> {
        let mut path = Vec::new();
        let mut link = tip;
        while link != base {
            match self.links[link].parent_joint {
                Some(j) => {
                    path.push(j);
                    link = self.joints[j].parent;
                }
                None => {
                    return Err(RobotError::NotAncestor {
                        base: self.links[base].name.clone(),
                        tip: self.links[tip].name.clone(),
                    })
                }
            }
        }
        path.reverse();
        Ok(path)
    }

    /// All links below `link` (not including it), parents before children.
    pub fn descendants(&self, link: usize) -> Vec<usize> {
        let mut out = Vec::new();
        let mut stack = vec![link];
        while let Some(l) = stack.pop() {
            for &j in &self.links[l].child_joints {
                let c = self.joints[j].child;
                if out.len() > self.links.len() {
                    break; // cycle guard; validation reports it
                }
                out.push(c);
                stack.push(c);
            }
        }
        out
    }

    /// The independent joint that `joint` ultimately follows, with the composed
    /// multiplier and offset (`q_joint = m * q_leader + o`); `None` if the relations form a cycle.
    pub fn resolve_mimic(&self, joint: usize) -> Option<(usize, Real, Real)> {
        let (mut j, mut m, mut o) = (joint, 1.0, 0.0);
        for _ in 0..=self.joints.len() {
            match self.joints[j].mimic {
                None => return Some((j, m, o)),
                Some(mm) => {
                    // q_j = mm.multiplier * q_leader + mm.offset, and q_joint = m q_j + o.
                    o += m * mm.offset;
                    m *= mm.multiplier;
                    j = mm.leader;
                }
            }
        }
        None
    }

    /// The movable joints that are not mimic followers, in file order.
    pub fn independent_joints(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.joints.len()).filter(|&j| self.joints[j].kind.is_movable() && self.joints[j].mimic.is_none())
    }

    /// The motion of joint `j` at position `q` (rotation about or translation along its axis).
    pub fn joint_motion(&self, j: usize, q: Real) -> Isometry3 {
        let joint = &self.joints[j];
        match joint.kind {
            JointKind::Revolute | JointKind::Continuous => Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&joint.axis, q),
            ),
            JointKind::Prismatic => Isometry3::from_parts(
                Translation3::from(joint.axis.into_inner() * q),
                UnitQuaternion::identity(),
            ),
            JointKind::Fixed | JointKind::Unsupported => Isometry3::identity(),
        }
    }

    /// Pose of link `link` in the frame of its ancestor `base`, with joint positions given by
    /// `value(joint index)` (mimic followers are resolved here, from their leaders).
    ///
    /// This is the plain tree walk with `Isometry3` products; the compiled chains
    /// ([`crate::robot::KinematicChain`]) are the fast path and are tested against it and against `k`.
    ///
    /// # Errors
    /// [`RobotError::NotAncestor`].
    pub fn pose_between(
        &self,
        base: usize,
        link: usize,
        value: impl Fn(usize) -> Real,
    ) -> Result<Isometry3, RobotError> {
        let mut pose = Isometry3::identity();
        for j in self.path(base, link)? {
            let q = match self.resolve_mimic(j) {
                Some((leader, m, o)) => m * value(leader) + o,
                None => 0.0,
            };
            pose = pose * self.joints[j].origin * self.joint_motion(j, q);
        }
        Ok(pose)
    }

    /// Every link's pose in the root frame, indexed like [`Self::links`], with joint positions
    /// given by `value(joint index)` (mimic followers resolved from their leaders): one walk
    /// down the tree from the root, each pose its parent's times the joint's.
    pub fn link_poses(&self, value: impl Fn(usize) -> Real) -> Vec<Isometry3> {
        let mut poses = vec![Isometry3::identity(); self.links.len()];
        let mut stack = vec![self.root];
        while let Some(l) = stack.pop() {
            for &j in &self.links[l].child_joints {
                let joint = &self.joints[j];
                let q = match self.resolve_mimic(j) {
                    Some((leader, m, o)) => m * value(leader) + o,
                    None => 0.0,
                };
                poses[joint.child] = poses[l] * joint.origin * self.joint_motion(j, q);
                stack.push(joint.child);
            }
        }
        poses
    }
}

/// A URDF `<origin xyz rpy>` as an isometry: `R = Rz(yaw) Ry(pitch) Rx(roll)` (URDF convention;
/// nalgebra's `from_euler_angles` composes the same way).
pub(crate) fn pose_from_urdf(p: &urdf_rs::Pose) -> Isometry3 {
    Isometry3::from_parts(
        Translation3::new(p.xyz[0], p.xyz[1], p.xyz[2]),
        UnitQuaternion::from_euler_angles(p.rpy[0], p.rpy[1], p.rpy[2]),
    )
}

fn geometry_from_urdf(
    g: &urdf_rs::Geometry,
    urdf_path: &Path,
    warnings: &mut Vec<String>,
    link: &str,
) -> CollisionGeometry {
    let geometry = geometry(g, urdf_path);
    if let CollisionGeometry::Mesh {
        filename,
        resolved: None,
        ..
    } = &geometry
    {
        warnings.push(format!(
            "collision mesh `{filename}` of link `{link}` is not on disk: that link has no collision shape"
        ));
    }
    geometry
}

/// A URDF geometry (collision or visual), with its mesh resolved on disk when it is there.
pub(crate) fn geometry(g: &urdf_rs::Geometry, urdf_path: &Path) -> CollisionGeometry {
    match g {
        urdf_rs::Geometry::Box { size } => CollisionGeometry::Box {
            size: Vector3::new(size[0], size[1], size[2]),
        },
        urdf_rs::Geometry::Cylinder { radius, length } => CollisionGeometry::Cylinder {
            radius: *radius,
            length: *length,
        },
        urdf_rs::Geometry::Capsule { radius, length } => CollisionGeometry::Capsule {
            radius: *radius,
            length: *length,
        },
        urdf_rs::Geometry::Sphere { radius } => CollisionGeometry::Sphere { radius: *radius },
        urdf_rs::Geometry::Mesh { filename, scale } => CollisionGeometry::Mesh {
            filename: filename.clone(),
            resolved: resolve_mesh(filename, urdf_path),
            scale: scale
                .as_ref()
                .map_or(Vector3::new(1.0, 1.0, 1.0), |s| Vector3::new(s[0], s[1], s[2])),
        },
    }
}

/// Finds a mesh on disk: `file://` and plain paths as written (relative to the URDF's folder),
/// `package://pkg/rest` by looking for `pkg/rest` in the URDF's folder and its parents, and for
/// `rest` beside the URDF (a package unpacked next to its URDF folder, or meshes copied in).
fn resolve_mesh(filename: &str, urdf_path: &Path) -> Option<PathBuf> {
    let dir = urdf_path.parent().unwrap_or(Path::new("."));
    let existing = |p: PathBuf| p.is_file().then_some(p);
    if let Some(rest) = filename.strip_prefix("package://") {
        let (_pkg, inner) = rest.split_once('/')?;
        for ancestor in dir.ancestors() {
            if let Some(p) = existing(ancestor.join(rest)) {
                return Some(p);
            }
            if let Some(p) = existing(ancestor.join(inner)) {
                return Some(p);
            }
        }
        None
    } else {
        let plain = filename.strip_prefix("file://").unwrap_or(filename);
        let p = Path::new(plain);
        if p.is_absolute() {
            existing(p.to_path_buf())
        } else {
            existing(dir.join(p))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_textures_are_removed_and_real_ones_kept() {
        let s = r#"<robot name="r"><material name="a"><texture/><color rgba="1 0 0 1"/></material><material name="b"><texture filename=""></texture></material><material name="c"><texture filename="x.png"/></material><link name="l"/></robot>"#;
        let (out, _) = super::super::urdf_xml::clean(s, Path::new("t.urdf")).unwrap();
        assert_eq!(
            out,
            r#"<robot name="r"><material name="a"><color rgba="1 0 0 1"/></material><material name="b"></material><material name="c"><texture filename="x.png"/></material><link name="l"></link></robot>"#
        );
        assert!(RobotModel::from_str_at(s, Path::new("t.urdf")).is_ok());
    }
}
