//! `Robot`: a dual-arm robot's joints, limits, forward kinematics and Jacobians, and its check.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use bimanual::arms::Side;
use bimanual::pipeline::RobotSource;
use bimanual::robot::{check_dual_arm, ChainState, DualArm, RobotConfig, RobotModel};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::{array, float_array, robot_error, run_detached, to_python, BadInput};

/// A dual-arm robot: a TOML arm configuration beside its URDF (`Robot("robot.toml")`), a
/// bundled one (`Robot()` is the anthropomorphic pair, `Robot("bundled:dual_panda")` the Panda
/// pair), or a URDF with the arms' base and tip links (`Robot.from_urdf(...)`).
///
/// Joint vectors `q` hold the left arm's joints then the right arm's, in `joint_names` order
/// (rad, or m for prismatic joints). Poses are in the URDF root's frame.
#[pyclass(module = "bimanual", frozen)]
#[derive(Debug)]
pub(crate) struct Robot {
    pub(crate) robot: Arc<DualArm>,
    /// Where a job loads it from again (`None`: built from a URDF here, no TOML file).
    pub(crate) source: Option<RobotSource>,
    toml: String,
}

impl Robot {
    /// The robot of a job's `robot=` argument: `None` (bundled default), a path or
    /// `bundled:<name>`, or a `Robot`.
    pub(crate) fn source_of(obj: Option<&Bound<'_, PyAny>>) -> PyResult<RobotSource> {
        let Some(obj) = obj.filter(|o| !o.is_none()) else {
            return Ok(RobotSource::default());
        };
        if let Ok(r) = obj.extract::<PyRef<'_, Robot>>() {
            return r.source.clone().ok_or_else(|| {
                BadInput::new_err(
                    "a robot built by Robot.from_urdf has no TOML file for a job: write robot.toml_text to a file beside the URDF and pass its path",
                )
            });
        }
        let text: PathBuf = obj
            .extract()
            .map_err(|_| BadInput::new_err("robot: a TOML path, \"bundled:<name>\" or a Robot"))?;
        source_of_text(&text.to_string_lossy())
    }

    /// The postures of `q`: one (dof,) or a batch (m, dof); the values, the batch size
    /// (`None` for one posture) and the left arm's joint count.
    fn postures(&self, q: &Bound<'_, PyAny>) -> PyResult<(Vec<f64>, Option<usize>, usize)> {
        let (v, shape) = float_array(q, "q")?;
        let n = self.robot.left.chain.dof();
        let total = n + self.robot.right.chain.dof();
        let batch = match shape[..] {
            [d] if d == total => None,
            [m, d] if d == total => Some(m),
            _ => {
                return Err(BadInput::new_err(format!(
                    "q must be ({total},) or (m, {total}): the left arm's {n} joints then the right arm's; got shape {shape:?}"
                )))
            }
        };
        if let Some(k) = v.iter().position(|x| !x.is_finite()) {
            return Err(BadInput::new_err(format!(
                "q holds {} at index {k}: not finite",
                v[k]
            )));
        }
        Ok((v, batch, n))
    }

    /// Both tips' states at each posture of `q`, handed to `each` (with the Jacobians when
    /// `jacobian`); the batch size (`None`: one posture).
    fn for_each_state(
        &self,
        q: &Bound<'_, PyAny>,
        jacobian: bool,
        mut each: impl FnMut(&ChainState, &ChainState),
    ) -> PyResult<Option<usize>> {
        let (q, batch, n) = self.postures(q)?;
        let total = n + self.robot.right.chain.dof();
        let mut st = [self.robot.left.chain.state(), self.robot.right.chain.state()];
        for values in q.chunks_exact(total) {
            for (i, (side, part)) in [(Side::Left, &values[..n]), (Side::Right, &values[n..])]
                .into_iter()
                .enumerate()
            {
                let chain = &self.robot.arm(side).chain;
                let r = if jacobian {
                    chain.forward_with_jacobian(part, &mut st[i])
                } else {
                    chain.forward(part, &mut st[i])
                };
                r.map_err(robot_error)?;
            }
            each(&st[0], &st[1]);
        }
        Ok(batch)
    }
}

