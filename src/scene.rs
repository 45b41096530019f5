//! Obstacles in 3-D for a generated carry: `scene.toml` (spheres, boxes, capsules, each
//! optionally moving at a constant velocity), their parry shapes placed at a time, and the
//! carried object as a box between the hands.
//!
//! ```toml
//! margin = 0.03                       # clearance kept from every obstacle (m)
//! [[sphere]]
//! center = [0.45, 0.0, 1.0]
//! radius = 0.08
//! [[box]]
//! center = [0.5, -0.2, 0.8]
//! half_extents = [0.1, 0.1, 0.3]
//! yaw = 0.0                           # about +z (rad)
//! [[capsule]]
//! a = [0.4, 0.3, 0.6]
//! b = [0.4, 0.3, 1.2]
//! radius = 0.04
//! velocity = [0.0, -0.1, 0.0]         # any of them: m/s, moving from t = 0
//! ```
//!
//! Coordinates are the robot's root frame (m); `t` is the time since the start of the carry
//! (s). Every obstacle may have a `name` (default `sphere 1`, `box 2`, ...).

use std::path::Path;

use parry3d_f64::shape::{Cuboid, Shape, SharedShape};
use serde::{Deserialize, Serialize};

use crate::robot::to_pose;
use crate::{Isometry3, Point3, Real, Translation3, UnitQuaternion, Vector3};

/// The clearance kept when `margin` is not given (m).
pub const DEFAULT_MARGIN: Real = 0.03;
/// The carried object's size across the hands' axis when none is given: depth and height (m).
pub const DEFAULT_OBJECT_SIZE: [Real; 2] = [0.2, 0.2];

/// No coordinate or size beyond this (m): a typo, and beyond parry's precision.
const MAX_COORD: Real = 100.0;
/// No obstacle faster than this (m/s).
const MAX_SPEED: Real = 10.0;

/// Why a scene cannot be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}: {message}")]
pub struct SceneError {
    /// The file (or `scene` for a scene given as text).
    pub file: String,
    /// What is wrong, naming the key.
    pub message: String,
}

/// An obstacle's shape at `t = 0` (root frame, m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ObstacleShape {
    /// A ball.
    Sphere {
        /// Centre.
        center: [Real; 3],
        /// Radius.
        radius: Real,
    },
    /// A box turned about +z.
    Box {
        /// Centre.
        center: [Real; 3],
        /// Half its size along its axes.
        half_extents: [Real; 3],
        /// Turn about +z (rad).
        yaw: Real,
    },
    /// The points within `radius` of the segment `a`–`b`.
    Capsule {
        /// One end of the axis.
        a: [Real; 3],
        /// The other end.
        b: [Real; 3],
        /// Radius.
        radius: Real,
    },
}

/// One obstacle of a scene.
#[derive(Debug, Clone)]
pub struct Obstacle {
    /// Its name, for reports.
    pub name: String,
    /// Its shape at `t = 0`.
    pub shape: ObstacleShape,
    /// Its velocity (m/s).
    pub velocity: Vector3,
    /// The parry shape in the obstacle's own frame.
    parry: SharedShape,
    /// The obstacle's frame at `t = 0`.
    frame: Isometry3,
    /// A sphere enclosing it, in its frame (centre, radius).
    bound: (Vector3, Real),
}

impl Obstacle {
    fn new(name: String, shape: ObstacleShape, velocity: Vector3) -> Self {
        let v = |a: [Real; 3]| Vector3::new(a[0], a[1], a[2]);
        let (parry, frame) = match shape {
            ObstacleShape::Sphere { center, radius } => (
                SharedShape::ball(radius),
                Isometry3::translation(center[0], center[1], center[2]),
            ),
            ObstacleShape::Box {
                center,
                half_extents: h,
                yaw,
            } => (
                SharedShape::cuboid(h[0], h[1], h[2]),
                Isometry3::from_parts(
                    Translation3::from(v(center)),
                    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
                ),
            ),
            ObstacleShape::Capsule { a, b, radius } => {
                let (a, b) = (v(a), v(b));
                let axis = b - a;
                // parry's capsule_z lies along z: turn z onto the axis.
                let turn = UnitQuaternion::rotation_between(&Vector3::z(), &axis).unwrap_or_else(|| {
                    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
                });
                (
                    SharedShape::capsule_z(axis.norm() / 2.0, radius),
                    Isometry3::from_parts(Translation3::from((a + b) / 2.0), turn),
                )
            }
        };
        let b = parry.compute_local_bounding_sphere();
        let c = b.center();
        Self {
            name,
            shape,
            velocity,
            bound: (Vector3::new(c.x, c.y, c.z), b.radius()),
            parry,
            frame,
        }
    }

