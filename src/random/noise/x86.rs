//! Explicit AVX2 and AVX-512F intrinsics of the kernels: Philox in 512-bit
//! lanes and the ziggurat's gathers, the same IEEE operations as the
//! generic code, lane by lane.

use super::{LANES, ONE_BITS, PHILOX_M0, PHILOX_M1, ZIG};
use core::arch::x86_64::*;

const _: () = assert!(LANES == 8);

/// [`super::philox_lanes`] with AVX-512F: one 64-bit lane per block,
/// its Philox word in the low half (the high half is don't-care until
/// the final mask, as in the generic code).
#[target_feature(enable = "avx512f")]
#[inline]
pub(super) unsafe fn philox8_avx512<const R: usize>(
    rk: &[[u32; 2]; R],
    base: u64,
    step: u32,
    pair: u32,
) -> [[u64; LANES]; 4] {
    let lo = _mm512_set1_epi64(0xFFFF_FFFF);
    let rounds = _mm512_add_epi64(_mm512_set1_epi64(base as i64), _mm512_set_epi64(7, 6, 5, 4, 3, 2, 1, 0));
    let mut x0 = rounds;
    let mut x1 = _mm512_set1_epi64(i64::from(step));
    let mut x2 = _mm512_set1_epi64(i64::from(pair));
    let mut x3 = _mm512_srli_epi64::<32>(rounds);
    let (m0, m1) = (
        _mm512_set1_epi64(i64::from(PHILOX_M0)),
        _mm512_set1_epi64(i64::from(PHILOX_M1)),
    );
    for k in rk {
        let (k0, k1) = (_mm512_set1_epi64(i64::from(k[0])), _mm512_set1_epi64(i64::from(k[1])));
        let p0 = _mm512_mul_epu32(x0, m0);
        let p1 = _mm512_mul_epu32(x2, m1);
        // The high words of the products into the low halves.
        let h0 = _mm512_shuffle_epi32::<0b10_11_00_01>(p0);
        let h1 = _mm512_shuffle_epi32::<0b10_11_00_01>(p1);
        // a ^ b ^ c
        x0 = _mm512_ternarylogic_epi64::<0x96>(h1, x1, k0);
        x2 = _mm512_ternarylogic_epi64::<0x96>(h0, x3, k1);
        x1 = p1;
        x3 = p0;
    }
    let mut out = [[0u64; LANES]; 4];
    for (o, x) in out.iter_mut().zip([x0, x1, x2, x3]) {
        _mm512_storeu_si512(o.as_mut_ptr().cast(), _mm512_and_si512(x, lo));
    }
    out
}

/// [`super::zig_fast`] on 8 lanes with AVX-512F.
#[target_feature(enable = "avx512f")]
#[inline]
pub(super) unsafe fn zig_fast8_avx512(w: &[u64; LANES], scale: f64) -> ([f64; LANES], u32) {
    let w = _mm512_loadu_si512(w.as_ptr().cast());
    let idx = _mm512_and_si512(w, _mm512_set1_epi64(0xFF));
    let ubits = _mm512_or_si512(_mm512_srli_epi64::<12>(w), _mm512_set1_epi64(ONE_BITS as i64));
    let u = _mm512_sub_pd(_mm512_castsi512_pd(ubits), _mm512_set1_pd(1.0));
    let xi = _mm512_i64gather_pd::<8>(idx, ZIG.x.as_ptr());
    let ki = _mm512_i64gather_pd::<8>(idx, ZIG.k.as_ptr());
    let x = _mm512_mul_pd(u, xi);
    let sign = _mm512_slli_epi64::<55>(_mm512_and_si512(w, _mm512_set1_epi64(0x100)));
    let xs = _mm512_castsi512_pd(_mm512_xor_si512(_mm512_castpd_si512(x), sign));
    let z = _mm512_mul_pd(xs, _mm512_set1_pd(scale));
    // Rejected: !(u < k).
    let rej = _mm512_cmp_pd_mask::<_CMP_NLT_UQ>(u, ki);
    let mut out = [0.0; LANES];
    _mm512_storeu_pd(out.as_mut_ptr(), z);
    (out, u32::from(rej))
}

/// [`super::zig_fast`] on 8 lanes (two halves of 4) with AVX2.
#[target_feature(enable = "avx2")]
#[inline]
pub(super) unsafe fn zig_fast8_avx2(w: &[u64; LANES], scale: f64) -> ([f64; LANES], u32) {
    let mut out = [0.0; LANES];
    let mut mask = 0u32;
    for h in 0..2 {
        let w = _mm256_loadu_si256(w.as_ptr().add(4 * h).cast());
        let idx = _mm256_and_si256(w, _mm256_set1_epi64x(0xFF));
        let ubits = _mm256_or_si256(_mm256_srli_epi64::<12>(w), _mm256_set1_epi64x(ONE_BITS as i64));
        let u = _mm256_sub_pd(_mm256_castsi256_pd(ubits), _mm256_set1_pd(1.0));
        let xi = _mm256_i64gather_pd::<8>(ZIG.x.as_ptr(), idx);
        let ki = _mm256_i64gather_pd::<8>(ZIG.k.as_ptr(), idx);
        let x = _mm256_mul_pd(u, xi);
        let sign = _mm256_slli_epi64::<55>(_mm256_and_si256(w, _mm256_set1_epi64x(0x100)));
        let xs = _mm256_castsi256_pd(_mm256_xor_si256(_mm256_castpd_si256(x), sign));
        let z = _mm256_mul_pd(xs, _mm256_set1_pd(scale));
        let rej = _mm256_cmp_pd::<_CMP_NLT_UQ>(u, ki);
        _mm256_storeu_pd(out.as_mut_ptr().add(4 * h), z);
        mask |= (_mm256_movemask_pd(rej) as u32) << (4 * h);
    }
    (out, mask)
}
