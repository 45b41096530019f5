//! Python bindings of `bimanual`: the same library, not a re-implementation. Recordings,
//! trajectories and the robot's kinematics go in and out as numpy arrays; a job's report is a
//! `dict` equal to the `report.json` the CLI writes; bad input raises [`BadInput`] with the
//! CLI's message, anything else [`Error`]. A result that misses its tolerances is returned
//! (its `verdict.ok` is `False`), not raised.
//!
//! The long calls (a retargeting, a correction, learning, a generated carry, writing the
//! outputs, a robot's check) run on a worker thread while the calling thread waits without
//! the GIL, so Python threads run jobs in parallel; the waiting thread checks for signals every
//! 50 ms, so Ctrl-C raises `KeyboardInterrupt` at once, and cancels the job
//! ([`bimanual::pipeline::Cancel`]): a retargeting or a generated carry stops at its next
//! tracked step; the shorter calls finish in the background and their result is dropped.

mod dmp;
mod jobs;
mod recording;
mod robot;

use std::sync::mpsc::{channel, RecvTimeoutError};
use std::time::Duration;

use bimanual::pipeline::Cancel;
use numpy::ndarray::IxDyn;
use numpy::{PyArrayDyn, PyArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;

create_exception!(
    bimanual,
    Error,
    PyException,
    "A failure that is not the input's fault (the CLI exits 1 on it)."
);
create_exception!(
    bimanual,
    BadInput,
    Error,
    "Bad input: a missing or malformed file, an unknown joint or link, a setting out of range (the CLI exits 2 on it). The message is the CLI's."
);

create_exception!(
    bimanual,
    Unreachable,
    Error,
    "A request the robot cannot carry out: a generated carry puts a hand beyond its arm's reach, refused before tracking (the CLI exits 3 on it, writing only report.json). The message is the CLI's."
);

/// How often the waiting thread looks for a signal (Ctrl-C).
const SIGNAL_POLL: Duration = Duration::from_millis(50);

/// The worker's stack: the pipeline runs on the CLI's main thread (8 MiB); a spawned thread's
/// default is 2 MiB.
const WORKER_STACK: usize = 16 << 20;

/// Runs `work` on a worker thread while this thread waits without the GIL, checking for
/// signals (see the module docs).
pub(crate) fn run_detached<T: Send + 'static>(
    py: Python<'_>,
    work: impl FnOnce() -> T + Send + 'static,
) -> PyResult<T> {
    run_cancellable(py, |_| work())
}

/// [`run_detached`] with the job's cancellation, cancelled when a signal's handler raises
/// (Ctrl-C).
pub(crate) fn run_cancellable<T: Send + 'static>(
    py: Python<'_>,
    work: impl FnOnce(&Cancel) -> T + Send + 'static,
) -> PyResult<T> {
    let cancel = Cancel::default();
    let asked = cancel.clone();
    let work = move || work(&asked);
    let (tx, rx) = channel();
    std::thread::Builder::new()
        .name("bimanual-job".into())
        .stack_size(WORKER_STACK)
        .spawn(move || {
            // The receiver is gone only after an interrupt: nobody wants the result then.
            let _ = tx.send(work());
        })
        .map_err(|e| Error::new_err(format!("cannot start the job's thread: {e}")))?;
    py.detach(move || loop {
        match rx.recv_timeout(SIGNAL_POLL) {
            Ok(v) => return Ok(v),
            Err(RecvTimeoutError::Timeout) => {
                if let Err(e) = Python::attach(|py| py.check_signals()) {
                    cancel.cancel();
                    return Err(e);
                }
            }
            Err(RecvTimeoutError::Disconnected) => {
                return Err(Error::new_err(
                    "the job's thread ended without a result (a panic inside bimanual: please report it)",
                ))
            }
        }
    })
}

