//! Fitting the compressors a sweep needs: one training recording per sensor
//! set (the uncompressed closed loop on the training streams), then every
//! PCA fitted and every autoencoder trained on it or loaded from the model
//! cache. The fits a unit needs are enumerated once, by
//! [`crate::experiment::plan::Unit::fits`], for the cost model and for this.

use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use nalgebra::DMatrix;

use crate::base::error::{Error, Result};
use crate::base::point::{join, Method};
use crate::base::progress::Progress;
use crate::base::side_by_side;
use crate::compress::autoencoder::{self, Snapshot, TaskData, TrainEvent, TrainFor, TrainReport};
use crate::compress::cache::{self, Lookup, ModelCache};
use crate::compress::quantised_training::{LinkModel, QuantizerTraining};
use crate::compress::quantizer::QuantizerKind;
use crate::compress::Targets;
use crate::compress::{Autoencoder, Batch, Compressor, Linearised, Moments, Pca};
use crate::config::Experiment;
use crate::model::kalman::FilterModel;
use crate::random::streams::{self, Purpose};
use crate::system::System;

/// One compressor to fit: the sensor set it is recorded in (obs dims of
/// every sensor), the sensor, the method and the comp dim.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct FitKey {
    /// Observation dims of the recorded sensor set.
    pub obs_dims: Vec<usize>,
    /// Sensor index.
    pub sensor: usize,
    /// Method (PCA or AE: the fitted ones).
    pub method: Method,
    /// Compression dim.
    pub comp_dim: usize,
    /// Bits per component of the link an autoencoder is trained for
    /// (`[autoencoder] quantizer_training`; `None`: trained without the link).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bits: Option<u32>,
}

impl FitKey {
    /// The key of sensor `sensor`'s `method` compressor at `comp_dim` in the
    /// sensor set `obs_dims`, for a point whose links send `bits` per sensor
    /// (empty when unquantised): an autoencoder trained with the link's
    /// quantiser (`training`) is one model per bits value, every other fit one
    /// for all bits.
    pub fn new(
        obs_dims: &[usize],
        sensor: usize,
        method: Method,
        comp_dim: usize,
        bits: &[u32],
        training: QuantizerTraining,
    ) -> FitKey {
        FitKey {
            obs_dims: obs_dims.to_vec(),
            sensor,
            method,
            comp_dim,
            bits: bits
                .get(sensor)
                .copied()
                .filter(|_| training.trains() && method == Method::Ae),
        }
    }
}

/// The fitted compressors of a run.
pub type Fitted = HashMap<FitKey, Arc<dyn Compressor>>;

/// Per sensor set (its obs dims), the moments of every sensor's training
/// observations: what the quantisers of its links are fitted on.
pub type ObservationMoments = HashMap<Vec<usize>, Vec<Moments>>;

/// What fitting one compressor cost.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FitReport {
    /// What was fitted.
    #[serde(flatten)]
    pub key: FitKey,
    /// Wall time of the fit, seconds.
    pub seconds: f64,
    /// For trained models: epochs run, best validation loss, throughput
    /// (of the training that made the model, also when it was loaded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub training: Option<TrainReport>,
    /// For trained models: where the model came from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cache: Option<CacheUse>,
}

/// Where a trained model came from (manifest `fits[].cache.status`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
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
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CacheUse {
    /// Trained, loaded, retrained or (no cache) disabled.
    pub status: CacheStatus,
    /// The cache file read or written.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<PathBuf>,
}

impl CacheUse {
    /// True when the model was loaded rather than trained in this run.
    pub fn loaded(&self) -> bool {
        self.status == CacheStatus::Loaded
    }
}

/// Where a run reports progress and keeps its trained models.
#[derive(Clone, Copy)]
pub struct RunEnv<'a> {
    /// Progress bars and log lines.
    pub progress: &'a Progress,
    /// The model cache (`None`: train every model, store nothing).
    pub cache: Option<&'a ModelCache>,
    /// Without a cache, the models trained so far in this invocation, so
    /// that its budget schedules and training snapshots use the sweep's
    /// models instead of training them again (`None`: keep none).
    pub trained: Option<&'a Trained>,
    /// The point results computed so far in this invocation, which later
    /// configs of the same fingerprint take instead of computing them again
    /// (`None`: share none).
    pub rows: Option<&'a crate::experiment::shared_rows::SharedRows>,
}

