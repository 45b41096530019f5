//! What the page draws of each link, as triangles in the link's frame: the URDF's visual
//! geometry (box, cylinder, capsule, sphere; STL and OBJ meshes on disk, reduced to a cap),
//! else its collision geometry, else a stick figure of its joints.

use std::f64::consts::PI;

use crate::robot::{geometry, read_mesh, CollisionGeometry, RobotModel, TriangleMesh};
use crate::{Isometry3, Point3, Real, Vector3};

/// Triangles per mesh at most after reduction (a page of 40 such links stays well under
/// 5 MB).
pub const MESH_TRIANGLE_CAP: usize = 3000;

/// Radius of the stick figure's segments (m).
pub const STICK_RADIUS: Real = 0.012;

/// Where a body's triangles come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Source {
    /// The link's `<visual>` elements.
    Visual,
    /// Its `<collision>` elements (it has no usable visual geometry).
    Collision,
    /// Segments to its child joints (no usable geometry at all).
    Stick,
}

/// The triangles drawn for one link, in the link's frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// Index of the link in [`RobotModel::links`].
    pub link: usize,
    /// Where the triangles come from.
    pub source: Source,
    /// RGB in 0…1.
    pub color: [f32; 3],
    /// Vertex positions (x, y, z per vertex).
    pub positions: Vec<f32>,
    /// Unit normals, one per vertex.
    pub normals: Vec<f32>,
    /// Triangles, three vertex indices each.
    pub indices: Vec<u32>,
}

impl Body {
    fn new(link: usize, source: Source, color: [f32; 3]) -> Self {
        Self {
            link,
            source,
            color,
            positions: Vec::new(),
            normals: Vec::new(),
            indices: Vec::new(),
        }
    }

    /// The number of triangles.
    pub fn triangles(&self) -> usize {
        self.indices.len() / 3
    }

    fn vertex(&mut self, p: Point3, n: Vector3) -> u32 {
        let i = (self.positions.len() / 3) as u32;
        self.positions.extend([p.x as f32, p.y as f32, p.z as f32]);
        let n = n.try_normalize(1e-12).unwrap_or_else(Vector3::z);
        self.normals.extend([n.x as f32, n.y as f32, n.z as f32]);
        i
    }

    /// Appends `mesh` placed by `pose` (scaled by `scale` first), with smooth normals.
    fn append(&mut self, mesh: &TriangleMesh, pose: &Isometry3, scale: &Vector3) {
        let mut normals = vec![Vector3::zeros(); mesh.vertices.len()];
        let points: Vec<Point3> = mesh
            .vertices
            .iter()
            .map(|v| pose * Point3::new(v[0] * scale.x, v[1] * scale.y, v[2] * scale.z))
            .collect();
        for t in &mesh.triangles {
            let [a, b, c] = t.map(|i| points[i as usize]);
            // Area-weighted: the cross product's length is twice the area.
            let n = (b - a).cross(&(c - a));
            for &i in t {
                normals[i as usize] += n;
            }
        }
        // A mirroring scale turns the triangles inside out: keep them counter-clockwise.
        let flip = scale.x * scale.y * scale.z < 0.0;
        let base: Vec<u32> = points
            .iter()
            .zip(&normals)
            .map(|(p, n)| self.vertex(*p, *n))
            .collect();
        for t in &mesh.triangles {
            let [a, b, c] = t.map(|i| base[i as usize]);
            self.indices.extend(if flip { [a, c, b] } else { [a, b, c] });
        }
    }
}

/// A box of full side lengths `size`, centred at the origin (flat faces: 24 vertices).
pub fn box_mesh(size: &Vector3) -> TriangleMesh {
    let h = size * 0.5;
    let mut m = TriangleMesh::default();
    for axis in 0..3 {
        for sign in [-1.0, 1.0] {
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            let base = m.vertices.len() as u32;
            for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                let mut p = [0.0; 3];
                p[axis] = sign * h[axis];
                p[u] = a * h[u] * sign;
                p[v] = b * h[v];
                m.vertices.push(p);
            }
            m.triangles.push([base, base + 1, base + 2]);
            m.triangles.push([base, base + 2, base + 3]);
        }
    }
    m
}

