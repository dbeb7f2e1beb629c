//! The autoencoder's model-to-model spread and its reconstruction-control
//! trade-off over training, as docs/autoencoder.md tabulates them from the
//! committed rows.

use crate::util::*;

/// The model-to-model spread runs (docs/autoencoder.md): Fig. 3's
/// autoencoder at k 3, 4, 5 with model seeds 0 (Fig. 3's own models), 2 and 3.
const SPREAD: [(&str, &str); 3] = [("ae_spread", "0"), ("ae_spread_seed2", "2"), ("ae_spread_seed3", "3")];

/// docs/autoencoder.md's spread table from the committed rows: per mode and k, each
/// seed's L1 and its L2 and L3 paired to UC, the range over seeds, and the
/// largest paired standard error of a row (what the range is judged against).
fn spread_table() -> String {
    let runs: Vec<Vec<Row>> = SPREAD.iter().map(|(name, _)| committed(name)).collect();
    let seeds: Vec<&str> = SPREAD.iter().map(|s| s.1).collect();
    let mut text = format!(
        "| mode | k | L1, seeds {s} | L2 − UC, seeds {s} | L3 − UC, seeds {s} | range of L2 − UC / L3 − UC | largest paired SE |\n|---|---|---|---|---|---|---|\n",
        s = seeds.join(", ")
    );
    for mode in ["online", "offline"] {
        for k in ["3", "4", "5"] {
            let of = |rows: &Vec<Row>| -> Row {
                rows.iter()
                    .find(|r| r["mode"] == mode && r["comp_dims"] == k && r["obs_dims"] == "20")
                    .unwrap_or_else(|| panic!("no {mode} k {k} row"))
                    .clone()
            };
            let rows: Vec<Row> = runs.iter().map(of).collect();
            let col = |c: &str, digits: usize, sign: bool| -> (String, f64) {
                let v: Vec<f64> = rows.iter().map(|r| num(r, c)).collect();
                let shown: Vec<String> = v
                    .iter()
                    .map(|x| {
                        if sign {
                            format!("{x:+.digits$}")
                        } else {
                            format!("{x:.digits$}")
                        }
                    })
                    .collect();
                let range = v.iter().cloned().fold(f64::MIN, f64::max) - v.iter().cloned().fold(f64::MAX, f64::min);
                (shown.join(" / "), range)
            };
            let (l1, _) = col("recon_mse", 4, false);
            let (l2, r2) = col("state_mse_vs_uc", 4, true);
            let online = mode == "online";
            let (l3, r3) = if online {
                col("lqr_cost_vs_uc", 3, true)
            } else {
                ("-".into(), 0.0)
            };
            let se_col = if online {
                "lqr_cost_vs_uc_se"
            } else {
                "state_mse_vs_uc_se"
            };
            let se = rows.iter().map(|r| num(r, se_col)).fold(0.0, f64::max);
            let ranges = if online {
                format!("{r2:.4} / {r3:.3}")
            } else {
                format!("{r2:.4} / -")
            };
            let se = if online {
                format!("{se:.3} (L3)")
            } else {
                format!("{se:.4} (L2)")
            };
            text.push_str(&format!("| {mode} | {k} | {l1} | {l2} | {l3} | {ranges} | {se} |\n"));
        }
    }
    text
}

#[test]
fn the_seed_0_spread_rows_are_fig3s_rows() {
    // docs/reproducibility.md: configs/studies/ae_spread.toml at seed 0
    // (Fig. 3's k = 3, 4, 5 models, from the cache or trained again from an
    // empty one) gives Fig. 3's rows, field for field.
    let (fig3, again) = (committed("fig3"), committed("ae_spread"));
    assert_eq!(again.len(), 6);
    for r in &again {
        let f = fig3
            .iter()
            .find(|f| {
                ["method", "mode", "obs_dims", "comp_dims"]
                    .iter()
                    .all(|c| f[*c] == r[*c])
            })
            .unwrap_or_else(|| panic!("no fig3 row for {r:?}"));
        for (k, v) in r {
            if !matches!(k.as_str(), "experiment" | "seconds" | "point_id" | "check" | "best") {
                assert_eq!(&f[k], v, "{k} of {} k {}", r["mode"], r["comp_dims"]);
            }
        }
    }
}

#[test]
fn the_model_to_model_spread_table_is_the_committed_rows() {
    let page = doc("autoencoder.md");
    let table = spread_table();
    assert!(
        page.contains(&table),
        "docs/autoencoder.md lacks the spread table:\n{table}"
    );
}

