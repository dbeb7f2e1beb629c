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

/// The online row of `rows` with `method`, `comp_dims` and channel column
/// `key` equal to `value` (`""`: an ideal link).
fn channel_row<'r>(rows: &'r [Row], method: &str, comp: &str, key: &str, value: &str) -> &'r Row {
    rows.iter()
        .find(|r| r["method"] == method && r["mode"] == "online" && r["comp_dims"] == comp && r[key] == value)
        .unwrap_or_else(|| panic!("no online {method} k = {comp} at {key} = `{value}`"))
}

fn num(r: &Row, col: &str) -> f64 {
    r[col].parse().unwrap_or_else(|_| panic!("{col} = `{}`", r[col]))
}

#[test]
fn loss_keeps_the_ranking_of_compressors_and_bursts_cost_more_than_independent_losses() {
    // docs/lossy-links.md, "What the committed results measure".
    let lossy = committed("lossy");
    let bursty = committed("lossy_bursty");
    let l3 = |m: &str, k: &str, loss: &str| num(channel_row(&lossy, m, k, "loss", loss), "lqr_cost");
    for loss in ["", "0.1", "0.2", "0.3", "0.4", "0.5"] {
        // The task-aware encoder beats the autoencoder at every k and loss;
        // at k = N_x = 4 it and PCA are the uncompressed loop.
        for k in ["2", "3", "4"] {
            assert!(l3("task", k, loss) < l3("ae", k, loss), "k = {k}, loss `{loss}`");
        }
        for m in ["task", "pca"] {
            assert!(
                (l3(m, "4", loss) / l3("uc", "20", loss) - 1.0).abs() < 1e-3,
                "{m} k = 4, loss `{loss}`"
            );
        }
        // The linear schemes' costs grow with the loss.
        if !loss.is_empty() {
            assert!(l3("uc", "20", loss) > l3("uc", "20", ""), "loss `{loss}`");
        }
    }
    // The autoencoder at k = 2 loses its stability from loss 0.2 on: its
    // mean is a few rounds' blow-up, its median stays near the others'.
    for loss in ["0.2", "0.3", "0.4", "0.5"] {
        let r = channel_row(&lossy, "ae", "2", "loss", loss);
        assert!(num(r, "lqr_cost") > 3.0 * num(r, "lqr_cost_median"), "loss {loss}");
    }
    // At a mean loss of 0.2, bursts cost the uncompressed loop several
    // times what independent losses do.
    let ideal = l3("uc", "20", "");
    let burst = num(channel_row(&bursty, "uc", "20", "delay", "0"), "lqr_cost");
    assert!(
        burst - ideal > 3.0 * (l3("uc", "20", "0.2") - ideal),
        "{burst} against {ideal}"
    );
}

#[test]
fn a_late_packet_costs_more_each_step_and_an_unreliable_good_sensor_moves_the_task_split() {
    let delay = committed("lossy_delay");
    let l3 = |d: &str| num(channel_row(&delay, "uc", "20", "delay", d), "lqr_cost");
    // Each step of delay costs more than the one before, one step more
    // than a loss of 0.4.
    let steps = [l3(""), l3("1"), l3("2"), l3("3")];
    for w in steps.windows(3) {
        assert!(w[2] - w[1] > w[1] - w[0] && w[1] > w[0], "{steps:?}");
    }
    let lossy = committed("lossy");
    assert!(l3("1") > num(channel_row(&lossy, "uc", "20", "loss", "0.4"), "lqr_cost"));
    // Two sensors, budget 6: the task encoder's best split by L3 moves a
    // dimension to the noisy, reliable sensor as the good one's link loses
    // more; PCA's does not move.
    let best = |name: &str, m: &str| -> String {
        committed(name)
            .iter()
            .find(|r| r["method"] == m && r["best"].contains("lqr_cost@6"))
            .map(|r| r["comp_dims"].clone())
            .unwrap_or_else(|| panic!("{name}: no best {m} split"))
    };
    assert_eq!(
        ["lossy_split_0", "lossy_split_30", "lossy_split_60"].map(|n| best(n, "task")),
        ["4;2", "4;2", "3;3"]
    );
    assert_eq!(
        ["lossy_split_0", "lossy_split_30", "lossy_split_60"].map(|n| best(n, "pca")),
        ["4;2", "4;2", "4;2"]
    );
}

