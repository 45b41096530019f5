//! The constrained rollout: nominal DMP where no constraint is active, exact error-space
//! integration with frozen gains and Lyapunov-checked sub-steps where one is (see the module
//! docs of [`crate::blf`]).

use crate::blf::referring::{RefSample, Reference};
use crate::blf::{BlfError, BlfGains, Condition, Constraint, Form, Margin};
use crate::dmp::{Dmp, DmpState, Rollout, RolloutWorkspace, StepMatrices, Trajectory};
use crate::Real;

/// Which margin of the condition bounds a side.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Bound {
    Single,
    Upper,
    Lower,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    /// Drives `e → 0`; `pos`/`neg` bound the positive/negative side (vector: `pos` = radius).
    Within { pos: Option<Bound>, neg: Option<Bound> },
    /// Keeps `‖e‖` above the bound; a scalar channel also keeps the side it started on
    /// (`negative`).
    Outside { bound: Bound, negative: bool },
}

#[derive(Debug, Clone, Copy)]
struct Channel {
    kind: Kind,
    start: usize,
    len: usize,
}

/// The radius of the active side: `(r, ṙ, r̈)`.
type Radius = (Real, Real, Real);

/// Sub-steps are halved at most this many times (down to dt·2⁻⁴⁰) before the fallback.
const MAX_HALVINGS: u32 = 40;

/// Numerical band inside the barrier: a state counts as feasible only while
/// `ρ² < 1 − BAND` ("stay within") or `ρ² > 1 + BAND` ("stay outside"), i.e. at least a
/// relative 5e-11 of the margin away from it. f64 cannot follow a trajectory that the BLF lets
/// approach its barrier closer than that (it can, when a large initial velocity mismatch pushes
/// it there: the level set of `V` then reaches within `e^{−2V}` of the barrier); such a state
/// is put back on the band while `w` decays (counted as a saturation), instead of rounding
/// across.
const BAND: Real = 1e-10;

struct Ctx<'a> {
    cond: &'a Condition,
    vector: bool,
    a: Real,
    b: Real,
    kappa: Real,
    g1: Real,
    g: BlfGains,
}

fn phi_decay(y: Real) -> Real {
    // (1 − e^{−y})/y, → 1 as y → 0.
    if y.abs() < 1e-12 {
        1.0 - 0.5 * y
    } else {
        -(-y).exp_m1() / y
    }
}

fn phi_growth(y: Real) -> Real {
    // (e^{y} − 1)/y, → 1 as y → 0.
    if y.abs() < 1e-12 {
        1.0 + 0.5 * y
    } else {
        y.exp_m1() / y
    }
}

fn norm2(e: &[Real]) -> Real {
    e.iter().map(|v| v * v).sum()
}

