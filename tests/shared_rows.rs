//! Configs of one invocation that differ only in their names and sweeps
//! compute the points they share once: a later config takes the earlier
//! one's rows, which are the rows it would have computed itself.

use crate::util::*;

#[test]
fn a_later_config_takes_the_rows_an_earlier_one_computed_and_they_are_its_own() {
    let d = Dir::new();
    d.create("split.toml", TWO_SENSORS);
    // The same config under another name, with a sweep of its own: budget 3
    // only, whose splits are among split's (budgets 3 and 6).
    let table = edit(TWO_SENSORS, "name = \"split\"", "name = \"table\"");
    let table = edit(&table, "budgets = [3, 6]", "budgets = [3]");
    d.create("table.toml", &table);
    let out = d
        .isac(&["run", "split.toml", "table.toml", "--out", "both", "--no-cache"])
        .ok();
    assert!(out.stderr.contains("shared with an earlier config"), "{out}");
    d.isac(&["run", "table.toml", "--out", "alone", "--no-cache", "-q"])
        .ok();

    // Every row is the one table computes on its own (best marks included),
    // and so are the budget choices with their paired differences.
    let (both, alone) = same_as_alone(&d, "table");
    assert!(!alone.budget_choices.is_empty());

    // Every row of table was split's; each keeps the seconds its evaluation took there.
    let rows = d.csv("both/table.csv");
    assert_eq!(both.shared_rows, rows.len(), "{out}");
    assert_eq!((alone.shared_rows, d.manifest("both/split.json").shared_rows), (0, 0));
    let split = d.csv("both/split.csv");
    for r in &rows {
        let earlier = split
            .iter()
            .find(|s| s["point_id"] == r["point_id"])
            .expect("split has the row");
        assert_eq!(r["seconds"], earlier["seconds"], "{}", r["point_id"]);
    }

    // A config of another fingerprint (another seed) shares none.
    d.create("other.toml", edit(&table, "seed = 4", "seed = 5"));
    d.isac(&["run", "split.toml", "other.toml", "--out", "apart", "--no-cache", "-q"])
        .ok();
    assert_eq!(d.manifest("apart/table.json").shared_rows, 0);
}

#[test]
fn a_config_that_needs_selection_rounds_takes_the_test_rounds_an_earlier_one_evaluated_without_them() {
    let d = Dir::new();
    d.create("split.toml", TWO_SENSORS);
    // The same config under another name whose PCA points are allocations:
    // evaluated on the test rounds only. Three of them are splits that
    // split's budgets choose among, on the selection rounds too.
    let first = edit(TWO_SENSORS, "name = \"split\"", "name = \"first\"");
    let first = edit(&first, "budgets = [3, 6]", "allocations = [[1, 2], [2, 1], [3, 3]]");
    d.create("first.toml", &first);
    let out = d
        .isac(&["run", "first.toml", "split.toml", "--out", "both", "--no-cache"])
        .ok();
    assert!(
        out.stderr.contains("test rounds shared with an earlier config"),
        "{out}"
    );
    d.isac(&["run", "split.toml", "--out", "alone", "--no-cache", "-q"])
        .ok();

    // Every row, selection means and best marks included, and every budget
    // choice is the one split computes on its own.
    let (both, _) = same_as_alone(&d, "split");

    // The three UC rows are first's whole; the three PCA splits take their
    // test rounds from first and add the selection rounds' seconds.
    assert_eq!(both.shared_rows, 6, "{out}");
    let (rows, earlier) = (d.csv("both/split.csv"), d.csv("both/first.csv"));
    let seconds = |r: &Row| r["seconds"].parse::<f64>().unwrap();
    let mut partly = 0;
    for r in &rows {
        let Some(e) = earlier.iter().find(|e| e["point_id"] == r["point_id"]) else {
            assert_eq!(r["method"], "pca", "{}", r["point_id"]);
            continue;
        };
        if r["method"] == "uc" {
            assert_eq!(r["seconds"], e["seconds"], "{}", r["point_id"]);
        } else {
            assert!(!r["selection_lqr_cost"].is_empty() && e["selection_lqr_cost"].is_empty());
            assert!(
                seconds(r) > seconds(e),
                "{} took {} here, {} in first",
                r["point_id"],
                r["seconds"],
                e["seconds"]
            );
            partly += 1;
        }
    }
    assert_eq!(partly, 3);
}

/// The manifests of `name` in `both/` (run after another config) and in
/// `alone/`, after asserting that their rows (but the seconds) and their
/// budget choices, paired differences and all, are the same.
fn same_as_alone(d: &Dir, name: &str) -> (Manifest, Manifest) {
    assert_eq!(
        rows_without_time(&d.join(format!("both/{name}.csv"))),
        rows_without_time(&d.join(format!("alone/{name}.csv")))
    );
    let (both, alone) = (
        d.manifest(&format!("both/{name}.json")),
        d.manifest(&format!("alone/{name}.json")),
    );
    let choices = |m: &Manifest| serde_json::to_value(&m.budget_choices).unwrap();
    assert_eq!(choices(&both), choices(&alone));
    (both, alone)
}