/// The autoencoders trained in one invocation without a model cache
/// (`--no-cache`), held in memory as the cache would hold them (model and
/// training report, [`Autoencoder::to_bytes`]) under their cache keys.
#[derive(Default)]
pub struct Trained(std::sync::Mutex<HashMap<cache::Key, Vec<u8>>>);

impl Trained {
    fn get(&self, key: &cache::Key) -> Option<(Autoencoder, TrainReport)> {
        let held = self.0.lock().expect("trained models lock");
        held.get(key)
            .map(|bytes| Autoencoder::from_bytes(bytes).expect("a model held in memory reads back"))
    }

    fn keep(&self, key: cache::Key, ae: &Autoencoder, report: &TrainReport) {
        let bytes = ae.to_bytes(report);
        self.0.lock().expect("trained models lock").insert(key, bytes);
    }
}

/// The compressors fitted for a run, what each cost, and the time spent
/// recording the training sets.
#[derive(Default)]
pub struct Fits {
    /// Every fitted compressor by its key.
    pub fitted: Fitted,
    /// The snapshots of every autoencoder trained with `[autoencoder]
    /// snapshots`, by its key (empty otherwise).
    pub snapshots: HashMap<FitKey, Vec<Snapshot>>,
    /// The training moments of the sensor sets of quantised units.
    pub moments: ObservationMoments,
    /// One report per fit, in the order of the sensor sets, then of need.
    pub reports: Vec<FitReport>,
    /// Seconds spent recording the training sets (summed over sensor sets).
    pub recording_seconds: f64,
}

/// The cache kind of an autoencoder's reconstruction-error covariance on
/// its training set (keyed by the model's key).
const RESIDUAL_KIND: &str = "ae-residual";

/// The cache kind of an autoencoder's best linear model on its training
/// set ([`Linearised`], keyed by the model's key).
const LINEARISED_KIND: &str = "ae-linearised";

/// Sets a measurement of `ae` on its training set, stored in the cache as
/// `kind` under the model's key: for a model loaded from the cache
/// (`loaded`), `restore` sets it from the stored bytes when they are there
/// and well-formed (it returns false otherwise); else `measure` measures it
/// (a forward pass over every training row) and returns the bytes to store
/// (a store that fails is a warning: the run goes on). The stored numbers
/// are the measured ones, bit for bit; a model trained in this run is
/// always measured, so a measurement is never paired with a retrained model.
fn measured(
    ae: &mut Autoencoder,
    kind: &str,
    (cache, loaded): (Option<(&ModelCache, &cache::Key)>, bool),
    env: RunEnv<'_>,
    restore: impl FnOnce(&mut Autoencoder, &[u8]) -> bool,
    measure: impl FnOnce(&mut Autoencoder) -> Option<Vec<u8>>,
) {
    if let Some((c, key)) = cache.filter(|_| loaded) {
        if let Lookup::Hit(bytes) = c.load(kind, key) {
            if restore(ae, &bytes) {
                return;
            }
        }
    }
    if let (Some((c, key)), Some(bytes)) = (cache, measure(ae)) {
        if let Err(e) = c.store(kind, key, &bytes) {
            env.progress
                .warn(&format!("{e} (the {kind} measurement is made again next time)"));
        }
    }
}

