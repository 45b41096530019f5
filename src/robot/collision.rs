//! Collision shapes (parry3d) of a dual-arm robot, placed by forward kinematics, and the
//! minimum distance between the two arms with its witness points and link pair.
//!
//! Shapes come from the URDF collision elements: box, cylinder, sphere and capsule as parry
//! primitives; meshes (STL or OBJ) only when the file is on disk, as the convex hull of their
//! vertices (conservative: never smaller than the mesh). parry 0.31 speaks glam, not nalgebra:
//! every pose crosses over in [`to_pose`], the one place that converts (mind the quaternion
//! order: nalgebra stores (i, j, k, w) and builds with `new(w, i, j, k)`; glam builds with
//! `from_xyzw`).

use std::collections::HashSet;
use std::sync::Arc;

use parry3d_f64::math::{Pose, Vector as GVector};
use parry3d_f64::shape::SharedShape;

use crate::arms::Side;
use crate::robot::chain::{ChainState, LinkAnchor};
use crate::robot::config::DualArm;
use crate::robot::model::{CollisionGeometry, RobotModel};
use crate::scene::{CarriedObject, Obstacle, Scene};
use crate::{Isometry3, Matrix3, Point3, Real, UnitQuaternion, Vector3};

/// Converts a nalgebra isometry to a parry pose.
pub fn to_pose(iso: &Isometry3) -> Pose {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion().coords; // (i, j, k, w)
    Pose::from_parts(
        GVector::new(t.x, t.y, t.z),
        parry3d_f64::glamx::DQuat::from_xyzw(q.x, q.y, q.z, q.w),
    )
}

fn from_gvec(v: GVector) -> Point3 {
    Point3::new(v.x, v.y, v.z)
}

/// Who moves a collision body.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Owner {
    /// Carried by an arm's chain.
    Arm(Side),
    /// Fixed to the robot's base (torso, table, ...).
    Fixed,
}

/// One link's collision shapes.
#[derive(Debug, Clone)]
struct Body {
    link: usize,
    owner: Owner,
    anchor: Option<usize>,
    /// Pose of the link in its anchor frame (or in the world, for fixed bodies).
    offset: Isometry3,
    /// The nearest movable joint above the link (`None`: rigid with the root). Two bodies of the
    /// same group never move relative to each other and are not checked.
    group: Option<usize>,
    parts: Vec<Part>,
    /// A sphere enclosing all shapes, in the link frame (centre, radius): a pair whose spheres
    /// are farther apart than a query's range is skipped without a narrow-phase query.
    bound: (Vector3, Real),
}

impl Body {
    fn new(
        link: usize,
        owner: Owner,
        anchor: Option<usize>,
        offset: Isometry3,
        group: Option<usize>,
        shapes: Vec<(SharedShape, Isometry3)>,
    ) -> Self {
        let parts: Vec<Part> = shapes
            .into_iter()
            .map(|(shape, local)| Part::new(shape, local))
            .collect();
        let spheres: Vec<(Vector3, Real)> = parts.iter().map(|p| p.sphere).collect();
        Self {
            link,
            owner,
            anchor,
            offset,
            group,
            bound: enclosing_sphere(&spheres),
            parts,
        }
    }
}

/// One collision shape of a body, with what its queries are culled by and, for a convex hull,
/// its faster support function.
#[derive(Debug, Clone)]
struct Part {
    shape: SharedShape,
    /// Its pose in the link frame.
    local: Isometry3,
    /// Its bounding sphere, in the link frame (centre, radius).
    sphere: (Vector3, Real),
    /// Its bounding box, in the link frame.
    aabb: LocalBox,
    /// For a convex hull (a mesh's), its support function by climbing its vertex graph.
    climb: Option<Arc<Climb>>,
}

impl Part {
    fn new(shape: SharedShape, local: Isometry3) -> Self {
        let b = shape.compute_local_bounding_sphere();
        let c = b.center();
        Self {
            sphere: ((local * Point3::new(c.x, c.y, c.z)).coords, b.radius()),
            aabb: LocalBox::of(&shape, &local),
            climb: shape.as_convex_polyhedron().map(|p| Arc::new(Climb::of(p))),
            shape,
            local,
        }
    }
}

/// A convex hull's support function by hill climbing over the edges of its triangles, from the
/// vertex extreme along the nearest coordinate axis: a linear function's local maximum on a
/// convex polytope's vertex graph is its maximum, so this finds the farthest vertex in a few
/// steps instead of parry's scan of every vertex (TALOS's collision hulls hold ~250 vertices
/// each, and GJK asks for a support point at every iteration). Written here because parry's
/// `ConvexPolyhedron` scans, and no crate offers a climbing support map for parry.
#[derive(Debug)]
struct Climb {
    points: Vec<GVector>,
    /// Vertex `v`'s neighbours are `next[start[v]..start[v + 1]]`.
    start: Vec<u32>,
    next: Vec<u32>,
    /// The vertex extreme along +x, −x, +y, −y, +z, −z.
    seeds: [u32; 6],
}

impl Climb {
    fn of(hull: &parry3d_f64::shape::ConvexPolyhedron) -> Self {
        let points = hull.points().to_vec();
        let n = points.len();
        // Each vertex's degree at start[v + 1], then summed into offsets.
        let mut start = vec![0u32; n + 1];
        for e in hull.edges() {
            for &v in &e.vertices {
                start[v as usize + 1] += 1;
            }
        }
        for v in 0..n {
            start[v + 1] += start[v];
        }
        let mut fill = start.clone();
        let mut next = vec![0u32; start[n] as usize];
        for e in hull.edges() {
            let [a, b] = e.vertices;
            next[fill[a as usize] as usize] = b;
            fill[a as usize] += 1;
            next[fill[b as usize] as usize] = a;
            fill[b as usize] += 1;
        }
        let axes = [
            GVector::X,
            -GVector::X,
            GVector::Y,
            -GVector::Y,
            GVector::Z,
            -GVector::Z,
        ];
        let seeds = axes.map(|d| parry3d_f64::utils::point_cloud_support_point_id(d, &points) as u32);
        Self {
            points,
            start,
            next,
            seeds,
        }
    }
}

impl parry3d_f64::shape::SupportMap for Climb {
    fn local_support_point(&self, dir: GVector) -> GVector {
        let a = dir.abs();
        let axis = if a.x >= a.y && a.x >= a.z {
            usize::from(dir.x < 0.0)
        } else if a.y >= a.z {
            2 + usize::from(dir.y < 0.0)
        } else {
            4 + usize::from(dir.z < 0.0)
        };
        let mut v = self.seeds[axis] as usize;
        let mut best = self.points[v].dot(dir);
        loop {
            let mut moved = false;
            for &w in &self.next[self.start[v] as usize..self.start[v + 1] as usize] {
                let d = self.points[w as usize].dot(dir);
                if d > best {
                    (v, best, moved) = (w as usize, d, true);
                }
            }
            if !moved {
                return self.points[v];
            }
        }
    }
}

/// Parry's contact of two placed parts (world witness points and normal, as
/// `parry3d_f64::query::contact`), through [`Climb`] where one is a convex hull and neither a
/// ball (parry's dispatcher takes GJK on the two support maps for those pairs too, with its
/// scanning support; balls have their own routines).
fn contact(
    ga: &Pose,
    a: &Part,
    gb: &Pose,
    b: &Part,
    prediction: Real,
) -> Option<parry3d_f64::query::Contact> {
    use parry3d_f64::shape::SupportMap;
    let climbing = (a.climb.is_some() || b.climb.is_some())
        && a.shape.as_ball().is_none()
        && b.shape.as_ball().is_none();
    fn support(p: &Part) -> Option<&dyn SupportMap> {
        match &p.climb {
            Some(c) => Some(c.as_ref()),
            None => p.shape.as_support_map(),
        }
    }
    if let (true, Some(sa), Some(sb)) = (climbing, support(a), support(b)) {
        let pos12 = ga.inv_mul(gb);
        let mut c = parry3d_f64::query::details::contact_support_map_support_map(&pos12, sa, sb, prediction)?;
        c.transform_by_mut(ga, gb);
        return Some(c);
    }
    parry3d_f64::query::contact(ga, a.shape.as_ref(), gb, b.shape.as_ref(), prediction).ok()?
}

