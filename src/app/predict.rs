//! `isac predict`: the exact expected error levels of every linear point,
//! printed and written (mode `predicted`), no simulation.

use std::path::PathBuf;

use clap::Args;

use crate::app::run::{self, run_all};
use crate::app::{load_all, print, ConfigArgs, ModelArgs};
use crate::base::error::Result;
use crate::base::progress::Progress;
use crate::config;
use crate::experiment::schedule;

/// Arguments of `isac predict`.
#[derive(Debug, Args)]
pub struct PredictArgs {
    /// Configs and overrides.
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Output folder (gitignored by default; the committed reference results in
    /// results/ are written by `isac reproduce`).
    #[arg(long, default_value = "out", value_name = "DIR")]
    pub out: PathBuf,
}

/// `isac predict`: the exact levels of every linear point, printed and written.
pub fn command(args: &PredictArgs, progress: &Progress) -> Result<()> {
    let loaded = load_all(&args.config)?;
    for exp in &loaded {
        exp.require_linear_sensors("isac predict")?;
    }
    let exps: Vec<config::Experiment> = loaded.iter().map(|e| e.predicted()).collect();
    let opts = run::RunOptions {
        shard: None,
        fresh: true,
        rounds: false,
    };
    let models = ModelArgs {
        cache: None,
        no_cache: true,
    };
    let ran = run_all(&exps, &args.out, &models, opts, progress)?;
    for (exp, ran) in exps.iter().zip(&ran) {
        if let Some(report) = &ran.schedule {
            print(&schedule::table(&report.rows));
        }
        let Some(report) = &ran.sweep else {
            continue;
        };
        let mut text = format!(
            "{}: {} predicted points\n  {:<36} {:>14} {:>14} {:>9} {:>8}\n",
            exp.name(),
            report.results.len(),
            "point",
            "state_mse",
            "lqr_cost",
            "diverged",
            "radius"
        );
        let show =
            |e: Option<crate::simulation::metrics::Estimate>| e.map_or("-".to_string(), |e| format!("{:.6e}", e.mean));
        for r in &report.results {
            let radius = r.outlook.as_ref().map_or(f64::NAN, |o| o.spectral_radius);
            text.push_str(&format!(
                "  {:<36} {:>14} {:>14} {:>9} {:>8.4}\n",
                r.point.label(),
                show(r.metrics.state_mse),
                show(r.metrics.lqr_cost),
                r.metrics.diverged_rounds,
                radius
            ));
            if let Some(i) = r.outlook.as_ref().and_then(|o| o.intermittent.as_ref()) {
                let bound = |v: Option<f64>| v.map_or("unbounded".to_string(), |v| format!("{v:.6e}"));
                text.push_str(&format!(
                    "    loss {}: arrival {}, critical arrival in [{:.4}, {:.4}], stationary state_mse in [{}, {}]\n",
                    r.point.loss.map_or(0.0, |p| p.get()),
                    i.arrival
                        .iter()
                        .map(|a| format!("{a:.4}"))
                        .collect::<Vec<_>>()
                        .join(";"),
                    i.critical_lower,
                    i.critical_upper,
                    bound(i.state_mse_lower),
                    bound(i.state_mse_upper)
                ));
            }
        }
        print(&text);
    }
    Ok(())
}
