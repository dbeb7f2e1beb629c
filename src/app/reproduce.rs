//! `isac reproduce`: every config of a folder, then the figures, and the
//! wall time.

use std::path::{Path, PathBuf};

use clap::Args;

use crate::app::run::{self, run_all};
use crate::app::ModelArgs;
use crate::base::error::{Error, Result};
use crate::base::interrupt;
use crate::base::progress::Progress;
use crate::config;
use crate::output::plot;

/// Arguments of `isac reproduce`.
#[derive(Debug, Args)]
pub struct ReproduceArgs {
    /// Folder of configs: every `*.toml` in it and its subfolders is run, in path order.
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
}

/// `isac reproduce`: every config of a folder, then the figures, and the wall time.
pub fn command(args: &ReproduceArgs, progress: &Progress) -> Result<()> {
    interrupt::install();
    let started = std::time::Instant::now();
    let files = config_files(&args.configs)?;
    let exps = files.iter().map(|p| config::load(p, &[])).collect::<Result<Vec<_>>>()?;
    let opts = run::RunOptions {
        shard: None,
        fresh: args.fresh,
        rounds: false,
    };
    let ran = run_all(&exps, &args.out, &args.models, opts, progress)?;
    let reports: Vec<&run::RunReport> = ran.iter().filter_map(|r| r.sweep.as_ref()).collect();
    let figures = args.out.join("figures");
    plot::run(&args.out, &figures, &|m| progress.log(m))?;
    let total = started.elapsed().as_secs_f64();
    let trained: Vec<f64> = reports
        .iter()
        .flat_map(|r| &r.fits)
        .filter(|f| f.cache.as_ref().is_some_and(|c| !c.loaded()))
        .filter_map(|f| f.training.as_ref().map(|t| t.seconds))
        .collect();
    // fold from +0.0: an empty f64 `sum` is -0.0, which would print as "-0.0 s".
    let total_of = |v: &mut dyn Iterator<Item = f64>| v.fold(0.0, |a, b| a + b);
    let recording = total_of(&mut reports.iter().map(|r| r.recording_seconds));
    let evaluating = total_of(&mut reports.iter().flat_map(|r| &r.results).map(|r| r.seconds));
    println!(
        "reproduced {} configs in {total:.1} s: {} models trained in {:.1} s, recordings {recording:.1} s, \
         point evaluations {evaluating:.1} s (summed over threads); figures in {}",
        exps.len(),
        trained.len(),
        total_of(&mut trained.iter().copied()),
        figures.display()
    );
    Ok(())
}

/// Every `*.toml` in `dir` and in its subfolders (one level), in path
/// order: the configs `isac reproduce` runs.
pub fn config_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let list = |d: &Path| -> Result<Vec<PathBuf>> {
        Ok(std::fs::read_dir(d)
            .map_err(|e| Error::io(d, "cannot list configs", e))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .collect())
    };
    let mut files = Vec::new();
    for p in list(dir)? {
        if p.is_dir() {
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
