//! Runs an experiment end to end: system -> training recordings ->
//! compressor fits -> every point of the sweep in parallel -> results.
//!
//! The data flow is one direction: nothing here is known to the closed loop
//! but the links it is handed, and the compressors never see the filter.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use nalgebra::DMatrix;
use rayon::prelude::*;

use crate::closed_loop::{self, DataSet, Link, LoopSpec, Mode};
use crate::compress::autoencoder::{self, TrainEvent, TrainReport};
use crate::compress::cache::{Lookup, ModelCache};
use crate::compress::task::{self, TaskSensor};
use crate::compress::{Autoencoder, Batch, Compressor, Identity, Method, Pca, TaskEncoder};
use crate::config::Experiment;
use crate::error::{Error, Result};
use crate::interrupt;
use crate::journal::{self, Journal};
use crate::metrics::PointMetrics;
use crate::plan::{Plan, Shard, Unit};
use crate::predict::{self, Outlook, PredictSpec};
use crate::progress::Progress;
use crate::results::{self, PointResult, RowContext, JUDGED_BY, MANIFEST_VERSION};
use crate::streams::{self, Purpose};
use crate::sweep::{self, GreedySearch, Point};
use crate::system::kalman::{self, FilterModel, GainSchedule, MeasurementModel};
use crate::system::lqr::Lqr;
use crate::system::sensor::Sensor;
use crate::system::Plant;

/// The plant, controller and sensors of an experiment.
pub struct System {
    /// The plant.
    pub plant: Plant,
    /// The LQR controller.
    pub lqr: Lqr,
    /// The sensors (C^s drawn from the seed or given).
    pub sensors: Vec<Sensor>,
}

