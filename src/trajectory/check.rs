//! The check anyone can run on a written trajectory: velocity, acceleration and jerk
//! recomputed from the positions and time stamps alone (finite differences), against each
//! joint's limits; rest at both ends; the sample rate; whether the stated velocities are the
//! positions' derivatives; positions within their limits.
//!
//! Differences (exact for polynomials of their order, on any time stamps): velocity and
//! acceleration from the parabola through samples `k−1, k, k+1` (through the first or last
//! three at the ends), jerk from the cubic through `k−1 … k+2` (six times the third divided
//! difference). Each is a weighted mean of the true derivative over its samples' span, so a
//! curve within its limits everywhere gives differences within them, up to the slack.

use serde::Serialize;

use super::{JointTrajectory, Limits};
use crate::Real;

/// Tolerances of the check.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CheckOptions {
    /// Differenced velocity, acceleration and jerk may exceed their limits by this fraction
    /// (the differencing's own error).
    pub slack: Real,
    /// Largest |velocity| at the first and last sample (rad/s or m/s).
    pub rest_velocity: Real,
    /// Largest |acceleration| there.
    pub rest_acceleration: Real,
    /// Stated velocities may differ from the differenced ones by this fraction of the limit.
    pub stated: Real,
    /// The rate the file must have (Hz), if any.
    pub rate: Option<Real>,
}

impl Default for CheckOptions {
    fn default() -> Self {
        Self {
            slack: 0.05,
            rest_velocity: 1e-3,
            rest_acceleration: 1e-2,
            stated: 0.01,
            rate: None,
        }
    }
}

/// One joint's peaks, as fractions of its limits.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointPeaks {
    /// The joint's name.
    pub joint: String,
    /// Peak differenced |velocity| / limit.
    pub velocity: Real,
    /// Peak differenced |acceleration| / limit.
    pub acceleration: Real,
    /// Peak differenced |jerk| / limit.
    pub jerk: Real,
}

/// Which limit a sample exceeds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ViolationKind {
    /// The joint's position range.
    Position,
    /// The differenced velocity.
    Velocity,
    /// The differenced acceleration.
    Acceleration,
    /// The differenced jerk.
    Jerk,
    /// The stated velocity is not the positions' derivative (stated minus differenced).
    StatedVelocity,
}

impl ViolationKind {
    /// How the failure line names it.
    fn words(self) -> &'static str {
        match self {
            Self::Position => "position",
            Self::Velocity => "velocity",
            Self::Acceleration => "acceleration",
            Self::Jerk => "jerk",
            Self::StatedVelocity => "stated velocity",
        }
    }
}

impl std::fmt::Display for ViolationKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.words())
    }
}

/// Samples × joints over each limit. In `report.json` (as since its first version) the array
/// `[position, velocity, acceleration, jerk, stated_velocity]`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
#[serde(into = "[usize; 5]")]
pub struct ViolationCounts {
    /// Outside the position range.
    pub position: usize,
    /// Over the velocity limit.
    pub velocity: usize,
    /// Over the acceleration limit.
    pub acceleration: usize,
    /// Over the jerk limit.
    pub jerk: usize,
    /// Stated velocities off the differenced ones.
    pub stated_velocity: usize,
}

impl From<ViolationCounts> for [usize; 5] {
    fn from(c: ViolationCounts) -> Self {
        [c.position, c.velocity, c.acceleration, c.jerk, c.stated_velocity]
    }
}

impl ViolationCounts {
    fn count_mut(&mut self, kind: ViolationKind) -> &mut usize {
        match kind {
            ViolationKind::Position => &mut self.position,
            ViolationKind::Velocity => &mut self.velocity,
            ViolationKind::Acceleration => &mut self.acceleration,
            ViolationKind::Jerk => &mut self.jerk,
            ViolationKind::StatedVelocity => &mut self.stated_velocity,
        }
    }

    /// The count of `kind`.
    pub fn of(&self, kind: ViolationKind) -> usize {
        match kind {
            ViolationKind::Position => self.position,
            ViolationKind::Velocity => self.velocity,
            ViolationKind::Acceleration => self.acceleration,
            ViolationKind::Jerk => self.jerk,
            ViolationKind::StatedVelocity => self.stated_velocity,
        }
    }
}

/// One sample over a limit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Violation {
    /// The joint's name.
    pub joint: String,
    /// Time (s).
    pub time: Real,
    /// Which limit.
    pub kind: ViolationKind,
    /// The value (for `stated_velocity`: stated minus differenced).
    pub value: Real,
    /// The limit it exceeds.
    pub limit: Real,
}

/// Velocity and acceleration at one end (largest magnitude over the joints).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EndFigures {
    /// |velocity|, differenced.
    pub velocity: Real,
    /// |acceleration|, differenced.
    pub acceleration: Real,
}

