//! Automatic placement: where the human motion goes on a robot, and which tip axis is the palm.
//!
//! **Method.** The corrected human motion is retargeted with a candidate placement — a factor
//! `c` on the automatic scale (`reach` × robot/human arm length) and an offset added to both
//! arms' targets — and the crate's own tracker solves `KEYFRAMES` samples spread over the path
//! one after the other, each by trust-region QP iterations from the previous solution (the
//! first from the rest posture), without velocity limits or collision shapes (that is the
//! tracking run's business). A candidate's score is how far the tips end from their targets
//! beyond `REACHED` (summed over keyframes and arms), plus a little for turning the tool axes
//! away from facing and for a small or shifted motion, so that among placements that reach
//! everything the one closest to the plain automatic scale wins. Candidates: a coarse grid over
//! `c` × forward offset × vertical offset, then a finer grid around the best.
//!
//! **Tool axis.** Without `tool_axis` in the TOML, each of the tip frame's ±x, ±y, ±z is tried
//! for the left arm with the mirror image for the right (the right tip's axis whose rest
//! direction best mirrors the left's across the sagittal plane), at the chosen placement, and
//! the pair that faces best over the keyframes is kept.

use std::time::Instant;

use serde::Serialize;

use crate::arms::{PerArm, Skeleton};
use crate::dmp::Trajectory;
use crate::ik::{ArmTarget, StepClock, StepSettings, TrackSettings, Tracker};
use crate::retarget::{retarget, RetargetSettings, RobotArmGeometry};
use crate::robot::DualArm;
use crate::{Real, Vector3};

/// Samples of the path a candidate is evaluated on.
const KEYFRAMES: usize = 10;
/// A tip within this of its target counts as reached (m).
const REACHED: Real = 0.002;
/// QP iterations per keyframe.
const KEYFRAME_ITERATIONS: usize = 40;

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
    /// The chosen candidate's summed tip miss beyond 2 mm over the keyframes (m).
    pub keyframe_miss: Real,
    /// Wall time of the search (s).
    pub seconds: Real,
}

/// What a candidate is evaluated with.
pub(crate) struct Search<'a> {
    pub(crate) robot: &'a DualArm,
    pub(crate) paths: &'a Skeleton<Trajectory>,
    pub(crate) settings: TrackSettings,
    /// Starting postures of the first keyframe.
    pub(crate) seeds: Vec<Vec<Real>>,
}

/// A candidate's score parts.
#[derive(Debug, Clone, Copy)]
struct Score {
    miss: Real,
    align: Real,
}

