//! Committed results regression: every committed results file is what its
//! committed config produces.

use crate::util::*;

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
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        root.isac(&args).ok();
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
