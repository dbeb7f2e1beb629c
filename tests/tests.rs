//! Integration tests: the library on small experiments, and the binary end to end.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use isac::compress::{Compressor, Identity, Pca};
use isac::experiment::config;
use isac::point::Mode;
use isac::simulation::closed_loop::DataSet;
use isac::simulation::metrics::PointMetrics;
use isac::system::kalman;
use isac::system::System;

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
    let model = kalman::MeasurementModel::diagonal(system.sensors[0].c.clone(), &[1.0; 20]);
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
        "experiment,method,mode,search,obs_dims,comp_dims,budget,seed,rounds,steps,\
         recon_mse,state_mse,lqr_cost,recon_mse_se,state_mse_se,lqr_cost_se,\
         diverged_rounds,seconds,best,point_id,check"
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 6);
    assert_eq!(
        &rows[0][..10],
        ["small", "uc", "online", "", "2", "2", "2", "3", "30", "60"]
    );
    assert_eq!(rows[0][10], "0");
    assert_eq!(&rows[4][1..6], ["pca", "offline", "", "8", "2"]);
    assert_eq!(rows[4][12], "", "offline rows have no lqr_cost");
    for r in &rows {
        assert_eq!(r.len(), 21);
        assert!(r[11].parse::<f64>().unwrap() > 0.0);
        assert!(r[14].parse::<f64>().unwrap() > 0.0, "state_mse_se");
        assert_eq!(r[19].len(), 16, "point_id");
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
    let configs = std::fs::read_dir(root.join("configs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"));
    for path in configs {
        let text = std::fs::read_to_string(path).unwrap();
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
        let out = isac(&["run", "ae.toml", "--out", "out", "--fresh"], d, env);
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
    // its CSV came from. Each UC, PCA and task row is rerun from them at full
    // scale (`--methods uc,pca,task`: AE rows need paper-scale training, and a point's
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
            "uc,pca,task".into(),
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
            method == "method" || method == "uc" || method == "pca" || method == "task"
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

// ------------------------------------- shards, merge, resume, interruptions

/// A sweep with every kind of unit: UC and PCA points, an exhaustive budget
/// search (best splits marked across shards) and a greedy search.
const SHARDED: &str = r#"
name = "sharded"
seed = 6
[[sensors]]
obs_dim = 8
[[sensors]]
obs_dim = 8
noise = 5.0
[simulation]
train_rounds = 40
test_rounds = 40
steps = 50
[[sweep]]
methods = ["uc"]
allocations = [[8, 0], [0, 8], [8, 8]]
[[sweep]]
methods = ["pca"]
modes = ["online", "offline"]
comp_dims = [1, 3]
[[sweep]]
methods = ["pca"]
budgets = [3, 5]
[[sweep]]
methods = ["pca"]
budgets = [2, 4]
search = "greedy"
"#;

fn ok(out: &Output) -> String {
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn shards_merge_into_the_unsharded_rows_and_missing_shards_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "sharded.toml", SHARDED);
    for noise in ["true", "false"] {
        let set = format!("simulation.common_noise={noise}");
        let run = |extra: &[&str], env: &[(&str, &str)]| {
            let mut args = vec!["run", "sharded.toml", "--set", &set, "-q"];
            args.extend(extra);
            isac(&args, d, env)
        };
        ok(&run(&["--out", "whole", "--fresh"], &[]));
        let whole = rows_without_time(&d.join("whole/sharded.csv"));
        assert!(whole.len() > 20, "{}", whole.len());
        assert!(whole.iter().any(|r| r.contains(",greedy,")));
        assert!(
            whole.iter().filter(|r| r.contains(",lqr_cost")).count() >= 4,
            "best splits marked"
        );
        // Shards 1/3 and 3/3 by I/N, shard 2/3 as a SLURM task of --array=5-7.
        let _ = std::fs::remove_dir_all(d.join("parts"));
        ok(&run(&["--out", "parts", "--shard", "1/3", "--threads", "1"], &[]));
        ok(&run(
            &["--out", "parts", "--shard", "slurm"],
            &[
                ("SLURM_ARRAY_TASK_ID", "6"),
                ("SLURM_ARRAY_TASK_MIN", "5"),
                ("SLURM_ARRAY_TASK_COUNT", "3"),
            ],
        ));
        ok(&run(&["--out", "parts", "--shard", "3/3"], &[]));
        let sizes: Vec<usize> = (1..=3)
            .map(|i| rows_without_time(&d.join(format!("parts/sharded.shard-{i}-of-3.csv"))).len() - 1)
            .collect();
        assert!(sizes.iter().all(|&n| n > 0), "every shard has work: {sizes:?}");
        ok(&isac(&["merge", "parts/sharded"], d, &[]));
        assert_eq!(
            rows_without_time(&d.join("parts/sharded.csv")),
            whole,
            "common_noise={noise}"
        );
        let merged: serde_json::Value =
            serde_json::from_slice(&std::fs::read(d.join("parts/sharded.json")).unwrap()).unwrap();
        assert_eq!(merged["points"].as_array().unwrap().len(), whole.len() - 1);
    }
    // Points draw their own noise when common_noise = false: rows differ.
    let own_noise = rows_without_time(&d.join("whole/sharded.csv"));
    ok(&isac(&["run", "sharded.toml", "--out", "c", "-q"], d, &[]));
    assert_ne!(rows_without_time(&d.join("c/sharded.csv"))[1], own_noise[1]);

    // A missing shard, and its points, are named; nothing is written.
    std::fs::remove_file(d.join("parts/sharded.csv")).unwrap();
    std::fs::rename(
        d.join("parts/sharded.shard-2-of-3.csv"),
        d.join("sharded.shard-2-of-3.csv"),
    )
    .unwrap();
    let out = isac(&["merge", "parts/sharded"], d, &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("missing shards: sharded.shard-2-of-3"), "{err}");
    assert!(err.contains("pca "), "names the missing points: {err}");
    assert!(!d.join("parts/sharded.csv").exists());
    // A shard of another config is refused.
    let out = isac(
        &[
            "run",
            "sharded.toml",
            "--out",
            "parts",
            "--shard",
            "2/3",
            "--set",
            "seed=7",
            "-q",
        ],
        d,
        &[],
    );
    ok(&out);
    let out = isac(&["merge", "parts/sharded"], d, &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("different config"), "{err}");
    // A bad --shard is an input error.
    let out = isac(&["run", "sharded.toml", "--shard", "4/3"], d, &[]);
    assert_eq!(out.status.code(), Some(2));
    let out = isac(&["run", "sharded.toml", "--shard", "slurm"], d, &[]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("SLURM_ARRAY_TASK_ID: is not set"));
}

#[test]
fn the_committed_sbatch_scripts_run_a_sharded_sweep_and_merge_it() {
    // configs/slurm/*.sbatch run under bash as SLURM would run them: one
    // process per array task with the array's variables set.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "sharded.toml", SHARDED);
    let bin = env!("CARGO_BIN_EXE_isac");
    for task in 0..4 {
        let out = Command::new("bash")
            .arg(root.join("configs/slurm/sweep.sbatch"))
            .args(["sharded.toml", "out"])
            .current_dir(d)
            .env("ISAC", bin)
            .env("ISAC_CACHE", d.join("cache"))
            .env("SLURM_ARRAY_TASK_ID", task.to_string())
            .env("SLURM_ARRAY_TASK_MIN", "0")
            .env("SLURM_ARRAY_TASK_COUNT", "4")
            .env("SLURM_CPUS_PER_TASK", "1")
            .output()
            .unwrap();
        ok(&out);
    }
    let out = Command::new("bash")
        .arg(root.join("configs/slurm/merge.sbatch"))
        .arg("out/sharded")
        .current_dir(d)
        .env("ISAC", bin)
        .output()
        .unwrap();
    ok(&out);
    ok(&isac(&["run", "sharded.toml", "--out", "whole", "-q"], d, &[]));
    assert_eq!(
        rows_without_time(&d.join("out/sharded.csv")),
        rows_without_time(&d.join("whole/sharded.csv"))
    );
}

/// Lines in a file (0 when absent).
fn line_count(path: &Path) -> usize {
    std::fs::read(path).map_or(0, |b| b.iter().filter(|&&c| c == b'\n').count())
}

/// A sweep of many cheap points, one thread: a few seconds end to end.
const MANY: &str = r#"
name = "many"
seed = 8
[[sensors]]
obs_dim = 30
[simulation]
train_rounds = 50
test_rounds = 300
steps = 100
[[sweep]]
methods = ["uc"]
obs_dims = [2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30]
[[sweep]]
methods = ["pca"]
modes = ["online", "offline"]
obs_dims = [10, 20, 30]
comp_dims = [1, 2, 3, 4, 5, 6, 7, 8]
"#;

#[test]
fn a_sweep_killed_at_any_moment_resumes_to_the_uninterrupted_rows() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "many.toml", MANY);
    let args = ["run", "many.toml", "--out", "out", "--threads", "1", "-q"];
    ok(&isac(&["run", "many.toml", "--out", "whole", "-q"], d, &[]));
    let whole = rows_without_time(&d.join("whole/many.csv"));
    assert_eq!(whole.len(), 1 + 15 + 48);
    let csv = d.join("out/many.csv");
    // Kill before any row, then after 5, 20 and 50 rows are in the file.
    for rows in [0, 5, 20, 50] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_isac"))
            .args(args)
            .current_dir(d)
            .spawn()
            .unwrap();
        let started = std::time::Instant::now();
        while line_count(&csv) < rows + 1 && started.elapsed().as_secs() < 60 {
            if rows == 0 && started.elapsed().as_millis() > 30 {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
        child.kill().unwrap(); // SIGKILL
        let status = child.wait().unwrap();
        let kept = line_count(&csv);
        if status.success() {
            continue; // finished before the kill landed
        }
        assert!(kept <= whole.len(), "{kept}");
        // Every line in the file is whole: it parses back on resume.
        let out = isac(&args, d, &[]);
        let log = ok(&out);
        assert!(!log.contains("panicked"), "{log}");
        assert_eq!(rows_without_time(&csv), whole, "killed after {rows} rows");
        std::fs::remove_file(&csv).unwrap();
    }
    // A completed file is left alone by a rerun.
    ok(&isac(&args, d, &[]));
    let before = std::fs::read(&csv).unwrap();
    let out = isac(&["run", "many.toml", "--out", "out", "--threads", "1"], d, &[]);
    assert!(ok(&out).contains("already in"), "nothing to do");
    assert_eq!(std::fs::read(&csv).unwrap(), before);
}

