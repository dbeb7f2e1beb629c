//! The information-theoretic limit of the loop (`isac bound`): the fewest
//! bits per step at which any causal scheme can reach a stationary LQG
//! cost, by the directed-information bound of Tanaka, Esfahani and Mitter
//! (IEEE TAC 2018), applied to the partially observed plant through its
//! Kalman filter.
//!
//! With every sensor's observation y_t available to one encoder (a
//! centralised encoder: the bound holds a fortiori for the paper's
//! distributed sensors, which each see only their own y^s), the optimal
//! scheme first runs the steady-state Kalman filter. Its posterior estimate
//! x^_{t|t} = A x^_{t-1|t-1} + B u_{t-1} + L nu_t is a fully observed source
//! driven by L nu_t, of covariance W~ = Sigma^- - Sigma^+ (prior minus
//! posterior), and the cost splits as
//!
//! ```text
//! J = tr(P Q) + tr(Theta Sigma^+) + tr(Theta P_c),   Theta = K'(B'PB + R_goal)K,
//! ```
//!
//! the full-information part, the filtering part (together J_LQG, the
//! stationary cost of the uncompressed loop, [`crate::model::lqr::Lqr::stationary_cost`])
//! and the part the channel controls, P_c the covariance of the
//! controller's error about x^_{t|t}. The least rate at cost J is the
//! program of [`sdp`] for (A, W~, Theta) at budget J - J_LQG.
//!
//! The bound is stationary (t -> infinity); the simulated rows are
//! finite-horizon averages from a known initial state.

use std::path::{Path, PathBuf};

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::base::error::{Error, Result};
use crate::base::files::write_typed;
use crate::base::point::join;
use crate::config::points;
use crate::config::Experiment;
use crate::experiment::provenance::{by_rows, Provenance};
use crate::model::kalman;
use crate::model::sdp::RateProblem;
use crate::system::System;

/// Cost levels of a curve, as J / J_LQG - 1: from 1e-3 to 2 (J_LQG (1 + 1e-3) to 3 J_LQG).
pub const EXCESS_RANGE: (f64, f64) = (1e-3, 2.0);

/// Cost levels, as J / J_LQG, at which the manifest states the rate.
pub const MILESTONES: [f64; 3] = [1.01, 1.05, 1.10];

/// The rate-cost problem of one set of observation dimensions.
#[derive(Clone, Debug)]
pub struct LqgRate {
    /// Per sensor, the rows it observes with.
    pub obs_dims: Vec<usize>,
    /// The stationary cost of the uncompressed loop, tr(PQ) + tr(Theta Sigma^+).
    pub j_lqg: f64,
    /// The filter's steady-state prior Sigma^-.
    pub prior: DMatrix<f64>,
    /// The filter's steady-state posterior Sigma^+.
    pub posterior: DMatrix<f64>,
    /// The source the channel must describe: (A, Sigma^- - Sigma^+, Theta).
    pub problem: RateProblem,
}

impl LqgRate {
    /// The problem of `system` observed through the first `obs_dims[s]` rows
    /// of every sensor s, with the nominal (uncompressed) filter.
    pub fn of(system: &System, obs_dims: &[usize]) -> Result<Self> {
        let model = system.uncompressed_model(obs_dims);
        let steady = kalman::steady(&system.plant, &model).map_err(|_| {
            Error::Numerical(format!(
                "obs_dims {}: the filter has no steady state (the plant is not detectable through these rows)",
                join(obs_dims)
            ))
        })?;
        let (prior, posterior) = (&steady.prior, &steady.posterior);
        let innovation = prior - posterior;
        let innovation = (&innovation + innovation.transpose()) * 0.5;
        let theta = system.lqr.error_weight(&system.plant);
        let problem = RateProblem::new(system.plant.a.clone(), innovation, theta).map_err(|_| {
            Error::Numerical(format!(
                "obs_dims {}: the filter's innovation covariance Sigma^- - Sigma^+ is singular \
                 (fewer than N_x = {} independent rows), and the bound needs it positive definite",
                join(obs_dims),
                system.plant.nx()
            ))
        })?;
        Ok(LqgRate {
            obs_dims: obs_dims.to_vec(),
            j_lqg: system.lqr.stationary_cost(&system.plant, &steady.posterior),
            prior: prior.clone(),
            posterior: posterior.clone(),
            problem,
        })
    }

    /// The least bits per step at stationary cost `cost` (> J_LQG).
    pub fn bits_at(&self, cost: f64) -> Result<f64> {
        if cost <= self.j_lqg {
            return Err(Error::Numerical(format!(
                "obs_dims {}: cost {cost} is not above J_LQG = {}, which no finite rate reaches",
                join(&self.obs_dims),
                self.j_lqg
            )));
        }
        Ok(self.problem.min_bits(cost - self.j_lqg)?.bits)
    }

