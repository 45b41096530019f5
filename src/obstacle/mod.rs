//! The paper's obstacle experiments (section V.A and V.B), in 2-D and in centimetres like the
//! paper's map (20 × 16 cm, start [17, 3], goal [5, 13]).
//!
//! The paper's Phantom Omni demonstrations are not public: [`synthetic_demos`] makes smooth
//! human-like ones (minimum-jerk timing along curved paths, a little noise, seeded), segmented
//! into the two sub-skills the paper describes. Entry points: [`static_scenario`] (Exp. A:
//! a triangular block added on the demonstrated route, a preferred arc around its corner as the
//! referring path, margin 0.5) and [`moving_scenario`] (Exp. B: a static and a moving convex
//! obstacle, the plain DMP displaced past them by a route planned ahead, margin 0.8). Both
//! return an
//! [`ObstacleRun`] that the report layer turns into JSON and plots.
//!
//! Units: centimetres and seconds. The BLF gains' barrier term scales with `1/h²`, so results
//! depend on the unit; the paper's gains were used with this map in centimetres.

mod moving;
mod scenes;

use parry2d_f64::math::Vector as V2;
use parry2d_f64::query::PointQuery;
use parry2d_f64::shape::ConvexPolygon;
use rand::{Rng, SeedableRng};
use serde::Serialize;

pub use moving::{moving_obstacles, moving_scenario, CLEARANCE, MOVING_MARGIN, STEPS, STEP_VELOCITY};
pub use scenes::{static_obstacles, static_scenario, ARC_RADIUS, DETOUR_RAMP, FINAL_PHASE, STATIC_MARGIN};

use crate::blf::{BlfError, SplineError};
use crate::dmp::DmpError;
use crate::Real;

/// Start of the paper's map (cm).
pub const START: [Real; 2] = [17.0, 3.0];
/// Goal of the paper's map (cm).
pub const GOAL: [Real; 2] = [5.0, 13.0];
/// Via point where the demonstrations switch from the first sub-skill to the second (cm).
pub const VIA: [Real; 2] = [12.0, 5.0];

/// Sample noise of the synthetic demonstrations (cm): a Phantom Omni stylus is smooth; twice
/// differentiated at 100 samples per sub-skill, more noise than this would dominate the
/// learned forcing term.
const NOISE: Real = 0.005;

