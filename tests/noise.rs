//! Statistical tests of the normals (fixed keys, so deterministic; each
//! bound is several standard errors wide, so a correct generator passes and
//! a biased one fails).

use core::ops::Range;

use isac::random::noise::{self, Backend, Key};

const N_ROUNDS: usize = 128;

/// A batched generator: the loop's ziggurat over Philox4x32-10
/// ([`noise::fill`]) or over Philox4x32-7 ([`noise::fill_r`]).
type Fill = fn(Backend, Key, u32, Range<u32>, u64, f64, &mut [f64]);
const ZIGGURAT: Fill = noise::fill;
const ZIGGURAT_7: Fill = |b, k, s, c, f, sc, out| noise::fill_r::<7>(b, k, s, c, f, sc, out);

/// `steps * 2^15` normals of one key: components 0..256, rounds 0..128.
fn sample_steps(fill: Fill, key: Key, scale: f64, steps: u32) -> Vec<f64> {
    let b = Backend::best();
    let comps = 256u32;
    let mut all = Vec::with_capacity(steps as usize * comps as usize * N_ROUNDS);
    let mut out = vec![0.0; comps as usize * N_ROUNDS];
    for step in 0..steps {
        fill(b, key, step, 0..comps, 0, scale, &mut out);
        all.extend_from_slice(&out);
    }
    all
}

/// 2^21 normals of one key: steps 0..64, components 0..256, rounds 0..128.
fn sample(fill: Fill, key: Key, scale: f64) -> Vec<f64> {
    sample_steps(fill, key, scale, 64)
}

/// Numerical Recipes' erfc (fractional error < 1.2e-7 everywhere).
fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let p = -z * z - 1.26551223
        + t * (1.00002368
            + t * (0.37409196
                + t * (0.09678418
                    + t * (-0.18628806
                        + t * (0.27886807
                            + t * (-1.13520398 + t * (1.48851587 + t * (-0.82215223 + t * 0.17087277))))))));
    let r = t * p.exp();
    if x >= 0.0 {
        r
    } else {
        2.0 - r
    }
}

fn phi(x: f64) -> f64 {
    0.5 * erfc(-x / std::f64::consts::SQRT_2)
}

fn corr(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    sab / (saa * sbb).sqrt()
}

#[test]
fn normal_cdf_helper_is_accurate() {
    assert!((phi(1.0) - 0.841_344_746_068_542_9).abs() < 1e-7);
    assert!((phi(-2.0) - 0.022_750_131_948_179_2).abs() < 1e-8);
    assert!((2.0 * phi(-3.0) - 0.002_699_796_063_260_2).abs() < 1e-8);
}

#[test]
fn ziggurat_moments_tails_and_ks() {
    // Tail: R + t with t = -ln(U) / R, U >= 2^-53.
    let max_abs = noise::ZIG_R + 53.0 * std::f64::consts::LN_2 / noise::ZIG_R;
    moments_tails_and_ks_of(ZIGGURAT, max_abs);
    moments_tails_and_ks_of(ZIGGURAT_7, max_abs);
}

