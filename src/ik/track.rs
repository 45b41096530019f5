//! Tracking a whole path: one QP per time step (iterated within the step up to a budget),
//! both arms at once, from the rest posture.
//!
//! Sample 0 is approached without velocity bounds (the robot is placed at the first target
//! before the clock starts), in iterations of at most 0.1 rad per joint. From then on the motion of each joint over a step stays within
//! `v_max dt`, and — because the exported velocities are the three-point differences of
//! [`crate::numeric::differentiate`], whose one-sided end formulas weigh two steps as
//! `(3Δ₁ − Δ₂) / 2dt` — the first, second and last steps get the narrower windows that keep
//! those end velocities within the limits too (`|Δ₁| ≤ ⅔ v dt`, `|3Δ₁ − Δ₂| ≤ 2 v dt`,
//! `|3Δₙ − Δₙ₋₁| ≤ 2 v dt`; all contain 0, so holding still is always allowed). Interior
//! velocities are means of two steps, hence within the limits.
//!
//! A step's iterations stop once an increment moves no joint by more than
//! [`TrackSettings::converged_step`] (1e-6 rad: within some 1e-7 rad of the step's optimum).
//! From the third sample on, after a step that reached its targets, they start at the last
//! step's motion continued (where the arms and bodies keep their distances there), so that
//! the first increment is the change of motion, not the whole motion: two or three
//! iterations a step instead of four.
//!
//! A step whose QP has no solution with the relative-position equality is solved again with
//! that equality as a heavily weighted cost instead, and counted; a step Clarabel cannot solve
//! at all is recorded with its status, and the joints stay where they are.

use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use serde::Serialize;

use crate::arms::{PerArm, Side};
use crate::robot::{ArmPair, ChainState, CollisionModel, DualArm, ObstacleRow, RobotError};
use crate::settings::{self, InvalidSetting};
use crate::{Isometry3, Matrix3, Real, Vector3};

use super::qp::{FailReason, StepPath, StepSolver, StepStatus};
use super::step::{DualArmProblem, StepInput, StepSettings};
use super::target::ArmTarget;

/// Relative slack of the out-of-reach backtracking's lower bound on the miss: far above the
/// FK's rounding (about 1e-15 relative), far below any difference the bound decides on.
const MISS_BOUND_SLACK: Real = 1e-9;
/// Slack of the arm–arm distance check after an increment (m).
const DISTANCE_SLACK: Real = 1e-4;
/// Largest joint motion per QP iteration while approaching the first target (rad or m).
const APPROACH_STEP: Real = 0.1;
/// Share of a joint's timing acceleration limit it brakes with before a position limit
/// (the rest is left to the tasks and to the timing).
const BRAKING_SHARE: Real = 0.5;
/// Share of the previous step's motion the smoothness task continues after a step that
/// missed its targets: the motion there is the tasks' pull towards the workspace's edge, and
/// continuing all of it would drive the joints on; none of it leaves the step-to-step jitter.
const OUT_OF_REACH_CARRY: Real = 0.5;
/// Halvings of an increment before it is dropped.
const BACKTRACKS: usize = 8;
/// Bodies within this much more than the obstacle clearance of an obstacle get a row (m).
const OBSTACLE_INFLUENCE: Real = 0.08;
/// The box's relative pose is restored after a step's iterations when it drifted by more
/// than this (m or rad): the equality rows are first-order, and the last of several large
/// increments leaves a second-order error.
const HOLD_TOLERANCE: Real = 1e-7;
/// Restoring iterations at most.
const HOLD_ITERATIONS: usize = 3;
/// A step that leaves a tip farther than this from its target (m) is solved again with the
/// palm alignment weighted `YIELD_SCALE` times less (kept where the tips end closer).
const YIELD_MISS: Real = 0.005;
/// See `YIELD_MISS`.
const YIELD_SCALE: Real = 0.01;

/// Whether either arm's target aligns a tool axis (palms facing): then the box's orientation
/// is held as it is at the end of the approach, not taken from the targets.
fn aligns(t: &PerArm<ArmTarget>) -> bool {
    t.left.align.is_some() || t.right.align.is_some()
}

/// What a step's iterations ended with.
#[derive(Debug, Clone, Copy)]
struct Iterations {
    status: StepStatus,
    iterations: usize,
    relaxed: bool,
    backtracked: bool,
}

/// Settings of a tracking run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrackSettings {
    /// The per-step QP (its `dt` is replaced by each step's time increment).
    pub step: StepSettings,
    /// QP iterations per time step at most.
    pub iterations: usize,
    /// QP iterations for the approach to the first target.
    pub first_iterations: usize,
    /// A tip farther than this from its target after a step counts as unreachable (m).
    pub unreachable_distance: Real,
    /// Weight of the relative position as a cost when the equality is relaxed.
    pub relaxed_weight: Real,
    /// A step's QP iterations stop once an increment moves no joint more than this (rad or m).
    pub converged_step: Real,
    /// Solve a step again with the palm alignment weighted less where it drags a tip off its
    /// target (task priority: the tips and the box first).
    pub yield_orientation: bool,
    /// With `yield_orientation`: along an out-of-reach stretch (the last step's tips missed by
    /// more than `unreachable_distance`), a step after one whose alignment gave way is solved
    /// with it yielded straight away, not at full weight first (out of reach the alignment
    /// always drags the tips: the full-weight solve was kept at 2 % of such steps).
    pub yield_out_of_reach: bool,
    /// From the third sample on, after a step that reached its targets, a step's iterations
    /// start at the last step's motion continued where that start keeps the distances (see
    /// `Tracker::start_at_prediction`), not at the last step's end.
    pub start_at_prediction: bool,
    /// Seeds the first target is solved from besides the rest posture and the middle of the
    /// joint ranges (pseudo-random within the limits, seeded): the lowest residual without
    /// collision wins.
    pub random_seeds: usize,
}

impl TrackSettings {
    /// The step's settings, 1 to 10,000 iterations, positive distances and weights.
    ///
    /// # Errors
    /// The first value out of range.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        self.step.validate()?;
        settings::count("iterations", self.iterations, 1, 10_000, "1 to 10000")?;
        settings::count(
            "first_iterations",
            self.first_iterations,
            1,
            100_000,
            "1 to 100000",
        )?;
        settings::positive("unreachable_distance", self.unreachable_distance)?;
        settings::positive("relaxed_weight", self.relaxed_weight)?;
        settings::within("converged_step", self.converged_step, 0.0, 0.1, "within [0, 0.1]")?;
        settings::count("random_seeds", self.random_seeds, 0, 1000, "0 to 1000")
    }
}

impl Default for TrackSettings {
    fn default() -> Self {
        Self {
            step: StepSettings::default(),
            iterations: 10,
            first_iterations: 200,
            unreachable_distance: 0.01,
            relaxed_weight: 100.0,
            // The iterations contract by some 1e-3 each (Gauss–Newton on weighted tasks that
            // do not all vanish): stopped at an increment below 1e-6, the joints are within
            // about 1e-7 of each step's optimum (against iterations to 1e-13: 9e-8 rad on the
            // bench's carry around a sphere, 5e-8 rad in `tests/ik_track.rs`), 0.1 µm at a
            // 1 m arm's tip; with the step started at the prediction, two or three iterations
            // a step instead of four. (At 2e-6, 1.7e-6 rad in that test.)
            converged_step: 1e-6,
            yield_orientation: true,
            yield_out_of_reach: true,
            start_at_prediction: true,
            random_seeds: 4,
        }
    }
}

