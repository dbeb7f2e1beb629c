//! `isac run` and `isac check` end to end: the CSV and manifest written,
//! determinism across threads and code paths, `--set` overrides.

use crate::util::*;

#[test]
fn run_writes_csv_and_manifest_and_is_deterministic() {
    let d = Dir::new();
    d.create("small.toml", SMALL);
    d.isac(&["run", "small.toml", "--out", "a", "--threads", "1"]).ok();
    let text = d.read("a/small.csv");
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "experiment,method,mode,search,obs_dims,comp_dims,budget,bits,bits_per_step,entropy_bits_per_step,\
         cost_ratio,coded_bits_per_step,bound_bits_per_step,seed,rounds,steps,loss,delay,arrival_rate,threshold,tx_rate,\
         recon_mse,state_mse,lqr_cost,recon_mse_se,state_mse_se,lqr_cost_se,\
         state_mse_vs_uc,state_mse_vs_uc_se,lqr_cost_vs_uc,lqr_cost_vs_uc_se,\
         state_mse_median,state_mse_p90,lqr_cost_median,lqr_cost_p90,\
         spectral_radius,selection_state_mse,selection_lqr_cost,\
         diverged_rounds,seconds,best,point_id,check"
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 6);
    assert_eq!(
        &rows[0][..21],
        ["small", "uc", "online", "", "2", "2", "2", "", "", "", "", "", "", "3", "30", "60", "", "", "", "", ""]
    );
    assert_eq!(rows[0][21], "0");
    assert_eq!(&rows[4][1..6], ["pca", "offline", "", "8", "2"]);
    assert_eq!(rows[4][23], "", "offline rows have no lqr_cost");
    for r in &rows {
        assert_eq!(r.len(), 43);
        assert!(r[22].parse::<f64>().unwrap() > 0.0);
        assert!(r[25].parse::<f64>().unwrap() > 0.0, "state_mse_se");
        assert_eq!(r[41].len(), 16, "point_id");
    }
    let m = d.manifest("a/small.json");
    assert_eq!(format_version(&m), 3);
    assert_eq!(config_value(&m, "plant.q_goal"), 0.1);
    assert_eq!(sensor_rows(&m, 0), 8);
    assert_eq!(point_count(&m), 6);
    assert!(has_controller_gain(&m));

    // Same rows with two threads, on the portable code path, and with the
    // instruction set capped at AVX2 (the default is the best the CPU has).
    let out = d
        .isac(&["run", "small.toml", "--out", "b", "--threads", "2", "-q"])
        .ok();
    assert!(out.stderr.is_empty(), "--quiet prints nothing: {out}");
    d.isac(&["run", "small.toml", "--out", "c"])
        .env("ISAC_PORTABLE", "1")
        .ok();
    d.isac(&["run", "small.toml", "--out", "c2", "-q"])
        .env("ISAC_SIMD", "avx2")
        .ok();
    let a = d.rows("a/small.csv");
    assert_eq!(a, d.rows("b/small.csv"));
    assert_eq!(a, d.rows("c/small.csv"));
    assert_eq!(a, d.rows("c2/small.csv"));

    // The same for quantised links (the dither has its own keyed stream).
    let quantised = edit(
        SMALL,
        "seed = 3",
        "seed = 3\n[link]\nquantizer = \"dithered\"\nbits = 3",
    );
    d.create("q.toml", quantised);
    d.isac(&["run", "q.toml", "--out", "qa", "--threads", "1", "-q"]).ok();
    d.isac(&["run", "q.toml", "--out", "qb", "--threads", "2", "-q"]).ok();
    d.isac(&["run", "q.toml", "--out", "qc", "-q"])
        .env("ISAC_PORTABLE", "1")
        .ok();
    let q = d.rows("qa/small.csv");
    assert!(q.iter().skip(1).all(|r| r.contains(",3,")), "quantised rows: {q:?}");
    assert_eq!(q, d.rows("qb/small.csv"));
    assert_eq!(q, d.rows("qc/small.csv"));
}

#[test]
fn set_overrides_are_applied_and_recorded() {
    let d = Dir::new();
    d.create("small.toml", SMALL);
    d.isac(&[
        "run",
        "small.toml",
        "--out",
        "o",
        "--set",
        "plant.q_goal=1.0",
        "--set",
        "sweep.1.comp_dims=[3]",
    ])
    .ok();
    let m = d.manifest("o/small.json");
    assert_eq!(config_value(&m, "plant.q_goal"), 1.0);
    assert_eq!(overrides(&m)[0], "plant.q_goal=1.0");
    let text = d.read("o/small.csv");
    assert!(
        text.lines()
            .skip(3)
            .all(|l| l.contains(",pca,") && l.contains(",8,3,3,")),
        "{text}"
    );
}

