//! Validation of the budget schedules and of the bit budgets, and the
//! limits on their sizes.

#[allow(unused_imports)]
use super::*;

/// `budget_schedule` and `policies`: the schedule's own keys only, methods
/// that compress (pca, task, ae), modes online and predicted, every level
/// one some split meets, the distortion-aware filter on linear, unquantised
/// sensors (the twin plans with the filter's covariance).
pub(super) fn validate_schedule(
    rw: &RawSweep,
    schedule: &BudgetSchedule,
    sensors: &[SensorSpec],
    raw: &RawConfig,
    (obs_dims, file): (&[Vec<usize>], &str),
    err: &dyn Fn(&str, String) -> Error,
) -> Result<Allocation> {
    let others = [
        ("bits", !rw.bits.is_empty()),
        ("search", rw.search != Search::Exhaustive),
        ("budget_rule", rw.budget_rule != BudgetRule::AtMost),
    ];
    if let Some((k, _)) = allocation_keys(rw).iter().chain(&others).find(|g| g.1) {
        return Err(err(
            k,
            "does not apply with budget_schedule: each step's split spends the step's budget exactly, chosen by policies"
                .into(),
        ));
    }
    if let Some(m) = rw.methods.iter().find(|m| **m == Method::Uc) {
        return Err(err(
            "methods",
            format!(
                "{} sends every dimension: a budget schedule splits pca, task or ae",
                m.name()
            ),
        ));
    }
    if rw.modes.contains(&Mode::Offline) {
        return Err(err(
            "modes",
            "a budget schedule runs online and/or predicted (offline's loop ignores the split)".into(),
        ));
    }
    let sched = "budget_schedule";
    let aware = raw.filter.model == crate::model::kalman::FilterModel::DistortionAware;
    if !aware {
        return Err(err(
            sched,
            "needs [filter] model = \"distortion-aware\": the twin that splits the budget plans with the \
             filter's covariance, which the nominal filter does not track"
                .into(),
        ));
    }
    if let Some(i) = sensors.iter().position(|s| s.array.is_some()) {
        return Err(err(
            sched,
            format!("needs linear sensors, but sensors[{i}] is an array"),
        ));
    }
    if raw.link.quantised() {
        return Err(err(
            sched,
            "needs unquantised links ([link] quantizer = \"none\")".into(),
        ));
    }
    let check_levels = |levels: &[usize]| match unmet_budget(levels, obs_dims) {
        Some((b, most)) => Err(err(
            sched,
            format!("budget {b}: every budget must be between 1 and the sum of the obs dims ({most})"),
        )),
        None => Ok(()),
    };
    match schedule {
        BudgetSchedule::List(list) => {
            if list.len() != raw.simulation.steps {
                return Err(err(
                    sched,
                    format!(
                        "lists {} budgets: give one per step, simulation.steps = {}",
                        list.len(),
                        raw.simulation.steps
                    ),
                ));
            }
            check_levels(list)?;
        }
        BudgetSchedule::Markov(m) => {
            if m.levels.is_empty() {
                return Err(err(
                    &format!("{sched}.levels"),
                    "is empty: list a budget per state".into(),
                ));
            }
            if m.stay.len() != m.levels.len() {
                return Err(err(
                    &format!("{sched}.stay"),
                    format!(
                        "has {} entries for {} levels: give each state's probability of staying",
                        m.stay.len(),
                        m.levels.len()
                    ),
                ));
            }
            if let Some(p) = m.stay.iter().find(|p| !(0.0..=1.0).contains(*p)) {
                return Err(err(
                    &format!("{sched}.stay"),
                    format!("{}: a probability must be in [0, 1]", number(*p)),
                ));
            }
            check_levels(&m.levels)?;
            let rounds = raw.simulation.test_rounds;
            if m.paths == 0 || m.paths > rounds {
                return Err(err(
                    &format!("{sched}.paths"),
                    format!(
                        "{}: give between 1 and simulation.test_rounds = {rounds} channel paths (each runs its own block of the test rounds)",
                        m.paths
                    ),
                ));
            }
        }
    }
    if !raw.simulation.common_noise {
        return Err(Error::config(
            file,
            "simulation.common_noise",
            "false is not supported with a budget schedule: its policies are compared on common test rounds",
        ));
    }
    for obs in obs_dims {
        let count: u128 = schedule
            .levels()
            .iter()
            .map(|&l| crate::config::splits::split_count(l, obs))
            .sum();
        if count > MAX_SCHEDULE_SPLITS as u128 {
            return Err(err(
                sched,
                format!(
                    "its levels allow {count} splits at obs {obs:?}, more than {MAX_SCHEDULE_SPLITS}: the twin scores \
                     every one (and task designs an encoder for each); use fewer or smaller levels"
                ),
            ));
        }
    }
    let mut policies = if rw.policies.is_empty() {
        vec![Policy::Static, Policy::Dynamic]
    } else {
        rw.policies.clone()
    };
    // Static first: the dynamic rows are paired with it.
    policies.sort_unstable();
    policies.dedup();
    let horizon = rw.lookahead.unwrap_or(DEFAULT_LOOKAHEAD);
    if policies.contains(&Policy::Lookahead) {
        if horizon == 0 {
            return Err(err(
                "lookahead",
                "0: the lookahead policy plans over at least 1 step".into(),
            ));
        }
        if let BudgetSchedule::Markov(m) = schedule {
            if schedule.levels().len() != m.levels.len() {
                return Err(err(
                    &format!("{sched}.levels"),
                    "repeats a budget: the lookahead policy infers the channel's state from the step's budget".into(),
                ));
            }
        }
        for obs in obs_dims {
            let counts: Vec<u128> = schedule
                .levels()
                .iter()
                .map(|&l| crate::config::splits::split_count(l, obs))
                .collect();
            let (most, all) = (counts.iter().copied().max().unwrap_or(0), counts.iter().sum::<u128>());
            // Steps past the end of the path are not planned.
            let planned = horizon.min(raw.simulation.steps.max(1));
            let mut per_step = most;
            for _ in 1..planned {
                if per_step > MAX_LOOKAHEAD_EVALUATIONS as u128 {
                    break;
                }
                per_step = per_step.saturating_mul(all);
            }
            if per_step > MAX_LOOKAHEAD_EVALUATIONS as u128 {
                return Err(err(
                    "lookahead",
                    format!(
                        "{horizon} steps over {all} candidate splits at obs {obs:?} need more than \
                         {MAX_LOOKAHEAD_EVALUATIONS} covariance updates per step: plan over fewer steps"
                    ),
                ));
            }
        }
    } else if rw.lookahead.is_some() {
        return Err(err(
            "lookahead",
            "applies to the lookahead policy only: add \"lookahead\" to policies".into(),
        ));
    }
    Ok(Allocation::Schedule(schedule.clone(), policies, horizon))
}

