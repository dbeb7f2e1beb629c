//! The loops a [`System`] runs on a point's links: the training recordings
//! compressors are fitted on, the simulated test and selection rounds, a
//! budget schedule's switching loop, and the exact prediction of a linear
//! loop, each with the filter the config chooses.

use nalgebra::DMatrix;

use crate::base::error::{Error, Result};
use crate::base::point::Mode;
use crate::compress::{Batch, Compressor, Identity, Targets};
use crate::config::{Experiment, LinkCoding};
use crate::model::channel::LinkChannel;
use crate::model::ekf::EkfModel;
use crate::model::innovation::InnovationCode;
use crate::model::kalman::{self, FilterModel, GainSchedule, MeasurementModel};
use crate::simulation::closed_loop::{self, DataSet, LoopSpec};
use crate::simulation::link::{link_blocks, measurement_model, processed_rows, Link};
use crate::simulation::metrics::PointMetrics;
use crate::simulation::predict::{self, IntermittentOutlook, Outlook, PredictSpec};
use crate::system::System;

impl System {
    /// The links of a point: sensor s at `obs_dims[s]` rows with `compressors[s]`.
    pub fn links<'a>(&self, obs_dims: &[usize], compressors: &[&'a dyn Compressor]) -> Vec<Link<'a>> {
        self.sensors
            .iter()
            .enumerate()
            .zip(obs_dims.iter().zip(compressors))
            .map(|((i, s), (&o, &c))| Link {
                sensor_index: i,
                c: s.c_rows(o),
                noise_std: s.noise.sqrt(),
                drawn_rows: s.rows(),
                compressor: c,
                quantizer: None,
                array: s.array.clone(),
                channel: LinkChannel::ideal(),
            })
            .collect()
    }

    /// Records the uncompressed closed loop on the training streams at
    /// `obs_dims`: per sensor, every observation (`train_rounds*steps x obs_dim`),
    /// the data compressors are fitted on.
    pub fn record_training(&self, exp: &Experiment, obs_dims: &[usize]) -> Result<Vec<Batch>> {
        Ok(self.record_training_with(exp, obs_dims, false)?.0)
    }

    /// [`System::record_training`], with each sensor's [`Targets`] when
    /// `targets` (the training data of a task-trained autoencoder).
    pub fn record_training_with(
        &self,
        exp: &Experiment,
        obs_dims: &[usize],
        targets: bool,
    ) -> Result<(Vec<Batch>, Option<Vec<Targets>>)> {
        let ids: Vec<Identity> = obs_dims.iter().map(|&o| Identity::new(o)).collect();
        let refs: Vec<&dyn Compressor> = ids.iter().map(|c| c as &dyn Compressor).collect();
        let links = self.links(obs_dims, &refs);
        let out = self.run_loop(
            exp,
            links,
            DataSet::Train,
            Mode::Online,
            (true, targets),
            exp.seed(),
            None,
            None,
        )?;
        Ok((out.recordings.expect("recording was requested"), out.targets))
    }

    /// Runs the closed loop on `links` for `rounds` rounds of `exp`'s
    /// horizon, every stream seeded from the run seed.
    pub fn simulate(
        &self,
        exp: &Experiment,
        links: Vec<Link<'_>>,
        data: DataSet,
        mode: Mode,
        record: bool,
    ) -> Result<closed_loop::LoopOutput> {
        self.simulate_seeded(exp, links, data, mode, record, exp.seed())
    }

    /// [`System::simulate`] with the streams seeded from `seed`.
    pub fn simulate_seeded(
        &self,
        exp: &Experiment,
        links: Vec<Link<'_>>,
        data: DataSet,
        mode: Mode,
        record: bool,
        seed: u64,
    ) -> Result<closed_loop::LoopOutput> {
        self.run_loop(exp, links, data, mode, (record, false), seed, None, None)
    }

    /// The closed loop of the innovation code `code` on the linear
    /// uncompressed `links` (online, seeded from `seed`): their filter is
    /// the encoder's (one encoder sees every link), the fusion centre's
    /// estimate from the coded innovations drives the controller.
    pub fn simulate_innovation(
        &self,
        exp: &Experiment,
        links: Vec<Link<'_>>,
        code: &InnovationCode,
        data: DataSet,
        seed: u64,
    ) -> Result<closed_loop::LoopOutput> {
        self.run_loop(exp, links, data, Mode::Online, (false, false), seed, None, Some(code))
    }

    /// The driving covariances W~_t = Sigma^-_t - Sigma^+_t, t = 1..T, of the
    /// source x^_{t|t} an innovation code describes: the test filter's on
    /// the linear `links`, over the experiment's horizon.
    pub fn innovation_sources(&self, exp: &Experiment, links: &[Link<'_>]) -> Result<Vec<DMatrix<f64>>> {
        Ok(self.filter(exp, links, exp.raw.filter.model)?.1.sources)
    }

    /// The closed loop of a budget schedule on the test rounds `rounds`
    /// (online, the run seed): per phase one compressor per sensor at
    /// `obs_dims`, step t (from 1) in phase `phase[t - 1]`; the filter's
    /// gains follow the same sequence.
    pub fn simulate_switching(
        &self,
        exp: &Experiment,
        obs_dims: &[usize],
        phases: &[Vec<&dyn Compressor>],
        phase: &[usize],
        rounds: std::ops::Range<usize>,
    ) -> Result<closed_loop::LoopOutput> {
        let switching = closed_loop::Switching {
            phase,
            phases: phases.to_vec(),
            rounds,
        };
        let links = self.links(obs_dims, &phases[0]);
        self.run_loop(
            exp,
            links,
            DataSet::Test,
            Mode::Online,
            (false, false),
            exp.seed(),
            Some(&switching),
            None,
        )
    }

    /// The exact expected L2 and L3 of the loop of
    /// [`System::simulate_switching`] (linear compressors only).
    pub fn predict_switching(
        &self,
        exp: &Experiment,
        obs_dims: &[usize],
        phases: &[Vec<&dyn Compressor>],
        phase: &[usize],
    ) -> Result<PointMetrics> {
        let links = self.phase_links(obs_dims, phases);
        let gains = self.switching_gains(exp, &links, phase)?;
        let steady_gain = gains.gain_matrix(exp.simulation().steps);
        predict::predict_switching(&self.predict_spec(exp, &links[0], &gains, &steady_gain), &links, phase)
    }

    /// Per phase, the links of every sensor at `obs_dims` with that phase's compressors.
    fn phase_links<'a>(&self, obs_dims: &[usize], phases: &[Vec<&'a dyn Compressor>]) -> Vec<Vec<Link<'a>>> {
        phases.iter().map(|p| self.links(obs_dims, p)).collect()
    }

    /// The filter's gains when step t processes the links of phase
    /// `phase[t - 1]` (each phase's model under the config's filter).
    fn switching_gains(&self, exp: &Experiment, links: &[Vec<Link<'_>>], phase: &[usize]) -> Result<GainSchedule> {
        let filter = exp.raw.filter.model;
        let models: Vec<MeasurementModel> = links
            .iter()
            .map(|l| measurement_model(l, |s| self.sensors[s].noise, filter))
            .collect();
        GainSchedule::switching(&self.plant, &models, phase, exp.plant().initial_covariance)
    }

    /// The closed loop of [`System::simulate_seeded`]; `record` is (keep the
    /// observations, keep their [`Targets`] too); `switching`: a split that
    /// changes per step (online, Kalman filter), whose gains replace the
    /// links' own.
    #[allow(clippy::too_many_arguments)]
    fn run_loop(
        &self,
        exp: &Experiment,
        links: Vec<Link<'_>>,
        data: DataSet,
        mode: Mode,
        record: (bool, bool),
        seed: u64,
        switching: Option<&closed_loop::Switching<'_>>,
        innovation: Option<&InnovationCode>,
    ) -> Result<closed_loop::LoopOutput> {
        let (record, record_targets) = record;
        let sim = exp.simulation();
        let filter = match data {
            DataSet::Train => FilterModel::Nominal,
            DataSet::Test | DataSet::Selection => exp.raw.filter.model,
        };
        // A switching split's gains follow its phases (its links are linear:
        // no EKF); otherwise the links' own model and gains.
        let (model, gains) = match switching {
            None => {
                let (m, g) = self.filter(exp, &links, filter)?;
                (Some(m), g)
            }
            Some(w) => {
                let obs: Vec<usize> = links.iter().map(|l| l.c.nrows()).collect();
                (
                    None,
                    self.switching_gains(exp, &self.phase_links(&obs, &w.phases), w.phase)?,
                )
            }
        };
        // Offline, the loop is driven by the uncompressed filter: nominal gains.
        let reference = (mode == Mode::Offline && filter != FilterModel::Nominal)
            .then(|| self.filter(exp, &links, FilterModel::Nominal))
            .transpose()?;
        // The EKF replaces the shared gains when an array node is in the loop
        // (with every link linear it is the Kalman filter), on the same models.
        // Behind links that lose or delay packets (test and selection
        // rounds; the training recordings see every packet) each round has
        // its own gains: the filter runs round by round too.
        let arrays = links.iter().any(|l| l.array.is_some());
        let channels: Option<Vec<LinkChannel>> =
            (data != DataSet::Train && switching.is_none() && links.iter().any(|l| !l.channel.is_ideal()))
                .then(|| links.iter().map(|l| l.channel.clone()).collect());
        let per_round = arrays || channels.is_some();
        let triggered = channels.as_ref().is_some_and(|c| c.iter().any(|c| c.trigger.is_some()));
        let blocks = triggered.then(|| link_blocks(&links, |s| self.sensors[s].noise, filter));
        let sigma0 = exp.plant().initial_covariance;
        let ekf_of = |m: &MeasurementModel| EkfModel::new(&self.plant, m, sigma0);
        let ekf = model.as_ref().filter(|_| per_round).map(ekf_of).transpose()?;
        let reference_ekf = reference
            .as_ref()
            .filter(|_| per_round)
            .map(|(m, _)| ekf_of(m))
            .transpose()?;
        let spec = LoopSpec {
            plant: &self.plant,
            lqr: &self.lqr,
            gains: &gains,
            reference_gains: reference.as_ref().map(|(_, g)| g),
            ekf: ekf.as_ref(),
            reference_ekf: reference_ekf.as_ref(),
            links,
            x0: exp.x0(),
            x_desired: exp.x_desired(),
            rounds: match (data, switching) {
                (_, Some(w)) => w.rounds.len(),
                (DataSet::Train, None) => sim.train_rounds,
                (DataSet::Test, None) => sim.test_rounds,
                (DataSet::Selection, None) => sim.selection_rounds(),
            },
            first_round: switching.map_or(0, |w| w.rounds.start),
            steps: sim.steps,
            seed,
            data,
            mode,
            divergence_bound: sim.divergence_bound,
            record,
            record_targets,
            generator: sim.generator,
            switching,
            channels: channels.as_deref(),
            blocks: blocks.as_deref(),
            innovation,
            // The coded bits a row reports are its test rounds'.
            entropy_coding: exp.raw.link.coding == LinkCoding::Entropy && data == DataSet::Test,
        };
        Ok(closed_loop::run(&spec))
    }

    /// The filter's measurement model of `links` under `filter`, and its
    /// gain schedule over the experiment's horizon.
    fn filter(
        &self,
        exp: &Experiment,
        links: &[Link<'_>],
        filter: FilterModel,
    ) -> Result<(MeasurementModel, GainSchedule)> {
        let model = measurement_model(links, |s| self.sensors[s].noise, filter);
        let sigma0 = exp.plant().initial_covariance;
        let gains = GainSchedule::new(&self.plant, &model, sigma0, exp.simulation().steps)?;
        Ok((model, gains))
    }

    /// The filter's steady-state gain for `model`; without a steady state
    /// (too few rows to make the plant detectable) the horizon's last gain
    /// (from `gains`, or a schedule computed for it).
    fn steady_gain(
        &self,
        exp: &Experiment,
        model: &MeasurementModel,
        gains: Option<&GainSchedule>,
    ) -> Result<DMatrix<f64>> {
        let steps = exp.simulation().steps;
        match kalman::steady(&self.plant, model) {
            Ok(s) => Ok(s.gain),
            Err(_) => match gains {
                Some(g) => Ok(g.gain_matrix(steps)),
                None => {
                    let sigma0 = exp.plant().initial_covariance;
                    Ok(GainSchedule::new(&self.plant, model, sigma0, steps)?.gain_matrix(steps))
                }
            },
        }
    }

    /// The spectral radius of the steady-state loop on `links` (linear
    /// compressors only) with the filter the simulation would use: the
    /// predictor's [`Outlook::spectral_radius`], without predicting the horizon.
    /// Not defined with an array node (its loop is not linear): an error.
    pub fn spectral_radius(&self, exp: &Experiment, links: &[Link<'_>]) -> Result<f64> {
        if links.iter().any(|l| l.array.is_some()) {
            return Err(Error::Numerical(
                "no spectral radius: an array node's loop is not linear".into(),
            ));
        }
        let model = measurement_model(links, |s| self.sensors[s].noise, exp.raw.filter.model);
        let gain = self.steady_gain(exp, &model, None)?;
        predict::spectral_radius(&self.plant, &self.lqr, links, exp.x_desired(), &gain)
    }

    /// The exact expected error levels of the loop on `links` (linear
    /// compressors only), with the filter the simulation would use.
    pub fn predict(&self, exp: &Experiment, links: &[Link<'_>]) -> Result<(PointMetrics, Outlook)> {
        let (model, gains) = self.filter(exp, links, exp.raw.filter.model)?;
        let steady_gain = self.steady_gain(exp, &model, Some(&gains))?;
        predict::predict(&self.predict_spec(exp, links, &gains, &steady_gain))
    }

    /// What the predictor needs of `exp`'s loop on `links` with the filter's
    /// `gains` and `steady_gain`.
    fn predict_spec<'a>(
        &'a self,
        exp: &'a Experiment,
        links: &'a [Link<'a>],
        gains: &'a GainSchedule,
        steady_gain: &'a DMatrix<f64>,
    ) -> PredictSpec<'a> {
        let sim = exp.simulation();
        PredictSpec {
            plant: &self.plant,
            lqr: &self.lqr,
            links,
            gains,
            steady_gain,
            x0: exp.x0(),
            x_desired: exp.x_desired(),
            steps: sim.steps,
            rounds: sim.test_rounds,
            divergence_bound: sim.divergence_bound,
        }
    }

    /// The exact levels of the loop on `links` with every packet arriving
    /// ([`System::predict`]), with the intermittent filter's stationary
    /// bounds at the links' independent losses
    /// ([`crate::model::intermittent`]); the expected levels under loss
    /// have no closed form, so the metrics are left empty.
    pub fn predict_intermittent(&self, exp: &Experiment, links: &[Link<'_>]) -> Result<(PointMetrics, Outlook)> {
        use crate::model::channel::LossModel;
        use crate::model::intermittent::{self, Block};
        let filter = exp.raw.filter.model;
        let model = measurement_model(links, |s| self.sensors[s].noise, filter);
        let (h, r) = model.processed();
        let mut at = 0;
        let mut blocks = Vec::new();
        for (l, rows) in links.iter().zip(processed_rows(links, filter)) {
            let refuse = |key: &str, what: &str| {
                Error::config(
                    &exp.source,
                    key,
                    format!("{what}: the intermittent filter's bounds (isac predict) assume independent losses and no delay"),
                )
            };
            if l.channel.delay.max() > 0 {
                return Err(refuse("link.delay", "delays packets"));
            }
            let LossModel::Bernoulli { p } = l.channel.loss else {
                return Err(refuse("link.loss_model", "loses packets in bursts"));
            };
            blocks.push(Block {
                rows: at..at + rows,
                arrival: 1.0 - p,
            });
            at += rows;
        }
        let (a, q) = (&self.plant.a, self.plant.q_matrix());
        let b = intermittent::bounds(a, &q, &h, &r, &blocks);
        let nx = self.plant.nx() as f64;
        let finite = |v: f64| v.is_finite().then_some(v / nx);
        let ideal: Vec<Link<'_>> = links
            .iter()
            .map(|l| Link {
                channel: LinkChannel::ideal(),
                c: l.c.clone(),
                array: l.array.clone(),
                ..*l
            })
            .collect();
        let (_, mut outlook) = self.predict(exp, &ideal)?;
        outlook.intermittent = Some(IntermittentOutlook {
            arrival: blocks.iter().map(|b| b.arrival).collect(),
            critical_lower: intermittent::critical_lower(a),
            critical_upper: intermittent::critical_upper(a, &q, &h, &r, &blocks),
            state_mse_lower: finite(b.posterior_lower),
            state_mse_upper: finite(b.posterior_upper),
        });
        let metrics = PointMetrics {
            recon_mse: vec![None; links.len()],
            state_mse: None,
            lqr_cost: None,
            diverged_rounds: 0,
            state_mse_quantiles: None,
            lqr_cost_quantiles: None,
            lost_track_rounds: None,
        };
        Ok((metrics, outlook))
    }
}
