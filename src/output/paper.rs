//! The paper's numbers, extracted from its figures and Table I
//! (`results/paper/values.csv`, compiled in so `isac plot` and the summary
//! of `isac run` work from any folder). Used for comparison only: nothing
//! `isac` computes reads them.

use std::collections::BTreeMap;

use crate::base::point::Method;
use crate::experiment::row::PointResult;

/// `figure,panel,metric,series,x,y`, one value a line.
const VALUES: &str = include_str!("../../results/paper/values.csv");

/// The paper's values of one figure (or `table1`): (metric, series) -> (x, y) points.
pub fn values(fig: &str) -> BTreeMap<(String, String), Vec<(f64, f64)>> {
    let mut out: BTreeMap<(String, String), Vec<(f64, f64)>> = BTreeMap::new();
    let mut reader = csv::Reader::from_reader(VALUES.as_bytes());
    for rec in reader.records().flatten() {
        if rec.get(0) != Some(fig) {
            continue;
        }
        let (Some(m), Some(s), Some(x), Some(y)) = (rec.get(2), rec.get(3), rec.get(4), rec.get(5)) else {
            continue;
        };
        if let (Ok(x), Ok(y)) = (x.parse::<f64>(), y.parse::<f64>()) {
            out.entry((m.to_string(), s.to_string())).or_default().push((x, y));
        }
    }
    out
}

/// The paper's series names and x coordinate for a row of experiment
/// `figure`, following how `values.csv` names them: single-sensor figures
/// (`uc` over obs dims; `pca-online`, `ae-offline`, ... over the comp dim,
/// or over the obs dim when `over_obs`); two-sensor rows: UC by which
/// sensors send (`uc-sensor1`, `uc-20-both`: a level, at any x), a split by its first
/// sensor's dims (`ae`, Fig. 6), a budget's best split by the budget
/// (`ae-optimal`, Fig. 7), the split the paper found best (`ae-optimal-4-2`, Table I).
fn keys(r: &PointResult, over_obs: bool) -> Vec<(String, Option<f64>)> {
    let p = &r.point;
    let m = p.method.name();
    let mut out = Vec::new();
    if let [o] = p.obs_dims[..] {
        if p.method == Method::Uc {
            out.push(("uc".to_string(), Some(o as f64)));
            // UC at one obs dim drawn as a level across a figure (`uc-20`).
            out.push((format!("uc-{o}"), None));
        } else {
            let x = if over_obs { o } else { p.comp_dims[0] };
            out.push((format!("{m}-{}", p.mode.name()), Some(x as f64)));
        }
        return out;
    }
    let budget = p.budget() as f64;
    if p.method == Method::Uc {
        let sending: Vec<usize> = (0..p.comp_dims.len()).filter(|&s| p.comp_dims[s] > 0).collect();
        match sending[..] {
            [s] => out.push((format!("uc-sensor{}", s + 1), None)),
            _ if sending.len() == p.comp_dims.len() && p.obs_dims.iter().all(|&o| o == p.obs_dims[0]) => {
                out.push((format!("uc-{}-both", p.obs_dims[0]), None))
            }
            _ => {}
        }
        return out;
    }
    // Fig. 6: the splits (x, 6 - x) of budget 6, by the first sensor's dims.
    if p.budget() == 6 {
        out.push((m.to_string(), Some(p.comp_dims[0] as f64)));
    }
    for b in &r.best {
        out.push((format!("{m}-optimal"), Some(b.budget as f64)));
    }
    let split: Vec<String> = p.comp_dims.iter().map(|k| k.to_string()).collect();
    out.push((format!("{m}-optimal-{}", split.join("-")), Some(budget)));
    out
}

/// The paper's value of `metric` for row `r` of experiment `figure`, if it
/// has one (`over_obs`: the figure's compressed series run over obs dims).
pub fn value(
    table: &BTreeMap<(String, String), Vec<(f64, f64)>>,
    r: &PointResult,
    metric: &str,
    over_obs: bool,
) -> Option<f64> {
    keys(r, over_obs).into_iter().find_map(|(series, x)| {
        // A budget's chosen split carries the paper's optimum (`ae-optimal`)
        // only for the metric and budget it is chosen by; `ae-optimal-4-2`
        // names its split.
        if series.ends_with("-optimal")
            && !r
                .best
                .iter()
                .any(|b| b.metric.name() == metric && Some(b.budget as f64) == x)
        {
            return None;
        }
        table
            .get(&(metric.to_string(), series))?
            .iter()
            .find(|(px, _)| x.is_none_or(|x| *px == x))
            .map(|&(_, y)| y)
    })
}
