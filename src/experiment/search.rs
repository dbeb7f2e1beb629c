//! Choosing splits of a budget (Sec. III-B, the allocation question): the
//! best split of every budget group of an exhaustive sweep is marked, the
//! greedy marginal-gain allocator walks the budgets one dimension at a
//! time, and the local search steps in blocks of N_x dimensions and then
//! exchanges dimensions between sensors. Every choice is made on the selection rounds (their own random
//! streams), and the rows report the test rounds, so a choice never peeks
//! at the values it is reported with.

use std::collections::{BTreeMap, HashMap};

use rayon::prelude::*;

use crate::base::error::Result;
use crate::base::interrupt;
use crate::base::point::{Best, Metric, Point};
use crate::config::points::AllocationSearch;
use crate::config::{BudgetRule, Search};
use crate::experiment::evaluate::Evaluator;
use crate::experiment::plan::{Plan, Unit, CONFIRMED};
use crate::experiment::row::PointResult;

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
/// on the selection rounds (`lqr_cost` online, `state_mse` offline).
/// Returns every candidate of every step, in the order evaluated; the
/// chosen splits are marked by [`assemble`]. `None` when a stop was asked
/// for before the search finished.
pub fn greedy(eval: &Evaluator<'_>, search: &AllocationSearch, keep_rounds: bool) -> Result<Option<Vec<PointResult>>> {
    let mut current = vec![0; search.obs_dims.len()];
    let objective = Metric::objective(search.mode);
    let mut rows = Vec::new();
    for _ in 1..=search.most() {
        if interrupt::requested() {
            return Ok(None);
        }
        let evaluated = search
            .candidates(&current)
            .par_iter()
            .map(|p| eval.evaluate(p, Some(Search::Greedy), true))
            .collect::<Result<Vec<_>>>()?;
        if evaluated.is_empty() {
            break;
        }
        current = evaluated[step_winner(&evaluated, objective)].point.comp_dims.clone();
        rows.extend(evaluated.into_iter().map(|r| without_rounds(r, keep_rounds)));
    }
    Ok(Some(rows))
}

/// `r` without its per-round values, unless `keep` (`--rounds`): a search
/// keeps only its rows' means.
fn without_rounds(r: PointResult, keep: bool) -> PointResult {
    if keep {
        r
    } else {
        PointResult { per_round: None, ..r }
    }
}

/// Runs an allocation search of any kind on `eval` (see [`greedy`],
/// [`local`] and [`predicted`]); `keep_rounds`: its rows keep their
/// per-round values.
pub fn run(eval: &Evaluator<'_>, search: &AllocationSearch, keep_rounds: bool) -> Result<Option<Vec<PointResult>>> {
    // Evaluates points in parallel for the search (on the selection rounds
    // too when `selecting`); `None` once a stop is asked for.
    let oracle = |points: &[Point], selecting: bool| -> Result<Option<Vec<PointResult>>> {
        if interrupt::requested() {
            return Ok(None);
        }
        let rows = points
            .par_iter()
            .map(|p| eval.evaluate(p, Some(search.kind), selecting))
            .collect::<Result<Vec<_>>>()?;
        Ok(Some(rows.into_iter().map(|r| without_rounds(r, keep_rounds)).collect()))
    };
    match search.kind {
        Search::Local => local(search, |p| oracle(p, true)),
        Search::Predicted => predicted(search, |p| oracle(p, false), |p| oracle(p, true)),
        Search::Greedy | Search::Exhaustive => greedy(eval, search, keep_rounds),
    }
}

/// The predictor-driven search (`search = "predicted"`, linear methods):
/// [`local`] with `predict` (the exact predictor, the points in mode
/// `predicted`) as its oracle, then, for each listed budget, the
/// [`CONFIRMED`] best predicted splits the rule allows are simulated with
/// `simulate` (test and selection rounds). Returns the predictions, then
/// the simulations; a budget's choice is made among the simulated rows on
/// the selection rounds. Replayable on stored rows, like [`local`].
pub fn predicted<P, S>(search: &AllocationSearch, predict: P, mut simulate: S) -> Result<Option<Vec<PointResult>>>
where
    P: FnMut(&[Point]) -> Result<Option<Vec<PointResult>>>,
    S: FnMut(&[Point]) -> Result<Option<Vec<PointResult>>>,
{
    let ahead = AllocationSearch {
        mode: crate::base::point::Mode::Predicted,
        ..search.clone()
    };
    let Some(mut rows) = local(&ahead, predict)? else {
        return Ok(None);
    };
    let objective = Metric::objective(ahead.mode);
    let mut confirm: Vec<Point> = Vec::new();
    let mut budgets = search.budgets.clone();
    budgets.sort_unstable();
    budgets.dedup();
    for b in budgets {
        let mut allowed: Vec<&PointResult> = rows
            .iter()
            .filter(|r| allows(search.rule, r.point.budget(), b))
            .collect();
        let value = |r: &PointResult| {
            r.selection_value(objective)
                .filter(|v| v.is_finite())
                .unwrap_or(f64::INFINITY)
        };
        allowed.sort_by(|x, y| value(x).total_cmp(&value(y)));
        for r in allowed.into_iter().take(CONFIRMED) {
            let p = search.point(r.point.comp_dims.clone());
            if !confirm.contains(&p) {
                confirm.push(p);
            }
        }
    }
    let Some(simulated) = simulate(&confirm)? else {
        return Ok(None);
    };
    rows.extend(simulated);
    Ok(Some(rows))
}

