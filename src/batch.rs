//! Many jobs at once: a manifest (CSV or JSON Lines, one job per row) or a cross product of
//! recordings and robots, run in parallel on all cores (rayon), split into shards for a
//! cluster scheduler's array job, resumable, with one summary row per job.
//!
//! Every job writes its own folder, named from its inputs (`<first recording>-<robot>-<hash>`),
//! all or nothing, with `batch.json` (its summary row and the hash of its inputs and settings)
//! inside: a rerun skips a job whose folder holds a `batch.json` of the same hash. A job that
//! fails (a missing or malformed recording, a bad robot) fails alone, with its message in the
//! summary; it writes no folder and is tried again by a rerun.
//!
//! Shards: job `i` (manifest order, from 0) belongs to shard `i mod N`. Each shard writes
//! `summary.shard-K-of-N.jsonl` (and `.csv`); [`merge`] joins them into `summary.jsonl` /
//! `summary.csv` in manifest order. Unsharded runs write `summary.*` directly.

use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::numeric::Fnv;
use crate::pipeline::{
    generate, run, write_generated_with, write_outputs_with, BoxWidth, GenerateJob, Job, LinkLengths,
    ObjectPose, Orientation, RobotSource, WriteOptions,
};
use crate::robot::RobotConfig;
use crate::settings::InvalidSetting;
use crate::Real;

/// Why a batch could not start (a job's own failure is in its summary row instead).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BatchError {
    /// The manifest cannot be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A manifest row that is not a job.
    #[error("{path}: row {row}: {message}")]
    Row {
        /// The manifest.
        path: PathBuf,
        /// Row (1-based, the header not counted).
        row: usize,
        /// What is wrong.
        message: String,
    },
    /// Two rows that are the same job.
    #[error("rows {first} and {second} are the same job ({name}): give one a `name`")]
    Duplicate {
        /// The first of the two rows (1-based).
        first: usize,
        /// The second row.
        second: usize,
        /// Their folder.
        name: String,
    },
    /// A shard that is not `K/N` with `K < N`.
    #[error("shard {0}: expected K/N with 0 ≤ K < N")]
    Shard(String),
    /// The summary or a marker cannot be written, or shard summaries cannot be merged.
    #[error("{0}")]
    Output(String),
    /// The thread pool cannot be built.
    #[error("thread pool: {0}")]
    Pool(String),
}

/// One row of a manifest (CSV columns or JSON Lines keys; all optional but `demos` or
/// `skill`: a row with `demos` is a retargeting, a row with `skill` a generated carry).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManifestRow {
    /// Recording files or glob patterns, separated by `;` (in JSON also an array); relative to
    /// the manifest's folder. All files of a row form one job (learned together).
    #[serde(default)]
    pub demos: Demos,
    /// A skill file (`bimanual learn`), relative to the manifest: the row is a generated
    /// carry (`bimanual generate`) instead of a retargeting.
    #[serde(default)]
    pub skill: Option<String>,
    /// The object's start, `X,Y,Z[,YAW]` (robot root frame, m, rad), for a `skill` row.
    #[serde(default)]
    pub start: Option<String>,
    /// Its goal, as `start`.
    #[serde(default)]
    pub goal: Option<String>,
    /// The carry's duration (s), for a `skill` row.
    #[serde(default)]
    pub duration: Option<Real>,
    /// A scene file of obstacles (`scene.toml`, relative to the manifest), for a `skill` row.
    #[serde(default)]
    pub obstacles: Option<String>,
    /// Robot TOML (relative to the manifest), or `bundled:dual_panda` / `bundled:dual_anthro`;
    /// empty: the bundled anthropomorphic pair.
    #[serde(default)]
    pub robot: Option<String>,
    /// Object width (m) or `none`.
    #[serde(default)]
    pub box_width: Option<String>,
    /// `auto`, or `UPPER/FOREARM` in metres (`UPPER,FOREARM` too, quoted in a CSV).
    #[serde(default)]
    pub links: Option<String>,
    /// `auto`, `facing` or `free`.
    #[serde(default)]
    pub orientation: Option<String>,
    /// Rate of the written trajectory (Hz).
    #[serde(default)]
    pub rate: Option<Real>,
    /// The job's folder name instead of the derived one.
    #[serde(default)]
    pub name: Option<String>,
}

/// `demos` of a row: one string (`;`-separated) or a list.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Demos {
    /// `a.csv;b/*.skeleton`.
    Text(String),
    /// `["a.csv", "b/*.skeleton"]`.
    List(Vec<String>),
}

impl Default for Demos {
    fn default() -> Self {
        Self::List(Vec::new())
    }
}

impl Demos {
    fn items(&self) -> Vec<String> {
        match self {
            Demos::Text(t) => t
                .split(';')
                .map(str::trim)
                .filter(|s| !s.is_empty())
                .map(String::from)
                .collect(),
            Demos::List(l) => l.clone(),
        }
    }
}

