//! The QP of one step, `min ½ xᵀHx + gᵀx  s.t.  Ax = b, Cx ≤ d, lo ≤ x ≤ hi`, and its solver
//! workspace: a closed form (Cholesky of `H`, Schur complement `A H⁻¹ Aᵀ`) when no inequality
//! binds, Clarabel (built once per shape, then only updated) otherwise.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use crate::nalgebra::{Cholesky, DMatrix, DVector};
use crate::Real;

/// How a step was solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum StepPath {
    /// Closed-form KKT solution, inequalities inactive.
    ClosedForm,
    /// Closed form with an active set of bounds ([`StepSolver::bounded`]); the inequality
    /// rows inactive.
    ActiveSet,
    /// Clarabel (some inequality or bound active).
    Clarabel,
}

/// The outcome of one QP.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum StepStatus {
    /// Solved, and by which path.
    Solved(StepPath),
    /// Clarabel did not solve it: infeasible, iteration limit, numerical trouble.
    Failed(FailReason),
}

/// Why Clarabel gave up (its status, without the data it carries).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum FailReason {
    /// Primal infeasible: no increment meets the constraints.
    Infeasible,
    /// Dual infeasible (cannot happen with `H` positive definite).
    Unbounded,
    /// Iteration or time limit.
    Limit,
    /// Numerical trouble or an insufficient step.
    Numerical,
    /// The solver could not be set up (malformed data, e.g. NaN).
    Setup,
    /// No target at this sample (the skeleton gave no body frame).
    NoTarget,
}

impl std::fmt::Display for StepStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Solved(p) => write!(f, "solved ({p:?})"),
            Self::Failed(r) => write!(f, "failed: {r:?}"),
        }
    }
}

/// A QP of the form in the module docs. Sizes: `n` variables, `m_eq` equality rows, `m_in`
/// inequality rows (rows of `C` that are not needed are padded as `0 ≤ 1`).
#[derive(Debug, Clone, PartialEq)]
pub struct StepQp {
    /// Hessian (symmetric positive definite; only the lower triangle is read by the closed
    /// form, the upper by Clarabel — keep both).
    pub h: DMatrix<Real>,
    /// Linear term.
    pub g: DVector<Real>,
    /// Equality rows.
    pub a: DMatrix<Real>,
    /// Equality right-hand side.
    pub b: DVector<Real>,
    /// Inequality rows `C x ≤ d`.
    pub c: DMatrix<Real>,
    /// Inequality right-hand side.
    pub d: DVector<Real>,
    /// Lower bounds (may be −∞).
    pub lo: DVector<Real>,
    /// Upper bounds (may be +∞).
    pub hi: DVector<Real>,
}

/// Bounds beyond this are passed to Clarabel as this (an interior-point method needs finite
/// data; no joint moves 1000 rad or m in one step).
const BIG: Real = 1e3;

impl StepQp {
    /// All zeros (bounds ±∞, padding inequalities `0 ≤ 1`).
    pub fn zeros(n: usize, m_eq: usize, m_in: usize) -> Self {
        Self {
            h: DMatrix::zeros(n, n),
            g: DVector::zeros(n),
            a: DMatrix::zeros(m_eq, n),
            b: DVector::zeros(m_eq),
            c: DMatrix::zeros(m_in, n),
            d: DVector::from_element(m_in, 1.0),
            lo: DVector::from_element(n, Real::NEG_INFINITY),
            hi: DVector::from_element(n, Real::INFINITY),
        }
    }

    /// `(n, m_eq, m_in)`.
    pub fn shape(&self) -> (usize, usize, usize) {
        (self.h.nrows(), self.a.nrows(), self.c.nrows())
    }

    /// Whether `x` meets the inequalities and bounds within `tol`.
    ///
    /// Each row's product `C_r · x` is summed over the columns in order, as the row's dot
    /// product would be, but four rows at a time down the column-major `C` (contiguous loads;
    /// the row views' strided walk was a tenth of a generated carry's instructions).
    pub fn within_inequalities(&self, x: &DVector<Real>, tol: Real) -> bool {
        let bounds = x
            .iter()
            .zip(self.lo.iter().zip(self.hi.iter()))
            .all(|(v, (l, h))| *v >= *l - tol && *v <= *h + tol);
        if !bounds {
            return false;
        }
        let (m, n) = self.c.shape();
        let c = self.c.as_slice();
        let mut r0 = 0;
        while r0 < m {
            let k = (m - r0).min(4);
            let mut sums = [0.0; 4];
            for (j, &xj) in x.iter().enumerate().take(n) {
                let column = &c[j * m + r0..j * m + r0 + k];
                for (s, &cij) in sums.iter_mut().zip(column) {
                    *s += cij * xj;
                }
            }
            // NaN is not within.
            if !(0..k).all(|i| sums[i] <= self.d[r0 + i] + tol) {
                return false;
            }
            r0 += k;
        }
        true
    }

    /// Whether the equality rows provably cannot be met within the bounds: a Farkas
    /// certificate with `y = b` — every `x` within the bounds has `bᵀAx ≤ Σᵢ max(cᵢ loᵢ, cᵢ hiᵢ)`
    /// with `c = Aᵀb`, so where that maximum is below `bᵀb` no `x` meets `Ax = b`. (The box
    /// equalities of an approach whose trust region cannot carry the tips to the box width in
    /// one iteration: Clarabel takes some thirty interior-point iterations to say the same.)
    /// Only a clear miss counts: the maximum below `0.999 bᵀb` (less 1e-9 of the terms'
    /// magnitudes, far above their rounding), so that every `x` within the bounds misses the
    /// equalities by more than a thousandth of `‖b‖` — no solver tolerance calls such a
    /// problem solved. Allocation-free.
    pub fn equalities_beyond_bounds(&self) -> bool {
        let bb = self.b.norm_squared();
        if !(bb > 0.0 && bb.is_finite()) {
            return false;
        }
        let (mut top, mut size) = (0.0, bb);
        for i in 0..self.a.ncols() {
            let c = self.a.column(i).dot(&self.b);
            if c == 0.0 {
                continue;
            }
            let bound = if c > 0.0 { self.hi[i] } else { self.lo[i] };
            if !bound.is_finite() {
                return false;
            }
            top += c * bound;
            size += (c * bound).abs();
        }
        top.is_finite() && top < 0.999 * bb - 1e-9 * size
    }

    /// The optimum, by a fresh [`StepSolver`] (allocates; for one-off use and tests).
    pub fn solve(&self) -> (StepStatus, DVector<Real>) {
        let (n, m_eq, m_in) = self.shape();
        let mut s = StepSolver::new(n, m_eq, m_in);
        let status = s.solve(self);
        (status, s.solution().clone())
    }

    /// The closed form alone (bounds and inequalities ignored), by a fresh [`StepSolver`].
    pub fn closed_form(&self) -> Option<DVector<Real>> {
        let (n, m_eq, m_in) = self.shape();
        let mut s = StepSolver::new(n, m_eq, m_in);
        s.closed_form(self).then(|| s.solution().clone())
    }

    /// Solved by a freshly built Clarabel solver with its default presolve: the independent
    /// reference the persistent path is tested against.
    pub fn clarabel_fresh(&self) -> (StepStatus, DVector<Real>) {
        let (n, m_eq, m_in) = self.shape();
        let settings = clarabel_settings(true);
        let mut ws = ClarabelData::new(n, m_eq, m_in);
        ws.fill(self);
        let (p, a) = ws.matrices(n, m_eq, m_in);
        match DefaultSolver::new(&p, &ws.q, &a, &ws.b, &ws.cones, settings) {
            Ok(mut solver) => {
                solver.solve();
                let x = DVector::from_column_slice(&solver.solution.x);
                (status_of(solver.solution.status, self, &x), x)
            }
            Err(_) => (StepStatus::Failed(FailReason::Setup), DVector::zeros(n)),
        }
    }
}

/// QPs proved infeasible by [`StepQp::equalities_beyond_bounds`] in this test process (all
/// solvers; the tracking-shortcuts test checks that the certificate was used).
#[cfg(test)]
pub(crate) static CERTIFIED: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

fn status_of(s: SolverStatus, qp: &StepQp, x: &DVector<Real>) -> StepStatus {
    match s {
        SolverStatus::Solved => StepStatus::Solved(StepPath::Clarabel),
        // Reduced accuracy is accepted only when the answer is feasible to 1e-8.
        SolverStatus::AlmostSolved if qp.within_inequalities(x, 1e-8) => {
            StepStatus::Solved(StepPath::Clarabel)
        }
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            StepStatus::Failed(FailReason::Infeasible)
        }
        SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => {
            StepStatus::Failed(FailReason::Unbounded)
        }
        SolverStatus::MaxIterations | SolverStatus::MaxTime => StepStatus::Failed(FailReason::Limit),
        _ => StepStatus::Failed(FailReason::Numerical),
    }
}

