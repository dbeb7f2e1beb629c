//! Several sensors and budgets: fusion, exhaustive budget search, greedy and local allocation.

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

/// The comp dims of a row.
fn split(r: &Row) -> Vec<usize> {
    r["comp_dims"].split(';').map(|v| v.parse().unwrap()).collect()
}

/// The rows marked as the chosen split of `budget` by `metric`.
fn chosen<'a>(rows: &'a [Row], metric: &str, budget: usize) -> Vec<&'a Row> {
    let mark = format!("{metric}@{budget}");
    rows.iter()
        .filter(|r| r["best"].split(';').any(|b| b == mark))
        .collect()
}

#[test]
fn budget_search_marks_the_best_split_and_gives_the_low_noise_sensor_the_state_dimension() {
    let d = Dir::new();
    d.create("split.toml", TWO_SENSORS);
    d.isac(&["run", "split.toml", "--out", "o", "-q"]).ok();
    let rows = d.csv("o/split.csv");
    // At most 6 (the paper's rule): the splits of 1..=6 over two sensors.
    assert_eq!(
        rows.len(),
        3 + (2..=7).sum::<usize>(),
        "3 UC rows, the splits of 1 to 6"
    );
    let mut chosen_value = Vec::new();
    for budget in [3, 6] {
        let group: Vec<&Row> = rows
            .iter()
            .filter(|r| r["method"] == "pca" && r["budget"].parse::<usize>().unwrap() <= budget)
            .collect();
        assert!(group.iter().all(|r| !r["selection_lqr_cost"].is_empty()));
        for col in ["lqr_cost", "state_mse"] {
            let winners = chosen(&rows, col, budget);
            assert_eq!(winners.len(), 1, "budget {budget}: one chosen by {col}");
            // Chosen on the selection rounds, which are not the test rounds.
            let sel = format!("selection_{col}");
            let min = group.iter().map(|r| num(r, &sel)).fold(f64::INFINITY, f64::min);
            assert_eq!(num(winners[0], &sel), min, "budget {budget}: chosen by {col}");
            assert_ne!(num(winners[0], &sel), num(winners[0], col));
            if col == "lqr_cost" {
                chosen_value.push(min);
            }
        }
    }
    // A larger budget allows every smaller split: its choice is never worse.
    assert!(chosen_value[1] <= chosen_value[0]);
    let best6 = chosen(&rows, "lqr_cost", 6)[0];
    assert!(
        split(best6)[0] >= 4,
        "the low-noise sensor gets at least N_x dims: {:?}",
        split(best6)
    );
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
    // Paired to UC with both sensors: the column is the row's L3 less UC's, per round.
    let both = uc("12;12");
    assert!(
        both["lqr_cost_vs_uc"].is_empty(),
        "UC itself has no difference to itself"
    );
    let gap = num(best6, "lqr_cost") - num(both, "lqr_cost");
    assert!((num(best6, "lqr_cost_vs_uc") - gap).abs() < 1e-9 * gap.abs().max(1.0));
    assert!(
        num(best6, "lqr_cost_vs_uc_se") < num(best6, "lqr_cost_se"),
        "pairing removes the shared noise"
    );
    // The manifest names each budget's choice and every split's paired difference to it.
    let m = d.manifest("o/split.json");
    assert_eq!(m.budget_choices.len(), 2);
    let six = &m.budget_choices[1];
    assert_eq!(six.budget, 6);
    assert_eq!(six.chosen.as_deref(), Some(best6["point_id"].as_str()));
    assert_eq!(six.splits.len(), (2..=7).sum::<usize>());
    for s in &six.splits {
        let d = s.vs_chosen.unwrap().mean;
        let test = s.test.unwrap();
        assert!(
            (d - (test - num(best6, "lqr_cost"))).abs() < 1e-9 * test.abs().max(1.0),
            "{s:?}"
        );
    }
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
    let pca: Vec<Row> = rows.iter().filter(|r| r["method"] == "pca").cloned().collect();
    // Two candidates (one more dim to either sensor) at every budget of the path.
    assert_eq!(pca.len(), 12);
    let sel = |r: &Row| num(r, "selection_lqr_cost");
    let mut current = vec![0, 0];
    let mut winners = Vec::new();
    for budget in 1..=6 {
        let step: Vec<&Row> = pca.iter().filter(|r| r["budget"] == budget.to_string()).collect();
        let dims: Vec<Vec<usize>> = step.iter().map(|r| split(r)).collect();
        let grown: Vec<Vec<usize>> = (0..2)
            .map(|s| {
                let mut c = current.clone();
                c[s] += 1;
                c
            })
            .collect();
        assert_eq!(dims, grown, "budget {budget}: grown from the winner before");
        let w = if sel(step[1]) < sel(step[0]) { step[1] } else { step[0] };
        current = split(w);
        winners.push(w);
    }
    // At most b: the best step winner of budgets 1..=b.
    for budget in [3, 6] {
        let c = chosen(&pca, "lqr_cost", budget);
        assert_eq!(c.len(), 1, "budget {budget}");
        let min = winners[..budget].iter().map(|r| sel(r)).fold(f64::INFINITY, f64::min);
        assert_eq!(sel(c[0]), min);
    }
}

