//! Experiment B: a static and a moving convex obstacle, avoided by a route planned ahead.
//!
//! The paper predicts the DMP over the next 10 steps from the latest state and pushes the
//! predicted points out of the obstacles. Done that way, the referring point is a function of
//! the state it steers: it switches on with a corner where an obstacle comes in range, stalls
//! against an obstacle the prediction runs into (a point pushed out radially does not move
//! while the prediction heads at the obstacle's centre), and the deflected DMP never returns
//! to its route (a DMP perturbed in velocity carries the perturbation on: the route drifted
//! 3 cm off). Here the prediction is the plain DMP's own over the whole route, with the
//! obstacles where they will be (the moving one's velocity is known, as in the paper), and
//! the referring path is planned once, before the rollout: the plain DMP's positions `p_k`
//! moved by a displacement `s_k`, zero at the start and at the goal, that
//! - keeps every `p_k + s_k` at least `h + c` from every obstacle at time `t_k` (`h` the
//!   margin, `c` a clearance), and
//! - changes the plain path's steps least. Write the displaced step `k` as `ℓ_k ((1 + u_k)
//!   t_k + w_k n_k)` in the plain step's frame (`ℓ_k` its length, `t_k` along, `n_k`
//!   across); its length over the plain one's is `g_k = |(1 + u_k, w_k)|` and its turn from
//!   it `φ_k = atan2(w_k, 1 + u_k)`. From one sample to the next the displaced path's
//!   relative change of step length differs from the plain one's by `Δ log g` (to first
//!   order) and its turn by `Δφ`. The planner minimises `Σ (Δ log g / β_c)² + (Δφ / β_t)²`,
//!   the budgets `β` being what the plain path leaves of [`CHANGE_BUDGET`] and
//!   [`TURN_BUDGET`] at that sample (where the plain DMP slows or turns sharply by itself —
//!   its start from rest, the via point — the displacement is held steady); the turn budget is
//!   further scaled by the steps' length over the longest step's, so that the route bends per
//!   unit of length, not per sample (else it would turn on the spot where the DMP slows); plus
//!   [`DEPARTURE_WEIGHT`] `Σ (u² + w²)`, which keeps each step near the plain one's
//!   direction and pace, and [`RETURN_WEIGHT`] `Σ |s|²`, which brings the route back to the
//!   plain one. The displacement starts and ends at rest (`u = w = 0` on the first and last
//!   steps), so that the referring velocity is the plain DMP's there.
//!
//! A sequence of QPs in `(u, w, s)` solved by Clarabel ([`plan_displacement`]): each
//! linearises `log g` and `φ` at the previous displacement (Gauss–Newton) and keeps each point
//! on the far side of a line that has the obstacle on its other side, `h + c` away (the
//! tangent at the obstacle's point nearest the previous point, or across the direction the
//! route passes it where the previous point is inside). Every round's displacement is therefore
//! clear of the obstacles; the rounds only make it smoother.
//!
//! The referring point is `p_k + s_k`, its velocity and acceleration the plain DMP's plus the
//! displacement's central differences: anything within `h` of it stays at least `c` from the
//! obstacles (the distance to a convex set is 1-Lipschitz). Where the displacement is below
//! [`ACTIVE_SHIFT`] the constraint is off and the DMP runs. This departs from the paper's
//! online prediction; the obstacles' course being known, nothing is lost, and the route is
//! smooth.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

use crate::blf::{constrained_rollout, BlfGains, BlfWorkspace, Constraint, RefSample, Reference};
use crate::dmp::{DmpState, Rollout, Trajectory};
use crate::obstacle::scenes::learn;
use crate::obstacle::{
    count_violations, listed, pair_figures, synthetic_demos, Measured, Obstacle, ObstacleError,
    ObstacleFigures, ObstacleRun, Path2, GOAL, START,
};
use crate::Real;