#[test]
fn edited_truncated_and_foreign_results_files_are_detected() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "small.toml", SMALL);
    ok(&isac(&["run", "small.toml", "--out", "o", "-q"], d, &[]));
    let csv = d.join("o/small.csv");
    let good = std::fs::read_to_string(&csv).unwrap();
    let expect_refused = |text: &str, needle: &str| {
        std::fs::write(&csv, text).unwrap();
        let out = isac(&["run", "small.toml", "--out", "o"], d, &[]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{needle}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(
            err.contains("o/small.csv: line") && err.contains(needle),
            "{needle}: {err}"
        );
        assert_eq!(
            std::fs::read_to_string(&csv).unwrap(),
            text,
            "the file is left as it was"
        );
    };
    // A metric edited by hand.
    let lines: Vec<&str> = good.lines().collect();
    let mut fields: Vec<String> = lines[3].split(',').map(String::from).collect();
    fields[11] = format!("{}1", fields[11]);
    let mut edited: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    edited[3] = fields.join(",");
    expect_refused(&(edited.join("\n") + "\n"), "edited by hand");
    // A row that does not parse.
    expect_refused(&good.replacen("\nsmall,", "\nsmall,x,", 1), "line 2");
    // A row repeated.
    expect_refused(&format!("{good}{}\n", lines[1]), "repeats line 2");
    // Rows of another config: refused, --fresh replaces them.
    std::fs::write(&csv, &good).unwrap();
    let out = isac(&["run", "small.toml", "--out", "o", "--set", "seed=4"], d, &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("another config"), "{err}");
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), good);
    ok(&isac(
        &["run", "small.toml", "--out", "o", "--set", "seed=4", "--fresh", "-q"],
        d,
        &[],
    ));
    assert_ne!(std::fs::read_to_string(&csv).unwrap(), good);
    // A file cut mid-row: reported, and its points recomputed.
    ok(&isac(&["run", "small.toml", "--out", "o", "--fresh", "-q"], d, &[]));
    let cut = &good[..good.len() - 40];
    std::fs::write(&csv, cut).unwrap();
    let log = ok(&isac(&["run", "small.toml", "--out", "o"], d, &[]));
    assert!(log.contains("was cut off"), "{log}");
    assert_eq!(rows_without_time(&csv), {
        std::fs::write(d.join("good.csv"), &good).unwrap();
        rows_without_time(&d.join("good.csv"))
    });
    // Not a results file at all.
    std::fs::write(&csv, "precious").unwrap();
    let out = isac(&["run", "small.toml", "--out", "o"], d, &[]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("header differs"));
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), "precious");
}

