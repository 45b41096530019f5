//! Cubic splines on non-uniform knots, any number of dimensions, with positions, velocities
//! and accelerations. C² by construction: the second derivatives `M_k` at the knots solve the
//! tridiagonal system `h_{k-1} M_{k-1} + 2(h_{k-1}+h_k) M_k + h_k M_{k+1} = 6(Δ_k − Δ_{k-1})`
//! (`Δ_k` the slope of segment k), closed by natural (`M = 0`) or clamped (given end slopes)
//! ends.
//!
//! Written by hand: the `splines` crate has no natural or clamped cubic on non-uniform knots,
//! and this is one Thomas-algorithm solve.
//!
//! Used by the BLF's referring paths, the correction, the resampling of the corrected paths to
//! the job's rate ([`resample_paths`]) and the time parameterisation of the joint path.

use serde::{Deserialize, Serialize};

use crate::arms::Skeleton;
use crate::dmp::Trajectory;
use crate::Real;

/// How the spline ends.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum SplineEnds {
    /// Zero second derivative at both ends.
    Natural,
    /// Given first derivatives at the first and last knot (one value per dimension each).
    Clamped {
        /// Slope at the first knot.
        start: Vec<Real>,
        /// Slope at the last knot.
        end: Vec<Real>,
    },
}

/// Why a spline could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SplineError {
    /// Fewer than two knots. Give at least two.
    #[error("a spline needs at least 2 knots, got {0}")]
    TooFewKnots(usize),
    /// Knots that do not increase strictly.
    #[error("spline knots must increase strictly (knot {0})")]
    KnotOrder(usize),
    /// Values not `knots × dim`, or end slopes of the wrong dimension.
    #[error("spline data has the wrong length: expected {expected}, got {got}")]
    Dimension {
        /// The length the spline needs.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// NaN or infinity in knots or values.
    #[error("spline data is not finite at knot {0}")]
    NonFinite(usize),
}

/// A cubic spline `ℝ → ℝ^dim`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CubicSpline {
    dim: usize,
    knots: Vec<Real>,
    values: Vec<Real>,
    /// Second derivatives at the knots, `knots × dim`.
    second: Vec<Real>,
}

impl CubicSpline {
    /// Interpolates `values` (`knots × dim`, row-major) at `knots`.
    ///
    /// # Errors
    /// Fewer than two knots, knots not increasing, wrong lengths, NaN.
    pub fn new(knots: &[Real], values: &[Real], dim: usize, ends: &SplineEnds) -> Result<Self, SplineError> {
        let n = knots.len();
        if n < 2 {
            return Err(SplineError::TooFewKnots(n));
        }
        if values.len() != n * dim {
            return Err(SplineError::Dimension {
                expected: n * dim,
                got: values.len(),
            });
        }
        for k in 0..n {
            if !knots[k].is_finite() || values[k * dim..(k + 1) * dim].iter().any(|v| !v.is_finite()) {
                return Err(SplineError::NonFinite(k));
            }
            if k > 0 && knots[k] <= knots[k - 1] {
                return Err(SplineError::KnotOrder(k));
            }
        }
        if let SplineEnds::Clamped { start, end } = ends {
            if start.len() != dim || end.len() != dim {
                return Err(SplineError::Dimension {
                    expected: dim,
                    got: start.len().min(end.len()),
                });
            }
        }
        let h: Vec<Real> = knots.windows(2).map(|w| w[1] - w[0]).collect();
        let mut second = vec![0.0; n * dim];
        // Tridiagonal rows: a (sub), b (diag), c (super), r (rhs), per dimension.
        let (mut a, mut b, mut c, mut r) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for d in 0..dim {
            let y = |k: usize| values[k * dim + d];
            let slope = |k: usize| (y(k + 1) - y(k)) / h[k];
            for k in 1..n - 1 {
                a[k] = h[k - 1];
                b[k] = 2.0 * (h[k - 1] + h[k]);
                c[k] = h[k];
                r[k] = 6.0 * (slope(k) - slope(k - 1));
            }
            match ends {
                SplineEnds::Natural => {
                    b[0] = 1.0;
                    c[0] = 0.0;
                    r[0] = 0.0;
                    a[n - 1] = 0.0;
                    b[n - 1] = 1.0;
                    r[n - 1] = 0.0;
                }
                SplineEnds::Clamped { start, end } => {
                    b[0] = 2.0 * h[0];
                    c[0] = h[0];
                    r[0] = 6.0 * (slope(0) - start[d]);
                    a[n - 1] = h[n - 2];
                    b[n - 1] = 2.0 * h[n - 2];
                    r[n - 1] = 6.0 * (end[d] - slope(n - 2));
                }
            }
            // Thomas algorithm (diagonally dominant: stable without pivoting).
            let mut cp = vec![0.0; n];
            let mut rp = vec![0.0; n];
            cp[0] = c[0] / b[0];
            rp[0] = r[0] / b[0];
            for k in 1..n {
                let m = b[k] - a[k] * cp[k - 1];
                cp[k] = if k < n - 1 { c[k] / m } else { 0.0 };
                rp[k] = (r[k] - a[k] * rp[k - 1]) / m;
            }
            second[(n - 1) * dim + d] = rp[n - 1];
            for k in (0..n - 1).rev() {
                second[k * dim + d] = rp[k] - cp[k] * second[(k + 1) * dim + d];
            }
        }
        Ok(Self {
            dim,
            knots: knots.to_vec(),
            values: values.to_vec(),
            second,
        })
    }

