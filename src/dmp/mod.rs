//! Dynamic Movement Primitives (paper eqs. 1–4): canonical system, Gaussian basis, forcing
//! term, learning by locally weighted regression from one or many demonstrations, and rollout.
//!
//! The transformation system, for every dimension at once with one shared phase:
//!
//! ```text
//! τ v̇ = α_z (β_z (g − x) − v) + f(s) + τ·c,    τ ẋ = v,    τ ṡ = −γ s,
//! f(s) = Σ w_i ψ_i(s) s / Σ ψ_i(s)              (× (g − x0) with `scale_forcing`)
//! ```
//!
//! where `c` is an optional coupling acceleration (the BLF term Δu of [`crate::blf`] enters
//! here). `v = τ ẋ`, so trajectories report `ẋ = v/τ` and `ẍ = v̇/τ`.
//!
//! **The phase at the end.** With the demonstration's duration `T` as `τ` (the default), the
//! phase at the end of the demonstration is `s(T) = exp(−γ)`: the paper's `γ = 0.7` leaves
//! `s(T) ≈ 0.50`, so the forcing term has *not* vanished when the demonstration ends; it fades
//! only afterwards (to 1 % of its scale at `t ≈ 6.6 T`). The reproduction still ends at the
//! goal, because the learned forcing term is near zero where the demonstration is at rest, but
//! a user who wants `f` gone by `T` picks `γ` from the duration with
//! [`DmpSettings::with_final_phase`] (`γ = −ln s_end`, e.g. 4.6 for `s_end = 0.01`).
//! [`Dmp::final_phase`] reports `exp(−γ)` for a learned DMP.
//!
//! **Derivatives of a demonstration.** Velocities and accelerations come from positions by
//! three-point Lagrange differences on the (possibly non-uniform) time stamps: central in the
//! interior, second-order one-sided at both ends (so the ends are as accurate as the
//! interior); accelerations are the same operator applied to the velocities.
//!
//! **Integration.** Each step is the exact solution of the linear spring–damper over `dt`
//! with the forcing term varying linearly between its values at the step's ends (the phase,
//! hence the forcing term, is known there) and the coupling held (first-order hold). It is
//! stable for any `dt`, exact for the linear part and second-order accurate in the forcing
//! term.
//!
//! ```
//! use bimanual::dmp::{Demo, Dmp, DmpSettings};
//!
//! // A 1-D reach from 0 to 1 over 1 s, learned and reproduced.
//! let times: Vec<f64> = (0..=100).map(|k| k as f64 * 0.01).collect();
//! let positions: Vec<f64> = times.iter().map(|t| t * t * (3.0 - 2.0 * t)).collect();
//! let demo = Demo { times: &times, positions: &positions, weights: None };
//! let dmp = Dmp::learn(&[demo], 1, DmpSettings::default())?;
//! let out = dmp.rollout(&dmp.plan(0.01))?;
//! // The reproduction follows the demonstration to within a few millimetres per metre.
//! let worst = (0..out.len()).map(|k| (out.position(k)[0] - positions[k]).abs()).fold(0.0, f64::max);
//! assert!(worst < 5e-3, "{worst}");
//! # Ok::<(), bimanual::dmp::DmpError>(())
//! ```

mod basis;
mod fastexp;
mod integrate;
mod learn;

use serde::{Deserialize, Serialize};

pub use basis::{ActivationTable, Basis};
pub use integrate::StepMatrices;

use crate::Real;

/// The most basis functions a DMP may have (the paper's and the usual counts are 10–100; a
/// skill file's `n_basis` must not size an allocation of gigabytes).
pub const MAX_BASIS: usize = 10_000;

/// The most samples a rollout may have (duration / dt): an hour at about 1.2 kHz.
pub const MAX_ROLLOUT_STEPS: usize = 1 << 22;