impl Ctx<'_> {
    fn margin(&self, b: Bound) -> &Margin {
        match (self.cond, b) {
            (Condition::StayWithin(m) | Condition::StayOutside(m), _) => m,
            (
                Condition::Band { upper, .. } | Condition::OutsideBand { upper, .. },
                Bound::Upper | Bound::Single,
            ) => upper,
            (Condition::Band { lower, .. } | Condition::OutsideBand { lower, .. }, Bound::Lower) => lower,
        }
    }

    /// Signed margin value of a bound: for `Single` on a negative side, the negated margin.
    fn signed(&self, b: Bound, negative_side: bool, t: Real) -> Radius {
        let (h, hd, hdd) = self.margin(b).eval(t);
        if b == Bound::Single && negative_side {
            (-h, -hd, -hdd)
        } else {
            (h, hd, hdd)
        }
    }

    /// Radius of the side `e` is on, or `None` for an unbounded side. Errors on a margin of
    /// the wrong sign.
    fn radius(&self, kind: Kind, e: &[Real], t: Real) -> Result<Option<Radius>, BlfError> {
        let scalar_neg = !self.vector && e[0] < 0.0;
        let (bound, negative) = match kind {
            Kind::Within { pos, neg } => match (scalar_neg, pos, neg) {
                (false, Some(b), _) => (b, false),
                (true, _, Some(b)) => (b, true),
                _ => return Ok(None),
            },
            Kind::Outside { bound, negative } => (bound, negative),
        };
        let (v, vd, vdd) = self.signed(bound, negative, t);
        // On the negative side the radius is −v.
        let (r, rd, rdd) = if negative { (-v, -vd, -vdd) } else { (v, vd, vdd) };
        if !(r.is_finite() && r > 0.0) {
            return Err(BlfError::Margin {
                t,
                why: format!(
                    "the bound of the side the error is on must be non-zero and point away from 0 (got {v})"
                ),
            });
        }
        Ok(Some((r, rd, rdd)))
    }

    fn drift(&self, kind: Kind, e: &[Real], rad: Option<Radius>, out: &mut [Real]) {
        match (kind, rad) {
            (Kind::Within { .. }, None) => {
                for (o, x) in out.iter_mut().zip(e) {
                    *o = -self.a * x;
                }
            }
            (Kind::Within { .. }, Some((r, rd, _))) => {
                for (o, x) in out.iter_mut().zip(e) {
                    *o = (-self.a + rd / r) * x;
                }
            }
            (Kind::Outside { .. }, rad) => {
                let (r, rd) = rad.map_or((1.0, 0.0), |(r, rd, _)| (r, rd));
                let n2 = norm2(e);
                for (o, x) in out.iter_mut().zip(e) {
                    *o = self.kappa * x / n2 + rd / r * x;
                }
            }
        }
    }

    /// `c = d_z k_n`: the decay rate of `w`.
    fn decay(&self, kind: Kind, e: &[Real], rad: Option<Radius>) -> Real {
        let k2 = self.g.k_2;
        match (kind, rad) {
            (_, None) => k2,
            (Kind::Within { .. }, Some((r, _, _))) => {
                let rho2 = norm2(e) / (r * r);
                k2 + self.g1 * self.g1 / (4.0 * self.g.d_z * self.g.k_z * r * r * (1.0 - rho2))
            }
            (Kind::Outside { .. }, Some((r, _, _))) => {
                let rho2 = norm2(e) / (r * r);
                k2 + self.g.k_z * self.g1 * self.g1 / (4.0 * self.g.d_z * (rho2 - 1.0))
            }
        }
    }

    /// The barrier `B(e/h)`, or `None` when `e` is not strictly feasible.
    fn barrier(&self, kind: Kind, e: &[Real], t: Real) -> Result<Option<Real>, BlfError> {
        let rad = self.radius(kind, e, t)?;
        Ok(match (kind, rad) {
            (Kind::Within { .. }, None) => Some(0.0),
            (Kind::Within { .. }, Some((r, _, _))) => {
                let rho2 = norm2(e) / (r * r);
                (rho2 < 1.0 - BAND).then(|| -0.5 * (-rho2).ln_1p())
            }
            (Kind::Outside { negative, .. }, Some((r, _, _))) => {
                let rho2 = norm2(e) / (r * r);
                // A scalar channel must also stay on its side.
                let side_ok = self.vector || (e[0] < 0.0) == negative;
                (side_ok && rho2 > 1.0 + BAND).then(|| 0.5 * (rho2 / (rho2 - 1.0)).ln())
            }
            (Kind::Outside { .. }, None) => None,
        })
    }

    /// One frozen-gain sub-step of length `d` from `(e, w)` at `t` into `(en, wn)`.
    #[allow(clippy::too_many_arguments)]
    fn substep(
        &self,
        kind: Kind,
        e: &[Real],
        w: &[Real],
        t: Real,
        d: Real,
        en: &mut [Real],
        wn: &mut [Real],
    ) -> Result<(), BlfError> {
        let rad = self.radius(kind, e, t)?;
        let c = self.decay(kind, e, rad);
        let ec = (-c * d).exp();
        match kind {
            Kind::Within { .. } => {
                let lambda = -self.a + rad.map_or(0.0, |(r, rd, _)| rd / r);
                let el = (lambda * d).exp();
                let big_e = el * d * phi_decay((lambda + c) * d);
                for q in 0..e.len() {
                    en[q] = el * e[q] + self.b * big_e * w[q];
                    wn[q] = ec * w[q];
                }
            }
            Kind::Outside { .. } => {
                let mu = rad.map_or(0.0, |(r, rd, _)| rd / r);
                let r0 = norm2(e);
                let r1 = r0 * (2.0 * mu * d).exp() + 2.0 * self.kappa * d * phi_growth(2.0 * mu * d);
                let scale = (r1 / r0).sqrt();
                let push = self.b * d * phi_decay(c * d);
                for q in 0..e.len() {
                    en[q] = scale * e[q] + push * w[q];
                    wn[q] = ec * w[q];
                }
            }
        }
        Ok(())
    }
}