    /// Values per knot.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// First and last knot.
    pub fn domain(&self) -> (Real, Real) {
        (self.knots[0], self.knots[self.knots.len() - 1])
    }

    /// The knots (time stamps), increasing.
    pub fn knots(&self) -> &[Real] {
        &self.knots
    }

    /// The segment `k` with `knots[k] ≤ t < knots[k+1]`, clamped to the end segments.
    fn segment(&self, t: Real) -> usize {
        match self.knots.partition_point(|&x| x <= t) {
            0 => 0,
            p => (p - 1).min(self.knots.len() - 2),
        }
    }

    /// The third derivative at `t` (constant on each segment: `(M_{k+1} − M_k) / h_k`).
    pub fn third(&self, t: Real, out: &mut [Real]) {
        let k = self.segment(t);
        let h = self.knots[k + 1] - self.knots[k];
        let dim = self.dim;
        for (d, o) in out.iter_mut().enumerate().take(dim) {
            *o = (self.second[(k + 1) * dim + d] - self.second[k * dim + d]) / h;
        }
    }

    /// Position, velocity and acceleration at `t` into the three slices (each `dim` long).
    /// Outside the knots the end segments' cubics are continued.
    pub fn eval(&self, t: Real, pos: &mut [Real], vel: &mut [Real], acc: &mut [Real]) {
        let k = self.segment(t);
        let (t0, t1) = (self.knots[k], self.knots[k + 1]);
        let h = t1 - t0;
        let (u, w) = (t1 - t, t - t0);
        let dim = self.dim;
        for d in 0..dim {
            let (y0, y1) = (self.values[k * dim + d], self.values[(k + 1) * dim + d]);
            let (m0, m1) = (self.second[k * dim + d], self.second[(k + 1) * dim + d]);
            pos[d] = m0 * u * u * u / (6.0 * h)
                + m1 * w * w * w / (6.0 * h)
                + (y0 / h - m0 * h / 6.0) * u
                + (y1 / h - m1 * h / 6.0) * w;
            vel[d] = -m0 * u * u / (2.0 * h) + m1 * w * w / (2.0 * h) + (y1 - y0) / h - (m1 - m0) * h / 6.0;
            acc[d] = m0 * u / h + m1 * w / h;
        }
    }
}

/// Why paths could not be resampled.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ResampleError {
    /// The rate is not a positive finite number of hertz.
    #[error("the rate must be a positive number of Hz, got {0}")]
    Rate(Real),
    /// A path the spline rejects (too short, times not increasing, non-finite values).
    #[error(transparent)]
    Spline(#[from] SplineError),
}

/// The paths resampled at `rate` Hz from their first time stamp (`t₀ + k / rate` up to the
/// last one) by C² cubic splines through their samples, clamped to their end velocities when
/// they carry velocities (natural otherwise). For `--rate`: the robot's controller rate instead
/// of the demonstration's.
///
/// # Errors
/// A rate that is not positive and finite, or a path a spline cannot be built on.
pub fn resample_paths(
    paths: &Skeleton<Trajectory>,
    rate: Real,
) -> Result<Skeleton<Trajectory>, ResampleError> {
    if !(rate.is_finite() && rate > 0.0) {
        return Err(ResampleError::Rate(rate));
    }
    Skeleton::try_from_points(|side, point| resample_path(&paths[side][point], rate))
}

