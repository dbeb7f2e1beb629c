//! Nonlinear ISAC sensing: array nodes, the extended Kalman
//! filter, their defaults and their refusals.

use isac::config;

use crate::util::*;

/// One array node, every array key at its default, tracked by the EKF:
/// UC and PCA, online and offline.
#[test]
fn array_defaults_are_derived_from_the_loop_and_recorded() {
    let exp = config::parse(ARRAY, "a.toml", "a", &[]).unwrap();
    let s = &exp.raw.sensors[0];
    // Fig. 3's weights: the full-information loop's position std is 2.571,
    // so the region is 5 x 2.571 = 12.9 (3 digits) either side of the origin.
    assert_eq!(s.region, Some(12.9));
    assert_eq!((s.antennas, s.subcarriers, s.obs_dim), (Some(4), Some(4), Some(32)));
    assert_eq!((s.spacing, s.amplitude), (Some(0.5), Some(2.0)));
    // The node 3 region half-widths below the centre; the unambiguous range
    // 1.25 x the farthest corner, hypot(12.9, 51.6) = 53.19, rounded up.
    assert_eq!(s.position, Some([0.0, -38.7]));
    assert_eq!(s.max_range, Some(66.5));
    let a = exp.sensors[0].array.as_ref().expect("an array sensor");
    assert_eq!(a.boresight, [0.0, 1.0]);
    assert!((a.reference_distance - 38.7).abs() < 1e-12);
    // The stated weights spread the loop wider: a wider region.
    let stated = config::parse(&edit(ARRAY, "q_goal = 1.0\nr_goal = 0.01", ""), "a.toml", "a", &[]).unwrap();
    assert_eq!(stated.raw.sensors[0].region, Some(31.0));
}

#[test]
fn linear_sensors_under_the_ekf_give_the_kalman_filter_rows() {
    let d = Dir::new();
    d.create("kf.toml", SMALL);
    let ekf = edit(SMALL, "seed = 3", "seed = 3\n[filter]\nkind = \"ekf\"");
    d.create("ekf.toml", edit(&ekf, "name = \"small\"", "name = \"ekf\""));
    d.isac(&["run", "kf.toml", "ekf.toml", "--out", "o", "-q"]).ok();
    let (kf, ekf) = (d.csv("o/small.csv"), d.csv("o/ekf.csv"));
    assert_eq!(kf.len(), ekf.len());
    for (a, b) in kf.iter().zip(&ekf) {
        for col in [
            "comp_dims",
            "recon_mse",
            "state_mse",
            "lqr_cost",
            "state_mse_se",
            "lqr_cost_p90",
        ] {
            assert_eq!(a[col], b[col], "{col} of {} {}", a["method"], a["comp_dims"]);
        }
    }
    // The EKF was told apart in the config (so the rows have other identities).
    assert_ne!(kf[0]["point_id"], ekf[0]["point_id"]);
    // And on linear sensors it is the Kalman filter: no lost-track counts.
    assert!(d
        .manifest("o/ekf.json")
        .points
        .iter()
        .all(|p| p.lost_track_rounds.is_none()));
}