/// Segments around a circle.
const SEGMENTS: usize = 24;

/// A cylinder along z of `length` centred at the origin, with its caps (separate cap
/// vertices, so that smooth normals keep the edge sharp).
pub fn cylinder_mesh(radius: Real, length: Real) -> TriangleMesh {
    let mut m = TriangleMesh::default();
    let h = 0.5 * length;
    let ring = |m: &mut TriangleMesh, z: Real| {
        let base = m.vertices.len() as u32;
        for i in 0..SEGMENTS {
            let a = 2.0 * PI * i as Real / SEGMENTS as Real;
            m.vertices.push([radius * a.cos(), radius * a.sin(), z]);
        }
        base
    };
    let (bottom, top) = (ring(&mut m, -h), ring(&mut m, h));
    let s = SEGMENTS as u32;
    for i in 0..s {
        let j = (i + 1) % s;
        m.triangles.push([bottom + i, bottom + j, top + j]);
        m.triangles.push([bottom + i, top + j, top + i]);
    }
    for (z, up) in [(-h, false), (h, true)] {
        let rim = ring(&mut m, z);
        let centre = m.vertices.len() as u32;
        m.vertices.push([0.0, 0.0, z]);
        for i in 0..s {
            let j = (i + 1) % s;
            m.triangles.push(if up {
                [centre, rim + i, rim + j]
            } else {
                [centre, rim + j, rim + i]
            });
        }
    }
    m
}

/// A sphere (latitude–longitude), or with `stretch` > 0 a capsule along z: the two
/// hemispheres moved apart by `stretch`.
pub fn sphere_mesh(radius: Real, stretch: Real) -> TriangleMesh {
    let mut m = TriangleMesh::default();
    let rings = SEGMENTS / 2;
    // Upper hemisphere moved up, lower moved down; with a stretch the equator is there twice
    // and the band between its copies is the capsule's cylinder.
    let mut rows: Vec<(Real, Real)> = (0..=rings / 2)
        .map(|r| (PI * r as Real / rings as Real, 0.5 * stretch))
        .collect();
    let lower = if stretch > 0.0 { rings / 2 } else { rings / 2 + 1 };
    rows.extend((lower..=rings).map(|r| (PI * r as Real / rings as Real, -0.5 * stretch)));
    for &(polar, shift) in &rows {
        for i in 0..=SEGMENTS {
            let a = 2.0 * PI * i as Real / SEGMENTS as Real;
            m.vertices.push([
                radius * polar.sin() * a.cos(),
                radius * polar.sin() * a.sin(),
                radius * polar.cos() + shift,
            ]);
        }
    }
    let w = (SEGMENTS + 1) as u32;
    for r in 0..(rows.len() - 1) as u32 {
        for i in 0..SEGMENTS as u32 {
            let (a, b) = (r * w + i, (r + 1) * w + i);
            m.triangles.push([a, b, b + 1]);
            m.triangles.push([a, b + 1, a + 1]);
        }
    }
    m
}

