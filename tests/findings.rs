//! The paper's findings, and those beyond it, as they hold in the committed
//! results (docs/paper.md and the pages it links for the work beyond the
//! paper).

use crate::util::*;

/// The runs of the autoencoder trained with the link's quantiser (`[autoencoder] quantizer_training`).
const QUANTISER_TRAINED: [&str; 2] = ["bits_ae_noise", "bits_ae_straight"];

#[test]
fn committed_results_show_the_single_sensor_findings() {
    // Findings (1)-(4) of the paper as they hold in our committed data;
    // docs/paper.md says where they do not (our AE is not lossless at k = 4).
    let fig3 = committed("fig3");
    let fig4 = committed("fig4");
    let fig5 = committed("fig5");
    assert!(committed_ae("fig3").is_some(), "Fig. 3's AE rows are committed");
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
    // (2) Below N_x, L2 and L3 rise sharply: for PCA from k = 3 down; for
    // our AE only from k = 1 down (its k = 3 and k = 4 models are within a
    // few percent of each other, k = 3 the lower, and its k = 2 model keeps
    // the loop near them: docs/paper.md, finding 2).
    for method in ["pca", "ae"] {
        let state = |k: &str| at(&fig3, method, "online", "20", k, "state_mse");
        assert!(state("1") > 100.0 * state("4"), "{method}");
        for (lo, hi) in [("1", "2"), ("2", "3")] {
            assert!(state(lo) > state(hi), "{method}: k = {lo} vs {hi}");
        }
    }
    let ae = |k: &str| at(&fig3, "ae", "online", "20", k, "state_mse");
    assert!(
        ae("2") < 1.5 * ae("3"),
        "the AE's k = 2 model is within 50% of its k = 3 one"
    );
    assert!(ae("1") > 1e4 * ae("2"), "the AE's sharp rise is below k = 2");
    assert!(ae("3") < ae("4"), "AE k = 3 below k = 4");
    assert!((ae("3") / ae("4") - 1.0).abs() < 0.05, "AE k = 3 and 4 within 5%");
    assert!(
        at(&fig3, "pca", "online", "20", "3", "state_mse") > 100.0 * at(&fig3, "pca", "online", "20", "4", "state_mse")
    );
    // (3) The AE reconstructs at least as well as PCA (within 1% at large obs dims).
    for k in ["1", "2", "3", "4", "5", "6"] {
        for mode in ["online", "offline"] {
            assert!(at(&fig3, "ae", mode, "20", k, "recon_mse") <= at(&fig3, "pca", mode, "20", k, "recon_mse"));
        }
    }
    for (name, k) in [("fig4", "4"), ("fig5", "3")] {
        // The AE rows of a config still pending (AE_PENDING) are not there to test.
        let Some(rows) = committed_ae(name) else { continue };
        for obs in ["10", "15", "20", "25", "30", "35", "40", "45", "50"] {
            for mode in ["online", "offline"] {
                let (ae, pca) = (
                    at(&rows, "ae", mode, obs, k, "recon_mse"),
                    at(&rows, "pca", mode, obs, k, "recon_mse"),
                );
                assert!(ae <= 1.01 * pca, "comp {k} obs {obs} {mode}: AE {ae} vs PCA {pca}");
            }
        }
    }
    // (4) At comp dim 3, PCA-online degrades with the obs dim; AE-online stays near-stable.
    let pca = |o: &str| at(&fig5, "pca", "online", o, "3", "state_mse");
    assert!(pca("50") > 100.0 * pca("10"));
    if let Some(fig5) = committed_ae("fig5") {
        let ae = |o: &str| at(&fig5, "ae", "online", o, "3", "state_mse");
        for obs in ["15", "20", "25", "30", "35", "40", "45", "50"] {
            assert!(
                ae(obs) <= 1.5 * ae("10"),
                "AE-online at obs {obs}: {} vs {}",
                ae(obs),
                ae("10")
            );
        }
    }
}

