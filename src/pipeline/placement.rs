//! Automatic placement: where the human motion goes on a robot, and which tip axis is the palm.
//!
//! **Method.** The corrected human motion is retargeted with a candidate placement — a factor
//! `c` on the automatic scale (`reach` × robot/human arm length) and an offset added to both
//! arms' targets — and the crate's own [`Tracker`] follows the path as the tracking run will
//! (the first sample by multi-start, then the velocity windows between samples), without
//! collision rows and with the box held by a heavy cost instead of an equality (an infeasible
//! equality is Clarabel's slow path). A candidate's score is how far the tips end from their
//! targets beyond `REACHED` (summed over samples and arms), then a little for turning the tool
//! axes away from facing, for joints within `LIMIT_BAND` of a limit, and for a small or shifted
//! motion, so that among placements that reach everything the one closest to the plain
//! automatic scale wins. Candidates: the plain placement (the search stops there when it
//! reaches everything), a coarse grid over `c` × forward offset × vertical offset tracked at
//! every `COARSE`-th sample, then a finer grid around the best at every sample; they run on all
//! cores.
//!
//! **Tool axis.** Without `tool_axis` in the TOML, each of the tip frame's ±x, ±y, ±z is tried
//! for the left arm with the mirror image for the right (the right tip's axis whose rest
//! direction best mirrors the left's across the sagittal plane), at the chosen placement, and
//! the pair that faces best over the path is kept.

use std::time::Instant;

use serde::Serialize;

use crate::arms::{PerArm, Skeleton};
use crate::dmp::Trajectory;
use crate::ik::{StepClock, StepSettings, TrackSettings, Tracker};
use crate::retarget::{retarget, RetargetSettings, RobotArmGeometry};
use crate::robot::DualArm;
use crate::{Real, Vector3};

/// Every `COARSE`-th sample of the path is tracked for the coarse grid, every `FINE`-th for the
/// finer grid and the tool axes; the winner is tracked at every sample.
const COARSE: usize = 2;
/// See [`COARSE`].
const FINE: usize = 1;
/// A tip within this of its target counts as reached (m).
const REACHED: Real = 0.002;
/// QP iterations for the first sample (the approach).
const APPROACH_ITERATIONS: usize = 40;

/// How the human motion was placed on the robot (`report.json` → `robot.placement_search`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlacementReport {
    /// Whether the placement was searched (false: the TOML's `[retarget]` gave it).
    pub automatic: bool,
    /// The factor on the automatic scale.
    pub scale_factor: Real,
    /// The offset added to both arms' targets (m, robot root frame).
    pub offset: [Real; 3],
    /// The tool axis per arm (tip frame).
    pub tool_axis: PerArm<[Real; 3]>,
    /// Whether the tool axes were inferred (false: the TOML gave them, or no facing).
    pub tool_axis_inferred: bool,
    /// Candidates evaluated (placements and axes).
    pub candidates: usize,
    /// The chosen placement's summed tip miss beyond 2 mm over the samples of the path (m),
    /// without collision rows.
    pub path_miss: Real,
    /// Wall time of the search (s).
    pub seconds: Real,
}

/// What a candidate is evaluated with.
pub(crate) struct Search<'a> {
    pub(crate) robot: &'a DualArm,
    pub(crate) paths: &'a Skeleton<Trajectory>,
    pub(crate) settings: TrackSettings,
    /// Starting postures of the first sample.
    pub(crate) seeds: Vec<Vec<Real>>,
    /// Each joint's limits (±∞ where it has none), in the tracker's column order.
    pub(crate) limits: Vec<(Real, Real)>,
}

impl<'a> Search<'a> {
    /// A search on `robot` along `paths`, with the tracking run's `settings` turned into the
    /// search's ([`search_settings`]).
    pub(crate) fn new(robot: &'a DualArm, paths: &'a Skeleton<Trajectory>, settings: &TrackSettings) -> Self {
        Self {
            robot,
            paths,
            settings: search_settings(settings),
            seeds: crate::ik::seeds(robot, 2),
            limits: robot
                .joints()
                .map(|j| {
                    (
                        j.limits.lower.unwrap_or(Real::NEG_INFINITY),
                        j.limits.upper.unwrap_or(Real::INFINITY),
                    )
                })
                .collect(),
        }
    }
}

/// A candidate's score parts.
#[derive(Debug, Clone, Copy)]
struct Score {
    /// Summed tip miss beyond `REACHED` (m).
    miss: Real,
    /// Mean tool-axis angle from facing (rad).
    align: Real,
    /// Summed closeness of the tracked joints to their limits (every fifth sample): for each joint
    /// within `LIMIT_BAND` of its range from a limit, how far inside the band (fraction).
    crowding: Real,
}

impl Score {
    /// The ranking total: the miss first, then facing, then room to the limits.
    fn total(&self) -> Real {
        self.miss + 0.002 * self.align + 1e-3 * self.crowding
    }
}

/// A joint this close to a limit, as a fraction of its range, crowds it.
const LIMIT_BAND: Real = 0.1;