#[test]
fn ctrl_c_stops_after_the_points_in_flight_and_says_how_to_resume() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "many.toml", MANY);
    ok(&isac(&["run", "many.toml", "--out", "whole", "-q"], d, &[]));
    let csv = d.join("out/many.csv");
    let child = Command::new(env!("CARGO_BIN_EXE_isac"))
        .args(["run", "many.toml", "--out", "out", "--threads", "1"])
        .current_dir(d)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let started = std::time::Instant::now();
    while line_count(&csv) < 6 && started.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
    // SAFETY: kill(2) on our own child's pid; no memory is involved.
    let sent = unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) };
    assert_eq!(sent, 0, "SIGINT delivered");
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(err.contains("rerun the same command"), "{err}");
    let kept = line_count(&csv);
    assert!(kept < 1 + 63, "stopped early: {kept} lines");
    ok(&isac(&["run", "many.toml", "--out", "out", "-q"], d, &[]));
    assert_eq!(rows_without_time(&csv), rows_without_time(&d.join("whole/many.csv")));
}

#[test]
fn two_processes_training_the_same_model_into_one_cache_both_finish() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Trainings of about a second, so the two processes overlap.
    let slower = SMALL_AE
        .replace("train_rounds = 20", "train_rounds = 1000")
        .replace("hidden = [16]", "hidden = [256]")
        .replace("epochs = 3", "epochs = 20\npatience = 20");
    write(d, "ae.toml", &slower);
    let spawn = |out: &str| {
        Command::new(env!("CARGO_BIN_EXE_isac"))
            .args([
                "run",
                "ae.toml",
                "--out",
                out,
                "--cache",
                "shared",
                "--threads",
                "1",
                "-q",
            ])
            .current_dir(d)
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (a, b) = (spawn("a"), spawn("b"));
    ok(&a.wait_with_output().unwrap());
    ok(&b.wait_with_output().unwrap());
    // Both looked up the first model at once, found nothing and trained it;
    // nobody ever read a torn file (that would say "retrained").
    for out in ["a", "b"] {
        let status = cache_statuses(&d.join(out).join("small_ae.json"));
        assert_eq!(status[0], "trained", "{out}: {status:?}");
        assert!(
            status.iter().all(|s| s == "trained" || s == "loaded"),
            "{out}: {status:?}"
        );
    }
    let rows = rows_without_time(&d.join("a/small_ae.csv"));
    assert_eq!(rows, rows_without_time(&d.join("b/small_ae.csv")));
    let names: Vec<String> = std::fs::read_dir(d.join("shared"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 2, "one whole file per model, no temporary left: {names:?}");
    // Both files are valid: a third run loads them and gives the same rows.
    ok(&isac(
        &["run", "ae.toml", "--out", "c", "--cache", "shared", "-q"],
        d,
        &[],
    ));
    assert_eq!(cache_statuses(&d.join("c/small_ae.json")), ["loaded", "loaded"]);
    assert_eq!(rows_without_time(&d.join("c/small_ae.csv")), rows);
}

#[test]
fn check_never_panics_on_random_or_truncated_configs() {
    // The binary, not only the parser: every outcome is a listing (exit 0)
    // or one error line naming the file (exit 2).
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut rng = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        rng
    };
    let base = SHARDED.as_bytes();
    for case in 0..40 {
        let mut v: Vec<u8> = if case % 2 == 0 {
            base[..(next() as usize) % base.len()].to_vec()
        } else {
            let mut b = base.to_vec();
            for _ in 0..1 + next() % 6 {
                let i = (next() as usize) % b.len();
                b[i] = (next() % 256) as u8;
            }
            b
        };
        if case % 10 == 9 {
            v = (0..next() % 300).map(|_| (next() % 256) as u8).collect();
        }
        std::fs::write(d.join("fuzz.toml"), &v).unwrap();
        let out = isac(&["check", "fuzz.toml"], d, &[]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("panicked"), "case {case}: {err}");
        match out.status.code() {
            Some(0) => {}
            Some(2) => {
                assert_eq!(err.trim_end().lines().count(), 1, "case {case}: {err}");
                assert!(err.contains("fuzz.toml"), "case {case}: {err}");
            }
            other => panic!("case {case}: exit {other:?}: {err}"),
        }
    }
}