/// Clarabel's view of a [`StepQp`]: `P` = the upper triangle of `H` (dense), constraint rows
/// `[A; C; I; −I]` (the first two dense, the bounds one entry per column), cones
/// `Zero(m_eq) × Nonneg(m_in + 2n)`. The pattern depends only on the sizes, so the values can
/// be overwritten in place between steps.
struct ClarabelData {
    p_nz: Vec<Real>,
    a_nz: Vec<Real>,
    q: Vec<Real>,
    b: Vec<Real>,
    cones: Vec<SupportedConeT<Real>>,
}

impl ClarabelData {
    fn new(n: usize, m_eq: usize, m_in: usize) -> Self {
        let mut cones = Vec::new();
        if m_eq > 0 {
            cones.push(SupportedConeT::ZeroConeT(m_eq));
        }
        cones.push(SupportedConeT::NonnegativeConeT(m_in + 2 * n));
        Self {
            p_nz: vec![0.0; n * (n + 1) / 2],
            a_nz: vec![0.0; n * (m_eq + m_in + 2)],
            q: vec![0.0; n],
            b: vec![0.0; m_eq + m_in + 2 * n],
            cones,
        }
    }

    /// Copies the values (no allocation).
    fn fill(&mut self, qp: &StepQp) {
        let (n, m_eq, m_in) = qp.shape();
        let mut k = 0;
        for c in 0..n {
            for r in 0..=c {
                self.p_nz[k] = qp.h[(r, c)];
                k += 1;
            }
        }
        k = 0;
        for c in 0..n {
            for r in 0..m_eq {
                self.a_nz[k] = qp.a[(r, c)];
                k += 1;
            }
            for r in 0..m_in {
                self.a_nz[k] = qp.c[(r, c)];
                k += 1;
            }
            self.a_nz[k] = 1.0;
            self.a_nz[k + 1] = -1.0;
            k += 2;
        }
        for i in 0..n {
            self.q[i] = qp.g[i];
            self.b[m_eq + m_in + i] = qp.hi[i].min(BIG);
            self.b[m_eq + m_in + n + i] = -qp.lo[i].max(-BIG);
        }
        for r in 0..m_eq {
            self.b[r] = qp.b[r];
        }
        for r in 0..m_in {
            self.b[m_eq + r] = qp.d[r];
        }
    }

    /// The sparse matrices with the pattern described above and the current values.
    fn matrices(&self, n: usize, m_eq: usize, m_in: usize) -> (CscMatrix<Real>, CscMatrix<Real>) {
        let mut colptr = vec![0];
        let mut rowval = Vec::new();
        for c in 0..n {
            rowval.extend(0..=c);
            colptr.push(rowval.len());
        }
        let p = CscMatrix::new(n, n, colptr, rowval, self.p_nz.clone());
        let rows = m_eq + m_in + 2 * n;
        let mut colptr = vec![0];
        let mut rowval = Vec::new();
        for c in 0..n {
            rowval.extend(0..m_eq + m_in);
            rowval.push(m_eq + m_in + c);
            rowval.push(m_eq + m_in + n + c);
            colptr.push(rowval.len());
        }
        let a = CscMatrix::new(rows, n, colptr, rowval, self.a_nz.clone());
        (p, a)
    }
}

/// Settings of the persistent solver: tight tolerances (so that both paths agree to 1e-8),
/// and no presolve, zero-dropping or equilibration, so that `update_data` is allowed and the
/// scaling of the first step is not imposed on later ones.
/// Clarabel's gap and feasibility tolerances for the steps' QPs (written once).
const CLARABEL_TOLERANCE: Real = 1e-12;
/// Clarabel's iteration limit.
const CLARABEL_MAX_ITER: u32 = 200;

/// The steps' Clarabel settings; `fresh`: with its presolve and equilibration (a solver built
/// for one QP), else without (the persistent solver, updated in place, needs a fixed sparsity
/// pattern).
fn clarabel_settings(fresh: bool) -> DefaultSettings<Real> {
    let mut builder = DefaultSettingsBuilder::default();
    builder
        .verbose(false)
        .tol_gap_abs(CLARABEL_TOLERANCE)
        .tol_gap_rel(CLARABEL_TOLERANCE)
        .tol_feas(CLARABEL_TOLERANCE)
        .max_iter(CLARABEL_MAX_ITER);
    if !fresh {
        builder
            .presolve_enable(false)
            .input_sparse_dropzeros(false)
            .equilibrate_enable(false);
    }
    // The builder fails only on a missing field, and every field has a default: with these
    // constants it cannot fail (the unit tests build both variants).
    builder
        .build()
        .expect("Clarabel settings from constants are valid")
}

fn persistent_settings() -> DefaultSettings<Real> {
    clarabel_settings(false)
}

/// Workspace that solves [`StepQp`]s of one shape, step after step.
pub struct StepSolver {
    shape: (usize, usize, usize),
    /// The closed form's buffers (and the solution `x`).
    kkt: Kkt,
    /// The least-norm problem's objective (`H = I`, `g = 0`) of [`Self::wide_solve`].
    identity: DMatrix<Real>,
    zero_g: DVector<Real>,
    /// Per variable: 0 free, −1 fixed at its lower bound, +1 at its upper bound.
    fixed: Vec<i8>,
    /// [`Self::feasible_active_set`]'s iterate.
    point: DVector<Real>,
    /// Per inequality row: whether it is in [`Self::feasible_active_set`]'s working set.
    rows: Vec<bool>,
    /// [`Self::feasible_active_set`]'s reduced problems, one per number of rows in the working
    /// set (0 to `m_in`), sized once.
    wide: Vec<Wide>,
    /// The least-norm problem of [`Self::least_norm_within_bounds`] (no inequality rows).
    start_qp: StepQp,
    /// Whether `fixed` holds the last optimum's active set (the next call starts from it).
    warm: bool,
    /// Active-set rounds (KKT solves) so far.
    rounds: usize,
    data: ClarabelData,
    clarabel: Option<DefaultSolver<Real>>,
    clarabel_calls: usize,
    /// Whether [`StepQp::equalities_beyond_bounds`] answers for Clarabel where it can (off only
    /// in the tests' reference runs).
    certify: bool,
}

impl std::fmt::Debug for StepSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StepSolver")
            .field("shape", &self.shape)
            .field("clarabel_built", &self.clarabel.is_some())
            .field("clarabel_calls", &self.clarabel_calls)
            .finish_non_exhaustive()
    }
}

/// The buffers of the equality-constrained closed form ([`Kkt::solve`]), sized once.
///
/// With every variable free it is solved with nalgebra's `Cholesky`. With variables held at
/// their bounds (an active-set round; at an out-of-reach target nearly every joint presses
/// against its velocity window) it is solved over the free variables alone
/// ([`Kkt::solve_fixed`]), by hand: nalgebra's factorisation had to take the whole matrix, the
/// fixed variables' rows and columns replaced by the identity's — `n³/6` work for a handful
/// of free variables, and copies of `H`, `g`, `A`, `b` per round. The hand-written operations
/// are nalgebra's, in nalgebra's order (its left-looking Cholesky, its column-wise triangular
/// solves, its eight-way dot product in the transposed solve and its `gemv`), with the fixed
/// variables' terms — exact zeros in the substituted problem — left out: the answer is the one
/// nalgebra gave on the substituted problem, bit for bit (tested).
struct Kkt {
    n: usize,
    m: usize,
    /// With every variable free: the Cholesky factor of `H` (lower triangle).
    chol_all: DMatrix<Real>,
    /// With every variable free: `H⁻¹ Aᵀ`.
    y_all: DMatrix<Real>,
    /// With every variable free: `A H⁻¹ Aᵀ` and then its factor.
    s_all: DMatrix<Real>,
    /// The free variables, in increasing order.
    free: Vec<usize>,
    /// Cholesky factor of `H` over the free variables (lower triangle, column-major `f × f`).
    chol: Vec<Real>,
    /// `A`'s columns of the free variables (row-major `m × f`).
    a: Vec<Real>,
    /// `H⁻¹ Aᵀ` over the free variables (column-major `f × m`).
    y: Vec<Real>,
    /// `A H⁻¹ Aᵀ` and then its factor (column-major `m × m`, lower triangle).
    s: Vec<Real>,
    /// `b` less the fixed variables' columns of `A` times their values.
    b: Vec<Real>,
    /// The free variables' gradient, then their solution.
    xf: Vec<Real>,
    /// The equality multipliers.
    nu: DVector<Real>,
    /// The solution.
    x: DVector<Real>,
}

/// nalgebra's dot product of two slices (`Matrix::dot` on dynamic vectors): eight partial sums
/// over the chunks of eight, combined as nalgebra combines them, then the rest in order.
#[inline(always)]
fn dot8(x: &[Real], y: &[Real]) -> Real {
    let mut acc = [0.0; 8];
    let (xc, xr) = x.split_at(x.len() / 8 * 8);
    let (yc, yr) = y.split_at(xc.len());
    for (x8, y8) in xc.chunks_exact(8).zip(yc.chunks_exact(8)) {
        for r in 0..8 {
            acc[r] += x8[r] * y8[r];
        }
    }
    let mut res = 0.0;
    res += acc[0] + acc[4];
    res += acc[1] + acc[5];
    res += acc[2] + acc[6];
    res += acc[3] + acc[7];
    for (a, b) in xr.iter().zip(yr) {
        res += a * b;
    }
    res
}