#[test]
fn array_runs_are_deterministic_and_count_lost_tracks() {
    let d = Dir::new();
    d.create("array.toml", ARRAY);
    d.isac(&["run", "array.toml", "--out", "a", "-q"]).ok();
    d.isac(&["run", "array.toml", "--out", "b", "-q", "--threads", "1"])
        .ok();
    assert_eq!(
        rows_without_time(&d.join("a/array.csv")),
        rows_without_time(&d.join("b/array.csv"))
    );
    // The EKF's lane loops and the array's entries run in the loop's
    // AVX-512, AVX2 or portable copy: the same rows on each.
    for (out, var, value) in [("p", "ISAC_PORTABLE", "1"), ("v", "ISAC_SIMD", "avx2")] {
        d.isac(&["run", "array.toml", "--out", out, "-q"]).env(var, value).ok();
        assert_eq!(
            rows_without_time(&d.join("a/array.csv")),
            rows_without_time(&d.join(format!("{out}/array.csv"))),
            "{var}={value}"
        );
    }
    let m = d.manifest("a/array.json");
    let rows = d.csv("a/array.csv");
    for (p, r) in m.points.iter().zip(&rows) {
        let lost = p
            .lost_track_rounds
            .unwrap_or_else(|| panic!("{}: the EKF ran", r["comp_dims"]));
        assert!(lost <= 80);
        assert_eq!(r["spectral_radius"], "", "no spectral radius for a nonlinear loop");
    }
    // The lost-track counts live in the manifest only: a resumed run
    // simulates its rows read back again, and a merge takes them from the
    // shards' manifests, so both end with the uninterrupted counts.
    let lost = |m: &isac::output::manifest::Manifest| -> Vec<Option<usize>> {
        m.points.iter().map(|p| p.lost_track_rounds).collect()
    };
    let text = d.read("a/array.csv");
    let head: Vec<&str> = text.lines().take(3).collect();
    d.create("b/array.csv", head.join("\n") + "\n");
    d.isac(&["run", "array.toml", "--out", "b", "-q"]).ok();
    assert_eq!(
        rows_without_time(&d.join("b/array.csv")),
        rows_without_time(&d.join("a/array.csv"))
    );
    assert_eq!(lost(&d.manifest("b/array.json")), lost(&m), "after a resume");
    for i in 1..=2 {
        d.isac(&["run", "array.toml", "--out", "s", "--shard", &format!("{i}/2"), "-q"])
            .ok();
    }
    d.isac(&["merge", "s/array"]).ok();
    assert_eq!(lost(&d.manifest("s/array.json")), lost(&m), "after a merge");
    let l3 = |comp: &str| at(&rows, "pca", "online", "32", comp, "lqr_cost");
    let uc = at(&rows, "uc", "online", "32", "32", "lqr_cost");
    // One PCA component cannot hold a 2-D position on a curved manifold:
    // the loop is far worse than UC; eight components nearly match it.
    assert!(l3("1") > 10.0 * uc, "pca 1: {} vs uc {uc}", l3("1"));
    assert!(l3("8") < 1.05 * uc, "pca 8: {} vs uc {uc}", l3("8"));
    // Offline, the loop is UC's: compression only degrades the second filter.
    let off = at(&rows, "pca", "offline", "32", "1", "state_mse");
    assert!(off > at(&rows, "uc", "online", "32", "32", "state_mse"));
    // An array node and a linear one fuse, with the distortion-aware EKF too.
    let two = edit(
        &edit(
            ARRAY,
            "kind = \"array\"\n",
            "kind = \"array\"\n[[sensors]]\nobs_dim = 10\n",
        ),
        "kind = \"ekf\"",
        "kind = \"ekf\"\nmodel = \"distortion-aware\"",
    );
    d.create("two.toml", edit(&two, "name = \"array\"", "name = \"two\""));
    d.isac(&["run", "two.toml", "--out", "a", "-q"]).ok();
    let two = d.csv("a/two.csv");
    assert_eq!(two[0]["obs_dims"], "32;10");
    let fused = at(&two, "uc", "online", "32;10", "32;10", "state_mse");
    assert!(
        fused < at(&rows, "uc", "online", "32", "32", "state_mse"),
        "the linear node observes velocity, which the array does not"
    );
}

#[test]
fn bad_array_input_is_one_line_exit_2() {
    let d = Dir::new();
    let cases: Vec<(&str, String, Vec<&str>, &str)> = vec![
        (
            "array under the kalman filter",
            edit(ARRAY, "kind = \"ekf\"", "kind = \"kalman\""),
            vec!["run"],
            "filter.kind",
        ),
        (
            "node inside the region",
            edit(ARRAY, "kind = \"array\"", "kind = \"array\"\nposition = [1.0, 2.0]"),
            vec!["run"],
            "sensors[0].position",
        ),
        (
            "bearings near endfire alias",
            edit(
                ARRAY,
                "kind = \"array\"",
                "kind = \"array\"\nposition = [0.0, -14.0]\nspacing = 0.6",
            ),
            vec!["run"],
            "sensors[0].spacing",
        ),
        (
            "grating lobes",
            edit(ARRAY, "kind = \"array\"", "kind = \"array\"\nspacing = 2.5"),
            vec!["run"],
            "sensors[0].spacing",
        ),
        (
            "range aliasing",
            edit(ARRAY, "kind = \"array\"", "kind = \"array\"\nmax_range = 40"),
            vec!["run"],
            "sensors[0].max_range",
        ),
        (
            "too many antennas",
            edit(ARRAY, "kind = \"array\"", "kind = \"array\"\nantennas = 100"),
            vec!["run"],
            "sensors[0].antennas",
        ),
        (
            "negative amplitude",
            edit(ARRAY, "kind = \"array\"", "kind = \"array\"\namplitude = -1"),
            vec!["run"],
            "sensors[0].amplitude",
        ),
        (
            "obs dim that disagrees",
            edit(ARRAY, "kind = \"array\"", "kind = \"array\"\nobs_dim = 20"),
            vec!["run"],
            "sensors[0].obs_dim",
        ),
        (
            "array key on a linear sensor",
            edit(SMALL, "obs_dim = 8", "obs_dim = 8\nantennas = 4"),
            vec!["run"],
            "sensors[0].antennas",
        ),
        (
            "linear sensor without obs_dim",
            edit(SMALL, "obs_dim = 8", "noise = 1.0"),
            vec!["run"],
            "sensors[0].obs_dim",
        ),
        (
            "unknown sensor kind",
            edit(ARRAY, "kind = \"array\"", "kind = \"lidar\""),
            vec!["run"],
            "sensors[0].kind",
        ),
        (
            "unknown filter kind",
            edit(ARRAY, "kind = \"ekf\"", "kind = \"ukf\""),
            vec!["run"],
            "filter.kind",
        ),
        (
            "task encoder on an array",
            edit(ARRAY, "methods = [\"pca\"]", "methods = [\"task\"]"),
            vec!["run"],
            "sweep[1].methods",
        ),
        ("predict on an array", ARRAY.into(), vec!["predict"], "sensors[0].kind"),
        ("bound on an array", ARRAY.into(), vec!["bound"], "sensors[0].kind"),
    ];
    let report = refusals(&d, "array.toml", "out/array.csv", &cases);
    snapshot_settings(&d).bind(|| insta::assert_snapshot!("nonlinear_errors", report));
}

