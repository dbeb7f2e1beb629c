//! Integration tests: the library on small experiments, and the binary end to end.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use isac::closed_loop::{DataSet, Mode};
use isac::compress::{Compressor, Identity, Pca};
use isac::config;
use isac::metrics::PointMetrics;
use isac::runner::System;
use isac::system::kalman;

/// A single-sensor experiment with the paper's model and a small data set.
fn small(obs_dim: usize, rounds: usize, steps: usize, extra: &str) -> config::Experiment {
    let text = format!(
        "name = \"t\"\nseed = 5\n[[sensors]]\nobs_dim = {obs_dim}\n[simulation]\ntrain_rounds = {rounds}\ntest_rounds = {rounds}\nsteps = {steps}\n[sweep]\nmethods = [\"uc\"]\n{extra}"
    );
    config::parse(&text, "test.toml", "t", &[]).unwrap()
}

/// Evaluates one compressor per sensor on the test rounds.
fn evaluate(exp: &config::Experiment, system: &System, obs: usize, comp: &dyn Compressor, mode: Mode) -> PointMetrics {
    let out = system
        .simulate(exp, system.links(&[obs], &[comp]), DataSet::Test, mode, false)
        .unwrap();
    PointMetrics::from_rounds(&out.rounds, exp.simulation().steps, &[obs], mode == Mode::Online)
}

fn fit_pca(exp: &config::Experiment, system: &System, obs: usize, k: usize) -> Pca {
    let rec = system.record_training(exp, &[obs]).unwrap();
    Pca::fit(&rec[0], k).unwrap()
}

#[test]
fn uc_converges_to_the_steady_state_riccati_predictions() {
    // Long horizon: the start-up transient (tens of steps) weighs < 0.5% of T.
    let exp = small(20, 100, 20_000, "");
    let system = System::build(&exp).unwrap();
    let m = evaluate(&exp, &system, 20, &Identity::new(20), Mode::Online);
    let model = kalman::MeasurementModel {
        c: system.sensors[0].c.clone(),
        r_diag: vec![1.0; 20],
    };
    let (_, post) = kalman::steady_state(&system.plant, &model).unwrap();
    let want_l2 = post.trace() / 4.0;
    let want_l3 = system.lqr.stationary_cost(&system.plant, &post);
    let l2 = m.state_mse.unwrap();
    let l3 = m.lqr_cost.unwrap();
    // Tolerance: 4 standard errors of the simulated mean, plus 0.5% for the transient.
    assert!(
        (l2.mean - want_l2).abs() < 4.0 * l2.std_err + 0.005 * want_l2,
        "L2 {l2:?} vs {want_l2}"
    );
    assert!(
        (l3.mean - want_l3).abs() < 4.0 * l3.std_err + 0.005 * want_l3,
        "L3 {l3:?} vs {want_l3}"
    );
    assert_eq!(m.diverged_rounds, 0);
}

#[test]
fn pca_is_lossless_for_control_at_the_state_dimension_and_lossy_below() {
    let exp = small(20, 200, 200, "");
    let system = System::build(&exp).unwrap();
    let uc = evaluate(&exp, &system, 20, &Identity::new(20), Mode::Online);
    let (uc2, uc3) = (uc.state_mse.unwrap().mean, uc.lqr_cost.unwrap().mean);
    let at4 = evaluate(&exp, &system, 20, &fit_pca(&exp, &system, 20, 4), Mode::Online);
    let (l2, l3) = (at4.state_mse.unwrap().mean, at4.lqr_cost.unwrap().mean);
    assert!((l2 / uc2 - 1.0).abs() < 0.01, "state_mse {l2} vs UC {uc2}");
    assert!((l3 / uc3 - 1.0).abs() < 0.01, "lqr_cost {l3} vs UC {uc3}");
    let at2 = evaluate(&exp, &system, 20, &fit_pca(&exp, &system, 20, 2), Mode::Online);
    assert!(at2.state_mse.unwrap().mean > 3.0 * uc2, "{at2:?}");
    assert!(at2.lqr_cost.unwrap().mean > 1.5 * uc3, "{at2:?}");
}

#[test]
fn full_rank_pca_reproduces_uc_exactly_on_common_random_numbers() {
    // Same noise in every round whichever method runs: a lossless
    // compressor gives UC's numbers up to rounding.
    let exp = small(6, 50, 100, "");
    let system = System::build(&exp).unwrap();
    let uc = evaluate(&exp, &system, 6, &Identity::new(6), Mode::Online);
    let pca = evaluate(&exp, &system, 6, &fit_pca(&exp, &system, 6, 6), Mode::Online);
    assert!(pca.recon_mse[0].unwrap().mean < 1e-20);
    let rel = |a: f64, b: f64| (a - b).abs() / b;
    assert!(rel(pca.state_mse.unwrap().mean, uc.state_mse.unwrap().mean) < 1e-9);
    assert!(rel(pca.lqr_cost.unwrap().mean, uc.lqr_cost.unwrap().mean) < 1e-9);
    // Offline leaves the loop alone: its estimate is the compressed filter's.
    let off = evaluate(&exp, &system, 6, &fit_pca(&exp, &system, 6, 2), Mode::Offline);
    assert!(off.lqr_cost.is_none());
    assert!(off.state_mse.unwrap().mean > uc.state_mse.unwrap().mean);
}

