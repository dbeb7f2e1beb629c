//! The task-aware encoder and the filter model: lossless at the state
//! dimension and better than PCA below it; offline points driven by the
//! uncompressed filter under either filter model.

use crate::util::*;

#[test]
fn the_task_aware_encoder_is_lossless_at_the_state_dimension_and_beats_pca_below_it() {
    let d = Dir::new();
    d.create("linear.toml", LINEAR);
    for filter in ["nominal", "distortion-aware"] {
        for (objective, col) in [("control", "lqr_cost"), ("state", "state_mse")] {
            let sets = [format!("filter.model={filter}"), format!("task.objective={objective}")];
            let out = d
                .isac(&[
                    "predict",
                    "linear.toml",
                    "--out",
                    "p",
                    "-q",
                    "--set",
                    &sets[0],
                    "--set",
                    &sets[1],
                ])
                .ok();
            let listing = &out.stdout;
            assert!(listing.contains("task predicted obs=12 comp=3"), "{listing}");
            let rows = d.csv("p/linear_predicted.csv");
            assert!(rows.iter().all(|r| r["mode"] == "predicted"));
            let value = |method: &str, k: &str| {
                let r = rows
                    .iter()
                    .find(|r| r["method"] == method && r["comp_dims"] == k)
                    .unwrap();
                num(r, col)
            };
            let uc = value("uc", "12");
            for k in 1..=5 {
                let (task, pca) = (value("task", &k.to_string()), value("pca", &k.to_string()));
                if k >= 4 {
                    assert!(
                        (task - uc).abs() <= 1e-9 * uc,
                        "{filter} {objective} k={k}: task {task} vs uc {uc}"
                    );
                } else {
                    assert!(task < pca, "{filter} {objective} k={k}: task {task} vs pca {pca}");
                    assert!(task > uc, "{filter} {objective} k={k}: lossy below N_x");
                }
            }
        }
    }
}

#[test]
fn offline_points_are_driven_by_the_uncompressed_filter_whatever_the_filter_model() {
    // Offline, the loop runs on the uncompressed filter; only the second
    // filter, fed y^, is told about compression. So the loop, and with it
    // y and the recon error, is the same under either filter model.
    let d = Dir::new();
    let text = edit(
        LINEAR,
        "modes = [\"online\", \"predicted\"]\nobs_dims = [12]\ncomp_dims",
        "modes = [\"online\", \"offline\"]\nobs_dims = [12]\ncomp_dims",
    );
    d.create("linear.toml", &text);
    let recon = |filter: &str| {
        let set = format!("filter.model={filter}");
        d.isac(&["run", "linear.toml", "--out", filter, "-q", "--set", &set])
            .ok();
        let rows = d.csv(&format!("{filter}/linear.csv"));
        (1..=5)
            .map(|k| at(&rows, "pca", "offline", "12", &k.to_string(), "recon_mse"))
            .collect::<Vec<f64>>()
    };
    let (nominal, aware) = (recon("nominal"), recon("distortion-aware"));
    assert_eq!(nominal, aware);
    // Online, the aware filter changes the loop (and stabilises PCA at k = 2).
    let rows = d.csv("distortion-aware/linear.csv");
    let nominal_rows = d.csv("nominal/linear.csv");
    assert!(
        at(&rows, "pca", "online", "12", "2", "lqr_cost") < at(&nominal_rows, "pca", "online", "12", "2", "lqr_cost")
    );
}
