//! The 3-D replay page: one self-contained HTML file (`replay.html`) that plays the robot, the
//! corrected human as the retargeting placed it, the tip targets and the carried box.
//!
//! All kinematics happen here, with the crate's own FK ([`RobotModel::link_poses`] and the arm
//! chains): the page receives each drawn link's pose per frame and only plays them back. Its
//! renderer (`page.js`: a small WebGL2 program, shaders included) is the project's own; the
//! page loads nothing from anywhere.
//!
//! The page is built from what a run writes: the robot, `trajectory.csv` and the tracked
//! steps of `tracking.csv` ([`StepRow`]), and `report.json`'s figures — so
//! `bimanual view OUT_DIR` writes the same page again from a finished run.

pub mod geometry;

use std::fmt::Write as _;

use base64::Engine as _;
use serde::{Deserialize, Serialize};

use crate::arms::{PerArm, Side};
use crate::robot::{DualArm, RobotModel};
use crate::trajectory::JointTrajectory;
use crate::{Isometry3, Matrix3, Real, UnitQuaternion, Vector3};

/// Frames per second of the page at most: the written samples are taken every
/// `ceil(rate / MAX_FRAME_RATE)`-th.
pub const MAX_FRAME_RATE: Real = 50.0;

/// Frames at most (a longer trajectory is played at a lower frame rate): keeps a page of a
/// long recording on a robot of 100 links within a few MB.
pub const MAX_FRAMES: usize = 3000;

/// Width of the page's side panel and height of its bottom bar (CSS pixels): the 3-D view
/// is the rest of the window.
pub const PANEL_WIDTH: u32 = 280;
/// See [`PANEL_WIDTH`].
pub const BAR_HEIGHT: u32 = 96;

/// Colours the page uses (RGB, 0…255): the left and right tips (drawn unlit, over
/// everything), the box (lit: its channels keep these ratios), the human, the targets and
/// what marks an unreachable step.
pub mod colors {
    /// The left hand's tip marker.
    pub const LEFT_HAND: [u8; 3] = [255, 140, 0];
    /// The right hand's tip marker.
    pub const RIGHT_HAND: [u8; 3] = [0, 170, 255];
    /// The carried box.
    pub const BOX: [u8; 3] = [200, 150, 90];
    /// Obstacles of a generated carry.
    pub const OBSTACLE: [u8; 3] = [120, 110, 190];
    /// The placed human skeleton.
    pub const HUMAN: [u8; 3] = [40, 200, 120];
    /// A tip target the tip reaches.
    pub const TARGET: [u8; 3] = [250, 250, 250];
    /// A tip target out of reach, and the segment from the tip to it.
    pub const UNREACHABLE: [u8; 3] = [230, 20, 40];
    /// The background.
    pub const BACKGROUND: [u8; 3] = [24, 26, 32];
}