/// Margin of Exp. B (cm).
pub const MOVING_MARGIN: Real = 0.8;
/// Clearance kept beyond the margin (cm).
pub const CLEARANCE: Real = 0.25;
/// Half the chord over which the plain path's direction is taken where it passes an
/// obstacle (cm).
const TANGENT_CHORD: Real = 1.0;
/// Number of steps of the experiment.
pub const STEPS: usize = 200;
/// Motion of the moving obstacle per step (cm), as in the paper.
pub const STEP_VELOCITY: [Real; 2] = [0.005, 0.006];
/// The turn per sample (degrees) the route is planned to stay within, with what the plain DMP
/// turns itself.
pub(super) const TURN_BUDGET: Real = 15.0;
/// The relative change of step length per sample the route is planned to stay within.
pub(super) const CHANGE_BUDGET: Real = 0.25;
/// What the displacement may still add where the plain DMP alone uses up a budget: 0.05° and
/// 0.002.
const LEAST_BUDGET: (Real, Real) = (0.05, 0.002);
/// The turn budget of a pair of steps is scaled by their length over the longest step's, down
/// to this (it bounds the weights' range).
const MIN_TURN_SCALE: Real = 1e-2;
/// Weight of `Σ |s|²` (cm⁻²) against the steps' changes: how firmly the route returns to the
/// plain one.
pub(super) const RETURN_WEIGHT: Real = 1e-2;
/// Weight of `Σ (u² + w²)`: how firmly each step keeps the plain one's direction and pace (a
/// displacement that turns and stretches every step alike costs nothing else, and drifts).
const DEPARTURE_WEIGHT: Real = 0.1;
/// Weight of `Σ |(u, w) − (u, w)_before|²` in a round: how far one Gauss–Newton step may go.
const PROXIMAL_WEIGHT: Real = 1e-2;
/// A displacement below this (cm) leaves the constraint off.
pub(super) const ACTIVE_SHIFT: Real = 1e-6;
/// Rounds of planning, at most; they stop once no point moves by more than [`SETTLED`].
const ROUNDS: usize = 8;
/// See [`ROUNDS`] (cm).
const SETTLED: Real = 1e-5;

/// The referring path of Exp. B: the plain DMP moved by the planned displacement.
struct Displaced<'a> {
    plan: &'a Rollout,
    /// The plain DMP.
    plain: &'a Trajectory,
    /// The displacement at every sample (cm).
    offsets: Vec<[Real; 2]>,
}

/// The plain path's steps as the planner sees them: per step its length, unit direction and
/// normal; per pair of consecutive steps what it leaves of the budgets.
struct PlainSteps {
    length: Vec<Real>,
    along: Vec<[Real; 2]>,
    across: Vec<[Real; 2]>,
    /// Per pair, what is left of ([`TURN_BUDGET`] in radians, [`CHANGE_BUDGET`]).
    budget: Vec<(Real, Real)>,
}

impl PlainSteps {
    fn new(xy: &[[Real; 2]]) -> Self {
        // Lengths, and per pair of steps the turn (degrees) and change of length, as the
        // smoothness figures measure them.
        let (length, pairs) = pair_figures(xy);
        let (along, across): (Vec<[Real; 2]>, Vec<[Real; 2]>) = xy
            .windows(2)
            .zip(&length)
            .map(|(w, &l)| {
                let t = if l > 0.0 {
                    [(w[1][0] - w[0][0]) / l, (w[1][1] - w[0][1]) / l]
                } else {
                    [0.0; 2]
                };
                (t, [-t[1], t[0]])
            })
            .unzip();
        let (least_turn, least_change) = (LEAST_BUDGET.0.to_radians(), LEAST_BUDGET.1);
        let longest = length.iter().copied().fold(0.0, Real::max);
        let budget = pairs
            .iter()
            .enumerate()
            .map(|(k, pair)| {
                let Some((turn, change)) = *pair else {
                    return (TURN_BUDGET.to_radians(), CHANGE_BUDGET);
                };
                // The turn allowed per unit of length, not per sample: where the DMP slows
                // (the via point) the route must not turn on the spot.
                let per_length = (0.5 * (length[k] + length[k + 1]) / longest).clamp(MIN_TURN_SCALE, 1.0);
                (
                    (TURN_BUDGET - turn).to_radians().max(least_turn) * per_length,
                    (CHANGE_BUDGET - change).max(least_change),
                )
            })
            .collect();
        Self {
            length,
            along,
            across,
            budget,
        }
    }
}

