//! Vectorised kernels over rounds, and AVX2 dispatch.
//!
//! Batches store each component as a contiguous run over the rounds, so the
//! closed loop and PCA are sums of scaled rows. Their hot paths are compiled
//! twice, once with AVX2, and [`avx2_available`] picks one at run time, so
//! the binary stays portable. AVX2 without FMA only widens the vectors: every
//! operation and its order stay the same, so the results are bit-identical
//! to the portable path (`ISAC_PORTABLE=1` forces it; a test compares them).

#![allow(clippy::needless_range_loop)]

/// False when `ISAC_PORTABLE=1` asks for the portable code path.
pub fn simd_allowed() -> bool {
    std::env::var_os("ISAC_PORTABLE").is_none_or(|v| v != "1")
}

/// True when the CPU has AVX2 and `ISAC_PORTABLE=1` does not forbid it.
#[inline]
pub fn avx2_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        simd_allowed() && std::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// out[j] += sum_r coeffs[r] * rows[r*n + j] for every round j, summed in
/// the order of r. Rounds go in blocks of 8 held in registers, so each
/// output is loaded and stored once however many rows are combined.
#[inline(always)]
pub fn lincomb(out: &mut [f64], coeffs: &[f64], rows: &[f64], n: usize) {
    const W: usize = 8;
    let blocks = n / W;
    for b in 0..blocks {
        let j0 = b * W;
        let mut acc = [0.0; W];
        acc.copy_from_slice(&out[j0..j0 + W]);
        for (r, &c) in coeffs.iter().enumerate() {
            let row = &rows[r * n + j0..r * n + j0 + W];
            for q in 0..W {
                acc[q] += c * row[q];
            }
        }
        out[j0..j0 + W].copy_from_slice(&acc);
    }
    for j in blocks * W..n {
        let mut acc = out[j];
        for (r, &c) in coeffs.iter().enumerate() {
            acc += c * rows[r * n + j];
        }
        out[j] = acc;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lincomb_matches_the_plain_sum_for_any_length() {
        for n in [1, 7, 8, 13, 64] {
            let rows: Vec<f64> = (0..3 * n).map(|i| (i as f64 * 0.37).sin()).collect();
            let coeffs = [0.5, -2.0, 3.25];
            let mut out: Vec<f64> = (0..n).map(|j| j as f64).collect();
            let want: Vec<f64> = (0..n)
                .map(|j| {
                    let mut a = j as f64;
                    for (r, c) in coeffs.iter().enumerate() {
                        a += c * rows[r * n + j];
                    }
                    a
                })
                .collect();
            lincomb(&mut out, &coeffs, &rows, n);
            assert_eq!(out, want);
        }
    }
}
