//! Kinematic consistency of a robot model: its chains, the analytic Jacobian against central
//! finite differences, the compiled chains and the plain tree walk against the `k` crate, and
//! self-collision at the rest posture.

use rand::{Rng, SeedableRng};
use serde::Serialize;

use crate::arms::Side;
use crate::robot::chain::{ChainState, KinematicChain};
use crate::robot::collision::{CollisionModel, LinkDistance};
use crate::robot::config::DualArm;
use crate::robot::error::RobotError;
use crate::robot::model::{JointKind, RobotModel};
use crate::{Matrix3, Real, Rotation3, Vector3};

/// Tolerances of [`check_dual_arm`] and [`check_model`].
#[derive(Debug, Clone, Copy, Serialize)]
pub struct CheckTolerances {
    /// Largest accepted |J − J_fd| entry. Central differences with step 1e-6 have truncation
    /// error ~h²·|∂³x/∂q³| ≈ 1e-12 and round-off ~ε/h ≈ 1e-10 for metre-scale arms, so 1e-6
    /// leaves four orders of margin while any wrong column (errors of order 0.1) fails.
    pub jacobian: Real,
    /// Largest accepted position difference against `k` (m): both are products of a dozen
    /// f64 rigid transforms, which agree to ~1e-15 m; 1e-9 allows any summation order.
    pub position: Real,
    /// Largest accepted rotation difference against `k` (rad), for the same reason.
    pub rotation: Real,
}

impl Default for CheckTolerances {
    fn default() -> Self {
        Self {
            jacobian: 1e-6,
            position: 1e-9,
            rotation: 1e-9,
        }
    }
}

/// A joint as the report lists it.
#[derive(Debug, Clone, Serialize)]
pub struct JointReport {
    /// The joint's name in the URDF.
    pub name: String,
    /// URDF type.
    pub kind: &'static str,
    /// Lower limit.
    pub lower: Option<Real>,
    /// Upper limit.
    pub upper: Option<Real>,
    /// Velocity limit.
    pub velocity: Option<Real>,
    /// Effort limit.
    pub effort: Option<Real>,
}

/// What was found for one chain.
#[derive(Debug, Clone, Serialize)]
pub struct ChainReport {
    /// "left", "right", or the tip's name for chains of a URDF without configuration.
    pub name: String,
    /// Base link.
    pub base: String,
    /// Tip link.
    pub tip: String,
    /// Degrees of freedom.
    pub dof: usize,
    /// Joints in chain order.
    pub joints: Vec<JointReport>,
    /// Largest |J − J_fd| entry over the sampled configurations.
    pub jacobian_max_error: Real,
    /// Largest tip position difference between the compiled chain and `k` (m).
    pub k_position_max_error: Real,
    /// Largest tip rotation difference between the compiled chain and `k` (rad).
    pub k_rotation_max_error: Real,
}

/// The consistency report of a model.
#[derive(Debug, Clone, Serialize)]
pub struct CheckReport {
    /// Robot name.
    pub robot: String,
    /// URDF path.
    pub urdf: String,
    /// Links and joints in the tree.
    pub links: usize,
    /// Joints in the tree.
    pub joints: usize,
    /// The chains checked.
    pub chains: Vec<ChainReport>,
    /// Random configurations per chain.
    pub samples: usize,
    /// Largest difference between the plain tree walk and `k`, over every link (m).
    pub tree_position_max_error: Real,
    /// Same, rotations (rad).
    pub tree_rotation_max_error: Real,
    /// Bodies with collision shapes.
    pub collision_bodies: usize,
    /// Minimum left–right arm distance at the rest posture (m), when both arms have shapes.
    pub rest_min_arm_distance: Option<Real>,
    /// Pairs in contact at the rest posture: the deepest [`LISTED_COLLISIONS`], deepest first.
    pub rest_collisions: Vec<LinkDistance>,
    /// How many pairs are in contact at the rest posture (all of them, listed or not).
    pub rest_collision_count: usize,
    /// Tolerances used.
    pub tolerances: CheckTolerances,
    /// Load and shape warnings.
    pub warnings: Vec<String>,
    /// What failed, if anything.
    pub failures: Vec<String>,
    /// `true` when nothing failed.
    pub ok: bool,
}

