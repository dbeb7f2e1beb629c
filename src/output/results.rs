//! Results: the CSV rows (one per point), written
//! atomically (temporary file, then rename) so a crash or a bad run never
//! leaves a torn or half-overwritten file.
//!
//! CSV columns, in this order (documented in the README):
//! `experiment,method,mode,search,obs_dims,comp_dims,budget,seed,rounds,steps,`
//! `recon_mse,state_mse,lqr_cost,recon_mse_se,state_mse_se,lqr_cost_se,`
//! `diverged_rounds,seconds,best,point_id,check`.
//! Per-sensor fields are `;`-joined in sensor order; an empty field means
//! "not defined" (e.g. `lqr_cost` offline, or every round diverged, or the
//! recon MSE of a sensor that sends nothing). `*_se` are the standard errors
//! of the means over rounds. `search` is `greedy` for rows a greedy
//! allocation search evaluated. `best` names the metrics (`lqr_cost`,
//! `state_mse`, `;`-joined) by which the row is the best split of its
//! budget. `point_id` is the row's identity ([`crate::experiment::plan`]); `check` is a
//! BLAKE3 checksum of every other field but `seconds`, so a row edited by
//! hand is detected when the file is read back (resume, merge).

use std::path::Path;

use crate::error::{Error, Result};
use crate::point::{join, Metric, Point};
use crate::simulation::metrics::{Estimate, PointMetrics};

/// The CSV header.
pub const COLUMNS: [&str; 21] = [
    "experiment",
    "method",
    "mode",
    "search",
    "obs_dims",
    "comp_dims",
    "budget",
    "seed",
    "rounds",
    "steps",
    "recon_mse",
    "state_mse",
    "lqr_cost",
    "recon_mse_se",
    "state_mse_se",
    "lqr_cost_se",
    "diverged_rounds",
    "seconds",
    "best",
    "point_id",
    "check",
];

/// Index of the `seconds` column (left out of `check`: it is the one field
/// that differs between two runs of the same point).
const SECONDS: usize = 17;
/// Index of the `check` column.
const CHECK: usize = 20;

/// One evaluated point with its metrics and wall time.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PointResult {
    /// The point.
    pub point: Point,
    /// Its error levels.
    pub metrics: PointMetrics,
    /// Wall time of its evaluation (test rounds only; fitting is reported separately).
    pub seconds: f64,
    /// The metrics by which it is the best split of its budget.
    pub best: Vec<Metric>,
    /// Found by a greedy allocation search (CSV `search = greedy`).
    pub greedy: bool,
    /// Predicted points: the loop's stability and stationary levels
    /// (manifest only; not kept when a row is read back from a CSV).
    pub outlook: Option<crate::simulation::predict::Outlook>,
}

impl PointResult {
    /// The mean of `metric`, if defined (not every round diverged; L3 online only).
    pub fn value(&self, metric: Metric) -> Option<f64> {
        match metric {
            Metric::LqrCost => self.metrics.lqr_cost,
            Metric::StateMse => self.metrics.state_mse,
        }
        .map(|e| e.mean)
    }
}

fn fmt_opt(e: Option<Estimate>, part: fn(&Estimate) -> f64) -> String {
    // `Display` of an f64 is the shortest text that parses back to the same
    // bits: rows read back (resume, merge) carry exactly the computed values.
    e.map(|e| part(&e).to_string()).unwrap_or_default()
}

fn mean(e: &Estimate) -> f64 {
    e.mean
}

fn std_err(e: &Estimate) -> f64 {
    e.std_err
}

/// The per-sensor recon field: empty when no sensor has one.
fn fmt_recon(recon: &[Option<Estimate>], part: fn(&Estimate) -> f64) -> String {
    let fields: Vec<String> = recon.iter().map(|e| fmt_opt(*e, part)).collect();
    if fields.iter().all(|s| s.is_empty()) {
        String::new()
    } else {
        fields.join(";")
    }
}

/// The checksum of a row's fields, `seconds` and `check` left out.
fn row_check(fields: &[String]) -> String {
    let mut h = blake3::Hasher::new();
    for (i, f) in fields.iter().enumerate().filter(|(i, _)| *i != SECONDS && *i != CHECK) {
        h.update(&(i as u64).to_le_bytes());
        h.update(&(f.len() as u64).to_le_bytes());
        h.update(f.as_bytes());
    }
    h.finalize().to_hex()[..16].to_string()
}

