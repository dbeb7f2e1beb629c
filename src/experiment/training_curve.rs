//! The reconstruction-control trade-off over training (beyond the
//! paper): with `[autoencoder] snapshots`, every autoencoder
//! point of the sweep is evaluated again with the weights its training
//! kept at each listed epoch, in one training per model (no retraining),
//! on the same test rounds as the sweep's rows (common random numbers), so
//! L1, L2 and L3 against epoch pair with each other and with the kept
//! model's row. The rows go to `OUT/<name>_epochs.csv`, the models'
//! validation curves to `OUT/<name>_epochs.json`; they are recomputed on
//! every run (the models come from the cache, and the loops take seconds).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::base::error::Result;
use crate::base::files::write_typed;
use crate::base::point::{join, Method, Mode, Point};
use crate::compress::autoencoder::{Standardise, TrainReport};
use crate::compress::Compressor;
use crate::config::Experiment;
use crate::experiment::evaluate::Evaluator;
use crate::experiment::fit::{self, FitKey, Fits, RunEnv};
use crate::experiment::plan::{Plan, Unit};
use crate::experiment::provenance::Provenance;
use crate::simulation::metrics::Estimate;
use crate::system::System;

/// The training manifest's `format` field.
pub const FORMAT: &str = "isac-epochs";

/// Version of its layout.
pub const VERSION: u32 = 1;

/// One row of `OUT/<name>_epochs.csv`: an autoencoder point evaluated
/// with the weights of one epoch.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpochRow {
    /// Experiment name.
    pub experiment: String,
    /// `ae`.
    pub method: String,
    /// `online` or `offline`.
    pub mode: String,
    /// `[autoencoder] standardise` of the models.
    pub standardise: Standardise,
    /// Observation dim per sensor (`;`-joined, as in the results CSV).
    pub obs_dims: String,
    /// Compression dim per sensor.
    pub comp_dims: String,
    /// The epoch (from 1) whose weights every sending sensor's model uses.
    pub epoch: usize,
    /// Validation loss of each sending sensor's model at that epoch.
    pub validation_mse: String,
    /// True when this epoch is the one every sensor's training kept: the
    /// row then equals the results CSV's row of the point.
    pub kept: bool,
    /// L1 per sending sensor (`;`-joined).
    pub recon_mse: String,
    /// L2.
    pub state_mse: Option<f64>,
    /// Its standard error over rounds.
    pub state_mse_se: Option<f64>,
    /// L3 (empty offline).
    pub lqr_cost: Option<f64>,
    /// Its standard error over rounds.
    pub lqr_cost_se: Option<f64>,
    /// L2 minus the uncompressed loop's on the same rounds (paired).
    pub state_mse_vs_uc: Option<f64>,
    /// Its paired standard error.
    pub state_mse_vs_uc_se: Option<f64>,
    /// L3 minus the uncompressed loop's on the same rounds (paired).
    pub lqr_cost_vs_uc: Option<f64>,
    /// Its paired standard error.
    pub lqr_cost_vs_uc_se: Option<f64>,
    /// Rounds left out of the means.
    pub diverged_rounds: usize,
    /// Run seed.
    pub seed: u64,
    /// Test rounds.
    pub rounds: usize,
    /// Steps per round.
    pub steps: usize,
    /// Wall time of the evaluation, seconds.
    pub seconds: f64,
}

/// One model's snapshots in `OUT/<name>_epochs.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ModelSnapshots {
    /// The model.
    #[serde(flatten)]
    pub key: FitKey,
    /// Its training (epochs run, the epoch kept, PCA's bar).
    pub training: Option<TrainReport>,
    /// Epoch and validation loss of each snapshot.
    pub snapshots: Vec<(usize, f64)>,
}

/// `OUT/<name>_epochs.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TrainingManifest {
    /// What produced it (format, isac version, config).
    #[serde(flatten)]
    pub provenance: Provenance,
    /// Every snapshotted model.
    pub models: Vec<ModelSnapshots>,
}

/// What [`run`] wrote.
pub struct SnapshotReport {
    /// The rows, in sweep order, then by epoch.
    pub rows: Vec<EpochRow>,
    /// `OUT/<name>_epochs.csv`.
    pub csv_path: PathBuf,
    /// `OUT/<name>_epochs.json`.
    pub manifest_path: PathBuf,
}

/// The autoencoder points of `plan` that run a loop (online, offline),
/// each with the keys of the models it sends through.
fn ae_points<'a>(plan: &'a Plan, exp: &Experiment) -> Vec<(&'a Point, Vec<FitKey>)> {
    plan.units
        .iter()
        .filter_map(|u| match u {
            Unit::Point { point, .. } if point.method == Method::Ae && point.mode != Mode::Predicted => {
                Some((point, u.fits(exp)))
            }
            _ => None,
        })
        .collect()
}

fn mean(e: Option<Estimate>) -> Option<f64> {
    e.map(|e| e.mean)
}

fn se(e: Option<Estimate>) -> Option<f64> {
    e.map(|e| e.std_err)
}