/// Counters of the integrator.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct IntegratorStats {
    /// Accepted sub-steps.
    pub substeps: usize,
    /// Rejected (halved) attempts.
    pub rejections: usize,
    /// Sub-steps that ended on the numerical band of the barrier (see `BAND`): the error was
    /// put back on the band while `w` decayed; the margin still holds.
    pub saturations: usize,
}

/// A constrained rollout's result.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct ConstrainedTrajectory {
    /// Positions, velocities and accelerations.
    pub trajectory: Trajectory,
    /// Whether the constraint was active at each sample.
    pub constrained: Vec<bool>,
    /// `‖x^c − x‖` (vector form) or `max_q |x^c_q − x_q|` (per coordinate) where constrained,
    /// 0 elsewhere.
    pub deviation: Vec<Real>,
    /// The referring path `x^c` at each sample (`samples × dim`).
    pub reference: Vec<Real>,
    /// The margin at each sample (vector form; for per-coordinate forms the tightest
    /// coordinate's), 0 where unconstrained.
    pub margin: Vec<Real>,
    /// Constrained samples outside their margin (0 by construction; counted independently).
    pub violations: usize,
    /// Integrator counters.
    pub stats: IntegratorStats,
}

/// Buffers of a constrained rollout, built once per DMP dimension.
#[derive(Debug, Clone, Default)]
pub struct BlfWorkspace {
    dmp: RolloutWorkspace,
    sample: RefSample,
    e: Vec<Real>,
    w: Vec<Real>,
    en: Vec<Real>,
    wn: Vec<Real>,
    drift: Vec<Real>,
    ddrift: Vec<Real>,
    channels: Vec<Channel>,
}

impl BlfWorkspace {
    /// Sized for `dmp`.
    pub fn new(dmp: &Dmp) -> Self {
        let d = dmp.dim;
        Self {
            dmp: RolloutWorkspace::new(dmp),
            sample: RefSample::new(d),
            e: vec![0.0; d],
            w: vec![0.0; d],
            en: vec![0.0; d],
            wn: vec![0.0; d],
            drift: vec![0.0; d],
            ddrift: vec![0.0; d],
            channels: Vec::with_capacity(d),
        }
    }
}

fn check_sample(s: &RefSample, t: Real) -> Result<(), BlfError> {
    if s.pos.iter().chain(&s.vel).chain(&s.acc).all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(BlfError::NonFiniteReference { t })
    }
}