#[test]
fn event_triggered_sending_wins_below_the_rate_periodic_sending_needs_to_hold_the_loop() {
    // docs/lossy-links.md, "Event-triggered against periodic sending".
    let rows = committed("lossy_trigger");
    let l3 = |m: &str, k: &str, d: &str| num(channel_row(&rows, m, k, "threshold", d), "lqr_cost");
    let tx = |m: &str, k: &str, d: &str| num(channel_row(&rows, m, k, "threshold", d), "tx_rate");
    // The task encoder at k = 3, triggered at 1: under one dim per step,
    // within a fifth of the uncompressed loop (= task at k = 4), far below
    // one dim sent every step.
    assert!(3.0 * tx("task", "3", "1") < 1.0);
    assert!(l3("task", "3", "1") < 1.2 * l3("task", "4", ""));
    assert!(l3("task", "3", "1") * 10.0 < l3("task", "1", "").min(l3("pca", "1", "")));
    // Two dims every step beat every triggered scheme sending three or fewer.
    let periodic = l3("task", "2", "");
    for r in rows.iter().filter(|r| !r["threshold"].is_empty()) {
        let dims = num(r, "comp_dims") * num(r, "tx_rate");
        if dims <= 3.0 {
            assert!(
                num(r, "lqr_cost") > periodic,
                "{} k = {} at {}",
                r["method"],
                r["comp_dims"],
                r["threshold"]
            );
        }
    }
    // The autoencoder's innovations cross the threshold more often.
    assert!(tx("ae", "4", "1") > 1.5 * tx("task", "4", "1"));
}

#[test]
fn a_second_sensor_is_worth_more_behind_lossy_links() {
    // docs/lossy-links.md, "Two sensors behind lossy links".
    let rows = committed("lossy_two");
    let l3 = |m: &str, k: &str, loss: &str, delay: &str| {
        num(
            rows.iter()
                .find(|r| r["method"] == m && r["comp_dims"] == k && r["loss"] == loss && r["delay"] == delay)
                .unwrap_or_else(|| panic!("no {m} {k} at loss `{loss}` delay `{delay}`")),
            "lqr_cost",
        )
    };
    let gain = |loss: &str, delay: &str| l3("uc", "20;0", loss, delay) - l3("uc", "20;20", loss, delay);
    assert!(
        gain("0.5", "0") > 3.0 * gain("", ""),
        "{} against {}",
        gain("0.5", "0"),
        gain("", "")
    );
    assert!(gain("0", "3") < 2.0 * gain("", ""), "delay 3: {}", gain("0", "3"));
    for (loss, delay) in [
        ("", ""),
        ("0.1", "0"),
        ("0.2", "0"),
        ("0.3", "0"),
        ("0.4", "0"),
        ("0.5", "0"),
    ] {
        let (task, both) = (l3("task", "4;2", loss, delay), l3("uc", "20;20", loss, delay));
        assert!(
            (task - both).abs() < 0.1,
            "loss `{loss}`: task {task} against UC {both}"
        );
    }
}

