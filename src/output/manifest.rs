//! The manifest `OUT/<name>.json` beside every results CSV: everything
//! needed to reproduce or audit any row (the resolved config, the drawn
//! matrices, the plan, per-point estimates and outlooks, what every fit
//! cost). One typed struct, written by a run and a merge and read back by
//! a merge and the tests, so a renamed key is a compile error, not a
//! silent zero.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::base::error::{Error, Result};
use crate::base::point::{Best, Metric, Mode, Point};
use crate::config::Experiment;
use crate::experiment::fit::FitReport;
use crate::experiment::memory::MemoryEstimate;
use crate::experiment::plan::{Plan, Unit};
use crate::experiment::provenance::Provenance;
use crate::experiment::row::{self, PointResult, RowContext, Selection, VersusUc};
use crate::simulation::metrics::{paired, Estimate, Quantiles};
use crate::simulation::predict::Outlook;
use crate::system::System;

/// The manifest's `format` field.
pub const FORMAT: &str = "isac-manifest";

/// Version of the manifest layout; bumped on any incompatible change.
pub const VERSION: u32 = 3;

/// A manifest (`OUT/<name>.json`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Manifest {
    /// Writer, config and model.
    #[serde(flatten)]
    pub provenance: Provenance,
    /// The CSV columns, in order.
    pub columns: Vec<String>,
    /// The plan: units, identities, costs.
    pub plan: Plan,
    /// For a shard's manifest: which shard and which units it ran.
    pub shard: Option<ShardRecord>,
    /// One entry per CSV row, in row order.
    pub points: Vec<PointRecord>,
    /// Per budget group of an exhaustive budget sweep: the split chosen on
    /// the selection rounds by the search's objective, and every split's
    /// paired difference to it on the test rounds.
    #[serde(default)]
    pub budget_choices: Vec<BudgetChoice>,
    /// Rows kept from an earlier run of the same config (resume).
    pub reused_rows: usize,
    /// Rows taken from an earlier config of the same invocation with the
    /// same fingerprint, which computed the same point (0 when read from a
    /// manifest without the field).
    #[serde(default)]
    pub shared_rows: usize,
    /// The estimated peak memory of the sweep and its parts (optional when
    /// read: a manifest without it still parses).
    #[serde(default)]
    pub memory: Option<MemoryEstimate>,
    /// The compressor fits of this run.
    pub fits: Vec<FitReport>,
    /// Seconds spent recording the training sets.
    pub recording_seconds: f64,
    /// Wall time of the run.
    pub total_seconds: f64,
    /// For a merged manifest: the shard CSVs it was joined from.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub merged_from: Vec<String>,
}

/// `shard`: one shard of a split sweep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShardRecord {
    /// Which shard, 1..=count.
    pub index: usize,
    /// How many shards.
    pub count: usize,
    /// The plan's units this shard ran.
    pub units: Vec<usize>,
}

/// `points[]`: one row's estimates, beyond what its CSV row holds.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PointRecord {
    /// Row index in the CSV (0-based, header not counted).
    pub row: usize,
    /// The row's identity.
    pub point_id: String,
    /// Method, mode, obs and comp dims.
    #[serde(flatten)]
    pub point: Point,
    /// The allocation search that found it (`greedy`, `local`), or absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub search: Option<crate::config::Search>,
    /// Evaluation wall time, seconds.
    pub seconds: f64,
    /// L1 per sensor (`None`: the sensor sends nothing).
    pub recon_mse: Vec<Option<Estimate>>,
    /// L2.
    pub state_mse: Option<Estimate>,
    /// L3.
    pub lqr_cost: Option<Estimate>,
    /// Rounds left out of the means.
    pub diverged_rounds: usize,
    /// With the EKF: rounds whose filter lost track (kept in the means; see
    /// [`crate::model::ekf`]); absent when the Kalman filter ran.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lost_track_rounds: Option<usize>,
    /// The budgets (and metrics) for which the row is the chosen split.
    pub best: Vec<Best>,
    /// Predicted rows: stability and stationary levels.
    pub outlook: Option<Outlook>,
    /// Median and 90th percentile of L2 over the bounded rounds.
    #[serde(default)]
    pub state_mse_quantiles: Option<Quantiles>,
    /// Median and 90th percentile of L3 over the bounded rounds.
    #[serde(default)]
    pub lqr_cost_quantiles: Option<Quantiles>,
    /// Paired differences to the uncompressed loop.
    #[serde(default)]
    pub vs_uc: VersusUc,
    /// Spectral radius of the steady-state loop (linear rows).
    #[serde(default)]
    pub spectral_radius: Option<f64>,
    /// Means on the selection rounds.
    #[serde(default)]
    pub selection: Option<Selection>,
    /// Quantised, simulated rows: the empirical entropy of the symbols sent, bits per step.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub entropy_bits_per_step: Option<f64>,
}