#[test]
fn committed_results_show_the_two_sensor_findings() {
    // Findings (5) and (6) as they hold in our committed data: for PCA. Our
    // AE gives the low-noise sensor more than 4 dims and does not beat UC
    // (Sensor 1) at budget 6; docs/paper.md reports that.
    let fig7 = committed("fig7");
    let best = |method: &str, budget: &str| -> Vec<usize> {
        let mark = format!("lqr_cost@{budget}");
        let hits: Vec<_> = fig7
            .iter()
            .filter(|r| r["method"] == method && r["best"].split(';').any(|b| b == mark))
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
    let se_uc1 = point_std_err(&Dir::repo().manifest("results/table1.json"), 0, "lqr_cost");
    for method in ["pca", "ae"] {
        let winner = table
            .iter()
            .find(|r| r["method"] == method && r["best"].split(';').any(|b| b == "lqr_cost@6"))
            .unwrap();
        let b = num(winner, "lqr_cost");
        assert!(b < 0.9 * lqr("uc", "0;20"), "{method}: best {b} vs UC (Sensor 2)");
        assert!(b > lqr("uc", "20;20"), "{method}: best {b} vs UC(20) both");
        if method == "pca" {
            assert!(b < lqr("uc", "20;0") + 2.0 * se_uc1, "pca: best {b} vs UC (Sensor 1)");
        }
    }
}

#[test]
fn committed_results_show_the_task_aware_findings() {
    // docs/task-encoder.md and docs/distortion-aware-filter.md: the numbers
    // they quote, from results/.
    let threshold = |rows: &[Row], method: &str, obs: &str| {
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
    // under the figures' weights; under the stated ones every comp dim from
    // N_x = 4 on, and none below.
    for filter in ["nominal", "aware"] {
        let (Some(fig), Some(stated)) = (
            committed_ae(&format!("lossless_ae_fig_{filter}")),
            committed_ae(&format!("lossless_ae_stated_{filter}")),
        ) else {
            continue;
        };
        let uc = at(&fig, "uc", "online", "20", "20", "lqr_cost");
        assert!((1..=8).all(|k| at(&fig, "ae", "online", "20", &k.to_string(), "lqr_cost") > 1.01 * uc));
        let uc = at(&stated, "uc", "online", "20", "20", "lqr_cost");
        let within: Vec<usize> = (1..=8)
            .filter(|k| at(&stated, "ae", "online", "20", &k.to_string(), "lqr_cost") <= 1.01 * uc)
            .collect();
        assert_eq!(within, vec![4, 5, 6, 7, 8], "{filter}");
    }
    // Comp 3 (Fig. 5's setting): the task encoder beats PCA and the AE on L3
    // at every obs dim, with either filter; the aware filter rescues PCA.
    let (nominal, aware) = (committed("task"), committed("task_aware"));
    let with_ae = committed_ae("task").is_some() && committed_ae("task_aware").is_some();
    for obs in ["10", "15", "20", "25", "30", "35", "40", "45", "50"] {
        for rows in [&nominal, &aware] {
            let task = at(rows, "task", "online", obs, "3", "lqr_cost");
            if with_ae {
                assert!(task < at(rows, "ae", "online", obs, "3", "lqr_cost"), "obs {obs}");
            }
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
    if with_ae {
        assert!(at(&nominal, "ae", "online", "20", "3", "state_mse") < linear_best);
    }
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
                            && r["best"].split(';').any(|b| b == format!("lqr_cost@{budget}"))
                    })
                    .unwrap()["comp_dims"]
                    .clone()
            };
            assert_eq!(pick("online"), pick("predicted"), "{method} budget {budget}");
        }
    }
}

#[test]
fn ae_rows_are_committed_for_every_config_but_the_pending_ones() {
    // Every committed config that sweeps the AE has its AE rows, but for the
    // configs listed in AE_PENDING, which have none.
    let root = Dir::repo();
    let mut pending_seen = Vec::new();
    for path in committed_manifests() {
        let m = manifest(&path);
        let name = config_name(&m);
        // The config file, not the run's resolved config: a pending config
        // was run with `--methods uc,pca,task`.
        let text = std::fs::read_to_string(root.join(config_file(&m))).unwrap();
        let sweeps_ae = text.lines().any(|l| l.starts_with("methods") && l.contains("\"ae\""));
        let has_ae = committed(&name).iter().any(|r| r["method"] == "ae");
        if AE_PENDING.contains(&name.as_str()) {
            assert!(
                sweeps_ae && !has_ae,
                "{name} is listed as pending: it must sweep the AE and have no AE rows"
            );
            pending_seen.push(name);
        } else {
            assert_eq!(sweeps_ae, has_ae, "{name}: AE in its sweep and AE rows in its CSV");
        }
    }
    pending_seen.sort();
    let mut listed: Vec<String> = AE_PENDING.iter().map(|s| s.to_string()).collect();
    listed.sort();
    assert_eq!(pending_seen, listed, "every pending config has a committed manifest");
}

