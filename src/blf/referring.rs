//! Referring paths `x^c` (paper III.A): what a constrained rollout tracks within its margin.
//!
//! A [`Reference`] gives `x^c`, `ẋ^c`, `ẍ^c` at a time and says whether the constraint is
//! active there. Builders:
//! - [`interpolation_path`]: a C² cubic spline through the original path's samples outside
//!   the constrained intervals and through the constraint points inside them, so the original
//!   path is kept where there is no constraint (the paper's Fig. 3 b);
//! - [`extended_dmp_path`]: the extended-DMP method (two steps: roll out the interval's DMP,
//!   then move its goal to the start of the next interval), giving a sampled path to splice
//!   between constraint points (Fig. 3 c).

use crate::dmp::{Dmp, DmpError, DmpState, Rollout, Trajectory};
use crate::numeric::differentiate;
use crate::spline::{CubicSpline, SplineEnds, SplineError};
use crate::Real;

/// One sample of a referring path.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RefSample {
    /// `x^c`.
    pub pos: Vec<Real>,
    /// `ẋ^c`.
    pub vel: Vec<Real>,
    /// `ẍ^c`.
    pub acc: Vec<Real>,
}

impl RefSample {
    /// Zeros of dimension `dim`.
    pub fn new(dim: usize) -> Self {
        Self {
            pos: vec![0.0; dim],
            vel: vec![0.0; dim],
            acc: vec![0.0; dim],
        }
    }
}

/// A referring path.
pub trait Reference {
    /// Its dimension.
    fn dim(&self) -> usize;
    /// Writes `x^c`, `ẋ^c`, `ẍ^c` at time `t` and returns whether the constraint is active at
    /// `t`. `state` is the latest state the rollout knows, for references computed online: its
    /// time `state.t` is `t` or one step before it, and its `x`, `v` are consistent with it.
    fn sample(&mut self, t: Real, state: &DmpState, out: &mut RefSample) -> bool;
}

fn in_intervals(intervals: &[(Real, Real)], t: Real) -> bool {
    // A hair of tolerance so that interval ends that are sample times count as inside.
    intervals.iter().any(|&(a, b)| t >= a - 1e-12 && t <= b + 1e-12)
}

/// A spline path, active on the given time intervals.
#[derive(Debug, Clone, PartialEq)]
pub struct PathReference {
    /// The path.
    pub path: CubicSpline,
    /// Where the constraint is active.
    pub active: Vec<(Real, Real)>,
}

impl Reference for PathReference {
    fn dim(&self) -> usize {
        self.path.dim()
    }

    fn sample(&mut self, t: Real, _state: &DmpState, out: &mut RefSample) -> bool {
        self.path.eval(t, &mut out.pos, &mut out.vel, &mut out.acc);
        in_intervals(&self.active, t)
    }
}

/// A fixed point, active on the given time intervals.
#[derive(Debug, Clone, PartialEq)]
pub struct ConstantReference {
    /// The point.
    pub point: Vec<Real>,
    /// Where the constraint is active.
    pub active: Vec<(Real, Real)>,
}

impl Reference for ConstantReference {
    fn dim(&self) -> usize {
        self.point.len()
    }

    fn sample(&mut self, t: Real, _state: &DmpState, out: &mut RefSample) -> bool {
        out.pos.copy_from_slice(&self.point);
        out.vel.iter_mut().for_each(|v| *v = 0.0);
        out.acc.iter_mut().for_each(|v| *v = 0.0);
        in_intervals(&self.active, t)
    }
}

/// The interpolation method: a C² cubic spline through the original path's samples outside
/// `intervals` and through `points` (time, position) inside them. The ends are clamped to the
/// original path's end velocities (three-point differences), so a path that starts and ends
/// at rest keeps doing so (Assumption 1).
///
/// # Errors
/// Fewer than two knots, points out of time order, wrong dimensions, NaN.
pub fn interpolation_path(
    original: &Trajectory,
    intervals: &[(Real, Real)],
    points: &[(Real, Vec<Real>)],
) -> Result<CubicSpline, SplineError> {
    let dim = original.dim;
    let mut knots: Vec<(Real, Vec<Real>)> = (0..original.len())
        .filter(|&k| !in_intervals(intervals, original.times[k]))
        .map(|k| (original.times[k], original.position(k).to_vec()))
        .collect();
    for (t, p) in points {
        if p.len() != dim {
            return Err(SplineError::Dimension {
                expected: dim,
                got: p.len(),
            });
        }
        knots.push((*t, p.clone()));
    }
    knots.sort_by(|a, b| a.0.total_cmp(&b.0));
    let times: Vec<Real> = knots.iter().map(|k| k.0).collect();
    let values: Vec<Real> = knots.iter().flat_map(|k| k.1.iter().copied()).collect();
    let n = original.len();
    let ends = if n >= 3 {
        let mut vel = vec![0.0; n * dim];
        differentiate(&original.times, &original.positions, dim, &mut vel);
        SplineEnds::Clamped {
            start: vel[..dim].to_vec(),
            end: vel[(n - 1) * dim..].to_vec(),
        }
    } else {
        SplineEnds::Natural
    };
    CubicSpline::new(&times, &values, dim, &ends)
}

/// The extended-DMP method for one interval: roll out `dmp` (learned on the interval
/// `[x_{i−1}, x_i]`) from `start` with its goal moved to `new_goal` (the start of the next
/// interval, `x_{i+1}`), over `duration` at `dt`, with time stamps from `t_start`.
///
/// # Errors
/// A plan the DMP rejects.
pub fn extended_dmp_path(
    dmp: &Dmp,
    start: &[Real],
    new_goal: &[Real],
    t_start: Real,
    duration: Real,
    dt: Real,
) -> Result<Trajectory, DmpError> {
    let plan = Rollout {
        start: start.to_vec(),
        goal: new_goal.to_vec(),
        tau: duration,
        dt,
        duration,
    };
    let mut tr = dmp.rollout(&plan)?;
    tr.times.iter_mut().for_each(|t| *t += t_start);
    Ok(tr)
}