/// `budget_choices[]`: one budget group and the split chosen for it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct BudgetChoice {
    /// The budget r.
    pub budget: usize,
    /// The budget counts bits per step (`[sweep] bit_budgets`), not dims.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub in_bits: bool,
    /// The metric the choice minimises (`lqr_cost` online, `state_mse` offline).
    pub metric: Metric,
    /// The chosen split's row identity (`None`: every split undefined).
    pub chosen: Option<String>,
    /// Every split the budget allows, in row order.
    pub splits: Vec<SplitRecord>,
}

/// `budget_choices[].splits[]`: one split of a budget group.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SplitRecord {
    /// Its row identity.
    pub point_id: String,
    /// Its comp dims.
    pub comp_dims: Vec<usize>,
    /// Its bits per component (quantised links; absent otherwise).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub bits: Vec<u32>,
    /// The metric's mean on the selection rounds.
    pub selection: Option<f64>,
    /// The metric's mean on the test rounds.
    pub test: Option<f64>,
    /// On the test rounds, this split minus the chosen one, paired by round
    /// (`None` for rows kept from an earlier run, whose per-round values
    /// are not stored, and where either is undefined).
    pub vs_chosen: Option<Estimate>,
}

/// The budget choices of `results` (rows in plan order, marked).
pub fn budget_choices(results: &[PointResult], plan: &Plan) -> Vec<BudgetChoice> {
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); plan.group_budgets.len()];
    for (i, r) in results.iter().enumerate() {
        let id = plan.row_id(&r.point, r.search);
        if let Some(u) = plan.unit_of(&r.point, r.search, &id) {
            if let Unit::Point { groups, .. } = &plan.units[u] {
                for &g in groups {
                    members[g].push(i);
                }
            }
        }
    }
    let per_round = |r: &PointResult, metric: Metric| {
        r.per_round.as_ref().map(|p| match metric {
            Metric::LqrCost => p.lqr_cost.clone(),
            Metric::StateMse => p.state_mse.clone(),
        })
    };
    members
        .into_iter()
        .enumerate()
        .filter(|(_, m)| !m.is_empty())
        .map(|(g, rows)| {
            let budget = plan.group_budgets[g];
            let metric = Metric::objective(results[rows[0]].point.mode);
            let mark = plan.group_mark(g, metric);
            let chosen = rows.iter().copied().find(|&i| results[i].best.contains(&mark));
            let splits = rows
                .iter()
                .map(|&i| {
                    let r = &results[i];
                    let vs_chosen = chosen.and_then(|c| {
                        let c = &results[c];
                        if r.point.mode == Mode::Predicted {
                            return Some(Estimate {
                                mean: r.value(metric)? - c.value(metric)?,
                                std_err: 0.0,
                            });
                        }
                        paired(&per_round(r, metric)?, &per_round(c, metric)?)
                    });
                    SplitRecord {
                        point_id: plan.row_id(&r.point, r.search),
                        comp_dims: r.point.comp_dims.clone(),
                        bits: r.point.bits.clone(),
                        selection: r.selection_value(metric),
                        test: r.value(metric),
                        vs_chosen,
                    }
                })
                .collect();
            BudgetChoice {
                budget,
                in_bits: mark.in_bits,
                metric,
                chosen: chosen.map(|c| plan.row_id(&results[c].point, results[c].search)),
                splits,
            }
        })
        .collect()
}

impl PointRecord {
    /// The record of row `row`, a result with identity `point_id`.
    pub fn of(row: usize, r: &PointResult, point_id: String) -> Self {
        PointRecord {
            row,
            point_id,
            point: r.point.clone(),
            search: r.search,
            seconds: r.seconds,
            recon_mse: r.metrics.recon_mse.clone(),
            state_mse: r.metrics.state_mse,
            lqr_cost: r.metrics.lqr_cost,
            diverged_rounds: r.metrics.diverged_rounds,
            lost_track_rounds: r.metrics.lost_track_rounds,
            best: r.best.clone(),
            outlook: r.outlook.clone(),
            state_mse_quantiles: r.metrics.state_mse_quantiles,
            lqr_cost_quantiles: r.metrics.lqr_cost_quantiles,
            vs_uc: r.vs_uc,
            spectral_radius: r.spectral_radius,
            selection: r.selection,
            entropy_bits_per_step: r.entropy_bits_per_step,
        }
    }
}

/// The `points` entries of a manifest: one per row, in row order.
pub fn points(results: &[PointResult], plan: &Plan) -> Vec<PointRecord> {
    results
        .iter()
        .enumerate()
        .map(|(i, r)| PointRecord::of(i, r, plan.row_id(&r.point, r.search)))
        .collect()
}

/// What one invocation did, for the manifest.
pub struct Runs<'a> {
    /// The sweep's memory estimate.
    pub memory: MemoryEstimate,
    /// The compressor fits.
    pub fits: &'a [FitReport],
    /// Seconds recording training sets.
    pub recording_seconds: f64,
    /// Wall time.
    pub total_seconds: f64,
    /// Rows kept from an earlier run.
    pub reused: usize,
    /// Rows taken from an earlier config of the same invocation.
    pub shared: usize,
}

