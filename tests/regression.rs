//! Committed results regression: every committed results file is what its
//! committed config produces.

use crate::util::*;

/// Configs too slow to rerun whole in the suite (the task design per split
/// dominates: alloc4_task_search's 1000 exhaustive splits take 10 minutes),
/// rerun on fewer budgets instead: every row of the reduced run must be a
/// committed row, field for field (a point's row does not depend on which
/// other points run), but for the `best` marks that the other budgets set.
const REDUCED: &[(&str, &[&str])] = &[(
    "alloc4_task_search",
    &[
        "sweep.0.budgets=[2, 3]",
        "sweep.1.budgets=[2, 3]",
        "sweep.2.budgets=[2, 3]",
    ],
)];

/// Every row of `fresh` is the committed row of its `point_id`, `best`,
/// `check` and `seconds` aside.
fn same_rows_where_both_have_them(committed: &[Row], fresh: &[Row], name: &str) {
    assert!(fresh.len() >= 10, "{name}: {} rows rerun", fresh.len());
    for f in fresh {
        let c = committed
            .iter()
            .find(|c| c["point_id"] == f["point_id"])
            .unwrap_or_else(|| panic!("{name}: rerun row {} is not committed", f["point_id"]));
        for (k, v) in f {
            if !matches!(k.as_str(), "best" | "check" | "seconds") {
                assert_eq!(&c[k], v, "{name} {}: {k}", f["point_id"]);
            }
        }
    }
}

#[test]
fn committed_results_are_what_the_committed_configs_produce() {
    // Every committed results/<name>.json names the config and overrides
    // its CSV came from. Each UC, PCA and task row is rerun from them at full
    // scale (`--methods uc,pca,task`: AE rows need paper-scale training, and a point's
    // row does not depend on which other points run) and must match
    // exactly, timing column aside: the simulation is deterministic.
    let root = Dir::repo();
    let out = Dir::new();
    let manifests = committed_manifests();
    assert!(manifests.len() >= 3, "{manifests:?}");
    for path in manifests {
        let m = manifest(&path);
        let name = config_name(&m);
        let mut args: Vec<String> = vec![
            "run".into(),
            config_file(&m),
            "--out".into(),
            out.path().to_str().unwrap().into(),
            "--methods".into(),
            "uc,pca,task".into(),
            "-q".into(),
        ];
        for ov in overrides(&m) {
            if !ov.starts_with("--methods") {
                args.extend(["--set".to_string(), ov]);
            }
        }
        let reduced = REDUCED.iter().find(|(n, _)| *n == name);
        for ov in reduced.map_or(&[][..], |(_, o)| o) {
            args.extend(["--set".to_string(), ov.to_string()]);
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        root.isac(&args).ok();
        if reduced.is_some() {
            same_rows_where_both_have_them(
                &root.csv(&format!("results/{name}.csv")),
                &out.csv(&format!("{name}.csv")),
                &name,
            );
            continue;
        }
        let is_cheap = |row: &String| {
            let method = row.split(',').nth(1).unwrap();
            method == "method" || method == "uc" || method == "pca" || method == "task"
        };
        let committed: Vec<String> = root
            .rows(&format!("results/{name}.csv"))
            .into_iter()
            .filter(is_cheap)
            .collect();
        let fresh = out.rows(&format!("{name}.csv"));
        assert!(fresh.iter().all(is_cheap));
        assert_eq!(committed.len(), fresh.len(), "{name}: row count");
        for (a, b) in committed.iter().zip(&fresh) {
            assert_eq!(a, b, "{name}: committed row differs from a rerun");
        }
    }
}
