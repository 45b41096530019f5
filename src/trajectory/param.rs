//! Time parameterisation along a joint path: the path's shape is kept, only its timing
//! changes, and only where a limit binds.
//!
//! The path `q(s)` is a natural cubic spline through the tracked postures, `s` the
//! demonstration's clock. Its timing `s(t)` is found in three stages, each a small problem
//! solved in closed form:
//!
//! 1. **Time-optimal under velocity and acceleration limits** (TOPP-RA, Pham & Pham 2018):
//!    on a grid `s_0 < … < s_N`, with `x = ṡ²` and `u = s̈` constant on each stage
//!    (`x_{i+1} = x_i + 2 Δ_i u_i`), the joint velocity `q′ ṡ` and acceleration
//!    `q′ u + q″ x` are linear constraints on `(x, u)`. A backward pass computes each grid
//!    point's largest `x` from which the end can still be reached at rest (a one-dimensional
//!    concave problem: the largest root of a piecewise-linear concave function, by Newton's
//!    method from the right, which converges in a few steps on such a function); a forward pass
//!    takes the largest `u` that stays inside those sets. Where a joint near its reversal
//!    (`q′` small beside `q″`) would make that greedy pass arrive so fast that it must brake
//!    to (nearly) rest within one stage, the set's top is lowered to the speed that joint can
//!    hold (`steady`). Starting at `x_0 = 0` and ending at
//!    `x_N = 0` makes the motion rest to rest. A speed cap `ṡ ≤ c` (1: never faster than the
//!    human) keeps the demonstration's timing wherever the limits allow it.
//! 2. **Jerk limiting**: the resulting `s(t)` (piecewise quadratic) is averaged over a sliding
//!    window of width `w` in time (a moving-average, or FIR, filter: Biagiotti & Melchiorri's
//!    construction of jerk-limited profiles from acceleration-limited ones). The filtered
//!    `s̈` is the window's mean of `u` — within the same bounds — and is continuous, with
//!    `s⃛ = (u(t) − u(t − w)) / w`; `w` is chosen from each joint's acceleration-to-jerk ratio.
//!    The filter also makes the acceleration zero at both ends.
//! 3. **Sampling at exactly the requested rate**, with the written velocities and
//!    accelerations the exact derivatives of the written positions' curve (`q′ ṡ` and
//!    `q′ s̈ + q″ ṡ²`), a few samples of rest at each end (so that any finite difference of the
//!    written positions sees zero velocity and acceleration there), then checked from the
//!    positions alone ([`super::check`]); where a differenced figure still exceeds its limit
//!    the whole timing is stretched uniformly by the least factor that brings it within
//!    (velocity ∝ 1/f, acceleration ∝ 1/f², jerk ∝ 1/f³), and checked again.
//!
//! Written by hand: no maintained Rust crate parameterises a multi-joint path in time (the
//! `ruckig` crate binds a C++ library and is state-to-state only).

use serde::Serialize;

use super::{check, JointTrajectory, Limits, TrajectoryError};
use crate::spline::{CubicSpline, SplineEnds, SplineError};
use crate::Real;

/// Fraction of each velocity limit the optimal profile may use (the filter's averaging and
/// the sampling take a little of the rest).
const VELOCITY_SHARE: Real = 0.97;
/// Fraction of each acceleration limit the optimal profile may use.
const ACCELERATION_SHARE: Real = 0.9;
/// Fraction of each jerk limit the filter's `u(t) − u(t − w)` term may use.
const JERK_SHARE: Real = 0.5;
/// The figures the stretch aims at, as fractions of their limits.
const TARGET: Real = 0.98;
/// Stage-count target of the grid: the spline's knots, subdivided until about this many.
const GRID: usize = 800;
/// The reachable set's top is lowered (see `steady`) only where arriving there leaves the
/// next point below this share of the `x` it could have.
const DEEP_BRAKE: Real = 0.5;
/// Samples held at rest at each end of the written trajectory.
const HOLD: usize = 2;

/// How to time a path.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TimingOptions {
    /// Rate of the written trajectory (Hz).
    pub rate: Real,
    /// The largest path speed `ṡ` (`Some(1.0)` with `s` the demonstration's clock: never
    /// faster than the human); `None`: as fast as the limits allow.
    pub speed_cap: Option<Real>,
    /// A timing found to last longer than this (s) is [`TrajectoryError::TooLong`] at once,
    /// before its samples are written (its `duration` then a lower bound of the timing's);
    /// `None`: only [`super::MAX_SAMPLES`] bounds it.
    pub max_duration: Option<Real>,
}

/// A joint path `q(s)`: a natural cubic spline through postures at increasing `s`.
#[derive(Debug, Clone)]
pub struct JointPath {
    spline: CubicSpline,
    joints: usize,
}

impl JointPath {
    /// Through `positions` (`s.len() × joints`, row-major) at the parameters `s`.
    ///
    /// # Errors
    /// Fewer than 2 postures, `s` not increasing, wrong lengths, NaN.
    pub fn new(s: &[Real], positions: &[Real], joints: usize) -> Result<Self, TrajectoryError> {
        if s.len() < 2 || joints == 0 || positions.len() != s.len() * joints {
            return Err(TrajectoryError::Shape {
                samples: s.len(),
                joints,
                positions: positions.len(),
            });
        }
        let spline = CubicSpline::new(s, positions, joints, &SplineEnds::Natural).map_err(|e| match e {
            SplineError::KnotOrder(k) => TrajectoryError::Times { sample: k },
            _ => TrajectoryError::NonFinite,
        })?;
        Ok(Self { spline, joints })
    }

    /// As [`Self::new`], kept within position limits between the postures too: where the
    /// spline overshoots a limit (next to postures at the limit) the postures of that segment
    /// are moved inside by the overshoot (times 1.5; a few µrad where it happens) and the
    /// spline is fitted again, up to eight times. The result's extrema are exact (the roots of
    /// each segment's quadratic derivative).
    ///
    /// # Errors
    /// As [`Self::new`].
    pub fn within_limits(
        s: &[Real],
        positions: &[Real],
        joints: usize,
        limits: &[Limits],
    ) -> Result<Self, TrajectoryError> {
        let mut values = positions.to_vec();
        let mut path = Self::new(s, &values, joints)?;
        if limits.len() != joints {
            return Ok(path);
        }
        for _ in 0..8 {
            let mut moved = false;
            for k in 0..s.len() - 1 {
                let (lo, hi) = path.segment_range(s[k], s[k + 1]);
                for (j, l) in limits.iter().enumerate() {
                    let over = l.upper.map_or(0.0, |u| hi[j] - u);
                    let under = l.lower.map_or(0.0, |d| d - lo[j]);
                    for (excess, sign) in [(over, -1.0), (under, 1.0)] {
                        if excess > 0.0 {
                            moved = true;
                            for i in k.saturating_sub(1)..(k + 3).min(s.len()) {
                                let v = &mut values[i * joints + j];
                                *v += sign * 1.5 * excess;
                                *v = l.lower.map_or(*v, |d| v.max(d));
                                *v = l.upper.map_or(*v, |u| v.min(u));
                            }
                        }
                    }
                }
            }
            if !moved {
                break;
            }
            path = Self::new(s, &values, joints)?;
        }
        Ok(path)
    }

