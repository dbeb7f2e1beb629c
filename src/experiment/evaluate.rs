//! Evaluating one point: its compressors (fitted, designed or the
//! identity), its links, then the closed loop on the test rounds (or the
//! exact predictor, for `mode = predicted`) and its three error levels;
//! beside them the paired difference to the uncompressed loop on the same
//! rounds, the steady-state loop's spectral radius (linear rows), and, for
//! the rows a budget search chooses among, the levels on the selection
//! rounds.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use crate::base::error::{Error, Result};
use crate::base::point::{Exact, Method, Mode, Point};
use crate::compress::quantised_training::QuantizerTraining;
use crate::compress::quantizer::{self, Quantizer, QuantizerKind};
use crate::compress::{Compressor, Identity, TaskEncoder};
use crate::config::{Experiment, Search};
use crate::experiment::bound::LqgRate;
use crate::experiment::fit::{FitKey, Fits};
use crate::experiment::innovation;
use crate::experiment::plan::Plan;
use crate::experiment::row::{PointResult, Selection, VersusUc};
use crate::simulation::closed_loop::DataSet;
use crate::simulation::link::Link;
use crate::simulation::metrics::{difference, estimate, Estimate, Levels, PerRound, PointMetrics};
use crate::system::System;

/// What a point is evaluated with: the experiment, its system, the fitted
/// compressors, and where the point's test streams come from.
pub struct Evaluator<'a> {
    /// The experiment.
    pub exp: &'a Experiment,
    /// Its plant, controller and sensors.
    pub system: &'a System,
    /// The compressors fitted for this run, and the training moments its
    /// quantisers are fitted on.
    pub fits: &'a Fits,
    /// The run plan (point identities, for per-point seeds).
    pub plan: &'a Plan,
    /// The uncompressed loops the rows are paired against, computed once per
    /// obs-dims setting and kind (simulated or predicted).
    pub uc: UcReferences,
}

/// The uncompressed loop at one obs-dims setting: its per-round levels on
/// the test rounds (simulated) or its expected levels (predicted), and the
/// spectral radius of its steady-state loop.
#[derive(Debug)]
struct UcReference {
    per_round: Option<PerRound>,
    predicted: Option<PointMetrics>,
    spectral_radius: Option<f64>,
}

impl UcReference {
    /// A row's differences to this loop: exact for a predicted row (standard
    /// error 0), else paired by round (`own`, its per-round levels; an
    /// offline row's have no L3).
    fn versus(&self, metrics: &PointMetrics, own: Option<&PerRound>) -> VersusUc {
        let base = match (&self.predicted, &self.per_round) {
            (Some(pred), _) => Levels::Expected(pred),
            (None, Some(rounds)) => Levels::Rounds(rounds),
            (None, None) => return VersusUc::default(),
        };
        let (state_mse, lqr_cost) = difference(Levels::of(metrics, own), base, None);
        VersusUc { state_mse, lqr_cost }
    }
}

/// Which uncompressed loop: its obs dims, and whether it is predicted.
type UcKey = (Vec<usize>, bool, Option<Exact>, Option<usize>, Option<Exact>);

/// A run's uncompressed references, by (obs dims, predicted).
#[derive(Debug, Default)]
pub struct UcReferences(Mutex<HashMap<UcKey, Arc<UcReference>>>);

/// A point's compressors: the task encoders it designs, the identities of
/// the sensors that send everything or nothing, and the fitted ones.
struct Compressors<'a> {
    designed: Vec<Option<TaskEncoder>>,
    identities: Vec<Identity>,
    point: &'a Point,
    fits: &'a Fits,
    /// `[autoencoder] quantizer_training` (autoencoders per bits value or not).
    training: QuantizerTraining,
}