/// The lower Cholesky factor, in place, of the symmetric `f × f` matrix in `l` (column-major,
/// lower triangle read), in nalgebra's order (`Cholesky::new_unchecked`: left-looking, by
/// columns). True when it is positive definite (every pivot finite and positive).
fn factor(l: &mut [Real], f: usize) -> bool {
    for j in 0..f {
        let (done, rest) = l.split_at_mut(j * f);
        let col = &mut rest[j..f];
        for k in 0..j {
            let ck = &done[k * f + j..(k + 1) * f];
            let fk = ck[0];
            for (v, &w) in col.iter_mut().zip(ck) {
                *v -= fk * w;
            }
        }
        let d = col[0].sqrt();
        col[0] = d;
        for v in &mut col[1..] {
            *v /= d;
        }
    }
    (0..f).all(|i| {
        let d = l[i * f + i];
        d.is_finite() && d > 0.0
    })
}

/// `L Lᵀ z = v` in place for `L` from [`factor`] (`f × f`), in nalgebra's order (`solve_mut`:
/// the forward solve by columns, the transposed one by dot products). `pos` holds the
/// variables' places among `n` where the factor is of a problem with variables held fixed:
/// nalgebra solved the whole problem, with zeros in the fixed variables' places, so each dot
/// product's terms are grouped as their places among `n` group them (the zeros change no sum).
fn factor_solve(l: &[Real], f: usize, pos: Option<(&[usize], usize)>, v: &mut [Real]) {
    let Some(pos) = pos else {
        forward_substitution(l, f, v);
        for p in (0..f).rev() {
            let d = dot8(&l[p * f + p + 1..(p + 1) * f], &v[p + 1..f]);
            v[p] = (v[p] - d) / l[p * f + p];
        }
        return;
    };
    factor_solve_columns(l, f, pos, &mut v[..f]);
}

/// `L y = v` in place (the forward half of [`factor_solve`]), by columns of `L`.
fn forward_substitution(l: &[Real], f: usize, v: &mut [Real]) {
    for p in 0..f {
        let c = v[p] / l[p * f + p];
        v[p] = c;
        for (w, &lq) in v[p + 1..f].iter_mut().zip(&l[p * f + p + 1..(p + 1) * f]) {
            *w -= c * lq;
        }
    }
}

/// [`factor_solve`] with the variables' places `pos`, of every column of `cols` (`f` values
/// each, one after another): the same operations in the same order on each column, so the
/// same bits as one solve per column, but each row's grouping of its dot product by places
/// (where the chunked part ends, and the partial sum each term goes to) is worked out once
/// for all columns. The whole column's slice of row `p` starts after place `i = pos[p]` and
/// has `n − i − 1` entries; nalgebra sums its first multiple of eight in eight partial sums,
/// the rest in order.
fn factor_solve_columns(l: &[Real], f: usize, (pos, n): (&[usize], usize), cols: &mut [Real]) {
    // Rows with more terms than this work their partial sums out per term.
    const LANES: usize = 64;
    if f == 0 {
        return;
    }
    for v in cols.chunks_exact_mut(f) {
        forward_substitution(l, f, v);
    }
    let mut lanes = [0usize; LANES];
    for p in (0..f).rev() {
        let col = &l[p * f + p + 1..(p + 1) * f];
        let i = pos[p];
        let chunked = i + 1 + (n - i - 1) / 8 * 8;
        let lane = |q: usize| (pos[q] - i - 1) % 8;
        let mut split = p + 1;
        while split < f && pos[split] < chunked {
            if split < LANES {
                lanes[split] = lane(split);
            }
            split += 1;
        }
        for v in cols.chunks_exact_mut(f) {
            let mut acc = [0.0; 8];
            for q in p + 1..split {
                let k = if q < LANES { lanes[q] } else { lane(q) };
                acc[k] += col[q - p - 1] * v[q];
            }
            let mut res = 0.0;
            res += acc[0] + acc[4];
            res += acc[1] + acc[5];
            res += acc[2] + acc[6];
            res += acc[3] + acc[7];
            for q in split..f {
                res += col[q - p - 1] * v[q];
            }
            v[p] = (v[p] - res) / l[p * f + p];
        }
    }
}

impl Kkt {
    /// Buffers for `n` variables and `m` equality rows.
    fn new(n: usize, m: usize) -> Self {
        Self {
            n,
            m,
            chol_all: DMatrix::zeros(n, n),
            y_all: DMatrix::zeros(n, m),
            s_all: DMatrix::zeros(m, m),
            free: Vec::with_capacity(n),
            chol: vec![0.0; n * n],
            a: vec![0.0; m * n],
            y: vec![0.0; n * m],
            s: vec![0.0; m * m],
            b: vec![0.0; m],
            xf: vec![0.0; n],
            nu: DVector::zeros(m),
            x: DVector::zeros(n),
        }
    }

    /// `min ½xᵀHx + gᵀx s.t. Ax = b` in closed form into `x` (and the multipliers into
    /// `nu`, with `Hx + g + Aᵀν = 0`); false when `H` or the Schur complement is not positive
    /// definite.
    fn solve(&mut self, h: &DMatrix<Real>, g: &DVector<Real>, a: &DMatrix<Real>, b: &DVector<Real>) -> bool {
        // nalgebra's factorisation takes its matrix by value: the buffers are moved in and
        // moved back out (an empty matrix does not allocate), so nothing is allocated here.
        self.chol_all.copy_from(h);
        let chol = Cholesky::new_unchecked(std::mem::replace(&mut self.chol_all, DMatrix::zeros(0, 0)));
        let mut ok = is_positive_factor(chol.l_dirty());
        if ok {
            // x0 = −H⁻¹ g.
            self.x.copy_from(g);
            self.x.neg_mut();
            chol.solve_mut(&mut self.x);
        }
        if ok && a.nrows() > 0 {
            // Y = H⁻¹Aᵀ, S = A Y, ν = S⁻¹(A x0 − b), x = x0 − Y ν.
            a.transpose_to(&mut self.y_all);
            chol.solve_mut(&mut self.y_all);
            // S = A Y by hand: nalgebra's `gemm` hands products of this size to matrixmultiply,
            // which allocates a packing buffer on every call. Its lower triangle only: the
            // factorisation and its solves read no other entry (the upper one is left as the
            // last factor left it). Each entry summed over the columns in order.
            let m = a.nrows();
            let nv = a.ncols();
            if nv > 0 {
                let (a_all, y_all) = (a.as_slice(), self.y_all.as_slice());
                for (j, y) in y_all.chunks_exact(nv).enumerate() {
                    for i in j..m {
                        let row = a_all[i..].iter().step_by(m);
                        self.s_all[(i, j)] = row.zip(y).fold(0.0, |acc, (x, y)| acc + x * y);
                    }
                }
            } else {
                self.s_all.fill(0.0);
            }
            let schur = Cholesky::new_unchecked(std::mem::replace(&mut self.s_all, DMatrix::zeros(0, 0)));
            ok = is_positive_factor(schur.l_dirty());
            if ok {
                self.nu.copy_from(b);
                self.nu.gemv(1.0, a, &self.x, -1.0);
                schur.solve_mut(&mut self.nu);
                self.x.gemv(-1.0, &self.y_all, &self.nu, 1.0);
            }
            self.s_all = schur.unpack_dirty();
        }
        self.chol_all = chol.unpack_dirty();
        ok && self.x.iter().all(|v| v.is_finite())
    }

    /// The same problem with the variables of `fixed` (−1: at `lo`, +1: at `hi`, 0: free)
    /// held at their bounds: their columns moved to the right-hand sides, the rest solved
    /// over the free variables alone; the fixed entries of `x` are their values.
    #[allow(clippy::too_many_arguments)]
    fn solve_fixed(
        &mut self,
        h: &DMatrix<Real>,
        g: &DVector<Real>,
        a: &DMatrix<Real>,
        b: &DVector<Real>,
        fixed: &[i8],
        lo: &DVector<Real>,
        hi: &DVector<Real>,
    ) -> bool {
        if fixed.iter().all(|&f| f == 0) {
            return self.solve(h, g, a, b);
        }
        let (n, m) = (self.n, self.m);
        self.x.copy_from(g);
        self.b.copy_from_slice(b.as_slice());
        self.free.clear();
        let (hs, as_) = (h.as_slice(), a.as_slice());
        for i in 0..n {
            let v = match fixed[i] {
                0 => {
                    self.free.push(i);
                    continue;
                }
                -1 => lo[i],
                _ => hi[i],
            };
            for (x, &hj) in self.x.iter_mut().zip(&hs[i * n..(i + 1) * n]) {
                *x += hj * v;
            }
            for (b, &ar) in self.b.iter_mut().zip(&as_[i * m..(i + 1) * m]) {
                *b -= ar * v;
            }
        }
        for i in 0..n {
            match fixed[i] {
                0 => {}
                -1 => self.x[i] = lo[i],
                _ => self.x[i] = hi[i],
            }
        }
        self.reduced(h, a)
    }