/// `values` as one array of shape `inner`, or of a batch of them: (m, *inner).
fn stacked<'py>(
    py: Python<'py>,
    values: Vec<f64>,
    batch: Option<usize>,
    inner: &[usize],
) -> PyResult<Bound<'py, PyAny>> {
    let shape: Vec<usize> = batch.into_iter().chain(inner.iter().copied()).collect();
    array(py, values, &shape)
}

fn source_of_text(text: &str) -> PyResult<RobotSource> {
    let cwd = std::env::current_dir().unwrap_or_default();
    RobotSource::parse(&cwd, text).map_err(|e| BadInput::new_err(e.to_string()))
}

/// A tip's pose as the rows of its 4×4 homogeneous transform, appended to `out`.
fn push_pose(out: &mut Vec<f64>, s: &ChainState) {
    let m = s.tip_pose().to_homogeneous();
    // nalgebra is column-major; numpy's rows are the matrix's rows.
    out.extend((0..4).flat_map(|r| (0..4).map(move |c| m[(r, c)])));
}

/// A tip's 6 × n Jacobian, row by row, appended to `out`.
fn push_jacobian(out: &mut Vec<f64>, s: &ChainState) {
    let j = &s.jacobian;
    out.extend((0..6).flat_map(|r| (0..j.ncols()).map(move |c| j[(r, c)])));
}

#[pymethods]
impl Robot {
    /// `Robot(config=None)`: a TOML path, `"bundled:dual_anthro"` / `"bundled:dual_panda"`, or
    /// `None` for the bundled anthropomorphic pair. Raises `BadInput` when it does not load.
    #[new]
    #[pyo3(signature = (config=None))]
    fn new(py: Python<'_>, config: Option<PathBuf>) -> PyResult<Self> {
        let source = match config {
            None => RobotSource::default(),
            Some(p) => source_of_text(&p.to_string_lossy())?,
        };
        let toml = match &source {
            RobotSource::File(p) => std::fs::read_to_string(p).unwrap_or_default(),
            RobotSource::Bundled(_) => String::new(),
        };
        let load = source.clone();
        let robot = run_detached(py, move || load.load())?.map_err(robot_error)?;
        Ok(Self {
            robot: Arc::new(robot),
            source: Some(source),
            toml,
        })
    }

    /// A robot from a URDF and its arms' base and tip links (the rest as a TOML naming only
    /// those would have it: inferred shoulders, default limits). For kinematics and checks; a
    /// job needs a TOML file (`toml_text` is one).
    #[staticmethod]
    #[pyo3(signature = (urdf, left_base, left_tip, right_base, right_tip, name=None))]
    fn from_urdf(
        urdf: PathBuf,
        left_base: &str,
        left_tip: &str,
        right_base: &str,
        right_tip: &str,
        name: Option<&str>,
    ) -> PyResult<Self> {
        let urdf = std::fs::canonicalize(&urdf).unwrap_or(urdf);
        let name = name.map_or_else(
            || {
                urdf.file_stem()
                    .map_or("robot".into(), |s| s.to_string_lossy().into_owned())
            },
            str::to_string,
        );
        let mut doc = toml::Table::new();
        doc.insert("name".into(), name.into());
        doc.insert("urdf".into(), urdf.display().to_string().into());
        for (side, base, tip) in [("left", left_base, left_tip), ("right", right_base, right_tip)] {
            let mut arm = toml::Table::new();
            arm.insert("base".into(), base.into());
            arm.insert("tip".into(), tip.into());
            doc.insert(side.into(), arm.into());
        }
        let text = toml::to_string(&doc).map_err(|e| crate::Error::new_err(e.to_string()))?;
        let at = urdf.parent().unwrap_or(Path::new(".")).join("from_urdf.toml");
        let config = RobotConfig::from_str_at(&text, &at).map_err(robot_error)?;
        let model = RobotModel::from_file(&config.urdf).map_err(robot_error)?;
        let robot = DualArm::new(model, config, &at).map_err(robot_error)?;
        Ok(Self {
            robot: Arc::new(robot),
            source: None,
            toml: text,
        })
    }

