//! The files of a job: the corrected skeleton, the trajectory (CSV ×3, ROS JSON), the report
//! and the plots, each written atomically.

use std::fmt::Write as _;
use std::path::Path;

use crate::arms::PerArm;
use crate::output::{plot_links, plot_paths, plot_robot, write_atomic, write_json, OutputError, RobotSeries};
use crate::replay::{written_times, Headline, Replay, ReplayError, ReplayInput, StepRow};
use crate::skeleton::ArmJoint;
use crate::Real;

use super::{HumanStage, JobResult, PipelineError};

/// What to write besides the data files.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WriteOptions {
    /// The PNG plots (`links.png`, `paths.png`, `robot.png`).
    pub plots: bool,
}

impl Default for WriteOptions {
    fn default() -> Self {
        Self { plots: true }
    }
}

fn create_dir(out: &Path) -> Result<(), PipelineError> {
    std::fs::create_dir_all(out).map_err(|source| {
        PipelineError::Write(OutputError::Io {
            path: out.to_path_buf(),
            source,
        })
    })
}

/// The corrected skeleton as CSV: `time`, then `<joint>_x,_y,_z` per arm point.
fn skeleton_csv(h: &HumanStage) -> String {
    let c = &h.corrected.corrected;
    let mut csv = String::from("time");
    for (side, point, _) in c.points() {
        let _ = write!(csv, ",{0}_x,{0}_y,{0}_z", ArmJoint::of(side, point).name());
    }
    csv.push('\n');
    let times = &c.left.shoulder.times;
    for (k, t) in times.iter().enumerate() {
        let _ = write!(csv, "{t}");
        for (_, _, tr) in c.points() {
            let p = tr.position(k);
            let _ = write!(csv, ",{},{},{}", p[0], p[1], p[2]);
        }
        csv.push('\n');
    }
    csv
}

/// Runs `write` into a hidden staging folder beside `out` and then moves what it wrote into
/// `out` — in one rename when `out` does not exist yet, file by file otherwise — so that a
/// failure (or a kill) while writing leaves nothing in `out`. On failure the staging folder is
/// removed.
/// A path that exists and is not a folder is refused before anything is written.
fn staged(out: &Path, write: impl FnOnce(&Path) -> Result<(), PipelineError>) -> Result<(), PipelineError> {
    let io = |path: &Path, source: std::io::Error| {
        PipelineError::Write(OutputError::Io {
            path: path.to_path_buf(),
            source,
        })
    };
    if out.exists() && !out.is_dir() {
        return Err(io(out, std::io::Error::other("exists and is not a folder")));
    }
    let name = out
        .file_name()
        .map_or_else(|| "out".to_string(), |n| n.to_string_lossy().into_owned());
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent).map_err(|e| io(&parent, e))?;
    remove_stale_stages(&parent, &name);
    let staging = parent.join(format!(".{name}.partial-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&staging);
    create_dir(&staging)?;
    if let Err(e) = write(&staging) {
        let _ = std::fs::remove_dir_all(&staging);
        return Err(e);
    }
    let moved = if out.exists() {
        std::fs::read_dir(&staging).and_then(|entries| {
            for entry in entries {
                let entry = entry?;
                std::fs::rename(entry.path(), out.join(entry.file_name()))?;
            }
            std::fs::remove_dir(&staging)
        })
    } else {
        std::fs::rename(&staging, out)
    };
    moved.map_err(|e| {
        let _ = std::fs::remove_dir_all(&staging);
        io(out, e)
    })
}

/// Removes the staging folders `.<name>.partial-<pid>` that runs killed while writing left
/// beside `out` (their process no longer exists). Only where `/proc` tells which processes
/// live (Linux); elsewhere they stay, hidden, until removed by hand.
fn remove_stale_stages(parent: &Path, name: &str) {
    let proc = Path::new("/proc");
    if !proc.join("self").exists() {
        return;
    }
    let prefix = format!(".{name}.partial-");
    let Ok(entries) = std::fs::read_dir(parent) else {
        return;
    };
    for entry in entries.flatten() {
        let file = entry.file_name();
        let Some(pid) = file.to_str().and_then(|f| f.strip_prefix(&prefix)) else {
            continue;
        };
        if pid.parse::<u32>().is_ok() && !proc.join(pid).exists() {
            let _ = std::fs::remove_dir_all(entry.path());
        }
    }
}

/// `report.json` of the human side alone (`bimanual correct`): the inputs section's keys at
/// the top level, and `human`.
#[derive(serde::Serialize)]
struct HumanReportFile<'a> {
    #[serde(flatten)]
    inputs: super::InputsReport,
    human: &'a crate::correction::HumanReport,
}