/// Builds the channels for a constraint that becomes active with error `e`.
///
/// Kept whole: one `match` over the four constraint classes, each arm a few
/// lines of the paper's Table II; split up, the cases would lose their side-by-side reading.
fn activate(
    ctx: &Ctx<'_>,
    constraint: &Constraint,
    e: &[Real],
    t: Real,
    out: &mut Vec<Channel>,
) -> Result<(), BlfError> {
    out.clear();
    let dim = e.len();
    let vector = ctx.vector;
    let per = |kind: Kind, out: &mut Vec<Channel>| {
        if vector {
            out.push(Channel {
                kind,
                start: 0,
                len: dim,
            });
        } else {
            for q in 0..dim {
                out.push(Channel {
                    kind,
                    start: q,
                    len: 1,
                });
            }
        }
    };
    match &constraint.condition {
        Condition::StayWithin(_) => per(
            Kind::Within {
                pos: Some(Bound::Single),
                neg: Some(Bound::Single),
            },
            out,
        ),
        Condition::StayOutside(_) => {
            if vector {
                out.push(Channel {
                    kind: Kind::Outside {
                        bound: Bound::Single,
                        negative: false,
                    },
                    start: 0,
                    len: dim,
                });
            } else {
                for (q, &eq) in e.iter().enumerate() {
                    let kind = Kind::Outside {
                        bound: Bound::Single,
                        negative: eq < 0.0,
                    };
                    out.push(Channel {
                        kind,
                        start: q,
                        len: 1,
                    });
                }
            }
        }
        Condition::Band { .. } => per(
            Kind::Within {
                pos: Some(Bound::Upper),
                neg: Some(Bound::Lower),
            },
            out,
        ),
        Condition::OutsideBand { lower, upper } => {
            let (lo, hi) = (lower.eval(t).0, upper.eval(t).0);
            for (q, &eq) in e.iter().enumerate() {
                // Keep the side the error starts on (eq. 15–16, one side at a time).
                let kind = if eq >= hi {
                    if hi > 0.0 {
                        Kind::Outside {
                            bound: Bound::Upper,
                            negative: false,
                        }
                    } else {
                        Kind::Within {
                            pos: None,
                            neg: Some(Bound::Upper),
                        }
                    }
                } else if eq <= lo {
                    if lo < 0.0 {
                        Kind::Outside {
                            bound: Bound::Lower,
                            negative: true,
                        }
                    } else {
                        Kind::Within {
                            pos: Some(Bound::Lower),
                            neg: None,
                        }
                    }
                } else {
                    return Err(BlfError::StartOutsideMargin {
                        t,
                        deviation: eq,
                        margin: if (eq - lo).abs() < (hi - eq).abs() { lo } else { hi },
                    });
                };
                out.push(Channel {
                    kind,
                    start: q,
                    len: 1,
                });
            }
        }
    }
    // Feasibility at activation.
    for ch in out.iter() {
        let ec = &e[ch.start..ch.start + ch.len];
        if ctx.barrier(ch.kind, ec, t)?.is_none() {
            let margin = ctx.radius(ch.kind, ec, t)?.map_or(0.0, |r| r.0);
            return Err(BlfError::StartOutsideMargin {
                t,
                deviation: norm2(ec).sqrt(),
                margin,
            });
        }
    }
    Ok(())
}

/// Integrates one channel over `[t, t + dt]` with Lyapunov-checked halving.
#[allow(clippy::too_many_arguments)]
fn advance_channel(
    ctx: &Ctx<'_>,
    ch: Channel,
    e: &mut [Real],
    w: &mut [Real],
    en: &mut [Real],
    wn: &mut [Real],
    t0: Real,
    dt: Real,
    stats: &mut IntegratorStats,
) -> Result<(), BlfError> {
    let (mut t, end) = (t0, t0 + dt);
    let mut d = dt;
    let mut halvings = 0;
    while t < end - 1e-15 * dt.max(1.0) {
        d = d.min(end - t);
        let v_old = ctx.barrier(ch.kind, e, t)?.unwrap_or(Real::INFINITY) + 0.5 * norm2(w);
        ctx.substep(ch.kind, e, w, t, d, en, wn)?;
        let b_new = ctx.barrier(ch.kind, en, t + d)?;
        let ok = match b_new {
            Some(b) => {
                let v_new = b + 0.5 * norm2(wn);
                // Relative slack, plus the round-off of B near its barrier (|∇B| |e| ε).
                let tol = v_old * 1e-10 + 1e-14 + 1e-15 * barrier_gradient(ctx, ch.kind, en, t + d)?;
                v_new.is_finite() && v_new <= v_old + tol
            }
            None => false,
        };
        // At the numerical band of the barrier a frozen-gain step can round across it before
        // the barrier's gain has damped w: hold the error on the band instead of halving on.
        let at_band = b_new.is_none() && near_band(ctx, ch.kind, e, t)?;
        if ok || (halvings >= MAX_HALVINGS && b_new.is_some()) {
            e.copy_from_slice(en);
            w.copy_from_slice(wn);
            t += d;
            stats.substeps += 1;
            if halvings > 0 {
                // Grow again after a successful reduced step.
                d *= 2.0;
                halvings -= 1;
            }
        } else if at_band || halvings >= MAX_HALVINGS {
            stats.saturations += 1;
            onto_band(ctx, ch.kind, en, t + d)?;
            e.copy_from_slice(en);
            w.copy_from_slice(wn);
            t += d;
            halvings = 0;
            d = end - t;
        } else {
            d *= 0.5;
            halvings += 1;
            stats.rejections += 1;
        }
    }
    Ok(())
}

