//! Bad input: every error is one line, exit 2, names the file or key, and
//! damages nothing; truncated, garbled and random configs never panic. The
//! error lines a person reads are snapshotted.

use std::fmt::Write;

use isac::config;
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::util::*;

#[test]
fn bad_input_is_one_line_exit_2_and_damages_nothing() {
    let d = Dir::new();
    d.create("out/small.csv", "precious");
    d.create("blocker", "a file, not a folder");
    let cases: Vec<(&str, String, Vec<&str>, &str)> = vec![
        ("malformed", "name = \"x\"\n[[sensors]".into(), vec![], "line 2, column"),
        (
            "unknown key",
            edit(SMALL, "seed = 3", "seed = 3\nsede = 4"),
            vec![],
            "sede",
        ),
        (
            "unknown key in table",
            edit(SMALL, "steps = 60", "steps = 60\nsteps_ = 1"),
            vec![],
            "simulation",
        ),
        (
            "comp above obs",
            edit(SMALL, "comp_dims = [2, 4]", "comp_dims = [9]"),
            vec![],
            "sweep[1].comp_dims",
        ),
        (
            "zero noise",
            edit(SMALL, "obs_dim = 8", "obs_dim = 8\nnoise = 0"),
            vec![],
            "sensors[0].noise",
        ),
        (
            "negative dt",
            edit(SMALL, "seed = 3", "seed = 3\n[plant]\ndt = -0.1"),
            vec![],
            "plant.dt",
        ),
        (
            "empty methods",
            edit(SMALL, "methods = [\"uc\"]", "methods = []"),
            vec![],
            "sweep[0].methods",
        ),
        ("no sweep", "[[sensors]]\nobs_dim = 3\n".into(), vec![], "sweep"),
        (
            "obs above rows",
            edit(SMALL, "obs_dims = [2, 8]", "obs_dims = [9]"),
            vec![],
            "sweep[0].obs_dims",
        ),
        ("bad override", SMALL.into(), vec!["--set", "plant.dt"], "--set"),
        (
            "dt overflows B",
            SMALL.into(),
            vec!["--set", "plant.dt=1e308"],
            "plant.dt: 1e308 is too large",
        ),
        (
            "dt too extreme for the DARE",
            SMALL.into(),
            vec!["--set", "plant.dt=1e100"],
            "plant.dt: 1e100 is too extreme",
        ),
        (
            "rounds beyond memory",
            SMALL.into(),
            vec!["--set", "simulation.test_rounds=100000000000"],
            "simulation.test_rounds: the sweep would need about",
        ),
        (
            "rows beyond memory",
            SMALL.into(),
            vec!["--set", "sensors.0.obs_dim=1000000000"],
            "sensors[0].obs_dim: the sweep would need about",
        ),
        ("unwritable out", SMALL.into(), vec!["--out", "blocker/sub"], "blocker"),
        (
            "unknown quantizer",
            edit(SMALL, "seed = 3", "seed = 3\n[link]\nquantizer = \"lloyd\""),
            vec![],
            "link.quantizer",
        ),
        (
            "zero bits",
            edit(SMALL, "seed = 3", "seed = 3\n[link]\nquantizer = \"uniform\"\nbits = 0"),
            vec![],
            "link.bits",
        ),
        (
            "bits beyond 16",
            edit(SMALL, "seed = 3", "seed = 3\n[link]\nquantizer = \"dithered\""),
            vec!["--set", "sweep.0.bits=[4, 17]"],
            "sweep[0].bits",
        ),
        (
            "bits without a quantizer",
            edit(SMALL, "obs_dim = 8", "obs_dim = 8\nbits = 4"),
            vec![],
            "sensors[0].bits",
        ),
        (
            "zero range",
            edit(
                SMALL,
                "seed = 3",
                "seed = 3\n[link]\nquantizer = \"dithered\"\nrange = 0",
            ),
            vec![],
            "link.range",
        ),
        (
            "sweep bits beside sensor bits",
            edit(
                SMALL,
                "obs_dim = 8",
                "obs_dim = 8\nbits = 4\n[link]\nquantizer = \"dithered\"",
            ),
            vec!["--set", "sweep.0.bits=[2]"],
            "sweep[0].bits",
        ),
        (
            "quantiser training on real-number links",
            edit(
                SMALL,
                "seed = 3",
                "seed = 3\n[autoencoder]\nquantizer_training = \"noise\"",
            ),
            vec![],
            "autoencoder.quantizer_training",
        ),
        (
            "quantiser training on batches of one",
            edit(
                SMALL,
                "seed = 3",
                "seed = 3\n[link]\nquantizer = \"dithered\"\n[autoencoder]\nbatch_size = 1\nquantizer_training = \"noise\"",
            ),
            vec![],
            "autoencoder.batch_size",
        ),
        (
            "unknown quantiser training",
            edit(
                SMALL,
                "seed = 3",
                "seed = 3\n[link]\nquantizer = \"dithered\"\n[autoencoder]\nquantizer_training = \"soft\"",
            ),
            vec![],
            "quantizer_training",
        ),
        (
            "bit budgets without bits",
            edit(SMALL, "seed = 3", "seed = 3\n[link]\nquantizer = \"dithered\""),
            vec!["--set", "sweep.1.comp_dims=[]", "--set", "sweep.1.bit_budgets=[8]"],
            "sweep[1].bit_budgets",
        ),
        (
            "snapshot at epoch 0",
            edit(SMALL, "seed = 3", "seed = 3\n[autoencoder]\nsnapshots = [0, 2]"),
            vec![],
            "autoencoder.snapshots",
        ),
        (
            "snapshot beyond the epochs",
            edit(SMALL, "seed = 3", "seed = 3\n[autoencoder]\nepochs = 4\nsnapshots = [2, 6]"),
            vec![],
            "autoencoder.snapshots",
        ),
        (
            "snapshots not ascending",
            edit(SMALL, "seed = 3", "seed = 3\n[autoencoder]\nsnapshots = [3, 2]"),
            vec![],
            "autoencoder.snapshots",
        ),
        (
            "snapshots over a quantised link",
            edit(
                SMALL,
                "seed = 3",
                "seed = 3\n[link]\nquantizer = \"dithered\"\n[autoencoder]\nsnapshots = [1]",
            ),
            vec![],
            "autoencoder.snapshots",
        ),
    ];
    let mut report = String::new();
    for (what, text, extra, needle) in cases {
        let cfg = d.create("small.toml", &text);
        let mut args = vec!["run", cfg.to_str().unwrap()];
        if !extra.contains(&"--out") {
            args.extend(["--out", "out"]);
        }
        args.extend(extra.iter().copied());
        // A fixed memory limit (24 GiB) and thread count: the same refusals on every machine.
        let out = d
            .isac(&args)
            .args(["--threads", "2"])
            .env("ISAC_MEMORY_LIMIT", "25769803776")
            .output();
        let err = &out.stderr;
        assert_eq!(out.code(), Some(2), "{what}: {out}");
        assert_eq!(err.trim_end().lines().count(), 1, "{what}: one line: {out}");
        assert!(err.contains(needle), "{what}: `{needle}` not in {err}");
        assert!(!err.contains("panicked"), "{what}: {out}");
        if needle != "--set" && needle != "blocker" {
            assert!(err.contains("small.toml"), "{what}: names the file: {err}");
        }
        assert_eq!(d.read("out/small.csv"), "precious", "{what}");
        writeln!(
            report,
            "{what}\n  $ isac {}\n  exit {}: {}",
            args.join(" "),
            out.code().unwrap(),
            err.trim_end()
        )
        .unwrap();
    }
    let out = d.isac(&["run", "missing.toml"]).fails();
    assert!(out.stderr.contains("missing.toml"), "{out}");
    writeln!(
        report,
        "missing file\n  $ isac run missing.toml\n  exit {}: {}",
        out.code().unwrap(),
        out.stderr.trim_end()
    )
    .unwrap();
    snapshot_settings(&d).bind(|| insta::assert_snapshot!("bad_input_errors", report));
}