/// What [`check`] found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrajectoryCheck {
    /// Samples checked.
    pub samples: usize,
    /// Last time stamp (s).
    pub duration: Real,
    /// Mean rate (Hz).
    pub rate: Real,
    /// Largest deviation of a time step from the mean step (s).
    pub step_deviation: Real,
    /// Peak differenced velocity over all joints, as a fraction of the limit.
    pub peak_velocity: Real,
    /// Peak differenced acceleration, fraction.
    pub peak_acceleration: Real,
    /// Peak differenced jerk, fraction.
    pub peak_jerk: Real,
    /// Peak stated velocity, fraction.
    pub peak_stated_velocity: Real,
    /// Peak stated acceleration, fraction.
    pub peak_stated_acceleration: Real,
    /// Largest |stated − differenced velocity|, as a fraction of the limit.
    pub stated_velocity_error: Real,
    /// Per joint.
    pub joints: Vec<JointPeaks>,
    /// At the first sample.
    pub start: EndFigures,
    /// At the last sample.
    pub end: EndFigures,
    /// Samples × joints over a limit, by kind.
    pub violation_counts: ViolationCounts,
    /// The first violations (at most 50).
    pub violations: Vec<Violation>,
    /// Every reason the check fails, one line each.
    pub failures: Vec<String>,
    /// No failure.
    pub ok: bool,
}

/// Derivative weights at `t` of the parabola through `(ta, tb, tc)`: first and second.
fn parabola(ta: Real, tb: Real, tc: Real, t: Real) -> ([Real; 3], [Real; 3]) {
    let (da, db, dc) = (
        (ta - tb) * (ta - tc),
        (tb - ta) * (tb - tc),
        (tc - ta) * (tc - tb),
    );
    (
        [
            ((t - tb) + (t - tc)) / da,
            ((t - ta) + (t - tc)) / db,
            ((t - ta) + (t - tb)) / dc,
        ],
        [2.0 / da, 2.0 / db, 2.0 / dc],
    )
}

/// Weights of the third derivative of the cubic through four time stamps.
fn cubic(t: [Real; 4]) -> [Real; 4] {
    let mut w = [0.0; 4];
    for i in 0..4 {
        let mut d = 1.0;
        for j in 0..4 {
            if i != j {
                d *= t[i] - t[j];
            }
        }
        w[i] = 6.0 / d;
    }
    w
}

/// The differenced velocity, acceleration and jerk of joint `j` at sample `k` (`n ≥ 4`).
#[cfg(test)]
pub(crate) fn differences(t: &JointTrajectory, k: usize, j: usize) -> [Real; 3] {
    Differences::at(t, k).of(t, j)
}

/// The weights of [`Differences::of`] at one sample, which depend on the time stamps alone:
/// worked out once for all joints (their ten divisions were most of a check's work).
pub(crate) struct Differences {
    /// The three samples of the parabola.
    abc: [usize; 3],
    /// Its first- and second-derivative weights.
    w1: [Real; 3],
    w2: [Real; 3],
    /// The first of the cubic's four samples, and its third-derivative weights.
    first: usize,
    w3: [Real; 4],
}

impl Differences {
    /// The weights at sample `k` of `t` (`n ≥ 4`).
    pub(crate) fn at(t: &JointTrajectory, k: usize) -> Self {
        let n = t.len();
        let times = &t.times;
        let (a, b, c) = crate::numeric::three_points(k, n);
        let (w1, w2) = parabola(times[a], times[b], times[c], times[k]);
        let first = k.saturating_sub(1).min(n - 4);
        let w3 = cubic([times[first], times[first + 1], times[first + 2], times[first + 3]]);
        Self {
            abc: [a, b, c],
            w1,
            w2,
            first,
            w3,
        }
    }

    /// The differenced velocity, acceleration and jerk of joint `j` at the sample.
    pub(crate) fn of(&self, t: &JointTrajectory, j: usize) -> [Real; 3] {
        let m = t.joint_names.len();
        let q = |k: usize| t.positions[k * m + j];
        let ([a, b, c], w1, w2, w3) = (self.abc, &self.w1, &self.w2, &self.w3);
        [
            w1[0] * q(a) + w1[1] * q(b) + w1[2] * q(c),
            w2[0] * q(a) + w2[1] * q(b) + w2[2] * q(c),
            (0..4).map(|i| w3[i] * q(self.first + i)).sum::<Real>(),
        ]
    }
}

/// The violations listed in a [`TrajectoryCheck`] at most.
const LISTED_VIOLATIONS: usize = 50;

/// A position this far beyond its limit counts (rad or m): the written digits' rounding.
const POSITION_SLACK: Real = 1e-9;

