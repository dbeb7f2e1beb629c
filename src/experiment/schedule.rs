//! Budgets that change over time (`[sweep] budget_schedule`):
//! per sweep, method and obs-dims setting, the budget paths r_1..r_T (one,
//! or one per block of test rounds; [`crate::model::budget`]), every
//! split each budget allows (sum_s dim(z^s) = r_t), the digital twin's
//! static, dynamic and lookahead policies over them
//! ([`crate::simulation::twin`]), and each policy's loop,
//! simulated on the test rounds (`online`) and predicted exactly
//! (`predicted`, linear methods).
//!
//! The compressors of every (sensor, comp dim) are the ones a fixed-budget
//! sweep fits (the cache's models; task encoders are designed per split,
//! as task points are): the fusion centre switches between them. The rows
//! go to `OUT/<name>_schedule.csv`, the paths and splits to
//! `OUT/<name>_schedule.json`; they are recomputed on every run (the
//! models come from the cache, and the loops take seconds).

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use nalgebra::DMatrix;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::base::error::{Error, Result};
use crate::base::files::write_typed;
use crate::base::point::{join, Method, Mode, Point};
use crate::compress::quantised_training::QuantizerTraining;
use crate::compress::{Compressor, Silent};
use crate::config::{Allocation, Experiment};
use crate::experiment::fit::{self, FitKey, Fits, RunEnv};
use crate::experiment::provenance::Provenance;
use crate::model::budget::{self, BudgetSchedule, Policy};
use crate::model::kalman::FilterModel;
use crate::simulation::metrics::{clustered, difference, Estimate, Levels, PerRound, PointMetrics};
use crate::simulation::twin::{self, Twin};
use crate::system::System;

/// The schedule manifest's `format` field.
pub const FORMAT: &str = "isac-schedule";

/// Version of its layout.
pub const VERSION: u32 = 3;

/// One row of `OUT/<name>_schedule.csv`: a (method, mode, policy) under
/// a schedule (one budget path, or one per block of the test rounds).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScheduleRow {
    /// Experiment name.
    pub experiment: String,
    /// `pca`, `task` or `ae`.
    pub method: String,
    /// `online` (simulated) or `predicted` (exact).
    pub mode: String,
    /// `static` or `dynamic`.
    pub policy: String,
    /// The schedule ([`BudgetSchedule::label`]).
    pub schedule: String,
    /// Channel paths, each over its own block of the test rounds.
    pub channel_paths: usize,
    /// Obs dim per sensor, `;`-joined.
    pub obs_dims: String,
    /// The mean budget over the steps (and paths).
    pub mean_budget: f64,
    /// Steps whose split differs from the step before's, summed over paths.
    pub switches: usize,
    /// L2: the mean over rounds (with several paths, the mean of the
    /// paths' means); exact when predicted.
    pub state_mse: Option<f64>,
    /// Its standard error: over rounds, or with several paths over the
    /// paths' means (the rounds of one path share its budgets); 0 when
    /// predicted.
    pub state_mse_se: Option<f64>,
    /// L3.
    pub lqr_cost: Option<f64>,
    /// Its standard error.
    pub lqr_cost_se: Option<f64>,
    /// L2 minus the static policy's, paired by round (with several paths,
    /// the paths' mean paired differences and their spread); exact when
    /// predicted; empty for the static row itself.
    pub state_mse_vs_static: Option<f64>,
    /// Its standard error.
    pub state_mse_vs_static_se: Option<f64>,
    /// L3 minus the static policy's.
    pub lqr_cost_vs_static: Option<f64>,
    /// Its standard error.
    pub lqr_cost_vs_static_se: Option<f64>,
    /// The twin's mean tr(W Sigma_{t|t}) along the policy's splits (and
    /// over paths): the part of L3 the split decides, as the filter's
    /// model sees it.
    pub twin_error_cost: f64,
    /// Rounds dropped as diverged (expected count when predicted).
    pub diverged_rounds: usize,
    /// Run seed.
    pub seed: u64,
    /// Test rounds.
    pub rounds: usize,
    /// Steps per round.
    pub steps: usize,
    /// Wall time of the loop (simulation or prediction), seconds.
    pub seconds: f64,
}