/// Whether `e` is within a hundred bands of the barrier.
fn near_band(ctx: &Ctx<'_>, kind: Kind, e: &[Real], t: Real) -> Result<bool, BlfError> {
    Ok(match ctx.radius(kind, e, t)? {
        None => false,
        Some((r, _, _)) => {
            let rho2 = norm2(e) / (r * r);
            match kind {
                Kind::Within { .. } => rho2 > 1.0 - 100.0 * BAND,
                Kind::Outside { .. } => rho2 < 1.0 + 100.0 * BAND,
            }
        }
    })
}

/// Moves `e` radially onto the band (`ρ² = 1 ∓ 2 BAND`), keeping its direction and, for a
/// scalar channel, its side.
fn onto_band(ctx: &Ctx<'_>, kind: Kind, e: &mut [Real], t: Real) -> Result<(), BlfError> {
    if let Some((r, _, _)) = ctx.radius(kind, e, t)? {
        let n = norm2(e).sqrt();
        let target = match kind {
            Kind::Within { .. } => r * (1.0 - 2.0 * BAND).sqrt(),
            Kind::Outside { .. } => r * (1.0 + 2.0 * BAND).sqrt(),
        };
        if n > 0.0 {
            e.iter_mut().for_each(|v| *v *= target / n);
        }
    }
    Ok(())
}

/// `|ρ| |∂B/∂ρ|`, the factor by which B amplifies a relative rounding of `e`.
fn barrier_gradient(ctx: &Ctx<'_>, kind: Kind, e: &[Real], t: Real) -> Result<Real, BlfError> {
    Ok(match ctx.radius(kind, e, t)? {
        None => 0.0,
        Some((r, _, _)) => {
            let rho2 = norm2(e) / (r * r);
            match kind {
                Kind::Within { .. } => rho2 / (1.0 - rho2).max(BAND),
                Kind::Outside { .. } => 1.0 / (rho2 - 1.0).max(BAND),
            }
        }
    })
}

/// Rolls out `dmp` under `constraint` with referring path `reference`: wherever the reference
/// says it is active, the BLF term replaces the nominal acceleration (eqs. 12–14); elsewhere
/// the plain DMP runs. Samples at the plan's fixed `dt`.
///
/// # Errors
/// Bad gains or plan, a reference of the wrong dimension or non-finite, a margin of the wrong
/// sign, or an error outside its margin when the constraint becomes active.
pub fn constrained_rollout(
    dmp: &Dmp,
    plan: &Rollout,
    constraint: &Constraint,
    reference: &mut dyn Reference,
    gains: &BlfGains,
    ws: &mut BlfWorkspace,
) -> Result<ConstrainedTrajectory, BlfError> {
    let mut out = ConstrainedTrajectory::default();
    constrained_rollout_into(dmp, plan, constraint, reference, gains, ws, &mut out)?;
    Ok(out)
}