/// What happened at one sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StepRecord {
    /// Time stamp (s).
    pub time: Real,
    /// Status of the last QP of the step.
    pub status: StepStatus,
    /// QPs solved.
    pub iterations: usize,
    /// Whether the relative-position equality had to be relaxed.
    pub relaxed: bool,
    /// Whether a QP increment was shortened because parry's distance after it fell below the
    /// safety distance (the linearised rows let it through).
    pub backtracked: bool,
    /// Tip position errors after the step, m.
    pub tip_error: PerArm<Real>,
    /// Distance between the tips after the step, m.
    pub tip_distance: Real,
    /// Angle between the tips' relative rotation `R_lᵀR_r` and the targets' (rad): how far the
    /// held box turned in the hands.
    pub relative_rotation_error: Real,
    /// Whether the palm alignment gave way to the tips' positions at this step (solved again
    /// with the alignment weighted less, because it dragged a tip off its target).
    pub yielded: bool,
    /// Angle between each tool axis and the direction it should point (rad; 0 without an
    /// alignment target): where it stays large, the orientation task gave way to the tips'
    /// positions and the box.
    pub align_error: PerArm<Real>,
    /// Minimum arm–arm distance after the step (`None`: no collision shapes).
    pub min_arm_distance: Option<Real>,
    /// Whether some joint ended the step at the edge of its velocity window (the robot moved
    /// as fast as it may: where the tips also miss their targets, the robot lags the human).
    pub velocity_limited: bool,
    /// Wall time of the step's FK + Jacobians + QPs (µs).
    pub micros: Real,
}

/// A tracked path.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Tracked {
    /// Joint values per sample (`samples × joints`, left then right).
    pub positions: Vec<Real>,
    /// One record per sample.
    pub steps: Vec<StepRecord>,
    /// QPs solved in closed form.
    pub closed_form: usize,
    /// QPs solved in closed form with an active set of bounds.
    pub active_set: usize,
    /// QPs solved by Clarabel.
    pub clarabel: usize,
}

impl Tracked {
    /// Steps whose last QP failed.
    pub fn failures(&self) -> impl Iterator<Item = &StepRecord> {
        self.steps
            .iter()
            .filter(|s| matches!(s.status, StepStatus::Failed(_)))
    }

    /// The tip position error of one arm at every sample.
    pub fn tip_errors(&self, side: Side) -> Vec<Real> {
        self.steps.iter().map(|s| s.tip_error[side]).collect()
    }

    /// The distance between the tips at every sample.
    pub fn tip_distances(&self) -> Vec<Real> {
        self.steps.iter().map(|s| s.tip_distance).collect()
    }

    /// Steps where the relative-position equality was relaxed.
    pub fn relaxed(&self) -> usize {
        self.steps.iter().filter(|s| s.relaxed).count()
    }

    /// Steps where the robot lags: a tip farther than `distance` from its target at a step
    /// that, or whose predecessor, ran a joint at its velocity limit (a lagging arm alternates:
    /// at the limit one step, catching up just inside it the next).
    pub fn lagging(&self, distance: Real) -> usize {
        self.lagging_steps(distance).count()
    }

    /// The indices of the steps [`Self::lagging`] counts.
    pub fn lagging_steps(&self, distance: Real) -> impl Iterator<Item = usize> + '_ {
        (0..self.steps.len()).filter(move |&k| self.lags_at(k, distance))
    }

    /// Whether step `k` lags beyond `distance` (as [`Self::lagging`] counts it).
    pub fn lags_at(&self, k: usize, distance: Real) -> bool {
        let s = &self.steps[k];
        let limited = s.velocity_limited || (k > 0 && self.steps[k - 1].velocity_limited);
        limited && s.tip_error.left.max(s.tip_error.right) > distance
    }

    /// Steps ending with a tip farther than `distance` from its target.
    pub fn unreachable(&self, distance: Real) -> usize {
        self.steps
            .iter()
            .filter(|s| s.tip_error.left.max(s.tip_error.right) > distance)
            .count()
    }
}

/// Why a path could not be tracked.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TrackError {
    /// Not one time stamp per target. Pass as many of each.
    #[error("cannot track: {targets} targets for {times} time stamps")]
    Lengths {
        /// Targets given.
        targets: usize,
        /// Time stamps given.
        times: usize,
    },
    /// Time stamps that are not finite or do not increase. Pass increasing time stamps.
    #[error("cannot track: time stamps must increase and be finite (sample {sample})")]
    Times {
        /// The first bad sample.
        sample: usize,
    },
    /// Settings out of range.
    #[error("invalid tracking setting: {0}")]
    Settings(#[from] InvalidSetting),
    /// The robot model (FK) failed.
    #[error(transparent)]
    Robot(#[from] RobotError),
}

/// The state and workspace of a tracking run: the joint values, both step problems (with the
/// relative-pose equality and with it relaxed to a cost), their solvers and the FK and pair
/// buffers, all sized once. [`Self::step`] runs one time step and allocates nothing.
#[derive(Debug)]
pub struct Tracker<'a> {
    robot: &'a DualArm,
    shapes: Option<&'a CollisionModel>,
    settings: TrackSettings,
    relaxed_settings: StepSettings,
    problem: DualArmProblem,
    solver: StepSolver,
    relaxed_problem: DualArmProblem,
    relaxed_solver: StepSolver,
    /// The approach to the first target: the box's relative position held, not its
    /// orientation (the hands turn to face each other on the way).
    approach_settings: StepSettings,
    approach_problem: DualArmProblem,
    approach_solver: StepSolver,
    /// `R_lᵀR_r` at the end of the approach: what the box's orientation equality holds when
    /// the targets align tool axes (they give no full rotation).
    held_rotation: Option<Matrix3>,
    velocity_limits: Vec<Option<Real>>,
    /// Per joint: its position limits and the deceleration it may brake with towards them
    /// ([`BRAKING_SHARE`] of its timing acceleration limit).
    braking: Vec<(Real, Real, Real)>,
    q: Vec<Real>,
    q_start: Vec<Real>,
    q_trial: Vec<Real>,
    /// The joint values at the start of the current step, and the first solve's result while
    /// a yielding one is tried.
    q_entry: Vec<Real>,
    q_best: Vec<Real>,
    /// The best seed's end during [`Tracker::approach`].
    q_approach: Vec<Real>,
    /// Factor on the orientation weight (1, or `YIELD_SCALE` while yielding).
    orientation_scale: Real,
    last_motion: Vec<Real>,
    window: Vec<(Real, Real)>,
    states: [ChainState; 2],
    trial_states: [ChainState; 2],
    /// The joints `trial_states` hold the FK of (NaN: none), and those `trial_pairs` and
    /// `trial_obstacles` were found at: an increment's accepted share is the next iteration's
    /// posture, whose FK and distances are then not computed again.
    trial_q: Vec<Real>,
    pairs_q: Vec<Real>,
    obstacles_q: Vec<Real>,
    pairs: Vec<ArmPair>,
    trial_pairs: Vec<ArmPair>,
    /// Close body–obstacle pairs at the current joints, and at a trial increment.
    obstacles: Vec<ObstacleRow>,
    trial_obstacles: Vec<ObstacleRow>,
    /// The time of the step being tracked (where moving obstacles are).
    time: Real,
    /// Whether the step is the approach to the first target: it has no obstacle rows (its
    /// trust-region iterations are no motion in time, and a link that starts near an obstacle
    /// would hold the whole approach back); the report says whether it clears them.
    approaching: bool,
    /// The arm bodies' poses, the collision queries' workspace.
    pair_poses: Vec<Isometry3>,
    /// The arm bodies nearest each other at the last step's end (their places in the arms;
    /// where the next step's distance starts its search).
    nearest_pair: Option<(usize, usize)>,
    use_relaxed: bool,
    use_approach: bool,
    /// The constant-velocity prediction of this step's end posture (smoothness task).
    predicted: Vec<Real>,
    /// Whether [`Self::predicted`] is set (from the third sample on, after a step that reached
    /// its targets).
    use_prediction: bool,
    /// Whether the last step ended with both tips within the unreachable distance.
    last_reached: bool,
    /// Whether the last step's palm alignment gave way to its tips ([`StepRecord::yielded`]).
    last_yielded: bool,
    /// QPs solved in closed form so far.
    pub closed_form: usize,
    /// QPs solved in closed form with an active set of bounds so far.
    pub active_set: usize,
    /// QPs solved by Clarabel so far.
    pub clarabel: usize,
}