// ------------------------------------------------------- beyond the paper

/// UC, PCA and the task-aware encoder, simulated and predicted.
const LINEAR: &str = r#"
name = "linear"
seed = 9
[plant]
q_goal = 1.0
r_goal = 0.01
[[sensors]]
obs_dim = 12
[simulation]
train_rounds = 200
test_rounds = 400
steps = 100
[[sweep]]
methods = ["uc"]
modes = ["online", "predicted"]
obs_dims = [12]
[[sweep]]
methods = ["pca", "task"]
modes = ["online", "predicted"]
obs_dims = [12]
comp_dims = [1, 2, 3, 4, 5]
"#;

#[test]
fn predicted_rows_agree_with_simulated_rows_within_their_standard_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "linear.toml", LINEAR);
    for filter in ["nominal", "distortion-aware"] {
        for objective in ["control", "state"] {
            let sets = [format!("filter.model={filter}"), format!("task.objective={objective}")];
            let out = isac(
                &[
                    "run",
                    "linear.toml",
                    "--out",
                    "o",
                    "--fresh",
                    "-q",
                    "--set",
                    &sets[0],
                    "--set",
                    &sets[1],
                ],
                d,
                &[],
            );
            ok(&out);
            let rows = csv_rows(&d.join("o/linear.csv"));
            let mut compared = 0;
            for sim in rows.iter().filter(|r| r["mode"] == "online") {
                let pred = rows
                    .iter()
                    .find(|r| {
                        r["mode"] == "predicted" && r["method"] == sim["method"] && r["comp_dims"] == sim["comp_dims"]
                    })
                    .unwrap();
                assert_eq!(sim["diverged_rounds"], "0");
                assert_eq!(num(pred, "state_mse_se"), 0.0, "a prediction has no sampling error");
                for col in ["state_mse", "lqr_cost", "recon_mse"] {
                    let se = num(sim, &format!("{col}_se"));
                    let (s, p) = (num(sim, col), num(pred, col));
                    if sim["method"] == "uc" && col == "recon_mse" {
                        assert_eq!((s, p), (0.0, 0.0));
                        continue;
                    }
                    assert!(
                        (s - p).abs() <= 4.0 * se,
                        "{filter} {objective} {} comp={} {col}: simulated {s} +- {se}, predicted {p}",
                        sim["method"],
                        sim["comp_dims"]
                    );
                    compared += 1;
                }
            }
            assert_eq!(compared, 2 + 15 + 15, "{filter}");
        }
    }
    // The manifest carries each predicted point's outlook.
    let m: serde_json::Value = serde_json::from_slice(&std::fs::read(d.join("o/linear.json")).unwrap()).unwrap();
    let points = m["points"].as_array().unwrap();
    let uc = points
        .iter()
        .find(|p| p["mode"] == "predicted" && p["method"] == "uc")
        .unwrap();
    let radius = uc["outlook"]["spectral_radius"].as_f64().unwrap();
    assert!(radius > 0.5 && radius < 1.0, "UC's loop is stable: {radius}");
    assert!(uc["outlook"]["stationary"]["lqr_cost"].as_f64().unwrap() > 0.0);
}