/// The fields every row of an experiment shares.
#[derive(Clone, Debug, PartialEq)]
pub struct RowContext {
    /// Experiment name.
    pub experiment: String,
    /// Run seed.
    pub seed: u64,
    /// Test rounds per point.
    pub rounds: usize,
    /// Steps per round.
    pub steps: usize,
}

impl RowContext {
    /// The context of the rows of the (resolved) config `raw`.
    pub fn of(raw: &crate::experiment::config::RawConfig) -> Self {
        RowContext {
            experiment: raw.name.clone(),
            seed: raw.seed,
            rounds: raw.simulation.test_rounds,
            steps: raw.simulation.steps,
        }
    }
}

/// The CSV fields of one result whose identity is `id`.
pub fn csv_record(ctx: &RowContext, r: &PointResult, id: &str) -> Vec<String> {
    let m = &r.metrics;
    let (seed, rounds, steps) = (ctx.seed, ctx.rounds, ctx.steps);
    let mut fields = vec![
        ctx.experiment.clone(),
        r.point.method.name().to_string(),
        r.point.mode.name().to_string(),
        if r.greedy { "greedy" } else { "" }.to_string(),
        join(&r.point.obs_dims),
        join(&r.point.comp_dims),
        r.point.budget().to_string(),
        seed.to_string(),
        rounds.to_string(),
        steps.to_string(),
        fmt_recon(&m.recon_mse, mean),
        fmt_opt(m.state_mse, mean),
        fmt_opt(m.lqr_cost, mean),
        fmt_recon(&m.recon_mse, std_err),
        fmt_opt(m.state_mse, std_err),
        fmt_opt(m.lqr_cost, std_err),
        m.diverged_rounds.to_string(),
        format!("{:.3}", r.seconds),
        join(&r.best.iter().map(|m| m.name()).collect::<Vec<_>>()),
        id.to_string(),
        String::new(),
    ];
    fields[CHECK] = row_check(&fields);
    fields
}

/// A row read back from a results file.
#[derive(Clone, Debug)]
pub struct ParsedRow {
    /// The result it records.
    pub result: PointResult,
    /// Its `point_id`.
    pub id: String,
    /// Its `experiment`, `seed`, `rounds`, `steps` fields.
    pub context: RowContext,
}

/// Reads one CSV row (fields in [`COLUMNS`] order). The error says what is
/// wrong, for a message naming the file and line.
pub fn parse_record(fields: &[String]) -> std::result::Result<ParsedRow, String> {
    if fields.len() != COLUMNS.len() {
        return Err(format!("has {} fields, expected {}", fields.len(), COLUMNS.len()));
    }
    if row_check(fields) != fields[CHECK] {
        return Err("its check does not match its fields (edited by hand?)".into());
    }
    let f = |i: usize| fields[i].as_str();
    let bad = |i: usize| format!("{} `{}` does not parse", COLUMNS[i], fields[i]);
    let num = |i: usize| f(i).parse::<usize>().map_err(|_| bad(i));
    let dims = |i: usize| -> std::result::Result<Vec<usize>, String> {
        f(i).split(';')
            .map(|d| d.parse::<usize>().map_err(|_| bad(i)))
            .collect()
    };
    let float = |i: usize, text: &str| text.parse::<f64>().map_err(|_| bad(i));
    let estimate = |mi: usize, si: usize, m: &str, s: &str| -> std::result::Result<Option<Estimate>, String> {
        match (m.is_empty(), s.is_empty()) {
            (true, true) => Ok(None),
            (false, false) => Ok(Some(Estimate {
                mean: float(mi, m)?,
                std_err: float(si, s)?,
            })),
            _ => Err(format!("{} and {} disagree on being defined", COLUMNS[mi], COLUMNS[si])),
        }
    };
    let obs_dims = dims(4)?;
    let comp_dims = dims(5)?;
    if comp_dims.len() != obs_dims.len() {
        return Err("obs_dims and comp_dims have different sensor counts".into());
    }
    let sensors = obs_dims.len();
    let split = |i: usize| -> std::result::Result<Vec<String>, String> {
        if f(i).is_empty() {
            return Ok(vec![String::new(); sensors]);
        }
        let parts: Vec<String> = f(i).split(';').map(str::to_string).collect();
        if parts.len() != sensors {
            return Err(format!(
                "{} has {} entries for {sensors} sensors",
                COLUMNS[i],
                parts.len()
            ));
        }
        Ok(parts)
    };
    let (recon_m, recon_s) = (split(10)?, split(13)?);
    let recon_mse = recon_m
        .iter()
        .zip(&recon_s)
        .map(|(m, s)| estimate(10, 13, m, s))
        .collect::<std::result::Result<Vec<_>, _>>()?;
    let point = Point {
        method: f(1).parse().map_err(|_| bad(1))?,
        mode: crate::point::Mode::parse(f(2)).ok_or_else(|| bad(2))?,
        obs_dims,
        comp_dims,
    };
    let total = point.comp_dims.iter().try_fold(0usize, |a, &k| a.checked_add(k));
    if total != Some(num(6)?) {
        return Err("budget is not the sum of comp_dims".into());
    }
    let greedy = match f(3) {
        "" => false,
        "greedy" => true,
        _ => return Err(bad(3)),
    };
    let best = if f(18).is_empty() {
        Vec::new()
    } else {
        f(18)
            .split(';')
            .map(|b| Metric::parse(b).ok_or_else(|| bad(18)))
            .collect::<std::result::Result<Vec<_>, _>>()?
    };
    let metrics = PointMetrics {
        recon_mse,
        state_mse: estimate(11, 14, f(11), f(14))?,
        lqr_cost: estimate(12, 15, f(12), f(15))?,
        diverged_rounds: num(16)?,
    };
    Ok(ParsedRow {
        result: PointResult {
            point,
            metrics,
            seconds: float(17, f(17))?,
            best,
            greedy,
            outlook: None,
        },
        id: f(19).to_string(),
        context: RowContext {
            experiment: f(0).to_string(),
            seed: f(7).parse().map_err(|_| bad(7))?,
            rounds: num(8)?,
            steps: num(9)?,
        },
    })
}

