//! The autoencoder: training through the library (learning, losslessness at
//! the state dimension, determinism), the model cache (reuse, damage,
//! concurrent trainings) and the reduced configs' golden rows.

use isac::base::point::Mode;
use isac::compress::{Compressor, Identity};
use isac::config;
use isac::system::System;

use crate::util::*;

fn ae_settings() -> isac::compress::AeSettings {
    isac::compress::AeSettings {
        hidden: vec![64, 64],
        learning_rate: 1e-3,
        batch_size: 256,
        epochs: 30,
        patience: 5,
        restarts_below_pca: 0,
        ..Default::default()
    }
}

fn train_ae(
    exp: &config::Experiment,
    system: &System,
    obs: usize,
    k: usize,
    seed: u64,
) -> (isac::compress::Autoencoder, f64, f64) {
    let rec = system.record_training(exp, &[obs]).unwrap();
    let variance: f64 = rec[0].column_iter().map(|c| c.variance()).sum::<f64>() / obs as f64;
    let (ae, report) = isac::compress::Autoencoder::train(&rec[0], k, &ae_settings(), seed, &|_| {}).unwrap();
    (ae, report.best_validation_mse, variance)
}

/// The training rows of a small obs-8 sensor (20 rounds of 100 steps).
fn small_training_rows() -> isac::compress::Batch {
    let exp = small(8, 20, 100, "");
    let system = System::build(&exp).unwrap();
    system.record_training(&exp, &[8]).unwrap().remove(0)
}

/// A model's reconstruction of a fixed obs-8 probe: equal for equal models.
fn on_probe(m: &isac::compress::Autoencoder) -> isac::compress::Batch {
    let probe = isac::compress::Batch::from_fn(16, 8, |i, j| ((i * 8 + j) as f64 * 0.1).sin());
    let mut y = probe.clone();
    m.reconstruct(&probe, &mut y);
    y
}

/// A 16-unit network trained for `epochs` epochs at batch 64, no early
/// stopping before them and no warm restarts: seconds on `small_training_rows`.
fn tiny(epochs: usize) -> isac::compress::AeSettings {
    isac::compress::AeSettings {
        hidden: vec![16],
        batch_size: 64,
        epochs,
        min_epochs: epochs,
        restarts_below_pca: 0,
        ..Default::default()
    }
}

#[test]
fn autoencoder_learns_and_is_lossless_for_control_at_the_state_dimension() {
    let exp = small(20, 100, 200, "");
    let system = System::build(&exp).unwrap();
    let (ae, val_mse, variance) = train_ae(&exp, &system, 20, 4, 11);
    // The sensor noise (variance 1 per component, a third of the data
    // variance here) cannot be coded in k = 4 numbers: PCA's floor is ~0.27.
    assert!(
        val_mse < 0.35 * variance,
        "validation mse {val_mse} vs data variance {variance}"
    );
    let uc = evaluate(&exp, &system, 20, &Identity::new(20), Mode::Online);
    let online = evaluate(&exp, &system, 20, &ae, Mode::Online);
    let (l3, uc3) = (online.lqr_cost.unwrap().mean, uc.lqr_cost.unwrap().mean);
    assert!((l3 / uc3 - 1.0).abs() < 0.03, "AE-online lqr_cost {l3} vs UC {uc3}");
    let offline = evaluate(&exp, &system, 20, &ae, Mode::Offline);
    let pca = evaluate(&exp, &system, 20, &fit_pca(&exp, &system, 20, 4), Mode::Offline);
    let (ae1, pca1) = (offline.recon_mse[0].unwrap().mean, pca.recon_mse[0].unwrap().mean);
    assert!(ae1 < 1.06 * pca1, "AE-offline recon {ae1} vs PCA {pca1}");
}

#[test]
fn autoencoder_training_is_deterministic_for_a_seed() {
    let exp = small(8, 20, 100, "");
    let system = System::build(&exp).unwrap();
    let (a, va, _) = train_ae(&exp, &system, 8, 2, 3);
    let (b, vb, _) = train_ae(&exp, &system, 8, 2, 3);
    let (c, _, _) = train_ae(&exp, &system, 8, 2, 4);
    assert_eq!(va, vb);
    assert_eq!(on_probe(&a), on_probe(&b), "same seed, same model");
    assert_ne!(on_probe(&a), on_probe(&c), "another seed, another model");
    assert_eq!(a.encode(&on_probe(&a)).shape(), (16, 2));
}

