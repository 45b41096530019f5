//! `exp` for slices, written to vectorise: the basis activations are ~13 exponentials per
//! sample and dominate learning and rollout time, and `f64::exp` (a libm call per value) does
//! not vectorise. Written by hand because no stable, well-kept crate offers a vectorised f64
//! `exp` (SLEEF's Rust port needs nightly SIMD).
//!
//! Method: `e^x = 2^k e^r`, `k = round(x / ln 2)`, `r = x − k ln 2` with ln 2 split in two
//! parts (Cody–Waite, exact products), `|r| ≤ ln 2 / 2`, and `e^r` by its Taylor polynomial to
//! degree 13 (truncation `0.347^14/14! < 4e-18`, below half an ulp), scaled by building
//! `2^k` from its bits. Accuracy: within 2 ulp of the correctly rounded value for
//! `x ∈ [−708, 709]` (tested against `f64::exp`); exactly 0 below −708 (where `f64::exp` is
//! subnormal, under 1e-307) and `+∞` above 709.7.

use crate::Real;

const LOG2E: Real = std::f64::consts::LOG2_E;
// ln 2 = LN2_HI + LN2_LO, LN2_HI with its low 32 bits zero so that k·LN2_HI is exact.
const LN2_HI: Real = Real::from_bits(0x3fe6_2e42_fee0_0000);
const LN2_LO: Real = Real::from_bits(0x3dea_39ef_3579_3c76);
const SHIFTER: Real = 6_755_399_441_055_744.0; // 1.5 · 2^52

/// Replaces every `x` in `v` by `e^x`.
pub(crate) fn exp_in_place(v: &mut [Real]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has just been checked to support AVX2 and FMA.
            unsafe { exp_avx2(v) };
            return;
        }
    }
    exp_portable(v);
}

fn exp_portable(v: &mut [Real]) {
    for x in v.iter_mut() {
        *x = exp1(*x);
    }
}

/// The same loop compiled for AVX2 + FMA, where it runs four lanes at a time with fused
/// multiply-adds.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn exp_avx2(v: &mut [Real]) {
    for x in v.iter_mut() {
        *x = exp1_fused(*x);
    }
}

/// [`exp1`] with fused multiply-adds (one rounding per Horner step instead of two) and the
/// polynomial split in two halves (Estrin) to shorten the dependency chain.
#[inline(always)]
fn exp1_fused(x: Real) -> Real {
    let xc = x.clamp(-708.0, 709.0);
    let shifted = xc.mul_add(LOG2E, SHIFTER);
    let k = shifted - SHIFTER;
    let r = k.mul_add(-LN2_LO, k.mul_add(-LN2_HI, xc));
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    // Σ_{j≤13} r^j/j! = (a0 + a1 r) + r²(a2 + a3 r) + r⁴(…) + r⁸(…), pairs evaluated in parallel.
    let p01 = r.mul_add(1.0, 1.0);
    let p23 = r.mul_add(1.0 / 6.0, 0.5);
    let p45 = r.mul_add(1.0 / 120.0, 1.0 / 24.0);
    let p67 = r.mul_add(1.0 / 5_040.0, 1.0 / 720.0);
    let p89 = r.mul_add(1.0 / 362_880.0, 1.0 / 40_320.0);
    let p1011 = r.mul_add(1.0 / 39_916_800.0, 1.0 / 3_628_800.0);
    let p1213 = r.mul_add(1.0 / 6_227_020_800.0, 1.0 / 479_001_600.0);
    let lo = r2.mul_add(p23, p01);
    let mid = r2.mul_add(p67, p45);
    let hi = r2.mul_add(r2.mul_add(p1213, p1011), p89);
    let p = r8.mul_add(hi, r4.mul_add(mid, lo));
    let scale = Real::from_bits(shifted.to_bits().wrapping_add(1023) << 52);
    let y = p * scale;
    let y = if x < -708.0 { 0.0 } else { y };
    if x > 709.78 {
        Real::INFINITY
    } else {
        y
    }
}

#[inline(always)]
fn exp1(x: Real) -> Real {
    let xc = x.clamp(-708.0, 709.0);
    // Round to nearest by adding and subtracting 1.5·2^52 (no libm call, vectorises). The
    // shifted value's low mantissa bits hold 2^51 + k, from which 2^k is built below.
    let shifted = xc * LOG2E + SHIFTER;
    let k = shifted - SHIFTER;
    let r = (xc - k * LN2_HI) - k * LN2_LO;
    // Horner, degree 13: Σ r^j / j!.
    let mut p = 1.0 / 6_227_020_800.0;
    p = p * r + 1.0 / 479_001_600.0;
    p = p * r + 1.0 / 39_916_800.0;
    p = p * r + 1.0 / 3_628_800.0;
    p = p * r + 1.0 / 362_880.0;
    p = p * r + 1.0 / 40_320.0;
    p = p * r + 1.0 / 5_040.0;
    p = p * r + 1.0 / 720.0;
    p = p * r + 1.0 / 120.0;
    p = p * r + 1.0 / 24.0;
    p = p * r + 1.0 / 6.0;
    p = p * r + 0.5;
    p = p * r + 1.0;
    p = p * r + 1.0;
    // (2^51 + k + 1023) << 52 keeps only the low 12 bits, k + 1023 ∈ [1, 2046]: the biased
    // exponent of 2^k.
    let scale = Real::from_bits(shifted.to_bits().wrapping_add(1023) << 52);
    let y = p * scale;
    let y = if x < -708.0 { 0.0 } else { y };
    if x > 709.78 {
        Real::INFINITY
    } else {
        y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: Real, b: Real) -> u64 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    #[test]
    fn within_two_ulp_of_libm() {
        let mut worst = 0;
        let mut xs: Vec<Real> = (0..200_001)
            .map(|i| -708.0 + 1417.0 * i as Real / 200_000.0)
            .collect();
        xs.extend((0..10_001).map(|i| -40.0 + 40.0 * i as Real / 10_000.0)); // the activations' range
        xs.extend([
            0.0,
            -0.0,
            1e-300,
            -1e-17,
            0.5 * std::f64::consts::LN_2,
            -0.5 * std::f64::consts::LN_2,
        ]);
        let mut ys = xs.clone();
        exp_in_place(&mut ys);
        let mut portable = xs.clone();
        exp_portable(&mut portable);
        for ((x, y), z) in xs.iter().zip(&ys).zip(&portable) {
            worst = worst.max(ulps(*y, x.exp())).max(ulps(*z, x.exp()));
        }
        assert!(worst <= 2, "worst {worst} ulp");
        let mut edge = [-709.5, -1e4, 710.0, Real::NEG_INFINITY];
        exp_in_place(&mut edge);
        assert_eq!(edge, [0.0, 0.0, Real::INFINITY, 0.0]);
    }
}
