//! Sweep expansion: an [`Experiment`] becomes the list of points it evaluates.
//!
//! A point is (method, mode, obs dim per sensor, comp dim per sensor). Each
//! `[sweep]` contributes the product of its lists; `uc` contributes one
//! online point per obs dim (its comp dim is its obs dim). Points repeated
//! across sweeps are evaluated once, at their first position.

use crate::base::point::{Exact, Method, Mode, Point};
use crate::config::splits::{allowed, bit_splits, Setting};
use crate::config::{Allocation, BudgetRule, Experiment, Search, Sweep};
use crate::model::NX;

/// The comp dims and bits per sensor of every point a sweep gives at `obs`
/// (none for budgets searched: their points are found while the search runs).
fn settings(sw: &Sweep, method: Method, obs: &[usize]) -> Vec<Setting> {
    if let Allocation::BitBudgets(..) = &sw.allocation {
        let mut out: Vec<Setting> = Vec::new();
        for s in marked_budgets(sw, obs).into_iter().flat_map(|(_, _, allowed)| allowed) {
            if !out.contains(&s) {
                out.push(s);
            }
        }
        return out;
    }
    let splits = allocations(sw, method, obs).unwrap_or_default();
    if method.is_innovation() {
        // The code brings its own quantiser: no bits per component.
        return splits.into_iter().map(|k| (k, Vec::new())).collect();
    }
    splits
        .into_iter()
        .flat_map(|k| sw.bits.iter().map(move |b| (k.clone(), b.clone())))
        .collect()
}

/// The cost ratios of a sweep's points of `method`: `[sweep] cost_ratios`
/// for the innovation code, none for every other method.
fn cost_ratios(sw: &Sweep, method: Method) -> Vec<Option<Exact>> {
    if method.is_innovation() {
        sw.cost_ratios.iter().map(|&r| Some(Exact::from(r))).collect()
    } else {
        vec![None]
    }
}

/// The comp dims per sensor a sweep gives at `obs` (`None` for budgets
/// searched greedily: their points are found while the search runs).
fn allocations(sw: &Sweep, method: Method, obs: &[usize]) -> Option<Vec<Vec<usize>>> {
    Some(match (&sw.allocation, method) {
        (_, m) if m.is_innovation() => vec![obs.to_vec()],
        (Allocation::Explicit(list), _) => list.clone(),
        (_, Method::Uc) => vec![obs.to_vec()],
        (Allocation::Uniform(ks), _) => ks.iter().map(|&k| vec![k; obs.len()]).collect(),
        (Allocation::Budgets(budgets, Search::Exhaustive, rule), _) => {
            budgets.iter().flat_map(|&r| allowed(r, obs, *rule)).collect()
        }
        (Allocation::Budgets(_, Search::Greedy | Search::Local | Search::Predicted, _), _) => return None,
        (Allocation::BitBudgets(..) | Allocation::Schedule(..), _) => return None,
    })
}

/// The (method, mode) pairs of a sweep. UC has no offline mode (its
/// offline loop is its online loop): it is simulated online once if the
/// sweep simulates at all, and predicted if the sweep predicts.
fn method_modes(sw: &Sweep) -> impl Iterator<Item = (Method, Mode)> + '_ {
    sw.methods.iter().flat_map(move |&method| {
        let modes: Vec<Mode> = if method == Method::Uc {
            let simulated = sw.modes.iter().any(|m| *m != Mode::Predicted);
            let predicted = sw.modes.contains(&Mode::Predicted);
            [(simulated, Mode::Online), (predicted, Mode::Predicted)]
                .into_iter()
                .filter_map(|(on, m)| on.then_some(m))
                .collect()
        } else {
            sw.modes.clone()
        };
        modes.into_iter().map(move |mode| (method, mode))
    })
}

/// Expands every sweep of `exp` into points, in config order, without repeats
/// (greedy searches excluded: see [`allocation_searches`]).
pub fn points(exp: &Experiment) -> Vec<Point> {
    let mut out: Vec<Point> = Vec::new();
    for sw in &exp.sweeps {
        for (channel, method, mode, obs) in cells(exp, sw) {
            for (comp_dims, bits) in settings(sw, method, obs) {
                for ratio in cost_ratios(sw, method) {
                    let p = Point {
                        cost_ratio: ratio,
                        ..point(method, mode, obs, (comp_dims.clone(), bits.clone()), channel)
                    };
                    if !out.contains(&p) {
                        out.push(p);
                    }
                }
            }
        }
    }
    out
}

