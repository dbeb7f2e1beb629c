//! The command line, one file per command: `isac run`, `check`, `merge`,
//! `plot`, `reproduce`, `bench`, `predict`, `bound`. Each file holds its
//! arguments and its `command`; this one parses and dispatches.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

use crate::base::error::{Error, Result};
use crate::base::progress::Progress;
use crate::config;

pub mod bench;
pub mod bound;
pub mod check;
pub mod merge;
pub mod plot;
pub mod predict;
pub mod reproduce;
pub mod run;

/// Observation compression in rate-limited closed-loop distributed ISAC:
/// simulate, compress, filter, control, and measure the three error levels.
#[derive(Debug, Parser)]
#[command(name = "isac", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
    /// Worker threads (default: all cores; also RAYON_NUM_THREADS).
    #[arg(long, global = true, value_name = "N")]
    pub threads: Option<usize>,
    /// Print nothing but errors.
    #[arg(long, short, global = true)]
    pub quiet: bool,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run experiments: writes OUT/<name>.csv (one row per point) and OUT/<name>.json (manifest).
    Run(run::RunArgs),
    /// Validate configs and print their expanded sweep points; runs nothing.
    Check(check::CheckArgs),
    /// Print closed-loop throughput (round-steps per second).
    Bench(bench::BenchArgs),
    /// Draw the paper's figures from results CSVs, with the paper's values overlaid.
    Plot(plot::PlotArgs),
    /// Regenerate everything: run every config in a folder, then draw the figures; prints the wall time.
    Reproduce(reproduce::ReproduceArgs),
    /// Join the shards OUT/<name>.shard-I-of-N.csv of a sweep into OUT/<name>.csv and OUT/<name>.json.
    Merge(merge::MergeArgs),
    /// Exact expected error levels of the linear points (uc, pca, task), no simulation:
    /// prints them and writes OUT/<name>_predicted.csv and .json (mode = predicted).
    Predict(predict::PredictArgs),
    /// The fewest bits per step at which any causal scheme reaches a stationary LQG cost
    /// (Tanaka, Esfahani & Mitter 2018): writes OUT/<name>_bound.csv and .json.
    Bound(bound::BoundArgs),
}

/// Where trained models are kept.
#[derive(Debug, Args)]
pub struct ModelArgs {
    /// Folder of trained models (default: $ISAC_CACHE, else .isac-cache).
    #[arg(long, value_name = "DIR", conflicts_with = "no_cache")]
    pub cache: Option<PathBuf>,
    /// Train every model, read and write no cache.
    #[arg(long)]
    pub no_cache: bool,
}

/// Config files and overrides.
#[derive(Debug, Args)]
pub struct ConfigArgs {
    /// Experiment config files (TOML).
    #[arg(required = true, value_name = "CONFIG")]
    pub configs: Vec<PathBuf>,
    /// Override a config key, e.g. --set plant.q_goal=1.0 or --set sensors.0.noise=10 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Only the points of these methods, e.g. --methods uc,pca (the others are left out).
    #[arg(long, value_delimiter = ',', value_name = "LIST")]
    pub methods: Vec<crate::base::point::Method>,
}

/// Executes a parsed command line: one function per command.
pub fn execute(cli: Cli) -> Result<()> {
    if let Some(n) = cli.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .map_err(|e| Error::config("--threads", "threads", e.to_string()))?;
    }
    crate::base::isa::check_env()?;
    let progress = Progress::new(cli.quiet);
    match cli.command {
        Command::Run(args) => run::command(&args, &progress),
        Command::Reproduce(args) => reproduce::command(&args, &progress),
        Command::Predict(args) => predict::command(&args, &progress),
        Command::Merge(args) => merge::command(&args, &progress),
        Command::Bound(args) => bound::command(&args, &progress),
        Command::Check(args) => check::command(&args),
        Command::Plot(args) => plot::command(&args, &progress),
        Command::Bench(args) => bench::command(&args),
    }
}

/// Writes `text` to stdout; a closed pipe (`isac check ... | head`) is not an error.
pub(crate) fn print(text: &str) {
    use std::io::Write;
    let _ = std::io::stdout().lock().write_all(text.as_bytes());
}

/// Loads every config of `args`, with its overrides and method filter.
pub(crate) fn load_all(args: &ConfigArgs) -> Result<Vec<config::Experiment>> {
    let mut exps = args
        .configs
        .iter()
        .map(|p| config::load(p, &args.set))
        .collect::<Result<Vec<_>>>()?;
    if !args.methods.is_empty() {
        let names: Vec<&str> = args.methods.iter().map(|m| m.name()).collect();
        for exp in &mut exps {
            exp.keep_methods(&args.methods);
            exp.overrides.push(format!("--methods {}", names.join(",")));
        }
    }
    Ok(exps)
}
