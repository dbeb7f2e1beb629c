//! `isac plot`: the paper's figures (and the beyond-the-paper ones) from a
//! results folder, with the paper's values overlaid.

use std::path::PathBuf;

use clap::Args;

use crate::app::print;
use crate::base::error::{Error, Result};
use crate::base::progress::Progress;
use crate::output::plot;

/// Arguments of `isac plot`.
#[derive(Debug, Args)]
pub struct PlotArgs {
    /// Folder with fig3.csv ... fig7.csv.
    #[arg(default_value = "results", value_name = "RESULTS_DIR")]
    pub results: PathBuf,
    /// Output folder (default: RESULTS_DIR/figures).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// `isac plot`: draws every figure the folder's results allow; Table I is
/// printed as well as written (not with `--quiet`, which prints nothing
/// but errors).
pub fn command(args: &PlotArgs, progress: &Progress) -> Result<()> {
    let out = args.out.clone().unwrap_or_else(|| args.results.join("figures"));
    let written = plot::run(&args.results, &out, &|m| progress.log(m))?;
    if progress.quiet() {
        return Ok(());
    }
    if let Some(table) = written.iter().find(|p| p.extension().is_some_and(|e| e == "txt")) {
        print(&std::fs::read_to_string(table).map_err(|e| Error::io(table, "cannot read", e))?);
    }
    Ok(())
}