/// Writes the human side into `out`: `skeleton_corrected.csv`, `report.json` and, with plots,
/// `links.png` and `paths.png`; all or nothing.
///
/// # Errors
/// The folder or a file cannot be written.
pub fn write_human(out: &Path, h: &HumanStage, options: &WriteOptions) -> Result<(), PipelineError> {
    staged(out, |dir| {
        human_files(dir, h, options)?;
        let report = HumanReportFile {
            inputs: h.inputs_report(),
            human: &h.report,
        };
        Ok(write_json(&dir.join("report.json"), &report)?)
    })
}

fn human_files(out: &Path, h: &HumanStage, options: &WriteOptions) -> Result<(), PipelineError> {
    write_atomic(&out.join("skeleton_corrected.csv"), skeleton_csv(h).as_bytes())?;
    if options.plots {
        let (links, paths) = rayon::join(
            || plot_links(&h.corrected, &h.raw, &out.join("links.png")),
            || plot_paths(&h.corrected, &out.join("paths.png")),
        );
        links?;
        paths?;
    }
    Ok(())
}

/// Writes everything `bimanual retarget` writes into `out`: the human side, `trajectory.csv`,
/// `trajectory_velocities.csv`, `trajectory_accelerations.csv`, `trajectory.json` (ROS
/// `JointTrajectory` fields), the approach from the rest posture as `approach.csv` and
/// `approach.json`, `report.json` and, with plots, `robot.png`; all or nothing (a
/// failure or a kill while writing leaves nothing in `out`).
///
/// # Errors
/// The folder or a file cannot be written.
pub fn write_outputs(out: &Path, r: &JobResult, options: &WriteOptions) -> Result<(), PipelineError> {
    write_outputs_with(out, r, options, &[])
}

/// [`write_outputs`] with `extra` files (name, bytes) written in the same all-or-nothing stage
/// (`bimanual batch` puts its resume marker there, so that the marker exists only beside
/// complete outputs).
///
/// # Errors
/// The folder or a file cannot be written.
pub fn write_outputs_with(
    out: &Path,
    r: &JobResult,
    options: &WriteOptions,
    extra: &[(&str, &[u8])],
) -> Result<(), PipelineError> {
    staged(out, |dir| {
        job_files(dir, r, options)?;
        for (name, bytes) in extra {
            write_atomic(&dir.join(name), bytes)?;
        }
        Ok(())
    })
}

/// The tracked steps of a job as the replay needs them (the rows of `tracking.csv`).
pub fn replay_steps(r: &JobResult) -> Vec<StepRow> {
    // The path parameters are the demonstration's clock; the steps' own times are the
    // tracking clock's (slowed down where the robot lagged): match by the demonstration's.
    let written = written_times(&r.paths.left.shoulder.times, &r.trajectory.times, &r.path_times);
    step_rows(
        &r.tracked,
        &r.targets,
        &written,
        r.report.robot.settings.unreachable_distance,
        (&r.placed_human, &r.fidelity_steps),
    )
}

/// The placed human of one step: shoulder, elbow, wrist per arm (`None`: no body frame).
type PlacedStep = Option<PerArm<[crate::Vector3; 3]>>;

