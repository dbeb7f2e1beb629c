//! Shards and merge: sharded runs (by I/N and as SLURM array tasks) merge
//! into the unsharded rows; missing and foreign shards are named; the
//! committed sbatch scripts work.

use crate::util::*;

#[test]
fn shards_merge_into_the_unsharded_rows_and_missing_shards_are_named() {
    let d = Dir::new();
    d.create("sharded.toml", SHARDED);
    for noise in ["true", "false"] {
        let set = format!("simulation.common_noise={noise}");
        let run = |extra: &[&str], env: &[(&str, &str)]| {
            let mut args = vec!["run", "sharded.toml", "--set", &set, "-q"];
            args.extend(extra);
            d.isac(&args).envs(env).ok()
        };
        run(&["--out", "whole", "--fresh"], &[]);
        let whole = d.rows("whole/sharded.csv");
        assert!(whole.len() > 20, "{}", whole.len());
        assert!(whole.iter().any(|r| r.contains(",greedy,")));
        assert!(
            whole.iter().filter(|r| r.contains(",lqr_cost")).count() >= 4,
            "best splits marked"
        );
        // Shards 1/3 and 3/3 by I/N, shard 2/3 as a SLURM task of --array=5-7.
        let _ = std::fs::remove_dir_all(d.join("parts"));
        run(&["--out", "parts", "--shard", "1/3", "--threads", "1"], &[]);
        run(
            &["--out", "parts", "--shard", "slurm"],
            &[
                ("SLURM_ARRAY_TASK_ID", "6"),
                ("SLURM_ARRAY_TASK_MIN", "5"),
                ("SLURM_ARRAY_TASK_COUNT", "3"),
            ],
        );
        run(&["--out", "parts", "--shard", "3/3"], &[]);
        let sizes: Vec<usize> = (1..=3)
            .map(|i| d.rows(&format!("parts/sharded.shard-{i}-of-3.csv")).len() - 1)
            .collect();
        assert!(sizes.iter().all(|&n| n > 0), "every shard has work: {sizes:?}");
        d.isac(&["merge", "parts/sharded"]).ok();
        assert_eq!(d.rows("parts/sharded.csv"), whole, "common_noise={noise}");
        assert_eq!(point_count(&d.manifest("parts/sharded.json")), whole.len() - 1);
    }
    // Points draw their own noise when common_noise = false: rows differ.
    let own_noise = d.rows("whole/sharded.csv");
    d.isac(&["run", "sharded.toml", "--out", "c", "-q"]).ok();
    assert_ne!(d.rows("c/sharded.csv")[1], own_noise[1]);

    // A missing shard, and its points, are named; nothing is written.
    d.remove("parts/sharded.csv");
    d.rename("parts/sharded.shard-2-of-3.csv", "sharded.shard-2-of-3.csv");
    let out = d.isac(&["merge", "parts/sharded"]).fails();
    let err = &out.stderr;
    assert_eq!(err.trim_end().lines().count(), 1, "{out}");
    assert!(err.contains("missing shards: sharded.shard-2-of-3"), "{out}");
    assert!(err.contains("pca "), "names the missing points: {out}");
    assert!(!d.exists("parts/sharded.csv"));
    // A shard of another config is refused.
    d.isac(&[
        "run",
        "sharded.toml",
        "--out",
        "parts",
        "--shard",
        "2/3",
        "--set",
        "seed=7",
        "-q",
    ])
    .ok();
    let out = d.isac(&["merge", "parts/sharded"]).fails();
    assert!(out.stderr.contains("different config"), "{out}");
    // A bad --shard is an input error.
    d.isac(&["run", "sharded.toml", "--shard", "4/3"]).fails();
    let out = d.isac(&["run", "sharded.toml", "--shard", "slurm"]).output();
    assert!(out.stderr.contains("SLURM_ARRAY_TASK_ID: is not set"), "{out}");
}

#[test]
fn the_committed_sbatch_scripts_run_a_sharded_sweep_and_merge_it() {
    // configs/slurm/*.sbatch run under bash as SLURM would run them: one
    // process per array task with the array's variables set.
    let root = Dir::repo();
    let d = Dir::new();
    d.create("sharded.toml", SHARDED);
    let bin = env!("CARGO_BIN_EXE_isac");
    for task in 0..4 {
        d.command("bash")
            .arg(root.join("configs/slurm/sweep.sbatch"))
            .args(["sharded.toml", "out"])
            .env("ISAC", bin)
            .env("ISAC_CACHE", d.join("cache"))
            .env("SLURM_ARRAY_TASK_ID", task.to_string())
            .env("SLURM_ARRAY_TASK_MIN", "0")
            .env("SLURM_ARRAY_TASK_COUNT", "4")
            .env("SLURM_CPUS_PER_TASK", "1")
            .ok();
    }
    d.command("bash")
        .arg(root.join("configs/slurm/merge.sbatch"))
        .arg("out/sharded")
        .env("ISAC", bin)
        .ok();
    d.isac(&["run", "sharded.toml", "--out", "whole", "-q"]).ok();
    assert_eq!(d.rows("out/sharded.csv"), d.rows("whole/sharded.csv"));
}
