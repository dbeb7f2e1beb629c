//! Resume and interruptions: a sweep killed at any moment, or stopped by
//! Ctrl-C, resumes to the uninterrupted rows; edited, truncated and foreign
//! results files are detected; resumed and merged runs keep every row.

use crate::util::*;

#[test]
fn a_sweep_killed_at_any_moment_resumes_to_the_uninterrupted_rows() {
    let d = Dir::new();
    d.create("many.toml", MANY);
    let args = ["run", "many.toml", "--out", "out", "--threads", "1", "-q"];
    d.isac(&["run", "many.toml", "--out", "whole", "-q"]).ok();
    let whole = d.rows("whole/many.csv");
    assert_eq!(whole.len(), 1 + 15 + 48);
    let csv = "out/many.csv";
    // Kill before any row, then after 5, 20 and 50 rows are in the file.
    for rows in [0, 5, 20, 50] {
        let mut child = d.isac(&args).spawn();
        let started = std::time::Instant::now();
        while d.line_count(csv) < rows + 1 && started.elapsed().as_secs() < 60 {
            if rows == 0 && started.elapsed().as_millis() > 30 {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
        child.kill(); // SIGKILL
        let status = child.wait().status;
        let kept = d.line_count(csv);
        if status.success() {
            continue; // finished before the kill landed
        }
        assert!(kept <= whole.len(), "{kept}");
        // Every line in the file is whole: it parses back on resume.
        let log = d.isac(&args).ok().stderr;
        assert!(!log.contains("panicked"), "{log}");
        assert_eq!(d.rows(csv), whole, "killed after {rows} rows");
        d.remove(csv);
    }
    // A completed file is left alone by a rerun.
    d.isac(&args).ok();
    let before = d.read_bytes(csv);
    let out = d.isac(&["run", "many.toml", "--out", "out", "--threads", "1"]).ok();
    assert!(out.stderr.contains("already in"), "nothing to do: {out}");
    assert_eq!(d.read_bytes(csv), before);
}

#[test]
fn edited_truncated_and_foreign_results_files_are_detected() {
    let d = Dir::new();
    d.create("small.toml", SMALL);
    d.isac(&["run", "small.toml", "--out", "o", "-q"]).ok();
    let csv = "o/small.csv";
    let good = d.read(csv);
    let expect_refused = |text: &str, needle: &str| {
        d.create(csv, text);
        let out = d.isac(&["run", "small.toml", "--out", "o"]).output();
        let err = &out.stderr;
        assert_eq!(out.code(), Some(2), "{needle}: {out}");
        assert_eq!(err.trim_end().lines().count(), 1, "{out}");
        assert!(
            err.contains("o/small.csv: line") && err.contains(needle),
            "{needle}: {out}"
        );
        assert_eq!(d.read(csv), text, "the file is left as it was");
    };
    // A metric edited by hand.
    let lines: Vec<&str> = good.lines().collect();
    let mut fields: Vec<String> = lines[3].split(',').map(String::from).collect();
    fields[11] = format!("{}1", fields[11]);
    let mut edited: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    edited[3] = fields.join(",");
    expect_refused(&(edited.join("\n") + "\n"), "edited by hand");
    // A row that does not parse.
    let garbled = good.replacen("\nsmall,", "\nsmall,x,", 1);
    assert_ne!(garbled, good, "the edit changed the file");
    expect_refused(&garbled, "line 2");
    // A row repeated.
    expect_refused(&format!("{good}{}\n", lines[1]), "repeats line 2");
    // Rows of another config: refused, --fresh replaces them.
    d.create(csv, &good);
    let out = d.isac(&["run", "small.toml", "--out", "o", "--set", "seed=4"]).fails();
    assert!(out.stderr.contains("another config"), "{out}");
    assert_eq!(d.read(csv), good);
    d.isac(&["run", "small.toml", "--out", "o", "--set", "seed=4", "--fresh", "-q"])
        .ok();
    assert_ne!(d.read(csv), good);
    // A file cut mid-row: reported, and its points recomputed.
    d.isac(&["run", "small.toml", "--out", "o", "--fresh", "-q"]).ok();
    let cut = &good[..good.len() - 40];
    d.create(csv, cut);
    let log = d.isac(&["run", "small.toml", "--out", "o"]).ok().stderr;
    assert!(log.contains("was cut off"), "{log}");
    assert_eq!(d.rows(csv), {
        d.create("good.csv", &good);
        d.rows("good.csv")
    });
    // Not a results file at all.
    d.create(csv, "precious");
    let out = d.isac(&["run", "small.toml", "--out", "o"]).fails();
    assert!(out.stderr.contains("header differs"), "{out}");
    assert_eq!(d.read(csv), "precious");
}

#[test]
fn ctrl_c_stops_after_the_points_in_flight_and_says_how_to_resume() {
    let d = Dir::new();
    d.create("many.toml", MANY);
    d.isac(&["run", "many.toml", "--out", "whole", "-q"]).ok();
    let csv = "out/many.csv";
    let child = d.isac(&["run", "many.toml", "--out", "out", "--threads", "1"]).spawn();
    let started = std::time::Instant::now();
    while d.line_count(csv) < 6 && started.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
    // SAFETY: kill(2) on our own child's pid; no memory is involved.
    let sent = unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) };
    assert_eq!(sent, 0, "SIGINT delivered");
    let out = child.wait();
    assert_eq!(out.code(), Some(130), "{out}");
    assert!(out.stderr.contains("rerun the same command"), "{out}");
    let kept = d.line_count(csv);
    assert!(kept < 1 + 63, "stopped early: {kept} lines");
    d.isac(&["run", "many.toml", "--out", "out", "-q"]).ok();
    assert_eq!(d.rows(csv), d.rows("whole/many.csv"));
}

