//! Experiment B: a static and a moving convex obstacle, avoided online.
//!
//! The paper predicts the DMP over the next 10 steps from the latest state and pushes the
//! predicted points out of the obstacles. Done that way, the referring point is a function of
//! the state it steers: it switches on with a corner where an obstacle comes in range, stalls
//! against an obstacle the prediction runs into (a point pushed out radially does not move
//! while the prediction heads at the obstacle's centre), and the deflected DMP never returns
//! to its route (a DMP perturbed in velocity carries the perturbation on: the route drifted
//! 3 cm off). Here the prediction is the plain DMP's own, over a window of the prediction
//! horizon (10 steps) on either side of the current step, with the obstacles where they will
//! be: for each obstacle, the *need* at a step is how far the plain position must move along
//! a fixed direction (across the plain path where it passes nearest the obstacle, away from
//! its centre) to be `h + c` from the obstacle (`h` the margin, `c` a clearance); the *shift*
//! is the largest need within the window, weighted by `1 − smoothstep` of its distance in
//! steps, so that it rises before the obstacle and falls after it smoothly and is never less
//! than the need at the step itself. The referring point is the plain position moved by the
//! shifts: anything within `h` of it stays at least `c` from the obstacles (the distance to a
//! convex set is 1-Lipschitz), and it rejoins the plain route once they are passed. `ẋ^c`
//! and `ẍ^c` come from second-order differences of the next referring points. Where no
//! obstacle needs a shift within the window, the constraint is off and the DMP runs.

use crate::blf::{constrained_rollout, BlfGains, BlfWorkspace, Constraint, RefSample, Reference};
use crate::dmp::{Demo, Dmp, DmpState, Rollout};
use crate::obstacle::scenes::settings;
use crate::obstacle::{
    count_violations, min_distance, synthetic_demos, Obstacle, ObstacleError, ObstacleFigures, ObstacleRun,
    Path2, GOAL, START,
};
use crate::Real;

/// Margin of Exp. B (cm).
pub const MOVING_MARGIN: Real = 0.8;
/// Clearance kept beyond the margin (cm).
pub const CLEARANCE: Real = 0.25;
/// Prediction horizon (steps): the window the shifts are blended over, on either side.
pub const HORIZON: usize = 10;
/// Half the chord over which the plain path's direction is taken where it passes an
/// obstacle (cm).
const TANGENT_CHORD: Real = 1.0;
/// Number of steps of the experiment.
pub const STEPS: usize = 200;
/// Motion of the moving obstacle per step (cm), as in the paper.
pub const STEP_VELOCITY: [Real; 2] = [0.005, 0.006];

/// The online referring path of Exp. B.
struct Predictor<'a> {
    plan: &'a Rollout,
    /// Referring points at t, t + dt, t + 2 dt.
    pts: [[Real; 2]; 3],
    /// The plain DMP's positions at every step.
    plain: Vec<[Real; 2]>,
    /// Per obstacle, the unit direction the route is moved in to pass it: across the plain
    /// path where it passes nearest the obstacle, away from the obstacle's centre.
    away: Vec<[Real; 2]>,
    /// Per obstacle and step, how far the plain position must move along `away` to be clear
    /// of it ([`need`]; the plain path and the obstacles' motion are known in advance).
    needs: Vec<Vec<Real>>,
}

