//! Automatic placement: where the human motion goes on a robot, and which tip axis is the palm.
//!
//! **Method.** The search starts from the body-relative mapping ([`crate::retarget`]) and
//! deviates from it — a factor `c` on its scale and an offset added to both arms' targets —
//! only as far as reaching needs. Each candidate is retargeted and the crate's own [`crate::ik::Tracker`]
//! follows the path as the tracking run will (the first sample by multi-start, then the
//! velocity windows between samples), without collision rows and with the box held by a heavy
//! cost instead of an equality (an infeasible equality is Clarabel's slow path). Candidates
//! are ranked by:
//! 1. the tips within `REACHED` of their targets (the summed excess over the samples at most
//!    `MISS_OK`); among those that miss, the smaller miss;
//! 2. **fidelity**: the mean |robot − human| of the hands' height above and distance from the
//!    shoulders' midpoint, in arm lengths, plus |ln| of the hands' travel ratio — the tracked
//!    tips against the human, as `report.json`'s `robot.fidelity` measures the written
//!    trajectory;
//! 3. then a little for turning the tool axes away from facing and for joints within
//!    `LIMIT_BAND` of a limit (room to the limits).
//!
//! Candidates: the body-relative mapping itself (the search stops there when it reaches
//! everything); a grid of `c` ∈ {1, 0.85, 0.7} × forward × vertical offsets (in the robot's arm
//! lengths) tracked at every `COARSE`-th sample; smaller factors (0.5, 0.35, 0.2) only when
//! nothing at 0.7 or above reaches; then a finer grid around the best at every sample. They
//! run on all cores, each stopping once its miss so far ranks it below the few that can still
//! matter ([`scores_of`]). Where the grid's winner is not faithful (below the floor, or a
//! fidelity rank beyond `FAITHFUL`) and the mapping, checked as run, leaves tips out of reach
//! only where a velocity window binds, the mapping wins after all: the tracking run's slower
//! clock mends those steps, and the grid, ranked at the demonstration's clock, shrank a fast
//! motion only because a smaller one lags less. Where the mapping's run does not only lag, the
//! grid is searched again with lagging steps excused from the misses, and its winner taken
//! where it is more faithful and its run as run only lags (the bundled Panda pair on a fast
//! single lift: ×0.9 instead of ×0.2 with the box 0.36 m higher). Whether the grid's winner
//! is faithful is first judged by what it ranks first, before its checks as run: those are
//! the search's dearest part, and they are made only where neither choice for the lag holds
//! (Baxter's MSRC-12 p21: 11 s of search instead of 24 s, the same placement). The best few
//! are then checked as the run will track them; such a
//! check goes through the crate's one tracking loop ([`track_while`]) with the run's own
//! settings, and the winner's is the tracking run's first pass (nothing is tracked twice).
//! Where none of them reaches as run and the closest misses the run's own tolerance, the
//! motion is scaled down around it step by step (`DESCENT`), each step checked as run, until
//! one reaches or holds that tolerance (the search's relaxed box and its stride can hide a
//! miss of a centimetre that only the equalities show). Where the best of the grids misses
//! at every sample, neither the finer grid nor the descent is tried: a miss is found fast.
//!
//! **Tool axis.** Without `tool_axis` in the TOML, each of the tip frame's ±x, ±y, ±z is tried
//! for the left arm with the mirror image for the right (the right tip's axis whose rest
//! direction best mirrors the left's across the sagittal plane), at the chosen placement, and
//! the pair that faces best over the path is kept. Where the search with that pair ends in a
//! placement that misses the run's tolerance as run (steps that only lag at a velocity limit
//! aside: the slower clock is for those), it is made again with each other pair in turn
//! (those that miss at every sample at the mapping aside), and the first whose placement
//! holds as run wins: Romeo's grippers, whose frames are not mirror images, hold some
//! recordings only with their ±y axes. Where the placement holds as run but is not faithful
//! (a fidelity rank beyond `FAITHFUL`), it is made again with each other pair until one is
//! ([`more_faithful`]): the pair chosen at the mapping, where the motion does not reach, need
//! not be the one that lets the arms follow the most faithful deviation. Where no mirrored pair holds, the last resort is a pair
//! that is not a mirror image — one wrist turned by about π from rest to face the other
//! ([`turned_axes`], [`Grip::OneWristTurned`]; Romeo's hands' edges hold the box turns its
//! palms cannot follow), searched as the mirrored ones are (ranked at the mapping, the first
//! that holds as run winning), at the human's heading and then at the turns; a miss stays
//! the mirrored grip's.

use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::arms::{PerArm, Side, Skeleton};
use crate::dmp::Trajectory;
use crate::ik::{approach_width, track_while, Start, StepSettings, TrackSettings, Tracked};
use crate::retarget::{human_arm_length, retarget, robot_body, RetargetSettings, RobotArmGeometry};
use crate::robot::DualArm;
use crate::{Real, Vector3};

/// The largest share of a path's steps that may lag for the mapping to be kept with its lag
/// excused (`Search::holds_lagging`): a fast motion lags where it is fastest (4–12 % of the
/// steps of single synthetic box lifts), a motion beyond reach that the arms chase lags nearly
/// everywhere (69 % of YuMi's MSRC-12 p21 at the mapping).
const LAG_SHARE: Real = 0.25;

/// A fidelity rank (height + reach error in arm lengths + |ln travel ratio|) beyond which a
/// deviation from the mapping is not faithful: the box lifts of the nine robots rank
/// 0.10–0.37 where the search deviates, single recordings whose hands' height error exceeds
/// 0.2 mostly above 0.45.
const FAITHFUL: Real = 0.4;

/// A placement with other palm axes replaces a placement that is not faithful only where it
/// ranks at least this much more faithful ([`more_faithful`]): the search's fidelity (tracked
/// tips, the box held by a cost) and the written trajectory's differ by up to 0.02, and a
/// smaller gain would be a change for nothing.
const FAITHFUL_GAIN: Real = 0.05;

/// Every `COARSE`-th sample of the path is tracked for the coarse grid, every `FINE`-th for the
/// finer grid and the tool axes; the winner is tracked at every sample.
const COARSE: usize = 2;
/// See [`COARSE`].
const FINE: usize = 1;
/// A tip within this of its target counts as reached (m).
pub(crate) const REACHED: Real = 0.002;
/// A candidate whose summed excess over `REACHED` is at most this reaches the path (m).
const MISS_OK: Real = 1e-3;
/// Added to the rank of a candidate that does not reach: any fidelity ranks below reaching.
const UNREACHED: Real = 10.0;
/// Rank per metre of summed miss, for candidates that do not reach.
const MISS_WEIGHT: Real = 100.0;
/// The smallest factor on the body-relative scale tried before nothing at or above it reaches.
pub const SCALE_FLOOR: Real = 0.7;
/// Placements of the fine grid checked as the run will track them, best first.
const STRICT_CHECKS: usize = 4;
/// Placements of the fine grid checked as run whatever the search said of them.
const ALWAYS_CHECKS: usize = 2;
/// Further placements checked as run where none of the first `STRICT_CHECKS` reaches.
const MORE_CHECKS: usize = 4;
/// QP iterations for the first sample (the approach).
const APPROACH_ITERATIONS: usize = 40;

/// Where the body-relative mapping missed, and so why the search deviated from it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlainMiss {
    /// Samples where a tip ended more than 2 mm from its target (or the box off its width).
    pub samples: usize,
    /// The worst tip: `left` or `right`.
    pub worst_arm: String,
    /// Its distance from the target there (m).
    pub worst_distance: Real,
    /// The demonstration time of the worst sample (s).
    pub worst_time: Real,
}

/// How the human motion was placed on the robot (`report.json` → `robot.placement_search`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlacementReport {
    /// Whether the placement was searched (false: the TOML's `[retarget]` gave it).
    pub automatic: bool,
    /// The mapping deviated from (`body_relative` or `metric`).
    pub mapping: String,
    /// The factor on the mapping's scale (1: the mapping itself).
    pub scale_factor: Real,
    /// The offset added to both arms' targets (m, robot root frame).
    pub offset: [Real; 3],
    /// The turn of the placed motion about the root's vertical (rad; 0: the human's heading).
    pub yaw: Real,
    /// Where the mapping itself missed (`None`: it reached, or the TOML placed the motion).
    pub plain_miss: Option<PlainMiss>,
    /// Why the chosen placement deviates from the mapping, in words (empty: it does not).
    pub why: String,
    /// The scale went below [`SCALE_FLOOR`] of the mapping's because nothing at or above it
    /// reached.
    pub below_floor: bool,
    /// The tool axis per arm (tip frame).
    pub tool_axis: PerArm<[Real; 3]>,
    /// Whether the tool axes were inferred (false: the TOML gave them, or no facing).
    pub tool_axis_inferred: bool,
    /// How the inferred tool axes hold the object (mirror images, or one wrist turned: the
    /// last resort where no mirrored pair holds the run's tolerance).
    #[serde(default)]
    pub grip: Grip,
    /// Candidates evaluated (placements and axes).
    pub candidates: usize,
    /// The chosen placement's summed tip miss beyond 2 mm over the samples of the path (m),
    /// without collision rows.
    pub path_miss: Real,
    /// The chosen placement's fidelity rank over the tracked samples (height + reach error in
    /// arm lengths + |ln travel ratio|).
    pub fidelity_rank: Real,
    /// Wall time of the search (s).
    pub seconds: Real,
    /// Of `seconds`, the check as run of the chosen placement, which is the tracking run's
    /// first pass (0 where the run tracked anew): the time the tracking would have taken
    /// without the search.
    pub first_pass_seconds: Real,
    /// The placement chosen first, where the run with it missed even at a slower clock and a
    /// second choice held (the palm axes chosen again with its lagging steps counted against
    /// them, or the motion turned about the vertical; `None`: the first choice is the one
    /// tracked).
    pub first_choice: Option<FirstChoice>,
    /// Whether the candidates' lagging steps (beyond the run's distance only where a velocity
    /// window binds) counted against them: a second choice after a first whose run the
    /// slower clock did not mend. False where they were excused, for the tracking run's
    /// slower clock to mend.
    #[serde(default)]
    pub lag_counted: bool,
}