/// Why a replay could not be built.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReplayError {
    /// A file of the run is missing or unreadable.
    #[error("{path}: {message}")]
    Read {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong.
        message: String,
    },
    /// `tracking.csv` is malformed.
    #[error("tracking.csv line {line}: {message}")]
    Steps {
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The trajectory's columns are not the robot's arm joints (another robot's run).
    #[error("the trajectory's joints ({}) are not the robot's arm joints ({})", trajectory.join(", "), robot.join(", "))]
    JointsDiffer {
        /// The trajectory's joint names.
        trajectory: Vec<String>,
        /// The robot's arm joints, in order.
        robot: Vec<String>,
    },
    /// Nothing to replay.
    #[error("an empty trajectory or no tracked steps")]
    Empty,
    /// A robot error (FK).
    #[error(transparent)]
    Robot(#[from] crate::robot::RobotError),
}

/// One tracked step, as the replay needs it: the rows of `tracking.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct StepRow {
    /// Time of the step on the tracking clock (s).
    pub time: Real,
    /// Time of the written trajectory at which its path reaches this step (s).
    pub written_time: Real,
    /// A tip ended farther than the unreachable distance from its target.
    pub unreachable: bool,
    /// The step's last QP failed (or it had no target).
    pub failed: bool,
    /// The relative-position equality between the hands was relaxed.
    pub relaxed: bool,
    /// A joint ended the step at its velocity limit.
    pub velocity_limited: bool,
    /// The palms' orientation gave way to the tips' positions.
    pub yielded: bool,
    /// Tip position errors (m).
    pub tip_error: PerArm<Real>,
    /// The tip targets (`None`: no target at this step).
    pub target: Option<PerArm<Vector3>>,
    /// The placed human: shoulder, elbow, wrist per arm.
    pub human: Option<PerArm<[Vector3; 3]>>,
    /// Fidelity at this step: the hands' height above and distance from the shoulders'
    /// midpoint, robot and human, in arm lengths (`[height robot, height human, reach robot,
    /// reach human]`; `None` without a body frame).
    pub fidelity: Option<[Real; 4]>,
}

/// The kinds of steps the timeline marks, in the order of [`StepRow`]'s flags (bit `i` of a
/// frame's flags is kind `i`).
pub const MARK_KINDS: [&str; 5] = [
    "unreachable",
    "failed",
    "relaxed",
    "velocity_limited",
    "orientation_yielded",
];

impl StepRow {
    fn flags(&self) -> [bool; 5] {
        [
            self.unreachable,
            self.failed,
            self.relaxed,
            self.velocity_limited,
            self.yielded,
        ]
    }
}

const POINTS: [&str; 3] = ["shoulder", "elbow", "wrist"];

/// `tracking.csv`: one row per tracked step (step, times, flags, tip errors, targets, the
/// placed human); empty fields where a step has no target or no body frame.
pub fn steps_csv(rows: &[StepRow]) -> String {
    let mut csv = String::from(
        "step,time,written_time,unreachable,failed,relaxed,velocity_limited,orientation_yielded,tip_error_left,tip_error_right",
    );
    for side in ["left", "right"] {
        let _ = write!(csv, ",target_{side}_x,target_{side}_y,target_{side}_z");
    }
    for side in ["left", "right"] {
        for p in POINTS {
            let _ = write!(csv, ",human_{side}_{p}_x,human_{side}_{p}_y,human_{side}_{p}_z");
        }
    }
    csv.push_str(",height_robot,height_human,reach_robot,reach_human");
    csv.push('\n');
    let vec = |csv: &mut String, v: Option<&Vector3>| match v {
        Some(v) => {
            let _ = write!(csv, ",{},{},{}", v.x, v.y, v.z);
        }
        None => csv.push_str(",,,"),
    };
    for (k, r) in rows.iter().enumerate() {
        let _ = write!(csv, "{k},{},{}", r.time, r.written_time);
        for f in r.flags() {
            csv.push_str(if f { ",1" } else { ",0" });
        }
        let _ = write!(csv, ",{},{}", r.tip_error.left, r.tip_error.right);
        for side in Side::BOTH {
            vec(&mut csv, r.target.as_ref().map(|t| &t[side]));
        }
        for side in Side::BOTH {
            for i in 0..3 {
                vec(&mut csv, r.human.as_ref().map(|h| &h[side][i]));
            }
        }
        match r.fidelity {
            Some(f) => {
                let _ = write!(csv, ",{},{},{},{}", f[0], f[1], f[2], f[3]);
            }
            None => csv.push_str(",,,,"),
        }
        csv.push('\n');
    }
    csv
}

/// Columns of `tracking.csv` (the last four, the fidelity figures, are absent in files of
/// older versions, which are still read).
const STEP_COLUMNS: usize = 10 + 6 + 18 + 4;
/// Columns of an older `tracking.csv`, without the fidelity figures.
const OLD_STEP_COLUMNS: usize = STEP_COLUMNS - 4;

/// Reads [`steps_csv`]'s text back.
///
/// # Errors
/// [`ReplayError::Steps`] naming the line: a wrong header or column count, a number that does
/// not parse or is not finite, times that go backwards, half a point given.
pub fn read_steps_csv(text: &str) -> Result<Vec<StepRow>, ReplayError> {
    let bad = |line: usize, message: String| ReplayError::Steps { line, message };
    let mut lines = text.lines();
    let header = lines.next().ok_or_else(|| bad(1, "empty file".into()))?;
    let columns = header.split(',').count();
    if !(columns == STEP_COLUMNS || columns == OLD_STEP_COLUMNS)
        || !header.starts_with("step,time,written_time,")
    {
        return Err(bad(1, "not the header `bimanual retarget` writes".into()));
    }
    let mut rows: Vec<StepRow> = Vec::new();
    for (i, line) in lines.enumerate() {
        let n = i + 2;
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != columns {
            return Err(bad(n, format!("{} columns, {columns} expected", f.len())));
        }
        let num = |c: usize| -> Result<Real, ReplayError> {
            f[c].trim()
                .parse::<Real>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(n, format!("column {} is `{}`, not a finite number", c + 1, f[c])))
        };
        let flag = |c: usize| match f[c].trim() {
            "0" => Ok(false),
            "1" => Ok(true),
            other => Err(bad(n, format!("column {} is `{other}`, not 0 or 1", c + 1))),
        };
        let point = |c: usize| -> Result<Option<Vector3>, ReplayError> {
            let empty = (c..c + 3).filter(|&i| f[i].trim().is_empty()).count();
            match empty {
                3 => Ok(None),
                0 => Ok(Some(Vector3::new(num(c)?, num(c + 1)?, num(c + 2)?))),
                _ => Err(bad(n, format!("columns {}–{} give half a point", c + 1, c + 3))),
            }
        };
        let (time, written_time) = (num(1)?, num(2)?);
        if let Some(prev) = rows.last() {
            if time < prev.time || written_time < prev.written_time {
                return Err(bad(n, "times go backwards".into()));
            }
        }
        let targets = [point(10)?, point(13)?];
        let target = match targets {
            [Some(l), Some(r)] => Some(PerArm { left: l, right: r }),
            [None, None] => None,
            _ => return Err(bad(n, "one target without the other".into())),
        };
        let mut human = [[None; 3]; 2];
        for (s, side) in human.iter_mut().enumerate() {
            for (p, v) in side.iter_mut().enumerate() {
                *v = point(16 + 9 * s + 3 * p)?;
            }
        }
        let human = if human.iter().flatten().all(Option::is_some) {
            let at = |s: usize| human[s].map(|p| p.unwrap_or_default());
            Some(PerArm {
                left: at(0),
                right: at(1),
            })
        } else if human.iter().flatten().all(Option::is_none) {
            None
        } else {
            return Err(bad(n, "part of the human skeleton is missing".into()));
        };
        let fidelity = if columns == STEP_COLUMNS && (34..38).all(|c| !f[c].trim().is_empty()) {
            Some([num(34)?, num(35)?, num(36)?, num(37)?])
        } else {
            None
        };
        rows.push(StepRow {
            fidelity,
            time,
            written_time,
            unreachable: flag(3)?,
            failed: flag(4)?,
            relaxed: flag(5)?,
            velocity_limited: flag(6)?,
            yielded: flag(7)?,
            tip_error: PerArm {
                left: num(8)?,
                right: num(9)?,
            },
            target,
            human,
        });
    }
    if rows.is_empty() {
        return Err(bad(2, "no steps".into()));
    }
    Ok(rows)
}

