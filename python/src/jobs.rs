//! The whole jobs: `retarget`, `correct`, `learn` and `Skill.generate`, their results, and
//! `check_trajectory`.

use std::path::PathBuf;
use std::sync::Arc;

use bimanual::pipeline::{
    self, check_feasibility, generate_cancellable, human, run_cancellable as run_cancellable_job,
    write_generated, write_human, write_outputs, GenerateJob, Generated, HumanSettings, HumanStage,
    IkSettings, Job, JobResult, LinkLengths, Mapping, ObjectPose, Orientation, Placement, RobotReport,
    Timing, TimingSettings, WriteOptions,
};
use bimanual::trajectory::JointTrajectory;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::recording::{from_paths, parse_format, Recording};
use crate::robot::Robot;
use crate::{array, pipeline_error, run_cancellable, run_detached, to_python, BadInput, Error};

/// A joint trajectory: `times` (m,) s from 0; `positions`, `velocities`, `accelerations`
/// (m, dof) in rad (m for prismatic joints), per s, per s²; `joint_names` its columns.
#[pyclass(module = "bimanual", frozen)]
#[derive(Debug, Clone)]
pub(crate) struct Trajectory {
    pub(crate) inner: JointTrajectory,
}

impl Trajectory {
    fn matrix<'py>(&self, py: Python<'py>, v: &[f64]) -> PyResult<Bound<'py, PyAny>> {
        array(py, v.to_vec(), &[self.inner.len(), self.inner.joint_names.len()])
    }
}

#[pymethods]
impl Trajectory {
    /// Time stamps (s), shape (m,).
    #[getter]
    fn times<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        array(py, self.inner.times.clone(), &[self.inner.len()])
    }

    /// Positions, shape (m, dof).
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.matrix(py, &self.inner.positions)
    }

    /// Velocities, shape (m, dof).
    #[getter]
    fn velocities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.matrix(py, &self.inner.velocities)
    }

    /// Accelerations, shape (m, dof).
    #[getter]
    fn accelerations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.matrix(py, &self.inner.accelerations)
    }

    /// The columns' joints.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.inner.joint_names.clone()
    }

    /// Its last time stamp (s).
    #[getter]
    fn duration(&self) -> f64 {
        self.inner.times.last().copied().unwrap_or(0.0)
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Trajectory({} samples of {} joints, {:.3} s)",
            self.inner.len(),
            self.inner.joint_names.len(),
            self.duration()
        )
    }
}

/// Whether a result holds its tolerances: `ok`, and `misses` (most serious first), each a dict
/// with `kind`, `count`, `worst`, `message` and `hint`.
#[pyclass(module = "bimanual", frozen)]
#[derive(Debug)]
pub(crate) struct Verdict {
    #[pyo3(get)]
    ok: bool,
    #[pyo3(get)]
    misses: Py<PyAny>,
}

#[pymethods]
impl Verdict {
    fn __bool__(&self) -> bool {
        self.ok
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let n = self.misses.bind(py).len()?;
        Ok(if self.ok {
            "Verdict(ok)".into()
        } else {
            format!("Verdict(missed: {n} misses)")
        })
    }
}

fn verdict(py: Python<'_>, robot: &RobotReport) -> PyResult<Verdict> {
    Ok(Verdict {
        ok: robot.verdict.ok,
        misses: to_python(py, &robot.verdict.misses)?.unbind(),
    })
}

/// A finished retargeting (`retarget`) or generated carry (`Skill.generate`).
#[derive(Debug)]
enum Finished {
    Retargeted(Box<JobResult>),
    Generated(Box<Generated>),
}

/// The result of `retarget` or `Skill.generate`: `trajectory`, `approach` (from the rest
/// posture to the first sample), `report` (a dict equal to `report.json`), `verdict`, and
/// `write(dir)` for the CLI's files. A retargeting has `corrected` (the corrected human); a
/// generated carry has `object` (the object's path).
#[pyclass(module = "bimanual", name = "Result", frozen)]
#[derive(Debug)]
pub(crate) struct JobOutput {
    done: Arc<Finished>,
}

