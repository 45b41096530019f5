//! The tracking and timing arguments `retarget` and `generate` share.

use bimanual::pipeline::{IkSettings, Orientation, Timing, TimingSettings};

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum OrientationArg {
    /// `facing` when a box is carried, `free` otherwise.
    Auto,
    /// Palms facing each other along the hand-to-hand axis.
    Facing,
    /// Position only.
    Free,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum TimingArg {
    /// The demonstration's clock, slowed down uniformly (by factors of 1.25, up to
    /// `--max-slowdown`) while the robot lags the human: a tip misses its target at a step
    /// where a joint moves at its velocity limit.
    Auto,
    /// The demonstration's clock: where the human is faster than the robot may move, the tips
    /// lag (counted as unreachable steps).
    Demo,
}

/// The IK and timing arguments.
#[derive(Debug, clap::Args)]
pub(crate) struct TrackArgs {
    /// Orientation targets of the tips.
    #[arg(long, value_enum, default_value = "auto")]
    orientation: OrientationArg,
    /// Weight of the orientation task relative to the position task (1).
    #[arg(long, default_value_t = IkSettings::default().orientation_weight)]
    orientation_weight: f64,
    /// Weight of the posture task (towards the rest posture). It pulls the tips off their
    /// targets by about weight × |q − q_rest|: at 1e-3 that is ~5 mm here, at 1e-5 0.1 mm.
    #[arg(long, default_value_t = IkSettings::default().posture_weight)]
    posture_weight: f64,
    /// Weight of the elbow task (the robot's elbows towards the scaled human elbows).
    #[arg(long, default_value_t = IkSettings::default().elbow_weight)]
    elbow_weight: f64,
    /// Weight of the smoothness task (each step's end posture towards the previous step's
    /// motion continued): keeps redundant joints from reversing at every step.
    #[arg(long, default_value_t = IkSettings::default().smoothness_weight)]
    smoothness_weight: f64,
    /// Weight of the step's motion in the damped pass: the path is tracked again with each
    /// step's motion damped (the redundant joints' wobble), and that pass written where it
    /// holds what the first held (report.json `robot.damped_pass`); 0: no damped pass.
    #[arg(long, default_value_t = IkSettings::default().motion_weight)]
    motion_weight: f64,
    /// Arm–arm distance kept by the linearised collision constraint (m); `--max-pairs 0`
    /// turns the constraint off.
    #[arg(long, default_value_t = IkSettings::default().safety_distance)]
    safety_distance: f64,
    /// Closest arm–arm body pairs constrained per QP (0 to 64).
    #[arg(long, default_value_t = IkSettings::default().max_pairs)]
    max_pairs: usize,
    /// Rate of the written trajectory (Hz), e.g. the robot controller's; the tracking runs
    /// at it too. Default: 100 Hz.
    #[arg(long)]
    rate: Option<f64>,
    /// Timing of the trajectory.
    #[arg(long, value_enum, default_value = "auto")]
    timing: TimingArg,
    /// The largest slow-down `--timing auto` may apply.
    #[arg(long, default_value_t = TimingSettings::default().max_slowdown)]
    max_slowdown: f64,
    /// QP iterations per time step at most.
    #[arg(long, default_value_t = IkSettings::default().iterations)]
    iterations: usize,
}

impl TrackArgs {
    /// The IK settings these arguments give.
    pub(crate) fn ik(&self) -> IkSettings {
        IkSettings {
            orientation: match self.orientation {
                OrientationArg::Auto => Orientation::Auto,
                OrientationArg::Facing => Orientation::Facing,
                OrientationArg::Free => Orientation::Free,
            },
            orientation_weight: self.orientation_weight,
            posture_weight: self.posture_weight,
            elbow_weight: self.elbow_weight,
            smoothness_weight: self.smoothness_weight,
            motion_weight: self.motion_weight,
            safety_distance: self.safety_distance,
            max_pairs: self.max_pairs,
            iterations: self.iterations,
        }
    }

    /// The timing settings these arguments give.
    pub(crate) fn timing(&self) -> TimingSettings {
        TimingSettings {
            mode: match self.timing {
                TimingArg::Auto => Timing::Auto,
                TimingArg::Demo => Timing::Demo,
            },
            max_slowdown: self.max_slowdown,
            rate: self.rate,
        }
    }
}
