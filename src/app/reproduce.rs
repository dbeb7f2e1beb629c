//! `isac reproduce`: every config of a folder, then the figures, and the
//! wall time.

use std::path::{Path, PathBuf};

use clap::Args;

use crate::app::run::{self, run_all};
use crate::app::ModelArgs;
use crate::base::error::{Error, Result};
use crate::base::interrupt;
use crate::base::progress::Progress;
use crate::compress::autoencoder;
use crate::config;
use crate::output::plot;

/// Arguments of `isac reproduce`.
#[derive(Debug, Args)]
pub struct ReproduceArgs {
    /// Folder of configs: every `*.toml` in it and its subfolders (only in it
    /// with `--paper`) is run, in path order.
    #[arg(long, default_value = "configs", value_name = "DIR")]
    pub configs: PathBuf,
    /// Output folder (figures go to DIR/figures).
    #[arg(long, default_value = "results", value_name = "DIR")]
    pub out: PathBuf,
    /// The model cache.
    #[command(flatten)]
    pub models: ModelArgs,
    /// Recompute every point (default: keep the rows already in the results files).
    #[arg(long)]
    pub fresh: bool,
    /// Only the configs directly in the configs folder, not its subfolders
    /// (in `configs/`: the paper's Figs. 3-7 and Table I).
    #[arg(long)]
    pub paper: bool,
}

/// The log `isac reproduce` writes beside the results.
pub const LOG: &str = "reproduce.log";

/// `isac reproduce`: every config of a folder, then the figures, and the wall time.
pub fn command(args: &ReproduceArgs, progress: &Progress) -> Result<()> {
    interrupt::install();
    let started = std::time::Instant::now();
    let files = config_files(&args.configs, !args.paper)?;
    let exps = files.iter().map(|p| config::load(p, &[])).collect::<Result<Vec<_>>>()?;
    let opts = run::RunOptions {
        shard: None,
        fresh: args.fresh,
        rounds: false,
    };
    let ran = run_all(&exps, &args.out, &args.models, opts, progress)?;
    let reports: Vec<(&config::Experiment, &run::RunReport)> = exps
        .iter()
        .zip(&ran)
        .filter_map(|(e, r)| r.sweep.as_ref().map(|s| (e, s)))
        .collect();
    let figures = args.out.join("figures");
    plot::run(&args.out, &figures, &|m| progress.log(m))?;
    let total = started.elapsed().as_secs_f64();
    let all: Vec<Training> = reports.iter().flat_map(|(e, r)| trained(e, r)).collect();
    // fold from +0.0: an empty f64 `sum` is -0.0, which would print as "-0.0 s".
    let total_of = |v: &mut dyn Iterator<Item = f64>| v.fold(0.0, |a, b| a + b);
    let recording = total_of(&mut reports.iter().map(|(_, r)| r.recording_seconds));
    // A row shared with an earlier config counts where it was evaluated.
    let evaluating = total_of(&mut reports.iter().flat_map(|(_, r)| &r.results).map(|r| r.seconds))
        - total_of(&mut reports.iter().map(|(_, r)| r.shared.1));
    let models = |t: &[Training]| {
        format!(
            "{} models trained in {:.1} s ({:.1} TFLOP)",
            t.len(),
            total_of(&mut t.iter().map(|t| t.seconds)),
            total_of(&mut t.iter().map(|t| t.flops)) / 1e12
        )
    };
    let last = format!(
        "reproduced {} configs in {total:.1} s: {}, recordings {recording:.1} s, \
         point evaluations {evaluating:.1} s (summed over threads); figures in {}",
        exps.len(),
        models(&all),
        figures.display()
    );
    let mut log = header(args, &files);
    for (e, r) in &reports {
        log.push_str(&format!(
            "{}: {} points in {:.1} s, {}, {} rows kept from the results file, {} shared with an earlier config\n",
            r.name,
            r.results.len(),
            r.total_seconds,
            models(&trained(e, r)),
            r.reused,
            r.shared.0
        ));
    }
    log.push_str(&last);
    log.push('\n');
    crate::base::files::write_atomic(&args.out.join(LOG), log.as_bytes())?;
    println!("{last}");
    Ok(())
}

/// One model a run trained: its training's seconds (trainings side by side
/// each count their own) and floating-point operations.
struct Training {
    seconds: f64,
    flops: f64,
}

/// The models `report`'s run of `exp` trained (not read from the cache).
fn trained(exp: &config::Experiment, report: &run::RunReport) -> Vec<Training> {
    report
        .fits
        .iter()
        .filter(|f| f.cache.as_ref().is_some_and(|c| !c.loaded()))
        .filter_map(|f| {
            let t = f.training.as_ref()?;
            let (obs, k) = (f.key.obs_dims[f.key.sensor], f.key.comp_dim);
            Some(Training {
                seconds: t.seconds,
                flops: autoencoder::training_flops(obs, k, &exp.raw.autoencoder.hidden, t),
            })
        })
        .collect()
}

/// The log's header: the command, the CPU and its code paths, the commit.
fn header(args: &ReproduceArgs, files: &[PathBuf]) -> String {
    let cpu = crate::experiment::provenance::CpuRecord::this();
    let mut command = format!(
        "isac reproduce --configs {} --out {}",
        args.configs.display(),
        args.out.display()
    );
    for (on, flag) in [
        (args.paper, "--paper"),
        (args.fresh, "--fresh"),
        (args.models.no_cache, "--no-cache"),
    ] {
        if on {
            command.push(' ');
            command.push_str(flag);
        }
    }
    if let Some(c) = &args.models.cache {
        command.push_str(&format!(" --cache {}", c.display()));
    }
    let gemm = if autoencoder::gemm_runs_avx512() {
        "avx512f"
    } else {
        "avx2 or narrower"
    };
    format!(
        "# experiment: {command} ({} configs)\n# cpu: {}, {} (features {}; loop kernels and noise {}; gemm's kernels {gemm}); {} threads\n\
         # commit: {} (isac {})\n",
        files.len(),
        cpu.model,
        crate::base::isa::cpu_family_model(),
        cpu.features.join(" "),
        cpu.simd,
        rayon::current_num_threads(),
        env!("ISAC_GIT_COMMIT"),
        env!("CARGO_PKG_VERSION")
    )
}

/// Every `*.toml` in `dir` and, with `subfolders`, in its subfolders (one
/// level), in path order: the configs `isac reproduce` runs.
pub fn config_files(dir: &Path, subfolders: bool) -> Result<Vec<PathBuf>> {
    let list = |d: &Path| -> Result<Vec<PathBuf>> {
        Ok(std::fs::read_dir(d)
            .map_err(|e| Error::io(d, "cannot list configs", e))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .collect())
    };
    let mut files = Vec::new();
    for p in list(dir)? {
        if p.is_dir() && subfolders {
            files.extend(
                list(&p)?
                    .into_iter()
                    .filter(|q| q.extension().is_some_and(|x| x == "toml")),
            );
        } else if p.extension().is_some_and(|x| x == "toml") {
            files.push(p);
        }
    }
    files.sort();
    Ok(files)
}