/// Checks `trajectory` against `limits` (one per joint, in column order).
pub fn check(trajectory: &JointTrajectory, limits: &[Limits], options: &CheckOptions) -> TrajectoryCheck {
    let n = trajectory.len();
    let m = trajectory.joint_names.len();
    let times = &trajectory.times;
    let mut failures = Vec::new();
    let mut scan = Scan::new(trajectory);
    if n < 4 || limits.len() != m {
        failures.push(format!(
            "{n} samples of {m} joints with {} limits: need at least 4 samples and one limit per joint",
            limits.len()
        ));
    } else {
        for k in 0..n {
            let d = Differences::at(trajectory, k);
            for (j, l) in limits.iter().enumerate() {
                scan.sample(trajectory, &d, k, j, l, options);
            }
        }
        for kind in [
            ViolationKind::Position,
            ViolationKind::Velocity,
            ViolationKind::Acceleration,
            ViolationKind::Jerk,
            ViolationKind::StatedVelocity,
        ] {
            let count = scan.counts.of(kind);
            if count > 0 {
                failures.push(format!("{count} samples × joints exceed their {kind} limit"));
            }
        }
        for (name, e) in [("first", scan.start), ("last", scan.end)] {
            if !(e.velocity <= options.rest_velocity && e.acceleration <= options.rest_acceleration) {
                failures.push(format!(
                    "not at rest at the {name} sample: |v| {:.3e}, |a| {:.3e} (at most {:.0e}, {:.0e})",
                    e.velocity, e.acceleration, options.rest_velocity, options.rest_acceleration
                ));
            }
        }
    }
    let duration = times.last().copied().unwrap_or(0.0) - times.first().copied().unwrap_or(0.0);
    let mean_step = if n > 1 { duration / (n - 1) as Real } else { 0.0 };
    let step_deviation = times
        .windows(2)
        .map(|w| ((w[1] - w[0]) - mean_step).abs())
        .fold(0.0, Real::max);
    let rate = if mean_step > 0.0 { 1.0 / mean_step } else { 0.0 };
    if let Some(want) = options.rate {
        // Time stamps are written to the nanosecond.
        if !((rate - want).abs() <= 1e-6 * want && step_deviation <= 2e-9) {
            failures.push(format!(
                "the rate is {rate:.6} Hz (steps off the mean by up to {step_deviation:.1e} s), not {want} Hz"
            ));
        }
    }
    let joints = scan.joints;
    let peak = |f: fn(&JointPeaks) -> Real| joints.iter().map(f).fold(0.0, Real::max);
    TrajectoryCheck {
        samples: n,
        duration,
        rate,
        step_deviation,
        peak_velocity: peak(|p| p.velocity),
        peak_acceleration: peak(|p| p.acceleration),
        peak_jerk: peak(|p| p.jerk),
        peak_stated_velocity: scan.stated_velocity,
        peak_stated_acceleration: scan.stated_acceleration,
        stated_velocity_error: scan.stated_error,
        start: scan.start,
        end: scan.end,
        violation_counts: scan.counts,
        violations: scan.violations,
        joints,
        ok: failures.is_empty(),
        failures,
    }
}

/// What [`check`] gathers over the samples.
struct Scan {
    joints: Vec<JointPeaks>,
    stated_velocity: Real,
    stated_acceleration: Real,
    stated_error: Real,
    start: EndFigures,
    end: EndFigures,
    counts: ViolationCounts,
    violations: Vec<Violation>,
}

impl Scan {
    fn new(trajectory: &JointTrajectory) -> Self {
        let rest = EndFigures {
            velocity: 0.0,
            acceleration: 0.0,
        };
        Self {
            joints: trajectory
                .joint_names
                .iter()
                .map(|name| JointPeaks {
                    joint: name.clone(),
                    velocity: 0.0,
                    acceleration: 0.0,
                    jerk: 0.0,
                })
                .collect(),
            stated_velocity: 0.0,
            stated_acceleration: 0.0,
            stated_error: 0.0,
            start: rest,
            end: rest,
            counts: ViolationCounts::default(),
            violations: Vec::new(),
        }
    }

    fn note(&mut self, v: Violation) {
        *self.counts.count_mut(v.kind) += 1;
        if self.violations.len() < LISTED_VIOLATIONS {
            self.violations.push(v);
        }
    }

