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
use crate::compress::{Autoencoder, Batch, Compressor, Identity, Method, Pca};
use crate::config::Experiment;
use crate::error::{Error, Result};
use crate::metrics::PointMetrics;
use crate::progress::Progress;
use crate::results::{self, PointResult, MANIFEST_VERSION};
use crate::streams::{self, Purpose};
use crate::sweep::{self, GreedySearch, Point};
use crate::system::kalman::GainSchedule;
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

    /// Runs the closed loop on `links` for `rounds` rounds of `exp`'s horizon.
    pub fn simulate(
        &self,
        exp: &Experiment,
        links: Vec<Link<'_>>,
        data: DataSet,
        mode: Mode,
        record: bool,
    ) -> Result<closed_loop::LoopOutput> {
        let sim = exp.simulation();
        let model = LoopSpec::measurement_model(&links, |s| self.sensors[s].noise);
        let gains = GainSchedule::new(&self.plant, &model, exp.plant().initial_covariance, sim.steps)?;
        let spec = LoopSpec {
            plant: &self.plant,
            lqr: &self.lqr,
            gains: &gains,
            links,
            x0: exp.x0(),
            x_desired: exp.x_desired(),
            rounds: match data {
                DataSet::Train => sim.train_rounds,
                DataSet::Test => sim.test_rounds,
            },
            steps: sim.steps,
            seed: exp.seed(),
            data,
            mode,
            divergence_bound: sim.divergence_bound,
            record,
        };
        Ok(closed_loop::run(&spec))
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
    for p in points.iter().filter(|p| p.method != Method::Uc) {
        for (s, &k) in p.comp_dims.iter().enumerate().filter(|(_, &k)| k > 0) {
            out.push((p.obs_dims.clone(), s, p.method, k));
        }
    }
    for g in greedy {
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
            Method::Uc => Arc::new(Identity::new(obs_dims[s])),
            Method::Ae => {
                let mut owners = vec![s as u64, k as u64];
                owners.extend(obs_dims.iter().map(|&o| o as u64));
                let seed = streams::derive_seed(exp.seed(), Purpose::ModelInit, &owners);
                let label = format!("ae sensor={s} obs={} comp={k}", sweep::join(obs_dims));
                let (ae, report, used) = fit_autoencoder(exp, &recs[s], k, seed, &label, env)?;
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

/// Evaluates one point on the test rounds. A sensor allocated 0 dims sends
/// nothing: it is left out of the filter's measurement model, and its
/// recon MSE is empty.
fn evaluate(exp: &Experiment, system: &System, fitted: &Fitted, point: &Point) -> Result<PointResult> {
    let started = Instant::now();
    let identities: Vec<Identity> = point.obs_dims.iter().map(|&o| Identity::new(o)).collect();
    let sends = |s: usize| point.comp_dims[s] > 0;
    let compressors: Vec<&dyn Compressor> = (0..point.obs_dims.len())
        .map(|s| match point.method {
            m if m != Method::Uc && sends(s) => fitted[&(point.obs_dims.clone(), s, m, point.comp_dims[s])].as_ref(),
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
    let out = system.simulate(exp, links, DataSet::Test, point.mode, false)?;
    let mut metrics = PointMetrics::from_rounds(
        &out.rounds,
        exp.simulation().steps,
        &active_obs,
        point.mode == Mode::Online,
    );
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
    })
}

/// The metrics a split can be judged by, as named in the `best` column.
const JUDGED_BY: [&str; 2] = ["lqr_cost", "state_mse"];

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
        Mode::Online => "lqr_cost",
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

/// Marks, in every budget group, the split with the lowest `lqr_cost` and
/// the one with the lowest `state_mse`.
fn mark_best(results: &mut [PointResult], groups: &[Vec<Point>]) {
    for group in groups {
        let idx: Vec<usize> = (0..results.len())
            .filter(|&i| group.contains(&results[i].point))
            .collect();
        for name in JUDGED_BY {
            let members: Vec<&PointResult> = idx.iter().map(|&i| &results[i]).collect();
            if let Some(w) = argmin(&members, |r| judged(r, name)) {
                let best = &mut results[idx[w]].best;
                if !best.contains(&name) {
                    best.push(name);
                }
            }
        }
    }
}

/// The greedy marginal-gain allocator: from nothing sent, add one dimension
/// at a time to the sensor whose extra dimension lowers the objective most
/// (`lqr_cost` online, `state_mse` offline). Returns every candidate
/// evaluated at a listed budget; the chosen one is marked best.
fn greedy(exp: &Experiment, system: &System, fitted: &Fitted, search: &GreedySearch) -> Result<Vec<PointResult>> {
    let obs = &search.obs_dims;
    let mut current = vec![0; obs.len()];
    let most = search.budgets.iter().copied().max().unwrap_or(0);
    let mut rows = Vec::new();
    for r in 1..=most {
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
            .map(|p| evaluate(exp, system, fitted, p))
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
    Ok(rows)
}

/// Runs `exp` and writes `OUT/<name>.csv` and `OUT/<name>.json`.
pub fn run(exp: &Experiment, out_dir: &Path, env: RunEnv<'_>) -> Result<RunReport> {
    let started = Instant::now();
    results::prepare_dir(out_dir)?;
    let system = System::build(exp)?;
    let points = sweep::points(exp);
    let searches = sweep::greedy_searches(exp);
    let (fitted, fits, recording_seconds) = fit_compressors(exp, &system, &points, &searches, env)?;
    let done = std::sync::atomic::AtomicUsize::new(0);
    let bar = env
        .progress
        .bar(points.len() as u64, format!("{} sweep", exp.name()), "points");
    let mut results: Vec<PointResult> = points
        .par_iter()
        .map(|p| {
            let r = evaluate(exp, &system, &fitted, p)?;
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            env.progress
                .detail(&format!("[{n}/{}] {} ({:.2} s)", points.len(), p.label(), r.seconds));
            bar.inc(1);
            Ok(r)
        })
        .collect::<Result<Vec<_>>>()?;
    bar.finish_and_clear();
    mark_best(&mut results, &sweep::budget_groups(exp));
    for search in &searches {
        env.progress.log(&format!(
            "greedy allocation: {} {} obs={}",
            search.method.name(),
            search.mode.name(),
            sweep::join(&search.obs_dims)
        ));
        results.extend(greedy(exp, &system, &fitted, search)?);
    }
    let sim = exp.simulation();
    let records: Vec<Vec<String>> = results
        .iter()
        .map(|r| results::csv_record(exp.name(), exp.seed(), sim.test_rounds, sim.steps, r))
        .collect();
    let csv_path = out_dir.join(format!("{}.csv", exp.name()));
    let manifest_path = out_dir.join(format!("{}.json", exp.name()));
    let total_seconds = started.elapsed().as_secs_f64();
    let manifest = manifest(exp, &system, &results, &fits, recording_seconds, total_seconds);
    let json = serde_json::to_vec_pretty(&manifest).map_err(|e| Error::Numerical(format!("manifest encoding: {e}")))?;
    results::write_atomic(&csv_path, &results::csv_bytes(&records)?)?;
    results::write_atomic(&manifest_path, &json)?;
    Ok(RunReport {
        results,
        fits,
        recording_seconds,
        total_seconds,
        csv_path,
        manifest_path,
    })
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

fn rows_of<const R: usize, const C: usize>(m: &nalgebra::SMatrix<f64, R, C>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

/// The manifest: everything needed to reproduce or audit any row.
fn manifest(
    exp: &Experiment,
    system: &System,
    results: &[PointResult],
    fits: &[FitReport],
    recording_seconds: f64,
    total_seconds: f64,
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
        "points": results.iter().enumerate().map(|(i, r)| serde_json::json!({
            "row": i,
            "method": r.point.method,
            "mode": r.point.mode,
            "obs_dims": r.point.obs_dims,
            "comp_dims": r.point.comp_dims,
            "seconds": r.seconds,
            "recon_mse": r.metrics.recon_mse,
            "state_mse": r.metrics.state_mse,
            "lqr_cost": r.metrics.lqr_cost,
            "diverged_rounds": r.metrics.diverged_rounds,
            "best": r.best,
        })).collect::<Vec<_>>(),
        "fits": fits,
        "recording_seconds": recording_seconds,
        "total_seconds": total_seconds,
    })
}