/// One job of a batch.
#[derive(Debug, Clone)]
pub struct BatchJob {
    /// Position in the manifest (from 0): its shard is `index mod N`.
    pub index: usize,
    /// Its folder under the batch's output.
    pub name: String,
    /// The recordings or patterns as given (for the summary).
    pub demos: String,
    /// The robot as given.
    pub robot: String,
    /// The job, or why the row cannot run (a pattern that matches nothing, a skill file that
    /// cannot be read).
    pub job: Result<Work, String>,
}

/// What a batch job runs.
#[derive(Debug, Clone)]
pub enum Work {
    /// A retargeting of recordings.
    Retarget(Box<Job>),
    /// A generated carry of a skill.
    Generate(Box<GenerateJob>),
}

fn resolve(base: &Path, p: &str) -> PathBuf {
    let path = PathBuf::from(p);
    if path.is_absolute() {
        path
    } else {
        base.join(path)
    }
}

/// The files of a row's `demos` items: patterns expanded (sorted), plain paths as given.
fn expand(base: &Path, items: &[String]) -> Result<Vec<PathBuf>, String> {
    let mut files = Vec::new();
    for item in items {
        let path = resolve(base, item);
        if item.contains(['*', '?', '[']) {
            let pattern = path.to_string_lossy().into_owned();
            let mut matched: Vec<PathBuf> = glob::glob(&pattern)
                .map_err(|e| format!("pattern {item}: {e}"))?
                .filter_map(Result::ok)
                .filter(|p| p.is_file())
                .collect();
            if matched.is_empty() {
                return Err(format!("no file matches {item}"));
            }
            matched.sort();
            files.extend(matched);
        } else {
            files.push(path);
        }
    }
    if files.is_empty() {
        return Err("no recording given".into());
    }
    Ok(files)
}

fn robot_source(base: &Path, robot: Option<&str>) -> Result<RobotSource, String> {
    match robot.map(str::trim).filter(|s| !s.is_empty()) {
        None => Ok(RobotSource::default()),
        Some(r) if r.starts_with("bundled:") => RobotSource::parse(base, r).map_err(|e| e.to_string()),
        Some(r) => Ok(RobotSource::File(resolve(base, r))),
    }
}

/// A short, file-name-safe form of `s`.
fn slug(s: &str) -> String {
    let t: String = s
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .take(40)
        .collect();
    if t.is_empty() {
        "job".into()
    } else {
        t
    }
}

impl ManifestRow {
    /// The job of this row; `base` is the manifest's folder. Settings that cannot be read
    /// are errors of the manifest (the batch does not start); recordings that do not exist
    /// fail the job alone.
    fn job(&self, index: usize, base: &Path) -> Result<BatchJob, String> {
        let items = self.demos.items();
        let skill = self.skill.as_deref().map(str::trim).filter(|s| !s.is_empty());
        match (items.is_empty(), skill) {
            (true, None) => {
                return Err("a row needs `demos` (a retargeting) or `skill` (a generated carry)".into())
            }
            (false, Some(_)) => return Err("a row has `demos` or `skill`, not both".into()),
            (true, Some(skill)) => return self.generate_job(index, base, skill),
            (false, None) => {}
        }
        let robot = robot_source(base, self.robot.as_deref())?;
        let mut job = Job {
            robot: robot.clone(),
            ..Job::default()
        };
        if let Some(b) = self.box_width.as_deref().map(str::trim).filter(|s| !s.is_empty()) {
            // Named as the manifest's column names it.
            job.human.box_width = b
                .parse::<BoxWidth>()
                .map_err(|e| {
                    InvalidSetting {
                        name: "box_width".into(),
                        ..e
                    }
                    .to_string()
                })?
                .0;
        }
        if let Some(l) = self.links.as_deref().map(str::trim).filter(|s| !s.is_empty()) {
            job.human.links = l.parse::<LinkLengths>().map_err(|e| e.to_string())?;
        }
        if let Some(o) = self
            .orientation
            .as_deref()
            .map(str::trim)
            .filter(|s| !s.is_empty())
        {
            job.ik.orientation = o.parse::<Orientation>().map_err(|e| e.to_string())?;
        }
        job.timing.rate = self.rate;
        job.validate().map_err(|e| e.to_string())?;
        let robot_name = robot_name(&robot);
        let first = items
            .first()
            .map(|i| {
                Path::new(i)
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default()
            })
            .unwrap_or_default();
        let described =
            serde_json::to_string(&(&items, self.robot.as_deref(), &job.human, &job.ik, &job.timing))
                .unwrap_or_default();
        let hash = Fnv::new().bytes(described.as_bytes()).0;
        let name = match &self.name {
            Some(n) => slug(n),
            None => format!("{}-{}-{:08x}", slug(&first), slug(&robot_name), hash >> 32),
        };
        let files = expand(base, &items);
        Ok(BatchJob {
            index,
            name,
            demos: items.join(";"),
            robot: self.robot.clone().unwrap_or_default(),
            job: files.map(|demos| Work::Retarget(Box::new(Job { demos, ..job }))),
        })
    }