#[test]
fn snapshots_are_the_weights_of_their_epoch_and_survive_the_model_file() {
    use isac::compress::{AeSettings, Autoencoder};
    let rows = small_training_rows();
    let plain = AeSettings {
        hidden: vec![32, 32],
        epochs: 5,
        patience: 1,
        min_epochs: 1,
        restarts_below_pca: 0,
        ..Default::default()
    };
    // Early stopping may end the plain run before epoch 5; with a snapshot
    // at 5 it cannot (training runs at least to the last snapshot).
    let snapped = AeSettings {
        snapshots: vec![1, 3, 5],
        min_epochs: 5,
        ..plain.clone()
    };
    let reference = AeSettings {
        min_epochs: 5,
        ..plain.clone()
    };
    let (ae, report) = Autoencoder::train(&rows, 3, &snapped, 7, &|_| {}).unwrap();
    let (same, same_report) = Autoencoder::train(&rows, 3, &reference, 7, &|_| {}).unwrap();
    assert_eq!(report.epochs_run, 5, "{report:?}");
    let out = on_probe;
    // Keeping snapshots does not change the training.
    assert_eq!(out(&ae), out(&same));
    assert_eq!(report.best_validation_mse, same_report.best_validation_mse);
    let snaps = ae.snapshots();
    assert_eq!(snaps.iter().map(|s| s.epoch).collect::<Vec<_>>(), vec![1, 3, 5]);
    for s in snaps {
        // Each snapshot's validation loss is the one its epoch reported.
        assert_eq!(
            Some((s.epoch, s.validation_mse)),
            report
                .history
                .iter()
                .find(|e| e.epoch == s.epoch)
                .map(|e| (e.epoch, e.validation_mse))
        );
        if s.epoch == report.best_epoch {
            assert_eq!(out(&s.model), out(&ae), "the kept epoch's snapshot is the kept model");
        }
    }
    assert_ne!(out(&snaps[0].model), out(&snaps[2].model), "epoch 1 is not epoch 5");
    // The model file holds the snapshots bit for bit.
    let (back, back_report) = Autoencoder::from_bytes(&ae.to_bytes(&report)).unwrap();
    assert_eq!(back_report.best_epoch, report.best_epoch);
    assert_eq!(out(&back), out(&ae));
    assert_eq!(back.snapshots().len(), 3);
    for (a, b) in snaps.iter().zip(back.snapshots()) {
        assert_eq!((a.epoch, a.validation_mse), (b.epoch, b.validation_mse));
        assert_eq!(out(&a.model), out(&b.model));
    }
    // A model without snapshots is written as before: no snapshot list.
    let bytes = same.to_bytes(&same_report);
    assert!(!String::from_utf8_lossy(&bytes[..200]).contains("snapshots"));
    assert!(Autoencoder::from_bytes(&bytes).unwrap().0.snapshots().is_empty());
}

#[test]
fn the_report_records_every_epoch_and_a_stopped_training_is_the_start_of_the_whole() {
    // `TrainReport::history`: one record per epoch, the kept epoch's the
    // least validation loss, carried through the model cache; `stop_after`
    // ends a training on its schedule, so its epochs are the first of the
    // whole training's (what the regression test holds committed models to).
    use isac::compress::autoencoder::TrainFor;
    use isac::compress::Autoencoder;
    let rows = small_training_rows();
    let s = tiny(4);
    let (ae, full) = Autoencoder::train(&rows, 3, &s, 5, &|_| {}).unwrap();
    assert_eq!(full.epochs_run, 4, "{full:?}");
    let epochs: Vec<usize> = full.history.iter().map(|e| e.epoch).collect();
    assert_eq!(epochs, [1, 2, 3, 4]);
    let least = full
        .history
        .iter()
        .map(|e| e.validation_mse)
        .fold(f64::INFINITY, f64::min);
    assert_eq!(full.best_validation_mse, least, "{full:?}");
    assert_eq!(full.history[full.best_epoch - 1].validation_mse, least);
    assert!(full
        .history
        .iter()
        .all(|e| e.train_loss.is_finite() && e.train_loss > 0.0));
    let (_, back) = Autoencoder::from_bytes(&ae.to_bytes(&full)).unwrap();
    assert_eq!(back.history, full.history, "the cache keeps the history");

    let stopped = TrainFor {
        stop_after: Some(2),
        ..Default::default()
    };
    let (_, start) = Autoencoder::train_for(&rows, 3, &s, 5, stopped, &|_| {}).unwrap();
    assert_eq!(start.epochs_run, 2, "{start:?}");
    assert_eq!(start.history[..], full.history[..2]);
    assert_eq!(start.pca_validation_mse, full.pca_validation_mse);
    assert!(
        Autoencoder::cache_key_for(&rows, 3, &s, 5, stopped) != Autoencoder::cache_key(&rows, 3, &s, 5),
        "a stopped training is not cached as the whole"
    );
}