/// For each tracked step time, the first time of the written trajectory at which its path
/// parameter reaches it (linear between written samples): `path_times` is non-decreasing.
pub fn written_times(step_times: &[Real], times: &[Real], path_times: &[Real]) -> Vec<Real> {
    step_times
        .iter()
        .map(|&s| {
            let k = path_times.partition_point(|&p| p < s);
            if k == 0 {
                return times.first().copied().unwrap_or(0.0);
            }
            if k >= path_times.len() {
                return times.last().copied().unwrap_or(0.0);
            }
            let (p0, p1) = (path_times[k - 1], path_times[k]);
            let f = if p1 > p0 { (s - p0) / (p1 - p0) } else { 1.0 };
            times[k - 1] + f * (times[k] - times[k - 1])
        })
        .collect()
}

/// The orbit camera the page opens with: it looks at `target` from `distance` along the
/// direction of `azimuth` (from +x towards +y) and `elevation` (above the xy plane), z up,
/// with a vertical field of view `fov_y` (degrees) and OpenGL's clip planes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    /// The point looked at.
    pub target: [Real; 3],
    /// Distance from it (m).
    pub distance: Real,
    /// Azimuth (degrees).
    pub azimuth: Real,
    /// Elevation (degrees).
    pub elevation: Real,
    /// Vertical field of view (degrees).
    pub fov_y: Real,
    /// Near clip plane (m).
    pub near: Real,
    /// Far clip plane (m).
    pub far: Real,
}

impl Camera {
    /// The eye's position.
    pub fn eye(&self) -> Vector3 {
        let (az, el) = (self.azimuth.to_radians(), self.elevation.to_radians());
        Vector3::from(self.target)
            + self.distance * Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin())
    }

    /// Where `p` appears in a view of `width` × `height` pixels (x right, y down, from the
    /// top-left corner), and its depth along the view direction; `None` behind the eye.
    pub fn project(&self, p: &Vector3, width: Real, height: Real) -> Option<(Real, Real, Real)> {
        let eye = self.eye();
        let forward = (Vector3::from(self.target) - eye).normalize();
        let right = forward.cross(&Vector3::z()).try_normalize(1e-12)?;
        let up = right.cross(&forward);
        let d = p - eye;
        let (x, y, depth) = (d.dot(&right), d.dot(&up), d.dot(&forward));
        if depth <= self.near {
            return None;
        }
        let f = 1.0 / (0.5 * self.fov_y.to_radians()).tan();
        let aspect = width / height;
        let (nx, ny) = (f / aspect * x / depth, f * y / depth);
        Some(((nx + 1.0) * 0.5 * width, (1.0 - ny) * 0.5 * height, depth))
    }
}

/// A run of consecutive tracked steps of one kind, as the timeline marks it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Mark {
    /// One of [`MARK_KINDS`].
    pub kind: &'static str,
    /// Written time of the first and last step of the run (s).
    pub from: Real,
    /// See `from`.
    pub to: Real,
    /// The page's frame nearest to `from` (what a click jumps to).
    pub frame: usize,
    /// Steps in the run.
    pub steps: usize,
    /// The largest tip error over the run (m).
    pub worst_tip_error: Real,
}