/// Evaluates every autoencoder point of `exp` at every snapshot epoch and
/// writes the training CSV and manifest; `None` without `[autoencoder] snapshots`.
pub fn run(exp: &Experiment, out_dir: &Path, env: RunEnv<'_>) -> Result<Option<SnapshotReport>> {
    let epochs = &exp.raw.autoencoder.snapshots;
    if epochs.is_empty() {
        return Ok(None);
    }
    let plan = Plan::new(exp);
    let points = ae_points(&plan, exp);
    if points.is_empty() {
        return Ok(None);
    }
    let system = System::build(exp)?;
    let keys: Vec<FitKey> = points.iter().flat_map(|(_, keys)| keys.iter().cloned()).collect();
    let fits = fit::fit_all(exp, &system, &keys, &[], env)?;
    let best_epoch: HashMap<&FitKey, usize> = fits
        .reports
        .iter()
        .filter_map(|f| f.training.as_ref().map(|t| (&f.key, t.best_epoch)))
        .collect();
    // Per snapshot epoch, the run's fits with every autoencoder replaced by
    // its snapshot at that epoch.
    let at: Vec<Fits> = epochs
        .iter()
        .map(|&epoch| {
            let mut at = Fits {
                fitted: fits.fitted.clone(),
                ..Fits::default()
            };
            for (key, snaps) in &fits.snapshots {
                let s = snaps
                    .iter()
                    .find(|s| s.epoch == epoch)
                    .expect("training keeps every listed snapshot");
                at.fitted.insert(key.clone(), s.model.clone() as Arc<dyn Compressor>);
            }
            at
        })
        .collect();
    let evaluators: Vec<Evaluator> = at.iter().map(|f| Evaluator::new(exp, &system, f, &plan)).collect();
    let validation = |key: &FitKey, epoch: usize| {
        fits.snapshots[key]
            .iter()
            .find(|s| s.epoch == epoch)
            .map(|s| s.validation_mse)
            .expect("training keeps every listed snapshot")
    };
    let sim = exp.simulation();
    // Sweep order, then epoch.
    let mut rows = Vec::new();
    for (point, sending) in &points {
        for (&epoch, eval) in epochs.iter().zip(&evaluators) {
            let r = eval.evaluate(point, None, false)?;
            let show = |v: Vec<f64>| join(&v);
            rows.push(EpochRow {
                experiment: exp.name().to_string(),
                method: point.method.name().to_string(),
                mode: point.mode.name().to_string(),
                standardise: exp.raw.autoencoder.standardise,
                obs_dims: join(&point.obs_dims),
                comp_dims: join(&point.comp_dims),
                epoch,
                validation_mse: show(sending.iter().map(|k| validation(k, epoch)).collect()),
                kept: sending.iter().all(|k| best_epoch.get(k) == Some(&epoch)),
                recon_mse: show(r.metrics.recon_mse.iter().flatten().map(|e| e.mean).collect()),
                state_mse: mean(r.metrics.state_mse),
                state_mse_se: se(r.metrics.state_mse),
                lqr_cost: mean(r.metrics.lqr_cost),
                lqr_cost_se: se(r.metrics.lqr_cost),
                state_mse_vs_uc: mean(r.vs_uc.state_mse),
                state_mse_vs_uc_se: se(r.vs_uc.state_mse),
                lqr_cost_vs_uc: mean(r.vs_uc.lqr_cost),
                lqr_cost_vs_uc_se: se(r.vs_uc.lqr_cost),
                diverged_rounds: r.metrics.diverged_rounds,
                seed: exp.seed(),
                rounds: sim.test_rounds,
                steps: sim.steps,
                seconds: r.seconds,
            });
            env.progress.log(&format!(
                "{}: {} epoch {epoch}: state_mse {}",
                exp.name(),
                point.label(),
                mean(r.metrics.state_mse).map_or("-".into(), |v| format!("{v:.5}"))
            ));
        }
    }
    let mut models: Vec<ModelSnapshots> = fits
        .reports
        .iter()
        .filter_map(|f| {
            fits.snapshots.get(&f.key).map(|snaps| ModelSnapshots {
                key: f.key.clone(),
                training: f.training.clone(),
                snapshots: snaps.iter().map(|s| (s.epoch, s.validation_mse)).collect(),
            })
        })
        .collect();
    models.sort_by(|a, b| {
        (&a.key.obs_dims, a.key.sensor, a.key.comp_dim).cmp(&(&b.key.obs_dims, b.key.sensor, b.key.comp_dim))
    });
    let manifest = TrainingManifest {
        provenance: Provenance::of(FORMAT, VERSION, exp, &system),
        models,
    };
    crate::base::files::prepare_dir(out_dir)?;
    let csv_path = out_dir.join(format!("{}_epochs.csv", exp.name()));
    let manifest_path = out_dir.join(format!("{}_epochs.json", exp.name()));
    write_typed(
        (&csv_path, &rows),
        (&manifest_path, &manifest),
        ("epochs CSV", "epochs manifest"),
    )?;
    Ok(Some(SnapshotReport {
        rows,
        csv_path,
        manifest_path,
    }))
}

/// The rows as a table for the terminal: L1, L2, L3 and the paired
/// differences to UC, by point and epoch.
pub fn table(rows: &[EpochRow]) -> String {
    let show = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4}"));
    // The first sensor's value of a `;`-joined list, to 4 decimals.
    let first = |s: &str| show(s.split(';').next().and_then(|v| v.parse().ok()));
    let mut text = format!(
        "  {:<8} {:>6} {:>6} {:>5} {:>10} {:>10} {:>10} {:>10} {:>18}\n",
        "mode", "obs", "comp", "epoch", "val_mse", "recon", "state_mse", "lqr_cost", "lqr_cost_vs_uc"
    );
    for r in rows {
        let vs = match (r.lqr_cost_vs_uc, r.lqr_cost_vs_uc_se) {
            (Some(v), Some(se)) => format!("{v:+.3} ({se:.3})"),
            _ => "-".to_string(),
        };
        text.push_str(&format!(
            "  {:<8} {:>6} {:>6} {:>5} {:>10} {:>10} {:>10} {:>10} {:>18}{}\n",
            r.mode,
            r.obs_dims,
            r.comp_dims,
            r.epoch,
            first(&r.validation_mse),
            first(&r.recon_mse),
            show(r.state_mse),
            show(r.lqr_cost),
            vs,
            if r.kept { "  kept" } else { "" }
        ));
    }
    text
}