#[test]
fn local_and_predicted_searches_find_the_exhaustive_choice_and_resume_from_their_rows() {
    // TWO_SENSORS at budgets 3 and 6, searched exhaustively and locally:
    // the local search evaluates fewer splits, every row is marked `local`,
    // and on this case it chooses what the exhaustive search chooses.
    let d = Dir::new();
    d.create("e.toml", TWO_SENSORS);
    d.create(
        "l.toml",
        edit(
            &edit(TWO_SENSORS, "name = \"split\"", "name = \"local\""),
            "budgets = [3, 6]",
            "budgets = [3, 6]\nsearch = \"local\"",
        ),
    );
    d.isac(&["run", "e.toml", "l.toml", "--out", "o", "-q"]).ok();
    let pca = |name: &str| -> Vec<Row> { d.csv(name).into_iter().filter(|r| r["method"] == "pca").collect() };
    let (exhaustive, local) = (pca("o/split.csv"), pca("o/local.csv"));
    assert!(local.iter().all(|r| r["search"] == "local"));
    assert!(
        local.len() < exhaustive.len(),
        "{} vs {}",
        local.len(),
        exhaustive.len()
    );
    for budget in [3, 6] {
        let (e, l) = (
            chosen(&exhaustive, "lqr_cost", budget),
            chosen(&local, "lqr_cost", budget),
        );
        assert_eq!((e.len(), l.len()), (1, 1), "budget {budget}");
        assert_eq!(split(e[0]), split(l[0]), "budget {budget}");
    }
    // The predicted search: the same choices from at most 3 simulations per budget.
    d.create(
        "p.toml",
        edit(
            &edit(TWO_SENSORS, "name = \"split\"", "name = \"pred\""),
            "budgets = [3, 6]",
            "budgets = [3, 6]\nsearch = \"predicted\"",
        ),
    );
    d.isac(&["run", "p.toml", "--out", "o", "-q"]).ok();
    let rows = pca("o/pred.csv");
    assert!(rows.iter().all(|r| r["search"] == "predicted"));
    let simulated: Vec<Row> = rows.iter().filter(|r| r["mode"] == "online").cloned().collect();
    assert!(simulated.len() <= 6, "{} simulations", simulated.len());
    for budget in [3, 6] {
        let (e, p) = (
            chosen(&exhaustive, "lqr_cost", budget),
            chosen(&simulated, "lqr_cost", budget),
        );
        assert_eq!(split(e[0]), split(p[0]), "budget {budget}");
    }
    // Cut inside their rows, the searches are run again to the same rows.
    for name in ["local", "pred"] {
        let csv = format!("o/{name}.csv");
        let whole = d.rows(&csv);
        let text = d.read(&csv);
        let lines: Vec<&str> = text.lines().collect();
        d.create(&csv, lines[..lines.len() - 2].join("\n") + "\n");
        d.isac(&["run", &format!("{}.toml", &name[..1]), "--out", "o", "-q"])
            .ok();
        assert_eq!(d.rows(&csv), whole, "{name}");
    }
}