impl Manifest {
    /// The manifest of a run of `exp` (or of one `shard` of it).
    pub fn new(
        exp: &Experiment,
        system: &System,
        plan: &Plan,
        shard: Option<ShardRecord>,
        results: &[PointResult],
        runs: &Runs<'_>,
    ) -> Manifest {
        Manifest {
            provenance: Provenance::of(FORMAT, VERSION, exp, system),
            columns: row::COLUMNS.iter().map(|c| c.to_string()).collect(),
            plan: plan.clone(),
            shard,
            points: points(results, plan),
            budget_choices: budget_choices(results, plan),
            reused_rows: runs.reused,
            shared_rows: runs.shared,
            memory: Some(runs.memory.clone()),
            fits: runs.fits.to_vec(),
            recording_seconds: runs.recording_seconds,
            total_seconds: runs.total_seconds,
            merged_from: Vec::new(),
        }
    }

    /// Reads the manifest at `path`; the error names the file.
    pub fn read(path: &Path) -> Result<Manifest> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, "cannot read the manifest", e))?;
        serde_json::from_slice(&bytes).map_err(|e| Error::Io {
            path: path.to_path_buf(),
            message: format!("not a manifest of this isac version ({e})"),
        })
    }

    /// The fields every CSV row of this manifest's experiment carries.
    pub fn row_context(&self) -> RowContext {
        RowContext::of(&self.provenance.config)
    }

    /// Writes the manifest to `path` atomically (pretty-printed JSON, scalar
    /// arrays on one line: [`crate::base::files::pretty_json`]).
    pub fn write(&self, path: &Path) -> Result<()> {
        let json = crate::base::files::pretty_json(self).map_err(|e| Error::encoding("manifest", e))?;
        crate::base::files::write_atomic(path, &json)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_committed_manifest_reads_into_the_typed_manifest_and_back() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("results");
        let mut read = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_none_or(|e| e != "json") {
                continue;
            }
            // A budget schedule's manifest has its own format and type.
            let text = std::fs::read_to_string(&path).unwrap();
            let format: serde_json::Value = serde_json::from_str(&text).unwrap();
            if format["format"] == crate::experiment::schedule::FORMAT {
                let m: crate::experiment::schedule::ScheduleManifest = serde_json::from_str(&text).unwrap();
                let written = serde_json::to_vec(&m).unwrap();
                let again: crate::experiment::schedule::ScheduleManifest = serde_json::from_slice(&written).unwrap();
                assert!(serde_json::to_vec(&again).unwrap() == written, "{}", path.display());
                assert!(!m.policies.is_empty(), "{}", path.display());
                continue;
            }
            // So has an epoch study's (`[autoencoder] snapshots`).
            if format["format"] == crate::experiment::training_curve::FORMAT {
                use crate::experiment::training_curve::TrainingManifest;
                let m: TrainingManifest = serde_json::from_str(&text).unwrap();
                let written = serde_json::to_vec(&m).unwrap();
                let again: TrainingManifest = serde_json::from_slice(&written).unwrap();
                assert!(serde_json::to_vec(&again).unwrap() == written, "{}", path.display());
                assert!(m.models.iter().all(|s| !s.snapshots.is_empty()), "{}", path.display());
                continue;
            }
            let m = Manifest::read(&path).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(m.provenance.format, FORMAT, "{}", path.display());
            assert_eq!(m.provenance.format_version, VERSION);
            assert_eq!(m.columns, row::COLUMNS, "{}", path.display());
            let rows: Vec<usize> = m.points.iter().map(|p| p.row).collect();
            assert_eq!(rows, (0..m.points.len()).collect::<Vec<_>>(), "{}", path.display());
            // Written and read again: the same manifest, to the last bit of
            // every float (serde_json's `float_roundtrip` parser).
            let written = serde_json::to_vec(&m).unwrap();
            let again: Manifest = serde_json::from_slice(&written).unwrap();
            assert!(serde_json::to_vec(&again).unwrap() == written, "{}", path.display());
            assert!(again.plan == m.plan, "{}", path.display());
            let ids = |m: &Manifest| {
                m.points
                    .iter()
                    .map(|p| (p.point_id.clone(), p.best.clone()))
                    .collect::<Vec<_>>()
            };
            assert!(ids(&again) == ids(&m), "{}", path.display());
            read += 1;
        }
        assert!(read >= 20, "only {read} manifests in {}", dir.display());
    }

    #[test]
    fn a_manifest_of_another_layout_is_refused_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.json");
        std::fs::write(&path, br#"{"format": "isac-manifest", "points": 3}"#).unwrap();
        let e = Manifest::read(&path).unwrap_err();
        assert!(e.is_input());
        assert!(
            e.to_string()
                .starts_with(&format!("{}: not a manifest", path.display())),
            "{e}"
        );
    }
}