    /// The obstacle's frame at time `t` (s).
    pub fn frame_at(&self, t: Real) -> Isometry3 {
        Translation3::from(self.velocity * t) * self.frame
    }

    /// The parry shape, in the frame of [`Self::frame_at`].
    pub fn shape(&self) -> &SharedShape {
        &self.parry
    }

    /// A sphere enclosing the obstacle at `t` (world centre, radius).
    pub fn bounding_sphere(&self, t: Real) -> (Vector3, Real) {
        (
            (self.frame_at(t) * Point3::from(self.bound.0)).coords,
            self.bound.1,
        )
    }

    /// Whether it moves.
    pub fn moves(&self) -> bool {
        self.velocity != Vector3::zeros()
    }

    /// The obstacle's kind as a word (`sphere`, `box`, `capsule`).
    pub fn kind(&self) -> &'static str {
        match self.shape {
            ObstacleShape::Sphere { .. } => "sphere",
            ObstacleShape::Box { .. } => "box",
            ObstacleShape::Capsule { .. } => "capsule",
        }
    }

    /// The signed distance from the obstacle at `t` to a placed shape, with the witness point
    /// on the shape and the unit normal there pointing towards the obstacle (`None` where
    /// parry gives no answer).
    pub fn distance_to(
        &self,
        t: Real,
        shape: &dyn Shape,
        pose: &Isometry3,
    ) -> Option<(Real, Point3, Vector3)> {
        let c = parry3d_f64::query::contact(
            &to_pose(pose),
            shape,
            &to_pose(&self.frame_at(t)),
            self.parry.as_ref(),
            1.0e3,
        )
        .ok()
        .flatten()?;
        let n = c.normal1;
        Some((
            c.dist,
            Point3::new(c.point1.x, c.point1.y, c.point1.z),
            Vector3::new(n.x, n.y, n.z),
        ))
    }
}

