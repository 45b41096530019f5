//! The sums of the locally weighted regression of [`super::Dmp::learn`], laid out for speed.
//!
//! Per demonstration the work is a banded product: every basis function `i` sums
//! `φ_i(s_k) ξ_k f_k` and `φ_i(s_k) ξ_k²` over the samples `k` where it matters (where `φ_i` is
//! within `e^−`[`super::basis::CUTOFF`] of its peak). Done sample by sample, each product is a
//! read and a write of the basis' row of sums; done basis by basis, as here, over columns (one
//! per dimension, the demonstration transposed), the sums stay in registers and the loads are
//! contiguous. The columns are summed in groups of up to eight, four samples per lane, so that
//! enough independent additions are in flight. The lanes are fixed arrays, not the CPU's
//! vectors, so the order of the additions is the same with or without AVX; with AVX and FMA
//! each product and sum is rounded once (as [`exp_in_place`] differs with and without FMA).

use super::basis::Basis;
use super::fastexp::exp_in_place;
use super::{check_demo, Demo, DmpError, DmpSettings};
use crate::numeric::Differences;
use crate::Real;

/// The regression's sums over all demonstrations, and their means.
pub(super) struct Sums {
    /// `Σ c φ_i ξ f_tar`, `n_basis × dim`.
    pub num: Vec<Real>,
    /// `Σ c φ_i s²` (the denominator without scaling, the same in every dimension).
    pub den: Vec<Real>,
    /// With `scale_forcing`: `Σ c φ_i s² (g − x0)_q²`, `n_basis × dim`; empty otherwise.
    pub den_scaled: Vec<Real>,
    /// Sum of the demonstrations' durations.
    pub tau_sum: Real,
    /// Sum of their starts.
    pub start: Vec<Real>,
    /// Sum of their goals.
    pub goal: Vec<Real>,
}

/// Columns summed together: eight sums of four lanes fill eight of the sixteen AVX2 registers
/// and leave room for the loads.
const GROUP: usize = 8;

/// The regression's sums of `demos` on `basis` (eqs. 3–4: `f_tar = τ v̇ − α_z(β_z(g − x) − v)`
/// with `v = τ ẋ`, each demonstration with its own `τ` = duration, start and goal).
#[inline(always)]
pub(super) fn sums(
    demos: &[Demo<'_>],
    dim: usize,
    settings: &DmpSettings,
    basis: &Basis,
) -> Result<Sums, DmpError> {
    let nb = basis.len();
    let cols = dim + 1;
    let mut out = Sums {
        num: vec![0.0; nb * dim],
        den: vec![0.0; nb],
        den_scaled: vec![0.0; if settings.scale_forcing { nb * dim } else { 0 }],
        tau_sum: 0.0,
        start: vec![0.0; dim],
        goal: vec![0.0; dim],
    };
    let (a, b) = (settings.alpha_z, settings.beta_z);
    let mut scale = vec![1.0; dim];
    let mut differences = Differences::default();
    let mut supports = Vec::with_capacity(nb);
    let (mut scratch, mut columns, mut phi) = (Vec::new(), Vec::new(), Vec::new());
    let mut demo_sums = vec![0.0; nb * cols];
    for (j, d) in demos.iter().enumerate() {
        let n = check_demo(j, d, dim)?;
        let t0 = d.times[0];
        let tau = d.times[n - 1] - t0;
        let x0 = &d.positions[..dim];
        let g = &d.positions[(n - 1) * dim..];
        if settings.scale_forcing {
            for q in 0..dim {
                scale[q] = g[q] - x0[q];
                if scale[q].abs() < 1e-9 {
                    return Err(DmpError::DegenerateScaling { demo: j, dim: q });
                }
            }
        }
        // The phases s_k = exp(−γ u_k), u_k = (t_k − t0)/τ, and where each basis matters.
        scratch.clear();
        scratch.resize(n * 5, 0.0);
        let (phases, rest) = scratch.split_at_mut(n);
        let (x, rest) = rest.split_at_mut(n);
        let (v, rest) = rest.split_at_mut(n);
        let (acc, cs) = rest.split_at_mut(n);
        for (s, t) in phases.iter_mut().zip(d.times) {
            *s = -settings.gamma * ((t - t0) / tau);
        }
        exp_in_place(phases);
        basis.supports(phases, &mut supports);
        // Confidence × phase: ξ without the scale.
        for (k, (c, &s)) in cs.iter_mut().zip(phases.iter()).enumerate() {
            *c = d.weights.map_or(1.0, |w| w[k]) * s;
        }
        // Per dimension: velocity and acceleration by three-point differences, then the
        // target forcing term weighted by c ξ, as a column (filled by `extend`: no zeroing);
        // the denominators' column c s² after them.
        differences.fill(d.times);
        columns.clear();
        columns.reserve(n * cols);
        for q in 0..dim {
            for (xk, row) in x.iter_mut().zip(d.positions.chunks_exact(dim)) {
                *xk = row[q];
            }
            differences.apply_series(x, v);
            differences.apply_series(v, acc);
            let (gq, sq) = (g[q], scale[q]);
            let (c, ac, xq, vq) = (&cs[..n], &acc[..n], &x[..n], &v[..n]);
            columns.extend((0..n).map(|k| {
                let f_tar = tau * tau * ac[k] - a * (b * (gq - xq[k]) - tau * vq[k]);
                c[k] * sq * f_tar
            }));
        }
        columns.extend(cs.iter().zip(phases.iter()).map(|(&c, &s)| c * s));
        // The raw activations, basis by basis over its samples, in one buffer.
        phi.clear();
        for (i, &(lo, hi)) in supports.iter().enumerate() {
            let (h, c) = (basis.widths[i], basis.centres[i]);
            phi.extend(phases[lo..hi].iter().map(|&s| -(h * (s - c) * (s - c))));
        }
        exp_in_place(&mut phi);
        // The banded product, basis by basis.
        banded(&phi, &supports, &columns, n, &mut demo_sums);
        for (i, sums) in demo_sums.chunks_exact(cols).enumerate() {
            for q in 0..dim {
                out.num[i * dim + q] += sums[q];
            }
            out.den[i] += sums[dim];
            if settings.scale_forcing {
                for q in 0..dim {
                    out.den_scaled[i * dim + q] += sums[dim] * scale[q] * scale[q];
                }
            }
        }
        out.tau_sum += tau;
        for q in 0..dim {
            out.start[q] += x0[q];
            out.goal[q] += g[q];
        }
    }
    Ok(out)
}

/// For every basis `i` (its samples `supports[i]`, its activations there one after another in
/// `phi`): `sums[i·cols + q] = Σ_k φ_ik · columns[q·n + k]` for every column `q`.
fn banded(phi: &[Real], supports: &[(usize, usize)], columns: &[Real], n: usize, sums: &mut [Real]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx") && std::arch::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has just been checked to support AVX and FMA.
            unsafe { banded_avx(phi, supports, columns, n, sums) };
            return;
        }
    }
    banded_with(
        phi,
        supports,
        columns,
        n,
        sums,
        group_sums::<GROUP>,
        group_sums::<4>,
    );
}