/// How the tool axes of [`PlacementReport::tool_axis`] hold the object.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Grip {
    /// Mirror images of each other across the sagittal plane (or given by the TOML): the palms
    /// face each other near the rest posture, no wrist turned by more than 90°.
    #[default]
    Mirrored,
    /// Not mirror images: one wrist turns by about π from rest to face the other (Romeo's
    /// hands' edges where its palms cannot follow the box's turn). Inferred only where no
    /// mirrored pair holds the run's tolerance.
    OneWristTurned,
}

/// A placement the run missed with, given up for another ([`PlacementReport::first_choice`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FirstChoice {
    /// Its factor on the mapping's scale.
    pub scale_factor: Real,
    /// Its offset (m, robot root frame).
    pub offset: [Real; 3],
    /// Its turn about the root's vertical (rad).
    pub yaw: Real,
    /// Its tool axis per arm (tip frame).
    pub tool_axis: PerArm<[Real; 3]>,
    /// Steps its run left a tip beyond the unreachable distance.
    pub unreachable_steps: usize,
    /// Its run's clock slowdown.
    pub slowdown: Real,
}

/// What the search returns: the settings, the tool axes and the report.
#[derive(Debug, Clone)]
pub(crate) struct Placed {
    pub(crate) settings: RetargetSettings,
    pub(crate) tool_axes: PerArm<Vector3>,
    pub(crate) report: PlacementReport,
    /// The inferred palm axes held as run only with their lagging steps excused
    /// ([`Lag::Mendable`]): where the run still misses, choosing again with [`Lag::Counts`]
    /// may give others.
    pub(crate) excused: bool,
    /// The mapping, or the grid's winner with lagging steps excused, was kept though the
    /// search missed there, its run only lagging ([`Lag::First`]): where the run still misses,
    /// in any way, it chooses again ([`Lag::Grid`] where it was the mapping, then
    /// [`Lag::Counts`]).
    pub(crate) lagging: bool,
    /// Of those, the mapping itself.
    pub(crate) kept_mapping: bool,
}

/// What a candidate is evaluated with.
pub(crate) struct Search<'a> {
    pub(crate) robot: &'a DualArm,
    /// The corrected paths at the recording's own samples, where candidates are ranked.
    pub(crate) paths: &'a Skeleton<Trajectory>,
    /// The same resampled to the job's rate, where the run tracks them (and [`Self::as_run`]).
    run_paths: &'a Skeleton<Trajectory>,
    pub(crate) settings: TrackSettings,
    /// The tracking run's own settings (the box held by equalities, the arm–arm rows where
    /// the robot has shapes): the mapping itself is checked with them before the search may
    /// stop there.
    strict: TrackSettings,
    /// The run's collision shapes, for the check with [`Self::strict`].
    shapes: Option<&'a crate::robot::CollisionModel>,
    /// The run's own starting postures, for the check with [`Self::strict`].
    strict_seeds: Vec<Vec<Real>>,
    /// Starting postures of the first sample.
    pub(crate) seeds: Vec<Vec<Real>>,
    /// Each joint's limits (±∞ where it has none), in the tracker's column order.
    pub(crate) limits: Vec<(Real, Real)>,
    /// The human's hands' midpoint relative to the shoulders' midpoint, body frame, in arm
    /// lengths, per sample of [`Self::paths`] (`None`: no body frame).
    human: Vec<Option<Vector3>>,
    /// The same per sample of [`Self::run_paths`].
    run_human: Vec<Option<Vector3>>,
    /// The complete checks as run so far.
    runs: Mutex<Vec<Run>>,
    /// Whether candidates are scored with their lagging steps excused (`attempt`'s second
    /// grid): a step beyond `REACHED` where a velocity window binds adds no miss.
    excuse_lag: AtomicBool,
    /// The job's cancellation: a cancelled search's candidates stop at their first step.
    cancel: super::Cancel,
}

/// The human's hands relative to the shoulders' midpoint, in arm lengths, per sample.
fn human_hands(paths: &Skeleton<Trajectory>) -> Vec<Option<Vector3>> {
    super::fidelity::human_poses(paths)
        .into_iter()
        .enumerate()
        .map(|(k, pose)| pose.map(|p| p.hands / human_arm_length(paths, k).max(1e-9)))
        .collect()
}

impl<'a> Search<'a> {
    /// A search on `robot` along `paths` (the recording's samples; `run_paths` the same at
    /// the job's rate), with the tracking run's `settings` turned into the search's
    /// ([`search_settings`]).
    pub(crate) fn new(
        robot: &'a DualArm,
        shapes: Option<&'a crate::robot::CollisionModel>,
        paths: &'a Skeleton<Trajectory>,
        run_paths: &'a Skeleton<Trajectory>,
        settings: &TrackSettings,
        cancel: &super::Cancel,
    ) -> Self {
        Self {
            robot,
            paths,
            run_paths,
            run_human: human_hands(run_paths),
            settings: search_settings(settings),
            strict: *settings,
            shapes,
            strict_seeds: crate::ik::seeds(robot, settings.random_seeds),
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
            human: human_hands(paths),
            runs: Mutex::new(Vec::new()),
            excuse_lag: AtomicBool::new(false),
            cancel: cancel.clone(),
        }
    }
}

/// A candidate's score parts.
#[derive(Debug, Clone, Copy)]
struct Score {
    /// Summed tip miss beyond `REACHED` (m).
    miss: Real,
    /// Fidelity rank (module docs).
    fidelity: Real,
    /// Mean tool-axis angle from facing (rad).
    align: Real,
    /// Mean closeness of the tracked joints to their limits (every fifth sample): for each
    /// joint within `LIMIT_BAND` of its range from a limit, how far inside the band.
    crowding: Real,
    /// Samples beyond `REACHED`, and the worst: (distance, arm, demonstration time from the
    /// start, s).
    missed: usize,
    worst: (Real, Side, Real),
    /// Samples where a tip ended beyond the run's unreachable distance (the run's own
    /// tolerance, looser than `REACHED`).
    beyond: usize,
    /// Whether every sample was tracked (not stopped early).
    complete: bool,
}

impl Score {
    fn hopeless() -> Self {
        Self {
            miss: Real::INFINITY,
            fidelity: 0.0,
            align: 0.0,
            crowding: 0.0,
            missed: usize::MAX,
            worst: (Real::INFINITY, Side::Left, 0.0),
            beyond: usize::MAX,
            complete: false,
        }
    }

    /// The order of checks as run: reaching, then holding the run's tolerance, then the rank.
    fn as_run_rank(&self) -> (u8, Real) {
        let class = if self.reaches() {
            0
        } else if self.passes() {
            1
        } else {
            2
        };
        (class, self.total())
    }

    /// Tracked in full with every tip within the run's unreachable distance: the run's
    /// tolerance holds where this was a check as run, though not `REACHED`.
    fn passes(&self) -> bool {
        self.complete && self.beyond == 0 && self.miss.is_finite()
    }

    fn reaches(&self) -> bool {
        self.miss <= MISS_OK
    }

    /// The rank: reaching first, then fidelity, then facing and room to the limits.
    fn total(&self) -> Real {
        let rest = self.fidelity + ALIGN_WEIGHT * self.align + CROWDING_WEIGHT * self.crowding;
        if self.reaches() {
            rest
        } else {
            UNREACHED + MISS_WEIGHT * self.miss + rest
        }
    }

    /// A lower bound of [`Self::total`] from the miss so far.
    fn lower_bound(miss: Real) -> Real {
        if miss <= MISS_OK {
            0.0
        } else {
            UNREACHED + MISS_WEIGHT * miss
        }
    }
}

/// A joint this close to a limit, as a fraction of its range, crowds it.
const LIMIT_BAND: Real = 0.1;
/// Rank per radian of mean palm-axis angle from facing: facing counts after fidelity (a
/// tenth of a radian off facing ranks like 0.005 arm lengths of height error).
const ALIGN_WEIGHT: Real = 0.05;
/// Rank per unit of crowding (summed band excess per sample): room to the limits counts
/// last, a tie-breaker between placements of equal fidelity.
const CROWDING_WEIGHT: Real = 0.01;
/// Crowding is measured at every this-many-th tracked sample (it varies slowly).
const CROWDING_STRIDE: usize = 5;
/// Travel below this (arm lengths) is none: its ratio is not ranked.
const MIN_TRAVEL: Real = 1e-6;
/// The coarse grid's forward and vertical offsets, in robot arm lengths: the mapping, a
/// little either way, and further forward or up (where reaching usually needs the room).
const COARSE_OFFSETS: [Real; 4] = [0.0, 0.15, -0.15, 0.3];
/// The fine grid around the coarse winner: scale factor steps, and offset steps in arm
/// lengths (half the coarse spacing).
const FINE_FACTORS: [Real; 3] = [0.0, -0.05, 0.05];
/// See [`FINE_FACTORS`].
const FINE_OFFSETS: [Real; 3] = [0.0, -0.075, 0.075];

