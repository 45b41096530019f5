//! The dual-arm step QP: what [`DualArmProblem::fill`] writes into a [`StepQp`].
//!
//! ```text
//! H = Σ_t w_t J_tᵀ J_t + (w_posture + λ) I,   g = −Σ_t w_t J_tᵀ e_t − w_posture (q_rest − q)
//! ```
//!
//! over the tasks `t`: tip position and orientation of each arm, the elbows (a low-weight
//! position task: the arm's posture follows the human's where the tips allow), and optionally
//! the relative tip position as a cost. Constraints:
//! - equalities: the relative position of the tips (and, when asked, their relative
//!   orientation) held to the targets' — the box between the hands;
//! - inequalities: for each close pair of left/right arm bodies, the distance linearised at its
//!   witness points, `d + nᵀ(J_r δq_r − J_l δq_l) ≥ d_safe` (see
//!   [`StepSettings::restore_distance`] for pairs already closer than `d_safe`);
//! - bounds: `q + δq` within the position limits, and the motion since the start of the time
//!   step within a window (by default `±v_max dt`).

use crate::arms::Side;
use crate::robot::{ArmPair, ChainState, DualArm, ObstacleRow, RobotError, RowBody};
use crate::{Isometry3, Matrix3, Matrix3xX, Real, Vector3};

use super::qp::StepQp;
use super::target::Align;
use crate::settings::{self, InvalidSetting};

/// Weights and limits of the dual-arm step.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct StepSettings {
    /// Time step (s): the velocity limits bound the motion per step by `v_max dt`.
    pub dt: Real,
    /// Weight of the tip position errors.
    pub position_weight: Real,
    /// Weight of the tip orientation errors (0: position only).
    pub orientation_weight: Real,
    /// Weight of the posture task (towards the rest posture).
    pub posture_weight: Real,
    /// Weight of the elbow position task (0: none; needs elbow targets).
    pub elbow_weight: Real,
    /// Damping `λ`.
    pub damping: Real,
    /// Weight of the smoothness task: the step's end posture towards the constant-velocity
    /// prediction from the previous step ([`StepInput::predicted`]), i.e. a penalty on the
    /// joints' second difference. It keeps the motion in the arms' redundant directions
    /// (which no tip task fixes) from reversing at every step; 0: none.
    pub smoothness_weight: Real,
    /// Weight of the step's motion, `‖q_end − q_start‖²`, where the smoothness task acts (a
    /// prediction is given): a damper beside the smoothness task's inertia. The smoothness
    /// and posture (or elbow) tasks alone make a lightly damped oscillator in the arms'
    /// redundant directions, which no tip task fixes; this damps it. 0: none.
    pub motion_weight: Real,
    /// Hold the tips' relative position as an equality.
    pub hold_relative: bool,
    /// With `hold_relative`, hold their relative orientation too.
    pub hold_relative_orientation: bool,
    /// Weight of the relative position as a cost term (used instead of the equality when that
    /// makes a step infeasible under its bounds); 0 for none.
    pub relative_weight: Real,
    /// Weight of the relative rotation (towards [`StepInput::relative_rotation`]) as a cost
    /// term, where it is not held as an equality; 0 for none.
    pub relative_rotation_weight: Real,
    /// Arm–arm distance kept by the linearised constraint (m).
    pub safety_distance: Real,
    /// Body pairs closer than this get a constraint row (m).
    pub influence_distance: Real,
    /// At most this many pairs (the closest) get a row; 0 for no arm–arm constraint.
    pub max_pairs: usize,
    /// Rows of pairs closer than the safety distance push them back out (`d + Δd ≥ d_safe`);
    /// otherwise they only forbid getting closer (`Δd ≥ 0`), which `δq = 0` always meets.
    /// Pushing back is what keeps the distance: the linearisation at one witness point misses
    /// how a rotating face brings its corner closer, and the next iteration corrects that.
    pub restore_distance: bool,
    /// At most this many body–obstacle rows (the closest; [`StepInput::obstacles`]); 0 for
    /// no obstacle constraint.
    pub obstacle_rows: usize,
    /// The clearance the obstacle rows keep (m).
    pub obstacle_distance: Real,
}

impl Default for StepSettings {
    fn default() -> Self {
        Self {
            dt: 0.005,
            position_weight: 1.0,
            orientation_weight: 0.1,
            // Heavier than a job's (`pipeline::IkSettings`, 1e-5): a bare step has no elbow
            // or smoothness task, so the posture task alone settles the redundant joints.
            posture_weight: 1e-3,
            elbow_weight: 0.0,
            damping: 1e-6,
            smoothness_weight: 0.0,
            motion_weight: 0.0,
            hold_relative: false,
            hold_relative_orientation: false,
            relative_weight: 0.0,
            relative_rotation_weight: 0.0,
            safety_distance: 0.02,
            influence_distance: 0.10,
            max_pairs: 0,
            restore_distance: true,
            obstacle_rows: 0,
            obstacle_distance: 0.03,
        }
    }
}