impl Search<'_> {
    /// The targets of a placement at `count` samples spread over the path.
    fn keyframes(
        &self,
        geometry: &PerArm<RobotArmGeometry>,
        s: &RetargetSettings,
        count: usize,
    ) -> Vec<PerArm<ArmTarget>> {
        let all = retarget(self.paths, geometry, s);
        let n = all.len();
        (0..count)
            .filter_map(|i| all[(i * (n - 1)) / (count - 1).max(1)])
            .collect()
    }

    /// Solves the keyframes one after the other (the first by multi-start); the summed miss and
    /// the mean alignment angle. Stops early once the miss exceeds `bound`.
    fn evaluate(
        &self,
        geometry: &PerArm<RobotArmGeometry>,
        s: &RetargetSettings,
        count: usize,
        bound: Real,
    ) -> Score {
        let targets = self.keyframes(geometry, s, count);
        let hopeless = Score {
            miss: Real::INFINITY,
            align: 0.0,
        };
        let Ok(mut tracker) = Tracker::new(self.robot, None, &self.settings) else {
            return hopeless;
        };
        let clock = StepClock {
            index: 0,
            count: 1,
            time: 0.0,
            dt: Real::INFINITY,
        };
        let (mut miss, mut align) = (0.0, 0.0);
        for (k, t) in targets.iter().enumerate() {
            let record = if k == 0 {
                tracker.approach(&clock, Some(t), &self.seeds, s.box_width)
            } else {
                tracker.step(&clock, Some(t))
            };
            let Ok(r) = record else {
                return hopeless;
            };
            miss += (r.tip_error.left - REACHED).max(0.0) + (r.tip_error.right - REACHED).max(0.0);
            if !r.tip_distance.is_finite() {
                miss += 1.0;
            }
            align += r.align_error.left + r.align_error.right;
            if miss > bound {
                return Score { miss, align: 0.0 };
            }
        }
        Score {
            miss,
            align: align / (2 * targets.len().max(1)) as Real,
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
    let mut best = (*base, Real::INFINITY, 1.0);
    // The miss first, then facing, then a small preference for the plain automatic scale and
    // no offset (so that among placements that reach everything the plainest wins).
    let mut evaluate = |s: &RetargetSettings, count: usize, best: &mut (RetargetSettings, Real, Real)| {
        candidates += 1;
        let factor = s.scale_factor;
        let shift = (Vector3::from(s.offset) - Vector3::from(base.offset)).norm();
        let prior = 1e-3 * (1.0 - factor) + 1e-3 * shift;
        let score = search.evaluate(geometry, s, count, best.1 - prior);
        let total = score.miss + 0.002 * score.align + prior;
        if total < best.1 {
            *best = (*s, total, factor);
        }
        score
    };
    let with = |factor: Real, dx: Real, dz: Real| RetargetSettings {
        scale_factor: factor,
        offset: [base.offset[0] + dx, base.offset[1], base.offset[2] + dz],
        ..*base
    };
    let plain = evaluate(&with(1.0, 0.0, 0.0), KEYFRAMES, &mut best);
    if !placement_given && plain.miss > 0.0 {
        best = (*base, Real::INFINITY, 1.0);
        // Coarse, on half the keyframes.
        for factor in [1.0, 0.8, 0.6, 0.4] {
            for dx in [0.0, 0.2, -0.2] {
                for dz in [0.0, 0.2, -0.2, 0.4, -0.4] {
                    evaluate(&with(factor, dx, dz), KEYFRAMES / 2, &mut best);
                }
            }
        }
        // Finer, around the best, on all of them.
        let (b, _, bf) = best;
        let (bx, bz) = (b.offset[0] - base.offset[0], b.offset[2] - base.offset[2]);
        best.1 = Real::INFINITY;
        for df in [0.0, -0.1, 0.1] {
            for ddx in [0.0, -0.1, 0.1] {
                for ddz in [0.0, -0.1, 0.1] {
                    let f = (bf + df).clamp(0.2, 1.0);
                    evaluate(&with(f, bx + ddx, bz + ddz), KEYFRAMES, &mut best);
                }
            }
        }
    }
    let mut chosen = best.0;
    let mut inferred = false;
    if chosen.facing && !axes_given {
        let mut best_axis = (geometry.left.tool_axis, geometry.right.tool_axis, Real::INFINITY);
        for (left, right) in mirrored_axes(geometry) {
            let mut g = *geometry;
            g.left.tool_axis = left;
            g.right.tool_axis = right;
            candidates += 1;
            let score = search.evaluate(&g, &chosen, KEYFRAMES, best_axis.2);
            let total = score.miss + 0.002 * score.align;
            if total < best_axis.2 {
                best_axis = (left, right, total);
            }
        }
        geometry.left.tool_axis = best_axis.0;
        geometry.right.tool_axis = best_axis.1;
        inferred = true;
    }
    let final_score = search.evaluate(geometry, &chosen, KEYFRAMES, Real::INFINITY);
    chosen.scale_factor = best.2;
    let report = PlacementReport {
        automatic: !placement_given,
        scale_factor: chosen.scale_factor,
        offset: chosen.offset,
        tool_axis: PerArm::from_fn(|side| geometry[side].tool_axis.into()),
        tool_axis_inferred: inferred,
        candidates,
        keyframe_miss: final_score.miss,
        seconds: start.elapsed().as_secs_f64(),
    };
    (chosen, report)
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
/// collision rows, with `KEYFRAME_ITERATIONS` per keyframe.
pub(crate) fn search_settings(job: &TrackSettings) -> TrackSettings {
    TrackSettings {
        step: StepSettings {
            max_pairs: 0,
            ..job.step
        },
        first_iterations: KEYFRAME_ITERATIONS,
        ..*job
    }
}