/// A lower bound of the signed distance between two shapes inside the spheres `(ca, ra)` and
/// `(cb, rb)` (world frame): moving one by the spheres' overlap separates the spheres, and so
/// the shapes, so even a penetration is no deeper than that.
fn sphere_gap(ca: &Vector3, ra: Real, cb: &Vector3, rb: Real) -> Real {
    (ca - cb).norm() - ra - rb
}

/// A shape's bounding box (parry's local AABB) placed in its link frame: centre, axes (the
/// columns) and half extents.
#[derive(Debug, Clone, Copy)]
struct LocalBox {
    centre: Vector3,
    axes: Matrix3,
    half: Vector3,
}

impl LocalBox {
    fn of(shape: &SharedShape, at: &Isometry3) -> Self {
        let b = shape.compute_local_aabb();
        let (lo, hi) = (b.mins, b.maxs);
        let c = Point3::new(0.5 * (lo.x + hi.x), 0.5 * (lo.y + hi.y), 0.5 * (lo.z + hi.z));
        Self {
            centre: (at * c).coords,
            axes: at.rotation.to_rotation_matrix().into_inner(),
            half: Vector3::new(0.5 * (hi.x - lo.x), 0.5 * (hi.y - lo.y), 0.5 * (hi.z - lo.z)),
        }
    }

    /// The box placed by the link's pose: world centre and axes.
    fn placed(&self, pose: &Isometry3) -> (Vector3, Matrix3) {
        (
            (pose * Point3::from(self.centre)).coords,
            pose.rotation.to_rotation_matrix().into_inner() * self.axes,
        )
    }
}

/// A lower bound of the signed distance between two shapes inside the placed boxes `a` and
/// `b` (world centre, axes; half extents): the largest gap between the boxes' projections on
/// one of their six face normals. A projection is never longer than the distance it projects,
/// and where the boxes overlap, moving one by its overlap along any axis separates them (and
/// so the shapes): a penetration is no deeper than that either. Tighter than the spheres for
/// the long links of an arm.
fn box_gap(
    (ca, aa, ha): (&Vector3, &Matrix3, &Vector3),
    (cb, ab, hb): (&Vector3, &Matrix3, &Vector3),
) -> Real {
    let d = cb - ca;
    let mut gap = Real::NEG_INFINITY;
    for i in 0..3 {
        let l = aa.column(i);
        let rb = (0..3).map(|j| hb[j] * l.dot(&ab.column(j)).abs()).sum::<Real>();
        gap = gap.max(l.dot(&d).abs() - ha[i] - rb);
        let l = ab.column(i);
        let ra = (0..3).map(|j| ha[j] * l.dot(&aa.column(j)).abs()).sum::<Real>();
        gap = gap.max(l.dot(&d).abs() - hb[i] - ra);
    }
    gap
}

/// The sphere (link frame) enclosing the `spheres`: centred at the mean of their centres,
/// radius reaching the farthest of them.
fn enclosing_sphere(spheres: &[(Vector3, Real)]) -> (Vector3, Real) {
    let centre = spheres.iter().map(|(c, _)| c).sum::<Vector3>() / spheres.len().max(1) as Real;
    let radius = spheres
        .iter()
        .map(|(c, r)| (c - centre).norm() + r)
        .fold(0.0, Real::max);
    (centre, radius)
}

/// The closest pair between two bodies.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkDistance {
    /// Signed distance: negative when the shapes overlap (minus the penetration depth).
    pub distance: Real,
    /// First link's name (the left arm's, for the arm–arm distance).
    pub link_a: String,
    /// Second link's name.
    pub link_b: String,
    /// Witness point on the first link, in the world frame.
    pub point_a: Point3,
    /// Witness point on the second link, in the world frame.
    pub point_b: Point3,
}

/// The closest points of one left-arm body and one right-arm body, with the chain segments that
/// carry them: what the IK needs to linearise their distance, `d(q + δq) ≈ d + nᵀ(J_r δq_r −
/// J_l δq_l)` with `J_l`, `J_r` the point Jacobians at the witness points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmPair {
    /// Signed distance (negative: overlap).
    pub distance: Real,
    /// Witness point on the left arm's body (world frame).
    pub point_left: Point3,
    /// Witness point on the right arm's body.
    pub point_right: Point3,
    /// Unit normal at the left witness point, pointing towards the right body.
    pub normal: Vector3,
    /// Left chain segment carrying the body (`None`: the chain's base).
    pub segment_left: Option<usize>,
    /// Right chain segment carrying the body.
    pub segment_right: Option<usize>,
    /// Model link indices ([`CollisionModel::link_name`]).
    pub link_left: usize,
    /// See `link_left`.
    pub link_right: usize,
}

/// Collision shapes of a dual-arm robot.
#[derive(Debug, Clone)]
pub struct CollisionModel {
    bodies: Vec<Body>,
    /// The left arm's and the right arm's bodies (indices into `bodies`).
    left: Vec<usize>,
    right: Vec<usize>,
    /// Per left × right body (row-major, `left` by `right`): whether the pair is checked (not
    /// ignored). The arm–arm queries run per IK iteration: a table, not a hash lookup.
    checked: Vec<bool>,
    link_names: Vec<String>,
    ignore: HashSet<(usize, usize)>,
    /// Rigid groups joined by one movable joint (MoveIt's "adjacent" links, with the links
    /// fixed to either side): never checked against each other.
    adjacent: HashSet<(Option<usize>, Option<usize>)>,
    /// Problems met while building the shapes (unreadable meshes, ...).
    pub warnings: Vec<String>,
    /// What the shapes were made of.
    pub summary: ShapeSummary,
    /// Obstacles around the robot and the object its hands carry ([`Self::with_scene`]).
    surroundings: Option<Arc<Surroundings>>,
}

/// What a robot's collision shapes were made of (`report.json` → `robot.collision_shapes`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct ShapeSummary {
    /// URDF collision elements taken as parry primitives (box, cylinder, sphere, capsule).
    pub primitives: usize,
    /// Mesh elements taken as the convex hull of their vertices: never smaller than the mesh
    /// (exact for a convex one); no convex decomposition.
    pub mesh_hulls: usize,
    /// Elements without a shape: meshes not on disk, unreadable or degenerate ones, unknown
    /// or implausible geometry (the warnings say which).
    pub skipped: usize,
}

impl ShapeSummary {
    fn add(&mut self, other: &Self) {
        self.primitives += other.primitives;
        self.mesh_hulls += other.mesh_hulls;
        self.skipped += other.skipped;
    }
}

/// Obstacles and the carried object, for the obstacle rows of the IK.
#[derive(Debug, Clone)]
struct Surroundings {
    scene: Scene,
    object: Option<CarriedObject>,
    /// Per tracked step, the time at which the obstacles are where the step meets them (the
    /// written trajectory's time of that step); `None`: the step's own time.
    step_times: Option<Vec<Real>>,
}

/// What an obstacle row's witness point is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RowBody {
    /// A link of an arm, on the chain segment carrying it (`None`: the chain's base).
    Arm(Side, Option<usize>),
    /// The carried object (moved by both tips).
    Object,
}

/// The closest points of a moving body (an arm link or the carried object) and an obstacle:
/// what the IK linearises, `d(q + δq) ≈ d − nᵀ J(p) δq`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObstacleRow {
    /// Signed distance (negative: overlap).
    pub distance: Real,
    /// Witness point on the body (world frame).
    pub point: Point3,
    /// Unit normal at the witness point, pointing towards the obstacle.
    pub normal: Vector3,
    /// The body.
    pub body: RowBody,
    /// Index of the obstacle in the scene.
    pub obstacle: usize,
    /// The body's model link ([`CollisionModel::link_name`]; `None`: the carried object).
    pub link: Option<usize>,
}