    /// The least and greatest value of every joint over `[a, b]`, one spline segment: its
    /// ends and the roots of its derivative (a quadratic, known from three values).
    fn segment_range(&self, a: Real, b: Real) -> (Vec<Real>, Vec<Real>) {
        let m = self.joints;
        let (mut p, mut v0, mut vm, mut v1, mut acc) = (
            vec![0.0; m],
            vec![0.0; m],
            vec![0.0; m],
            vec![0.0; m],
            vec![0.0; m],
        );
        let h = b - a;
        let mid = a + 0.5 * h;
        self.spline.eval(a, &mut p, &mut v0, &mut acc);
        let mut lo = p.clone();
        let mut hi = p.clone();
        self.spline.eval(mid, &mut p, &mut vm, &mut acc);
        // b itself belongs to the next segment; a hair before it evaluates this one's cubic.
        self.spline.eval(b - h * 1e-12, &mut p, &mut v1, &mut acc);
        for j in 0..m {
            lo[j] = lo[j].min(p[j]);
            hi[j] = hi[j].max(p[j]);
        }
        let mut roots = Vec::with_capacity(2 * m);
        for j in 0..m {
            // q′(a + w h) = A w² + B w + C through w = 0, 1/2, 1.
            let c = v0[j];
            let qa = 2.0 * v1[j] - 4.0 * vm[j] + 2.0 * c;
            let qb = v1[j] - c - qa;
            let mut push = |w: Real| {
                if w > 0.0 && w < 1.0 {
                    roots.push((j, a + w * h));
                }
            };
            if qa.abs() > 1e-300 {
                let disc = qb * qb - 4.0 * qa * c;
                if disc >= 0.0 {
                    let r = disc.sqrt();
                    push((-qb + r) / (2.0 * qa));
                    push((-qb - r) / (2.0 * qa));
                }
            } else if qb.abs() > 1e-300 {
                push(-c / qb);
            }
        }
        for (j, t) in roots {
            self.spline.eval(t, &mut p, &mut v0, &mut acc);
            lo[j] = lo[j].min(p[j]);
            hi[j] = hi[j].max(p[j]);
        }
        (lo, hi)
    }

    /// The straight line in joint space from `from` to `to`, `s` from 0 to 1.
    ///
    /// # Errors
    /// Different lengths or NaN.
    pub fn line(from: &[Real], to: &[Real]) -> Result<Self, TrajectoryError> {
        if from.len() != to.len() {
            return Err(TrajectoryError::Shape {
                samples: 2,
                joints: from.len(),
                positions: from.len() + to.len(),
            });
        }
        let positions: Vec<Real> = from.iter().chain(to).copied().collect();
        Self::new(&[0.0, 1.0], &positions, from.len())
    }

    /// The number of joints.
    pub fn joints(&self) -> usize {
        self.joints
    }

    /// First and last `s`.
    pub fn domain(&self) -> (Real, Real) {
        self.spline.domain()
    }
}

/// Where the timed path runs slower than its speed cap.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Slowed {
    /// From this path parameter (s of the demonstration's clock).
    pub from: Real,
    /// To this one.
    pub to: Real,
    /// The lowest path speed inside, as a fraction of the cap.
    pub min_speed: Real,
    /// What binds at that lowest point: `"velocity"`, `"acceleration"` or `"rest"` (the
    /// start and stop at the ends).
    pub limit: &'static str,
    /// The joint whose limit binds there (none at the ends).
    pub joint: Option<String>,
}

/// A timed path.
#[derive(Debug, Clone)]
pub struct Timed {
    /// The trajectory, sampled at the requested rate.
    pub trajectory: JointTrajectory,
    /// Its duration (s).
    pub duration: Real,
    /// Width of the jerk filter (s).
    pub filter_width: Real,
    /// The uniform stretch applied after the filter (1: none).
    pub stretch: Real,
    /// Where the path runs slower than its cap (empty without a cap).
    pub slowed: Vec<Slowed>,
    /// [`check::check`] of the trajectory at the requested rate, with the default tolerances.
    pub check: check::TrajectoryCheck,
    /// The path parameter at each sample: where along the path (in the path's own time,
    /// e.g. the demonstration's clock) the sample is.
    pub path_times: Vec<Real>,
}

impl Timed {
    /// `self` then `next`, which starts where `self` ends (both at rest there: rest-to-rest
    /// timings): the samples of `next` after its first, shifted by `self`'s duration; its
    /// path parameters shifted past `self`'s; the check made again on the whole.
    ///
    /// # Panics
    /// If the two have different joints or `next` is empty (programming errors).
    #[must_use]
    pub fn then(&self, next: &Self, limits: &[Limits], options: &check::CheckOptions) -> Self {
        let m = self.trajectory.joint_names.len();
        assert_eq!(m, next.trajectory.joint_names.len(), "joints of both parts");
        let a = &self.trajectory;
        let b = &next.trajectory;
        let shift = self.duration;
        let s_shift = self.path_times.last().copied().unwrap_or(0.0) - next.path_times[0];
        let trajectory = JointTrajectory {
            joint_names: a.joint_names.clone(),
            times: a
                .times
                .iter()
                .copied()
                .chain(b.times[1..].iter().map(|t| t + shift))
                .collect(),
            positions: a.positions.iter().chain(&b.positions[m..]).copied().collect(),
            velocities: a.velocities.iter().chain(&b.velocities[m..]).copied().collect(),
            accelerations: a
                .accelerations
                .iter()
                .chain(&b.accelerations[m..])
                .copied()
                .collect(),
        };
        let check = check::check(&trajectory, limits, options);
        Self {
            duration: shift + next.duration,
            filter_width: self.filter_width.max(next.filter_width),
            stretch: self.stretch.max(next.stretch),
            slowed: self.slowed.iter().chain(&next.slowed).cloned().collect(),
            check,
            path_times: self
                .path_times
                .iter()
                .copied()
                .chain(next.path_times[1..].iter().map(|s| s + s_shift))
                .collect(),
            trajectory,
        }
    }
}