impl Search<'_> {
    /// Tracks the placement's targets at every `stride`-th sample of the path, as the tracking
    /// run does (the first by multi-start, then velocity windows from the time between the
    /// samples), without collision shapes; the score parts. Stops early once the rank cannot
    /// fall below `bound`.
    fn evaluate(
        &self,
        geometry: &PerArm<RobotArmGeometry>,
        s: &RetargetSettings,
        stride: usize,
        stop: Stop<'_>,
    ) -> Score {
        self.evaluate_with(false, geometry, s, stride, stop, false).0
    }

    /// [`Self::evaluate`] at every sample of the run's paths with the run's own settings,
    /// starting postures and collision shapes: the path as the tracking run will follow it.
    /// A complete check is kept (its score and what it tracked): the same check again costs
    /// nothing, and the tracking run takes the winner's ([`Self::take_run`]).
    fn as_run(&self, geometry: &PerArm<RobotArmGeometry>, s: &RetargetSettings, stop: Stop<'_>) -> Score {
        let axes = PerArm::from_fn(|side| geometry[side].tool_axis);
        let excused = self.excuse_lag.load(Ordering::Relaxed);
        if let Some(run) = self
            .runs()
            .iter()
            .find(|r| r.settings == *s && r.axes == axes && r.excused == excused)
        {
            return run.score;
        }
        let started = Instant::now();
        let (score, tracked) = self.evaluate_with(true, geometry, s, 1, stop, false);
        self.keep_run(s, axes, excused, score, tracked, started);
        score
    }

    /// `f` with the candidates scored with their lagging steps excused ([`Self::excuse_lag`]),
    /// counted again afterwards (also where `f` unwinds).
    fn excusing_lag<R>(&self, f: impl FnOnce() -> R) -> R {
        struct Counted<'a>(&'a AtomicBool);
        impl Drop for Counted<'_> {
            fn drop(&mut self) {
                self.0.store(false, Ordering::Relaxed);
            }
        }
        self.excuse_lag.store(true, Ordering::Relaxed);
        let _counted = Counted(&self.excuse_lag);
        f()
    }

    /// The checks as run made so far (a poisoned lock still holds them).
    fn runs(&self) -> std::sync::MutexGuard<'_, Vec<Run>> {
        self.runs
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// `f` of the complete check as run of `s` with `axes` (scored either way), if there is
    /// one.
    fn with_run<R>(
        &self,
        s: &RetargetSettings,
        axes: &PerArm<Vector3>,
        f: impl FnOnce(&Run) -> R,
    ) -> Option<R> {
        self.runs()
            .iter()
            .find(|r| r.settings == *s && r.axes == *axes)
            .map(f)
    }

    /// Keeps a check as run of `s` with `axes` that tracked every sample (started at
    /// `started`); whether it did.
    fn keep_run(
        &self,
        s: &RetargetSettings,
        axes: PerArm<Vector3>,
        excused: bool,
        score: Score,
        tracked: Option<Tracked>,
        started: Instant,
    ) -> bool {
        let samples = self.run_paths.left.shoulder.times.len();
        let Some(tracked) = tracked.filter(|t| t.steps.len() == samples) else {
            return false;
        };
        self.runs().push(Run {
            settings: *s,
            axes,
            excused,
            score,
            tracked,
            seconds: started.elapsed().as_secs_f64(),
        });
        true
    }

    /// Whether `s` with `geometry`'s tool axes holds the run's tolerance as run: every tip
    /// within the run's unreachable distance, or (with [`Lag::Mendable`]) beyond it only where
    /// a velocity window binds (the tracking run's slower clock is for those), and the box
    /// never relaxed to a cost after the approach (checked as run where it was not yet).
    fn holds_as_run(&self, s: &RetargetSettings, geometry: &PerArm<RobotArmGeometry>, lag: Lag) -> bool {
        let score = self.as_run(geometry, s, &never);
        let axes = PerArm::from_fn(|side| geometry[side].tool_axis);
        let distance = self.strict.unreachable_distance;
        self.with_run(s, &axes, |r| {
            let t = &r.tracked;
            // Steps that only lag (a velocity window binding) are the slower clock's to
            // mend, not the palms': they do not count against the pair.
            let held = t.steps.iter().skip(1).all(|step| !step.relaxed);
            let mendable = lag.excused() && t.unreachable(distance) <= t.lagging(distance);
            held && (score.passes() || mendable)
        })
        .unwrap_or(false)
    }

    /// [`Self::holds_as_run`] with [`Lag::Mendable`], the check as run stopped at the first
    /// step that cannot be excused (relaxed, or beyond the run's distance where no velocity
    /// window binds, or lag at more than `LAG_SHARE` of the steps): a placement that misses
    /// for want of reach is not tracked to its end; and some lagging step within reach at
    /// all, as the run's slower clock asks (`reachable_lag`).
    ///
    /// Where the placement was checked as run already, that check is taken as it is, without
    /// the early stop's share of lagging steps (`LAG_SHARE`): the two judge a run that lags at
    /// more than a quarter of its steps differently (the session-20 note of issue 21).
    fn holds_lagging(&self, s: &RetargetSettings, geometry: &PerArm<RobotArmGeometry>) -> bool {
        let axes = PerArm::from_fn(|side| geometry[side].tool_axis);
        if self.with_run(s, &axes, |_| ()).is_none() {
            let started = Instant::now();
            let (score, tracked) = self.evaluate_with(true, geometry, s, 1, &never, true);
            if !self.keep_run(s, axes, false, score, tracked, started) {
                return false;
            }
        }
        if !self.holds_as_run(s, geometry, Lag::Mendable) {
            return false;
        }
        // And, as the run's slower clock asks before it slows, some lagging step within
        // reach at all (a target out of reach lags at any clock). The probe runs on a copy of
        // what was tracked: the other candidates' checks need the lock meanwhile.
        let distance = self.strict.unreachable_distance;
        let Some(lagged) = self.with_run(s, &axes, |run| {
            (run.tracked.unreachable(distance) > 0).then(|| run.tracked.clone())
        }) else {
            return false;
        };
        let Some(tracked) = lagged else {
            return true;
        };
        let targets = retarget(self.run_paths, geometry, s);
        super::reachable_lag(self.robot, self.shapes, &targets, &tracked, &self.strict).unwrap_or(false)
    }

    /// Of `pairs` (tool axes, left and right), those that do not miss at every sample at the
    /// placement `s` (every `COARSE`-th sample tracked), best ranked first: a box wider than
    /// the arms can hold misses whatever the palms do, and searching with such a pair would
    /// only make the miss slower.
    fn hopeful(
        &self,
        geometry: &PerArm<RobotArmGeometry>,
        s: &RetargetSettings,
        pairs: Vec<(Vector3, Vector3)>,
    ) -> Vec<(Vector3, Vector3)> {
        let samples = self.paths.left.shoulder.times.len().div_ceil(COARSE);
        let scores = scores_of(pairs.len(), pairs.len(), |i, stop| {
            self.evaluate(&with_tool_axes(geometry, pairs[i]), s, COARSE, stop)
        });
        rank(pairs, scores)
            .into_iter()
            .filter(|(_, score)| score.complete && score.missed < samples)
            .map(|(pair, _)| pair)
            .collect()
    }

    /// What the complete check as run of `s` with `axes` tracked, if there was one: exactly
    /// what the tracking run would track at the demonstration's clock; with its wall time (s),
    /// which the search's spent as the tracking run's first pass.
    pub(crate) fn take_run(&self, s: &RetargetSettings, axes: &PerArm<Vector3>) -> Option<(Tracked, Real)> {
        let mut runs = self.runs();
        let i = runs.iter().position(|r| r.settings == *s && r.axes == *axes)?;
        let run = runs.swap_remove(i);
        Some((run.tracked, run.seconds))
    }

    /// [`Self::evaluate`] (`as_run` false) or [`Self::as_run`] (true), through the crate's one
    /// tracking loop ([`track_while`]); with the score, what was tracked (`None` where the
    /// tracker could not run).
    ///
    /// Kept whole: the score's parts accumulate in the one callback the loop calls after each
    /// sample, which also decides the early stop from them.
    fn evaluate_with(
        &self,
        as_run: bool,
        geometry: &PerArm<RobotArmGeometry>,
        s: &RetargetSettings,
        stride: usize,
        stop: Stop<'_>,
        lags_only: bool,
    ) -> (Score, Option<Tracked>) {
        // A cancelled search's remaining candidates are not tried (the job says it was
        // cancelled once the search returns).
        if self.cancel.is_cancelled() {
            return (Score::hopeless(), None);
        }
        let (settings, shapes, seeds, paths, human) = if as_run {
            (
                &self.strict,
                self.shapes,
                &self.strict_seeds,
                self.run_paths,
                &self.run_human,
            )
        } else {
            (&self.settings, None, &self.seeds, self.paths, &self.human)
        };
        let step = stride.max(1);
        let all: Vec<_> = retarget(paths, geometry, s).into_iter().step_by(step).collect();
        let times: Vec<Real> = paths.left.shoulder.times.iter().copied().step_by(step).collect();
        let picked_human: Vec<Option<Vector3>>;
        let human: &[Option<Vector3>] = if step > 1 {
            picked_human = human.iter().step_by(step).copied().collect();
            &picked_human
        } else {
            human
        };
        let start = Start {
            seeds,
            // As the run's own approach ranks its seeds where this is the run; the search
            // ranks by the job's box width.
            box_width: if as_run {
                approach_width(settings, &all)
            } else {
                s.box_width
            },
            stop: Some(self.cancel.flag()),
        };
        let (mid_robot, robot_length) = robot_body(geometry);
        let nl = self.robot.left.chain.dof();
        let mut states = PerArm::from_fn(|side| self.robot.arm(side).chain.state());
        let mut score = Score {
            miss: 0.0,
            fidelity: 0.0,
            align: 0.0,
            crowding: 0.0,
            missed: 0,
            worst: (0.0, Side::Left, 0.0),
            beyond: 0,
            complete: false,
        };
        let (mut compared, mut crowded) = (0usize, 0usize);
        let mut first: Option<(Vector3, Vector3)> = None;
        let (mut travel_robot, mut travel_human) = (0.0 as Real, 0.0 as Real);
        let (mut limited_before, mut lag_steps) = (false, 0usize);
        let excuse_lag = self.excuse_lag.load(Ordering::Relaxed);
        let tracked = track_while(self.robot, shapes, &all, &times, settings, &start, |i, r, q| {
            if self.cancel.is_cancelled() {
                return ControlFlow::Break(());
            }
            // With `lags_only`, the first step after the approach that is relaxed or beyond
            // the run's distance without a velocity window binding (as `Tracked::lags_at`
            // counts it) ends the check: it cannot hold with its lagging steps excused; and so
            // does lag at more than `LAG_SHARE` of the steps.
            let limited = r.velocity_limited || limited_before;
            limited_before = r.velocity_limited;
            let far = r.tip_error.left.max(r.tip_error.right);
            // A NaN error is beyond.
            let beyond = far.is_nan() || far > settings.unreachable_distance;
            if lags_only && i > 0 {
                lag_steps += usize::from(beyond);
                let too_many = lag_steps as Real > LAG_SHARE * all.len() as Real;
                if r.relaxed || (beyond && !limited) || too_many {
                    return ControlFlow::Break(());
                }
            }
            let mut excess = (r.tip_error.left - REACHED).max(0.0) + (r.tip_error.right - REACHED).max(0.0);
            if let Some(w) = s.box_width {
                excess += ((r.tip_distance - w).abs() - REACHED).max(0.0);
            }
            let excess = if excess.is_finite() { excess } else { 1.0 };
            // Excused, a lagging step adds nothing (the run's slower clock is for it).
            let excess = if excuse_lag && limited { 0.0 } else { excess };
            let farthest = r.tip_error.left.max(r.tip_error.right);
            if (farthest.is_nan() || farthest > settings.unreachable_distance) && !(excuse_lag && limited) {
                score.beyond += 1;
            }
            if excess > 0.0 {
                score.missed += 1;
                for side in Side::BOTH {
                    let e = r.tip_error[side];
                    if e.is_nan() || e > score.worst.0 {
                        score.worst = (e, side, times[i] - times[0]);
                    }
                }
            }
            score.miss += excess;
            score.align += r.align_error.left + r.align_error.right;
            if i % CROWDING_STRIDE == 0 {
                crowded += 1;
                for (&q, &(lo, hi)) in q.iter().zip(&self.limits) {
                    let range = hi - lo;
                    if range.is_finite() && range > 0.0 {
                        let room = (q - lo).min(hi - q) / range;
                        score.crowding += (LIMIT_BAND - room).max(0.0);
                    }
                }
            }
            // Fidelity: the tracked tips' midpoint against the human's, in arm lengths.
            if let Some(h) = human.get(i).copied().flatten() {
                let (ql, qr) = q.split_at(nl);
                if self.robot.left.chain.forward(ql, &mut states.left).is_ok()
                    && self.robot.right.chain.forward(qr, &mut states.right).is_ok()
                {
                    let hands = (states.left.tip_position() + states.right.tip_position()) * 0.5;
                    let r = (hands - mid_robot) / robot_length;
                    score.fidelity += (r.z - h.z).abs() + (r.norm() - h.norm()).abs();
                    let (r0, h0) = *first.get_or_insert((r, h));
                    travel_robot = travel_robot.max((r - r0).norm());
                    travel_human = travel_human.max((h - h0).norm());
                    compared += 1;
                }
            }
            if stop(score.miss) {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        });
        let Ok(tracked) = tracked else {
            return (Score::hopeless(), None);
        };
        if tracked.steps.len() < all.len() {
            // Stopped early: the parts so far are what the bound was tested against.
            return (score, Some(tracked));
        }
        let travel = if travel_human > MIN_TRAVEL && travel_robot > MIN_TRAVEL {
            (travel_robot / travel_human).ln().abs()
        } else {
            0.0
        };
        score.fidelity = score.fidelity / compared.max(1) as Real + travel;
        score.align /= (2 * all.len().max(1)) as Real;
        score.crowding /= crowded.max(1) as Real;
        score.complete = true;
        (score, Some(tracked))
    }
}

