//! Per-round values (`isac run --rounds`): `OUT/<name>_rounds.csv`, one line
//! per test round of every simulated row, in the results file's row order
//! and round order, so that two rows can be compared round by round, also
//! across configs: the test rounds are a pure function of the run seed,
//! the plant, the sensors and `[simulation]`, so two configs that share
//! them (and `common_noise`) simulate the same rounds, and a difference
//! taken per round and then averaged is paired, with the standard error
//! of the per-round differences.
//!
//! Columns (in [`RoundRow`] order): `point_id` (the results file's), the
//! row's coordinates `method,mode,search,obs_dims,comp_dims,bits,loss,delay,threshold,cost_ratio`, then
//! `round` (from 0), `state_mse` (the round's L2) and `lqr_cost` (its L3,
//! the mean stage cost over its steps). Both are empty for a round whose
//! loop diverged; `lqr_cost` is empty offline. The row's `state_mse` and
//! `lqr_cost` in the results file are the means of these over the bounded
//! rounds. Predicted rows have no rounds and are left out.

use std::path::Path;

use crate::base::error::Result;
use crate::base::files::{typed_csv_bytes, write_atomic};
use crate::base::point::join;
use crate::config::Search;
use crate::experiment::plan::Plan;
use crate::experiment::row::PointResult;

/// One test round of one row.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RoundRow {
    /// The row's `point_id` in the results file.
    pub point_id: String,
    /// `uc`, `pca`, `ae` or `task`.
    pub method: String,
    /// `online` or `offline`.
    pub mode: String,
    /// The allocation search that found the row (empty for a sweep point).
    pub search: String,
    /// Per-sensor obs dims, `;`-joined.
    pub obs_dims: String,
    /// Per-sensor comp dims, `;`-joined.
    pub comp_dims: String,
    /// Per-sensor bits, `;`-joined (empty for real-valued links).
    pub bits: String,
    /// Every link's loss probability (empty on ideal links; the results
    /// file's `loss`).
    pub loss: String,
    /// Every link's delay in steps (empty on ideal links).
    pub delay: String,
    /// Event-triggered sending's threshold (empty when every step sends).
    pub threshold: String,
    /// The innovation code's target cost ratio (empty for other methods).
    pub cost_ratio: String,
    /// The test round, from 0.
    pub round: usize,
    /// The round's state MSE (L2, eq. (9)); `None` when its loop diverged.
    pub state_mse: Option<f64>,
    /// The round's mean stage cost (L3, eq. (10)); `None` when its loop
    /// diverged, and offline.
    pub lqr_cost: Option<f64>,
}

/// The lines of `results` that have per-round values, in row order.
pub fn rows(plan: &Plan, results: &[PointResult]) -> Vec<RoundRow> {
    let mut out = Vec::new();
    for r in results {
        let Some(per_round) = &r.per_round else {
            continue;
        };
        // The row's identity and coordinates, once for all its rounds.
        let p = &r.point;
        let row = RoundRow {
            point_id: plan.row_id(p, r.search),
            method: p.method.name().to_string(),
            mode: p.mode.name().to_string(),
            search: r.search.map_or("", Search::name).to_string(),
            obs_dims: join(&p.obs_dims),
            comp_dims: join(&p.comp_dims),
            bits: join(&p.bits),
            loss: p.loss.map_or(String::new(), |l| l.get().to_string()),
            delay: p.delay.map_or(String::new(), |d| d.to_string()),
            threshold: p.threshold.map_or(String::new(), |d| d.get().to_string()),
            cost_ratio: p.cost_ratio.map_or(String::new(), |r| r.get().to_string()),
            round: 0,
            state_mse: None,
            lqr_cost: None,
        };
        for (round, (state_mse, lqr_cost)) in per_round.state_mse.iter().zip(&per_round.lqr_cost).enumerate() {
            out.push(RoundRow {
                round,
                state_mse: *state_mse,
                lqr_cost: *lqr_cost,
                ..row.clone()
            });
        }
    }
    out
}

/// Writes the per-round lines of `results` to `path` atomically; returns
/// how many rows had them.
pub fn write(path: &Path, plan: &Plan, results: &[PointResult]) -> Result<usize> {
    let lines = rows(plan, results);
    let bytes = if lines.is_empty() {
        // The header alone, so that a reader finds the columns.
        format!("{}\n", COLUMNS.join(",")).into_bytes()
    } else {
        typed_csv_bytes(&lines, "rounds CSV")?
    };
    write_atomic(path, &bytes)?;
    Ok(results.iter().filter(|r| r.per_round.is_some()).count())
}

/// The header of a rounds file.
pub const COLUMNS: [&str; 14] = [
    "point_id",
    "method",
    "mode",
    "search",
    "obs_dims",
    "comp_dims",
    "bits",
    "loss",
    "delay",
    "threshold",
    "cost_ratio",
    "round",
    "state_mse",
    "lqr_cost",
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_header_names_the_fields_in_order() {
        let row = RoundRow {
            point_id: "p".into(),
            method: "pca".into(),
            mode: "online".into(),
            search: String::new(),
            obs_dims: "20".into(),
            comp_dims: "4".into(),
            bits: String::new(),
            loss: "0.25".into(),
            delay: "1".into(),
            threshold: String::new(),
            cost_ratio: String::new(),
            round: 3,
            state_mse: Some(1.5),
            lqr_cost: None,
        };
        let text = String::from_utf8(typed_csv_bytes(&[row], "rounds CSV").unwrap()).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next().unwrap(), COLUMNS.join(","));
        assert_eq!(lines.next().unwrap(), "p,pca,online,,20,4,,0.25,1,,,3,1.5,");
    }
}
