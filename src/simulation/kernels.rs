//! Vectorised kernels over rounds, and their run-time dispatch.
//!
//! Batches store each component as a contiguous run over the rounds, so the
//! closed loop and PCA are sums of scaled rows. Their hot paths are compiled
//! three times (portable, AVX2, AVX-512F), and [`backend`] picks one at run
//! time, so the binary stays portable. No FMA is used: the wider copies only
//! widen the vectors, every operation and its order stay the same, so the
//! results are bit-identical to the portable path (tests compare them).
//!
//! `ISAC_SIMD=portable|avx2|avx512f` caps the instruction set (the default
//! is the best this CPU has); `ISAC_PORTABLE=1` is `ISAC_SIMD=portable`.

#![allow(clippy::needless_range_loop)]

use crate::simulation::noise::{Backend, Isa};

/// The highest instruction set the environment allows: `ISAC_PORTABLE=1`
/// forces the portable path, `ISAC_SIMD` caps it (unset: no cap; a value
/// [`check_env`] refuses means no cap here; `isac bench` prints the choice).
pub fn simd_cap() -> Isa {
    if std::env::var_os("ISAC_PORTABLE").is_some_and(|v| v == "1") {
        return Isa::Portable;
    }
    match std::env::var("ISAC_SIMD").as_deref() {
        Ok("portable") => Isa::Portable,
        Ok("avx2") => Isa::Avx2,
        _ => Isa::Avx512,
    }
}

/// Refuses an `ISAC_SIMD` that is none of `portable`, `avx2`, `avx512f`
/// (checked once when a command starts, so that a typo is not a silent
/// fallback to the fastest path).
pub fn check_env() -> crate::error::Result<()> {
    match std::env::var_os("ISAC_SIMD") {
        None => Ok(()),
        Some(v) if ["portable", "avx2", "avx512f"].iter().any(|ok| v == *ok) => Ok(()),
        Some(v) => Err(crate::error::Error::config(
            "environment",
            "ISAC_SIMD",
            format!("`{}` is not one of portable, avx2, avx512f", v.to_string_lossy()),
        )),
    }
}

/// The copy of the kernels to run: the best this CPU has within [`simd_cap`].
/// The closed loop, PCA and the counter-based noise all use it. Chosen once
/// per process (PCA asks at every step), so the environment is read once.
pub fn backend() -> Backend {
    static CHOSEN: std::sync::OnceLock<Backend> = std::sync::OnceLock::new();
    *CHOSEN.get_or_init(|| Backend::at_most(simd_cap()))
}

/// The vector extensions isac dispatches on that this CPU has, of `avx2`,
/// `fma`, `avx512f` (empty off x86-64).
pub fn cpu_features() -> Vec<&'static str> {
    #[cfg(target_arch = "x86_64")]
    {
        let has = [
            ("avx2", std::is_x86_feature_detected!("avx2")),
            ("fma", std::is_x86_feature_detected!("fma")),
            ("avx512f", std::is_x86_feature_detected!("avx512f")),
        ];
        has.iter().filter(|(_, on)| *on).map(|(f, _)| *f).collect()
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        Vec::new()
    }
}

/// The CPU's model name (`/proc/cpuinfo`), or `unknown`.
pub fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            let line = t.lines().find(|l| l.starts_with("model name"))?;
            Some(line.split_once(':')?.1.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into())
}

/// out[j] += sum_r coeffs[r] * rows[r*n + j] for every round j < n, summed
/// in the order of r. Rounds go in blocks of 32 (then 8, then one by one)
/// held in registers, so each output is loaded and stored once however many
/// rows are combined, and each coefficient is broadcast once per block.
#[inline(always)]
pub fn lincomb(out: &mut [f64], coeffs: &[f64], rows: &[f64], n: usize) {
    assert!(out.len() >= n && rows.len() >= coeffs.len() * n);
    let mut j = lincomb_blocks::<32>(out, coeffs, rows, n, 0);
    j = lincomb_blocks::<8>(out, coeffs, rows, n, j);
    for j in j..n {
        let mut acc = out[j];
        for (r, &c) in coeffs.iter().enumerate() {
            acc += c * rows[r * n + j];
        }
        out[j] = acc;
    }
}

/// [`lincomb`] on the whole blocks of `W` rounds from round `j`; returns
/// the first round not done.
#[inline(always)]
fn lincomb_blocks<const W: usize>(out: &mut [f64], coeffs: &[f64], rows: &[f64], n: usize, mut j: usize) -> usize {
    while j + W <= n {
        let o: &mut [f64; W] = (&mut out[j..j + W]).try_into().expect("a block of W");
        let mut acc = *o;
        for (r, &c) in coeffs.iter().enumerate() {
            let row: &[f64; W] = rows[r * n + j..r * n + j + W].try_into().expect("a block of W");
            for q in 0..W {
                acc[q] += c * row[q];
            }
        }
        *o = acc;
        j += W;
    }
    j
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lincomb_matches_the_plain_sum_for_any_length() {
        for n in [1, 7, 8, 13, 32, 45, 64, 128] {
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