/// `tracking.csv`'s rows: each tracked step with its written time, its targets and, per step
/// where there is one, the placed human and the fidelity series (empty slices: none).
fn step_rows(
    tracked: &crate::ik::Tracked,
    targets: &[Option<PerArm<crate::ik::ArmTarget>>],
    written: &[Real],
    unreachable: Real,
    (human, fidelity): (&[PlacedStep], &[Option<[Real; 4]>]),
) -> Vec<StepRow> {
    tracked
        .steps
        .iter()
        .enumerate()
        .map(|(k, s)| StepRow {
            time: s.time,
            written_time: written[k],
            unreachable: s.tip_error.left.max(s.tip_error.right) > unreachable,
            failed: matches!(s.status, crate::ik::StepStatus::Failed(_)),
            relaxed: s.relaxed,
            velocity_limited: s.velocity_limited,
            yielded: s.yielded,
            tip_error: s.tip_error,
            target: targets
                .get(k)
                .and_then(Option::as_ref)
                .map(|t| PerArm::from_fn(|side| t[side].position)),
            human: human.get(k).copied().flatten(),
            fidelity: fidelity.get(k).copied().flatten(),
        })
        .collect()
}

/// The panel's first miss, the same from the typed report and from `report.json`: none when
/// the verdict is ok, else the worst miss's message.
fn first_miss(ok: bool, worst: Option<&str>) -> Option<String> {
    (!ok).then(|| worst.unwrap_or("missed").to_string())
}

/// The replay panel's figures of a report.
fn headline_of(r: &super::RobotReport) -> Headline {
    let t = &r.trajectory;
    Headline {
        robot: r.name.clone(),
        first_miss: first_miss(r.verdict.ok, r.verdict.misses.first().map(|m| m.message.as_str())),
        steps: r.steps,
        unreachable_steps: r.unreachable_steps,
        tip_error_rms: PerArm::from_fn(|side| r.ee_position_error[side].rms),
        tip_distance: r.ee_distance.as_ref().map(|d| (d.min, d.max)),
        duration: (t.duration, t.duration_ratio),
        // A retargeting has fidelity figures; a generated carry (no human) has none.
        generated: r.fidelity.is_none(),
        peaks: [t.peak_velocity, t.peak_acceleration, t.peak_jerk],
        min_arm_distance: r.min_arm_distance,
    }
}

/// What `view` reads of `report.json` (serde skips the rest): the robot, the box, and the
/// figures of [`headline_of`], under the names the typed report writes them with.
#[derive(Debug, serde::Deserialize)]
struct ReportDoc {
    robot: RobotDoc,
    /// A generated carry's obstacles: the scene file is read again to draw them.
    #[serde(default)]
    obstacles: Option<ObstaclesDoc>,
}

#[derive(Debug, serde::Deserialize)]
struct ObstaclesDoc {
    scene: String,
}

#[derive(Debug, serde::Deserialize)]
struct RobotDoc {
    name: String,
    config: Option<String>,
    /// Present in a retargeting's report, absent in a generated carry's.
    fidelity: Option<serde::de::IgnoredAny>,
    placement: PlacementDoc,
    verdict: VerdictDoc,
    steps: usize,
    unreachable_steps: usize,
    ee_position_error: PerArm<RmsDoc>,
    ee_distance: Option<RangeDoc>,
    trajectory: TrajectoryDoc,
    min_arm_distance: Option<Real>,
}

#[derive(Debug, serde::Deserialize)]
struct PlacementDoc {
    box_width: Option<Real>,
}

#[derive(Debug, serde::Deserialize)]
struct VerdictDoc {
    ok: bool,
    misses: Vec<MissDoc>,
}

#[derive(Debug, serde::Deserialize)]
struct MissDoc {
    message: String,
}

#[derive(Debug, serde::Deserialize)]
struct RmsDoc {
    rms: Real,
}

#[derive(Debug, serde::Deserialize)]
struct RangeDoc {
    min: Real,
    max: Real,
}

