//! The barrier-Lyapunov-function (BLF) constrained term of the paper (eqs. 8–17, Table II,
//! Remark 4) for the regular DMP, and a rollout that keeps its guarantee in discrete time.
//!
//! For the regular DMP (`f1 = 0`, `g1 = 1/τ`, `f2 = α_z(β_z(g − x) − v)/τ`, `k = 0`,
//! `β_g = 1/τ`), with `e = x^c − x`, `z1 = k_z e`, `z2 = d_z(α2 − v)`:
//!
//! ```text
//! stay within  ‖e‖ ≤ h:  α2 = τ(ẋ^c + z1/d_z),        k_n = k_2/d_z + k_z g1² / (4 d_z² (h_z² − ‖z1‖²))
//! stay outside ‖e‖ ≥ h:  α2 = τ(ẋ^c − z1/(d_z‖z1‖²)), k_n = k_2/d_z + k_z g1² h_z² / (4 d_z² (‖z1‖² − h_z²))
//! v̇ = α̇2 + k_n z2,   i.e.   Δu = α̇2 + k_n z2 − v̇_nominal                         (eq. 12)
//! ```
//!
//! with `h_z = k_z h`: margins are given in position units and the barrier acts on `z1`.
//! Condition 1 (asymmetric, per coordinate) uses the same two forms on each side of zero: a
//! band `h̲ < e < h̄` (case 1) is "stay within" with the bound of the side `e` is on (eq. 10),
//! and "outside a band" (case 2, eqs. 15–16) is, for the side `e` starts on, "stay outside"
//! when that side excludes zero and a one-sided "stay within" when it contains it. (We apply
//! eq. 16's case analysis side by side instead of its combined `α2`, whose `K1`, `K2` blend
//! reduces to these forms on each side.)
//!
//! **Margins that vary along the path.** With `h(t)`, `α2` gains a term `−τ(ḣ/h) e`. It
//! vanishes for a constant margin (then this is exactly the paper's), and with it the
//! normalised error `ρ = e/h` obeys the same closed loop as the constant-margin case, so the
//! BLF argument of eq. (20) holds for a moving barrier too.
//!
//! **Discrete time.** In error coordinates the closed loop is autonomous,
//! `ė = drift(e) + w/(τ d_z)` and `ẇ = −d_z k_n w` (`w = z2`), and the DMP state follows from
//! `(e, w)` and the referring path: `x = x^c − e`, `v = α2 − w/d_z`. The rollout integrates
//! `(e, w)` *exactly over each sub-step with the gains frozen* (the linear solution for "stay
//! within", the exact radial flow plus the linear `w` response for "stay outside") and accepts
//! a sub-step only if the new error is strictly inside the margin and the Lyapunov function
//! `V = B(e/h) + ½ w²` did not grow; otherwise the sub-step is halved. Since `V` is
//! non-increasing in continuous time and `B → ∞` at the barrier, every accepted state is
//! strictly inside the margin whatever output step `dt` the user picks, and nothing can become
//! NaN. An initial error outside the margin is an error ([`BlfError::StartOutsideMargin`]),
//! not a NaN: the BLF is undefined there.

mod referring;
mod rollout;

use serde::{Deserialize, Serialize};

/// The splines the referring paths are built on (re-exported from [`crate::spline`]).
pub use crate::spline::{CubicSpline, SplineEnds, SplineError};
pub use referring::{
    extended_dmp_path, interpolation_path, ConstantReference, PathReference, RefSample, Reference,
};
pub use rollout::{
    constrained_rollout, constrained_rollout_into, delta_u, BlfWorkspace, ConstrainedTrajectory,
    IntegratorStats,
};

use crate::dmp::DmpError;
use crate::Real;

/// The BLF gains. `Default` is the paper's: `k_z = 150`, `d_z = 25`, `k_2 = 10`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct BlfGains {
    /// Position-error gain `k_z`.
    pub k_z: Real,
    /// Velocity-error gain `d_z`.
    pub d_z: Real,
    /// `k_2 > 0`.
    pub k_2: Real,
}

impl Default for BlfGains {
    fn default() -> Self {
        Self {
            k_z: 150.0,
            d_z: 25.0,
            k_2: 10.0,
        }
    }
}