/// `OUT/<name>_schedule.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ScheduleManifest {
    /// Config, plant, controller and sensors.
    #[serde(flatten)]
    pub provenance: Provenance,
    /// One record per schedule sweep: its channel paths, common to every
    /// method and policy of the sweep.
    pub channels: Vec<ChannelRecord>,
    /// One record per (sweep, obs dims, method, policy).
    pub policies: Vec<PolicyRecord>,
    /// Wall time of the whole schedule stage, seconds.
    pub total_seconds: f64,
}

/// A schedule sweep's channel: the budget paths every policy runs under.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ChannelRecord {
    /// Index of the sweep in the config's `[[sweep]]` list.
    pub sweep: usize,
    /// The schedule as configured.
    pub schedule: BudgetSchedule,
    /// One record per channel path, in path order.
    pub paths: Vec<ChannelPath>,
}

/// One channel path: its block of test rounds and its budgets.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ChannelPath {
    /// The test rounds that ran under the path: `[first, end)`.
    pub rounds: [usize; 2],
    /// The budget of every step.
    pub budgets: Vec<usize>,
}

/// What one policy did under a schedule's channel paths.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PolicyRecord {
    /// Index of the sweep (its channel in [`ScheduleManifest::channels`]).
    pub sweep: usize,
    /// Method.
    pub method: Method,
    /// Obs dim per sensor.
    pub obs_dims: Vec<usize>,
    /// The policy.
    pub policy: Policy,
    /// Candidate splits the twin chose among, summed over budget levels.
    pub candidates: usize,
    /// One record per channel path, in the channel's path order.
    pub paths: Vec<PathRecord>,
}

/// What a policy did on one channel path.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PathRecord {
    /// The splits it used (comp dim per sensor).
    pub splits: Vec<Vec<usize>>,
    /// Per step, the index in `splits` of the step's split.
    pub split_of_step: Vec<usize>,
}

/// What the schedule stage wrote.
pub struct ScheduleReport {
    /// The rows, in sweep, obs, method, policy, mode order.
    pub rows: Vec<ScheduleRow>,
    /// `OUT/<name>_schedule.csv`.
    pub csv_path: PathBuf,
    /// `OUT/<name>_schedule.json`.
    pub manifest_path: PathBuf,
}

/// The schedule sweeps of `exp`: (sweep index, schedule, policies).
fn schedules(exp: &Experiment) -> Vec<(usize, &BudgetSchedule, &[Policy], usize)> {
    exp.sweeps
        .iter()
        .enumerate()
        .filter_map(|(i, sw)| match &sw.allocation {
            Allocation::Schedule(s, p, h) => Some((i, s, &p[..], *h)),
            _ => None,
        })
        .collect()
}

/// True when `exp` has a `budget_schedule` sweep.
pub fn has_schedules(exp: &Experiment) -> bool {
    !schedules(exp).is_empty()
}

/// One line per schedule sweep, obs-dims setting and method for `isac
/// check`: its modes, policies, schedule and candidate splits.
pub fn summary(exp: &Experiment) -> Vec<String> {
    let mut out = Vec::new();
    for (i, schedule, policies, horizon) in schedules(exp) {
        let sw = &exp.sweeps[i];
        for obs in &sw.obs_dims {
            let count: u128 = schedule
                .levels()
                .iter()
                .map(|&l| crate::config::splits::split_count(l, obs))
                .sum();
            for method in &sw.methods {
                let modes: Vec<&str> = sw.modes.iter().map(|m| m.name()).collect();
                let names: Vec<String> = policies
                    .iter()
                    .map(|p| match p {
                        Policy::Lookahead => format!("lookahead({horizon} steps)"),
                        _ => p.name().to_string(),
                    })
                    .collect();
                out.push(format!(
                    "schedule {} {} obs={} policies={} under {}{}: {count} candidate splits",
                    method.name(),
                    modes.join(","),
                    join(obs),
                    names.join(","),
                    schedule.label(),
                    paths_label(schedule.paths())
                ));
            }
        }
    }
    out
}