#[test]
fn divergence_is_counted_and_kept_out_of_the_means() {
    // A tiny bound makes every round "diverge" at once.
    let exp = small(6, 20, 50, "");
    let mut raw = exp.raw.clone();
    raw.simulation.divergence_bound = 1e-9;
    let exp = config::Experiment { raw, ..exp };
    let system = System::build(&exp).unwrap();
    let m = evaluate(&exp, &system, 6, &Identity::new(6), Mode::Online);
    assert_eq!(m.diverged_rounds, 20);
    assert_eq!(m.state_mse, None);
    assert_eq!(m.lqr_cost, None);
}

// ---------------------------------------------------------------- the binary

fn isac(args: &[&str], dir: &Path, env: &[(&str, &str)]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_isac"));
    cmd.args(args).current_dir(dir);
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.output().unwrap()
}

const SMALL: &str = r#"
name = "small"
seed = 3
[[sensors]]
obs_dim = 8
[simulation]
train_rounds = 40
test_rounds = 30
steps = 60
[[sweep]]
methods = ["uc"]
obs_dims = [2, 8]
[[sweep]]
methods = ["pca"]
modes = ["online", "offline"]
obs_dims = [8]
comp_dims = [2, 4]
"#;

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// CSV rows without the `seconds` column.
/// The lines of a CSV file without the `seconds` column (the only one that
/// varies between runs of the same config).
fn rows_without_time(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap();
    let at = text
        .lines()
        .next()
        .unwrap()
        .split(',')
        .position(|c| c == "seconds")
        .unwrap();
    text.lines()
        .map(|l| {
            let mut fields: Vec<&str> = l.split(',').collect();
            fields.remove(at);
            fields.join(",")
        })
        .collect()
}

#[test]
fn run_writes_csv_and_manifest_and_is_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "small.toml", SMALL);
    let out = isac(&["run", "small.toml", "--out", "a", "--threads", "1"], dir.path(), &[]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let csv = dir.path().join("a/small.csv");
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "experiment,method,mode,obs_dims,comp_dims,budget,seed,rounds,steps,recon_mse,state_mse,lqr_cost,diverged_rounds,seconds,best"
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 6);
    assert_eq!(&rows[0][..9], ["small", "uc", "online", "2", "2", "2", "3", "30", "60"]);
    assert_eq!(rows[0][9], "0");
    assert_eq!(&rows[4][1..5], ["pca", "offline", "8", "2"]);
    assert_eq!(rows[4][11], "", "offline rows have no lqr_cost");
    for r in &rows {
        assert_eq!(r.len(), 15);
        assert!(r[10].parse::<f64>().unwrap() > 0.0);
    }
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("a/small.json")).unwrap()).unwrap();
    assert_eq!(manifest["format_version"], 1);
    assert_eq!(manifest["config"]["plant"]["q_goal"], 0.1);
    assert_eq!(manifest["sensors"][0]["C"].as_array().unwrap().len(), 8);
    assert_eq!(manifest["points"].as_array().unwrap().len(), 6);
    assert!(manifest["controller"]["K"].is_array());

    // Same rows with two threads, and on the portable (non-AVX2) code path.
    let out = isac(
        &["run", "small.toml", "--out", "b", "--threads", "2", "-q"],
        dir.path(),
        &[],
    );
    assert!(out.status.success());
    assert!(out.stderr.is_empty(), "--quiet prints nothing");
    let out = isac(
        &["run", "small.toml", "--out", "c"],
        dir.path(),
        &[("ISAC_PORTABLE", "1")],
    );
    assert!(out.status.success());
    let a = rows_without_time(&csv);
    assert_eq!(a, rows_without_time(&dir.path().join("b/small.csv")));
    assert_eq!(a, rows_without_time(&dir.path().join("c/small.csv")));
}

#[test]
fn set_overrides_are_applied_and_recorded() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "small.toml", SMALL);
    let out = isac(
        &[
            "run",
            "small.toml",
            "--out",
            "o",
            "--set",
            "plant.q_goal=1.0",
            "--set",
            "sweep.1.comp_dims=[3]",
        ],
        dir.path(),
        &[],
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("o/small.json")).unwrap()).unwrap();
    assert_eq!(manifest["config"]["plant"]["q_goal"], 1.0);
    assert_eq!(manifest["overrides"][0], "plant.q_goal=1.0");
    let text = std::fs::read_to_string(dir.path().join("o/small.csv")).unwrap();
    assert!(
        text.lines()
            .skip(3)
            .all(|l| l.contains(",pca,") && l.contains(",8,3,3,")),
        "{text}"
    );
}

#[test]
fn check_prints_points_and_runs_nothing() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "small.toml", SMALL);
    let out = isac(&["check", "small.toml"], dir.path(), &[]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.starts_with("small (small.toml): 6 points"), "{text}");
    assert!(text.contains("pca offline obs=8 comp=4"));
    assert!(!dir.path().join("results").exists());
}