/// The lookahead policy's default horizon, in steps.
pub const DEFAULT_LOOKAHEAD: usize = 3;

/// The most covariance updates per step the lookahead policy may need
/// (the largest level's splits times all splits to the power horizon - 1).
pub const MAX_LOOKAHEAD_EVALUATIONS: usize = 1_000_000;

/// The most candidate splits (summed over levels) a budget schedule may have.
pub const MAX_SCHEDULE_SPLITS: usize = 20_000;

/// The most (comp dim, bits) choices a bit-budget sweep may evaluate.
pub const MAX_BIT_BUDGET_POINTS: usize = 20_000;

/// `bit_budgets`: with the bits to choose from (`bits`), not for `uc`
/// (it sends every component), exhaustive only, each budget met by some
/// choice, and not too many choices.
pub(super) fn validate_bit_budgets(
    rw: &RawSweep,
    obs_dims: &[Vec<usize>],
    err: &dyn Fn(&str, String) -> Error,
) -> Result<Allocation> {
    if rw.bits.is_empty() {
        return Err(err(
            "bit_budgets",
            "needs bits = [...], the bits per component each sensor chooses from".into(),
        ));
    }
    if rw.methods.contains(&Method::Uc) {
        return Err(err(
            "bit_budgets",
            "uc sends every component: sweep its bits in a sweep of its own (bits = [...])".into(),
        ));
    }
    if rw.search != Search::Exhaustive {
        return Err(err("search", "bit_budgets are searched exhaustively only".into()));
    }
    let least = u64::from(*rw.bits.iter().min().expect("bits is not empty"));
    if let Some(&b) = rw.bit_budgets.iter().find(|&&b| (b as u64) < least) {
        return Err(err(
            "bit_budgets",
            format!("no choice meets {b} bits per step: the fewest is one component at {least} bits"),
        ));
    }
    let mut bits = rw.bits.clone();
    bits.sort_unstable();
    bits.dedup();
    let most = *rw.bit_budgets.iter().max().expect("bit_budgets is not empty");
    for obs in obs_dims {
        let n = crate::config::splits::bit_splits(most, obs, &bits, BudgetRule::AtMost).len();
        if n > MAX_BIT_BUDGET_POINTS {
            return Err(err(
                "bit_budgets",
                format!(
                    "{most} bits per step allow {n} choices of comp dims and bits at obs {obs:?}, more than \
                     {MAX_BIT_BUDGET_POINTS}: lower the budget or list fewer bits"
                ),
            ));
        }
    }
    Ok(Allocation::BitBudgets(rw.bit_budgets.clone(), rw.budget_rule, bits))
}

/// Checks one explicit split against every obs-dims setting of its sweep.
pub(super) fn check_split(
    split: &[usize],
    obs_dims: &[Vec<usize>],
    methods: &[Method],
    err: &dyn Fn(String) -> Error,
) -> Result<()> {
    for obs in obs_dims {
        if split.len() != obs.len() {
            return Err(err(format!(
                "{split:?} has {} entries, there are {} sensors",
                split.len(),
                obs.len()
            )));
        }
        if split.iter().all(|&d| d == 0) {
            return Err(err(format!("{split:?}: at least one sensor must send something")));
        }
        for (s, (&d, &o)) in split.iter().zip(obs).enumerate() {
            if d > o {
                return Err(err(format!("{split:?}: sensor {s} gets {d} dims, its obs dim is {o}")));
            }
            if methods.contains(&Method::Uc) && d != 0 && d != o {
                return Err(err(format!(
                    "{split:?}: uc sends all {o} dims of sensor {s} or nothing (0)"
                )));
            }
        }
    }
    Ok(())
}