/// Where a step sits on the path's clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepClock {
    /// Index of the sample (0: the approach to the first target, which has no clock).
    pub index: usize,
    /// Number of samples of the path.
    pub count: usize,
    /// Time stamp of the sample (s).
    pub time: Real,
    /// Time since the previous sample (s; ignored at index 0).
    pub dt: Real,
}

impl StepClock {
    /// Sample `index` of `count` at `time`, `previous` the time of the sample before it
    /// (`None` for the first: the approach has no clock).
    pub fn new(index: usize, count: usize, time: Real, previous: Option<Real>) -> Self {
        Self {
            index,
            count,
            time,
            dt: previous.map_or(Real::INFINITY, |p| time - p),
        }
    }
}

impl<'a> Tracker<'a> {
    /// A tracker of `robot` at its rest posture. `shapes` gives the arm–arm distance
    /// (reported, and constrained when `settings.step.max_pairs > 0`).
    ///
    /// # Errors
    /// Settings out of range, or links of the robot the step problem cannot find.
    pub fn new(
        robot: &'a DualArm,
        shapes: Option<&'a CollisionModel>,
        settings: &TrackSettings,
    ) -> Result<Self, TrackError> {
        settings.validate()?;
        let strict = settings.step;
        let relaxed_settings = StepSettings {
            hold_relative: false,
            hold_relative_orientation: false,
            relative_weight: settings.relaxed_weight,
            // The rotation the equality held, as a cost of the same weight.
            relative_rotation_weight: if strict.hold_relative_orientation {
                settings.relaxed_weight
            } else {
                strict.relative_rotation_weight
            },
            restore_distance: false,
            ..strict
        };
        let approach_settings = StepSettings {
            hold_relative_orientation: false,
            ..strict
        };
        let n = robot.left.chain.dof() + robot.right.chain.dof();
        let q: Vec<Real> = robot.left.rest.iter().chain(&robot.right.rest).copied().collect();
        let mut t = Self {
            robot,
            shapes,
            settings: *settings,
            relaxed_settings,
            problem: DualArmProblem::new(robot, &strict)?,
            solver: StepSolver::new(n, strict.equality_rows(), strict.inequality_rows()),
            relaxed_problem: DualArmProblem::new(robot, &relaxed_settings)?,
            relaxed_solver: StepSolver::new(n, 0, relaxed_settings.inequality_rows()),
            approach_problem: DualArmProblem::new(robot, &approach_settings)?,
            approach_solver: StepSolver::new(
                n,
                approach_settings.equality_rows(),
                approach_settings.inequality_rows(),
            ),
            approach_settings,
            held_rotation: None,
            velocity_limits: robot.joints().map(|j| j.limits.velocity).collect(),
            braking: robot
                .joints()
                .zip(robot.timing_limits())
                .map(|(j, l)| {
                    (
                        j.limits.lower.unwrap_or(Real::NEG_INFINITY),
                        j.limits.upper.unwrap_or(Real::INFINITY),
                        BRAKING_SHARE * l.acceleration,
                    )
                })
                .collect(),
            q_start: q.clone(),
            q_trial: vec![0.0; n],
            q_entry: vec![0.0; n],
            q_best: vec![0.0; n],
            q_approach: vec![0.0; n],
            orientation_scale: 1.0,
            q,
            last_motion: vec![0.0; n],
            window: vec![(0.0, 0.0); n],
            states: [robot.left.chain.state(), robot.right.chain.state()],
            trial_states: [robot.left.chain.state(), robot.right.chain.state()],
            trial_q: vec![Real::NAN; n],
            pairs_q: vec![Real::NAN; n],
            obstacles_q: vec![Real::NAN; n],
            pairs: Vec::with_capacity(64),
            trial_pairs: Vec::with_capacity(64),
            obstacles: Vec::with_capacity(64),
            trial_obstacles: Vec::with_capacity(64),
            time: 0.0,
            approaching: false,
            pair_poses: Vec::with_capacity(shapes.map_or(0, |s| s.arm_bodies())),
            nearest_pair: None,
            use_relaxed: false,
            use_approach: false,
            predicted: vec![0.0; n],
            use_prediction: false,
            last_reached: false,
            last_yielded: false,
            closed_form: 0,
            active_set: 0,
            clarabel: 0,
        };
        // The tests' reference runs ask Clarabel whatever the certificate says.
        let certify = !test_hooks::reference();
        for solver in [&mut t.solver, &mut t.relaxed_solver, &mut t.approach_solver] {
            solver.set_certify(certify);
        }
        Ok(t)
    }

    /// How many QPs of this run went to Clarabel (solved or not): Clarabel's own solve may
    /// allocate inside that crate; the closed-form path does not.
    pub fn clarabel_calls(&self) -> usize {
        self.solver.clarabel_calls()
            + self.relaxed_solver.clarabel_calls()
            + self.approach_solver.clarabel_calls()
    }

    /// Sets the joint values (a seed for the approach to the first target).
    ///
    /// # Panics
    /// If `q` does not have one value per joint of both arms (a programming error).
    pub fn set_q(&mut self, q: &[Real]) {
        self.q.copy_from_slice(q);
        self.held_rotation = None;
    }

    /// Sets the joint values and holds the box's relative rotation as it is there (where the
    /// settings hold it): a tracker continuing a run from one of its postures, the grip the
    /// run held.
    ///
    /// # Errors
    /// A failing FK.
    ///
    /// # Panics
    /// As [`Self::set_q`].
    pub fn hold_at(&mut self, q: &[Real]) -> Result<(), TrackError> {
        self.set_q(q);
        let nl = self.robot.left.chain.dof();
        let (ql, qr) = self.q.split_at(nl);
        self.robot.left.chain.forward(ql, &mut self.states[0])?;
        self.robot.right.chain.forward(qr, &mut self.states[1])?;
        if self.holds_box_rotation() {
            self.held_rotation = Some(self.relative_rotation());
        }
        self.last_motion.fill(0.0);
        Ok(())
    }

    /// Whether the settings hold the box's relative rotation (by the equality or a cost).
    fn holds_box_rotation(&self) -> bool {
        let step = &self.settings.step;
        step.hold_relative_orientation || step.relative_rotation_weight > 0.0
    }

    /// The right tip's rotation relative to the left's at the states, `R_lᵀ R_r`.
    fn relative_rotation(&self) -> Matrix3 {
        self.states[0].tip_rotation().transpose() * self.states[1].tip_rotation()
    }

    /// The joint values now (left then right, chain order).
    pub fn q(&self) -> &[Real] {
        &self.q
    }

    /// The allowed motion of each joint over the step: `±v dt` from the velocity limits, with
    /// the narrower windows of the first, second and last steps (module docs); at the approach,
    /// a trust region of `APPROACH_STEP` per iteration.
    fn set_windows(&mut self, clock: &StepClock) {
        let k = clock.index;
        for (i, limit) in self.velocity_limits.iter().enumerate() {
            let v = if k == 0 {
                APPROACH_STEP
            } else {
                limit.map_or(Real::INFINITY, |v| v * clock.dt)
            };
            let (mut lo, mut hi) = (-v, v);
            if v.is_finite() {
                let d = self.last_motion[i];
                if k == 1 {
                    (lo, hi) = (-2.0 / 3.0 * v, 2.0 / 3.0 * v);
                }
                if k == 2 {
                    (lo, hi) = (lo.max(3.0 * d - 2.0 * v), hi.min(3.0 * d + 2.0 * v));
                }
                if k >= 2 && k == clock.count - 1 {
                    (lo, hi) = (lo.max((d - 2.0 * v) / 3.0), hi.min((d + 2.0 * v) / 3.0));
                }
            }
            if k > 0 {
                // Braking before a position limit: no faster towards it than a stop within
                // the distance left allows (v ≤ √(2 a d)). Without it a joint runs into its
                // limit at full speed and stops dead, a corner the timing can only pass at
                // rest (the whole trajectory then slows several-fold).
                let (lower, upper, a) = self.braking[i];
                let q = self.q[i];
                hi = hi.min(clock.dt * (2.0 * a * (upper - q).max(0.0)).sqrt());
                lo = lo
                    .min(hi)
                    .max(-clock.dt * (2.0 * a * (q - lower).max(0.0)).sqrt());
                hi = hi.max(lo);
            }
            self.window[i] = (lo, hi);
        }
    }

