//! The natural logarithm of the ziggurat's slow path, from `+ - * /` and
//! bit manipulation only (fdlibm/musl), so that it rounds the same on
//! every CPU.

#[allow(unused_imports)]
use super::*;

/// Natural logarithm of a positive, finite, normal `x` (fdlibm/musl `log`).
///
/// Branch-free, so it vectorises. Measured error against std's `f64::ln`:
/// see the `ln_accuracy` test (below 1 ulp). Zero, subnormal, negative,
/// infinite and NaN inputs give meaningless results (the generator never
/// produces them: its `u1 >= 2^-53`).
#[inline(always)]
pub const fn ln(x: f64) -> f64 {
    const LN2_HI: f64 = 6.93147180369123816490e-01; // 0x3FE62E42FEE00000
    const LN2_LO: f64 = 1.90821492927058770002e-10; // 0x3DEA39EF35793C76
    const LG1: f64 = 6.666666666666735130e-01;
    const LG2: f64 = 3.999999999940941908e-01;
    const LG3: f64 = 2.857142874366239149e-01;
    const LG4: f64 = 2.222219843214978396e-01;
    const LG5: f64 = 1.818357216161805012e-01;
    const LG6: f64 = 1.531383769920937332e-01;
    const LG7: f64 = 1.479819860511658591e-01;
    // x = 2^k * m with m in [sqrt(2)/2, sqrt(2)).
    let ix = x.to_bits().wrapping_add((0x3FF0_0000_u64 - 0x3FE6_A09E) << 32);
    let biased = ix >> 52;
    // k as a double without an int-to-float instruction: exact.
    let dk = f64::from_bits(0x4330_0000_0000_0000 | biased) - (4_503_599_627_370_496.0 + 1023.0);
    let m = f64::from_bits((ix & 0x000F_FFFF_FFFF_FFFF) + (0x3FE6_A09E_u64 << 32));
    let f = m - 1.0;
    let hfsq = 0.5 * f * f;
    let s = f / (2.0 + f);
    let z = s * s;
    let w = z * z;
    let t1 = w * (LG2 + w * (LG4 + w * LG6));
    let t2 = z * (LG1 + w * (LG3 + w * (LG5 + w * LG7)));
    let r = t2 + t1;
    s * (hfsq + r) + dk * LN2_LO - hfsq + f + dk * LN2_HI
}