impl BlfGains {
    /// All gains positive and finite.
    ///
    /// # Errors
    /// [`BlfError::Setting`].
    pub fn validate(&self) -> Result<(), BlfError> {
        for (name, value) in [("k_z", self.k_z), ("d_z", self.d_z), ("k_2", self.k_2)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(BlfError::Setting { name, value });
            }
        }
        Ok(())
    }
}

/// A margin in position units, constant or varying with time along the constrained segment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Margin {
    /// The same value everywhere.
    Constant(Real),
    /// `h(t)` as a one-dimensional cubic spline (C², so `ḣ` and `ḧ` exist).
    Profile(CubicSpline),
}

impl Margin {
    /// `(h, ḣ, ḧ)` at `t`.
    pub fn eval(&self, t: Real) -> (Real, Real, Real) {
        match self {
            Margin::Constant(h) => (*h, 0.0, 0.0),
            Margin::Profile(s) => {
                let (mut p, mut v, mut a) = ([0.0], [0.0], [0.0]);
                s.eval(t, &mut p, &mut v, &mut a);
                (p[0], v[0], a[0])
            }
        }
    }
}

/// The constraint classes of the paper (eq. 6).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Condition {
    /// Condition 2, case 2: `‖x^c − x‖ ≤ h` (e.g. eq. 22).
    StayWithin(Margin),
    /// Condition 2, case 1: `‖x^c − x‖ ≥ h` (keep out of a ball around `x^c`).
    StayOutside(Margin),
    /// Condition 1, case 1, per coordinate: `lower < x^c − x < upper`, `lower < 0 < upper`.
    Band {
        /// Lower bound (negative).
        lower: Margin,
        /// Upper bound (positive).
        upper: Margin,
    },
    /// Condition 1, case 2, per coordinate: `x^c − x ≥ upper` or `x^c − x ≤ lower`,
    /// `lower < upper`; the side the error starts on is kept.
    OutsideBand {
        /// Lower bound.
        lower: Margin,
        /// Upper bound.
        upper: Margin,
    },
}

/// Scalar (per coordinate) or vector (on the norm) form.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Form {
    /// One barrier on `‖x^c − x‖` over all dimensions.
    Vector,
    /// One barrier per coordinate.
    PerCoordinate,
}

/// A constraint: its class and form. Condition 1 is per coordinate whatever the form says.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Constraint {
    /// Class and margins.
    pub condition: Condition,
    /// Scalar or vector form.
    pub form: Form,
}

impl Constraint {
    /// `‖x^c − x‖ ≤ h` on the norm: the form of eq. (22) and of the two-loop correction.
    pub fn within(h: Real) -> Self {
        Self {
            condition: Condition::StayWithin(Margin::Constant(h)),
            form: Form::Vector,
        }
    }
}

/// Why a constrained rollout could not be done.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum BlfError {
    /// The error at the start of a constrained segment is outside its margin, where the BLF is
    /// undefined. Start the constrained rollout inside the margin (e.g. on the referring path).
    #[error("at t = {t:.4} s the error {deviation:.6} is outside the margin {margin:.6}: the BLF is undefined there; start the constrained segment inside the margin")]
    StartOutsideMargin {
        /// Time of activation.
        t: Real,
        /// The error there (norm, or the offending coordinate).
        deviation: Real,
        /// The margin there.
        margin: Real,
    },
    /// A margin that is not positive (or bounds in the wrong order) at some time.
    #[error("invalid margin at t = {t:.4} s: {why}")]
    Margin {
        /// The sample's time (s).
        t: Real,
        /// The rule broken.
        why: String,
    },
    /// A gain out of range.
    #[error("invalid BLF gain {name} = {value}: must be positive and finite")]
    Setting {
        /// The gain's name.
        name: &'static str,
        /// The value given.
        value: Real,
    },
    /// The referring path's dimension differs from the DMP's.
    #[error("referring path has dimension {got}, the DMP {expected}")]
    Dimension {
        /// DMP dimension.
        expected: usize,
        /// Path dimension.
        got: usize,
    },
    /// The referring path gave a non-finite value.
    #[error("referring path is not finite at t = {t:.4} s")]
    NonFiniteReference {
        /// The sample's time (s).
        t: Real,
    },
    /// The DMP side failed.
    #[error(transparent)]
    Dmp(#[from] DmpError),
}