#[test]
fn bad_input_is_one_line_exit_2_and_damages_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir(d.join("out")).unwrap();
    std::fs::write(d.join("out/small.csv"), "precious").unwrap();
    std::fs::write(d.join("blocker"), "a file, not a folder").unwrap();
    let cases: Vec<(&str, String, Vec<&str>, &str)> = vec![
        ("malformed", "name = \"x\"\n[[sensors]".into(), vec![], "line 2, column"),
        (
            "unknown key",
            SMALL.replace("seed = 3", "seed = 3\nsede = 4"),
            vec![],
            "sede",
        ),
        (
            "unknown key in table",
            SMALL.replace("steps = 60", "steps = 60\nsteps_ = 1"),
            vec![],
            "simulation",
        ),
        (
            "comp above obs",
            SMALL.replace("comp_dims = [2, 4]", "comp_dims = [9]"),
            vec![],
            "sweep[1].comp_dims",
        ),
        (
            "zero noise",
            SMALL.replace("obs_dim = 8", "obs_dim = 8\nnoise = 0"),
            vec![],
            "sensors[0].noise",
        ),
        (
            "negative dt",
            SMALL.replace("seed = 3", "seed = 3\n[plant]\ndt = -0.1"),
            vec![],
            "plant.dt",
        ),
        (
            "empty methods",
            SMALL.replace("methods = [\"uc\"]", "methods = []"),
            vec![],
            "sweep[0].methods",
        ),
        ("no sweep", "[[sensors]]\nobs_dim = 3\n".into(), vec![], "sweep"),
        (
            "obs above rows",
            SMALL.replace("obs_dims = [2, 8]", "obs_dims = [9]"),
            vec![],
            "sweep[0].obs_dims",
        ),
        ("bad override", SMALL.into(), vec!["--set", "plant.dt"], "--set"),
        ("unwritable out", SMALL.into(), vec!["--out", "blocker/sub"], "blocker"),
    ];
    for (what, text, extra, needle) in cases {
        let cfg = write(d, "small.toml", &text);
        let mut args = vec!["run", cfg.to_str().unwrap()];
        if !extra.contains(&"--out") {
            args.extend(["--out", "out"]);
        }
        args.extend(extra.iter().copied());
        let out = isac(&args, d, &[]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{what}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{what}: one line: {err}");
        assert!(err.contains(needle), "{what}: `{needle}` not in {err}");
        assert!(!err.contains("panicked"), "{what}: {err}");
        if needle != "--set" && needle != "blocker" {
            assert!(err.contains("small.toml"), "{what}: names the file: {err}");
        }
        assert_eq!(
            std::fs::read_to_string(d.join("out/small.csv")).unwrap(),
            "precious",
            "{what}"
        );
    }
    let out = isac(&["run", "missing.toml"], d, &[]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("missing.toml"));
}