/// Whether a palm-axis pair whose misses as run all lag (a velocity window binding) holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Lag {
    /// As [`Self::Mendable`], and the mapping itself is kept where its run only lags and the
    /// grid's winner is not faithful (the run's first choice only: its second choices search
    /// as before).
    First,
    /// As [`Self::First`], except that the mapping is not kept for its lag: it was, and the
    /// tracking run's slower clock did not mend it. The grid with the lagging steps excused
    /// then: the mapping's lag says nothing of a small deviation's, which a slower clock may
    /// mend (the second choice after a kept mapping, before [`Self::Counts`], which prefers
    /// any motion that does not lag at the human's clock, however small).
    Grid,
    /// It holds: the tracking run's slower clock is for those steps.
    Mendable,
    /// It does not: the slower clock was tried and the run still missed (the second choice).
    Counts,
}

impl Lag {
    /// Whether lagging steps are excused ([`Self::First`] or [`Self::Mendable`]).
    fn excused(self) -> bool {
        self != Self::Counts
    }
}

/// A complete check as run ([`Search::as_run`]).
#[derive(Debug)]
struct Run {
    settings: RetargetSettings,
    axes: PerArm<Vector3>,
    /// Whether `score` excused the lagging steps ([`Search::excuse_lag`]); the tracking is
    /// the same either way.
    excused: bool,
    score: Score,
    tracked: Tracked,
    /// Its wall time (s).
    seconds: Real,
}

/// The placement search (module docs). `base` carries the job's box, orientation and mapping
/// and the robot TOML's `[retarget]` values; where the TOML gave a scale or an offset, those
/// are kept and only the tool axes are inferred (when facing and not given).
///
/// Where the inferred palm axes end in a placement that misses the run's tolerance as run
/// (with [`Lag::Mendable`], steps that only lag at a velocity limit excused: the tracking
/// run's slower clock is for those), the search is made again with each other candidate pair
/// in turn (best ranked at the mapping first); the first whose placement holds as run wins,
/// else the one that came closest (Romeo: ±z misses as run at every placement of some
/// recordings, ±y holds). `grip` says which pairs are candidates: the mirrored ones
/// ([`mirrored_axes`]) or, the run's last resort, those with one wrist turned
/// ([`turned_axes`]) that do not miss at every sample at `base` (`None` where none is left,
/// or the axes are not inferred).
pub(crate) fn place(
    search: &Search<'_>,
    geometry: &PerArm<RobotArmGeometry>,
    base: &RetargetSettings,
    placement_given: bool,
    axes_given: bool,
    lag: Lag,
    grip: Grip,
) -> Option<Placed> {
    let start = Instant::now();
    let infer_axes = base.facing && !axes_given;
    let pairs = match grip {
        Grip::Mirrored => mirrored_axes(geometry),
        Grip::OneWristTurned if infer_axes => {
            let hopeful = search.hopeful(geometry, base, turned_axes(geometry));
            if hopeful.is_empty() {
                return None;
            }
            hopeful
        }
        Grip::OneWristTurned => return None,
    };
    let first = attempt(
        search,
        geometry,
        base,
        placement_given,
        infer_axes.then_some(&pairs[..]),
        lag,
    );
    let mut candidates = first.candidates;
    let several = infer_axes && pairs.len() > 1;
    let best = if several && !search.holds_as_run(&first.chosen, &first.geometry, lag) {
        let (best, n) = fall_back(search, geometry, base, placement_given, first, &pairs, lag);
        candidates += n;
        best
    } else {
        first
    };
    let (best, replaced) = if several && !placement_given {
        let (best, n, replaced) = more_faithful(search, geometry, base, best, &pairs, lag);
        candidates += n;
        (best, replaced)
    } else {
        (best, None)
    };
    // Held only because its lagging steps were excused: where the slower clock does not mend
    // them, the run may choose again with them counted.
    // (The mapping kept for its lag is excused by definition.)
    let excused = best.lagging
        || (several
            && lag.excused()
            && search.holds_as_run(&best.chosen, &best.geometry, Lag::Mendable)
            && !search.holds_as_run(&best.chosen, &best.geometry, Lag::Counts));
    let Attempt {
        chosen,
        geometry: g,
        plain,
        below_floor,
        lagging,
        ..
    } = best;
    let axes = PerArm::from_fn(|side| g[side].tool_axis);
    let at_mapping = chosen
        == RetargetSettings {
            scale_factor: 1.0,
            offset: base.offset,
            ..*base
        };
    let final_score = search.evaluate(&g, &chosen, 1, &never);
    // Where the mapping was kept for its lag, it did not miss as the run tracks it.
    let kept_mapping = lagging && at_mapping;
    let mapping_missed = !placement_given && !plain.reaches() && plain.missed != usize::MAX;
    let plain_miss = (mapping_missed && !kept_mapping).then(|| PlainMiss {
        samples: plain.missed,
        worst_arm: plain.worst.1.name().to_string(),
        worst_distance: plain.worst.0,
        worst_time: plain.worst.2,
    });
    let mut why = why_deviated(
        plain_miss.as_ref(),
        base.mapping.name(),
        below_floor,
        chosen.scale_factor,
    );
    if let Some(r) = replaced {
        // Rounded to 1e-3, `+ 0.0` printing a mirrored −0 as 0.
        let c = |x: Real| (x * 1e3).round() / 1e3 + 0.0;
        let axis = |v: Vector3| format!("[{}, {}, {}]", c(v.x), c(v.y), c(v.z));
        why.push_str(&format!(
            "{}the palm axes were chosen again for fidelity: with {} / {} the best placement that held, \
             ×{:.2}, ranked {:.2} (height + reach error + |ln travel|, arm lengths), with these {:.2}",
            if why.is_empty() { "" } else { "; " },
            axis(r.tool_axis.0),
            axis(r.tool_axis.1),
            r.scale_factor,
            r.fidelity_rank,
            final_score.fidelity,
        ));
    }
    let report = PlacementReport {
        automatic: !placement_given,
        mapping: base.mapping.name().to_string(),
        scale_factor: chosen.scale_factor,
        offset: chosen.offset,
        yaw: chosen.yaw,
        plain_miss,
        why,
        below_floor,
        tool_axis: PerArm::from_fn(|side| axes[side].into()),
        tool_axis_inferred: infer_axes,
        grip: if infer_axes { grip } else { Grip::Mirrored },
        candidates,
        path_miss: final_score.miss,
        fidelity_rank: final_score.fidelity,
        seconds: start.elapsed().as_secs_f64(),
        first_pass_seconds: 0.0,
        first_choice: None,
        lag_counted: lag == Lag::Counts,
    };
    Some(Placed {
        settings: chosen,
        tool_axes: axes,
        report,
        excused,
        lagging,
        kept_mapping,
    })
}

