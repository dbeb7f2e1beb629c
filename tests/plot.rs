//! Figures: `isac reproduce` runs every config, then `isac plot` draws them.

use crate::util::*;

#[test]
fn reproduce_runs_every_config_then_draws_the_figures() {
    let d = Dir::new();
    // A small Fig. 3 (one sensor, comp dims 1..5) and a small Fig. 6.
    let fig3 = edit(SMALL, "name = \"small\"", "name = \"fig3\"");
    let fig3 = edit(&fig3, "obs_dims = [2, 8]", "obs_dims = [1, 2, 3, 4, 5, 6, 8]");
    let fig3 = edit(&fig3, "comp_dims = [2, 4]", "comp_dims = [1, 2, 3, 4, 5]");
    d.create("cfg/fig3.toml", &fig3);
    let fig6 = edit(TWO_SENSORS, "name = \"split\"", "name = \"fig6\"");
    let fig6 = edit(
        &fig6,
        "budgets = [3, 6]",
        "allocations = [[1, 5], [2, 4], [3, 3], [4, 2], [5, 1]]",
    );
    d.create("cfg/fig6.toml", &fig6);
    let out = d
        .isac(&["reproduce", "--configs", "cfg", "--out", "res", "--no-cache"])
        .ok();
    assert!(out.stdout.starts_with("reproduced 2 configs in "), "{out}");
    assert_eq!(d.csv("res/fig3.csv").len(), 7 + 10);
    // The log: the command, the CPU and the commit, a line per config, and
    // the closing line the command printed.
    let log = d.read("res/reproduce.log");
    let lines: Vec<&str> = log.lines().collect();
    assert!(
        lines[0].starts_with("# experiment: isac reproduce --configs cfg --out res --no-cache (2 configs)"),
        "{log}"
    );
    assert!(lines[1].starts_with("# cpu: ") && lines[1].contains("threads"), "{log}");
    assert!(lines[2].starts_with("# commit: "), "{log}");
    assert!(
        lines[3].starts_with("fig3: 17 points in ") && lines[4].starts_with("fig6: "),
        "{log}"
    );
    // Neither trains an autoencoder.
    assert!(lines[3].contains(", 0 models trained in 0.0 s (0.0 TFLOP), "), "{log}");
    assert!(
        out.stdout
            .contains(": 0 models trained in 0.0 s (0.0 TFLOP), recordings "),
        "{out}"
    );
    assert_eq!(lines.last().copied(), out.stdout.lines().last(), "{log}");
    for fig in ["fig3", "fig6"] {
        let png = d.read_bytes(&format!("res/figures/{fig}.png"));
        assert_eq!(&png[1..4], b"PNG", "{fig}.png is a PNG");
        let svg = d.read(&format!("res/figures/{fig}.svg"));
        assert!(svg.starts_with("<svg"), "{fig}.svg");
        // Our series and the paper's both appear, told apart in the legend.
        assert!(svg.contains("pca-online (isac)") || svg.contains("pca (isac)"), "{fig}");
        assert!(svg.contains("(paper)"), "{fig}: the paper's values are overlaid");
    }
    assert!(!d.exists("res/figures/fig4.png"), "no fig4.csv, no fig4");
    // --paper runs the configs of the folder itself, not of its subfolders.
    d.create(
        "cfg/beyond/fig4.toml",
        edit(SMALL, "name = \"small\"", "name = \"fig4\""),
    );
    let out = d
        .isac(&["reproduce", "--configs", "cfg", "--out", "res", "--no-cache", "--paper"])
        .ok();
    assert!(out.stdout.starts_with("reproduced 2 configs in "), "{out}");
    assert!(!d.exists("res/fig4.csv"), "--paper leaves cfg/beyond/ out");
    // A missing results folder skips every figure, saying which file is missing.
    let out = d.isac(&["plot", "nowhere"]).ok(); // missing figures are skipped, not fatal
    assert!(out.stderr.contains("nowhere/fig3.csv: not found"), "{out}");
}

#[test]
fn the_committed_figures_are_what_isac_plot_draws_from_the_committed_results() {
    // Every file of results/figures (SVG and the tables byte for byte, PNG
    // at the same size), and no figure missing; the two-sensor bits figure
    // draws its three kinds of choice.
    let root = Dir::repo();
    let out = Dir::new();
    root.isac(&["plot", "results", "--out", out.path().to_str().unwrap()])
        .ok();
    let (mut committed, mut drawn) = (root.list("results/figures"), out.list("."));
    committed.sort();
    drawn.sort();
    let names = |files: &[std::path::PathBuf]| -> Vec<String> {
        files
            .iter()
            .map(|f| f.file_name().unwrap().to_str().unwrap().to_string())
            .collect()
    };
    assert_eq!(names(&committed), names(&drawn));
    for (a, b) in committed.iter().zip(&drawn) {
        let (x, y) = (std::fs::read(a).unwrap(), std::fs::read(b).unwrap());
        if a.extension().is_some_and(|e| e == "png") {
            // The pixels come from the same drawing as the SVG's; only the
            // size (the PNG header's width and height) is held, so that a
            // last-bit difference in rasterising text cannot fail CI.
            assert_eq!(&x[..24], &y[..24], "{}: another PNG header", a.display());
        } else {
            assert!(x == y, "{} differs", a.display());
        }
    }
    let svg = root.read("results/figures/bits_alloc.svg");
    for series in ["sensor 1 only", "sensor 2 only", "both sensors", "uc-unquantised"] {
        assert!(svg.contains(series), "bits_alloc.svg lacks {series}");
    }
}
