//! `bimanual generate`: a learned skill carried by the robot to a new start, goal and duration
//! ([`bimanual::pipeline::generate_with`]).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use bimanual::pipeline::{
    generate_with, write_generated, GenerateJob, ObjectPose, RobotSource, WriteOptions,
};
use bimanual::skill::Skill;

use super::common::{print_robot, progress_printer, verdict_status};
use super::track_args::TrackArgs;
use super::CliError;

#[derive(Debug, clap::Args)]
pub(crate) struct GenerateArgs {
    /// A task file (TOML) giving any of `skill`, `robot`, `obstacles` (paths relative to it),
    /// `start`, `goal` (`[x, y, z]` or `[x, y, z, yaw]`), `duration`, `rate` and `object_size`
    /// (`[d, h]`); the options below override it.
    #[arg(long)]
    task: Option<PathBuf>,
    /// The skill file (`bimanual learn`); required here or in the task file.
    #[arg(long)]
    skill: Option<PathBuf>,
    /// The robot's arm configuration (default: the bundled anthropomorphic dual arm).
    #[arg(long)]
    robot: Option<PathBuf>,
    /// The object's centre at the start in the robot's root frame, and its heading about +z
    /// (m, rad; 0: the right-to-left hand axis along +y). Default: the demonstrated start
    /// placed at the robot's shoulders, scaled by its arm length over the human's.
    #[arg(long, value_name = "X,Y,Z[,YAW]", allow_hyphen_values = true)]
    start: Option<ObjectPose>,
    /// The object's goal, as `--start`.
    #[arg(long, value_name = "X,Y,Z[,YAW]", allow_hyphen_values = true)]
    goal: Option<ObjectPose>,
    /// The carry's duration (s). Default: the demonstrations'.
    #[arg(long)]
    duration: Option<f64>,
    /// Obstacles to carry around (`scene.toml`: spheres, boxes, capsules, optionally moving,
    /// and the margin kept from them).
    #[arg(long, value_name = "SCENE.toml")]
    obstacles: Option<PathBuf>,
    /// The carried object's depth and height across the hands' axis (m), for the clearance
    /// from obstacles. Default: 0.2,0.2.
    #[arg(long, value_name = "D,H", value_parser = parse_object_size)]
    object_size: Option<[f64; 2]>,
    /// Only check whether the start and goal are reachable with the grip held (multi-start IK
    /// at both ends, after the reach pre-check and the detours): print the answer, write
    /// nothing; exit 0 when both are, 3 when not.
    #[arg(long)]
    check_only: bool,
    #[command(flatten)]
    track: TrackArgs,
    /// Output folder.
    #[arg(long, default_value = "out")]
    out: PathBuf,
}

/// `--task`: the same fields as the options.
#[derive(Debug, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct TaskFile {
    skill: Option<PathBuf>,
    robot: Option<PathBuf>,
    start: Option<Vec<f64>>,
    goal: Option<Vec<f64>>,
    duration: Option<f64>,
    rate: Option<f64>,
    obstacles: Option<PathBuf>,
    object_size: Option<[f64; 2]>,
}

/// `D,H`: two positive sizes within 10 m.
fn parse_object_size(s: &str) -> Result<[f64; 2], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| {
            x.trim()
                .parse::<f64>()
                .map_err(|_| format!("{s:?} is not D,H (metres)"))
        })
        .collect::<Result<_, _>>()?;
    check_object_size(&v).ok_or_else(|| format!("{s:?} is not D,H: two positive sizes, at most 10 m"))
}

fn check_object_size(v: &[f64]) -> Option<[f64; 2]> {
    (v.len() == 2 && v.iter().all(|x| *x > 0.0 && *x <= 10.0)).then(|| [v[0], v[1]])
}

/// A task file's pose (`[x, y, z]` or `[x, y, z, yaw]`), read as `--start` reads its text.
fn pose_of(path: &Path, key: &str, v: &[f64]) -> Result<ObjectPose, CliError> {
    let text: Vec<String> = v.iter().map(f64::to_string).collect();
    text.join(",")
        .parse()
        .map_err(|e: bimanual::pipeline::ObjectPoseError| CliError::Input {
            path: path.to_path_buf(),
            message: format!("{key}: {e}"),
        })
}

