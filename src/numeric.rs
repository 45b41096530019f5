//! Small numerical helpers shared by several pipeline stages.

use crate::Real;

/// The three samples a three-point difference at sample `k` of `n ≥ 3` uses: its neighbours
/// inside, the first or last three at the ends.
pub(crate) fn three_points(k: usize, n: usize) -> (usize, usize, usize) {
    if k == 0 {
        (0, 1, 2)
    } else if k == n - 1 {
        (n - 3, n - 2, n - 1)
    } else {
        (k - 1, k, k + 1)
    }
}

/// Derivative of `values` (`n × dim`, row-major) over `times` by three-point Lagrange
/// differences: central in the interior, second-order one-sided at the ends.
pub fn differentiate(times: &[Real], values: &[Real], dim: usize, out: &mut [Real]) {
    let mut d = Differences::default();
    d.fill(times);
    d.apply(values, dim, out);
}

/// The weights of [`differentiate`] for one set of time stamps, computed once and applied to
/// any number of series on them (velocities, then accelerations from the velocities): the
/// three divisions per sample are the dearest part of a difference.
#[derive(Debug, Clone, Default)]
pub(crate) struct Differences {
    /// Per sample: the weights of its three points ([`three_points`]).
    weights: Vec<[Real; 3]>,
}

impl Differences {
    /// The weights for `times` (`n ≥ 3`, increasing), reusing the buffer.
    pub(crate) fn fill(&mut self, times: &[Real]) {
        let n = times.len();
        debug_assert!(n >= 3);
        self.weights.clear();
        self.weights.extend((0..n).map(|k| {
            let (a, b, c) = three_points(k, n);
            let (ta, tb, tc, t) = (times[a], times[b], times[c], times[k]);
            // The derivative at t of the parabola through (t_a, t_b, t_c).
            [
                ((t - tb) + (t - tc)) / ((ta - tb) * (ta - tc)),
                ((t - ta) + (t - tc)) / ((tb - ta) * (tb - tc)),
                ((t - ta) + (t - tb)) / ((tc - ta) * (tc - tb)),
            ]
        }));
    }

    /// The derivative of `values` (`n × dim`, row-major, on the filled times) into `out`.
    #[inline(always)]
    pub(crate) fn apply(&self, values: &[Real], dim: usize, out: &mut [Real]) {
        debug_assert!(values.len() == self.weights.len() * dim && out.len() == values.len());
        for (k, out) in out.chunks_exact_mut(dim).enumerate() {
            self.apply_at(k, values, dim, out);
        }
    }

    /// The derivative at sample `k` alone into `out` (`dim` values).
    #[inline(always)]
    pub(crate) fn apply_at(&self, k: usize, values: &[Real], dim: usize, out: &mut [Real]) {
        let [wa, wb, wc] = self.weights[k];
        let (a, b, c) = three_points(k, self.weights.len());
        let (va, vb, vc) = (
            &values[a * dim..][..dim],
            &values[b * dim..][..dim],
            &values[c * dim..][..dim],
        );
        for (d, o) in out[..dim].iter_mut().enumerate() {
            *o = wa * va[d] + wb * vb[d] + wc * vc[d];
        }
    }
}

/// 64-bit FNV-1a: a hash that stays the same across Rust versions and platforms (the
/// standard library's does not promise that), for folder names and resume markers. Written by
/// hand: five lines, and no crate is needed for it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Fnv(pub(crate) u64);

impl Fnv {
    pub(crate) fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
    pub(crate) fn bytes(mut self, b: &[u8]) -> Self {
        for &x in b {
            self.0 = (self.0 ^ u64::from(x)).wrapping_mul(0x0100_0000_01b3);
        }
        // A separator, so that ("ab", "c") and ("a", "bc") differ.
        self.0 = (self.0 ^ 0xff).wrapping_mul(0x0100_0000_01b3);
        self
    }
}
