//! `Recording`: a demonstration's arm points over time, read from a file or given as arrays.

use std::path::PathBuf;

use bimanual::arms::{ArmPoint, Side};
use bimanual::skeleton::{self, ArmJoint, Format, Frame, JointSample, Tracking};
use pyo3::prelude::*;

use crate::{array, float_array, BadInput};

/// The sides and points in the order of the arrays' axes 1 and 2.
const SIDES: [Side; 2] = [Side::Left, Side::Right];
const POINTS: [ArmPoint; 3] = [ArmPoint::Shoulder, ArmPoint::Elbow, ArmPoint::Wrist];

/// The largest coordinate a recording may hold (m), as the readers refuse beyond it.
const MAX_COORDINATE: f64 = 100.0;

/// A recording: both arms' shoulder, elbow and wrist over time, in the camera's frame (m).
///
/// `Recording(times, joints, tracked=None, source="python")` builds one from arrays:
/// `times` (n,) in s, strictly increasing; `joints` (n, 2, 3, 3): side (left, right) × point
/// (shoulder, elbow, wrist) × xyz, NaN where a joint was not seen; `tracked` (n, 2, 3) bool,
/// `False` for an inferred joint (default: all tracked). Recordings built so are reported
/// as format `csv`.
#[pyclass(module = "bimanual", frozen)]
#[derive(Debug, Clone)]
pub(crate) struct Recording {
    pub(crate) inner: skeleton::Recording,
}

/// The format's name as `--format` spells it.
pub(crate) fn format_name(f: Format) -> &'static str {
    match f {
        Format::Ntu => "ntu",
        Format::Msrc12 => "msrc12",
        Format::MsrDaily => "msr-daily",
        Format::Pku => "pku",
        Format::Azure => "azure",
        Format::Csv => "csv",
    }
}

/// `--format`'s names, read back.
pub(crate) fn parse_format(name: Option<&str>) -> PyResult<Option<Format>> {
    let Some(name) = name else { return Ok(None) };
    let all = [
        Format::Ntu,
        Format::Msrc12,
        Format::MsrDaily,
        Format::Pku,
        Format::Azure,
        Format::Csv,
    ];
    all.into_iter()
        .find(|f| format_name(*f) == name.to_ascii_lowercase().replace('_', "-"))
        .map(Some)
        .ok_or_else(|| {
            BadInput::new_err(format!(
                "format {name:?}: one of {}",
                all.map(format_name).join(", ")
            ))
        })
}

#[pymethods]
impl Recording {
    #[new]
    #[pyo3(signature = (times, joints, tracked=None, source="python"))]
    fn new(
        times: &Bound<'_, PyAny>,
        joints: &Bound<'_, PyAny>,
        tracked: Option<&Bound<'_, PyAny>>,
        source: &str,
    ) -> PyResult<Self> {
        let (t, tshape) = float_array(times, "times")?;
        let (j, jshape) = float_array(joints, "joints")?;
        let n = t.len();
        if tshape.len() != 1 || jshape != [n, 2, 3, 3] {
            return Err(BadInput::new_err(format!(
                "times must be (n,) and joints (n, 2, 3, 3); got {tshape:?} and {jshape:?}"
            )));
        }
        let flags = match tracked {
            None => vec![1.0; n * 6],
            Some(obj) => {
                let (f, fshape) = float_array(obj, "tracked")?;
                if fshape != [n, 2, 3] {
                    return Err(BadInput::new_err(format!(
                        "tracked must be (n, 2, 3) like joints without xyz; got {fshape:?}"
                    )));
                }
                f
            }
        };
        for k in 0..n {
            if !t[k].is_finite() || (k > 0 && t[k] <= t[k - 1]) {
                return Err(BadInput::new_err(format!(
                    "times[{k}] = {}: time stamps must be finite and strictly increasing",
                    t[k]
                )));
            }
        }
        let mut frames = Vec::with_capacity(n);
        for k in 0..n {
            let mut frame = Frame::default();
            for (s, &side) in SIDES.iter().enumerate() {
                for (p, &point) in POINTS.iter().enumerate() {
                    let i = ((k * 2 + s) * 3 + p) * 3;
                    let xyz = [j[i], j[i + 1], j[i + 2]];
                    if xyz.iter().any(|v| v.is_nan()) {
                        continue;
                    }
                    if let Some(v) = xyz.iter().find(|v| v.abs() > MAX_COORDINATE) {
                        return Err(BadInput::new_err(format!(
                            "joints[{k}, {s}, {p}] holds {v}: coordinates are metres, at most {MAX_COORDINATE} (NaN where a joint is not seen)"
                        )));
                    }
                    frame.joints[ArmJoint::of(side, point).index()] = Some(JointSample {
                        position: xyz,
                        tracking: if flags[(k * 2 + s) * 3 + p] != 0.0 {
                            Tracking::Tracked
                        } else {
                            Tracking::Inferred
                        },
                    });
                }
            }
            frames.push(frame);
        }
        Ok(Self {
            inner: skeleton::Recording {
                source: PathBuf::from(source),
                format: Format::Csv,
                times: t,
                frames,
            },
        })
    }