#[test]
fn committed_array_rows_say_what_the_docs_say() {
    // docs/nonlinear-ekf.md: on one array node with the EKF the
    // autoencoder comes within 5% and 1% of UC at comp 2 (the manifold's
    // dimension), PCA at comp 5; the distortion-aware EKF brings PCA within
    // 1% at comp 4, not below.
    let first_within = |rows: &[Row], method: &str, share: f64| {
        let uc = at(rows, "uc", "online", "32", "32", "lqr_cost");
        [1, 2, 3, 4, 5, 6, 8]
            .into_iter()
            .find(|k| at(rows, method, "online", "32", &k.to_string(), "lqr_cost") <= (1.0 + share) * uc)
    };
    let nominal = committed("nonlinear");
    for share in [0.05, 0.01] {
        assert_eq!(first_within(&nominal, "pca", share), Some(5), "PCA within {share}");
        if let Some(rows) = committed_ae("nonlinear") {
            assert_eq!(first_within(&rows, "ae", share), Some(2), "AE within {share}");
        }
    }
    let aware = committed("nonlinear_aware");
    assert_eq!(first_within(&aware, "pca", 0.01), Some(4));
    // Every row of an array run counts its lost tracks.
    let m = manifest(&Dir::repo().join("results/nonlinear.json"));
    assert!(m.points.iter().all(|p| p.lost_track_rounds.is_some()));
    // Two sensors: PCA within 0.2% of the fused UC loop at comp 4 each.
    let two = committed("nonlinear_two");
    let uc = at(&two, "uc", "online", "32;20", "32;20", "lqr_cost");
    assert!(at(&two, "pca", "online", "32;20", "4;4", "lqr_cost") < 1.002 * uc);
    assert!(at(&two, "pca", "online", "32;20", "3;3", "lqr_cost") > 10.0 * uc);
    // The autoencoder on both: within 5% from comp 3, never within 1% up to 6.
    if let Some(two) = committed_ae("nonlinear_two") {
        let ae = |k: usize| at(&two, "ae", "online", "32;20", &format!("{k};{k}"), "lqr_cost");
        assert!(ae(2) > 1.05 * uc && ae(3) <= 1.05 * uc, "{} {} vs {uc}", ae(2), ae(3));
        assert!((3..=6).all(|k| ae(k) <= 1.05 * uc && ae(k) > 1.01 * uc));
    }
}

