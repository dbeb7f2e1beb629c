//! Several sensors and budgets: fusion, exhaustive budget search, greedy allocation.

use crate::util::*;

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
    let d = Dir::new();
    d.create("two.toml", &two);
    d.create("one.toml", &one);
    d.isac(&["run", "two.toml", "one.toml", "--out", "o", "-q"]).ok();
    let (two_m, one_m) = (d.manifest("o/two.json"), d.manifest("o/one.json"));
    let two = d.csv("o/two.csv");
    let one = d.csv("o/one.csv");
    assert_eq!(two[0]["comp_dims"], "3;3");
    assert_eq!(two[1]["comp_dims"], "3;0");
    assert_eq!(two[1]["recon_mse"], "0;", "a silent sensor has no recon MSE");
    // Same filter, different noise draws (sensor 2 has its own stream):
    // equal within 4 standard errors of the difference.
    for col in ["state_mse", "lqr_cost"] {
        let (a, b) = (num(&two[0], col), num(&one[0], col));
        let se = point_std_err(&two_m, 0, col).hypot(point_std_err(&one_m, 0, col));
        assert!(
            (a - b).abs() < 4.0 * se,
            "{col}: two sensors {a}, one stacked {b}, se {se}"
        );
    }
    // And fusing the second sensor is visible: one sensor alone estimates worse.
    let se = point_std_err(&two_m, 1, "state_mse");
    assert!(num(&two[1], "state_mse") > num(&two[0], "state_mse") + 4.0 * se);
}

#[test]
fn budget_search_marks_the_best_split_and_gives_the_low_noise_sensor_the_state_dimension() {
    let d = Dir::new();
    d.create("split.toml", TWO_SENSORS);
    d.isac(&["run", "split.toml", "--out", "o", "-q"]).ok();
    let rows = d.csv("o/split.csv");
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
    let se = point_std_err(&d.manifest("o/split.json"), 0, "lqr_cost");
    assert!(
        best < uc1 + 4.0 * se,
        "best split {best} vs UC (sensor 1) {uc1} (se {se})"
    );
}

#[test]
fn greedy_allocation_walks_one_dimension_at_a_time() {
    let d = Dir::new();
    d.create(
        "g.toml",
        edit(TWO_SENSORS, "budgets = [3, 6]", "budgets = [3, 6]\nsearch = \"greedy\""),
    );
    d.isac(&["run", "g.toml", "--out", "o", "-q"]).ok();
    let rows = d.csv("o/split.csv");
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