impl Serialize for LinkDistance {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut st = s.serialize_struct("LinkDistance", 5)?;
        st.serialize_field("distance", &self.distance)?;
        st.serialize_field("link_a", &self.link_a)?;
        st.serialize_field("link_b", &self.link_b)?;
        st.serialize_field("point_a", &[self.point_a.x, self.point_a.y, self.point_a.z])?;
        st.serialize_field("point_b", &[self.point_b.x, self.point_b.y, self.point_b.z])?;
        st.end()
    }
}

/// A random value inside a joint's limits (continuous: ±π; unlimited prismatic: ±0.2 m).
pub fn random_joint_value(
    kind: JointKind,
    lower: Option<Real>,
    upper: Option<Real>,
    rng: &mut impl Rng,
) -> Real {
    let (lo, hi) = match (lower, upper, kind) {
        (Some(lo), Some(hi), _) => (lo, hi),
        (_, _, JointKind::Prismatic) => (-0.2, 0.2),
        _ => (-std::f64::consts::PI, std::f64::consts::PI),
    };
    rng.random_range(lo..=hi)
}

/// The rotation vector of `r` (axis times angle), accurate to round-off for small angles.
///
/// The angle comes from `atan2(|vee(R − Rᵀ)|/2, (tr R − 1)/2)`: an `acos` of the trace alone
/// (as `Rotation3::scaled_axis` does) loses half the digits near the identity, which would
/// swamp a finite-difference check with 1e-8 rad of noise.
pub fn rotation_vector(r: &Matrix3) -> Vector3 {
    let v = Vector3::new(
        r[(2, 1)] - r[(1, 2)],
        r[(0, 2)] - r[(2, 0)],
        r[(1, 0)] - r[(0, 1)],
    ) * 0.5;
    let s = v.norm();
    let c = (r.trace() - 1.0) * 0.5;
    let angle = s.atan2(c);
    if s < 1e-300 && c > 0.0 {
        return Vector3::zeros();
    }
    if c < -0.99 {
        // Near π the antisymmetric part vanishes; the symmetric part gives the axis.
        return Rotation3::from_matrix_unchecked(*r).scaled_axis();
    }
    v * (angle / s)
}

/// Largest |J − J_fd| entry of `chain` at `q`, J_fd by central differences with step `h`.
pub fn jacobian_fd_error(
    chain: &KinematicChain,
    q: &[Real],
    h: Real,
    state: &mut ChainState,
) -> Result<Real, RobotError> {
    chain.forward_with_jacobian(q, state)?;
    let jac = state.jacobian.clone();
    let mut plus = chain.state();
    let mut minus = chain.state();
    let mut qq = q.to_vec();
    let mut worst: Real = 0.0;
    for i in 0..q.len() {
        qq[i] = q[i] + h;
        chain.forward(&qq, &mut plus)?;
        qq[i] = q[i] - h;
        chain.forward(&qq, &mut minus)?;
        qq[i] = q[i];
        let v = (plus.tip_position() - minus.tip_position()) / (2.0 * h);
        let w = rotation_vector(&(plus.tip_rotation() * minus.tip_rotation().transpose())) / (2.0 * h);
        for r in 0..3 {
            worst = worst.max((jac[(r, i)] - v[r]).abs());
            worst = worst.max((jac[(r + 3, i)] - w[r]).abs());
        }
    }
    Ok(worst)
}

/// At most this many colliding pairs are listed in a report (the deepest): a model whose links
/// all sit at one point would otherwise list every pair of them (a million for 1,500 links).
pub const LISTED_COLLISIONS: usize = 50;

/// `k`'s tree of a model with its nodes looked up once per joint and per link: `k::Chain::find`
/// and `find_link` are linear searches, and calling them for every joint at every sample of
/// every chain made `check --urdf` cubic in the tree's size (200 leaves: 16 s).
pub(crate) struct KTree {
    chain: k::Chain<Real>,
    /// The node of each model joint (by index), where `k` has one.
    nodes: Vec<Option<k::Node<Real>>>,
    /// The node each link hangs from (by model link index), where `k` has one.
    link_nodes: Vec<Option<k::Node<Real>>>,
    /// The model joint index of each `k` node, by the node's joint name.
    joint_of: std::collections::HashMap<String, usize>,
}