/// The fitted compressors every schedule sweep may switch between: each
/// sensor's PCA or autoencoder at every comp dim up to the largest level
/// (and its obs dim).
fn fit_keys(exp: &Experiment) -> Vec<FitKey> {
    let mut keys = Vec::new();
    for (i, schedule, ..) in schedules(exp) {
        let sw = &exp.sweeps[i];
        let most = schedule.levels().into_iter().max().unwrap_or(0);
        for obs in &sw.obs_dims {
            for &method in sw.methods.iter().filter(|m| m.is_fitted()) {
                for (s, &o) in obs.iter().enumerate() {
                    for k in 1..=most.min(o) {
                        keys.push(FitKey::new(obs, s, method, k, &[], QuantizerTraining::None));
                    }
                }
            }
        }
    }
    keys
}

/// One candidate split: its comp dims, its compressors (one per sensor, a
/// silent one where it sends nothing) and the twin's information J.
struct Candidate {
    split: Vec<usize>,
    compressors: Vec<Arc<dyn Compressor>>,
    info: DMatrix<f64>,
}

/// The candidates of every budget level, in level order.
fn candidates(
    exp: &Experiment,
    system: &System,
    fits: &Fits,
    method: Method,
    obs: &[usize],
    levels: &[usize],
) -> Result<Vec<Vec<Candidate>>> {
    levels
        .iter()
        .map(|&level| {
            crate::config::splits::splits(level, obs)
                .into_par_iter()
                .map(|split| candidate(exp, system, fits, method, obs, split))
                .collect::<Result<Vec<_>>>()
        })
        .collect()
}

fn candidate(
    exp: &Experiment,
    system: &System,
    fits: &Fits,
    method: Method,
    obs: &[usize],
    split: Vec<usize>,
) -> Result<Candidate> {
    let mut designed = match method {
        Method::Task => system.task_encoders(
            exp,
            &Point {
                method,
                mode: Mode::Online,
                obs_dims: obs.to_vec(),
                comp_dims: split.clone(),
                bits: Vec::new(),
                loss: None,
                delay: None,
                threshold: None,
                cost_ratio: None,
            },
        )?,
        _ => Vec::new(),
    };
    let compressors: Vec<Arc<dyn Compressor>> = (0..obs.len())
        .map(|s| -> Arc<dyn Compressor> {
            if split[s] == 0 {
                return Arc::new(Silent::new(obs[s]));
            }
            match method {
                Method::Task => Arc::new(designed[s].take().expect("a sending sensor has an encoder")),
                _ => fits.fitted[&FitKey::new(obs, s, method, split[s], &[], QuantizerTraining::None)].clone(),
            }
        })
        .collect();
    let refs: Vec<&dyn Compressor> = compressors.iter().map(|c| c.as_ref()).collect();
    let mut info = DMatrix::zeros(system.plant.nx(), system.plant.nx());
    for link in system.links(obs, &refs) {
        let model = crate::simulation::link::measurement_model(
            std::slice::from_ref(&link),
            |s| system.sensors[s].noise,
            FilterModel::DistortionAware,
        );
        let (h, r) = model.processed();
        info += twin::information(&h, &r).ok_or_else(|| {
            Error::Numerical(format!(
                "split {}: a noise covariance is not positive definite",
                join(&split)
            ))
        })?;
    }
    Ok(Candidate {
        split,
        compressors,
        info,
    })
}

/// ` on P channel paths` for P > 1, else nothing.
fn paths_label(paths: usize) -> String {
    if paths > 1 {
        format!(" on {paths} channel paths")
    } else {
        String::new()
    }
}