/// Why an experiment could not run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ObstacleError {
    /// DMP learning or rollout failed.
    #[error(transparent)]
    Dmp(#[from] DmpError),
    /// The constrained rollout failed.
    #[error(transparent)]
    Blf(#[from] BlfError),
    /// A referring path could not be built.
    #[error(transparent)]
    Spline(#[from] SplineError),
    /// An obstacle whose vertices span no area (fewer than three non-collinear points).
    #[error("scene: obstacle {name} is degenerate")]
    Degenerate {
        /// The obstacle.
        name: String,
    },
    /// No route of the moving experiment's planner clears the obstacles.
    #[error("scene: no smooth route clears the obstacles: {reason}")]
    NoRoute {
        /// What the planner found.
        reason: String,
    },
    /// The scene is not what the experiment needs (e.g. the demonstrated path misses the block).
    #[error("scene: {0}")]
    Scene(String),
}

/// A convex polygon obstacle, optionally moving at constant velocity.
#[derive(Debug, Clone)]
pub struct Obstacle {
    /// Name, for reports.
    pub name: String,
    /// Vertices at `t = 0` (cm), counter-clockwise.
    pub vertices: Vec<[Real; 2]>,
    /// Velocity (cm/s).
    pub velocity: [Real; 2],
    shape: ConvexPolygon,
}

impl Obstacle {
    /// A polygon from its vertices (their convex hull).
    ///
    /// # Errors
    /// Fewer than three non-collinear points.
    pub fn new(name: &str, vertices: &[[Real; 2]], velocity: [Real; 2]) -> Result<Self, ObstacleError> {
        let pts: Vec<V2> = vertices.iter().map(|p| V2::new(p[0], p[1])).collect();
        let shape = ConvexPolygon::from_convex_hull(&pts)
            .ok_or_else(|| ObstacleError::Degenerate { name: name.into() })?;
        let vertices = shape.points().iter().map(|p| [p.x, p.y]).collect();
        Ok(Self {
            name: name.to_owned(),
            vertices,
            velocity,
            shape,
        })
    }

    /// The offset of the obstacle at time `t`.
    pub fn offset(&self, t: Real) -> [Real; 2] {
        [self.velocity[0] * t, self.velocity[1] * t]
    }

    /// Signed distance from `p` to the obstacle at time `t` (negative inside) and the nearest
    /// point of its boundary.
    pub fn distance(&self, p: [Real; 2], t: Real) -> (Real, [Real; 2]) {
        let o = self.offset(t);
        let local = V2::new(p[0] - o[0], p[1] - o[1]);
        let proj = self.shape.project_local_point(local, false);
        let q = [proj.point.x + o[0], proj.point.y + o[1]];
        let d = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt();
        (if proj.is_inside { -d } else { d }, q)
    }

    /// The centre of its vertices at time `t` (inside: the polygon is convex).
    pub fn centre(&self, t: Real) -> [Real; 2] {
        let o = self.offset(t);
        let n = self.vertices.len() as Real;
        let (sx, sy) = self
            .vertices
            .iter()
            .fold((0.0, 0.0), |(x, y), v| (x + v[0], y + v[1]));
        [sx / n + o[0], sy / n + o[1]]
    }

    /// How far from [`Self::centre`] along the unit direction `u` the points at distance
    /// `reach` from the obstacle begin (the radius of the obstacle grown by `reach`, whose
    /// boundary is C¹: edges moved out and arcs around the vertices). By bisection on the
    /// distance, which grows along the ray once it has left the polygon.
    pub fn grown_radius(&self, u: [Real; 2], reach: Real, t: Real) -> Real {
        let c = self.centre(t);
        let far = self
            .vertices_at(t)
            .iter()
            .map(|v| ((v[0] - c[0]).powi(2) + (v[1] - c[1]).powi(2)).sqrt())
            .fold(0.0, Real::max)
            + reach
            + 1.0;
        let (mut lo, mut hi) = (0.0, far);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if self.distance([c[0] + mid * u[0], c[1] + mid * u[1]], t).0 < reach {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }

    /// Vertices at time `t`.
    pub fn vertices_at(&self, t: Real) -> Vec<[Real; 2]> {
        let o = self.offset(t);
        self.vertices.iter().map(|v| [v[0] + o[0], v[1] + o[1]]).collect()
    }
}

/// One synthetic demonstration: both sub-skills, each with its own time stamps from 0.
#[derive(Debug, Clone)]
pub struct SyntheticDemo {
    /// Times of sub-skill 1 (s).
    pub times1: Vec<Real>,
    /// Positions of sub-skill 1, `n × 2` (cm).
    pub path1: Vec<Real>,
    /// Times of sub-skill 2 (s).
    pub times2: Vec<Real>,
    /// Positions of sub-skill 2, `n × 2` (cm).
    pub path2: Vec<Real>,
}

fn min_jerk(u: Real) -> Real {
    let u = u.clamp(0.0, 1.0);
    10.0 * u.powi(3) - 15.0 * u.powi(4) + 6.0 * u.powi(5)
}

fn bezier(p0: [Real; 2], c: [Real; 2], p1: [Real; 2], u: Real) -> [Real; 2] {
    let a = (1.0 - u) * (1.0 - u);
    let b = 2.0 * u * (1.0 - u);
    let d = u * u;
    [a * p0[0] + b * c[0] + d * p1[0], a * p0[1] + b * c[1] + d * p1[1]]
}

/// `count` synthetic demonstrations (seeded): sub-skill 1 from [`START`] to [`VIA`] and
/// sub-skill 2 from [`VIA`] to [`GOAL`], each a quadratic Bézier curve traversed with
/// minimum-jerk timing, 100 samples per sub-skill (as the paper resamples), with the curve's
/// control point jittered by ±0.3 cm, durations by ±5 %, and 0.005 cm of sample noise — smooth
/// and human-like, and different from one another.
pub fn synthetic_demos(count: usize, seed: u64) -> Vec<SyntheticDemo> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let noise = |rng: &mut rand_chacha::ChaCha8Rng, s: Real| rng.random_range(-s..=s);
    (0..count)
        .map(|_| {
            let mut sub = |p0: [Real; 2], c: [Real; 2], p1: [Real; 2], duration: Real| {
                let c = [c[0] + noise(&mut rng, 0.3), c[1] + noise(&mut rng, 0.3)];
                let duration = duration * (1.0 + noise(&mut rng, 0.05));
                let n = 100;
                let times: Vec<Real> = (0..n).map(|k| duration * k as Real / (n - 1) as Real).collect();
                let mut path = Vec::with_capacity(2 * n);
                for (k, &t) in times.iter().enumerate() {
                    let p = bezier(p0, c, p1, min_jerk(t / duration));
                    // The ends are where the sub-skills join: kept exact.
                    let s = if k == 0 || k == n - 1 { 0.0 } else { NOISE };
                    path.push(p[0] + noise(&mut rng, s));
                    path.push(p[1] + noise(&mut rng, s));
                }
                (times, path)
            };
            let (times1, path1) = sub(START, [14.8, 3.2], VIA, 1.0);
            let (times2, path2) = sub(VIA, [7.5, 6.5], GOAL, 1.5);
            SyntheticDemo {
                times1,
                path1,
                times2,
                path2,
            }
        })
        .collect()
}

/// A sampled 2-D path for reports.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Path2 {
    /// Time stamps (s).
    pub t: Vec<Real>,
    /// Points (cm).
    pub xy: Vec<[Real; 2]>,
}

impl Path2 {
    /// The referring path recorded by a constrained rollout, with its time stamps shifted by
    /// `t_offset`.
    pub fn reference_of(out: &crate::blf::ConstrainedTrajectory, t_offset: Real) -> Self {
        Self {
            t: out.trajectory.times.iter().map(|t| t + t_offset).collect(),
            xy: (0..out.trajectory.len())
                .map(|k| [out.reference[2 * k], out.reference[2 * k + 1]])
                .collect(),
        }
    }

    /// Distance from the last point to [`GOAL`].
    pub fn goal_error(&self) -> Real {
        self.xy.last().map_or(Real::INFINITY, |p| {
            ((p[0] - GOAL[0]).powi(2) + (p[1] - GOAL[1]).powi(2)).sqrt()
        })
    }

    /// From a `n × 2` trajectory.
    pub fn from_trajectory(tr: &crate::dmp::Trajectory) -> Self {
        Self {
            t: tr.times.clone(),
            xy: (0..tr.len())
                .map(|k| [tr.position(k)[0], tr.position(k)[1]])
                .collect(),
        }
    }
}

/// How smooth a path is, measured as issue 15 asks: between consecutive steps that both move
/// at least half the median step (so that rests, such as the junction of two sub-skills, do
/// not count), the largest change of direction and of step length; and the largest
/// acceleration by second differences on its time stamps.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Smoothness {
    /// Largest turn between consecutive counted steps (degrees).
    pub max_turn_deg: Real,
    /// Time of the sample where it turns (s).
    pub max_turn_time: Real,
    /// Largest relative change of step length between consecutive counted steps.
    pub max_step_change: Real,
    /// Pairs of steps counted.
    pub pairs: usize,
    /// Largest |acceleration| (cm/s²).
    pub peak_acceleration: Real,
}