#[derive(Debug, serde::Deserialize)]
struct TrajectoryDoc {
    duration: Real,
    duration_ratio: Real,
    peak_velocity: Real,
    peak_acceleration: Real,
    peak_jerk: Real,
}

impl RobotDoc {
    fn headline(&self) -> Headline {
        let t = &self.trajectory;
        Headline {
            robot: self.name.clone(),
            first_miss: first_miss(
                self.verdict.ok,
                self.verdict.misses.first().map(|m| m.message.as_str()),
            ),
            steps: self.steps,
            unreachable_steps: self.unreachable_steps,
            tip_error_rms: PerArm::from_fn(|side| self.ee_position_error[side].rms),
            tip_distance: self.ee_distance.as_ref().map(|d| (d.min, d.max)),
            duration: (t.duration, t.duration_ratio),
            generated: self.fidelity.is_none(),
            peaks: [t.peak_velocity, t.peak_acceleration, t.peak_jerk],
            min_arm_distance: self.min_arm_distance,
        }
    }
}

/// The replay of a finished run in `dir` (what `bimanual view` writes): its `report.json`,
/// `trajectory.json` and `tracking.csv`, and the robot `report.json` names (or `robot`).
///
/// # Errors
/// A missing or malformed file (named), a robot that does not load, or a trajectory whose
/// joints are not the robot's.
pub fn replay_of_run(dir: &Path, robot: Option<&super::RobotSource>) -> Result<Replay, PipelineError> {
    let read = |name: &str| {
        let path = dir.join(name);
        std::fs::read_to_string(&path).map_err(|e| ReplayError::Read {
            path: path.clone(),
            message: format!(
                "{e} (is {} the folder of a finished `bimanual retarget`?)",
                dir.display()
            ),
        })
    };
    let malformed = |name: &str, message: String| ReplayError::Read {
        path: dir.join(name),
        message,
    };
    let report: ReportDoc = serde_json::from_str(&read("report.json")?).map_err(|e| {
        malformed(
            "report.json",
            format!("{e} (not a report of this version's `bimanual retarget`?)"),
        )
    })?;
    let source = match robot {
        Some(r) => r.clone(),
        None => {
            let named = report.robot.config.as_deref().ok_or_else(|| {
                malformed(
                    "report.json",
                    "no robot.config (written by an older version?): give the robot with --robot".into(),
                )
            })?;
            super::RobotSource::parse(dir, named).map_err(|e| malformed("report.json", e.to_string()))?
        }
    };
    let box_width = match report.robot.placement.box_width {
        None => None,
        Some(w) if w.is_finite() && w > 0.0 => Some(w),
        Some(w) => {
            return Err(malformed("report.json", format!("robot.placement.box_width is {w}")).into());
        }
    };
    let trajectory = crate::trajectory::JointTrajectory::from_ros_json(&read("trajectory.json")?)
        .map_err(|e| malformed("trajectory.json", e.to_string()))?;
    let steps = crate::replay::read_steps_csv(&read("tracking.csv")?).map_err(|e| match e {
        ReplayError::Steps { line, message } => malformed("tracking.csv", format!("line {line}: {message}")),
        other => other,
    })?;
    let robot = source.load()?;
    // A generated carry's scene (the report names its absolute path), where the file is still
    // there: the page then draws the obstacles as the run's did. A scene gone since means a
    // page without them, not an error.
    let scene = report
        .obstacles
        .as_ref()
        .and_then(|o| crate::scene::Scene::from_file(Path::new(&o.scene)).ok());
    Ok(Replay::build(&ReplayInput {
        robot: &robot,
        trajectory: &trajectory,
        steps: &steps,
        box_width,
        headline: &report.robot.headline(),
        scene: scene.as_ref(),
    })?)
}