/// Sets `ae`'s reconstruction-error covariance on its training set `train`
/// (for the distortion-aware filter), from the cache or measured ([`measured`]).
fn residuals(ae: &mut Autoencoder, train: &Batch, cache: (Option<(&ModelCache, &cache::Key)>, bool), env: RunEnv<'_>) {
    let o = train.ncols();
    let restore = |ae: &mut Autoencoder, bytes: &[u8]| {
        if bytes.len() != 8 * o * o {
            return false;
        }
        let values = bytes
            .chunks_exact(8)
            .map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")));
        ae.set_residual_covariance(DMatrix::from_iterator(o, o, values));
        true
    };
    let measure = |ae: &mut Autoencoder| {
        ae.measure_residuals(train);
        ae.residual_covariance()
            .map(|cov| cov.iter().flat_map(|v| v.to_le_bytes()).collect())
    };
    measured(ae, RESIDUAL_KIND, cache, env, restore, measure);
}

/// Sets `ae`'s best linear model on its training set `train` (for the
/// predicted search), from the cache or measured ([`measured`]).
fn linearised(ae: &mut Autoencoder, train: &Batch, cache: (Option<(&ModelCache, &cache::Key)>, bool), env: RunEnv<'_>) {
    let o = train.ncols();
    let restore = |ae: &mut Autoencoder, bytes: &[u8]| match Linearised::from_bytes(bytes, o) {
        Some(model) => {
            ae.set_linearised(model);
            true
        }
        None => false,
    };
    let measure = |ae: &mut Autoencoder| {
        ae.measure_linearised(train);
        ae.linearised().map(Linearised::to_bytes)
    };
    measured(ae, LINEARISED_KIND, cache, env, restore, measure);
}

/// Loads the autoencoder for (`train`, `k`, settings, `seed`) from the cache,
/// or trains it (and stores it) when it is missing or its file is damaged;
/// with the model's cache key.
fn fit_autoencoder(
    exp: &Experiment,
    train: &Batch,
    target: TrainFor<'_>,
    k: usize,
    seed: u64,
    label: &str,
    env: RunEnv<'_>,
) -> Result<(Autoencoder, TrainReport, CacheUse, cache::Key)> {
    let settings = &exp.raw.autoencoder;
    let key = Autoencoder::cache_key_for(train, k, settings, seed, target);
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
                return Ok((ae, report, used, key));
            }
            Some(Err(why)) => {
                env.progress
                    .log(&format!("{}: damaged ({why}); retraining {label}", file.display()));
                CacheStatus::Retrained
            }
            None => CacheStatus::Trained,
        };
    } else if let Some((ae, report)) = env.trained.and_then(|t| t.get(&key)) {
        env.progress
            .log(&format!("{label}: the model trained earlier in this run (no cache)"));
        let used = CacheUse {
            status: CacheStatus::Disabled,
            file: None,
        };
        return Ok((ae, report, used, key));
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
    let (ae, report) = Autoencoder::train_for(train, k, settings, seed, target, &observe)?;
    bar.finish_and_clear();
    env.progress.log(&format!(
        "trained {label}: {} epochs, best validation mse {:.5} at epoch {}, {:.1} s ({:.0} samples/s)",
        report.epochs_run, report.best_validation_mse, report.best_epoch, report.seconds, report.samples_per_second
    ));
    let mut file = None;
    if let Some(cache) = env.cache {
        file = Some(cache.store(kind, &key, &ae.to_bytes(&report))?);
    } else if let Some(trained) = env.trained {
        trained.keep(key, &ae, &report);
    }
    Ok((ae, report, CacheUse { status, file }, key))
}

/// One sensor set's training recording: per sensor, its observations and,
/// for a task-trained autoencoder, the filter's gains and errors on them.
struct Recording {
    observations: Vec<Batch>,
    targets: Option<Vec<Targets>>,
    seconds: f64,
}

/// The seed an autoencoder of `key` is trained with (its initialisation,
/// validation split and shuffles): derived from the experiment's seed, the
/// sensor, k, the sensor set and `[autoencoder] seed`.
pub fn model_seed(exp: &Experiment, key: &FitKey) -> u64 {
    let mut owners = vec![key.sensor as u64, key.comp_dim as u64];
    owners.extend(key.obs_dims.iter().map(|&o| o as u64));
    // A model seed of 0 adds no owner: the seed comes from the model's identity alone.
    if exp.raw.autoencoder.seed != 0 {
        owners.push(exp.raw.autoencoder.seed);
    }
    streams::derive_seed(exp.seed(), Purpose::ModelInit, &owners)
}

