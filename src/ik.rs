//! The per-step QP for both arms (groundwork of issue 5: the solver and the problem; the
//! retarget → IK → trajectory loop and `bimanual retarget` are still to come).
//!
//! Variables: the joint increments `δq` of both arms. The step solves
//!
//! ```text
//! min ½ δqᵀ H δq + gᵀ δq    s.t.  A δq = b,   lo ≤ δq ≤ hi
//! H = Σ_t w_t J_tᵀ J_t + (w_posture + λ) I,   g = −Σ_t w_t J_tᵀ e_t − w_posture (q_rest − q)
//! ```
//!
//! over the tasks `t` (tip position and orientation of each arm, elbow positions), with
//! `lo, hi` from the position limits (so that `q + δq` stays inside) and the velocity limits
//! over the step, and the equalities holding the relative position of the two tips.
//!
//! Fast path: the equality-constrained least-squares problem is solved in closed form from its
//! KKT system; if that solution respects the bounds it *is* the QP's optimum (the bounds are
//! inactive). Otherwise the problem goes to Clarabel. Tests compare both paths.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use crate::nalgebra::{DMatrix, DVector};
use crate::Real;

/// How a step was solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum StepPath {
    /// Closed-form KKT solution, bounds inactive.
    ClosedForm,
    /// Clarabel (some bound active).
    Clarabel,
}

/// The outcome of one QP.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub enum StepStatus {
    /// Solved.
    Solved(StepPath),
    /// Clarabel did not solve it (infeasible, iteration limit, ...): its status, as text.
    Failed(String),
}

/// A QP of the form in the module docs.
#[derive(Debug, Clone, PartialEq)]
pub struct StepQp {
    /// Hessian (symmetric positive definite).
    pub h: DMatrix<Real>,
    /// Linear term.
    pub g: DVector<Real>,
    /// Equality rows.
    pub a: DMatrix<Real>,
    /// Equality right-hand side.
    pub b: DVector<Real>,
    /// Lower bounds.
    pub lo: DVector<Real>,
    /// Upper bounds.
    pub hi: DVector<Real>,
}

/// Clarabel settings for the steps: quiet, tight tolerances (the closed form is exact, so the
/// two paths can be compared to 1e-8).
pub fn clarabel_settings() -> DefaultSettings<Real> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-12)
        .tol_gap_rel(1e-12)
        .tol_feas(1e-12)
        .max_iter(200)
        .build()
        .unwrap_or_default()
}