    /// The robot's name.
    #[getter]
    fn name(&self) -> String {
        self.robot.config.name.clone()
    }

    /// The TOML text it was read from, or (from a URDF) one that gives the same robot.
    #[getter]
    fn toml_text(&self) -> String {
        self.toml.clone()
    }

    /// The arms' joints, left then right.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.robot.joints().map(|j| j.name.clone()).collect()
    }

    /// Joints per arm: `(left, right)`.
    #[getter]
    fn dof(&self) -> (usize, usize) {
        (self.robot.left.chain.dof(), self.robot.right.chain.dof())
    }

    /// The base and tip links: `((left_base, left_tip), (right_base, right_tip))`.
    #[getter]
    fn links(&self) -> ((String, String), (String, String)) {
        let arm = |s: Side| {
            let c = &self.robot.arm(s).chain;
            (c.base_link().to_string(), c.tip_link().to_string())
        };
        (arm(Side::Left), arm(Side::Right))
    }

    /// The limits a written trajectory stays within, per joint of `joint_names`: a dict of
    /// arrays `lower`, `upper` (NaN where unlimited), `velocity`, `acceleration`, `jerk`.
    #[getter]
    fn limits<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let l = self.robot.timing_limits();
        let d = PyDict::new(py);
        let n = l.len();
        let col = |f: &dyn Fn(&bimanual::trajectory::Limits) -> f64| l.iter().map(f).collect::<Vec<_>>();
        d.set_item("lower", array(py, col(&|x| x.lower.unwrap_or(f64::NAN)), &[n])?)?;
        d.set_item("upper", array(py, col(&|x| x.upper.unwrap_or(f64::NAN)), &[n])?)?;
        d.set_item("velocity", array(py, col(&|x| x.velocity), &[n])?)?;
        d.set_item("acceleration", array(py, col(&|x| x.acceleration), &[n])?)?;
        d.set_item("jerk", array(py, col(&|x| x.jerk), &[n])?)?;
        Ok(d)
    }

    /// The rest posture, shape (dof,).
    #[getter]
    fn rest<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let r = self.robot.rest_posture();
        let n = r.len();
        array(py, r, &[n])
    }

    /// The tips' poses at `q`: `(left, right)`, each a 4×4 homogeneous transform in the root
    /// frame; for a batch `q` of shape (m, dof), each (m, 4, 4).
    fn fk<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let (mut l, mut r) = (Vec::new(), Vec::new());
        let batch = self.for_each_state(q, false, |a, b| {
            push_pose(&mut l, a);
            push_pose(&mut r, b);
        })?;
        Ok((stacked(py, l, batch, &[4, 4])?, stacked(py, r, batch, &[4, 4])?))
    }

    /// The tips' geometric Jacobians at `q`: `(left, right)`, 6 × (that arm's joints), rows
    /// `[vx, vy, vz, wx, wy, wz]` of the tip origin in the root frame's axes, columns in that
    /// arm's `joint_names` order; for a batch `q` of shape (m, dof), each (m, 6, n).
    fn jacobians<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let (mut l, mut r) = (Vec::new(), Vec::new());
        let batch = self.for_each_state(q, true, |a, b| {
            push_jacobian(&mut l, a);
            push_jacobian(&mut r, b);
        })?;
        let (nl, nr) = self.dof();
        Ok((stacked(py, l, batch, &[6, nl])?, stacked(py, r, batch, &[6, nr])?))
    }

    /// The kinematic consistency report of `bimanual check --robot --json`, as a dict.
    #[pyo3(signature = (samples=200, seed=1))]
    fn check<'py>(&self, py: Python<'py>, samples: usize, seed: u64) -> PyResult<Bound<'py, PyAny>> {
        let robot = Arc::clone(&self.robot);
        let report = run_detached(py, move || check_dual_arm(&robot, samples, seed))?.map_err(robot_error)?;
        to_python(py, &report)
    }

    fn __repr__(&self) -> String {
        let (l, r) = self.dof();
        format!("Robot({:?}, {l} + {r} joints)", self.name())
    }
}
