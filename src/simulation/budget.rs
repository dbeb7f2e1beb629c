//! A transmission budget that changes over time: r_t, the total comp dim
//! the sensors may send at step t (Sec. III-A: sum_s dim(z_t^s) <= r_t; the
//! paper's experiments hold r_t fixed).
//!
//! `[sweep] budget_schedule` is either an explicit list of one budget per
//! step, or a Markov channel `{ levels = [3, 8], stay = [0.9, 0.9] }`: a
//! budget per state and the probability of staying in it, leaving to each
//! other state alike. The chain starts in the first level and its path is
//! drawn once per run from its own stream ([`Purpose::BudgetChannel`]), so
//! every method, policy and round sees the same budgets (common random
//! numbers; the rounds average over plant and sensor noise, not over
//! channel paths).

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::simulation::streams::{self, Purpose};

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

    /// The budget of every step t = 1..=`steps` (index t - 1) under the run
    /// seed `seed`. A list must have `steps` entries (the config checks it).
    pub fn path(&self, steps: usize, seed: u64) -> Vec<usize> {
        match self {
            BudgetSchedule::List(list) => list.clone(),
            BudgetSchedule::Markov(m) => {
                let mut rng = streams::stream(seed, Purpose::BudgetChannel, &[]);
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

    /// A short label for the CSV `schedule` column: `markov 3/8 stay 0.9/0.9`
    /// or `list` (the list itself is in the manifest).
    pub fn label(&self) -> String {
        match self {
            BudgetSchedule::List(_) => "list".into(),
            BudgetSchedule::Markov(m) => format!(
                "markov {} stay {}",
                crate::point::join(&m.levels).replace(';', "/"),
                crate::point::join(&m.stay).replace(';', "/")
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
        let shape = "expected a list of one budget per step, or a Markov channel { levels = [...], stay = [...] }";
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
}

impl Policy {
    /// The CSV `policy` value.
    pub fn name(self) -> &'static str {
        match self {
            Policy::Static => "static",
            Policy::Dynamic => "dynamic",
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
        });
        let path = chain.path(200_000, 5);
        assert_eq!(path[0], 3, "the chain starts in the first level");
        assert_eq!(path, chain.path(200_000, 5), "the same seed gives the same path");
        assert_ne!(path, chain.path(200_000, 6));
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
        });
        let path = three.path(1000, 1);
        assert!(path.windows(2).all(|w| w[0] != w[1]), "stay 0 always leaves");
        assert!([2, 5, 9].iter().all(|l| path.contains(l)));
        assert_eq!(three.levels(), vec![2, 5, 9]);
    }
}