/// Why a DMP could not be learned or rolled out.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DmpError {
    /// No demonstration, or a demonstration with fewer than 3 samples. Give at least one
    /// demonstration of 3 samples or more.
    #[error("demonstration {demo} has {samples} samples; at least 3 are needed")]
    TooShort {
        /// Index of the demonstration.
        demo: usize,
        /// Its number of samples.
        samples: usize,
    },
    /// No demonstration at all.
    #[error("no demonstration given")]
    NoDemonstration,
    /// Arrays whose lengths do not agree (positions not `samples × dim`, a start or goal of the
    /// wrong dimension, ...).
    #[error("dimension mismatch in {what}: expected {expected}, got {got}")]
    Dimension {
        /// What was being checked.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Given length.
        got: usize,
    },
    /// A NaN or infinite value in a demonstration.
    #[error("demonstration {demo} has a non-finite value at sample {sample}")]
    NonFinite {
        /// Index of the demonstration.
        demo: usize,
        /// Index of the sample.
        sample: usize,
    },
    /// Time stamps that do not increase strictly.
    #[error("demonstration {demo}: time stamps must increase strictly (sample {sample})")]
    Time {
        /// Index of the demonstration.
        demo: usize,
        /// Index of the offending sample.
        sample: usize,
    },
    /// A setting out of its range (negative gain, zero basis, NaN, ...).
    #[error("invalid DMP setting {name} = {value}: {why}")]
    Setting {
        /// The setting.
        name: &'static str,
        /// Its value.
        value: Real,
        /// The rule it breaks.
        why: &'static str,
    },
    /// `scale_forcing` is on but a demonstration's goal equals its start in some dimension,
    /// so the forcing term cannot be normalised. Turn scaling off.
    #[error("scale_forcing: demonstration {demo} has g − x0 ≈ 0 in dimension {dim}; turn scaling off")]
    DegenerateScaling {
        /// Index of the demonstration.
        demo: usize,
        /// The dimension.
        dim: usize,
    },
}

/// DMP parameters. `Default` is the paper's experiments: `α_z = 25`, `β_z = α_z/4`, `γ = 0.7`,
/// 50 basis functions, forcing term not scaled by `(g − x0)`.
///
/// Scaling is off by default because human arm joints often end where they started in some
/// coordinate (a shoulder barely moves), where `(g − x0) ≈ 0` would erase or blow up the learned
/// shape; the paper's eq. (1) has no scaling either.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DmpSettings {
    /// `α_z`.
    pub alpha_z: Real,
    /// `β_z` (critically damped at `α_z/4`).
    pub beta_z: Real,
    /// Canonical decay `γ`.
    pub gamma: Real,
    /// Number of Gaussian basis functions.
    pub n_basis: usize,
    /// Scale the forcing term by `(g − x0)` per dimension (spatial generalisation).
    pub scale_forcing: bool,
}

impl Default for DmpSettings {
    fn default() -> Self {
        Self {
            alpha_z: 25.0,
            beta_z: 25.0 / 4.0,
            gamma: 0.7,
            n_basis: 50,
            scale_forcing: false,
        }
    }
}

impl DmpSettings {
    /// Chooses `γ` so that the phase is `s_end` at the end of the demonstration (with `τ = T`):
    /// `γ = −ln s_end`.
    pub fn with_final_phase(mut self, s_end: Real) -> Self {
        self.gamma = -s_end.ln();
        self
    }

    /// Rejects non-positive or non-finite gains and fewer than 2 basis functions.
    ///
    /// # Errors
    /// [`DmpError::Setting`].
    pub fn validate(&self) -> Result<(), DmpError> {
        for (name, value) in [
            ("alpha_z", self.alpha_z),
            ("beta_z", self.beta_z),
            ("gamma", self.gamma),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(DmpError::Setting {
                    name,
                    value,
                    why: "must be positive and finite",
                });
            }
        }
        if !(2..=MAX_BASIS).contains(&self.n_basis) {
            return Err(DmpError::Setting {
                name: "n_basis",
                value: self.n_basis as Real,
                why: "at least 2 and at most 10,000 basis functions",
            });
        }
        Ok(())
    }
}

/// One demonstration: time stamps, positions (`samples × dim`, row-major) and optional
/// per-sample confidence weights (for instance lower for inferred Kinect joints).
#[derive(Debug, Clone, Copy)]
pub struct Demo<'a> {
    /// Time stamps (s), strictly increasing.
    pub times: &'a [Real],
    /// Positions, row-major `samples × dim`.
    pub positions: &'a [Real],
    /// Confidence weights per sample, in (0, 1]; `None` = all 1.
    pub weights: Option<&'a [Real]>,
}