/// A point's channel coordinates: every link's loss, delay and trigger
/// threshold ([`Point::loss`], [`Point::delay`], [`Point::threshold`]).
type Channel = (Option<Exact>, Option<usize>, Option<Exact>);

/// Every (channel, method, mode, obs dims) of a sweep, in expansion order:
/// channels outermost, then methods and modes, then obs dims.
fn cells<'s>(exp: &Experiment, sw: &'s Sweep) -> impl Iterator<Item = (Channel, Method, Mode, &'s Vec<usize>)> {
    channels(exp, sw).into_iter().flat_map(move |c| {
        method_modes(sw).flat_map(move |(method, mode)| sw.obs_dims.iter().map(move |obs| (c, method, mode, obs)))
    })
}

/// The point of `method` and `mode` at `obs` with (comp dims, bits) `setting` over `channel`.
fn point(method: Method, mode: Mode, obs: &[usize], setting: Setting, channel: Channel) -> Point {
    let (loss, delay, threshold) = channel;
    Point {
        method,
        mode,
        obs_dims: obs.to_vec(),
        comp_dims: setting.0,
        bits: setting.1,
        loss,
        delay,
        threshold,
        cost_ratio: None,
    }
}

/// The channel coordinates of a sweep's points, swept losses outermost:
/// every (loss, delay, threshold) of `[sweep] losses` x `delays` x
/// `thresholds`, the config's where a list is absent
/// ([`Experiment::channel_coordinates`], `[link] trigger`).
fn channels(exp: &Experiment, sw: &Sweep) -> Vec<Channel> {
    let losses: Vec<Option<f64>> = if sw.losses.is_empty() {
        vec![None]
    } else {
        sw.losses.iter().map(|&p| Some(p)).collect()
    };
    let delays: Vec<Option<usize>> = if sw.delays.is_empty() {
        vec![None]
    } else {
        sw.delays.iter().map(|&d| Some(d)).collect()
    };
    let thresholds: Vec<Option<Exact>> = if sw.thresholds.is_empty() {
        vec![exp.channel.trigger.map(Exact::from)]
    } else {
        sw.thresholds.iter().map(|&d| Some(Exact::from(d))).collect()
    };
    let mut out = Vec::new();
    for &l in &losses {
        for &d in &delays {
            let (loss, delay) = exp.channel_coordinates(l, d);
            out.extend(thresholds.iter().map(|&t| (loss, delay, t)));
        }
    }
    out
}

/// The points among which a best split is marked: the splits one budget
/// allows, for one method, mode and obs-dims setting of an exhaustive sweep.
#[derive(Clone, Debug, PartialEq)]
pub struct BudgetGroup {
    /// The budget r.
    pub budget: usize,
    /// It counts bits per step (`bit_budgets`), not dims.
    pub in_bits: bool,
    /// The splits it allows.
    pub points: Vec<Point>,
}

/// Every budget group of `exp`'s exhaustive budget sweeps, in config order.
pub fn budget_groups(exp: &Experiment) -> Vec<BudgetGroup> {
    let mut out = Vec::new();
    for sw in &exp.sweeps {
        for (channel, method, mode, obs) in cells(exp, sw) {
            for (budget, in_bits, allowed) in marked_budgets(sw, obs) {
                let points = allowed
                    .into_iter()
                    .map(|setting| point(method, mode, obs, setting, channel))
                    .collect();
                out.push(BudgetGroup {
                    budget,
                    in_bits,
                    points,
                });
            }
        }
    }
    out
}

/// The budgets of a sweep whose best split is marked, at `obs`: each with
/// whether it counts bits, and the (comp dims, bits) it allows. Bit budgets,
/// or exhaustively searched budgets in dims (one group per bits setting);
/// none for other sweeps.
fn marked_budgets(sw: &Sweep, obs: &[usize]) -> Vec<(usize, bool, Vec<Setting>)> {
    match &sw.allocation {
        Allocation::BitBudgets(budgets, rule, bits) => budgets
            .iter()
            .map(|&b| (b, true, bit_splits(b, obs, bits, *rule)))
            .collect(),
        Allocation::Budgets(budgets, Search::Exhaustive, rule) => sw
            .bits
            .iter()
            .flat_map(|bits| {
                budgets.iter().map(move |&r| {
                    let allowed = allowed(r, obs, *rule).into_iter().map(|k| (k, bits.clone())).collect();
                    (r, false, allowed)
                })
            })
            .collect(),
        _ => Vec::new(),
    }
}