impl System {
    /// Builds the system of `exp`: solves the control DARE and draws every C^s.
    pub fn build(exp: &Experiment) -> Result<Self> {
        let p = exp.plant();
        let plant = Plant::double_integrator(p.dt, p.process_noise);
        let lqr = Lqr::new(&plant, p.q_goal, p.r_goal)?;
        let sensors = exp
            .sensors
            .iter()
            .enumerate()
            .map(|(i, s)| match &s.c {
                Some(rows) => Sensor {
                    c: DMatrix::from_row_slice(s.obs_dim, crate::system::NX, rows),
                    noise: s.noise,
                },
                None => Sensor::draw(exp.seed(), i, s.obs_dim, s.c_variance, s.noise),
            })
            .collect();
        Ok(System { plant, lqr, sensors })
    }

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
            })
            .collect()
    }

    /// Records the uncompressed closed loop on the training streams at
    /// `obs_dims`: per sensor, every observation (`train_rounds*steps x obs_dim`),
    /// the data compressors are fitted on.
    pub fn record_training(&self, exp: &Experiment, obs_dims: &[usize]) -> Result<Vec<crate::compress::Batch>> {
        let ids: Vec<Identity> = obs_dims.iter().map(|&o| Identity::new(o)).collect();
        let refs: Vec<&dyn Compressor> = ids.iter().map(|c| c as &dyn Compressor).collect();
        let out = self.simulate(exp, self.links(obs_dims, &refs), DataSet::Train, Mode::Online, true)?;
        Ok(out.recordings.expect("recording was requested"))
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
        let sim = exp.simulation();
        let filter = match data {
            DataSet::Train => FilterModel::Nominal,
            DataSet::Test => exp.raw.filter.model,
        };
        let (_, gains) = self.filter(exp, &links, filter)?;
        // Offline, the loop is driven by the uncompressed filter: nominal gains.
        let reference = (mode == Mode::Offline && filter != FilterModel::Nominal)
            .then(|| self.filter(exp, &links, FilterModel::Nominal).map(|(_, g)| g))
            .transpose()?;
        let spec = LoopSpec {
            plant: &self.plant,
            lqr: &self.lqr,
            gains: &gains,
            reference_gains: reference.as_ref(),
            links,
            x0: exp.x0(),
            x_desired: exp.x_desired(),
            rounds: match data {
                DataSet::Train => sim.train_rounds,
                DataSet::Test => sim.test_rounds,
            },
            steps: sim.steps,
            seed,
            data,
            mode,
            divergence_bound: sim.divergence_bound,
            record,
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
        let model = LoopSpec::measurement_model(links, |s| self.sensors[s].noise, filter);
        let sigma0 = exp.plant().initial_covariance;
        let gains = GainSchedule::new(&self.plant, &model, sigma0, exp.simulation().steps)?;
        Ok((model, gains))
    }

    /// The task-aware encoders of a point (`None` for sensors that send nothing).
    pub fn task_encoders(&self, exp: &Experiment, point: &Point) -> Result<Vec<Option<TaskEncoder>>> {
        let rows: Vec<DMatrix<f64>> = self
            .sensors
            .iter()
            .zip(&point.obs_dims)
            .map(|(s, &o)| s.c_rows(o))
            .collect();
        let sensors: Vec<TaskSensor<'_>> = rows
            .iter()
            .zip(&self.sensors)
            .zip(&point.comp_dims)
            .map(|((c, s), &k)| TaskSensor { c, noise: s.noise, k })
            .collect();
        let w = exp.raw.task.objective.weight(&self.plant, &self.lqr);
        let (sigma0, steps) = (exp.plant().initial_covariance, exp.simulation().steps);
        Ok(task::design(&self.plant, &w, &sensors, sigma0, steps)?.0)
    }

    /// The exact expected error levels of the loop on `links` (linear
    /// compressors only), with the filter the simulation would use.
    pub fn predict(&self, exp: &Experiment, links: &[Link<'_>]) -> Result<(PointMetrics, Outlook)> {
        let sim = exp.simulation();
        let (model, gains) = self.filter(exp, links, exp.raw.filter.model)?;
        // Without a steady state (too few rows to make the plant detectable)
        // the outlook uses the horizon's last gain.
        let steady_gain = kalman::steady(&self.plant, &model)
            .map(|s| s.gain)
            .unwrap_or_else(|_| gains.gain_matrix(sim.steps));
        predict::predict(&PredictSpec {
            plant: &self.plant,
            lqr: &self.lqr,
            links,
            gains: &gains,
            steady_gain: &steady_gain,
            x0: exp.x0(),
            x_desired: exp.x_desired(),
            steps: sim.steps,
            rounds: sim.test_rounds,
            divergence_bound: sim.divergence_bound,
        })
    }
}

/// What fitting one compressor cost.
#[derive(Clone, Debug, serde::Serialize)]
pub struct FitReport {
    /// Observation dims of the recorded sensor set.
    pub obs_dims: Vec<usize>,
    /// Sensor index.
    pub sensor: usize,
    /// Method.
    pub method: Method,
    /// Compression dim.
    pub comp_dim: usize,
    /// Wall time of the fit, seconds.
    pub seconds: f64,
    /// For trained models: epochs run, best validation loss, throughput
    /// (of the training that made the model, also when it was loaded).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub training: Option<TrainReport>,
    /// For trained models: where the model came from.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cache: Option<CacheUse>,
}

/// Where a trained model came from (manifest `fits[].cache.status`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum CacheStatus {
    /// Not in the cache before: trained and stored.
    Trained,
    /// Read from the cache.
    Loaded,
    /// Its cache file was damaged: trained again and stored.
    Retrained,
    /// No cache: trained, not stored.
    Disabled,
}

/// How a trained model was obtained.
#[derive(Clone, Debug, serde::Serialize)]
pub struct CacheUse {
    /// Trained, loaded, retrained or (no cache) disabled.
    pub status: CacheStatus,
    /// The cache file read or written.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub file: Option<PathBuf>,
}

impl CacheUse {
    /// True when the model was loaded rather than trained in this run.
    pub fn loaded(&self) -> bool {
        self.status == CacheStatus::Loaded
    }
}

/// Key of a fitted compressor: sensor set, sensor, method, comp dim.
type FitKey = (Vec<usize>, usize, Method, usize);

/// The fitted compressors of a run.
type Fitted = HashMap<FitKey, Arc<dyn Compressor>>;

/// Per sensor set (obs dims), the (sensor, method, comp dim) fits it needs.
type FitPlan = Vec<(Vec<usize>, Vec<(usize, Method, usize)>)>;