impl KTree {
    fn new(model: &RobotModel) -> Self {
        let chain = k::Chain::<Real>::from(model.urdf());
        let joint_of: std::collections::HashMap<String, usize> = model
            .joints
            .iter()
            .enumerate()
            .map(|(i, j)| (j.name.clone(), i))
            .collect();
        let mut nodes = vec![None; model.joints.len()];
        let mut link_nodes = vec![None; model.links.len()];
        for node in chain.iter() {
            if let Some(&j) = joint_of.get(&node.joint().name) {
                nodes[j] = Some(node.clone());
            }
            if let Some(link) = node.link().as_ref() {
                if let Ok(l) = model.link(&link.name) {
                    link_nodes[l] = Some(node.clone());
                }
            }
        }
        Self {
            chain,
            nodes,
            link_nodes,
            joint_of,
        }
    }

    /// The serial chain of `k` nodes from the tree's root to the node `link` hangs from, with
    /// the model joint index of each node (`None` where `k` has no such link).
    fn path_to(&self, link: usize) -> Option<(k::SerialChain<Real>, Vec<Option<usize>>)> {
        let end = self.link_nodes.get(link)?.as_ref()?;
        let serial = k::SerialChain::from_end(end);
        let joints = serial
            .iter()
            .map(|n| self.joint_of.get(&n.joint().name).copied())
            .collect();
        Some((serial, joints))
    }
}

/// Sets the nodes of `k`'s serial chain `serial` (model joints `joints`) to `value` (mimic
/// followers to their leader's image) and returns the end node's world pose: only the joints
/// on the path, so that checking every chain of a tree stays linear in the tree's size.
fn k_path_pose(
    model: &RobotModel,
    (serial, joints): &(k::SerialChain<Real>, Vec<Option<usize>>),
    value: &dyn Fn(usize) -> Real,
) -> Option<crate::Isometry3> {
    for (node, j) in serial.iter().zip(joints) {
        let Some(j) = *j else { continue };
        if !model.joints[j].kind.is_movable() {
            continue;
        }
        match model.resolve_mimic(j) {
            // `k` ignores `set_joint_position` on a mimic follower (it follows its leader,
            // which need not be on this path): set it directly.
            Some((leader, m, o)) if model.joints[j].mimic.is_some() => {
                node.set_joint_position_unchecked(m * value(leader) + o);
            }
            _ => {
                if node.set_joint_position(value(j)).is_err() {
                    node.set_joint_position_unchecked(value(j));
                }
            }
        }
    }
    serial.update_transforms().last().copied()
}

/// Sets every independent joint of `k`'s tree of `model` (mimic followers follow).
fn set_k_positions(kt: &KTree, model: &RobotModel, value: &dyn Fn(usize) -> Real) {
    for j in model.independent_joints() {
        if let Some(node) = &kt.nodes[j] {
            if node.set_joint_position(value(j)).is_err() {
                node.set_joint_position_unchecked(value(j));
            }
        }
    }
    // A follower pushed past its own limits by its leader is refused by `k`; set it directly.
    for (j, jd) in model.joints.iter().enumerate() {
        if let (Some(_), Some((leader, m, o))) = (jd.mimic, model.resolve_mimic(j)) {
            if let Some(node) = &kt.nodes[j] {
                let want = m * value(leader) + o;
                if node.joint_position().is_some_and(|p| (p - want).abs() > 1e-15) {
                    node.set_joint_position_unchecked(want);
                }
            }
        }
    }
    kt.chain.update_transforms();
}

fn k_link_pose(kt: &KTree, link: usize) -> Option<crate::Isometry3> {
    kt.link_nodes.get(link)?.as_ref()?.world_transform()
}

fn rotation_error(a: &Matrix3, b: &Matrix3) -> Real {
    rotation_vector(&(a * b.transpose())).norm()
}

fn quaternion_error(a: &crate::UnitQuaternion, b: &crate::UnitQuaternion) -> Real {
    rotation_error(a.to_rotation_matrix().matrix(), b.to_rotation_matrix().matrix())
}