/// One allocation search over budgets (`search = "greedy"` or `"local"`).
///
/// Greedy: budgets 1..=max(budgets) are walked one dimension at a time,
/// every step's candidates reported; the listed budgets get a chosen split
/// each (under `rule`: at-most, the best split of the path up to the
/// budget; exact, the path's split at the budget). Local: per listed budget,
/// a block step and an exchange search ([`crate::experiment::search::local`]),
/// every split it evaluates reported; each budget's choice is the best
/// evaluated split the rule allows.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AllocationSearch {
    /// Greedy or local (manifests written before local searches hold greedy ones).
    #[serde(default = "greedy")]
    pub kind: Search,
    /// Method.
    pub method: Method,
    /// Mode.
    pub mode: Mode,
    /// Observation dims per sensor.
    pub obs_dims: Vec<usize>,
    /// The budgets a split is chosen for.
    pub budgets: Vec<usize>,
    /// Which splits of the path a budget allows.
    #[serde(default)]
    pub rule: BudgetRule,
    /// Bits per component of every sensor (empty: unquantised links).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub bits: Vec<u32>,
    /// The plant's state dimension N_x, the local search's block size
    /// (left out of manifests for the double integrator's 4).
    #[serde(default = "double_integrator_states", skip_serializing_if = "is_double_integrator")]
    pub state_dim: usize,
    /// Every link's loss probability on a lossy or late channel (the
    /// points' `loss`; `None`: ideal).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss: Option<Exact>,
    /// Every link's delay on a lossy or late channel (the points' `delay`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delay: Option<usize>,
    /// Event-triggered sending's threshold (the points' `threshold`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub threshold: Option<Exact>,
}

fn greedy() -> Search {
    Search::Greedy
}

fn double_integrator_states() -> usize {
    NX
}

fn is_double_integrator(n: &usize) -> bool {
    *n == NX
}

impl AllocationSearch {
    /// The largest budget it reports (the search walks 1..=most).
    pub fn most(&self) -> usize {
        self.budgets.iter().copied().max().unwrap_or(0)
    }

    /// The candidates of one greedy step from the split `current`:
    /// `current` plus one dimension for every sensor not yet at its obs dim,
    /// in sensor order. The search, its cost estimate and the journal's
    /// completeness rule all use this one list.
    pub fn candidates(&self, current: &[usize]) -> Vec<Point> {
        (0..self.obs_dims.len())
            .filter(|&s| current[s] < self.obs_dims[s])
            .map(|s| {
                let mut comp_dims = current.to_vec();
                comp_dims[s] += 1;
                self.point(comp_dims)
            })
            .collect()
    }

    /// The point of split `comp_dims`.
    pub fn point(&self, comp_dims: Vec<usize>) -> Point {
        let channel = (self.loss, self.delay, self.threshold);
        point(
            self.method,
            self.mode,
            &self.obs_dims,
            (comp_dims, self.bits.clone()),
            channel,
        )
    }

    /// The block moves of a local search from `current` at `budget`: per
    /// sensor with room, `current` plus a block of N_x dimensions, or as many
    /// as the sensor's obs dim and the budget's remainder allow (none when
    /// the budget is spent), in sensor order.
    pub fn blocks(&self, current: &[usize], budget: usize) -> Vec<Point> {
        let left = budget.saturating_sub(current.iter().sum());
        (0..self.obs_dims.len())
            .filter_map(|s| {
                let add = self.state_dim.min(left).min(self.obs_dims[s] - current[s]);
                (add > 0).then(|| {
                    let mut comp_dims = current.to_vec();
                    comp_dims[s] += add;
                    self.point(comp_dims)
                })
            })
            .collect()
    }

    /// The exchange moves of a local search from `current`: 1 or N_x
    /// dimensions moved from sensor i to sensor j (i != j), wherever i has
    /// them and j has room; the budget spent is unchanged.
    pub fn exchanges(&self, current: &[usize]) -> Vec<Point> {
        let n = self.obs_dims.len();
        let mut out = Vec::new();
        for step in [1, self.state_dim] {
            for i in 0..n {
                for j in (0..n).filter(|&j| j != i) {
                    if current[i] >= step && current[j] + step <= self.obs_dims[j] {
                        let mut comp_dims = current.to_vec();
                        comp_dims[i] -= step;
                        comp_dims[j] += step;
                        out.push(self.point(comp_dims));
                    }
                }
            }
        }
        out
    }
}