/// The outcome of a run.
pub struct RunReport {
    /// One result per point, in sweep order.
    pub results: Vec<PointResult>,
    /// The compressor fits.
    pub fits: Vec<FitReport>,
    /// Seconds spent recording training data, per sensor set.
    pub recording_seconds: f64,
    /// Total wall time.
    pub total_seconds: f64,
    /// The CSV written.
    pub csv_path: PathBuf,
    /// The manifest written.
    pub manifest_path: PathBuf,
    /// Rows kept from an earlier, interrupted run of the same config.
    pub reused: usize,
}

/// Where a run reports progress and keeps its trained models.
#[derive(Clone, Copy)]
pub struct RunEnv<'a> {
    /// Progress bars and log lines.
    pub progress: &'a Progress,
    /// The model cache (`None`: train every model, store nothing).
    pub cache: Option<&'a ModelCache>,
}

/// Loads the autoencoder for (`train`, `k`, settings, `seed`) from the cache,
/// or trains it (and stores it) when it is missing or its file is damaged.
fn fit_autoencoder(
    exp: &Experiment,
    train: &Batch,
    k: usize,
    seed: u64,
    label: &str,
    env: RunEnv<'_>,
) -> Result<(Autoencoder, TrainReport, CacheUse)> {
    let settings = &exp.raw.autoencoder;
    let key = Autoencoder::cache_key(train, k, settings, seed);
    let kind = autoencoder::CACHE_KIND;
    let mut status = CacheStatus::Disabled;
    if let Some(cache) = env.cache {
        let file = cache.path(kind, &key);
        let found = match cache.load(kind, &key) {
            Lookup::Hit(bytes) => Some(Autoencoder::from_bytes(&bytes)),
            Lookup::Damaged(why) => Some(Err(why)),
            Lookup::Miss => None,
        };
        status = match found {
            Some(Ok((ae, report))) => {
                env.progress.log(&format!("loaded {label} from {}", file.display()));
                let used = CacheUse {
                    status: CacheStatus::Loaded,
                    file: Some(file),
                };
                return Ok((ae, report, used));
            }
            Some(Err(why)) => {
                env.progress
                    .log(&format!("{}: damaged ({why}); retraining {label}", file.display()));
                CacheStatus::Retrained
            }
            None => CacheStatus::Trained,
        };
    }
    let bar = env.progress.bar(0, label.to_string(), "steps");
    let started = Instant::now();
    let observe = |e: TrainEvent| match e {
        TrainEvent::Step {
            epoch,
            step,
            steps,
            loss,
        } => {
            if epoch == 1 && step == 1 {
                bar.set_length((steps * settings.epochs) as u64);
            }
            bar.inc(1);
            if step % 16 == 0 {
                bar.set_message(format!("epoch {epoch} loss {loss:.4}"));
            }
        }
        TrainEvent::Epoch {
            epoch,
            epochs,
            train_loss,
            validation_mse,
            samples_per_second,
        } => {
            let msg = format!(
                "epoch {epoch}/{epochs} loss {train_loss:.4} val mse {validation_mse:.4} {samples_per_second:.0} samples/s t={:.1}s",
                started.elapsed().as_secs_f64()
            );
            env.progress.detail(&format!("{label}: {msg}"));
            bar.set_message(msg);
        }
    };
    let (ae, report) = Autoencoder::train(train, k, settings, seed, &observe)?;
    bar.finish_and_clear();
    env.progress.log(&format!(
        "trained {label}: {} epochs, best validation mse {:.5} at epoch {}, {:.1} s ({:.0} samples/s)",
        report.epochs_run, report.best_validation_mse, report.best_epoch, report.seconds, report.samples_per_second
    ));
    let mut file = None;
    if let Some(cache) = env.cache {
        file = Some(cache.store(kind, &key, &ae.to_bytes(&report))?);
    }
    Ok((ae, report, CacheUse { status, file }))
}