/// What the page is built from.
#[derive(Debug, Clone, Copy)]
pub struct ReplayInput<'a> {
    /// The robot.
    pub robot: &'a DualArm,
    /// The written trajectory (its joints must be the robot's arm joints, in order).
    pub trajectory: &'a JointTrajectory,
    /// The tracked steps.
    pub steps: &'a [StepRow],
    /// The carried box's width, if one is carried.
    pub box_width: Option<Real>,
    /// The report's headline figures (the panel's).
    pub headline: &'a Headline,
    /// Obstacles to draw (a generated carry's), moving with the frames' times.
    pub scene: Option<&'a crate::scene::Scene>,
}

/// The figures of `report.json` the replay's panel shows: built from the typed report by the
/// run, and from `report.json` by `bimanual view` ([`crate::pipeline::replay_of_run`]), so
/// that both write the same page.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Headline {
    /// The robot's name.
    pub robot: String,
    /// `None` when the verdict is ok, else its first (most serious) miss's message.
    pub first_miss: Option<String>,
    /// Tracked steps.
    pub steps: usize,
    /// Steps with a tip beyond the unreachable distance.
    pub unreachable_steps: usize,
    /// Tip error RMS per arm (m).
    pub tip_error_rms: PerArm<Real>,
    /// Smallest and largest tip distance (m), when a box is carried.
    pub tip_distance: Option<(Real, Real)>,
    /// The written trajectory's duration (s) and its ratio to the demonstration's (a
    /// generated carry's: to the duration asked).
    pub duration: (Real, Real),
    /// Whether the trajectory is a generated carry's (`bimanual generate`): its duration is
    /// then compared with the one asked, not the human's.
    pub generated: bool,
    /// Peak velocity, acceleration and jerk as fractions of their limits.
    pub peaks: [Real; 3],
    /// Smallest arm–arm distance (m), when both arms have shapes.
    pub min_arm_distance: Option<Real>,
}

/// A replay, ready to be written as a page.
#[derive(Debug, Clone)]
pub struct Replay {
    /// The robot's name.
    pub robot: String,
    /// Written sample index of each frame.
    pub samples: Vec<usize>,
    /// Time of each frame (s).
    pub times: Vec<Real>,
    /// The bodies drawn.
    pub bodies: Vec<geometry::Body>,
    /// Links whose pose is given per frame, and those drawn at one pose throughout.
    moving: Vec<usize>,
    fixed: Vec<usize>,
    /// frames × moving × 7 (x, y, z, qx, qy, qz, qw).
    poses: Vec<f32>,
    fixed_poses: Vec<f32>,
    /// frames × 6: the tips (FK), the targets (NaN where none), frames × 18: the human.
    tips: Vec<f32>,
    targets: Vec<f32>,
    human: Vec<f32>,
    /// frames × 7: the box's pose; its size.
    box_poses: Vec<f32>,
    box_size: Option<[Real; 3]>,
    /// Per frame: bit i = [`MARK_KINDS`]`[i]` at the nearest step; tip errors (m).
    flags: Vec<u8>,
    tip_errors: Vec<f32>,
    /// The timeline's marks.
    pub marks: Vec<Mark>,
    /// The camera the page opens with.
    pub camera: Camera,
    /// Height of the floor grid (m).
    pub floor: Real,
    /// Headline figures (label, value).
    pub headline: Vec<(String, String)>,
    /// Why some geometry was not drawn.
    pub notes: Vec<String>,
    /// The obstacles (their shapes at t = 0 and velocities, as `scene.toml` gives them).
    obstacles: Vec<serde_json::Value>,
}

/// The trajectory's samples drawn as frames: at most `MAX_FRAME_RATE` per second and
/// `MAX_FRAMES` in all, the last sample always.
fn frame_samples(traj: &JointTrajectory) -> Vec<usize> {
    let rate = if traj.len() > 1 {
        (traj.len() - 1) as Real / (traj.times[traj.len() - 1] - traj.times[0]).max(1e-9)
    } else {
        1.0
    };
    // The rate from the time stamps is the written rate within rounding (a job's last stamp
    // 10.790000000000001 s read back by `view` as 10.79 s: 100.00000000000001 Hz against
    // 99.99999999999999, and `view` drew every third sample where the job had drawn every
    // second): the ratio is rounded up only past a relative 1e-9.
    let stride = ((rate / MAX_FRAME_RATE * (1.0 - 1e-9)).ceil() as usize)
        .max(traj.len().div_ceil(MAX_FRAMES))
        .max(1);
    let mut samples: Vec<usize> = (0..traj.len()).step_by(stride).collect();
    if samples.last() != Some(&(traj.len() - 1)) {
        samples.push(traj.len() - 1);
    }
    samples
}

