//! The canonical system and the Gaussian basis of the forcing term.
//!
//! Phase: `τ ṡ = −γ s`, `s(0) = 1`, so `s(t) = exp(−γ t/τ)` (eq. 2). Centres are spaced evenly
//! in *time* over the demonstration, `c_i = exp(−γ i/(n − 1))` for `i = 0..n`, i.e. evenly in
//! `t/τ ∈ [0, 1]`. Widths come from the spacing to the next centre: `h_i = 1/(c_{i+1} − c_i)²`
//! (the last reuses its neighbour's), so neighbouring Gaussians cross at `exp(−1/4)` of their
//! peaks and each basis reaches `e^{-1}` at its neighbour's centre.
//!
//! Activations are evaluated only where they matter: a Gaussian whose exponent exceeds the
//! largest one by more than 37 contributes less than 1e-16 of the sum and is skipped, which is
//! exact to f64 rounding. The normalised activations are computed with the smallest exponent
//! subtracted first, so they stay defined for any phase, also far past the last centre (where
//! plain `exp` would underflow every basis to zero and the ratio would be 0/0).

use serde::{Deserialize, Serialize};

use crate::Real;

/// Exponent difference past which a Gaussian is negligible: e^-37 ≈ 8.5e-17 < f64 epsilon/2.
const NEGLIGIBLE_EXPONENT: Real = 37.0;

/// Gaussian basis functions over the phase.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Basis {
    /// Centres `c_i`, decreasing from 1.
    pub centres: Vec<Real>,
    /// Widths `h_i`.
    pub widths: Vec<Real>,
    /// The canonical system's `γ` the centres were placed with.
    pub gamma: Real,
}

impl Basis {
    /// `n ≥ 2` centres spaced evenly in time for phase decay `γ`.
    pub fn new(n: usize, gamma: Real) -> Self {
        let n = n.max(2);
        let centres: Vec<Real> = (0..n)
            .map(|i| (-gamma * i as Real / (n - 1) as Real).exp())
            .collect();
        let mut widths: Vec<Real> = centres.windows(2).map(|w| 1.0 / (w[1] - w[0]).powi(2)).collect();
        widths.push(widths[n - 2]);
        Self {
            centres,
            widths,
            gamma,
        }
    }

    /// Number of basis functions.
    pub fn len(&self) -> usize {
        self.centres.len()
    }

    /// Whether there are none (never, for a basis built by [`Basis::new`]).
    pub fn is_empty(&self) -> bool {
        self.centres.is_empty()
    }

    /// Index of the centre nearest to `s` (centres are evenly spaced in `−ln s`).
    fn nearest(&self, s: Real) -> usize {
        let n = self.centres.len();
        if s <= 0.0 {
            return n - 1;
        }
        let u = -s.ln() / self.gamma * (n - 1) as Real;
        (u.round().max(0.0) as usize).min(n - 1)
    }

    fn exponent(&self, i: usize, s: Real) -> Real {
        self.widths[i] * (s - self.centres[i]).powi(2)
    }

    /// The range of basis indices that matter at phase `s`, and the smallest exponent.
    fn window(&self, s: Real) -> (usize, usize, Real) {
        let n = self.centres.len();
        let c = self.nearest(s);
        // The nearest centre in index is within one of the smallest exponent.
        let mut best = c;
        for i in c.saturating_sub(1)..=(c + 1).min(n - 1) {
            if self.exponent(i, s) < self.exponent(best, s) {
                best = i;
            }
        }
        let m = self.exponent(best, s);
        let mut lo = best;
        while lo > 0 && self.exponent(lo - 1, s) - m < NEGLIGIBLE_EXPONENT {
            lo -= 1;
        }
        let mut hi = best;
        while hi + 1 < n && self.exponent(hi + 1, s) - m < NEGLIGIBLE_EXPONENT {
            hi += 1;
        }
        (lo, hi + 1, m)
    }

    /// Writes the normalised activations `ψ_i(s)/Σψ` at phase `s` into `out` (all `n` entries)
    /// and returns the index range that is non-zero.
    pub fn normalised(&self, s: Real, out: &mut [Real]) -> (usize, usize) {
        let (lo, hi, m) = self.window(s);
        out.iter_mut().for_each(|v| *v = 0.0);
        let mut sum = 0.0;
        for i in lo..hi {
            let v = (m - self.exponent(i, s)).exp();
            out[i] = v;
            sum += v;
        }
        for v in &mut out[lo..hi] {
            *v /= sum;
        }
        (lo, hi)
    }

    /// Calls `f(i, φ_i(s))` for every basis whose (unnormalised) activation is not negligible
    /// against 1. Used by locally weighted regression, whose local fits need the raw weights.
    pub fn for_each_raw(&self, s: Real, mut f: impl FnMut(usize, Real)) {
        let (lo, hi, _) = self.window(s);
        for i in lo..hi {
            f(i, (-self.exponent(i, s)).exp());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalised_activations_sum_to_one_and_match_the_plain_formula() {
        let b = Basis::new(50, 0.7);
        let mut out = vec![0.0; 50];
        for k in 0..=200 {
            let s = (-0.7 * k as Real / 200.0 * 1.3).exp();
            b.normalised(s, &mut out);
            let total: Real = out.iter().sum();
            // A sum of ≤ 50 terms each rounded once: within a few ulps of 1.
            assert!((total - 1.0).abs() < 1e-14, "sum {total}");
            // Against the textbook formula over all 50 terms (no window, no shift).
            let raw: Vec<Real> = (0..50)
                .map(|i| (-b.widths[i] * (s - b.centres[i]).powi(2)).exp())
                .collect();
            let denom: Real = raw.iter().sum();
            if denom > 1e-200 {
                for i in 0..50 {
                    assert!((out[i] - raw[i] / denom).abs() < 1e-15, "basis {i} at s = {s}");
                }
            }
        }
        // Far past the last centre every plain exp underflows; the shifted form still works
        // and gives all weight to the last basis.
        b.normalised(1e-6, &mut out);
        assert!((out[49] - 1.0).abs() < 1e-12);
    }
}