#[test]
fn predicted_divergence_matches_the_simulation_for_pca() {
    // PCA online at comp dims 1..5 and obs dims 10..50 (Fig. 3-5's grid).
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let text = r#"
name = "dv"
seed = 1
[plant]
q_goal = 1.0
r_goal = 0.01
[[sensors]]
obs_dim = 50
[simulation]
train_rounds = 200
test_rounds = 300
steps = 200
[[sweep]]
methods = ["pca"]
modes = ["online", "predicted"]
obs_dims = [10, 20, 30, 40, 50]
comp_dims = [1, 2, 3, 4, 5]
"#;
    write(d, "dv.toml", text);
    // The default bound (nothing leaves 1e12 within 200 steps, though k <= 3
    // is unstable), and a bound that many rounds of k <= 3 leave.
    for bound in ["1e12", "1e3"] {
        let set = format!("simulation.divergence_bound={bound}");
        ok(&isac(
            &["run", "dv.toml", "--out", "o", "--fresh", "-q", "--set", &set],
            d,
            &[],
        ));
        let rows = csv_rows(&d.join("o/dv.csv"));
        let m: serde_json::Value = serde_json::from_slice(&std::fs::read(d.join("o/dv.json")).unwrap()).unwrap();
        let mut diverging = 0;
        for sim in rows.iter().filter(|r| r["mode"] == "online") {
            let (i, pred) = rows
                .iter()
                .enumerate()
                .find(|(_, r)| {
                    r["mode"] == "predicted" && r["obs_dims"] == sim["obs_dims"] && r["comp_dims"] == sim["comp_dims"]
                })
                .unwrap();
            let (s, p) = (num(sim, "diverged_rounds"), num(pred, "diverged_rounds"));
            assert_eq!(
                s > 0.0,
                p > 0.0,
                "bound {bound} obs={} comp={}: simulated {s}, predicted {p}",
                sim["obs_dims"],
                sim["comp_dims"]
            );
            diverging += (s > 0.0) as usize;
            // From the state dimension on, the loop is UC's: stable.
            let radius = m["points"][i]["outlook"]["spectral_radius"].as_f64().unwrap();
            let k: usize = sim["comp_dims"].parse().unwrap();
            if k >= 4 {
                assert!(
                    radius < 1.0,
                    "obs={} comp={k}: spectral radius {radius}",
                    sim["obs_dims"]
                );
            }
        }
        if bound == "1e3" {
            assert!(diverging >= 10, "{diverging} points diverge at bound {bound}");
        }
    }
}