/// Fits one compressor on the recording `rec` of its sensor set; a
/// task-trained autoencoder's loss weighs errors by `weight`.
fn fit_one(
    exp: &Experiment,
    key: &FitKey,
    rec: &Recording,
    weight: &DMatrix<f64>,
    env: RunEnv<'_>,
) -> Result<(Arc<dyn Compressor>, FitReport, Vec<Snapshot>)> {
    let recs = &rec.observations;
    let (s, k) = (key.sensor, key.comp_dim);
    let t = Instant::now();
    let mut training = None;
    let mut cache = None;
    let mut snapshots = Vec::new();
    let c: Arc<dyn Compressor> = match key.method {
        Method::Pca => Arc::new(Pca::fit(&recs[s], k)?),
        Method::Uc | Method::Task | Method::Innovation | Method::InnovationPerSensor => {
            unreachable!("{} is not fitted to recordings", key.method.name())
        }
        Method::Ae => {
            let seed = model_seed(exp, key);
            let bits = key.bits.map_or_else(String::new, |b| format!(" bits={b}"));
            let label = format!("ae sensor={s} obs={} comp={k}{bits}", join(&key.obs_dims));
            let target = TrainFor {
                task: rec.targets.as_ref().map(|t| TaskData { targets: &t[s], weight }),
                link: key.bits.map(|bits| LinkModel {
                    bits,
                    range: exp.raw.link.range,
                    dithered: exp.raw.link.quantizer == QuantizerKind::Dithered,
                }),
                stop_after: None,
            };
            let (mut ae, report, used, key) = fit_autoencoder(exp, &recs[s], target, k, seed, &label, env)?;
            let cached = (env.cache.map(|c| (c, &key)), used.loaded());
            if exp.raw.filter.model == FilterModel::DistortionAware {
                residuals(&mut ae, &recs[s], cached, env);
            }
            if exp.predicts_autoencoders() {
                linearised(&mut ae, &recs[s], cached, env);
            }
            if exp.raw.link.quantised() {
                ae.measure_latents(&recs[s]);
            }
            training = Some(report);
            cache = Some(used);
            snapshots = ae.snapshots().to_vec();
            Arc::new(ae)
        }
    };
    let report = FitReport {
        key: key.clone(),
        seconds: t.elapsed().as_secs_f64(),
        training,
        cache,
    };
    Ok((c, report, snapshots))
}

/// The fits of `keys` by sensor set (in obs-dims order), each set's in
/// the order the keys first name them, without repeats: the order in which
/// [`fit_all`] makes and reports them.
pub fn by_sensor_set(keys: &[FitKey]) -> BTreeMap<&[usize], Vec<&FitKey>> {
    let mut sets: BTreeMap<&[usize], Vec<&FitKey>> = BTreeMap::new();
    for key in keys {
        let list = sets.entry(&key.obs_dims).or_default();
        if !list.contains(&key) {
            list.push(key);
        }
    }
    sets
}