fn moments_tails_and_ks_of(fill: Fill, max_abs: f64) {
    let z = sample(fill, Key::from_u64(0x5EED_0001), 1.0);
    let n = z.len() as f64;
    let mean = z.iter().sum::<f64>() / n;
    let m2 = z.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
    let m3 = z.iter().map(|x| (x - mean).powi(3)).sum::<f64>() / n;
    let m4 = z.iter().map(|x| (x - mean).powi(4)).sum::<f64>() / n;
    let skew = m3 / m2.powf(1.5);
    let exkurt = m4 / (m2 * m2) - 3.0;
    println!("n {n} mean {mean:.5} var {m2:.5} skew {skew:.5} excess kurtosis {exkurt:.5}");
    let k = 4.5; // standard errors allowed
    assert!(mean.abs() < k / n.sqrt(), "mean {mean}");
    assert!((m2 - 1.0).abs() < k * (2.0 / n).sqrt(), "variance {m2}");
    assert!(skew.abs() < k * (6.0 / n).sqrt(), "skewness {skew}");
    assert!(exkurt.abs() < k * (24.0 / n).sqrt(), "excess kurtosis {exkurt}");

    for (t, p) in [
        (1.0, 0.317_310_507_862_914_1),
        (2.0, 0.045_500_263_896_358_4),
        (3.0, 0.002_699_796_063_260_2),
        (4.0, 6.334_248_366_623_996e-5),
    ] {
        let count = z.iter().filter(|x| x.abs() > t).count() as f64;
        let (expect, se) = (n * p, (n * p * (1.0 - p)).sqrt());
        println!("P(|z| > {t}): {count} vs {expect:.1} +- {se:.1}");
        assert!((count - expect).abs() < k * se, "P(|z|>{t}): {count} vs {expect}");
    }
    let max = z.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    assert!(max <= max_abs, "max |z| {max}");

    // Kolmogorov-Smirnov against Phi.
    let mut s = z.clone();
    s.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let mut d: f64 = 0.0;
    for (i, &x) in s.iter().enumerate() {
        let f = phi(x);
        d = d.max((f - i as f64 / n).abs()).max(((i + 1) as f64 / n - f).abs());
    }
    let ks = d * n.sqrt();
    println!("KS: D = {d:.2e}, sqrt(n) D = {ks:.3} (0.1% critical value 1.95)");
    assert!(ks < 1.95, "KS sqrt(n) D = {ks}");

    // Chi-square of Phi(z) in 1000 equiprobable bins (too good a fit fails too).
    let bins = 1000;
    let mut h = vec![0usize; bins];
    for &x in &z {
        h[((phi(x) * bins as f64) as usize).min(bins - 1)] += 1;
    }
    let e = n / bins as f64;
    let chi2: f64 = h.iter().map(|&c| (c as f64 - e).powi(2) / e).sum();
    let (df, sd) = ((bins - 1) as f64, (2.0 * (bins - 1) as f64).sqrt());
    println!("chi2 = {chi2:.1} (df {df}, sd {sd:.1})");
    assert!((chi2 - df).abs() < k * sd, "chi2 {chi2}");
}

#[test]
fn ziggurat_scale_is_applied() {
    scale_is_applied_of(ZIGGURAT);
}

fn scale_is_applied_of(fill: Fill) {
    let z = sample(fill, Key::from_u64(0x5EED_0002), 2.5);
    let n = z.len() as f64;
    let var = z.iter().map(|x| x * x).sum::<f64>() / n;
    assert!((var - 6.25).abs() < 4.5 * 6.25 * (2.0 / n).sqrt(), "var {var}");
}

#[test]
fn ziggurat_independence() {
    independence_of(ZIGGURAT);
}

fn independence_of(fill: Fill) {
    let b = Backend::best();
    let (n, steps, pairs) = (N_ROUNDS, 64u32, 64u32);
    let k0 = Key::from_u64(0x5EED_0003);
    let k1 = Key::from_u64(0x5EED_0004); // neighbouring key
                                         // vals[key][step][comp][round]
    let gen = |key: Key| {
        let mut v = Vec::new();
        let mut out = vec![0.0; 2 * pairs as usize * n];
        for t in 0..steps {
            fill(b, key, t, 0..2 * pairs, 0, 1.0, &mut out);
            v.push(out.clone());
        }
        v
    };
    let a = gen(k0);
    let other = gen(k1);
    let at = |v: &Vec<Vec<f64>>, t: usize, comp: usize, j: usize| v[t][comp * n + j];
    let pairs_of = |name: &str, f: &dyn Fn(usize, usize, usize) -> Option<(f64, f64)>, sq: bool| {
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for t in 0..steps as usize {
            for comp in 0..2 * pairs as usize {
                for j in 0..n {
                    if let Some((p, q)) = f(t, comp, j) {
                        x.push(if sq { p * p } else { p });
                        y.push(if sq { q * q } else { q });
                    }
                }
            }
        }
        let r = corr(&x, &y);
        let lim = 4.5 / (x.len() as f64).sqrt();
        println!(
            "corr {name}{}: {r:+.5} (limit {lim:.5}, {} pairs)",
            if sq { " (squares)" } else { "" },
            x.len()
        );
        assert!(r.abs() < lim, "{name}: corr {r}");
    };
    for sq in [false, true] {
        pairs_of(
            "z0 vs z1 of a pair",
            &|t, c, j| (c % 2 == 0).then(|| (at(&a, t, c, j), at(&a, t, c + 1, j))),
            sq,
        );
        pairs_of(
            "neighbouring rounds",
            &|t, c, j| (j + 1 < n).then(|| (at(&a, t, c, j), at(&a, t, c, j + 1))),
            sq,
        );
        pairs_of(
            "neighbouring steps",
            &|t, c, j| (t + 1 < steps as usize).then(|| (at(&a, t, c, j), at(&a, t + 1, c, j))),
            sq,
        );
        pairs_of(
            "neighbouring pairs",
            &|t, c, j| (c + 2 < 2 * pairs as usize).then(|| (at(&a, t, c, j), at(&a, t, c + 2, j))),
            sq,
        );
        pairs_of(
            "neighbouring keys",
            &|t, c, j| Some((at(&a, t, c, j), at(&other, t, c, j))),
            sq,
        );
    }
}