/// The compressors (sensor set, sensor, method, comp dim) that `points` and
/// the `greedy` searches need, in order, with repeats.
fn fit_needs(points: &[Point], greedy: &[GreedySearch]) -> Vec<FitKey> {
    let mut out = Vec::new();
    for p in points.iter().filter(|p| p.method.is_fitted()) {
        for (s, &k) in p.comp_dims.iter().enumerate().filter(|(_, &k)| k > 0) {
            out.push((p.obs_dims.clone(), s, p.method, k));
        }
    }
    for g in greedy.iter().filter(|g| g.method.is_fitted()) {
        let most = g.budgets.iter().copied().max().unwrap_or(0);
        for (s, &o) in g.obs_dims.iter().enumerate() {
            for k in 1..=most.min(o) {
                out.push((g.obs_dims.clone(), s, g.method, k));
            }
        }
    }
    out
}

/// Records the uncompressed training loop (all sensors) for every sensor
/// set the compressing points need and fits their compressors.
fn fit_compressors(
    exp: &Experiment,
    system: &System,
    points: &[Point],
    greedy: &[GreedySearch],
    env: RunEnv<'_>,
) -> Result<(Fitted, Vec<FitReport>, f64)> {
    let mut needed: BTreeMap<Vec<usize>, Vec<(usize, Method, usize)>> = BTreeMap::new();
    for (obs_dims, s, method, k) in fit_needs(points, greedy) {
        let list = needed.entry(obs_dims).or_default();
        if !list.contains(&(s, method, k)) {
            list.push((s, method, k));
        }
    }
    let sets: FitPlan = needed.into_iter().collect();
    /// A fit: (sensor set index, sensor, method, comp dim).
    type Job = (usize, usize, Method, usize);
    // Every sensor set's recording, in parallel.
    let recorded = sets
        .par_iter()
        .map(|(obs_dims, _)| {
            let started = Instant::now();
            let recs = system.record_training(exp, obs_dims)?;
            let recording = started.elapsed().as_secs_f64();
            env.progress.log(&format!(
                "recorded training set obs={} in {recording:.2} s",
                sweep::join(obs_dims)
            ));
            Ok((recs, recording))
        })
        .collect::<Result<Vec<_>>>()?;
    let fit_one = |&(i, s, method, k): &Job| -> Result<(FitKey, Arc<dyn Compressor>, FitReport)> {
        let obs_dims = &sets[i].0;
        let recs = &recorded[i].0;
        let t = Instant::now();
        let mut training = None;
        let mut cache_use = None;
        let c: Arc<dyn Compressor> = match method {
            Method::Pca => Arc::new(Pca::fit(&recs[s], k)?),
            Method::Uc | Method::Task => unreachable!("{} is not fitted to recordings", method.name()),
            Method::Ae => {
                let mut owners = vec![s as u64, k as u64];
                owners.extend(obs_dims.iter().map(|&o| o as u64));
                let seed = streams::derive_seed(exp.seed(), Purpose::ModelInit, &owners);
                let label = format!("ae sensor={s} obs={} comp={k}", sweep::join(obs_dims));
                let (mut ae, report, used) = fit_autoencoder(exp, &recs[s], k, seed, &label, env)?;
                if exp.raw.filter.model == FilterModel::DistortionAware {
                    ae.measure_residuals(&recs[s]);
                }
                training = Some(report);
                cache_use = Some(used);
                Arc::new(ae)
            }
        };
        let report = FitReport {
            obs_dims: obs_dims.clone(),
            sensor: s,
            method,
            comp_dim: k,
            seconds: t.elapsed().as_secs_f64(),
            training,
            cache: cache_use,
        };
        Ok(((obs_dims.clone(), s, method, k), c, report))
    };
    let jobs: Vec<Job> = sets
        .iter()
        .enumerate()
        .flat_map(|(i, (_, fits))| fits.iter().map(move |&(s, m, k)| (i, s, m, k)))
        .collect();
    // Cheap fits run in parallel; trainings run one after another, each on
    // every core (two trainings side by side run ~35% slower in total).
    let (trained, cheap): (Vec<usize>, Vec<usize>) = (0..jobs.len()).partition(|&n| jobs[n].2 == Method::Ae);
    let mut fitted = cheap
        .par_iter()
        .map(|&n| Ok((n, fit_one(&jobs[n])?)))
        .collect::<Result<Vec<_>>>()?;
    for n in trained {
        fitted.push((n, fit_one(&jobs[n])?));
    }
    // Reports in plan order, whatever order the fits ran in.
    fitted.sort_by_key(|(n, _)| *n);
    let recording_seconds = recorded.iter().map(|r| r.1).sum();
    let mut map = HashMap::new();
    let mut reports = Vec::new();
    for (_, (key, c, report)) in fitted {
        map.insert(key, c);
        reports.push(report);
    }
    Ok((map, reports, recording_seconds))
}