/// Whether `rule` lets a split of `spent` dims serve budget `budget`.
fn allows(rule: BudgetRule, spent: usize, budget: usize) -> bool {
    match rule {
        BudgetRule::Exact => spent == budget,
        BudgetRule::AtMost => spent <= budget,
    }
}

/// The local search (`search = "local"`), for each listed budget b in
/// increasing order: from nothing sent, the block step adds to one sensor
/// N_x dimensions (a compression is lossless for control only from N_x dims
/// up, so one-dimension gains mislead), or what its obs dim and the budget
/// allow, keeping the move that lowers the objective most on the selection
/// rounds, until b is spent; then the exchange step moves 1 or N_x
/// dimensions between two sensors while the best such move lowers it.
/// `evaluate` gives the results of points not evaluated before (in their
/// order), or `None` to stop; a split is evaluated once for all budgets.
/// Returns every evaluated split, in order. The search is a function of the
/// selection values alone, so replaying it on stored rows tells whether
/// they are all of its rows (the journal's completeness rule).
pub fn local<F>(search: &AllocationSearch, mut evaluate: F) -> Result<Option<Vec<PointResult>>>
where
    F: FnMut(&[Point]) -> Result<Option<Vec<PointResult>>>,
{
    let objective = Metric::objective(search.mode);
    let mut found: Vec<PointResult> = Vec::new();
    let mut index: HashMap<Vec<usize>, usize> = HashMap::new();
    // The indices (into `found`) of `moves`, evaluating the new ones.
    let mut visit = |moves: Vec<Point>, found: &mut Vec<PointResult>| -> Result<Option<Vec<usize>>> {
        let new: Vec<Point> = moves
            .iter()
            .filter(|p| !index.contains_key(&p.comp_dims))
            .cloned()
            .collect();
        if !new.is_empty() {
            let Some(rows) = evaluate(&new)? else {
                return Ok(None);
            };
            for r in rows {
                index.insert(r.point.comp_dims.clone(), found.len());
                found.push(r);
            }
        }
        Ok(moves.iter().map(|p| index.get(&p.comp_dims).copied()).collect())
    };
    let value = |r: &PointResult| r.selection_value(objective).filter(|v| v.is_finite());
    let mut budgets = search.budgets.clone();
    budgets.sort_unstable();
    budgets.dedup();
    for b in budgets {
        let mut current = vec![0; search.obs_dims.len()];
        let mut current_value = None;
        loop {
            let moves = search.blocks(&current, b);
            if moves.is_empty() {
                break;
            }
            let Some(ids) = visit(moves, &mut found)? else {
                return Ok(None);
            };
            // The first move when none is defined (every round diverged).
            let w = argmin(&ids, |&i| value(&found[i])).map_or(ids[0], |w| ids[w]);
            current = found[w].point.comp_dims.clone();
            current_value = value(&found[w]);
        }
        loop {
            let moves = search.exchanges(&current);
            if moves.is_empty() {
                break;
            }
            let Some(ids) = visit(moves, &mut found)? else {
                return Ok(None);
            };
            let Some(w) = argmin(&ids, |&i| value(&found[i])).map(|w| ids[w]) else {
                break;
            };
            match (value(&found[w]), current_value) {
                (Some(v), Some(c)) if v >= c => break,
                _ => {
                    current = found[w].point.comp_dims.clone();
                    current_value = value(&found[w]);
                }
            }
        }
    }
    Ok(Some(found))
}

