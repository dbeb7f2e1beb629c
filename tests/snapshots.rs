//! Snapshots of what a person reads: `isac check` listings of committed
//! configs, an `isac predict` table, and the manifest of a small run (the
//! error lines of bad input are snapshotted in `bad_input`). The accepted
//! snapshots are in tests/snapshots/; a change shows as a diff there.

use crate::util::*;

#[test]
fn check_lists_the_points_of_fig3() {
    let out = Dir::repo().isac(&["check", "configs/fig3.toml", "--threads", "2"]).ok();
    insta::assert_snapshot!("check_fig3", out.stdout);
}

#[test]
fn check_lists_the_points_and_shards_of_fig7() {
    let out = Dir::repo()
        .isac(&["check", "configs/fig7.toml", "--shards", "4", "--threads", "2"])
        .ok();
    insta::assert_snapshot!("check_fig7_shards_4", out.stdout);
}

#[test]
fn predict_prints_a_table_of_predicted_points() {
    let d = Dir::new();
    d.create("linear.toml", LINEAR);
    let out = d.isac(&["predict", "linear.toml", "--out", "p", "-q"]).ok();
    snapshot_settings(&d).bind(|| insta::assert_snapshot!("predict_linear", out.stdout));
}

#[test]
fn the_manifest_of_a_small_run() {
    // SMALL at a quarter of its size: one sensor of 4 rows, 4 points.
    let d = Dir::new();
    let text = edit(SMALL, "obs_dim = 8", "obs_dim = 4");
    let text = edit(&text, "obs_dims = [2, 8]", "obs_dims = [2, 4]");
    let text = edit(&text, "obs_dims = [8]", "obs_dims = [4]");
    let text = edit(&text, "comp_dims = [2, 4]", "comp_dims = [2]");
    d.create("small.toml", &text);
    d.isac(&[
        "run",
        "small.toml",
        "--out",
        "o",
        "-q",
        "--set",
        "simulation.train_rounds=10",
        "--set",
        "simulation.test_rounds=5",
        "--set",
        "simulation.steps=20",
        "--threads",
        "2",
    ])
    .ok();
    let m = d.manifest("o/small.json");
    assert_eq!(point_count(&m), 4);
    manifest_snapshot_settings(&d).bind(|| insta::assert_json_snapshot!("small_manifest", m));
}