/// Reduces `mesh` to at most `cap` triangles by vertex clustering: vertices are snapped to a
/// grid, those in one cell merged at their mean, and triangles that collapse dropped; the
/// grid is coarsened until the cap holds. Written here because what it must do is small (a
/// display copy, not a faithful simplification) and the crates that simplify well
/// (meshopt) build C++.
pub fn reduce(mesh: &TriangleMesh, cap: usize) -> TriangleMesh {
    if mesh.triangles.len() <= cap || mesh.vertices.is_empty() {
        return mesh.clone();
    }
    let mut lo = [Real::INFINITY; 3];
    let mut hi = [Real::NEG_INFINITY; 3];
    for v in &mesh.vertices {
        for a in 0..3 {
            lo[a] = lo[a].min(v[a]);
            hi[a] = hi[a].max(v[a]);
        }
    }
    let extent = (0..3).map(|a| hi[a] - lo[a]).fold(0.0, Real::max).max(1e-12);
    // The grids are 256 cells across, coarsened by 3/4 until the cap holds (or 2 cells are
    // left); the first that holds wins. The triangles left fall as the grid coarsens (flat
    // while the cells are finer than the mesh's own spacing, then fast): a bisection over the
    // grids finds that first one in a few passes instead of trying every grid from 256.
    let cells = |k: i32| 256.0 * (0.75 as Real).powi(k);
    let last = (0..).find(|&k| cells(k) <= 2.0).unwrap_or(0);
    let at = |k: i32| cluster(mesh, &lo, extent / cells(k));
    // The coarsest grid is the answer where nothing finer holds the cap.
    let (mut fails, mut holds) = (-1, last);
    let mut best = None;
    while holds - fails > 1 {
        let mid = (fails + holds) / 2;
        let reduced = at(mid);
        if reduced.triangles.len() <= cap {
            (holds, best) = (mid, Some(reduced));
        } else {
            fails = mid;
        }
    }
    best.unwrap_or_else(|| at(last))
}

fn cluster(mesh: &TriangleMesh, lo: &[Real; 3], cell: Real) -> TriangleMesh {
    // Lookups only (the maps are never iterated): a fast hash, not std's SipHash, which was a
    // third of the wall time of writing a meshed robot's replay page.
    let mut index = rustc_hash::FxHashMap::default();
    let mut sums: Vec<([Real; 3], Real)> = Vec::new();
    let of: Vec<u32> = mesh
        .vertices
        .iter()
        .map(|v| {
            let key = [0, 1, 2].map(|a| ((v[a] - lo[a]) / cell).floor() as i64);
            let i = *index.entry(key).or_insert_with(|| {
                sums.push(([0.0; 3], 0.0));
                sums.len() - 1
            });
            for a in 0..3 {
                sums[i].0[a] += v[a];
            }
            sums[i].1 += 1.0;
            i as u32
        })
        .collect();
    let mut seen = rustc_hash::FxHashSet::default();
    let triangles = mesh
        .triangles
        .iter()
        .map(|t| t.map(|i| of[i as usize]))
        .filter(|[a, b, c]| a != b && b != c && a != c)
        .filter(|t| {
            let mut key = *t;
            key.sort_unstable();
            seen.insert(key)
        })
        .collect();
    TriangleMesh {
        vertices: sums.iter().map(|(s, n)| s.map(|x| x / n)).collect(),
        triangles,
    }
}

/// The primitive or mesh of one geometry element as triangles (meshes reduced to `cap`), or
/// why it cannot be drawn.
fn element_mesh(g: &CollisionGeometry, cap: usize) -> Result<(TriangleMesh, Vector3), String> {
    let finite = |v: Real| v.is_finite() && v > 0.0 && v < 1e3;
    let one = Vector3::new(1.0, 1.0, 1.0);
    match g {
        CollisionGeometry::Box { size } if size.iter().all(|&v| finite(v)) => Ok((box_mesh(size), one)),
        CollisionGeometry::Cylinder { radius, length } if finite(*radius) && finite(*length) => {
            Ok((cylinder_mesh(*radius, *length), one))
        }
        CollisionGeometry::Capsule { radius, length } if finite(*radius) && finite(*length) => {
            Ok((sphere_mesh(*radius, *length), one))
        }
        CollisionGeometry::Sphere { radius } if finite(*radius) => Ok((sphere_mesh(*radius, 0.0), one)),
        CollisionGeometry::Mesh {
            filename,
            resolved: Some(path),
            scale,
        } => {
            if !scale
                .iter()
                .all(|v| v.is_finite() && v.abs() > 1e-9 && v.abs() < 1e3)
            {
                return Err(format!("mesh `{filename}` has an implausible scale"));
            }
            let mesh = read_mesh(path).map_err(|e| format!("mesh `{filename}`: {e}"))?;
            if mesh
                .vertices
                .iter()
                .flatten()
                .any(|v| !v.is_finite() || v.abs() > 1e3)
            {
                return Err(format!("mesh `{filename}` has vertices beyond ±1000"));
            }
            if mesh.triangles.is_empty() {
                return Err(format!("mesh `{filename}` has no triangles"));
            }
            Ok((reduce(&mesh, cap), *scale))
        }
        CollisionGeometry::Mesh {
            filename,
            resolved: None,
            ..
        } => Err(format!("mesh `{filename}` is not on disk")),
        other => Err(format!("degenerate geometry {other:?}")),
    }
}