#[test]
fn truncated_and_garbled_configs_never_panic() {
    // Every prefix of every committed config, and random byte edits of each,
    // parse to a config or to an error naming the file; none panics.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut rng = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        rng
    };
    for entry in std::fs::read_dir(root.join("configs")).unwrap() {
        let text = std::fs::read_to_string(entry.unwrap().path()).unwrap();
        let bytes = text.as_bytes();
        let mut variants: Vec<Vec<u8>> = (0..bytes.len()).step_by(7).map(|n| bytes[..n].to_vec()).collect();
        for _ in 0..200 {
            let mut b = bytes.to_vec();
            for _ in 0..1 + next() % 4 {
                let i = (next() as usize) % b.len();
                let alphabet = b"=[]\"0123456789.,-#\n abcxyz";
                b[i] = alphabet[(next() as usize) % alphabet.len()];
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

// ------------------------------------------------ several sensors and budgets

/// The CSV rows of a results file as column -> value maps.
fn csv_rows(path: &Path) -> Vec<std::collections::HashMap<String, String>> {
    let mut r = csv::Reader::from_path(path).unwrap();
    let header: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    r.records()
        .map(|rec| {
            let rec = rec.unwrap();
            header.iter().cloned().zip(rec.iter().map(String::from)).collect()
        })
        .collect()
}

fn num(row: &std::collections::HashMap<String, String>, col: &str) -> f64 {
    row[col].parse().unwrap_or_else(|_| panic!("{col} = {:?}", row[col]))
}

/// The standard error of a row's metric, from the manifest's points.
fn std_err(manifest: &Path, row: usize, col: &str) -> f64 {
    let m: serde_json::Value = serde_json::from_slice(&std::fs::read(manifest).unwrap()).unwrap();
    m["points"][row][col]["std_err"].as_f64().unwrap()
}

#[test]
fn two_identical_sensors_fuse_like_one_sensor_with_both_sets_of_rows() {
    let rows = "[[0.3, -0.1, 0.2, 0.05], [0.1, 0.25, -0.2, 0.1], [-0.2, 0.1, 0.15, 0.3]]";
    let stacked = "[[0.3, -0.1, 0.2, 0.05], [0.1, 0.25, -0.2, 0.1], [-0.2, 0.1, 0.15, 0.3], \
                    [0.3, -0.1, 0.2, 0.05], [0.1, 0.25, -0.2, 0.1], [-0.2, 0.1, 0.15, 0.3]]";
    let common = "seed = 2\n[simulation]\ntrain_rounds = 10\ntest_rounds = 2000\nsteps = 100\n";
    let two = format!(
        "name = \"two\"\n{common}[[sensors]]\nobs_dim = 3\nc = {rows}\n[[sensors]]\nobs_dim = 3\nc = {rows}\n\
         [sweep]\nmethods = [\"uc\"]\nallocations = [[3, 3], [3, 0]]\n"
    );
    let one = format!("name = \"one\"\n{common}[[sensors]]\nobs_dim = 6\nc = {stacked}\n[sweep]\nmethods = [\"uc\"]\n");
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "two.toml", &two);
    write(d, "one.toml", &one);
    let out = isac(&["run", "two.toml", "one.toml", "--out", "o", "-q"], d, &[]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let two = csv_rows(&d.join("o/two.csv"));
    let one = csv_rows(&d.join("o/one.csv"));
    assert_eq!(two[0]["comp_dims"], "3;3");
    assert_eq!(two[1]["comp_dims"], "3;0");
    assert_eq!(two[1]["recon_mse"], "0;", "a silent sensor has no recon MSE");
    // Same filter, different noise draws (sensor 2 has its own stream):
    // equal within 4 standard errors of the difference.
    for col in ["state_mse", "lqr_cost"] {
        let (a, b) = (num(&two[0], col), num(&one[0], col));
        let se = std_err(&d.join("o/two.json"), 0, col).hypot(std_err(&d.join("o/one.json"), 0, col));
        assert!(
            (a - b).abs() < 4.0 * se,
            "{col}: two sensors {a}, one stacked {b}, se {se}"
        );
    }
    // And fusing the second sensor is visible: one sensor alone estimates worse.
    let se = std_err(&d.join("o/two.json"), 1, "state_mse");
    assert!(num(&two[1], "state_mse") > num(&two[0], "state_mse") + 4.0 * se);
}

const TWO_SENSORS: &str = r#"
name = "split"
seed = 4
[plant]
q_goal = 1.0
r_goal = 0.01
[[sensors]]
obs_dim = 12
noise = 1.0
[[sensors]]
obs_dim = 12
noise = 10.0
[simulation]
train_rounds = 100
test_rounds = 400
steps = 100
[[sweep]]
methods = ["uc"]
allocations = [[12, 0], [0, 12], [12, 12]]
[[sweep]]
methods = ["pca"]
budgets = [3, 6]
"#;

#[test]
fn budget_search_marks_the_best_split_and_gives_the_low_noise_sensor_the_state_dimension() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "split.toml", TWO_SENSORS);
    let out = isac(&["run", "split.toml", "--out", "o", "-q"], d, &[]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rows = csv_rows(&d.join("o/split.csv"));
    assert_eq!(rows.len(), 3 + 4 + 7, "3 UC rows, 4 splits of 3, 7 splits of 6");
    for budget in ["3", "6"] {
        let group: Vec<_> = rows
            .iter()
            .filter(|r| r["method"] == "pca" && r["budget"] == budget)
            .collect();
        for col in ["lqr_cost", "state_mse"] {
            let winners: Vec<_> = group
                .iter()
                .filter(|r| r["best"].split(';').any(|b| b == col))
                .collect();
            assert_eq!(winners.len(), 1, "budget {budget}: one best by {col}");
            let min = group.iter().map(|r| num(r, col)).fold(f64::INFINITY, f64::min);
            assert_eq!(
                num(winners[0], col),
                min,
                "budget {budget}: best by {col} is the minimum"
            );
        }
    }
    let best6 = rows
        .iter()
        .find(|r| r["budget"] == "6" && r["best"].contains("lqr_cost"))
        .unwrap();
    let split: Vec<usize> = best6["comp_dims"].split(';').map(|v| v.parse().unwrap()).collect();
    assert!(split[0] >= 4, "the low-noise sensor gets at least N_x dims: {split:?}");
    let uc = |c: &str| {
        rows.iter()
            .find(|r| r["method"] == "uc" && r["comp_dims"] == c)
            .unwrap()
    };
    let (best, uc1, uc2) = (
        num(best6, "lqr_cost"),
        num(uc("12;0"), "lqr_cost"),
        num(uc("0;12"), "lqr_cost"),
    );
    assert!(best < 0.9 * uc2, "best split {best} vs UC (sensor 2) {uc2}");
    // Same seed, common random numbers: within sampling noise of UC (sensor 1) or better.
    let se = std_err(&d.join("o/split.json"), 0, "lqr_cost");
    assert!(
        best < uc1 + 4.0 * se,
        "best split {best} vs UC (sensor 1) {uc1} (se {se})"
    );
}

#[test]
fn greedy_allocation_walks_one_dimension_at_a_time() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(
        d,
        "g.toml",
        &TWO_SENSORS.replace("budgets = [3, 6]", "budgets = [3, 6]\nsearch = \"greedy\""),
    );
    let out = isac(&["run", "g.toml", "--out", "o", "-q"], d, &[]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rows = csv_rows(&d.join("o/split.csv"));
    let pca: Vec<_> = rows.iter().filter(|r| r["method"] == "pca").collect();
    // Two candidates (one more dim to either sensor) at each listed budget.
    assert_eq!(pca.len(), 4);
    let chosen: Vec<_> = pca.iter().filter(|r| r["best"] == "lqr_cost").collect();
    assert_eq!(chosen.len(), 2);
    for (c, budget) in chosen.iter().zip(["3", "6"]) {
        assert_eq!(c["budget"], budget);
        let group = pca.iter().filter(|r| r["budget"] == budget);
        let min = group.map(|r| num(r, "lqr_cost")).fold(f64::INFINITY, f64::min);
        assert_eq!(num(c, "lqr_cost"), min);
    }
}

#[test]
fn bad_allocations_and_budgets_are_input_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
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
        write(d, "bad.toml", &TWO_SENSORS.replace(from, to));
        let out = isac(&["run", "bad.toml", "--out", "o"], d, &[]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{what}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{what}: {err}");
        assert!(err.contains("bad.toml") && err.contains(key), "{what}: {err}");
    }
}

// ------------------------------------------------------------ figures

#[test]
fn reproduce_runs_every_config_then_draws_the_figures() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir(d.join("cfg")).unwrap();
    // A small Fig. 3 (one sensor, comp dims 1..5) and a small Fig. 6.
    let fig3 = SMALL
        .replace("name = \"small\"", "name = \"fig3\"")
        .replace("obs_dims = [2, 8]", "obs_dims = [1, 2, 3, 4, 5, 6, 8]")
        .replace("comp_dims = [2, 4]", "comp_dims = [1, 2, 3, 4, 5]");
    write(&d.join("cfg"), "fig3.toml", &fig3);
    let fig6 = TWO_SENSORS.replace("name = \"split\"", "name = \"fig6\"").replace(
        "budgets = [3, 6]",
        "allocations = [[1, 5], [2, 4], [3, 3], [4, 2], [5, 1]]",
    );
    write(&d.join("cfg"), "fig6.toml", &fig6);
    let out = isac(&["reproduce", "--configs", "cfg", "--out", "res", "--no-cache"], d, &[]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.starts_with("reproduced 2 configs in "), "{stdout}");
    assert_eq!(csv_rows(&d.join("res/fig3.csv")).len(), 7 + 10);
    for fig in ["fig3", "fig6"] {
        let png = std::fs::read(d.join(format!("res/figures/{fig}.png"))).unwrap();
        assert_eq!(&png[1..4], b"PNG", "{fig}.png is a PNG");
        let svg = std::fs::read_to_string(d.join(format!("res/figures/{fig}.svg"))).unwrap();
        assert!(svg.starts_with("<svg"), "{fig}.svg");
        // Our series and the paper's both appear, told apart in the legend.
        assert!(svg.contains("pca-online (isac)") || svg.contains("pca (isac)"), "{fig}");
        assert!(svg.contains("(paper)"), "{fig}: the paper's values are overlaid");
    }
    assert!(!d.join("res/figures/fig4.png").exists(), "no fig4.csv, no fig4");
    // A missing results folder skips every figure, saying which file is missing.
    let out = isac(&["plot", "nowhere"], d, &[]);
    assert!(out.status.success(), "missing figures are skipped, not fatal");
    assert!(String::from_utf8_lossy(&out.stderr).contains("nowhere/fig3.csv: not found"));
}