/// The smallest clearance to one obstacle at one posture.
#[derive(Debug, Clone, PartialEq)]
pub struct Clearance {
    /// The closest link and its distance (`None`: the robot has no collision shapes).
    pub link: Option<(Real, usize)>,
    /// The carried object's distance (`None`: no object).
    pub object: Option<Real>,
}

/// A distance ordered as a float by `total_cmp` (for the heap of the deepest contacts).
#[derive(Debug, Clone, Copy, PartialEq)]
struct OrderedDistance(Real);

impl Eq for OrderedDistance {}

impl PartialOrd for OrderedDistance {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for OrderedDistance {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}

fn pair(a: usize, b: usize) -> (usize, usize) {
    (a.min(b), a.max(b))
}

impl CollisionModel {
    /// Builds the shapes of every link of the robot: each arm's links (placed by its chain),
    /// and the others fixed where the held posture puts them.
    pub fn new(robot: &DualArm) -> Self {
        let model = &robot.model;
        let mut warnings = Vec::new();
        let mut owned = vec![None; model.links.len()];
        let mut anchors: Vec<(Owner, LinkAnchor)> = Vec::new();
        for side in Side::BOTH {
            for a in robot.arm(side).chain.anchors(model, |j| robot.held_value(j)) {
                owned[a.link] = Some(side);
                anchors.push((Owner::Arm(side), a));
            }
        }
        for (l, o) in owned.iter().enumerate() {
            if o.is_none() {
                if let Ok(pose) = model.pose_between(model.root, l, |j| robot.held_value(j)) {
                    anchors.push((
                        Owner::Fixed,
                        LinkAnchor {
                            link: l,
                            segment: None,
                            offset: pose,
                        },
                    ));
                }
            }
        }
        let links: Vec<usize> = anchors.iter().map(|(_, a)| a.link).collect();
        let (built, summary) = shapes_of_links(model, &links, &mut warnings);
        let mut bodies = Vec::new();
        for ((owner, a), shapes) in anchors.into_iter().zip(built) {
            if !shapes.is_empty() {
                bodies.push(Body::new(
                    a.link,
                    owner,
                    a.segment,
                    a.offset,
                    rigid_group(model, a.link),
                    shapes,
                ));
            }
        }
        let collision = &robot.config.collision;
        let ignore_names: Vec<(&str, &str)> = collision
            .ignore
            .iter()
            .chain(&collision.srdf_pairs)
            .map(|[a, b]| (a.as_str(), b.as_str()))
            .collect();
        Self::finish(model, bodies, &ignore_names, warnings, summary)
    }

    /// Shapes of every link of a URDF tree, all fixed at the posture `held(joint)`: for checking
    /// a model that has no arm configuration.
    pub fn for_model(model: &RobotModel, held: impl Fn(usize) -> Real) -> Self {
        let mut warnings = Vec::new();
        let placed: Vec<(usize, Isometry3)> = (0..model.links.len())
            .filter_map(|l| model.pose_between(model.root, l, &held).ok().map(|p| (l, p)))
            .collect();
        let links: Vec<usize> = placed.iter().map(|&(l, _)| l).collect();
        let (built, summary) = shapes_of_links(model, &links, &mut warnings);
        let mut bodies = Vec::new();
        for ((l, pose), shapes) in placed.into_iter().zip(built) {
            if !shapes.is_empty() {
                bodies.push(Body::new(
                    l,
                    Owner::Fixed,
                    None,
                    pose,
                    rigid_group(model, l),
                    shapes,
                ));
            }
        }
        Self::finish(model, bodies, &[], warnings, summary)
    }

    fn finish(
        model: &RobotModel,
        bodies: Vec<Body>,
        ignore_names: &[(&str, &str)],
        warnings: Vec<String>,
        summary: ShapeSummary,
    ) -> Self {
        let mut ignore = HashSet::new();
        for (a, b) in ignore_names {
            if let (Ok(a), Ok(b)) = (model.link(a), model.link(b)) {
                ignore.insert(pair(a, b));
            }
        }
        // Links joined by one joint touch by construction of most models, and so do the links
        // fixed to either of them.
        let mut adjacent = HashSet::new();
        for (j, joint) in model.joints.iter().enumerate() {
            ignore.insert(pair(joint.parent, joint.child));
            if joint.kind.is_movable() {
                let (a, b) = (rigid_group(model, joint.parent), Some(j));
                adjacent.insert((a.min(b), a.max(b)));
            }
        }
        let of = |side: Side| -> Vec<usize> {
            (0..bodies.len())
                .filter(|&i| bodies[i].owner == Owner::Arm(side))
                .collect()
        };
        let (left, right) = (of(Side::Left), of(Side::Right));
        let checked = left
            .iter()
            .flat_map(|&a| {
                right
                    .iter()
                    .map(|&b| !ignore.contains(&pair(bodies[a].link, bodies[b].link)))
                    .collect::<Vec<_>>()
            })
            .collect();
        Self {
            bodies,
            left,
            right,
            checked,
            link_names: model.links.iter().map(|l| l.name.clone()).collect(),
            ignore,
            adjacent,
            warnings,
            summary,
            surroundings: None,
        }
    }

    /// The same model with obstacles around it and, where the hands carry one, the object
    /// between the tips: [`Self::obstacle_rows`] and [`Self::clearances`] see them.
    #[must_use]
    pub fn with_scene(mut self, scene: Scene, object: Option<CarriedObject>) -> Self {
        self.surroundings = Some(Arc::new(Surroundings {
            scene,
            object,
            step_times: None,
        }));
        self
    }

    /// The same model whose obstacles a tracked step `i` meets where they are at
    /// `times[i]` (s; a moving obstacle where the written trajectory will be at that step),
    /// instead of at the step's own time. No effect without a scene.
    #[must_use]
    pub fn with_step_times(mut self, times: Vec<Real>) -> Self {
        if let Some(s) = self.surroundings.as_deref() {
            self.surroundings = Some(Arc::new(Surroundings {
                step_times: Some(times),
                ..s.clone()
            }));
        }
        self
    }

    /// Where a tracked step (its index and own time) meets the obstacles in time: see
    /// [`Self::with_step_times`].
    pub fn obstacle_time(&self, index: usize, time: Real) -> Real {
        self.surroundings
            .as_deref()
            .and_then(|s| s.step_times.as_ref())
            .and_then(|t| t.get(index).copied())
            .unwrap_or(time)
    }

    /// The scene set by [`Self::with_scene`].
    pub fn scene(&self) -> Option<&Scene> {
        self.surroundings.as_deref().map(|s| &s.scene)
    }