/// The prediction of the mean over paths: each path's exact L2 and L3
/// weighted alike (as the simulated rows weigh the paths' blocks; a path
/// with no level, every round expected to diverge, left out as the
/// simulated rows leave out a block without a bounded round), diverged
/// rounds expected per block; one path's prediction unchanged.
fn mean_of_paths(mut each: Vec<PointMetrics>, blocks: &[Range<usize>]) -> PointMetrics {
    if each.len() == 1 {
        return each.remove(0);
    }
    let rounds: usize = blocks.iter().map(|b| b.len()).sum();
    let mean = |g: fn(&PointMetrics) -> Option<Estimate>| {
        let values: Vec<f64> = each.iter().filter_map(|m| g(m).map(|e| e.mean)).collect();
        (!values.is_empty()).then(|| Estimate {
            mean: values.iter().sum::<f64>() / values.len() as f64,
            std_err: 0.0,
        })
    };
    PointMetrics {
        state_mse: mean(|m| m.state_mse),
        lqr_cost: mean(|m| m.lqr_cost),
        diverged_rounds: each
            .iter()
            .zip(blocks)
            .map(|(m, b)| (m.diverged_rounds as f64 * b.len() as f64 / rounds as f64).round() as usize)
            .sum(),
        ..PointMetrics::default()
    }
}

/// A policy's phases on one path ([`phases`]).
type Phases = (Vec<(usize, usize)>, Vec<usize>);

/// A policy's phases: the distinct (level, candidate) choices of `chosen`
/// in order of first use, and per step the index of its choice among them.
fn phases(chosen: &[(usize, usize)]) -> Phases {
    let mut used: Vec<(usize, usize)> = Vec::new();
    let phase = chosen
        .iter()
        .map(|c| {
            used.iter().position(|u| u == c).unwrap_or_else(|| {
                used.push(*c);
                used.len() - 1
            })
        })
        .collect();
    (used, phase)
}