/// The turn (degrees) and relative change of step length at every pair of consecutive steps
/// of `xy` (pair `k`: steps `k` and `k + 1`); `None` where a step does not move.
pub(crate) fn pair_figures(xy: &[[Real; 2]]) -> (Vec<Real>, Vec<Option<(Real, Real)>>) {
    let steps: Vec<[Real; 2]> = xy
        .windows(2)
        .map(|w| [w[1][0] - w[0][0], w[1][1] - w[0][1]])
        .collect();
    let len: Vec<Real> = steps.iter().map(|s| s[0].hypot(s[1])).collect();
    let pairs = (0..steps.len().saturating_sub(1))
        .map(|k| {
            (len[k] > 0.0 && len[k + 1] > 0.0).then(|| {
                let cos =
                    (steps[k][0] * steps[k + 1][0] + steps[k][1] * steps[k + 1][1]) / (len[k] * len[k + 1]);
                (
                    cos.clamp(-1.0, 1.0).acos().to_degrees(),
                    (len[k + 1] - len[k]).abs() / len[k],
                )
            })
        })
        .collect();
    (len, pairs)
}

/// The pairs [`Smoothness`] counts — both steps move at least half the median step — as
/// (pair index, turn in degrees, relative change of step length).
fn counted_pairs(xy: &[[Real; 2]]) -> Vec<(usize, Real, Real)> {
    let (len, pairs) = pair_figures(xy);
    let mut sorted = len.clone();
    sorted.sort_by(Real::total_cmp);
    let half = sorted.get(sorted.len() / 2).copied().unwrap_or(0.0) / 2.0;
    pairs
        .iter()
        .enumerate()
        .filter(|&(k, _)| len[k] >= half && len[k + 1] >= half)
        .filter_map(|(k, pair)| pair.map(|(turn, change)| (k, turn, change)))
        .collect()
}