#[test]
fn a_model_below_pcas_bar_trains_on_in_warm_restarts_and_one_above_it_does_not() {
    // `restarts_below_pca`: while the kept weights' validation MSE is above
    // PCA's on the same split, training goes on for another cycle of
    // `epochs` epochs; the first cycle is the schedule without restarts.
    use isac::compress::autoencoder::TrainEvent;
    use isac::compress::{AeSettings, Autoencoder};
    let rows = small_training_rows();
    // One epoch of a small network is far from PCA's bar.
    let once = tiny(1);
    let restarted = AeSettings {
        restarts_below_pca: 3,
        ..once.clone()
    };
    let curve = |s: &AeSettings, k: usize| {
        let epochs = std::sync::Mutex::new(Vec::new());
        let observe = |e: TrainEvent| {
            if let TrainEvent::Epoch {
                epoch, validation_mse, ..
            } = e
            {
                epochs.lock().unwrap().push((epoch, validation_mse));
            }
        };
        let (ae, report) = Autoencoder::train(&rows, k, s, 7, &observe).unwrap();
        (ae, report, epochs.into_inner().unwrap())
    };
    let (_, base, base_curve) = curve(&once, 2);
    assert!(
        base.best_validation_mse > base.pca_validation_mse,
        "the one-epoch model misses the bar: {base:?}"
    );
    let (_, more, more_curve) = curve(&restarted, 2);
    assert!(more.epochs_run > 1, "{more:?}");
    assert!(more.epochs_run <= 4, "at most 3 restarts: {more:?}");
    assert_eq!(more_curve[0], base_curve[0], "the first cycle is the schedule");
    assert_eq!(more_curve.len(), more.epochs_run);
    let history: Vec<(usize, f64)> = more.history.iter().map(|e| (e.epoch, e.validation_mse)).collect();
    assert_eq!(
        history, more_curve,
        "the report's history counts on through the restarts"
    );
    assert!(
        more.best_validation_mse < base.best_validation_mse,
        "{more:?} vs {base:?}"
    );
    // It stops at the first cycle that reaches the bar, or after the last.
    let reached = more_curve.iter().position(|c| c.1 <= more.pca_validation_mse);
    assert_eq!(more.epochs_run, reached.map_or(4, |i| i + 1), "{more_curve:?}");
    assert_eq!(more.pca_validation_mse, base.pca_validation_mse);
    // At k = obs dim PCA is exact: no network reaches its bar, so no restart.
    let (_, full, _) = curve(&restarted, 8);
    assert!(full.best_validation_mse > full.pca_validation_mse);
    assert_eq!(full.epochs_run, 1, "{full:?}");
    // A model that reaches the bar in its schedule is the model without restarts.
    let long = AeSettings {
        hidden: vec![32, 32],
        epochs: 30,
        min_epochs: 30,
        learning_rate: 3e-3,
        ..once.clone()
    };
    let (plain, plain_report, _) = curve(&long, 2);
    assert!(
        plain_report.best_validation_mse <= plain_report.pca_validation_mse,
        "{plain_report:?}"
    );
    let (again, again_report, _) = curve(
        &AeSettings {
            restarts_below_pca: 3,
            ..long.clone()
        },
        2,
    );
    assert_eq!(again_report.epochs_run, plain_report.epochs_run);
    assert_eq!(on_probe(&again), on_probe(&plain));
}