#[test]
fn in_bits_event_triggered_sending_wins_below_four_bits_per_step() {
    // docs/lossy-links.md, "In bits": the least L3 at each budget of
    // average bits per step, periodic (bits.csv) against triggered.
    let periodic: Vec<(f64, f64)> = committed("bits")
        .iter()
        .filter(|r| r["mode"] == "online" && ["uc", "pca", "task"].contains(&r["method"].as_str()))
        .map(|r| (num(r, "bits_per_step"), num(r, "lqr_cost")))
        .collect();
    let triggered: Vec<(f64, f64)> = committed("lossy_trigger_bits")
        .iter()
        .map(|r| (num(r, "bits_per_step") * num(r, "tx_rate"), num(r, "lqr_cost")))
        .collect();
    let best = |rows: &[(f64, f64)], budget: f64| {
        rows.iter()
            .filter(|(b, _)| *b <= budget)
            .map(|(_, l3)| *l3)
            .fold(f64::INFINITY, f64::min)
    };
    for budget in [2.0, 3.0] {
        assert!(
            best(&triggered, budget) < best(&periodic, budget),
            "{budget} bits per step"
        );
    }
    for budget in [4.0, 8.0, 12.0] {
        assert!(
            best(&periodic, budget) < best(&triggered, budget),
            "{budget} bits per step"
        );
    }
}

#[test]
fn the_innovation_code_comes_within_a_bit_of_the_bound_at_every_committed_cost() {
    // docs/innovation-coding.md: on Fig. 3's sensor at obs 4, 10, 20 and 50
    // and on Table I's two sensors, at every cost ratio from 1.01 to 1.5,
    // the coded streams are 0.5 to 0.61 bits per step above the bound at
    // the cost each row reaches, and reach their designed cost ratio to
    // within 1.1% (the finite horizon's L3 over the uncompressed loop's).
    let mut rows = 0;
    for name in ["innovation", "innovation_two"] {
        let all = committed(name);
        for r in all.iter().filter(|r| r["method"] == "innovation") {
            let num = |k: &str| {
                r[k].parse::<f64>()
                    .unwrap_or_else(|_| panic!("{name} {k} = `{}`", r[k]))
            };
            let uc = all
                .iter()
                .find(|u| u["method"] == "uc" && u["obs_dims"] == r["obs_dims"])
                .unwrap_or_else(|| panic!("{name}: a uc row at obs {}", r["obs_dims"]));
            let uc_cost: f64 = uc["lqr_cost"].parse().unwrap();
            let gap = num("coded_bits_per_step") - num("bound_bits_per_step");
            assert!(
                (0.5..0.61).contains(&gap),
                "{name} obs {} ratio {}: {gap} bits above the bound",
                r["obs_dims"],
                r["cost_ratio"]
            );
            let reached = num("lqr_cost") / uc_cost;
            assert!(
                (reached / num("cost_ratio") - 1.0).abs() < 0.011,
                "{name} obs {} ratio {}: reached {reached}",
                r["obs_dims"],
                r["cost_ratio"]
            );
            rows += 1;
        }
    }
    assert_eq!(rows, 30);
    // Against the best fixed linear code of quantised-links.md's table: the
    // task encoder reaches 5% at 6 bits per step (4.35 entropy-coded); the
    // innovation code at obs 20 at 1.05 sends 2.73.
    let fig3 = committed("innovation");
    let at = fig3
        .iter()
        .find(|r| r["method"] == "innovation" && r["obs_dims"] == "20" && r["cost_ratio"] == "1.05")
        .unwrap();
    let coded: f64 = at["coded_bits_per_step"].parse().unwrap();
    assert_eq!(format!("{coded:.2}"), "2.73");
    assert!(coded < 4.35);
    // Table I's two sensors coded together, at 1.05: 2.74 coded, bound 2.17.
    let two = committed("innovation_two");
    let at = two
        .iter()
        .find(|r| r["method"] == "innovation" && r["cost_ratio"] == "1.05")
        .unwrap();
    let (coded, bound): (f64, f64) = (
        at["coded_bits_per_step"].parse().unwrap(),
        at["bound_bits_per_step"].parse().unwrap(),
    );
    assert_eq!(
        (format!("{coded:.2}"), format!("{bound:.2}")),
        ("2.74".into(), "2.17".into())
    );
}
