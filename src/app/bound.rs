//! `isac bound`: the rate-cost bound of every config, printed at the
//! milestones and written ([`crate::experiment::bound`]).

use std::path::PathBuf;

use clap::Args;

use crate::app::{load_all, print, ConfigArgs};
use crate::base::error::{Error, Result};
use crate::base::point::join;
use crate::base::progress::Progress;

/// Arguments of `isac bound`.
#[derive(Debug, Args)]
pub struct BoundArgs {
    /// Configs and overrides.
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Output folder.
    #[arg(long, default_value = "out", value_name = "DIR")]
    pub out: PathBuf,
    /// Cost levels per curve, log-spaced from J_LQG (1 + 1e-3) to 3 J_LQG (at least 2).
    #[arg(long, default_value_t = 31, value_name = "N")]
    pub levels: usize,
}

/// `isac bound`: the rate-cost bound of every config, printed at the milestones and written.
pub fn command(args: &BoundArgs, progress: &Progress) -> Result<()> {
    if args.levels < 2 {
        return Err(Error::config(
            "--levels",
            "levels",
            format!("{}: a curve needs at least 2 cost levels", args.levels),
        ));
    }
    for exp in load_all(&args.config)? {
        let report = crate::experiment::bound::run(&exp, &args.out, args.levels)?;
        let m = &report.manifest;
        let mut text = format!(
            "{}: least bits per step at stationary cost J (any causal scheme)\n",
            exp.name()
        );
        text.push_str(&format!("  {:<16} {:>12}", "obs_dims", "J_LQG"));
        for ratio in crate::experiment::bound::MILESTONES {
            text.push_str(&format!(" {:>14}", format!("J={ratio:.2} J_LQG")));
        }
        text.push('\n');
        for c in &m.curves {
            text.push_str(&format!("  {:<16} {:>12.6}", join(&c.obs_dims), c.j_lqg));
            for ms in &c.milestones {
                text.push_str(&format!(" {:>14.3}", ms.bits_per_step));
            }
            text.push('\n');
        }
        for s in &m.skipped {
            text.push_str(&format!("  skipped {}\n", s.reason));
        }
        if !progress.quiet() {
            print(&text);
        }
        progress.log(&format!(
            "{}: {} curves in {:.2} s -> {}, {}",
            exp.name(),
            m.curves.len(),
            m.total_seconds,
            report.csv_path.display(),
            report.manifest_path.display()
        ));
    }
    Ok(())
}