/// [`banded`] with AVX's four-lane vectors and fused multiply-adds. Written with `std::arch`
/// because LLVM, left to itself, vectorises these sums across the columns (gathering each
/// column's four samples with shuffles), three times the instructions; `std::simd` is not
/// stable, and `wide` picks its width when compiled, not at run time. The same sums in the same
/// order as [`group_sums`], each product and addition rounded once instead of twice (as
/// [`exp_in_place`] differs with and without FMA).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,fma")]
fn banded_avx(phi: &[Real], supports: &[(usize, usize)], columns: &[Real], n: usize, sums: &mut [Real]) {
    banded_with(
        phi,
        supports,
        columns,
        n,
        sums,
        group_sums_avx::<GROUP>,
        group_sums_avx::<4>,
    );
}

/// The loop of [`banded`] over the bases and their columns, in groups of `GROUP`, then one group
/// of four, then the last columns one by one; `wide` and `four` sum one group.
#[inline(always)]
fn banded_with(
    phi: &[Real],
    supports: &[(usize, usize)],
    columns: &[Real],
    n: usize,
    sums: &mut [Real],
    wide: impl Fn(&[Real], &[Real], usize, usize, usize, &mut [Real]),
    four: impl Fn(&[Real], &[Real], usize, usize, usize, &mut [Real]),
) {
    let cols = columns.len() / n;
    let mut offset = 0;
    for (&(lo, hi), sums) in supports.iter().zip(sums.chunks_exact_mut(cols)) {
        let weights = &phi[offset..offset + (hi - lo)];
        offset += hi - lo;
        let mut q0 = 0;
        while cols - q0 >= GROUP {
            wide(weights, columns, n, lo, q0, sums);
            q0 += GROUP;
        }
        while cols - q0 >= 4 {
            four(weights, columns, n, lo, q0, sums);
            q0 += 4;
        }
        while q0 < cols {
            group_sums::<1>(weights, columns, n, lo, q0, sums);
            q0 += 1;
        }
    }
}

/// `sums[q0 + j] = Σ_k weights[k] · columns[(q0 + j)·n + lo + k]` for the `G` columns from
/// `q0`: four lanes of samples per column, the tail in lane 0, the lanes added pairwise at the
/// end.
#[inline(always)]
fn group_sums<const G: usize>(
    weights: &[Real],
    columns: &[Real],
    n: usize,
    lo: usize,
    q0: usize,
    sums: &mut [Real],
) {
    let (chunks, tail) = weights.as_chunks::<4>();
    let split = group_columns::<G>(weights.len(), columns, n, lo, q0);
    let mut lanes = [[0.0; 4]; G];
    for (c, w) in chunks.iter().enumerate() {
        for (lane, (col, _)) in lanes.iter_mut().zip(&split) {
            let v = &col[c];
            for l in 0..4 {
                lane[l] += w[l] * v[l];
            }
        }
    }
    finish(&lanes, tail, &split, q0, sums);
}