/// A sampled trajectory: `samples × dim` positions, velocities and accelerations, row-major.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// Values per sample.
    pub dim: usize,
    /// Time stamps (s).
    pub times: Vec<Real>,
    /// Positions, `samples × dim`.
    pub positions: Vec<Real>,
    /// Velocities `ẋ`.
    pub velocities: Vec<Real>,
    /// Accelerations `ẍ`.
    pub accelerations: Vec<Real>,
}

impl Trajectory {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.times.len()
    }

    /// Whether it has no sample.
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }

    /// Position of sample `k`.
    pub fn position(&self, k: usize) -> &[Real] {
        &self.positions[k * self.dim..(k + 1) * self.dim]
    }

    /// Velocity of sample `k`.
    pub fn velocity(&self, k: usize) -> &[Real] {
        &self.velocities[k * self.dim..(k + 1) * self.dim]
    }

    /// Acceleration of sample `k`.
    pub fn acceleration(&self, k: usize) -> &[Real] {
        &self.accelerations[k * self.dim..(k + 1) * self.dim]
    }
}

/// A learned DMP.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Dmp {
    /// Settings it was learned with.
    pub settings: DmpSettings,
    /// The basis.
    pub basis: Basis,
    /// Values per sample.
    pub dim: usize,
    /// Weights, `n_basis × dim` row-major.
    pub weights: Vec<Real>,
    /// Mean duration of the demonstrations (the default `τ`).
    pub tau: Real,
    /// Mean start of the demonstrations.
    pub start: Vec<Real>,
    /// Mean goal of the demonstrations.
    pub goal: Vec<Real>,
}

fn check_demo(i: usize, d: &Demo<'_>, dim: usize) -> Result<usize, DmpError> {
    let n = d.times.len();
    if n < 3 {
        return Err(DmpError::TooShort { demo: i, samples: n });
    }
    if d.positions.len() != n * dim {
        return Err(DmpError::Dimension {
            what: "positions (samples × dim)",
            expected: n * dim,
            got: d.positions.len(),
        });
    }
    if let Some(w) = d.weights {
        if w.len() != n {
            return Err(DmpError::Dimension {
                what: "weights",
                expected: n,
                got: w.len(),
            });
        }
        if let Some(k) = w.iter().position(|v| !(v.is_finite() && *v >= 0.0)) {
            return Err(DmpError::NonFinite { demo: i, sample: k });
        }
    }
    // One pass without early exit or branch, which vectorises: `x · 0` is NaN for an infinite
    // or NaN `x` and ±0 otherwise, and a NaN stays in its lane's sum. The sample only where it
    // fails.
    let finite = |v: &[Real]| {
        let (chunks, tail) = v.as_chunks::<4>();
        let mut lanes = [0.0; 4];
        for c in chunks {
            for l in 0..4 {
                lanes[l] += c[l] * 0.0;
            }
        }
        let sum = tail.iter().fold(lanes.iter().sum::<Real>(), |s, x| s + x * 0.0);
        sum == 0.0
    };
    if !(finite(d.times) && finite(d.positions)) {
        let k = (0..n)
            .find(|&k| !d.times[k].is_finite() || !finite(&d.positions[k * dim..(k + 1) * dim]))
            .unwrap_or(0);
        return Err(DmpError::NonFinite { demo: i, sample: k });
    }
    if let Some(k) = (1..n).find(|&k| d.times[k] <= d.times[k - 1]) {
        return Err(DmpError::Time { demo: i, sample: k });
    }
    Ok(n)
}