/// The task file of `--task` (empty without one) and the folder its paths are relative to.
fn read_task(task: Option<&Path>) -> Result<(TaskFile, PathBuf), CliError> {
    let Some(path) = task else {
        return Ok((TaskFile::default(), PathBuf::new()));
    };
    let text = std::fs::read_to_string(path).map_err(|source| CliError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let task: TaskFile = toml::from_str(&text).map_err(|e| CliError::Input {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    Ok((task, path.parent().map(Path::to_path_buf).unwrap_or_default()))
}

/// The job of the options over the task file's fields.
fn job(a: &GenerateArgs) -> Result<GenerateJob, CliError> {
    let (task, base) = read_task(a.task.as_deref())?;
    let task_path = a.task.clone().unwrap_or_default();
    let skill_path = a
        .skill
        .clone()
        .or_else(|| task.skill.as_ref().map(|p| base.join(p)))
        .ok_or_else(|| CliError::Usage("give the skill file: --skill FILE (or `skill` in --task)".into()))?;
    let text = std::fs::read_to_string(&skill_path).map_err(|source| CliError::Read {
        path: skill_path.clone(),
        source,
    })?;
    let skill = Skill::from_json(&text).map_err(|e| CliError::Input {
        path: skill_path.clone(),
        message: e.to_string(),
    })?;
    let robot = a
        .robot
        .clone()
        .or_else(|| task.robot.as_ref().map(|p| base.join(p)));
    let pose = |given: Option<ObjectPose>, key: &str, v: &Option<Vec<f64>>| match (given, v) {
        (Some(p), _) => Ok(Some(p)),
        (None, Some(v)) => pose_of(&task_path, key, v).map(Some),
        (None, None) => Ok(None),
    };
    let mut timing = a.track.timing();
    timing.rate = timing.rate.or(task.rate);
    let scene_path = a
        .obstacles
        .clone()
        .or_else(|| task.obstacles.as_ref().map(|p| base.join(p)));
    let scene = scene_path
        .map(|p| {
            bimanual::scene::Scene::from_file(&p).map_err(|e| CliError::Input {
                path: p.clone(),
                message: e.message,
            })
        })
        .transpose()?;
    let object_size = match (a.object_size, task.object_size) {
        (Some(s), _) => s,
        (None, Some(s)) => check_object_size(&s).ok_or_else(|| CliError::Input {
            path: task_path.clone(),
            message: "object_size: two positive sizes (depth, height), at most 10 m".into(),
        })?,
        (None, None) => bimanual::scene::DEFAULT_OBJECT_SIZE,
    };
    Ok(GenerateJob {
        skill,
        skill_file: skill_path.display().to_string(),
        robot: robot.map_or_else(RobotSource::default, RobotSource::File),
        start: pose(a.start, "start", &task.start)?,
        goal: pose(a.goal, "goal", &task.goal)?,
        duration: a.duration.or(task.duration),
        ik: a.track.ik(),
        timing,
        scene,
        object_size,
    })
}

pub(crate) fn run(a: GenerateArgs) -> Result<ExitCode, CliError> {
    let job = job(&a)?;
    if a.check_only {
        let c = match bimanual::pipeline::check_feasibility(&job) {
            Err(e) if e.is_miss() => {
                eprintln!("NOT reachable: {e}");
                return Ok(ExitCode::from(3));
            }
            other => other?,
        };
        let f = &c.feasibility;
        for (name, pose, end) in [("start", &c.start, &f.start), ("goal", &c.goal, &f.goal)] {
            println!(
                "{name} [{:.3}, {:.3}, {:.3}] m, {:.3} rad: {} (tips {:.4} / {:.4} m off{}{})",
                pose.centre[0],
                pose.centre[1],
                pose.centre[2],
                pose.yaw,
                if end.reachable {
                    "reachable with the grip held"
                } else {
                    "NOT reachable"
                },
                end.tip_error.left,
                end.tip_error.right,
                end.box_width_error
                    .map_or(String::new(), |e| format!(", hands {e:.4} m off the box width")),
                end.obstacle_clearance.map_or(String::new(), |d| format!(
                    ", {:.1} mm from the nearest obstacle",
                    d * 1e3
                )),
            );
        }
        println!("checked in {:.3} s", f.seconds);
        return Ok(ExitCode::from(if f.start.reachable && f.goal.reachable {
            0
        } else {
            3
        }));
    }
    let g = match generate_with(&job, &mut progress_printer()) {
        Ok(g) => g,
        Err(e) => return refused(&a.out, e),
    };
    write_generated(&a.out, &g, &WriteOptions::default())?;
    let r = &g.report;
    let (s, e) = (&r.request.start, &r.request.goal);
    println!(
        "carry of {:.2} s: the object from [{:.3}, {:.3}, {:.3}] m, heading {:.3} rad{}, to [{:.3}, {:.3}, {:.3}] m, {:.3} rad{}",
        r.request.duration,
        s.centre[0],
        s.centre[1],
        s.centre[2],
        s.yaw,
        if r.request.start_default { " (demonstrated)" } else { "" },
        e.centre[0],
        e.centre[1],
        e.centre[2],
        e.yaw,
        if r.request.goal_default { " (demonstrated)" } else { "" },
    );
    print_robot(&r.robot, &g.tracked);
    let o = &r.object;
    println!(
        "object as carried: centre within {:.4} m of the path (mean {:.4}), heading within {:.4} rad, {:.4} m from the goal at the end",
        o.centre_error_max, o.centre_error_mean, o.heading_error_max, o.goal_error
    );
    if let Some(ob) = &r.obstacles {
        for c in &ob.clearances {
            let mm = |v: Option<f64>| v.map_or("-".to_string(), |d| format!("{:.1} mm", d * 1e3));
            println!(
                "obstacle `{}` ({}{}): links {}{}, object {} (margin {:.1} mm)",
                c.name,
                c.kind,
                if c.velocity != [0.0; 3] { ", moving" } else { "" },
                mm(c.links),
                c.link.as_deref().map_or(String::new(), |l| format!(" ({l})")),
                mm(c.object),
                ob.margin * 1e3
            );
        }
    }
    println!(
        "wrote {}/trajectory.csv, trajectory.json, object.csv, report.json, ...",
        a.out.display()
    );
    Ok(verdict_status(&r.robot))
}

/// A carry refused before tracking (a hand beyond its arm's reach) is a miss: `report.json`
/// in `out` says what failed ([`RefusalReport`](bimanual::pipeline::RefusalReport)), nothing
/// else is written, exit 3. Any other error is returned as it is.
fn refused(out: &Path, e: bimanual::pipeline::PipelineError) -> Result<ExitCode, CliError> {
    let Some(report) = bimanual::pipeline::RefusalReport::of(&e) else {
        return Err(e.into());
    };
    bimanual::pipeline::write_refusal(out, &report)?;
    let m = &report.robot.verdict.misses[0];
    eprintln!(
        "missed tolerance: {}
  hint: {}",
        m.message, m.hint
    );
    println!("wrote {}/report.json (nothing was tracked)", out.display());
    Ok(ExitCode::from(3))
}