/// A line keeping a point clear of an obstacle: `normal · x ≥ offset`.
#[derive(Debug, Clone, Copy)]
struct Side {
    normal: [Real; 2],
    offset: Real,
}

/// The line that keeps points `h + c` from `obstacle` at time `t`, chosen at the point `p`:
/// the obstacle's tangent at its point nearest `p`, moved out by `h + c` (the obstacle is
/// convex, so it lies wholly on the tangent's other side); where `p` is inside, the line across
/// `away` beyond the obstacle's farthest point that way.
fn side(obstacle: &Obstacle, p: [Real; 2], away: [Real; 2], t: Real) -> Side {
    let reach = MOVING_MARGIN + CLEARANCE;
    let (d, nearest) = obstacle.distance(p, t);
    let dot = |a: [Real; 2], b: [Real; 2]| a[0] * b[0] + a[1] * b[1];
    if d > 1e-9 {
        let normal = [(p[0] - nearest[0]) / d, (p[1] - nearest[1]) / d];
        Side {
            normal,
            offset: dot(normal, nearest) + reach,
        }
    } else {
        let far = obstacle
            .vertices_at(t)
            .iter()
            .map(|&v| dot(away, v))
            .fold(Real::NEG_INFINITY, Real::max);
        Side {
            normal: away,
            offset: far + reach,
        }
    }
}