/// The optimal profile of stage 1: grid, `x = ṡ²` at the grid points, times.
struct Profile {
    /// The grid, with the midpoints of stages split by [`optimal`].
    grid: Vec<Real>,
    x: Vec<Real>,
    /// `x` at the points of the [`Grid`] (no midpoints).
    at_grid: Vec<Real>,
    /// The backward pass's values at the points of the [`Grid`]: the reachable sets' tops.
    reach: Vec<Real>,
    /// Time at each grid point.
    t: Vec<Real>,
    /// `∫ s dt` from 0 at each grid point (`s` measured from the grid's start).
    integral: Vec<Real>,
}

impl Profile {
    fn duration(&self) -> Real {
        self.t[self.t.len() - 1]
    }

    fn length(&self) -> Real {
        self.grid[self.grid.len() - 1] - self.grid[0]
    }

    /// `(∫s, s, ṡ, s̈)` at time `tau` (s from the grid's start; rest outside `[0, T]`).
    fn at(&self, tau: Real) -> [Real; 4] {
        let n = self.t.len();
        if tau <= 0.0 {
            return [0.0; 4];
        }
        let end = self.duration();
        if tau >= end {
            let len = self.length();
            return [self.integral[n - 1] + len * (tau - end), len, 0.0, 0.0];
        }
        let i = (self.t.partition_point(|&t| t <= tau) - 1).min(n - 2);
        let dt = tau - self.t[i];
        let (s0, v0) = (self.grid[i] - self.grid[0], self.x[i].sqrt());
        let step = self.t[i + 1] - self.t[i];
        let u = (self.x[i + 1].sqrt() - v0) / step;
        [
            self.integral[i] + s0 * dt + v0 * dt * dt / 2.0 + u * dt * dt * dt / 6.0,
            s0 + v0 * dt + u * dt * dt / 2.0,
            v0 + u * dt,
            u,
        ]
    }
}

/// Per grid point: the joint derivatives `q′`, `q″` and the cap on `x`.
struct Grid {
    s: Vec<Real>,
    d1: Vec<Real>,
    d2: Vec<Real>,
    cap: Vec<Real>,
    /// Which limit sets the cap (`None`: the speed cap) and its joint.
    cap_by: Vec<Option<usize>>,
}

/// Whether joint velocity `a = q′` counts as 0 beside `b = q″`: then `|a u + b x| ≤ A` is
/// taken as `|b| x ≤ A` (a cap on x), since dividing by a vanishing `a` would turn the
/// constraint into lines of huge slope and intercept whose difference cancels catastrophically.
fn flat(a: Real, b: Real) -> bool {
    a.abs() <= 1e-7 * (1.0 + b.abs())
}

fn grid(path: &JointPath, limits: &[Limits], speed_cap: Real) -> Grid {
    let knots = path.spline.knots();
    let m = path.joints;
    let per = GRID.div_ceil(knots.len() - 1).clamp(1, 16);
    let mut s = Vec::with_capacity((knots.len() - 1) * per + 1);
    for w in knots.windows(2) {
        for r in 0..per {
            s.push(w[0] + (w[1] - w[0]) * r as Real / per as Real);
        }
    }
    s.push(knots[knots.len() - 1]);
    let n = s.len();
    let (mut d1, mut d2): (Vec<Real>, Vec<Real>) = (vec![0.0; n * m], vec![0.0; n * m]);
    let mut pos = vec![0.0; m];
    let (mut cap, mut cap_by) = (vec![speed_cap * speed_cap; n], vec![None; n]);
    for i in 0..n {
        let (a, b) = (&mut d1[i * m..(i + 1) * m], &mut d2[i * m..(i + 1) * m]);
        path.spline.eval(s[i], &mut pos, a, b);
        for (j, l) in limits.iter().enumerate() {
            let c = if !flat(a[j], b[j]) {
                (VELOCITY_SHARE * l.velocity / a[j].abs()).powi(2)
            } else if b[j] != 0.0 {
                // Not moving, but curving: q″ x alone must stay within the limit.
                ACCELERATION_SHARE * l.acceleration / b[j].abs()
            } else {
                continue;
            };
            if c < cap[i] {
                cap[i] = c;
                cap_by[i] = Some(j);
            }
        }
    }
    Grid {
        s,
        d1,
        d2,
        cap,
        cap_by,
    }
}

/// At grid point `i` and `x`: the largest and smallest admissible `u` from the acceleration
/// limits and the stage's reachability lines, with their slopes in `x`:
/// `(hi, hi′, lo, lo′)`.
fn u_bounds(g: &Grid, limits: &[Limits], i: usize, x: Real, next: Real, delta: Real) -> [Real; 4] {
    let m = limits.len();
    let (a, b) = (&g.d1[i * m..(i + 1) * m], &g.d2[i * m..(i + 1) * m]);
    // x_{i+1} = x + 2Δu must be within [0, next].
    let k = 1.0 / (2.0 * delta);
    let (mut hi, mut hi_slope) = ((next - x) * k, -k);
    let (mut lo, mut lo_slope) = (-x * k, -k);
    for j in 0..m {
        if flat(a[j], b[j]) {
            continue;
        }
        let slope = -b[j] / a[j];
        let half = ACCELERATION_SHARE * limits[j].acceleration / a[j].abs();
        let centre = slope * x;
        if centre + half < hi {
            (hi, hi_slope) = (centre + half, slope);
        }
        if centre - half > lo {
            (lo, lo_slope) = (centre - half, slope);
        }
    }
    [hi, hi_slope, lo, lo_slope]
}