    /// The job of a `skill` row: its poses and duration read (errors of the manifest), the
    /// skill file read when the job is made (a file that cannot be read fails the job alone).
    fn generate_job(&self, index: usize, base: &Path, skill: &str) -> Result<BatchJob, String> {
        let robot = robot_source(base, self.robot.as_deref())?;
        let pose = |key: &str, v: &Option<String>| -> Result<Option<ObjectPose>, String> {
            v.as_deref()
                .map(str::trim)
                .filter(|s| !s.is_empty())
                .map(|s| s.parse::<ObjectPose>().map_err(|e| format!("{key}: {e}")))
                .transpose()
        };
        let (start, goal) = (pose("start", &self.start)?, pose("goal", &self.goal)?);
        for (key, given) in [("box_width", &self.box_width), ("links", &self.links)] {
            if given.as_deref().is_some_and(|s| !s.trim().is_empty()) {
                return Err(format!(
                    "`{key}` is the skill's own (learned with it): not a column of a `skill` row"
                ));
            }
        }
        let mut ik = crate::pipeline::IkSettings::default();
        if let Some(o) = self
            .orientation
            .as_deref()
            .map(str::trim)
            .filter(|s| !s.is_empty())
        {
            ik.orientation = o.parse::<Orientation>().map_err(|e| e.to_string())?;
        }
        let timing = crate::pipeline::TimingSettings {
            rate: self.rate,
            ..Default::default()
        };
        if let Some(d) = self.duration {
            crate::settings::positive("duration", d).map_err(|e| e.to_string())?;
        }
        let path = resolve(base, skill);
        let scene_file = self.obstacles.as_deref().map(str::trim).filter(|s| !s.is_empty());
        let described = serde_json::to_string(&(
            skill,
            self.robot.as_deref(),
            &start,
            &goal,
            self.duration,
            &ik,
            &timing,
            scene_file,
        ))
        .unwrap_or_default();
        let hash = Fnv::new().bytes(described.as_bytes()).0;
        let stem = Path::new(skill)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let robot_name = robot_name(&robot);
        let name = match &self.name {
            Some(n) => slug(n),
            None => format!("{}-{}-{:08x}", slug(&stem), slug(&robot_name), hash >> 32),
        };
        let job = std::fs::read_to_string(&path)
            .map_err(|e| format!("{}: {e}", path.display()))
            .and_then(|text| {
                crate::skill::Skill::from_json(&text).map_err(|e| format!("{}: {e}", path.display()))
            })
            .and_then(|skill| {
                let scene = scene_file
                    .map(|f| crate::scene::Scene::from_file(&resolve(base, f)).map_err(|e| e.to_string()))
                    .transpose()?;
                Ok(Work::Generate(Box::new(GenerateJob {
                    skill,
                    skill_file: path.display().to_string(),
                    robot,
                    start,
                    goal,
                    duration: self.duration,
                    ik,
                    timing,
                    scene,
                    object_size: crate::scene::DEFAULT_OBJECT_SIZE,
                })))
            });
        Ok(BatchJob {
            index,
            name,
            demos: skill.to_string(),
            robot: self.robot.clone().unwrap_or_default(),
            job,
        })
    }
}

/// A robot's short name for folder names: the bundled one's, or the TOML's file stem.
fn robot_name(robot: &RobotSource) -> String {
    match robot {
        RobotSource::Bundled(b) => serde_json::to_value(b)
            .ok()
            .and_then(|v| v.as_str().map(String::from))
            .unwrap_or_default(),
        RobotSource::File(p) => p
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
    }
}

/// Reads a manifest: JSON Lines when its first non-blank character is `{`, else CSV with a
/// header row naming the columns of [`ManifestRow`].
///
/// # Errors
/// The file cannot be read, a row cannot be parsed or has bad settings, two rows are the
/// same job.
pub fn read_manifest(path: &Path) -> Result<Vec<BatchJob>, BatchError> {
    let text = std::fs::read_to_string(path).map_err(|source| BatchError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let base = path.parent().unwrap_or(Path::new("."));
    let row_error = |row: usize, message: String| BatchError::Row {
        path: path.to_path_buf(),
        row,
        message,
    };
    let rows: Vec<ManifestRow> = if text.trim_start().starts_with('{') {
        text.lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty())
            .map(|(i, l)| serde_json::from_str(l).map_err(|e| row_error(i + 1, e.to_string())))
            .collect::<Result<_, _>>()?
    } else {
        let mut reader = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        reader
            .deserialize::<ManifestRow>()
            .enumerate()
            .map(|(i, r)| r.map_err(|e| row_error(i + 1, e.to_string())))
            .collect::<Result<_, _>>()?
    };
    let jobs = rows
        .iter()
        .enumerate()
        .map(|(i, r)| r.job(i, base).map_err(|m| row_error(i + 1, m)))
        .collect::<Result<Vec<_>, _>>()?;
    unique(jobs)
}