    /// The closed form over the free variables, with `x` holding their gradient (and the
    /// fixed variables' values) and `b` the right-hand sides.
    fn reduced(&mut self, h: &DMatrix<Real>, a: &DMatrix<Real>) -> bool {
        let (n, m, f) = (self.n, self.m, self.free.len());
        let (hs, as_) = (h.as_slice(), a.as_slice());
        let free = &self.free;
        // Called with variables fixed (with none, `solve` is nalgebra's): the dot products
        // grouped by the variables' places among all `n`.
        let pos = Some((&free[..], n));
        let l = &mut self.chol[..f * f];
        for (q, &c) in free.iter().enumerate() {
            let hc = &hs[c * n..(c + 1) * n];
            for (p, &r) in free.iter().enumerate().skip(q) {
                l[q * f + p] = hc[r];
            }
        }
        if !factor(l, f) {
            return false;
        }
        // x0 = −H⁻¹ g.
        let xf = &mut self.xf[..f];
        for (v, &i) in xf.iter_mut().zip(free) {
            *v = -self.x[i];
        }
        factor_solve(l, f, pos, xf);
        if m > 0 {
            // Y = H⁻¹Aᵀ, S = A Y, ν = S⁻¹(A x0 − b), x = x0 − Y ν.
            let ac = &mut self.a[..m * f];
            for (p, &c) in free.iter().enumerate() {
                let col = &as_[c * m..(c + 1) * m];
                for e in 0..m {
                    ac[e * f + p] = col[e];
                }
            }
            let y = &mut self.y[..f * m];
            y.copy_from_slice(ac);
            factor_solve_columns(l, f, (free, n), y);
            // The lower triangle of S (what its factor reads), each entry a sum in order.
            for j in 0..m {
                let yj = &y[j * f..(j + 1) * f];
                for i in j..m {
                    let mut acc = 0.0;
                    for (&av, &yv) in ac[i * f..(i + 1) * f].iter().zip(yj) {
                        acc += av * yv;
                    }
                    self.s[j * m + i] = acc;
                }
            }
            if !factor(&mut self.s, m) {
                return false;
            }
            for r in 0..m {
                let mut v = -self.b[r];
                for (&av, &xv) in ac[r * f..(r + 1) * f].iter().zip(xf.iter()) {
                    v += av * xv;
                }
                self.nu[r] = v;
            }
            factor_solve(&self.s, m, None, self.nu.as_mut_slice());
            for (p, xv) in xf.iter_mut().enumerate() {
                let mut v = *xv;
                for e in 0..m {
                    v -= y[e * f + p] * self.nu[e];
                }
                *xv = v;
            }
        }
        for (&v, &i) in xf.iter().zip(free) {
            self.x[i] = v;
        }
        self.x.iter().all(|v| v.is_finite())
    }
}

/// Whether a Cholesky factor computed without checks is a genuine one (positive finite
/// diagonal), i.e. whether the matrix was positive definite.
fn is_positive_factor(l: &DMatrix<Real>) -> bool {
    (0..l.nrows()).all(|i| l[(i, i)].is_finite() && l[(i, i)] > 0.0)
}

/// Row `r` of `c` times `x` (no temporary).
fn row_dot(c: &DMatrix<Real>, r: usize, x: &DVector<Real>) -> Real {
    (0..c.ncols()).map(|j| c[(r, j)] * x[j]).sum()
}

/// The variables of `fixed` (−1: at `qp.lo`, +1: at `qp.hi`) held at their bounds in the
/// problem `H`, `g`, `A x = b` and the KKT system solved into `kkt`: the round of
/// [`StepSolver::reduced_solve`] and [`StepSolver::wide_solve`]. False where the reduced
/// problem is singular.
fn fixed_solve(
    qp: &StepQp,
    fixed: &[i8],
    (h, g): (&DMatrix<Real>, &DVector<Real>),
    (a, b): (&DMatrix<Real>, &DVector<Real>),
    kkt: &mut Kkt,
) -> bool {
    kkt.solve_fixed(h, g, a, b, fixed, &qp.lo, &qp.hi)
}

/// A reduced problem of [`StepSolver::feasible_active_set`] with `m` equality rows: its KKT
/// buffers and its rows `[A; C_W]`, `[b; d_W]`.
struct Wide {
    kkt: Kkt,
    a: DMatrix<Real>,
    b: DVector<Real>,
}

impl Wide {
    fn new(n: usize, m: usize) -> Self {
        Self {
            kkt: Kkt::new(n, m),
            a: DMatrix::zeros(m, n),
            b: DVector::zeros(m),
        }
    }
}

/// What stops a step of [`StepSolver::feasible_active_set`] (or leaves its working set): a
/// variable at its lower (−1) or upper (+1) bound, or an inequality row.
#[derive(Debug, Clone, Copy)]
enum Blocking {
    Bound(usize, i8),
    Row(usize),
}

impl StepSolver {
    /// A workspace for `n` variables, `m_eq` equality and `m_in` inequality rows.
    pub fn new(n: usize, m_eq: usize, m_in: usize) -> Self {
        Self {
            shape: (n, m_eq, m_in),
            kkt: Kkt::new(n, m_eq),
            identity: DMatrix::identity(n, n),
            zero_g: DVector::zeros(n),
            fixed: vec![0; n],
            point: DVector::zeros(n),
            rows: vec![false; m_in],
            wide: (0..=m_in).map(|w| Wide::new(n, m_eq + w)).collect(),
            start_qp: StepQp::zeros(n, m_eq, 0),
            warm: false,
            rounds: 0,
            data: ClarabelData::new(n, m_eq, m_in),
            clarabel: None,
            clarabel_calls: 0,
            certify: true,
        }
    }

    /// Whether [`Self::solve`] may answer "infeasible" from [`StepQp::equalities_beyond_bounds`]
    /// instead of asking Clarabel (on by default; the same status either way).
    pub fn set_certify(&mut self, on: bool) {
        self.certify = on;
    }

    /// The last solution (or closed-form candidate).
    pub fn solution(&self) -> &DVector<Real> {
        &self.kkt.x
    }

    /// The closed-form solution of the equality-constrained problem (inequalities ignored) into
    /// [`Self::solution`]; false when `H` or the Schur complement is not positive definite
    /// (e.g. dependent equality rows). Allocation-free.
    ///
    /// # Panics
    /// If `qp` is not of this workspace's shape (a programming error).
    pub fn closed_form(&mut self, qp: &StepQp) -> bool {
        assert_eq!(
            qp.shape(),
            self.shape,
            "StepSolver used with a QP of another shape"
        );
        self.kkt.solve(&qp.h, &qp.g, &qp.a, &qp.b)
    }

    /// The QP with its bounds (inequality rows ignored) by a primal active-set method on the
    /// closed form: variables that leave their bounds are fixed there (substituted into `H`,
    /// `g`, `A`, `b` in the workspace, same sizes, nothing allocated), and a fixed variable
    /// whose multiplier has the wrong sign is freed again, until the KKT conditions hold. It
    /// starts from the last optimum's active set (the iterations of a step, and consecutive
    /// steps, mostly share it: at an out-of-reach target most joints sit at their velocity
    /// window, and a cold start fixes them one round each), and from none where that does not
    /// settle. The result is then computed from the final active set alone, so where the
    /// optimum's active set is unique the warm start changes no digit. Where a cold start
    /// takes more than `2n + 2` rounds or a reduced problem turns singular, the textbook
    /// primal active-set method takes over, from a feasible start (the least-norm solution of
    /// the equality rows); false when that fails too (the start outside the bounds, or more
    /// than `4n + 4` rounds). The result is the bounded problem's optimum exactly (tested
    /// against Clarabel).
    pub fn bounded(&mut self, qp: &StepQp) -> bool {
        assert_eq!(
            qp.shape(),
            self.shape,
            "StepSolver used with a QP of another shape"
        );
        if self.warm && self.active_set(qp) {
            return true;
        }
        self.fixed.fill(0);
        self.warm = self.active_set(qp) || self.feasible_active_set(qp, false);
        self.warm
    }

    /// [`Self::bounded`]'s rounds from the active set in `fixed`.
    fn active_set(&mut self, qp: &StepQp) -> bool {
        let n = self.shape.0;
        for _ in 0..2 * n + 2 {
            if !self.reduced_solve(qp) {
                return false;
            }
            // The free variable farthest out of its bounds is fixed there (one at a time: fixing
            // all at once cycles when equality rows couple them).
            let mut out = (usize::MAX, 0.0);
            for i in 0..n {
                if self.fixed[i] != 0 {
                    continue;
                }
                let excess = (qp.lo[i] - self.kkt.x[i]).max(self.kkt.x[i] - qp.hi[i]);
                if excess > 0.0 && excess > out.1 {
                    out = (i, excess);
                }
            }
            if out.0 != usize::MAX {
                let i = out.0;
                self.fixed[i] = if self.kkt.x[i] < qp.lo[i] { -1 } else { 1 };
                continue;
            }
            match self.wrong_multiplier(qp) {
                None => return true,
                Some(i) => self.fixed[i] = 0,
            }
        }
        false
    }

