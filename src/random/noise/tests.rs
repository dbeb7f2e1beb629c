//! Known answers, accuracy of `ln`, and bit-identity of the backends.

use super::*;

/// Random123 `tests/kat_vectors` (github.com/DEShawResearch/random123,
/// commit 9545ff6413f258be2f04c1d319d99aaef7521150, lines 24-29):
/// rounds, CTR (4 words), KEY (2 words), EXPECTED (4 words).
/// (rounds, counter, key, expected output).
type Kat = (usize, [u32; 4], [u32; 2], [u32; 4]);
const KAT: [Kat; 6] = [
    (
        7,
        [0, 0, 0, 0],
        [0, 0],
        [0x5f6fb709, 0x0d893f64, 0x4f121f81, 0x4f730a48],
    ),
    (
        7,
        [0xffffffff; 4],
        [0xffffffff; 2],
        [0x5207ddc2, 0x45165e59, 0x4d8ee751, 0x8c52f662],
    ),
    (
        7,
        [0x243f6a88, 0x85a308d3, 0x13198a2e, 0x03707344],
        [0xa4093822, 0x299f31d0],
        [0x4dfccaba, 0x190a87f0, 0xc47362ba, 0xb6b5242a],
    ),
    (
        10,
        [0, 0, 0, 0],
        [0, 0],
        [0x6627e8d5, 0xe169c58d, 0xbc57ac4c, 0x9b00dbd8],
    ),
    (
        10,
        [0xffffffff; 4],
        [0xffffffff; 2],
        [0x408f276d, 0x41c83b0e, 0xa20bc7c6, 0x6d5451fd],
    ),
    (
        10,
        [0x243f6a88, 0x85a308d3, 0x13198a2e, 0x03707344],
        [0xa4093822, 0x299f31d0],
        [0xd16cfe09, 0x94fdcceb, 0x5001e420, 0x24126ea1],
    ),
];

#[test]
fn philox_known_answers() {
    for (rounds, ctr, key, want) in KAT {
        let got = match rounds {
            7 => philox4x32::<7>(ctr, key),
            10 => philox4x32_10(ctr, key),
            _ => unreachable!(),
        };
        assert_eq!(got, want, "philox4x32-{rounds} ctr {ctr:08x?} key {key:08x?}");
    }
}

#[test]
fn lane_kernel_matches_scalar_philox() {
    // Counters straddling the 2^32 boundary of the round.
    let key = [0xa4093822, 0x299f31d0];
    let rk = round_keys::<10>(key);
    let base = (1u64 << 32) - 3;
    let w = philox_lanes::<10>(&rk, base, 0x85a308d3, 0x13198a2e);
    for i in 0..LANES {
        let r = base + i as u64;
        let want = philox4x32_10(counter(r, 0x85a308d3, 0x13198a2e), key);
        let got = [w[0][i], w[1][i], w[2][i], w[3][i]].map(|v| u32::try_from(v).unwrap());
        assert_eq!(got, want);
    }
}