/// The reachable set's top `x` at grid point `i`, lowered to where arriving faster no longer
/// leaves the next point slower.
///
/// From `x` the next point's largest value is `F(x) = x + 2Δ·hi(x)`, `hi` the largest `u`
/// (concave, piecewise linear in `x`). Where the active upper line is a joint's acceleration
/// limit with slope `−q″/q′ < −1/(2Δ)` — a joint near its reversal, `q′` small beside `q″` —
/// `F` decreases in `x`: the forward pass, which arrives as fast as it may, must then brake
/// to rest within one stage (the bundled pair's tracked path out of reach stopped dead at
/// about 30 points, and its timing would have lasted 2.4·10⁶ s for 4 s of demonstration).
/// Where `F` at the top is below [`DEEP_BRAKE`] of what a lower arrival gives, the top is
/// lowered to where `F` stops growing, or, where it decreases from rest on, to the largest
/// `x` that joint holds without decelerating (`hi(x) ≥ 0`: its `q″ x` within its limit, the
/// continuous curve's bound), whichever is larger. Both are inside the reachable set (the
/// gap is concave, non-negative at 0, with its largest root at the top), so the profile
/// stays feasible. Found by bisection: `hi` is concave, so both conditions hold on an
/// interval `[0, x̂]`. (Lowering it wherever `F` decreases at all changed 53 of 55 reaching
/// jobs' timings by a few per cent either way; only the deep brakes are the defect.)
fn steady(g: &Grid, limits: &[Limits], i: usize, x: Real, next: Real, delta: Real) -> Real {
    let k = 1.0 / (2.0 * delta);
    if u_bounds(g, limits, i, x, next, delta)[1] >= -k {
        return x;
    }
    let largest = |holds: &dyn Fn([Real; 4]) -> bool| {
        let (mut lo, mut hi) = (0.0, x);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if holds(u_bounds(g, limits, i, mid, next, delta)) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo
    };
    let growing = largest(&|b| b[1] >= -k);
    let holding = largest(&|b| b[0] >= 0.0);
    let lowered = growing.max(holding);
    let after = |x: Real| x + 2.0 * delta * u_bounds(g, limits, i, x, next, delta)[0];
    if after(x) >= DEEP_BRAKE * after(lowered) {
        x
    } else {
        lowered
    }
}

/// The backward pass's value at grid point `i` (below the next point's, `next`): the largest
/// `x` from which the end is reachable at rest, a function of `i`'s cap and derivatives and of
/// `next` alone.
fn reach_at(g: &Grid, limits: &[Limits], i: usize, next: Real) -> Real {
    let delta = g.s[i + 1] - g.s[i];
    let gap = |x: Real| {
        let [hi, hs, lo, ls] = u_bounds(g, limits, i, x, next, delta);
        (hi - lo, hs - ls)
    };
    let mut x = g.cap[i];
    let (mut v, mut slope) = gap(x);
    // The gap is concave in x and ≥ 0 at x = 0: Newton from the right decreases
    // monotonically onto its largest root.
    let mut iterations = 0;
    while v < 0.0 && iterations < 60 {
        let next_x = if slope < 0.0 { x - v / slope } else { 0.5 * x };
        x = next_x.clamp(0.0, x);
        (v, slope) = gap(x);
        if v < 0.0 && v > -1e-13 * (1.0 + x) {
            break;
        }
        iterations += 1;
    }
    if v < -1e-9 * (1.0 + x) {
        // Did not converge (not expected on a concave function): bisect, which cannot fail.
        let (mut lo, mut hi) = (0.0, x);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if gap(mid).0 >= 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        x = lo;
    }
    steady(g, limits, i, x, next, delta).max(0.0)
}

/// The forward pass's value at grid point `i + 1`: the largest `u` from `x` at `i` that stays
/// in the reachable set `reach_next` of `i + 1`.
fn forward_at(g: &Grid, limits: &[Limits], i: usize, x: Real, reach_next: Real) -> Real {
    let delta = g.s[i + 1] - g.s[i];
    let [hi, ..] = u_bounds(g, limits, i, x, reach_next, delta);
    (x + 2.0 * delta * hi).clamp(0.0, reach_next)
}

/// Stage 1: the time-optimal profile (TOPP-RA's backward and forward passes).
fn optimal(g: &Grid, limits: &[Limits]) -> Result<Profile, TrajectoryError> {
    let n = g.s.len();
    // Backward: the largest x at each point from which the end is reachable at rest.
    let mut reach = vec![0.0; n];
    for i in (0..n - 1).rev() {
        reach[i] = reach_at(g, limits, i, reach[i + 1]);
    }
    // Forward: the largest u that stays in the reachable sets.
    let mut x = vec![0.0; n];
    for i in 0..n - 1 {
        x[i + 1] = forward_at(g, limits, i, x[i], reach[i + 1]);
    }
    finish(g, limits, reach, x)
}

/// [`optimal`] again after the caps of the grid points flagged in `lowered` were lowered from
/// those `previous` was computed with: the same values, computing again only the points whose
/// inputs changed. A point's backward value is a function of its cap and the next point's
/// value; a forward value, of the previous point's and the next point's backward value. (The
/// parameterisation's local passes lower some caps each and solved the whole grid again: most
/// of a timing at the limits.)
fn reoptimal(
    g: &Grid,
    limits: &[Limits],
    previous: Profile,
    lowered: &[bool],
) -> Result<Profile, TrajectoryError> {
    let n = g.s.len();
    let Profile {
        reach: mut r,
        at_grid: mut x,
        ..
    } = previous;
    // Which backward values changed (the end point's is 0 whatever its cap).
    let mut moved = vec![false; n];
    for i in (0..n - 1).rev() {
        if lowered[i] || moved[i + 1] {
            let v = reach_at(g, limits, i, r[i + 1]);
            moved[i] = v.to_bits() != r[i].to_bits();
            r[i] = v;
        }
    }
    // x[0] is 0; x[i + 1] changes only with x[i] or r[i + 1].
    let mut changed = false;
    for i in 0..n - 1 {
        if changed || moved[i + 1] {
            let v = forward_at(g, limits, i, x[i], r[i + 1]);
            changed = v.to_bits() != x[i + 1].to_bits();
            x[i + 1] = v;
        }
    }
    finish(g, limits, r, x)
}

