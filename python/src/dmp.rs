//! `Dmp`: the crate's Dynamic Movement Primitive alone, for users who only want DMPs.

use bimanual::dmp::{Demo, DmpSettings, Rollout};
use pyo3::prelude::*;

use crate::{array, float_array, BadInput};

/// A Dynamic Movement Primitive of any dimension (the paper's eqs. 1–4: `τ v̇ = α_z(β_z(g − x)
/// − v) + f(s)`, `τ ẋ = v`, `τ ṡ = −γ s`, the forcing term a normalised sum of Gaussian
/// basis functions learned by locally weighted regression). `Dmp.learn(...)` fits one;
/// `rollout(...)` integrates it exactly per step (the crate's discretisation).
#[pyclass(module = "bimanual", frozen)]
#[derive(Debug)]
pub(crate) struct Dmp {
    inner: bimanual::dmp::Dmp,
    /// The demonstrations' step (s): `rollout`'s default `dt`.
    dt: f64,
}

fn dmp_error(e: bimanual::dmp::DmpError) -> PyErr {
    BadInput::new_err(e.to_string())
}

#[pymethods]
impl Dmp {
    /// Learns from `demos`, a list of (n_i, d) arrays (or one array), sampled every `dt` s or
    /// at `times` (a list of (n_i,) arrays, s). Each demonstration has its own duration (its
    /// `τ`), start and goal; the DMP keeps their means. `weights`: per-sample confidences in
    /// (0, 1] (a list of (n_i,) arrays). `beta_z` defaults to `alpha_z / 4` (critically
    /// damped); `scale_forcing` scales the forcing term by `(g − x0)`.
    #[staticmethod]
    #[pyo3(signature = (
        demos, dt=None, *, times=None, weights=None, n_basis=50, alpha_z=25.0, beta_z=None,
        gamma=0.7, scale_forcing=false
    ))]
    #[allow(clippy::too_many_arguments)]
    fn learn(
        py: Python<'_>,
        demos: &Bound<'_, PyAny>,
        dt: Option<f64>,
        times: Option<Vec<Bound<'_, PyAny>>>,
        weights: Option<Vec<Bound<'_, PyAny>>>,
        n_basis: usize,
        alpha_z: f64,
        beta_z: Option<f64>,
        gamma: f64,
        scale_forcing: bool,
    ) -> PyResult<Self> {
        let list: Vec<Bound<'_, PyAny>> = match float_array(demos, "demos") {
            // One (n, d) array.
            Ok((_, shape)) if shape.len() == 2 => vec![demos.clone()],
            _ => demos.try_iter()?.collect::<PyResult<_>>()?,
        };
        let mut data = Vec::with_capacity(list.len());
        let mut dim = None;
        for (i, d) in list.iter().enumerate() {
            let (v, shape) = float_array(d, &format!("demos[{i}]"))?;
            let (n, d) = match shape[..] {
                [n, d] => (n, d),
                [n] => (n, 1),
                _ => {
                    return Err(BadInput::new_err(format!(
                        "demos[{i}]: (n, d) array, got shape {shape:?}"
                    )))
                }
            };
            if *dim.get_or_insert(d) != d {
                return Err(BadInput::new_err(format!(
                    "demos[{i}] has {d} dimensions, demos[0] {}",
                    dim.unwrap_or(0)
                )));
            }
            data.push((v, n));
        }
        let dim = dim.ok_or_else(|| BadInput::new_err("demos: no demonstration"))?;
        let stamps: Vec<Vec<f64>> = match (&times, dt) {
            (Some(ts), _) => {
                if ts.len() != data.len() {
                    return Err(BadInput::new_err(format!(
                        "times: {} arrays for {} demonstrations",
                        ts.len(),
                        data.len()
                    )));
                }
                ts.iter()
                    .enumerate()
                    .map(|(i, t)| float_array(t, &format!("times[{i}]")).map(|(v, _)| v))
                    .collect::<PyResult<_>>()?
            }
            (None, Some(dt)) if dt.is_finite() && dt > 0.0 => data
                .iter()
                .map(|(_, n)| (0..*n).map(|k| k as f64 * dt).collect())
                .collect(),
            (None, Some(dt)) => return Err(BadInput::new_err(format!("dt = {dt}: must be positive"))),
            (None, None) => return Err(BadInput::new_err("give dt (s) or times")),
        };
        let confidences: Option<Vec<Vec<f64>>> = weights
            .map(|ws| {
                ws.iter()
                    .enumerate()
                    .map(|(i, w)| float_array(w, &format!("weights[{i}]")).map(|(v, _)| v))
                    .collect::<PyResult<_>>()
            })
            .transpose()?;
        if confidences.as_ref().is_some_and(|c| c.len() != data.len()) {
            return Err(BadInput::new_err("weights: one array per demonstration"));
        }
        let step = match dt {
            Some(dt) => dt,
            None => {
                // The mean step of all demonstrations.
                let (span, steps) = stamps.iter().fold((0.0, 0usize), |(s, n), t| {
                    (
                        s + t.last().unwrap_or(&0.0) - t.first().unwrap_or(&0.0),
                        n + t.len().saturating_sub(1),
                    )
                });
                span / steps.max(1) as f64
            }
        };
        let settings = DmpSettings {
            alpha_z,
            beta_z: beta_z.unwrap_or(alpha_z / 4.0),
            gamma,
            n_basis,
            scale_forcing,
        };
        let inner = py.detach(|| {
            let refs: Vec<Demo<'_>> = data
                .iter()
                .zip(&stamps)
                .enumerate()
                .map(|(i, ((v, _), t))| Demo {
                    times: t,
                    positions: v,
                    weights: confidences.as_ref().map(|c| c[i].as_slice()),
                })
                .collect();
            bimanual::dmp::Dmp::learn(&refs, dim, settings)
        });
        Ok(Self {
            inner: inner.map_err(dmp_error)?,
            dt: step,
        })
    }

    /// Rolls out from `start` to `goal` (arrays of (d,); default the demonstrations' means)
    /// with temporal scaling `tau` (s; default their mean duration) every `dt` s (default the
    /// demonstrations' step) for `duration` s (default `tau`). Returns `(times (m,), y (m, d),
    /// yd (m, d), ydd (m, d))`.
    #[pyo3(signature = (start=None, goal=None, tau=None, dt=None, duration=None))]
    #[allow(clippy::type_complexity)]
    fn rollout<'py>(
        &self,
        py: Python<'py>,
        start: Option<&Bound<'py, PyAny>>,
        goal: Option<&Bound<'py, PyAny>>,
        tau: Option<f64>,
        dt: Option<f64>,
        duration: Option<f64>,
    ) -> PyResult<(
        Bound<'py, PyAny>,
        Bound<'py, PyAny>,
        Bound<'py, PyAny>,
        Bound<'py, PyAny>,
    )> {
        let vector = |v: Option<&Bound<'py, PyAny>>, default: &[f64], what: &str| -> PyResult<Vec<f64>> {
            match v.filter(|v| !v.is_none()) {
                None => Ok(default.to_vec()),
                Some(v) => float_array(v, what).map(|(v, _)| v),
            }
        };
        let tau = tau.unwrap_or(self.inner.tau);
        let plan = Rollout {
            start: vector(start, &self.inner.start, "start")?,
            goal: vector(goal, &self.inner.goal, "goal")?,
            tau,
            dt: dt.unwrap_or(self.dt),
            duration: duration.unwrap_or(tau),
        };
        let t = py.detach(|| self.inner.rollout(&plan)).map_err(dmp_error)?;
        let (m, d) = (t.len(), t.dim);
        Ok((
            array(py, t.times, &[m])?,
            array(py, t.positions, &[m, d])?,
            array(py, t.velocities, &[m, d])?,
            array(py, t.accelerations, &[m, d])?,
        ))
    }

    /// Values per sample.
    #[getter]
    fn dim(&self) -> usize {
        self.inner.dim
    }

    /// The default temporal scaling: the demonstrations' mean duration (s).
    #[getter]
    fn tau(&self) -> f64 {
        self.inner.tau
    }

    /// The demonstrations' step (s), `rollout`'s default `dt`.
    #[getter]
    fn dt(&self) -> f64 {
        self.dt
    }

    /// The demonstrations' mean start, shape (d,).
    #[getter]
    fn start<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        array(py, self.inner.start.clone(), &[self.inner.dim])
    }

    /// The demonstrations' mean goal, shape (d,).
    #[getter]
    fn goal<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        array(py, self.inner.goal.clone(), &[self.inner.dim])
    }

    /// The forcing term's weights, shape (n_basis, d).
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let nb = self.inner.weights.len() / self.inner.dim.max(1);
        array(py, self.inner.weights.clone(), &[nb, self.inner.dim])
    }

    fn __repr__(&self) -> String {
        format!(
            "Dmp(dim={}, n_basis={}, tau={:.3} s)",
            self.inner.dim, self.inner.settings.n_basis, self.inner.tau
        )
    }
}