/// Marks the chosen splits of a local or predicted search's rows: for each
/// listed budget b, the row with the smallest selection objective among
/// those in the search's mode (not a predicted search's predictions) that
/// the rule allows (budget = b, or <= b under `at-most`; the first on ties).
fn mark_allowed(search: &AllocationSearch, rows: &mut [PointResult]) {
    let objective = Metric::objective(search.mode);
    for &b in &search.budgets {
        let allowed: Vec<usize> = (0..rows.len())
            .filter(|&i| rows[i].point.mode == search.mode && allows(search.rule, rows[i].point.budget(), b))
            .collect();
        if let Some(w) = argmin(&allowed, |&i| rows[i].selection_value(objective)) {
            rows[allowed[w]].best.push(Best::of(objective, b));
        }
    }
}

/// The candidate a greedy step keeps: the smallest selection value of
/// `objective`, the first on ties; the first when every one is undefined
/// (all rounds diverged).
pub fn step_winner(candidates: &[PointResult], objective: Metric) -> usize {
    argmin(candidates, |r| r.selection_value(objective)).unwrap_or(0)
}

/// Marks the chosen splits of a greedy search's rows (`rows`, every step's
/// candidates in order): the step winner at every budget of the path, and
/// for each listed budget b the split chosen for it: the winner at b
/// (`exact`) or the best winner at budgets up to b on the selection rounds
/// (`at-most`, the smallest budget on ties).
fn mark_greedy(search: &AllocationSearch, rows: &mut [PointResult]) {
    let objective = Metric::objective(search.mode);
    let mut winners: BTreeMap<usize, usize> = BTreeMap::new();
    let mut start = 0;
    while start < rows.len() {
        let budget = rows[start].point.budget();
        let len = rows[start..].iter().take_while(|r| r.point.budget() == budget).count();
        winners.insert(budget, start + step_winner(&rows[start..start + len], objective));
        start += len;
    }
    for &b in &search.budgets {
        let chosen = match search.rule {
            BudgetRule::Exact => winners.get(&b).copied(),
            BudgetRule::AtMost => {
                let upto: Vec<usize> = winners.range(..=b).map(|(_, &i)| i).collect();
                argmin(&upto, |&i| rows[i].selection_value(objective)).map(|w| upto[w])
            }
        };
        if let Some(i) = chosen {
            rows[i].best.push(Best::of(objective, b));
        }
    }
}