/// Per frame: both tips' positions (`f32` × 6) and, with a box, its pose (held in the left
/// tip's frame as it was at the first frame).
fn tips_and_box(
    frame_poses: &[Vec<Isometry3>],
    tip_links: &PerArm<usize>,
    with_box: bool,
) -> (Vec<f32>, Vec<f32>) {
    let mut tips = Vec::with_capacity(frame_poses.len() * 6);
    let mut box_poses = Vec::new();
    let mut carried = None;
    for frame in frame_poses {
        let pose = PerArm::from_fn(|side| frame[tip_links[side]]);
        for side in Side::BOTH {
            let t = pose[side].translation.vector;
            tips.extend([t.x, t.y, t.z].map(|v| v as f32));
        }
        if with_box {
            let c = *carried.get_or_insert_with(|| {
                let x = (pose.left.translation.vector - pose.right.translation.vector)
                    .try_normalize(1e-9)
                    .unwrap_or_else(Vector3::y);
                let z = (Vector3::z() - x * x.z)
                    .try_normalize(1e-9)
                    .unwrap_or_else(Vector3::x);
                let frame = Matrix3::from_columns(&[x, z.cross(&x), z]);
                pose.left.rotation.to_rotation_matrix().matrix().transpose() * frame
            });
            let q = box_frame(&pose.left, &pose.right, &c).unwrap_or_else(UnitQuaternion::identity);
            let centre = (pose.left.translation.vector + pose.right.translation.vector) * 0.5;
            push_pose(&mut box_poses, &Isometry3::from_parts(centre.into(), q));
        }
    }
    (tips, box_poses)
}

/// The steps at each frame's time, for the page.
struct StepSeries {
    /// Both targets (`f32` × 6 per frame, NaN where none), interpolated.
    targets: Vec<f32>,
    /// The placed human's six points (`f32` × 18 per frame, NaN where none), interpolated.
    human: Vec<f32>,
    /// The nearest step's flags as bits.
    flags: Vec<u8>,
    /// The nearest step's tip errors (`f32` × 2 per frame).
    tip_errors: Vec<f32>,
}

