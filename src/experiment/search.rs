//! Choosing splits of a budget (Sec. III-B, the allocation question): the
//! best split of every budget group of an exhaustive sweep is marked, and
//! the greedy marginal-gain allocator walks the budgets one dimension at a
//! time.

use std::collections::BTreeMap;

use rayon::prelude::*;

use crate::error::Result;
use crate::experiment::evaluate::Evaluator;
use crate::experiment::interrupt;
use crate::experiment::plan::{Plan, Unit};
use crate::experiment::sweep::GreedySearch;
use crate::output::results::PointResult;
use crate::point::Metric;

/// Index of the smallest finite `value` (the first on ties).
pub fn argmin<T>(items: &[T], value: impl Fn(&T) -> Option<f64>) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for (i, v) in items.iter().enumerate().filter_map(|(i, t)| value(t).map(|v| (i, v))) {
        if v.is_finite() && best.is_none_or(|(_, b)| v < b) {
            best = Some((i, v));
        }
    }
    best.map(|b| b.0)
}

/// The greedy marginal-gain allocator: from nothing sent, add one dimension
/// at a time to the sensor whose extra dimension lowers the objective most
/// (`lqr_cost` online, `state_mse` offline). Returns every candidate
/// evaluated at a listed budget; the chosen one is marked best. `None`
/// when a stop was asked for before the search finished.
pub fn greedy(eval: &Evaluator<'_>, search: &GreedySearch) -> Result<Option<Vec<PointResult>>> {
    let mut current = vec![0; search.obs_dims.len()];
    let objective = Metric::objective(search.mode);
    let mut rows = Vec::new();
    for r in 1..=search.most() {
        if interrupt::requested() {
            return Ok(None);
        }
        let mut evaluated = search
            .candidates(&current)
            .par_iter()
            .map(|p| eval.evaluate(p, true))
            .collect::<Result<Vec<_>>>()?;
        if evaluated.is_empty() {
            break;
        }
        // Every candidate undefined (all rounds diverged): keep the first.
        let w = argmin(&evaluated, |r| r.value(objective)).unwrap_or(0);
        current = evaluated[w].point.comp_dims.clone();
        if search.budgets.contains(&r) {
            evaluated[w].best.push(objective);
            rows.extend(evaluated);
        }
    }
    Ok(Some(rows))
}