#[test]
fn every_committed_autoencoder_reaches_pcas_validation_mse() {
    // PCA's validation bar: on its own validation split, every trained model
    // reconstructs at least as well as PCA with the same k (fitted on the
    // same training part). A model that does not is a training failure:
    // the ones listed in BELOW_PCA_BAR are reported as such in
    // docs/autoencoder.md, and must really be below the bar (the list
    // cannot go stale).
    let page = doc("autoencoder.md");
    let mut models = 0;
    let mut failures_seen = Vec::new();
    for path in committed_manifests() {
        let m = manifest(&path);
        for fit in &m.fits {
            let Some(t) = &fit.training else { continue };
            if t.task_loss_uncompressed.is_some() {
                // A task-trained model's validation loss is its task loss,
                // not a reconstruction MSE: PCA's bar does not apply.
                continue;
            }
            models += 1;
            let id = (fit.key.obs_dims.clone(), fit.key.sensor, fit.key.comp_dim);
            let stem = path.file_stem().unwrap().to_string_lossy().into_owned();
            if let Some(known) = BELOW_PCA_BAR.iter().find(|k| {
                (k.configs.is_empty() || k.configs.contains(&stem.as_str()))
                    && (k.obs_dims.to_vec(), k.sensor, k.comp_dim) == id
            }) {
                assert!(
                    t.best_validation_mse > t.pca_validation_mse,
                    "{}: {known:?} is listed as below PCA's bar but reaches it: remove it from BELOW_PCA_BAR",
                    path.display()
                );
                assert!(page.contains(known.doc), "docs/autoencoder.md must say: {}", known.doc);
                failures_seen.push(id);
                continue;
            }
            assert!(
                t.best_validation_mse <= t.pca_validation_mse,
                "{}: AE sensor {} obs {:?} k {}: validation MSE {} above PCA's {}",
                path.display(),
                fit.key.sensor,
                fit.key.obs_dims,
                fit.key.comp_dim,
                t.best_validation_mse,
                t.pca_validation_mse
            );
        }
    }
    assert!(models >= 20, "only {models} trained models in the committed manifests");
    assert!(
        failures_seen.len() >= BELOW_PCA_BAR.len(),
        "every listed model is committed"
    );
}

#[test]
fn committed_autoencoder_reconstruction_does_not_rise_with_k() {
    // Offline L1 of the AE is non-increasing in k at every obs dim and
    // sensor of the committed single-sensor configs.
    for name in ["fig3", "fig4", "fig5"] {
        let rows = committed(name);
        let mut by_obs: std::collections::BTreeMap<usize, Vec<(usize, f64)>> = Default::default();
        for r in rows.iter().filter(|r| r["method"] == "ae" && r["mode"] == "offline") {
            let obs: usize = r["obs_dims"].parse().unwrap();
            by_obs
                .entry(obs)
                .or_default()
                .push((r["comp_dims"].parse().unwrap(), num(r, "recon_mse")));
        }
        for (obs, mut ks) in by_obs {
            ks.sort_by_key(|k| k.0);
            for w in ks.windows(2) {
                assert!(
                    w[1].1 <= w[0].1,
                    "{name} obs {obs}: L1 at k {} is {} above k {}'s {}",
                    w[1].0,
                    w[1].1,
                    w[0].0,
                    w[0].1
                );
            }
        }
    }
}