/// The library's error as the exception the CLI's exit status corresponds to.
pub(crate) fn pipeline_error(e: bimanual::pipeline::PipelineError) -> PyErr {
    if e.is_miss() {
        Unreachable::new_err(e.to_string())
    } else if e.is_bad_input() {
        BadInput::new_err(e.to_string())
    } else {
        Error::new_err(e.to_string())
    }
}

/// A robot that does not load, or a name it does not know: bad input.
pub(crate) fn robot_error(e: bimanual::robot::RobotError) -> PyErr {
    BadInput::new_err(e.to_string())
}

/// A serde value as the Python object `json.loads` makes of it (a report as a `dict`).
pub(crate) fn to_python<'py>(py: Python<'py>, value: &impl serde::Serialize) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value).map_err(|e| Error::new_err(format!("cannot serialise: {e}")))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// Any array-like as contiguous float64 values and their shape. A contiguous float64 numpy
/// array is read directly (the fast path of `Robot.fk`); anything else goes through
/// `numpy.ascontiguousarray` first.
pub(crate) fn float_array(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<(Vec<f64>, Vec<usize>)> {
    if let Ok(a) = obj.cast::<PyArrayDyn<f64>>() {
        let ro = a.readonly();
        if let Ok(values) = ro.as_slice() {
            return Ok((values.to_vec(), ro.as_array().shape().to_vec()));
        }
    }
    let np = obj.py().import("numpy")?;
    let a = np
        .call_method1("ascontiguousarray", (obj, "float64"))
        .map_err(|e| BadInput::new_err(format!("{what}: not an array of numbers ({e})")))?;
    let a = a.cast_into::<PyArrayDyn<f64>>()?;
    let ro = a.readonly();
    let shape = ro.as_array().shape().to_vec();
    let data = ro
        .as_slice()
        .map_err(|e| Error::new_err(format!("{what}: {e}")))?
        .to_vec();
    Ok((data, shape))
}

/// `values` as a new numpy array of `shape` (one allocation, numpy's own).
pub(crate) fn array<'py>(py: Python<'py>, values: Vec<f64>, shape: &[usize]) -> PyResult<Bound<'py, PyAny>> {
    if shape.iter().product::<usize>() != values.len() {
        return Err(Error::new_err(format!(
            "{} values for an array of shape {shape:?}",
            values.len()
        )));
    }
    let a = PyArrayDyn::<f64>::zeros(py, IxDyn(shape), false);
    // SAFETY: the array was created just above and is not shared yet; it is C-contiguous.
    unsafe { a.as_slice_mut() }
        .map_err(|e| Error::new_err(e.to_string()))?
        .copy_from_slice(&values);
    Ok(a.into_any())
}

/// Constrained DMPs for two-arm Kinect demonstrations, retargeted to dual-arm URDF robots:
/// the Rust library `bimanual`, from Python. Units: metres, radians, seconds.
#[pymodule]
#[pyo3(name = "bimanual")]
fn bimanual_py(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("Error", py.get_type::<Error>())?;
    m.add("BadInput", py.get_type::<BadInput>())?;
    m.add("Unreachable", py.get_type::<Unreachable>())?;
    m.add_class::<recording::Recording>()?;
    m.add_function(wrap_pyfunction!(recording::read_recording, m)?)?;
    m.add_class::<robot::Robot>()?;
    m.add_class::<jobs::Trajectory>()?;
    m.add_class::<jobs::Verdict>()?;
    m.add_class::<jobs::JobOutput>()?;
    m.add_class::<jobs::HumanOutput>()?;
    m.add_class::<jobs::Skill>()?;
    m.add_function(wrap_pyfunction!(jobs::retarget, m)?)?;
    m.add_function(wrap_pyfunction!(jobs::correct, m)?)?;
    m.add_function(wrap_pyfunction!(jobs::learn, m)?)?;
    m.add_function(wrap_pyfunction!(jobs::check_trajectory, m)?)?;
    m.add_class::<dmp::Dmp>()?;
    Ok(())
}
