//! `isac check`: validates configs and prints their points, searches,
//! schedules, memory estimate and (with `--shards`) the shard split; runs
//! nothing.

use clap::Args;

use crate::app::{load_all, print, ConfigArgs};
use crate::base::error::{Error, Result};
use crate::base::point::join;
use crate::config::{self, points};
use crate::experiment::memory::{self, MemoryEstimate};
use crate::experiment::plan::{Plan, MAX_SHARDS};
use crate::experiment::schedule;

/// Arguments of `isac check`.
#[derive(Debug, Args)]
pub struct CheckArgs {
    /// Configs and overrides.
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Also print how the sweep splits into N shards (points and estimated cost per shard).
    #[arg(long, value_name = "N")]
    pub shards: Option<usize>,
}

/// `isac check`: validates the configs and prints their points (and shard split).
pub fn command(args: &CheckArgs) -> Result<()> {
    if let Some(n) = args.shards.filter(|&n| n == 0 || n > MAX_SHARDS) {
        return Err(Error::config(
            "--shards",
            "shards",
            format!("{n}: must be between 1 and {MAX_SHARDS}"),
        ));
    }
    for exp in load_all(&args.config)? {
        // The plant and sensors too: a plant the controller or the filter
        // cannot handle is bad input, found before any run.
        crate::system::System::build(&exp)?;
        let points = points::points(&exp);
        let mut text = format!("{} ({}): {} points\n", exp.name(), exp.source, points.len());
        for (i, p) in points.iter().enumerate() {
            text.push_str(&format!("  {i:>4}  {}\n", p.label()));
        }
        for g in points::allocation_searches(&exp) {
            text.push_str(&format!(
                "  {} {} {} obs={} budgets={}\n",
                g.kind.name(),
                g.method.name(),
                g.mode.name(),
                join(&g.obs_dims),
                join(&g.budgets)
            ));
        }
        for line in schedule::summary(&exp) {
            text.push_str(&format!("  {line}\n"));
        }
        let plan = Plan::new(&exp);
        let memory = MemoryEstimate::of(&exp, &plan, &vec![true; plan.units.len()], rayon::current_num_threads());
        memory.check(memory::machine_limit()?, &exp.source)?;
        text.push_str(&format!("  {}\n", memory.summary()));
        if let Some(n) = args.shards {
            text.push_str(&shard_summary(&exp, n));
        }
        print(&text);
    }
    Ok(())
}

/// How `exp`'s units split into `n` shards: per shard, its units, the
/// autoencoders it trains, and its share of the estimated work.
fn shard_summary(exp: &config::Experiment, n: usize) -> String {
    let plan = Plan::new(exp);
    let (shard_of, load, models) = plan.split(exp, n);
    let total: f64 = load.iter().sum();
    let longest = load.iter().copied().fold(0.0, f64::max);
    let mut text = format!(
        "  {n} shards (--shard I/{n}); the longest has {:.0}% of the estimated work (ideal {:.0}%):\n",
        100.0 * longest / total.max(f64::MIN_POSITIVE),
        100.0 / n as f64
    );
    for s in 0..n {
        let units = shard_of.iter().filter(|&&t| t == s).count();
        text.push_str(&format!(
            "    shard {}/{n}: {units} units, {} autoencoders to train, {:.1}% of the work\n",
            s + 1,
            models[s],
            100.0 * load[s] / total.max(f64::MIN_POSITIVE)
        ));
    }
    text
}