/// `yaws` ordered by how well the placement `s` with `geometry`'s tool axes, turned by each,
/// tracks in the search (every sample, no collision shapes; best first): the order in which
/// turns are searched in full.
pub(crate) fn rank_yaws(
    search: &Search<'_>,
    geometry: &PerArm<RobotArmGeometry>,
    s: &RetargetSettings,
    yaws: &[Real],
) -> Vec<Real> {
    let scores = scores_of(yaws.len(), yaws.len(), |i, stop| {
        search.evaluate(geometry, &RetargetSettings { yaw: yaws[i], ..*s }, FINE, stop)
    });
    rank(yaws.to_vec(), scores)
        .into_iter()
        .map(|(yaw, _)| yaw)
        .collect()
}

/// The search made again from `best` with each other pair of `pairs`, best ranked at the
/// mapping first, those that miss at every sample there aside (a box wider than the arms can
/// hold misses whatever the palms do: searching again would only make the miss slower); the
/// first that holds as run (by `lag`) wins, else the closest as run. Returns it and the
/// candidates evaluated.
fn fall_back(
    search: &Search<'_>,
    geometry: &PerArm<RobotArmGeometry>,
    base: &RetargetSettings,
    placement_given: bool,
    mut best: Attempt,
    pairs: &[(Vector3, Vector3)],
    lag: Lag,
) -> (Attempt, usize) {
    let chosen = (best.geometry.left.tool_axis, best.geometry.right.tool_axis);
    let others: Vec<(Vector3, Vector3)> = pairs.iter().copied().filter(|p| *p != chosen).collect();
    let with_axes = |p: (Vector3, Vector3)| with_tool_axes(geometry, p);
    let mut candidates = others.len();
    let mut closest = search.as_run(&best.geometry, &best.chosen, &never);
    for pair in search.hopeful(geometry, base, others) {
        let a = attempt(search, &with_axes(pair), base, placement_given, None, lag);
        candidates += a.candidates;
        let holds = search.holds_as_run(&a.chosen, &a.geometry, lag);
        let score = search.as_run(&a.geometry, &a.chosen, &never);
        if holds || score.as_run_rank() < closest.as_run_rank() {
            (closest, best) = (score, a);
        }
        if holds {
            break;
        }
    }
    (best, candidates)
}

/// Where `best` holds as run but is not faithful (a fidelity rank beyond [`FAITHFUL`]), the
/// search made again with each other pair of `pairs` that does not miss at every sample at
/// `best`'s placement (best ranked there first), until one is faithful: a placement that
/// holds as run without its lagging steps excused, is at least [`FAITHFUL_GAIN`] more
/// faithful and not below the floor unless `best` is, replaces it. The palm pair is chosen
/// at the mapping, where the motion does not reach; at a deviation another pair can let the
/// arms follow a more faithful placement (PR2 on a synthetic lift: with −z/−z the best that
/// holds is ×0.70, heights 0.20 arm lengths off the human's; with −y/+y ×0.95 at 0.02).
/// Each other pair's search stops once its grid ranks first no more faithful than that, and
/// its descent stays at or above the floor: below it, a pair that holds nowhere spends seconds
/// on checks as run (Baxter, single lifts: 3.6 s on one pair), so another pair is not found
/// there even where `best` is below the floor.
/// Returns the winner, the candidates evaluated, and what it replaced.
fn more_faithful(
    search: &Search<'_>,
    geometry: &PerArm<RobotArmGeometry>,
    base: &RetargetSettings,
    best: Attempt,
    pairs: &[(Vector3, Vector3)],
    lag: Lag,
) -> (Attempt, usize, Option<Replaced>) {
    let fidelity = |a: &Attempt| search.evaluate(&a.geometry, &a.chosen, 1, &never).fidelity;
    if !search.holds_as_run(&best.chosen, &best.geometry, lag) {
        return (best, 0, None);
    }
    let first_rank = fidelity(&best);
    if first_rank <= FAITHFUL {
        return (best, 0, None);
    }
    let first = Replaced {
        tool_axis: (best.geometry.left.tool_axis, best.geometry.right.tool_axis),
        scale_factor: best.chosen.scale_factor,
        fidelity_rank: first_rank,
    };
    let others: Vec<(Vector3, Vector3)> = pairs.iter().copied().filter(|p| *p != first.tool_axis).collect();
    let mut candidates = others.len();
    let (mut best, mut rank) = (best, first_rank);
    for pair in search.hopeful(geometry, &best.chosen, others) {
        let bound = Some(rank - FAITHFUL_GAIN);
        let a = match attempt_within(
            search,
            &with_tool_axes(geometry, pair),
            base,
            false,
            None,
            lag,
            bound,
        ) {
            Ok(a) => a,
            Err(n) => {
                candidates += n;
                continue;
            }
        };
        candidates += a.candidates;
        if (a.below_floor && !best.below_floor) || !search.holds_as_run(&a.chosen, &a.geometry, Lag::Counts) {
            continue;
        }
        let r = fidelity(&a);
        if r < rank - FAITHFUL_GAIN {
            (best, rank) = (a, r);
        }
        if rank <= FAITHFUL {
            break;
        }
    }
    let replaced = (rank < first_rank).then_some(first);
    (best, candidates, replaced)
}

/// The placement [`more_faithful`] replaced: its palm axes, factor and fidelity rank.
#[derive(Debug, Clone, Copy)]
struct Replaced {
    tool_axis: (Vector3, Vector3),
    scale_factor: Real,
    fidelity_rank: Real,
}

/// `geometry` with the tool axes of `pair` (left, right).
fn with_tool_axes(geometry: &PerArm<RobotArmGeometry>, pair: (Vector3, Vector3)) -> PerArm<RobotArmGeometry> {
    let mut g = *geometry;
    (g.left.tool_axis, g.right.tool_axis) = pair;
    g
}

/// One search with given palm axes, or inferring them among `pairs` (at the mapping, and
/// again where the placement moved).
struct Attempt {
    chosen: RetargetSettings,
    /// The arms' geometry with the chosen tool axes.
    geometry: PerArm<RobotArmGeometry>,
    /// The mapping's own score (where the search deviated from it: why).
    plain: Score,
    below_floor: bool,
    /// The mapping was kept though it missed in the search: its run as run only lags.
    lagging: bool,
    candidates: usize,
}

/// The search of [`place`] with the tool axes of `geometry`, or inferred among `pairs`.
fn attempt(
    search: &Search<'_>,
    geometry: &PerArm<RobotArmGeometry>,
    base: &RetargetSettings,
    placement_given: bool,
    pairs: Option<&[(Vector3, Vector3)]>,
    lag: Lag,
) -> Attempt {
    match attempt_within(search, geometry, base, placement_given, pairs, lag, None) {
        Ok(a) => a,
        Err(_) => unreachable!("only a fidelity bound gives up on an attempt"),
    }
}