#[test]
fn the_local_and_predicted_searches_choose_what_exhaustive_search_chooses_with_fewer_evaluations() {
    // docs/allocation-search.md: on the paper's two-sensor case and on four
    // sensors, PCA online, the local and the predicted search's choice at
    // every budget is the exhaustive search's (all chosen on the selection
    // rounds), from a fraction of its evaluations; greedy's is not.
    for (exhaustive, local, greedy, budgets) in [
        ("fig7", "fig7_local", "fig7_greedy", 2..=8),
        ("alloc4", "alloc4_local", "alloc4_greedy", 2..=10),
        ("fig7", "fig7_predicted", "fig7_greedy", 2..=8),
        ("alloc4", "alloc4_predicted", "alloc4_greedy", 2..=10),
    ] {
        let pca = |name: &str| -> Vec<Row> {
            committed(name)
                .into_iter()
                .filter(|r| r["method"] == "pca" && r["mode"] == "online")
                .collect()
        };
        let (e, l, g) = (pca(exhaustive), pca(local), pca(greedy));
        let choice = |rows: &[Row], b: usize| -> String {
            let tag = format!("lqr_cost@{b}");
            let hits: Vec<&Row> = rows.iter().filter(|r| r["best"].split(';').any(|t| t == tag)).collect();
            assert_eq!(hits.len(), 1, "{tag}");
            hits[0]["comp_dims"].clone()
        };
        let mut greedy_differs = 0;
        for b in budgets {
            assert_eq!(choice(&l, b), choice(&e, b), "{local} at budget {b}");
            greedy_differs += usize::from(choice(&g, b) != choice(&e, b));
        }
        assert!(
            l.len() * 10 < e.len() * 7,
            "{local}: {} evaluations of {}",
            l.len(),
            e.len()
        );
        assert!(greedy_differs >= 3, "{greedy}: the docs say greedy misses");
    }
}

#[test]
fn the_autoencoders_local_search_chooses_what_exhaustive_search_chooses_on_four_sensors() {
    // docs/allocation-search.md, the autoencoder on four sensors: in
    // alloc4_ae_search, exhaustive search (69 splits) and local search (30)
    // choose the same split at budgets 2-4 on the selection rounds, the
    // page's, by L3 and (exhaustive) by L2 alike; the autoencoder's
    // (4, 0, 0, 0), PCA's choice, costs more, beyond ten standard errors.
    let rows = committed("alloc4_ae_search");
    let of = |search: &str| -> Vec<&Row> {
        rows.iter()
            .filter(|r| r["method"] == "ae" && r["mode"] == "online" && r["search"] == search)
            .collect()
    };
    let (exhaustive, local) = (of(""), of("local"));
    assert_eq!((exhaustive.len(), local.len()), (69, 30));
    let choice_by = |rows: &[&Row], metric: &str, b: usize| -> String {
        let tag = format!("{metric}@{b}");
        let hits: Vec<&&Row> = rows.iter().filter(|r| r["best"].split(';').any(|t| t == tag)).collect();
        assert_eq!(hits.len(), 1, "{tag}");
        hits[0]["comp_dims"].clone()
    };
    for (b, split) in [(2, "2;0;0;0"), (3, "2;1;0;0"), (4, "2;2;0;0")] {
        assert_eq!(choice_by(&exhaustive, "lqr_cost", b), split, "exhaustive at budget {b}");
        assert_eq!(choice_by(&local, "lqr_cost", b), split, "local at budget {b}");
        assert_eq!(choice_by(&exhaustive, "state_mse", b), split, "by L2 at budget {b}");
    }
    let row = |split: &str| exhaustive.iter().find(|r| r["comp_dims"] == split).unwrap();
    let (block, chosen) = (row("4;0;0;0"), row("2;2;0;0"));
    assert!(
        num(block, "lqr_cost") > num(chosen, "lqr_cost") + 10.0 * num(block, "lqr_cost_se"),
        "PCA's block split is worse for the AE"
    );
    // docs/allocation-search.md quotes the two L3s.
    assert_eq!(format!("{:.2}", num(block, "lqr_cost")), "41.67");
    assert_eq!(format!("{:.2}", num(chosen, "lqr_cost")), "36.57");
}