/// Runs every schedule sweep of `exp` and writes its CSV and manifest;
/// `None` when it has none.
pub fn run(exp: &Experiment, out_dir: &Path, env: RunEnv<'_>) -> Result<Option<ScheduleReport>> {
    let sweeps = schedules(exp);
    if sweeps.is_empty() {
        return Ok(None);
    }
    let started = Instant::now();
    let system = System::build(exp)?;
    let fits = fit::fit_all(exp, &system, &fit_keys(exp), &[], env)?;
    let sim = exp.simulation();
    let (steps, seed) = (sim.steps, exp.seed());
    let twin = Twin::new(&system.plant, &system.lqr, exp.plant().initial_covariance);
    let (mut rows, mut records, mut channels) = (Vec::new(), Vec::new(), Vec::new());
    for (i, schedule, policies, horizon) in sweeps {
        let sw = &exp.sweeps[i];
        let blocks = budget::blocks(sim.test_rounds, schedule.paths());
        let paths: Vec<Vec<usize>> = (0..blocks.len()).map(|p| schedule.path(steps, seed, p)).collect();
        let levels = schedule.levels();
        let level_of = |b: usize| levels.iter().position(|&l| l == b).expect("a path's budget is a level");
        let mean_budget = paths.iter().flatten().sum::<usize>() as f64 / (steps * paths.len()) as f64;
        channels.push(ChannelRecord {
            sweep: i,
            schedule: schedule.clone(),
            paths: paths
                .iter()
                .zip(&blocks)
                .map(|(budgets, block)| ChannelPath {
                    rounds: [block.start, block.end],
                    budgets: budgets.clone(),
                })
                .collect(),
        });
        for obs in &sw.obs_dims {
            for &method in &sw.methods {
                let cands = candidates(exp, &system, &fits, method, obs, &levels)?;
                let count: usize = cands.iter().map(Vec::len).sum();
                let infos: Vec<Vec<DMatrix<f64>>> = cands
                    .iter()
                    .map(|c| c.iter().map(|c| c.info.clone()).collect())
                    .collect();
                let statics: Vec<usize> = infos.iter().map(|j| twin.static_choice(j, steps)).collect();
                // The static rows, per mode: what the dynamic rows pair with.
                let mut baseline: Vec<(Mode, Option<PerRound>, PointMetrics)> = Vec::new();
                for &policy in policies {
                    // Per path and step, (budget level, candidate at that level).
                    let chosen: Vec<Vec<(usize, usize)>> = paths
                        .par_iter()
                        .map(|path| match policy {
                            Policy::Static => path.iter().map(|&b| (level_of(b), statics[level_of(b)])).collect(),
                            Policy::Dynamic => twin
                                .dynamic(steps, |t| &infos[level_of(path[t])])
                                .into_iter()
                                .enumerate()
                                .map(|(t, k)| (level_of(path[t]), k))
                                .collect(),
                            Policy::Lookahead => {
                                let at: Vec<usize> = path.iter().map(|&b| level_of(b)).collect();
                                let next = |t: usize, l: usize| {
                                    schedule
                                        .next_budget(path, t, levels[l])
                                        .into_iter()
                                        .map(|(b, q)| (level_of(b), q))
                                        .collect()
                                };
                                twin.lookahead(&infos, &at, horizon, &next)
                                    .into_iter()
                                    .zip(&at)
                                    .map(|(k, &l)| (l, k))
                                    .collect()
                            }
                        })
                        .collect();
                    let pick = |&(l, k): &(usize, usize)| &cands[l][k];
                    let plans: Vec<Phases> = chosen.iter().map(|c| phases(c)).collect();
                    let phase_sets: Vec<Vec<Vec<&dyn Compressor>>> = plans
                        .iter()
                        .map(|(used, _)| {
                            used.iter()
                                .map(|u| pick(u).compressors.iter().map(|c| c.as_ref()).collect())
                                .collect()
                        })
                        .collect();
                    let twin_cost = chosen
                        .iter()
                        .map(|c| twin.follow(&c.iter().map(|c| &pick(c).info).collect::<Vec<_>>()).0)
                        .sum::<f64>()
                        / paths.len() as f64;
                    let switches: usize = plans
                        .iter()
                        .map(|(_, phase)| phase.windows(2).filter(|w| w[0] != w[1]).count())
                        .sum();
                    records.push(PolicyRecord {
                        sweep: i,
                        method,
                        obs_dims: obs.clone(),
                        policy,
                        candidates: count,
                        paths: plans
                            .iter()
                            .map(|(used, phase)| PathRecord {
                                splits: used.iter().map(|u| pick(u).split.clone()).collect(),
                                split_of_step: phase.clone(),
                            })
                            .collect(),
                    });
                    let used: usize = plans.iter().map(|(u, _)| u.len()).max().unwrap_or(0);
                    env.progress.log(&format!(
                        "{}: {} {} obs={} under {}{}: {} splits used{}, {switches} switches",
                        exp.name(),
                        method.name(),
                        policy.name(),
                        join(obs),
                        schedule.label(),
                        paths_label(paths.len()),
                        used,
                        if paths.len() > 1 { " (most on one path)" } else { "" },
                    ));
                    for &mode in &sw.modes {
                        let t0 = Instant::now();
                        let (metrics, per_round) = match mode {
                            Mode::Predicted => {
                                let each = plans
                                    .iter()
                                    .zip(&phase_sets)
                                    .map(|((_, phase), sets)| system.predict_switching(exp, obs, sets, phase))
                                    .collect::<Result<Vec<_>>>()?;
                                (mean_of_paths(each, &blocks), None)
                            }
                            _ => {
                                let mut rounds = Vec::with_capacity(sim.test_rounds);
                                for (((_, phase), sets), block) in plans.iter().zip(&phase_sets).zip(&blocks) {
                                    let out = system.simulate_switching(exp, obs, sets, phase, block.clone())?;
                                    rounds.extend(out.rounds);
                                }
                                let per_round = PerRound::of(&rounds, steps, exp.nx(), true);
                                let mut m = PointMetrics::from_rounds(&rounds, steps, exp.nx(), obs, true);
                                m.state_mse = clustered(&per_round.state_mse, &blocks);
                                m.lqr_cost = clustered(&per_round.lqr_cost, &blocks);
                                (m, Some(per_round))
                            }
                        };
                        let seconds = t0.elapsed().as_secs_f64();
                        let base = baseline.iter().find(|b| b.0 == mode && policy != Policy::Static);
                        let (l2, l3) = base.map_or((None, None), |(_, rounds, m)| {
                            let own = Levels::of(&metrics, per_round.as_ref());
                            difference(own, Levels::of(m, rounds.as_ref()), Some(&blocks))
                        });
                        rows.push(ScheduleRow {
                            experiment: exp.name().to_string(),
                            method: method.name().to_string(),
                            mode: mode.name().to_string(),
                            policy: policy.name().to_string(),
                            schedule: schedule.label(),
                            channel_paths: paths.len(),
                            obs_dims: join(obs),
                            mean_budget,
                            switches,
                            state_mse: metrics.state_mse.map(|e| e.mean),
                            state_mse_se: metrics.state_mse.map(|e| e.std_err),
                            lqr_cost: metrics.lqr_cost.map(|e| e.mean),
                            lqr_cost_se: metrics.lqr_cost.map(|e| e.std_err),
                            state_mse_vs_static: l2.map(|e| e.mean),
                            state_mse_vs_static_se: l2.map(|e| e.std_err),
                            lqr_cost_vs_static: l3.map(|e| e.mean),
                            lqr_cost_vs_static_se: l3.map(|e| e.std_err),
                            twin_error_cost: twin_cost,
                            diverged_rounds: metrics.diverged_rounds,
                            seed,
                            rounds: sim.test_rounds,
                            steps,
                            seconds,
                        });
                        if policy == Policy::Static {
                            baseline.push((mode, per_round, metrics));
                        }
                    }
                }
            }
        }
    }
    let manifest = ScheduleManifest {
        provenance: Provenance::of(FORMAT, VERSION, exp, &system),
        channels,
        policies: records,
        total_seconds: started.elapsed().as_secs_f64(),
    };
    crate::base::files::prepare_dir(out_dir)?;
    let csv_path = out_dir.join(format!("{}_schedule.csv", exp.name()));
    let manifest_path = out_dir.join(format!("{}_schedule.json", exp.name()));
    write_typed(
        (&csv_path, &rows),
        (&manifest_path, &manifest),
        ("schedule CSV", "schedule manifest"),
    )?;
    Ok(Some(ScheduleReport {
        rows,
        csv_path,
        manifest_path,
    }))
}