/// [`attempt`], given up (`Err`, with the candidates evaluated) once what its grid ranks
/// first is no more faithful than `beyond` (a fidelity rank): the checks as run, the
/// search's dearest part, pick from that ranking, so they could only end less faithful (bar
/// the lag's choices).
fn attempt_within(
    search: &Search<'_>,
    geometry: &PerArm<RobotArmGeometry>,
    base: &RetargetSettings,
    placement_given: bool,
    pairs: Option<&[(Vector3, Vector3)]>,
    lag: Lag,
    beyond: Option<Real>,
) -> Result<Attempt, usize> {
    let mut candidates = 0;
    let unit = robot_body(geometry).1;
    let with = |factor: Real, dx: Real, dz: Real| RetargetSettings {
        scale_factor: factor,
        offset: [base.offset[0] + dx, base.offset[1], base.offset[2] + dz],
        ..*base
    };
    let mut chosen = with(1.0, 0.0, 0.0);
    // The palm axes first, at the mapping itself: a tool axis that cannot face pulls the tips
    // off their targets and would send the search away from the mapping for nothing.
    let mut g = *geometry;
    // The pairs ranked by the search; the best few that reach are checked as the run will
    // track them (its approach, its equalities), and the first that reaches there wins: a
    // pair that faces with a free box rotation can leave the tips short once the rotation is
    // held (Centauro: +x/+x reaches in the search, −x/−x in the run).
    let pick_axes = |g: &mut PerArm<RobotArmGeometry>,
                     pairs: &[(Vector3, Vector3)],
                     at: &RetargetSettings,
                     stride: usize|
     -> usize {
        let with_axes = |i: usize| {
            let mut h = *g;
            (h.left.tool_axis, h.right.tool_axis) = pairs[i];
            h
        };
        // Only those that reach matter after the first (module docs): the others may stop.
        let scores = scores_of(pairs.len(), 1, |i, stop| {
            search.evaluate(&with_axes(i), at, stride, stop)
        });
        let ranked = rank((0..pairs.len()).collect(), scores);
        let (i, checked, _) = first_as_run(&ranked, 0, |&i, bound| search.as_run(&with_axes(i), at, bound));
        *g = with_axes(i);
        checked
    };
    if let Some(pairs) = pairs {
        candidates += pairs.len() + pick_axes(&mut g, pairs, &chosen, COARSE);
    }
    let geometry = &g;
    let mut plain = search.evaluate(geometry, &chosen, 1, &never);
    candidates += 1;
    // Reaching with the box held by a cost is not enough to stop at the mapping: the run holds
    // it (and its rotation) by equalities, which can leave a tip short where a cost does not.
    let mut strict_miss = false;
    if plain.reaches() && !placement_given {
        let strict = search.as_run(geometry, &chosen, &never);
        candidates += 1;
        if !strict.reaches() {
            plain = strict;
            strict_miss = true;
        }
    }
    let mut below_floor = false;
    let mut lagging = false;
    if !placement_given && !plain.reaches() {
        // The search ranks at the demonstration's clock, where a fast motion misses only
        // because a velocity window binds, and a smaller motion lags less: the grid can
        // shrink the human's motion for what the tracking run's slower clock mends. Where
        // its winner is not faithful (below the floor, or a fidelity rank beyond
        // `FAITHFUL`) and the mapping's check as run leaves tips beyond the run's distance
        // only where a velocity window binds (with `Lag::First`), the mapping wins. Where
        // the mapping's run does not only lag, the grid again with the lagging steps
        // excused: a small deviation that only lags beats a motion shrunk for speed, where
        // its run as run only lags too and it is more faithful.
        let fidelity = |c: &RetargetSettings| search.evaluate(geometry, c, 1, &never).fidelity;
        let unfaithful = |c: &RetargetSettings| {
            matches!(lag, Lag::First | Lag::Grid)
                && (c.scale_factor < SCALE_FLOOR - 1e-9 || fidelity(c) > FAITHFUL)
        };
        // The mapping where its run only lags, else the grid's winner with lagging steps
        // excused where it is more faithful than `reference` and its run only lags; with the
        // candidates evaluated.
        let mapping = chosen;
        let lag_choice = |reference: &RetargetSettings| -> (Option<RetargetSettings>, usize) {
            if lag == Lag::First && search.holds_lagging(&mapping, geometry) {
                return (Some(mapping), 2);
            }
            let (c2, n) = search.excusing_lag(|| search_grid(search, geometry, &with, unit, strict_miss));
            let better = c2 != *reference && fidelity(&c2) < fidelity(reference);
            (
                (better && search.holds_lagging(&c2, geometry)).then_some(c2),
                n + 4,
            )
        };
        let ranked = rank_grid(search, geometry, &with, unit, strict_miss);
        candidates += ranked.candidates;
        let top = ranked.top();
        if beyond.is_some_and(|b| fidelity(&top) >= b) {
            return Err(candidates);
        }
        // The grid's checks as run are the search's dearest part: where what it ranks first
        // is not faithful, the choices for the lag come first, and the checks only where
        // neither holds.
        let early = unfaithful(&top);
        let mut kept = None;
        if early {
            let (k, n) = lag_choice(&top);
            (kept, candidates) = (k, candidates + n);
        }
        if kept.is_none() {
            let (c, n) = check_grid(
                search,
                geometry,
                &with,
                unit,
                ranked,
                if beyond.is_some() { SCALE_FLOOR } else { 0.0 },
            );
            candidates += n;
            if !early && unfaithful(&c) {
                let (k, n) = lag_choice(&c);
                (kept, candidates) = (k, candidates + n);
            }
            if kept.is_none() {
                chosen = c;
            }
        }
        if let Some(k) = kept {
            chosen = k;
            lagging = true;
        }
        below_floor = chosen.scale_factor < SCALE_FLOOR - 1e-9;
    }
    // The axes again where the placement moved (the best pair may differ there: a pair that
    // reaches with the mapping's axes can still rank below another that faces better, and
    // the ranking's facing term keeps the arms apart — Baxter p21 approached through itself
    // with the mapping's pair).
    let mut g = *geometry;
    if let Some(pairs) = pairs.filter(|_| chosen != with(1.0, 0.0, 0.0)) {
        candidates += pairs.len() + pick_axes(&mut g, pairs, &chosen, FINE);
        let same = Side::BOTH
            .iter()
            .all(|&side| g[side].tool_axis == geometry[side].tool_axis);
        // The pair the placement was checked with as run stays unless the new one does at
        // least as well as run (the new pick may not have been checked as run at all).
        if !same {
            let before = search.as_run(geometry, &chosen, &never);
            // Stops once it cannot rank before the old pair (a hopeless pair as run is slow):
            // where the old pair holds the run's tolerance, a larger miss cannot win. Where it
            // does not, the new one may still hold it with a larger summed miss: no stop.
            let holds = before.as_run_rank().0 < 2;
            let beaten = |miss: Real| holds && Score::lower_bound(miss) > before.total();
            let after = search.as_run(&g, &chosen, &beaten);
            candidates += 2;
            if before.as_run_rank() < after.as_run_rank() {
                g = *geometry;
            }
        }
    }
    Ok(Attempt {
        chosen,
        geometry: g,
        plain,
        below_floor,
        lagging,
        candidates,
    })
}

/// The grids of the module docs, where the mapping does not reach: coarse at or above the
/// floor, smaller factors only if nothing there reaches, then fine around the best; the best
/// few checked as run ([`check_grid`]). `with(factor, dx, dz)`: the base settings with that
/// deviation; `strict_miss`: the mapping reaches only by the search's relaxed box (not a
/// candidate). Returns the winner and the candidates evaluated.
fn search_grid(
    search: &Search<'_>,
    geometry: &PerArm<RobotArmGeometry>,
    with: &dyn Fn(Real, Real, Real) -> RetargetSettings,
    unit: Real,
    strict_miss: bool,
) -> (RetargetSettings, usize) {
    let ranked = rank_grid(search, geometry, with, unit, strict_miss);
    let candidates = ranked.candidates;
    let (c, n) = check_grid(search, geometry, with, unit, ranked, 0.0);
    (c, candidates + n)
}

/// The grids of [`search_grid`] ranked in the search, before any check as run.
struct RankedGrid {
    /// The fine grid in rank order; empty where the best of the coarse grids misses at every
    /// sample (hopeless: [`Self::best`] is then the winner).
    fine: Vec<(RetargetSettings, Score)>,
    /// The best of the coarse grids.
    best: RetargetSettings,
    candidates: usize,
}

impl RankedGrid {
    /// What the search ranks first: the likely winner before the checks as run.
    fn top(&self) -> RetargetSettings {
        self.fine.first().map_or(self.best, |(c, _)| *c)
    }
}