#[test]
fn resumed_and_merged_runs_keep_every_row_and_outlook() {
    let d = Dir::new();
    // A greedy search cut inside its rows is run again; a budget it does
    // not report is refused.
    d.create("sharded.toml", SHARDED);
    d.isac(&["run", "sharded.toml", "--out", "w", "-q"]).ok();
    let whole = d.rows("w/sharded.csv");
    let text = d.read("w/sharded.csv");
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines.last().unwrap().contains(",greedy,"), "greedy rows come last");
    d.create("w/sharded.csv", lines[..lines.len() - 1].join("\n") + "\n");
    d.isac(&["run", "sharded.toml", "--out", "w", "-q"]).ok();
    assert_eq!(d.rows("w/sharded.csv"), whole);
    let out = d
        .isac(&["run", "sharded.toml", "--out", "w", "--set", "sweep.3.budgets=[2]"])
        .fails();
    assert!(out.stderr.contains("does not reach"), "{out}");

    // Predicted rows read back are predicted again: the manifest keeps
    // their outlook after a resume and after a merge.
    d.create("linear.toml", LINEAR);
    let has_outlooks = |name: &str| {
        let m = d.manifest(name);
        let predicted: Vec<usize> = (0..point_count(&m))
            .filter(|&i| point_kind(&m, i).1 == "predicted")
            .collect();
        assert_eq!(predicted.len(), 11);
        predicted.iter().all(|&i| spectral_radius(&m, i).is_some())
    };
    d.isac(&["run", "linear.toml", "--out", "l", "-q"]).ok();
    let all = d.rows("l/linear.csv");
    let text = d.read("l/linear.csv");
    let head: Vec<&str> = text.lines().take(12).collect();
    d.create("l/linear.csv", head.join("\n") + "\n");
    d.isac(&["run", "linear.toml", "--out", "l", "-q"]).ok();
    assert_eq!(d.rows("l/linear.csv"), all);
    assert!(has_outlooks("l/linear.json"), "after a resume");
    for i in 1..=2 {
        let shard = format!("{i}/2");
        d.isac(&["run", "linear.toml", "--out", "s", "--shard", &shard, "-q"])
            .ok();
    }
    d.isac(&["merge", "s/linear"]).ok();
    assert_eq!(d.rows("s/linear.csv"), all);
    assert!(has_outlooks("s/linear.json"), "after a merge");

    // A resumed run's manifest keeps the records of the models behind the
    // rows it kept: the k = 2 model is not trained again (its rows are
    // kept), and its fit is listed as the first run trained it.
    d.create("ae.toml", SMALL_AE);
    d.isac(&["run", "ae.toml", "--out", "a", "--cache", "c1", "-q"]).ok();
    let fits = |name: &str| -> Vec<(usize, String, usize, f64)> {
        d.manifest(name)
            .fits
            .iter()
            .map(|f| {
                let t = f.training.as_ref().expect("a trained model");
                let status = format!("{:?}", f.cache.as_ref().expect("a cache record").status);
                (f.key.comp_dim, status, t.epochs_run, t.best_validation_mse)
            })
            .collect()
    };
    let whole_fits = fits("a/small_ae.json");
    assert_eq!(whole_fits.iter().map(|f| f.0).collect::<Vec<_>>(), vec![2, 4]);
    let text = d.read("a/small_ae.csv");
    let comp = column(&text, "comp_dims");
    let kept: Vec<&str> = text
        .lines()
        .enumerate()
        .filter(|(i, l)| *i == 0 || l.split(',').nth(comp) == Some("2"))
        .map(|(_, l)| l)
        .collect();
    assert_eq!(kept.len(), 3, "{kept:?}");
    d.create("a/small_ae.csv", kept.join("\n") + "\n");
    let out = d.isac(&["run", "ae.toml", "--out", "a", "--cache", "c2"]).ok();
    assert!(out.stderr.contains("trained ae sensor=0 obs=8 comp=4"), "{out}");
    assert!(
        !out.stderr.contains("comp=2"),
        "the kept rows' model is not needed: {out}"
    );
    assert_eq!(fits("a/small_ae.json"), whole_fits);
}