    /// One round: the KKT solve of the problem with the variables of `fixed` held at their
    /// bounds (substituted into the workspace's `H`, `g`, `A`, `b`), into the closed form's
    /// `x` and `ν`. False where the reduced problem is singular.
    fn reduced_solve(&mut self, qp: &StepQp) -> bool {
        self.rounds += 1;
        fixed_solve(qp, &self.fixed, (&qp.h, &qp.g), (&qp.a, &qp.b), &mut self.kkt)
    }

    /// The fixed variable whose multiplier has the wrong sign by the most, from the original
    /// problem's gradient `r = Hx + g + Aᵀν` at the last round's solution (at an upper bound
    /// r ≤ 0, at a lower bound r ≥ 0); none where the KKT conditions hold.
    fn wrong_multiplier(&self, qp: &StepQp) -> Option<usize> {
        let n = self.shape.0;
        let mut worst = (usize::MAX, 0.0);
        for i in 0..n {
            if self.fixed[i] == 0 || qp.lo[i] == qp.hi[i] {
                continue;
            }
            let mut r = qp.g[i];
            for j in 0..n {
                r += qp.h[(i, j)] * self.kkt.x[j];
            }
            for e in 0..qp.a.nrows() {
                r += qp.a[(e, i)] * self.kkt.nu[e];
            }
            let wrong = if self.fixed[i] > 0 { r } else { -r };
            let tol = 1e-12 * (1.0 + qp.g[i].abs());
            if wrong > tol && wrong > worst.1 {
                worst = (i, wrong);
            }
        }
        (worst.0 != usize::MAX).then_some(worst.0)
    }

    /// The bounded problem by the textbook primal active-set method, for where
    /// [`Self::active_set`]'s shortcut (fix whatever leaves its bounds) fixes more variables
    /// than the equality rows leave free and its reduced problem turns singular — at an
    /// out-of-reach target most joints press against their velocity window — and, with
    /// `with_rows`, for the whole QP where an inequality row binds (the arm–arm and obstacle
    /// rows, held as equalities while they are in the working set). It starts from a feasible
    /// point, the least-norm solution of the equality rows (within the bounds and rows, or
    /// false), and moves towards each round's reduced optimum only as far as the bounds and
    /// rows allow, adding the constraint that stops it. A constraint added so is linearly
    /// independent of the working set (the step along which it blocks keeps the working set's
    /// rows), so no reduced problem turns singular on its way; a constraint whose multiplier
    /// has the wrong sign leaves it. The result is the last round's direct KKT solve (as in
    /// [`Self::active_set`]), in [`Self::solution`]. False after `4(n + m_in) + 4` rounds.
    fn feasible_active_set(&mut self, qp: &StepQp, with_rows: bool) -> bool {
        let (n, _, m_in) = self.shape;
        let m_in = if with_rows { m_in } else { 0 };
        // The start: min ½‖x‖² s.t. Ax = b, the locked joints (lo = hi) at their value; where
        // it leaves a row, the rows it leaves held as equalities too, until it meets them all
        // (they are then in the working set, met with equality).
        self.fixed.fill(0);
        self.rows.fill(false);
        for i in 0..n {
            if qp.lo[i] == qp.hi[i] {
                self.fixed[i] = -1;
            }
        }
        let slack = 1e-12;
        let mut met = false;
        for _ in 0..=m_in {
            let w = self.rows.iter().filter(|&&on| on).count();
            if !self.wide_solve(qp, w, true) {
                return false;
            }
            if (0..n).any(|i| {
                let v = self.wide[w].kkt.x[i];
                v < qp.lo[i] - slack || v > qp.hi[i] + slack
            }) {
                // Outside the bounds (a joint that must move, an equality too far for the
                // window): the least-norm point within them, by the shortcut on that problem,
                // without rows.
                if w > 0 || !self.least_norm_within_bounds(qp) {
                    return false;
                }
                self.wide[0].kkt.x.copy_from(&self.kkt.x);
                self.fixed.fill(0);
                for i in 0..n {
                    if qp.lo[i] == qp.hi[i] {
                        self.fixed[i] = -1;
                    }
                }
            }
            let x0 = &self.wide[w].kkt.x;
            met = true;
            for r in 0..m_in {
                if !self.rows[r] && row_dot(&qp.c, r, x0) > qp.d[r] + slack {
                    self.rows[r] = true;
                    met = false;
                }
            }
            if met {
                for i in 0..n {
                    self.point[i] = x0[i].clamp(qp.lo[i], qp.hi[i]);
                }
                break;
            }
        }
        if !met {
            return false;
        }
        for _ in 0..4 * (n + m_in) + 4 {
            let w = self.rows.iter().filter(|&&on| on).count();
            if !self.wide_solve(qp, w, false) {
                return false;
            }
            // The longest step towards the reduced optimum that keeps the free variables
            // within their bounds and the inactive rows satisfied, and what limits it.
            let Wide { kkt, .. } = &self.wide[w];
            let (mut alpha, mut blocking) = (1.0, None);
            for i in 0..n {
                if self.fixed[i] != 0 {
                    continue;
                }
                let (from, to) = (self.point[i], kkt.x[i]);
                let (limit, side) = if to < qp.lo[i] {
                    (qp.lo[i], -1)
                } else if to > qp.hi[i] {
                    (qp.hi[i], 1)
                } else {
                    continue;
                };
                let a = ((limit - from) / (to - from)).clamp(0.0, 1.0);
                if a < alpha {
                    (alpha, blocking) = (a, Some(Blocking::Bound(i, side)));
                }
            }
            for r in (0..m_in).filter(|&r| !self.rows[r]) {
                let (now, then) = (row_dot(&qp.c, r, &self.point), row_dot(&qp.c, r, &kkt.x));
                if then > qp.d[r] && then > now {
                    let a = ((qp.d[r] - now) / (then - now)).clamp(0.0, 1.0);
                    if a < alpha {
                        (alpha, blocking) = (a, Some(Blocking::Row(r)));
                    }
                }
            }
            if let Some(block) = blocking {
                for j in 0..n {
                    if self.fixed[j] == 0 {
                        self.point[j] += alpha * (kkt.x[j] - self.point[j]);
                    }
                }
                match block {
                    Blocking::Bound(i, side) => {
                        self.point[i] = if side < 0 { qp.lo[i] } else { qp.hi[i] };
                        self.fixed[i] = side;
                    }
                    Blocking::Row(r) => self.rows[r] = true,
                }
                continue;
            }
            self.point.copy_from(&kkt.x);
            match self.wrong_sign(qp, w) {
                None => {
                    self.kkt.x.copy_from(&self.point);
                    return true;
                }
                Some(Blocking::Bound(i, _)) => self.fixed[i] = 0,
                Some(Blocking::Row(r)) => self.rows[r] = false,
            }
        }
        false
    }

    /// `min ½‖x‖² s.t. Ax = b, lo ≤ x ≤ hi` into [`Self::solution`] by [`Self::active_set`]
    /// (from no fixed variable): [`Self::feasible_active_set`]'s start where the least-norm
    /// point leaves the bounds. The problem's buffers are kept in the solver (no allocation).
    fn least_norm_within_bounds(&mut self, qp: &StepQp) -> bool {
        let mut start = std::mem::replace(&mut self.start_qp, StepQp::zeros(0, 0, 0));
        start.h.fill_with_identity();
        start.g.fill(0.0);
        start.a.copy_from(&qp.a);
        start.b.copy_from(&qp.b);
        start.lo.copy_from(&qp.lo);
        start.hi.copy_from(&qp.hi);
        self.fixed.fill(0);
        let ok = self.active_set(&start) && start.within_inequalities(&self.kkt.x, 1e-12);
        self.start_qp = start;
        ok
    }

    /// One round of [`Self::feasible_active_set`] with `w` rows in the working set: the KKT
    /// solve of `[A; C_W] x = [b; d_W]` with the fixed variables substituted (as
    /// [`Self::reduced_solve`] does), into `self.wide[w]`; for the least-norm point (`H = I`,
    /// `g = 0`) where `least_norm`.
    fn wide_solve(&mut self, qp: &StepQp, w: usize, least_norm: bool) -> bool {
        let (n, m_eq, _) = self.shape;
        self.rounds += 1;
        let Wide { kkt, a, b } = &mut self.wide[w];
        let objective = if least_norm {
            (&self.identity, &self.zero_g)
        } else {
            (&qp.h, &qp.g)
        };
        for c in 0..n {
            for r in 0..m_eq {
                a[(r, c)] = qp.a[(r, c)];
            }
        }
        b.rows_mut(0, m_eq).copy_from(&qp.b);
        for (k, r) in (0..self.rows.len()).filter(|&r| self.rows[r]).enumerate() {
            for c in 0..n {
                a[(m_eq + k, c)] = qp.c[(r, c)];
            }
            b[m_eq + k] = qp.d[r];
        }
        fixed_solve(qp, &self.fixed, objective, (a, b), kkt)
    }