impl Smoothness {
    /// Of `path`.
    pub fn of(path: &Path2) -> Self {
        let xy = &path.xy;
        let mut out = Self {
            max_turn_deg: 0.0,
            max_turn_time: 0.0,
            max_step_change: 0.0,
            pairs: 0,
            peak_acceleration: 0.0,
        };
        for (k, turn, change) in counted_pairs(xy) {
            out.pairs += 1;
            if turn > out.max_turn_deg {
                out.max_turn_deg = turn;
                out.max_turn_time = path.t[k + 1];
            }
            out.max_step_change = out.max_step_change.max(change);
        }
        for k in 1..xy.len().saturating_sub(1) {
            let (h1, h2) = (path.t[k] - path.t[k - 1], path.t[k + 1] - path.t[k]);
            for d in 0..2 {
                let a = 2.0 * ((xy[k + 1][d] - xy[k][d]) / h2 - (xy[k][d] - xy[k - 1][d]) / h1) / (h1 + h2);
                out.peak_acceleration = out.peak_acceleration.max(a.abs());
            }
        }
        out
    }
}

/// How much more than the plain DMP's a turn (degrees) or step change must be to count as
/// the constraint's: where the constraint does not move the path the two agree to 1e-9.
const BEYOND_TURN: Real = 0.1;
/// See [`BEYOND_TURN`].
const BEYOND_CHANGE: Real = 0.005;

/// What a constraint adds to a path's turns and step changes: over the pairs [`Smoothness`]
/// counts, the largest turn and step change at pairs where they exceed the plain DMP's at
/// the same samples by more than 0.1° / 0.005 (a DMP's own start
/// from rest already changes its step by 30–60 % per sample at 100 samples per sub-skill, and
/// wobbles while it is slow; the constraint must not add to that).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BeyondPlain {
    /// Largest turn where the plain DMP turns less (degrees; 0: none).
    pub max_turn_deg: Real,
    /// Largest step change where the plain DMP changes less (0: none).
    pub max_step_change: Real,
}

impl BeyondPlain {
    /// Of `path` against `plain`, whose last `path.xy.len()` samples are at the same times.
    pub fn of(path: &Path2, plain: &Path2) -> Self {
        let offset = plain.xy.len().saturating_sub(path.xy.len());
        let (_, plain_pairs) = pair_figures(&plain.xy[offset..]);
        let mut out = Self {
            max_turn_deg: 0.0,
            max_step_change: 0.0,
        };
        for (k, turn, change) in counted_pairs(&path.xy) {
            let (plain_turn, plain_change) = plain_pairs.get(k).copied().flatten().unwrap_or((0.0, 0.0));
            if turn > plain_turn + BEYOND_TURN {
                out.max_turn_deg = out.max_turn_deg.max(turn);
            }
            if change > plain_change + BEYOND_CHANGE {
                out.max_step_change = out.max_step_change.max(change);
            }
        }
        out
    }
}

/// The smoothness of an experiment's paths.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SmoothnessFigures {
    /// The constrained path.
    pub path: Smoothness,
    /// The referring path (over the constrained sub-skill).
    pub reference: Smoothness,
    /// The plain DMP's, for comparison.
    pub plain: Smoothness,
    /// What the constraint adds to the path's turns and step changes.
    pub path_beyond_plain: BeyondPlain,
    /// What it adds to the referring path's.
    pub reference_beyond_plain: BeyondPlain,
}

impl SmoothnessFigures {
    /// Of an experiment's constrained path, referring path and plain DMP.
    pub fn of(path: &Path2, reference: &Path2, plain: &Path2) -> Self {
        Self {
            path: Smoothness::of(path),
            reference: Smoothness::of(reference),
            plain: Smoothness::of(plain),
            path_beyond_plain: BeyondPlain::of(path, plain),
            reference_beyond_plain: BeyondPlain::of(reference, plain),
        }
    }
}

/// The figures of one experiment, as `report.json` lists them.
#[derive(Debug, Clone, Serialize)]
pub struct ObstacleFigures {
    /// "static" or "moving".
    pub scenario: String,
    /// Always "cm".
    pub units: String,
    /// Margin `h` of eq. (22).
    pub margin: Real,
    /// Largest `‖x^c − x‖` over constrained samples.
    pub max_deviation: Real,
    /// Smallest distance from the path to any obstacle over all samples (moving obstacles at
    /// their position at that sample).
    pub min_obstacle_distance: Real,
    /// The obstacle nearest at that point.
    pub nearest_obstacle: String,
    /// `‖x(end) − goal‖`.
    pub goal_error: Real,
    /// Samples of the final path.
    pub samples: usize,
    /// Samples where the constraint was active.
    pub constrained_samples: usize,
    /// Constrained samples outside the margin (recomputed from the path and the reference).
    pub violations: usize,
    /// Smallest distance of the plain DMP path to the obstacles (negative: it collides).
    pub plain_min_obstacle_distance: Real,
    /// The canonical system's γ used (chosen from the duration, see [`FINAL_PHASE`]).
    pub gamma: Real,
    /// How smooth the paths are.
    pub smoothness: SmoothnessFigures,
}