/// The profile of the passes' values `reach` and `x` at the grid points: stages at rest at
/// both ends split, times and integrals.
fn finish(g: &Grid, limits: &[Limits], reach: Vec<Real>, x: Vec<Real>) -> Result<Profile, TrajectoryError> {
    let n = g.s.len();
    // A stage that starts and ends at rest (the discrete profile stopped one point early,
    // at a sharp bend next to the end, say) cannot be crossed at constant u: it is split at
    // its middle, accelerating to the middle and braking after it at the joints' acceleration
    // limits (`|q′ u| ≤ A`; `x` is tiny there, so the `q″ x` term is negligible).
    let m = limits.len();
    let mut grid = Vec::with_capacity(n + 2);
    let mut xs = Vec::with_capacity(n + 2);
    for i in 0..n {
        grid.push(g.s[i]);
        xs.push(x[i]);
        if i + 1 < n && x[i] <= 0.0 && x[i + 1] <= 0.0 {
            let delta = g.s[i + 1] - g.s[i];
            let a = &g.d1[i * m..(i + 1) * m];
            let u = limits
                .iter()
                .zip(a)
                .map(|(l, a)| ACCELERATION_SHARE * l.acceleration / a.abs().max(1e-300))
                .fold(Real::INFINITY, Real::min);
            let mid = (u * delta).min(g.cap[i]).max(Real::MIN_POSITIVE);
            grid.push(g.s[i] + 0.5 * delta);
            xs.push(mid);
        }
    }
    let n = grid.len();
    let mut t = vec![0.0; n];
    let mut integral = vec![0.0; n];
    for i in 0..n - 1 {
        let speed = xs[i].sqrt() + xs[i + 1].sqrt();
        if speed.is_nan() || speed <= 0.0 {
            return Err(TrajectoryError::Untimeable { s: grid[i] });
        }
        let dt = 2.0 * (grid[i + 1] - grid[i]) / speed;
        let (s0, v0) = (grid[i] - grid[0], xs[i].sqrt());
        let u = (xs[i + 1].sqrt() - v0) / dt;
        t[i + 1] = t[i] + dt;
        integral[i + 1] = integral[i] + s0 * dt + v0 * dt * dt / 2.0 + u * dt * dt * dt / 6.0;
    }
    Ok(Profile {
        grid,
        x: xs,
        at_grid: x,
        reach,
        t,
        integral,
    })
}

/// Where the profile runs below `cap` (fraction < 0.99), merged into intervals.
fn slowed_parts(g: &Grid, p: &Profile, cap: Real, names: &[String]) -> Vec<Slowed> {
    let n = g.s.len();
    let mut out: Vec<Slowed> = Vec::new();
    let mut i = 0;
    while i < n {
        let ratio = |i: usize| p.at_grid[i].sqrt() / cap;
        if ratio(i) >= 0.99 {
            i += 1;
            continue;
        }
        let start = i;
        // The slowest point inside, the two ends (at rest by definition) not counted.
        let mut low: Option<usize> = None;
        while i < n && ratio(i) < 0.99 {
            if i > 0 && i < n - 1 && low.is_none_or(|l| ratio(i) < ratio(l)) {
                low = Some(i);
            }
            i += 1;
        }
        let end = i.min(n - 1);
        let low = low.unwrap_or(start);
        // On its velocity cap at the slowest point: velocity binds; else an interval that
        // starts or ends the path is the start from rest or the stop; else acceleration.
        let (limit, joint) = if p.at_grid[low] >= 0.999 * g.cap[low] && g.cap_by[low].is_some() {
            ("velocity", g.cap_by[low])
        } else if start == 0 || end == n - 1 {
            ("rest", None)
        } else {
            ("acceleration", None)
        };
        out.push(Slowed {
            from: g.s[start],
            to: g.s[end],
            min_speed: ratio(low),
            limit,
            joint: joint.map(|j| names[j].clone()),
        });
    }
    out
}

/// Times `path` under `limits` (one per joint, in column order) and samples it at
/// `options.rate`.
///
/// # Errors
/// Wrong lengths, limits that are not finite and positive, a rate outside (0, 100 kHz], or a
/// path that cannot move at all.
pub fn parameterize(
    path: &JointPath,
    names: Vec<String>,
    limits: &[Limits],
    options: &TimingOptions,
) -> Result<Timed, TrajectoryError> {
    let m = path.joints;
    if limits.len() != m || names.len() != m {
        return Err(TrajectoryError::Shape {
            samples: 0,
            joints: m,
            positions: limits.len(),
        });
    }
    for (l, name) in limits.iter().zip(&names) {
        l.validate(name)?;
    }
    if !(options.rate.is_finite() && options.rate > 0.0 && options.rate <= 1e5) {
        return Err(TrajectoryError::Rate(options.rate));
    }
    // Without a cap, a bound far above anything the limits allow keeps the numbers finite.
    let cap = match options.speed_cap {
        Some(c) if c.is_finite() && c > 0.0 => c,
        Some(c) => return Err(TrajectoryError::Rate(c)),
        None => 1e6,
    };
    let mut g = grid(path, limits, cap);
    let mut profile = optimal(&g, limits)?;
    let width = limits
        .iter()
        .map(|l| 2.0 * ACCELERATION_SHARE * l.acceleration / (JERK_SHARE * l.jerk))
        .fold(0.0, Real::max);
    let (mut trajectory, mut path_times) = sample(path, &profile, width, 1.0, options, names.clone())?;
    // Where a differenced or stated figure still exceeds its share, slow down there: the caps
    // of the grid points whose profile made those samples drop below the profile's speed by
    // the local excess (velocity ∝ ṡ, acceleration ∝ ṡ², jerk ∝ ṡ³), and time again.
    // (Where no cap could be lowered, the profile and its samples would come out the same
    // again: the passes end.)
    for _ in 0..LOCAL_PASSES {
        let Some(lowered) = slow_where_needed(&mut g, &profile, &trajectory, limits, width, options.rate)
        else {
            break;
        };
        profile = reoptimal(&g, limits, profile, &lowered)?;
        (trajectory, path_times) = sample(path, &profile, width, 1.0, options, names.clone())?;
    }
    let slowed = if options.speed_cap.is_some() {
        slowed_parts(&g, &profile, cap, &names)
    } else {
        Vec::new()
    };
    let check_options = check::CheckOptions {
        rate: Some(options.rate),
        ..check::CheckOptions::default()
    };
    let worst = |c: &check::TrajectoryCheck| {
        c.peak_velocity
            .max(c.peak_stated_velocity)
            .max(c.peak_acceleration.sqrt())
            .max(c.peak_stated_acceleration.sqrt())
            .max(c.peak_jerk.cbrt())
            .max((c.stated_velocity_error / check_options.stated).cbrt())
    };
    let mut stretch = 1.0;
    let mut report = check::check(&trajectory, limits, &check_options);
    for _ in 0..8 {
        if worst(&report) <= TARGET {
            break;
        }
        stretch *= worst(&report) / TARGET;
        (trajectory, path_times) = sample(path, &profile, width, stretch, options, names.clone())?;
        report = check::check(&trajectory, limits, &check_options);
    }
    let duration = trajectory.times[trajectory.len() - 1];
    Ok(Timed {
        trajectory,
        duration,
        filter_width: width,
        stretch,
        slowed,
        check: report,
        path_times,
    })
}

/// Passes of local slow-down before a uniform stretch.
const LOCAL_PASSES: usize = 12;