/// The whole CSV file as bytes.
pub fn csv_bytes(records: &[Vec<String>]) -> Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(COLUMNS).map_err(|e| Error::encoding("CSV", e))?;
    for r in records {
        w.write_record(r).map_err(|e| Error::encoding("CSV", e))?;
    }
    w.into_inner().map_err(|e| Error::encoding("CSV", e))
}

/// Makes sure `dir` exists and is writable, before any work is done.
pub fn prepare_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, "cannot create output folder", e))?;
    let probe = dir.join(format!(".isac-write-test-{}", std::process::id()));
    std::fs::write(&probe, b"").map_err(|e| Error::io(dir, "output folder is not writable", e))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Writes `bytes` to `path` atomically (see [`crate::output::atomic`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    crate::output::atomic::write(path, bytes).map_err(|e| Error::write(path, "cannot write", e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::point::Method;
    use crate::point::Mode;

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
            best: vec![Metric::StateMse],
            greedy: false,
            outlook: None,
        };
        let ctx = RowContext {
            experiment: "e".into(),
            seed: 7,
            rounds: 10,
            steps: 20,
        };
        let rec = csv_record(&ctx, &r, "00ff");
        assert_eq!(rec.len(), COLUMNS.len());
        let check = rec[CHECK].clone();
        assert_eq!(
            rec.join(","),
            format!("e,pca,offline,,20;20,4;2,6,7,10,20,0.5;1.25,1.5,,0;0,0.1,,0,0.123,state_mse,00ff,{check}")
        );
        let bytes = csv_bytes(std::slice::from_ref(&rec)).unwrap();
        let text = String::from_utf8(bytes).unwrap();
        assert!(text.starts_with("experiment,method,mode,search,obs_dims,comp_dims,budget,seed,"));

        // Read back: the same result; any edited field but `seconds` is caught.
        let back = parse_record(&rec).unwrap();
        assert_eq!(back.result.point, r.point);
        assert_eq!(back.result.metrics, r.metrics);
        assert_eq!(back.result.best, r.best);
        assert_eq!(back.id, "00ff");
        assert_eq!(back.context, ctx);
        let mut slower = rec.clone();
        slower[SECONDS] = "9.000".into();
        assert!(parse_record(&slower).is_ok());
        for i in (0..COLUMNS.len()).filter(|&i| i != SECONDS) {
            let mut edited = rec.clone();
            edited[i].push('1');
            assert!(parse_record(&edited).is_err(), "edit of {} not caught", COLUMNS[i]);
        }
    }
}