    /// The closest points of every arm body and of the carried object to every obstacle at time
    /// `t`, where closer than `within`, into `out` (cleared first, closest first); `poses` is the
    /// arm bodies' pose workspace as in [`Self::arm_pairs`]. Nothing is allocated once they
    /// have grown (parry's queries on primitive and convex shapes do not allocate).
    pub fn obstacle_rows(
        &self,
        (left, right): (&ChainState, &ChainState),
        t: Real,
        within: Real,
        poses: &mut Vec<Isometry3>,
        out: &mut Vec<ObstacleRow>,
    ) {
        out.clear();
        let Some(sur) = self.surroundings.as_deref() else {
            return;
        };
        self.arm_poses(left, right, poses);
        for (o, obstacle) in sur.scene.obstacles.iter().enumerate() {
            let (oc, or) = obstacle.bounding_sphere(t);
            for (k, &ib) in self.left.iter().chain(&self.right).enumerate() {
                let (b, pb) = (&self.bodies[ib], &poses[k]);
                let c = pb * Point3::from(b.bound.0);
                if sphere_gap(&c.coords, b.bound.1, &oc, or) >= within {
                    continue;
                }
                let Some((distance, point, normal)) = Self::closest_to_obstacle(b, pb, obstacle, t, within)
                else {
                    continue;
                };
                if let (true, Owner::Arm(side)) = (distance < within, b.owner) {
                    out.push(ObstacleRow {
                        distance,
                        point,
                        normal,
                        body: RowBody::Arm(side, b.anchor),
                        obstacle: o,
                        link: Some(b.link),
                    });
                }
            }
            if let Some((shape, pose)) = sur
                .object
                .as_ref()
                .and_then(|ob| ob.placed(&left.tip_position(), &right.tip_position()))
            {
                if let Some((distance, point, normal)) = obstacle.distance_to(t, &shape, &pose) {
                    if distance < within {
                        out.push(ObstacleRow {
                            distance,
                            point,
                            normal,
                            body: RowBody::Object,
                            obstacle: o,
                            link: None,
                        });
                    }
                }
            }
        }
        out.sort_unstable_by(|a, b| a.distance.total_cmp(&b.distance));
    }

    /// The closest shape of body `b` (placed at `pb`) to `obstacle` at `t`, skipping shapes
    /// whose bounding spheres are `cutoff` or more away: distance, witness point on the body,
    /// normal towards the obstacle.
    fn closest_to_obstacle(
        b: &Body,
        pb: &Isometry3,
        obstacle: &Obstacle,
        t: Real,
        cutoff: Real,
    ) -> Option<(Real, Point3, Vector3)> {
        let (oc, or) = obstacle.bounding_sphere(t);
        let mut best: Option<(Real, Point3, Vector3)> = None;
        for part in &b.parts {
            let limit = best.as_ref().map_or(cutoff, |d| d.0.min(cutoff));
            let (c, r) = part.sphere;
            if sphere_gap(&(pb * Point3::from(c)).coords, r, &oc, or) >= limit {
                continue;
            }
            if let Some(d) = obstacle.distance_to(t, part.shape.as_ref(), &(pb * part.local)) {
                if best.as_ref().is_none_or(|x| d.0 < x.0) {
                    best = Some(d);
                }
            }
        }
        best
    }

    /// Per obstacle of the scene at time `t`: the closest link of the whole robot (arms and
    /// fixed links) and the carried object's distance. Empty without a scene. For reports
    /// (allocates).
    pub fn clearances(&self, left: &ChainState, right: &ChainState, t: Real) -> Vec<Clearance> {
        let Some(sur) = self.surroundings.as_deref() else {
            return Vec::new();
        };
        let object = sur
            .object
            .as_ref()
            .and_then(|ob| ob.placed(&left.tip_position(), &right.tip_position()));
        sur.scene
            .obstacles
            .iter()
            .map(|obstacle| {
                // The closest body so far bounds the rest: a body whose shapes' bounding
                // spheres are no closer is not queried (it cannot be strictly closer, and the
                // first of equally close bodies is kept, as a plain minimum would).
                let mut link: Option<(Real, usize)> = None;
                for b in &self.bodies {
                    let pose = self.body_pose(b, left, right);
                    let cutoff = link.map_or(Real::INFINITY, |l| l.0);
                    if let Some(d) = Self::closest_to_obstacle(b, &pose, obstacle, t, cutoff) {
                        if link.is_none_or(|l| d.0 < l.0) {
                            link = Some((d.0, b.link));
                        }
                    }
                }
                Clearance {
                    link,
                    object: object
                        .as_ref()
                        .and_then(|(shape, pose)| obstacle.distance_to(t, shape, pose))
                        .map(|d| d.0),
                }
            })
            .collect()
    }

    /// Whether any arm link has a collision shape.
    pub fn has_arm_shapes(&self, side: Side) -> bool {
        self.bodies.iter().any(|b| b.owner == Owner::Arm(side))
    }

    fn body_pose(&self, b: &Body, left: &ChainState, right: &ChainState) -> Isometry3 {
        match (b.owner, b.anchor) {
            (Owner::Arm(side), Some(seg)) => {
                let st = match side {
                    Side::Left => left,
                    Side::Right => right,
                };
                st.segment_pose(seg) * b.offset
            }
            _ => b.offset,
        }
    }

    /// The closest pair of shapes of two placed bodies: distance, witness points and the unit
    /// normal at the first (pointing from `a` towards `b`); shape pairs whose bounding spheres
    /// are `cutoff` or more apart are not queried, nor followed once parry's GJK proves them
    /// that far (`None` where no pair is closer than `cutoff`). Allocation-free.
    fn closest(
        a: &Body,
        pa: &Isometry3,
        b: &Body,
        pb: &Isometry3,
        cutoff: Real,
    ) -> Option<(Real, Point3, Point3, Vector3)> {
        let mut best: Option<(Real, Point3, Point3, Vector3)> = None;
        for pa_part in &a.parts {
            let ca = pa * Point3::from(pa_part.sphere.0);
            let mut placed_a = None;
            for pb_part in &b.parts {
                let limit = best.as_ref().map_or(cutoff, |d| d.0.min(cutoff));
                let (cb, rb) = pb_part.sphere;
                if sphere_gap(&ca.coords, pa_part.sphere.1, &(pb * Point3::from(cb)).coords, rb) >= limit {
                    continue;
                }
                let (wa, xa) = *placed_a.get_or_insert_with(|| pa_part.aabb.placed(pa));
                let (wb, xb) = pb_part.aabb.placed(pb);
                if box_gap((&wa, &xa, &pa_part.aabb.half), (&wb, &xb, &pb_part.aabb.half)) >= limit {
                    continue;
                }
                let (ga, gb) = (to_pose(&(pa * pa_part.local)), to_pose(&(pb * pb_part.local)));
                // The limit as parry's prediction distance: a pair farther than it is not wanted
                // (its GJK stops once its lower bound passes the limit); a nearer one comes out
                // as it would with any larger prediction. Without a limit, one large enough
                // for any pair of a robot.
                let prediction = limit.min(1.0e3);
                let Some(c) = contact(&ga, pa_part, &gb, pb_part, prediction) else {
                    continue;
                };
                if best.as_ref().is_none_or(|d| c.dist < d.0) {
                    let n = c.normal1;
                    best = Some((
                        c.dist,
                        from_gvec(c.point1),
                        from_gvec(c.point2),
                        Vector3::new(n.x, n.y, n.z),
                    ));
                }
            }
        }
        best
    }

    /// The arm bodies' poses into `poses` (left's, then right's; grown once, then reused).
    fn arm_poses(&self, left: &ChainState, right: &ChainState, poses: &mut Vec<Isometry3>) {
        poses.clear();
        for &i in self.left.iter().chain(&self.right) {
            poses.push(self.body_pose(&self.bodies[i], left, right));
        }
    }

    fn distance(&self, a: &Body, pa: &Isometry3, b: &Body, pb: &Isometry3) -> Option<LinkDistance> {
        Self::closest(a, pa, b, pb, Real::INFINITY).map(|(distance, point_a, point_b, _)| LinkDistance {
            distance,
            link_a: self.link_names[a.link].clone(),
            link_b: self.link_names[b.link].clone(),
            point_a,
            point_b,
        })
    }