/// The rows of `plan`'s units that `mine` selects, in plan order (a greedy
/// search's rows in the order it found them), with the chosen split of
/// every budget group marked when `mark` (a shard cannot: its groups may be
/// split; a greedy search is never split, so its marks always are). The
/// choice is made on the selection rounds, by each metric.
pub fn assemble(plan: &Plan, mut rows_of: Vec<Vec<PointResult>>, mine: &[bool], mark: bool) -> Vec<PointResult> {
    let mut groups: BTreeMap<usize, Vec<(usize, usize)>> = BTreeMap::new();
    for (u, unit) in plan.units.iter().enumerate() {
        for r in rows_of[u].iter_mut() {
            r.best.clear();
        }
        match unit {
            Unit::Point { groups: of, .. } if mark => {
                for i in 0..rows_of[u].len() {
                    for &g in of {
                        groups.entry(g).or_default().push((u, i));
                    }
                }
            }
            Unit::Greedy { search } if search.kind != Search::Greedy => mark_allowed(search, &mut rows_of[u]),
            Unit::Greedy { search } => mark_greedy(search, &mut rows_of[u]),
            Unit::Point { .. } => {}
        }
    }
    for (g, members) in &groups {
        for metric in Metric::ALL {
            let rows: Vec<&PointResult> = members.iter().map(|&(u, i)| &rows_of[u][i]).collect();
            if let Some(w) = argmin(&rows, |r| r.selection_value(metric)) {
                let (u, i) = members[w];
                rows_of[u][i].best.push(plan.group_mark(*g, metric));
            }
        }
    }
    for rows in &mut rows_of {
        for r in rows {
            r.best.sort();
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
    use crate::base::point::Point;
    use crate::config::parse;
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

    /// A row of `point` with test L3 `l3` and L2 `l2`, and selection values
    /// `sel` (L3, L2).
    fn result(point: &Point, l3: Option<f64>, l2: f64, sel: (Option<f64>, f64)) -> PointResult {
        let e = |mean| Estimate { mean, std_err: 0.0 };
        PointResult {
            best: vec![Best::of(Metric::StateMse, 9)],
            selection: Some(crate::experiment::row::Selection {
                lqr_cost: sel.0,
                state_mse: Some(sel.1),
            }),
            ..PointResult::new(
                point.clone(),
                PointMetrics {
                    recon_mse: vec![None; 2],
                    state_mse: Some(e(l2)),
                    lqr_cost: l3.map(e),
                    ..Default::default()
                },
                0.0,
            )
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

    fn marks(rows: &[PointResult]) -> Vec<String> {
        rows.iter().map(|r| crate::base::point::join(&r.best)).collect()
    }

    #[test]
    fn each_budget_group_marks_its_best_split_on_the_selection_rounds() {
        let exp = parse(&TWO.replace("budgets = [2]", "budgets = [1, 2]"), "t.toml", "t", &[]).unwrap();
        let plan = Plan::new(&exp);
        // At most 1: (0,1), (1,0); at most 2: those and (0,2), (1,1), (2,0).
        let points: Vec<Point> = plan
            .units
            .iter()
            .map(|u| match u {
                Unit::Point { point, .. } => point.clone(),
                Unit::Greedy { .. } => unreachable!(),
            })
            .collect();
        let dims: Vec<&[usize]> = points.iter().map(|p| p.comp_dims.as_slice()).collect();
        assert_eq!(dims, [&[0, 1][..], &[1, 0], &[0, 2], &[1, 1], &[2, 0]]);
        assert_eq!(plan.group_budgets, [1, 2]);
        // The test values would choose otherwise: the marks follow the selection values.
        let rows = vec![
            vec![result(&points[0], Some(1.0), 1.0, (Some(8.0), 3.0))],
            vec![result(&points[1], Some(9.0), 9.0, (Some(4.0), 2.0))],
            vec![result(&points[2], None, 2.0, (None, 7.0))],
            vec![result(&points[3], Some(5.0), 3.0, (Some(6.0), 1.0))],
            vec![result(&points[4], Some(0.5), 0.5, (Some(7.0), 9.0))],
        ];
        let all = assemble(&plan, rows.clone(), &[true; 5], true);
        assert_eq!(
            marks(&all),
            ["", "lqr_cost@1;lqr_cost@2;state_mse@1", "", "state_mse@2", ""]
        );
        // Unmarked (a shard), the stale marks are cleared; `mine` selects rows.
        let shard = assemble(&plan, rows, &[false, true, true, true, true], false);
        assert_eq!(shard.len(), 4);
        assert!(shard.iter().all(|r| r.best.is_empty()));
    }

    #[test]
    fn local_search_steps_in_blocks_where_single_dimensions_mislead() {
        // A sensor helps only from N_x = 4 dims up (as a compression is
        // lossless for control only from N_x dims): no single dimension
        // lowers the cost, so a one-dimension step is blind, a block is not.
        let search = AllocationSearch {
            kind: Search::Local,
            method: crate::base::point::Method::Pca,
            mode: crate::base::point::Mode::Online,
            obs_dims: vec![6, 6, 6],
            budgets: vec![4, 8],
            rule: BudgetRule::AtMost,
            bits: Vec::new(),
            state_dim: crate::model::NX,
            loss: None,
            delay: None,
            threshold: None,
        };
        let cost = |c: &[usize]| {
            let gain: f64 = [30.0, 25.0, 20.0]
                .iter()
                .zip(c)
                .filter(|(_, &k)| k >= 4)
                .map(|(g, _)| g)
                .sum();
            100.0 - gain - 0.1 * c.iter().sum::<usize>() as f64
        };
        // Rows valued by `cost` on the selection rounds (plus `noise` per dim of sensor 3).
        let rows_of = |points: &[Point], noise: f64| -> Result<Option<Vec<PointResult>>> {
            Ok(Some(
                points
                    .iter()
                    .map(|p| PointResult {
                        selection: Some(crate::experiment::row::Selection {
                            state_mse: None,
                            lqr_cost: Some(cost(&p.comp_dims) + noise * p.comp_dims[2] as f64),
                        }),
                        ..PointResult::new(p.clone(), PointMetrics::default(), 0.0)
                    })
                    .collect(),
            ))
        };
        let mut asked = 0;
        let rows = local(&search, |points| {
            asked += points.len();
            rows_of(points, 0.0)
        })
        .unwrap()
        .unwrap();
        assert_eq!(asked, rows.len(), "every split is evaluated once");
        let mut rows = rows;
        mark_allowed(&search, &mut rows);
        let chosen = |b: usize| {
            let mark = Best::of(Metric::LqrCost, b);
            rows.iter()
                .find(|r| r.best.contains(&mark))
                .map(|r| r.point.comp_dims.clone())
        };
        // The exhaustive optimum of every budget, by brute force.
        for b in [4, 8] {
            let mut best: Option<(f64, Vec<usize>)> = None;
            for split in crate::config::splits::allowed(b, &search.obs_dims, BudgetRule::AtMost) {
                let v = cost(&split);
                if best.as_ref().is_none_or(|(w, _)| v < *w) {
                    best = Some((v, split));
                }
            }
            assert_eq!(chosen(b), best.map(|b| b.1), "budget {b}");
        }
        let exhaustive = crate::config::splits::allowed(8, &search.obs_dims, BudgetRule::AtMost).len();
        assert!(
            rows.len() * 4 < exhaustive,
            "{} evaluations of {exhaustive}",
            rows.len()
        );
        // A stop asked for mid-search ends it without rows.
        assert!(local(&search, |_| Ok(None)).unwrap().is_none());

        // The predicted search walks the same path on the predictions, then
        // simulates at most CONFIRMED splits per budget and chooses among them.
        let mut found = predicted(&search, |p| rows_of(p, 0.0), |p| rows_of(p, 0.01))
            .unwrap()
            .unwrap();
        let (ahead, simulated): (Vec<&PointResult>, Vec<&PointResult>) = found
            .iter()
            .partition(|r| r.point.mode == crate::base::point::Mode::Predicted);
        assert_eq!(ahead.len(), rows.len(), "the local search's path, on the predictor");
        assert!(simulated.len() <= CONFIRMED * search.budgets.len() && !simulated.is_empty());
        assert!(simulated.iter().all(|r| r.point.mode == search.mode));
        mark_allowed(&search, &mut found);
        for b in [4, 8] {
            let mark = Best::of(Metric::LqrCost, b);
            let marked: Vec<&PointResult> = found.iter().filter(|r| r.best.contains(&mark)).collect();
            assert_eq!(marked.len(), 1);
            assert_eq!(marked[0].point.mode, search.mode, "chosen among the simulated rows");
            assert_eq!(Some(marked[0].point.comp_dims.clone()), chosen(b), "budget {b}");
        }
    }

    #[test]
    fn greedy_adds_one_dimension_at_a_time_and_chooses_on_the_selection_rounds() {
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
        let eval = Evaluator::new(&exp, &system, &fitted, &plan);
        let rows = greedy(&eval, search, false).unwrap().unwrap();
        // Every step's candidates: two per budget, each grown from the step before's winner.
        let budgets: Vec<usize> = rows.iter().map(|r| r.point.budget()).collect();
        assert_eq!(budgets, [1, 1, 2, 2, 3, 3]);
        let mut current = vec![0, 0];
        for step in rows.chunks(2) {
            let dims: Vec<&Vec<usize>> = step.iter().map(|r| &r.point.comp_dims).collect();
            let expected: Vec<Vec<usize>> = search.candidates(&current).into_iter().map(|p| p.comp_dims).collect();
            assert_eq!(dims, expected.iter().collect::<Vec<_>>());
            let sel: Vec<f64> = step
                .iter()
                .map(|r| r.selection_value(Metric::LqrCost).unwrap())
                .collect();
            let w = if sel[1] < sel[0] { 1 } else { 0 };
            current = step[w].point.comp_dims.clone();
            assert!(step
                .iter()
                .all(|r| r.search == Some(Search::Greedy) && r.selection.is_some()));
            // Selection and test rounds are different rounds.
            assert_ne!(step[0].selection_value(Metric::LqrCost), step[0].value(Metric::LqrCost));
        }
        let all = assemble(&plan, vec![rows], &[true], true);
        let marked: Vec<(usize, &PointResult)> = all.iter().enumerate().filter(|(_, r)| !r.best.is_empty()).collect();
        // Budget 1: the step's winner; budget 3 (at most): the best winner of budgets 1..=3.
        let winner = |b: usize| {
            let at: Vec<&PointResult> = all.iter().filter(|r| r.point.budget() == b).collect();
            let sel = |r: &PointResult| r.selection_value(Metric::LqrCost).unwrap();
            if sel(at[1]) < sel(at[0]) {
                at[1].clone()
            } else {
                at[0].clone()
            }
        };
        let w1 = winner(1);
        assert!(w1.best.contains(&Best::of(Metric::LqrCost, 1)));
        let best3 = (1..=3)
            .map(winner)
            .min_by(|a, b| {
                a.selection_value(Metric::LqrCost)
                    .unwrap()
                    .total_cmp(&b.selection_value(Metric::LqrCost).unwrap())
            })
            .unwrap();
        assert!(best3.best.contains(&Best::of(Metric::LqrCost, 3)));
        assert!(marked.len() <= 2);
    }
}