/// One round of planning (see the module docs): the displacement that changes the plain
/// path's steps least, its step changes linearised at `(u, w)` of the round before, each
/// point on its `sides`' far sides.
///
/// One sparse QP: variables `(u_j, w_j)` per step and `s_k` per sample, solved by Clarabel
/// (with its equilibration: the budgets' weights span five orders of magnitude).
///
/// Kept whole: the QP's row blocks (end points, sides, turn and length budgets) are built in
/// one pass that shares their column and row index arithmetic.
///
/// # Errors
/// [`ObstacleError::NoRoute`] when Clarabel finds no solution.
fn plan_round(
    steps: &PlainSteps,
    plain: &[[Real; 2]],
    sides: &[Vec<Side>],
    before: &[[Real; 2]],
) -> Result<Vec<[Real; 2]>, ObstacleError> {
    let n = plain.len();
    let m = n - 1;
    let (uw, s) = (
        |j: usize, c: usize| 2 * j + c,
        |k: usize, c: usize| 2 * m + 2 * k + c,
    );
    let vars = 2 * m + 2 * n;
    // Per step, (log g, φ) as affine functions of (u, w), tangent at the round before:
    // [constant, ∂/∂u, ∂/∂w] for each.
    let channels: Vec<[[Real; 3]; 2]> = before
        .iter()
        .map(|&[u0, w0]| {
            let (x, y) = (1.0 + u0, w0);
            let g2 = x * x + y * y;
            let (lu, lw, pu, pw) = (x / g2, y / g2, -y / g2, x / g2);
            [
                [0.5 * g2.ln() - lu * u0 - lw * w0, lu, lw],
                [y.atan2(x) - pu * u0 - pw * w0, pu, pw],
            ]
        })
        .collect();
    let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
    let mut q = vec![0.0; vars];
    let mut p = |i: usize, j: usize, v: Real| {
        pi.push(i.min(j));
        pj.push(i.max(j));
        pv.push(v);
    };
    // (Δ log g / change budget)² + (Δφ / turn budget)², one pair of steps at a time.
    for (k, &(turn, change)) in steps.budget.iter().enumerate() {
        for (ch, budget) in [(0, change), (1, turn)] {
            let (a, b) = (channels[k][ch], channels[k + 1][ch]);
            let d = (b[0] - a[0]) / budget;
            let row = [
                (uw(k, 0), -a[1] / budget),
                (uw(k, 1), -a[2] / budget),
                (uw(k + 1, 0), b[1] / budget),
                (uw(k + 1, 1), b[2] / budget),
            ];
            for (i, &(vi, ci)) in row.iter().enumerate() {
                q[vi] += 2.0 * d * ci;
                for &(vj, cj) in &row[i..] {
                    p(vi, vj, 2.0 * ci * cj);
                }
            }
        }
    }
    for (j, b) in before.iter().enumerate() {
        for c in 0..2 {
            p(uw(j, c), uw(j, c), 2.0 * (DEPARTURE_WEIGHT + PROXIMAL_WEIGHT));
            q[uw(j, c)] -= 2.0 * PROXIMAL_WEIGHT * b[c];
        }
    }
    for k in 0..n {
        for c in 0..2 {
            p(s(k, c), s(k, c), 2.0 * RETURN_WEIGHT);
        }
    }
    let (mut ai, mut aj, mut av, mut rhs) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut row = |entries: &[(usize, Real)], value: Real| {
        let r = rhs.len();
        for &(j, v) in entries {
            ai.push(r);
            aj.push(j);
            av.push(v);
        }
        rhs.push(value);
    };
    // Equalities: zero at the start and the goal; s_{k+1} − s_k = ℓ_k (u_k t_k + w_k n_k).
    for c in 0..2 {
        row(&[(s(0, c), 1.0)], 0.0);
        row(&[(s(n - 1, c), 1.0)], 0.0);
        row(&[(uw(0, c), 1.0)], 0.0);
        row(&[(uw(m - 1, c), 1.0)], 0.0);
    }
    for k in 0..m {
        let (l, t, nn) = (steps.length[k], steps.along[k], steps.across[k]);
        for c in 0..2 {
            row(
                &[
                    (s(k + 1, c), 1.0),
                    (s(k, c), -1.0),
                    (uw(k, 0), -l * t[c]),
                    (uw(k, 1), -l * nn[c]),
                ],
                0.0,
            );
        }
    }
    let equalities = 8 + 2 * m;
    // Inequalities (A x ≤ rhs): every point on its sides' far sides, and along the plain
    // step the displaced one goes at least half as far (no stall, no loop).
    for obstacle in sides {
        for (k, side) in obstacle.iter().enumerate() {
            let [a, b] = side.normal;
            row(
                &[(s(k, 0), -a), (s(k, 1), -b)],
                a * plain[k][0] + b * plain[k][1] - side.offset,
            );
        }
    }
    for j in 0..m {
        row(&[(uw(j, 0), -1.0)], 0.5);
    }
    let pm = CscMatrix::new_from_triplets(vars, vars, pi, pj, pv);
    let am = CscMatrix::new_from_triplets(rhs.len(), vars, ai, aj, av);
    let cones = [
        SupportedConeT::ZeroConeT(equalities),
        SupportedConeT::NonnegativeConeT(rhs.len() - equalities),
    ];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .max_iter(200)
        .build()
        .unwrap_or_default();
    let fail = |reason: String| ObstacleError::NoRoute { reason };
    let mut solver = DefaultSolver::new(&pm, &q, &am, &rhs, &cones, settings)
        .map_err(|err| fail(format!("the planner's QP could not be set up ({err:?})")))?;
    solver.solve();
    let status = solver.solution.status;
    if !matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved) {
        return Err(fail(format!("the planner's QP ended {status:?}")));
    }
    let x = &solver.solution.x;
    let offsets: Vec<[Real; 2]> = (0..n).map(|k| [x[s(k, 0)], x[s(k, 1)]]).collect();
    // Reduced accuracy is accepted only when every point is on its sides' far sides to 1e-7.
    let clear = sides.iter().all(|obstacle| {
        obstacle.iter().enumerate().all(|(k, side)| {
            let [a, b] = side.normal;
            a * (plain[k][0] + offsets[k][0]) + b * (plain[k][1] + offsets[k][1]) >= side.offset - 1e-7
        })
    });
    if clear {
        Ok(offsets)
    } else {
        Err(fail(format!(
            "the planner's QP ended {status:?} short of the obstacles' sides"
        )))
    }
}