impl StepSettings {
    /// Finite, non-negative weights and distances, a positive damping and time step, the
    /// influence distance above the safety distance, at most 64 constrained pairs.
    ///
    /// # Errors
    /// The first value out of range.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        settings::positive("dt", self.dt)?;
        settings::positive("position_weight", self.position_weight)?;
        settings::non_negative("orientation_weight", self.orientation_weight)?;
        settings::non_negative("posture_weight", self.posture_weight)?;
        settings::non_negative("elbow_weight", self.elbow_weight)?;
        settings::positive("damping", self.damping)?;
        settings::non_negative("smoothness_weight", self.smoothness_weight)?;
        settings::non_negative("motion_weight", self.motion_weight)?;
        settings::non_negative("relative_weight", self.relative_weight)?;
        settings::non_negative("relative_rotation_weight", self.relative_rotation_weight)?;
        settings::within(
            "safety_distance",
            self.safety_distance,
            0.0,
            1.0,
            "within [0, 1] m",
        )?;
        settings::within(
            "influence_distance",
            self.influence_distance,
            0.0,
            10.0,
            "within [0, 10] m",
        )?;
        if self.max_pairs > 0 && self.influence_distance <= self.safety_distance {
            return Err(InvalidSetting::new(
                "influence_distance",
                self.influence_distance,
                "larger than the safety distance",
            ));
        }
        settings::within(
            "obstacle_distance",
            self.obstacle_distance,
            0.0,
            1.0,
            "within [0, 1] m",
        )?;
        settings::count("obstacle_rows", self.obstacle_rows, 0, 64, "0 to 64")?;
        settings::count("max_pairs", self.max_pairs, 0, 64, "0 to 64")
    }

    /// Inequality rows of the problem these settings make: the arm–arm pairs', then the
    /// obstacles'.
    pub fn inequality_rows(&self) -> usize {
        self.max_pairs + self.obstacle_rows
    }

    /// Equality rows of the problem these settings make.
    pub fn equality_rows(&self) -> usize {
        match (self.hold_relative, self.hold_relative_orientation) {
            (false, _) => 0,
            (true, false) => 3,
            (true, true) => 6,
        }
    }
}