/// As [`constrained_rollout`], into `out`, reusing its buffers: no allocation once they (and
/// `ws`) have grown to the rollout's size.
///
/// Kept whole on purpose: it is the integrator's state machine — per sample,
/// the nominal DMP step, the constraint's activation and release, and the Lyapunov-checked
/// sub-steps that halve on a rise of `V` — and those phases share a dozen mutable locals of
/// the hot loop; splitting them would thread that state through helper signatures. Tested by
/// the 10,000-case property test in `tests/blf.rs`.
///
/// # Errors
/// As [`constrained_rollout`].
pub fn constrained_rollout_into(
    dmp: &Dmp,
    plan: &Rollout,
    constraint: &Constraint,
    reference: &mut dyn Reference,
    gains: &BlfGains,
    ws: &mut BlfWorkspace,
    out: &mut ConstrainedTrajectory,
) -> Result<(), BlfError> {
    gains.validate()?;
    plan.validate(dmp.dim)?;
    if reference.dim() != dmp.dim {
        return Err(BlfError::Dimension {
            expected: dmp.dim,
            got: reference.dim(),
        });
    }
    let dim = dmp.dim;
    let tau = plan.tau;
    let vector = constraint.form == Form::Vector
        && matches!(
            constraint.condition,
            Condition::StayWithin(_) | Condition::StayOutside(_)
        );
    let ctx = Ctx {
        cond: &constraint.condition,
        vector,
        a: gains.k_z / gains.d_z,
        b: 1.0 / (tau * gains.d_z),
        kappa: 1.0 / (gains.d_z * gains.k_z),
        g1: 1.0 / tau,
        g: *gains,
    };
    let steps = plan.steps();
    out.trajectory.dim = dim;
    out.trajectory.times.clear();
    out.trajectory.positions.clear();
    out.trajectory.velocities.clear();
    out.trajectory.accelerations.clear();
    out.constrained.clear();
    out.deviation.clear();
    out.reference.clear();
    out.margin.clear();
    out.violations = 0;
    out.stats = IntegratorStats::default();
    let m = StepMatrices::new(&dmp.settings, tau, plan.dt);
    let mut state = DmpState::new(dmp, plan);
    let mut active = false;
    let settings = dmp.settings;
    // Activity of the sample already taken for the coming time (at the end of an active step).
    let mut pending: Option<bool> = None;
    for k in 0..=steps {
        let t = state.t;
        let now_active = match pending.take() {
            Some(a) => a,
            None => {
                let a = reference.sample(t, &state, &mut ws.sample);
                check_sample(&ws.sample, t)?;
                a
            }
        };
        if now_active && !active {
            for q in 0..dim {
                ws.e[q] = ws.sample.pos[q] - state.x[q];
            }
            activate(&ctx, constraint, &ws.e, t, &mut ws.channels)?;
            // w = z2 = d_z (α2 − v), α2 = τ (ẋ^c − drift(e)).
            for ch in &ws.channels {
                let r = ch.start..ch.start + ch.len;
                let rad = ctx.radius(ch.kind, &ws.e[r.clone()], t)?;
                ctx.drift(ch.kind, &ws.e[r.clone()], rad, &mut ws.drift[r.clone()]);
                for q in r {
                    ws.w[q] = gains.d_z * (tau * (ws.sample.vel[q] - ws.drift[q]) - state.v[q]);
                }
            }
        }
        active = now_active;
        // Record the sample.
        let range = dmp.basis.normalised(state.s, &mut ws.dmp.psi);
        dmp.forcing(
            state.s,
            &ws.dmp.psi,
            range,
            &plan.start,
            &plan.goal,
            &mut ws.dmp.f,
        );
        out.trajectory.times.push(t);
        out.reference.extend_from_slice(&ws.sample.pos);
        if active {
            let (mut dev2, mut devmax, mut margin, mut worst_ratio) = (0.0, 0.0_f64, Real::INFINITY, 0.0_f64);
            for ch in &ws.channels {
                let r = ch.start..ch.start + ch.len;
                let ec = &ws.e[r.clone()];
                let rad = ctx.radius(ch.kind, ec, t)?;
                ctx.drift(ch.kind, ec, rad, &mut ws.drift[r.clone()]);
                let c = ctx.decay(ch.kind, ec, rad);
                // ė = drift + b w; d(drift)/dt for α̇2.
                let n2 = norm2(ec);
                let e_dot_e: Real = r.clone().map(|q| ws.e[q] * (ws.drift[q] + ctx.b * ws.w[q])).sum();
                let (rr, rd, rdd) = rad.unwrap_or((1.0, 0.0, 0.0));
                let scale_rate = rdd / rr - (rd / rr) * (rd / rr);
                for q in r.clone() {
                    let ed = ws.drift[q] + ctx.b * ws.w[q];
                    ws.ddrift[q] = match (ch.kind, rad) {
                        (Kind::Within { .. }, None) => -ctx.a * ed,
                        (Kind::Within { .. }, Some(_)) => (-ctx.a + rd / rr) * ed + scale_rate * ws.e[q],
                        (Kind::Outside { .. }, _) => {
                            ctx.kappa * (ed / n2 - 2.0 * ws.e[q] * e_dot_e / (n2 * n2))
                                + rd / rr * ed
                                + scale_rate * ws.e[q]
                        }
                    };
                }
                let n = n2.sqrt();
                dev2 += n2;
                devmax = devmax.max(n);
                if let Some((rr, _, _)) = rad {
                    margin = margin.min(rr);
                    let ratio = match ch.kind {
                        Kind::Within { .. } => n / rr,
                        Kind::Outside { .. } => rr / n,
                    };
                    worst_ratio = worst_ratio.max(ratio);
                }
                // x = x^c − e, v = α2 − w/d_z, ẍ = ẍ^c − d(drift)/dt + b c w.
                for q in r {
                    let x = ws.sample.pos[q] - ws.e[q];
                    let v = tau * (ws.sample.vel[q] - ws.drift[q]) - ws.w[q] / gains.d_z;
                    state.x[q] = x;
                    state.v[q] = v;
                    out.trajectory.positions.push(x);
                    out.trajectory.velocities.push(v / tau);
                    out.trajectory
                        .accelerations
                        .push(ws.sample.acc[q] - ws.ddrift[q] + ctx.b * c * ws.w[q]);
                }
            }
            out.constrained.push(true);
            out.deviation.push(if vector { dev2.sqrt() } else { devmax });
            out.margin.push(if margin.is_finite() { margin } else { 0.0 });
            if worst_ratio >= 1.0 {
                out.violations += 1;
            }
        } else {
            for q in 0..dim {
                let (x, v) = (state.x[q], state.v[q]);
                let vdot =
                    (settings.alpha_z * (settings.beta_z * (plan.goal[q] - x) - v) + ws.dmp.f[q]) / tau;
                out.trajectory.positions.push(x);
                out.trajectory.velocities.push(v / tau);
                out.trajectory.accelerations.push(vdot / tau);
            }
            out.constrained.push(false);
            out.deviation.push(0.0);
            out.margin.push(0.0);
        }
        if k == steps {
            break;
        }
        if active {
            for i in 0..ws.channels.len() {
                let ch = ws.channels[i];
                let r = ch.start..ch.start + ch.len;
                advance_channel(
                    &ctx,
                    ch,
                    &mut ws.e[r.clone()],
                    &mut ws.w[r.clone()],
                    &mut ws.en[r.clone()],
                    &mut ws.wn[r],
                    t,
                    plan.dt,
                    &mut out.stats,
                )?;
            }
            // The reference at the next sample, asked with the state at this one (consistent:
            // (x, v) were rebuilt above), then (x, v) are rebuilt from (e, w) there; if the
            // constraint ends there, the nominal DMP continues from that state.
            let t1 = t + plan.dt;
            let still = reference.sample(t1, &state, &mut ws.sample);
            check_sample(&ws.sample, t1)?;
            state.s *= (-settings.gamma * plan.dt / tau).exp();
            state.t = t1;
            pending = Some(still);
            if !still {
                for ch in &ws.channels {
                    let r = ch.start..ch.start + ch.len;
                    let rad = ctx.radius(ch.kind, &ws.e[r.clone()], t1)?;
                    ctx.drift(ch.kind, &ws.e[r.clone()], rad, &mut ws.drift[r.clone()]);
                    for q in r {
                        state.x[q] = ws.sample.pos[q] - ws.e[q];
                        state.v[q] = tau * (ws.sample.vel[q] - ws.drift[q]) - ws.w[q] / gains.d_z;
                    }
                }
                active = false;
            }
        } else {
            let s1 = state.s * (-settings.gamma * plan.dt / tau).exp();
            let range = dmp.basis.normalised(s1, &mut ws.dmp.psi);
            dmp.forcing(
                s1,
                &ws.dmp.psi,
                range,
                &plan.start,
                &plan.goal,
                &mut ws.dmp.f_next,
            );
            m.advance(&mut state, &plan.goal, &ws.dmp.f, &ws.dmp.f_next, None);
        }
    }
    Ok(())
}