/// The displacement of the plain path (see the module docs): rounds of [`plan_round`], each
/// with the sides and the linearisation taken at the round before, from the plain path itself.
///
/// # Errors
/// [`ObstacleError::NoRoute`] when a round's QP has no solution.
fn plan_displacement(
    obstacles: &[Obstacle],
    away: &[[Real; 2]],
    plain: &[[Real; 2]],
    times: &[Real],
) -> Result<Vec<[Real; 2]>, ObstacleError> {
    let steps = PlainSteps::new(plain);
    let (n, m) = (plain.len(), plain.len() - 1);
    let mut offsets = vec![[0.0; 2]; n];
    for _ in 0..ROUNDS {
        let sides: Vec<Vec<Side>> = obstacles
            .iter()
            .zip(away)
            .map(|(obstacle, &e)| {
                (0..n)
                    .map(|k| {
                        let p = [plain[k][0] + offsets[k][0], plain[k][1] + offsets[k][1]];
                        side(obstacle, p, e, times[k])
                    })
                    .collect()
            })
            .collect();
        // (u, w) of the displacement: its step in the plain step's frame, per unit length.
        let before: Vec<[Real; 2]> = (0..m)
            .map(|j| {
                let l = steps.length[j];
                if l > 0.0 {
                    let d = [
                        offsets[j + 1][0] - offsets[j][0],
                        offsets[j + 1][1] - offsets[j][1],
                    ];
                    let (t, c) = (steps.along[j], steps.across[j]);
                    [(d[0] * t[0] + d[1] * t[1]) / l, (d[0] * c[0] + d[1] * c[1]) / l]
                } else {
                    [0.0; 2]
                }
            })
            .collect();
        let next = plan_round(&steps, plain, &sides, &before)?;
        let moved = next
            .iter()
            .zip(&offsets)
            .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]))
            .fold(0.0, Real::max);
        offsets = next;
        if moved < SETTLED {
            break;
        }
    }
    Ok(offsets)
}

impl Displaced<'_> {
    /// The displacement at step `k` (none before the start; the last one's after the end).
    fn offset(&self, k: isize) -> [Real; 2] {
        if k < 0 {
            [0.0; 2]
        } else {
            self.offsets[(k as usize).min(self.offsets.len() - 1)]
        }
    }
}

impl Reference for Displaced<'_> {
    fn dim(&self) -> usize {
        2
    }

    fn sample(&mut self, t: Real, _state: &DmpState, out: &mut RefSample) -> bool {
        let dt = self.plan.dt;
        let last = self.plain.len() - 1;
        let k = ((t / dt).round().max(0.0) as usize).min(last);
        let i = k as isize;
        let (s0, s1, s2) = (self.offset(i - 1), self.offset(i), self.offset(i + 1));
        for q in 0..2 {
            out.pos[q] = self.plain.position(k)[q] + s1[q];
            out.vel[q] = self.plain.velocity(k)[q] + (s2[q] - s0[q]) / (2.0 * dt);
            out.acc[q] = self.plain.acceleration(k)[q] + (s2[q] - 2.0 * s1[q] + s0[q]) / (dt * dt);
        }
        (i - 1..=i + 2).any(|j| {
            let s = self.offset(j);
            s[0].hypot(s[1]) > ACTIVE_SHIFT
        })
    }
}