// ------------------------------------------------------------ the autoencoder

fn ae_settings() -> isac::compress::AeSettings {
    isac::compress::AeSettings {
        hidden: vec![64, 64],
        learning_rate: 1e-3,
        batch_size: 256,
        epochs: 30,
        patience: 5,
        ..Default::default()
    }
}

fn train_ae(
    exp: &config::Experiment,
    system: &System,
    obs: usize,
    k: usize,
    seed: u64,
) -> (isac::compress::Autoencoder, f64, f64) {
    let rec = system.record_training(exp, &[obs]).unwrap();
    let variance: f64 = rec[0].column_iter().map(|c| c.variance()).sum::<f64>() / obs as f64;
    let (ae, report) = isac::compress::Autoencoder::train(&rec[0], k, &ae_settings(), seed, &|_| {}).unwrap();
    (ae, report.best_validation_mse, variance)
}

#[test]
fn autoencoder_learns_and_is_lossless_for_control_at_the_state_dimension() {
    let exp = small(20, 100, 200, "");
    let system = System::build(&exp).unwrap();
    let (ae, val_mse, variance) = train_ae(&exp, &system, 20, 4, 11);
    // The sensor noise (variance 1 per component, a third of the data
    // variance here) cannot be coded in k = 4 numbers: PCA's floor is ~0.27.
    assert!(
        val_mse < 0.35 * variance,
        "validation mse {val_mse} vs data variance {variance}"
    );
    let uc = evaluate(&exp, &system, 20, &Identity::new(20), Mode::Online);
    let online = evaluate(&exp, &system, 20, &ae, Mode::Online);
    let (l3, uc3) = (online.lqr_cost.unwrap().mean, uc.lqr_cost.unwrap().mean);
    assert!((l3 / uc3 - 1.0).abs() < 0.03, "AE-online lqr_cost {l3} vs UC {uc3}");
    let offline = evaluate(&exp, &system, 20, &ae, Mode::Offline);
    let pca = evaluate(&exp, &system, 20, &fit_pca(&exp, &system, 20, 4), Mode::Offline);
    let (ae1, pca1) = (offline.recon_mse[0].unwrap().mean, pca.recon_mse[0].unwrap().mean);
    assert!(ae1 < 1.06 * pca1, "AE-offline recon {ae1} vs PCA {pca1}");
}