#[test]
fn committed_task_trained_rows_say_what_the_docs_say() {
    // docs/task-trained-autoencoder.md: at comp 1 (below N_u) the
    // control-trained autoencoder keeps the loop within 10% of UC, where the
    // best linear encoder's loop is unstable; from comp 2 on the linear task
    // encoder is closer to UC, and the task-trained AE beats Fig. 3's
    // reconstruction-trained one in L3 at every comp dim.
    let Some(rows) = committed_ae("task_ae") else { return };
    let fig3 = committed("fig3");
    let l3 = |rows: &[Row], method: &str, k: usize| at(rows, method, "online", "20", &k.to_string(), "lqr_cost");
    let uc = at(&rows, "uc", "online", "20", "20", "lqr_cost");
    assert!(l3(&rows, "ae", 1) < 1.10 * uc, "ae at 1: {}", l3(&rows, "ae", 1));
    assert!(l3(&rows, "task", 1) > 100.0 * uc);
    assert!(at(&rows, "task", "online", "20", "1", "spectral_radius") > 1.0);
    for k in 2..=4 {
        assert!(l3(&rows, "task", k) < l3(&rows, "ae", k), "k {k}");
    }
    for k in 1..=4 {
        assert!(l3(&rows, "ae", k) < l3(&fig3, "ae", k), "k {k}");
    }
    // It pays in L2: at comp 2-4 its state error is over 4 times UC's and
    // over 4 above the reconstruction-trained model's (the control weight
    // leaves the estimate free where the controller does not look).
    let l2 = |rows: &[Row], method: &str, k: usize| at(rows, method, "online", "20", &k.to_string(), "state_mse");
    let uc_l2 = at(&rows, "uc", "online", "20", "20", "state_mse");
    for k in 2..=4 {
        assert!(
            l2(&rows, "ae", k) > 4.0 * uc_l2,
            "k {k}: {} vs {uc_l2}",
            l2(&rows, "ae", k)
        );
        assert!(l2(&rows, "ae", k) > l2(&fig3, "ae", k) + 4.0, "k {k}");
    }
    // Its models are trained on the task loss (and say so).
    let m = manifest(&Dir::repo().join("results/task_ae.json"));
    assert!(m
        .fits
        .iter()
        .all(|f| f.training.as_ref().is_some_and(|t| t.task_loss_uncompressed.is_some())));
    // On the array node (nonlinear_task) the control-trained autoencoder is
    // within 1% of UC at every comp dim from 2 but 4 (a heavy tail there),
    // and above the reconstruction-trained one of nonlinear.csv at every comp
    // dim from 2; at comp 1 both stay far from UC, the reconstruction-trained
    // one ahead; the NIS test flags nearly every round of it (its code is
    // not y plus small noise).
    if let (Some(task), Some(recon)) = (committed_ae("nonlinear_task"), committed_ae("nonlinear")) {
        let l3 = |rows: &[Row], k: usize| at(rows, "ae", "online", "32", &k.to_string(), "lqr_cost");
        let uc = at(&task, "uc", "online", "32", "32", "lqr_cost");
        for k in [2, 3, 5, 6, 8] {
            assert!(l3(&task, k) < 1.01 * uc, "k {k}: {} vs {uc}", l3(&task, k));
        }
        assert!(l3(&task, 4) > 1.01 * uc);
        for k in [2, 3, 4, 5, 6, 8] {
            assert!(l3(&task, k) > l3(&recon, k), "k {k}");
        }
        assert!(l3(&recon, 1) > 10.0 * uc && l3(&task, 1) > l3(&recon, 1));
        let m = manifest(&Dir::repo().join("results/nonlinear_task.json"));
        let lost: Vec<usize> = m.points.iter().filter_map(|p| p.lost_track_rounds).collect();
        assert!(lost[1..].iter().all(|&n| n > 900), "{lost:?}");
    }
    // On the array and the linear node together (nonlinear_two_task, the
    // same rounds as nonlinear_two): within 5% of the fused UC loop from
    // comp 2, where the reconstruction-trained one needs 3; closer than it
    // at every comp dim; within 1% at none up to 6; at comp 1 a stable loop
    // (within 50% of UC, more than 5% above it), 1000 times below the
    // reconstruction-trained model.
    if let (Some(task), Some(recon)) = (committed_ae("nonlinear_two_task"), committed_ae("nonlinear_two")) {
        let l3 = |rows: &[Row], k: usize| at(rows, "ae", "online", "32;20", &format!("{k};{k}"), "lqr_cost");
        let uc = at(&task, "uc", "online", "32;20", "32;20", "lqr_cost");
        assert_eq!(
            uc,
            at(&recon, "uc", "online", "32;20", "32;20", "lqr_cost"),
            "the same rounds"
        );
        assert!(l3(&recon, 2) > 1.05 * uc);
        for k in 2..=6 {
            assert!(
                l3(&task, k) <= 1.05 * uc && l3(&task, k) > 1.01 * uc,
                "k {k}: {} vs {uc}",
                l3(&task, k)
            );
            assert!(l3(&task, k) < l3(&recon, k), "k {k}");
        }
        assert!(
            l3(&task, 1) < 1.5 * uc && l3(&task, 1) > 1.05 * uc,
            "comp 1: {}",
            l3(&task, 1)
        );
        assert!(1000.0 * l3(&task, 1) < l3(&recon, 1));
    }
}