/// [`StepSeries`] at `times` (ascending) from `steps` (by their written times).
fn step_series(steps: &[StepRow], times: &[Real]) -> StepSeries {
    let (mut targets, mut human) = (Vec::new(), Vec::new());
    let (mut flags, mut tip_errors) = (Vec::new(), Vec::new());
    for &t in times {
        let i = steps.partition_point(|s| s.written_time <= t).saturating_sub(1);
        let j = (i + 1).min(steps.len() - 1);
        let (a, b) = (&steps[i], &steps[j]);
        let f = if b.written_time > a.written_time {
            ((t - a.written_time) / (b.written_time - a.written_time)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let lerp = |x: &Vector3, y: &Vector3| x + (y - x) * f;
        match (&a.target, &b.target) {
            (Some(x), Some(y)) => {
                for side in Side::BOTH {
                    let p = lerp(&x[side], &y[side]);
                    targets.extend([p.x, p.y, p.z].map(|v| v as f32));
                }
            }
            _ => targets.extend([f32::NAN; 6]),
        }
        match (&a.human, &b.human) {
            (Some(x), Some(y)) => {
                for side in Side::BOTH {
                    for p in 0..3 {
                        let v = lerp(&x[side][p], &y[side][p]);
                        human.extend([v.x, v.y, v.z].map(|v| v as f32));
                    }
                }
            }
            _ => human.extend([f32::NAN; 18]),
        }
        let near = if f < 0.5 { a } else { b };
        flags.push(
            near.flags()
                .iter()
                .enumerate()
                .fold(0u8, |acc, (bit, &on)| acc | (u8::from(on) << bit)),
        );
        tip_errors.extend([near.tip_error.left as f32, near.tip_error.right as f32]);
    }
    StepSeries {
        targets,
        human,
        flags,
        tip_errors,
    }
}

fn push_pose(out: &mut Vec<f32>, p: &Isometry3) {
    let t = p.translation.vector;
    let q = p.rotation.coords;
    out.extend([t.x, t.y, t.z, q.x, q.y, q.z, q.w].map(|v| v as f32));
}

/// The box's frame from the two tips: x across the hands (right to left), the rest carried
/// from the left tip's rotation at the first frame.
fn box_frame(left: &Isometry3, right: &Isometry3, carried: &Matrix3) -> Option<UnitQuaternion> {
    let x = (left.translation.vector - right.translation.vector).try_normalize(1e-9)?;
    let guess = left.rotation.to_rotation_matrix().matrix() * carried.column(2);
    let z = (guess - x * guess.dot(&x)).try_normalize(1e-9)?;
    let y = z.cross(&x);
    Some(UnitQuaternion::from_matrix(&Matrix3::from_columns(&[x, y, z])))
}

impl Replay {
    /// Builds the replay: FK of every frame, the tracked steps mapped onto the frames.
    ///
    /// # Errors
    /// A trajectory whose joints are not the robot's arm joints, an empty trajectory or no
    /// steps.
    pub fn build(input: &ReplayInput<'_>) -> Result<Self, ReplayError> {
        let (robot, traj, steps) = (input.robot, input.trajectory, input.steps);
        let names: Vec<&str> = robot.joints().map(|j| j.name.as_str()).collect();
        if traj
            .joint_names
            .iter()
            .map(String::as_str)
            .ne(names.iter().copied())
        {
            return Err(ReplayError::JointsDiffer {
                trajectory: traj.joint_names.clone(),
                robot: names.iter().map(|n| n.to_string()).collect(),
            });
        }
        if traj.is_empty() || steps.is_empty() {
            return Err(ReplayError::Empty);
        }
        let m = names.len();
        let samples = frame_samples(traj);
        let model: &RobotModel = &robot.model;
        let (bodies, notes) = geometry::bodies(model, geometry::MESH_TRIANGLE_CAP);
        let notes = summarise(notes);
        let column: Vec<Option<usize>> = (0..model.joints.len())
            .map(|j| robot.joints().position(|c| c.model_index == j))
            .collect();
        let drawn: Vec<usize> = {
            let mut l: Vec<usize> = bodies.iter().map(|b| b.link).collect();
            l.sort_unstable();
            l.dedup();
            l
        };
        let frame_poses: Vec<Vec<Isometry3>> = samples
            .iter()
            .map(|&k| {
                let row = &traj.positions[k * m..(k + 1) * m];
                model.link_poses(|j| column[j].map_or_else(|| robot.held_value(j), |c| row[c]))
            })
            .collect();
        let (moving, fixed): (Vec<usize>, Vec<usize>) = drawn.iter().partition(|&&l| {
            let first = frame_poses[0][l];
            frame_poses.iter().any(|p| {
                (p[l].translation.vector - first.translation.vector).norm() > 1e-9
                    || p[l].rotation.angle_to(&first.rotation) > 1e-9
            })
        });
        let mut poses = Vec::with_capacity(samples.len() * moving.len() * 7);
        for p in &frame_poses {
            for &l in &moving {
                push_pose(&mut poses, &p[l]);
            }
        }
        let mut fixed_poses = Vec::new();
        for &l in &fixed {
            push_pose(&mut fixed_poses, &frame_poses[0][l]);
        }
        // The tips (the tip links' poses, which the arm chains track), the box between them.
        let tip_links = PerArm::try_from_fn(|side| model.link(robot.arm(side).chain.tip_link()))?;
        let (tips, box_poses) = tips_and_box(&frame_poses, &tip_links, input.box_width.is_some());
        let box_size = input.box_width.map(|w| {
            let other = (0.6 * w).clamp(0.08, 0.25);
            [w, other, other]
        });
        // The steps at each frame's time: targets and human interpolated, flags of the nearest.
        // To the µs: a trajectory read back from ROS JSON (seconds + nanoseconds) carries
        // other last digits than the one written, and `view` must give the same page.
        let times: Vec<Real> = samples
            .iter()
            .map(|&k| (traj.times[k] * 1e6).round() / 1e6)
            .collect();
        let StepSeries {
            targets,
            human,
            flags,
            tip_errors,
        } = step_series(steps, &times);
        let marks = marks(steps, &times);
        let floor = floor_height(&bodies, &frame_poses[0], &tips);
        let camera = fit_camera(&bodies, &frame_poses, &moving, &fixed, &tips, &targets);
        Ok(Self {
            robot: robot.config.name.clone(),
            samples,
            times,
            bodies,
            moving,
            fixed,
            poses,
            fixed_poses,
            tips,
            targets,
            human,
            box_poses,
            box_size,
            flags,
            tip_errors,
            marks,
            camera,
            floor,
            headline: input.headline.rows(),
            notes,
            obstacles: input
                .scene
                .map(|s| {
                    s.obstacles
                        .iter()
                        .map(|o| {
                            let mut v = serde_json::to_value(o.shape).unwrap_or_default();
                            v["velocity"] = serde_json::json!([o.velocity.x, o.velocity.y, o.velocity.z]);
                            v["name"] = serde_json::json!(o.name);
                            v
                        })
                        .collect()
                })
                .unwrap_or_default(),
        })
    }

    /// The number of frames drawn.
    pub fn frames(&self) -> usize {
        self.samples.len()
    }

    /// The page: one HTML file with the data, the renderer and the styles inside it.
    pub fn html(&self) -> String {
        let b64 = |bytes: &[u8]| base64::engine::general_purpose::STANDARD.encode(bytes);
        let f32s = |v: &[f32]| b64(&v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>());
        let u32s = |v: &[u32]| b64(&v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>());
        let index_of = |l: usize| -> (bool, usize) {
            match self.moving.binary_search(&l) {
                Ok(i) => (true, i),
                Err(_) => (false, self.fixed.binary_search(&l).unwrap_or(0)),
            }
        };
        let bodies: Vec<serde_json::Value> = self
            .bodies
            .iter()
            .map(|b| {
                let (moving, slot) = index_of(b.link);
                serde_json::json!({
                    "link": b.link,
                    "moving": moving,
                    "slot": slot,
                    "source": b.source,
                    "color": b.color,
                    "positions": f32s(&b.positions),
                    "normals": f32s(&b.normals),
                    "indices": u32s(&b.indices),
                })
            })
            .collect();
        let data = serde_json::json!({
            "robot": self.robot,
            "samples": self.samples,
            "times": self.times,
            "moving": self.moving.len(),
            "bodies": bodies,
            "poses": f32s(&self.poses),
            "fixed_poses": f32s(&self.fixed_poses),
            "tips": f32s(&self.tips),
            "targets": f32s(&self.targets),
            "human": f32s(&self.human),
            "box_poses": f32s(&self.box_poses),
            "box_size": self.box_size,
            "flags": b64(&self.flags),
            "tip_errors": f32s(&self.tip_errors),
            "mark_kinds": MARK_KINDS,
            "marks": self.marks,
            "camera": self.camera,
            "floor": self.floor,
            "headline": self.headline,
            "notes": self.notes,
            "obstacles": self.obstacles,
            "layout": { "panel": PANEL_WIDTH, "bar": BAR_HEIGHT },
            "colors": {
                "left": colors::LEFT_HAND, "right": colors::RIGHT_HAND, "box": colors::BOX,
                "human": colors::HUMAN, "target": colors::TARGET,
                "unreachable": colors::UNREACHABLE, "background": colors::BACKGROUND,
                "obstacle": colors::OBSTACLE,
            },
        });
        // `</` inside a script element would end it; `<\/` is the same JSON string.
        let json = data.to_string().replace("</", "<\\/");
        let title = html_escape(&format!("bimanual replay — {}", self.robot));
        PAGE.replace("{{TITLE}}", &title)
            .replace("{{PANEL}}", &PANEL_WIDTH.to_string())
            .replace("{{BAR}}", &BAR_HEIGHT.to_string())
            .replace("{{SCRIPT}}", SCRIPT)
            .replace("{{DATA}}", &json)
    }
}

const PAGE: &str = include_str!("page.html");
const SCRIPT: &str = include_str!("page.js");

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// The geometry notes, those about meshes not on disk in one line.
fn summarise(notes: Vec<String>) -> Vec<String> {
    let (missing, mut rest): (Vec<String>, Vec<String>) =
        notes.into_iter().partition(|n| n.ends_with("is not on disk"));
    if let Some(first) = missing.first() {
        rest.insert(
            0,
            format!(
                "{} visual meshes are not on disk (first: {first}): those links are drawn from their collision geometry, else as sticks",
                missing.len()
            ),
        );
    }
    rest
}

/// Runs of flagged steps, per kind.
fn marks(steps: &[StepRow], times: &[Real]) -> Vec<Mark> {
    let nearest = |t: Real| {
        let k = times.partition_point(|&x| x < t);
        if k == 0 {
            0
        } else if k >= times.len() || (t - times[k - 1]) <= (times[k] - t) {
            (k - 1).min(times.len() - 1)
        } else {
            k
        }
    };
    let mut out = Vec::new();
    for (bit, kind) in MARK_KINDS.iter().enumerate() {
        let mut run: Option<Mark> = None;
        for s in steps {
            let err = s.tip_error.left.max(s.tip_error.right);
            if s.flags()[bit] {
                match &mut run {
                    Some(r) => {
                        r.to = s.written_time;
                        r.steps += 1;
                        r.worst_tip_error = r.worst_tip_error.max(err);
                    }
                    None => {
                        run = Some(Mark {
                            kind,
                            from: s.written_time,
                            to: s.written_time,
                            frame: nearest(s.written_time),
                            steps: 1,
                            worst_tip_error: err,
                        });
                    }
                }
            } else if let Some(r) = run.take() {
                out.push(r);
            }
        }
        out.extend(run);
    }
    out
}

/// The floor: just below the lowest drawn vertex at the first frame (and the tips).
fn floor_height(bodies: &[geometry::Body], poses: &[Isometry3], tips: &[f32]) -> Real {
    let mut low = Real::INFINITY;
    for b in bodies {
        let p = &poses[b.link];
        for v in b.positions.chunks_exact(3) {
            let w = p * crate::Point3::new(Real::from(v[0]), Real::from(v[1]), Real::from(v[2]));
            low = low.min(w.z);
        }
    }
    for t in tips.chunks_exact(3) {
        low = low.min(Real::from(t[2]));
    }
    if low.is_finite() {
        low - 0.005
    } else {
        0.0
    }
}

/// The camera that frames the moving parts — the links the arms turn, the tips and the
/// targets over all frames, and the fixed links close to them — from the front (+x) and a
/// little to the left, 20° above.
fn fit_camera(
    bodies: &[geometry::Body],
    frame_poses: &[Vec<Isometry3>],
    moving: &[usize],
    fixed: &[usize],
    tips: &[f32],
    targets: &[f32],
) -> Camera {
    let bounds = |points: &[Vector3]| {
        points.iter().filter(|p| p.iter().all(|v| v.is_finite())).fold(
            (
                Vector3::repeat(Real::INFINITY),
                Vector3::repeat(Real::NEG_INFINITY),
            ),
            |(lo, hi), p| (lo.inf(p), hi.sup(p)),
        )
    };
    let mut points: Vec<Vector3> = frame_poses
        .iter()
        .flat_map(|poses| moving.iter().map(|&l| poses[l].translation.vector))
        .collect();
    points.extend(
        tips.chunks_exact(3)
            .chain(targets.chunks_exact(3))
            .map(|p| Vector3::new(Real::from(p[0]), Real::from(p[1]), Real::from(p[2]))),
    );
    // What of the fixed bodies is within 0.5 m of that (torso, head), not the legs, a table or
    // a mobile base farther away.
    let (lo, hi) = bounds(&points);
    let (near_lo, near_hi) = (lo - Vector3::repeat(0.5), hi + Vector3::repeat(0.5));
    let near = |p: &Vector3| (0..3).all(|a| p[a] >= near_lo[a] && p[a] <= near_hi[a]);
    for b in bodies.iter().filter(|b| fixed.binary_search(&b.link).is_ok()) {
        let pose = &frame_poses[0][b.link];
        points.extend(
            b.positions
                .chunks_exact(3)
                .map(|v| {
                    (pose * crate::Point3::new(Real::from(v[0]), Real::from(v[1]), Real::from(v[2]))).coords
                })
                .filter(near),
        );
    }
    // Centred on the moving parts; as far out as the nearby body reaches, up to half as
    // far again as the moving parts alone.
    let (centre, moving_radius) = if lo.iter().all(|v| v.is_finite()) {
        ((lo + hi) * 0.5, (hi - lo).norm() * 0.5)
    } else {
        (Vector3::zeros(), 0.5)
    };
    let reach = points
        .iter()
        .filter(|p| p.iter().all(|v| v.is_finite()))
        .map(|p| (p - centre).norm())
        .fold(0.0, Real::max);
    let radius = reach.min(1.5 * moving_radius).max(moving_radius).max(0.2);
    let fov_y: Real = 40.0;
    let distance = 1.15 * radius / (0.5 * fov_y.to_radians()).sin();
    Camera {
        target: [centre.x, centre.y, centre.z],
        distance,
        azimuth: 25.0,
        elevation: 20.0,
        fov_y,
        near: 0.01 * distance,
        far: 20.0 * distance,
    }
}

impl Headline {
    /// The panel's rows: (label, value).
    fn rows(&self) -> Vec<(String, String)> {
        let mut out = vec![
            ("robot".to_string(), self.robot.clone()),
            (
                "verdict".to_string(),
                self.first_miss
                    .as_ref()
                    .map_or_else(|| "ok".to_string(), |m| format!("missed: {m}")),
            ),
            ("tracked steps".to_string(), self.steps.to_string()),
            (
                "unreachable steps".to_string(),
                self.unreachable_steps.to_string(),
            ),
            (
                "tip error rms (mm)".to_string(),
                format!(
                    "{:.3} / {:.3}",
                    self.tip_error_rms.left * 1e3,
                    self.tip_error_rms.right * 1e3
                ),
            ),
        ];
        if let Some((a, b)) = self.tip_distance {
            out.push(("tip distance (m)".to_string(), format!("{a:.4} – {b:.4}")));
        }
        let (d, q) = self.duration;
        let reference = if self.generated {
            "the time asked"
        } else {
            "the human"
        };
        out.push((
            "duration (s)".to_string(),
            format!("{d:.2} (×{q:.2} {reference})"),
        ));
        let [v, a, j] = self.peaks;
        out.push((
            "peak v / a / j".to_string(),
            format!("{:.0} / {:.0} / {:.0} % of limits", v * 1e2, a * 1e2, j * 1e2),
        ));
        if let Some(d) = self.min_arm_distance {
            out.push(("min arm distance (m)".to_string(), format!("{d:.3}")));
        }
        out
    }
}