impl JobOutput {
    fn parts(&self) -> (&JointTrajectory, &JointTrajectory, &RobotReport) {
        match &*self.done {
            Finished::Retargeted(r) => (&r.trajectory, &r.approach, &r.report.robot),
            Finished::Generated(g) => (&g.trajectory, &g.approach, &g.report.robot),
        }
    }

    /// The trajectory written, for `check_trajectory`.
    pub(crate) fn written(&self) -> &JointTrajectory {
        self.parts().0
    }
}

#[pymethods]
impl JobOutput {
    /// The joint trajectory, timed within the robot's limits, rest to rest.
    #[getter]
    fn trajectory(&self) -> Trajectory {
        Trajectory {
            inner: self.parts().0.clone(),
        }
    }

    /// The move from the rest posture to the trajectory's first sample.
    #[getter]
    fn approach(&self) -> Trajectory {
        Trajectory {
            inner: self.parts().1.clone(),
        }
    }

    /// The report, as `report.json` holds it.
    #[getter]
    fn report<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        match &*self.done {
            Finished::Retargeted(r) => to_python(py, &r.report),
            Finished::Generated(g) => to_python(py, &g.report),
        }
    }

    /// Whether the trajectory holds its tolerances.
    #[getter]
    fn verdict(&self, py: Python<'_>) -> PyResult<Verdict> {
        verdict(py, self.parts().2)
    }

    /// The corrected human of a retargeting (`None` for a generated carry).
    #[getter]
    fn corrected(&self) -> Option<Recording> {
        match &*self.done {
            Finished::Retargeted(r) => Some(from_paths(&r.human.corrected.corrected, "corrected")),
            Finished::Generated(_) => None,
        }
    }

    /// A generated carry's object path (`None` for a retargeting): `(times (m,), pose (m, 4))`,
    /// the object's centre (m) and heading (rad) about the root's +z, at the path's clock.
    #[getter]
    fn object<'py>(&self, py: Python<'py>) -> PyResult<Option<(Bound<'py, PyAny>, Bound<'py, PyAny>)>> {
        let Finished::Generated(g) = &*self.done else {
            return Ok(None);
        };
        let t = &g.path.trajectory;
        let pose: Vec<f64> = (0..t.len()).flat_map(|k| t.position(k)[..4].to_vec()).collect();
        Ok(Some((
            array(py, t.times.clone(), &[t.len()])?,
            array(py, pose, &[t.len(), 4])?,
        )))
    }

    /// Writes the files the CLI writes into `dir` (`trajectory.csv`, `trajectory.json`,
    /// `approach.*`, `report.json`, `tracking.csv` and, with `plots`, the PNG plots and
    /// `replay.html`); all or nothing.
    #[pyo3(signature = (dir, plots=true))]
    fn write(&self, py: Python<'_>, dir: PathBuf, plots: bool) -> PyResult<()> {
        let done = Arc::clone(&self.done);
        run_detached(py, move || {
            let options = WriteOptions { plots };
            match &*done {
                Finished::Retargeted(r) => write_outputs(&dir, r, &options),
                Finished::Generated(g) => write_generated(&dir, g, &options),
            }
        })?
        .map_err(pipeline_error)
    }

    fn __repr__(&self) -> String {
        let (t, _, rb) = self.parts();
        format!(
            "Result({}, {} samples, {:.3} s, {})",
            rb.name,
            t.len(),
            t.times.last().copied().unwrap_or(0.0),
            if rb.verdict.ok { "ok" } else { "missed" }
        )
    }
}

/// The human side alone (`correct`): `corrected` (the corrected human), `report` (a dict
/// equal to `report.json` of `bimanual correct`) and `write(dir)`.
#[pyclass(module = "bimanual", frozen)]
#[derive(Debug)]
pub(crate) struct HumanOutput {
    stage: Arc<HumanStage>,
}

#[pymethods]
impl HumanOutput {
    /// The corrected human, one path per arm point at the demonstrations' common clock.
    #[getter]
    fn corrected(&self) -> Recording {
        from_paths(&self.stage.corrected.corrected, "corrected")
    }

    /// The plain DMP reproduction (before the correction), as `corrected`.
    #[getter]
    fn plain(&self) -> Recording {
        from_paths(&self.stage.corrected.plain, "plain")
    }