/// Every file matched by `patterns` × every robot of `robots` (TOML paths or `bundled:NAME`),
/// one job per recording and robot, with `base` a row's settings (box width, links, ...).
///
/// # Errors
/// A pattern that matches nothing, a bad robot name, two identical jobs.
pub fn cross_product(
    patterns: &[String],
    robots: &[String],
    base: &ManifestRow,
) -> Result<Vec<BatchJob>, BatchError> {
    let here = Path::new("");
    let mut files = Vec::new();
    for p in patterns {
        files.extend(expand(here, std::slice::from_ref(p)).map_err(BatchError::Output)?);
    }
    let robots: Vec<Option<String>> = if robots.is_empty() {
        vec![None]
    } else {
        robots.iter().cloned().map(Some).collect()
    };
    let mut jobs = Vec::new();
    for f in &files {
        for r in &robots {
            let row = ManifestRow {
                demos: Demos::List(vec![f.to_string_lossy().into_owned()]),
                robot: r.clone(),
                name: None,
                ..base.clone()
            };
            let index = jobs.len();
            jobs.push(row.job(index, here).map_err(BatchError::Output)?);
        }
    }
    unique(jobs)
}

fn unique(jobs: Vec<BatchJob>) -> Result<Vec<BatchJob>, BatchError> {
    let mut seen = std::collections::HashMap::new();
    for j in &jobs {
        if let Some(first) = seen.insert(j.name.clone(), j.index) {
            return Err(BatchError::Duplicate {
                first: first + 1,
                second: j.index + 1,
                name: j.name.clone(),
            });
        }
    }
    Ok(jobs)
}

/// Which part of the jobs this run takes: job `i` when `i mod count == index`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Shard {
    /// K, from 0.
    pub index: usize,
    /// The number of shards.
    pub count: usize,
}

impl Shard {
    /// The whole batch.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `K/N`.
    ///
    /// # Errors
    /// Not `K/N` with `K < N`.
    pub fn parse(s: &str) -> Result<Self, BatchError> {
        let bad = || BatchError::Shard(s.to_owned());
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count) = (
            k.trim().parse::<usize>().map_err(|_| bad())?,
            n.trim().parse::<usize>().map_err(|_| bad())?,
        );
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }

    /// From a cluster scheduler's environment: Slurm's `SLURM_ARRAY_TASK_ID` (less
    /// `SLURM_ARRAY_TASK_MIN`) of `SLURM_ARRAY_TASK_COUNT`, or Kubernetes' `JOB_COMPLETION_INDEX`
    /// of `count` (from a flag: an Indexed Job does not tell its completions to the pod).
    /// `None` outside an array job.
    ///
    /// # Errors
    /// Variables that are not numbers, or an index past the count.
    pub fn from_env(
        get: impl Fn(&str) -> Option<String>,
        count: Option<usize>,
    ) -> Result<Option<Self>, BatchError> {
        let num = |name: &str| -> Result<Option<usize>, BatchError> {
            get(name)
                .map(|v| {
                    v.trim()
                        .parse::<usize>()
                        .map_err(|_| BatchError::Shard(format!("{name}={v}")))
                })
                .transpose()
        };
        if let Some(id) = num("SLURM_ARRAY_TASK_ID")? {
            let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            let n = match count {
                Some(n) => n,
                None => num("SLURM_ARRAY_TASK_COUNT")?.ok_or_else(|| {
                    BatchError::Shard("SLURM_ARRAY_TASK_ID without SLURM_ARRAY_TASK_COUNT".into())
                })?,
            };
            let k = id
                .checked_sub(min)
                .ok_or_else(|| BatchError::Shard(format!("task {id} below its minimum {min}")))?;
            return Self::parse(&format!("{k}/{n}")).map(Some);
        }
        if let Some(k) = num("JOB_COMPLETION_INDEX")? {
            let n = count.ok_or_else(|| {
                BatchError::Shard("JOB_COMPLETION_INDEX needs the number of completions (--shards N)".into())
            })?;
            return Self::parse(&format!("{k}/{n}")).map(Some);
        }
        Ok(None)
    }

    /// Whether job `index` is in this shard.
    pub fn takes(&self, index: usize) -> bool {
        index % self.count == self.index
    }

    fn suffix(&self) -> String {
        if self.count == 1 {
            String::new()
        } else {
            format!(".shard-{}-of-{}", self.index, self.count)
        }
    }
}

/// How a job ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Written, within its tolerances.
    Ok,
    /// Missing a tolerance (as `retarget`'s exit 3): written, or not for a carry refused
    /// before tracking (a hand beyond its arm's reach).
    Missed,
    /// Not written: bad input or an internal failure.
    Failed,
}