    /// The record of a sample without a target: the joints stay where they are.
    fn no_target(&mut self, time: Real) -> StepRecord {
        self.last_motion.fill(0.0);
        StepRecord {
            time,
            status: StepStatus::Failed(FailReason::NoTarget),
            iterations: 0,
            relaxed: false,
            backtracked: false,
            tip_error: PerArm::both(Real::NAN),
            tip_distance: Real::NAN,
            relative_rotation_error: Real::NAN,
            align_error: PerArm::both(Real::NAN),
            yielded: false,
            min_arm_distance: None,
            velocity_limited: false,
            micros: 0.0,
        }
    }

    /// One time step towards `target` (QP iterations up to the budget; the approach to the
    /// first target at index 0). Allocates nothing.
    ///
    /// # Errors
    /// A failing FK (a bug or a broken model); a failing QP is a recorded status.
    pub fn step(
        &mut self,
        clock: &StepClock,
        target: Option<&PerArm<ArmTarget>>,
    ) -> Result<StepRecord, TrackError> {
        let Some(t) = target else {
            return Ok(self.no_target(clock.time));
        };
        let poses = [t.left.pose(), t.right.pose()];
        self.time = self
            .shapes
            .map_or(clock.time, |s| s.obstacle_time(clock.index, clock.time));
        self.approaching = clock.index == 0;
        self.set_windows(clock);
        let k = clock.index;
        let dt = if k == 0 { 1.0 } else { clock.dt };
        let budget = if k == 0 {
            self.settings.first_iterations
        } else {
            self.settings.iterations
        };
        self.q_start.copy_from_slice(&self.q);
        self.q_entry.copy_from_slice(&self.q);
        // From the third sample on, the previous step's motion predicts this one's.
        self.use_prediction = k >= 2;
        let carry = if self.last_reached {
            1.0
        } else {
            OUT_OF_REACH_CARRY
        };
        for ((p, q), d) in self
            .predicted
            .iter_mut()
            .zip(&self.q_start)
            .zip(&self.last_motion)
        {
            *p = q + carry * d;
        }
        let started = Instant::now();
        if self.use_prediction && self.last_reached && self.settings.start_at_prediction {
            self.start_at_prediction()?;
        }
        // Task priority: where the palm alignment cannot be had, it must not drag the tips.
        // A step that leaves a tip off its target is solved again with the alignment weighted
        // YIELD_SCALE times less, and kept if the tips end closer. Whatever the palms' angle
        // after the first solve: the alignment drags the tips even where it is nearly held
        // (a joint at its limit; or the full-weight solve buying the alignment back after a
        // yielding step, a jump of a centimetre in one step).
        let may_yield =
            aligns(t) && self.settings.yield_orientation && self.settings.step.orientation_weight > 0.0;
        // Along an out-of-reach stretch, an alignment that gave way at the last step gives way
        // again: the second solve was kept at 57,076 of 58,311 such steps of the 55-case table
        // (issue 22), so the step is solved with the alignment yielded straight away instead of
        // twice. Where that solve fails, the step is solved at full weight as any other.
        let yield_first =
            may_yield && self.settings.yield_out_of_reach && k > 0 && !self.last_reached && self.last_yielded;
        self.orientation_scale = if yield_first { YIELD_SCALE } else { 1.0 };
        let mut run = self.iterations(t, &poses, dt, budget, k)?;
        let mut yielded = yield_first && !matches!(run.status, StepStatus::Failed(_));
        if yield_first && !yielded {
            let done = run.iterations;
            run = self.iterations_from_entry(t, &poses, dt, budget, k, 1.0)?;
            run.iterations += done;
        }
        self.orientation_scale = 1.0;
        if may_yield && !yield_first && !matches!(run.status, StepStatus::Failed(_)) {
            let miss = self.tip_miss(&poses)?;
            if miss > YIELD_MISS {
                self.q_best.copy_from_slice(&self.q);
                let second = self.iterations_from_entry(t, &poses, dt, budget, k, YIELD_SCALE)?;
                let done = run.iterations + second.iterations;
                if !matches!(second.status, StepStatus::Failed(_)) && self.tip_miss(&poses)? < miss {
                    run = second;
                    yielded = true;
                } else {
                    self.q.copy_from_slice(&self.q_best);
                }
                run.iterations = done;
            }
        }
        if !matches!(run.status, StepStatus::Failed(_)) && !run.relaxed {
            self.restore_box(t, &poses, dt)?;
        }
        let micros = started.elapsed().as_secs_f64() * 1e6;
        let mut record = self.record(
            clock,
            t,
            &poses,
            run.status,
            run.iterations,
            run.relaxed,
            run.backtracked,
            micros,
        )?;
        record.yielded = yielded;
        self.last_yielded = yielded;
        Ok(record)
    }

    /// Starts the step's iterations at the predicted posture (the last step's motion
    /// continued, within this step's window and the joints' limits) where the arms and every
    /// body keep their distances there (less the slack of an increment's check) from each
    /// other and from the obstacles; else they start at the last step's end, as without it.
    /// The iterations' first increment is then the change of motion (some 1e-4 rad), not the
    /// whole motion (some 1e-2 rad): two or three iterations a step instead of four, to the
    /// same optimum (the cost does not depend on where the iterations start). The posture's
    /// FK and distances are the first iteration's (taken over as an accepted increment's).
    /// Called only after a step that reached its targets: out of reach, the last motion is
    /// the tasks' pull towards the workspace's edge, and starting on it (tried) made the
    /// joints zig-zag again (`tests/ik_track.rs`: 11.7 s for a 4.0 s demonstration).
    fn start_at_prediction(&mut self) -> Result<(), TrackError> {
        let mut moves = false;
        for (i, qt) in self.q_trial.iter_mut().enumerate() {
            let (lo, hi) = self.window[i];
            let (lower, upper, _) = self.braking[i];
            let q = self.q_start[i];
            *qt = (q + (self.predicted[i] - q).clamp(lo, hi)).clamp(lower, upper);
            moves |= *qt != q;
        }
        if !moves {
            return Ok(());
        }
        let strict = self.settings.step;
        self.trial_fk()?;
        if let Some(shapes) = self.constrained() {
            self.trial_arm_pairs(shapes);
            if self
                .trial_pairs
                .iter()
                .any(|p| p.distance < strict.safety_distance - DISTANCE_SLACK)
            {
                return Ok(());
            }
        }
        if let Some(shapes) = self.avoiding() {
            self.trial_obstacle_rows(shapes);
            if self
                .trial_obstacles
                .iter()
                .any(|o| o.distance < strict.obstacle_distance - DISTANCE_SLACK)
            {
                return Ok(());
            }
        }
        self.q.copy_from_slice(&self.q_trial);
        Ok(())
    }

    /// The step solved again from the joints it started from, the alignment weighted by
    /// `orientation_scale` (back to 1 after).
    fn iterations_from_entry(
        &mut self,
        t: &PerArm<ArmTarget>,
        poses: &[Isometry3; 2],
        dt: Real,
        budget: usize,
        k: usize,
        orientation_scale: Real,
    ) -> Result<Iterations, TrackError> {
        self.q.copy_from_slice(&self.q_entry);
        self.q_start.copy_from_slice(&self.q_entry);
        self.orientation_scale = orientation_scale;
        let run = self.iterations(t, poses, dt, budget, k);
        self.orientation_scale = 1.0;
        run
    }

