//! Joint trajectories: time stamps, positions, velocities and accelerations per joint,
//! exported as CSV and as JSON with the fields of ROS `trajectory_msgs/JointTrajectory` (and
//! read back from it).
//!
//! [`param`] times a joint path along itself under velocity, acceleration and jerk
//! [`Limits`], rest to rest, at an exact rate; [`check`] recomputes every figure from a
//! written trajectory's positions alone.
//!
//! [`JointTrajectory::from_positions`] takes velocities and accelerations from positions by the
//! three-point differences of [`crate::numeric::differentiate`] (second order, ends included).

pub mod check;
pub mod param;

use std::fmt::Write as _;

use serde::Serialize;

use crate::numeric::differentiate;
use crate::Real;

/// Why a trajectory could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TrajectoryError {
    /// Fewer than 3 samples, or not one position per joint and sample.
    #[error("invalid trajectory: {samples} samples of {joints} joints need {} positions, got {positions} (and at least 3 samples)", samples * joints)]
    Shape {
        /// Samples (time stamps).
        samples: usize,
        /// The joints the trajectory has.
        joints: usize,
        /// Positions given.
        positions: usize,
    },
    /// A time or position that is NaN or infinite.
    #[error("invalid trajectory: non-finite time or position")]
    NonFinite,
    /// Time stamps that do not increase.
    #[error("invalid trajectory: time stamps must increase (sample {sample})")]
    Times {
        /// The first sample not after its predecessor.
        sample: usize,
    },
    /// A limit that is not finite and positive.
    #[error("joint `{joint}`: {what} limit {value} must be finite and positive")]
    Limit {
        /// The joint.
        joint: String,
        /// `velocity`, `acceleration` or `jerk`.
        what: &'static str,
        /// The value.
        value: Real,
    },
    /// A rate (or speed cap) that is not finite and positive.
    #[error("rate {0} Hz is out of range (above 0, at most 100 kHz)")]
    Rate(Real),
    /// The timing within the limits would take more samples than can be written.
    #[error(
        "the timed trajectory would last {duration:.0} s ({samples:.0} samples at {rate} Hz; at \
         most {MAX_SAMPLES:.0} are written): the joint path is too rough to time within the \
         joints' limits, typically postures that jitter where the targets are out of reach"
    )]
    TooLong {
        /// Its duration (s).
        duration: Real,
        /// Its samples.
        samples: Real,
        /// The rate (Hz).
        rate: Real,
    },
    /// The path cannot move at some point (a zero speed bound inside it).
    #[error("the path cannot be timed: its speed bound is 0 at s = {s}")]
    Untimeable {
        /// Path parameter.
        s: Real,
    },
    /// A trajectory file that is not ROS `trajectory_msgs/JointTrajectory` JSON.
    #[error("not a JointTrajectory JSON: {message}")]
    Json {
        /// 1-based line of the text.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What the JSON reader says (with the line and column).
        message: String,
    },
    /// A point whose arrays do not have one value per joint.
    #[error("not a JointTrajectory JSON: point {point} has {positions} positions, {velocities} velocities, {accelerations} accelerations for {joints} joints")]
    PointWidth {
        /// The point (0-based).
        point: usize,
        /// Its positions.
        positions: usize,
        /// Its velocities (after an empty array became zeros).
        velocities: usize,
        /// Its accelerations (likewise).
        accelerations: usize,
        /// The joints named.
        joints: usize,
    },
}

/// The most samples a timed trajectory may have (2·10⁷: 100 Hz for 55 hours).
pub const MAX_SAMPLES: Real = 2e7;

/// One joint's limits for timing: position (where bounded), velocity, acceleration, jerk
/// (rad, rad/s, rad/s², rad/s³; m for prismatic joints).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct Limits {
    /// Lower position limit.
    pub lower: Option<Real>,
    /// Upper position limit.
    pub upper: Option<Real>,
    /// Velocity limit.
    pub velocity: Real,
    /// Acceleration limit.
    pub acceleration: Real,
    /// Jerk limit.
    pub jerk: Real,
}