    /// The working-set constraint of [`Self::feasible_active_set`] (with `w` rows) whose
    /// multiplier has the wrong sign by the most: a fixed variable as in
    /// [`Self::wrong_multiplier`] (its gradient now with the rows' multipliers), or a row
    /// `c·x ≤ d` whose multiplier is negative (it pulls the solution onto the row).
    fn wrong_sign(&self, qp: &StepQp, w: usize) -> Option<Blocking> {
        let (n, m_eq, _) = self.shape;
        let Wide { kkt, .. } = &self.wide[w];
        let mut worst = (None, 0.0);
        for i in 0..n {
            if self.fixed[i] == 0 || qp.lo[i] == qp.hi[i] {
                continue;
            }
            let mut r = qp.g[i];
            for j in 0..n {
                r += qp.h[(i, j)] * kkt.x[j];
            }
            for e in 0..m_eq {
                r += qp.a[(e, i)] * kkt.nu[e];
            }
            for (k, row) in (0..self.rows.len()).filter(|&r| self.rows[r]).enumerate() {
                r += qp.c[(row, i)] * kkt.nu[m_eq + k];
            }
            let wrong = if self.fixed[i] > 0 { r } else { -r };
            let tol = 1e-12 * (1.0 + qp.g[i].abs());
            if wrong > tol && wrong > worst.1 {
                worst = (Some(Blocking::Bound(i, self.fixed[i])), wrong);
            }
        }
        for (k, row) in (0..self.rows.len()).filter(|&r| self.rows[r]).enumerate() {
            let wrong = -kkt.nu[m_eq + k];
            if wrong > 1e-12 && wrong > worst.1 {
                worst = (Some(Blocking::Row(row)), wrong);
            }
        }
        worst.0
    }

    /// Solved by the persistent Clarabel solver (built on first use, then updated in place).
    pub fn clarabel(&mut self, qp: &StepQp) -> StepStatus {
        assert_eq!(
            qp.shape(),
            self.shape,
            "StepSolver used with a QP of another shape"
        );
        self.clarabel_calls += 1;
        let (n, m_eq, m_in) = self.shape;
        if qp
            .h
            .iter()
            .chain(qp.g.iter())
            .chain(qp.a.iter())
            .chain(qp.b.iter())
            .chain(qp.c.iter())
            .chain(qp.d.iter())
            .any(|v| !v.is_finite())
            || qp.lo.iter().chain(qp.hi.iter()).any(|v| v.is_nan())
        {
            self.kkt.x.fill(0.0);
            return StepStatus::Failed(FailReason::Setup);
        }
        self.data.fill(qp);
        let updated = match self.clarabel.as_mut() {
            Some(solver) => solver
                .update_data(&self.data.p_nz, &self.data.q, &self.data.a_nz, &self.data.b)
                .is_ok(),
            None => false,
        };
        if !updated {
            let (p, a) = self.data.matrices(n, m_eq, m_in);
            match DefaultSolver::new(
                &p,
                &self.data.q,
                &a,
                &self.data.b,
                &self.data.cones,
                persistent_settings(),
            ) {
                Ok(s) => self.clarabel = Some(s),
                Err(_) => {
                    self.kkt.x.fill(0.0);
                    return StepStatus::Failed(FailReason::Setup);
                }
            }
        }
        let Some(solver) = self.clarabel.as_mut() else {
            return StepStatus::Failed(FailReason::Setup);
        };
        solver.solve();
        self.kkt.x.copy_from_slice(&solver.solution.x);
        status_of(solver.solution.status, qp, &self.kkt.x)
    }

    /// Active-set rounds (each a KKT solve) made so far by [`Self::bounded`].
    pub fn active_set_rounds(&self) -> usize {
        self.rounds
    }

    /// How many QPs went to Clarabel (solved or not).
    pub fn clarabel_calls(&self) -> usize {
        self.clarabel_calls
    }