/// One row of the summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SummaryRow {
    /// Position in the manifest.
    pub index: usize,
    /// The job's folder under the batch's output.
    pub name: String,
    /// Recordings as given.
    pub demos: String,
    /// Robot as given.
    pub robot: String,
    /// How it ended.
    pub status: Status,
    /// The exit status `retarget` would give: 0, 3, or 2 (bad input) / 1 (internal).
    pub exit: u8,
    /// The verdict's worst miss, or the failure.
    pub message: String,
    /// Tracked steps.
    pub steps: Option<usize>,
    /// Steps with a tip out of reach.
    pub unreachable_steps: Option<usize>,
    /// Tip error RMS, left arm (m).
    pub tip_rms_left: Option<Real>,
    /// Tip error RMS, right arm (m).
    pub tip_rms_right: Option<Real>,
    /// Smallest tip distance with a box (m).
    pub box_min: Option<Real>,
    /// Largest tip distance with a box (m).
    pub box_max: Option<Real>,
    /// Written duration (s).
    pub duration: Option<Real>,
    /// Demonstration's duration (s).
    pub demo_duration: Option<Real>,
    /// Their ratio.
    pub duration_ratio: Option<Real>,
    /// Peak velocity / limit.
    pub peak_velocity: Option<Real>,
    /// Peak acceleration / limit.
    pub peak_acceleration: Option<Real>,
    /// Peak jerk / limit.
    pub peak_jerk: Option<Real>,
    /// Fidelity (`robot.fidelity`): mean |robot − human| hands' height above the shoulders
    /// (arm lengths).
    #[serde(default)]
    pub height_error: Option<Real>,
    /// Mean |robot − human| hands' distance from the shoulders (arm lengths).
    #[serde(default)]
    pub reach_error: Option<Real>,
    /// The hands' travel, robot / human (arm lengths).
    #[serde(default)]
    pub travel_ratio: Option<Real>,
    /// Mean angle between the upper arms (degrees).
    #[serde(default)]
    pub elbow_angle_error_deg: Option<Real>,
    /// Reversals by 0.02 rad over the written joints (`robot.fidelity.reversals.joints`).
    #[serde(default)]
    pub joint_reversals: Option<usize>,
    /// Reversals of the robot's arms' directions (`robot.fidelity.reversals.robot_arms`).
    #[serde(default)]
    pub arm_reversals: Option<usize>,
    /// Reversals of the human's arms' directions (`robot.fidelity.reversals.human_arms`).
    #[serde(default)]
    pub human_arm_reversals: Option<usize>,
    /// Wall time of the job (s), as first run.
    pub seconds: Real,
    /// Hash of the job's inputs (file contents) and settings: the resume marker's key.
    pub input_hash: String,
}

/// What a batch reports while it runs.
#[derive(Debug, Clone, Copy)]
pub enum BatchProgress<'a> {
    /// A job finished (or was found complete).
    Done {
        /// Its row.
        row: &'a SummaryRow,
        /// Whether it was skipped as already complete.
        resumed: bool,
    },
}

/// How to run a batch.
#[derive(Debug, Clone)]
pub struct BatchOptions {
    /// Output folder.
    pub out: PathBuf,
    /// Jobs at once (`None`: all cores).
    pub jobs: Option<usize>,
    /// This run's shard.
    pub shard: Shard,
    /// Write the plots of every job.
    pub plots: bool,
}

/// The outcome of a batch.
#[derive(Debug, Clone)]
pub struct BatchOutcome {
    /// One row per job of the shard, in manifest order.
    pub rows: Vec<SummaryRow>,
    /// Jobs skipped as complete.
    pub resumed: usize,
}

impl BatchOutcome {
    /// 0 when every job is ok, 3 when some missed their tolerances, 1 when some failed.
    pub fn exit_code(&self) -> u8 {
        exit_code(&self.rows)
    }
}

fn exit_code(rows: &[SummaryRow]) -> u8 {
    if rows.iter().any(|r| r.status == Status::Failed) {
        1
    } else if rows.iter().any(|r| r.status == Status::Missed) {
        3
    } else {
        0
    }
}

/// The hash of a job's inputs: its settings, the bytes of every recording, the robot's TOML
/// and URDF, and this crate's version. A file that cannot be read hashes as its error.
fn input_hash(work: &Work) -> String {
    let mut h = Fnv::new().bytes(env!("CARGO_PKG_VERSION").as_bytes());
    let file = |h: Fnv, p: &Path| match std::fs::read(p) {
        Ok(b) => h.bytes(&b),
        Err(e) => h.bytes(e.to_string().as_bytes()),
    };
    let robot = match work {
        Work::Retarget(job) => {
            h = h.bytes(serde_json::to_string(job).unwrap_or_default().as_bytes());
            for d in &job.demos {
                h = file(h, d);
            }
            &job.robot
        }
        Work::Generate(g) => {
            let request = (
                &g.skill, &g.start, &g.goal, g.duration, &g.ik, &g.timing, &g.robot,
            );
            h = h.bytes(serde_json::to_string(&request).unwrap_or_default().as_bytes());
            &g.robot
        }
    };
    if let RobotSource::File(toml) = robot {
        h = file(h, toml);
        if let Ok(cfg) = RobotConfig::from_file(toml) {
            h = file(h, &cfg.urdf);
        }
    }
    format!("{:016x}", h.0)
}