/// The local excess of sample `k`: the largest of `|v|/V`, `√(|a|/A)`, `∛(|j|/J)` over the
/// joints, differenced and stated, and `∛(|v_stated − v_differenced| / (1 % of V))` — the
/// differences' own error grows with the jerk, as `h² q⃛ / 6` (1: at the limits).
fn excess(t: &JointTrajectory, limits: &[Limits], k: usize) -> Real {
    let m = limits.len();
    let stated = check::CheckOptions::default().stated;
    // The ratios' largest per root, the roots taken once (they are increasing: the same value).
    let (mut first, mut second, mut third): (Real, Real, Real) = (0.0, 0.0, 0.0);
    let d = check::Differences::at(t, k);
    for (j, l) in limits.iter().enumerate() {
        let [v, a, jerk] = d.of(t, j);
        let (sv, sa) = (t.velocities[k * m + j], t.accelerations[k * m + j]);
        first = first.max(v.abs().max(sv.abs()) / l.velocity);
        second = second.max(a.abs().max(sa.abs()) / l.acceleration);
        third = third
            .max(jerk.abs() / l.jerk)
            .max((sv - v).abs() / (stated * l.velocity));
    }
    first.max(second.sqrt()).max(third.cbrt())
}

/// Lowers the caps of the grid points behind the samples whose [`excess`] is above
/// [`TARGET`]: per grid point whether its cap was lowered, `None` where none was (no sample
/// was above, or none of their caps could be: they are never lowered below a speed that
/// cannot be timed).
fn slow_where_needed(
    g: &mut Grid,
    p: &Profile,
    t: &JointTrajectory,
    limits: &[Limits],
    width: Real,
    rate: Real,
) -> Option<Vec<bool>> {
    let n = t.len();
    if n < 4 {
        return None;
    }
    let h = 1.0 / rate;
    // Per grid point, the smallest factor on x asked for.
    let mut factor = vec![1.0; g.s.len()];
    for k in 0..n {
        let e = excess(t, limits, k);
        if e <= TARGET {
            continue;
        }
        // The profile's times that shaped samples k−2 … k+2: the filter's window behind them.
        let tau = |k: Real| k * h - HOLD as Real * h;
        let (lo, hi) = (tau(k as Real - 2.0) - width, tau(k as Real + 2.0));
        let (s_lo, s_hi) = (p.at(lo)[1] + g.s[0], p.at(hi)[1] + g.s[0]);
        let f = (TARGET / e).powi(2) * 0.95;
        let first = g.s.partition_point(|&s| s < s_lo).saturating_sub(1);
        let last = g.s.partition_point(|&s| s <= s_hi).min(g.s.len() - 1);
        for v in &mut factor[first..=last] {
            *v = Real::min(*v, f);
        }
    }
    let mut lowered = vec![false; g.s.len()];
    for (i, f) in factor.iter().enumerate() {
        if *f < 1.0 {
            // Never below a speed that cannot be timed.
            let cap = g.cap[i].min((p.at_grid[i] * f).max(1e-12));
            lowered[i] = cap.to_bits() != g.cap[i].to_bits();
            g.cap[i] = cap;
        }
    }
    lowered.contains(&true).then_some(lowered)
}