    /// The report: the inputs' keys at the top level and `human`, as `report.json` holds them.
    #[getter]
    fn report<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let d = to_python(py, &self.stage.inputs_report())?;
        d.set_item("human", to_python(py, &self.stage.report)?)?;
        Ok(d)
    }

    /// Writes `skeleton_corrected.csv`, `report.json` and, with `plots`, `links.png` and
    /// `paths.png` into `dir`; all or nothing.
    #[pyo3(signature = (dir, plots=true))]
    fn write(&self, py: Python<'_>, dir: PathBuf, plots: bool) -> PyResult<()> {
        let stage = Arc::clone(&self.stage);
        run_detached(py, move || write_human(&dir, &stage, &WriteOptions { plots }))?.map_err(pipeline_error)
    }
}

/// The recordings of `demos`: `None` (the bundled ones), a path, a `Recording`, or a list of
/// them. Paths alone stay paths (the job reads them, as the CLI does).
fn demos_of(demos: Option<&Bound<'_, PyAny>>, job: &mut Job) -> PyResult<()> {
    let Some(obj) = demos.filter(|o| !o.is_none()) else {
        return Ok(());
    };
    let items: Vec<Bound<'_, PyAny>> =
        if obj.extract::<PathBuf>().is_ok() || obj.extract::<PyRef<'_, Recording>>().is_ok() {
            vec![obj.clone()]
        } else {
            obj.try_iter()
                .map_err(|_| BadInput::new_err("demos: a path, a Recording, or a list of them"))?
                .collect::<PyResult<_>>()?
        };
    if items.is_empty() {
        return Err(BadInput::new_err(
            "demos: an empty list (give None for the bundled demonstrations)",
        ));
    }
    let mut paths = Vec::new();
    let mut recordings = Vec::new();
    for item in &items {
        if let Ok(r) = item.extract::<PyRef<'_, Recording>>() {
            recordings.push(r.inner.clone());
        } else if let Ok(p) = item.extract::<PathBuf>() {
            paths.push(p);
        } else {
            return Err(BadInput::new_err(format!(
                "demos: {} is neither a path nor a Recording",
                item.repr()?
            )));
        }
    }
    if recordings.is_empty() {
        job.demos = paths;
    } else {
        // Mixed: the files are read here, in the order given.
        let mut all = Vec::with_capacity(items.len());
        for item in &items {
            match item.extract::<PyRef<'_, Recording>>() {
                Ok(r) => all.push(r.inner.clone()),
                Err(_) => {
                    let p: PathBuf = item.extract()?;
                    all.push(
                        bimanual::skeleton::read_recording(&p, job.format, job.body)
                            .map_err(|e| BadInput::new_err(e.to_string()))?,
                    );
                }
            }
        }
        job.recordings = all;
    }
    Ok(())
}

/// `links`: `None` (the bundled demonstrations' lengths, as the CLI's default), `"auto"`, or
/// `(upper_arm, forearm)` in m.
fn links_of(links: Option<&Bound<'_, PyAny>>) -> PyResult<LinkLengths> {
    let Some(obj) = links.filter(|o| !o.is_none()) else {
        return Ok(HumanSettings::default().links);
    };
    if let Ok(text) = obj.extract::<String>() {
        return text.parse().map_err(|e| BadInput::new_err(format!("links: {e}")));
    }
    let (upper_arm, forearm): (f64, f64) = obj
        .extract()
        .map_err(|_| BadInput::new_err("links: \"auto\" or (upper_arm, forearm) in metres"))?;
    Ok(LinkLengths::Given { upper_arm, forearm })
}

/// The human side's arguments, as a job.
#[allow(clippy::too_many_arguments)]
fn human_job(
    demos: Option<&Bound<'_, PyAny>>,
    box_width: Option<f64>,
    margin: f64,
    links: Option<&Bound<'_, PyAny>>,
    format: Option<&str>,
    body: Option<u64>,
) -> PyResult<Job> {
    let mut job = Job {
        format: parse_format(format)?,
        body,
        human: HumanSettings {
            box_width,
            margin,
            links: links_of(links)?,
            ..HumanSettings::default()
        },
        ..Job::default()
    };
    demos_of(demos, &mut job)?;
    Ok(job)
}

