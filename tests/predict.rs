//! The predictor (`predicted` mode): predicted rows agree with simulated
//! ones within their standard errors, divergence included, and carry each
//! point's outlook in the manifest.

use crate::util::*;

#[test]
fn predicted_rows_agree_with_simulated_rows_within_their_standard_errors() {
    let d = Dir::new();
    d.create("linear.toml", LINEAR);
    // Every filter and objective with the default (counter-based)
    // generator, and xoshiro once: both draw the noise the model assumes.
    let cases = [
        ("nominal", "control", "philox"),
        ("nominal", "state", "philox"),
        ("distortion-aware", "control", "philox"),
        ("distortion-aware", "state", "philox"),
        ("nominal", "control", "xoshiro"),
    ];
    for (filter, objective, generator) in cases {
        let sets = [
            format!("filter.model={filter}"),
            format!("task.objective={objective}"),
            format!("simulation.generator={generator}"),
        ];
        d.isac(&[
            "run",
            "linear.toml",
            "--out",
            "o",
            "--fresh",
            "-q",
            "--set",
            &sets[0],
            "--set",
            &sets[1],
            "--set",
            &sets[2],
        ])
        .ok();
        let rows = d.csv("o/linear.csv");
        let mut compared = 0;
        for sim in rows.iter().filter(|r| r["mode"] == "online") {
            let pred = partner(&rows, sim, "predicted", &["method", "comp_dims"]);
            assert_eq!(sim["diverged_rounds"], "0");
            assert_eq!(num(pred, "state_mse_se"), 0.0, "a prediction has no sampling error");
            // A simulated row's steady-state loop is its predicted row's.
            assert_eq!(sim["spectral_radius"], pred["spectral_radius"], "{}", sim["comp_dims"]);
            // Predicted rows are paired to the predicted UC exactly.
            if sim["method"] != "uc" {
                let uc = rows
                    .iter()
                    .find(|r| r["mode"] == "predicted" && r["method"] == "uc")
                    .unwrap();
                let gap = num(pred, "lqr_cost") - num(uc, "lqr_cost");
                assert!((num(pred, "lqr_cost_vs_uc") - gap).abs() <= 1e-12 * gap.abs().max(1.0));
                assert_eq!(num(pred, "lqr_cost_vs_uc_se"), 0.0);
            }
            for col in ["state_mse", "lqr_cost", "recon_mse"] {
                let se = num(sim, &format!("{col}_se"));
                let (s, p) = (num(sim, col), num(pred, col));
                if sim["method"] == "uc" && col == "recon_mse" {
                    assert_eq!((s, p), (0.0, 0.0));
                    continue;
                }
                assert!(
                    (s - p).abs() <= 4.0 * se,
                    "{filter} {objective} {generator} {} comp={} {col}: simulated {s} +- {se}, predicted {p}",
                    sim["method"],
                    sim["comp_dims"]
                );
                compared += 1;
            }
        }
        assert_eq!(compared, 2 + 15 + 15, "{filter}");
    }
    // The manifest carries each predicted point's outlook.
    let m = d.manifest("o/linear.json");
    let uc = (0..point_count(&m))
        .find(|&i| point_kind(&m, i) == ("uc".to_string(), "predicted".to_string()))
        .unwrap();
    let radius = spectral_radius(&m, uc).unwrap();
    assert!(radius > 0.5 && radius < 1.0, "UC's loop is stable: {radius}");
    assert!(stationary_lqr_cost(&m, uc).unwrap() > 0.0);
}

#[test]
fn predicted_divergence_matches_the_simulation_for_pca() {
    // PCA online at comp dims 1..5 and obs dims 10..50 (Fig. 3-5's grid).
    let d = Dir::new();
    let text = r#"
name = "dv"
seed = 1
[plant]
q_goal = 1.0
r_goal = 0.01
[[sensors]]
obs_dim = 50
[simulation]
train_rounds = 200
test_rounds = 300
steps = 200
[[sweep]]
methods = ["pca"]
modes = ["online", "predicted"]
obs_dims = [10, 20, 30, 40, 50]
comp_dims = [1, 2, 3, 4, 5]
"#;
    d.create("dv.toml", text);
    // The default bound (nothing leaves 1e12 within 200 steps, though k <= 3
    // is unstable), and a bound that many rounds of k <= 3 leave.
    for bound in ["1e12", "1e3"] {
        let set = format!("simulation.divergence_bound={bound}");
        d.isac(&["run", "dv.toml", "--out", "o", "--fresh", "-q", "--set", &set])
            .ok();
        let rows = d.csv("o/dv.csv");
        let m = d.manifest("o/dv.json");
        let mut diverging = 0;
        for sim in rows.iter().filter(|r| r["mode"] == "online") {
            let (i, pred) = rows
                .iter()
                .enumerate()
                .find(|(_, r)| {
                    r["mode"] == "predicted" && r["obs_dims"] == sim["obs_dims"] && r["comp_dims"] == sim["comp_dims"]
                })
                .unwrap();
            let (s, p) = (num(sim, "diverged_rounds"), num(pred, "diverged_rounds"));
            assert_eq!(
                s > 0.0,
                p > 0.0,
                "bound {bound} obs={} comp={}: simulated {s}, predicted {p}",
                sim["obs_dims"],
                sim["comp_dims"]
            );
            diverging += (s > 0.0) as usize;
            // From the state dimension on, the loop is UC's: stable.
            let radius = spectral_radius(&m, i).unwrap();
            let k: usize = sim["comp_dims"].parse().unwrap();
            if k >= 4 {
                assert!(
                    radius < 1.0,
                    "obs={} comp={k}: spectral radius {radius}",
                    sim["obs_dims"]
                );
            }
        }
        if bound == "1e3" {
            assert!(diverging >= 10, "{diverging} points diverge at bound {bound}");
        }
    }
}