#[test]
fn autoencoders_trained_side_by_side_are_the_ones_trained_one_at_a_time() {
    // Three models: on two threads two train side by side, one thread each,
    // and the third after them on both; on one thread, one after another.
    let d = Dir::new();
    d.create("ae.toml", edit(SMALL_AE, "comp_dims = [2, 4]", "comp_dims = [1, 2, 4]"));
    let run = |out: &str, threads: &str| {
        d.isac(&["run", "ae.toml", "--out", out, "--no-cache", "--threads", threads])
            .ok()
            .stderr
    };
    let (one, two) = (run("one", "1"), run("two", "2"));
    assert!(!one.contains("at a time"), "{one}");
    assert!(two.contains("fitting 3 autoencoders 2 at a time on 2 threads"), "{two}");
    assert_eq!(d.rows("one/small_ae.csv"), d.rows("two/small_ae.csv"));
    let histories = |out: &str| -> Vec<String> {
        d.manifest(&format!("{out}/small_ae.json"))
            .fits
            .iter()
            .map(|f| serde_json::to_string(&f.training.as_ref().expect("a trained fit").history).unwrap())
            .collect()
    };
    let trained = histories("one");
    assert_eq!(trained.len(), 3);
    assert!(trained.iter().all(|h| h.contains("validation_mse")), "{trained:?}");
    assert_eq!(trained, histories("two"), "every epoch's losses, to the bit");
}

#[test]
fn cached_models_are_reused_and_damaged_ones_retrained() {
    let d = Dir::new();
    d.create("ae.toml", SMALL_AE);
    let run = |env: &[(&str, &str)]| {
        let out = d.isac(&["run", "ae.toml", "--out", "out", "--fresh"]).envs(env).ok();
        (
            d.rows("out/small_ae.csv"),
            cache_statuses(&d.manifest("out/small_ae.json")),
            out.stderr,
        )
    };
    let env = [("ISAC_CACHE", "models")];
    let (first, status, _) = run(&env);
    assert_eq!(first.len(), 5, "header and four points");
    assert_eq!(status, ["trained", "trained"]);
    let files = d.list("models");
    assert_eq!(files.len(), 2, "one file per model: {files:?}");

    let (second, status, log) = run(&env);
    assert_eq!(status, ["loaded", "loaded"], "second run trains nothing");
    assert!(!log.contains("trained ae"), "{log}");
    assert_eq!(first, second, "a loaded model gives the same rows");

    // Truncate one file and flip a byte in the other: both are retrained.
    let bytes = std::fs::read(&files[0]).unwrap();
    std::fs::write(&files[0], &bytes[..bytes.len() / 2]).unwrap();
    let mut bytes = std::fs::read(&files[1]).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x10;
    std::fs::write(&files[1], &bytes).unwrap();
    let (third, status, log) = run(&env);
    assert_eq!(status, ["retrained", "retrained"]);
    assert_eq!(log.matches("damaged").count(), 2, "{log}");
    assert_eq!(first, third, "retraining gives the same model");
    let (_, status, _) = run(&env);
    assert_eq!(status, ["loaded", "loaded"], "the retrained files are sound");

    // --cache wins over ISAC_CACHE; --no-cache touches no cache.
    d.isac(&["run", "ae.toml", "--out", "out2", "--cache", "other", "-q"])
        .envs(&env)
        .ok();
    assert_eq!(d.list("other").len(), 2);
    d.isac(&["run", "ae.toml", "--out", "out3", "--no-cache", "-q"]).ok();
    assert_eq!(
        cache_statuses(&d.manifest("out3/small_ae.json")),
        ["disabled", "disabled"]
    );
    assert!(!d.exists(".isac-cache"));
    assert_eq!(d.rows("out3/small_ae.csv"), first);
}

#[test]
fn the_distortion_aware_filters_error_covariances_are_cached_beside_their_models() {
    // The covariance of each model's reconstruction error on its training
    // set is measured once and stored under the model's key; a run that
    // loads it gives the rows of one that measures it, and a damaged file is
    // measured again.
    let d = Dir::new();
    let aware = edit(SMALL_AE, "seed = 5", "seed = 5\n[filter]\nmodel = \"distortion-aware\"");
    d.create("ae.toml", aware);
    let run = |out: &str, cache: &[&str]| {
        let mut args = vec!["run", "ae.toml", "--out", out, "-q"];
        args.extend(cache);
        d.isac(&args).ok();
        d.rows(&format!("{out}/small_ae.csv"))
    };
    let measured = run("a", &["--no-cache"]);
    let first = run("b", &["--cache", "models"]);
    assert_eq!(first, measured);
    let residuals: Vec<_> = d
        .list("models")
        .into_iter()
        .filter(|f| f.file_name().unwrap().to_str().unwrap().starts_with("ae-residual-"))
        .collect();
    assert_eq!(residuals.len(), 2, "one per model");
    assert_eq!(run("c", &["--cache", "models"]), measured, "loaded covariances");
    let mut bytes = std::fs::read(&residuals[0]).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x10;
    std::fs::write(&residuals[0], &bytes).unwrap();
    assert_eq!(
        run("d", &["--cache", "models"]),
        measured,
        "a damaged one is measured again"
    );
    assert_ne!(std::fs::read(&residuals[0]).unwrap(), bytes, "and stored again");
}