/// Stages 2 and 3: the filtered, stretched profile sampled at `rate`, and the path parameter
/// at each sample.
fn sample(
    path: &JointPath,
    p: &Profile,
    width: Real,
    stretch: Real,
    options: &TimingOptions,
    names: Vec<String>,
) -> Result<(JointTrajectory, Vec<Real>), TrajectoryError> {
    let m = path.joints;
    let rate = options.rate;
    let h = 1.0 / rate;
    let motion = stretch * (p.duration() + width);
    let steps = (motion / h).ceil();
    if steps.is_nan() || steps >= super::MAX_SAMPLES || options.max_duration.is_some_and(|d| motion > d) {
        return Err(TrajectoryError::TooLong {
            duration: motion,
            samples: steps,
            rate,
        });
    }
    let samples = 2 * HOLD + steps as usize + 1;
    let s0 = p.grid[0];
    let mut times = Vec::with_capacity(samples);
    let mut path_times = Vec::with_capacity(samples);
    let mut positions = vec![0.0; samples * m];
    let mut velocities = vec![0.0; samples * m];
    let mut accelerations = vec![0.0; samples * m];
    let (mut d1, mut d2) = (vec![0.0; m], vec![0.0; m]);
    for k in 0..samples {
        let t = k as Real * h;
        times.push(t);
        // Motion time of the unstretched profile, clamped into the motion.
        let tau = ((t - HOLD as Real * h) / stretch).clamp(0.0, p.duration() + width);
        let (s, sd, sdd) = if width > 0.0 {
            let [i1, s1, v1, _] = p.at(tau);
            let [i0, s0_, v0, _] = p.at(tau - width);
            ((i1 - i0) / width, (s1 - s0_) / width, (v1 - v0) / width)
        } else {
            let [_, s, v, u] = p.at(tau);
            (s, v, u)
        };
        let (sd, sdd) = (sd / stretch, sdd / (stretch * stretch));
        let row = k * m..(k + 1) * m;
        path_times.push(s0 + s);
        path.spline
            .eval(s0 + s, &mut positions[row.clone()], &mut d1, &mut d2);
        for j in 0..m {
            velocities[k * m + j] = d1[j] * sd;
            accelerations[k * m + j] = d1[j] * sdd + d2[j] * sd * sd;
        }
    }
    Ok((
        JointTrajectory {
            joint_names: names,
            times,
            positions,
            velocities,
            accelerations,
        },
        path_times,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::check::{check, CheckOptions};

    fn one_joint(velocity: Real, acceleration: Real, jerk: Real) -> Limits {
        Limits {
            lower: None,
            upper: None,
            velocity,
            acceleration,
            jerk,
        }
    }

    /// Each field of two profiles, bit for bit.
    fn same_bits(a: &Profile, b: &Profile) -> Result<(), String> {
        let fields = [
            ("grid", &a.grid, &b.grid),
            ("x", &a.x, &b.x),
            ("at_grid", &a.at_grid, &b.at_grid),
            ("reach", &a.reach, &b.reach),
            ("t", &a.t, &b.t),
            ("integral", &a.integral, &b.integral),
        ];
        for (name, u, v) in fields {
            if u.len() != v.len() {
                return Err(format!("{name}: {} against {} values", u.len(), v.len()));
            }
            if let Some(i) = (0..u.len()).find(|&i| u[i].to_bits() != v[i].to_bits()) {
                return Err(format!("{name}[{i}]: {} against {}", u[i], v[i]));
            }
        }
        Ok(())
    }

    #[test]
    fn the_local_passes_profile_again_to_the_bit_of_a_whole_new_solve() {
        // Three joints: a smooth sweep with a 2-cycle on a stretch of it (a tracked path out of
        // reach), so that the local passes lower caps in places and the lowered reachable sets
        // reach back before them. Each pass's incremental profile against the whole backward
        // and forward passes run again on the same grid: every value the same bits (the
        // incremental one computes the same function of the same inputs, or keeps a value whose
        // inputs did not change).
        let n = 301;
        let s: Vec<Real> = (0..n).map(|k| Real::from(k as u32) * 0.01).collect();
        let mut q = vec![0.0; n * 3];
        for k in 0..n {
            let t = s[k];
            let wobble = if (120..200).contains(&k) {
                if k % 2 == 0 {
                    0.02
                } else {
                    -0.02
                }
            } else {
                0.0
            };
            q[k * 3] = (2.0 * t).sin();
            q[k * 3 + 1] = 0.5 * t * t + wobble;
            q[k * 3 + 2] = (3.0 * t).cos() - wobble;
        }
        let path = JointPath::new(&s, &q, 3).unwrap();
        let limits = [
            one_joint(2.0, 10.0, 500.0),
            one_joint(1.5, 8.0, 400.0),
            one_joint(2.5, 12.0, 600.0),
        ];
        let names: Vec<String> = vec!["a".into(), "b".into(), "c".into()];
        let width = limits
            .iter()
            .map(|l| 2.0 * ACCELERATION_SHARE * l.acceleration / (JERK_SHARE * l.jerk))
            .fold(0.0, Real::max);
        for cap in [None, Some(1.0)] {
            let options = TimingOptions {
                rate: 100.0,
                speed_cap: cap,
                max_duration: None,
            };
            let mut g = grid(&path, &limits, cap.unwrap_or(1e6));
            let mut profile = optimal(&g, &limits).unwrap();
            let (mut trajectory, _) = sample(&path, &profile, width, 1.0, &options, names.clone()).unwrap();
            let (mut passes, mut partial) = (0, 0);
            for _ in 0..LOCAL_PASSES {
                let Some(lowered) =
                    slow_where_needed(&mut g, &profile, &trajectory, &limits, width, options.rate)
                else {
                    break;
                };
                let whole = optimal(&g, &limits).unwrap();
                let lowered_count = lowered.iter().filter(|&&l| l).count();
                partial += usize::from(lowered_count > 0 && lowered_count < g.s.len() / 2);
                profile = reoptimal(&g, &limits, profile, &lowered).unwrap();
                if let Err(e) = same_bits(&profile, &whole) {
                    panic!("cap {cap:?}, pass {passes}: {e}");
                }
                passes += 1;
                (trajectory, _) = sample(&path, &profile, width, 1.0, &options, names.clone()).unwrap();
            }
            // Not a test of nothing: passes ran, some lowering only part of the grid.
            assert!(
                passes >= 2 && partial >= 1,
                "cap {cap:?}: {passes} passes, {partial} partial"
            );
        }
    }

    #[test]
    fn a_timing_too_long_to_write_is_said_to_be_so() {
        // 10 rad at 1e-4 rad/s: 10⁵ s by hand, 10⁷ samples at 100 Hz — more than are written.
        let s: Vec<Real> = (0..=10).map(Real::from).collect();
        let path = JointPath::new(&s, &s, 1).unwrap();
        let err = parameterize(
            &path,
            vec!["j".into()],
            &[one_joint(1e-4, 1.0, 100.0)],
            &TimingOptions {
                rate: 1000.0,
                speed_cap: None,
                max_duration: None,
            },
        )
        .unwrap_err();
        assert!(err.to_string().contains("would last"), "{err}");
        match err {
            // The velocity share: 10 / 0.97e-4 = 1.031e5 s by hand; within 5 % (the grid's
            // stages and the local slow-down passes lengthen it by about 1 %).
            TrajectoryError::TooLong { duration, rate, .. } => {
                assert_eq!(rate, 1000.0);
                let by_hand = 10.0 / (VELOCITY_SHARE * 1e-4);
                assert!((duration - by_hand).abs() < 0.05 * by_hand, "{duration}");
            }
            other => panic!("{other}"),
        }
    }

    #[test]
    fn a_timing_longer_than_the_bound_is_abandoned_as_too_long() {
        // 2 rad at 0.01 rad/s: ~206 s by hand (the velocity share), writable at 100 Hz. With
        // max_duration 100 s it is too long at once, its duration a lower bound of the
        // unbounded timing's (which is above the bound); with 300 s it is timed as without.
        let s: Vec<Real> = (0..=20).map(|k| Real::from(k) * 0.1).collect();
        let path = JointPath::new(&s, &s, 1).unwrap();
        let limits = [one_joint(0.01, 1.0, 100.0)];
        let time = |max_duration| {
            parameterize(
                &path,
                vec!["j".into()],
                &limits,
                &TimingOptions {
                    rate: 100.0,
                    speed_cap: None,
                    max_duration,
                },
            )
        };
        let full = time(None).unwrap();
        let by_hand = 2.0 / (VELOCITY_SHARE * 0.01);
        assert!(
            (full.duration - by_hand).abs() < 0.05 * by_hand,
            "{}",
            full.duration
        );
        match time(Some(100.0)) {
            Err(TrajectoryError::TooLong { duration, .. }) => {
                assert!(duration > 100.0 && duration <= full.duration, "{duration}");
            }
            other => panic!("{other:?}"),
        }
        let within = time(Some(300.0)).unwrap();
        assert_eq!(within.trajectory.positions, full.trajectory.positions);
    }

    #[test]
    fn a_joint_turning_sharply_slows_the_path_without_stopping_it() {
        // Joint 0 moves along s; joint 1 turns back at s = 0.5 on a parabola,
        // q₁ = β/2 (s − 0.5)², so q₁″ = β everywhere and q₁′ passes through 0. Its
        // acceleration q₁′ s̈ + β ṡ² within 0.9 A needs ṡ² ≤ 0.9 A / β (= 0.09) at the turn
        // (q₁′ = 0), by hand. Near the turn q₁′ is small beside q₁″, the joint's upper line of
        // u steeper than −1/(2Δ): taken greedily, the forward pass arrived at the reachable
        // set's top there and braked to rest within one stage.
        let beta = 100.0;
        let s: Vec<Real> = (0..=100).map(|k| Real::from(k) * 0.01).collect();
        let q: Vec<Real> = s
            .iter()
            .flat_map(|&s| [s, 0.5 * beta * (s - 0.5) * (s - 0.5)])
            .collect();
        let path = JointPath::new(&s, &q, 2).unwrap();
        let limits = [one_joint(1.0, 100.0, 1e4), one_joint(100.0, 10.0, 1e4)];
        let g = grid(&path, &limits, 1e6);
        let p = optimal(&g, &limits).unwrap();
        let cruise = ACCELERATION_SHARE * 10.0 / beta;
        // Never at rest between the ends, never above the turn's bound; over the middle
        // (where q₁′ ≤ 30 lets s̈ reach the bound well before) at it, within the grid's
        // first-order error (u constant on a stage of 1.25 mm): 2 %.
        let n = g.s.len();
        for i in 1..n - 1 {
            let (s, x) = (g.s[i], p.at_grid[i]);
            assert!(x > 0.0 && x <= 1.02 * cruise, "x = {x} at s = {s}");
            if (s - 0.5).abs() < 0.3 {
                assert!((x - cruise).abs() < 0.02 * cruise, "x = {x} at s = {s}");
            }
        }
        // Sampled and checked from the written positions alone: within the limits.
        let rate = 500.0;
        let t = parameterize(
            &path,
            vec!["a".into(), "b".into()],
            &limits,
            &TimingOptions {
                rate,
                speed_cap: None,
                max_duration: None,
            },
        )
        .unwrap();
        let c = check(
            &t.trajectory,
            &limits,
            &CheckOptions {
                rate: Some(rate),
                ..CheckOptions::default()
            },
        );
        assert!(c.ok, "{:?}", c.failures);
    }

    #[test]
    fn a_straight_move_takes_the_trapezoid_time_plus_the_filter() {
        // q(s) = s over 2 rad: time-optimal at shares 0.97 V and 0.9 A is the trapezoid
        // L/v + v/a (by hand: cruise at v after accelerating over v²/2a at each end).
        let s: Vec<Real> = (0..=20).map(|k| Real::from(k) * 0.1).collect();
        let path = JointPath::new(&s, &s, 1).unwrap();
        let l = one_joint(1.0, 2.0, 200.0);
        let rate = 250.0;
        let t = parameterize(
            &path,
            vec!["j".into()],
            &[l],
            &TimingOptions {
                rate,
                speed_cap: None,
                max_duration: None,
            },
        )
        .unwrap();
        let (v, a) = (VELOCITY_SHARE * l.velocity, ACCELERATION_SHARE * l.acceleration);
        let trapezoid = 2.0 / v + v / a;
        // The filter adds its width; the held rests 2 × 2 samples; rounding up to a sample one
        // more; the grid (800 stages of 2.5 mm) shifts the switching points by under 1 %.
        let expected = trapezoid + t.filter_width + 4.0 / rate;
        assert!(
            (t.duration - expected).abs() < 0.01 * expected + 1.0 / rate,
            "{} vs {expected}",
            t.duration
        );
        assert!((t.filter_width - 2.0 * a / (JERK_SHARE * l.jerk)).abs() < 1e-12);
        assert_eq!(t.stretch, 1.0);
        let c = check(
            &t.trajectory,
            &[l],
            &CheckOptions {
                rate: Some(rate),
                ..CheckOptions::default()
            },
        );
        assert!(c.ok, "{:?}", c.failures);
        // Cruising at the velocity share, accelerating at the acceleration share.
        assert!((c.peak_velocity - v).abs() < 1e-3, "{}", c.peak_velocity);
        assert!(
            (c.peak_acceleration - ACCELERATION_SHARE).abs() < 2e-2,
            "{}",
            c.peak_acceleration
        );
        let last = t.trajectory.len() - 1;
        assert_eq!(t.trajectory.positions[0], 0.0);
        assert!((t.trajectory.positions[last] - 2.0).abs() < 1e-12);
    }

    #[test]
    fn a_speed_cap_keeps_the_human_timing_where_the_limits_allow() {
        // s is the human's clock over 3 s, the joint moves 0.2 rad/s: far below its limits, so
        // only the start and the stop (the rest ramps) run slower than the human.
        let s: Vec<Real> = (0..=30).map(|k| Real::from(k) * 0.1).collect();
        let q: Vec<Real> = s.iter().map(|s| 0.2 * s).collect();
        let path = JointPath::new(&s, &q, 1).unwrap();
        let l = one_joint(2.0, 10.0, 1000.0);
        let t = parameterize(
            &path,
            vec!["j".into()],
            &[l],
            &TimingOptions {
                rate: 100.0,
                speed_cap: Some(1.0),
                max_duration: None,
            },
        )
        .unwrap();
        assert!(t.duration > 3.0 && t.duration < 3.2, "{}", t.duration);
        assert!(t.slowed.iter().all(|p| p.limit == "rest"), "{:?}", t.slowed);
        // A joint limited to 0.1 rad/s must take twice the human's time at least.
        let slow = one_joint(0.1, 10.0, 1000.0);
        let t = parameterize(
            &path,
            vec!["j".into()],
            &[slow],
            &TimingOptions {
                rate: 100.0,
                speed_cap: Some(1.0),
                max_duration: None,
            },
        )
        .unwrap();
        assert!(t.duration > 6.0 / VELOCITY_SHARE - 0.1, "{}", t.duration);
        assert!(
            t.slowed
                .iter()
                .any(|p| p.limit == "velocity" && p.joint.as_deref() == Some("j")),
            "{:?}",
            t.slowed
        );
    }

    #[test]
    fn the_spline_is_kept_within_position_limits_between_postures() {
        // Postures that run into a limit and stay: a natural spline through them overshoots.
        let s: Vec<Real> = (0..12).map(Real::from).collect();
        let q = [0.0, 0.3, 0.6, 0.9, 1.0, 1.0, 1.0, 1.0, 0.7, 0.4, 0.1, 0.0];
        let plain = JointPath::new(&s, &q, 1).unwrap();
        let over = (0..11)
            .map(|k| plain.segment_range(s[k], s[k + 1]).1[0])
            .fold(Real::MIN, Real::max);
        assert!(over > 1.0 + 1e-4, "the plain spline overshoots: {over}");
        let l = Limits {
            lower: Some(-1.0),
            upper: Some(1.0),
            ..one_joint(1.0, 1.0, 1.0)
        };
        let kept = JointPath::within_limits(&s, &q, 1, &[l]).unwrap();
        // Dense sampling, independent of the root finding.
        let (mut p, mut v, mut a) = ([0.0], [0.0], [0.0]);
        let mut top = Real::MIN;
        for i in 0..=11_000 {
            kept.spline.eval(Real::from(i) * 1e-3, &mut p, &mut v, &mut a);
            top = top.max(p[0]);
        }
        assert!(top <= 1.0 + 1e-12, "{top}");
    }
}