/// The reconstruction-control trade-off over training (docs/autoencoder.md):
/// the epoch rows of one training per model, by standardisation.
const EPOCH_RUNS: [(&str, &str); 2] = [
    ("ae_training", "global"),
    ("ae_training_per_component", "per-component"),
];

/// The epochs the configs keep snapshots at.
const SNAPSHOT_EPOCHS: [&str; 9] = ["1", "2", "3", "4", "6", "8", "12", "16", "24"];

/// The committed epoch rows of `name` (`results/<name>_epochs.csv`).
fn epoch_rows(name: &str) -> Vec<Row> {
    Dir::repo().csv(&format!("results/{name}_epochs.csv"))
}

/// docs/autoencoder.md's epoch table from the committed rows: per model, its
/// validation MSE, offline L1, and online L2 and L3 paired to UC at every
/// snapshot epoch (the best of each marked in bold).
fn epoch_table() -> String {
    let mut text = format!(
        "| model | level | {} |\n|---|---|{}\n",
        SNAPSHOT_EPOCHS.join(" | "),
        "---|".repeat(SNAPSHOT_EPOCHS.len())
    );
    for (name, standardise) in EPOCH_RUNS {
        let rows = epoch_rows(name);
        let mut ks: Vec<String> = rows.iter().map(|r| r["comp_dims"].clone()).collect();
        ks.sort();
        ks.dedup();
        for k in &ks {
            let at = |mode: &str, epoch: &str| -> &Row {
                rows.iter()
                    .find(|r| &r["comp_dims"] == k && r["mode"] == mode && r["epoch"] == epoch)
                    .unwrap_or_else(|| panic!("{name}: no {mode} k {k} epoch {epoch} row"))
            };
            for (level, mode, col, digits, sign) in [
                ("validation MSE", "offline", "validation_mse", 4, false),
                ("L1 offline", "offline", "recon_mse", 4, false),
                ("L2 − UC online", "online", "state_mse_vs_uc", 4, true),
                ("L3 − UC online", "online", "lqr_cost_vs_uc", 3, true),
            ] {
                let v: Vec<f64> = SNAPSHOT_EPOCHS.iter().map(|e| num(at(mode, e), col)).collect();
                let best = v.iter().cloned().fold(f64::MAX, f64::min);
                let cells: Vec<String> = v
                    .iter()
                    .map(|x| {
                        let s = if sign {
                            format!("{x:+.digits$}")
                        } else {
                            format!("{x:.digits$}")
                        };
                        if *x == best {
                            format!("**{s}**")
                        } else {
                            s
                        }
                    })
                    .collect();
                text.push_str(&format!(
                    "| {standardise}, k = {k} | {level} | {} |\n",
                    cells.join(" | ")
                ));
            }
        }
    }
    text
}

#[test]
fn the_epoch_table_is_the_committed_rows() {
    let page = doc("autoencoder.md");
    let table = epoch_table();
    assert!(
        page.contains(&table),
        "docs/autoencoder.md lacks the epoch table:\n{table}"
    );
    // Where a model's kept epoch (its best validation epoch) is a snapshot,
    // that snapshot's row is the point's row in the sweep's results, number
    // for number; where it is not, no row is marked kept.
    for (name, _) in EPOCH_RUNS {
        let (sweep, epochs) = (committed(name), epoch_rows(name));
        let manifest: serde_json::Value =
            serde_json::from_str(&Dir::repo().read(&format!("results/{name}_epochs.json"))).unwrap();
        assert_eq!(epochs.len(), sweep.len() * SNAPSHOT_EPOCHS.len(), "{name}");
        for row in &sweep {
            let model = manifest["models"]
                .as_array()
                .unwrap()
                .iter()
                .find(|m| m["comp_dim"].as_u64().map(|k| k.to_string()).as_ref() == Some(&row["comp_dims"]))
                .unwrap();
            let best = model["training"]["best_epoch"].as_u64().unwrap().to_string();
            let kept: Vec<&Row> = epochs
                .iter()
                .filter(|r| r["mode"] == row["mode"] && r["comp_dims"] == row["comp_dims"] && r["kept"] == "true")
                .collect();
            if !SNAPSHOT_EPOCHS.contains(&best.as_str()) {
                assert!(kept.is_empty(), "{name}: kept epoch {best} is no snapshot: {row:?}");
                continue;
            }
            assert_eq!(kept.len(), 1, "{name}: {row:?}");
            assert_eq!(kept[0]["epoch"], best);
            let what = format!("{name} {} k {}", row["mode"], row["comp_dims"]);
            assert_same_levels(kept[0], row, &what);
        }
    }
}