/// The additional acceleration Δu of eq. (12) at one DMP state, for a vector-form
/// [`Condition::StayWithin`] or [`Condition::StayOutside`] with margin `(h, ḣ, ḧ)`: what to pass
/// as coupling to [`Dmp::step`] to integrate eq. (14) directly. Written straight from the
/// formulas, with `ė = ẋ^c − v/τ` from the state, independently of the error-space integrator
/// (the tests compare the two).
#[allow(clippy::too_many_arguments)]
pub fn delta_u(
    dmp: &Dmp,
    state: &DmpState,
    reference: &RefSample,
    outside: bool,
    margin: (Real, Real, Real),
    gains: &BlfGains,
    f: &[Real],
    out: &mut [Real],
) {
    let tau = state.tau;
    let (h, hd, hdd) = margin;
    let (kz, dz) = (gains.k_z, gains.d_z);
    let g1 = 1.0 / tau;
    let dim = dmp.dim;
    let e: Vec<Real> = (0..dim).map(|q| reference.pos[q] - state.x[q]).collect();
    let edot: Vec<Real> = (0..dim).map(|q| reference.vel[q] - state.v[q] / tau).collect();
    let n2 = norm2(&e);
    let z1n2 = kz * kz * n2;
    let hz2 = kz * kz * h * h;
    let ee: Real = e.iter().zip(&edot).map(|(a, b)| a * b).sum();
    let k_n = if outside {
        gains.k_2 / dz + kz * g1 * g1 * hz2 / (4.0 * dz * dz * (z1n2 - hz2))
    } else {
        gains.k_2 / dz + kz * g1 * g1 / (4.0 * dz * dz * (hz2 - z1n2))
    };
    let s = &dmp.settings;
    for q in 0..dim {
        let z1 = kz * e[q];
        let z1dot = kz * edot[q];
        // α2 = τ(ẋ^c + z1/d_z − (ḣ/h) e) (within) or τ(ẋ^c − z1/(d_z ‖z1‖²) − (ḣ/h) e) (outside).
        let (alpha2, alpha2_dot) = if outside {
            let term = z1 / (dz * z1n2);
            let term_dot = (z1dot / z1n2 - 2.0 * z1 * (kz * kz * ee) / (z1n2 * z1n2)) / dz;
            (
                tau * (reference.vel[q] - term - hd / h * e[q]),
                tau * (reference.acc[q] - term_dot - hd / h * edot[q] - (hdd / h - hd * hd / (h * h)) * e[q]),
            )
        } else {
            (
                tau * (reference.vel[q] + z1 / dz - hd / h * e[q]),
                tau * (reference.acc[q] + z1dot / dz
                    - hd / h * edot[q]
                    - (hdd / h - hd * hd / (h * h)) * e[q]),
            )
        };
        let z2 = dz * (alpha2 - state.v[q]);
        let nominal = (s.alpha_z * (s.beta_z * (state.goal[q] - state.x[q]) - state.v[q]) + f[q]) / tau;
        out[q] = alpha2_dot + k_n * z2 - nominal;
    }
}