impl Limits {
    /// Defaults where a robot gives none: revolute joints 2 rad/s (only where the URDF gives no
    /// velocity), 7.5 rad/s², 3750 rad/s³ — the tightest joint limits Franka publishes for the
    /// Panda (its joint 2), a collaborative arm of human size, so that the defaults do not slow
    /// a human-size robot below the human's pace; prismatic joints 0.5 m/s, 1 m/s², 500 m/s³.
    /// A robot with tighter limits gives them in its TOML's `[limits]`.
    pub const DEFAULT_REVOLUTE: [Real; 3] = [2.0, 7.5, 3750.0];
    /// Defaults of prismatic joints (m/s, m/s², m/s³).
    pub const DEFAULT_PRISMATIC: [Real; 3] = [0.5, 1.0, 500.0];

    /// Every limit finite and positive.
    ///
    /// # Errors
    /// [`TrajectoryError::Limit`] naming the joint.
    pub fn validate(&self, joint: &str) -> Result<(), TrajectoryError> {
        for (what, value) in [
            ("velocity", self.velocity),
            ("acceleration", self.acceleration),
            ("jerk", self.jerk),
        ] {
            if !(value.is_finite() && value > 0.0 && value < 1e12) {
                return Err(TrajectoryError::Limit {
                    joint: joint.to_owned(),
                    what,
                    value,
                });
            }
        }
        Ok(())
    }
}

/// A joint trajectory, `samples × joints` row-major arrays.
///
/// ```
/// use bimanual::trajectory::JointTrajectory;
///
/// // One joint moving at 0.5 rad/s, sampled every 0.1 s.
/// let times: Vec<f64> = (0..5).map(|k| k as f64 * 0.1).collect();
/// let positions: Vec<f64> = times.iter().map(|t| 0.5 * t).collect();
/// let mut t = JointTrajectory::from_positions(vec!["j1".into()], times, positions)?;
/// assert!((t.velocities[2] - 0.5).abs() < 1e-12);
/// // A 0.25 rad/s limit slows the whole trajectory down by 2.
/// assert!((t.scale_to_velocity_limits(&[Some(0.25)]) - 2.0).abs() < 1e-12);
/// # Ok::<(), bimanual::trajectory::TrajectoryError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointTrajectory {
    /// Joint names, in column order.
    pub joint_names: Vec<String>,
    /// Time stamps (s) from 0.
    pub times: Vec<Real>,
    /// Positions (rad or m).
    pub positions: Vec<Real>,
    /// Velocities, `samples × joints` (rad/s or m/s).
    pub velocities: Vec<Real>,
    /// Accelerations, `samples × joints`.
    pub accelerations: Vec<Real>,
}

/// A sample whose velocity exceeds its joint's limit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VelocityViolation {
    /// The joint whose limit it is.
    pub joint: String,
    /// Time (s).
    pub time: Real,
    /// |velocity|.
    pub speed: Real,
    /// The limit.
    pub limit: Real,
}

impl JointTrajectory {
    /// From names, time stamps and positions; velocities and accelerations by differences.
    ///
    /// # Errors
    /// [`TrajectoryError`].
    pub fn from_positions(
        joint_names: Vec<String>,
        times: Vec<Real>,
        positions: Vec<Real>,
    ) -> Result<Self, TrajectoryError> {
        let (n, m) = (times.len(), joint_names.len());
        if n < 3 || positions.len() != n * m {
            return Err(TrajectoryError::Shape {
                samples: n,
                joints: m,
                positions: positions.len(),
            });
        }
        if positions.iter().chain(&times).any(|v| !v.is_finite()) {
            return Err(TrajectoryError::NonFinite);
        }
        if let Some(k) = (1..n).find(|&k| times[k] <= times[k - 1]) {
            return Err(TrajectoryError::Times { sample: k });
        }
        let mut velocities = vec![0.0; n * m];
        let mut accelerations = vec![0.0; n * m];
        differentiate(&times, &positions, m, &mut velocities);
        differentiate(&times, &velocities, m, &mut accelerations);
        Ok(Self {
            joint_names,
            times,
            positions,
            velocities,
            accelerations,
        })
    }