fn row_of(j: &BatchJob, hash: String) -> SummaryRow {
    SummaryRow {
        index: j.index,
        name: j.name.clone(),
        demos: j.demos.clone(),
        robot: j.robot.clone(),
        status: Status::Failed,
        exit: 2,
        message: String::new(),
        steps: None,
        unreachable_steps: None,
        tip_rms_left: None,
        tip_rms_right: None,
        box_min: None,
        box_max: None,
        duration: None,
        demo_duration: None,
        duration_ratio: None,
        peak_velocity: None,
        peak_acceleration: None,
        peak_jerk: None,
        height_error: None,
        reach_error: None,
        travel_ratio: None,
        elbow_angle_error_deg: None,
        joint_reversals: None,
        arm_reversals: None,
        human_arm_reversals: None,
        seconds: 0.0,
        input_hash: hash,
    }
}

/// The marker of a complete job folder, if it is one of `hash`.
fn complete(folder: &Path, hash: &str) -> Option<SummaryRow> {
    let text = std::fs::read_to_string(folder.join("batch.json")).ok()?;
    let row: SummaryRow = serde_json::from_str(&text).ok()?;
    (row.input_hash == hash).then_some(row)
}

/// Runs one job into `out/<name>`.
fn run_one(j: &BatchJob, options: &BatchOptions) -> (SummaryRow, bool) {
    let start = Instant::now();
    let job = match &j.job {
        Ok(job) => job,
        Err(message) => {
            let mut row = row_of(j, String::new());
            row.message = message.clone();
            return (row, false);
        }
    };
    let hash = input_hash(job);
    let folder = options.out.join(&j.name);
    if let Some(row) = complete(&folder, &hash) {
        return (row, true);
    }
    let mut row = row_of(j, hash);
    enum Done {
        Retarget(Box<crate::pipeline::JobResult>),
        Generate(Box<crate::pipeline::Generated>),
    }
    let result = match job {
        Work::Retarget(job) => run(job).map(|r| Done::Retarget(Box::new(r))),
        Work::Generate(g) => generate(g).map(|r| Done::Generate(Box::new(r))),
    };
    let r = match result {
        Ok(r) => r,
        Err(e) => {
            // A carry refused before tracking is a miss (exit 3, as `generate` says), with no
            // files.
            if e.is_miss() {
                row.status = Status::Missed;
            }
            row.exit = if e.is_miss() {
                3
            } else if e.is_bad_input() {
                2
            } else {
                1
            };
            row.message = e.to_string();
            row.seconds = start.elapsed().as_secs_f64();
            return (row, false);
        }
    };
    let rb = match &r {
        Done::Retarget(r) => &r.report.robot,
        Done::Generate(g) => &g.report.robot,
    };
    row.status = if rb.verdict.ok { Status::Ok } else { Status::Missed };
    row.exit = if rb.verdict.ok { 0 } else { 3 };
    row.message = rb.verdict.worst().map(|m| m.message.clone()).unwrap_or_default();
    row.steps = Some(rb.steps);
    row.unreachable_steps = Some(rb.unreachable_steps);
    row.tip_rms_left = Some(rb.ee_position_error.left.rms);
    row.tip_rms_right = Some(rb.ee_position_error.right.rms);
    row.box_min = rb.ee_distance.as_ref().map(|d| d.min);
    row.box_max = rb.ee_distance.as_ref().map(|d| d.max);
    let t = &rb.trajectory;
    row.duration = Some(t.duration);
    row.demo_duration = Some(t.demo_duration);
    row.duration_ratio = Some(t.duration_ratio);
    row.peak_velocity = Some(t.peak_velocity);
    row.peak_acceleration = Some(t.peak_acceleration);
    row.peak_jerk = Some(t.peak_jerk);
    if let Some(f) = &rb.fidelity {
        row.height_error = Some(f.height_error);
        row.reach_error = Some(f.reach_error);
        row.travel_ratio = Some(f.travel_ratio);
        row.elbow_angle_error_deg = f.elbow_angle_error_deg;
        let r = &f.reversals;
        row.joint_reversals = Some(r.joints.total);
        row.arm_reversals = r.robot_arms.as_ref().map(|c| c.total);
        row.human_arm_reversals = Some(r.human_arms.total);
    }
    row.seconds = start.elapsed().as_secs_f64();
    // A folder of an older run (other inputs) goes first, so that the new one lands whole.
    if folder.exists() {
        let _ = std::fs::remove_dir_all(&folder);
    }
    let marker = serde_json::to_vec_pretty(&row).unwrap_or_default();
    let extra = [("batch.json", marker.as_slice())];
    let write_options = WriteOptions { plots: options.plots };
    let written = match &r {
        Done::Retarget(r) => write_outputs_with(&folder, r, &write_options, &extra),
        Done::Generate(g) => write_generated_with(&folder, g, &write_options, &extra),
    };
    if let Err(e) = written {
        row.status = Status::Failed;
        row.exit = 1;
        row.message = e.to_string();
    }
    (row, false)
}