fn job_files(out: &Path, r: &JobResult, options: &WriteOptions) -> Result<(), PipelineError> {
    let settings = &r.human.corrected.settings;
    // The human's files and the robot's are independent: written side by side.
    let (human, robot) = rayon::join(
        || human_files(out, &r.human, options),
        || {
            robot_files(
                out,
                &RobotFiles {
                    robot: &r.robot,
                    trajectory: &r.trajectory,
                    approach: &r.approach,
                    tracked: &r.tracked,
                    step_times: &r.paths.left.shoulder.times,
                    steps: &replay_steps(r),
                    robot_report: &r.report.robot,
                    box_band: settings.box_width.map(|w| (w, settings.margin)),
                    scene: None,
                },
                &r.report,
                options,
            )
        },
    );
    human.and(robot)
}

/// Writes everything `bimanual generate` writes into `out` (all or nothing): the robot's
/// files as a retargeting writes them ([`write_outputs`]) with `report.json` the generated
/// carry's, and `object.csv` (the generated object path).
///
/// # Errors
/// [`PipelineError::Write`] / [`PipelineError::Replay`].
pub fn write_generated(
    out: &Path,
    g: &super::Generated,
    options: &WriteOptions,
) -> Result<(), PipelineError> {
    write_generated_with(out, g, options, &[])
}

/// [`write_generated`] with `extra` files (name, bytes) written into the same folder, in the
/// same all-or-nothing step (`bimanual batch`'s marker).
///
/// # Errors
/// As [`write_generated`].
pub fn write_generated_with(
    out: &Path,
    g: &super::Generated,
    options: &WriteOptions,
    extra: &[(&str, &[u8])],
) -> Result<(), PipelineError> {
    let step_times = &g.path.trajectory.times;
    let written = written_times(step_times, &g.trajectory.times, &g.path_times);
    // No human: no placed skeleton, no fidelity series.
    let steps = step_rows(
        &g.tracked,
        &g.targets,
        &written,
        g.report.robot.settings.unreachable_distance,
        (&[], &[]),
    );
    let skill = &g.report.skill;
    staged(out, |dir| {
        robot_files(
            dir,
            &RobotFiles {
                robot: &g.robot,
                trajectory: &g.trajectory,
                approach: &g.approach,
                tracked: &g.tracked,
                step_times,
                steps: &steps,
                robot_report: &g.report.robot,
                box_band: skill.box_width.map(|w| (w, skill.margin)),
                scene: g.scene.as_ref(),
            },
            &g.report,
            options,
        )?;
        write_atomic(&dir.join("object.csv"), super::object_csv(g).as_bytes())?;
        for (name, bytes) in extra {
            write_atomic(&dir.join(name), bytes)?;
        }
        Ok(())
    })
}

/// The files a generated carry writes besides `report.json` ([`write_generated`]): removed
/// by [`write_refusal`] where a previous carry left them in the folder.
const CARRY_FILES: [&str; 10] = [
    "trajectory.csv",
    "trajectory_velocities.csv",
    "trajectory_accelerations.csv",
    "trajectory.json",
    "approach.csv",
    "approach.json",
    "tracking.csv",
    "object.csv",
    "replay.html",
    "robot.png",
];

/// A carry refused before tracking ([`RefusalReport`](super::RefusalReport)) into `out`:
/// `report.json` alone. A carry's files that an earlier run left there are removed first, so
/// that no trajectory lies beside a report saying nothing was tracked.
///
/// # Errors
/// The folder or the report cannot be written, or an old carry file cannot be removed.
pub fn write_refusal(out: &Path, report: &super::RefusalReport) -> Result<(), PipelineError> {
    let io = |path: &Path, source: std::io::Error| {
        PipelineError::Write(OutputError::Io {
            path: path.to_path_buf(),
            source,
        })
    };
    std::fs::create_dir_all(out).map_err(|e| io(out, e))?;
    for name in CARRY_FILES {
        let path = out.join(name);
        match std::fs::remove_file(&path) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(io(&path, e)),
            _ => {}
        }
    }
    write_json(&out.join("report.json"), report)?;
    Ok(())
}