    /// The QP's optimum into [`Self::solution`]: the closed form when it meets the inequalities
    /// and bounds, else Clarabel.
    pub fn solve(&mut self, qp: &StepQp) -> StepStatus {
        if self.closed_form(qp) && qp.within_inequalities(&self.kkt.x, 0.0) {
            return StepStatus::Solved(StepPath::ClosedForm);
        }
        if self.bounded(qp) && qp.within_inequalities(&self.kkt.x, 1e-12) {
            return StepStatus::Solved(StepPath::ActiveSet);
        }
        // An inequality row binds (or the bounded problem did not settle): the rows in the
        // working set too.
        if self.shape.2 > 0
            && self.feasible_active_set(qp, true)
            && qp.within_inequalities(&self.kkt.x, 1e-12)
        {
            return StepStatus::Solved(StepPath::ActiveSet);
        }
        if self.certify && qp.equalities_beyond_bounds() {
            #[cfg(test)]
            CERTIFIED.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            return StepStatus::Failed(FailReason::Infeasible);
        }
        self.clarabel(qp)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn random_qp(rng: &mut impl Rng, n: usize, m: usize, m_in: usize, bound: Real) -> StepQp {
        let j = DMatrix::from_fn(n + 6, n, |_, _| rng.random_range(-1.0..1.0));
        let h = j.transpose() * &j + DMatrix::identity(n, n) * 1e-3;
        StepQp {
            h,
            g: DVector::from_fn(n, |_, _| rng.random_range(-1.0..1.0)),
            a: DMatrix::from_fn(m, n, |_, _| rng.random_range(-1.0..1.0)),
            b: DVector::from_fn(m, |_, _| rng.random_range(-0.1..0.1)),
            c: DMatrix::from_fn(m_in, n, |_, _| rng.random_range(-1.0..1.0)),
            d: DVector::from_fn(m_in, |_, _| rng.random_range(0.0..bound)),
            lo: DVector::from_element(n, -bound),
            hi: DVector::from_element(n, bound),
        }
    }

    /// The reduced problem as it was solved before the free-block factorisation: the fixed
    /// variables substituted into copies of `H`, `g`, `A`, `b` (their columns moved to the
    /// right-hand sides, their rows and columns of `H` the identity's) and the whole system
    /// solved with nalgebra's `Cholesky` (the reference of the bit-for-bit test below).
    fn nalgebra_fixed_solve(qp: &StepQp, fixed: &[i8]) -> Option<(DVector<Real>, DVector<Real>)> {
        use crate::nalgebra::Cholesky;
        let n = fixed.len();
        let (mut h, mut g, mut a, mut b) = (qp.h.clone(), qp.g.clone(), qp.a.clone(), qp.b.clone());
        let value = |i: usize| if fixed[i] < 0 { qp.lo[i] } else { qp.hi[i] };
        for i in (0..n).filter(|&i| fixed[i] != 0) {
            for j in 0..n {
                g[j] += h[(j, i)] * value(i);
            }
            for r in 0..a.nrows() {
                b[r] -= a[(r, i)] * value(i);
            }
        }
        for i in (0..n).filter(|&i| fixed[i] != 0) {
            h.row_mut(i).fill(0.0);
            h.column_mut(i).fill(0.0);
            h[(i, i)] = 1.0;
            g[i] = -value(i);
            a.column_mut(i).fill(0.0);
        }
        let positive = |l: &DMatrix<Real>| (0..l.nrows()).all(|i| l[(i, i)].is_finite() && l[(i, i)] > 0.0);
        let chol = Cholesky::new_unchecked(h);
        if !positive(chol.l_dirty()) {
            return None;
        }
        let mut x = -g;
        chol.solve_mut(&mut x);
        let mut nu = DVector::zeros(a.nrows());
        if a.nrows() > 0 {
            let mut y = a.transpose();
            chol.solve_mut(&mut y);
            let mut s = DMatrix::zeros(a.nrows(), a.nrows());
            for i in 0..a.nrows() {
                for j in 0..a.nrows() {
                    let mut acc = 0.0;
                    for c in 0..n {
                        acc += a[(i, c)] * y[(c, j)];
                    }
                    s[(i, j)] = acc;
                }
            }
            let schur = Cholesky::new_unchecked(s);
            if !positive(schur.l_dirty()) {
                return None;
            }
            nu.copy_from(&b);
            nu.gemv(1.0, &a, &x, -1.0);
            schur.solve_mut(&mut nu);
            x.gemv(-1.0, &y, &nu, 1.0);
        }
        x.iter().all(|v| v.is_finite()).then_some((x, nu))
    }

    #[test]
    fn the_inequality_check_sums_each_row_as_its_dot_product() {
        // Against the row views' sums in column order (the check as it was written first), to
        // the bit: with `d` at exactly that sum the row holds at tolerance 0, one ulp below it
        // it does not. Row counts with every remainder modulo four (the groups of four rows),
        // none included; products of mixed signs and magnitudes, so that another order of
        // addition would round otherwise.
        for m in [0, 1, 3, 4, 5, 8, 11] {
            let n = 14;
            let value = |i: usize| ((i * 7919 % 1013) as Real - 506.0) * (1.0 + (i as Real).sin() * 1e-3);
            let mut qp = StepQp::zeros(n, 0, m);
            qp.c = DMatrix::from_fn(m, n, |r, j| value(r * n + j) * 10f64.powi((j % 5) as i32 - 2));
            let x = DVector::from_fn(n, |j, _| value(1000 + j) / 97.0);
            let plain: Vec<Real> = (0..m)
                .map(|r| qp.c.row(r).iter().zip(x.iter()).map(|(a, b)| a * b).sum())
                .collect();
            assert!(qp.within_inequalities(&x, 0.0) == plain.iter().all(|&p| p <= 1.0));
            for r in 0..m {
                qp.d.fill(Real::INFINITY);
                qp.d[r] = plain[r];
                assert!(qp.within_inequalities(&x, 0.0), "m {m}, row {r} at its sum");
                qp.d[r] = plain[r].next_down();
                assert!(!qp.within_inequalities(&x, 0.0), "m {m}, row {r} one ulp below");
                qp.d[r] = Real::NAN;
                assert!(!qp.within_inequalities(&x, 0.0), "m {m}, row {r} against NaN");
            }
        }
    }

    #[test]
    fn a_certified_infeasible_qp_is_one_clarabel_finds_infeasible() {
        // By hand: x₁ + x₂ = b within |xᵢ| ≤ 1 holds exactly for |b| ≤ 2; the certificate
        // (y = b: the maximum of b(x₁ + x₂) within the box is 2|b|) needs 2|b| < 0.999 b²,
        // i.e. |b| > 2.002, a clear miss. Bounds that do not bound the rows' direction: no
        // certificate.
        let one = |b: Real, bound: Real| StepQp {
            h: DMatrix::identity(2, 2),
            g: DVector::zeros(2),
            a: DMatrix::from_row_slice(1, 2, &[1.0, 1.0]),
            b: DVector::from_element(1, b),
            c: DMatrix::zeros(0, 2),
            d: DVector::zeros(0),
            lo: DVector::from_element(2, -bound),
            hi: DVector::from_element(2, bound),
        };
        assert!(one(2.01, 1.0).equalities_beyond_bounds());
        assert!(one(-2.01, 1.0).equalities_beyond_bounds());
        assert!(!one(2.0, 1.0).equalities_beyond_bounds());
        assert!(!one(2.001, 1.0).equalities_beyond_bounds());
        assert!(!one(0.0, 1.0).equalities_beyond_bounds());
        assert!(!one(5.0, Real::INFINITY).equalities_beyond_bounds());
        // Random problems of the tracker's sizes (14 joints, 3 or 6 box rows, 0 or 4 arm–arm
        // rows) with windows from tight to loose: every one the certificate calls infeasible,
        // Clarabel (a fresh solver) calls primal infeasible too; and `StepSolver::solve` gives
        // Clarabel's status on each, with or without the certificate.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        let (mut certified, mut feasible) = (0, 0);
        for round in 0..240 {
            let (m, m_in) = ([3, 6][round % 2], [0, 4][round / 2 % 2]);
            let bound = [0.002, 0.01, 0.05, 0.2][round / 4 % 4];
            let qp = random_qp(&mut rng, 14, m, m_in, bound);
            let (clarabel, _) = qp.clarabel_fresh();
            if qp.equalities_beyond_bounds() {
                certified += 1;
                assert_eq!(
                    clarabel,
                    StepStatus::Failed(FailReason::Infeasible),
                    "round {round}"
                );
            } else if matches!(clarabel, StepStatus::Solved(_)) {
                feasible += 1;
            }
            let mut with = StepSolver::new(14, m, m_in);
            let mut without = StepSolver::new(14, m, m_in);
            without.set_certify(false);
            let (a, b) = (with.solve(&qp), without.solve(&qp));
            assert_eq!(a, b, "round {round}");
            if matches!(a, StepStatus::Solved(_)) {
                assert_eq!(with.solution(), without.solution(), "round {round}");
            }
        }
        assert!(
            certified > 20 && feasible > 20,
            "{certified} certified, {feasible} feasible"
        );
    }

    #[test]
    fn the_free_block_factorisation_gives_nalgebras_bits() {
        // Random problems of 7 to 17 variables (the eight-way dot product's chunks start to
        // matter at 9), 0 to 7 equality rows, every variable fixed at its lower or upper bound
        // or free at random (none fixed and all fixed included): the hand-written solve over
        // the free variables gives exactly nalgebra's answer on the substituted problem —
        // solution and multipliers bit for bit (0 ulp), and the same failures (singular
        // reduced problems: more rows than free variables).
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
        let (mut solved, mut singular) = (0, 0);
        for round in 0..600 {
            let n = [7, 9, 14, 17][round % 4];
            let m = rng.random_range(0..8);
            let mut qp = random_qp(&mut rng, n, m, 0, 0.05);
            for i in 0..n {
                qp.lo[i] = rng.random_range(-0.1..0.0);
                qp.hi[i] = rng.random_range(0.0..0.1);
            }
            let share = [0.0, 1.0, 0.3, 0.7][(round / 4) % 4];
            let fixed: Vec<i8> = (0..n)
                .map(|_| match rng.random_bool(share) {
                    false => 0,
                    true if rng.random_bool(0.5) => -1,
                    true => 1,
                })
                .collect();
            let mut kkt = Kkt::new(n, m);
            let ok = kkt.solve_fixed(&qp.h, &qp.g, &qp.a, &qp.b, &fixed, &qp.lo, &qp.hi);
            match nalgebra_fixed_solve(&qp, &fixed) {
                Some((x, nu)) => {
                    assert!(ok, "round {round}: nalgebra solved it, the free block did not");
                    assert_eq!(kkt.x.as_slice(), x.as_slice(), "round {round}");
                    assert_eq!(kkt.nu.as_slice(), nu.as_slice(), "round {round}");
                    solved += 1;
                }
                None => {
                    assert!(
                        !ok,
                        "round {round}: singular for nalgebra, not for the free block"
                    );
                    singular += 1;
                }
            }
            if fixed.iter().all(|&f| f == 0) {
                // The closed form is the same computation with nothing fixed.
                let mut closed = Kkt::new(n, m);
                assert_eq!(closed.solve(&qp.h, &qp.g, &qp.a, &qp.b), ok);
                if ok {
                    assert_eq!(closed.x.as_slice(), kkt.x.as_slice());
                }
            }
        }
        assert!(
            solved > 300 && singular > 20,
            "{solved} solved, {singular} singular"
        );
    }

    #[test]
    fn closed_form_equals_clarabel_when_nothing_binds() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut solver = StepSolver::new(14, 3, 0);
        for _ in 0..200 {
            let qp = random_qp(&mut rng, 14, 3, 0, 1e3);
            assert_eq!(solver.solve(&qp), StepStatus::Solved(StepPath::ClosedForm));
            let fast = solver.solution().clone();
            let (cs, slow) = qp.clarabel_fresh();
            assert_eq!(cs, StepStatus::Solved(StepPath::Clarabel));
            // Both are the unique optimum; Clarabel's tolerances are 1e-12.
            assert!((&fast - &slow).amax() < 1e-8, "{}", (&fast - &slow).amax());
            // The closed form meets the equalities to rounding.
            assert!((&qp.a * &fast - &qp.b).amax() < 1e-12);
        }
    }

    #[test]
    fn the_persistent_solver_agrees_with_a_fresh_one_step_after_step() {
        // Random problems of one shape with binding bounds and inequalities, solved by one
        // StepSolver (updated in place) and by a fresh, presolved Clarabel each time.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(6);
        let mut solver = StepSolver::new(14, 3, 4);
        let mut clarabel_steps = 0;
        for _ in 0..100 {
            let qp = random_qp(&mut rng, 14, 3, 4, 0.05);
            let status = solver.solve(&qp);
            let (fresh_status, fresh) = qp.clarabel_fresh();
            // Bounds alone binding are solved by the active set; the answer is the same.
            let status = match status {
                StepStatus::Solved(StepPath::ActiveSet) => {
                    assert!((solver.solution() - &fresh).amax() < 1e-8);
                    StepStatus::Solved(StepPath::Clarabel)
                }
                s => s,
            };
            assert_eq!(status, fresh_status);
            if status == StepStatus::Solved(StepPath::Clarabel) {
                clarabel_steps += 1;
                let x = solver.solution();
                assert!((x - &fresh).amax() < 1e-8, "{}", (x - &fresh).amax());
                // Feasible to 1e-9.
                assert!((&qp.a * x - &qp.b).amax() < 1e-9);
                assert!(qp.within_inequalities(x, 1e-9));
            }
        }
        assert!(
            clarabel_steps > 20,
            "the inequalities must bind in many cases: {clarabel_steps}"
        );
    }