/// Runs the jobs of `options.shard` in parallel and writes the shard's summary; `progress`
/// sees every finished job (from the worker threads).
///
/// # Errors
/// The thread pool or the summary cannot be made; a job's own failure is in its row.
pub fn run_batch(
    jobs: &[BatchJob],
    options: &BatchOptions,
    progress: &(dyn Fn(BatchProgress<'_>) + Sync),
) -> Result<BatchOutcome, BatchError> {
    std::fs::create_dir_all(&options.out)
        .map_err(|e| BatchError::Output(format!("cannot create {}: {e}", options.out.display())))?;
    let mine: Vec<&BatchJob> = jobs.iter().filter(|j| options.shard.takes(j.index)).collect();
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(n) = options.jobs {
        builder = builder.num_threads(n.max(1));
    }
    let pool = builder.build().map_err(|e| BatchError::Pool(e.to_string()))?;
    let results: Vec<(SummaryRow, bool)> = pool.install(|| {
        mine.par_iter()
            .map(|j| {
                let (row, resumed) = run_one(j, options);
                progress(BatchProgress::Done { row: &row, resumed });
                (row, resumed)
            })
            .collect()
    });
    let resumed = results.iter().filter(|(_, r)| *r).count();
    let rows: Vec<SummaryRow> = results.into_iter().map(|(r, _)| r).collect();
    write_summary(&options.out, &options.shard.suffix(), &rows)?;
    Ok(BatchOutcome { rows, resumed })
}

/// The summary's CSV columns, in order.
const COLUMNS: [&str; 28] = [
    "index",
    "name",
    "demos",
    "robot",
    "status",
    "exit",
    "message",
    "steps",
    "unreachable_steps",
    "tip_rms_left",
    "tip_rms_right",
    "box_min",
    "box_max",
    "duration",
    "demo_duration",
    "duration_ratio",
    "peak_velocity",
    "peak_acceleration",
    "peak_jerk",
    "height_error",
    "reach_error",
    "travel_ratio",
    "elbow_angle_error_deg",
    "joint_reversals",
    "arm_reversals",
    "human_arm_reversals",
    "seconds",
    "input_hash",
];

fn write_summary(out: &Path, suffix: &str, rows: &[SummaryRow]) -> Result<(), BatchError> {
    let err = |e: String| BatchError::Output(format!("cannot write the summary in {}: {e}", out.display()));
    let mut jsonl = String::new();
    // The header written by hand so that an empty summary has one too; the rows by serde in
    // field order, which `COLUMNS` follows (a test holds them together).
    let mut csv = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(Vec::new());
    csv.write_record(COLUMNS).map_err(|e| err(e.to_string()))?;
    for r in rows {
        jsonl.push_str(&serde_json::to_string(r).map_err(|e| err(e.to_string()))?);
        jsonl.push('\n');
        csv.serialize(r).map_err(|e| err(e.to_string()))?;
    }
    let csv = csv.into_inner().map_err(|e| err(e.to_string()))?;
    crate::output::write_atomic(&out.join(format!("summary{suffix}.jsonl")), jsonl.as_bytes())
        .map_err(|e| err(e.to_string()))?;
    crate::output::write_atomic(&out.join(format!("summary{suffix}.csv")), &csv)
        .map_err(|e| err(e.to_string()))?;
    Ok(())
}

/// Joins the shard summaries `summary.shard-K-of-N.jsonl` found in `dirs` into `out`'s
/// `summary.jsonl` and `summary.csv`, in manifest order; returns the rows.
///
/// # Errors
/// No shard summary, shards of different N, a shard missing or twice, unreadable files.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Vec<SummaryRow>, BatchError> {
    let mut shards: Vec<(usize, usize, PathBuf)> = Vec::new();
    for d in dirs {
        let entries = std::fs::read_dir(d).map_err(|source| BatchError::Read {
            path: d.clone(),
            source,
        })?;
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let Some(rest) = name
                .strip_prefix("summary.shard-")
                .and_then(|r| r.strip_suffix(".jsonl"))
            else {
                continue;
            };
            if let Some((k, n)) = rest.split_once("-of-") {
                if let (Ok(k), Ok(n)) = (k.parse::<usize>(), n.parse::<usize>()) {
                    shards.push((k, n, e.path()));
                }
            }
        }
    }
    let Some(&(_, count, _)) = shards.first() else {
        return Err(BatchError::Output(
            "no summary.shard-K-of-N.jsonl in the given folders".into(),
        ));
    };
    if let Some((_, n, p)) = shards.iter().find(|(_, n, _)| *n != count) {
        return Err(BatchError::Output(format!(
            "{} is of {n} shards, others of {count}",
            p.display()
        )));
    }
    let mut found = vec![0usize; count];
    for (k, _, _) in &shards {
        found[*k] += 1;
    }
    if let Some(k) = found.iter().position(|&c| c != 1) {
        return Err(BatchError::Output(format!(
            "shard {k} of {count} is {} ({} summaries found)",
            if found[k] == 0 {
                "missing"
            } else {
                "there more than once"
            },
            found[k]
        )));
    }
    let mut rows = Vec::new();
    for (_, _, p) in &shards {
        let text = std::fs::read_to_string(p).map_err(|source| BatchError::Read {
            path: p.clone(),
            source,
        })?;
        for (i, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
            rows.push(
                serde_json::from_str::<SummaryRow>(line).map_err(|e| BatchError::Row {
                    path: p.clone(),
                    row: i + 1,
                    message: e.to_string(),
                })?,
            );
        }
    }
    rows.sort_by_key(|r| r.index);
    std::fs::create_dir_all(out)
        .map_err(|e| BatchError::Output(format!("cannot create {}: {e}", out.display())))?;
    write_summary(out, "", &rows)?;
    Ok(rows)
}