#[test]
fn the_task_aware_encoder_is_lossless_at_the_state_dimension_and_beats_pca_below_it() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "linear.toml", LINEAR);
    for filter in ["nominal", "distortion-aware"] {
        for (objective, col) in [("control", "lqr_cost"), ("state", "state_mse")] {
            let sets = [format!("filter.model={filter}"), format!("task.objective={objective}")];
            let out = isac(
                &[
                    "predict",
                    "linear.toml",
                    "--out",
                    "p",
                    "-q",
                    "--set",
                    &sets[0],
                    "--set",
                    &sets[1],
                ],
                d,
                &[],
            );
            ok(&out);
            let listing = String::from_utf8_lossy(&out.stdout).into_owned();
            assert!(listing.contains("task predicted obs=12 comp=3"), "{listing}");
            let rows = csv_rows(&d.join("p/linear_predicted.csv"));
            assert!(rows.iter().all(|r| r["mode"] == "predicted"));
            let value = |method: &str, k: &str| {
                let r = rows
                    .iter()
                    .find(|r| r["method"] == method && r["comp_dims"] == k)
                    .unwrap();
                num(r, col)
            };
            let uc = value("uc", "12");
            for k in 1..=5 {
                let (task, pca) = (value("task", &k.to_string()), value("pca", &k.to_string()));
                if k >= 4 {
                    assert!(
                        (task - uc).abs() <= 1e-9 * uc,
                        "{filter} {objective} k={k}: task {task} vs uc {uc}"
                    );
                } else {
                    assert!(task < pca, "{filter} {objective} k={k}: task {task} vs pca {pca}");
                    assert!(task > uc, "{filter} {objective} k={k}: lossy below N_x");
                }
            }
        }
    }
}