/// [`search_grid`]'s ranking: the coarse grids, and the fine one around their best ranked.
fn rank_grid(
    search: &Search<'_>,
    geometry: &PerArm<RobotArmGeometry>,
    with: &dyn Fn(Real, Real, Real) -> RetargetSettings,
    unit: Real,
    strict_miss: bool,
) -> RankedGrid {
    let mut candidates = 0;
    let base = with(1.0, 0.0, 0.0);
    // Coarse, on every COARSE-th sample: at or above the floor first.
    let grid = |factors: &[Real]| {
        let mut out = Vec::new();
        for &factor in factors {
            for dx in COARSE_OFFSETS {
                for dz in COARSE_OFFSETS {
                    out.push(with(factor, dx * unit, dz * unit));
                }
            }
        }
        out
    };
    let mut coarse = grid(&[1.0, 0.85, SCALE_FLOOR]);
    if strict_miss {
        // The mapping itself reaches only by the search's relaxed box: not a candidate.
        coarse.retain(|c| *c != with(1.0, 0.0, 0.0));
    }
    candidates += coarse.len();
    let (mut best, mut score) = best_of(search, geometry, &coarse, COARSE);
    if !score.reaches() {
        let smaller = grid(&[0.5, 0.35, 0.2]);
        candidates += smaller.len();
        let (b, s) = best_of(search, geometry, &smaller, COARSE);
        if s.total() < score.total() {
            (best, score) = (b, s);
        }
    }
    // Hopeless: where the best of the grids misses at every sample, the finer grid and the
    // descent (steps of 5 % and 0.075 arm lengths around it) do not make it reach, and would
    // only make the miss slower (PR2 with a box of 2.44 m, 2.4 m beyond its span: 2.6 s of
    // search; a Romeo recording: a miss either way).
    let samples = search.paths.left.shoulder.times.len().div_ceil(COARSE);
    if !score.reaches() && score.complete && score.missed >= samples {
        return RankedGrid {
            fine: Vec::new(),
            best,
            candidates,
        };
    }
    // Finer, around the best, on every FINE-th sample; not below the floor unless the
    // best already is.
    let floor = if best.scale_factor >= SCALE_FLOOR - 1e-9 {
        SCALE_FLOOR
    } else {
        0.1
    };
    let (bx, bz) = (best.offset[0] - base.offset[0], best.offset[2] - base.offset[2]);
    let mut fine = Vec::new();
    for df in FINE_FACTORS {
        for ddx in FINE_OFFSETS {
            for ddz in FINE_OFFSETS {
                let c = with(
                    (best.scale_factor + df).clamp(floor, 1.0),
                    bx + ddx * unit,
                    bz + ddz * unit,
                );
                // A clamped factor repeats a candidate: once is enough.
                if !fine.contains(&c) {
                    fine.push(c);
                }
            }
        }
    }
    candidates += fine.len();
    if strict_miss {
        fine.retain(|c| *c != with(1.0, 0.0, 0.0));
    }
    let scores = scores_of(fine.len(), ALWAYS_CHECKS, |i, stop| {
        search.evaluate(geometry, &fine[i], FINE, stop)
    });
    RankedGrid {
        fine: rank(fine, scores),
        best,
        candidates,
    }
}

/// [`search_grid`]'s checks: the best few of the ranked fine grid, in rank order, checked as
/// the run will track them, and the descent where none reaches. Returns the winner and the
/// candidates evaluated.
fn check_grid(
    search: &Search<'_>,
    geometry: &PerArm<RobotArmGeometry>,
    with: &dyn Fn(Real, Real, Real) -> RetargetSettings,
    unit: Real,
    ranked: RankedGrid,
    descent_floor: Real,
) -> (RetargetSettings, usize) {
    if ranked.fine.is_empty() {
        return (ranked.best, 0);
    }
    let base = with(1.0, 0.0, 0.0);
    let mut candidates = 0;
    // The best few, in rank order, checked as the run will track them (its approach, its
    // equalities, its collision rows): the first that reaches wins, else the closest as run.
    let (mut c, checked, score) = first_as_run(&ranked.fine, ALWAYS_CHECKS, |c, bound| {
        search.as_run(geometry, c, bound)
    });
    candidates += checked;
    // Where none reaches as run (the search's relaxed box or its stride hid a miss) and the
    // closest misses the run's own tolerance too, smaller motions around it, step by step,
    // until one reaches or holds that tolerance as run: a motion scaled down is a lesser
    // defect than a miss (below the floor too, which the report then says).
    // A level that comes no closer as run than the best so far ends the descent (the miss
    // does not come from the motion's size: Romeo's facing grip with the hands low), and
    // the best as run of all levels is kept.
    let mut best = score;
    let closest = c;
    let (cx, cz) = (
        closest.offset[0] - base.offset[0],
        closest.offset[2] - base.offset[2],
    );
    for step in DESCENT {
        let factor = closest.scale_factor * step;
        if best.as_run_rank().0 < 2 || factor < descent_floor - 1e-9 {
            break;
        }
        let mut level = Vec::new();
        for ddx in FINE_OFFSETS {
            for ddz in FINE_OFFSETS {
                level.push(with(factor, cx + ddx * unit, cz + ddz * unit));
            }
        }
        candidates += level.len();
        let scores = scores_of(level.len(), ALWAYS_CHECKS, |i, stop| {
            search.evaluate(geometry, &level[i], FINE, stop)
        });
        let (l, checked, score) = first_as_run(&rank(level, scores), ALWAYS_CHECKS, |c, bound| {
            search.as_run(geometry, c, bound)
        });
        candidates += checked;
        if score.as_run_rank() < best.as_run_rank() {
            (c, best) = (l, score);
        } else {
            break;
        }
    }
    (c, candidates)
}

/// Where no placement of the grids reaches as run: factors on the closest one's scale tried
/// in turn (each with the fine offsets around it), the first that reaches as run winning.
const DESCENT: [Real; 5] = [0.9, 0.8, 0.65, 0.5, 0.35];

/// `PlacementReport::why`: where the mapping missed, and whether the scale had to go below
/// the floor (empty where the mapping reached).
fn why_deviated(plain_miss: Option<&PlainMiss>, mapping: &str, below_floor: bool, factor: Real) -> String {
    let Some(m) = plain_miss else {
        return String::new();
    };
    format!(
        "at the {} mapping {} samples were out of reach, worst the {} tip {:.0} mm off at t = {:.2} s{}",
        mapping.replace('_', "-"),
        m.samples,
        m.worst_arm,
        m.worst_distance * 1e3,
        m.worst_time,
        if below_floor {
            format!("; nothing at or above {SCALE_FLOOR} of its scale reached, so the motion is scaled by {factor:.2}")
        } else {
            String::new()
        }
    )
}

/// The best of `candidates` (ties: the first) by rank, and its score.
fn best_of(
    search: &Search<'_>,
    geometry: &PerArm<RobotArmGeometry>,
    candidates: &[RetargetSettings],
    stride: usize,
) -> (RetargetSettings, Score) {
    let scores = scores_of(candidates.len(), 1, |i, bound| {
        search.evaluate(geometry, &candidates[i], stride, bound)
    });
    let totals: Vec<Real> = scores.iter().map(Score::total).collect();
    let i = argmin(&totals);
    (candidates[i], scores[i])
}

/// When a candidate's evaluation may stop, given its summed miss so far: once its rank cannot
/// win, or once it cannot matter any more (a better-ranked one already reaches as run).
type Stop<'a> = &'a dyn Fn(Real) -> bool;

/// A [`Stop`] that never stops (every score complete).
fn never(_miss: Real) -> bool {
    false
}