#[test]
fn the_autoencoders_predicted_search_simulates_few_splits_and_resumes_from_cached_linear_models() {
    // Two sensors, the autoencoder, budgets 2 and 4: exhaustive search
    // simulates every split; the predicted search predicts the local
    // search's splits with each model's best linear model and simulates at
    // most 3 per budget, the same rounds as exhaustive's (common random
    // numbers); a second run loads the models and their linear models from
    // the cache and gives the same rows; cut, the search resumes to them.
    let config = r#"
name = "ae_split"
seed = 6
[plant]
q_goal = 1.0
r_goal = 0.01
[[sensors]]
obs_dim = 6
noise = 1.0
[[sensors]]
obs_dim = 6
noise = 4.0
[simulation]
train_rounds = 20
test_rounds = 100
steps = 40
[autoencoder]
hidden = [16]
epochs = 3
[[sweep]]
methods = ["ae"]
budgets = [2, 4]
[[sweep]]
methods = ["ae"]
budgets = [2, 4]
search = "predicted"
"#;
    let d = Dir::new();
    d.create("a.toml", config);
    d.isac(&["run", "a.toml", "--out", "o", "--cache", "c", "-q"]).ok();
    let rows = d.csv("o/ae_split.csv");
    let of = |search: &str, mode: &str| -> Vec<Row> {
        rows.iter()
            .filter(|r| r["search"] == search && r["mode"] == mode)
            .cloned()
            .collect()
    };
    let (exhaustive, predictions, simulated) = (
        of("", "online"),
        of("predicted", "predicted"),
        of("predicted", "online"),
    );
    assert_eq!(exhaustive.len(), 14, "every split of 1 to 4 dims");
    assert!(!predictions.is_empty());
    assert!(predictions
        .iter()
        .all(|r| r["method"] == "ae" && num(r, "lqr_cost") > 0.0));
    assert!(simulated.len() <= 6, "{} simulations", simulated.len());
    let same = ["recon_mse", "state_mse", "lqr_cost", "selection_lqr_cost"];
    for r in &simulated {
        let e = exhaustive
            .iter()
            .find(|e| e["comp_dims"] == r["comp_dims"])
            .expect("exhaustive search simulates every split");
        for col in same {
            assert_eq!(r[col], e[col], "{} {col}", r["comp_dims"]);
        }
    }
    for budget in [2, 4] {
        let c = chosen(&simulated, "lqr_cost", budget);
        assert_eq!(c.len(), 1, "budget {budget}");
        let best = simulated
            .iter()
            .filter(|r| split(r).iter().sum::<usize>() <= budget)
            .map(|r| num(r, "selection_lqr_cost"))
            .fold(f64::INFINITY, f64::min);
        assert_eq!(num(c[0], "selection_lqr_cost"), best, "budget {budget}");
    }
    let whole = rows_without_time(&d.join("o/ae_split.csv"));
    d.isac(&["run", "a.toml", "--out", "again", "--cache", "c", "-q"]).ok();
    assert!(cache_statuses(&d.manifest("again/ae_split.json"))
        .iter()
        .all(|s| s == "loaded"));
    assert_eq!(rows_without_time(&d.join("again/ae_split.csv")), whole);
    let text = d.read("o/ae_split.csv");
    let lines: Vec<&str> = text.lines().collect();
    d.create("o/ae_split.csv", lines[..lines.len() - 2].join("\n") + "\n");
    d.isac(&["run", "a.toml", "--out", "o", "--cache", "c", "-q"]).ok();
    assert_eq!(rows_without_time(&d.join("o/ae_split.csv")), whole);
}