/// [`group_sums`] with the lanes in AVX registers.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn group_sums_avx<const G: usize>(
    weights: &[Real],
    columns: &[Real],
    n: usize,
    lo: usize,
    q0: usize,
    sums: &mut [Real],
) {
    use std::arch::x86_64::{_mm256_fmadd_pd, _mm256_loadu_pd, _mm256_setzero_pd, _mm256_storeu_pd};
    let (chunks, tail) = weights.as_chunks::<4>();
    let split = group_columns::<G>(weights.len(), columns, n, lo, q0);
    let mut lanes = [[0.0; 4]; G];
    // SAFETY: only inlined into `banded_avx`, which runs where the CPU has AVX and FMA; every load and
    // store is of a `[f64; 4]` that exists (indexed, bounds-checked, above).
    unsafe {
        let mut acc = [_mm256_setzero_pd(); G];
        for (c, w) in chunks.iter().enumerate() {
            let wv = _mm256_loadu_pd(w.as_ptr());
            for (a, (col, _)) in acc.iter_mut().zip(&split) {
                *a = _mm256_fmadd_pd(wv, _mm256_loadu_pd(col[c].as_ptr()), *a);
            }
        }
        for (lane, a) in lanes.iter_mut().zip(&acc) {
            _mm256_storeu_pd(lane.as_mut_ptr(), *a);
        }
    }
    finish(&lanes, tail, &split, q0, sums);
}

/// The `G` columns from `q0`, over the samples `lo..lo + len`, as chunks of four and a tail.
#[inline(always)]
fn group_columns<const G: usize>(
    len: usize,
    columns: &[Real],
    n: usize,
    lo: usize,
    q0: usize,
) -> [(&[[Real; 4]], &[Real]); G] {
    let split: [(&[[Real; 4]], &[Real]); G] =
        std::array::from_fn(|j| columns[(q0 + j) * n + lo..][..len].as_chunks::<4>());
    // As long as the weights' chunks and tail: the sums index them without bounds checks.
    assert!(split
        .iter()
        .all(|(c, t)| c.len() == len / 4 && t.len() == len % 4));
    split
}

/// The tail of [`group_sums`] (in lane 0) and the lanes' pairwise sum, into `sums[q0..q0 + G]`.
#[inline(always)]
fn finish<const G: usize>(
    lanes: &[[Real; 4]; G],
    tail: &[Real],
    split: &[(&[[Real; 4]], &[Real]); G],
    q0: usize,
    sums: &mut [Real],
) {
    let mut lanes = *lanes;
    for (k, &w) in tail.iter().enumerate() {
        for (lane, (_, col)) in lanes.iter_mut().zip(split) {
            lane[0] += w * col[k];
        }
    }
    for (s, lane) in sums[q0..q0 + G].iter_mut().zip(&lanes) {
        *s = (lane[0] + lane[1]) + (lane[2] + lane[3]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The banded product by both kernels (the portable one, and the one this CPU runs)
    /// against the plain double loop, for column counts that take every branch: the groups of
    /// eight, the group of four, the last columns one by one, and supports of every length
    /// modulo four (the tails), empty ones included.
    #[test]
    fn both_kernels_give_the_plain_sums() {
        let n = 37;
        for cols in [1, 3, 4, 5, 8, 13, 28] {
            let columns: Vec<Real> = (0..n * cols)
                .map(|i| ((i * 7919) % 101) as Real / 17.0 - 3.0)
                .collect();
            let supports: Vec<(usize, usize)> = (0..9).map(|i| (3 * i, (3 * i + i).min(n))).collect();
            let phi: Vec<Real> = supports
                .iter()
                .flat_map(|&(lo, hi)| (lo..hi).map(|k| 0.5 + (k as Real * 0.37).sin()))
                .collect();
            let mut plain = vec![0.0; supports.len() * cols];
            let mut offset = 0;
            for (i, &(lo, hi)) in supports.iter().enumerate() {
                for k in lo..hi {
                    for q in 0..cols {
                        plain[i * cols + q] += phi[offset + k - lo] * columns[q * n + k];
                    }
                }
                offset += hi - lo;
            }
            let mut portable = vec![f64::NAN; plain.len()];
            banded_with(
                &phi,
                &supports,
                &columns,
                n,
                &mut portable,
                group_sums::<GROUP>,
                group_sums::<4>,
            );
            let mut dispatched = vec![f64::NAN; plain.len()];
            banded(&phi, &supports, &columns, n, &mut dispatched);
            // Sums of at most 8 terms of size ≤ 5 in another order (and with FMA): a few ulps
            // of 40.
            for (i, p) in plain.iter().enumerate() {
                assert!(
                    (portable[i] - p).abs() < 1e-13,
                    "cols {cols}, sum {i}: {} vs {p}",
                    portable[i]
                );
                assert!(
                    (dispatched[i] - p).abs() < 1e-13,
                    "cols {cols}, sum {i}: {} vs {p}",
                    dispatched[i]
                );
            }
        }
    }
}