impl Dmp {
    /// Learns a DMP of dimension `dim` from demonstrations (eqs. 3–4: the target forcing term
    /// `f_tar = τ v̇ − α_z(β_z(g − x) − v)` over every sample of every demonstration, each
    /// with its own `τ` = duration, start and goal), by locally weighted regression:
    /// `w_i = Σ c_k φ_i(s_k) ξ_k f_k / Σ c_k φ_i(s_k) ξ_k²` with `ξ = s` (× (g − x0) when scaled)
    /// and `c_k` the sample confidences.
    ///
    /// # Errors
    /// Bad settings, no or too short demonstrations, mismatched lengths, NaN, time not
    /// increasing.
    pub fn learn(demos: &[Demo<'_>], dim: usize, settings: DmpSettings) -> Result<Self, DmpError> {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU has just been checked to support AVX2.
                return unsafe { Self::learn_avx2(demos, dim, settings) };
            }
        }
        Self::learn_body(demos, dim, settings)
    }

    /// [`Self::learn`] compiled for AVX2: the loops over the samples of a dimension (its
    /// differences, its target terms) run four lanes at a time, without fused multiply-adds, so
    /// with the same bits as without; the banded product has its own kernel (`learn::banded`).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn learn_avx2(demos: &[Demo<'_>], dim: usize, settings: DmpSettings) -> Result<Self, DmpError> {
        Self::learn_body(demos, dim, settings)
    }

    #[inline(always)]
    fn learn_body(demos: &[Demo<'_>], dim: usize, settings: DmpSettings) -> Result<Self, DmpError> {
        settings.validate()?;
        if demos.is_empty() {
            return Err(DmpError::NoDemonstration);
        }
        let basis = Basis::new(settings.n_basis, settings.gamma);
        let nb = basis.len();
        let learn::Sums {
            num,
            den,
            den_scaled,
            tau_sum,
            mut start,
            mut goal,
        } = learn::sums(demos, dim, &settings, &basis)?;
        let m = demos.len() as Real;
        start.iter_mut().for_each(|v| *v /= m);
        goal.iter_mut().for_each(|v| *v /= m);
        // A basis that no sample reaches gets weight 0 (it then never acts either, bar
        // extrapolation far outside the demonstrated phase range).
        let mut weights = vec![0.0; nb * dim];
        // Branch-free, so that the divisions vectorise.
        let ratio = |n: Real, d: Real| if d > 1e-300 { n / d } else { 0.0 };
        if settings.scale_forcing {
            for ((w, &n), &d) in weights.iter_mut().zip(&num).zip(&den_scaled) {
                *w = ratio(n, d);
            }
        } else {
            for ((row, nums), &d) in weights.chunks_exact_mut(dim).zip(num.chunks_exact(dim)).zip(&den) {
                for (w, &n) in row.iter_mut().zip(nums) {
                    *w = ratio(n, d);
                }
            }
        }
        Ok(Self {
            settings,
            basis,
            dim,
            weights,
            tau: tau_sum / m,
            start,
            goal,
        })
    }

    /// Phase at `t = τ`: `exp(−γ)`; how much of the forcing term is left when the
    /// demonstration ends.
    pub fn final_phase(&self) -> Real {
        (-self.settings.gamma).exp()
    }

    /// Forcing term at phase `s` with normalised activations `psi` (from
    /// [`Basis::normalised`]), for start `x0` and goal `g`, into `out`.
    pub fn forcing(
        &self,
        s: Real,
        psi: &[Real],
        range: (usize, usize),
        x0: &[Real],
        g: &[Real],
        out: &mut [Real],
    ) {
        out.iter_mut().for_each(|v| *v = 0.0);
        for i in range.0..range.1 {
            let p = psi[i] * s;
            let w = &self.weights[i * self.dim..(i + 1) * self.dim];
            for q in 0..self.dim {
                out[q] += w[q] * p;
            }
        }
        if self.settings.scale_forcing {
            for q in 0..self.dim {
                out[q] *= g[q] - x0[q];
            }
        }
    }

    /// Forcing term at phase `s` from row `k` of an activation table (normalised).
    pub fn forcing_from(
        &self,
        table: &ActivationTable,
        k: usize,
        s: Real,
        x0: &[Real],
        g: &[Real],
        out: &mut [Real],
    ) {
        out.iter_mut().for_each(|v| *v = 0.0);
        let (lo, psi) = table.get(k);
        for (j, &p) in psi.iter().enumerate() {
            let p = p * s;
            let w = &self.weights[(lo + j) * self.dim..(lo + j + 1) * self.dim];
            for q in 0..self.dim {
                out[q] += w[q] * p;
            }
        }
        if self.settings.scale_forcing {
            for q in 0..self.dim {
                out[q] *= g[q] - x0[q];
            }
        }
    }

    /// A rollout plan with this DMP's defaults: its mean start and goal, `τ`, `dt`, lasting `τ`.
    pub fn plan(&self, dt: Real) -> Rollout {
        Rollout {
            start: self.start.clone(),
            goal: self.goal.clone(),
            tau: self.tau,
            dt,
            duration: self.tau,
        }
    }

    /// Rolls out a whole trajectory at fixed `dt`, allocating the result.
    ///
    /// # Errors
    /// A plan of the wrong dimension or with non-positive `τ`, `dt` or duration.
    pub fn rollout(&self, plan: &Rollout) -> Result<Trajectory, DmpError> {
        let mut ws = RolloutWorkspace::new(self);
        let mut out = Trajectory::default();
        self.rollout_into(plan, &mut ws, &mut out)?;
        Ok(out)
    }

    /// Rolls out into `out`, reusing `ws` and `out`'s buffers (no allocation once they have
    /// grown to the rollout's size).
    ///
    /// # Errors
    /// As [`Self::rollout`].
    pub fn rollout_into(
        &self,
        plan: &Rollout,
        ws: &mut RolloutWorkspace,
        out: &mut Trajectory,
    ) -> Result<(), DmpError> {
        plan.validate(self.dim)?;
        let steps = plan.steps();
        let dim = self.dim;
        out.dim = dim;
        out.times.clear();
        out.positions.clear();
        out.velocities.clear();
        out.accelerations.clear();
        let m = StepMatrices::new(&self.settings, plan.tau, plan.dt);
        let mut state = DmpState::new(self, plan);
        ws.ensure(self);
        let decay = (-self.settings.gamma * plan.dt / plan.tau).exp();
        // The activations along the rollout depend only on the phases: all of them at once.
        ws.phases.clear();
        let mut s = state.s;
        for _ in 0..=steps {
            ws.phases.push(s);
            s *= decay;
        }
        ws.table.fill(&self.basis, &ws.phases, true);
        self.forcing_from(&ws.table, 0, ws.phases[0], &plan.start, &plan.goal, &mut ws.f);
        for k in 0..=steps {
            out.times.push(state.t);
            for q in 0..dim {
                let (x, v) = (state.x[q], state.v[q]);
                let vdot = (self.settings.alpha_z * (self.settings.beta_z * (plan.goal[q] - x) - v)
                    + ws.f[q])
                    / plan.tau;
                out.positions.push(x);
                out.velocities.push(v / plan.tau);
                out.accelerations.push(vdot / plan.tau);
            }
            if k < steps {
                self.forcing_from(
                    &ws.table,
                    k + 1,
                    ws.phases[k + 1],
                    &plan.start,
                    &plan.goal,
                    &mut ws.f_next,
                );
                m.advance(&mut state, &plan.goal, &ws.f, &ws.f_next, None);
                std::mem::swap(&mut ws.f, &mut ws.f_next);
            }
        }
        Ok(())
    }

    /// One step of `dt` from `state`, with an optional coupling acceleration (added to `v̇`).
    /// Builds the step matrices each call; for many steps of one `dt`, keep a
    /// [`StepMatrices`] and call [`StepMatrices::advance`].
    pub fn step(&self, state: &mut DmpState, dt: Real, coupling: Option<&[Real]>, ws: &mut RolloutWorkspace) {
        ws.ensure(self);
        let range = self.basis.normalised(state.s, &mut ws.psi);
        self.forcing(state.s, &ws.psi, range, &state.start, &state.goal, &mut ws.f);
        let s1 = state.s * (-self.settings.gamma * dt / state.tau).exp();
        let range = self.basis.normalised(s1, &mut ws.psi);
        self.forcing(s1, &ws.psi, range, &state.start, &state.goal, &mut ws.f_next);
        let m = StepMatrices::new(&self.settings, state.tau, dt);
        let goal = std::mem::take(&mut state.goal);
        m.advance(state, &goal, &ws.f, &ws.f_next, coupling);
        state.goal = goal;
    }
}