    /// Every left-arm/right-arm body pair (ignored pairs excluded) closer than `within`, into
    /// `out` (cleared first); `poses` is a workspace for the bodies' poses. Nothing is allocated
    /// once `out` and `poses` have grown to the number of pairs and of arm bodies. These are
    /// the rows of the IK's linearised arm–arm distance constraint.
    pub fn arm_pairs(
        &self,
        (left, right): (&ChainState, &ChainState),
        within: Real,
        poses: &mut Vec<Isometry3>,
        out: &mut Vec<ArmPair>,
    ) {
        out.clear();
        self.arm_poses(left, right, poses);
        self.visit_arm_pairs(poses, |a, pa, b, pb, gap| {
            if gap >= within {
                return;
            }
            if let Some((distance, point_left, point_right, normal)) = Self::closest(a, pa, b, pb, within) {
                if distance < within {
                    out.push(ArmPair {
                        distance,
                        point_left,
                        point_right,
                        normal,
                        segment_left: a.anchor,
                        segment_right: b.anchor,
                        link_left: a.link,
                        link_right: b.link,
                    });
                }
            }
        });
    }

    /// `f(a, pose a, b, pose b, gap)` for every checked left-arm body `a` and right-arm body
    /// `b` (ignored pairs excluded), with the poses of [`Self::arm_poses`] and the gap between
    /// their bounding spheres (a lower bound of their distance).
    fn visit_arm_pairs<'s>(
        &'s self,
        poses: &[Isometry3],
        mut f: impl FnMut(&'s Body, &Isometry3, &'s Body, &Isometry3, Real),
    ) {
        self.visit_indexed_arm_pairs(poses, |_, a, pa, b, pb, gap| f(a, pa, b, pb, gap));
    }

    /// [`Self::visit_arm_pairs`] with each pair's place `(i, k)`: `a` the left arm's `i`-th
    /// body, `b` the right arm's `k`-th.
    fn visit_indexed_arm_pairs<'s>(
        &'s self,
        poses: &[Isometry3],
        mut f: impl FnMut((usize, usize), &'s Body, &Isometry3, &'s Body, &Isometry3, Real),
    ) {
        let nl = self.left.len();
        // The right arm's bounding centres placed once per call, not once per pair (on the
        // stack: arms have far fewer bodies than this; more are placed per pair).
        const PLACED: usize = 64;
        let mut right_centres = [Point3::origin(); PLACED];
        for (k, &ib) in self.right.iter().enumerate().take(PLACED) {
            right_centres[k] = poses[nl + k] * Point3::from(self.bodies[ib].bound.0);
        }
        for (i, &ia) in self.left.iter().enumerate() {
            let (a, pa) = (&self.bodies[ia], &poses[i]);
            let ca = pa * Point3::from(a.bound.0);
            for (k, &ib) in self.right.iter().enumerate() {
                if !self.checked[i * self.right.len() + k] {
                    continue;
                }
                let (b, pb) = (&self.bodies[ib], &poses[nl + k]);
                let cb = if k < PLACED {
                    right_centres[k]
                } else {
                    pb * Point3::from(b.bound.0)
                };
                f(
                    (i, k),
                    a,
                    pa,
                    b,
                    pb,
                    sphere_gap(&ca.coords, a.bound.1, &cb.coords, b.bound.1),
                );
            }
        }
    }

    /// The smallest distance between a left-arm and a right-arm body (ignored pairs excluded)
    /// and the pair's links, by branch and bound on the bounding spheres (`poses`: a
    /// workspace, as in [`Self::arm_pairs`]). Allocation-free once `poses` has grown.
    fn nearest_arm_bodies<'s>(
        &'s self,
        left: &ChainState,
        right: &ChainState,
        poses: &mut Vec<Isometry3>,
    ) -> Option<(Real, &'s Body, &'s Body)> {
        // Without a hint the search visits the pairs in the fixed order from no bound: the
        // first of equally near pairs is the one named.
        let mut nearest = None;
        let d = self.arm_distance_from((left, right), poses, &mut nearest)?;
        let (i, k) = nearest?;
        Some((d, &self.bodies[self.left[i]], &self.bodies[self.right[k]]))
    }

    /// The smallest distance between any link of the left arm and any of the right arm
    /// (ignored pairs excluded), `poses` a workspace as in [`Self::arm_pairs`]; `None` when
    /// either arm has no collision shape. Allocation-free once `poses` has grown.
    pub fn arm_distance(
        &self,
        (left, right): (&ChainState, &ChainState),
        poses: &mut Vec<Isometry3>,
    ) -> Option<Real> {
        self.nearest_arm_bodies(left, right, poses).map(|d| d.0)
    }

    /// [`Self::arm_distance`], starting from the pair `nearest` names (the place of a left
    /// and a right arm body, as the last call left it), and leaving there the nearest pair
    /// found. The same distance: the smallest of the same pairs' distances, each as parry gives
    /// it for any prediction beyond it, whatever the order; only the branch and bound's first
    /// bound is tighter (along a path the nearest pair seldom changes from one posture to the
    /// next, and the rest are then pruned by their bounding spheres).
    pub fn arm_distance_from(
        &self,
        (left, right): (&ChainState, &ChainState),
        poses: &mut Vec<Isometry3>,
        nearest: &mut Option<(usize, usize)>,
    ) -> Option<Real> {
        self.arm_poses(left, right, poses);
        let (nl, nr) = (self.left.len(), self.right.len());
        let mut best: Option<(Real, (usize, usize))> = None;
        let hint = nearest.filter(|&(i, k)| i < nl && k < nr && self.checked[i * nr + k]);
        if let Some((i, k)) = hint {
            let (a, b) = (&self.bodies[self.left[i]], &self.bodies[self.right[k]]);
            if let Some((d, ..)) = Self::closest(a, &poses[i], b, &poses[nl + k], Real::INFINITY) {
                best = Some((d, (i, k)));
            }
        }
        self.visit_indexed_arm_pairs(poses, |place, a, pa, b, pb, gap| {
            let limit = best.map_or(Real::INFINITY, |d| d.0);
            if Some(place) == hint || gap >= limit {
                return;
            }
            if let Some((d, ..)) = Self::closest(a, pa, b, pb, limit) {
                if d < limit {
                    best = Some((d, place));
                }
            }
        });
        *nearest = best.map(|b| b.1);
        best.map(|b| b.0)
    }

    /// A link's name by model index (as in [`ArmPair`]).
    pub fn link_name(&self, link: usize) -> &str {
        &self.link_names[link]
    }

    /// The minimum distance between any link of the left arm and any link of the right arm
    /// (ignored pairs excluded), with the chains' states from forward kinematics. `None` when
    /// either arm has no collision shape.
    pub fn min_arm_distance(&self, left: &ChainState, right: &ChainState) -> Option<LinkDistance> {
        let mut poses = Vec::new();
        let (_, a, b) = self.nearest_arm_bodies(left, right, &mut poses)?;
        self.distance(
            a,
            &self.body_pose(a, left, right),
            b,
            &self.body_pose(b, left, right),
        )
    }

    /// The pairs of bodies in contact (distance ≤ `tolerance`), among pairs that can move
    /// relative to each other (not two links joined only by fixed joints, not links joined by
    /// one joint, not ignored pairs): how many there are, and the `keep` deepest (smallest
    /// distance first).
    ///
    /// Broad phase by sort and sweep of the bodies' bounding spheres along x (parry's BVH
    /// would need the shapes in one compound per query; the bodies are already spheres here),
    /// so that a tree of well-separated links costs about linear time, not one narrow-phase
    /// query per pair of bodies.
    pub fn collisions(
        &self,
        left: &ChainState,
        right: &ChainState,
        tolerance: Real,
        keep: usize,
    ) -> (usize, Vec<LinkDistance>) {
        let poses: Vec<Isometry3> = self
            .bodies
            .iter()
            .map(|b| self.body_pose(b, left, right))
            .collect();
        let spheres: Vec<(Vector3, Real)> = self
            .bodies
            .iter()
            .zip(&poses)
            .map(|(b, p)| ((p * Point3::from(b.bound.0)).coords, b.bound.1))
            .collect();
        let mut order: Vec<usize> = (0..self.bodies.len()).collect();
        order.sort_by(|&a, &b| (spheres[a].0.x - spheres[a].1).total_cmp(&(spheres[b].0.x - spheres[b].1)));
        // The deepest `keep` so far: a max-heap on the distance, its top the first to drop.
        let mut deepest: std::collections::BinaryHeap<(OrderedDistance, usize, usize)> =
            std::collections::BinaryHeap::new();
        let mut count = 0;
        for (n, &i) in order.iter().enumerate() {
            let (ci, ri) = spheres[i];
            for &k in &order[n + 1..] {
                let (ck, rk) = spheres[k];
                if (ck.x - rk) - (ci.x + ri) > tolerance {
                    break;
                }
                if sphere_gap(&ci, ri, &ck, rk) > tolerance {
                    continue;
                }
                let (a, b) = (&self.bodies[i], &self.bodies[k]);
                let rigid = a.group == b.group;
                let adjacent = self
                    .adjacent
                    .contains(&(a.group.min(b.group), a.group.max(b.group)));
                if rigid || adjacent || self.ignore.contains(&pair(a.link, b.link)) {
                    continue;
                }
                let Some((d, ..)) = Self::closest(a, &poses[i], b, &poses[k], tolerance + 1e-12) else {
                    continue;
                };
                if d > tolerance {
                    continue;
                }
                count += 1;
                // Listed in model order within the pair, as the bodies were built.
                let (x, y) = (i.min(k), i.max(k));
                deepest.push((OrderedDistance(d), x, y));
                if deepest.len() > keep {
                    deepest.pop();
                }
            }
        }
        let mut kept = deepest.into_sorted_vec();
        kept.truncate(keep);
        let listed = kept
            .into_iter()
            .filter_map(|(_, i, k)| self.distance(&self.bodies[i], &poses[i], &self.bodies[k], &poses[k]))
            .collect();
        (count, listed)
    }

    /// Number of arm bodies with shapes (the size of the arm–arm queries' pose workspace).
    pub fn arm_bodies(&self) -> usize {
        self.left.len() + self.right.len()
    }

    /// Number of bodies with shapes.
    pub fn body_count(&self) -> usize {
        self.bodies.len()
    }
}