/// What the robot's files are written from: a retargeting's and a generated carry's alike.
pub(crate) struct RobotFiles<'a> {
    pub(crate) robot: &'a crate::robot::DualArm,
    pub(crate) trajectory: &'a crate::trajectory::JointTrajectory,
    pub(crate) approach: &'a crate::trajectory::JointTrajectory,
    pub(crate) tracked: &'a crate::ik::Tracked,
    /// The tracked steps' times on the path's clock (s).
    pub(crate) step_times: &'a [Real],
    /// `tracking.csv`'s rows.
    pub(crate) steps: &'a [StepRow],
    pub(crate) robot_report: &'a super::RobotReport,
    /// The box's width and margin, where one is carried (m).
    pub(crate) box_band: Option<(Real, Real)>,
    /// Obstacles to draw.
    pub(crate) scene: Option<&'a crate::scene::Scene>,
}

/// The trajectory (CSV ×3, ROS JSON), the approach, `report` as `report.json`,
/// `tracking.csv` and, with plots, `replay.html` and `robot.png`.
pub(crate) fn robot_files(
    out: &Path,
    f: &RobotFiles<'_>,
    report: &(impl serde::Serialize + Sync),
    options: &WriteOptions,
) -> Result<(), PipelineError> {
    let traj = f.trajectory;
    // The data files, the replay page and the plot are independent: written side by side
    // (the page and the plot take most of the time).
    let (data, drawn) = rayon::join(
        || data_files(out, f, report),
        || -> Result<(), PipelineError> {
            if !options.plots {
                return Ok(());
            }
            let (page, plot) = rayon::join(
                || -> Result<(), PipelineError> {
                    let replay = Replay::build(&ReplayInput {
                        robot: f.robot,
                        trajectory: traj,
                        steps: f.steps,
                        box_width: f.box_band.map(|(w, _)| w),
                        headline: &headline_of(f.robot_report),
                        scene: f.scene,
                    })?;
                    write_atomic(&out.join("replay.html"), replay.html().as_bytes())?;
                    Ok(())
                },
                || robot_plot(out, f),
            );
            page.and(plot)
        },
    );
    data.and(drawn)
}

/// [`robot_files`]' data: the trajectory and approach files, `report.json`, `tracking.csv`.
fn data_files(
    out: &Path,
    f: &RobotFiles<'_>,
    report: &(impl serde::Serialize + Sync),
) -> Result<(), PipelineError> {
    let traj = f.trajectory;
    write_atomic(&out.join("trajectory.csv"), traj.positions_csv().as_bytes())?;
    write_atomic(
        &out.join("trajectory_velocities.csv"),
        traj.velocities_csv().as_bytes(),
    )?;
    write_atomic(
        &out.join("trajectory_accelerations.csv"),
        traj.accelerations_csv().as_bytes(),
    )?;
    write_json(&out.join("trajectory.json"), &traj.to_ros_json())?;
    write_atomic(&out.join("approach.csv"), f.approach.positions_csv().as_bytes())?;
    write_json(&out.join("approach.json"), &f.approach.to_ros_json())?;
    write_json(&out.join("report.json"), report)?;
    write_atomic(
        &out.join("tracking.csv"),
        crate::replay::steps_csv(f.steps).as_bytes(),
    )?;
    Ok(())
}

/// [`robot_files`]' plot: `robot.png`.
fn robot_plot(out: &Path, f: &RobotFiles<'_>) -> Result<(), PipelineError> {
    let traj = f.trajectory;
    let limits: Vec<(Option<Real>, Option<Real>)> = f
        .robot
        .joints()
        .map(|j| (j.limits.lower, j.limits.upper))
        .collect();
    let errors = PerArm::from_fn(|side| f.tracked.tip_errors(side));
    let dist = f.tracked.tip_distances();
    plot_robot(
        &RobotSeries {
            times: &traj.times,
            step_times: f.step_times,
            names: &traj.joint_names,
            positions: &traj.positions,
            limits: &limits,
            tip_errors: PerArm::new(&errors.left, &errors.right),
            tip_distance: &dist,
            box_band: f.box_band,
        },
        &out.join("robot.png"),
    )?;
    Ok(())
}
