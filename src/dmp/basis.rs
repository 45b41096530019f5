//! The canonical system and the Gaussian basis of the forcing term.
//!
//! Phase: `τ ṡ = −γ s`, `s(0) = 1`, so `s(t) = exp(−γ t/τ)` (eq. 2). Centres are spaced evenly
//! in *time* over the demonstration, `c_i = exp(−γ i/(n − 1))` for `i = 0..n`, i.e. evenly in
//! `t/τ ∈ [0, 1]`. Widths come from the spacing to the next centre: `h_i = 1/(c_{i+1} − c_i)²`
//! (the last reuses its neighbour's), so neighbouring Gaussians cross at `exp(−1/4)` of their
//! peaks and each basis reaches `e^{-1}` at its neighbour's centre.
//!
//! Activations are evaluated only where they matter: the Gaussians whose exponent exceeds that
//! of the centre nearest the phase by at most [`CUTOFF`] (40: the others are below `e^−40 ≈
//! 4e-18` of it, under half an ulp of the sum), found by walking out from that centre, so the
//! window holds for any `γ` and number of basis functions (about ±6 indices with the paper's
//! settings, more where a fast-decaying phase packs the later centres close). The regression
//! keeps, for each basis, the samples where it is within [`CUTOFF`] of its peak. The normalised activations are computed with the smallest exponent
//! subtracted first, so they stay defined for any phase, also far past the last centre (where
//! plain `exp` would underflow every basis to zero and the ratio would be 0/0).

use serde::{Deserialize, Serialize};

use crate::dmp::fastexp::exp_in_place;
use crate::Real;

/// How far above the nearest centre's exponent an activation is still evaluated: `e^−40 ≈ 4e-18`
/// of it, below half an ulp of any sum it enters. The same bound, against each basis' own peak,
/// leaves samples out of the regression's sums.
pub(super) const CUTOFF: Real = 40.0;

/// The usual window's length (the paper's settings), to size buffers.
const TYPICAL_WINDOW: usize = 13;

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
        // u ≥ 0 here: adding ½ and truncating rounds to nearest without a libm call.
        ((u + 0.5) as usize).min(n - 1)
    }

    /// Writes the exponents `h_i (s − c_i)²` of the basis functions that matter at phase `s`
    /// into `out[lo..hi]` and returns `(lo, hi, min exponent)`.
    fn window(&self, s: Real, out: &mut [Real]) -> (usize, usize, Real) {
        let (lo, hi) = self.window_range(s);
        let mut m = Real::INFINITY;
        for i in lo..hi {
            let e = self.exponent(i, s);
            out[i] = e;
            m = m.min(e);
        }
        (lo, hi, m)
    }

    /// The indices `lo..hi` of the basis functions that matter at phase `s` (see
    /// [`Self::window`]).
    fn window_range(&self, s: Real) -> (usize, usize) {
        self.window_around(self.nearest(s), s)
    }

    /// The basis functions whose exponent at `s` exceeds centre `c`'s by at most [`CUTOFF`]:
    /// the exponent grows both ways from its smallest (below a centre the distance and the
    /// width grow together; above, the distance grows faster than the spacing), so the walk
    /// out from `c` stops at the first one past the bound on each side. Centre `c` itself (the
    /// nearest in time) is within a few of the smallest, so every basis left out is below
    /// `e^−40` of the largest activation.
    fn window_around(&self, c: usize, s: Real) -> (usize, usize) {
        let limit = self.exponent(c, s) + CUTOFF;
        let mut lo = c;
        while lo > 0 && self.exponent(lo - 1, s) <= limit {
            lo -= 1;
        }
        let mut hi = c + 1;
        while hi < self.centres.len() && self.exponent(hi, s) <= limit {
            hi += 1;
        }
        (lo, hi)
    }

    /// Per basis `i`, the samples `lo..hi` of `phases` (decreasing, as along increasing time)
    /// where its raw activation is at least `e^−`[`CUTOFF`] of its peak: `h_i (s − c_i)² ≤
    /// CUTOFF`, i.e. `|s − c_i| ≤ √(CUTOFF / h_i)`: from the widths, so it holds
    /// for any `γ` and number of basis functions.
    pub(super) fn supports(&self, phases: &[Real], out: &mut Vec<(usize, usize)>) {
        out.clear();
        let n = phases.len();
        let (mut lo, mut hi) = (0, 0);
        for (&c, &h) in self.centres.iter().zip(&self.widths) {
            // Both ends decrease from basis to basis (the centres decrease geometrically and
            // each half-width is a multiple of the spacing below its centre), so one walk along
            // the samples finds them all.
            let half = (CUTOFF / h).sqrt();
            while lo < n && phases[lo] > c + half {
                lo += 1;
            }
            hi = hi.max(lo);
            while hi < n && phases[hi] >= c - half {
                hi += 1;
            }
            out.push((lo, hi));
        }
    }

    /// The exponent `h_i (s − c_i)²` of basis `i` at phase `s`.
    #[inline]
    fn exponent(&self, i: usize, s: Real) -> Real {
        self.widths[i] * (s - self.centres[i]) * (s - self.centres[i])
    }

    /// Writes the normalised activations `ψ_i(s)/Σψ` at phase `s` into `out[lo..hi]` and
    /// returns `(lo, hi)`: the basis functions outside that range are negligible (below 1e-16
    /// of the sum) and their entries of `out` are left as they were.
    pub fn normalised(&self, s: Real, out: &mut [Real]) -> (usize, usize) {
        let (lo, hi, m) = self.window(s, out);
        for v in &mut out[lo..hi] {
            *v = m - *v;
        }
        exp_in_place(&mut out[lo..hi]);
        let sum: Real = out[lo..hi].iter().sum();
        let inv = 1.0 / sum;
        for v in &mut out[lo..hi] {
            *v *= inv;
        }
        (lo, hi)
    }

    /// Writes the raw activations `φ_i(s) = exp(−h_i (s − c_i)²)` of the basis functions that
    /// matter at `s` into `out[lo..hi]` and returns `(lo, hi)`: the weights of locally
    /// weighted regression's local fits.
    pub fn raw(&self, s: Real, out: &mut [Real]) -> (usize, usize) {
        let (lo, hi, _) = self.window(s, out);
        for v in &mut out[lo..hi] {
            *v = -*v;
        }
        exp_in_place(&mut out[lo..hi]);
        (lo, hi)
    }
}