/// The nearest movable joint above `link`, or `None` when only fixed joints join it to the root.
fn rigid_group(model: &RobotModel, link: usize) -> Option<usize> {
    let mut l = link;
    while let Some(j) = model.links[l].parent_joint {
        if model.joints[j].kind.is_movable() {
            return Some(j);
        }
        l = model.joints[j].parent;
    }
    None
}

/// A link's collision shapes, each with its pose in the link frame.
type LinkShapes = Vec<(SharedShape, Isometry3)>;

/// The shapes of each of `links`, in their order, built on all cores (a robot's dozens of STL
/// meshes, read and hulled, are most of its loading time); their warnings appended to
/// `warnings` in the links' order, and what they were made of.
fn shapes_of_links(
    model: &RobotModel,
    links: &[usize],
    warnings: &mut Vec<String>,
) -> (Vec<LinkShapes>, ShapeSummary) {
    use rayon::prelude::*;
    let built: Vec<(LinkShapes, Vec<String>, ShapeSummary)> = links
        .par_iter()
        .map(|&l| {
            let (mut w, mut made) = (Vec::new(), ShapeSummary::default());
            (link_shapes(model, l, &mut w, &mut made), w, made)
        })
        .collect();
    let mut summary = ShapeSummary::default();
    let shapes = built
        .into_iter()
        .map(|(shapes, w, made)| {
            warnings.extend(w);
            summary.add(&made);
            shapes
        })
        .collect();
    (shapes, summary)
}

fn link_shapes(
    model: &RobotModel,
    link: usize,
    warnings: &mut Vec<String>,
    summary: &mut ShapeSummary,
) -> LinkShapes {
    let mut out = Vec::new();
    for c in &model.links[link].collisions {
        let plausible = c
            .origin
            .translation
            .vector
            .iter()
            .all(|v| v.is_finite() && v.abs() <= MAX_SHAPE)
            && c.origin.rotation.coords.iter().all(|v| v.is_finite());
        if !plausible {
            warnings.push(format!(
                "a collision origin of link `{}` is beyond ±{MAX_SHAPE} m or not finite: skipped",
                model.links[link].name
            ));
            summary.skipped += 1;
            continue;
        }
        match shape_of(&c.geometry, warnings) {
            Some((s, local)) => {
                out.push((s, c.origin * local));
                if matches!(c.geometry, CollisionGeometry::Mesh { .. }) {
                    summary.mesh_hulls += 1;
                } else {
                    summary.primitives += 1;
                }
            }
            None => summary.skipped += 1,
        }
    }
    out
}

/// No collision shape of a robot is larger than this (m); beyond it parry's distance
/// queries lose their precision (and its EPA panicked on a 1e200 m box).
const MAX_SHAPE: Real = 100.0;

fn shape_of(g: &CollisionGeometry, warnings: &mut Vec<String>) -> Option<(SharedShape, Isometry3)> {
    let positive = |v: Real| v.is_finite() && v > 0.0 && v <= MAX_SHAPE;
    match g {
        CollisionGeometry::Box { size } if size.iter().all(|&v| positive(v)) => Some((
            SharedShape::cuboid(size.x / 2.0, size.y / 2.0, size.z / 2.0),
            Isometry3::identity(),
        )),
        CollisionGeometry::Cylinder { radius, length } if positive(*radius) && positive(*length) => Some((
            SharedShape::cylinder(length / 2.0, *radius),
            // Rx(+90°) takes parry's y axis onto URDF's z axis.
            Isometry3::from_parts(
                crate::Translation3::identity(),
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2),
            ),
        )),
        CollisionGeometry::Capsule { radius, length }
            if positive(*radius) && (*length == 0.0 || positive(*length)) =>
        {
            Some((
                SharedShape::capsule_z(length / 2.0, *radius),
                Isometry3::identity(),
            ))
        }
        CollisionGeometry::Sphere { radius } if positive(*radius) => {
            Some((SharedShape::ball(*radius), Isometry3::identity()))
        }
        CollisionGeometry::Mesh {
            resolved: Some(path),
            scale,
            filename,
        } => match super::mesh::read_mesh(path) {
            Ok(mesh)
                if !scale.iter().all(|&v| positive(v.abs()))
                    || mesh
                        .vertices
                        .iter()
                        .flatten()
                        .any(|v| !v.is_finite() || v.abs() > MAX_SHAPE) =>
            {
                warnings.push(format!(
                    "mesh `{filename}` has a scale or vertices beyond ±{MAX_SHAPE} m: no collision shape"
                ));
                None
            }
            Ok(mesh) => {
                let scaled: Vec<GVector> = mesh
                    .vertices
                    .iter()
                    .map(|p| GVector::new(p[0] * scale.x, p[1] * scale.y, p[2] * scale.z))
                    .collect();
                // A mesh that is convex already is its own hull: parry's quickhull is then
                // skipped (TALOS: 39 of its 49 collision meshes; quickhull was four fifths of
                // building their shapes).
                let hull = convex_as_is(&scaled, &mesh.triangles)
                    .and_then(|outward| {
                        parry3d_f64::shape::ConvexPolyhedron::from_convex_mesh(scaled.clone(), &outward)
                    })
                    .map(SharedShape::new)
                    .or_else(|| SharedShape::convex_hull(&scaled));
                if hull.is_none() {
                    warnings.push(format!("mesh `{filename}` is degenerate: no collision shape"));
                }
                hull.map(|s| (s, Isometry3::identity()))
            }
            Err(e) => {
                warnings.push(format!(
                    "mesh `{filename}` cannot be read ({e}): no collision shape"
                ));
                None
            }
        },
        CollisionGeometry::Mesh { resolved: None, .. } => None, // warned about on load
        other => {
            warnings.push(format!(
                "degenerate or implausible collision geometry {other:?} (sizes must be positive, at most {MAX_SHAPE} m) skipped"
            ));
            None
        }
    }
}