    /// Reads the JSON of [`Self::to_ros_json`] (ROS `trajectory_msgs/JointTrajectory`: every
    /// point needs `positions` and `time_from_start`; missing `velocities`/`accelerations` are
    /// zeros).
    ///
    /// # Errors
    /// Not such JSON, rows of the wrong length, NaN, times that do not increase.
    pub fn from_ros_json(text: &str) -> Result<Self, TrajectoryError> {
        #[derive(serde::Deserialize)]
        struct Duration {
            sec: i64,
            nanosec: u32,
        }
        #[derive(serde::Deserialize)]
        struct Point {
            positions: Vec<Real>,
            #[serde(default)]
            velocities: Vec<Real>,
            #[serde(default)]
            accelerations: Vec<Real>,
            time_from_start: Duration,
        }
        #[derive(serde::Deserialize)]
        struct File {
            joint_names: Vec<String>,
            points: Vec<Point>,
        }
        let file: File = serde_json::from_str(text).map_err(|e| TrajectoryError::Json {
            line: e.line(),
            column: e.column(),
            message: e.to_string(),
        })?;
        let m = file.joint_names.len();
        let n = file.points.len();
        let mut t = Self {
            joint_names: file.joint_names,
            times: Vec::with_capacity(n),
            positions: Vec::with_capacity(n * m),
            velocities: Vec::with_capacity(n * m),
            accelerations: Vec::with_capacity(n * m),
        };
        for (k, p) in file.points.into_iter().enumerate() {
            let fill = |v: Vec<Real>| if v.is_empty() { vec![0.0; m] } else { v };
            let (v, a) = (fill(p.velocities), fill(p.accelerations));
            if p.positions.len() != m || v.len() != m || a.len() != m {
                return Err(TrajectoryError::PointWidth {
                    point: k,
                    positions: p.positions.len(),
                    velocities: v.len(),
                    accelerations: a.len(),
                    joints: m,
                });
            }
            t.times
                .push(p.time_from_start.sec as Real + Real::from(p.time_from_start.nanosec) * 1e-9);
            t.positions.extend(p.positions);
            t.velocities.extend(v);
            t.accelerations.extend(a);
        }
        if t.positions
            .iter()
            .chain(&t.velocities)
            .chain(&t.accelerations)
            .any(|v| !v.is_finite())
        {
            return Err(TrajectoryError::NonFinite);
        }
        if let Some(k) = (1..n).find(|&k| t.times[k] <= t.times[k - 1]) {
            return Err(TrajectoryError::Times { sample: k });
        }
        Ok(t)
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.times.len()
    }