impl Compressors<'_> {
    fn sends(&self, s: usize) -> bool {
        self.point.comp_dims[s] > 0
    }

    /// The sensors that send, in sensor order.
    fn active(&self) -> Vec<usize> {
        (0..self.point.obs_dims.len()).filter(|&s| self.sends(s)).collect()
    }

    /// The obs dims of the sensors that send.
    fn active_obs(&self) -> Vec<usize> {
        self.active().into_iter().map(|s| self.point.obs_dims[s]).collect()
    }

    fn all(&self) -> Vec<&dyn Compressor> {
        let p = self.point;
        (0..p.obs_dims.len())
            .map(|s| match p.method {
                Method::Task if self.sends(s) => {
                    self.designed[s].as_ref().expect("a sending sensor has an encoder") as &dyn Compressor
                }
                m if m.is_fitted() && self.sends(s) => {
                    let key = FitKey::new(&p.obs_dims, s, m, p.comp_dims[s], &p.bits, self.training);
                    self.fits.fitted[&key].as_ref()
                }
                _ => &self.identities[s] as &dyn Compressor,
            })
            .collect()
    }
}

/// The mean of an estimate.
fn mean(e: Option<Estimate>) -> Option<f64> {
    e.map(|e| e.mean)
}

impl Evaluator<'_> {
    /// An evaluator of `exp`'s points.
    pub fn new<'a>(exp: &'a Experiment, system: &'a System, fits: &'a Fits, plan: &'a Plan) -> Evaluator<'a> {
        Evaluator {
            exp,
            system,
            fits,
            plan,
            uc: UcReferences::default(),
        }
    }

    /// The master seed of a point's test streams: the run seed (common
    /// random numbers, the default) or the point's own seed
    /// (`[simulation] common_noise = false`).
    pub fn seed(&self, point: &Point, search: Option<Search>) -> u64 {
        if self.exp.simulation().common_noise {
            self.exp.seed()
        } else {
            self.plan.point_seed(self.exp.seed(), point, search)
        }
    }

    /// The links of the sensors that send, in sensor order, with their
    /// quantisers.
    fn links<'c>(
        &self,
        point: &Point,
        compressors: &[&'c dyn Compressor],
        quantizers: &'c [Option<Quantizer>],
    ) -> Vec<Link<'c>> {
        self.system
            .links(&point.obs_dims, compressors)
            .into_iter()
            .filter(|l| point.comp_dims[l.sensor_index] > 0)
            .map(|l| Link {
                quantizer: quantizers[l.sensor_index].as_ref(),
                channel: self.exp.channel(l.sensor_index, point),
                ..l
            })
            .collect()
    }

    /// The quantiser of every sending sensor of a quantised point, fitted
    /// on the spread of its latents over the training set (`None` for the
    /// others, and for every sensor of an unquantised point).
    fn quantizers(&self, point: &Point, compressors: &[&dyn Compressor]) -> Result<Vec<Option<Quantizer>>> {
        let link = &self.exp.raw.link;
        if point.bits.is_empty() {
            return Ok(vec![None; compressors.len()]);
        }
        let moments = self
            .fits
            .moments
            .get(&point.obs_dims)
            .ok_or_else(|| Error::Numerical(format!("no training moments were recorded for {}", point.label())))?;
        (0..compressors.len())
            .map(|s| {
                if point.comp_dims[s] == 0 {
                    return Ok(None);
                }
                let spread = compressors[s]
                    .latent_spread(&moments[s])
                    .ok_or_else(|| Error::Numerical(format!("sensor {s} of {} has no latent spread", point.label())))?;
                let dithered = link.quantizer == QuantizerKind::Dithered;
                Ok(Some(Quantizer::of_spread(&spread, point.bits[s], link.range, dithered)))
            })
            .collect()
    }

    /// The uncompressed loop at `obs_dims` (simulated on the test rounds
    /// with the run seed, or predicted), once per run.
    fn uc_reference(&self, point: &Point, predicted: bool) -> Result<Arc<UcReference>> {
        let obs_dims = &point.obs_dims[..];
        let key = (obs_dims.to_vec(), predicted, point.loss, point.delay, point.threshold);
        if let Some(r) = self.uc.0.lock().expect("uc references").get(&key) {
            return Ok(r.clone());
        }
        let (exp, system) = (self.exp, self.system);
        let ids: Vec<Identity> = obs_dims.iter().map(|&o| Identity::new(o)).collect();
        let refs: Vec<&dyn Compressor> = ids.iter().map(|c| c as &dyn Compressor).collect();
        // Over the point's channel: the paired differences isolate compression.
        let links = || -> Vec<Link<'_>> {
            system
                .links(obs_dims, &refs)
                .into_iter()
                .map(|l| Link {
                    channel: exp.channel(l.sensor_index, point),
                    ..l
                })
                .collect()
        };
        let lossy = exp.lossy(point);
        let spectral_radius = system.spectral_radius(exp, &links()).ok().filter(|_| !lossy);
        let reference = if predicted {
            UcReference {
                per_round: None,
                predicted: Some(system.predict(exp, &links())?.0),
                spectral_radius,
            }
        } else {
            let out = system.simulate(exp, links(), DataSet::Test, Mode::Online, false)?;
            UcReference {
                per_round: Some(PerRound::of(&out.rounds, exp.simulation().steps, exp.nx(), true)),
                predicted: None,
                spectral_radius,
            }
        };
        let reference = Arc::new(reference);
        self.uc.0.lock().expect("uc references").insert(key, reference.clone());
        Ok(reference)
    }

    /// True for the one point the uncompressed reference is: UC with every
    /// sensor sending all its rows.
    fn is_reference(point: &Point) -> bool {
        point.method == Method::Uc && point.comp_dims == point.obs_dims && point.bits.is_empty()
    }

    /// Evaluates one point on the test rounds (`greedy`: found by a greedy
    /// search, which changes its identity and, without common noise, its
    /// seed), and on the selection rounds too when `selecting`. A sensor
    /// allocated 0 dims sends nothing: it is left out of the filter's
    /// measurement model, and its recon MSE is empty.
    pub fn evaluate(&self, point: &Point, search: Option<Search>, selecting: bool) -> Result<PointResult> {
        if point.method.is_innovation() {
            return self.evaluate_innovation(point, search);
        }
        let (exp, system) = (self.exp, self.system);
        let started = Instant::now();
        let compressors = self.compressors(point)?;
        let all = compressors.all();
        let quantizers = self.quantizers(point, &all)?;
        let links = || self.links(point, &all, &quantizers);
        let (active, active_obs) = (compressors.active(), compressors.active_obs());
        let steps = exp.simulation().steps;
        let online = point.mode == Mode::Online;
        let seed = self.seed(point, search);
        let (mut arrival_rate, mut tx_rate, mut coded) = (None, None, None);
        let (mut metrics, outlook, per_round, entropy) = if point.mode == Mode::Predicted {
            let (m, o) = if exp.lossy(point) {
                system.predict_intermittent(exp, &links())?
            } else {
                system.predict(exp, &links())?
            };
            (m, Some(o), None, None)
        } else {
            let out = system.simulate_seeded(exp, links(), DataSet::Test, point.mode, false, seed)?;
            let m = PointMetrics {
                lost_track_rounds: out.lost_track_rounds,
                ..PointMetrics::from_rounds(&out.rounds, steps, exp.nx(), &active_obs, online)
            };
            let entropy = entropy_per_step(&out.symbols, &quantizers, out.tx_rate.as_deref());
            coded = coded_bits_per_step(exp, point, out.coded)?;
            let per_sensor = |rates: Vec<f64>| {
                let mut out = vec![None; point.obs_dims.len()];
                for (&s, r) in active.iter().zip(rates) {
                    out[s] = Some(r);
                }
                out
            };
            arrival_rate = out.arrival_rate.map(per_sensor);
            tx_rate = out.tx_rate.map(per_sensor);
            (
                m,
                None,
                Some(Arc::new(PerRound::of(&out.rounds, steps, exp.nx(), online))),
                entropy,
            )
        };
        let mut recon = vec![None; point.obs_dims.len()];
        for (i, &s) in active.iter().enumerate() {
            recon[s] = metrics.recon_mse[i];
        }
        metrics.recon_mse = recon;
        let selection = match selecting {
            false => None,
            true => Some(self.selection(point, &metrics, links(), &active_obs, seed)?),
        };
        let paired_rows = exp.simulation().common_noise && !Self::is_reference(point);
        let needs_uc = paired_rows || (point.method.is_linear() && point.mode == Mode::Offline);
        let uc = needs_uc
            .then(|| self.uc_reference(point, point.mode == Mode::Predicted))
            .transpose()?;
        let vs_uc = match uc.as_deref().filter(|_| paired_rows) {
            Some(uc) => uc.versus(&metrics, per_round.as_deref()),
            None => VersusUc::default(),
        };
        // A lossy loop is not time-invariant: no steady-state spectral radius.
        let spectral_radius = match (point.method.is_linear() && !exp.lossy(point), point.mode) {
            (false, _) => None,
            (true, Mode::Predicted) => outlook.as_ref().map(|o| o.spectral_radius),
            // Offline, the loop that runs is the uncompressed one.
            (true, Mode::Offline) => uc.as_ref().and_then(|u| u.spectral_radius),
            (true, Mode::Online) => system.spectral_radius(exp, &links()).ok(),
        };
        // Coded rows: the bound at the cost reached, as for the innovation code.
        let bound_bits_per_step = match (coded, uc.as_deref().filter(|_| paired_rows)) {
            (Some(_), Some(uc)) => bound_at_cost_reached(&LqgRate::of(system, &point.obs_dims)?, &metrics, uc),
            _ => None,
        };
        Ok(PointResult {
            search,
            outlook,
            vs_uc,
            spectral_radius,
            selection,
            per_round,
            entropy_bits_per_step: entropy,
            coded_bits_per_step: coded,
            bound_bits_per_step,
            arrival_rate,
            tx_rate,
            ..PointResult::new(point.clone(), metrics, started.elapsed().as_secs_f64())
        })
    }
}