/// The IK and timing keywords shared by `retarget` and `Skill.generate` (`None`: the CLI's
/// default).
#[derive(Debug, Default)]
struct Tracking {
    orientation: Option<String>,
    orientation_weight: Option<f64>,
    posture_weight: Option<f64>,
    elbow_weight: Option<f64>,
    smoothness_weight: Option<f64>,
    motion_weight: Option<f64>,
    safety_distance: Option<f64>,
    max_pairs: Option<usize>,
    iterations: Option<usize>,
    rate: Option<f64>,
    timing: Option<String>,
    max_slowdown: Option<f64>,
}

impl Tracking {
    fn ik(&self) -> PyResult<IkSettings> {
        let d = IkSettings::default();
        let orientation: Orientation = match &self.orientation {
            None => d.orientation,
            Some(o) => o
                .parse()
                .map_err(|e| BadInput::new_err(format!("orientation: {e}")))?,
        };
        Ok(IkSettings {
            orientation,
            orientation_weight: self.orientation_weight.unwrap_or(d.orientation_weight),
            posture_weight: self.posture_weight.unwrap_or(d.posture_weight),
            elbow_weight: self.elbow_weight.unwrap_or(d.elbow_weight),
            smoothness_weight: self.smoothness_weight.unwrap_or(d.smoothness_weight),
            motion_weight: self.motion_weight.unwrap_or(d.motion_weight),
            safety_distance: self.safety_distance.unwrap_or(d.safety_distance),
            max_pairs: self.max_pairs.unwrap_or(d.max_pairs),
            iterations: self.iterations.unwrap_or(d.iterations),
        })
    }

    fn timing(&self) -> PyResult<TimingSettings> {
        let d = TimingSettings::default();
        let mode = match self.timing.as_deref() {
            None | Some("auto") => Timing::Auto,
            Some("demo") => Timing::Demo,
            Some(other) => {
                return Err(BadInput::new_err(format!(
                    "timing {other:?}: \"auto\" or \"demo\""
                )))
            }
        };
        Ok(TimingSettings {
            mode,
            max_slowdown: self.max_slowdown.unwrap_or(d.max_slowdown),
            rate: self.rate,
        })
    }
}

/// Retargets demonstrations to a dual-arm robot: the human side (readers, the two-loop
/// correction), the placement, one QP per time step, the timing within the robot's limits.
/// The same job as `bimanual retarget`, with the same defaults.
///
/// `demos`: a path, a `Recording`, or a list of them (`None`: the bundled demonstrations);
/// `robot`: a TOML path, `"bundled:<name>"` or a `Robot` (`None`: the bundled anthropomorphic
/// pair); `box_width` (m, `None` for no object); `margin` h (m); `links`: `"auto"` or
/// `(upper_arm, forearm)` (m); `orientation`: `"auto"`, `"facing"`, `"free"`; `rate` (Hz);
/// `placement`: `"auto"` or `"off"`; `mapping`: `"body-relative"` or `"metric"`; `timing`:
/// `"auto"` or `"demo"`. Raises `BadInput` for bad input; a result that misses its tolerances
/// is returned with `verdict.ok == False`.
#[pyfunction]
#[pyo3(signature = (
    demos=None, *, robot=None, box_width=Some(0.33), margin=0.01,
    links=None, orientation=None, rate=None, placement="auto", mapping="body-relative", timing=None,
    max_slowdown=None, orientation_weight=None, posture_weight=None, elbow_weight=None,
    smoothness_weight=None, motion_weight=None, safety_distance=None, max_pairs=None, iterations=None,
    format=None, body=None
))]
#[pyo3(
    text_signature = "(demos=None, *, robot=None, box_width=0.33, margin=0.01, links=None, orientation=None, rate=None, placement='auto', mapping='body-relative', timing=None, max_slowdown=None, orientation_weight=None, posture_weight=None, elbow_weight=None, smoothness_weight=None, motion_weight=None, safety_distance=None, max_pairs=None, iterations=None, format=None, body=None)"
)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn retarget(
    py: Python<'_>,
    demos: Option<&Bound<'_, PyAny>>,
    robot: Option<&Bound<'_, PyAny>>,
    box_width: Option<f64>,
    margin: f64,
    links: Option<&Bound<'_, PyAny>>,
    orientation: Option<String>,
    rate: Option<f64>,
    placement: &str,
    mapping: &str,
    timing: Option<String>,
    max_slowdown: Option<f64>,
    orientation_weight: Option<f64>,
    posture_weight: Option<f64>,
    elbow_weight: Option<f64>,
    smoothness_weight: Option<f64>,
    motion_weight: Option<f64>,
    safety_distance: Option<f64>,
    max_pairs: Option<usize>,
    iterations: Option<usize>,
    format: Option<&str>,
    body: Option<u64>,
) -> PyResult<JobOutput> {
    let mut job = human_job(demos, box_width, margin, links, format, body)?;
    let t = Tracking {
        orientation,
        orientation_weight,
        posture_weight,
        elbow_weight,
        smoothness_weight,
        motion_weight,
        safety_distance,
        max_pairs,
        iterations,
        rate,
        timing,
        max_slowdown,
    };
    job.robot = Robot::source_of(robot)?;
    job.ik = t.ik()?;
    job.timing = t.timing()?;
    job.placement = match placement {
        "auto" => Placement::Auto,
        "off" => Placement::Off,
        other => {
            return Err(BadInput::new_err(format!(
                "placement {other:?}: \"auto\" or \"off\""
            )))
        }
    };
    job.mapping = mapping
        .parse::<Mapping>()
        .map_err(|e| BadInput::new_err(format!("mapping: {e}")))?;
    let r = run_cancellable(py, move |cancel| run_cancellable_job(&job, &mut |_| {}, cancel))?
        .map_err(pipeline_error)?;
    Ok(JobOutput {
        done: Arc::new(Finished::Retargeted(Box::new(r))),
    })
}