/// Start, goal, `τ`, step and duration of a rollout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rollout {
    /// Start position.
    pub start: Vec<Real>,
    /// The goal `g` (one value per dimension).
    pub goal: Vec<Real>,
    /// Temporal scaling `τ` (s).
    pub tau: Real,
    /// Time step (s).
    pub dt: Real,
    /// Duration (s); the rollout has `round(duration/dt) + 1` samples.
    pub duration: Real,
}

impl Rollout {
    /// Number of steps.
    pub fn steps(&self) -> usize {
        // (At most MAX_ROLLOUT_STEPS once validated.)
        (self.duration / self.dt).round() as usize
    }

    /// Checks dimensions and positivity.
    ///
    /// # Errors
    /// [`DmpError::Dimension`] or [`DmpError::Setting`].
    pub fn validate(&self, dim: usize) -> Result<(), DmpError> {
        for (what, v) in [("start", &self.start), ("goal", &self.goal)] {
            if v.len() != dim {
                return Err(DmpError::Dimension {
                    what,
                    expected: dim,
                    got: v.len(),
                });
            }
            if v.iter().any(|x| !x.is_finite()) {
                return Err(DmpError::Setting {
                    name: what,
                    value: Real::NAN,
                    why: "must be finite",
                });
            }
        }
        for (name, value) in [("tau", self.tau), ("dt", self.dt), ("duration", self.duration)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(DmpError::Setting {
                    name,
                    value,
                    why: "must be positive and finite",
                });
            }
        }
        // The rollout holds every sample in memory: a duration of 1e200 s (a damaged skill
        // file) must be an error, not an allocation that fails.
        if self.duration / self.dt > MAX_ROLLOUT_STEPS as Real {
            return Err(DmpError::Setting {
                name: "duration",
                value: self.duration,
                why: "gives more than 4,194,304 samples at dt (duration / dt)",
            });
        }
        Ok(())
    }
}