/// Grey for links whose URDF gives no colour.
const DEFAULT_COLOR: [f32; 3] = [0.72, 0.74, 0.78];
/// The stick figure's colour.
const STICK_COLOR: [f32; 3] = [0.45, 0.52, 0.62];

/// The colour of a URDF material: its own `<color>`, else the robot-level material of its
/// name.
fn material_color(robot: &urdf_rs::Robot, m: Option<&urdf_rs::Material>) -> Option<[f32; 3]> {
    let m = m?;
    let color = m.color.as_ref().or_else(|| {
        robot
            .materials
            .iter()
            .find(|r| r.name == m.name)
            .and_then(|r| r.color.as_ref())
    })?;
    let c = color.rgba;
    let ok = (0..3).all(|i| c[i].is_finite() && (0.0..=1.0).contains(&c[i]));
    ok.then(|| [c[0] as f32, c[1] as f32, c[2] as f32])
}

/// What is drawn for every link of `model` (links with nothing to draw — no geometry, no
/// child joint away from their origin, no movable parent joint — are left out), and the
/// reasons some geometry could not be used.
pub fn bodies(model: &RobotModel, cap: usize) -> (Vec<Body>, Vec<String>) {
    use rayon::prelude::*;
    let urdf = model.urdf();
    // Link by link in parallel (reading and reducing a meshed robot's visual meshes is most
    // of its page's cost), gathered in the URDF's order.
    let drawn: Vec<(Option<Body>, Vec<String>)> = urdf
        .links
        .par_iter()
        .map(|link| {
            let mut notes = Vec::new();
            let Ok(index) = model.link(&link.name) else {
                return (None, notes);
            };
            let mut color = None;
            let visual = {
                let mut b = Body::new(index, Source::Visual, DEFAULT_COLOR);
                for v in &link.visual {
                    match element_mesh(&geometry(&v.geometry, &model.path), cap) {
                        Ok((mesh, scale)) => {
                            b.append(&mesh, &crate::robot::pose_from_urdf(&v.origin), &scale);
                            color = color.or_else(|| material_color(urdf, v.material.as_ref()));
                        }
                        Err(e) => notes.push(format!("link `{}`: visual {e}", link.name)),
                    }
                }
                b
            };
            let body = if visual.triangles() > 0 {
                Body {
                    color: color.unwrap_or(DEFAULT_COLOR),
                    ..visual
                }
            } else {
                let mut b = Body::new(index, Source::Collision, DEFAULT_COLOR);
                for c in &model.links[index].collisions {
                    if let Ok((mesh, scale)) = element_mesh(&c.geometry, cap) {
                        b.append(&mesh, &c.origin, &scale);
                    }
                }
                if b.triangles() > 0 {
                    b
                } else {
                    stick(model, index)
                }
            };
            ((body.triangles() > 0).then_some(body), notes)
        })
        .collect();
    let mut out = Vec::new();
    let mut notes = Vec::new();
    for (body, n) in drawn {
        out.extend(body);
        notes.extend(n);
    }
    (out, notes)
}