    #[test]
    fn the_active_set_equals_clarabel_when_bounds_bind() {
        // Tight bounds (±0.05 against unconstrained optima of order 1) bind on many variables;
        // with 0, 3 and 6 equality rows. Both answers are the unique optimum: Clarabel's
        // tolerances are 1e-12, hence 1e-8 on x.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        for m in [0, 3, 6] {
            let mut solver = StepSolver::new(14, m, 0);
            let mut active = 0;
            for _ in 0..100 {
                let qp = random_qp(&mut rng, 14, m, 0, 0.05);
                // None: infeasible equalities within the box, nothing to compare.
                let Some((status, x)) = agrees_with_clarabel(&mut solver, &qp) else {
                    continue;
                };
                assert!(qp.within_inequalities(&x, 1e-12));
                if status == StepStatus::Solved(StepPath::ActiveSet) {
                    active += 1;
                }
            }
            assert!(active > 50, "m {m}: the active set solved only {active} of 100");
        }
    }

    #[test]
    fn the_textbook_active_set_solves_what_the_shortcut_cannot() {
        // Six equality rows on 14 variables, tight bounds, small right-hand sides (an
        // out-of-reach step: the box equalities nearly hold, the tasks push most joints against
        // their window). The shortcut fixes everything that leaves its bounds and runs into a
        // singular reduced problem (more than 14 − 6 fixed); the feasible-start method must
        // then give the optimum: Clarabel's (tolerances 1e-12, hence 1e-8 on x).
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(33);
        let (mut rescued, mut compared) = (0, 0);
        for _ in 0..300 {
            let mut qp = random_qp(&mut rng, 14, 6, 0, 0.05);
            qp.g *= 20.0;
            qp.b *= 0.05;
            let (fresh_status, fresh) = qp.clarabel_fresh();
            if fresh_status != StepStatus::Solved(StepPath::Clarabel) {
                continue;
            }
            let mut shortcut = StepSolver::new(14, 6, 0);
            let short_ok = shortcut.active_set(&qp);
            let mut solver = StepSolver::new(14, 6, 0);
            assert!(
                solver.bounded(&qp),
                "the bounded problem is feasible (Clarabel solved it)"
            );
            let x = solver.solution();
            assert!((x - &fresh).amax() < 1e-8, "{}", (x - &fresh).amax());
            assert!(qp.within_inequalities(x, 1e-12));
            compared += 1;
            rescued += usize::from(!short_ok);
        }
        assert!(
            compared > 200 && rescued > 20,
            "{rescued} of {compared} needed the textbook method"
        );
    }

    #[test]
    fn binding_inequality_rows_are_solved_by_the_active_set_not_clarabel() {
        // Four inequality rows that bind (right-hand sides in [0, 0.05) against unconstrained
        // optima of order 1) on top of bounds and 0, 3 or 6 equality rows: the feasible-start
        // method holds the binding rows as equalities. The optimum is unique: Clarabel's
        // (tolerances 1e-12, hence 1e-8 on x). Where the least-norm start leaves a row (a
        // right-hand side near 0), that row is held from the start: Clarabel is not needed.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(41);
        for m in [0, 3, 6] {
            let mut solver = StepSolver::new(14, m, 4);
            let (mut compared, mut rows_bound) = (0, 0);
            for _ in 0..150 {
                let mut qp = random_qp(&mut rng, 14, m, 4, 0.05);
                qp.g *= 5.0;
                qp.b *= 0.05;
                let Some((_, x)) = agrees_with_clarabel(&mut solver, &qp) else {
                    continue;
                };
                assert!(qp.within_inequalities(&x, 1e-12));
                compared += 1;
                rows_bound += usize::from((0..4).any(|r| (row_dot(&qp.c, r, &x) - qp.d[r]).abs() < 1e-9));
            }
            assert!(
                compared > 100 && rows_bound > 50,
                "m {m}: {rows_bound} of {compared} with a row binding"
            );
            assert!(
                solver.clarabel_calls() == 0,
                "m {m}: Clarabel solved {} of {compared}",
                solver.clarabel_calls()
            );
        }
    }

    /// `solver`'s status and solution of `qp`, the solution checked against a fresh Clarabel's
    /// to 1e-8 (the optimum is unique; Clarabel's tolerances are 1e-12); `None` where Clarabel
    /// does not solve it.
    fn agrees_with_clarabel(solver: &mut StepSolver, qp: &StepQp) -> Option<(StepStatus, DVector<Real>)> {
        let (fresh_status, fresh) = qp.clarabel_fresh();
        if fresh_status != StepStatus::Solved(StepPath::Clarabel) {
            return None;
        }
        let status = solver.solve(qp);
        assert!(matches!(status, StepStatus::Solved(_)), "{status:?}");
        let x = solver.solution();
        assert!((x - &fresh).amax() < 1e-8, "{} ({status:?})", (x - &fresh).amax());
        Some((status, x.clone()))
    }

    #[test]
    fn a_start_outside_the_bounds_is_found_within_them_first() {
        // Windows that exclude 0 for some joints (a joint beyond its braking distance must
        // move) and equality rows the least-norm point cannot meet within the window: the
        // start is the least-norm point within the bounds. Against Clarabel, as above.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(57);
        for (m, m_in) in [(6, 0), (6, 4), (3, 4)] {
            let mut solver = StepSolver::new(14, m, m_in);
            let mut compared = 0;
            for _ in 0..150 {
                let mut qp = random_qp(&mut rng, 14, m, m_in, 0.05);
                qp.g *= 5.0;
                for i in 0..3 {
                    qp.lo[i] = 0.01;
                    qp.hi[i] = 0.05;
                }
                if agrees_with_clarabel(&mut solver, &qp).is_some() {
                    compared += 1;
                }
            }
            assert!(compared > 50, "m {m}, m_in {m_in}: {compared}");
        }
    }

    #[test]
    fn the_warm_active_set_gives_the_cold_answer_in_fewer_rounds() {
        // A slowly changing QP, as the iterations of a tracked path make: the bounds bind on
        // most variables (the unconstrained optimum of order 1, the box ±0.05), and the
        // optimum's active set changes now and then. A solver that keeps its active set from
        // call to call must give what a fresh one gives — the same final active set, so the
        // same arithmetic: 1e-12 allows only rounding in degenerate cases — in far fewer
        // rounds (a cold start fixes one variable per round).
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
        let base = random_qp(&mut rng, 14, 3, 0, 0.05);
        let mut warm = StepSolver::new(14, 3, 0);
        let mut cold_rounds = 0;
        for k in 0..200 {
            let mut qp = base.clone();
            let phase = k as Real * 0.05;
            for i in 0..14 {
                qp.g[i] += 0.3 * (phase + i as Real).sin();
            }
            assert!(warm.bounded(&qp), "step {k}");
            let mut cold = StepSolver::new(14, 3, 0);
            assert!(cold.bounded(&qp), "step {k}");
            cold_rounds += cold.active_set_rounds();
            let diff = (warm.solution() - cold.solution()).amax();
            assert!(diff < 1e-12, "step {k}: {diff}");
        }
        assert!(
            2 * warm.active_set_rounds() < cold_rounds,
            "warm {} rounds, cold {cold_rounds}",
            warm.active_set_rounds()
        );
    }

    #[test]
    fn clarabel_answers_satisfy_the_kkt_conditions_of_the_reduced_problem() {
        // Independent of Clarabel: fix the active bounds, solve the remaining equality problem
        // in closed form, and compare.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut checked = 0;
        for _ in 0..100 {
            let qp = random_qp(&mut rng, 14, 3, 0, 0.05);
            let (status, x) = qp.clarabel_fresh();
            if status != StepStatus::Solved(StepPath::Clarabel) {
                continue;
            }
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
            let mut reduced = StepQp::zeros(free.len(), 3, 0);
            reduced.g = pick(&qp.g, &free) + hfx * &xf;
            reduced.b = &qp.b - ax * &xf;
            reduced.h = hff;
            reduced.a = af;
            // The KKT system by LU, a second method beside the Cholesky/Schur closed form.
            let n = free.len();
            let mut k = DMatrix::zeros(n + 3, n + 3);
            k.slice_mut((0, 0), (n, n)).copy_from(&reduced.h);
            k.slice_mut((n, 0), (3, n)).copy_from(&reduced.a);
            k.slice_mut((0, n), (n, 3)).copy_from(&reduced.a.transpose());
            let mut rhs = DVector::zeros(n + 3);
            rhs.rows_mut(0, n).copy_from(&(-&reduced.g));
            rhs.rows_mut(n, 3).copy_from(&reduced.b);
            let lu = k.lu().solve(&rhs).expect("reduced KKT");
            let xr = reduced.closed_form().expect("reduced closed form");
            assert!((&xr - lu.rows(0, n)).amax() < 1e-9);
            assert!((xr - pick(&x, &free)).amax() < 1e-6);
            checked += 1;
        }
        assert!(checked > 10, "{checked}");
    }

    #[test]
    fn nan_data_is_a_setup_failure_not_a_panic() {
        let mut qp = StepQp::zeros(3, 0, 0);
        qp.h = DMatrix::identity(3, 3);
        qp.g[1] = Real::NAN;
        let (status, _) = qp.solve();
        assert_eq!(status, StepStatus::Failed(FailReason::Setup));
    }
}
