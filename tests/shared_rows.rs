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
    assert_eq!(
        rows_without_time(&d.join("both/table.csv")),
        rows_without_time(&d.join("alone/table.csv"))
    );
    let (both, alone) = (d.manifest("both/table.json"), d.manifest("alone/table.json"));
    let choices = |m: &Manifest| serde_json::to_value(&m.budget_choices).unwrap();
    assert!(!alone.budget_choices.is_empty());
    assert_eq!(choices(&both), choices(&alone));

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