#[test]
fn the_autoencoders_predicted_search_comes_within_one_percent_of_exhaustive_search_with_few_simulations() {
    // docs/allocation-search.md, the autoencoder's searches up to budget
    // 10: in alloc4_ae_small, exhaustive search simulates 1000 splits, the
    // local search 188 and the predicted search 27 (with 188 predictions on
    // the models' linear models); the predicted and the local search choose
    // exhaustive search's split at every budget but 6, where their
    // (4, 2, 0, 0) is within 1% of its choice on both sets of rounds.
    let rows = committed("alloc4_ae_small");
    let of = |search: &str, mode: &str| -> Vec<&Row> {
        rows.iter()
            .filter(|r| r["method"] == "ae" && r["mode"] == mode && r["search"] == search)
            .collect()
    };
    let (exhaustive, local, predicted) = (of("", "online"), of("local", "online"), of("predicted", "online"));
    assert_eq!(
        (
            exhaustive.len(),
            local.len(),
            predicted.len(),
            of("predicted", "predicted").len()
        ),
        (1000, 188, 27, 188)
    );
    assert!(
        predicted.len() * 20 <= exhaustive.len(),
        "at most 5% of the simulations"
    );
    let choice = |rows: &[&Row], b: usize| -> Row {
        let tag = format!("lqr_cost@{b}");
        let hits: Vec<&&Row> = rows.iter().filter(|r| r["best"].split(';').any(|t| t == tag)).collect();
        assert_eq!(hits.len(), 1, "{tag}");
        (*hits[0]).clone()
    };
    for b in 2..=10 {
        let e = choice(&exhaustive, b);
        for (name, rows) in [("local", &local), ("predicted", &predicted)] {
            let c = choice(rows, b);
            if b == 6 {
                assert_eq!(
                    (e["comp_dims"].as_str(), c["comp_dims"].as_str()),
                    ("2;2;1;1", "4;2;0;0"),
                    "{name}"
                );
            } else {
                assert_eq!(c["comp_dims"], e["comp_dims"], "{name} at budget {b}");
            }
            for col in ["lqr_cost", "selection_lqr_cost"] {
                assert!(num(&c, col) <= 1.01 * num(&e, col), "{name} at budget {b}: {col}");
            }
        }
    }
}

#[test]
fn the_autoencoder_trained_with_the_quantiser_needs_fewer_bits() {
    // docs/quantised-links.md: the autoencoders trained with the link's
    // quantiser (bits_ae_noise, bits_ae_straight: k 3, 4 at 3, 4, 6 bits)
    // cost less than Fig. 3's models trained without it (bits.csv, the same
    // test rounds and dither) at every (k, bits), where those break down
    // (over 3x UC's L3: 3.1x to 3,100x) at 3
    // and 4 bits; noise-trained, k = 4 at 3 bits (12 bits per step) is within
    // 5% of the unquantised UC loop.
    let key = |r: &Row| (r["comp_dims"].clone(), r["bits"].clone());
    let online = |name: &str| -> Vec<Row> {
        committed(name)
            .into_iter()
            .filter(|r| r["method"] == "ae" && r["mode"] == "online")
            .collect()
    };
    let plain = online("bits");
    let uc = |r: &Row| num(r, "lqr_cost") - num(r, "lqr_cost_vs_uc");
    for name in QUANTISER_TRAINED {
        let rows = online(name);
        assert_eq!(rows.len(), 6, "{name}");
        for r in &rows {
            let p = plain
                .iter()
                .find(|p| key(p) == key(r))
                .expect("the same point in bits.csv");
            assert!(num(r, "lqr_cost") < num(p, "lqr_cost"), "{name} {:?}", key(r));
            if r["bits"] != "6" {
                assert!(num(p, "lqr_cost") > 3.0 * uc(p), "bits {:?}", key(p));
            }
        }
    }
    let noise = online("bits_ae_noise");
    let best = noise.iter().find(|r| key(r) == ("4".into(), "3".into())).unwrap();
    assert!(num(best, "lqr_cost_vs_uc") <= 0.05 * uc(best));
    assert_eq!(best["bits_per_step"], "12");
}

#[test]
fn fig4s_autoencoder_reconstructs_at_least_as_well_as_pca_but_controls_worse() {
    // docs/paper.md, finding 3: at k = 4, AE-online's recon MSE is at most PCA's at
    // every obs dim of Fig. 4 (to the printed 4 digits), while its state MSE
    // and LQR cost are above PCA's (= UC's) at every one.
    let fig4 = committed_ae("fig4").expect("Fig. 4's AE rows are committed");
    for obs in ["10", "15", "20", "25", "30", "35", "40", "45", "50"] {
        let ae = |col| at(&fig4, "ae", "online", obs, "4", col);
        let pca_at = |col| at(&fig4, "pca", "online", obs, "4", col);
        assert!(ae("recon_mse") <= pca_at("recon_mse") * (1.0 + 5e-5), "obs {obs}");
        for col in ["state_mse", "lqr_cost"] {
            assert!(
                ae(col) > pca_at(col),
                "obs {obs} {col}: AE {} vs PCA {}",
                ae(col),
                pca_at(col)
            );
        }
    }
}

