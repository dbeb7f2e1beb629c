//! gemm's AVX-512 kernel gives the AVX2 kernel's bits, and a product's
//! bits do not depend on how its operands are laid out in memory. The
//! training's matrix products run on gemm's AVX-512 micro-kernel where the
//! CPU has AVX-512F and on its AVX2 one elsewhere (or under
//! `ISAC_SIMD=avx2`); the patched gemm-common hands every product whose sums
//! would reduce across SIMD lanes to the AVX2 kernel, and packs strided
//! operands a cache line at a time (vendor/gemm-common/README.md). The
//! tests that compare the two kernels run them in two processes of the same
//! binary, so they need a CPU with AVX-512F; on one without it they print
//! why and pass (both processes would run the AVX2 kernel).

use crate::util::*;
use crate::vector_units::{assert_same_wide_runs, wide_run, WIDE};
use std::process::Command;

/// The environment variable that makes `products_match_a_double_precision_reference`
/// also write the hash of every product to the file it names.
const HASHES_TO: &str = "ISAC_TEST_GEMM_HASHES_TO";

/// Inner dimensions around the SIMD widths, the micro-kernels' tile sizes,
/// the horizontal kernels' 16 x 16 limit and the 512-deep k-blocking.
const DIMS: [usize; 16] = [1, 2, 3, 4, 5, 8, 15, 16, 17, 33, 64, 65, 100, 257, 513, 1025];

/// A deterministic uniform value in [-1, 1) (a linear congruential step).
fn next(state: &mut u64) -> f32 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*state >> 40) as f32 / (1u32 << 24) as f32) * 2.0 - 1.0
}

/// FNV-1a over the bits of a product.
fn hash(v: &[f32]) -> u64 {
    v.iter()
        .flat_map(|x| x.to_bits().to_le_bytes())
        .fold(0xcbf29ce484222325, |h, b| (h ^ b as u64).wrapping_mul(0x100000001b3))
}

#[test]
fn products_match_a_double_precision_reference() {
    // Every shape of DIMS^3 up to 2^24 multiply-adds, in the eight layouts
    // (row- or column-major lhs, rhs and destination), with and without
    // reading the destination, serial and on two threads, through the gemm
    // entry burn's flex backend calls. Each product is checked against a
    // double-precision one (those up to 2^20 multiply-adds); with HASHES_TO set, the hashes are written.
    let gemm = gemm_f32::gemm::f32::get_gemm_fn();
    let mut seed = 1;
    let mut hashes = String::new();
    let mut worst = 0f64;
    for &m in &DIMS {
        for &n in &DIMS {
            for &k in &DIMS {
                if m * n * k > 1 << 24 {
                    continue;
                }
                let lhs: Vec<f32> = (0..m * k).map(|_| next(&mut seed)).collect();
                let rhs: Vec<f32> = (0..k * n).map(|_| next(&mut seed)).collect();
                let init: Vec<f32> = (0..m * n).map(|_| next(&mut seed)).collect();
                for layout in 0..8 {
                    let (lhs_cs, lhs_rs) = if layout & 1 == 0 { (1, k) } else { (m, 1) };
                    let (rhs_cs, rhs_rs) = if layout & 2 == 0 { (1, n) } else { (k, 1) };
                    let (dst_cs, dst_rs) = if layout & 4 == 0 { (1, n) } else { (m, 1) };
                    for (read_dst, alpha, beta) in [(false, 0.0f32, 1.0f32), (true, 0.5, -1.5)] {
                        let mut serial: Option<Vec<f32>> = None;
                        for parallelism in [gemm_common::Parallelism::None, gemm_common::Parallelism::Rayon(2)] {
                            let mut dst = init.clone();
                            // SAFETY: every stride pair addresses its m x k,
                            // k x n or m x n buffer within bounds.
                            unsafe {
                                gemm(
                                    m,
                                    n,
                                    k,
                                    dst.as_mut_ptr(),
                                    dst_cs as isize,
                                    dst_rs as isize,
                                    read_dst,
                                    lhs.as_ptr(),
                                    lhs_cs as isize,
                                    lhs_rs as isize,
                                    rhs.as_ptr(),
                                    rhs_cs as isize,
                                    rhs_rs as isize,
                                    alpha,
                                    beta,
                                    false,
                                    false,
                                    false,
                                    parallelism,
                                );
                            }
                            hashes += &format!("{m} {n} {k} {layout} {read_dst} {:016x}\n", hash(&dst));
                            // Threads split the output, never a sum: the
                            // product on two threads is the serial one's bits
                            // (which lets trainings run side by side, one
                            // thread each, and give the models of one on many).
                            if let Some(serial) = &serial {
                                assert!(
                                    serial.iter().zip(&dst).all(|(a, b)| a.to_bits() == b.to_bits()),
                                    "{m} x {n} x {k}, layout {layout}: two threads differ from one"
                                );
                                continue;
                            }
                            if m * n * k <= 1 << 20 {
                                for i in 0..m {
                                    for j in 0..n {
                                        let dot: f64 = (0..k)
                                            .map(|p| {
                                                lhs[i * lhs_rs + p * lhs_cs] as f64
                                                    * rhs[p * rhs_rs + j * rhs_cs] as f64
                                            })
                                            .sum();
                                        let want =
                                            alpha as f64 * init[i * dst_rs + j * dst_cs] as f64 + beta as f64 * dot;
                                        let err = (dst[i * dst_rs + j * dst_cs] as f64 - want).abs() / (k as f64 + 1.0);
                                        worst = worst.max(err);
                                    }
                                }
                            }
                            serial = Some(dst);
                        }
                    }
                }
            }
        }
    }
    assert!(worst < 1e-6, "a product is off by {worst} per multiply-add");
    if let Some(path) = std::env::var_os(HASHES_TO) {
        std::fs::write(path, hashes).unwrap();
    }
}