/// The exit status of merged rows (as [`BatchOutcome::exit_code`]).
pub fn merged_exit_code(rows: &[SummaryRow]) -> u8 {
    exit_code(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_summary_header_names_the_rows_fields_in_order() {
        // The CSV's header is written by hand (an empty summary has one); its rows by serde.
        // csv's own header of a serialised row must be the same line, so that no column can
        // be renamed, added or moved in one place only.
        let mut row = row_of(
            &BatchJob {
                index: 7,
                name: "n".into(),
                demos: "d".into(),
                robot: "r".into(),
                job: Ok(Work::Retarget(Box::default())),
            },
            "h".into(),
        );
        row.box_min = Some(0.1 + 0.2);
        let mut w = csv::Writer::from_writer(Vec::new());
        w.serialize(&row).unwrap();
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next().unwrap(), COLUMNS.join(","));
        // The cells as the summary always wrote them: empty for none, numbers as JSON does.
        let cells: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert_eq!(cells[0], "7");
        assert_eq!(cells[4], "failed");
        assert_eq!(cells[7], "");
        assert_eq!(cells[11], serde_json::to_string(&(0.1 + 0.2)).unwrap());
    }

    #[test]
    fn fnv_is_the_published_function() {
        // FNV-1a 64 of "a" is 0xaf63dc4c8601ec8c (the reference test vector); ours appends a
        // separator byte 0xff after each field.
        let mut h = 0xcbf2_9ce4_8422_2325_u64;
        h = (h ^ u64::from(b'a')).wrapping_mul(0x0100_0000_01b3);
        assert_eq!(h, 0xaf63_dc4c_8601_ec8c);
        let sep = (h ^ 0xff).wrapping_mul(0x0100_0000_01b3);
        assert_eq!(Fnv::new().bytes(b"a").0, sep);
        assert_ne!(
            Fnv::new().bytes(b"ab").bytes(b"c").0,
            Fnv::new().bytes(b"a").bytes(b"bc").0
        );
    }

    #[test]
    fn shards_come_from_flags_or_the_scheduler() {
        assert_eq!(Shard::parse("2/5").unwrap(), Shard { index: 2, count: 5 });
        assert!(Shard::parse("5/5").is_err() && Shard::parse("x").is_err() && Shard::parse("0/0").is_err());
        let env = |vars: &'static [(&'static str, &'static str)]| {
            move |k: &str| vars.iter().find(|(n, _)| *n == k).map(|(_, v)| (*v).to_string())
        };
        let slurm = env(&[
            ("SLURM_ARRAY_TASK_ID", "4"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ]);
        assert_eq!(
            Shard::from_env(slurm, None).unwrap(),
            Some(Shard { index: 3, count: 4 })
        );
        let k8s = env(&[("JOB_COMPLETION_INDEX", "1")]);
        assert_eq!(
            Shard::from_env(k8s, Some(3)).unwrap(),
            Some(Shard { index: 1, count: 3 })
        );
        assert!(Shard::from_env(env(&[("JOB_COMPLETION_INDEX", "1")]), None).is_err());
        assert_eq!(Shard::from_env(env(&[]), None).unwrap(), None);
        // Every job in exactly one shard.
        for n in 1..5 {
            for i in 0..20 {
                assert_eq!(
                    (0..n).filter(|&k| Shard { index: k, count: n }.takes(i)).count(),
                    1
                );
            }
        }
    }
}
