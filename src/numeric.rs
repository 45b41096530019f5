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
    let n = times.len();
    debug_assert!(n >= 3 && values.len() == n * dim && out.len() == n * dim);
    // Weights of the derivative at t_j of the parabola through (t_a, t_b, t_c).
    let weights = |ta: Real, tb: Real, tc: Real, t: Real| {
        let wa = ((t - tb) + (t - tc)) / ((ta - tb) * (ta - tc));
        let wb = ((t - ta) + (t - tc)) / ((tb - ta) * (tb - tc));
        let wc = ((t - ta) + (t - tb)) / ((tc - ta) * (tc - tb));
        (wa, wb, wc)
    };
    for k in 0..n {
        let (a, b, c) = three_points(k, n);
        let (wa, wb, wc) = weights(times[a], times[b], times[c], times[k]);
        for d in 0..dim {
            out[k * dim + d] = wa * values[a * dim + d] + wb * values[b * dim + d] + wc * values[c * dim + d];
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