    /// The curve at `levels` cost levels, J_LQG (1 + e) for e log-spaced over [`EXCESS_RANGE`].
    pub fn curve(&self, experiment: &str, levels: usize) -> Result<Vec<BoundRow>> {
        let (lo, hi) = (EXCESS_RANGE.0.ln(), EXCESS_RANGE.1.ln());
        (0..levels)
            .map(|i| {
                let e = (lo + (hi - lo) * i as f64 / (levels - 1) as f64).exp();
                let cost = self.j_lqg * (1.0 + e);
                Ok(BoundRow {
                    experiment: experiment.to_string(),
                    obs_dims: join(&self.obs_dims),
                    lqr_cost: cost,
                    bits_per_step: self.bits_at(cost)?,
                })
            })
            .collect()
    }
}

/// One row of `OUT/<name>_bound.csv`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoundRow {
    /// The experiment's name.
    pub experiment: String,
    /// Per sensor, the rows observed with (`;`-joined).
    pub obs_dims: String,
    /// The stationary LQG cost per step J.
    pub lqr_cost: f64,
    /// The least bits per step at which any causal scheme reaches J.
    pub bits_per_step: f64,
}

/// The conic solver (pinned exactly in Cargo.toml).
pub const SOLVER: &str = "clarabel 0.11.1";

/// The manifest's format field.
pub const FORMAT: &str = "isac-bound";
/// The manifest's layout version.
pub const VERSION: u32 = 1;

/// `OUT/<name>_bound.json`: what the curves were computed from.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct BoundManifest {
    /// Writer ([`FORMAT`], [`VERSION`]), config and model, as in a run's manifest.
    #[serde(flatten)]
    pub provenance: Provenance,
    /// The solver of the program.
    pub solver: String,
    /// One entry per curve in the CSV.
    pub curves: Vec<CurveRecord>,
    /// Observation dimensions of the sweep with no curve, and why.
    pub skipped: Vec<SkippedRecord>,
    /// Wall time in seconds.
    pub total_seconds: f64,
}

/// `curves[]`: one set of observation dimensions.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CurveRecord {
    /// Per sensor, the rows observed with.
    pub obs_dims: Vec<usize>,
    /// J_LQG: the stationary cost of the uncompressed loop, the curve's asymptote.
    pub j_lqg: f64,
    /// The filter's steady-state prior Sigma^-, by rows.
    pub filter_prior: Vec<Vec<f64>>,
    /// The filter's steady-state posterior Sigma^+, by rows.
    pub filter_posterior: Vec<Vec<f64>>,
    /// The error weight Theta = K'(B'PB + R_goal)K, by rows.
    pub error_weight: Vec<Vec<f64>>,
    /// The rate at the [`MILESTONES`] cost levels.
    pub milestones: Vec<Milestone>,
}

/// The least rate at one cost level.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Milestone {
    /// J / J_LQG.
    pub cost_ratio: f64,
    /// J.
    pub lqr_cost: f64,
    /// Least bits per step.
    pub bits_per_step: f64,
}

/// `skipped[]`: observation dimensions with no curve.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SkippedRecord {
    /// Per sensor, the rows.
    pub obs_dims: Vec<usize>,
    /// Why.
    pub reason: String,
}

impl BoundManifest {
    /// Reads the bound manifest at `path`; the error names the file.
    pub fn read(path: &std::path::Path) -> Result<BoundManifest> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, "cannot read the bound manifest", e))?;
        serde_json::from_slice(&bytes).map_err(|e| Error::Io {
            path: path.to_path_buf(),
            message: format!("not a bound manifest of this isac version ({e})"),
        })
    }
}

/// What `isac bound` wrote.
pub struct BoundReport {
    /// The CSV.
    pub csv_path: PathBuf,
    /// The manifest.
    pub manifest_path: PathBuf,
    /// The manifest's content.
    pub manifest: BoundManifest,
}

/// Every distinct set of observation dimensions in `exp`'s sweep (points
/// and greedy searches), in first-seen order.
pub fn obs_dim_sets(exp: &Experiment) -> Vec<Vec<usize>> {
    let mut sets: Vec<Vec<usize>> = Vec::new();
    let all = points::points(exp)
        .into_iter()
        .map(|p| p.obs_dims)
        .chain(points::allocation_searches(exp).into_iter().map(|g| g.obs_dims));
    for o in all {
        if !sets.contains(&o) {
            sets.push(o);
        }
    }
    sets
}