    /// A step's QP iterations, up to `budget`, from the current joint values.
    fn iterations(
        &mut self,
        t: &PerArm<ArmTarget>,
        poses: &[Isometry3; 2],
        dt: Real,
        budget: usize,
        k: usize,
    ) -> Result<Iterations, TrackError> {
        let mut run = Iterations {
            status: StepStatus::Solved(StepPath::ClosedForm),
            iterations: 0,
            relaxed: false,
            backtracked: false,
        };
        for _ in 0..budget {
            if k == 0 {
                self.q_start.copy_from_slice(&self.q);
            }
            let (s, was_relaxed) = self.iterate(t, poses, dt)?;
            run.status = s;
            run.relaxed |= was_relaxed;
            run.iterations += 1;
            match s {
                StepStatus::Solved(StepPath::ClosedForm) => self.closed_form += 1,
                StepStatus::Solved(StepPath::ActiveSet) => self.active_set += 1,
                StepStatus::Solved(StepPath::Clarabel) => self.clarabel += 1,
                StepStatus::Failed(_) => break,
            }
            let (alpha, moved) = self.advance(poses)?;
            run.backtracked |= alpha < 1.0;
            if moved < self.settings.converged_step {
                break;
            }
        }
        Ok(run)
    }

    /// The larger tip position error at the current joint values (FK into the states).
    fn tip_miss(&mut self, poses: &[Isometry3; 2]) -> Result<Real, TrackError> {
        let nl = self.robot.left.chain.dof();
        let (ql, qr) = self.q.split_at(nl);
        self.robot.left.chain.forward(ql, &mut self.states[0])?;
        self.robot.right.chain.forward(qr, &mut self.states[1])?;
        Ok((poses[0].translation.vector - self.states[0].tip_position())
            .norm()
            .max((poses[1].translation.vector - self.states[1].tip_position()).norm()))
    }

    /// Fills and solves one QP at the current joint values (strict, then with the distance
    /// rows only forbidding approach, then with the relative pose relaxed); the increment is
    /// left in the solver that produced it. Returns the status and whether it was relaxed.
    fn iterate(
        &mut self,
        t: &PerArm<ArmTarget>,
        poses: &[Isometry3; 2],
        dt: Real,
    ) -> Result<(StepStatus, bool), TrackError> {
        let robot = self.robot;
        let strict = self.settings.step;
        let nl = robot.left.chain.dof();
        // Where the last increment's check computed this posture's FK (and distances), they
        // are taken over: the same functions of the same joints, the same bits.
        let reuse = !test_hooks::reference();
        if reuse
            && take_trial(
                &mut self.trial_q,
                &self.q,
                &mut self.states,
                &mut self.trial_states,
            )
        {
            test_hooks::count_reuse();
            robot.left.chain.jacobian_of(&mut self.states[0]);
            robot.right.chain.jacobian_of(&mut self.states[1]);
        } else {
            let (ql, qr) = self.q.split_at(nl);
            robot.left.chain.forward_with_jacobian(ql, &mut self.states[0])?;
            robot.right.chain.forward_with_jacobian(qr, &mut self.states[1])?;
        }
        self.pairs.clear();
        if let Some(shapes) = self.constrained() {
            if !(reuse && take_trial(&mut self.pairs_q, &self.q, &mut self.pairs, &mut self.trial_pairs)) {
                shapes.arm_pairs(
                    (&self.states[0], &self.states[1]),
                    strict.influence_distance,
                    &mut self.pair_poses,
                    &mut self.pairs,
                );
            }
            self.pairs
                .sort_unstable_by(|a, b| a.distance.total_cmp(&b.distance));
        }
        self.obstacles.clear();
        if let Some(shapes) = self.avoiding() {
            if reuse
                && take_trial(
                    &mut self.obstacles_q,
                    &self.q,
                    &mut self.obstacles,
                    &mut self.trial_obstacles,
                )
            {
                test_hooks::count_obstacle_reuse();
            } else {
                shapes.obstacle_rows(
                    (&self.states[0], &self.states[1]),
                    self.time,
                    strict.obstacle_distance + OBSTACLE_INFLUENCE,
                    &mut self.pair_poses,
                    &mut self.obstacles,
                );
            }
        }
        let held = aligns(t);
        let input = StepInput {
            window: Some(&self.window),
            elbows: Some([t.left.elbow, t.right.elbow]),
            pairs: &self.pairs,
            obstacles: &self.obstacles,
            align: [t.left.align, t.right.align],
            relative_rotation: self.held_rotation.filter(|_| held),
            predicted: self.use_prediction.then_some(&self.predicted[..]),
            ..StepInput::tips(
                &self.q_start,
                &self.q,
                [&self.states[0], &self.states[1]],
                [&poses[0], &poses[1]],
            )
        };
        // The approach (no held rotation yet) does not hold the box's orientation.
        let approach = self.held_rotation.is_none() && strict.hold_relative_orientation;
        let (problem, solver, base) = if approach {
            (
                &mut self.approach_problem,
                &mut self.approach_solver,
                self.approach_settings,
            )
        } else {
            (&mut self.problem, &mut self.solver, strict)
        };
        let step_s = StepSettings {
            dt,
            orientation_weight: base.orientation_weight * self.orientation_scale,
            ..base
        };
        problem.fill(robot, &input, &step_s);
        let mut status = solver.solve(&problem.qp);
        if matches!(status, StepStatus::Failed(_))
            && !(self.pairs.is_empty() && self.obstacles.is_empty())
            && strict.restore_distance
        {
            // Pushing the arms back out to the safety distance may not fit this step's
            // bounds: only forbid them to get closer.
            let no_closer = StepSettings {
                restore_distance: false,
                ..step_s
            };
            problem.fill(robot, &input, &no_closer);
            status = solver.solve(&problem.qp);
        }
        self.use_approach = approach;
        self.use_relaxed = false;
        if matches!(status, StepStatus::Failed(_)) && strict.hold_relative {
            let relaxed_s = StepSettings {
                dt,
                ..self.relaxed_settings
            };
            self.relaxed_problem.fill(robot, &input, &relaxed_s);
            status = self.relaxed_solver.solve(&self.relaxed_problem.qp);
            self.use_relaxed = true;
        }
        Ok((status, self.use_relaxed))
    }

    /// How far the tips' relative position and (where held) rotation are from what the box
    /// equality holds (m, rad).
    fn box_drift(&self, want: &Vector3) -> (Real, Real) {
        let st = &self.states;
        let dp = (st[0].tip_position() - st[1].tip_position() - want).norm();
        let dr = match self.held_rotation {
            Some(m) if self.settings.step.hold_relative_orientation => {
                crate::robot::rotation_vector(&(m * self.relative_rotation().transpose())).norm()
            }
            _ => 0.0,
        };
        (dp, dr)
    }

    /// Restores the box's relative pose after the step's iterations (see `HOLD_TOLERANCE`): QPs
    /// whose tasks are pinned at the tips' current poses, so that only the equality moves the
    /// arms, within the same bounds.
    fn restore_box(
        &mut self,
        t: &PerArm<ArmTarget>,
        poses: &[Isometry3; 2],
        dt: Real,
    ) -> Result<(), TrackError> {
        let strict = self.settings.step;
        if !strict.hold_relative || (strict.hold_relative_orientation && self.held_rotation.is_none()) {
            return Ok(());
        }
        let robot = self.robot;
        let nl = robot.left.chain.dof();
        let want = poses[0].translation.vector - poses[1].translation.vector;
        for _ in 0..HOLD_ITERATIONS {
            let (ql, qr) = self.q.split_at(nl);
            robot.left.chain.forward_with_jacobian(ql, &mut self.states[0])?;
            robot.right.chain.forward_with_jacobian(qr, &mut self.states[1])?;
            let (dp, dr) = self.box_drift(&want);
            if dp <= HOLD_TOLERANCE && dr <= HOLD_TOLERANCE {
                break;
            }
            let here = [self.states[0].tip_pose(), self.states[1].tip_pose()];
            let held = aligns(t);
            let input = StepInput {
                window: Some(&self.window),
                relative_rotation: self.held_rotation.filter(|_| held),
                relative_position: Some(want),
                ..StepInput::tips(
                    &self.q_start,
                    &self.q,
                    [&self.states[0], &self.states[1]],
                    [&here[0], &here[1]],
                )
            };
            let step_s = StepSettings { dt, ..strict };
            self.problem.fill(robot, &input, &step_s);
            match self.solver.solve(&self.problem.qp) {
                StepStatus::Solved(StepPath::ClosedForm) => self.closed_form += 1,
                StepStatus::Solved(StepPath::ActiveSet) => self.active_set += 1,
                StepStatus::Solved(StepPath::Clarabel) => self.clarabel += 1,
                StepStatus::Failed(_) => break,
            }
            for (qi, d) in self.q.iter_mut().zip(self.solver.solution().iter()) {
                *qi += d;
            }
        }
        Ok(())
    }