#[test]
fn on_eight_sensors_every_search_of_the_predictor_path_chooses_alike() {
    // docs/allocation-search.md, eight sensors: the local search simulated
    // and on the predictor, and the predicted search, choose the same split
    // at every budget (results/logs/alloc8/exhaustive.log: the predicted
    // exhaustive optimum at 4, 8 and 12), the predicted search from at most
    // 3 simulations per budget.
    let local = committed("alloc8_local");
    let predicted = committed("alloc8_predicted");
    let choice = |rows: &[Row], mode: &str, b: usize| -> String {
        let tag = format!("lqr_cost@{b}");
        let hits: Vec<&Row> = rows
            .iter()
            .filter(|r| r["mode"] == mode && r["best"].split(';').any(|t| t == tag))
            .collect();
        assert_eq!(hits.len(), 1, "{mode} {tag}");
        hits[0]["comp_dims"].clone()
    };
    for b in [4, 8, 12, 16] {
        let on_predictor = choice(&local, "predicted", b);
        assert_eq!(choice(&local, "online", b), on_predictor, "budget {b}");
        assert_eq!(choice(&predicted, "online", b), on_predictor, "budget {b}");
    }
    let log = std::fs::read_to_string(Dir::repo().join("results/logs/alloc8/exhaustive.log")).unwrap();
    for (b, split) in [(4, "4,0,0,0,0,0,0,0"), (8, "4,0,0,0,4,0,0,0"), (12, "4,4,0,0,4,0,0,0")] {
        assert_eq!(choice(&local, "predicted", b).replace(';', ","), split);
        assert!(log
            .lines()
            .any(|l| l.starts_with(&format!("{b} | ")) && l.contains(&format!("({split}), "))));
    }
    assert!(predicted.iter().filter(|r| r["mode"] == "online").count() <= 3 * 4);
}

#[test]
fn the_task_encoders_local_and_predicted_searches_choose_what_exhaustive_search_chooses() {
    // docs/allocation-search.md, task-aware encoder: in each of
    // fig7_task_search and alloc4_task_search (every search in one file,
    // told apart by `search`), the local and the predicted search's choice
    // is exhaustive search's at every budget; greedy's (two sensors) is not;
    // the predicted search simulates under 5% of exhaustive's splits with
    // four sensors.
    for (name, budgets, simulated) in [
        ("fig7_task_search", 2..=8, (44, 32, 15)),
        ("alloc4_task_search", 2..=10, (1000, 214, 27)),
    ] {
        let rows = committed(name);
        let of = |search: &str| -> Vec<&Row> {
            rows.iter()
                .filter(|r| r["method"] == "task" && r["mode"] == "online" && r["search"] == search)
                .collect()
        };
        let choice = |rows: &[&Row], b: usize| -> String {
            let tag = format!("lqr_cost@{b}");
            let hits: Vec<&&Row> = rows.iter().filter(|r| r["best"].split(';').any(|t| t == tag)).collect();
            assert_eq!(hits.len(), 1, "{name} {tag}");
            hits[0]["comp_dims"].clone()
        };
        let (e, l, p, g) = (of(""), of("local"), of("predicted"), of("greedy"));
        assert_eq!((e.len(), l.len(), p.len()), simulated, "{name}: simulated splits");
        let mut greedy_differs = 0;
        for b in budgets {
            assert_eq!(choice(&l, b), choice(&e, b), "{name}: local at budget {b}");
            assert_eq!(choice(&p, b), choice(&e, b), "{name}: predicted at budget {b}");
            if !g.is_empty() {
                greedy_differs += usize::from(choice(&g, b) != choice(&e, b));
            }
        }
        if name == "fig7_task_search" {
            assert_eq!(greedy_differs, 7, "greedy misses at every budget");
        } else {
            assert!(p.len() * 20 < e.len(), "{name}: under 5% of exhaustive's simulations");
        }
    }
}
