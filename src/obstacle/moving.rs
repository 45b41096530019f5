//! Experiment B: a static and a moving convex obstacle, avoided online.
//!
//! At every step the plain DMP is predicted over the next 10 steps from the latest state. If an
//! obstacle (where it will be at those steps) comes within the detection radius of the current
//! position, the nearest one sets the referring point: the predicted position pushed out of the
//! obstacle to `h + c` from its nearest edge (`h` the margin, `c` a clearance), so that
//! anything within `h` of `x^c` stays at least `c` from that obstacle (the distance to a convex
//! set is 1-Lipschitz). `ẋ^c` and `ẍ^c` come from second-order differences along the predicted
//! referring points. With no obstacle in range, the plain DMP runs.

use crate::blf::{constrained_rollout, BlfGains, BlfWorkspace, Constraint, RefSample, Reference};
use crate::dmp::{Demo, Dmp, DmpState, Rollout, RolloutWorkspace};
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
/// Half-width of the band around `h + c` over which the referring point's push from an
/// obstacle blends in (cm).
pub const BLEND: Real = 1.5;
/// Detection radius around the current position (cm).
pub const DETECTION_RADIUS: Real = MOVING_MARGIN + CLEARANCE + BLEND + 0.5;
/// Prediction horizon (steps).
pub const HORIZON: usize = 10;
/// Number of steps of the experiment.
pub const STEPS: usize = 200;
/// Motion of the moving obstacle per step (cm), as in the paper.
pub const STEP_VELOCITY: [Real; 2] = [0.005, 0.006];

/// The online referring path of Exp. B.
struct Predictor<'a> {
    dmp: &'a Dmp,
    plan: &'a Rollout,
    obstacles: &'a [Obstacle],
    ws: RolloutWorkspace,
    /// Scratch state for the prediction (reused: no allocation per step).
    scratch: DmpState,
    /// Predicted referring points at t, t + dt, t + 2 dt.
    pts: [[Real; 2]; 3],
}

impl Predictor<'_> {
    /// The predicted position pushed out of the nearest obstacle (at time `t`) along the ray
    /// from the obstacle's centre: onto the boundary of the obstacle grown by `h + c` when it
    /// is deeper than [`BLEND`] inside that boundary, unchanged when farther than [`BLEND`]
    /// outside it, and between the two by the quadratic that joins them with matching slope.
    /// The pushed point is never inside the grown obstacle (so anything within `h` of it stays
    /// `c` from the obstacle), and it moves smoothly with `p` and `t`: the ray's direction,
    /// the grown boundary (C¹) and the blend are all continuous with their slopes — unlike
    /// the nearest-point projection, which jumps when a point inside the obstacle crosses
    /// from one edge's side to another's.
    fn push_out(&self, p: [Real; 2], t: Real) -> [Real; 2] {
        let reach = MOVING_MARGIN + CLEARANCE;
        let nearest = self
            .obstacles
            .iter()
            .map(|o| (o.distance(p, t).0, o))
            .min_by(|a, b| a.0.total_cmp(&b.0));
        let Some((d, o)) = nearest else {
            return p;
        };
        if d >= reach + 2.0 * BLEND {
            return p;
        }
        let c = o.centre(t);
        let (dx, dy) = (p[0] - c[0], p[1] - c[1]);
        let rho = (dx * dx + dy * dy).sqrt();
        if rho < 1e-12 {
            return p;
        }
        let u = [dx / rho, dy / rho];
        let r = o.grown_radius(u, reach, t);
        let radius = if rho >= r + BLEND {
            return p;
        } else if rho <= r - BLEND {
            r
        } else {
            rho + (r + BLEND - rho).powi(2) / (4.0 * BLEND)
        };
        [c[0] + radius * u[0], c[1] + radius * u[1]]
    }
}

impl Reference for Predictor<'_> {
    fn dim(&self) -> usize {
        2
    }

    fn sample(&mut self, t: Real, state: &DmpState, out: &mut RefSample) -> bool {
        let dt = self.plan.dt;
        let ahead = ((t - state.t) / dt).round().max(0.0) as usize;
        self.scratch.clone_from(state);
        let mut active = false;
        for j in 0..=ahead + HORIZON {
            if j >= ahead {
                let i = j - ahead;
                let tj = state.t + j as Real * dt;
                let p = [self.scratch.x[0], self.scratch.x[1]];
                if i < 3 {
                    self.pts[i] = self.push_out(p, tj);
                }
                // Detection: an obstacle, where it will be, within the radius of a predicted
                // position over the horizon.
                if self
                    .obstacles
                    .iter()
                    .any(|o| o.distance(p, tj).0 < DETECTION_RADIUS)
                {
                    active = true;
                }
            }
            if j < ahead + HORIZON {
                self.dmp.step(&mut self.scratch, dt, None, &mut self.ws);
            }
        }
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
    let mut reference = Predictor {
        dmp: &dmp,
        plan: &plan,
        obstacles: &obstacles,
        ws: RolloutWorkspace::new(&dmp),
        scratch: DmpState::new(&dmp, &plan),
        pts: [[0.0; 2]; 3],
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