/// `score(i, stop)` for `i` in `0..n` on all cores ([`parallel`]), `stop` saying when the rank
/// can no longer be among the `exact` best found so far by any candidate (read live). The
/// `exact` best are then the same as with every score complete, and any other ranks after
/// them (a stopped score's rank is at least its bound); the order of the others is not.
/// Where the first few of an order matter whatever they score and after them only those
/// that reach (which never stop: their bound is 0), `exact` is those few.
fn scores_of(n: usize, exact: usize, score: impl Fn(usize, Stop<'_>) -> Score + Sync) -> Vec<Score> {
    let scores = std::sync::Mutex::new(vec![Score::hopeless(); n]);
    parallel(n, exact, |i, best| {
        let beaten = |miss: Real| Score::lower_bound(miss) > best.get();
        let s = score(i, &beaten);
        if let Ok(mut all) = scores.lock() {
            all[i] = s;
        }
        s.total()
    });
    scores.into_inner().unwrap_or_default()
}

/// The `k`-th smallest rank found so far by any thread (∞ until `k` are known). Read while
/// the candidates run, so that one started before better ones finished still stops early;
/// it only ever falls.
#[derive(Debug)]
struct Bound {
    k: usize,
    /// The bound's bits (non-negative floats order like their bit patterns), read without
    /// the lock at every step of every candidate.
    kth: std::sync::atomic::AtomicU64,
    /// The `k` smallest so far, ascending.
    smallest: Mutex<Vec<Real>>,
}

impl Bound {
    fn new(k: usize) -> Self {
        Self {
            k: k.max(1),
            kth: std::sync::atomic::AtomicU64::new(Real::INFINITY.to_bits()),
            smallest: Mutex::new(Vec::new()),
        }
    }

    fn get(&self) -> Real {
        Real::from_bits(self.kth.load(std::sync::atomic::Ordering::Relaxed))
    }

    /// Counts the rank `v` found (NaN and negative values, which no rank is, are ignored).
    fn lower(&self, v: Real) {
        if v.is_nan() || v < 0.0 {
            return;
        }
        let mut smallest = self
            .smallest
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let at = smallest.partition_point(|&x| x <= v);
        if at < self.k {
            smallest.insert(at, v);
            smallest.truncate(self.k);
            if smallest.len() == self.k {
                self.kth.store(
                    smallest[self.k - 1].to_bits(),
                    std::sync::atomic::Ordering::Relaxed,
                );
            }
        }
    }
}

/// `items` with their scores, best rank first (ties: the earlier).
fn rank<T>(items: Vec<T>, scores: Vec<Score>) -> Vec<(T, Score)> {
    let mut out: Vec<(T, Score)> = items.into_iter().zip(scores).collect();
    out.sort_by(|a, b| a.1.total().total_cmp(&b.1.total()));
    out
}

/// Of the best of `ranked`, the first that reaches as the run tracks it (`as_run(item, stop)`,
/// which may stop when `stop` says): the first `always` whatever the search said, then up to
/// `STRICT_CHECKS + MORE_CHECKS` in all of those that reach in the search, each batch on all
/// cores ([`scores_of`], early stops against the best so far; a check stops too once one
/// ranked before it reaches, as it can no longer be the first). Where none reaches as run, the
/// one that came closest as run (the run's own figures decide, not the search's, which already
/// proved wrong for them). Returns it, the checks made, and its score as run.
fn first_as_run<T: Clone + Sync>(
    ranked: &[(T, Score)],
    always: usize,
    as_run: impl Fn(&T, Stop<'_>) -> Score + Sync,
) -> (T, usize, Score) {
    let end = ranked.len().min(STRICT_CHECKS + MORE_CHECKS);
    // The first few whatever the search said (where none reaches there, the run's own
    // figures still pick the closest); further ones only if the search says they reach.
    let first = always.min(end);
    let more = (first..end).take_while(|&i| ranked[i].1.reaches()).count();
    let mut closest: Option<(usize, Score)> = None;
    let mut checked = 0;
    for batch in [0..first, first..first + more] {
        let start = batch.start;
        // The smallest index of the batch that reached: a check ranked after it stops. Only
        // those ranked after a reaching one stop for it, so every one before the first that
        // reaches is complete, and where none reaches none stopped for this.
        let reached = std::sync::atomic::AtomicUsize::new(usize::MAX);
        let scores = scores_of(batch.len(), 1, |i, beaten| {
            let stop = |miss: Real| beaten(miss) || reached.load(std::sync::atomic::Ordering::Relaxed) < i;
            let score = as_run(&ranked[start + i].0, &stop);
            if score.reaches() && reached.load(std::sync::atomic::Ordering::Relaxed) > i {
                reached.fetch_min(i, std::sync::atomic::Ordering::Relaxed);
            }
            score
        });
        checked += scores.len();
        if let Some(i) = scores.iter().position(Score::reaches) {
            return (ranked[start + i].0.clone(), checked, scores[i]);
        }
        for (i, sc) in scores.iter().enumerate() {
            if closest.is_none_or(|(_, c)| sc.total() < c.total()) {
                closest = Some((start + i, *sc));
            }
        }
    }
    match closest {
        Some((i, score)) => (ranked[i].0.clone(), checked, score),
        None => (ranked[0].0.clone(), checked, Score::hopeless()),
    }
}

/// Index of the smallest value (the first of equals).
fn argmin(v: &[Real]) -> usize {
    (0..v.len()).fold(0, |b, i| if v[i] < v[b] { i } else { b })
}

/// `f(i, best)` for `i` in `0..n` on all cores (std's scoped threads: the candidates are few
/// and equal in cost, no pool needed), with `best` the `k`-th smallest value found so far
/// (read live), so that a candidate can stop once it cannot be among the `k` best. Stopping
/// early only ever raises a value above that bound, which is at least the final `k`-th
/// smallest: the `k` best are the same whatever the threads do.
fn parallel(n: usize, k: usize, f: impl Fn(usize, &Bound) -> Real + Sync) -> Vec<Real> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let next = AtomicUsize::new(0);
    let best = Bound::new(k);
    let threads = super::job_threads().min(n.max(1));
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
                        let v = f(i, &best);
                        best.lower(v);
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
pub(crate) fn mirrored_axes(geometry: &PerArm<RobotArmGeometry>) -> Vec<(Vector3, Vector3)> {
    let pairs = mirrored_pairs(geometry, 1.0);
    // Palms that face each other near the rest posture without turning a wrist by more than
    // 90°: both axes at most 90° from pointing at the other tip at rest. Where no pair does
    // (tips that cross at rest, or frames with no such axis), every pair stays a candidate.
    let facing = pairs_facing_at_rest(geometry, &pairs);
    if facing.is_empty() {
        pairs
    } else {
        facing
    }
}

/// For each of the left tip's ±x, ±y, ±z, the right tip's axis whose rest direction best
/// matches `sign` times the left's mirror image across the robot's sagittal plane (world
/// y → −y).
fn mirrored_pairs(geometry: &PerArm<RobotArmGeometry>, sign: Real) -> Vec<(Vector3, Vector3)> {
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
            let mirror = sign * Vector3::new(w.x, -w.y, w.z);
            let right = axes
                .iter()
                .copied()
                .max_by(|p, q| (rr * p).dot(&mirror).total_cmp(&(rr * q).dot(&mirror)))
                .unwrap_or(*a);
            (*a, right)
        })
        .collect()
}

/// The last resort of [`place`]'s palm axes: for each of the left tip's ±x, ±y, ±z, the right
/// tip's axis whose rest direction best mirrors the *opposite* of the left's, kept where
/// exactly one of the two points within 90° of the other tip at rest — a grip that is not a
/// mirror image, one wrist turned by about π from rest to face (Romeo's hands' edges, ±z, hold
/// recordings whose box turn its palms, +y, cannot follow). Empty where no mirrored pair faces
/// at rest (every mirrored pair is a candidate then).
pub(crate) fn turned_axes(geometry: &PerArm<RobotArmGeometry>) -> Vec<(Vector3, Vector3)> {
    let all = mirrored_pairs(geometry, -1.0);
    if pairs_facing_at_rest(geometry, &mirrored_pairs(geometry, 1.0)).is_empty() {
        return Vec::new();
    }
    all.into_iter()
        .filter(|p| {
            let [l, r] = faces_at_rest(geometry, p);
            l != r
        })
        .collect()
}

/// Of `pairs`, those whose tool axes both point within 90° of the other tip at the rest
/// posture.
fn pairs_facing_at_rest(
    geometry: &PerArm<RobotArmGeometry>,
    pairs: &[(Vector3, Vector3)],
) -> Vec<(Vector3, Vector3)> {
    pairs
        .iter()
        .copied()
        .filter(|p| faces_at_rest(geometry, p) == [true, true])
        .collect()
}

/// Whether the left and the right tool axis of `pair` point within 90° of the other tip at
/// the rest posture.
fn faces_at_rest(geometry: &PerArm<RobotArmGeometry>, (l, r): &(Vector3, Vector3)) -> [bool; 2] {
    let towards = geometry.right.rest_tip - geometry.left.rest_tip;
    // At most 90° (a rounding's worth of slack: rest frames often sit exactly square to the
    // line between the tips).
    let slack = -1e-9 * towards.norm();
    [
        (geometry.left.rest_rotation * l).dot(&towards) >= slack,
        (geometry.right.rest_rotation * r).dot(&-towards) >= slack,
    ]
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
            // And the rotation the run holds, as a cost of the same weight: without it a
            // candidate that turns the hands against each other ranks as reaching where the
            // run cannot follow (Centauro's six-joint arms).
            relative_rotation_weight: if job.step.hold_relative && job.step.hold_relative_orientation {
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
        // Each step started where the last one ended: started at the prediction, with the
        // loose convergence above and the box as a heavy cost, TALOS's plain mapping missed
        // at 69 samples instead of 24 (68 mm against 24 mm at worst) and its placement moved.
        start_at_prediction: false,
        ..*job
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::UnitQuaternion;

    /// Two tips 0.4 m apart along y (the left at +y), both frames the world's at rest.
    fn square_tips() -> PerArm<RobotArmGeometry> {
        let arm = |y: Real| RobotArmGeometry {
            shoulder: Vector3::new(0.0, y, 0.3),
            length: 0.6,
            upper_length: 0.3,
            rest_rotation: UnitQuaternion::identity(),
            rest_tip: Vector3::new(0.3, y, 0.0),
            tool_axis: Vector3::z(),
        };
        PerArm {
            left: arm(0.2),
            right: arm(-0.2),
        }
    }

    #[test]
    fn mirrored_axes_face_at_rest_and_turned_ones_have_exactly_one_palm_facing() {
        // By hand: the left tip faces the right along −y, the right faces the left along +y.
        // Mirror images across the sagittal plane (y → −y) of the left's ±x, ±y, ±z are the
        // right's ±x, ∓y, ±z; of those, the pairs with both axes at most 90° from the other
        // tip (perpendicular counts) are all but (+y, −y). The turned pairs pair the left's
        // axis with the mirror of its opposite — (±x, ∓x), (±y, ±y), (±z, ∓z) — and keep those
        // where exactly one of the two faces: (−y, −y) (the left faces, the right turned away)
        // and (+y, +y).
        let g = square_tips();
        let (x, y, z) = (Vector3::x(), Vector3::y(), Vector3::z());
        let mirrored = mirrored_axes(&g);
        assert_eq!(mirrored, vec![(x, x), (-x, -x), (-y, y), (z, z), (-z, -z)]);
        assert_eq!(turned_axes(&g), vec![(y, y), (-y, -y)]);
        for pair in turned_axes(&g) {
            let [l, r] = faces_at_rest(&g, &pair);
            assert_ne!(l, r, "{pair:?}");
        }
    }
}
