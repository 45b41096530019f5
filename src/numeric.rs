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
///
/// Stored as three columns (the weights of the earlier, the middle and the later point) so
/// that the interior, where the points are a sample's neighbours, is one loop without branches
/// that vectorises, divisions included.
#[derive(Debug, Clone, Default)]
pub(crate) struct Differences {
    /// Per sample: the weight of the first of its three points ([`three_points`]).
    wa: Vec<Real>,
    /// ... of the second.
    wb: Vec<Real>,
    /// ... of the third.
    wc: Vec<Real>,
}

/// The derivative at `t` of the parabola through `(t_a, t_b, t_c)`: the weights of the three
/// values.
#[inline(always)]
fn parabola_slope(ta: Real, tb: Real, tc: Real, t: Real) -> [Real; 3] {
    [
        ((t - tb) + (t - tc)) / ((ta - tb) * (ta - tc)),
        ((t - ta) + (t - tc)) / ((tb - ta) * (tb - tc)),
        ((t - ta) + (t - tb)) / ((tc - ta) * (tc - tb)),
    ]
}

impl Differences {
    /// The weights for `times` (`n ≥ 3`, increasing), reusing the buffers.
    pub(crate) fn fill(&mut self, times: &[Real]) {
        let n = times.len();
        debug_assert!(n >= 3);
        for w in [&mut self.wa, &mut self.wb, &mut self.wc] {
            w.clear();
            w.resize(n, 0.0);
        }
        for (k, t) in [(0, times[0]), (n - 1, times[n - 1])] {
            let (a, b, c) = three_points(k, n);
            let [wa, wb, wc] = parabola_slope(times[a], times[b], times[c], t);
            (self.wa[k], self.wb[k], self.wc[k]) = (wa, wb, wc);
        }
        // The interior: `parabola_slope` at t = t_b, where `t − t_b` is exactly 0 and `0 + x`
        // exactly `x`, so these are the same bits.
        let inner = self.wa[1..n - 1]
            .iter_mut()
            .zip(&mut self.wb[1..n - 1])
            .zip(&mut self.wc[1..n - 1]);
        for (((wa, wb), wc), t) in inner.zip(times.windows(3)) {
            let (ta, tb, tc) = (t[0], t[1], t[2]);
            *wa = (tb - tc) / ((ta - tb) * (ta - tc));
            *wb = ((tb - ta) + (tb - tc)) / ((tb - ta) * (tb - tc));
            *wc = (tb - ta) / ((tc - ta) * (tc - tb));
        }
    }

    /// The derivative of `values` (`n × dim`, row-major, on the filled times) into `out`.
    pub(crate) fn apply(&self, values: &[Real], dim: usize, out: &mut [Real]) {
        let n = self.wa.len();
        debug_assert!(values.len() == n * dim && out.len() == values.len());
        for (k, out) in out.chunks_exact_mut(dim).enumerate() {
            let (a, b, c) = three_points(k, n);
            let (wa, wb, wc) = (self.wa[k], self.wb[k], self.wc[k]);
            let (va, vb, vc) = (
                &values[a * dim..][..dim],
                &values[b * dim..][..dim],
                &values[c * dim..][..dim],
            );
            for (d, o) in out.iter_mut().enumerate() {
                *o = wa * va[d] + wb * vb[d] + wc * vc[d];
            }
        }
    }

    /// The derivative of one series (`n` values on the filled times, contiguous) into `out`:
    /// [`Self::apply`] with `dim = 1`, the same bits, its interior one loop that vectorises.
    #[inline(always)]
    pub(crate) fn apply_series(&self, values: &[Real], out: &mut [Real]) {
        let n = self.wa.len();
        assert!(values.len() == n && out.len() == n, "one value per time");
        for k in [0, n - 1] {
            let (a, b, c) = three_points(k, n);
            out[k] = self.wa[k] * values[a] + self.wb[k] * values[b] + self.wc[k] * values[c];
        }
        // Slices of one length, indexed alike: no bounds checks, and the loop vectorises.
        let m = n - 2;
        let (o, wa, wb, wc) = (
            &mut out[1..][..m],
            &self.wa[1..][..m],
            &self.wb[1..][..m],
            &self.wc[1..][..m],
        );
        let (before, at, after) = (&values[..m], &values[1..][..m], &values[2..][..m]);
        for i in 0..m {
            o[i] = wa[i] * before[i] + wb[i] * at[i] + wc[i] * after[i];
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