/// The state of a DMP being integrated: time, phase, `x` and `v = τ ẋ`, with its start, goal
/// and `τ`.
#[derive(Debug, Clone, PartialEq)]
pub struct DmpState {
    /// Time since the start (s).
    pub t: Real,
    /// The phase `s`.
    pub s: Real,
    /// The position `x`.
    pub x: Vec<Real>,
    /// Scaled velocity `v = τ ẋ`.
    pub v: Vec<Real>,
    /// Start (for the forcing term's scaling).
    pub start: Vec<Real>,
    /// The goal `g` the state moves to.
    pub goal: Vec<Real>,
    /// Temporal scaling.
    pub tau: Real,
}

impl DmpState {
    /// At rest at the plan's start, phase 1.
    pub fn new(dmp: &Dmp, plan: &Rollout) -> Self {
        Self {
            t: 0.0,
            s: 1.0,
            x: plan.start.clone(),
            v: vec![0.0; dmp.dim],
            start: plan.start.clone(),
            goal: plan.goal.clone(),
            tau: plan.tau,
        }
    }
}

/// Scratch buffers of a rollout (activations and forcing term), sized once per DMP.
#[derive(Debug, Clone, Default)]
pub struct RolloutWorkspace {
    /// Normalised activations.
    pub psi: Vec<Real>,
    /// Forcing term.
    pub f: Vec<Real>,
    /// Forcing term at the next sample.
    pub f_next: Vec<Real>,
    /// Phases of the current rollout.
    pub phases: Vec<Real>,
    /// Activations at those phases.
    pub table: ActivationTable,
}

impl RolloutWorkspace {
    /// Sized for `dmp`.
    pub fn new(dmp: &Dmp) -> Self {
        let mut ws = Self::default();
        ws.ensure(dmp);
        ws
    }

    pub(crate) fn ensure(&mut self, dmp: &Dmp) {
        self.psi.resize(dmp.basis.len(), 0.0);
        self.f.resize(dmp.dim, 0.0);
        self.f_next.resize(dmp.dim, 0.0);
    }
}