/// `isac bound`: the curve of every observation-dimension set of `exp`
/// with `levels` cost levels, written to `out/<name>_bound.csv` and `.json`.
pub fn run(exp: &Experiment, out: &Path, levels: usize) -> Result<BoundReport> {
    exp.require_linear_sensors("isac bound")?;
    let started = std::time::Instant::now();
    let system = System::build(exp)?;
    let (mut rows, mut curves, mut skipped) = (Vec::new(), Vec::new(), Vec::new());
    for obs in obs_dim_sets(exp) {
        let rate = match LqgRate::of(&system, &obs) {
            Ok(r) => r,
            Err(e) => {
                let reason = match e {
                    Error::Numerical(m) => m,
                    e => e.to_string(),
                };
                skipped.push(SkippedRecord { obs_dims: obs, reason });
                continue;
            }
        };
        rows.extend(rate.curve(exp.name(), levels)?);
        let milestones = MILESTONES
            .iter()
            .map(|&ratio| {
                let cost = rate.j_lqg * ratio;
                Ok(Milestone {
                    cost_ratio: ratio,
                    lqr_cost: cost,
                    bits_per_step: rate.bits_at(cost)?,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        curves.push(CurveRecord {
            obs_dims: obs,
            j_lqg: rate.j_lqg,
            filter_prior: by_rows(&rate.prior),
            filter_posterior: by_rows(&rate.posterior),
            error_weight: by_rows(&rate.problem.theta),
            milestones,
        });
    }
    if curves.is_empty() {
        return Err(Error::config(
            &exp.source,
            "sweep.obs_dims",
            format!(
                "no observation dimensions with a bound: {}",
                skipped
                    .first()
                    .map_or("the sweep has no points".to_string(), |s| s.reason.clone())
            ),
        ));
    }
    let manifest = BoundManifest {
        provenance: Provenance::of(FORMAT, VERSION, exp, &system),
        solver: SOLVER.to_string(),
        curves,
        skipped,
        total_seconds: started.elapsed().as_secs_f64(),
    };
    std::fs::create_dir_all(out).map_err(|e| Error::write(out, "cannot create the output folder", e))?;
    let csv_path = out.join(format!("{}_bound.csv", exp.name()));
    let manifest_path = out.join(format!("{}_bound.json", exp.name()));
    write_typed(
        (&csv_path, &rows),
        (&manifest_path, &manifest),
        ("bound CSV", "bound manifest"),
    )?;
    Ok(BoundReport {
        csv_path,
        manifest_path,
        manifest,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::compress::{Compressor, Identity};
    use crate::config::parse;

    fn fig3_like() -> (Experiment, System) {
        let text = "[[sensors]]\nobs_dim = 20\n[plant]\nq_goal = 1.0\nr_goal = 0.01\n[sweep]\nmethods = [\"uc\"]\n";
        let exp = parse(text, "t.toml", "t", &[]).unwrap();
        let system = System::build(&exp).unwrap();
        (exp, system)
    }

    #[test]
    fn the_asymptote_is_the_predicted_stationary_cost_of_the_uncompressed_loop() {
        let (exp, system) = fig3_like();
        let rate = LqgRate::of(&system, &[20]).unwrap();
        let id = Identity::new(20);
        let links = system.links(&[20], &[&id as &dyn Compressor]);
        let (_, outlook) = system.predict(&exp, &links).unwrap();
        let want = outlook.stationary.unwrap().lqr_cost;
        assert!((rate.j_lqg - want).abs() < 1e-9 * want, "{} vs {want}", rate.j_lqg);
    }

    #[test]
    fn rate_grows_without_bound_towards_j_lqg_and_falls_with_cost() {
        let (_, system) = fig3_like();
        let rate = LqgRate::of(&system, &[20]).unwrap();
        let curve = rate.curve("t", 12).unwrap();
        for pair in curve.windows(2) {
            assert!(pair[1].lqr_cost > pair[0].lqr_cost);
            assert!(
                pair[1].bits_per_step < pair[0].bits_per_step,
                "{:?} then {:?}",
                pair[0],
                pair[1]
            );
        }
        // Near J_LQG the error must vanish in the range of Theta (rank N_u = 2:
        // K is 2 x 4), so the rate grows as (rank Theta / 2) log2(1 / excess):
        // from excess 1e-3 to 1e-6, by log2(1000) bits.
        let near = rate.bits_at(rate.j_lqg * (1.0 + 1e-6)).unwrap();
        let growth = near - curve[0].bits_per_step;
        let want = 1000f64.log2();
        assert!((growth - want).abs() < 0.02 * want, "grew {growth} bits, want {want}");
        assert!(rate.bits_at(rate.j_lqg).is_err());
        // The double integrator's eigenvalues are 1: no positive data-rate floor.
        assert!(curve.last().unwrap().bits_per_step > 0.0);
    }

    #[test]
    fn too_few_rows_for_a_full_rank_innovation_are_refused() {
        let (_, system) = fig3_like();
        let e = LqgRate::of(&system, &[2]).unwrap_err();
        assert!(e.to_string().contains("singular"), "{e}");
    }
}
