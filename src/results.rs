//! Results: the CSV rows (one per point) and the JSON manifest, written
//! atomically (temporary file, then rename) so a crash or a bad run never
//! leaves a torn or half-overwritten file.
//!
//! CSV columns, in this order (documented in the README):
//! `experiment,method,mode,obs_dims,comp_dims,budget,seed,rounds,steps,recon_mse,state_mse,lqr_cost,diverged_rounds,seconds,best`.
//! Per-sensor fields are `;`-joined in sensor order; an empty field means
//! "not defined" (e.g. `lqr_cost` offline, or every round diverged, or the
//! recon MSE of a sensor that sends nothing). `best` names the metrics
//! (`lqr_cost`, `state_mse`, `;`-joined) by which the row is the best split
//! of its budget.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::metrics::{Estimate, PointMetrics};
use crate::sweep::{join, Point};

/// The CSV header.
pub const COLUMNS: [&str; 15] = [
    "experiment",
    "method",
    "mode",
    "obs_dims",
    "comp_dims",
    "budget",
    "seed",
    "rounds",
    "steps",
    "recon_mse",
    "state_mse",
    "lqr_cost",
    "diverged_rounds",
    "seconds",
    "best",
];

/// Version of the manifest layout; bumped on any incompatible change.
pub const MANIFEST_VERSION: u32 = 1;

/// One evaluated point with its metrics and wall time.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PointResult {
    /// The point.
    pub point: Point,
    /// Its error levels.
    pub metrics: PointMetrics,
    /// Wall time of its evaluation (test rounds only; fitting is reported separately).
    pub seconds: f64,
    /// The metrics by which it is the best split of its budget (`lqr_cost`, `state_mse`).
    pub best: Vec<&'static str>,
}

fn fmt_opt(e: Option<Estimate>) -> String {
    e.map(|e| e.mean.to_string()).unwrap_or_default()
}

/// The CSV fields of one result.
pub fn csv_record(experiment: &str, seed: u64, rounds: usize, steps: usize, r: &PointResult) -> Vec<String> {
    let recon: Vec<String> = r.metrics.recon_mse.iter().map(|e| fmt_opt(*e)).collect();
    vec![
        experiment.to_string(),
        r.point.method.name().to_string(),
        r.point.mode.name().to_string(),
        join(&r.point.obs_dims),
        join(&r.point.comp_dims),
        r.point.budget().to_string(),
        seed.to_string(),
        rounds.to_string(),
        steps.to_string(),
        if recon.iter().all(|s| s.is_empty()) {
            String::new()
        } else {
            recon.join(";")
        },
        fmt_opt(r.metrics.state_mse),
        fmt_opt(r.metrics.lqr_cost),
        r.metrics.diverged_rounds.to_string(),
        format!("{:.3}", r.seconds),
        r.best.join(";"),
    ]
}

/// The whole CSV file as bytes.
pub fn csv_bytes(records: &[Vec<String>]) -> Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let wrap = |e: csv::Error| Error::Numerical(format!("CSV encoding failed: {e}"));
    w.write_record(COLUMNS).map_err(wrap)?;
    for r in records {
        w.write_record(r).map_err(wrap)?;
    }
    w.into_inner()
        .map_err(|e| Error::Numerical(format!("CSV encoding failed: {e}")))
}

/// Makes sure `dir` exists and is writable, before any work is done.
pub fn prepare_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, "cannot create output folder", e))?;
    let probe = dir.join(format!(".isac-write-test-{}", std::process::id()));
    std::fs::write(&probe, b"").map_err(|e| Error::io(dir, "output folder is not writable", e))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Writes `bytes` to `path` through a temporary file in the same folder
/// and a rename, so readers see the old file or the new one, never a mix.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp: PathBuf = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    result.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::io(path, "cannot write", e)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closed_loop::Mode;
    use crate::compress::Method;

    #[test]
    fn record_follows_the_documented_columns() {
        let r = PointResult {
            point: Point {
                method: Method::Pca,
                mode: Mode::Offline,
                obs_dims: vec![20, 20],
                comp_dims: vec![4, 2],
            },
            metrics: PointMetrics {
                recon_mse: vec![
                    Some(Estimate {
                        mean: 0.5,
                        std_err: 0.0,
                    }),
                    Some(Estimate {
                        mean: 1.25,
                        std_err: 0.0,
                    }),
                ],
                state_mse: Some(Estimate {
                    mean: 1.5,
                    std_err: 0.1,
                }),
                lqr_cost: None,
                diverged_rounds: 0,
            },
            seconds: 0.1234,
            best: vec!["state_mse"],
        };
        let rec = csv_record("e", 7, 10, 20, &r);
        assert_eq!(rec.len(), COLUMNS.len());
        assert_eq!(
            rec.join(","),
            "e,pca,offline,20;20,4;2,6,7,10,20,0.5;1.25,1.5,,0,0.123,state_mse"
        );
        let bytes = csv_bytes(&[rec]).unwrap();
        let text = String::from_utf8(bytes).unwrap();
        assert!(text.starts_with("experiment,method,mode,obs_dims,comp_dims,budget,seed,"));
    }

    #[test]
    fn atomic_write_replaces_whole_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.csv");
        write_atomic(&p, b"old").unwrap();
        write_atomic(&p, b"new content").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"new content");
        let leftovers = std::fs::read_dir(dir.path()).unwrap().count();
        assert_eq!(leftovers, 1);
    }
}
