//! The manifest `OUT/<name>.json` beside every results CSV: everything
//! needed to reproduce or audit any row (the resolved config, the drawn
//! matrices, the plan, per-point estimates and outlooks, what every fit
//! cost). One typed struct, written by a run and a merge and read back by
//! a merge and the tests, so a renamed key is a compile error, not a
//! silent zero.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::experiment::config::{Experiment, RawConfig};
use crate::experiment::fit::FitReport;
use crate::experiment::memory::MemoryEstimate;
use crate::experiment::plan::Plan;
use crate::output::results::{self, PointResult, RowContext};
use crate::point::{Metric, Point};
use crate::simulation::metrics::Estimate;
use crate::simulation::predict::Outlook;
use crate::system::System;

/// The manifest's `format` field.
pub const FORMAT: &str = "isac-manifest";

/// Version of the manifest layout; bumped on any incompatible change.
pub const VERSION: u32 = 1;

/// A manifest (`OUT/<name>.json`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Manifest {
    /// Always [`FORMAT`].
    pub format: String,
    /// [`VERSION`] of the writer.
    pub format_version: u32,
    /// The isac version that wrote it.
    pub isac_version: String,
    /// The git commit isac was built from (`unknown` outside a checkout).
    pub git_commit: String,
    /// The config file.
    pub config_file: String,
    /// The command-line overrides (`--set`, `--methods`).
    pub overrides: Vec<String>,
    /// The resolved config (defaults and overrides applied).
    pub config: RawConfig,
    /// The master seed.
    pub seed: u64,
    /// The plant's A and B.
    pub plant: PlantRecord,
    /// The LQR gain and the control DARE's solution.
    pub controller: ControllerRecord,
    /// Every sensor's noise and drawn (or given) C^s.
    pub sensors: Vec<SensorRecord>,
    /// The CSV columns, in order.
    pub columns: Vec<String>,
    /// The plan: units, identities, costs.
    pub plan: Plan,
    /// For a shard's manifest: which shard and which units it ran.
    pub shard: Option<ShardRecord>,
    /// One entry per CSV row, in row order.
    pub points: Vec<PointRecord>,
    /// Rows kept from an earlier run of the same config (resume).
    pub reused_rows: usize,
    /// The estimated peak memory of the sweep and its parts (absent in
    /// manifests written before it was recorded).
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

/// `plant`: x_{t+1} = A x_t + B u_t + v_t.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PlantRecord {
    /// A, by rows.
    #[serde(rename = "A")]
    pub a: Vec<Vec<f64>>,
    /// B, by rows.
    #[serde(rename = "B")]
    pub b: Vec<Vec<f64>>,
}

/// `controller`: u = -K (x^ - x_desired), P the control DARE's solution.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ControllerRecord {
    /// K, by rows.
    #[serde(rename = "K")]
    pub k: Vec<Vec<f64>>,
    /// P, by rows.
    #[serde(rename = "P")]
    pub p: Vec<Vec<f64>>,
}

/// `sensors[]`: y^s = C^s x + w^s, w^s ~ N(0, noise I).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SensorRecord {
    /// Sensor index.
    pub index: usize,
    /// r_s.
    pub noise: f64,
    /// C^s, by rows (all `obs_dim` rows drawn).
    #[serde(rename = "C")]
    pub c: Vec<Vec<f64>>,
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
    /// Found by a greedy search.
    pub greedy: bool,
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
    /// The metrics by which the row is its budget's best split.
    pub best: Vec<Metric>,
    /// Predicted rows: stability and stationary levels.
    pub outlook: Option<Outlook>,
}

impl PointRecord {
    /// The record of row `row`, a result with identity `point_id`.
    pub fn of(row: usize, r: &PointResult, point_id: String) -> Self {
        PointRecord {
            row,
            point_id,
            point: r.point.clone(),
            greedy: r.greedy,
            seconds: r.seconds,
            recon_mse: r.metrics.recon_mse.clone(),
            state_mse: r.metrics.state_mse,
            lqr_cost: r.metrics.lqr_cost,
            diverged_rounds: r.metrics.diverged_rounds,
            best: r.best.clone(),
            outlook: r.outlook.clone(),
        }
    }
}

/// The `points` entries of a manifest: one per row, in row order.
pub fn points(results: &[PointResult], plan: &Plan) -> Vec<PointRecord> {
    results
        .iter()
        .enumerate()
        .map(|(i, r)| PointRecord::of(i, r, plan.row_id(&r.point, r.greedy)))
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
}

fn rows<const R: usize, const C: usize>(m: &nalgebra::SMatrix<f64, R, C>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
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
            format: FORMAT.to_string(),
            format_version: VERSION,
            isac_version: env!("CARGO_PKG_VERSION").to_string(),
            git_commit: env!("ISAC_GIT_COMMIT").to_string(),
            config_file: exp.source.clone(),
            overrides: exp.overrides.clone(),
            config: exp.raw.clone(),
            seed: exp.seed(),
            plant: PlantRecord {
                a: rows(&system.plant.a),
                b: rows(&system.plant.b),
            },
            controller: ControllerRecord {
                k: rows(&system.lqr.k),
                p: rows(&system.lqr.p),
            },
            sensors: system
                .sensors
                .iter()
                .enumerate()
                .map(|(index, s)| SensorRecord {
                    index,
                    noise: s.noise,
                    c: s.c.row_iter().map(|r| r.iter().copied().collect()).collect(),
                })
                .collect(),
            columns: results::COLUMNS.iter().map(|c| c.to_string()).collect(),
            plan: plan.clone(),
            shard,
            points: points(results, plan),
            reused_rows: runs.reused,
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
        RowContext::of(&self.config)
    }

    /// Writes the manifest to `path` atomically (pretty-printed JSON).
    pub fn write(&self, path: &Path) -> Result<()> {
        let json = serde_json::to_vec_pretty(self).map_err(|e| Error::encoding("manifest", e))?;
        results::write_atomic(path, &json)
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
            let m = Manifest::read(&path).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(m.format, FORMAT, "{}", path.display());
            assert_eq!(m.format_version, VERSION);
            assert_eq!(m.columns, results::COLUMNS, "{}", path.display());
            let rows: Vec<usize> = m.points.iter().map(|p| p.row).collect();
            assert_eq!(rows, (0..m.points.len()).collect::<Vec<_>>(), "{}", path.display());
            // Written and read again: the same plan and rows (floats may lose
            // a last bit through serde_json's fast parser, so no float compare).
            let again: Manifest = serde_json::from_slice(&serde_json::to_vec(&m).unwrap()).unwrap();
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