#[test]
fn committed_results_show_the_task_aware_findings() {
    // README, "Beyond the paper": the numbers it quotes, from results/.
    let threshold = |rows: &[std::collections::HashMap<String, String>], method: &str, obs: &str| {
        let uc = num(
            rows.iter()
                .find(|r| r["method"] == "uc" && r["obs_dims"] == obs)
                .unwrap(),
            "lqr_cost",
        );
        rows.iter()
            .filter(|r| r["method"] == method && r["obs_dims"] == obs && !r["lqr_cost"].is_empty())
            .filter(|r| num(r, "lqr_cost") <= 1.01 * uc)
            .map(|r| r["comp_dims"].parse::<usize>().unwrap())
            .min()
            .unwrap()
    };
    for weights in ["fig", "stated"] {
        for filter in ["nominal", "aware"] {
            let control = committed(&format!("lossless_{weights}_{filter}_control"));
            let state = committed(&format!("lossless_{weights}_{filter}_state"));
            for obs in ["10", "20", "50"] {
                let case = format!("{weights} {filter} obs {obs}");
                assert_eq!(threshold(&control, "pca", obs), 4, "{case}: PCA needs N_x");
                let exception = weights == "stated" && filter == "nominal" && obs == "10";
                let want = if exception { 3 } else { 2 };
                assert_eq!(threshold(&control, "task", obs), want, "{case}: task (control)");
                assert_eq!(threshold(&state, "task", obs), 4, "{case}: task (state)");
            }
        }
    }
    // The autoencoder (obs 20, comp 1..8, simulated): no comp dim within 1%
    // under the figures' weights; 6 the first under the stated ones.
    for filter in ["nominal", "aware"] {
        let fig = committed(&format!("lossless_ae_fig_{filter}"));
        let uc = at(&fig, "uc", "online", "20", "20", "lqr_cost");
        assert!((1..=8).all(|k| at(&fig, "ae", "online", "20", &k.to_string(), "lqr_cost") > 1.01 * uc));
        let stated = committed(&format!("lossless_ae_stated_{filter}"));
        let uc = at(&stated, "uc", "online", "20", "20", "lqr_cost");
        let within: Vec<usize> = (1..=8)
            .filter(|k| at(&stated, "ae", "online", "20", &k.to_string(), "lqr_cost") <= 1.01 * uc)
            .collect();
        assert_eq!(within.first(), Some(&6), "{filter}: {within:?}");
    }
    // Comp 3 (Fig. 5's setting): the task encoder beats PCA and the AE on L3
    // at every obs dim, with either filter; the aware filter rescues PCA.
    let (nominal, aware) = (committed("task"), committed("task_aware"));
    for obs in ["10", "15", "20", "25", "30", "35", "40", "45", "50"] {
        for rows in [&nominal, &aware] {
            let task = at(rows, "task", "online", obs, "3", "lqr_cost");
            assert!(task < at(rows, "ae", "online", obs, "3", "lqr_cost"), "obs {obs}");
            assert!(task < at(rows, "pca", "online", obs, "3", "lqr_cost"), "obs {obs}");
        }
        let (pn, pa) = (
            at(&nominal, "pca", "online", obs, "3", "lqr_cost"),
            at(&aware, "pca", "online", obs, "3", "lqr_cost"),
        );
        assert!(pa < pn, "obs {obs}: aware {pa} vs nominal {pn}");
        if obs.parse::<usize>().unwrap() >= 20 {
            assert!(pn / pa > 500.0, "obs {obs}: aware {pa} vs nominal {pn}");
        }
    }
    // ... but on L2 the AE beats the best linear encoder found below N_x.
    let state = committed("lossless_fig_aware_state");
    let linear_best = num(
        state
            .iter()
            .find(|r| r["method"] == "task" && r["obs_dims"] == "20" && r["comp_dims"] == "3")
            .unwrap(),
        "state_mse",
    );
    assert!(at(&nominal, "ae", "online", "20", "3", "state_mse") < linear_best);
    // Allocation by the predictor picks exhaustive simulation's split.
    let alloc = committed("alloc_predicted");
    for method in ["pca", "task"] {
        for budget in 2..=8 {
            let pick = |mode: &str| {
                alloc
                    .iter()
                    .find(|r| {
                        r["method"] == method
                            && r["mode"] == mode
                            && r["budget"] == budget.to_string()
                            && r["best"].split(';').any(|b| b == "lqr_cost")
                    })
                    .unwrap()["comp_dims"]
                    .clone()
            };
            assert_eq!(pick("online"), pick("predicted"), "{method} budget {budget}");
        }
    }
}