#[test]
fn an_unknown_isac_simd_is_an_input_error_and_the_known_ones_run() {
    let d = Dir::new();
    d.create("small.toml", SMALL);
    d.create("out/small.csv", "precious");
    let out = d
        .isac(&["run", "small.toml", "--out", "out"])
        .env("ISAC_SIMD", "avx3")
        .output();
    assert_eq!(out.code(), Some(2), "{out}");
    assert_eq!(
        out.stderr.trim_end(),
        "isac: error: environment: ISAC_SIMD: `avx3` is not one of portable, avx2, avx512f",
        "{out}"
    );
    assert_eq!(d.read("out/small.csv"), "precious");
    for ok in ["portable", "avx2", "avx512f"] {
        let out = d.isac(&["check", "small.toml"]).env("ISAC_SIMD", ok).output();
        assert_eq!(out.code(), Some(0), "{ok}: {out}");
    }
}

#[test]
fn bad_allocations_and_budgets_are_input_errors() {
    let d = Dir::new();
    let mut report = String::new();
    for (what, from, to, key) in [
        (
            "wrong length",
            "allocations = [[12, 0], [0, 12], [12, 12]]",
            "allocations = [[12]]",
            "sweep[0].allocations",
        ),
        (
            "above obs dim",
            "budgets = [3, 6]",
            "allocations = [[13, 1]]",
            "sweep[1].allocations",
        ),
        (
            "uc partial",
            "allocations = [[12, 0], [0, 12], [12, 12]]",
            "allocations = [[5, 0]]",
            "sweep[0].allocations",
        ),
        (
            "unmeetable budget",
            "budgets = [3, 6]",
            "budgets = [25]",
            "sweep[1].budgets",
        ),
        (
            "two kinds",
            "budgets = [3, 6]",
            "budgets = [3]\ncomp_dims = [2]",
            "sweep[1].",
        ),
        (
            "greedy without budgets",
            "budgets = [3, 6]",
            "comp_dims = [2]\nsearch = \"greedy\"",
            "sweep[1].search",
        ),
    ] {
        d.create("bad.toml", edit(TWO_SENSORS, from, to));
        let out = d.isac(&["run", "bad.toml", "--out", "o"]).output();
        let err = &out.stderr;
        assert_eq!(out.code(), Some(2), "{what}: {out}");
        assert_eq!(err.trim().lines().count(), 1, "{what}: {out}");
        assert!(err.contains("bad.toml") && err.contains(key), "{what}: {out}");
        writeln!(
            report,
            "{what}: {from:?} -> {to:?}\n  exit {}: {}",
            out.code().unwrap(),
            err.trim_end()
        )
        .unwrap();
    }
    snapshot_settings(&d).bind(|| insta::assert_snapshot!("bad_allocation_errors", report));
}

