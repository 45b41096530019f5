//! Why the robot is slower than the human: the limit that cost the timed trajectory the most
//! time, at which joint, and whether it is one of the crate's defaults rather than the robot's
//! own (`report.json` → `robot.trajectory.slower`).
//!
//! **Method.** The timing ([`crate::trajectory::param`]) runs along the demonstration's clock
//! at most at its pace, slower where a limit binds ([`Slowed`] intervals, each with what binds
//! at its slowest point), then stretches the whole uniformly where the jerk filter left a peak
//! above a limit. Time lost in an interval: the written time spent between its two path
//! parameters (less the stretch) minus the demonstration's; time lost to the stretch:
//! `duration · (1 − 1/stretch)`, charged to the jerk. The starts from and stops at rest at the
//! ends are charged to acceleration. An interval's joint: the one its velocity cap names, else
//! the one with the largest acceleration / limit among the written samples inside; the
//! stretch's: the joint with the largest jerk / limit. Losses are summed per (limit, joint)
//! and the largest names the binding limit.

use serde::Serialize;

use crate::robot::DualArm;
use crate::trajectory::param::{Slowed, Timed};
use crate::Real;

/// Above this duration ratio, stderr says which limit binds (the threshold).
pub const SLOWER_WARN: Real = 1.25;

/// The binding limit of a trajectory slower than the demonstration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Slower {
    /// Duration of the trajectory / the demonstration's.
    pub ratio: Real,
    /// `"velocity"`, `"acceleration"` or `"jerk"`: the limit that cost the most time.
    pub limit: &'static str,
    /// The joint whose limit it is.
    pub joint: String,
    /// Whether that limit is the crate's default (the robot's URDF and TOML give none).
    pub default_limit: bool,
    /// The time the binding (limit, joint) cost (s).
    pub lost: Real,
    /// Time lost per limit, all joints (s).
    pub lost_by_limit: LostTime,
}

/// Seconds lost to each kind of limit.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct LostTime {
    /// Velocity limits (the path runs at a joint's velocity cap).
    pub velocity: Real,
    /// Acceleration limits, the starts from and stops at rest included.
    pub acceleration: Real,
    /// The uniform stretch for the jerk limits.
    pub jerk: Real,
}

impl Slower {
    /// The binding limit of `timed` against a demonstration of `demo_duration` s on `robot`;
    /// `None` when the trajectory is not slower than the demonstration (ratio ≤ 1.01) or
    /// nothing can be charged.
    pub fn of(robot: &DualArm, timed: &Timed, demo_duration: Real) -> Option<Self> {
        let ratio = timed.duration / demo_duration;
        if ratio.is_nan() || ratio <= 1.01 {
            return None;
        }
        let t = &timed.trajectory;
        let m = t.joint_names.len();
        let limits = robot.timing_limits();
        let stretch = timed.stretch.max(1.0);
        // (limit, joint) → seconds.
        let mut charges: Vec<(&'static str, usize, Real)> = Vec::new();
        let mut charge = |limit: &'static str, joint: usize, lost: Real| {
            if lost > 0.0 {
                match charges.iter_mut().find(|c| c.0 == limit && c.1 == joint) {
                    Some(c) => c.2 += lost,
                    None => charges.push((limit, joint, lost)),
                }
            }
        };
        let mut by_limit = LostTime::default();
        for part in &timed.slowed {
            let (k0, k1) = written_span(&timed.path_times, part);
            let spent = (t.times[k1] - t.times[k0]) / stretch;
            let lost = spent - (part.to - part.from);
            let named = part
                .joint
                .as_ref()
                .and_then(|n| t.joint_names.iter().position(|j| j == n));
            let (limit, joint) = match (part.limit, named) {
                ("velocity", Some(j)) => ("velocity", j),
                _ => (
                    "acceleration",
                    peak_joint(m, k0, k1, |k, j| {
                        (t.accelerations[k * m + j] / limits[j].acceleration).abs()
                    }),
                ),
            };
            if limit == "velocity" {
                by_limit.velocity += lost.max(0.0);
            } else {
                by_limit.acceleration += lost.max(0.0);
            }
            charge(limit, joint, lost);
        }
        if stretch > 1.0 + 1e-9 {
            let lost = timed.duration * (1.0 - 1.0 / stretch);
            by_limit.jerk += lost;
            let jerk = timed
                .check
                .joints
                .iter()
                .max_by(|a, b| a.jerk.total_cmp(&b.jerk))
                .and_then(|p| t.joint_names.iter().position(|j| *j == p.joint))
                .unwrap_or(0);
            charge("jerk", jerk, lost);
        }
        let (limit, joint, lost) = charges.into_iter().max_by(|a, b| a.2.total_cmp(&b.2))?;
        let name = &t.joint_names[joint];
        Some(Self {
            ratio,
            limit,
            joint: name.clone(),
            default_limit: robot.limit_is_default(joint, limit),
            lost,
            lost_by_limit: by_limit,
        })
    }

    /// The sentence stderr prints ("×1.9 slower than the human: the default jerk limit binds
    /// at right_elbow (1.2 s of 2.0 s lost); give `[limits]` from the robot's data sheet").
    pub fn sentence(&self, demo_duration: Real) -> String {
        let lost_total = (self.ratio - 1.0) * demo_duration;
        format!(
            "×{:.2} slower than the human: the {}{} limit binds at {} ({:.2} s of the {:.2} s lost){}",
            self.ratio,
            if self.default_limit { "default " } else { "" },
            self.limit,
            self.joint,
            self.lost,
            lost_total,
            if self.default_limit {
                "; give [limits] from the robot's data sheet"
            } else {
                ""
            }
        )
    }
}

/// The written samples spanning `part`'s path parameters: the last at or before `from` and
/// the first at or after `to`.
fn written_span(path_times: &[Real], part: &Slowed) -> (usize, usize) {
    let n = path_times.len();
    let k0 = path_times.partition_point(|&s| s <= part.from).saturating_sub(1);
    let k1 = path_times.partition_point(|&s| s < part.to).min(n - 1);
    (k0.min(k1), k1)
}

/// The joint with the largest `ratio(k, j)` over samples `k0..=k1`.
fn peak_joint(m: usize, k0: usize, k1: usize, ratio: impl Fn(usize, usize) -> Real) -> usize {
    let mut best = (0, Real::NEG_INFINITY);
    for k in k0..=k1 {
        for j in 0..m {
            let r = ratio(k, j);
            if r > best.1 {
                best = (j, r);
            }
        }
    }
    best.0
}