    /// Per arm the tip's error `e` at the states (target − tip), the first-order change
    /// `J dq` along the last solve's increment and the curvature bound `c = L S²` (see
    /// [`KinematicChain::motion_sum`]); `None` where a chain has a prismatic joint, or in
    /// the tests' reference run.
    fn miss_bound(&self, poses: &[Isometry3; 2]) -> Option<[(Vector3, Vector3, Real); 2]> {
        if test_hooks::reference() {
            return None;
        }
        let dq = self.increment();
        let nl = self.robot.left.chain.dof();
        let chains = [&self.robot.left.chain, &self.robot.right.chain];
        let mut out = [(Vector3::zeros(), Vector3::zeros(), 0.0); 2];
        for (arm, range) in [(0, 0..nl), (1, nl..dq.len())] {
            let lever = chains[arm].lever_bound()?;
            let st = &self.states[arm];
            let jd: Vector3 = st.jacobian.fixed_rows::<3>(0) * dq.rows(range.start, range.len());
            let s = chains[arm].motion_sum(&dq.as_slice()[range]);
            out[arm] = (
                poses[arm].translation.vector - st.tip_position(),
                jd,
                lever * s * s,
            );
        }
        Some(out)
    }

    /// The last solve's increment, from the solver that produced it.
    fn increment(&self) -> &k::nalgebra::DVector<Real> {
        if self.use_relaxed {
            self.relaxed_solver.solution()
        } else if self.use_approach {
            self.approach_solver.solution()
        } else {
            self.solver.solution()
        }
    }

    /// `q + trial · increment` (the last solve's increment, from the solver that produced
    /// it) into `q_trial`; returns the increment's largest entry.
    fn set_trial(&mut self, trial: Real) -> Real {
        // Taken out for the loop (no allocation), so that the increment can be borrowed.
        let mut q_trial = std::mem::take(&mut self.q_trial);
        let dq = self.increment();
        for (qt, (q, d)) in q_trial.iter_mut().zip(self.q.iter().zip(dq.iter())) {
            *qt = q + trial * d;
        }
        let largest = dq.amax();
        self.q_trial = q_trial;
        largest
    }

    /// [`Self::set_trial`], then FK of `q_trial` into the trial states.
    fn trial_at(&mut self, trial: Real) -> Result<(), TrackError> {
        self.set_trial(trial);
        self.trial_fk()
    }

    /// FK of `q_trial` into the trial states (`trial_q` says whose they are).
    fn trial_fk(&mut self) -> Result<(), TrackError> {
        self.trial_q.copy_from_slice(&self.q_trial);
        let nl = self.robot.left.chain.dof();
        self.robot
            .left
            .chain
            .forward(&self.q_trial[..nl], &mut self.trial_states[0])?;
        self.robot
            .right
            .chain
            .forward(&self.q_trial[nl..], &mut self.trial_states[1])?;
        Ok(())
    }

    /// The arm pairs within the influence distance at the trial states, into `trial_pairs`.
    fn trial_arm_pairs(&mut self, shapes: &CollisionModel) {
        shapes.arm_pairs(
            (&self.trial_states[0], &self.trial_states[1]),
            self.settings.step.influence_distance,
            &mut self.pair_poses,
            &mut self.trial_pairs,
        );
        self.pairs_q.copy_from_slice(&self.trial_q);
    }

    /// The bodies' rows near the obstacles at the trial states, into `trial_obstacles`.
    fn trial_obstacle_rows(&mut self, shapes: &CollisionModel) {
        shapes.obstacle_rows(
            (&self.trial_states[0], &self.trial_states[1]),
            self.time,
            self.settings.step.obstacle_distance + OBSTACLE_INFLUENCE,
            &mut self.pair_poses,
            &mut self.trial_obstacles,
        );
        self.obstacles_q.copy_from_slice(&self.trial_q);
    }