/// Where a point's test streams come from: the run seed (common random
/// numbers, the default) or the point's own seed (`common_noise = false`).
struct Seeds<'a> {
    exp: &'a Experiment,
    plan: &'a Plan,
}

impl Seeds<'_> {
    fn of(&self, point: &Point, greedy: bool) -> u64 {
        if self.exp.simulation().common_noise {
            self.exp.seed()
        } else {
            self.plan.point_seed(self.exp.seed(), point, greedy)
        }
    }
}

/// Evaluates one point on the test rounds. A sensor allocated 0 dims sends
/// nothing: it is left out of the filter's measurement model, and its
/// recon MSE is empty.
fn evaluate(exp: &Experiment, system: &System, fitted: &Fitted, point: &Point, seed: u64) -> Result<PointResult> {
    let started = Instant::now();
    let identities: Vec<Identity> = point.obs_dims.iter().map(|&o| Identity::new(o)).collect();
    let sends = |s: usize| point.comp_dims[s] > 0;
    let designed = match point.method {
        Method::Task => system.task_encoders(exp, point)?,
        _ => Vec::new(),
    };
    let compressors: Vec<&dyn Compressor> = (0..point.obs_dims.len())
        .map(|s| match point.method {
            Method::Task if sends(s) => {
                designed[s].as_ref().expect("a sending sensor has an encoder") as &dyn Compressor
            }
            m if m.is_fitted() && sends(s) => fitted[&(point.obs_dims.clone(), s, m, point.comp_dims[s])].as_ref(),
            _ => &identities[s] as &dyn Compressor,
        })
        .collect();
    let links: Vec<Link<'_>> = system
        .links(&point.obs_dims, &compressors)
        .into_iter()
        .filter(|l| sends(l.sensor_index))
        .collect();
    let active: Vec<usize> = links.iter().map(|l| l.sensor_index).collect();
    let active_obs: Vec<usize> = active.iter().map(|&s| point.obs_dims[s]).collect();
    let (mut metrics, outlook) = if point.mode == Mode::Predicted {
        let (m, o) = system.predict(exp, &links)?;
        (m, Some(o))
    } else {
        let out = system.simulate_seeded(exp, links, DataSet::Test, point.mode, false, seed)?;
        let m = PointMetrics::from_rounds(
            &out.rounds,
            exp.simulation().steps,
            &active_obs,
            point.mode == Mode::Online,
        );
        (m, None)
    };
    let mut recon = vec![None; point.obs_dims.len()];
    for (i, &s) in active.iter().enumerate() {
        recon[s] = metrics.recon_mse[i];
    }
    metrics.recon_mse = recon;
    Ok(PointResult {
        point: point.clone(),
        metrics,
        seconds: started.elapsed().as_secs_f64(),
        best: Vec::new(),
        greedy: false,
        outlook,
    })
}

/// The mean of metric `name` (one of [`JUDGED_BY`]) of a result, if defined.
fn judged(r: &PointResult, name: &str) -> Option<f64> {
    match name {
        "lqr_cost" => r.metrics.lqr_cost,
        _ => r.metrics.state_mse,
    }
    .map(|e| e.mean)
}

/// The metric a greedy search minimises: `lqr_cost` online, `state_mse`
/// offline (an offline loop has no cost of its own).
fn objective(mode: Mode) -> &'static str {
    match mode {
        Mode::Online | Mode::Predicted => "lqr_cost",
        Mode::Offline => "state_mse",
    }
}