/// What one QP of a time step is built from, besides the robot and the settings.
#[derive(Debug, Clone, Copy)]
pub struct StepInput<'a> {
    /// Joint values at the start of the time step (left then right, chain order).
    pub q_start: &'a [Real],
    /// Joint values now (after the iterations so far within the step).
    pub q: &'a [Real],
    /// Allowed motion `q_end − q_start` of each joint over the whole time step; `None`:
    /// `±v_max dt` from the velocity limits.
    pub window: Option<&'a [(Real, Real)]>,
    /// Both chains' states at `q` (`forward_with_jacobian`).
    pub states: [&'a ChainState; 2],
    /// Tip pose targets (world).
    pub targets: [&'a Isometry3; 2],
    /// Elbow position targets (world), for the elbow task.
    pub elbows: Option<[Vector3; 2]>,
    /// Close arm–arm body pairs at `q`, closest first (only the first `max_pairs` are used).
    pub pairs: &'a [ArmPair],
    /// Close body–obstacle pairs at `q`, closest first (only the first `obstacle_rows` are
    /// used).
    pub obstacles: &'a [ObstacleRow],
    /// Tool axes to align instead of the targets' full orientations (per arm).
    pub align: [Option<Align>; 2],
    /// The relative rotation `R_lᵀR_r` the box's orientation equality holds; `None`: the
    /// targets' relative rotation.
    pub relative_rotation: Option<Matrix3>,
    /// The relative position `p_l − p_r` the box's position equality holds; `None`: the
    /// targets' difference.
    pub relative_position: Option<Vector3>,
    /// The constant-velocity prediction of the step's end posture (`q_start` + the previous
    /// step's motion), for the smoothness task; `None`: no smoothness task.
    pub predicted: Option<&'a [Real]>,
}

impl<'a> StepInput<'a> {
    /// The tip-pose tasks alone: velocity windows from the limits, no elbow targets, no
    /// arm–arm pairs (set those with struct update syntax).
    pub fn tips(
        q_start: &'a [Real],
        q: &'a [Real],
        states: [&'a ChainState; 2],
        targets: [&'a Isometry3; 2],
    ) -> Self {
        Self {
            q_start,
            q,
            window: None,
            states,
            targets,
            elbows: None,
            pairs: &[],
            obstacles: &[],
            align: [None; 2],
            relative_rotation: None,
            relative_position: None,
            predicted: None,
        }
    }
}

/// The rotation vector of the smallest rotation taking unit `a` onto unit `d` (a half turn
/// about an axis perpendicular to `a` when they are opposite).
pub(crate) fn axis_rotation(a: &Vector3, d: &Vector3) -> Vector3 {
    let c = a.cross(d);
    let (sin, cos) = (c.norm(), a.dot(d));
    let angle = sin.atan2(cos);
    if sin > 1e-12 {
        c * (angle / sin)
    } else if cos > 0.0 {
        Vector3::zeros()
    } else {
        // Opposite: any axis perpendicular to a.
        let p = if a.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        a.cross(&p).normalize() * std::f64::consts::PI
    }
}

/// A dual-arm step problem with its workspace: fill it, then solve [`Self::qp`] with a
/// [`super::StepSolver`] of the same shape. Nothing is allocated per step.
#[derive(Debug, Clone)]
pub struct DualArmProblem {
    /// The QP of the last [`Self::fill`].
    pub qp: StepQp,
    dofs: [usize; 2],
    rest: Vec<Real>,
    /// The elbow link of each arm: chain segment and position in its frame.
    elbow: [Option<(usize, Vector3)>; 2],
    jac: [Matrix3xX; 2],
    point_jac: [Matrix3xX; 2],
}

/// Adds `w ‖Σ_k s_k J_k δq_k − e‖²` (blocks `J_k` at column offsets `o_k`) to `H` and `g`.
fn add_task(qp: &mut StepQp, w: Real, blocks: &[(usize, &Matrix3xX, Real)], e: &Vector3) {
    for &(oa, ja, sa) in blocks {
        for a in 0..ja.ncols() {
            let ca = ja.column(a);
            for &(ob, jb, sb) in blocks {
                for b in 0..jb.ncols() {
                    qp.h[(oa + a, ob + b)] += w * sa * sb * ca.dot(&jb.column(b));
                }
            }
            qp.g[oa + a] -= w * sa * ca.dot(e);
        }
    }
}

impl DualArmProblem {
    /// The problem's shape for `robot` under `settings`.
    ///
    /// # Errors
    /// An elbow link named in the robot's TOML that is not in the model.
    pub fn new(robot: &DualArm, settings: &StepSettings) -> Result<Self, RobotError> {
        let dofs = [robot.left.chain.dof(), robot.right.chain.dof()];
        let n = dofs[0] + dofs[1];
        let mut elbow = [None, None];
        for (i, side) in Side::BOTH.into_iter().enumerate() {
            elbow[i] = robot
                .anchor(side, robot.elbow_link(side))?
                .and_then(|a| a.segment.map(|s| (s, a.offset.translation.vector)));
        }
        Ok(Self {
            qp: StepQp::zeros(n, settings.equality_rows(), settings.inequality_rows()),
            dofs,
            rest: robot.left.rest.iter().chain(&robot.right.rest).copied().collect(),
            elbow,
            jac: [Matrix3xX::zeros(dofs[0]), Matrix3xX::zeros(dofs[1])],
            point_jac: [Matrix3xX::zeros(dofs[0]), Matrix3xX::zeros(dofs[1])],
        })
    }

    /// The elbow positions at the states (world), when the arms have an elbow link on them.
    pub fn elbow_positions(&self, states: [&ChainState; 2]) -> [Option<Vector3>; 2] {
        [0, 1].map(|i| self.elbow[i].map(|(seg, local)| states[i].segment_point(seg, &local)))
    }

    /// Writes the step QP into [`Self::qp`].
    ///
    /// Kept whole: every block (tip tasks, elbows, posture, damping, bounds,
    /// the box equalities, the arm–arm rows) writes into the same preallocated matrices at
    /// running offsets; in one function the offsets are visible at a glance.
    ///
    /// # Panics
    /// If `settings` give another shape than the one this problem was built for, or the inputs
    /// have the wrong lengths (programming errors).
    pub fn fill(&mut self, robot: &DualArm, input: &StepInput<'_>, s: &StepSettings) {
        let (nl, nr) = (self.dofs[0], self.dofs[1]);
        let n = nl + nr;
        assert_eq!(
            self.qp.shape(),
            (n, s.equality_rows(), s.inequality_rows()),
            "settings changed shape"
        );
        assert!(
            input.q.len() == n && input.q_start.len() == n,
            "joint vector length"
        );
        let offsets = [0, nl];
        let qp = &mut self.qp;
        qp.h.fill(0.0);
        for i in 0..n {
            qp.h[(i, i)] = s.posture_weight + s.damping;
            qp.g[i] = -s.posture_weight * (self.rest[i] - input.q[i]);
        }
        if let Some(p) = input
            .predicted
            .filter(|p| s.smoothness_weight > 0.0 && p.len() == n)
        {
            for i in 0..n {
                qp.h[(i, i)] += s.smoothness_weight;
                qp.g[i] -= s.smoothness_weight * (p[i] - input.q[i]);
            }
            if s.motion_weight > 0.0 {
                // w ‖(q + δq) − q_start‖².
                for i in 0..n {
                    qp.h[(i, i)] += s.motion_weight;
                    qp.g[i] -= s.motion_weight * (input.q_start[i] - input.q[i]);
                }
            }
        }
        for arm in 0..2 {
            let st = input.states[arm];
            let ep = input.targets[arm].translation.vector - st.tip_position();
            self.jac[arm].copy_from(&st.jacobian.fixed_rows::<3>(0));
            add_task(qp, s.position_weight, &[(offsets[arm], &self.jac[arm], 1.0)], &ep);
            if s.orientation_weight > 0.0 {
                self.jac[arm].copy_from(&st.jacobian.fixed_rows::<3>(3));
                let eo = match input.align[arm] {
                    // Axis alignment: the rotation vector taking the tool axis onto its
                    // direction, and the angular rows projected off the axis (P = I − aaᵀ), so
                    // the roll about it is free.
                    Some(al) => {
                        let a = st.tip_rotation() * al.tool;
                        let p = Matrix3::identity() - a * a.transpose();
                        for mut col in self.jac[arm].column_iter_mut() {
                            let v = p * Vector3::new(col[0], col[1], col[2]);
                            col.copy_from(&v);
                        }
                        axis_rotation(&a, &al.direction)
                    }
                    None => crate::robot::rotation_vector(
                        &(input.targets[arm].rotation.to_rotation_matrix().matrix()
                            * st.tip_rotation().transpose()),
                    ),
                };
                add_task(
                    qp,
                    s.orientation_weight,
                    &[(offsets[arm], &self.jac[arm], 1.0)],
                    &eo,
                );
            }
            if let (Some(targets), Some((seg, local))) = (input.elbows, self.elbow[arm]) {
                if s.elbow_weight > 0.0 {
                    let p = st.segment_point(seg, &local);
                    robot.arm(Side::BOTH[arm]).chain.point_jacobian(
                        st,
                        Some(seg),
                        &p,
                        &mut self.point_jac[arm],
                    );
                    add_task(
                        qp,
                        s.elbow_weight,
                        &[(offsets[arm], &self.point_jac[arm], 1.0)],
                        &(targets[arm] - p),
                    );
                }
            }
        }
        let [sl, sr] = input.states;
        let want = input
            .relative_position
            .unwrap_or_else(|| input.targets[0].translation.vector - input.targets[1].translation.vector);
        let e_rel = want - (sl.tip_position() - sr.tip_position());
        self.jac[0].copy_from(&sl.jacobian.fixed_rows::<3>(0));
        self.jac[1].copy_from(&sr.jacobian.fixed_rows::<3>(0));
        if s.relative_weight > 0.0 {
            // w ‖J_l δq_l − J_r δq_r − e_rel‖².
            add_task(
                qp,
                s.relative_weight,
                &[(0, &self.jac[0], 1.0), (nl, &self.jac[1], -1.0)],
                &e_rel,
            );
        }
        if s.hold_relative {
            // (p_l + J_l δq_l) − (p_r + J_r δq_r) = p_l* − p_r*.
            for r in 0..3 {
                for c in 0..nl {
                    qp.a[(r, c)] = self.jac[0][(r, c)];
                }
                for c in 0..nr {
                    qp.a[(r, nl + c)] = -self.jac[1][(r, c)];
                }
                qp.b[r] = e_rel[r];
            }
            if s.hold_relative_orientation {
                // The box is rigid: R_lᵀ R_r is constant. With world angular increments ω,
                // (R_lᵀR_r)' ≈ (I + [R_lᵀ(ω_r − ω_l)]) R_lᵀR_r, so
                // J_ω,r δq_r − J_ω,l δq_l = R_l log(M* Mᵀ),  M = R_lᵀR_r.
                let (rl, rr) = (sl.tip_rotation(), sr.tip_rotation());
                let m_want = input.relative_rotation.unwrap_or_else(|| {
                    let (tl, tr) = (
                        input.targets[0].rotation.to_rotation_matrix(),
                        input.targets[1].rotation.to_rotation_matrix(),
                    );
                    tl.matrix().transpose() * tr.matrix()
                });
                let m_have = rl.transpose() * rr;
                let e = rl * crate::robot::rotation_vector(&(m_want * m_have.transpose()));
                for r in 0..3 {
                    for c in 0..nl {
                        qp.a[(3 + r, c)] = -sl.jacobian[(3 + r, c)];
                    }
                    for c in 0..nr {
                        qp.a[(3 + r, nl + c)] = sr.jacobian[(3 + r, c)];
                    }
                    qp.b[3 + r] = e[r];
                }
            }
        }
        let rotation_held = s.hold_relative && s.hold_relative_orientation;
        if let Some(m_want) = input
            .relative_rotation
            .filter(|_| s.relative_rotation_weight > 0.0 && !rotation_held)
        {
            // w ‖J_ω,r δq_r − J_ω,l δq_l − R_l log(M* Mᵀ)‖², the equality's rows as a cost.
            let rl = sl.tip_rotation();
            let m_have = rl.transpose() * sr.tip_rotation();
            let e = rl * crate::robot::rotation_vector(&(m_want * m_have.transpose()));
            self.jac[0].copy_from(&sl.jacobian.fixed_rows::<3>(3));
            self.jac[1].copy_from(&sr.jacobian.fixed_rows::<3>(3));
            add_task(
                qp,
                s.relative_rotation_weight,
                &[(0, &self.jac[0], -1.0), (nl, &self.jac[1], 1.0)],
                &e,
            );
        }
        // Arm–arm distance rows: nᵀ J_l(p_l) δq_l − nᵀ J_r(p_r) δq_r ≤ max(d − d_safe, 0).
        qp.c.fill(0.0);
        qp.d.fill(1.0);
        for (row, p) in input.pairs.iter().take(s.max_pairs).enumerate() {
            let pts = [p.point_left.coords, p.point_right.coords];
            let segs = [p.segment_left, p.segment_right];
            for arm in 0..2 {
                robot.arm(Side::BOTH[arm]).chain.point_jacobian(
                    input.states[arm],
                    segs[arm],
                    &pts[arm],
                    &mut self.point_jac[arm],
                );
                let sign = if arm == 0 { 1.0 } else { -1.0 };
                for c in 0..self.dofs[arm] {
                    qp.c[(row, offsets[arm] + c)] = sign * p.normal.dot(&self.point_jac[arm].column(c));
                }
            }
            let gap = p.distance - s.safety_distance;
            qp.d[row] = if s.restore_distance { gap } else { gap.max(0.0) };
        }
        // Body–obstacle rows: nᵀ J(p) δq ≤ d − d_safe, n towards the obstacle; the carried
        // object's point moves with both tips (the grip is held), so half of each arm's
        // Jacobian at it: exact while the box equality holds, and symmetric in the arms.
        for (i, o) in input.obstacles.iter().take(s.obstacle_rows).enumerate() {
            let row = s.max_pairs + i;
            let p = o.point.coords;
            let arms: [(usize, Option<usize>, Real); 2] = match o.body {
                RowBody::Arm(side, seg) => [(side as usize, seg, 1.0), (0, None, 0.0)],
                RowBody::Object => [0, 1].map(|arm| {
                    let last = robot
                        .arm(Side::BOTH[arm])
                        .chain
                        .segment_links()
                        .len()
                        .checked_sub(1);
                    (arm, last, 0.5)
                }),
            };
            for (arm, seg, share) in arms {
                if share == 0.0 {
                    continue;
                }
                robot.arm(Side::BOTH[arm]).chain.point_jacobian(
                    input.states[arm],
                    seg,
                    &p,
                    &mut self.point_jac[arm],
                );
                for c in 0..self.dofs[arm] {
                    qp.c[(row, offsets[arm] + c)] += share * o.normal.dot(&self.point_jac[arm].column(c));
                }
            }
            let gap = o.distance - s.obstacle_distance;
            qp.d[row] = if s.restore_distance { gap } else { gap.max(0.0) };
        }
        for (i, jd) in robot.joints().enumerate() {
            let (wlo, whi) = match input.window {
                Some(w) => w[i],
                None => {
                    let v = jd.limits.velocity.map_or(Real::INFINITY, |v| v * s.dt);
                    (-v, v)
                }
            };
            let q = input.q[i];
            let moved = q - input.q_start[i];
            let l = jd.limits.lower.map_or(Real::NEG_INFINITY, |l| l - q);
            let u = jd.limits.upper.map_or(Real::INFINITY, |u| u - q);
            qp.lo[i] = l.max(wlo - moved).min(0.0);
            qp.hi[i] = u.min(whi - moved).max(0.0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// FK with Jacobians of both 7-joint arms at `q` (left then right).
    fn fk_both(robot: &DualArm, q: &[Real], st: &mut [crate::robot::ChainState; 2]) {
        robot
            .left
            .chain
            .forward_with_jacobian(&q[..7], &mut st[0])
            .unwrap();
        robot
            .right
            .chain
            .forward_with_jacobian(&q[7..], &mut st[1])
            .unwrap();
    }
    use crate::ik::{StepSolver, StepStatus};
    use crate::nalgebra::DVector;

    fn panda() -> DualArm {
        DualArm::from_config_file(concat!(env!("CARGO_MANIFEST_DIR"), "/robots/dual_panda.toml")).unwrap()
    }

    #[test]
    fn steps_converge_on_a_reachable_pose_within_the_limits() {
        let robot = panda();
        // Targets: the tips at a nearby posture (rest + 0.2 rad on every joint, inside limits).
        let goal_q: Vec<Vec<Real>> = Side::BOTH
            .iter()
            .map(|&s| {
                let arm = robot.arm(s);
                arm.rest
                    .iter()
                    .zip(arm.chain.joints())
                    .map(|(q, j)| (q + 0.2).min(j.limits.upper.unwrap_or(Real::INFINITY) - 0.01))
                    .collect()
            })
            .collect();
        let mut st = [robot.left.chain.state(), robot.right.chain.state()];
        robot.left.chain.forward(&goal_q[0], &mut st[0]).unwrap();
        robot.right.chain.forward(&goal_q[1], &mut st[1]).unwrap();
        let targets = [st[0].tip_pose(), st[1].tip_pose()];
        let mut q: Vec<Real> = robot.left.rest.iter().chain(&robot.right.rest).copied().collect();
        let settings = StepSettings {
            dt: 0.01,
            orientation_weight: 1.0,
            posture_weight: 0.0,
            ..StepSettings::default()
        };
        let mut problem = DualArmProblem::new(&robot, &settings).unwrap();
        let mut solver = StepSolver::new(14, 0, 0);
        let mut err = Real::INFINITY;
        for _ in 0..400 {
            let (ql, qr) = q.split_at(7);
            robot.left.chain.forward_with_jacobian(ql, &mut st[0]).unwrap();
            robot.right.chain.forward_with_jacobian(qr, &mut st[1]).unwrap();
            err = (targets[0].translation.vector - st[0].tip_position()).norm()
                + (targets[1].translation.vector - st[1].tip_position()).norm();
            let q0 = q.clone();
            let input = StepInput::tips(&q0, &q, [&st[0], &st[1]], [&targets[0], &targets[1]]);
            problem.fill(&robot, &input, &settings);
            let status = solver.solve(&problem.qp);
            assert!(matches!(status, StepStatus::Solved(_)), "{status:?}");
            for (i, d) in solver.solution().iter().enumerate() {
                assert!(
                    *d >= problem.qp.lo[i] - 1e-9 && *d <= problem.qp.hi[i] + 1e-9,
                    "bounds"
                );
                q[i] += d;
            }
        }
        // Velocity limits of ~2.2 rad/s × 0.01 s per step: 400 steps are plenty for 0.2 rad.
        assert!(err < 1e-6, "tip error {err}");
        for (i, j) in robot.joints().enumerate() {
            assert!(q[i] >= j.limits.lower.unwrap() - 1e-9 && q[i] <= j.limits.upper.unwrap() + 1e-9);
        }
    }

    #[test]
    fn the_motion_weight_is_a_damper_on_the_whole_step() {
        // w ‖(q + δq) − q_start‖² = w δqᵀδq + 2w (q − q_start)ᵀδq + const: by hand, the QP's
        // Hessian gains w on its diagonal and its linear term −w (q_start − q) (the
        // smoothness task's form, `H += w_s`, `g −= w_s (p − q)`, with p = q_start), the rest
        // of the QP untouched; and nothing at all where no prediction (no smoothness task) is
        // given. Exact to rounding: the same terms added to the same entries (1e-15).
        let robot = panda();
        let q_start: Vec<Real> = robot.left.rest.iter().chain(&robot.right.rest).copied().collect();
        let q: Vec<Real> = q_start
            .iter()
            .enumerate()
            .map(|(i, v)| v + 0.01 * (i as Real - 6.0))
            .collect();
        let predicted: Vec<Real> = q.iter().map(|v| v + 0.003).collect();
        let mut st = [robot.left.chain.state(), robot.right.chain.state()];
        fk_both(&robot, &q, &mut st);
        let targets = [st[0].tip_pose(), st[1].tip_pose()];
        let w = 3e-4;
        let fill = |motion_weight: Real, predicted: Option<&[Real]>| {
            let settings = StepSettings {
                dt: 0.01,
                smoothness_weight: 1e-3,
                motion_weight,
                ..StepSettings::default()
            };
            let mut problem = DualArmProblem::new(&robot, &settings).unwrap();
            let input = StepInput {
                predicted,
                ..StepInput::tips(&q_start, &q, [&st[0], &st[1]], [&targets[0], &targets[1]])
            };
            problem.fill(&robot, &input, &settings);
            problem.qp
        };
        let (plain, damped) = (fill(0.0, Some(&predicted)), fill(w, Some(&predicted)));
        for i in 0..14 {
            for j in 0..14 {
                let want = if i == j { w } else { 0.0 };
                assert!(
                    (damped.h[(i, j)] - plain.h[(i, j)] - want).abs() < 1e-15,
                    "H[{i},{j}]"
                );
            }
            let want = -w * (q_start[i] - q[i]);
            assert!((damped.g[i] - plain.g[i] - want).abs() < 1e-15, "g[{i}]");
        }
        assert_eq!(
            (&damped.lo, &damped.hi, &damped.a, &damped.b),
            (&plain.lo, &plain.hi, &plain.a, &plain.b)
        );
        let (plain, damped) = (fill(0.0, None), fill(w, None));
        assert_eq!((&damped.h, &damped.g), (&plain.h, &plain.g));
    }

    #[test]
    fn the_relative_orientation_rows_are_the_derivative_of_the_box_rotation() {
        // Finite differences of log(M(q + h δq) M(q)ᵀ) in the left tip's world frame against
        // the rows A[3..6] δq: they must agree to O(h).
        let robot = panda();
        let s = StepSettings {
            hold_relative: true,
            hold_relative_orientation: true,
            ..StepSettings::default()
        };
        let mut p = DualArmProblem::new(&robot, &s).unwrap();
        let q: Vec<Real> = robot
            .left
            .rest
            .iter()
            .chain(&robot.right.rest)
            .map(|v| v + 0.1)
            .collect();
        let mut st = [robot.left.chain.state(), robot.right.chain.state()];
        fk_both(&robot, &q, &mut st);
        let targets = [st[0].tip_pose(), st[1].tip_pose()];
        p.fill(
            &robot,
            &StepInput::tips(&q, &q, [&st[0], &st[1]], [&targets[0], &targets[1]]),
            &s,
        );
        // At the targets themselves both right-hand sides vanish.
        assert!(p.qp.b.amax() < 1e-12);
        let m = |st: &[ChainState; 2]| st[0].tip_rotation().transpose() * st[1].tip_rotation();
        let m0 = m(&st);
        let rl = *st[0].tip_rotation();
        let dq: Vec<Real> = (0..14).map(|i| 0.3 * ((i as Real) * 0.7).sin()).collect();
        let h = 1e-6;
        let q1: Vec<Real> = q.iter().zip(&dq).map(|(a, b)| a + h * b).collect();
        let mut st1 = [robot.left.chain.state(), robot.right.chain.state()];
        robot.left.chain.forward(&q1[..7], &mut st1[0]).unwrap();
        robot.right.chain.forward(&q1[7..], &mut st1[1]).unwrap();
        let fd = rl * crate::robot::rotation_vector(&(m(&st1) * m0.transpose())) / h;
        let rows = p.qp.a.rows(3, 3) * DVector::from_column_slice(&dq);
        // Second-order remainder h‖δq‖² ≈ 1e-6.
        let gap = (fd - rows).amax();
        assert!(gap < 1e-5, "{gap}");
    }

    #[test]
    fn obstacle_rows_are_the_derivative_of_the_distance() {
        // A ball beside the left hand and one before the carried object; the arm row's
        // −C δq against finite differences of parry's distance (h = 1e-6: the remainder is
        // second order, ~1e-6 · ‖δq‖² · curvature). The object's row moves the object's point
        // with half of each tip's Jacobian: exact for a motion that keeps the grip, so it is
        // checked with both tips translated alike.
        let robot = panda();
        let q: Vec<Real> = robot.left.rest.iter().chain(&robot.right.rest).copied().collect();
        let mut st = [robot.left.chain.state(), robot.right.chain.state()];
        fk_both(&robot, &q, &mut st);
        let (pl, pr) = (st[0].tip_position(), st[1].tip_position());
        let m = (pl + pr) * 0.5;
        let text = format!(
            "[[sphere]]\ncenter = [{}, {}, {}]\nradius = 0.03\n[[sphere]]\ncenter = [{}, {}, {}]\nradius = 0.03\n",
            pl.x,
            pl.y + 0.12,
            pl.z,
            m.x + 0.2,
            m.y,
            m.z
        );
        let scene = crate::scene::Scene::from_toml(&text, "t").unwrap();
        let shapes = crate::robot::CollisionModel::new(&robot)
            .with_scene(scene, Some(crate::scene::CarriedObject { size: [0.1, 0.1] }));
        let rows_at = |q: &[Real]| {
            let mut st = [robot.left.chain.state(), robot.right.chain.state()];
            fk_both(&robot, q, &mut st);
            let (mut poses, mut rows) = (Vec::new(), Vec::new());
            shapes.obstacle_rows((&st[0], &st[1]), 0.0, 10.0, &mut poses, &mut rows);
            rows
        };
        let rows = rows_at(&q);
        let s = StepSettings {
            obstacle_rows: rows.len(),
            ..StepSettings::default()
        };
        let mut p = DualArmProblem::new(&robot, &s).unwrap();
        let targets = [st[0].tip_pose(), st[1].tip_pose()];
        p.fill(
            &robot,
            &StepInput {
                obstacles: &rows,
                ..StepInput::tips(&q, &q, [&st[0], &st[1]], [&targets[0], &targets[1]])
            },
            &s,
        );
        let key = |r: &crate::robot::ObstacleRow| (r.obstacle, r.link);
        let h = 1e-6;
        let arm: Vec<Real> = (0..14)
            .map(|i| {
                if i < 7 {
                    0.3 * ((i as Real) * 0.7).sin()
                } else {
                    0.0
                }
            })
            .collect();
        // Both tips translated by the same v, unturned (each arm by its Jacobian's
        // pseudo-inverse): the grip held, the object moved rigidly by v.
        let v = crate::nalgebra::Vector6::new(0.3, -0.2, 0.4, 0.0, 0.0, 0.0);
        let mut held = vec![0.0; 14];
        for arm in 0..2 {
            let j = st[arm].jacobian.clone();
            let dq = j.pseudo_inverse(1e-12).unwrap() * v;
            for c in 0..7 {
                held[7 * arm + c] = dq[c];
            }
        }
        let mut checked = (0, 0);
        for (dq, object) in [(&arm, false), (&held, true)] {
            let q1: Vec<Real> = q.iter().zip(dq.iter()).map(|(a, b)| a + h * b).collect();
            let after = rows_at(&q1);
            for (i, r) in rows.iter().enumerate() {
                if (r.body == crate::robot::RowBody::Object) != object {
                    continue;
                }
                let Some(r1) = after.iter().find(|x| key(x) == key(r)) else {
                    continue;
                };
                let fd = (r1.distance - r.distance) / h;
                let row = s.max_pairs + i;
                let pred: Real = -(0..14).map(|c| p.qp.c[(row, c)] * dq[c]).sum::<Real>();
                let tol = 1e-5;
                assert!((fd - pred).abs() < tol, "{:?}: {fd} vs {pred}", r.body);
                if object {
                    checked.1 += 1;
                } else if pred.abs() > 1e-3 {
                    checked.0 += 1;
                }
            }
        }
        assert!(checked.0 > 0 && checked.1 > 0, "{checked:?}");
    }

    #[test]
    fn the_smallest_rotation_between_two_axes() {
        // Hand-derived: x onto y is a quarter turn about z; onto itself none; onto −x a half
        // turn about an axis perpendicular to x.
        let q = axis_rotation(&Vector3::x(), &Vector3::y());
        assert!((q - Vector3::z() * std::f64::consts::FRAC_PI_2).norm() < 1e-15);
        assert_eq!(axis_rotation(&Vector3::x(), &Vector3::x()), Vector3::zeros());
        let half = axis_rotation(&Vector3::x(), &-Vector3::x());
        assert!((half.norm() - std::f64::consts::PI).abs() < 1e-15 && half.dot(&Vector3::x()).abs() < 1e-15);
    }

    #[test]
    fn axis_alignment_turns_the_tool_axis_with_the_tip_held() {
        // The tip held where it is, its z axis sent 0.5 rad away: the steps bring the axis onto
        // the direction (to 1e-6 rad) without moving the tip (1e-4 m); the roll about the
        // axis is not asked for.
        let robot = panda();
        let s = StepSettings {
            orientation_weight: 1.0,
            posture_weight: 1e-6,
            dt: 1.0,
            ..StepSettings::default()
        };
        let mut p = DualArmProblem::new(&robot, &s).unwrap();
        let mut solver = crate::ik::StepSolver::new(14, 0, 0);
        let mut q: Vec<Real> = robot.left.rest.iter().chain(&robot.right.rest).copied().collect();
        let mut st = [robot.left.chain.state(), robot.right.chain.state()];
        robot.left.chain.forward(&q[..7], &mut st[0]).unwrap();
        robot.right.chain.forward(&q[7..], &mut st[1]).unwrap();
        let start = [st[0].tip_pose(), st[1].tip_pose()];
        let turn = crate::UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.5);
        let dirs = [
            turn * (st[0].tip_rotation() * Vector3::z()),
            turn * (st[1].tip_rotation() * Vector3::z()),
        ];
        let align = [0, 1].map(|i| {
            Some(Align {
                tool: Vector3::z(),
                direction: dirs[i],
            })
        });
        for _ in 0..40 {
            fk_both(&robot, &q, &mut st);
            let q0 = q.clone();
            let input = StepInput {
                align,
                ..StepInput::tips(&q0, &q0, [&st[0], &st[1]], [&start[0], &start[1]])
            };
            p.fill(&robot, &input, &s);
            solver.solve(&p.qp);
            for (qi, d) in q.iter_mut().zip(solver.solution().iter()) {
                *qi += d;
            }
        }
        robot.left.chain.forward(&q[..7], &mut st[0]).unwrap();
        robot.right.chain.forward(&q[7..], &mut st[1]).unwrap();
        for i in 0..2 {
            let angle = (st[i].tip_rotation() * Vector3::z()).angle(&dirs[i]);
            assert!(angle < 1e-6, "arm {i}: {angle} rad off");
            assert!((st[i].tip_position() - start[i].translation.vector).norm() < 1e-4);
        }
    }
}