#[test]
fn check_prints_points_and_runs_nothing() {
    let d = Dir::new();
    d.create("small.toml", SMALL);
    let text = d.isac(&["check", "small.toml"]).ok().stdout;
    assert!(text.starts_with("small (small.toml): 6 points"), "{text}");
    assert!(text.contains("pca offline obs=8 comp=4"));
    assert!(!d.exists("results"));
}

#[test]
fn a_first_run_computes_into_out_leaves_results_alone_and_prints_the_papers_numbers() {
    let d = Dir::new();
    let fig3 = std::fs::read_to_string(Dir::repo().join("configs/fig3.toml")).unwrap();
    d.create("configs/fig3.toml", &fig3);
    // A committed reference result must not be touched by `isac run`.
    d.create("results/fig3.csv", "reference");
    let args = [
        "run",
        "configs/fig3.toml",
        "--methods",
        "uc,pca",
        "--set",
        "simulation.test_rounds=40",
        "--set",
        "simulation.train_rounds=40",
    ];
    let out = d.isac(&args).ok();
    assert_eq!(d.read("results/fig3.csv"), "reference");
    assert!(d.exists("out/fig3.csv") && d.exists("out/fig3.json"), "{out}");
    // The summary: a header and one line per row, the paper's UC(20) cost in brackets.
    let lines: Vec<&str> = out.stdout.lines().collect();
    assert!(lines[0].starts_with("fig3: 19 rows"), "{out}");
    let uc20 = lines
        .iter()
        .find(|l| l.split_whitespace().take(4).eq(["uc", "online", "20", "20"]))
        .unwrap_or_else(|| panic!("no UC(20) line\n{out}"));
    assert!(uc20.ends_with("[32.56]"), "{uc20}");
    assert!(uc20.contains("[1.41]"), "{uc20}");
    assert_eq!(lines.len(), 2 + 19, "{out}");
    // Rerun: nothing computed, no table.
    let again = d.isac(&args).ok();
    assert!(again.stdout.is_empty(), "{again}");
    assert!(again.stderr.contains("already in out/fig3.csv"), "{again}");
}

#[test]
fn the_counter_based_generator_gives_the_same_rows_on_any_thread_count_and_code_path() {
    let d = Dir::new();
    d.create("small.toml", SMALL);
    let philox: [&str; 0] = [];
    d.isac(&["run", "small.toml", "--out", "a", "--threads", "1", "-q"])
        .args(philox)
        .ok();
    d.isac(&["run", "small.toml", "--out", "b", "--threads", "2", "-q"])
        .args(philox)
        .ok();
    d.isac(&["run", "small.toml", "--out", "c", "-q"])
        .args(philox)
        .env("ISAC_PORTABLE", "1")
        .ok();
    d.isac(&["run", "small.toml", "--out", "x", "-q"])
        .args(["--set", "simulation.generator=\"xoshiro\""])
        .ok();
    let a = d.rows("a/small.csv");
    assert_eq!(a, d.rows("b/small.csv"));
    assert_eq!(a, d.rows("c/small.csv"));
    // Another generator, other rows and identities (its config differs).
    let x = d.rows("x/small.csv");
    assert_eq!(a.len(), x.len());
    assert!(a.iter().skip(1).zip(x.iter().skip(1)).all(|(p, q)| p != q));
    assert_eq!(
        config_value(&d.manifest("a/small.json"), "simulation.generator"),
        "philox"
    );
    assert_eq!(
        config_value(&d.manifest("x/small.json"), "simulation.generator"),
        "xoshiro"
    );
}

#[test]
fn bench_prints_every_case_and_the_code_path_it_took() {
    let d = Dir::new();
    let tiny = [
        "bench",
        "--rounds",
        "64",
        "--steps",
        "10",
        "--repeat",
        "1",
        "--threads",
        "1",
    ];
    let out = d.isac(&tiny).ok();
    for case in [
        "closed_loop uc       online  philox",
        "closed_loop pca k=4  online  philox",
        "closed_loop pca k=4  offline philox",
        "normals  philox4x32-10 ziggurat",
        "normals  philox4x32-7 ziggurat",
        "the EKF costs",
        "predict     pca k=4  online",
    ] {
        assert!(out.stdout.contains(case), "`{case}` missing: {out}");
    }
    let out = d.isac(&tiny).env("ISAC_SIMD", "portable").ok();
    assert!(
        out.stdout
            .contains("loop kernels and counter-based noise: portable (ISAC_SIMD=portable or ISAC_PORTABLE=1)"),
        "{out}"
    );
}