/// A regular polygon of `sides` vertices on a circle of `radius` around `centre`.
fn regular(centre: [Real; 2], radius: Real, sides: usize, turn: Real) -> Vec<[Real; 2]> {
    (0..sides)
        .map(|i| {
            let a = turn + 2.0 * std::f64::consts::PI * i as Real / sides as Real;
            [centre[0] + radius * a.cos(), centre[1] + radius * a.sin()]
        })
        .collect()
}

/// The obstacles of Exp. B, placed on the plain DMP's route so that it would run into each:
/// a static pentagon where a quarter of the route is done, and a quadrangle moving at
/// [`STEP_VELOCITY`] per step that reaches the route at two thirds, each centred 0.4 cm to the
/// side of the route with a 0.8 cm circumradius (the plain path cuts about 0.3 cm into them).
pub fn moving_obstacles(plain: &crate::dmp::Trajectory, dt: Real) -> Result<Vec<Obstacle>, ObstacleError> {
    let n = plain.len();
    let beside = |k: usize, offset: Real| {
        let (a, b) = (plain.position(k - 1), plain.position(k + 1));
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let l = (dx * dx + dy * dy).sqrt().max(1e-12);
        let p = plain.position(k);
        [p[0] - offset * dy / l, p[1] + offset * dx / l]
    };
    // Where along the route: by arc length, since the DMP lingers near the via point and goal.
    let mut arc = vec![0.0; n];
    for k in 1..n {
        let (a, b) = (plain.position(k - 1), plain.position(k));
        arc[k] = arc[k - 1] + ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
    }
    let at = |f: Real| {
        arc.iter()
            .position(|&s| s >= f * arc[n - 1])
            .unwrap_or(n / 2)
            .clamp(1, n - 2)
    };
    let (k1, k2) = (at(0.25), at(0.68));
    let v = [STEP_VELOCITY[0] / dt, STEP_VELOCITY[1] / dt];
    let c2 = beside(k2, -0.4);
    let t2 = plain.times[k2];
    Ok(vec![
        Obstacle::new("static", &regular(beside(k1, 0.4), 0.8, 5, 0.3), [0.0; 2])?,
        // Centred at c2 when the plain DMP passes, so at c2 − v t2 at the start.
        Obstacle::new(
            "moving",
            &regular([c2[0] - v[0] * t2, c2[1] - v[1] * t2], 0.8, 4, 0.2),
            v,
        )?,
    ])
}