#[test]
fn truncated_and_garbled_configs_never_panic() {
    // Every prefix of every committed config, and random byte edits of each,
    // parse to a config or to an error naming the file; none panics.
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(0x9e37_79b9_7f4a_7c15);
    let configs = Dir::repo()
        .list("configs")
        .into_iter()
        .filter(|p| p.extension().is_some_and(|e| e == "toml"));
    for path in configs {
        let text = std::fs::read_to_string(path).unwrap();
        let bytes = text.as_bytes();
        let mut variants: Vec<Vec<u8>> = (0..bytes.len()).step_by(7).map(|n| bytes[..n].to_vec()).collect();
        for _ in 0..200 {
            let mut b = bytes.to_vec();
            for _ in 0..rng.random_range(1..=4) {
                let i = rng.random_range(0..b.len());
                let alphabet = b"=[]\"0123456789.,-#\n abcxyz";
                b[i] = alphabet[rng.random_range(0..alphabet.len())];
            }
            variants.push(b);
        }
        for v in variants {
            let t = String::from_utf8_lossy(&v);
            if let Err(e) = config::parse(&t, "fuzz.toml", "fuzz", &[]) {
                let msg = e.to_string();
                assert!(msg.starts_with("fuzz.toml: ") && !msg.contains('\n'), "{msg}");
            }
        }
    }
}

#[test]
fn check_never_panics_on_random_or_truncated_configs() {
    // The binary, not only the parser: every outcome is a listing (exit 0)
    // or one error line naming the file (exit 2).
    let d = Dir::new();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(0x2545_f491_4f6c_dd1d);
    let base = SHARDED.as_bytes();
    for case in 0..40 {
        let mut v: Vec<u8> = if case % 2 == 0 {
            base[..rng.random_range(0..base.len())].to_vec()
        } else {
            let mut b = base.to_vec();
            for _ in 0..rng.random_range(1..=6) {
                let i = rng.random_range(0..b.len());
                b[i] = rng.random::<u8>();
            }
            b
        };
        if case % 10 == 9 {
            v = (0..rng.random_range(0..300)).map(|_| rng.random::<u8>()).collect();
        }
        d.create("fuzz.toml", &v);
        let out = d.isac(&["check", "fuzz.toml"]).output();
        let err = &out.stderr;
        assert!(!err.contains("panicked"), "case {case}: {out}");
        match out.code() {
            Some(0) => {}
            Some(2) => {
                assert_eq!(err.trim_end().lines().count(), 1, "case {case}: {out}");
                assert!(err.contains("fuzz.toml"), "case {case}: {out}");
            }
            other => panic!("case {case}: exit {other:?}: {out}"),
        }
    }
}