/// Checks one chain: the Jacobian against finite differences and the tip pose against `k`.
fn check_chain(
    model: &RobotModel,
    kchain: &KTree,
    name: String,
    chain: &KinematicChain,
    held: &dyn Fn(usize) -> Real,
    samples: usize,
    rng: &mut impl Rng,
) -> Result<ChainReport, RobotError> {
    let mut state = chain.state();
    let (mut jac_err, mut pos_err, mut rot_err) = (0.0_f64, 0.0_f64, 0.0_f64);
    let path = model.link(chain.tip_link()).ok().and_then(|l| kchain.path_to(l));
    for _ in 0..samples {
        let q: Vec<Real> = chain
            .joints()
            .iter()
            .map(|j| random_joint_value(j.kind, j.limits.lower, j.limits.upper, rng))
            .collect();
        jac_err = jac_err.max(jacobian_fd_error(chain, &q, 1e-6, &mut state)?);
        let value = |j: usize| {
            chain
                .joints()
                .iter()
                .position(|c| c.model_index == j)
                .map_or_else(|| held(j), |i| q[i])
        };
        chain.forward(&q, &mut state)?;
        if let Some(kp) = path.as_ref().and_then(|p| k_path_pose(model, p, &value)) {
            pos_err = pos_err.max((kp.translation.vector - state.tip_position()).norm());
            rot_err = rot_err.max(rotation_error(
                kp.rotation.to_rotation_matrix().matrix(),
                state.tip_rotation(),
            ));
        }
    }
    Ok(ChainReport {
        name,
        base: chain.base_link().to_owned(),
        tip: chain.tip_link().to_owned(),
        dof: chain.dof(),
        joints: chain
            .joints()
            .iter()
            .map(|j| JointReport {
                name: j.name.clone(),
                kind: model.joints[j.model_index].urdf_type,
                lower: j.limits.lower,
                upper: j.limits.upper,
                velocity: j.limits.velocity,
                effort: j.limits.effort,
            })
            .collect(),
        jacobian_max_error: jac_err,
        k_position_max_error: pos_err,
        k_rotation_max_error: rot_err,
    })
}

/// Every link's pose by the plain tree walk against `k`, over random configurations.
fn tree_against_k(model: &RobotModel, kchain: &KTree, samples: usize, rng: &mut impl Rng) -> (Real, Real) {
    let (mut pe, mut re) = (0.0_f64, 0.0_f64);
    for _ in 0..samples {
        let values: Vec<Real> = model
            .joints
            .iter()
            .map(|j| random_joint_value(j.kind, j.limits.lower, j.limits.upper, rng))
            .collect();
        let value = |j: usize| values[j];
        set_k_positions(kchain, model, &value);
        for l in 0..model.links.len() {
            let (Ok(ours), Some(theirs)) = (model.pose_between(model.root, l, value), k_link_pose(kchain, l))
            else {
                continue;
            };
            pe = pe.max((ours.translation.vector - theirs.translation.vector).norm());
            re = re.max(quaternion_error(&ours.rotation, &theirs.rotation));
        }
    }
    (pe, re)
}

fn finish(mut report: CheckReport) -> CheckReport {
    let t = report.tolerances;
    for c in &report.chains {
        if c.jacobian_max_error > t.jacobian {
            report.failures.push(format!(
                "{}: Jacobian differs from finite differences by {:.3e} (> {:.0e})",
                c.name, c.jacobian_max_error, t.jacobian
            ));
        }
        if c.k_position_max_error > t.position || c.k_rotation_max_error > t.rotation {
            report.failures.push(format!(
                "{}: compiled chain differs from k by {:.3e} m / {:.3e} rad",
                c.name, c.k_position_max_error, c.k_rotation_max_error
            ));
        }
    }
    if report.tree_position_max_error > t.position || report.tree_rotation_max_error > t.rotation {
        report.failures.push(format!(
            "tree walk differs from k by {:.3e} m / {:.3e} rad",
            report.tree_position_max_error, report.tree_rotation_max_error
        ));
    }
    for c in &report.rest_collisions {
        report.failures.push(format!(
            "links `{}` and `{}` collide at the rest posture (distance {:.4} m)",
            c.link_a, c.link_b, c.distance
        ));
    }
    let unlisted = report
        .rest_collision_count
        .saturating_sub(report.rest_collisions.len());
    if unlisted > 0 {
        report.failures.push(format!(
            "... and {unlisted} more pairs of links collide at the rest posture ({} in all; the deepest {} are listed)",
            report.rest_collision_count,
            report.rest_collisions.len()
        ));
    }
    report.ok = report.failures.is_empty();
    report
}

