//! The per-step QP for both arms, solved in closed form when no inequality binds and by
//! Clarabel otherwise.
//!
//! Variables: the joint increments `δq` of both arms. A step solves
//!
//! ```text
//! min ½ δqᵀ H δq + gᵀ δq    s.t.  A δq = b,   C δq ≤ d,   lo ≤ δq ≤ hi
//! ```
//!
//! ([`StepQp`]); [`DualArmProblem`] builds it for the dual-arm problem (tasks, limits, the relative
//! pose of the two tips, the arm–arm distance), [`Tracker`] runs the steps of a path one by one
//! and [`track`] runs it over a whole path towards [`ArmTarget`]s.
//!
//! Fast path ([`StepSolver`]): the equality-constrained least-squares problem is solved in
//! closed form — a Cholesky factor of `H` and the Schur complement `A H⁻¹ Aᵀ` of the KKT system
//! `[H Aᵀ; A 0] [x; ν] = [−g; b]`. If that solution satisfies the inequalities and the bounds
//! it *is* the QP's optimum (the KKT conditions hold with zero multipliers on them). Otherwise
//! the problem goes to Clarabel, whose solver is built once and then only has its data
//! overwritten (`update_data`: same sparsity pattern, presolve and zero-dropping off) — unless
//! the equality rows provably cannot be met within the bounds ([`StepQp::equalities_beyond_bounds`],
//! a Farkas certificate), which is infeasible without asking it. The fast path allocates
//! nothing; the workspaces are sized once.

mod qp;
mod step;
mod target;
mod track;

pub use qp::{FailReason, StepPath, StepQp, StepSolver, StepStatus};
pub use step::{DualArmProblem, StepInput, StepSettings};
pub use target::{Align, ArmTarget};
#[cfg(test)]
pub(crate) use track::test_hooks as track_test_hooks;
pub use track::{
    approach_width, seeds, track, track_until, track_while, Start, StepClock, StepRecord, TrackError,
    TrackSettings, Tracked, Tracker,
};