/// The obstacles of a carry and the clearance kept from them.
#[derive(Debug, Clone)]
pub struct Scene {
    /// Clearance kept from every obstacle by the links and the object (m).
    pub margin: Real,
    /// The obstacles.
    pub obstacles: Vec<Obstacle>,
    /// Where it was read from (the absolute path of a file).
    pub source: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    margin: Option<Real>,
    #[serde(default)]
    sphere: Vec<SphereFile>,
    #[serde(default, rename = "box")]
    boxes: Vec<BoxFile>,
    #[serde(default)]
    capsule: Vec<CapsuleFile>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SphereFile {
    name: Option<String>,
    center: [Real; 3],
    radius: Real,
    velocity: Option<[Real; 3]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct BoxFile {
    name: Option<String>,
    center: [Real; 3],
    half_extents: [Real; 3],
    #[serde(default)]
    yaw: Real,
    velocity: Option<[Real; 3]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CapsuleFile {
    name: Option<String>,
    a: [Real; 3],
    b: [Real; 3],
    radius: Real,
    velocity: Option<[Real; 3]>,
}

impl Scene {
    /// Whether some obstacle moves.
    pub fn moves(&self) -> bool {
        self.obstacles.iter().any(Obstacle::moves)
    }

    /// Reads a scene file.
    ///
    /// # Errors
    /// [`SceneError`]: the file cannot be read, is not TOML of this shape, or a value is out of
    /// range (the message names the key).
    pub fn from_file(path: &Path) -> Result<Self, SceneError> {
        // The absolute path where there is one: reports name it, and `bimanual view` reads it
        // again from another folder.
        let file = std::fs::canonicalize(path)
            .unwrap_or_else(|_| path.to_path_buf())
            .display()
            .to_string();
        let text = std::fs::read_to_string(path).map_err(|e| SceneError {
            file: file.clone(),
            message: format!("cannot read the scene: {e}"),
        })?;
        Self::from_toml(&text, &file)
    }

    /// Parses a scene from TOML text; `file` names it in errors.
    ///
    /// ```
    /// use bimanual::scene::Scene;
    ///
    /// let s = Scene::from_toml("[[sphere]]\ncenter = [0.5, 0, 1]\nradius = 0.1\n", "scene").unwrap();
    /// assert_eq!((s.obstacles.len(), s.margin), (1, 0.03));
    /// assert!(Scene::from_toml("[[sphere]]\ncenter = [0.5, 0, 1]\nradius = -1\n", "scene").is_err());
    /// ```
    ///
    /// # Errors
    /// As [`Self::from_file`].
    pub fn from_toml(text: &str, file: &str) -> Result<Self, SceneError> {
        let bad = |message: String| SceneError {
            file: file.to_string(),
            message,
        };
        let f: SceneFile = toml::from_str(text).map_err(|e| bad(format!("not a scene: {}", e.message())))?;
        let margin = f.margin.unwrap_or(DEFAULT_MARGIN);
        if margin.is_nan() || !(0.0..=1.0).contains(&margin) {
            return Err(bad(format!("margin = {margin}: must be within [0, 1] m")));
        }
        let point = |key: &str, p: [Real; 3]| -> Result<Vector3, SceneError> {
            if p.iter().any(|v| v.is_nan() || v.abs() > MAX_COORD) {
                return Err(bad(format!(
                    "{key} = {p:?}: coordinates must be finite, within ±{MAX_COORD} m"
                )));
            }
            Ok(Vector3::new(p[0], p[1], p[2]))
        };
        let size = |key: &str, v: Real| -> Result<Real, SceneError> {
            if v.is_nan() || v <= 0.0 || v > MAX_COORD {
                return Err(bad(format!(
                    "{key} = {v}: must be positive, at most {MAX_COORD} m"
                )));
            }
            Ok(v)
        };
        let velocity = |key: &str, v: Option<[Real; 3]>| -> Result<Vector3, SceneError> {
            let v = point(key, v.unwrap_or([0.0; 3]))?;
            if v.norm() > MAX_SPEED {
                return Err(bad(format!("{key}: faster than {MAX_SPEED} m/s")));
            }
            Ok(v)
        };
        let mut obstacles = Vec::new();
        let named = |n: &Option<String>, kind: &str, i: usize| {
            n.clone().unwrap_or_else(|| format!("{kind} {}", i + 1))
        };
        for (i, s) in f.sphere.iter().enumerate() {
            let key = |k: &str| format!("sphere[{i}].{k}");
            point(&key("center"), s.center)?;
            size(&key("radius"), s.radius)?;
            let shape = ObstacleShape::Sphere {
                center: s.center,
                radius: s.radius,
            };
            obstacles.push(Obstacle::new(
                named(&s.name, "sphere", i),
                shape,
                velocity(&key("velocity"), s.velocity)?,
            ));
        }
        for (i, b) in f.boxes.iter().enumerate() {
            let key = |k: &str| format!("box[{i}].{k}");
            point(&key("center"), b.center)?;
            for h in b.half_extents {
                size(&key("half_extents"), h)?;
            }
            if !b.yaw.is_finite() || b.yaw.abs() > 1e3 {
                return Err(bad(format!(
                    "{} = {}: must be finite, within ±1000 rad",
                    key("yaw"),
                    b.yaw
                )));
            }
            let shape = ObstacleShape::Box {
                center: b.center,
                half_extents: b.half_extents,
                yaw: b.yaw,
            };
            obstacles.push(Obstacle::new(
                named(&b.name, "box", i),
                shape,
                velocity(&key("velocity"), b.velocity)?,
            ));
        }
        for (i, c) in f.capsule.iter().enumerate() {
            let key = |k: &str| format!("capsule[{i}].{k}");
            let (a, b) = (point(&key("a"), c.a)?, point(&key("b"), c.b)?);
            size(&key("radius"), c.radius)?;
            if (b - a).norm() > MAX_COORD {
                return Err(bad(format!("{}: longer than {MAX_COORD} m", key("b"))));
            }
            let shape = ObstacleShape::Capsule {
                a: c.a,
                b: c.b,
                radius: c.radius,
            };
            obstacles.push(Obstacle::new(
                named(&c.name, "capsule", i),
                shape,
                velocity(&key("velocity"), c.velocity)?,
            ));
        }
        let mut names: Vec<&str> = obstacles.iter().map(|o| o.name.as_str()).collect();
        names.sort_unstable();
        if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
            return Err(bad(format!("two obstacles are named `{}`", w[0])));
        }
        Ok(Self {
            margin,
            obstacles,
            source: file.to_string(),
        })
    }
}

/// The carried object: a box whose length spans the hands (along their axis), `size` across
/// it (depth and height, m).
#[derive(Debug, Clone)]
pub struct CarriedObject {
    /// Depth (horizontal, across the hands' axis) and height (m).
    pub size: [Real; 2],
}

impl CarriedObject {
    /// The object's box and its pose, held between hands at `left` and `right` (world): its y
    /// axis along `left − right`, its z axis the vertical made perpendicular to that; `None`
    /// where the hands coincide.
    /// (A plain parry `Cuboid`: nothing is allocated, so the IK's obstacle rows can place it
    /// at every iteration.)
    pub fn placed(&self, left: &Vector3, right: &Vector3) -> Option<(Cuboid, Isometry3)> {
        let span = left - right;
        let width = span.norm();
        let y = span.try_normalize(1e-9)?;
        let up = Vector3::z() - y * y.z;
        let z = up
            .try_normalize(1e-9)
            .unwrap_or_else(|| y.cross(&Vector3::x()).normalize());
        let x = y.cross(&z);
        let rot = crate::Rotation3::from_basis_unchecked(&[x, y, z]);
        let pose = Isometry3::from_parts(
            Translation3::from((left + right) * 0.5),
            UnitQuaternion::from_rotation_matrix(&rot),
        );
        Some((
            Cuboid::new(parry3d_f64::math::Vector::new(
                self.size[0] / 2.0,
                width / 2.0,
                self.size[1] / 2.0,
            )),
            pose,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scene_reads_every_kind_and_refuses_bad_values_by_key() {
        let text = "margin = 0.05\n[[sphere]]\ncenter = [0.45, 0.0, 1.0]\nradius = 0.08\n\
                    [[box]]\ncenter = [0.5, -0.2, 0.8]\nhalf_extents = [0.1, 0.1, 0.3]\nyaw = 0.5\n\
                    [[capsule]]\nname = \"pole\"\na = [0.4, 0.3, 0.6]\nb = [0.4, 0.3, 1.2]\nradius = 0.04\nvelocity = [0, -0.1, 0]\n";
        let s = Scene::from_toml(text, "s.toml").unwrap();
        assert_eq!(s.margin, 0.05);
        let names: Vec<&str> = s.obstacles.iter().map(|o| o.name.as_str()).collect();
        assert_eq!(names, ["sphere 1", "box 1", "pole"]);
        assert!(s.obstacles[2].moves() && !s.obstacles[0].moves());
        // The scene moves where one of its obstacles does.
        assert!(s.moves());
        let still = Scene::from_toml("[[sphere]]\ncenter = [0, 0, 1]\nradius = 0.1\n", "s.toml").unwrap();
        assert!(!still.moves());
        for (bad, key) in [
            (
                "[[sphere]]\ncenter = [0, 0, nan]\nradius = 0.1\n",
                "sphere[0].center",
            ),
            (
                "[[box]]\ncenter = [0, 0, 0]\nhalf_extents = [0.1, 0, 0.1]\n",
                "box[0].half_extents",
            ),
            ("margin = -1\n", "margin"),
            (
                "[[capsule]]\na = [0, 0, 0]\nb = [0, 0, 1]\nradius = 0.1\nvelocity = [100, 0, 0]\n",
                "capsule[0].velocity",
            ),
            ("[[cone]]\n", "cone"),
        ] {
            let e = Scene::from_toml(bad, "s.toml").unwrap_err();
            assert!(e.to_string().contains(key), "{e}");
        }
    }

    #[test]
    fn distances_to_each_kind_are_the_hand_derived_ones() {
        // A unit ball at the origin of the world as the probe; each obstacle placed so that
        // the gap is known by hand: sphere at x = 3 (r 0.5): 1.5; box of half size 0.5 at x = 3
        // turned by a quarter turn (still a cube): 1.5; a vertical capsule from z = 3 up
        // (r 0.5): 1.5; the capsule moving down at 1 m/s, at t = 1: 0.5.
        let probe = SharedShape::ball(1.0);
        let s = Scene::from_toml(
            "[[sphere]]\ncenter = [3, 0, 0]\nradius = 0.5\n\
             [[box]]\ncenter = [0, 3, 0]\nhalf_extents = [0.5, 0.5, 0.5]\nyaw = 1.5707963267948966\n\
             [[capsule]]\na = [0, 0, 3]\nb = [0, 0, 9]\nradius = 0.5\nvelocity = [0, 0, -1]\n",
            "s",
        )
        .unwrap();
        let at = Isometry3::identity();
        for o in &s.obstacles {
            let (d, p, n) = o.distance_to(0.0, probe.as_ref(), &at).unwrap();
            assert!((d - 1.5).abs() < 1e-9, "{}: {d}", o.name);
            // The witness point is on the probe's surface, the normal towards the obstacle.
            assert!((p.coords.norm() - 1.0).abs() < 1e-9 && (n - p.coords).norm() < 1e-9);
        }
        let (d, ..) = s.obstacles[2].distance_to(1.0, probe.as_ref(), &at).unwrap();
        assert!((d - 0.5).abs() < 1e-9, "{d}");
    }

    #[test]
    fn the_object_spans_the_hands_with_its_height_vertical() {
        let o = CarriedObject { size: [0.2, 0.1] };
        let (shape, pose) = o
            .placed(&Vector3::new(0.0, 0.2, 1.0), &Vector3::new(0.0, -0.2, 1.0))
            .unwrap();
        let c = shape.half_extents;
        assert_eq!((c.x, c.y, c.z), (0.1, 0.2, 0.05));
        assert!((pose.translation.vector - Vector3::new(0.0, 0.0, 1.0)).norm() < 1e-15);
        assert!((pose.rotation * Vector3::z() - Vector3::z()).norm() < 1e-12);
        assert!(o.placed(&Vector3::zeros(), &Vector3::zeros()).is_none());
    }
}