#[test]
fn two_processes_training_the_same_model_into_one_cache_both_finish() {
    let d = Dir::new();
    // Trainings of about a second, so the two processes overlap.
    let slower = edit(SMALL_AE, "train_rounds = 20", "train_rounds = 1000");
    let slower = edit(&slower, "hidden = [16]", "hidden = [256]");
    let slower = edit(&slower, "epochs = 3", "epochs = 20\npatience = 20");
    d.create("ae.toml", &slower);
    let spawn = |out: &str| {
        d.isac(&[
            "run",
            "ae.toml",
            "--out",
            out,
            "--cache",
            "shared",
            "--threads",
            "1",
            "-q",
        ])
        .spawn()
    };
    let (a, b) = (spawn("a"), spawn("b"));
    a.ok();
    b.ok();
    // Both looked up the first model at once, found nothing and trained it;
    // nobody ever read a torn file (that would say "retrained").
    for out in ["a", "b"] {
        let status = cache_statuses(&d.manifest(&format!("{out}/small_ae.json")));
        assert_eq!(status[0], "trained", "{out}: {status:?}");
        assert!(
            status.iter().all(|s| s == "trained" || s == "loaded"),
            "{out}: {status:?}"
        );
    }
    let rows = d.rows("a/small_ae.csv");
    assert_eq!(rows, d.rows("b/small_ae.csv"));
    let names: Vec<String> = d
        .list("shared")
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 2, "one whole file per model, no temporary left: {names:?}");
    // Both files are valid: a third run loads them and gives the same rows.
    d.isac(&["run", "ae.toml", "--out", "c", "--cache", "shared", "-q"])
        .ok();
    assert_eq!(cache_statuses(&d.manifest("c/small_ae.json")), ["loaded", "loaded"]);
    assert_eq!(d.rows("c/small_ae.csv"), rows);
}

#[test]
fn reduced_autoencoder_configs_match_their_golden_rows() {
    // tests/golden/ae_small.csv was written by `isac run` from
    // tests/golden/ae_small.toml. UC and PCA rows must match to 1e-9
    // (deterministic f64). AE rows must match within 2%: on this machine kind
    // they reproduce exactly at 1 and 2 threads, but burn's f32 matrix
    // kernels may sum in another order on a CPU with other vector units.
    let root = Dir::repo();
    let out = Dir::new();
    root.isac(&[
        "run",
        "tests/golden/ae_small.toml",
        "--out",
        out.path().to_str().unwrap(),
        "--no-cache",
        "-q",
    ])
    .ok();
    let golden = root.csv("tests/golden/ae_small.csv");
    let fresh = out.csv("ae_small.csv");
    assert_eq!(golden.len(), fresh.len());
    for (g, f) in golden.iter().zip(&fresh) {
        assert_eq!(
            (&g["method"], &g["mode"], &g["comp_dims"]),
            (&f["method"], &f["mode"], &f["comp_dims"])
        );
        let tol = if g["method"] == "ae" { 0.02 } else { 1e-9 };
        for col in ["recon_mse", "state_mse", "lqr_cost"] {
            if g[col].is_empty() {
                assert!(f[col].is_empty(), "{col}");
                continue;
            }
            let (a, b) = (num(g, col), num(f, col));
            assert!(
                (a - b).abs() <= tol * a.abs().max(1e-12),
                "{} {} {col}: golden {a}, now {b}",
                g["method"],
                g["comp_dims"]
            );
        }
    }
}