/// The result of an experiment: figures, paths and obstacles for plotting.
#[derive(Debug, Clone, Serialize)]
pub struct ObstacleRun {
    /// The figures.
    pub figures: ObstacleFigures,
    /// The demonstrations (whole path each).
    pub demos: Vec<Path2>,
    /// The plain DMP reproduction.
    pub plain: Path2,
    /// The constrained result.
    pub constrained: Path2,
    /// The referring path used (interpolation), over the constrained samples.
    pub reference: Path2,
    /// The constraint points (preferred route), if any.
    pub constraint_points: Vec<[Real; 2]>,
    /// The extended-DMP referring path (static scenario).
    pub extended: Option<Path2>,
    /// Whether each constrained-path sample was constrained.
    pub active: Vec<bool>,
    /// Obstacles: name, vertices at t = 0, velocity.
    pub obstacles: Vec<(String, Vec<[Real; 2]>, [Real; 2])>,
    /// Snapshots of moving obstacles for the plot: (time, vertices).
    pub snapshots: Vec<(Real, Vec<[Real; 2]>)>,
}

/// What [`ObstacleFigures::measure`] measures an experiment's result on.
pub(crate) struct Measured<'a> {
    pub(crate) scenario: &'static str,
    pub(crate) margin: Real,
    pub(crate) gamma: Real,
    /// The constrained result, the plain reproduction and the referring path.
    pub(crate) constrained: &'a Path2,
    pub(crate) plain: &'a Path2,
    pub(crate) reference: &'a Path2,
    /// The obstacles the distances are measured to.
    pub(crate) obstacles: &'a [Obstacle],
    /// Per sample of the constrained part, whether it was constrained.
    pub(crate) constrained_flags: &'a [bool],
    /// Samples at or over the margin, and the largest deviation ([`count_violations`]).
    pub(crate) violations: (usize, Real),
}

impl ObstacleFigures {
    /// The figures both experiments report, from their paths.
    pub(crate) fn measure(m: &Measured<'_>) -> Self {
        let (min_d, nearest) = min_distance(m.constrained, m.obstacles);
        let (plain_min, _) = min_distance(m.plain, m.obstacles);
        Self {
            scenario: m.scenario.into(),
            units: "cm".into(),
            margin: m.margin,
            max_deviation: m.violations.1,
            min_obstacle_distance: min_d,
            nearest_obstacle: nearest,
            goal_error: m.constrained.goal_error(),
            samples: m.constrained.xy.len(),
            constrained_samples: m.constrained_flags.iter().filter(|c| **c).count(),
            violations: m.violations.0,
            plain_min_obstacle_distance: plain_min,
            gamma: m.gamma,
            smoothness: SmoothnessFigures::of(m.constrained, m.reference, m.plain),
        }
    }
}

/// The obstacles as [`ObstacleRun::obstacles`] lists them.
pub(crate) fn listed(obstacles: &[Obstacle]) -> Vec<(String, Vec<[Real; 2]>, [Real; 2])> {
    obstacles
        .iter()
        .map(|o| (o.name.clone(), o.vertices.clone(), o.velocity))
        .collect()
}

/// Smallest signed distance from a path to a set of obstacles, and the obstacle's name.
pub fn min_distance(path: &Path2, obstacles: &[Obstacle]) -> (Real, String) {
    let mut best = (Real::INFINITY, String::new());
    for (k, p) in path.xy.iter().enumerate() {
        for o in obstacles {
            let (d, _) = o.distance(*p, path.t[k]);
            if d < best.0 {
                best = (d, o.name.clone());
            }
        }
    }
    best
}

/// Constrained samples whose `‖x^c − x‖` is not below the margin, recomputed from the paths.
fn count_violations(path: &Path2, reference: &[Real], active: &[bool], margin: Real) -> (usize, Real) {
    let mut n = 0;
    let mut worst: Real = 0.0;
    for (k, p) in path.xy.iter().enumerate() {
        if !active[k] {
            continue;
        }
        let d = ((reference[2 * k] - p[0]).powi(2) + (reference[2 * k + 1] - p[1]).powi(2)).sqrt();
        worst = worst.max(d);
        if d >= margin {
            n += 1;
        }
    }
    (n, worst)
}