    /// Whether there is no sample.
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }

    /// Samples over their joint's velocity limit (`None`: no limit).
    pub fn velocity_violations(&self, limits: &[Option<Real>]) -> Vec<VelocityViolation> {
        let m = self.joint_names.len();
        let mut out = Vec::new();
        for k in 0..self.len() {
            for (j, lim) in limits.iter().enumerate().take(m) {
                if let Some(l) = lim {
                    let v = self.velocities[k * m + j].abs();
                    if v > *l {
                        out.push(VelocityViolation {
                            joint: self.joint_names[j].clone(),
                            time: self.times[k],
                            speed: v,
                            limit: *l,
                        });
                    }
                }
            }
        }
        out
    }

    /// Slows time uniformly by the smallest factor `≥ 1` that brings every velocity within its
    /// limit (times × f, velocities / f, accelerations / f²) and returns the factor.
    pub fn scale_to_velocity_limits(&mut self, limits: &[Option<Real>]) -> Real {
        let m = self.joint_names.len();
        let mut f: Real = 1.0;
        for k in 0..self.len() {
            for (j, lim) in limits.iter().enumerate().take(m) {
                if let Some(l) = lim {
                    f = f.max(self.velocities[k * m + j].abs() / l);
                }
            }
        }
        if f > 1.0 {
            self.times.iter_mut().for_each(|t| *t *= f);
            self.velocities.iter_mut().for_each(|v| *v /= f);
            self.accelerations.iter_mut().for_each(|a| *a /= f * f);
        }
        f
    }

    fn table(&self, values: &[Real]) -> String {
        let m = self.joint_names.len();
        let mut s = String::from("time");
        for n in &self.joint_names {
            s.push(',');
            s.push_str(n);
        }
        s.push('\n');
        for k in 0..self.len() {
            let _ = write!(s, "{}", self.times[k]);
            for v in &values[k * m..(k + 1) * m] {
                let _ = write!(s, ",{v}");
            }
            s.push('\n');
        }
        s
    }

    /// CSV of positions: `time` then one column per joint.
    pub fn positions_csv(&self) -> String {
        self.table(&self.positions)
    }

    /// CSV of velocities, same layout.
    pub fn velocities_csv(&self) -> String {
        self.table(&self.velocities)
    }

    /// CSV of accelerations, same layout.
    pub fn accelerations_csv(&self) -> String {
        self.table(&self.accelerations)
    }

    /// JSON with the fields of ROS `trajectory_msgs/JointTrajectory`: `joint_names` and
    /// `points[]` of `positions`, `velocities`, `accelerations` and `time_from_start` as
    /// `{sec, nanosec}` (builtin_interfaces/Duration).
    pub fn to_ros_json(&self) -> serde_json::Value {
        let m = self.joint_names.len();
        let points: Vec<serde_json::Value> = (0..self.len())
            .map(|k| {
                let t = self.times[k];
                let sec = t.floor();
                let nanosec = ((t - sec) * 1e9).round().min(999_999_999.0);
                serde_json::json!({
                    "positions": &self.positions[k * m..(k + 1) * m],
                    "velocities": &self.velocities[k * m..(k + 1) * m],
                    "accelerations": &self.accelerations[k * m..(k + 1) * m],
                    "time_from_start": {"sec": sec as i64, "nanosec": nanosec as u32},
                })
            })
            .collect();
        serde_json::json!({"joint_names": self.joint_names, "points": points})
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cubic() -> JointTrajectory {
        // q0 = t³ − t, q1 = 0.5 t² on uneven time stamps.
        let times = vec![0.0, 0.1, 0.25, 0.3, 0.5, 0.8, 1.0];
        let positions = times
            .iter()
            .flat_map(|&t: &f64| [t * t * t - t, 0.5 * t * t])
            .collect();
        JointTrajectory::from_positions(vec!["a".into(), "b".into()], times, positions).unwrap()
    }

    #[test]
    fn derivatives_are_exact_for_quadratics_and_second_order_for_cubics() {
        let tr = cubic();
        for k in 0..tr.len() {
            let t = tr.times[k];
            // q1 is quadratic: three-point differences are exact.
            assert!((tr.velocities[2 * k + 1] - t).abs() < 1e-12);
            assert!((tr.accelerations[2 * k + 1] - 1.0).abs() < 1e-9);
            // q0 is cubic: a three-point derivative at node t_k misses q'(t_k) by exactly
            // q'''/6 times the product of (t_k - t_i) over the two other nodes; q''' = 6.
            let n = tr.len();
            let (a, b) = if k == 0 {
                (1, 2)
            } else if k == n - 1 {
                (n - 3, n - 2)
            } else {
                (k - 1, k + 1)
            };
            let error = (t - tr.times[a]) * (t - tr.times[b]);
            assert!(
                (tr.velocities[2 * k] - (3.0 * t * t - 1.0 - error)).abs() < 1e-12,
                "k {k}"
            );
        }
    }

    #[test]
    fn time_scaling_meets_velocity_limits_and_ros_json_has_its_fields() {
        let mut tr = cubic();
        let limits = [Some(1.0), None];
        assert!(!tr.velocity_violations(&limits).is_empty());
        let f = tr.scale_to_velocity_limits(&limits);
        assert!(f > 1.0);
        assert!(tr.velocity_violations(&limits).is_empty());
        let j = tr.to_ros_json();
        assert_eq!(j["joint_names"][1], "b");
        assert_eq!(j["points"].as_array().unwrap().len(), 7);
        let last = &j["points"][6]["time_from_start"];
        let t = last["sec"].as_f64().unwrap() + last["nanosec"].as_f64().unwrap() * 1e-9;
        assert!((t - f).abs() < 1e-9, "{t} vs {f}");
        assert!(tr.positions_csv().starts_with("time,a,b\n0,0,0\n"));
        assert!(
            JointTrajectory::from_positions(vec!["a".into()], vec![0.0, 0.0, 1.0], vec![0.0; 3]).is_err()
        );
    }
}