/// The rows of `plan`'s units that `mine` selects, in plan order (a greedy
/// search's rows in the order it found them), with the best split of every
/// budget group marked when `mark` (a shard cannot: its groups may be split).
pub fn assemble(plan: &Plan, mut rows_of: Vec<Vec<PointResult>>, mine: &[bool], mark: bool) -> Vec<PointResult> {
    let mut groups: BTreeMap<usize, Vec<(usize, usize)>> = BTreeMap::new();
    for (u, unit) in plan.units.iter().enumerate() {
        if let Unit::Point { group, .. } = unit {
            for (i, r) in rows_of[u].iter_mut().enumerate() {
                r.best.clear();
                if let (Some(g), true) = (group, mark) {
                    groups.entry(*g).or_default().push((u, i));
                }
            }
        }
    }
    for members in groups.values() {
        for metric in Metric::ALL {
            let rows: Vec<&PointResult> = members.iter().map(|&(u, i)| &rows_of[u][i]).collect();
            if let Some(w) = argmin(&rows, |r| r.value(metric)) {
                let (u, i) = members[w];
                rows_of[u][i].best.push(metric);
            }
        }
    }
    rows_of
        .into_iter()
        .enumerate()
        .filter(|(u, _)| mine[*u])
        .flat_map(|(_, rows)| rows)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::config::parse;
    use crate::point::Point;
    use crate::simulation::metrics::{Estimate, PointMetrics};
    use crate::system::System;

    const TWO: &str = r#"
        [[sensors]]
        obs_dim = 3
        [[sensors]]
        obs_dim = 3
        noise = 10
        [simulation]
        train_rounds = 4
        test_rounds = 40
        steps = 30
        [sweep]
        methods = ["task"]
        budgets = [2]
    "#;

    fn result(point: &Point, l3: Option<f64>, l2: f64) -> PointResult {
        let e = |mean| Estimate { mean, std_err: 0.0 };
        PointResult {
            point: point.clone(),
            metrics: PointMetrics {
                recon_mse: vec![None; 2],
                state_mse: Some(e(l2)),
                lqr_cost: l3.map(e),
                diverged_rounds: 0,
            },
            seconds: 0.0,
            best: vec![Metric::StateMse],
            greedy: false,
            outlook: None,
        }
    }

    #[test]
    fn argmin_skips_undefined_and_non_finite_values_and_keeps_the_first_tie() {
        let v = [
            Some(3.0),
            None,
            Some(f64::NAN),
            Some(1.0),
            Some(1.0),
            Some(f64::INFINITY),
        ];
        assert_eq!(argmin(&v, |x| *x), Some(3));
        assert_eq!(argmin(&[None, Some(f64::NAN)], |x: &Option<f64>| *x), None);
    }

    #[test]
    fn each_budget_group_marks_its_best_split_by_each_metric() {
        let exp = parse(TWO, "t.toml", "t", &[]).unwrap();
        let plan = Plan::new(&exp);
        // The splits of budget 2: (0,2), (1,1), (2,0).
        let points: Vec<Point> = plan
            .units
            .iter()
            .map(|u| match u {
                Unit::Point { point, .. } => point.clone(),
                Unit::Greedy { .. } => unreachable!(),
            })
            .collect();
        assert_eq!(points.len(), 3);
        let rows = vec![
            vec![result(&points[0], Some(9.0), 1.0)],
            vec![result(&points[1], None, 2.0)],
            vec![result(&points[2], Some(5.0), 3.0)],
        ];
        let all = assemble(&plan, rows.clone(), &[true; 3], true);
        let best: Vec<&[Metric]> = all.iter().map(|r| r.best.as_slice()).collect();
        assert_eq!(best, [&[Metric::StateMse][..], &[], &[Metric::LqrCost]]);
        // Unmarked (a shard), the stale marks are cleared; `mine` selects rows.
        let shard = assemble(&plan, rows, &[false, true, true], false);
        assert_eq!(shard.len(), 2);
        assert!(shard.iter().all(|r| r.best.is_empty()));
    }

    #[test]
    fn greedy_adds_one_dimension_at_a_time_and_reports_the_listed_budgets() {
        let exp = parse(
            &TWO.replace("budgets = [2]", "budgets = [1, 3]\nsearch = \"greedy\""),
            "t.toml",
            "t",
            &[],
        )
        .unwrap();
        let plan = Plan::new(&exp);
        let Unit::Greedy { search } = &plan.units[0] else {
            panic!("one greedy unit: {:?}", plan.units)
        };
        let system = System::build(&exp).unwrap();
        let fitted = Default::default();
        let eval = Evaluator {
            exp: &exp,
            system: &system,
            fitted: &fitted,
            plan: &plan,
        };
        let rows = greedy(&eval, search).unwrap().unwrap();
        // Budget 1: two candidates; budget 3: two candidates grown from budget 2's choice.
        let budgets: Vec<usize> = rows.iter().map(|r| r.point.budget()).collect();
        assert_eq!(budgets, [1, 1, 3, 3]);
        for b in [1, 3] {
            let at: Vec<&PointResult> = rows.iter().filter(|r| r.point.budget() == b).collect();
            let marked: Vec<&&PointResult> = at.iter().filter(|r| !r.best.is_empty()).collect();
            assert_eq!(marked.len(), 1, "one best at budget {b}");
            let min = at
                .iter()
                .filter_map(|r| r.value(Metric::LqrCost))
                .fold(f64::INFINITY, f64::min);
            assert_eq!(marked[0].value(Metric::LqrCost), Some(min));
            assert!(at.iter().all(|r| r.greedy));
        }
        // Budget 3's candidates are one base (a split of 2) plus one dimension each.
        let three: Vec<&Vec<usize>> = rows
            .iter()
            .filter(|r| r.point.budget() == 3)
            .map(|r| &r.point.comp_dims)
            .collect();
        let base: Vec<usize> = (0..2).map(|s| three.iter().map(|c| c[s]).min().unwrap()).collect();
        assert_eq!(base.iter().sum::<usize>(), 2, "{three:?}");
        assert_eq!(
            search
                .candidates(&base)
                .iter()
                .map(|p| &p.comp_dims)
                .collect::<Vec<_>>(),
            three
        );
    }
}