/// The activations of a basis at many phases at once, stored window by window. Filling the
/// table computes every exponential in one pass over one buffer, which pipelines far better
/// than a dozen exponentials per phase.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ActivationTable {
    /// Per phase: first basis index of its window.
    lo: Vec<usize>,
    /// Per phase: offset of its window in `values`; one more entry at the end.
    offsets: Vec<usize>,
    /// Activations, window after window.
    values: Vec<Real>,
}

impl ActivationTable {
    /// Fills the table with the activations of `basis` at every phase of `phases`: normalised
    /// (`ψ_i/Σψ`) or raw (`φ_i`). Reuses the table's buffers.
    pub fn fill(&mut self, basis: &Basis, phases: &[Real], normalised: bool) {
        self.lo.clear();
        self.offsets.clear();
        self.values.clear();
        self.values.reserve(phases.len() * TYPICAL_WINDOW);
        for &s in phases {
            let (lo, hi) = basis.window_range(s);
            self.lo.push(lo);
            let start = self.values.len();
            self.offsets.push(start);
            // The negated exponents, shifted by the smallest where normalised.
            self.values.extend(
                basis.widths[lo..hi]
                    .iter()
                    .zip(&basis.centres[lo..hi])
                    .map(|(&h, &c)| -(h * (s - c) * (s - c))),
            );
            if normalised {
                let w = &mut self.values[start..];
                let m = w.iter().fold(Real::INFINITY, |m, &v| m.min(-v));
                w.iter_mut().for_each(|v| *v += m);
            }
        }
        self.offsets.push(self.values.len());
        exp_in_place(&mut self.values);
        if normalised {
            for k in 0..phases.len() {
                let w = &mut self.values[self.offsets[k]..self.offsets[k + 1]];
                let inv = 1.0 / w.iter().sum::<Real>();
                w.iter_mut().for_each(|v| *v *= inv);
            }
        }
    }

    /// Number of phases.
    pub fn len(&self) -> usize {
        self.lo.len()
    }

    /// Whether the table is empty.
    pub fn is_empty(&self) -> bool {
        self.lo.is_empty()
    }

    /// The first basis index and the activations of phase `k`'s window.
    pub fn get(&self, k: usize) -> (usize, &[Real]) {
        (self.lo[k], &self.values[self.offsets[k]..self.offsets[k + 1]])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalised_activations_sum_to_one_and_match_the_plain_formula() {
        // A fast-decaying phase with few basis functions (γ = −ln 0.01, 10 and 20 Gaussians)
        // packs the later centres close: there a basis 8 indices away still carries 0.3 % of
        // the sum, which a window of fixed width would drop.
        for (nb, gamma) in [(10, 100f64.ln()), (20, 100f64.ln())] {
            let b = Basis::new(nb, gamma);
            let mut out = vec![0.0; nb];
            for k in 0..=400 {
                let s = (-gamma * k as Real / 400.0).exp();
                let (lo, hi) = b.normalised(s, &mut out);
                let raw: Vec<Real> = (0..nb)
                    .map(|i| (-b.widths[i] * (s - b.centres[i]).powi(2)).exp())
                    .collect();
                let denom: Real = raw.iter().sum();
                assert!(denom > 1e-200);
                for i in 0..nb {
                    let v = if (lo..hi).contains(&i) { out[i] } else { 0.0 };
                    // A few ulps of 1 (the window's sum and its shift rounded once each).
                    assert!(
                        (v - raw[i] / denom).abs() < 1e-15,
                        "{nb} bases, γ {gamma}: basis {i} at s = {s}"
                    );
                }
            }
        }
        let b = Basis::new(50, 0.7);
        let mut out = vec![0.0; 50];
        for k in 0..=200 {
            let s = (-0.7 * k as Real / 200.0 * 1.3).exp();
            out.iter_mut().for_each(|v| *v = 0.0);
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
        // The table gives the same values, phase by phase.
        let phases: Vec<Real> = (0..=200)
            .map(|k| (-0.7 * k as Real / 200.0 * 1.3).exp())
            .collect();
        let mut table = ActivationTable::default();
        table.fill(&b, &phases, true);
        for (k, &s) in phases.iter().enumerate() {
            out.iter_mut().for_each(|v| *v = 0.0);
            let (lo, hi) = b.normalised(s, &mut out);
            let (tlo, vals) = table.get(k);
            assert_eq!((tlo, tlo + vals.len()), (lo, hi));
            assert_eq!(vals, &out[lo..hi]);
        }
        // Far past the last centre every plain exp underflows; the shifted form still works
        // and gives all weight to the last basis.
        out.iter_mut().for_each(|v| *v = 0.0);
        b.normalised(1e-6, &mut out);
        assert!((out[49] - 1.0).abs() < 1e-12);
    }
}