/// Checks a dual-arm robot: both arms, the tree, and self-collision at the rest posture.
///
/// # Errors
/// Only setup problems (a chain that cannot be evaluated); inconsistencies are in the report.
pub fn check_dual_arm(robot: &DualArm, samples: usize, seed: u64) -> Result<CheckReport, RobotError> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let model = &robot.model;
    let kchain = KTree::new(model);
    let held = |j: usize| robot.held_value(j);
    let mut chains = Vec::new();
    for side in Side::BOTH {
        let arm = robot.arm(side);
        chains.push(check_chain(
            model,
            &kchain,
            side.name().into(),
            &arm.chain,
            &held,
            samples,
            &mut rng,
        )?);
    }
    let (tp, tr) = tree_against_k(model, &kchain, samples, &mut rng);
    let collision = CollisionModel::new(robot);
    let (mut ls, mut rs) = (robot.left.chain.state(), robot.right.chain.state());
    robot.left.chain.forward(&robot.left.rest, &mut ls)?;
    robot.right.chain.forward(&robot.right.rest, &mut rs)?;
    let (rest_collision_count, rest_collisions) = collision.collisions(&ls, &rs, 0.0, LISTED_COLLISIONS);
    let mut warnings = model.warnings.clone();
    warnings.extend(collision.warnings.iter().cloned());
    for side in Side::BOTH {
        if !collision.has_arm_shapes(side) {
            warnings.push(format!(
                "the {} arm has no collision shapes: arm–arm distance not checked",
                side.name()
            ));
        }
    }
    Ok(finish(CheckReport {
        robot: robot.config.name.clone(),
        urdf: model.path.display().to_string(),
        links: model.links.len(),
        joints: model.joints.len(),
        chains,
        samples,
        tree_position_max_error: tp,
        tree_rotation_max_error: tr,
        collision_bodies: collision.body_count(),
        rest_min_arm_distance: collision.min_arm_distance(&ls, &rs).map(|d| d.distance),
        rest_collisions,
        rest_collision_count,
        tolerances: CheckTolerances::default(),
        warnings,
        failures: Vec::new(),
        ok: false,
    }))
}

/// Checks a URDF without an arm configuration: every chain from the root to a leaf link that
/// has a movable joint, the tree, and self-collision at the zero posture.
///
/// # Errors
/// Only setup problems.
pub fn check_model(model: &RobotModel, samples: usize, seed: u64) -> Result<CheckReport, RobotError> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let kchain = KTree::new(model);
    let zero = |_: usize| 0.0;
    let root = &model.links[model.root].name;
    let mut chains = Vec::new();
    let mut skipped = Vec::new();
    for (l, link) in model.links.iter().enumerate() {
        if !link.child_joints.is_empty() {
            continue;
        }
        let chain = match KinematicChain::new(model, root, &link.name, zero) {
            Ok(c) => c,
            Err(RobotError::UnsupportedJoint { joint, kind, .. }) => {
                skipped.push(format!(
                    "chain to `{}` skipped: it passes the {kind} joint `{joint}`",
                    link.name
                ));
                continue;
            }
            Err(e) => return Err(e),
        };
        if chain.dof() > 0 && model.path(model.root, l).is_ok() {
            chains.push(check_chain(
                model,
                &kchain,
                link.name.clone(),
                &chain,
                &zero,
                samples,
                &mut rng,
            )?);
        }
    }
    let (tp, tr) = tree_against_k(model, &kchain, samples, &mut rng);
    let collision = CollisionModel::for_model(model, zero);
    let none = KinematicChain::new(model, root, root, zero)?.state();
    let (rest_collision_count, rest_collisions) = collision.collisions(&none, &none, 0.0, LISTED_COLLISIONS);
    let mut warnings = model.warnings.clone();
    warnings.extend(skipped);
    warnings.extend(collision.warnings.iter().cloned());
    Ok(finish(CheckReport {
        robot: model.name.clone(),
        urdf: model.path.display().to_string(),
        links: model.links.len(),
        joints: model.joints.len(),
        chains,
        samples,
        tree_position_max_error: tp,
        tree_rotation_max_error: tr,
        collision_bodies: collision.body_count(),
        rest_min_arm_distance: None,
        rest_collisions,
        rest_collision_count,
        tolerances: CheckTolerances::default(),
        warnings,
        failures: Vec::new(),
        ok: false,
    }))
}
