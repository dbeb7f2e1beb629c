//! `isac run --rounds`: the per-round file, its agreement with the results
//! file's means and paired differences, and the same rounds in two configs
//! that share plant, sensors, simulation and seed (what makes a comparison
//! across configs paired).

use crate::util::*;

/// TWO_SENSORS with a local search beside its exhaustive one.
fn searched() -> String {
    format!("{TWO_SENSORS}[[sweep]]\nmethods = [\"pca\"]\nbudgets = [3, 6]\nsearch = \"local\"\n")
}

/// Mean and standard error of the mean.
fn mean_se(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, (var / n).sqrt())
}

fn close(a: f64, b: f64, what: &str) {
    assert!((a - b).abs() <= 1e-9 * b.abs().max(1e-12), "{what}: {a} against {b}");
}

/// The numbers of column `col` of `lines` (`None` for an empty field).
fn values(lines: &[&Row], col: &str) -> Vec<Option<f64>> {
    lines
        .iter()
        .map(|l| (!l[col].is_empty()).then(|| num(l, col)))
        .collect()
}

#[test]
fn rounds_file_holds_every_test_round_of_every_simulated_row() {
    let d = Dir::new();
    d.create("split.toml", searched());
    d.isac(&["run", "split.toml", "--out", "a", "-q"]).ok();
    let before = rows_without_time(&d.join("a/split.csv"));
    assert!(!d.exists("a/split_rounds.csv"), "only with --rounds");

    // On a finished results file, --rounds computes every point again and
    // leaves the same rows.
    let out = d.isac(&["run", "split.toml", "--out", "a", "--rounds"]).ok();
    assert!(out.stderr.contains("split_rounds.csv"), "names the file: {out}");
    assert_eq!(rows_without_time(&d.join("a/split.csv")), before);

    let rows = d.csv("a/split.csv");
    let rounds = d.csv("a/split_rounds.csv");
    let test_rounds = 400;
    assert_eq!(rounds.len(), rows.len() * test_rounds, "every row is simulated");
    assert!(rows.iter().any(|r| r["search"] == "local"), "search rows too");
    let of = |id: &str| -> Vec<&Row> { rounds.iter().filter(|l| l["point_id"] == id).collect() };
    let uc = rows
        .iter()
        .find(|r| r["method"] == "uc" && r["comp_dims"] == "12;12")
        .expect("UC of both sensors");
    let uc_lines = of(&uc["point_id"]);
    let mut paired = 0;
    for r in &rows {
        let lines = of(&r["point_id"]);
        assert_eq!(lines.len(), test_rounds, "{r:?}");
        for (i, l) in lines.iter().enumerate() {
            assert_eq!(num(l, "round"), i as f64);
            for col in ["method", "mode", "search", "obs_dims", "comp_dims", "bits"] {
                assert_eq!(l[col], r[col], "{col}");
            }
        }
        for col in ["state_mse", "lqr_cost"] {
            let v = values(&lines, col);
            let bounded: Vec<f64> = v.iter().flatten().copied().collect();
            assert_eq!(v.len() - bounded.len(), num(r, "diverged_rounds") as usize, "{col}");
            if bounded.len() < 2 {
                assert_eq!(r[col], if bounded.is_empty() { "" } else { &r[col] }, "{col}");
                continue;
            }
            let (m, se) = mean_se(&bounded);
            close(m, num(r, col), col);
            close(se, num(r, &format!("{col}_se")), col);
            // The paired difference to UC, from the two rows' rounds.
            if !r[&format!("{col}_vs_uc")].is_empty() {
                let d: Vec<f64> = v
                    .iter()
                    .zip(values(&uc_lines, col))
                    .filter_map(|(a, b)| Some((*a)? - b?))
                    .collect();
                let (m, se) = mean_se(&d);
                close(m, num(r, &format!("{col}_vs_uc")), col);
                close(se, num(r, &format!("{col}_vs_uc_se")), col);
                paired += 1;
            }
        }
    }
    assert!(paired >= 20, "{paired} paired differences checked");
}

#[test]
fn two_configs_with_the_same_plant_sensors_and_seed_simulate_the_same_rounds() {
    let d = Dir::new();
    d.create("split.toml", searched());
    let other = edit(
        &edit(TWO_SENSORS, "name = \"split\"", "name = \"other\""),
        "budgets = [3, 6]",
        "allocations = [[3, 3], [2, 1]]",
    );
    d.create("other.toml", other);
    d.isac(&["run", "split.toml", "other.toml", "--out", "a", "-q", "--rounds"])
        .ok();
    let (split, other) = (d.csv("a/split_rounds.csv"), d.csv("a/other_rounds.csv"));
    for comp in ["3;3", "2;1"] {
        let pick = |lines: &[Row]| -> Vec<(String, String)> {
            lines
                .iter()
                .filter(|l| l["method"] == "pca" && l["comp_dims"] == comp && l["search"].is_empty())
                .map(|l| (l["state_mse"].clone(), l["lqr_cost"].clone()))
                .collect()
        };
        let a = pick(&split);
        assert_eq!(a.len(), 400, "{comp}");
        assert_eq!(a, pick(&other), "{comp}: the same rounds, number for number");
    }
}