/// Per obstacle, the side the route passes it on: the plain path's normal (over a chord of
/// `TANGENT_CHORD` of arc length either side, as its direction where the sub-skills meet is
/// not that of one sample) at the sample nearest the obstacle, turned away from the obstacle's
/// centre there. `dt`: the time between the samples of `plain_xy`.
fn passing_sides(plain_xy: &[[Real; 2]], obstacles: &[Obstacle], dt: Real) -> Vec<[Real; 2]> {
    let n = plain_xy.len();
    // The plain path's normal over a chord of TANGENT_CHORD of arc length either side (its
    // direction where the sub-skills meet is not that of one sample).
    let mut arc = vec![0.0; n];
    for k in 1..n {
        let (a, b) = (plain_xy[k - 1], plain_xy[k]);
        arc[k] = arc[k - 1] + (b[0] - a[0]).hypot(b[1] - a[1]);
    }
    let normal = |k: usize| {
        let back = arc
            .partition_point(|&s| s < arc[k] - TANGENT_CHORD)
            .min(k.saturating_sub(1));
        let ahead = arc
            .partition_point(|&s| s <= arc[k] + TANGENT_CHORD)
            .max(k + 1)
            .min(n - 1);
        let (a, b) = (plain_xy[back], plain_xy[ahead]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let l = dx.hypot(dy);
        if l > 1e-12 {
            [-dy / l, dx / l]
        } else {
            [0.0, 1.0]
        }
    };
    let time = |k: usize| k as Real * dt;
    obstacles
        .iter()
        .map(|o| {
            let k = (0..n)
                .min_by(|&a, &b| {
                    o.distance(plain_xy[a], time(a))
                        .0
                        .total_cmp(&o.distance(plain_xy[b], time(b)).0)
                })
                .unwrap_or(0);
            let c = o.centre(time(k));
            let (p, m) = (plain_xy[k], normal(k));
            if (c[0] - p[0]) * m[0] + (c[1] - p[1]) * m[1] > 0.0 {
                [-m[0], -m[1]]
            } else {
                m
            }
        })
        .collect()
}

/// Runs Exp. B with demonstrations generated from `seed`.
///
/// # Errors
/// DMP or BLF failures.
pub fn moving_scenario(seed: u64) -> Result<ObstacleRun, ObstacleError> {
    let demos = synthetic_demos(5, seed);
    // One DMP over the whole route: sub-skill 2 follows sub-skill 1 in time.
    let whole: Vec<(Vec<Real>, Vec<Real>)> = demos
        .iter()
        .map(|d| {
            let mut t = d.times1.clone();
            let t1 = t[t.len() - 1];
            t.extend(d.times2.iter().skip(1).map(|x| x + t1));
            let mut p = d.path1.clone();
            p.extend(d.path2.iter().skip(2));
            (t, p)
        })
        .collect();
    let pairs: Vec<(&[Real], &[Real])> = whole.iter().map(|(t, p)| (t.as_slice(), p.as_slice())).collect();
    let dmp = learn(&pairs)?;
    // 200 steps over 2 τ: the route, then as long again to settle on the goal.
    let duration = 2.0 * dmp.tau;
    let plan = Rollout {
        start: START.to_vec(),
        goal: GOAL.to_vec(),
        tau: dmp.tau,
        dt: duration / STEPS as Real,
        duration,
    };
    let plain_tr = dmp.rollout(&plan)?;
    let obstacles = moving_obstacles(&plain_tr, plan.dt)?;
    let plain_xy: Vec<[Real; 2]> = (0..plain_tr.len())
        .map(|k| [plain_tr.position(k)[0], plain_tr.position(k)[1]])
        .collect();
    let away = passing_sides(&plain_xy, &obstacles, plan.dt);
    let times: Vec<Real> = (0..plain_xy.len()).map(|k| k as Real * plan.dt).collect();
    let mut reference = Displaced {
        plan: &plan,
        plain: &plain_tr,
        offsets: plan_displacement(&obstacles, &away, &plain_xy, &times)?,
    };
    let mut ws = BlfWorkspace::new(&dmp);
    let out = constrained_rollout(
        &dmp,
        &plan,
        &Constraint::within(MOVING_MARGIN),
        &mut reference,
        &BlfGains::default(),
        &mut ws,
    )?;
    let constrained = Path2::from_trajectory(&out.trajectory);
    let plain = Path2::from_trajectory(&plain_tr);
    let violations = count_violations(&constrained, &out.reference, &out.constrained, MOVING_MARGIN);
    let reference_path = Path2::reference_of(&out, 0.0);
    let snapshots = [0.0, 0.5, 1.0]
        .iter()
        .map(|f| {
            let t = f * duration;
            (t, obstacles[1].vertices_at(t))
        })
        .collect();
    Ok(ObstacleRun {
        figures: ObstacleFigures::measure(&Measured {
            scenario: "moving",
            margin: MOVING_MARGIN,
            gamma: dmp.settings.gamma,
            constrained: &constrained,
            plain: &plain,
            reference: &reference_path,
            obstacles: &obstacles,
            constrained_flags: &out.constrained,
            violations,
        }),
        demos: whole
            .iter()
            .map(|(t, p)| Path2 {
                t: t.clone(),
                xy: p.chunks_exact(2).map(|c| [c[0], c[1]]).collect(),
            })
            .collect(),
        plain,
        constrained,
        reference: reference_path,
        constraint_points: Vec::new(),
        extended: None,
        active: out.constrained.clone(),
        obstacles: listed(&obstacles),
        snapshots,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn a_side_keeps_every_point_beyond_it_clear_of_the_obstacle() {
        // Points on the far side of the line are at least h + c from the obstacle: checked
        // by the obstacle's own distance at points along the line and beyond it.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(15);
        let reach = MOVING_MARGIN + CLEARANCE;
        for _ in 0..200 {
            let sides = rng.random_range(3..7);
            let shape = regular(
                [0.0, 0.0],
                rng.random_range(0.3..1.5),
                sides,
                rng.random_range(0.0..1.0),
            );
            let obstacle = Obstacle::new("o", &shape, [rng.random_range(-1.0..1.0), 0.3]).unwrap();
            let t = rng.random_range(0.0..2.0);
            let p = [rng.random_range(-4.0..4.0), rng.random_range(-4.0..4.0)];
            let a: Real = rng.random_range(0.0..6.3);
            let s = side(&obstacle, p, [a.cos(), a.sin()], t);
            let foot = [s.normal[0] * s.offset, s.normal[1] * s.offset];
            for i in -20..=20 {
                for beyond in [0.0, 0.1, 1.0] {
                    let l = i as Real * 0.5;
                    let x = [
                        foot[0] - l * s.normal[1] + beyond * s.normal[0],
                        foot[1] + l * s.normal[0] + beyond * s.normal[1],
                    ];
                    let d = obstacle.distance(x, t).0;
                    // parry's distance is exact to rounding.
                    assert!(d >= reach + beyond - 1e-9, "{d} at {x:?}, {p:?}");
                }
            }
        }
    }

    #[test]
    fn without_obstacles_the_route_is_the_plain_one() {
        let plain: Vec<[Real; 2]> = (0..101)
            .map(|k| [k as Real * 0.1, (k as Real * 0.05).sin()])
            .collect();
        let times: Vec<Real> = (0..101).map(|k| k as Real * 0.01).collect();
        let offsets = plan_displacement(&[], &[], &plain, &times).unwrap();
        // Solver tolerance.
        assert!(offsets.iter().all(|s| s[0].hypot(s[1]) < 1e-8), "{offsets:?}");
    }

    #[test]
    fn a_straight_route_through_a_block_bends_round_it_smoothly() {
        // A straight line at constant speed straight through a square: the displaced route
        // keeps h + c from it at every sample (the obstacle's own distance), turns by at most
        // 15° and changes its step by at most 25 % per sample (the plain line by neither),
        // and starts and ends where the line does.
        let plain: Vec<[Real; 2]> = (0..201).map(|k| [k as Real * 0.05, 0.0]).collect();
        let times: Vec<Real> = (0..201).map(|k| k as Real * 0.01).collect();
        let square = Obstacle::new("block", &regular([5.0, 0.2], 0.8, 4, 0.3), [0.0; 2]).unwrap();
        let offsets =
            plan_displacement(std::slice::from_ref(&square), &[[0.0, -1.0]], &plain, &times).unwrap();
        let route: Vec<[Real; 2]> = plain
            .iter()
            .zip(&offsets)
            .map(|(p, s)| [p[0] + s[0], p[1] + s[1]])
            .collect();
        let reach = MOVING_MARGIN + CLEARANCE;
        for (k, p) in route.iter().enumerate() {
            // The QP's tolerance.
            assert!(square.distance(*p, times[k]).0 >= reach - 1e-6, "sample {k}");
        }
        assert!(offsets[0][0].hypot(offsets[0][1]) < 1e-9);
        assert!(offsets[200][0].hypot(offsets[200][1]) < 1e-9);
        // It passed below the block, the side asked for.
        assert!(route[100][1] < -1.0, "{:?}", route[100]);
        for (k, pair) in pair_figures(&route).1.into_iter().enumerate() {
            let (turn, change) = pair.expect("the route moves at every step");
            assert!(turn <= 15.0 && change <= 0.25, "pair {k}: {turn}°, {change}");
        }
    }
}