impl Search<'_> {
    /// Tracks the placement's targets at every `stride`-th sample of the path, as the tracking
    /// run does (the first by multi-start, then velocity windows from the time between the
    /// samples), without collision shapes; the summed miss, the mean alignment angle and the
    /// crowding at the limits. Stops early once the miss exceeds `bound`.
    fn evaluate(
        &self,
        geometry: &PerArm<RobotArmGeometry>,
        s: &RetargetSettings,
        stride: usize,
        bound: Real,
    ) -> Score {
        let all = retarget(self.paths, geometry, s);
        let times = &self.paths.left.shoulder.times;
        let picked: Vec<usize> = (0..all.len()).step_by(stride.max(1)).collect();
        let hopeless = Score {
            miss: Real::INFINITY,
            align: 0.0,
            crowding: 0.0,
        };
        let Ok(mut tracker) = Tracker::new(self.robot, None, &self.settings) else {
            return hopeless;
        };
        let (mut miss, mut align, mut crowding) = (0.0, 0.0, 0.0);
        for (i, &k) in picked.iter().enumerate() {
            let clock = StepClock::new(
                i,
                picked.len(),
                times[k],
                i.checked_sub(1).map(|p| times[picked[p]]),
            );
            let target = all[k].as_ref();
            let record = if i == 0 {
                tracker.approach(&clock, target, &self.seeds, s.box_width)
            } else {
                tracker.step(&clock, target)
            };
            let Ok(r) = record else {
                return hopeless;
            };
            let mut excess = (r.tip_error.left - REACHED).max(0.0) + (r.tip_error.right - REACHED).max(0.0);
            if let Some(w) = s.box_width {
                excess += ((r.tip_distance - w).abs() - REACHED).max(0.0);
            }
            miss += if excess.is_finite() { excess } else { 1.0 };
            align += r.align_error.left + r.align_error.right;
            if i % 5 == 0 {
                for (&q, &(lo, hi)) in tracker.q().iter().zip(&self.limits) {
                    let range = hi - lo;
                    if range.is_finite() && range > 0.0 {
                        let room = (q - lo).min(hi - q) / range;
                        crowding += (LIMIT_BAND - room).max(0.0);
                    }
                }
            }
            if miss > bound {
                return Score {
                    miss,
                    align: 0.0,
                    crowding: 0.0,
                };
            }
        }
        Score {
            miss,
            align: align / (2 * picked.len().max(1)) as Real,
            crowding,
        }
    }
}

/// The placement search (module docs). `base` carries the job's box and orientation and the
/// robot TOML's `[retarget]` values; where the TOML gave a scale or an offset, those are kept
/// and only the tool axes are inferred (when facing and not given).
pub(crate) fn place(
    search: &Search<'_>,
    geometry: &mut PerArm<RobotArmGeometry>,
    base: &RetargetSettings,
    placement_given: bool,
    axes_given: bool,
) -> (RetargetSettings, PlacementReport) {
    let start = Instant::now();
    let mut candidates = 0;
    let with = |factor: Real, dx: Real, dz: Real| RetargetSettings {
        scale_factor: factor,
        offset: [base.offset[0] + dx, base.offset[1], base.offset[2] + dz],
        ..*base
    };
    // The miss first, then facing, then a small preference for the plain automatic scale and
    // no offset (so that among placements that reach everything the plainest wins).
    let prior = |s: &RetargetSettings| {
        1e-3 * (1.0 - s.scale_factor) + 1e-3 * (Vector3::from(s.offset) - Vector3::from(base.offset)).norm()
    };
    let mut best = (with(1.0, 0.0, 0.0), Real::INFINITY);
    let plain = search.evaluate(geometry, &best.0, 1, Real::INFINITY);
    candidates += 1;
    best.1 = plain.total();
    if !placement_given && plain.miss > 0.0 {
        // Coarse, on every COARSE-th sample.
        let mut coarse = Vec::new();
        for factor in [1.0, 0.75, 0.5, 0.3] {
            for dx in [0.0, 0.2, -0.2] {
                for dz in [0.0, 0.2, -0.2, 0.4] {
                    coarse.push(with(factor, dx, dz));
                }
            }
        }
        candidates += coarse.len();
        best = best_of(search, geometry, &coarse, COARSE, &prior);
        // Finer, around the best, on every FINE-th sample.
        let b = best.0;
        let (bx, bz) = (b.offset[0] - base.offset[0], b.offset[2] - base.offset[2]);
        let mut fine = Vec::new();
        for df in [0.0, -0.1, 0.1] {
            for ddx in [0.0, -0.1, 0.1] {
                for ddz in [0.0, -0.1, 0.1] {
                    fine.push(with((b.scale_factor + df).clamp(0.2, 1.0), bx + ddx, bz + ddz));
                }
            }
        }
        candidates += fine.len();
        best = best_of(search, geometry, &fine, FINE, &prior);
    }
    let chosen = best.0;
    let mut inferred = false;
    if chosen.facing && !axes_given {
        let axes = mirrored_axes(geometry);
        candidates += axes.len();
        let scores = parallel(axes.len(), |i, bound| {
            let mut g = *geometry;
            (g.left.tool_axis, g.right.tool_axis) = axes[i];
            search.evaluate(&g, &chosen, FINE, bound).total()
        });
        let i = argmin(&scores);
        (geometry.left.tool_axis, geometry.right.tool_axis) = axes[i];
        inferred = true;
    }
    let final_score = search.evaluate(geometry, &chosen, 1, Real::INFINITY);
    let report = PlacementReport {
        automatic: !placement_given,
        scale_factor: chosen.scale_factor,
        offset: chosen.offset,
        tool_axis: PerArm::from_fn(|side| geometry[side].tool_axis.into()),
        tool_axis_inferred: inferred,
        candidates,
        path_miss: final_score.miss,
        seconds: start.elapsed().as_secs_f64(),
    };
    (chosen, report)
}