impl Evaluator<'_> {
    /// A point's compressors: designed (task encoders), fitted, or the
    /// identity of a sensor that sends everything or nothing.
    fn compressors<'p>(&'p self, point: &'p Point) -> Result<Compressors<'p>> {
        let (exp, system) = (self.exp, self.system);
        Ok(Compressors {
            designed: match point.method {
                Method::Task => system.task_encoders(exp, point)?,
                _ => Vec::new(),
            },
            identities: point.obs_dims.iter().map(|&o| Identity::new(o)).collect(),
            point,
            fits: self.fits,
            training: exp.raw.autoencoder.quantizer_training,
        })
    }

    /// A point's means on the selection rounds: its own test levels for an
    /// exact prediction, which needs no rounds, else the loop over `links`
    /// on [`DataSet::Selection`] (`active_obs`, the obs dims of the sensors
    /// that send).
    fn selection(
        &self,
        point: &Point,
        metrics: &PointMetrics,
        links: Vec<Link<'_>>,
        active_obs: &[usize],
        seed: u64,
    ) -> Result<Selection> {
        let (exp, steps) = (self.exp, self.exp.simulation().steps);
        let m = match point.mode {
            Mode::Predicted => None,
            mode => {
                let out = self
                    .system
                    .simulate_seeded(exp, links, DataSet::Selection, mode, false, seed)?;
                Some(PointMetrics::from_rounds(
                    &out.rounds,
                    steps,
                    exp.nx(),
                    active_obs,
                    mode == Mode::Online,
                ))
            }
        };
        let m = m.as_ref().unwrap_or(metrics);
        Ok(Selection {
            state_mse: mean(m.state_mse),
            lqr_cost: mean(m.lqr_cost),
        })
    }

    /// Adds the selection rounds to `result`, a sweep point evaluated on the
    /// test rounds only (by [`Evaluator::evaluate`] with `selecting` false):
    /// the result `evaluate` gives with `selecting`, its seconds the sum of
    /// both parts'. Innovation points have no selection rounds.
    pub fn add_selection(&self, mut result: PointResult) -> Result<PointResult> {
        let point = result.point.clone();
        if point.method.is_innovation() {
            return Ok(result);
        }
        let started = Instant::now();
        let compressors = self.compressors(&point)?;
        let all = compressors.all();
        let quantizers = self.quantizers(&point, &all)?;
        let links = self.links(&point, &all, &quantizers);
        let active_obs = compressors.active_obs();
        let seed = self.seed(&point, result.search);
        let selection = self.selection(&point, &result.metrics, links, &active_obs, seed)?;
        result.selection = Some(selection);
        result.seconds += started.elapsed().as_secs_f64();
        Ok(result)
    }

    /// Evaluates an innovation point on the test rounds: its design, its
    /// loop, the coded streams' bits per step, the paired difference to the
    /// uncompressed loop, and the bound at the cost ratio it reaches.
    fn evaluate_innovation(&self, point: &Point, search: Option<Search>) -> Result<PointResult> {
        let (exp, system) = (self.exp, self.system);
        let started = Instant::now();
        let identities: Vec<Identity> = point.obs_dims.iter().map(|&o| Identity::new(o)).collect();
        let links = || innovation::links(system, point, &identities);
        let design = innovation::design(exp, system, point, &links())?;
        let seed = self.seed(point, search);
        let out = system.simulate_innovation(exp, links(), &design.code, DataSet::Test, seed)?;
        let coded_bits_per_step = coded_bits_per_step(exp, point, out.coded)?;
        let sim = exp.simulation();
        let mut metrics = PointMetrics::from_rounds(&out.rounds, sim.steps, exp.nx(), &point.obs_dims, true);
        metrics.recon_mse = vec![None; point.obs_dims.len()];
        let per_round = Arc::new(PerRound::of(&out.rounds, sim.steps, exp.nx(), true));
        let uc = self.uc_reference(point, false)?;
        let vs_uc = if sim.common_noise {
            uc.versus(&metrics, Some(&per_round))
        } else {
            VersusUc::default()
        };
        let bound_bits_per_step = bound_at_cost_reached(&design.rate, &metrics, &uc);
        Ok(PointResult {
            search,
            vs_uc,
            per_round: Some(per_round),
            coded_bits_per_step,
            bound_bits_per_step,
            ..PointResult::new(point.clone(), metrics, started.elapsed().as_secs_f64())
        })
    }
}