#[test]
fn packed_products_do_not_depend_on_the_operands_layout() {
    // Shapes that take the packed micro-kernels (no lane-reducing path):
    // every element is one FMA chain over k in order, so the eight layouts,
    // whose operands gemm packs by different copies (contiguous, strided
    // gathers along k, or read in place), give the same bits. Among them
    // the weight gradients' layout: a row-major operand of 512 and 1024
    // columns gathered across rows.
    let gemm = gemm_f32::gemm::f32::get_gemm_fn();
    let mut seed = 3;
    for (m, n, k) in [
        (64, 64, 64),
        (97, 130, 257),
        (200, 65, 520),
        (1024, 70, 512),
        (64, 200, 1024),
    ] {
        let lhs: Vec<f32> = (0..m * k).map(|_| next(&mut seed)).collect();
        let rhs: Vec<f32> = (0..k * n).map(|_| next(&mut seed)).collect();
        let mut first: Option<Vec<f32>> = None;
        for layout in 0..8 {
            // The same matrices, stored row- or column-major.
            let (lhs_cs, lhs_rs) = if layout & 1 == 0 { (1, k) } else { (m, 1) };
            let (rhs_cs, rhs_rs) = if layout & 2 == 0 { (1, n) } else { (k, 1) };
            let (dst_cs, dst_rs) = if layout & 4 == 0 { (1, n) } else { (m, 1) };
            let stored = |v: &[f32], rows: usize, cols: usize, rs: usize, cs: usize| {
                let mut out = vec![0.0f32; rows * cols];
                for i in 0..rows {
                    for j in 0..cols {
                        out[i * rs + j * cs] = v[i * cols + j];
                    }
                }
                out
            };
            let (a, b) = (stored(&lhs, m, k, lhs_rs, lhs_cs), stored(&rhs, k, n, rhs_rs, rhs_cs));
            for parallelism in [gemm_common::Parallelism::None, gemm_common::Parallelism::Rayon(2)] {
                let mut dst = vec![0.0f32; m * n];
                // SAFETY: every stride pair addresses its m x k, k x n or
                // m x n buffer within bounds.
                unsafe {
                    gemm(
                        m,
                        n,
                        k,
                        dst.as_mut_ptr(),
                        dst_cs as isize,
                        dst_rs as isize,
                        false,
                        a.as_ptr(),
                        lhs_cs as isize,
                        lhs_rs as isize,
                        b.as_ptr(),
                        rhs_cs as isize,
                        rhs_rs as isize,
                        0.0,
                        1.0,
                        false,
                        false,
                        false,
                        parallelism,
                    );
                }
                // Back to row-major, to compare.
                let dst: Vec<f32> = (0..m * n).map(|e| dst[(e / n) * dst_rs + (e % n) * dst_cs]).collect();
                match &first {
                    None => first = Some(dst),
                    Some(want) => {
                        let differ = want
                            .iter()
                            .zip(&dst)
                            .filter(|(a, b)| a.to_bits() != b.to_bits())
                            .count();
                        assert_eq!(
                            differ, 0,
                            "{m} x {n} x {k}, layout {layout}: {differ} elements differ from layout 0"
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn the_avx512_and_avx2_kernels_give_the_same_products_to_the_bit() {
    if !has_avx512_or_says_why() {
        return;
    }
    let d = Dir::new();
    let run = |cap: Option<&str>, file: &str| {
        let mut c = Command::new(std::env::current_exe().unwrap());
        c.args([
            "--exact",
            "gemm_kernels::products_match_a_double_precision_reference",
            "--test-threads",
            "1",
        ])
        .env(HASHES_TO, d.join(file))
        .env_remove("ISAC_SIMD");
        if let Some(cap) = cap {
            c.env("ISAC_SIMD", cap);
        }
        let out = c.output().unwrap();
        assert!(
            out.status.success(),
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        std::fs::read_to_string(d.join(file)).unwrap()
    };
    let (wide, narrow) = (run(None, "avx512.txt"), run(Some("avx2"), "avx2.txt"));
    assert!(wide.lines().count() > 10_000, "{} products", wide.lines().count());
    let differ: Vec<_> = wide
        .lines()
        .zip(narrow.lines())
        .filter(|(a, b)| a != b)
        .take(5)
        .collect();
    assert!(differ.is_empty(), "AVX-512 against AVX2 products: {differ:?}");
    assert_eq!(wide.lines().count(), narrow.lines().count());
}

#[test]
fn training_is_the_same_on_the_avx512_and_avx2_kernels() {
    // The paper's network trained natively (gemm's AVX-512 kernel on an
    // AVX-512 CPU) and under ISAC_SIMD=avx2: the same rows and trainings.
    if !has_avx512_or_says_why() {
        return;
    }
    let d = Dir::new();
    d.create("wide.toml", WIDE);
    d.isac(&wide_run("wide")).env_remove("ISAC_SIMD").ok();
    d.isac(&wide_run("narrow")).env("ISAC_SIMD", "avx2").ok();
    let narrow = d.manifest("narrow/wide.json");
    assert_eq!(narrow.provenance.cpu.as_ref().unwrap().simd, "avx2");
    assert_same_wide_runs(&d, "wide", "narrow");
}

/// Whether this CPU has AVX-512F; when it has not, prints why the calling
/// test passes without comparing (both processes would run the AVX2 kernel).
fn has_avx512_or_says_why() -> bool {
    let has = isac::base::isa::Backend::avx512().is_some();
    if !has {
        eprintln!("skipped: this CPU has no AVX-512F, so gemm runs its AVX2 kernel only");
    }
    has
}
