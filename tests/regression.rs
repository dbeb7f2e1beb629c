//! Committed results regression: every committed results file is what its
//! committed config produces.

use crate::util::*;

/// Configs too slow to rerun whole in the suite, rerun on fewer budgets
/// instead: every row of the reduced run must be a committed row, field for
/// field (a point's row does not depend on which other points run), but for
/// the `best` marks that the other budgets set. alloc4_task_search: the task
/// design per split dominates (its 1000 exhaustive splits take 10 minutes);
/// bits_alloc: its 1506 choices of (k, bits) per sensor within 32 bits take
/// about 10 minutes on 2 cores, the 101 within 8 bits (every bits value, k
/// up to 8) half a minute.
const REDUCED: &[(&str, &[&str])] = &[
    (
        "alloc4_task_search",
        &[
            "sweep.0.budgets=[2, 3]",
            "sweep.1.budgets=[2, 3]",
            "sweep.2.budgets=[2, 3]",
        ],
    ),
    ("bits_alloc", &["sweep.0.bit_budgets=[8]"]),
    ("bits_alloc_coded", &["sweep.0.bit_budgets=[8]"]),
];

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
fn every_committed_manifest_names_a_config_of_the_repository() {
    // A clean clone reruns each committed manifest from its config_file, so
    // that path must be a committed config, relative to the repository.
    let root = Dir::repo();
    for path in committed_manifests() {
        let m = manifest(&path);
        let file = config_file(&m);
        assert!(
            file.starts_with("configs/") && file.ends_with(".toml"),
            "{}: config_file {file} is not a path under configs/",
            path.display()
        );
        assert!(
            root.join(&file).is_file(),
            "{}: {file} is not in the repository",
            path.display()
        );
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

#[test]
fn fig3s_committed_model_at_k4_starts_training_to_the_bit_as_it_was_trained() {
    // The committed AE rows come from models trained to the same bits on
    // every x86-64 CPU (docs/reproducibility.md). Fig. 3's obs-20, k = 4
    // model, retrained here for the first epoch of its schedule only, must
    // give the training loss, validation loss and PCA bar its manifest
    // records, exactly: a change of data, seed, schedule, kernel or
    // blocking shows at the first epoch.
    use isac::base::point::Method;
    use isac::compress::autoencoder::{Autoencoder, TrainFor};
    use isac::config;
    use isac::experiment::fit::{self, FitKey};
    use isac::system::System;
    let root = Dir::repo();
    let m = manifest(&root.join("results/fig3.json"));
    let committed = m
        .fits
        .iter()
        .find(|f| f.key.method == Method::Ae && f.key.comp_dim == 4 && f.key.obs_dims == [20])
        .and_then(|f| f.training.clone())
        .expect("results/fig3.json records the training of its obs-20, k = 4 model");
    assert!(
        !committed.history.is_empty(),
        "results/fig3.json's k = 4 model has no epoch history (trained before it was recorded)"
    );
    let exp = config::load(&root.join(config_file(&m)), &overrides(&m)).unwrap();
    let system = System::build(&exp).unwrap();
    let rows = system.record_training(&exp, &[20]).unwrap().remove(0);
    let settings = &exp.raw.autoencoder;
    let key = FitKey::new(&[20], 0, Method::Ae, 4, &[], settings.quantizer_training);
    let target = TrainFor {
        stop_after: Some(1),
        ..Default::default()
    };
    let (_, fresh) = Autoencoder::train_for(&rows, 4, settings, fit::model_seed(&exp, &key), target, &|_| {}).unwrap();
    assert_eq!(fresh.epochs_run, 1, "{fresh:?}");
    assert_eq!(fresh.history[..], committed.history[..1], "the first epoch");
    assert_eq!(fresh.pca_validation_mse, committed.pca_validation_mse, "PCA's bar");
}

/// The folders of the paper reproduced whole from an empty model cache
/// (`isac reproduce --paper --fresh`, each with its log and results):
/// `results/logs/runs/paper-*`.
fn paper_reruns() -> Vec<String> {
    let mut dirs: Vec<String> = std::fs::read_dir(Dir::repo().join("results/logs/runs"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("paper-"))
        .map(|n| format!("results/logs/runs/{n}"))
        .collect();
    dirs.sort();
    dirs
}

#[test]
fn the_paper_reproduced_from_an_empty_cache_has_the_committed_rows_and_models() {
    // Every row of the paper's six results files, field for field but the
    // seconds, and every recorded training history to the bit: the models
    // trained on those CPUs are the committed ones.
    let reruns = paper_reruns();
    assert!(!reruns.is_empty(), "no paper rerun committed");
    for rerun in &reruns {
        same_rows_and_models_as_committed(rerun);
    }
}

fn same_rows_and_models_as_committed(rerun_dir: &str) {
    let root = Dir::repo();
    let log = root.read(&format!("{rerun_dir}/reproduce.log"));
    assert!(log.contains("--paper --fresh"), "{log}");
    for name in ["fig3", "fig4", "fig5", "fig6", "fig7", "table1"] {
        let committed = root.csv(&format!("results/{name}.csv"));
        let rerun = root.csv(&format!("{rerun_dir}/{name}.csv"));
        assert_eq!(committed.len(), rerun.len(), "{rerun_dir} {name}: row count");
        for c in &committed {
            let r = rerun
                .iter()
                .find(|r| r["point_id"] == c["point_id"])
                .unwrap_or_else(|| panic!("{name}: row {} not rerun", c["point_id"]));
            for (k, v) in c {
                if k != "seconds" {
                    assert_eq!(&r[k], v, "{name} {}: {k}", c["point_id"]);
                }
            }
        }
        let (m, fresh) = (
            manifest(&root.join(format!("results/{name}.json"))),
            manifest(&root.join(format!("{rerun_dir}/{name}.json"))),
        );
        let mut compared = 0;
        for f in &m.fits {
            let Some(t) = f.training.as_ref().filter(|t| !t.history.is_empty()) else {
                continue;
            };
            let g = fresh.fits.iter().find(|g| g.key == f.key).expect("the same fits");
            let u = g.training.as_ref().expect("every model trained");
            assert_eq!(u.history, t.history, "{name} {:?}: training history", f.key);
            compared += 1;
        }
        assert!(compared > 0, "{name}: no training history compared");
    }
}