/// The human side alone, as `bimanual correct`: readers, alignment and the two-loop
/// correction (link lengths and the held box within the margin). Arguments as `retarget`'s.
#[pyfunction]
#[pyo3(signature = (
    demos=None, *, box_width=Some(0.33), margin=0.01,
    links=None, format=None, body=None
))]
#[pyo3(text_signature = "(demos=None, *, box_width=0.33, margin=0.01, links=None, format=None, body=None)")]
pub(crate) fn correct(
    py: Python<'_>,
    demos: Option<&Bound<'_, PyAny>>,
    box_width: Option<f64>,
    margin: f64,
    links: Option<&Bound<'_, PyAny>>,
    format: Option<&str>,
    body: Option<u64>,
) -> PyResult<HumanOutput> {
    let job = human_job(demos, box_width, margin, links, format, body)?;
    let stage = run_detached(py, move || human(&job, &mut |_| {}))?.map_err(pipeline_error)?;
    Ok(HumanOutput {
        stage: Arc::new(stage),
    })
}

/// A carrying skill learned from demonstrations (`bimanual learn`): the object's centre and
/// heading, the hands' and elbows' offsets from it, as one DMP; the constraints it holds.
/// `save(path)` / `Skill.load(path)`, `to_json()` / `Skill.from_json(text)`, and
/// `generate(...)` carry it on a robot to a new start, goal and duration.
#[pyclass(module = "bimanual", frozen)]
#[derive(Debug)]
pub(crate) struct Skill {
    inner: Arc<bimanual::skill::Skill>,
    /// Where it was read from (the report of a generated carry names it).
    file: String,
}

/// A pose argument: `(x, y, z)` or `(x, y, z, yaw)` (m, rad).
fn pose_of(name: &str, v: Option<Vec<f64>>) -> PyResult<Option<ObjectPose>> {
    let Some(v) = v else { return Ok(None) };
    let text: Vec<String> = v.iter().map(f64::to_string).collect();
    text.join(",")
        .parse()
        .map(Some)
        .map_err(|e: pipeline::ObjectPoseError| BadInput::new_err(format!("{name}: {e}")))
}