/// The stick figure of a link: a segment from its origin to each child joint's origin, and a
/// ball at its origin when a movable joint turns it.
fn stick(model: &RobotModel, link: usize) -> Body {
    let mut b = Body::new(link, Source::Stick, STICK_COLOR);
    let l = &model.links[link];
    for &j in &l.child_joints {
        let to = model.joints[j].origin.translation.vector;
        let length = to.norm();
        if !(1e-3..1e2).contains(&length) {
            continue;
        }
        // The cylinder (along z, centred) turned onto the segment and moved to its middle.
        let rotation = crate::UnitQuaternion::rotation_between(&Vector3::z(), &to)
            .unwrap_or_else(|| crate::UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI));
        let pose = Isometry3::from_parts(crate::Translation3::from(to * 0.5), rotation);
        b.append(
            &cylinder_mesh(STICK_RADIUS, length),
            &pose,
            &Vector3::new(1.0, 1.0, 1.0),
        );
    }
    let turned = l.parent_joint.is_some_and(|j| model.joints[j].kind.is_movable());
    if turned {
        b.append(
            &sphere_mesh(1.4 * STICK_RADIUS, 0.0),
            &Isometry3::identity(),
            &Vector3::new(1.0, 1.0, 1.0),
        );
    }
    b
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The enclosed volume of a closed mesh by the divergence theorem (sum of signed
    /// tetrahedra from the origin): positive when the triangles are counter-clockwise seen
    /// from outside.
    fn volume(m: &TriangleMesh) -> Real {
        m.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| Vector3::from(m.vertices[i as usize]));
                a.dot(&b.cross(&c)) / 6.0
            })
            .sum()
    }

    #[test]
    fn primitives_are_closed_outward_and_of_the_right_volume() {
        // Box: exact. Cylinder and sphere: the inscribed polygon's area ratio
        // n/(2π)·sin(2π/n) = 0.9886 at 24 segments bounds the cylinder; the sphere's
        // lat-long polyhedron is within 3 % at 12 rings.
        let b = box_mesh(&Vector3::new(0.1, 0.2, 0.3));
        assert!((volume(&b) - 0.006).abs() < 1e-12, "{}", volume(&b));
        let n = SEGMENTS as Real;
        let c = cylinder_mesh(0.1, 0.5);
        let exact = PI * 0.01 * 0.5 * n / (2.0 * PI) * (2.0 * PI / n).sin();
        assert!((volume(&c) - exact).abs() < 1e-12, "{} vs {exact}", volume(&c));
        let s = sphere_mesh(0.2, 0.0);
        let ball = 4.0 / 3.0 * PI * 0.008;
        assert!(volume(&s) > 0.97 * ball && volume(&s) < ball, "{}", volume(&s));
        let capsule = sphere_mesh(0.2, 0.3);
        let more = volume(&capsule) - volume(&s);
        // The stretched part is a 24-gon prism of height 0.3.
        let prism = 0.3 * 0.04 * n / 2.0 * (2.0 * PI / n).sin();
        assert!((more - prism).abs() < 1e-9, "{more} vs {prism}");
    }

    #[test]
    fn reduction_keeps_a_fine_sphere_under_the_cap_and_inside_its_hull() {
        // A sphere of 48 rings × 96 segments (9,024 triangles) reduced to 1,000: the
        // clustered vertices are means of vertices on the sphere, so they lie inside it and
        // (cells ≪ radius) close to it; the volume stays within 10 %.
        let fine = {
            let mut m = TriangleMesh::default();
            let (rings, segs) = (48u32, 96u32);
            for r in 0..=rings {
                let polar = PI * Real::from(r) / Real::from(rings);
                for i in 0..=segs {
                    let a = 2.0 * PI * Real::from(i) / Real::from(segs);
                    m.vertices
                        .push([polar.sin() * a.cos(), polar.sin() * a.sin(), polar.cos()]);
                }
            }
            let w = segs + 1;
            for r in 0..rings {
                for i in 0..segs {
                    let (a, b) = (r * w + i, (r + 1) * w + i);
                    m.triangles.push([a, b, b + 1]);
                    m.triangles.push([a, b + 1, a + 1]);
                }
            }
            m
        };
        let reduced = reduce(&fine, 1000);
        assert!(reduced.triangles.len() <= 1000 && reduced.triangles.len() > 200);
        for v in &reduced.vertices {
            let r = Vector3::from(*v).norm();
            assert!(r <= 1.0 + 1e-12 && r > 0.85, "{r}");
        }
        let full = volume(&fine);
        assert!((volume(&reduced) - full).abs() < 0.1 * full);
    }
}
