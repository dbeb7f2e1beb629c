//! A transmission budget that changes over time: r_t, the total comp dim
//! the sensors may send at step t (Sec. III-A: sum_s dim(z_t^s) <= r_t; the
//! paper's experiments hold r_t fixed).
//!
//! `[sweep] budget_schedule` is either an explicit list of one budget per
//! step, or a Markov channel `{ levels = [3, 8], stay = [0.9, 0.9] }`: a
//! budget per state and the probability of staying in it, leaving to each
//! other state alike. The chain starts in the first level and its paths
//! come from their own stream ([`Purpose::BudgetChannel`]), common to every
//! method and policy (common random numbers). With `paths = 1` (the
//! default) one path serves every test round, so the rounds average over
//! plant and sensor noise only; with `paths = P` the test rounds are split
//! into P contiguous blocks ([`blocks`]), block p under path p, so the
//! results average over channel paths too (path 0 is the one-path run's
//! path).

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::random::streams::{self, Purpose};

/// A budget per step (`[sweep] budget_schedule`).
#[derive(Clone, Debug, PartialEq)]
pub enum BudgetSchedule {
    /// r_1, ..., r_T, one per step.
    List(Vec<usize>),
    /// A Markov channel.
    Markov(MarkovBudget),
}

/// A Markov budget channel: state i grants `levels[i]` dims and is kept
/// with probability `stay[i]` at each step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MarkovBudget {
    /// The budget of each state.
    pub levels: Vec<usize>,
    /// The probability of staying in each state, in [0, 1].
    pub stay: Vec<f64>,
    /// Independent channel paths, each over its own block of the test
    /// rounds (default 1: one path for every round).
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub paths: usize,
}

fn one() -> usize {
    1
}

fn is_one(n: &usize) -> bool {
    *n == 1
}

/// The test rounds of each of `paths` channel paths: `rounds` split into
/// contiguous blocks whose sizes differ by at most one (the last ones
/// larger).
pub fn blocks(rounds: usize, paths: usize) -> Vec<std::ops::Range<usize>> {
    let paths = paths.max(1);
    (0..paths)
        .map(|p| (p * rounds / paths)..((p + 1) * rounds / paths))
        .collect()
}

impl BudgetSchedule {
    /// The distinct budgets it can grant, ascending.
    pub fn levels(&self) -> Vec<usize> {
        let mut out = match self {
            BudgetSchedule::List(list) => list.clone(),
            BudgetSchedule::Markov(m) => m.levels.clone(),
        };
        out.sort_unstable();
        out.dedup();
        out
    }

    /// The number of channel paths (a list is one path).
    pub fn paths(&self) -> usize {
        match self {
            BudgetSchedule::List(_) => 1,
            BudgetSchedule::Markov(m) => m.paths,
        }
    }