    /// Joint `j` (limits `l`) at sample `k`, whose difference weights are `d`.
    fn sample(
        &mut self,
        t: &JointTrajectory,
        d: &Differences,
        k: usize,
        j: usize,
        l: &Limits,
        options: &CheckOptions,
    ) {
        let (n, m) = (t.len(), t.joint_names.len());
        let [v, acc, jerk] = d.of(t, j);
        let p = &mut self.joints[j];
        p.velocity = p.velocity.max(v.abs() / l.velocity);
        p.acceleration = p.acceleration.max(acc.abs() / l.acceleration);
        p.jerk = p.jerk.max(jerk.abs() / l.jerk);
        let sv = t.velocities[k * m + j];
        let sa = t.accelerations[k * m + j];
        self.stated_velocity = self.stated_velocity.max(sv.abs() / l.velocity);
        self.stated_acceleration = self.stated_acceleration.max(sa.abs() / l.acceleration);
        self.stated_error = self.stated_error.max((sv - v).abs() / l.velocity);
        let at = |kind, value, limit| Violation {
            joint: t.joint_names[j].clone(),
            time: t.times[k],
            kind,
            value,
            limit,
        };
        let pos = t.positions[k * m + j];
        let below = l.lower.is_some_and(|lo| pos < lo - POSITION_SLACK);
        if below || l.upper.is_some_and(|hi| pos > hi + POSITION_SLACK) {
            let limit = if l.lower.is_some_and(|lo| pos < lo) {
                l.lower
            } else {
                l.upper
            };
            self.note(at(ViolationKind::Position, pos, limit.unwrap_or(Real::NAN)));
        }
        for (kind, value, limit) in [
            (ViolationKind::Velocity, v, l.velocity),
            (ViolationKind::Acceleration, acc, l.acceleration),
            (ViolationKind::Jerk, jerk, l.jerk),
        ] {
            if value.is_nan() || value.abs() > limit * (1.0 + options.slack) {
                self.note(at(kind, value, limit));
            }
        }
        let off = (sv - v).abs();
        if off.is_nan() || off > options.stated * l.velocity {
            self.note(at(
                ViolationKind::StatedVelocity,
                sv - v,
                options.stated * l.velocity,
            ));
        }
        if k == 0 || k == n - 1 {
            let e = if k == 0 { &mut self.start } else { &mut self.end };
            e.velocity = e.velocity.max(v.abs());
            e.acceleration = e.acceleration.max(acc.abs());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> Limits {
        Limits {
            lower: Some(-1.0),
            upper: Some(1.0),
            velocity: 1.0,
            acceleration: 2.0,
            jerk: 10.0,
        }
    }

    /// q = t³ on uniform samples: third differences give 6 exactly, second 6t, first 3t² up
    /// to h² (central).
    #[test]
    fn differences_are_exact_on_a_cubic() {
        let h = 0.01;
        let times: Vec<Real> = (0..50).map(|k| Real::from(k) * h).collect();
        let positions: Vec<Real> = times.iter().map(|t| t * t * t).collect();
        let t = JointTrajectory::from_positions(vec!["j".into()], times.clone(), positions).unwrap();
        for k in 1..49 {
            let [v, a, j] = differences(&t, k, 0);
            let tk = times[k];
            assert!((v - (3.0 * tk * tk + h * h)).abs() < 1e-9, "{k}: {v}");
            assert!((a - 6.0 * tk).abs() < 1e-7, "{k}: {a}");
            assert!((j - 6.0).abs() < 1e-4, "{k}: {j}");
        }
    }

    #[test]
    fn violations_and_motion_at_the_ends_are_found() {
        // 0.5 t² for 1 s at 100 Hz: acceleration 1 (within 2), jerk 0 — but it starts at rest
        // and ends moving at 1 rad/s, and stated velocities of 0 disagree with the positions.
        let times: Vec<Real> = (0..=100).map(|k| Real::from(k) * 0.01).collect();
        let positions: Vec<Real> = times.iter().map(|t| 0.5 * t * t).collect();
        let n = times.len();
        let mut t = JointTrajectory::from_positions(vec!["j".into()], times, positions).unwrap();
        let c = check(
            &t,
            &[limits()],
            &CheckOptions {
                rate: Some(100.0),
                ..CheckOptions::default()
            },
        );
        assert!(!c.ok);
        assert!(
            (c.peak_acceleration - 0.5).abs() < 1e-9,
            "{}",
            c.peak_acceleration
        );
        assert!((c.end.velocity - 1.0).abs() < 1e-9 && c.start.velocity < 1e-12);
        assert!(
            c.failures.iter().any(|f| f.contains("last sample")),
            "{:?}",
            c.failures
        );
        assert_eq!(c.violation_counts, ViolationCounts::default());
        t.velocities = vec![0.0; n];
        let c = check(&t, &[limits()], &CheckOptions::default());
        assert!(c.violation_counts.stated_velocity > 0, "stated velocities of 0");
        // Another rate than asked for.
        let c = check(
            &t,
            &[limits()],
            &CheckOptions {
                rate: Some(250.0),
                ..CheckOptions::default()
            },
        );
        assert!(c.failures.iter().any(|f| f.contains("rate")), "{:?}", c.failures);
        // A position past its limit.
        t.positions[50] = 1.5;
        let c = check(&t, &[limits()], &CheckOptions::default());
        assert_eq!(c.violation_counts.position, 1);
    }
}