#[test]
fn ziggurat_slow_path_frequency() {
    // Fraction of draws that leave the fast path vs 1 - mean(k[i]).
    let key = Key::from_u64(0x5EED_0005);
    let p = noise::ziggurat_slow_path_probability();
    let mut slow = 0usize;
    let mut n = 0usize;
    for step in 0..16u32 {
        for comp in 0..32u32 {
            for round in 0..4096u64 {
                n += 1;
                slow += usize::from(noise::ziggurat_takes_slow_path_r::<10>(key, round, step, comp));
            }
        }
    }
    let (expect, se) = (n as f64 * p, (n as f64 * p * (1.0 - p)).sqrt());
    println!(
        "slow path: {slow} of {n} ({:.5}%) vs {expect:.1} +- {se:.1} ({:.5}%)",
        100.0 * slow as f64 / n as f64,
        100.0 * p
    );
    assert!((slow as f64 - expect).abs() < 4.5 * se, "slow path {slow} vs {expect}");
}

#[test]
fn ziggurat_tail_beyond_r() {
    // 2^25 normals; the part beyond R (about 8,700 values) must have the
    // right frequency and, conditionally, the normal tail's shape.
    let r = noise::ZIG_R;
    let z = sample_steps(ZIGGURAT, Key::from_u64(0x5EED_0006), 1.0, 1024);
    let n = z.len() as f64;
    let mut t: Vec<f64> = z.iter().filter(|x| x.abs() > r).map(|x| x.abs()).collect();
    drop(z);
    let q = |x: f64| erfc(x / std::f64::consts::SQRT_2); // P(|Z| > x)
    let p = q(r);
    let (expect, se) = (n * p, (n * p * (1.0 - p)).sqrt());
    println!("P(|z| > R = {r}): {} vs {expect:.1} +- {se:.1}", t.len());
    assert!(
        (t.len() as f64 - expect).abs() < 4.5 * se,
        "tail count {} vs {expect}",
        t.len()
    );
    // Conditional KS: F(x) = 1 - Q(x) / Q(R) for x > R.
    t.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let m = t.len() as f64;
    let mut d: f64 = 0.0;
    for (i, &x) in t.iter().enumerate() {
        let f = 1.0 - q(x) / p;
        d = d.max((f - i as f64 / m).abs()).max(((i + 1) as f64 / m - f).abs());
    }
    println!(
        "tail KS: D = {d:.3e}, sqrt(m) D = {:.3} (0.1% critical value 1.95); max |z| {:.3}",
        d * m.sqrt(),
        t[t.len() - 1]
    );
    assert!(d * m.sqrt() < 1.95, "tail KS {}", d * m.sqrt());
    // Mean excess over R (exactly computable: E[|Z| - R | |Z| > R]).
    let mean_excess = t.iter().map(|x| x - r).sum::<f64>() / m;
    let pdf = (-0.5 * r * r).exp() * (2.0 / std::f64::consts::PI).sqrt();
    let want = pdf / p - r;
    println!("mean excess over R: {mean_excess:.5} vs {want:.5}");
    // sd of the excess is below its mean for this tail; 4.5 se with sd <= want.
    assert!(
        (mean_excess - want).abs() < 4.5 * want / m.sqrt(),
        "mean excess {mean_excess} vs {want}"
    );
}