    fn constrained(&self) -> Option<&'a CollisionModel> {
        self.shapes.filter(|_| self.settings.step.max_pairs > 0)
    }

    /// The collision model, where it has obstacles and the step constrains them.
    fn avoiding(&self) -> Option<&'a CollisionModel> {
        self.shapes
            .filter(|s| !self.approaching && self.settings.step.obstacle_rows > 0 && s.scene().is_some())
    }

    /// Applies the last increment, halved until parry's exact distance keeps the arms at the
    /// safety distance (or no closer than they were), and, while a tip is out of reach, until
    /// the tips' summed squared miss does not grow. Returns the fraction applied and the
    /// largest joint motion.
    fn advance(&mut self, poses: &[Isometry3; 2]) -> Result<(Real, Real), TrackError> {
        let strict = self.settings.step;
        // The distance rows are first-order: a rotating face can bring its corner closer
        // than the witness point predicts. Check the step against parry's distance and
        // halve it until the arms stay at the safety distance (or no closer than they were).
        let mut alpha = 1.0;
        // The share whose FK the trial states hold (each check's accepted share is the next
        // check's first try: its FK is not computed twice).
        let mut at = None;
        if let Some(shapes) = self.shapes.filter(|_| strict.max_pairs > 0) {
            // Down to the safety distance (less a rounding slack); below it, no closer. With
            // no pair in range now, a long increment (the approach to the first target) may
            // still carry the arms into each other: it is checked too.
            let floor = match self.pairs.first() {
                Some(closest) if closest.distance < strict.safety_distance => closest.distance,
                _ => strict.safety_distance - DISTANCE_SLACK,
            };
            alpha = 0.0;
            let mut trial = 1.0;
            for _ in 0..BACKTRACKS {
                self.trial_at(trial)?;
                at = Some(trial);
                self.trial_arm_pairs(shapes);
                let after = self
                    .trial_pairs
                    .iter()
                    .map(|p| p.distance)
                    .fold(Real::INFINITY, Real::min);
                if after >= floor {
                    alpha = trial;
                    break;
                }
                trial *= 0.5;
            }
        }
        // The obstacle rows are first-order too: the same check against parry's distance to
        // every obstacle, down to the clearance (or no closer where a body is inside it).
        if let Some(shapes) = self.avoiding().filter(|_| alpha > 0.0) {
            let floor = match self.obstacles.first() {
                Some(closest) if closest.distance < strict.obstacle_distance => closest.distance,
                _ => strict.obstacle_distance - DISTANCE_SLACK,
            };
            let mut trial = alpha;
            alpha = 0.0;
            for _ in 0..BACKTRACKS {
                if at != Some(trial) {
                    self.trial_at(trial)?;
                    at = Some(trial);
                }
                self.trial_obstacle_rows(shapes);
                let after = self
                    .trial_obstacles
                    .first()
                    .map_or(Real::INFINITY, |o| o.distance);
                if after >= floor {
                    alpha = trial;
                    break;
                }
                trial *= 0.5;
            }
        }
        // Out of reach, the tasks' linearisation points past the workspace's edge: a full
        // increment overshoots the closest posture, the next step's comes back, and the joints
        // reverse at every step (a 2-cycle between the edges of the velocity window, which the
        // timing then slows the whole trajectory for). Accepting only increments that do not
        // increase the miss (the states hold the FK at the current joints) settles on the
        // closest posture instead.
        let miss = |st: &[ChainState; 2]| {
            (poses[0].translation.vector - st[0].tip_position()).norm_squared()
                + (poses[1].translation.vector - st[1].tip_position()).norm_squared()
        };
        let now = miss(&self.states);
        let far = self.settings.unreachable_distance;
        if alpha > 0.0 && now > far * far {
            let mut trial = alpha;
            alpha = 0.0;
            // A share whose miss is provably larger than now needs no FK: per arm the tip is
            // within `t² c` of its first-order prediction (`KinematicChain::motion_sum`), so
            // the miss at `t` is at least `Σ max(0, |e − t J dq| − t² c)²`. Where that exceeds
            // `now` (with a slack far above the FK's rounding) the share fails as its FK would
            // say; the same shares fail and the same one is accepted.
            let bound = self.miss_bound(poses);
            for _ in 0..BACKTRACKS {
                let worse = at != Some(trial)
                    && bound.as_ref().is_some_and(|b| {
                        let lower: Real = b
                            .iter()
                            .map(|(e, jd, c)| ((e - jd * trial).norm() - c * trial * trial).max(0.0).powi(2))
                            .sum();
                        lower > now * (1.0 + MISS_BOUND_SLACK)
                    });
                if worse {
                    test_hooks::count_bounded();
                } else {
                    if at != Some(trial) {
                        self.trial_at(trial)?;
                    }
                    if miss(&self.trial_states) <= now {
                        alpha = trial;
                        break;
                    }
                }
                trial *= 0.5;
            }
        }
        let largest = self.set_trial(alpha);
        std::mem::swap(&mut self.q, &mut self.q_trial);
        Ok((alpha, alpha * largest))
    }

    /// The record of a finished step: tip errors, distances, whether a joint ran at its
    /// velocity window's edge.
    #[allow(clippy::too_many_arguments)]
    fn record(
        &mut self,
        clock: &StepClock,
        target: &PerArm<ArmTarget>,
        poses: &[Isometry3; 2],
        status: StepStatus,
        iterations: usize,
        relaxed: bool,
        backtracked: bool,
        micros: Real,
    ) -> Result<StepRecord, TrackError> {
        let robot = self.robot;
        let nl = robot.left.chain.dof();
        let (ql, qr) = self.q.split_at(nl);
        robot.left.chain.forward(ql, &mut self.states[0])?;
        robot.right.chain.forward(qr, &mut self.states[1])?;
        let min_arm_distance = self.shapes.and_then(|s| {
            s.arm_distance_from(
                (&self.states[0], &self.states[1]),
                &mut self.pair_poses,
                &mut self.nearest_pair,
            )
        });
        let mut velocity_limited = false;
        for i in 0..self.q.len() {
            self.last_motion[i] = self.q[i] - self.q_start[i];
            let (lo, hi) = self.window[i];
            let edge = 1e-9 * (1.0 + hi.abs().max(lo.abs()).min(1.0));
            velocity_limited |=
                clock.index > 0 && (self.last_motion[i] <= lo + edge || self.last_motion[i] >= hi - edge);
        }
        let have = self.relative_rotation();
        let aligned = aligns(target);
        if aligned && self.held_rotation.is_none() && self.holds_box_rotation() {
            // The end of the approach: from here on the box's orientation is held as it is.
            self.held_rotation = Some(have);
        }
        let st = &self.states;
        let align_error = PerArm::new(
            target
                .left
                .align
                .map_or(0.0, |a| (st[0].tip_rotation() * a.tool).angle(&a.direction)),
            target
                .right
                .align
                .map_or(0.0, |a| (st[1].tip_rotation() * a.tool).angle(&a.direction)),
        );
        let tip_error = PerArm::new(
            (poses[0].translation.vector - st[0].tip_position()).norm(),
            (poses[1].translation.vector - st[1].tip_position()).norm(),
        );
        // The smoothness task continues a motion only where it reached its targets: along an
        // out-of-reach stretch the previous motion is the tasks' pull to a window's edge, and
        // continuing it would drive the joints on.
        self.last_reached = tip_error.left.max(tip_error.right) <= self.settings.unreachable_distance;
        Ok(StepRecord {
            time: clock.time,
            status,
            iterations,
            relaxed,
            backtracked,
            tip_error,
            tip_distance: (st[0].tip_position() - st[1].tip_position()).norm(),
            relative_rotation_error: match (aligned, self.held_rotation) {
                (true, Some(m)) => crate::robot::rotation_vector(&(m * have.transpose())).norm(),
                _ => {
                    let want = poses[0].rotation.inverse() * poses[1].rotation;
                    let have = st[0].tip_pose().rotation.inverse() * st[1].tip_pose().rotation;
                    want.angle_to(&have)
                }
            },
            align_error,
            yielded: false,
            min_arm_distance,
            velocity_limited,
            micros,
        })
    }
}

/// Starting postures for the first target: the rest posture, the middle of every limited
/// joint's range, then `random` postures drawn within the limits (±π for unlimited joints) from
/// a fixed seed, so that runs are repeatable.
pub fn seeds(robot: &DualArm, random: usize) -> Vec<Vec<Real>> {
    use rand::{Rng, SeedableRng};
    let rest: Vec<Real> = robot.left.rest.iter().chain(&robot.right.rest).copied().collect();
    let joints: Vec<_> = robot.joints().collect();
    let mid: Vec<Real> = joints
        .iter()
        .zip(&rest)
        .map(|(j, &r)| match (j.limits.lower, j.limits.upper) {
            (Some(lo), Some(hi)) => 0.5 * (lo + hi),
            _ => r,
        })
        .collect();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut out = vec![rest, mid];
    for _ in 0..random {
        out.push(
            joints
                .iter()
                .map(|j| {
                    let (lo, hi) = (
                        j.limits.lower.unwrap_or(-std::f64::consts::PI),
                        j.limits.upper.unwrap_or(std::f64::consts::PI),
                    );
                    if hi > lo {
                        rng.random_range(lo..=hi)
                    } else {
                        lo
                    }
                })
                .collect(),
        );
    }
    out
}

/// Added to an approach seed's residual (m) when it ends with the arms closer than the safety
/// distance: such a seed ranks after any that keeps the distance.
const TOO_CLOSE_PENALTY: Real = 1e3;
/// An approach seed that ends this close (summed tip and box-width residual, m) is kept
/// without trying the others.
const GOOD_ENOUGH: Real = 1e-4;

impl Tracker<'_> {
    /// The approach to the first target (`clock.index` 0) from each of `seeds` in turn; keeps
    /// the one that ends with the smallest tip and box-width residual, a seed that ends with
    /// the arms closer than the safety distance counting as worse than any that does not.
    /// Once `stop` is set, no further seed is tried.
    ///
    /// # Errors
    /// As [`Self::step`].
    pub fn approach(
        &mut self,
        clock: &StepClock,
        target: Option<&PerArm<ArmTarget>>,
        seeds: &[Vec<Real>],
        box_width: Option<Real>,
        stop: Option<&AtomicBool>,
    ) -> Result<StepRecord, TrackError> {
        // The best seed's end: its residual, record and held rotation, its joints in q_approach.
        let mut best: Option<(Real, StepRecord, Option<Matrix3>)> = None;
        for seed in seeds {
            if best.is_some() && stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
                break;
            }
            self.set_q(seed);
            let r = self.step(clock, target)?;
            let mut residual = r.tip_error.left + r.tip_error.right;
            if let Some(w) = box_width {
                residual += (r.tip_distance - w).abs();
            }
            if r.min_arm_distance
                .is_some_and(|d| d < self.settings.step.safety_distance - DISTANCE_SLACK)
            {
                residual += TOO_CLOSE_PENALTY;
            }
            if !residual.is_finite() {
                residual = Real::INFINITY;
            }
            if best.as_ref().is_none_or(|b| residual < b.0) {
                self.q_approach.copy_from_slice(&self.q);
                best = Some((residual, r, self.held_rotation));
            }
            // Good enough (0.1 mm): the earlier seed (the rest posture first) is kept.
            if residual < GOOD_ENOUGH {
                break;
            }
        }
        let Some((_, record, held)) = best else {
            return self.step(clock, target);
        };
        self.q.copy_from_slice(&self.q_approach);
        self.held_rotation = held;
        self.last_motion.fill(0.0);
        // The kept seed's end, not the last one tried, is what the next step follows.
        self.last_reached =
            record.tip_error.left.max(record.tip_error.right) <= self.settings.unreachable_distance;
        self.last_yielded = record.yielded;
        Ok(record)
    }
}