fn dense_to_csc(m: &DMatrix<Real>, upper_only: bool) -> CscMatrix<Real> {
    let (rows, cols) = m.shape();
    let (mut colptr, mut rowval, mut nzval) = (vec![0usize], Vec::new(), Vec::new());
    for c in 0..cols {
        for r in 0..rows {
            let v = m[(r, c)];
            if v != 0.0 && (!upper_only || r <= c) {
                rowval.push(r);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(rows, cols, colptr, rowval, nzval)
}

impl StepQp {
    /// The closed-form solution of `min ½xᵀHx + gᵀx s.t. Ax = b`, ignoring the bounds, from the
    /// KKT system `[H Aᵀ; A 0] [x; ν] = [−g; b]`. `None` if it is singular.
    pub fn closed_form(&self) -> Option<DVector<Real>> {
        let (n, m) = (self.h.nrows(), self.a.nrows());
        let mut k = DMatrix::zeros(n + m, n + m);
        k.slice_mut((0, 0), (n, n)).copy_from(&self.h);
        if m > 0 {
            k.slice_mut((n, 0), (m, n)).copy_from(&self.a);
            k.slice_mut((0, n), (n, m)).copy_from(&self.a.transpose());
        }
        let mut rhs = DVector::zeros(n + m);
        rhs.rows_mut(0, n).copy_from(&(-&self.g));
        if m > 0 {
            rhs.rows_mut(n, m).copy_from(&self.b);
        }
        let sol = k.lu().solve(&rhs)?;
        Some(sol.rows(0, n).into_owned())
    }

    /// Solved by Clarabel, with the bounds.
    pub fn clarabel(&self) -> (StepStatus, DVector<Real>) {
        let (n, m) = (self.h.nrows(), self.a.nrows());
        let p = dense_to_csc(&self.h, true);
        let mut a = DMatrix::zeros(m + 2 * n, n);
        let mut b = vec![0.0; m + 2 * n];
        if m > 0 {
            a.slice_mut((0, 0), (m, n)).copy_from(&self.a);
        }
        for i in 0..m {
            b[i] = self.b[i];
        }
        for i in 0..n {
            a[(m + i, i)] = 1.0; // x ≤ hi
            b[m + i] = self.hi[i];
            a[(m + n + i, i)] = -1.0; // −x ≤ −lo
            b[m + n + i] = -self.lo[i];
        }
        let cones: Vec<SupportedConeT<Real>> = if m > 0 {
            vec![
                SupportedConeT::ZeroConeT(m),
                SupportedConeT::NonnegativeConeT(2 * n),
            ]
        } else {
            vec![SupportedConeT::NonnegativeConeT(2 * n)]
        };
        let q: Vec<Real> = self.g.iter().copied().collect();
        let mut solver =
            match DefaultSolver::new(&p, &q, &dense_to_csc(&a, false), &b, &cones, clarabel_settings()) {
                Ok(s) => s,
                Err(e) => return (StepStatus::Failed(format!("setup: {e}")), DVector::zeros(n)),
            };
        solver.solve();
        let x = DVector::from_column_slice(&solver.solution.x);
        match solver.solution.status {
            SolverStatus::Solved => (StepStatus::Solved(StepPath::Clarabel), x),
            other => (StepStatus::Failed(format!("{other:?}")), x),
        }
    }

    /// The QP's optimum: the closed form when it respects the bounds, else Clarabel.
    pub fn solve(&self) -> (StepStatus, DVector<Real>) {
        if let Some(x) = self.closed_form() {
            let inside = x
                .iter()
                .zip(self.lo.iter().zip(self.hi.iter()))
                .all(|(v, (l, h))| *v >= *l && *v <= *h);
            if inside {
                return (StepStatus::Solved(StepPath::ClosedForm), x);
            }
        }
        self.clarabel()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn random_qp(rng: &mut impl Rng, n: usize, m: usize, bound: Real) -> StepQp {
        let j = DMatrix::from_fn(n + 6, n, |_, _| rng.random_range(-1.0..1.0));
        let h = j.transpose() * &j + DMatrix::identity(n, n) * 1e-3;
        StepQp {
            h,
            g: DVector::from_fn(n, |_, _| rng.random_range(-1.0..1.0)),
            a: DMatrix::from_fn(m, n, |_, _| rng.random_range(-1.0..1.0)),
            b: DVector::from_fn(m, |_, _| rng.random_range(-0.1..0.1)),
            lo: DVector::from_element(n, -bound),
            hi: DVector::from_element(n, bound),
        }
    }

    #[test]
    fn closed_form_equals_clarabel_when_bounds_are_inactive() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut compared = 0;
        for _ in 0..200 {
            let qp = random_qp(&mut rng, 14, 3, 1e3);
            let (status, fast) = qp.solve();
            assert_eq!(status, StepStatus::Solved(StepPath::ClosedForm));
            let (cs, slow) = qp.clarabel();
            assert_eq!(cs, StepStatus::Solved(StepPath::Clarabel));
            // Both are the unique optimum; Clarabel's tolerances are 1e-12.
            assert!((&fast - &slow).amax() < 1e-8, "{}", (&fast - &slow).amax());
            compared += 1;
        }
        assert_eq!(compared, 200);
    }

    #[test]
    fn active_bounds_go_to_clarabel_and_its_answer_satisfies_the_kkt_conditions() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(6);
        let mut clarabel_steps = 0;
        for _ in 0..100 {
            let qp = random_qp(&mut rng, 14, 3, 0.05);
            let (status, x) = qp.solve();
            if status != StepStatus::Solved(StepPath::Clarabel) {
                continue;
            }
            clarabel_steps += 1;
            // Feasibility to 1e-9.
            assert!((&qp.a * &x - &qp.b).amax() < 1e-9);
            assert!(x.iter().zip(qp.lo.iter()).all(|(v, l)| *v >= l - 1e-9));
            assert!(x.iter().zip(qp.hi.iter()).all(|(v, h)| *v <= h + 1e-9));
            // Stationarity on the free variables: the gradient H x + g projected onto the
            // null space of A restricted to the free variables vanishes — checked by the
            // closed form of the reduced problem (fix the active bounds, solve again).
            let free: Vec<usize> = (0..14)
                .filter(|&i| x[i] > qp.lo[i] + 1e-7 && x[i] < qp.hi[i] - 1e-7)
                .collect();
            if free.len() <= 3 {
                continue;
            }
            let fixed: Vec<usize> = (0..14).filter(|i| !free.contains(i)).collect();
            let pick = |v: &DVector<Real>, idx: &[usize]| {
                DVector::from_iterator(idx.len(), idx.iter().map(|&i| v[i]))
            };
            let xf = pick(&x, &fixed);
            let hff = DMatrix::from_fn(free.len(), free.len(), |r, c| qp.h[(free[r], free[c])]);
            let hfx = DMatrix::from_fn(free.len(), fixed.len(), |r, c| qp.h[(free[r], fixed[c])]);
            let af = DMatrix::from_fn(3, free.len(), |r, c| qp.a[(r, free[c])]);
            let ax = DMatrix::from_fn(3, fixed.len(), |r, c| qp.a[(r, fixed[c])]);
            let reduced = StepQp {
                g: pick(&qp.g, &free) + hfx * &xf,
                b: &qp.b - ax * &xf,
                h: hff,
                a: af,
                lo: DVector::from_element(free.len(), -1e9),
                hi: DVector::from_element(free.len(), 1e9),
            };
            let xr = reduced.closed_form().expect("reduced KKT");
            assert!((xr - pick(&x, &free)).amax() < 1e-6);
        }
        assert!(
            clarabel_steps > 20,
            "the bounds must bind in many cases: {clarabel_steps}"
        );
    }
}

/// Weights and limits of the dual-arm step.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct StepSettings {
    /// Time step (s): velocity limits bound `|δq| ≤ v_max dt`.
    pub dt: Real,
    /// Weight of the tip position errors.
    pub position_weight: Real,
    /// Weight of the tip orientation errors (0: position only).
    pub orientation_weight: Real,
    /// Weight of the posture task (towards the rest posture).
    pub posture_weight: Real,
    /// Damping `λ`.
    pub damping: Real,
    /// Hold the tips' relative position as an equality.
    pub hold_relative: bool,
    /// Weight of the relative position as a cost term instead (used when the equality makes a
    /// step infeasible under its bounds); 0 for none.
    pub relative_weight: Real,
}

impl Default for StepSettings {
    fn default() -> Self {
        Self {
            dt: 0.005,
            position_weight: 1.0,
            orientation_weight: 0.1,
            posture_weight: 1e-3,
            damping: 1e-6,
            hold_relative: false,
            relative_weight: 0.0,
        }
    }
}

/// The dual-arm step QP at the current joint values (`q` = left then right, chain order) with
/// the chain states already evaluated there (`forward_with_jacobian`), towards tip poses
/// `targets` (world frame). Velocity limits bound the total motion since `q_start` (the
/// joint values at the start of the time step), so several iterations within one step never
/// exceed them together.
pub fn dual_arm_step(
    robot: &crate::robot::DualArm,
    q_start: &[Real],
    q: &[Real],
    states: [&crate::robot::ChainState; 2],
    targets: [&crate::Isometry3; 2],
    s: &StepSettings,
) -> StepQp {
    let (nl, nr) = (robot.left.chain.dof(), robot.right.chain.dof());
    let n = nl + nr;
    let mut h = DMatrix::identity(n, n) * (s.posture_weight + s.damping);
    let mut g = DVector::zeros(n);
    let mut rest = Vec::with_capacity(n);
    rest.extend_from_slice(&robot.left.rest);
    rest.extend_from_slice(&robot.right.rest);
    for i in 0..n {
        g[i] = -s.posture_weight * (rest[i] - q[i]);
    }
    let offsets = [0, nl];
    for arm in 0..2 {
        let st = states[arm];
        let (off, dof) = (offsets[arm], if arm == 0 { nl } else { nr });
        let ep = targets[arm].translation.vector - st.tip_position();
        let r_err = targets[arm].rotation.to_rotation_matrix().matrix() * st.tip_rotation().transpose();
        let eo = crate::robot::rotation_vector(&r_err);
        for (rows, e, w) in [(0usize, ep, s.position_weight), (3, eo, s.orientation_weight)] {
            if w == 0.0 {
                continue;
            }
            let j = st.jacobian.fixed_rows::<3>(rows);
            for a in 0..dof {
                for b in 0..dof {
                    h[(off + a, off + b)] += w * j.column(a).dot(&j.column(b));
                }
                g[off + a] -= w * j.column(a).dot(&e);
            }
        }
    }
    if s.relative_weight > 0.0 {
        // w ‖J_l δq_l − J_r δq_r − e_rel‖² added to the cost.
        let jl = states[0].jacobian.fixed_rows::<3>(0);
        let jr = states[1].jacobian.fixed_rows::<3>(0);
        let want = targets[0].translation.vector - targets[1].translation.vector;
        let e = want - (states[0].tip_position() - states[1].tip_position());
        let col = |c: usize| {
            if c < nl {
                jl.column(c).into_owned()
            } else {
                -jr.column(c - nl).into_owned()
            }
        };
        for a in 0..n {
            let ca = col(a);
            for b in 0..n {
                h[(a, b)] += s.relative_weight * ca.dot(&col(b));
            }
            g[a] -= s.relative_weight * ca.dot(&e);
        }
    }
    let (a, b) = if s.hold_relative {
        // (p_l + J_l δq_l) − (p_r + J_r δq_r) = p_l* − p_r*.
        let mut a = DMatrix::zeros(3, n);
        let jl = states[0].jacobian.fixed_rows::<3>(0);
        let jr = states[1].jacobian.fixed_rows::<3>(0);
        for c in 0..nl {
            a.set_column(c, &jl.column(c));
        }
        for c in 0..nr {
            a.set_column(nl + c, &(-jr.column(c)));
        }
        let want = targets[0].translation.vector - targets[1].translation.vector;
        let have = states[0].tip_position() - states[1].tip_position();
        (a, DVector::from_column_slice((want - have).as_slice()))
    } else {
        (DMatrix::zeros(0, n), DVector::zeros(0))
    };
    let (mut lo, mut hi) = (DVector::zeros(n), DVector::zeros(n));
    for (i, jd) in robot.joints().enumerate() {
        let vmax = jd.limits.velocity.map_or(Real::INFINITY, |v| v * s.dt);
        let (l, u) = (
            jd.limits.lower.map_or(Real::NEG_INFINITY, |l| l - q[i]),
            jd.limits.upper.map_or(Real::INFINITY, |u| u - q[i]),
        );
        let moved = q[i] - q_start[i];
        lo[i] = l.max(-vmax - moved).min(0.0);
        hi[i] = u.min(vmax - moved).max(0.0);
    }
    StepQp { h, g, a, b, lo, hi }
}

#[cfg(test)]
mod dual_arm_tests {
    use super::*;
    use crate::robot::{DualArm, Side};

    #[test]
    fn steps_converge_on_a_reachable_pose_within_the_limits() {
        let robot = DualArm::from_config_file(concat!(env!("CARGO_MANIFEST_DIR"), "/robots/dual_panda.toml"))
            .unwrap();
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
        let mut err = Real::INFINITY;
        for _ in 0..400 {
            let (ql, qr) = q.split_at(7);
            robot.left.chain.forward_with_jacobian(ql, &mut st[0]).unwrap();
            robot.right.chain.forward_with_jacobian(qr, &mut st[1]).unwrap();
            err = (targets[0].translation.vector - st[0].tip_position()).norm()
                + (targets[1].translation.vector - st[1].tip_position()).norm();
            let q0 = q.clone();
            let qp = dual_arm_step(
                &robot,
                &q0,
                &q,
                [&st[0], &st[1]],
                [&targets[0], &targets[1]],
                &settings,
            );
            let (status, dq) = qp.solve();
            assert!(matches!(status, StepStatus::Solved(_)), "{status:?}");
            for (i, d) in dq.iter().enumerate() {
                assert!(*d >= qp.lo[i] - 1e-9 && *d <= qp.hi[i] + 1e-9, "bounds");
                q[i] += d;
            }
        }
        // Velocity limits of ~2.2 rad/s × 0.01 s per step: 400 steps are plenty for 0.2 rad.
        assert!(err < 1e-6, "tip error {err}");
        for (i, j) in robot
            .left
            .chain
            .joints()
            .iter()
            .chain(robot.right.chain.joints())
            .enumerate()
        {
            assert!(q[i] >= j.limits.lower.unwrap() - 1e-9 && q[i] <= j.limits.upper.unwrap() + 1e-9);
        }
    }
}