/// The greedy and local searches of `exp`, in config order; a search
/// repeated (the same kind, method, mode and obs dims) is run once with the
/// union of its budgets.
pub fn allocation_searches(exp: &Experiment) -> Vec<AllocationSearch> {
    let mut out = Vec::new();
    // Searches sweep no channel lists: the config's channel.
    let (loss, delay) = exp.channel_coordinates(None, None);
    for sw in &exp.sweeps {
        let Allocation::Budgets(budgets, kind @ (Search::Greedy | Search::Local | Search::Predicted), rule) =
            &sw.allocation
        else {
            continue;
        };
        for (method, mode) in method_modes(sw) {
            for (obs, bits) in sw.obs_dims.iter().flat_map(|o| sw.bits.iter().map(move |b| (o, b))) {
                // One search per (method, mode, obs dims, bits), reporting
                // every budget asked for (under the first sweep's rule).
                match out.iter_mut().find(|g: &&mut AllocationSearch| {
                    g.kind == *kind && g.method == method && g.mode == mode && &g.obs_dims == obs && &g.bits == bits
                }) {
                    Some(g) => {
                        g.budgets.extend(budgets);
                        g.budgets.sort_unstable();
                        g.budgets.dedup();
                    }
                    None => out.push(AllocationSearch {
                        kind: *kind,
                        method,
                        mode,
                        obs_dims: obs.clone(),
                        budgets: budgets.clone(),
                        rule: *rule,
                        bits: bits.clone(),
                        state_dim: exp.nx(),
                        loss,
                        delay,
                        threshold: exp.channel.trigger.map(Exact::from),
                    }),
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::parse;

    #[test]
    fn expands_products_and_uc_once_per_obs_dim() {
        let text = r#"
            [[sensors]]
            obs_dim = 20
            [[sweep]]
            methods = ["uc"]
            obs_dims = [1, 2, 20]
            [[sweep]]
            methods = ["pca", "uc"]
            modes = ["online", "offline"]
            obs_dims = [20]
            comp_dims = [1, 2]
        "#;
        let exp = parse(text, "t.toml", "t", &[]).unwrap();
        let pts = points(&exp);
        let labels: Vec<String> = pts.iter().map(|p| p.label()).collect();
        assert_eq!(
            labels,
            [
                "uc online obs=1 comp=1",
                "uc online obs=2 comp=2",
                "uc online obs=20 comp=20",
                "pca online obs=20 comp=1",
                "pca online obs=20 comp=2",
                "pca offline obs=20 comp=1",
                "pca offline obs=20 comp=2",
            ]
        );
        assert_eq!(pts[4].budget(), 2);
    }

    #[test]
    fn allocations_and_budgets_expand_per_sensor() {
        let text = r#"
            [[sensors]]
            obs_dim = 3
            [[sensors]]
            obs_dim = 3
            noise = 10
            [[sweep]]
            methods = ["uc"]
            allocations = [[3, 0], [0, 3], [3, 3]]
            [[sweep]]
            methods = ["pca"]
            budgets = [2]
        "#;
        let exp = parse(text, "t.toml", "t", &[]).unwrap();
        let labels: Vec<String> = points(&exp).iter().map(|p| p.label()).collect();
        assert_eq!(
            labels,
            [
                "uc online obs=3;3 comp=3;0",
                "uc online obs=3;3 comp=0;3",
                "uc online obs=3;3 comp=3;3",
                "pca online obs=3;3 comp=0;1",
                "pca online obs=3;3 comp=1;0",
                "pca online obs=3;3 comp=0;2",
                "pca online obs=3;3 comp=1;1",
                "pca online obs=3;3 comp=2;0",
            ]
        );
        let exact = parse(
            &text.replace("budgets = [2]", "budgets = [2]\nbudget_rule = \"exact\""),
            "t.toml",
            "t",
            &[],
        )
        .unwrap();
        assert_eq!(points(&exact).len(), 6, "exact: the splits of 2 only");
        assert_eq!(budget_groups(&exact)[0].points.len(), 3);
        let groups = budget_groups(&exp);
        assert_eq!(groups.len(), 1);
        // At most 2: the 2 splits of 1 and the 3 of 2.
        assert_eq!(groups[0].budget, 2);
        assert_eq!(groups[0].points.len(), 5);
        assert!(allocation_searches(&exp).is_empty());
        let greedy = parse(
            &text.replace("budgets = [2]", "budgets = [2]\nsearch = \"greedy\""),
            "t.toml",
            "t",
            &[],
        )
        .unwrap();
        assert_eq!(points(&greedy).len(), 3, "greedy points are found while searching");
        assert_eq!(allocation_searches(&greedy)[0].rule, BudgetRule::AtMost);
        assert_eq!(allocation_searches(&greedy)[0].budgets, [2]);
    }
}