    /// The budget of every step t = 1..=`steps` (index t - 1) on channel
    /// path `p` under the run seed `seed` (path 0's stream is keyed by the
    /// seed alone, path p > 0's by p too). A list must have `steps` entries
    /// (the config checks it) and is its only path.
    pub fn path(&self, steps: usize, seed: u64, p: usize) -> Vec<usize> {
        match self {
            BudgetSchedule::List(list) => list.clone(),
            BudgetSchedule::Markov(m) => {
                let key: &[u64] = if p == 0 { &[] } else { &[p as u64] };
                let mut rng = streams::stream(seed, Purpose::BudgetChannel, key);
                let n = m.levels.len();
                let mut state = 0;
                let mut out = Vec::with_capacity(steps);
                for t in 0..steps {
                    if t > 0 && n > 1 {
                        // 53 random bits as a uniform in [0, 1): stable across rand versions.
                        let u = (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
                        if u >= m.stay[state] {
                            // Leave to one of the other n - 1 states alike.
                            let other = (rng.next_u64() % (n as u64 - 1)) as usize;
                            state = if other >= state { other + 1 } else { other };
                        }
                    }
                    out.push(m.levels[state]);
                }
                out
            }
        }
    }

    /// The distribution of step t + 1's budget given step t's on a path
    /// (`path`: one of this schedule's paths), as (budget, probability): a
    /// list's next entry, or the Markov chain's transition from the state
    /// whose budget `budget` is (its levels distinct). Empty after the last
    /// step.
    pub fn next_budget(&self, path: &[usize], t: usize, budget: usize) -> Vec<(usize, f64)> {
        if t + 1 >= path.len() {
            return Vec::new();
        }
        match self {
            BudgetSchedule::List(_) => vec![(path[t + 1], 1.0)],
            BudgetSchedule::Markov(m) => {
                let n = m.levels.len();
                let Some(i) = m.levels.iter().position(|&l| l == budget) else {
                    return Vec::new();
                };
                if n == 1 {
                    return vec![(budget, 1.0)];
                }
                let leave = (1.0 - m.stay[i]) / (n - 1) as f64;
                m.levels
                    .iter()
                    .enumerate()
                    .map(|(k, &l)| (l, if k == i { m.stay[i] } else { leave }))
                    .collect()
            }
        }
    }

    /// A short label for the CSV `schedule` column: `markov 3/8 stay 0.9/0.9`
    /// or `list` (the list itself is in the manifest; the number of paths
    /// has its own column).
    pub fn label(&self) -> String {
        match self {
            BudgetSchedule::List(_) => "list".into(),
            BudgetSchedule::Markov(m) => format!(
                "markov {} stay {}",
                crate::base::point::join(&m.levels).replace(';', "/"),
                crate::base::point::join(&m.stay).replace(';', "/")
            ),
        }
    }
}

impl Serialize for BudgetSchedule {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        match self {
            BudgetSchedule::List(list) => list.serialize(s),
            BudgetSchedule::Markov(m) => m.serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for BudgetSchedule {
    /// A list of non-negative integers, or a table `{ levels, stay }`; any
    /// other shape is refused with a message saying which two are allowed.
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        use serde::de::Error as _;
        let shape = "expected a list of one budget per step, or a Markov channel { levels = [...], stay = [...] } (optionally paths = P)";
        match toml::Value::deserialize(d)? {
            toml::Value::Array(items) => items
                .iter()
                .enumerate()
                .map(|(i, v)| match v.as_integer() {
                    Some(b) if b >= 0 => Ok(b as usize),
                    _ => Err(D::Error::custom(format!(
                        "entry {i} ({v}) is not a budget: budgets are non-negative integers"
                    ))),
                })
                .collect::<std::result::Result<Vec<_>, _>>()
                .map(BudgetSchedule::List),
            v @ toml::Value::Table(_) => MarkovBudget::deserialize(v)
                .map(BudgetSchedule::Markov)
                .map_err(|e| D::Error::custom(format!("{}; {shape}", e.message()))),
            other => Err(D::Error::custom(format!(
                "{shape}; found the {} `{other}`",
                other.type_str()
            ))),
        }
    }
}

/// How each step's split is chosen under a budget schedule (`[sweep] policies`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Policy {
    /// The best split of each budget level, held whenever that level is granted.
    Static,
    /// Each step's split chosen from the filter's current covariance by the
    /// digital twin ([`crate::simulation::twin`]).
    Dynamic,
    /// Each step's split chosen by the twin over the next steps' expected
    /// budgets ([`crate::simulation::twin::Twin::lookahead`]).
    Lookahead,
}

impl Policy {
    /// The CSV `policy` value.
    pub fn name(self) -> &'static str {
        match self {
            Policy::Static => "static",
            Policy::Dynamic => "dynamic",
            Policy::Lookahead => "lookahead",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_markov_path_stays_and_switches_as_its_probabilities_say() {
        let chain = BudgetSchedule::Markov(MarkovBudget {
            levels: vec![3, 8],
            stay: vec![0.9, 0.6],
            paths: 1,
        });
        let path = chain.path(200_000, 5, 0);
        assert_eq!(path[0], 3, "the chain starts in the first level");
        assert_eq!(path, chain.path(200_000, 5, 0), "the same seed gives the same path");
        assert_ne!(path, chain.path(200_000, 6, 0));
        assert_ne!(path, chain.path(200_000, 5, 1), "paths are independent");
        assert_eq!(chain.path(200_000, 5, 1)[0], 3, "every path starts in the first level");
        let (mut stays, mut from) = ([0usize; 2], [0usize; 2]);
        for w in path.windows(2) {
            let i = usize::from(w[0] == 8);
            from[i] += 1;
            stays[i] += usize::from(w[1] == w[0]);
        }
        for (i, want) in [0.9, 0.6].into_iter().enumerate() {
            let p = stays[i] as f64 / from[i] as f64;
            // Four binomial standard errors.
            let se = (want * (1.0 - want) / from[i] as f64).sqrt();
            assert!((p - want).abs() < 4.0 * se, "state {i}: stayed {p}, want {want}");
        }
        // Stationary share of the lean state: (1 - 0.6) / (0.1 + 0.4) = 0.8.
        let lean = path.iter().filter(|&&b| b == 3).count() as f64 / path.len() as f64;
        assert!((lean - 0.8).abs() < 0.01, "lean share {lean}");
        let three = BudgetSchedule::Markov(MarkovBudget {
            levels: vec![2, 5, 9],
            stay: vec![0.0, 0.0, 0.0],
            paths: 1,
        });
        let path = three.path(1000, 1, 0);
        assert!(path.windows(2).all(|w| w[0] != w[1]), "stay 0 always leaves");
        assert!([2, 5, 9].iter().all(|l| path.contains(l)));
        assert_eq!(three.levels(), vec![2, 5, 9]);
    }

    #[test]
    fn channel_paths_split_the_rounds_into_contiguous_blocks() {
        assert_eq!(blocks(10, 1), vec![0..10]);
        assert_eq!(blocks(10, 3), vec![0..3, 3..6, 6..10]);
        assert_eq!(
            blocks(1000, 20).iter().map(|b| b.len()).collect::<Vec<_>>(),
            vec![50; 20]
        );
        let b = blocks(7, 7);
        assert!(b.iter().all(|r| r.len() == 1) && b.last() == Some(&(6..7)));
    }
}