/// Tracks `targets` (one per time stamp) with `robot` from its rest posture. `shapes` gives
/// the arm–arm distance (reported, and constrained when `settings.step.max_pairs > 0`).
/// `progress(k)` is called after each sample.
///
/// # Errors
/// [`TrackError`]; a failing QP is not an error but a recorded step.
pub fn track(
    robot: &DualArm,
    shapes: Option<&CollisionModel>,
    targets: &[Option<PerArm<ArmTarget>>],
    times: &[Real],
    settings: &TrackSettings,
    mut progress: impl FnMut(usize),
) -> Result<Tracked, TrackError> {
    track_until(robot, shapes, targets, times, settings, |k| {
        progress(k);
        ControlFlow::Continue(())
    })
}

/// [`track`], with `after(k)` called after each sample able to end the run
/// ([`ControlFlow::Break`]: the result then holds the samples tracked so far; a job's
/// cancellation, for instance).
///
/// # Errors
/// As [`track`].
pub fn track_until(
    robot: &DualArm,
    shapes: Option<&CollisionModel>,
    targets: &[Option<PerArm<ArmTarget>>],
    times: &[Real],
    settings: &TrackSettings,
    mut after: impl FnMut(usize) -> ControlFlow<()>,
) -> Result<Tracked, TrackError> {
    let start_seeds = seeds(robot, settings.random_seeds);
    let start = Start {
        seeds: &start_seeds,
        box_width: approach_width(settings, targets),
        stop: None,
    };
    track_while(robot, shapes, targets, times, settings, &start, |k, _, _| {
        after(k)
    })
}

/// How a tracking run starts: the postures its approach tries, and the box width it ranks
/// their ends by (see [`Tracker::approach`]).
#[derive(Debug, Clone, Copy)]
pub struct Start<'s> {
    /// Starting postures, tried in turn.
    pub seeds: &'s [Vec<Real>],
    /// The width between the tips the approach should end at (`None`: not ranked by it).
    pub box_width: Option<Real>,
    /// Once set, the approach tries no further seed (it keeps the best of those tried): a
    /// job's cancellation reaches the approach, the longest stretch without a step.
    pub stop: Option<&'s AtomicBool>,
}

/// The box width [`track`]'s approach ranks by: the first target's distance between the tips
/// where `settings` hold the box, else none.
pub fn approach_width(settings: &TrackSettings, targets: &[Option<PerArm<ArmTarget>>]) -> Option<Real> {
    settings.step.hold_relative.then(|| {
        targets
            .first()
            .and_then(Option::as_ref)
            .map_or(0.0, |t| (t.left.position - t.right.position).norm())
    })
}

/// [`track`]'s loop, from `start`, with `after(k, record, q)` called after each sample: it
/// may end the run ([`ControlFlow::Break`]), and the result then holds the samples tracked
/// so far (fewer than `targets`). The one tracking loop of the crate: the tracking run and
/// the placement search's candidates go through it.
///
/// # Errors
/// As [`track`].
pub fn track_while(
    robot: &DualArm,
    shapes: Option<&CollisionModel>,
    targets: &[Option<PerArm<ArmTarget>>],
    times: &[Real],
    settings: &TrackSettings,
    start: &Start<'_>,
    mut after: impl FnMut(usize, &StepRecord, &[Real]) -> ControlFlow<()>,
) -> Result<Tracked, TrackError> {
    if targets.len() != times.len() {
        return Err(TrackError::Lengths {
            targets: targets.len(),
            times: times.len(),
        });
    }
    if let Some(sample) =
        (0..times.len()).find(|&k| !times[k].is_finite() || (k > 0 && times[k] <= times[k - 1]))
    {
        return Err(TrackError::Times { sample });
    }
    let mut tracker = Tracker::new(robot, shapes, settings)?;
    let n = tracker.q.len();
    let mut out = Tracked {
        positions: Vec::with_capacity(targets.len() * n),
        steps: Vec::with_capacity(targets.len()),
        closed_form: 0,
        active_set: 0,
        clarabel: 0,
    };
    for (k, target) in targets.iter().enumerate() {
        let clock = StepClock::new(k, targets.len(), times[k], k.checked_sub(1).map(|p| times[p]));
        let record = if k == 0 {
            tracker.approach(&clock, target.as_ref(), start.seeds, start.box_width, start.stop)?
        } else {
            tracker.step(&clock, target.as_ref())?
        };
        out.positions.extend_from_slice(tracker.q());
        out.steps.push(record);
        let flow = after(k, &out.steps[k], tracker.q());
        if flow.is_break() {
            break;
        }
    }
    out.closed_form = tracker.closed_form;
    out.active_set = tracker.active_set;
    out.clarabel = tracker.clarabel;
    Ok(out)
}

/// Where `at` (the joints a trial's result was computed at) are `q`'s bits, the trial's
/// result `trial` is swapped into `here` and the cache marked stale; true then.
fn take_trial<T>(at: &mut [Real], q: &[Real], here: &mut T, trial: &mut T) -> bool {
    if !same_bits(at, q) {
        return false;
    }
    std::mem::swap(here, trial);
    at.fill(Real::NAN);
    true
}

/// Whether two joint vectors are the same bits (NaN never matches: an invalidated cache).
fn same_bits(a: &[Real], b: &[Real]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| x.to_bits() == y.to_bits() && !x.is_nan())
}

/// A switch for the tests to run the tracking without its shortcuts — the reuse of an
/// accepted trial's FK and distances (each iteration computes its own) and the out-of-reach
/// backtracking's bound (every share gets its FK) — and counts of the shortcuts taken: the
/// reference they are checked against. Global, not per thread (a job's tracking may run on a
/// rayon worker); without the shortcuts a job computes the same result, so a test that turns
/// them off does not disturb another running meanwhile.
#[cfg(test)]
pub(crate) mod test_hooks {
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

    static REFERENCE: AtomicBool = AtomicBool::new(false);
    static REUSES: AtomicUsize = AtomicUsize::new(0);
    static OBSTACLE_REUSES: AtomicUsize = AtomicUsize::new(0);
    static BOUNDED: AtomicUsize = AtomicUsize::new(0);

    pub(crate) fn reference() -> bool {
        REFERENCE.load(Ordering::Relaxed)
    }

    pub(crate) fn set_reference(on: bool) {
        REFERENCE.store(on, Ordering::Relaxed);
    }

    pub(crate) fn count_reuse() {
        REUSES.fetch_add(1, Ordering::Relaxed);
    }

    pub(crate) fn count_obstacle_reuse() {
        OBSTACLE_REUSES.fetch_add(1, Ordering::Relaxed);
    }

    pub(crate) fn count_bounded() {
        BOUNDED.fetch_add(1, Ordering::Relaxed);
    }

    /// (reused FKs, reused obstacle rows, shares failed by the bound without an FK, QPs
    /// proved infeasible without Clarabel) so far.
    pub(crate) fn counts() -> [usize; 4] {
        [
            REUSES.load(Ordering::Relaxed),
            OBSTACLE_REUSES.load(Ordering::Relaxed),
            BOUNDED.load(Ordering::Relaxed),
            super::super::qp::CERTIFIED.load(Ordering::Relaxed),
        ]
    }
}

#[cfg(not(test))]
mod test_hooks {
    #[inline(always)]
    pub(super) fn reference() -> bool {
        false
    }

    #[inline(always)]
    pub(super) fn count_reuse() {}

    #[inline(always)]
    pub(super) fn count_obstacle_reuse() {}

    #[inline(always)]
    pub(super) fn count_bounded() {}
}