#[test]
fn a_task_trained_autoencoder_is_trained_on_the_error_it_causes() {
    use isac::compress::autoencoder::{TaskData, TrainFor};
    let task_for = |d| TrainFor {
        task: Some(d),
        ..Default::default()
    };
    use isac::compress::task_loss::AeLoss;
    use isac::model::lqr::Objective;
    // Fig. 3's weights, obs 20, k = 2 < N_x: no reconstruction of 2 numbers
    // is lossless, but a code for the controller can be nearly so.
    let exp = small(20, 100, 200, "[plant]\nq_goal = 1.0\nr_goal = 0.01\n");
    let system = System::build(&exp).unwrap();
    let (rec, targets) = system.record_training_with(&exp, &[20], true).unwrap();
    let targets = targets.expect("targets were asked for");
    let t = &targets[0];
    let (n, o) = rec[0].shape();
    assert_eq!((t.gains.len(), t.errors.len()), (n * 4 * o, n * 4));
    // The Kalman filter's gain is shared by the rounds of a step (samples
    // are step-major within a chunk of rounds), and changes over the steps.
    let gain = |i: usize| &t.gains[i * 4 * o..(i + 1) * 4 * o];
    assert_eq!(gain(0), gain(1));
    assert_ne!(gain(0), gain(n - 1));
    assert!(t.errors.iter().any(|&e| e != 0.0));
    let w = Objective::Control.weight(&system.plant, &system.lqr);
    let task = isac::compress::AeSettings {
        loss: AeLoss::Control,
        ..ae_settings()
    };
    let data = TaskData { targets: t, weight: &w };
    let (ae, report) = isac::compress::Autoencoder::train_for(&rec[0], 2, &task, 3, task_for(data), &|_| {}).unwrap();
    let uncompressed = report
        .task_loss_uncompressed
        .expect("a task loss reports its reference");
    assert!(report.best_validation_mse.is_finite() && uncompressed > 0.0);
    let (plain, _) = isac::compress::Autoencoder::train(&rec[0], 2, &ae_settings(), 3, &|_| {}).unwrap();
    let l3 = |c: &dyn Compressor| evaluate(&exp, &system, 20, c, Mode::Online).lqr_cost.unwrap().mean;
    let (uc, task_l3, plain_l3) = (l3(&Identity::new(20)), l3(&ae), l3(&plain));
    assert!(task_l3 < 1.05 * uc, "task-trained AE {task_l3} vs UC {uc}");
    assert!(
        task_l3 < plain_l3,
        "task-trained {task_l3} vs reconstruction-trained {plain_l3}"
    );
    // Its cache key is not the reconstruction model's.
    let key = |d: Option<TaskData>| {
        let target = TrainFor {
            task: d,
            ..Default::default()
        };
        isac::compress::Autoencoder::cache_key_for(&rec[0], 2, &task, 3, target)
    };
    assert_ne!(
        key(Some(data)),
        isac::compress::Autoencoder::cache_key(&rec[0], 2, &ae_settings(), 3)
    );
    assert_ne!(key(Some(data)), key(None));
    // `state`: the same loss with W = I, the state estimate's error (L2).
    // At k = N_x = 4 it trains to within 5% of the loss with y itself sent
    // (the report's reference), and its loop's L2 is within 5% of UC's.
    let state = isac::compress::AeSettings {
        loss: AeLoss::State,
        ..ae_settings()
    };
    let w_state = Objective::State.weight(&system.plant, &system.lqr);
    assert_eq!(w_state, nalgebra::Matrix4::identity());
    let data = TaskData {
        targets: t,
        weight: &w_state,
    };
    let (state_ae, state_report) =
        isac::compress::Autoencoder::train_for(&rec[0], 4, &state, 3, task_for(data), &|_| {}).unwrap();
    let reference = state_report
        .task_loss_uncompressed
        .expect("a task loss reports its reference");
    assert!(state_report.best_validation_mse < 1.05 * reference, "{state_report:?}");
    let l2 = |c: &dyn Compressor| evaluate(&exp, &system, 20, c, Mode::Online).state_mse.unwrap().mean;
    let (state_l2, uc_l2) = (l2(&state_ae), l2(&Identity::new(20)));
    assert!(state_l2 < 1.05 * uc_l2, "state-trained {state_l2} vs UC {uc_l2}");
    assert_ne!(
        isac::compress::Autoencoder::cache_key_for(&rec[0], 2, &state, 3, task_for(data)),
        key(Some(TaskData { targets: t, weight: &w }))
    );
}