/// SplitMix64, for test inputs.
struct Sm(u64);
impl Sm {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// |got - want| in units of the last place of `want`.
fn ulps(got: f64, want: f64) -> f64 {
    if got == want {
        return 0.0;
    }
    let a = want.abs();
    let ulp = if a < f64::MIN_POSITIVE {
        f64::from_bits(1)
    } else {
        f64::from_bits(a.to_bits() + 1) - a
    };
    (got - want).abs() / ulp
}

#[test]
fn uniforms_are_open_and_exact() {
    assert_eq!(u01_open_open(0), 2f64.powi(-53));
    assert_eq!(u01_open_open(u64::MAX), 1.0 - 2f64.powi(-53));
    let mut g = Sm(1);
    for _ in 0..100_000 {
        let b = g.next();
        let want = ((b >> 12) as f64 + 0.5) * 2f64.powi(-52); // exact: 53-bit odd integer
        assert_eq!(u01_open_open(b), want);
    }
}

/// Max ulp error of `ln` against std over edge and random inputs.
fn ln_max_ulp() -> (f64, f64) {
    let mut worst: f64 = 0.0;
    let mut arg = 1.0;
    let mut check = |x: f64| {
        let e = ulps(ln(x), x.ln());
        if e > worst {
            worst = e;
            arg = x;
        }
    };
    // Edges: powers of two, around 1, around sqrt(2)/2 and sqrt(2), extremes.
    for k in -1022..=1023 {
        let p = 2f64.powi(k);
        check(p);
        for d in 1..4u64 {
            check(f64::from_bits(p.to_bits() + d));
            check(f64::from_bits(p.to_bits() - d));
        }
    }
    for b in [
        1.0f64,
        core::f64::consts::SQRT_2,
        core::f64::consts::FRAC_1_SQRT_2,
        0.5,
        2.0,
    ] {
        for d in 0..2000u64 {
            check(f64::from_bits(b.to_bits() + d));
            check(f64::from_bits(b.to_bits() - d));
        }
    }
    check(f64::MIN_POSITIVE);
    check(f64::MAX);
    check(2f64.powi(-53));
    check(1.0 - 2f64.powi(-53));
    let mut g = Sm(7);
    for _ in 0..2_000_000 {
        // The generator's own inputs (the u1 grid) ...
        check(u01_open_open(g.next()));
        // ... uniform on (0, 4) ...
        check(4.0 * g.unit() + f64::MIN_POSITIVE);
        // ... and random normal bit patterns over the whole exponent range.
        let bits = g.next() & 0x7FFF_FFFF_FFFF_FFFF;
        let x = f64::from_bits(bits);
        if x.is_normal() {
            check(x);
        }
    }
    (worst, arg)
}

#[test]
fn ln_accuracy() {
    let (worst, arg) = ln_max_ulp();
    println!("ln: max error {worst:.3} ulp vs std at x = {arg:e}");
    assert!(worst <= 1.0, "ln: {worst} ulp at {arg:e}");
}

fn backends() -> Vec<Backend> {
    let mut v = vec![Backend::portable()];
    v.extend(Backend::avx2());
    v.extend(Backend::avx512());
    v
}

/// Checks the batched pairs against their scalar reference on every
/// backend, over `trials` random keys, steps, pairs (some at the top of
/// the ziggurat's range when `top`), first rounds and lengths; returns
/// (normals, through the ziggurat's slow path, beyond its tail start).
fn pairs_match_reference(seed: u64, trials: usize, top: bool) -> (usize, usize, usize) {
    let mut g = Sm(seed);
    let bs = backends();
    println!("backends tested: {:?}", bs.iter().map(|b| b.name()).collect::<Vec<_>>());
    let (mut slow, mut tails, mut total) = (0usize, 0usize, 0usize);
    for trial in 0..trials {
        let key = Key::from_u64(g.next());
        let step = g.next() as u32;
        let pair = match trial % 4 {
            0 if top => (1 << 24) - 1 - (g.next() % 3) as u32,
            _ => (g.next() % 40) as u32,
        };
        let first_round = match trial % 3 {
            0 => g.next() % 10_000,
            1 => (1u64 << 32) - (g.next() % 20), // straddles the 2^32 boundary
            _ => g.next(),
        };
        let n = [0, 1, 3, 7, 8, 9, 15, 16, 17, 100, 127, 128, 129, 1000, 2000][trial % 15];
        let scale = if trial % 2 == 0 { 1.0 } else { 0.37 };
        let mut reference: Option<(Vec<f64>, Vec<f64>)> = None;
        for &b in &bs {
            let mut e = vec![f64::NAN; n];
            let mut o = vec![f64::NAN; n];
            pair_r::<ROUNDS>(b, key, step, pair, first_round, scale, &mut e, &mut o);
            for j in 0..n {
                let r = first_round.wrapping_add(j as u64);
                let (z0, z1) = pair_at_r::<ROUNDS>(key, r, step, pair, scale);
                assert_eq!(e[j].to_bits(), z0.to_bits(), "{} trial {trial} j {j}", b.name());
                assert_eq!(o[j].to_bits(), z1.to_bits(), "{} trial {trial} j {j}", b.name());
                if b == Backend::portable() {
                    for (c, z) in [(2 * pair, z0), (2 * pair + 1, z1)] {
                        total += 1;
                        slow += usize::from(ziggurat_takes_slow_path_r::<10>(key, r, step, c));
                        tails += usize::from(z.abs() > ZIG_R * scale);
                    }
                }
            }
            match &reference {
                None => reference = Some((e, o)),
                Some((re, ro)) => {
                    assert!(re.iter().zip(&e).all(|(a, b)| a.to_bits() == b.to_bits()));
                    assert!(ro.iter().zip(&o).all(|(a, b)| a.to_bits() == b.to_bits()));
                }
            }
        }
    }
    (total, slow, tails)
}

#[test]
fn batched_paths_match_scalar_reference_bit_for_bit() {
    let (total, slow, tails) = pairs_match_reference(13, 400, true);
    println!("{total} ziggurat normals per backend, {slow} through the slow path, {tails} in the tail");
    assert!(slow > 1000 && tails > 20, "slow path not exercised enough");
}

#[test]
fn seven_round_option_matches_its_reference() {
    let key = Key::from_u64(99);
    for &b in &backends() {
        let mut e = vec![0.0; 1037];
        let mut o = vec![0.0; 1037];
        pair_r::<7>(b, key, 5, 2, 1000, 1.0, &mut e, &mut o);
        let mut differs = 0;
        for j in 0..1037 {
            let (z0, z1) = pair_at_r::<7>(key, 1000 + j as u64, 5, 2, 1.0);
            assert_eq!((e[j].to_bits(), o[j].to_bits()), (z0.to_bits(), z1.to_bits()));
            differs += usize::from(z0 != pair_at_r::<ROUNDS>(key, 1000 + j as u64, 5, 2, 1.0).0);
        }
        assert!(differs > 1000, "7 and 10 rounds are different generators");
        let mut out = vec![0.0; 7 * 19];
        fill_r::<7>(b, key, 3, 5..12, 40, 1.0, &mut out);
        for (ci, c) in (5..12).enumerate() {
            for j in 0..19 {
                assert_eq!(
                    out[ci * 19 + j].to_bits(),
                    at_r::<7>(key, 40 + j as u64, 3, c, 1.0).to_bits()
                );
            }
        }
    }
}

#[test]
fn fill_is_nested_and_matches_reference() {
    let key = Key::from_u64(0xDEAD_BEEF);
    for &b in &backends() {
        let mut wide = vec![f64::NAN; 50 * 300];
        fill_r::<ROUNDS>(b, key, 42, 0..50, 77, 2.0, &mut wide);
        for (comps, n) in [
            (0..50u32, 300usize),
            (0..24, 128),
            (0..10, 300),
            (3..8, 13),
            (4..5, 9),
            (7..8, 1),
            (0..1, 130),
            (49..50, 300),
        ] {
            let nc = comps.len();
            let mut out = vec![f64::NAN; nc * n];
            fill_r::<ROUNDS>(b, key, 42, comps.clone(), 77, 2.0, &mut out);
            for (ci, c) in comps.clone().enumerate() {
                for j in 0..n {
                    let want = at_r::<ROUNDS>(key, 77 + j as u64, 42, c, 2.0);
                    assert_eq!(out[ci * n + j].to_bits(), want.to_bits(), "comp {c} round {j}");
                    if j < 300 {
                        assert_eq!(out[ci * n + j].to_bits(), wide[c as usize * 300 + j].to_bits());
                    }
                }
            }
        }
    }
    let mut out: [f64; 0] = [];
    fill_r::<ROUNDS>(Backend::portable(), key, 0, 3..3, 0, 1.0, &mut out);
    let top = ZIG_MAX_COMPONENTS;
    let mut out = vec![0.0; 2 * 5];
    fill_r::<ROUNDS>(Backend::best(), key, 0, top - 2..top, 0, 1.0, &mut out);
    assert_eq!(out[5 + 4], at_r::<ROUNDS>(key, 4, 0, top - 1, 1.0));
}

#[test]
fn uniform_pairs_match_reference() {
    let key = Key::from_u64(5);
    for &b in &backends() {
        let n = 131;
        let (mut u1, mut u2) = (vec![0.0; n], vec![0.0; n]);
        uniform_pair_r::<10>(b, key, 3, 4, 10, &mut u1, &mut u2);
        for j in 0..n {
            let (a, c) = uniforms_at_r::<10>(key, 10 + j as u64, 3, 4);
            assert_eq!((u1[j], u2[j]), (a, c));
        }
    }
}

#[test]
fn ziggurat_tables_are_consistent() {
    let z = &ZIG;
    assert_eq!(z.x[1], ZIG_R);
    assert_eq!(z.x[ZIG_LAYERS], 0.0);
    assert_eq!(z.f[ZIG_LAYERS], 1.0);
    // Compile-time sqrt and exp agree with std to 1 ulp.
    for i in 2..ZIG_LAYERS {
        let a = -2.0 * ln(z.f[i]);
        assert!(ulps(sqrt_const(a), a.sqrt()) <= 1.0, "sqrt_const({a})");
    }
    for t in [-0.5 * ZIG_R * ZIG_R, -1.0, -0.001, 0.5, 3.0] {
        assert!(ulps(exp_const(t), t.exp()) <= 2.0, "exp_const({t})");
    }
    // x strictly decreasing, f increasing, f[i] = exp(-x^2/2), every
    // layer has area V, and the base strip equals R f(R) + the tail.
    let tail = (core::f64::consts::PI / 2.0).sqrt() * erfc_cf(ZIG_R / core::f64::consts::SQRT_2);
    assert!(
        ((z.x[0] * z.f[1]) - (ZIG_R * z.f[1] + tail)).abs() < 1e-11 * ZIG_V,
        "base strip"
    );
    for i in 1..ZIG_LAYERS {
        assert!(z.x[i + 1] < z.x[i] && z.f[i + 1] > z.f[i]);
        let e = (-0.5 * z.x[i] * z.x[i]).exp();
        assert!(((z.f[i] - e) / e).abs() < 1e-14, "f[{i}]");
        if i < ZIG_LAYERS - 1 {
            let area = z.x[i] * (z.f[i + 1] - z.f[i]);
            assert!((area - ZIG_V).abs() < 1e-13, "layer {i} area {area}");
        }
        assert_eq!(z.k[i], z.x[i + 1] / z.x[i]);
    }
    // The top layer closes the curve: its area is V to the precision of V.
    let top = z.x[ZIG_LAYERS - 1] * (1.0 - z.f[ZIG_LAYERS - 1]);
    assert!((top - ZIG_V).abs() < 1e-11, "top layer area {top}");
    // Against rand_distr 0.6's ziggurat_tables.rs (the same ZIGNOR tables,
    // printed to 18 digits by rand's utils/ziggurat_tables.py).
    for (i, want) in [
        (0, 3.910757959537090045),
        (2, 3.449278298560964462),
        (100, 1.731792314050707216),
        (255, 0.215241895913273806),
    ] {
        assert!((z.x[i] - want).abs() < 1e-12 * want, "x[{i}] {} vs {want}", z.x[i]);
    }
    let p = ziggurat_slow_path_probability();
    println!("slow-path probability {p:.6}, top layer area {top:.3e} vs V {ZIG_V:e}");
    assert!(p > 0.005 && p < 0.03);
}

/// erfc by its continued fraction (for x >= 2, error ~1e-16 relative).
fn erfc_cf(x: f64) -> f64 {
    let mut f = 0.0;
    for k in (1..200).rev() {
        f = (k as f64 / 2.0) / (x + f);
    }
    (-x * x).exp() / core::f64::consts::PI.sqrt() / (x + f)
}

#[test]
#[should_panic(expected = "component out of range")]
fn ziggurat_rejects_components_beyond_the_limit() {
    let mut out = vec![0.0; 4];
    fill_r::<ROUNDS>(
        Backend::portable(),
        Key::from_u64(1),
        0,
        ZIG_MAX_COMPONENTS - 1..ZIG_MAX_COMPONENTS + 1,
        0,
        1.0,
        &mut out,
    );
}

#[test]
fn ziggurat_slow_path_sign_is_fair() {
    // The slow path keeps the main word's sign bit: it must stay fair.
    let key = Key::from_u64(0xABCD);
    let (mut pos, mut neg) = (0usize, 0usize);
    for r in 0..400_000u64 {
        for c in 0..2 {
            if ziggurat_takes_slow_path_r::<10>(key, r, 1, c) {
                if at_r::<ROUNDS>(key, r, 1, c, 1.0) > 0.0 {
                    pos += 1;
                } else {
                    neg += 1;
                }
            }
        }
    }
    let n = (pos + neg) as f64;
    println!("slow path: {pos} positive, {neg} negative");
    assert!(((pos as f64) - n / 2.0).abs() < 4.5 * (n / 4.0).sqrt());
}

#[test]
fn the_loops_api_is_philox_10() {
    let key = Key::from_u64(0xFEED);
    let b = Backend::best();
    let mut a = vec![0.0; 6 * 33];
    let mut z = vec![0.0; 6 * 33];
    fill(b, key, 9, 2..8, 500, 0.5, &mut a);
    fill_r::<ROUNDS>(b, key, 9, 2..8, 500, 0.5, &mut z);
    assert!(a.iter().zip(&z).all(|(x, y)| x.to_bits() == y.to_bits()));
    assert_eq!(normal_at(key, 7, 9, 3, 1.0), at_r::<ROUNDS>(key, 7, 9, 3, 1.0));
    assert_ne!(normal_at(key, 7, 9, 3, 1.0), at_r::<7>(key, 7, 9, 3, 1.0));
}

#[test]
fn round_high_word_is_used() {
    let key = Key::from_u64(1);
    assert_ne!(
        uniforms_at_r::<ROUNDS>(key, 5, 0, 0),
        uniforms_at_r::<ROUNDS>(key, 5 + (1 << 32), 0, 0)
    );
    assert_ne!(
        pair_at_r::<ROUNDS>(key, 5, 0, 0, 1.0),
        pair_at_r::<ROUNDS>(key, 5 + (1 << 32), 0, 0, 1.0)
    );
}