/// The best of `candidates` (ties: the first) by miss + facing + `prior`, and its total.
fn best_of(
    search: &Search<'_>,
    geometry: &PerArm<RobotArmGeometry>,
    candidates: &[RetargetSettings],
    stride: usize,
    prior: &(dyn Fn(&RetargetSettings) -> Real + Sync),
) -> (RetargetSettings, Real) {
    let totals = parallel(candidates.len(), |i, bound| {
        let p = prior(&candidates[i]);
        search
            .evaluate(geometry, &candidates[i], stride, bound - p)
            .total()
            + p
    });
    let i = argmin(&totals);
    (candidates[i], totals[i])
}

/// Index of the smallest value (the first of equals).
fn argmin(v: &[Real]) -> usize {
    (0..v.len()).fold(0, |b, i| if v[i] < v[b] { i } else { b })
}

/// `f(i, bound)` for `i` in `0..n` on all cores (std's scoped threads: the candidates are few
/// and equal in cost, no pool needed), with `bound` the smallest value found so far, so that a
/// candidate can stop once it cannot win. Stopping early only ever raises a value above that
/// bound, which is at least the final minimum: the winner is the same whatever the threads do.
fn parallel(n: usize, f: impl Fn(usize, Real) -> Real + Sync) -> Vec<Real> {
    use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
    let next = AtomicUsize::new(0);
    let best = AtomicU64::new(Real::INFINITY.to_bits());
    // Inside a batch's rayon pool the jobs already fill the cores: one thread here.
    let threads = if rayon::current_thread_index().is_some() {
        1
    } else {
        std::thread::available_parallelism().map_or(1, |p| p.get())
    }
    .min(n.max(1));
    let mut out = vec![Real::INFINITY; n];
    let results: Vec<Vec<(usize, Real)>> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|_| {
                scope.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        if i >= n {
                            break mine;
                        }
                        let v = f(i, Real::from_bits(best.load(Ordering::Relaxed)));
                        // Non-negative floats order like their bit patterns.
                        if v >= 0.0 {
                            best.fetch_min(v.to_bits(), Ordering::Relaxed);
                        }
                        mine.push((i, v));
                    }
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_default())
            .collect()
    });
    for (i, v) in results.into_iter().flatten() {
        out[i] = v;
    }
    out
}

/// The six candidate palm axes of the left tip (±x, ±y, ±z of its frame), each with the right
/// tip's axis whose rest direction best mirrors the left's across the robot's sagittal plane
/// (world y → −y).
fn mirrored_axes(geometry: &PerArm<RobotArmGeometry>) -> Vec<(Vector3, Vector3)> {
    let axes = [
        Vector3::x(),
        -Vector3::x(),
        Vector3::y(),
        -Vector3::y(),
        Vector3::z(),
        -Vector3::z(),
    ];
    let (rl, rr) = (geometry.left.rest_rotation, geometry.right.rest_rotation);
    axes.iter()
        .map(|a| {
            let w = rl * a;
            let mirror = Vector3::new(w.x, -w.y, w.z);
            let right = axes
                .iter()
                .copied()
                .max_by(|p, q| (rr * p).dot(&mirror).total_cmp(&(rr * q).dot(&mirror)))
                .unwrap_or(*a);
            (*a, right)
        })
        .collect()
}

/// The tracker settings placement candidates are evaluated with: the job's, without
/// collision rows, the box held by a cost, `APPROACH_ITERATIONS` for the first sample.
fn search_settings(job: &TrackSettings) -> TrackSettings {
    TrackSettings {
        // The box's relative position as a heavy cost rather than an equality: where a
        // candidate cannot hold the box, an equality makes each QP infeasible, and proving
        // that is the slow path; the width's deviation is added to the miss instead.
        step: StepSettings {
            max_pairs: 0,
            hold_relative: false,
            hold_relative_orientation: false,
            relative_weight: if job.step.hold_relative {
                job.relaxed_weight
            } else {
                0.0
            },
            ..job.step
        },
        first_iterations: APPROACH_ITERATIONS,
        // A sample is solved well enough for ranking placements once the joints move by
        // less than 0.1 mrad per iteration.
        converged_step: 1e-4,
        // Ranked without the tracking run's safety net, so that a placement where facing must
        // give way ranks below one where it need not.
        yield_orientation: false,
        ..*job
    }
}