/// Records the uncompressed training loop (all sensors) of every sensor set
/// among `keys` and `quantised` and fits each key's compressor (repeats
/// fitted once); for the sets of `quantised`, the moments of every
/// sensor's training observations too. Cheap fits run in parallel;
/// autoencoders train side by side, one per thread, longest first, each on a
/// rayon pool of its own ([`side_by_side`]: its bits do not depend on the
/// threads it gets); those the fused step trains share the threads as the
/// trainings running ask, the others in fixed shares.
pub fn fit_all(
    exp: &Experiment,
    system: &System,
    keys: &[FitKey],
    quantised: &[Vec<usize>],
    env: RunEnv<'_>,
) -> Result<Fits> {
    let mut sets = by_sensor_set(keys);
    for obs in quantised {
        sets.entry(obs).or_default();
    }
    let sets: Vec<(&[usize], Vec<&FitKey>)> = sets.into_iter().collect();
    // Every sensor set's recording, in parallel.
    // A task-trained autoencoder needs the filter's gains and errors too.
    let objective = exp.raw.autoencoder.loss.objective();
    let weight = objective.map_or_else(|| system.plant.eye(), |o| o.weight(&system.plant, &system.lqr));
    let recorded = sets
        .par_iter()
        .map(|(obs_dims, keys)| {
            let started = Instant::now();
            let targets = objective.is_some() && keys.iter().any(|k| k.method == Method::Ae);
            let (observations, targets) = system.record_training_with(exp, obs_dims, targets)?;
            let seconds = started.elapsed().as_secs_f64();
            env.progress.log(&format!(
                "recorded training set obs={} in {seconds:.2} s",
                join(obs_dims)
            ));
            Ok(Recording {
                observations,
                targets,
                seconds,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let jobs: Vec<(usize, &FitKey)> = sets
        .iter()
        .enumerate()
        .flat_map(|(i, (_, keys))| keys.iter().map(move |&k| (i, k)))
        .collect();
    let run = |&(i, key): &(usize, &FitKey)| fit_one(exp, key, &recorded[i], &weight, env);
    let (mut trained, cheap): (Vec<usize>, Vec<usize>) = (0..jobs.len()).partition(|&n| jobs[n].1.method == Method::Ae);
    let mut done = cheap
        .par_iter()
        .map(|&n| Ok((n, run(&jobs[n])?)))
        .collect::<Result<Vec<_>>>()?;
    // The longest trainings first, so that the last to finish are short.
    let work = |n: usize| {
        let key = jobs[n].1;
        autoencoder::forward_flops(key.obs_dims[key.sensor], key.comp_dim, &exp.raw.autoencoder.hidden)
    };
    trained.sort_by(|&a, &b| work(b).total_cmp(&work(a)));
    let threads = rayon::current_num_threads();
    let at_once = side_by_side::workers(threads, trained.len());
    if at_once > 1 {
        env.progress.log(&format!(
            "fitting {} autoencoders {at_once} at a time on {threads} threads",
            trained.len()
        ));
    }
    // The fused step's products take the threads the trainings beside them
    // leave; burn's graph takes its pool's, so those pools get fixed shares.
    let settings = &exp.raw.autoencoder;
    let fused = |n: &usize| {
        let task = objective.is_some();
        autoencoder::trains_fused(settings, task, jobs[*n].1.bits.is_some())
    };
    let sharing = if trained.iter().all(fused) {
        side_by_side::Sharing::Following
    } else {
        side_by_side::Sharing::Fixed
    };
    done.extend(side_by_side::run(&trained, threads, sharing, |&n| {
        Ok((n, run(&jobs[n])?))
    })?);
    // Reports in job order, whatever order the fits ran in.
    done.sort_by_key(|(n, _)| *n);
    let mut fits = Fits {
        fitted: HashMap::new(),
        snapshots: HashMap::new(),
        moments: HashMap::new(),
        reports: Vec::new(),
        recording_seconds: recorded.iter().map(|r| r.seconds).sum(),
    };
    for ((obs, _), rec) in sets.iter().zip(&recorded) {
        if quantised.iter().any(|q| q[..] == **obs) {
            fits.moments
                .insert(obs.to_vec(), rec.observations.par_iter().map(Moments::of).collect());
        }
    }
    for (_, (c, report, snapshots)) in done {
        if !snapshots.is_empty() {
            fits.snapshots.insert(report.key.clone(), snapshots);
        }
        fits.fitted.insert(report.key.clone(), c);
        fits.reports.push(report);
    }
    Ok(fits)
}

/// An interrupted fit's error, told how to resume (the models trained so
/// far are in the cache).
pub fn resumable(e: Error, exp: &Experiment, kept: usize, csv: &std::path::Path) -> Error {
    match e {
        Error::Interrupted(_) => Error::Interrupted(format!(
            "stopped while fitting the compressors of {} ({kept} rows in {}); the models trained so far are \
             in the cache: rerun the same command to continue",
            exp.name(),
            csv.display()
        )),
        e => e,
    }
}