    /// Time stamps (s) from 0, shape (n,).
    #[getter]
    fn times<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        array(py, self.inner.times.clone(), &[self.inner.times.len()])
    }

    /// Positions (m), shape (n, 2, 3, 3): side (left, right) × point (shoulder, elbow, wrist)
    /// × xyz; NaN where the joint was not seen.
    #[getter]
    fn joints<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let mut v = Vec::with_capacity(self.inner.len() * 18);
        for f in &self.inner.frames {
            for side in SIDES {
                for point in POINTS {
                    let p = f
                        .get(ArmJoint::of(side, point))
                        .map_or([f64::NAN; 3], |s| s.position);
                    v.extend_from_slice(&p);
                }
            }
        }
        array(py, v, &[self.inner.len(), 2, 3, 3])
    }

    /// Whether each joint was tracked (measured), shape (n, 2, 3) bool; `False` where it was
    /// inferred by the sensor's tracker or not seen.
    #[getter]
    fn tracked<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v: Vec<f64> = self
            .inner
            .frames
            .iter()
            .flat_map(|f| {
                SIDES.into_iter().flat_map(move |side| {
                    POINTS.into_iter().map(move |point| {
                        let s = f.get(ArmJoint::of(side, point));
                        f64::from(u8::from(s.is_some_and(|s| s.tracking == Tracking::Tracked)))
                    })
                })
            })
            .collect();
        array(py, v, &[self.inner.len(), 2, 3])?.call_method1("astype", ("bool",))
    }

    /// The format it was read in (`ntu`, `msrc12`, `msr-daily`, `pku`, `azure`, `csv`).
    #[getter]
    fn format(&self) -> &'static str {
        format_name(self.inner.format)
    }

    /// The file it was read from (or the `source` it was given).
    #[getter]
    fn source(&self) -> String {
        self.inner.source.display().to_string()
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Recording({:?}, format={}, {} frames, {:.2} s)",
            self.source(),
            self.format(),
            self.inner.len(),
            self.inner.times.last().copied().unwrap_or(0.0)
        )
    }
}

/// Reads a recording (NTU `.skeleton`, MSRC-12, MSR Daily, PKU-MMD, Azure Kinect JSON, CSV),
/// the format detected from the file unless `format` names it; `body` picks an NTU body id or
/// a PKU person (0/1) other than the main one.
///
/// Raises `BadInput` for a missing or malformed file (the message names it and the line).
#[pyfunction]
#[pyo3(signature = (path, format=None, body=None))]
pub(crate) fn read_recording(path: PathBuf, format: Option<&str>, body: Option<u64>) -> PyResult<Recording> {
    let format = parse_format(format)?;
    skeleton::read_recording(&path, format, body)
        .map(|inner| Recording { inner })
        .map_err(|e| BadInput::new_err(e.to_string()))
}

/// The corrected human (one path per arm point) as a recording, every joint tracked.
pub(crate) fn from_paths(
    paths: &bimanual::arms::Skeleton<bimanual::dmp::Trajectory>,
    source: &str,
) -> Recording {
    let times = paths.left.shoulder.times.clone();
    let frames = (0..times.len())
        .map(|k| {
            let mut frame = Frame::default();
            for (side, point, path) in paths.points() {
                let p = path.position(k);
                frame.joints[ArmJoint::of(side, point).index()] = Some(JointSample {
                    position: [p[0], p[1], p[2]],
                    tracking: Tracking::Tracked,
                });
            }
            frame
        })
        .collect();
    Recording {
        inner: skeleton::Recording {
            source: PathBuf::from(source),
            format: Format::Csv,
            times,
            frames,
        },
    }
}