#[test]
fn resumed_and_merged_runs_keep_every_row_and_outlook() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A greedy search cut inside its rows is run again; a budget it does
    // not report is refused.
    write(d, "sharded.toml", SHARDED);
    ok(&isac(&["run", "sharded.toml", "--out", "w", "-q"], d, &[]));
    let whole = rows_without_time(&d.join("w/sharded.csv"));
    let text = std::fs::read_to_string(d.join("w/sharded.csv")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines.last().unwrap().contains(",greedy,"), "greedy rows come last");
    std::fs::write(d.join("w/sharded.csv"), lines[..lines.len() - 1].join("\n") + "\n").unwrap();
    ok(&isac(&["run", "sharded.toml", "--out", "w", "-q"], d, &[]));
    assert_eq!(rows_without_time(&d.join("w/sharded.csv")), whole);
    let out = isac(
        &["run", "sharded.toml", "--out", "w", "--set", "sweep.3.budgets=[2]"],
        d,
        &[],
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("does not report"));

    // Predicted rows read back are predicted again: the manifest keeps
    // their outlook after a resume and after a merge.
    write(d, "linear.toml", LINEAR);
    let has_outlooks = |manifest: &Path| {
        let m: serde_json::Value = serde_json::from_slice(&std::fs::read(manifest).unwrap()).unwrap();
        let points = m["points"].as_array().unwrap().clone();
        let predicted: Vec<&serde_json::Value> = points.iter().filter(|p| p["mode"] == "predicted").collect();
        assert_eq!(predicted.len(), 11);
        predicted.iter().all(|p| p["outlook"]["spectral_radius"].is_number())
    };
    ok(&isac(&["run", "linear.toml", "--out", "l", "-q"], d, &[]));
    let all = rows_without_time(&d.join("l/linear.csv"));
    let text = std::fs::read_to_string(d.join("l/linear.csv")).unwrap();
    let head: Vec<&str> = text.lines().take(12).collect();
    std::fs::write(d.join("l/linear.csv"), head.join("\n") + "\n").unwrap();
    ok(&isac(&["run", "linear.toml", "--out", "l", "-q"], d, &[]));
    assert_eq!(rows_without_time(&d.join("l/linear.csv")), all);
    assert!(has_outlooks(&d.join("l/linear.json")), "after a resume");
    for i in 1..=2 {
        let shard = format!("{i}/2");
        ok(&isac(
            &["run", "linear.toml", "--out", "s", "--shard", &shard, "-q"],
            d,
            &[],
        ));
    }
    ok(&isac(&["merge", "s/linear"], d, &[]));
    assert_eq!(rows_without_time(&d.join("s/linear.csv")), all);
    assert!(has_outlooks(&d.join("s/linear.json")), "after a merge");
}

#[test]
fn offline_points_are_driven_by_the_uncompressed_filter_whatever_the_filter_model() {
    // Offline, the loop runs on the uncompressed filter; only the second
    // filter, fed y^, is told about compression. So the loop, and with it
    // y and the recon error, is the same under either filter model.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let text = LINEAR.replace(
        "modes = [\"online\", \"predicted\"]\nobs_dims = [12]\ncomp_dims",
        "modes = [\"online\", \"offline\"]\nobs_dims = [12]\ncomp_dims",
    );
    write(d, "linear.toml", &text);
    let recon = |filter: &str| {
        let set = format!("filter.model={filter}");
        ok(&isac(
            &["run", "linear.toml", "--out", filter, "-q", "--set", &set],
            d,
            &[],
        ));
        let rows = csv_rows(&d.join(filter).join("linear.csv"));
        (1..=5)
            .map(|k| at(&rows, "pca", "offline", "12", &k.to_string(), "recon_mse"))
            .collect::<Vec<f64>>()
    };
    let (nominal, aware) = (recon("nominal"), recon("distortion-aware"));
    assert_eq!(nominal, aware);
    // Online, the aware filter changes the loop (and stabilises PCA at k = 2).
    let rows = csv_rows(&d.join("distortion-aware/linear.csv"));
    let nominal_rows = csv_rows(&d.join("nominal/linear.csv"));
    assert!(
        at(&rows, "pca", "online", "12", "2", "lqr_cost") < at(&nominal_rows, "pca", "online", "12", "2", "lqr_cost")
    );
}