#[test]
fn autoencoder_training_is_deterministic_for_a_seed() {
    let exp = small(8, 20, 100, "");
    let system = System::build(&exp).unwrap();
    let (a, va, _) = train_ae(&exp, &system, 8, 2, 3);
    let (b, vb, _) = train_ae(&exp, &system, 8, 2, 3);
    let (c, _, _) = train_ae(&exp, &system, 8, 2, 4);
    assert_eq!(va, vb);
    let probe = isac::compress::Batch::from_fn(16, 8, |i, j| ((i * 8 + j) as f64 * 0.1).sin());
    let (mut ya, mut yb, mut yc) = (probe.clone(), probe.clone(), probe.clone());
    a.reconstruct(&probe, &mut ya);
    b.reconstruct(&probe, &mut yb);
    c.reconstruct(&probe, &mut yc);
    assert_eq!(ya, yb, "same seed, same model");
    assert_ne!(ya, yc, "another seed, another model");
    assert_eq!(a.encode(&probe).shape(), (16, 2));
}

const SMALL_AE: &str = r#"
name = "small_ae"
seed = 5
[[sensors]]
obs_dim = 8
[simulation]
train_rounds = 20
test_rounds = 10
steps = 50
[autoencoder]
hidden = [16]
epochs = 3
[[sweep]]
methods = ["ae"]
modes = ["online", "offline"]
obs_dims = [8]
comp_dims = [2, 4]
"#;

/// The cache statuses of the manifest's fits, in order.
fn cache_statuses(manifest: &Path) -> Vec<String> {
    let m: serde_json::Value = serde_json::from_slice(&std::fs::read(manifest).unwrap()).unwrap();
    m["fits"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["cache"]["status"].as_str().unwrap().to_string())
        .collect()
}