/// The rows as a table for the terminal: L2 and L3 per (method, mode,
/// policy), and the dynamic policy's paired difference to the static one.
pub fn table(rows: &[ScheduleRow]) -> String {
    let show = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.5}"));
    let diff = |v: Option<f64>, se: Option<f64>| match (v, se) {
        (Some(v), Some(se)) if se > 0.0 => format!("{v:+.4} ({se:.4})"),
        (Some(v), _) => format!("{v:+.4}"),
        _ => "-".to_string(),
    };
    let mut text = String::new();
    let mut last = None;
    for r in rows {
        let head = (&r.experiment, &r.schedule, r.channel_paths, &r.obs_dims);
        if last != Some(head) {
            text.push_str(&format!(
                "{} under {}{} (mean budget {:.2}), obs {}\n  {:<6} {:<10} {:<8} {:>9} {:>12} {:>12} {:>22}\n",
                r.experiment,
                r.schedule,
                paths_label(r.channel_paths),
                r.mean_budget,
                r.obs_dims,
                "method",
                "mode",
                "policy",
                "switches",
                "state_mse",
                "lqr_cost",
                "lqr_cost vs static (se)"
            ));
            last = Some(head);
        }
        text.push_str(&format!(
            "  {:<6} {:<10} {:<8} {:>9} {:>12} {:>12} {:>22}\n",
            r.method,
            r.mode,
            r.policy,
            r.switches,
            show(r.state_mse),
            show(r.lqr_cost),
            diff(r.lqr_cost_vs_static, r.lqr_cost_vs_static_se)
        ));
    }
    text
}