#[pymethods]
impl Skill {
    /// Reads a skill file. Raises `BadInput` for a damaged file or another version.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        let text = std::fs::read_to_string(&path)
            .map_err(|e| BadInput::new_err(format!("cannot read {}: {e}", path.display())))?;
        let inner = bimanual::skill::Skill::from_json(&text)
            .map_err(|e| BadInput::new_err(format!("{}: {e}", path.display())))?;
        Ok(Self {
            inner: Arc::new(inner),
            file: path.display().to_string(),
        })
    }

    /// A skill from its JSON text.
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        let inner = bimanual::skill::Skill::from_json(text).map_err(|e| BadInput::new_err(e.to_string()))?;
        Ok(Self {
            inner: Arc::new(inner),
            file: "python".into(),
        })
    }

    /// The JSON text `save` writes (`"format": "bimanual-skill"`, versioned).
    fn to_json(&self) -> PyResult<String> {
        self.inner.to_json().map_err(|e| Error::new_err(e.to_string()))
    }

    /// Writes the skill file (all or nothing).
    fn save(&self, path: PathBuf) -> PyResult<()> {
        let text = self.to_json()?;
        bimanual::output::write_atomic(&path, text.as_bytes()).map_err(|e| BadInput::new_err(e.to_string()))
    }

    /// Where and how long the demonstrations carried the object: a dict with `start`, `goal`
    /// (`[x, y, z, yaw]`, body frame: x forward, y left, z up), `duration` (s),
    /// `demonstrations`.
    #[getter]
    fn demonstrated<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_python(py, &self.inner.demonstrated)
    }

    /// What the skill holds: `box_width` (m or None), `margin` (m), `upper_arm`, `forearm`.
    #[getter]
    fn constraints<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_python(py, &self.inner.constraints)
    }

    /// The skill file's version.
    #[getter]
    fn version(&self) -> u32 {
        self.inner.version
    }

    /// Carries the skill on `robot` (as `retarget`'s) from `start` to `goal` (the object's
    /// centre in the robot's root frame, m, and optionally its heading about +z, rad; `None`:
    /// the demonstrated one at the robot's body) in `duration` s (default the
    /// demonstrations'), around the obstacles of `obstacles` (a `scene.toml` path), as
    /// `bimanual generate`. `object_size`: the carried object's (depth, height) in m.
    /// `check_only=True` returns the feasibility dict (both ends reachable with the grip
    /// held?) instead of a result.
    #[pyo3(signature = (
        robot=None, start=None, goal=None, duration=None, *, obstacles=None, object_size=None,
        check_only=false, rate=None, orientation=None, timing=None, max_slowdown=None,
        iterations=None
    ))]
    #[allow(clippy::too_many_arguments)]
    fn generate<'py>(
        &self,
        py: Python<'py>,
        robot: Option<&Bound<'py, PyAny>>,
        start: Option<Vec<f64>>,
        goal: Option<Vec<f64>>,
        duration: Option<f64>,
        obstacles: Option<PathBuf>,
        object_size: Option<(f64, f64)>,
        check_only: bool,
        rate: Option<f64>,
        orientation: Option<String>,
        timing: Option<String>,
        max_slowdown: Option<f64>,
        iterations: Option<usize>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let t = Tracking {
            orientation,
            iterations,
            rate,
            timing,
            max_slowdown,
            ..Tracking::default()
        };
        let scene = obstacles
            .map(|p| {
                bimanual::scene::Scene::from_file(&p)
                    .map_err(|e| BadInput::new_err(format!("{}: {}", p.display(), e.message)))
            })
            .transpose()?;
        let object_size = match object_size {
            None => bimanual::scene::DEFAULT_OBJECT_SIZE,
            Some((d, h)) if d > 0.0 && h > 0.0 && d <= 10.0 && h <= 10.0 => [d, h],
            Some(s) => {
                return Err(BadInput::new_err(format!(
                    "object_size {s:?}: two positive sizes (depth, height), at most 10 m"
                )))
            }
        };
        let job = GenerateJob {
            skill: (*self.inner).clone(),
            skill_file: self.file.clone(),
            robot: Robot::source_of(robot)?,
            start: pose_of("start", start)?,
            goal: pose_of("goal", goal)?,
            duration,
            ik: t.ik()?,
            timing: t.timing()?,
            scene,
            object_size,
        };
        if check_only {
            let c = run_detached(py, move || check_feasibility(&job))?.map_err(pipeline_error)?;
            let d = to_python(py, &c.feasibility)?;
            let pose = |p: &ObjectPose| [p.centre[0], p.centre[1], p.centre[2], p.yaw];
            d.get_item("start")?.set_item("pose", pose(&c.start).to_vec())?;
            d.get_item("goal")?.set_item("pose", pose(&c.goal).to_vec())?;
            return Ok(d);
        }
        let g = run_cancellable(py, move |cancel| generate_cancellable(&job, &mut |_| {}, cancel))?
            .map_err(pipeline_error)?;
        Ok(Bound::new(
            py,
            JobOutput {
                done: Arc::new(Finished::Generated(Box::new(g))),
            },
        )?
        .into_any())
    }

    fn __repr__(&self) -> String {
        let d = &self.inner.demonstrated;
        format!(
            "Skill({} demonstrations, {:.2} s, box {})",
            d.demonstrations,
            d.duration,
            self.inner
                .constraints
                .box_width
                .map_or("none".into(), |w| format!("{w:.3} m"))
        )
    }
}