/// One path of [`resample_paths`].
fn resample_path(p: &Trajectory, rate: Real) -> Result<Trajectory, ResampleError> {
    {
        {
            let d = p.dim;
            let n = p.len();
            let ends = if p.velocities.len() == p.positions.len() && n > 0 {
                SplineEnds::Clamped {
                    start: p.velocities[..d].to_vec(),
                    end: p.velocities[(n - 1) * d..].to_vec(),
                }
            } else {
                SplineEnds::Natural
            };
            let spline = CubicSpline::new(&p.times, &p.positions, d, &ends)?;
            let (t0, t1) = spline.domain();
            // The small tolerance keeps the last sample when the duration is a whole number of
            // periods up to rounding.
            let count = ((t1 - t0) * rate * (1.0 + 1e-12)).floor() as usize + 1;
            let mut out = Trajectory {
                dim: d,
                times: Vec::with_capacity(count),
                positions: vec![0.0; count * d],
                velocities: vec![0.0; count * d],
                accelerations: vec![0.0; count * d],
            };
            for k in 0..count {
                let t = (t0 + k as Real / rate).min(t1);
                out.times.push(t);
                spline.eval(
                    t,
                    &mut out.positions[k * d..(k + 1) * d],
                    &mut out.velocities[k * d..(k + 1) * d],
                    &mut out.accelerations[k * d..(k + 1) * d],
                );
            }
            Ok(out)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn eval1(s: &CubicSpline, t: Real) -> (Real, Real, Real) {
        let (mut p, mut v, mut a) = ([0.0], [0.0], [0.0]);
        s.eval(t, &mut p, &mut v, &mut a);
        (p[0], v[0], a[0])
    }

    #[test]
    fn natural_spline_on_three_knots_by_hand() {
        // Knots 0, 1, 3 with values 0, 1, 0. Natural ends: M0 = M2 = 0 and
        // h0 M0 + 2(h0 + h1) M1 + h1 M2 = 6(Δ1 − Δ0): 6 M1 = 6(−1/2 − 1), so M1 = −3/2.
        let s = CubicSpline::new(&[0.0, 1.0, 3.0], &[0.0, 1.0, 0.0], 1, &SplineEnds::Natural).unwrap();
        // On [0, 1]: S(t) = M1 t³/6 + (1 − M1/6) t = −t³/4 + 5t/4.
        for t in [0.0, 0.25, 0.5, 1.0] {
            let (p, v, a) = eval1(&s, t);
            assert!((p - (-t * t * t / 4.0 + 1.25 * t)).abs() < 1e-15);
            assert!((v - (-0.75 * t * t + 1.25)).abs() < 1e-15);
            assert!((a - (-1.5 * t)).abs() < 1e-15);
        }
        // C² at the middle knot: both sides agree in value, slope and curvature.
        let (l, r) = (eval1(&s, 1.0 - 1e-9), eval1(&s, 1.0 + 1e-9));
        assert!((l.0 - r.0).abs() < 1e-8 && (l.1 - r.1).abs() < 1e-8 && (l.2 - r.2).abs() < 1e-8);
    }

    #[test]
    fn clamped_spline_reproduces_a_cubic_exactly() {
        // A cubic with its true end slopes is its own clamped spline, on any knots.
        let f = |t: Real| 2.0 * t * t * t - t * t + 0.5 * t - 3.0;
        let df = |t: Real| 6.0 * t * t - 2.0 * t + 0.5;
        let knots = [-1.0, -0.3, 0.1, 0.8, 2.0];
        let vals: Vec<Real> = knots.iter().map(|&t| f(t)).collect();
        let ends = SplineEnds::Clamped {
            start: vec![df(-1.0)],
            end: vec![df(2.0)],
        };
        let s = CubicSpline::new(&knots, &vals, 1, &ends).unwrap();
        for k in 0..=30 {
            let t = -1.0 + 3.0 * k as Real / 30.0;
            let (p, v, a) = eval1(&s, t);
            // Round-off of a 5 × 5 solve on O(10) values.
            assert!((p - f(t)).abs() < 1e-12, "{t}");
            assert!((v - df(t)).abs() < 1e-11);
            assert!((a - (12.0 * t - 2.0)).abs() < 1e-10);
        }
    }

    #[test]
    fn resampling_reproduces_a_cubic_path_exactly() {
        // A clamped cubic spline through samples of a cubic, with its exact end slopes, is the
        // cubic itself: the resampled values match the polynomial to rounding (1e-12).
        let f = |t: Real| {
            [
                0.1 + 0.5 * t - 0.3 * t * t + 0.2 * t * t * t,
                1.0 - t * t * t,
                2.0 * t,
            ]
        };
        let df = |t: Real| [0.5 - 0.6 * t + 0.6 * t * t, -3.0 * t * t, 2.0];
        let times: Vec<Real> = (0..31).map(|k| k as Real * 0.1).collect();
        let path = Trajectory {
            dim: 3,
            positions: times.iter().flat_map(|&t| f(t)).collect(),
            velocities: times.iter().flat_map(|&t| df(t)).collect(),
            times,
            ..Trajectory::default()
        };
        let out = resample_paths(&Skeleton::from_points(|_, _| path.clone()), 125.0)
            .unwrap()
            .right
            .wrist;
        // 3 s at 125 Hz: 376 samples, the last at t = 3 exactly.
        assert_eq!(out.len(), 376);
        assert!((out.times[375] - 3.0).abs() < 1e-12);
        for (k, &t) in out.times.iter().enumerate() {
            let want = f(t);
            for d in 0..3 {
                assert!((out.positions[k * 3 + d] - want[d]).abs() < 1e-12, "t {t} d {d}");
            }
        }
        assert!(resample_paths(&Skeleton::default(), 0.0).is_err());
    }
}