#[test]
fn cached_models_are_reused_and_damaged_ones_retrained() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "ae.toml", SMALL_AE);
    let run = |env: &[(&str, &str)]| {
        let out = isac(&["run", "ae.toml", "--out", "out"], d, env);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        (
            rows_without_time(&d.join("out/small_ae.csv")),
            cache_statuses(&d.join("out/small_ae.json")),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let env = [("ISAC_CACHE", "models")];
    let (first, status, _) = run(&env);
    assert_eq!(first.len(), 5, "header and four points");
    assert_eq!(status, ["trained", "trained"]);
    let files: Vec<PathBuf> = std::fs::read_dir(d.join("models"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(files.len(), 2, "one file per model: {files:?}");

    let (second, status, log) = run(&env);
    assert_eq!(status, ["loaded", "loaded"], "second run trains nothing");
    assert!(!log.contains("trained ae"), "{log}");
    assert_eq!(first, second, "a loaded model gives the same rows");

    // Truncate one file and flip a byte in the other: both are retrained.
    let bytes = std::fs::read(&files[0]).unwrap();
    std::fs::write(&files[0], &bytes[..bytes.len() / 2]).unwrap();
    let mut bytes = std::fs::read(&files[1]).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x10;
    std::fs::write(&files[1], &bytes).unwrap();
    let (third, status, log) = run(&env);
    assert_eq!(status, ["retrained", "retrained"]);
    assert_eq!(log.matches("damaged").count(), 2, "{log}");
    assert_eq!(first, third, "retraining gives the same model");
    let (_, status, _) = run(&env);
    assert_eq!(status, ["loaded", "loaded"], "the retrained files are sound");

    // --cache wins over ISAC_CACHE; --no-cache touches no cache.
    let out = isac(&["run", "ae.toml", "--out", "out2", "--cache", "other", "-q"], d, &env);
    assert!(out.status.success());
    assert_eq!(std::fs::read_dir(d.join("other")).unwrap().count(), 2);
    let out = isac(&["run", "ae.toml", "--out", "out3", "--no-cache", "-q"], d, &[]);
    assert!(out.status.success());
    assert_eq!(cache_statuses(&d.join("out3/small_ae.json")), ["disabled", "disabled"]);
    assert!(!d.join(".isac-cache").exists());
    assert_eq!(rows_without_time(&d.join("out3/small_ae.csv")), first);
}

#[test]
fn reduced_autoencoder_configs_match_their_golden_rows() {
    // tests/golden/ae_small.csv was written by `isac run` from
    // tests/golden/ae_small.toml. UC and PCA rows must match to 1e-9
    // (deterministic f64). AE rows must match within 2%: on this machine kind
    // they reproduce exactly at 1 and 2 threads, but burn's f32 matrix
    // kernels may sum in another order on a CPU with other vector units.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = tempfile::tempdir().unwrap();
    let run = isac(
        &[
            "run",
            "tests/golden/ae_small.toml",
            "--out",
            out.path().to_str().unwrap(),
            "--no-cache",
            "-q",
        ],
        root,
        &[],
    );
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let golden = csv_rows(&root.join("tests/golden/ae_small.csv"));
    let fresh = csv_rows(&out.path().join("ae_small.csv"));
    assert_eq!(golden.len(), fresh.len());
    for (g, f) in golden.iter().zip(&fresh) {
        assert_eq!(
            (&g["method"], &g["mode"], &g["comp_dims"]),
            (&f["method"], &f["mode"], &f["comp_dims"])
        );
        let tol = if g["method"] == "ae" { 0.02 } else { 1e-9 };
        for col in ["recon_mse", "state_mse", "lqr_cost"] {
            if g[col].is_empty() {
                assert!(f[col].is_empty(), "{col}");
                continue;
            }
            let (a, b) = (num(g, col), num(f, col));
            assert!(
                (a - b).abs() <= tol * a.abs().max(1e-12),
                "{} {} {col}: golden {a}, now {b}",
                g["method"],
                g["comp_dims"]
            );
        }
    }
}

// ------------------------------------------------- committed results regression

#[test]
fn committed_results_are_what_the_committed_configs_produce() {
    // Every committed results/<name>.json names the config and overrides
    // its CSV came from. Each UC and PCA row is rerun from them at full scale
    // (`--methods uc,pca`: AE rows need paper-scale training, and a point's
    // row does not depend on which other points run) and must match
    // exactly, timing column aside: the simulation is deterministic.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = tempfile::tempdir().unwrap();
    let mut manifests: Vec<PathBuf> = std::fs::read_dir(root.join("results"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    manifests.sort();
    assert!(manifests.len() >= 3, "{manifests:?}");
    for manifest in manifests {
        let m: serde_json::Value = serde_json::from_slice(&std::fs::read(&manifest).unwrap()).unwrap();
        let name = m["config"]["name"].as_str().unwrap().to_string();
        let mut args: Vec<String> = vec![
            "run".into(),
            m["config_file"].as_str().unwrap().into(),
            "--out".into(),
            out.path().to_str().unwrap().into(),
            "--methods".into(),
            "uc,pca".into(),
            "-q".into(),
        ];
        for ov in m["overrides"].as_array().unwrap() {
            let ov = ov.as_str().unwrap();
            if !ov.starts_with("--methods") {
                args.extend(["--set".to_string(), ov.to_string()]);
            }
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let run = isac(&args, root, &[]);
        assert!(run.status.success(), "{name}: {}", String::from_utf8_lossy(&run.stderr));
        let is_cheap = |row: &String| {
            let method = row.split(',').nth(1).unwrap();
            method == "method" || method == "uc" || method == "pca"
        };
        let committed: Vec<String> = rows_without_time(&root.join("results").join(format!("{name}.csv")))
            .into_iter()
            .filter(is_cheap)
            .collect();
        let fresh = rows_without_time(&out.path().join(format!("{name}.csv")));
        assert!(fresh.iter().all(is_cheap));
        assert_eq!(committed.len(), fresh.len(), "{name}: row count");
        for (a, b) in committed.iter().zip(&fresh) {
            assert_eq!(a, b, "{name}: committed row differs from a rerun");
        }
    }
}

// ------------------------------------------------------ the paper's findings

/// The committed rows of results/<name>.csv.
fn committed(name: &str) -> Vec<std::collections::HashMap<String, String>> {
    csv_rows(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("results")
            .join(format!("{name}.csv")),
    )
}

/// The value of `col` in the one row with these coordinates.
fn at(
    rows: &[std::collections::HashMap<String, String>],
    method: &str,
    mode: &str,
    obs: &str,
    comp: &str,
    col: &str,
) -> f64 {
    let hits: Vec<_> = rows
        .iter()
        .filter(|r| r["method"] == method && r["mode"] == mode && r["obs_dims"] == obs && r["comp_dims"] == comp)
        .collect();
    assert_eq!(hits.len(), 1, "{method} {mode} obs={obs} comp={comp}");
    num(hits[0], col)
}

#[test]
fn committed_results_show_the_single_sensor_findings() {
    // Findings (1)-(4) of the paper as they hold in our committed data; the
    // README says where they do not (our AE is not lossless at k = 4).
    let fig3 = committed("fig3");
    let fig4 = committed("fig4");
    let fig5 = committed("fig5");
    // (1) PCA at comp dim >= N_x is lossless for control.
    for (rows, obs_list, ks) in [
        (&fig3, vec!["20"], vec!["4", "5"]),
        (&fig4, vec!["10", "20", "30", "40", "50"], vec!["4"]),
    ] {
        for obs in &obs_list {
            for k in &ks {
                for col in ["state_mse", "lqr_cost"] {
                    let (pca, uc) = (
                        at(rows, "pca", "online", obs, k, col),
                        at(rows, "uc", "online", obs, obs, col),
                    );
                    assert!(
                        (pca / uc - 1.0).abs() < 1e-3,
                        "obs {obs} k {k} {col}: PCA {pca} vs UC {uc}"
                    );
                }
            }
        }
    }
    // (2) Below N_x, L2 and L3 rise sharply.
    for method in ["pca", "ae"] {
        let state = |k: &str| at(&fig3, method, "online", "20", k, "state_mse");
        assert!(state("1") > 100.0 * state("4"), "{method}");
        for (lo, hi) in [("1", "2"), ("2", "3"), ("3", "4")] {
            assert!(state(lo) > state(hi), "{method}: k = {lo} vs {hi}");
        }
    }
    assert!(
        at(&fig3, "pca", "online", "20", "3", "state_mse") > 100.0 * at(&fig3, "pca", "online", "20", "4", "state_mse")
    );
    // (3) The AE reconstructs at least as well as PCA (within 1% at large obs dims).
    for k in ["1", "2", "3", "4", "5"] {
        assert!(at(&fig3, "ae", "online", "20", k, "recon_mse") <= at(&fig3, "pca", "online", "20", k, "recon_mse"));
    }
    for (rows, k) in [(&fig4, "4"), (&fig5, "3")] {
        for obs in ["10", "15", "20", "25", "30", "35", "40", "45", "50"] {
            for mode in ["online", "offline"] {
                let (ae, pca) = (
                    at(rows, "ae", mode, obs, k, "recon_mse"),
                    at(rows, "pca", mode, obs, k, "recon_mse"),
                );
                assert!(ae <= 1.01 * pca, "comp {k} obs {obs} {mode}: AE {ae} vs PCA {pca}");
            }
        }
    }
    // (4) At comp dim 3, PCA-online degrades with the obs dim; AE-online stays near-stable.
    let pca = |o: &str| at(&fig5, "pca", "online", o, "3", "state_mse");
    let ae = |o: &str| at(&fig5, "ae", "online", o, "3", "state_mse");
    assert!(pca("50") > 100.0 * pca("10"));
    for obs in ["15", "20", "25", "30", "35", "40", "45", "50"] {
        assert!(
            ae(obs) <= 1.5 * ae("10"),
            "AE-online at obs {obs}: {} vs {}",
            ae(obs),
            ae("10")
        );
    }
}

#[test]
fn committed_results_show_the_two_sensor_findings() {
    // Findings (5) and (6) as they hold in our committed data: for PCA. Our
    // AE gives the low-noise sensor more than 4 dims and does not beat UC
    // (Sensor 1) at budget 6; the README reports that.
    let fig7 = committed("fig7");
    let best = |method: &str, budget: &str| -> Vec<usize> {
        let hits: Vec<_> = fig7
            .iter()
            .filter(|r| r["method"] == method && r["budget"] == budget && r["best"].split(';').any(|b| b == "lqr_cost"))
            .collect();
        assert_eq!(hits.len(), 1, "{method} budget {budget}");
        hits[0]["comp_dims"].split(';').map(|v| v.parse().unwrap()).collect()
    };
    // (5) Up to N_x dims to the low-noise sensor first, then the rest to the noisy one.
    for r in [4usize, 5] {
        assert!(best("pca", &r.to_string())[0] >= 4, "budget {r}");
    }
    for r in [6usize, 7, 8] {
        assert_eq!(best("pca", &r.to_string()), vec![4, r - 4], "budget {r}");
    }
    // (6) At budget 6 the best split beats UC (Sensor 2), matches UC (Sensor 1)
    // within sampling noise, and does not reach UC(20) with both sensors.
    let table = committed("table1");
    let lqr = |method: &str, comp: &str| {
        let r = table
            .iter()
            .find(|r| r["method"] == method && r["comp_dims"] == comp)
            .unwrap();
        num(r, "lqr_cost")
    };
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR")).join("results/table1.json");
    let se_uc1 = std_err(&manifest, 0, "lqr_cost");
    for method in ["pca", "ae"] {
        let winner = table
            .iter()
            .find(|r| r["method"] == method && r["best"].split(';').any(|b| b == "lqr_cost"))
            .unwrap();
        let b = num(winner, "lqr_cost");
        assert!(b < 0.9 * lqr("uc", "0;20"), "{method}: best {b} vs UC (Sensor 2)");
        assert!(b > lqr("uc", "20;20"), "{method}: best {b} vs UC(20) both");
        if method == "pca" {
            assert!(b < lqr("uc", "20;0") + 2.0 * se_uc1, "pca: best {b} vs UC (Sensor 1)");
        }
    }
}