/// Index of the smallest finite `value` (the first on ties).
fn argmin<T>(items: &[T], value: impl Fn(&T) -> Option<f64>) -> Option<usize> {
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
fn greedy(
    exp: &Experiment,
    system: &System,
    fitted: &Fitted,
    search: &GreedySearch,
    seeds: &Seeds<'_>,
) -> Result<Option<Vec<PointResult>>> {
    let obs = &search.obs_dims;
    let mut current = vec![0; obs.len()];
    let most = search.budgets.iter().copied().max().unwrap_or(0);
    let mut rows = Vec::new();
    for r in 1..=most {
        if interrupt::requested() {
            return Ok(None);
        }
        let candidates: Vec<Point> = (0..obs.len())
            .filter(|&s| current[s] < obs[s])
            .map(|s| {
                let mut comp_dims = current.clone();
                comp_dims[s] += 1;
                Point {
                    method: search.method,
                    mode: search.mode,
                    obs_dims: obs.clone(),
                    comp_dims,
                }
            })
            .collect();
        let mut evaluated = candidates
            .par_iter()
            .map(|p| {
                let mut r = evaluate(exp, system, fitted, p, seeds.of(p, true))?;
                r.greedy = true;
                Ok(r)
            })
            .collect::<Result<Vec<_>>>()?;
        if evaluated.is_empty() {
            break;
        }
        // Every candidate undefined (all rounds diverged): keep the first.
        let name = objective(search.mode);
        let w = argmin(&evaluated, |r| judged(r, name)).unwrap_or(0);
        current = evaluated[w].point.comp_dims.clone();
        if search.budgets.contains(&r) {
            evaluated[w].best.push(name);
            rows.extend(evaluated);
        }
    }
    Ok(Some(rows))
}

/// How a run is split over machines and whether it resumes.
#[derive(Clone, Copy, Debug, Default)]
pub struct RunOptions {
    /// Run only this shard of the sweep (`--shard`).
    pub shard: Option<Shard>,
    /// Recompute every point, replacing the results file (`--fresh`).
    pub fresh: bool,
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
        for name in JUDGED_BY {
            let rows: Vec<&PointResult> = members.iter().map(|&(u, i)| &rows_of[u][i]).collect();
            if let Some(w) = argmin(&rows, |r| judged(r, name)) {
                let (u, i) = members[w];
                rows_of[u][i].best.push(name);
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

/// The final bytes of a results file: header and every row.
pub fn final_csv(ctx: &RowContext, plan: &Plan, results: &[PointResult]) -> Result<Vec<u8>> {
    let records: Vec<Vec<String>> = results
        .iter()
        .map(|r| results::csv_record(ctx, r, &plan.row_id(&r.point, r.greedy)))
        .collect();
    results::csv_bytes(&records)
}

/// Runs `exp` (or one shard of it) and writes `OUT/<name>.csv` and
/// `OUT/<name>.json` (`OUT/<name>.shard-I-of-N.*` for a shard). Points
/// already in the results file are kept and not recomputed, unless
/// `opts.fresh`; each point is appended to the file as it finishes.
pub fn run(exp: &Experiment, out_dir: &Path, env: RunEnv<'_>, opts: RunOptions) -> Result<RunReport> {
    let started = Instant::now();
    results::prepare_dir(out_dir)?;
    let plan = Plan::new(exp);
    let n = plan.units.len();
    let shard_of = opts.shard.map(|s| plan.assign(exp, s.count));
    let mine: Vec<bool> = (0..n)
        .map(|u| match (&shard_of, opts.shard) {
            (Some(of), Some(s)) => of[u] + 1 == s.index,
            _ => true,
        })
        .collect();
    let ctx = RowContext::of(exp);
    let stem = opts
        .shard
        .map_or_else(|| exp.name().to_string(), |s| s.stem(exp.name()));
    let csv_path = out_dir.join(format!("{stem}.csv"));
    let manifest_path = out_dir.join(format!("{stem}.json"));
    let existing = if opts.fresh {
        journal::Existing {
            complete: vec![false; n],
            ..Default::default()
        }
    } else {
        journal::read(&csv_path, &plan, &mine, &ctx)?
    };
    for w in &existing.warnings {
        env.progress.warn(w);
    }
    let mut todo: Vec<usize> = (0..n).filter(|&u| mine[u] && !existing.complete[u]).collect();
    let mut reused = existing.rows.len();
    let system = System::build(exp)?;
    let mut rows_of: Vec<Vec<PointResult>> = vec![Vec::new(); n];
    let mut kept: Vec<(usize, Vec<String>)> = Vec::new();
    for (u, r, fields) in existing.rows {
        rows_of[u].push(r);
        kept.push((u, fields));
    }
    let report = |results: Vec<PointResult>, fits: Vec<FitReport>, recording_seconds: f64, reused: usize| RunReport {
        results,
        fits,
        recording_seconds,
        total_seconds: started.elapsed().as_secs_f64(),
        csv_path: csv_path.clone(),
        manifest_path: manifest_path.clone(),
        reused,
    };
    if todo.is_empty() {
        let results = assemble(&plan, rows_of.clone(), &mine, opts.shard.is_none());
        if final_csv(&ctx, &plan, &results)? == existing.bytes && manifest_path.exists() {
            env.progress.log(&format!(
                "{}: all {} rows already in {} (--fresh recomputes them)",
                exp.name(),
                results.len(),
                csv_path.display()
            ));
            return Ok(report(results, Vec::new(), 0.0, reused));
        }
    }
    // A predicted row read back has lost its outlook (manifest only):
    // predictions take milliseconds, so they are made again with the rest.
    let again: Vec<usize> = (0..n)
        .filter(|&u| mine[u] && existing.complete[u])
        .filter(|&u| matches!(&plan.units[u], Unit::Point { point, .. } if point.mode == Mode::Predicted))
        .collect();
    if !again.is_empty() {
        kept.retain(|(u, _)| !again.contains(u));
        for &u in &again {
            rows_of[u].clear();
        }
        reused = kept.len();
        todo.extend(&again);
        todo.sort_unstable();
    }
    if reused > 0 {
        env.progress.log(&format!(
            "{}: resuming: {reused} rows kept from {}, {} units to compute",
            exp.name(),
            csv_path.display(),
            todo.len()
        ));
    }
    let points: Vec<Point> = todo
        .iter()
        .filter_map(|&u| match &plan.units[u] {
            Unit::Point { point, .. } => Some(point.clone()),
            Unit::Greedy { .. } => None,
        })
        .collect();
    let searches: Vec<GreedySearch> = todo
        .iter()
        .filter_map(|&u| match &plan.units[u] {
            Unit::Greedy { search } => Some(search.clone()),
            Unit::Point { .. } => None,
        })
        .collect();
    let (fitted, fits, recording_seconds) =
        fit_compressors(exp, &system, &points, &searches, env).map_err(|e| match e {
            Error::Interrupted(_) => Error::Interrupted(format!(
                "stopped while fitting the compressors of {} ({reused} rows in {}); the models trained so far are \
                 in the cache: rerun the same command to continue",
                exp.name(),
                csv_path.display()
            )),
            e => e,
        })?;
    let kept: Vec<Vec<String>> = kept.into_iter().map(|(_, fields)| fields).collect();
    let journal = Journal::start(&csv_path, &kept)?;
    let record = |r: &PointResult| results::csv_record(&ctx, r, &plan.row_id(&r.point, r.greedy));
    let seeds = Seeds { exp, plan: &plan };
    let done = std::sync::atomic::AtomicUsize::new(0);
    let bar = env
        .progress
        .bar(points.len() as u64, format!("{} sweep", exp.name()), "points");
    let point_units: Vec<usize> = todo
        .iter()
        .copied()
        .filter(|&u| matches!(plan.units[u], Unit::Point { .. }))
        .collect();
    let computed = point_units
        .par_iter()
        .map(|&u| {
            let Unit::Point { point: p, .. } = &plan.units[u] else {
                unreachable!("point units only")
            };
            if interrupt::requested() {
                return Ok(None);
            }
            let r = evaluate(exp, &system, &fitted, p, seeds.of(p, false))?;
            journal.append(&[record(&r)])?;
            let k = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            env.progress
                .detail(&format!("[{k}/{}] {} ({:.2} s)", points.len(), p.label(), r.seconds));
            bar.inc(1);
            Ok(Some((u, r)))
        })
        .collect::<Result<Vec<_>>>()?;
    bar.finish_and_clear();
    for (u, r) in computed.into_iter().flatten() {
        rows_of[u].push(r);
    }
    for &u in &todo {
        let Unit::Greedy { search } = &plan.units[u] else {
            continue;
        };
        env.progress.log(&format!("{}: {}", exp.name(), plan.units[u].label()));
        let Some(rows) = greedy(exp, &system, &fitted, search, &seeds)? else {
            break;
        };
        journal.append(&rows.iter().map(record).collect::<Vec<_>>())?;
        rows_of[u] = rows;
    }
    if interrupt::requested() {
        let have: usize = rows_of.iter().map(Vec::len).sum();
        return Err(Error::Interrupted(format!(
            "{have} rows of {} are in {}; rerun the same command to compute the rest",
            exp.name(),
            csv_path.display()
        )));
    }
    let results = assemble(&plan, rows_of, &mine, opts.shard.is_none());
    let csv = final_csv(&ctx, &plan, &results)?;
    let total_seconds = started.elapsed().as_secs_f64();
    let shard = opts.shard.map(|s| {
        let units: Vec<usize> = (0..n).filter(|&u| mine[u]).collect();
        serde_json::json!({ "index": s.index, "count": s.count, "units": units })
    });
    let runs = Runs {
        fits: &fits,
        recording_seconds,
        total_seconds,
        reused,
    };
    let manifest = manifest(exp, &system, &plan, shard, &results, &runs);
    let json = serde_json::to_vec_pretty(&manifest).map_err(|e| Error::Numerical(format!("manifest encoding: {e}")))?;
    results::write_atomic(&csv_path, &csv)?;
    results::write_atomic(&manifest_path, &json)?;
    Ok(report(results, fits, recording_seconds, reused))
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

fn rows_of<const R: usize, const C: usize>(m: &nalgebra::SMatrix<f64, R, C>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

/// What this invocation did, for the manifest.
struct Runs<'a> {
    fits: &'a [FitReport],
    recording_seconds: f64,
    total_seconds: f64,
    reused: usize,
}

/// The `points` entries of a manifest: one per row, in row order.
pub fn manifest_points(results: &[PointResult], plan: &Plan) -> Vec<serde_json::Value> {
    results
        .iter()
        .enumerate()
        .map(|(i, r)| {
            serde_json::json!({
                "row": i,
                "point_id": plan.row_id(&r.point, r.greedy),
                "method": r.point.method,
                "mode": r.point.mode,
                "greedy": r.greedy,
                "obs_dims": r.point.obs_dims,
                "comp_dims": r.point.comp_dims,
                "seconds": r.seconds,
                "recon_mse": r.metrics.recon_mse,
                "state_mse": r.metrics.state_mse,
                "lqr_cost": r.metrics.lqr_cost,
                "diverged_rounds": r.metrics.diverged_rounds,
                "best": r.best,
                "outlook": r.outlook,
            })
        })
        .collect()
}

/// The manifest: everything needed to reproduce or audit any row.
fn manifest(
    exp: &Experiment,
    system: &System,
    plan: &Plan,
    shard: Option<serde_json::Value>,
    results: &[PointResult],
    runs: &Runs<'_>,
) -> serde_json::Value {
    serde_json::json!({
        "format": "isac-manifest",
        "format_version": MANIFEST_VERSION,
        "isac_version": env!("CARGO_PKG_VERSION"),
        "git_commit": env!("ISAC_GIT_COMMIT"),
        "config_file": exp.source,
        "overrides": exp.overrides,
        "config": exp.raw,
        "seed": exp.seed(),
        "plant": { "A": rows_of(&system.plant.a), "B": rows_of(&system.plant.b) },
        "controller": { "K": rows_of(&system.lqr.k), "P": rows_of(&system.lqr.p) },
        "sensors": system.sensors.iter().enumerate().map(|(i, s)| serde_json::json!({
            "index": i, "noise": s.noise, "C": rows(&s.c),
        })).collect::<Vec<_>>(),
        "columns": results::COLUMNS,
        "plan": plan,
        "shard": shard,
        "points": manifest_points(results, plan),
        "reused_rows": runs.reused,
        "fits": runs.fits,
        "recording_seconds": runs.recording_seconds,
        "total_seconds": runs.total_seconds,
    })
}