/// Learns a carrying skill from demonstrations, as `bimanual learn`. Arguments as
/// `correct`'s.
#[pyfunction]
#[pyo3(signature = (
    demos=None, *, box_width=Some(0.33), margin=0.01,
    links=None, format=None, body=None
))]
#[pyo3(text_signature = "(demos=None, *, box_width=0.33, margin=0.01, links=None, format=None, body=None)")]
pub(crate) fn learn(
    py: Python<'_>,
    demos: Option<&Bound<'_, PyAny>>,
    box_width: Option<f64>,
    margin: f64,
    links: Option<&Bound<'_, PyAny>>,
    format: Option<&str>,
    body: Option<u64>,
) -> PyResult<Skill> {
    let job = human_job(demos, box_width, margin, links, format, body)?;
    let skill = run_detached(py, move || {
        let h = human(&job, &mut |_| {}).map_err(pipeline_error)?;
        let inputs = h.inputs.iter().map(|i| i.file.clone()).collect();
        bimanual::skill::Skill::learn(&h.demonstrations, &h.corrected.settings, inputs)
            .map_err(|e| Error::new_err(e.to_string()))
    })??;
    Ok(Skill {
        inner: Arc::new(skill),
        file: "python".into(),
    })
}

/// A written trajectory (a `trajectory.json` path, or a `Result`) against the robot's limits,
/// as `bimanual check --trajectory --json`: a dict with `ok`, the peaks as fractions of the
/// limits, `violations`, `failures`. `rate` (Hz): the rate the samples must have.
#[pyfunction]
#[pyo3(signature = (trajectory, robot=None, rate=None))]
pub(crate) fn check_trajectory<'py>(
    py: Python<'py>,
    trajectory: &Bound<'py, PyAny>,
    robot: Option<&Bound<'py, PyAny>>,
    rate: Option<f64>,
) -> PyResult<Bound<'py, PyAny>> {
    use bimanual::trajectory::check::{check, CheckOptions};
    let traj = if let Ok(r) = trajectory.extract::<PyRef<'_, JobOutput>>() {
        r.written().clone()
    } else if let Ok(t) = trajectory.extract::<PyRef<'_, Trajectory>>() {
        t.inner.clone()
    } else {
        let path: PathBuf = trajectory
            .extract()
            .map_err(|_| BadInput::new_err("trajectory: a trajectory.json path, a Result or a Trajectory"))?;
        let text = std::fs::read_to_string(&path)
            .map_err(|e| BadInput::new_err(format!("cannot read {}: {e}", path.display())))?;
        JointTrajectory::from_ros_json(&text)
            .map_err(|e| BadInput::new_err(format!("{}: {e}", path.display())))?
    };
    if let Some(r) = rate {
        bimanual::settings::positive("rate", r).map_err(|e| BadInput::new_err(e.to_string()))?;
    }
    let robot = Robot::source_of(robot)?.load().map_err(crate::robot_error)?;
    let limits = robot
        .timing_limits_of(&traj.joint_names)
        .map_err(|e| BadInput::new_err(e.to_string()))?;
    let report = check(
        &traj,
        &limits,
        &CheckOptions {
            rate,
            ..CheckOptions::default()
        },
    );
    let d: Bound<'py, PyDict> = to_python(py, &report)?.cast_into()?;
    Ok(d.into_any())
}