/// The vertices of an STL (binary or ASCII) or OBJ mesh.
/// Whether the triangles over `points` bound a convex solid as they are: every point used, every
/// edge shared by exactly two triangles running it in opposite directions, one piece, a sphere's
/// topology (V − E + F = 2), a positive volume in the triangles' orientation (or in the reverse:
/// a mirroring scale), and at every edge each neighbour's far corner not in front of the
/// other's plane by more than 1e-9 of the mesh's size. Such a closed, locally convex surface
/// bounds its own convex hull (every point is a vertex of it); anything else (an open, concave,
/// disconnected or degenerate mesh) is hulled by quickhull. Returns the triangles turned
/// outward (`None`: not convex as it is). By hand: parry offers no convexity test of a
/// triangle mesh.
fn convex_as_is(points: &[GVector], triangles: &[[u32; 3]]) -> Option<Vec<[u32; 3]>> {
    let n = points.len();
    if n < 4 || triangles.len() < 4 || triangles.iter().flatten().any(|&i| i as usize >= n) {
        return None;
    }
    // Each directed edge → its triangle; a closed oriented surface has each once, and its reverse.
    let mut edges: rustc_hash::FxHashMap<(u32, u32), usize> = rustc_hash::FxHashMap::default();
    for (t, tri) in triangles.iter().enumerate() {
        for k in 0..3 {
            if edges.insert((tri[k], tri[(k + 1) % 3]), t).is_some() {
                return None;
            }
        }
    }
    if edges.keys().any(|&(a, b)| !edges.contains_key(&(b, a))) {
        return None;
    }
    let mut used = vec![false; n];
    triangles.iter().flatten().for_each(|&i| used[i as usize] = true);
    if used.contains(&false) || n as i64 - (edges.len() / 2) as i64 + triangles.len() as i64 != 2 {
        return None;
    }
    // One piece: every triangle reached across shared edges from the first.
    let mut seen = vec![false; triangles.len()];
    let mut stack = vec![0usize];
    seen[0] = true;
    while let Some(t) = stack.pop() {
        let tri = triangles[t];
        for k in 0..3 {
            let u = edges[&(tri[(k + 1) % 3], tri[k])];
            if !std::mem::replace(&mut seen[u], true) {
                stack.push(u);
            }
        }
    }
    if seen.contains(&false) {
        return None;
    }
    let p = |i: u32| points[i as usize];
    let volume: Real = triangles
        .iter()
        .map(|t| p(t[0]).dot(p(t[1]).cross(p(t[2]))))
        .sum::<Real>()
        / 6.0;
    let (lo, hi) = points
        .iter()
        .fold((points[0], points[0]), |(lo, hi), q| (lo.min(*q), hi.max(*q)));
    let size = (hi - lo).max_element();
    if size <= 0.0 || !size.is_finite() || volume.abs() <= 1e-12 * size * size * size {
        return None;
    }
    let outward = volume.signum();
    let tolerance = 1e-9 * size;
    let convex = triangles.iter().all(|tri| {
        let normal = (p(tri[1]) - p(tri[0])).cross(p(tri[2]) - p(tri[0])) * outward;
        let length = normal.length();
        if length <= 0.0 || !length.is_finite() {
            return false;
        }
        (0..3).all(|k| {
            let u = triangles[edges[&(tri[(k + 1) % 3], tri[k])]];
            // The neighbour's corner off the shared edge.
            let far = u.iter().copied().find(|&v| v != tri[k] && v != tri[(k + 1) % 3]);
            far.is_some_and(|v| normal.dot(p(v) - p(tri[0])) <= tolerance * length)
        })
    });
    convex.then(|| {
        triangles
            .iter()
            .map(|&[a, b, c]| if outward > 0.0 { [a, b, c] } else { [a, c, b] })
            .collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// `n` points drawn uniformly in the box of half extents `half` about the origin.
    fn random_points(rng: &mut rand_chacha::ChaCha8Rng, n: usize, half: [Real; 3]) -> Vec<GVector> {
        (0..n)
            .map(|_| {
                let [x, y, z] = half.map(|h| rng.random_range(-h..h));
                GVector::new(x, y, z)
            })
            .collect()
    }

    fn random_pose(rng: &mut rand_chacha::ChaCha8Rng, spread: Real) -> Isometry3 {
        let mut v = || rng.random_range(-1.0..1.0);
        Isometry3::from_parts(
            crate::Translation3::new(spread * v(), spread * v(), spread * v()),
            UnitQuaternion::from_scaled_axis(Vector3::new(3.0 * v(), 3.0 * v(), 3.0 * v())),
        )
    }

    #[test]
    fn the_distance_from_a_hinted_pair_is_the_plain_branch_and_bounds() {
        // The bundled Panda pair (capsules and spheres on every link): postures along a random
        // walk within the limits, the arms brought towards each other, each distance from the
        // last posture's nearest pair (and from every possible hint, stale or out of range)
        // against the plain search in the fixed order: the same bits.
        let robot = crate::robot::BundledRobot::DualPanda.load().unwrap();
        let shapes = CollisionModel::new(&robot);
        let nl = robot.left.chain.dof();
        let mut st = [robot.left.chain.state(), robot.right.chain.state()];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut q: Vec<Real> = robot.left.rest.iter().chain(&robot.right.rest).copied().collect();
        let limits: Vec<(Real, Real)> = robot
            .joints()
            .map(|j| (j.limits.lower.unwrap_or(-3.0), j.limits.upper.unwrap_or(3.0)))
            .collect();
        let (mut poses, mut hint) = (Vec::new(), None);
        let (mut close, mut hinted_changes) = (0, 0);
        for step in 0..300 {
            for (v, &(lo, hi)) in q.iter_mut().zip(&limits) {
                *v = (*v + rng.random_range(-0.15..0.15)).clamp(lo, hi);
            }
            robot.left.chain.forward(&q[..nl], &mut st[0]).unwrap();
            robot.right.chain.forward(&q[nl..], &mut st[1]).unwrap();
            let plain = shapes.arm_distance((&st[0], &st[1]), &mut poses).unwrap();
            let before = hint;
            let from = shapes
                .arm_distance_from((&st[0], &st[1]), &mut poses, &mut hint)
                .unwrap();
            assert_eq!(
                from.to_bits(),
                plain.to_bits(),
                "step {step}: {from} against {plain}"
            );
            hinted_changes += usize::from(before.is_some() && before != hint);
            close += usize::from(plain < 0.1);
            if step % 50 == 0 {
                for i in 0..=shapes.left.len() {
                    for k in 0..=shapes.right.len() {
                        let mut other = Some((i, k));
                        let d = shapes
                            .arm_distance_from((&st[0], &st[1]), &mut poses, &mut other)
                            .unwrap();
                        assert_eq!(d.to_bits(), plain.to_bits(), "step {step}, hint ({i}, {k})");
                    }
                }
            }
        }
        // The walk met close postures, and the nearest pair moved along it.
        assert!(
            close > 10 && hinted_changes > 5,
            "{close} close, {hinted_changes} changes"
        );
    }

    /// The climbing support of a convex hull gives the same support value as parry's scan of
    /// every vertex (the second method), for hulls of random clouds and of a cube (faces of
    /// coplanar triangles: plateaus), in random and axis directions; and the contact through
    /// it agrees with parry's `query::contact` (1e-9 m: GJK may stop at another point of an
    /// equally near face).
    #[test]
    fn the_climbing_support_is_the_scanning_one() {
        use parry3d_f64::shape::SupportMap;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut clouds: Vec<Vec<GVector>> = (0..20)
            .map(|_| {
                let n = rng.random_range(8..400);
                random_points(&mut rng, n, [0.1, 0.05, 0.2])
            })
            .collect();
        let corners =
            (0..8).map(|i| GVector::new((i & 1) as Real, ((i >> 1) & 1) as Real, ((i >> 2) & 1) as Real));
        clouds.push(corners.collect());
        for cloud in &clouds {
            let hull = parry3d_f64::shape::ConvexPolyhedron::from_convex_hull(cloud).unwrap();
            let climb = Climb::of(&hull);
            let mut dirs = random_points(&mut rng, 200, [1.0; 3]);
            dirs.extend([GVector::X, -GVector::Y, GVector::Z, GVector::new(1.0, 1.0, 0.0)]);
            for d in dirs {
                let (a, b) = (
                    climb.local_support_point(d).dot(d),
                    hull.local_support_point(d).dot(d),
                );
                assert!((a - b).abs() <= 1e-15 * (1.0 + b.abs()), "{a} vs {b} along {d:?}");
            }
        }
        let a = Part::new(
            SharedShape::convex_hull(&clouds[3]).unwrap(),
            Isometry3::identity(),
        );
        let b = Part::new(
            SharedShape::convex_hull(&clouds[7]).unwrap(),
            Isometry3::identity(),
        );
        let c = Part::new(SharedShape::cuboid(0.05, 0.1, 0.02), Isometry3::identity());
        assert!(a.climb.is_some() && c.climb.is_none());
        for k in 0..300 {
            let (x, y) = if k % 2 == 0 { (&a, &b) } else { (&a, &c) };
            let (pa, pb) = (
                to_pose(&random_pose(&mut rng, 0.3)),
                to_pose(&random_pose(&mut rng, 0.3)),
            );
            let ours = contact(&pa, x, &pb, y, 1e3).unwrap();
            let parry = parry3d_f64::query::contact(&pa, x.shape.as_ref(), &pb, y.shape.as_ref(), 1e3)
                .unwrap()
                .unwrap();
            assert!(
                (ours.dist - parry.dist).abs() < 1e-9,
                "pair {k}: {} vs {}",
                ours.dist,
                parry.dist
            );
        }
    }

    /// A cube's 12 triangles (outward) over its 8 corners (0/1 coordinates, index = x + 2y + 4z).
    fn cube() -> (Vec<GVector>, Vec<[u32; 3]>) {
        let points = (0..8)
            .map(|i| GVector::new((i & 1) as Real, ((i >> 1) & 1) as Real, ((i >> 2) & 1) as Real))
            .collect();
        let faces = [
            [0, 2, 3, 1], // z = 0, seen from below
            [4, 5, 7, 6], // z = 1
            [0, 1, 5, 4], // y = 0
            [2, 6, 7, 3], // y = 1
            [0, 4, 6, 2], // x = 0
            [1, 3, 7, 5], // x = 1
        ];
        let triangles = faces
            .iter()
            .flat_map(|&[a, b, c, d]| [[a, b, c], [a, c, d]])
            .collect();
        (points, triangles)
    }

    /// A mesh is taken as its own hull only when it is closed, one piece and convex at every
    /// edge, in either orientation (a mirroring scale turns it inside out: the triangles come
    /// back turned outward); and the polyhedron made from it has the support of parry's
    /// quickhull of its points (the second method) in every direction tried.
    #[test]
    fn only_a_closed_convex_mesh_is_its_own_hull() {
        let (points, triangles) = cube();
        let outward = convex_as_is(&points, &triangles).expect("a cube is convex");
        assert_eq!(outward, triangles);
        let inside_out: Vec<[u32; 3]> = triangles.iter().map(|&[a, b, c]| [a, c, b]).collect();
        assert_eq!(convex_as_is(&points, &inside_out), Some(triangles.clone()));
        // Open: a triangle missing.
        assert!(convex_as_is(&points, &triangles[1..]).is_none());
        // Concave: the top face's two triangles replaced by four round a centre pushed down.
        let mut dented = points.clone();
        dented.push(GVector::new(0.5, 0.5, 0.8));
        let mut tris: Vec<[u32; 3]> = triangles[..2].iter().chain(&triangles[4..]).copied().collect();
        tris.extend([[4, 5, 8], [5, 7, 8], [7, 6, 8], [6, 4, 8]]);
        assert!(convex_as_is(&dented, &tris).is_none());
        // The same centre pushed up keeps it convex.
        dented[8] = GVector::new(0.5, 0.5, 1.2);
        let roof = convex_as_is(&dented, &tris).expect("a roof on a cube is convex");
        // Two cubes apart in one mesh: each closed and convex, together not one piece.
        let mut two = points.clone();
        two.extend(points.iter().map(|p| *p + GVector::new(3.0, 0.0, 0.0)));
        let mut both = triangles.clone();
        both.extend(triangles.iter().map(|t| t.map(|i| i + 8)));
        assert!(convex_as_is(&two, &both).is_none());
        // A point no triangle uses (it could lie outside the surface).
        let mut extra = points.clone();
        extra.push(GVector::new(5.0, 5.0, 5.0));
        assert!(convex_as_is(&extra, &triangles).is_none());
        // The as-is polyhedron against quickhull's, for the roofed cube.
        use parry3d_f64::shape::SupportMap;
        let ours = parry3d_f64::shape::ConvexPolyhedron::from_convex_mesh(dented.clone(), &roof).unwrap();
        let hull = parry3d_f64::shape::ConvexPolyhedron::from_convex_hull(&dented).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for d in random_points(&mut rng, 300, [1.0; 3]) {
            let (a, b) = (
                ours.local_support_point(d).dot(d),
                hull.local_support_point(d).dot(d),
            );
            assert!((a - b).abs() <= 1e-15 * (1.0 + b.abs()), "{a} vs {b}");
        }
    }

    /// The boxes' gap never exceeds the shapes' signed distance by parry (the second method),
    /// for boxes, cylinders, capsules and hulls at random poses, apart and overlapping (1e-12:
    /// rounding of a few products); and for two axis-aligned cubes apart along x it is their
    /// gap by hand.
    #[test]
    fn the_boxes_gap_is_a_lower_bound_of_the_distance() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let hull = random_points(&mut rng, 30, [0.1, 0.05, 0.2]);
        let shapes = [
            SharedShape::cuboid(0.05, 0.1, 0.2),
            SharedShape::cylinder(0.15, 0.04),
            SharedShape::capsule_z(0.1, 0.03),
            SharedShape::convex_hull(&hull).unwrap(),
        ];
        let mut below = 0;
        for k in 0..4000 {
            let (sa, sb) = (&shapes[k % 4], &shapes[(k / 4) % 4]);
            let (la, lb) = (random_pose(&mut rng, 0.1), random_pose(&mut rng, 0.1));
            let (pa, pb) = (random_pose(&mut rng, 0.3), random_pose(&mut rng, 0.3));
            let (ba, bb) = (LocalBox::of(sa, &la), LocalBox::of(sb, &lb));
            let ((ca, aa), (cb, ab)) = (ba.placed(&pa), bb.placed(&pb));
            let gap = box_gap((&ca, &aa, &ba.half), (&cb, &ab, &bb.half));
            let c = parry3d_f64::query::contact(
                &to_pose(&(pa * la)),
                sa.as_ref(),
                &to_pose(&(pb * lb)),
                sb.as_ref(),
                1e3,
            )
            .unwrap()
            .unwrap();
            assert!(
                gap <= c.dist + 1e-12,
                "pair {k}: gap {gap} above the distance {}",
                c.dist
            );
            below += usize::from(gap > 0.0);
        }
        // Most random pairs are apart, so the bound is not vacuous.
        assert!(below > 1000, "{below}");
        let cube = SharedShape::cuboid(0.1, 0.1, 0.1);
        let b = LocalBox::of(&cube, &Isometry3::identity());
        let ((ca, aa), (cb, ab)) = (
            b.placed(&Isometry3::identity()),
            b.placed(&Isometry3::translation(0.5, 0.0, 0.0)),
        );
        assert!((box_gap((&ca, &aa, &b.half), (&cb, &ab, &b.half)) - 0.3).abs() < 1e-15);
    }
}