/// How far `p` must move along the unit direction `e` to be [`MOVING_MARGIN`] +
/// [`CLEARANCE`] from `obstacle` at time `t` (by bisection: along a line the distance to a
/// convex set is convex); 0 when it is that far already.
fn need(obstacle: &Obstacle, p: [Real; 2], e: [Real; 2], t: Real) -> Real {
    let reach = MOVING_MARGIN + CLEARANCE;
    if obstacle.distance(p, t).0 >= reach {
        return 0.0;
    }
    let at = |s: Real| obstacle.distance([p[0] + s * e[0], p[1] + s * e[1]], t).0;
    let mut hi = reach + 1.0;
    while at(hi) < reach && hi < 1e3 {
        hi *= 2.0;
    }
    let mut lo = 0.0;
    for _ in 0..50 {
        let mid = 0.5 * (lo + hi);
        if at(mid) < reach {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

impl Predictor<'_> {
    /// The need of obstacle `o` at step `k` (the last step's past the end).
    fn need(&self, o: usize, k: usize) -> Real {
        let needs = &self.needs[o];
        needs[k.min(needs.len() - 1)]
    }

    /// The shift away from obstacle `o` at step `k`: the largest need within [`HORIZON`] steps
    /// on either side, weighted by `1 − smoothstep` of how far it is (all of it at `k`, none
    /// at the window's ends). It rises before the obstacle is reached and falls after it is
    /// passed, smoothly, and is never less than the need at `k` itself.
    fn shift(&self, o: usize, k: usize) -> Real {
        (0..=2 * HORIZON)
            .filter_map(|j| (k + j).checked_sub(HORIZON))
            .map(|m| {
                let u = (m as Real - k as Real).abs() / HORIZON as Real;
                self.need(o, m) * (1.0 - u * u * (3.0 - 2.0 * u))
            })
            .fold(0.0, Real::max)
    }

    /// The referring point at step `k`: the plain DMP's position moved away from each
    /// obstacle by its shift.
    fn point(&self, k: usize) -> [Real; 2] {
        let mut p = self.plain[k.min(self.plain.len() - 1)];
        for (o, e) in self.away.iter().enumerate() {
            let s = self.shift(o, k);
            p = [p[0] + s * e[0], p[1] + s * e[1]];
        }
        p
    }
}

impl Reference for Predictor<'_> {
    fn dim(&self) -> usize {
        2
    }

    fn sample(&mut self, t: Real, _state: &DmpState, out: &mut RefSample) -> bool {
        let dt = self.plan.dt;
        let k = (t / dt).round().max(0.0) as usize;
        for i in 0..3 {
            self.pts[i] = self.point(k + i);
        }
        let active = (0..self.needs.len()).any(|o| {
            (0..=2 * HORIZON)
                .filter_map(|j| (k + j).checked_sub(HORIZON))
                .any(|m| self.need(o, m) > 0.0)
        });
        let [p0, p1, p2] = self.pts;
        for q in 0..2 {
            out.pos[q] = p0[q];
            out.vel[q] = (-3.0 * p0[q] + 4.0 * p1[q] - p2[q]) / (2.0 * dt);
            out.acc[q] = (p0[q] - 2.0 * p1[q] + p2[q]) / (dt * dt);
        }
        active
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
    let d: Vec<Demo<'_>> = whole
        .iter()
        .map(|(t, p)| Demo {
            times: t,
            positions: p,
            weights: None,
        })
        .collect();
    let dmp = Dmp::learn(&d, 2, settings())?;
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
    let time = |k: usize| k as Real * plan.dt;
    let away: Vec<[Real; 2]> = obstacles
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
        .collect();
    let needs = obstacles
        .iter()
        .zip(&away)
        .map(|(o, &e)| (0..n).map(|k| need(o, plain_xy[k], e, time(k))).collect())
        .collect();
    let mut reference = Predictor {
        plan: &plan,
        pts: [[0.0; 2]; 3],
        plain: plain_xy,
        away,
        needs,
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
    let (min_d, nearest) = min_distance(&constrained, &obstacles);
    let (plain_min, _) = min_distance(&plain, &obstacles);
    let (violations, max_dev) =
        count_violations(&constrained, &out.reference, &out.constrained, MOVING_MARGIN);
    let reference_path = Path2::reference_of(&out, 0.0);
    let snapshots = [0.0, 0.5, 1.0]
        .iter()
        .map(|f| {
            let t = f * duration;
            (t, obstacles[1].vertices_at(t))
        })
        .collect();
    Ok(ObstacleRun {
        figures: ObstacleFigures {
            scenario: "moving".into(),
            units: "cm".into(),
            margin: MOVING_MARGIN,
            max_deviation: max_dev,
            min_obstacle_distance: min_d,
            nearest_obstacle: nearest,
            goal_error: constrained.goal_error(),
            samples: constrained.xy.len(),
            constrained_samples: out.constrained.iter().filter(|c| **c).count(),
            violations,
            plain_min_obstacle_distance: plain_min,
            gamma: dmp.settings.gamma,
            smoothness: crate::obstacle::SmoothnessFigures::of(&constrained, &reference_path, &plain),
        },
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
        obstacles: obstacles
            .iter()
            .map(|o| (o.name.clone(), o.vertices.clone(), o.velocity))
            .collect(),
        snapshots,
    })
}