/// Rows whose cost ratio reached is above this get no bound: far above
/// J_LQG the bound sits at its floor, and the conic solver slows and may
/// not converge there.
pub const BOUND_RATIO_MAX: f64 = 10.0;

/// The rate bound at the cost ratio a row reaches: its L3 over the
/// uncompressed loop's on the same rounds (`uc`'s), times J_LQG. `None`
/// when the row is not above the uncompressed loop (no finite rate is
/// needed there) or above [`BOUND_RATIO_MAX`] times it, when either cost
/// is missing, and when the conic solver does not converge.
fn bound_at_cost_reached(rate: &LqgRate, metrics: &PointMetrics, uc: &UcReference) -> Option<f64> {
    let uc_cost = uc
        .per_round
        .as_ref()
        .and_then(|r| mean(estimate(r.lqr_cost.iter().flatten().copied())));
    let reached = mean(metrics.lqr_cost).zip(uc_cost).map(|(own, uc)| own / uc)?;
    (reached > 1.0 && reached <= BOUND_RATIO_MAX)
        .then(|| rate.bits_at(reached * rate.j_lqg).ok())
        .flatten()
}

/// The coded streams' length of a point's test rounds, in bits per step
/// (`None` when nothing was coded); an error if a stream did not decode to
/// the symbols sent.
fn coded_bits_per_step(exp: &Experiment, point: &Point, coded: Option<(u64, usize)>) -> Result<Option<f64>> {
    let Some((bits, mismatched)) = coded else {
        return Ok(None);
    };
    if mismatched > 0 {
        return Err(Error::Numerical(format!(
            "{}: {mismatched} rounds' coded streams did not decode to the symbols sent",
            point.label()
        )));
    }
    let sim = exp.simulation();
    Ok(Some(bits as f64 / (sim.test_rounds * sim.steps) as f64))
}

/// The empirical entropy of a simulated point's symbols, in bits per step:
/// per component, the entropy of the histogram of its symbols over every
/// round and step, summed over components and links (`None` unquantised).
fn entropy_per_step(symbols: &[Vec<u64>], quantizers: &[Option<Quantizer>], sent: Option<&[f64]>) -> Option<f64> {
    let sending: Vec<&Quantizer> = quantizers.iter().flatten().collect();
    if sending.is_empty() {
        return None;
    }
    let links = symbols.iter().enumerate().filter(|(_, s)| !s.is_empty()).zip(sending);
    let total = match sent {
        // One sum over every component of every link, in that order.
        None => links
            .flat_map(|((_, counts), q)| counts.chunks(q.levels()))
            .map(quantizer::entropy_bits)
            .sum(),
        // Event-triggered sending: each link's symbols of the steps sent,
        // times its share of steps sent.
        Some(share) => links
            .map(|((l, counts), q)| share[l] * counts.chunks(q.levels()).map(quantizer::entropy_bits).sum::<f64>())
            .sum(),
    };
    Some(total)
}
