//! The closed loop of Fig. 2, all rounds of a point in lockstep.
//!
//! Per time step t = 1..T, for every round at once:
//! 1. plant: x_t = A x_{t-1} + B u_{t-1} + v_{t-1}           (Sec. IV-A.1)
//! 2. sensors: y_t^s = C^s x_t + w_t^s                         (eq. (2));
//!    an array node: y_t^s = h^s(x_t) + w_t^s ([`crate::system::array`])
//! 3. compression: y^_t^s = F_rec(F_comp(y_t^s)), one batch call per sensor;
//!    on a quantised link, F_rec(Q(F_comp(y_t^s))) with the link's quantiser
//!    Q ([`crate::compress::quantizer`]; UC quantises y itself), every
//!    symbol sent counted for the link's entropy
//! 4. Kalman update: x^_{t|t} = x^_{t|t-1} + L_t (y^_t - C x^_{t|t-1});
//!    with array nodes, the EKF's per-round update ([`crate::system::ekf`])
//! 5. control: u_t = -K (x^_{t|t} - x_desired)                 (eq. (4))
//! 6. the three error levels accumulate per round (see [`crate::simulation::metrics`]).
//!
//! `online` closes the loop through the compressor. `offline` runs the
//! uncompressed loop (its filter drives the controller) and, beside it, a
//! second filter fed the reconstructed observations and the recorded
//! controls: its estimate gives L2, and the loop itself is unaffected.
//!
//! Rounds are processed in fixed-size chunks spread over the cores with
//! rayon; every round draws from its own random streams, so the result of
//! a round does not depend on the chunking or the thread count.

// Index loops over rounds (`for j in 0..n`) mirror the equations and vectorise.
#![allow(clippy::needless_range_loop)]

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use crate::compress::quantizer::Quantizer;
use crate::compress::{Batch, Compressor};
use crate::point::Mode;
use crate::simulation::kernels::{self, lincomb};
use crate::simulation::metrics::RoundSums;
use crate::simulation::noise::{self, Backend, Isa, Key};
use crate::simulation::streams::{self, Generator, Purpose, Stream};
use crate::system::array::ArraySensor;
use crate::system::ekf::EkfModel;
use crate::system::kalman::{FilterModel, GainSchedule, MeasurementModel};
use crate::system::lqr::Lqr;
use crate::system::Plant;

/// Which set of random streams a run draws from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DataSet {
    /// The training recordings compressors are fitted on.
    Train,
    /// The evaluation rounds.
    Test,
    /// The rounds a best split or a search's step is chosen on
    /// (`[simulation] selection_rounds`), independent of the test rounds.
    Selection,
}

/// One sensor as a point uses it.
pub struct Link<'a> {
    /// Index of the sensor in the config: selects its noise streams.
    pub sensor_index: usize,
    /// The first `obs_dim` rows of C^s.
    pub c: DMatrix<f64>,
    /// Standard deviation of each noise component, sqrt(r_s).
    pub noise_std: f64,
    /// Normals drawn per step for this sensor (its full row count, so that
    /// noise is nested across observation dims); only the first `obs_dim` are used.
    pub drawn_rows: usize,
    /// The compressor applied to this sensor's observations.
    pub compressor: &'a dyn Compressor,
    /// The quantiser of what it transmits (`None`: real numbers).
    pub quantizer: Option<&'a Quantizer>,
    /// An array node: y = h(position) + w (`c` is then h's Jacobian at the
    /// target, unused by the loop); `None`: y = C x + w.
    pub array: Option<ArraySensor>,
}

impl Link<'_> {
    fn obs_dim(&self) -> usize {
        self.c.nrows()
    }

    /// True when the fusion centre receives y itself (UC on an unquantised
    /// link): no compression step, no reconstruction error.
    pub fn sends_y(&self) -> bool {
        self.compressor.is_identity() && self.quantizer.is_none()
    }
}

/// Everything a closed-loop run needs.
pub struct LoopSpec<'a> {
    /// The plant.
    pub plant: &'a Plant,
    /// The controller.
    pub lqr: &'a Lqr,
    /// Kalman gains for the stacked model of `links` (in order).
    pub gains: &'a GainSchedule,
    /// Offline only: the gains of the reference filter fed the raw y, when
    /// they differ from `gains` (a distortion-aware filter of y^); `None`: `gains`.
    pub reference_gains: Option<&'a GainSchedule>,
    /// The EKF that replaces the gain schedule when a link is an array node
    /// (`None`: the Kalman filter's `gains`).
    pub ekf: Option<&'a EkfModel>,
    /// Offline only: the reference filter's EKF, when it differs from `ekf`.
    pub reference_ekf: Option<&'a EkfModel>,
    /// The transmitting sensors, in sensor order.
    pub links: Vec<Link<'a>>,
    /// Initial state x_0 (also x^_{0|0}; N_x numbers).
    pub x0: &'a [f64],
    /// Target state x_desired (N_x numbers).
    pub x_desired: &'a [f64],
    /// Number of rounds.
    pub rounds: usize,
    /// The index of the first round: the loop runs rounds `first_round ..
    /// first_round + rounds` of the data set's streams (0 but for a block
    /// of the test rounds under one budget path, [`Switching`]).
    pub first_round: usize,
    /// Steps per round T.
    pub steps: usize,
    /// Master seed.
    pub seed: u64,
    /// Training or test streams.
    pub data: DataSet,
    /// Online or offline.
    pub mode: Mode,
    /// A round whose |x_i| or |x^_i| exceeds this (or turns non-finite) has diverged.
    pub divergence_bound: f64,
    /// Keep every observation y_t^s (for fitting compressors).
    pub record: bool,
    /// With `record`: also keep, per observation, the filter's gain on it
    /// and the posterior error ([`Targets`], what a task-trained
    /// autoencoder is trained on).
    pub record_targets: bool,
    /// The generator of the per-step noise.
    pub generator: Generator,
    /// A split that changes per step (a budget schedule); `None`: each
    /// link's `compressor` at every step.
    pub switching: Option<&'a Switching<'a>>,
}

/// A split that changes per step (`[sweep] budget_schedule`): at step t
/// link l reconstructs with `phases[phase[t - 1]][l]` (a [`Silent`] one
/// for a sensor that sends nothing then), and `gains` were computed for
/// the same sequence ([`GainSchedule::switching`]). Unquantised links
/// only; the loop records no L1 (a sensor's comp dim changes under it).
///
/// [`Silent`]: crate::compress::Silent
pub struct Switching<'a> {
    /// Per step (index t - 1), the phase whose compressors it uses.
    pub phase: &'a [usize],
    /// Per phase, one compressor per link.
    pub phases: Vec<Vec<&'a dyn Compressor>>,
    /// The test rounds that run under this path (every round under one
    /// path, or one block of them per channel path).
    pub rounds: std::ops::Range<usize>,
}

impl LoopSpec<'_> {
    /// The stacked measurement model the filter uses for these links.
    ///
    /// Nominal: the stacked C and the block-diagonal R, whatever the
    /// compressors. Distortion-aware: a linear compressor's rows are
    /// processed as z = E y^ (projection E, so H = E C and R_z = E R E'); a
    /// nonlinear one's noise block is R + its measured reconstruction-error
    /// covariance; a quantised link adds its quantisation noise step^2/12
    /// to each processed component (of z, or of y for UC).
    pub fn measurement_model(
        links: &[Link<'_>],
        noise_var: impl Fn(usize) -> f64,
        filter: FilterModel,
    ) -> MeasurementModel {
        let m: usize = links.iter().map(|l| l.obs_dim()).sum();
        let nx = links.first().map_or(0, |l| l.c.ncols());
        let aware = filter == FilterModel::DistortionAware;
        let mut c = DMatrix::<f64>::zeros(m, nx);
        let mut r = DMatrix::<f64>::zeros(m, m);
        let mut encoders: Vec<Option<DMatrix<f64>>> = Vec::new();
        let mut added: Vec<f64> = Vec::new();
        let mut row = 0;
        for l in links {
            let o = l.obs_dim();
            c.rows_mut(row, o).copy_from(&l.c);
            let mut block = DMatrix::<f64>::identity(o, o) * noise_var(l.sensor_index);
            let mut encoder = None;
            if aware && !l.compressor.is_identity() {
                match (l.compressor.linear(), l.compressor.residual_covariance()) {
                    (Some(map), _) => encoder = Some(map.encoder),
                    (None, Some(cov)) => block += cov,
                    (None, None) => {}
                }
            }
            let processed = encoder.as_ref().map_or(o, |e| e.nrows());
            match l.quantizer.filter(|_| aware) {
                Some(q) => added.extend(q.noise_variance().iter()),
                None => added.extend(std::iter::repeat_n(0.0, processed)),
            }
            r.view_mut((row, row), (o, o)).copy_from(&block);
            encoders.push(encoder);
            row += o;
        }
        let project = encoders.iter().any(Option::is_some).then(|| {
            let rows: usize = links
                .iter()
                .zip(&encoders)
                .map(|(l, e)| e.as_ref().map_or(l.obs_dim(), |e| e.nrows()))
                .sum();
            let mut t = DMatrix::<f64>::zeros(rows, m);
            let (mut at, mut col) = (0, 0);
            for (l, e) in links.iter().zip(&encoders) {
                let o = l.obs_dim();
                let block = e.clone().unwrap_or_else(|| DMatrix::identity(o, o));
                t.view_mut((at, col), (block.nrows(), o)).copy_from(&block);
                at += block.nrows();
                col += o;
            }
            t
        });
        let added = added
            .iter()
            .any(|&a| a != 0.0)
            .then(|| nalgebra::DVector::from_vec(added));
        MeasurementModel { c, r, project, added }
    }
}

/// What the filter did with one link's recorded observations, sample by
/// sample in the recordings' order: the gain on them and the posterior
/// error they led to, so that the posterior error an observation's
/// reconstruction error d would have caused, in a one-step update from the
/// same prior with the gain held fixed, is `error + gain d`.
#[derive(Clone, Debug, Default)]
pub struct Targets {
    /// Per sample i, the link's block of the gain, G_i (`N_x x o`, row-major
    /// at `[i * N_x * o ..]`).
    pub gains: Vec<f64>,
    /// Per sample i, x^_{t|t} - x_t (`N_x` values at `[i * N_x ..]`).
    pub errors: Vec<f64>,
}

/// What a run returns: per-round sums, and the recordings if asked for.
pub struct LoopOutput {
    /// Per-round sums of the three error levels.
    pub rounds: Vec<RoundSums>,
    /// Per link, every observation (`rounds*steps x obs_dim`), chunk by chunk, step-major within a chunk.
    pub recordings: Option<Vec<Batch>>,
    /// Per link, the filter's gain and posterior error of every recorded
    /// observation (`record_targets`).
    pub targets: Option<Vec<Targets>>,
    /// Per link, how often each symbol was sent: component c's counts at
    /// `[c * levels .. (c + 1) * levels]` (empty for an unquantised link).
    pub symbols: Vec<Vec<u64>>,
    /// With the EKF: the rounds that lost track ([`crate::system::ekf`]);
    /// `None`: the Kalman filter ran.
    pub lost_track_rounds: Option<usize>,
}

/// Runs the closed loop for `spec.rounds` rounds of `spec.steps` steps.
pub fn run(spec: &LoopSpec<'_>) -> LoopOutput {
    let switched = spec.switching.iter().flat_map(|w| w.phases.iter().flatten().copied());
    let chunk = spec
        .links
        .iter()
        .map(|l| l.compressor)
        .chain(switched)
        .map(|c| c.preferred_chunk())
        .min()
        .unwrap_or(crate::compress::DEFAULT_CHUNK)
        .clamp(1, spec.rounds.max(1));
    let end = spec.first_round + spec.rounds;
    let starts: Vec<usize> = (spec.first_round..end).step_by(chunk).collect();
    let outs: Vec<ChunkOutput> = starts
        .par_iter()
        .map(|&start| Chunk::new(spec, start, chunk.min(end - start)).run(spec))
        .collect();
    let mut rounds = Vec::with_capacity(spec.rounds);
    let mut recordings: Option<Vec<Batch>> = None;
    if spec.record {
        let total = spec.rounds * spec.steps;
        let mut recs: Vec<Batch> = spec.links.iter().map(|l| Batch::zeros(total, l.obs_dim())).collect();
        let mut row = 0;
        for out in &outs {
            for (rec, part) in recs.iter_mut().zip(&out.recordings) {
                rec.rows_mut(row, part.nrows()).copy_from(part);
            }
            row += out.recordings.first().map_or(0, |p| p.nrows());
        }
        recordings = Some(recs);
    }
    let mut symbols: Vec<Vec<u64>> = spec
        .links
        .iter()
        .map(|l| vec![0; l.quantizer.map_or(0, |q| q.dim() * q.levels())])
        .collect();
    let targets = (spec.record && spec.record_targets).then(|| {
        (0..spec.links.len())
            .map(|s| Targets {
                gains: outs.iter().flat_map(|o| o.targets[s].gains.iter().copied()).collect(),
                errors: outs.iter().flat_map(|o| o.targets[s].errors.iter().copied()).collect(),
            })
            .collect()
    });
    for out in outs {
        rounds.extend(out.rounds);
        for (total, part) in symbols.iter_mut().zip(&out.symbols) {
            for (t, &c) in total.iter_mut().zip(part) {
                *t += u64::from(c);
            }
        }
    }
    let lost_track_rounds = spec.ekf.map(|_| rounds.iter().filter(|r| r.lost).count());
    LoopOutput {
        rounds,
        recordings,
        targets,
        symbols,
        lost_track_rounds,
    }
}

/// The per-round state of an EKF in a chunk.
struct Tracking {
    /// Posterior covariances, one per round.
    cov: Vec<DMatrix<f64>>,
    /// Offline only: the reference filter's.
    cov_ref: Vec<DMatrix<f64>>,
    /// Per round: has it lost track?
    lost: Vec<bool>,
    /// Scratch: the stacked Jacobian (`m x N_x`), innovation (`m`) and one
    /// array's observation (`o`) then its Jacobian (`2 o`).
    jac: DMatrix<f64>,
    innov: DVector<f64>,
    buf: Vec<f64>,
}

/// A quantised link's state in a chunk: its dither key, the dither of the
/// current step, and the symbol counts.
struct Quantising {
    /// Key of the dither stream (Philox, (round, step, component) counters).
    dither: Key,
    /// Uniforms of one component pair for every round of the chunk.
    u: [Vec<f64>; 2],
    /// Symbol counts (see [`LoopOutput::symbols`]).
    counts: Vec<u32>,
}

/// The counter-based noise of a chunk: the normal of (key, round, step,
/// component) is a pure function of them.
struct Counter {
    process: Key,
    sensors: Vec<Key>,
}

struct ChunkOutput {
    rounds: Vec<RoundSums>,
    recordings: Vec<Batch>,
    targets: Vec<Targets>,
    symbols: Vec<Vec<u32>>,
}

/// The state of `n` rounds advancing together, structure of arrays: every
/// quantity is stored component by component, each component a contiguous
/// run of `n` values (one per round), so every operation below is a loop
/// over rounds that the compiler vectorises.
struct Chunk {
    n: usize,
    /// True states x_t (component i at `[i*n..(i+1)*n]`).
    x: Vec<f64>,
    /// Estimates x^_{t|t} of the filter fed y^.
    xh: Vec<f64>,
    /// Offline only: estimates of the uncompressed filter that drives the loop.
    xh_ref: Vec<f64>,
    /// Controls u_t.
    u: Vec<f64>,
    /// Scratch: next state / predictions.
    tmp: Vec<f64>,
    /// Per link, observations y_t^s (`n x o_s`).
    y: Vec<Batch>,
    /// Per link, reconstructions y^_t^s.
    yh: Vec<Batch>,
    /// Stacked innovations (`m` components of `n`).
    innov: Vec<f64>,
    /// Xoshiro: one stream per round for the process noise, and per link.
    process_rng: Vec<Stream>,
    sensor_rng: Vec<Vec<Stream>>,
    /// Philox: the keys of the process noise and of every link.
    counter: Option<Counter>,
    /// Per-round accumulators.
    recon: Vec<Vec<f64>>,
    state: Vec<f64>,
    cost: Vec<f64>,
    diverged: Vec<bool>,
    recordings: Vec<Batch>,
    /// Per link: does the fusion centre receive y itself ([`Link::sends_y`])?
    identity: Vec<bool>,
    noise: Vec<f64>,
    /// Per link: its quantiser's state (`None`: real numbers).
    quant: Vec<Option<Quantising>>,
    /// The first round of the chunk, and the SIMD backend of its
    /// counter-based draws (noise and dither).
    first_round: u64,
    backend: Backend,
    /// The EKF's state (`None`: the Kalman filter's shared gains).
    tracking: Option<Tracking>,
    /// Scratch of the array observations (`o` values).
    h: Vec<f64>,
    /// Per link, the recorded gains and posterior errors (`record_targets`).
    targets: Vec<Targets>,
    /// With the EKF and `record_targets`: every round's gain on y^ this
    /// step (`N_x x m` each, row-major, round after round).
    step_gains: Vec<f64>,
}

impl Chunk {
    fn new(spec: &LoopSpec<'_>, start: usize, n: usize) -> Self {
        let (proc_purpose, sensor_purpose, data_id) = match spec.data {
            DataSet::Train => (Purpose::TrainProcess, Purpose::TrainSensor, 0),
            DataSet::Test => (Purpose::TestProcess, Purpose::TestSensor, 1),
            DataSet::Selection => (Purpose::SelectionProcess, Purpose::SelectionSensor, 2),
        };
        let xoshiro = spec.generator == Generator::Xoshiro;
        let process_rng = (start..start + n)
            .filter(|_| xoshiro)
            .map(|r| streams::stream(spec.seed, proc_purpose, &[r as u64]))
            .collect();
        let sensor_rng = spec
            .links
            .iter()
            .map(|l| {
                (start..start + n)
                    .filter(|_| xoshiro)
                    .map(|r| streams::stream(spec.seed, sensor_purpose, &[l.sensor_index as u64, r as u64]))
                    .collect()
            })
            .collect();
        let key = |purpose: Purpose, owners: &[u64]| Key::from_u64(streams::derive_seed(spec.seed, purpose, owners));
        let backend = kernels::backend();
        let counter = (!xoshiro).then(|| Counter {
            process: key(proc_purpose, &[]),
            sensors: spec
                .links
                .iter()
                .map(|l| key(sensor_purpose, &[l.sensor_index as u64]))
                .collect(),
        });
        let quant = spec
            .links
            .iter()
            .map(|l| {
                l.quantizer.map(|q| Quantising {
                    dither: key(Purpose::Dither, &[data_id, l.sensor_index as u64]),
                    u: [vec![0.0; n], vec![0.0; n]],
                    counts: vec![0; q.dim() * q.levels()],
                })
            })
            .collect();
        let x: Vec<f64> = spec.x0.iter().flat_map(|&v| std::iter::repeat_n(v, n)).collect();
        let m: usize = spec.links.iter().map(|l| l.obs_dim()).sum();
        let mut chunk = Chunk {
            n,
            xh: x.clone(),
            xh_ref: if spec.mode == Mode::Offline {
                x.clone()
            } else {
                Vec::new()
            },
            x,
            u: vec![0.0; spec.plant.nu() * n],
            tmp: vec![0.0; spec.plant.nx() * n],
            y: spec.links.iter().map(|l| Batch::zeros(n, l.obs_dim())).collect(),
            yh: spec.links.iter().map(|l| Batch::zeros(n, l.obs_dim())).collect(),
            innov: vec![0.0; m * n],
            process_rng,
            sensor_rng,
            counter,
            recon: vec![vec![0.0; n]; spec.links.len()],
            state: vec![0.0; n],
            cost: vec![0.0; n],
            diverged: vec![false; n],
            recordings: if spec.record {
                spec.links
                    .iter()
                    .map(|l| Batch::zeros(n * spec.steps, l.obs_dim()))
                    .collect()
            } else {
                Vec::new()
            },
            identity: spec
                .links
                .iter()
                .map(|l| l.sends_y() && spec.switching.is_none())
                .collect(),
            noise: if xoshiro {
                vec![
                    0.0;
                    spec.links
                        .iter()
                        .map(|l| l.drawn_rows)
                        .max()
                        .unwrap_or(0)
                        .max(spec.plant.nx())
                ]
            } else {
                Vec::new()
            },
            quant,
            first_round: start as u64,
            backend,
            tracking: spec.ekf.map(|ekf| Tracking {
                cov: vec![ekf.sigma0.clone(); n],
                cov_ref: if spec.mode == Mode::Offline {
                    vec![spec.reference_ekf.unwrap_or(ekf).sigma0.clone(); n]
                } else {
                    Vec::new()
                },
                lost: vec![false; n],
                jac: constant_jacobian(&spec.links),
                innov: DVector::zeros(m),
                buf: vec![0.0; 3 * spec.links.iter().map(|l| l.obs_dim()).max().unwrap_or(0)],
            }),
            h: vec![0.0; spec.links.iter().map(|l| l.obs_dim()).max().unwrap_or(0)],
            targets: if spec.record && spec.record_targets {
                spec.links
                    .iter()
                    .map(|l| Targets {
                        gains: vec![0.0; n * spec.steps * spec.plant.nx() * l.obs_dim()],
                        errors: vec![0.0; n * spec.steps * spec.plant.nx()],
                    })
                    .collect()
            } else {
                Vec::new()
            },
            step_gains: if spec.record && spec.record_targets && spec.ekf.is_some() {
                vec![0.0; n * spec.plant.nx() * m]
            } else {
                Vec::new()
            },
        };
        // u_0 = -K (x^_{0|0} - x_desired)
        control(spec.lqr, &chunk.xh, spec.x_desired, &mut chunk.u, n);
        chunk
    }

    /// Runs all steps, with AVX-512F or AVX2 code where the CPU has it
    /// (see [`kernels`]; the chunk's backend).
    fn run(self, spec: &LoopSpec<'_>) -> ChunkOutput {
        match self.backend.isa() {
            // SAFETY: a backend's instruction set is one the CPU supports.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { self.run_avx512(spec) },
            // SAFETY: likewise.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { self.run_avx2(spec) },
            _ => self.run_steps(spec),
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn run_avx2(self, spec: &LoopSpec<'_>) -> ChunkOutput {
        self.run_steps(spec)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn run_avx512(self, spec: &LoopSpec<'_>) -> ChunkOutput {
        self.run_steps(spec)
    }

    #[inline(always)]
    fn run_steps(mut self, spec: &LoopSpec<'_>) -> ChunkOutput {
        for t in 1..=spec.steps {
            self.sense(spec, t);
            if spec.record {
                for (rec, y) in self.recordings.iter_mut().zip(&self.y) {
                    rec.rows_mut((t - 1) * self.n, self.n).copy_from(y);
                }
            }
            for (s, link) in spec.links.iter().enumerate() {
                match (link.quantizer, spec.switching) {
                    (_, Some(w)) => w.phases[w.phase[t - 1]][s].reconstruct(&self.y[s], &mut self.yh[s]),
                    (None, None) if !self.identity[s] => link.compressor.reconstruct(&self.y[s], &mut self.yh[s]),
                    (None, None) => {}
                    (Some(q), None) => self.transmit_quantised(s, link, q, t),
                }
            }
            self.track_and_control(spec, t);
        }
        let rounds = (0..self.n)
            .map(|j| RoundSums {
                recon: self.recon.iter().map(|r| r[j]).collect(),
                state: self.state[j],
                cost: self.cost[j],
                diverged: self.diverged[j],
                lost: self.tracking.as_ref().is_some_and(|t| t.lost[j]),
            })
            .collect();
        ChunkOutput {
            rounds,
            recordings: self.recordings,
            targets: self.targets,
            symbols: self
                .quant
                .into_iter()
                .map(|q| q.map_or_else(Vec::new, |q| q.counts))
                .collect(),
        }
    }

    /// Step 3 on a quantised link: z = F_comp(y) (y itself for UC, copied
    /// straight into y^), each component quantised with the step's dither,
    /// then y^ = F_rec(z^).
    fn transmit_quantised(&mut self, s: usize, link: &Link<'_>, q: &Quantizer, t: usize) {
        let state = self.quant[s].as_mut().expect("a quantised link has its state");
        let (n, at) = (self.n, (self.backend, self.first_round, t as u32));
        if link.compressor.is_identity() {
            self.yh[s].copy_from(&self.y[s]);
            quantise(q, state, self.yh[s].as_mut_slice(), n, at);
        } else {
            let mut z = link.compressor.encode(&self.y[s]);
            quantise(q, state, z.as_mut_slice(), n, at);
            self.yh[s] = link.compressor.decode(&z);
        }
    }

    /// Steps 1-2: advance the plant and observe it.
    #[inline(always)]
    fn sense(&mut self, spec: &LoopSpec<'_>, t: usize) {
        let n = self.n;
        let plant = spec.plant;
        let q_std = plant.process_noise.sqrt();
        match &self.counter {
            // Noise for all rounds at once, only the components used.
            Some(c) => {
                let step = t as u32;
                noise::fill(
                    self.backend,
                    c.process,
                    step,
                    0..plant.nx() as u32,
                    self.first_round,
                    q_std,
                    &mut self.tmp,
                );
                for (s, link) in spec.links.iter().enumerate() {
                    let o = link.obs_dim() as u32;
                    let y = self.y[s].as_mut_slice();
                    noise::fill(
                        self.backend,
                        c.sensors[s],
                        step,
                        0..o,
                        self.first_round,
                        link.noise_std,
                        y,
                    );
                }
            }
            // Noise round by round from each round's own streams.
            None => {
                let noise = &mut self.noise;
                for j in 0..n {
                    streams::fill_normal(&mut self.process_rng[j], q_std, &mut noise[..plant.nx()]);
                    for i in 0..plant.nx() {
                        self.tmp[i * n + j] = noise[i];
                    }
                    for (s, link) in spec.links.iter().enumerate() {
                        let o = link.obs_dim();
                        streams::fill_normal(
                            &mut self.sensor_rng[s][j],
                            link.noise_std,
                            &mut noise[..link.drawn_rows],
                        );
                        let y = self.y[s].as_mut_slice();
                        for r in 0..o {
                            y[r * n + j] = noise[r];
                        }
                    }
                }
            }
        }
        // x_t = A x_{t-1} + B u_{t-1} + v_{t-1}
        predict(plant, &self.x, &self.u, &mut self.tmp, n);
        std::mem::swap(&mut self.x, &mut self.tmp);
        // y_t = C x_t + w_t, or h(x_t) + w_t for an array node
        for (s, link) in spec.links.iter().enumerate() {
            let y = self.y[s].as_mut_slice();
            match &link.array {
                None => add_c_times(&link.c, &self.x, y, n, 1.0),
                Some(a) => {
                    for j in 0..n {
                        a.observe([self.x[j], self.x[n + j]], &mut self.h);
                        for (r, h) in self.h[..link.obs_dim()].iter().enumerate() {
                            y[r * n + j] += h;
                        }
                    }
                }
            }
        }
    }

    /// Steps 4-6: Kalman update, control, error accumulation, divergence check.
    #[inline(always)]
    fn track_and_control(&mut self, spec: &LoopSpec<'_>, t: usize) {
        let n = self.n;
        let gain = spec.gains.gain(t);
        // L1 per sensor
        for (s, acc) in self.recon.iter_mut().enumerate() {
            if self.identity[s] || spec.switching.is_some() {
                continue;
            }
            for (yc, hc) in self.y[s]
                .as_slice()
                .chunks_exact(n)
                .zip(self.yh[s].as_slice().chunks_exact(n))
            {
                for j in 0..n {
                    acc[j] += (hc[j] - yc[j]) * (hc[j] - yc[j]);
                }
            }
        }
        // The filter fed the reconstructions.
        let received: Vec<&Batch> = (0..spec.links.len())
            .map(|s| if self.identity[s] { &self.y[s] } else { &self.yh[s] })
            .collect();
        let offline = spec.mode == Mode::Offline;
        let measured: Vec<&Batch> = self.y.iter().collect();
        match (spec.ekf, self.tracking.as_mut()) {
            (Some(ekf), Some(track)) => {
                let mut filter = EkfStep {
                    spec,
                    ekf,
                    u: &self.u,
                    pred: &mut self.tmp,
                    track,
                };
                let gains = (!self.step_gains.is_empty()).then_some(&mut self.step_gains[..]);
                filter.update(&mut self.xh, &received, false, gains);
                if offline {
                    filter.ekf = spec.reference_ekf.unwrap_or(ekf);
                    filter.update(&mut self.xh_ref, &measured, true, None);
                }
            }
            _ => {
                kalman_update(
                    spec,
                    gain,
                    &mut self.xh,
                    &self.u,
                    &received,
                    &mut self.tmp,
                    &mut self.innov,
                    n,
                );
                if offline {
                    kalman_update(
                        spec,
                        spec.reference_gains.map_or(gain, |g| g.gain(t)),
                        &mut self.xh_ref,
                        &self.u,
                        &measured,
                        &mut self.tmp,
                        &mut self.innov,
                        n,
                    );
                }
            }
        }
        if !self.targets.is_empty() {
            self.record_targets(spec, gain, t);
        }
        let drive = if offline { &self.xh_ref } else { &self.xh };
        control(spec.lqr, drive, spec.x_desired, &mut self.u, n);

        let xd = spec.x_desired;
        let (q_goal, r_goal) = (spec.lqr.q_goal, spec.lqr.r_goal);
        let (state, cost) = (&mut self.state[..n], &mut self.cost[..n]);
        for (i, (x, xh)) in self.x.chunks_exact(n).zip(self.xh.chunks_exact(n)).enumerate() {
            let xdi = xd[i];
            for (((s, c), &x), &xh) in state.iter_mut().zip(cost.iter_mut()).zip(x).zip(xh) {
                *s += (xh - x) * (xh - x);
                *c += q_goal * ((x - xdi) * (x - xdi));
            }
        }
        for u in self.u.chunks_exact(n) {
            for (c, &u) in cost.iter_mut().zip(u) {
                *c += r_goal * (u * u);
            }
        }
        self.check_divergence(spec.divergence_bound, offline);
    }

    /// Records step t's gain block and posterior error of every round, per
    /// link ([`Targets`]): the shared gain `gain` of the Kalman filter, or
    /// each round's EKF gain.
    fn record_targets(&mut self, spec: &LoopSpec<'_>, gain: &[f64], t: usize) {
        let n = self.n;
        let m: usize = spec.links.iter().map(|l| l.obs_dim()).sum();
        let nx = spec.plant.nx();
        let mut col = 0;
        for (link, rec) in spec.links.iter().zip(&mut self.targets) {
            let o = link.obs_dim();
            for j in 0..n {
                let sample = (t - 1) * n + j;
                let round_gain = if self.step_gains.is_empty() {
                    gain
                } else {
                    &self.step_gains[j * nx * m..(j + 1) * nx * m]
                };
                for k in 0..nx {
                    let at = (sample * nx + k) * o;
                    rec.gains[at..at + o].copy_from_slice(&round_gain[k * m + col..k * m + col + o]);
                    rec.errors[sample * nx + k] = self.xh[k * n + j] - self.x[k * n + j];
                }
            }
            col += o;
        }
    }

    /// A round whose state or estimate leaves the bound, or whose sums turn
    /// non-finite, is marked diverged (left out of the means) and reset so
    /// that its numbers stay finite. One vectorised pass finds whether any
    /// round is bad; only then are the rounds looked at one by one.
    #[inline(always)]
    fn check_divergence(&mut self, bound: f64, offline: bool) {
        let n = self.n;
        let mut any = false;
        // Out of bounds, or NaN.
        let out = |v: f64| v.is_nan() || v.abs() > bound;
        let buffers: [&[f64]; 3] = [&self.x, &self.xh, if offline { &self.xh_ref } else { &[] }];
        for buf in buffers {
            any |= buf.iter().fold(false, |a, &v| a | out(v));
        }
        let finite = |acc: &[f64]| acc.iter().fold(true, |a, v| a & v.is_finite());
        any |= !finite(&self.state) || !finite(&self.cost) || !self.recon.iter().all(|acc| finite(acc));
        if !any {
            return;
        }
        let mut bad = vec![false; n];
        for buf in buffers {
            for col in buf.chunks_exact(n) {
                for j in 0..n {
                    bad[j] |= out(col[j]);
                }
            }
        }
        for j in 0..n {
            bad[j] |= !(self.state[j].is_finite() && self.cost[j].is_finite());
        }
        for acc in &self.recon {
            for j in 0..n {
                bad[j] |= !acc[j].is_finite();
            }
        }
        for (j, _) in bad.iter().enumerate().filter(|(_, b)| **b) {
            self.diverged[j] = true;
            for buf in [&mut self.x, &mut self.xh, &mut self.xh_ref, &mut self.u] {
                for col in buf.chunks_exact_mut(n) {
                    col[j] = 0.0;
                }
            }
            for acc in &mut self.recon {
                acc[j] = 0.0;
            }
            self.state[j] = 0.0;
            self.cost[j] = 0.0;
        }
    }
}

/// Quantises the `n` rounds of every component of `z` (component-major) in
/// place with `q`, drawing the dither of step `at.2` for the rounds from
/// `at.1` on with backend `at.0`, and counts the symbols in `state`.
fn quantise(q: &Quantizer, state: &mut Quantising, z: &mut [f64], n: usize, at: (Backend, u64, u32)) {
    let (backend, first_round, step) = at;
    let levels = q.levels();
    for c in 0..q.dim() {
        if q.dithered && c % 2 == 0 {
            let [u1, u2] = &mut state.u;
            noise::uniform_pair_r::<{ noise::ROUNDS }>(
                backend,
                state.dither,
                step,
                (c / 2) as u32,
                first_round,
                u1,
                u2,
            );
        }
        q.apply(
            c,
            &mut z[c * n..(c + 1) * n],
            &state.u[c % 2],
            &mut state.counts[c * levels..(c + 1) * levels],
        );
    }
}

/// Runs `$body` with `$c` bound to the `$len` coefficients `$coeff` (of
/// `$k` in `0..$len`) in a slice: on the stack, and of constant length for
/// the double integrator's 4 states and 2 inputs, so the kernels in `$body`
/// are unrolled for them. A macro, not a function taking a closure: the
/// body is then compiled inside the caller's instruction set (the loop's
/// AVX2 version), which a closure that is not inlined would not be.
macro_rules! with_coeffs {
    ($len:expr, |$k:ident| $coeff:expr, |$c:ident| $body:expr) => {{
        let len: usize = $len;
        const ON_STACK: usize = 16;
        if len == 4 {
            let $c: &[f64] = &std::array::from_fn::<f64, 4, _>(|$k| $coeff);
            $body
        } else if len == 2 {
            let $c: &[f64] = &std::array::from_fn::<f64, 2, _>(|$k| $coeff);
            $body
        } else if len <= ON_STACK {
            let buf: [f64; ON_STACK] = std::array::from_fn(|$k| if $k < len { $coeff } else { 0.0 });
            let $c: &[f64] = &buf[..len];
            $body
        } else {
            let buf: Vec<f64> = (0..len).map(|$k| $coeff).collect();
            let $c: &[f64] = &buf;
            $body
        }
    }};
}

/// out = A x + B u (+ out, which holds the process noise or zeros), all rounds.
#[inline(always)]
fn predict(plant: &Plant, x: &[f64], u: &[f64], out: &mut [f64], n: usize) {
    for i in 0..plant.nx() {
        let o = &mut out[i * n..(i + 1) * n];
        with_coeffs!(plant.nx(), |k| plant.a[(i, k)], |a| lincomb(o, a, x, n));
        with_coeffs!(plant.nu(), |k| plant.b[(i, k)], |b| lincomb(o, b, u, n));
    }
}

/// One Kalman measurement update for all rounds: predicts x^_{t|t-1} from
/// `xh` and `u`, then corrects with the stacked `received` observations.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn kalman_update(
    spec: &LoopSpec<'_>,
    gain: &[f64],
    xh: &mut [f64],
    u: &[f64],
    received: &[&Batch],
    pred: &mut [f64],
    innov: &mut [f64],
    n: usize,
) {
    pred.fill(0.0);
    predict(spec.plant, xh, u, pred, n);
    let mut row = 0;
    for (link, y) in spec.links.iter().zip(received) {
        let o = link.obs_dim();
        let e = &mut innov[row * n..(row + o) * n];
        e.copy_from_slice(y.as_slice());
        add_c_times(&link.c, pred, e, n, -1.0);
        row += o;
    }
    let m = row;
    xh.copy_from_slice(pred);
    for k in 0..spec.plant.nx() {
        lincomb(
            &mut xh[k * n..(k + 1) * n],
            &gain[k * m..(k + 1) * m],
            &innov[..m * n],
            n,
        );
    }
}

/// The stacked Jacobian's rows that do not change (`m x N_x`): each linear
/// link's C; an array link's rows are zero, to be filled per round in their
/// position columns.
fn constant_jacobian(links: &[Link<'_>]) -> DMatrix<f64> {
    let m: usize = links.iter().map(|l| l.obs_dim()).sum();
    let nx = links.first().map_or(0, |l| l.c.ncols());
    let mut jac = DMatrix::zeros(m, nx);
    let mut row = 0;
    for link in links {
        if link.array.is_none() {
            jac.rows_mut(row, link.obs_dim()).copy_from(&link.c);
        }
        row += link.obs_dim();
    }
    jac
}

/// One EKF measurement update for all rounds of a chunk, round by round.
struct EkfStep<'s, 'a> {
    spec: &'s LoopSpec<'a>,
    ekf: &'s EkfModel,
    u: &'s [f64],
    pred: &'s mut [f64],
    track: &'s mut Tracking,
}

impl EkfStep<'_, '_> {
    /// Predicts x^_{t|t-1} from `xh` and the controls, then corrects each
    /// round with the stacked `received` observations, linearised at its
    /// prediction; `reference`: the offline reference filter (its own
    /// covariances; its losses of track are not counted).
    fn update(&mut self, xh: &mut [f64], received: &[&Batch], reference: bool, mut gains: Option<&mut [f64]>) {
        let nx = self.spec.plant.nx();
        let n = xh.len() / nx;
        self.pred.fill(0.0);
        predict(self.spec.plant, xh, self.u, self.pred, n);
        let t = &mut *self.track;
        let mut xp = vec![0.0; nx];
        for j in 0..n {
            for (i, v) in xp.iter_mut().enumerate() {
                *v = self.pred[i * n + j];
            }
            let mut row = 0;
            for (link, y) in self.spec.links.iter().zip(received) {
                let o = link.obs_dim();
                let y = y.as_slice();
                match &link.array {
                    // A linear link's rows of the Jacobian are its C, set once.
                    None => {
                        for r in 0..o {
                            let mut hx = 0.0;
                            for k in 0..nx {
                                hx += link.c[(r, k)] * xp[k];
                            }
                            t.innov[row + r] = y[r * n + j] - hx;
                        }
                    }
                    // An array's position columns change per round; its
                    // velocity columns are zero, set once.
                    Some(a) => {
                        let (h, jac) = t.buf.split_at_mut(o);
                        a.observe_with_jacobian([xp[0], xp[1]], h, &mut jac[..2 * o]);
                        for r in 0..o {
                            t.jac[(row + r, 0)] = jac[2 * r];
                            t.jac[(row + r, 1)] = jac[2 * r + 1];
                            t.innov[row + r] = y[r * n + j] - h[r];
                        }
                    }
                }
                row += o;
            }
            let cov = if reference { &mut t.cov_ref[j] } else { &mut t.cov[j] };
            let (dx, lost) = match gains.as_deref_mut() {
                None => self.ekf.update(cov, &t.jac, &t.innov),
                Some(out) => {
                    let m = t.innov.len();
                    let mut g = DMatrix::zeros(nx, m);
                    let r = self.ekf.update_with_gain(cov, &t.jac, &t.innov, Some(&mut g));
                    for k in 0..nx {
                        for c in 0..m {
                            out[(j * nx + k) * m + c] = g[(k, c)];
                        }
                    }
                    r
                }
            };
            for i in 0..nx {
                xh[i * n + j] = xp[i] + dx[i];
            }
            if !reference {
                t.lost[j] |= lost;
            }
        }
    }
}

/// u = -K (xh - x_desired), all rounds.
#[inline(always)]
fn control(lqr: &Lqr, xh: &[f64], xd: &[f64], u: &mut [f64], n: usize) {
    let (nu, nx) = lqr.k.shape();
    for i in 0..nu {
        let offset: f64 = (0..nx).map(|k| lqr.k[(i, k)] * xd[k]).sum();
        let ui = &mut u[i * n..(i + 1) * n];
        ui.fill(offset);
        with_coeffs!(nx, |k| -lqr.k[(i, k)], |neg_k| lincomb(ui, neg_k, xh, n));
    }
}

/// y += sign * C x for all rounds (C is `o x N_x`; y has `o` components of `n`).
#[inline(always)]
fn add_c_times(c: &DMatrix<f64>, x: &[f64], y: &mut [f64], n: usize, sign: f64) {
    for r in 0..c.nrows() {
        let out = &mut y[r * n..(r + 1) * n];
        with_coeffs!(c.ncols(), |k| sign * c[(r, k)], |coeffs| lincomb(out, coeffs, x, n));
    }
}

#[cfg(test)]
mod tests {
    use std::ops::Range;

    use nalgebra::DVector;

    use super::*;
    use crate::compress::Identity;
    use crate::system::sensor::Sensor;
    use crate::system::NX;

    /// The identity map, but reconstructing through `reconstruct` in chunks
    /// of 3 rounds (so the loop takes its compressed path with another chunking).
    struct Copy(usize);

    impl Compressor for Copy {
        fn obs_dim(&self) -> usize {
            self.0
        }
        fn latent_dim(&self) -> usize {
            self.0
        }
        fn encode(&self, y: &Batch) -> Batch {
            y.clone()
        }
        fn decode(&self, z: &Batch) -> Batch {
            z.clone()
        }
        fn preferred_chunk(&self) -> usize {
            3
        }
    }

    struct Setup {
        plant: Plant,
        lqr: Lqr,
        sensor: Sensor,
        gains: GainSchedule,
        obs: usize,
    }

    const STEPS: usize = 4;
    const SEED: u64 = 11;

    fn setup(obs: usize) -> Setup {
        let plant = Plant::double_integrator(0.1, 1.0);
        let lqr = Lqr::new(&plant, 1.0, 0.01).unwrap();
        let sensor = Sensor::draw(SEED, 0, 6, crate::system::NX, 0.02, 0.5);
        let id = Identity::new(obs);
        let links = [link(&sensor, obs, &id)];
        let model = LoopSpec::measurement_model(&links, |_| 0.5, FilterModel::Nominal);
        let gains = GainSchedule::new(&plant, &model, 1e-4, STEPS).unwrap();
        Setup {
            plant,
            lqr,
            sensor,
            gains,
            obs,
        }
    }

    fn link<'a>(sensor: &Sensor, obs: usize, c: &'a dyn Compressor) -> Link<'a> {
        Link {
            sensor_index: 0,
            c: sensor.c_rows(obs),
            noise_std: sensor.noise.sqrt(),
            drawn_rows: sensor.rows(),
            compressor: c,
            quantizer: None,
            array: None,
        }
    }

    fn run_with(s: &Setup, c: &dyn Compressor, rounds: usize, mode: Mode) -> LoopOutput {
        run_on(s, link(&s.sensor, s.obs, c), rounds, mode, Generator::Xoshiro)
    }

    fn run_on(s: &Setup, link: Link<'_>, rounds: usize, mode: Mode, generator: Generator) -> LoopOutput {
        run_from(s, link, 0..rounds, mode, generator)
    }

    fn run_from(s: &Setup, link: Link<'_>, rounds: Range<usize>, mode: Mode, generator: Generator) -> LoopOutput {
        run(&LoopSpec {
            plant: &s.plant,
            lqr: &s.lqr,
            gains: &s.gains,
            reference_gains: None,
            ekf: None,
            reference_ekf: None,
            links: vec![link],
            x0: &[1.0, -0.5, 0.2, 0.0],
            x_desired: &[0.0, 0.0, 0.3, 0.0],
            rounds: rounds.len(),
            first_round: rounds.start,
            steps: STEPS,
            seed: SEED,
            data: DataSet::Test,
            mode,
            divergence_bound: 1e12,
            record: false,
            record_targets: false,
            generator,
            switching: None,
        })
    }

    /// Round 1 of a 2-round run of `generator`, and the same round by hand:
    /// x_t = A x + B u + v, y = C x + w (the first 3 of 6 rows), x^ = pred +
    /// L (y - C pred), u = -K (x^ - x_d); `draw(t)` gives step t's (v, w).
    fn by_hand(generator: Generator, mut draw: impl FnMut(usize) -> ([f64; NX], [f64; 3])) {
        let s = setup(3);
        let id = Identity::new(3);
        let out = run_on(&s, link(&s.sensor, 3, &id), 2, Mode::Online, generator);
        let c = s.sensor.c_rows(3);
        let xd = DVector::from_column_slice(&[0.0, 0.0, 0.3, 0.0]);
        let mut x = DVector::from_column_slice(&[1.0, -0.5, 0.2, 0.0]);
        let mut xh = x.clone();
        let mut u = -&s.lqr.k * (&xh - &xd);
        let (mut state, mut cost) = (0.0, 0.0);
        for t in 1..=STEPS {
            let (v, w) = draw(t);
            x = &s.plant.a * &x + &s.plant.b * &u + DVector::from_column_slice(&v);
            let y = &c * &x + DVector::from_column_slice(&w);
            let pred = &s.plant.a * &xh + &s.plant.b * &u;
            let gain = DMatrix::from_row_slice(NX, 3, s.gains.gain(t));
            let innov = y - &c * &pred;
            xh = pred + gain * innov;
            u = -&s.lqr.k * (&xh - &xd);
            state += (&xh - &x).norm_squared();
            cost += s.lqr.q_goal * (&x - &xd).norm_squared() + s.lqr.r_goal * u.norm_squared();
        }
        let got = &out.rounds[1];
        assert!((got.state - state).abs() <= 1e-12 * state, "{} vs {state}", got.state);
        assert!((got.cost - cost).abs() <= 1e-12 * cost, "{} vs {cost}", got.cost);
        assert!(!got.diverged);
    }

    #[test]
    fn one_round_follows_the_equations_step_by_step() {
        // Xoshiro: the round's own streams, 6 normals per step for the 6 drawn rows.
        let round = 1u64;
        let mut prng = streams::stream(SEED, Purpose::TestProcess, &[round]);
        let mut srng = streams::stream(SEED, Purpose::TestSensor, &[0, round]);
        by_hand(Generator::Xoshiro, |_| {
            let mut v = [0.0; NX];
            streams::fill_normal(&mut prng, 1.0, &mut v);
            let mut w = [0.0; 6];
            streams::fill_normal(&mut srng, 0.5f64.sqrt(), &mut w);
            (v, [w[0], w[1], w[2]])
        });
        // Philox: the normal of (key, round, step, component), only the 3 used.
        let key = |p: Purpose, owners: &[u64]| Key::from_u64(streams::derive_seed(SEED, p, owners));
        let (pk, sk) = (key(Purpose::TestProcess, &[]), key(Purpose::TestSensor, &[0]));
        by_hand(Generator::Philox, |t| {
            let v = std::array::from_fn(|i| noise::normal_at(pk, round, t as u32, i as u32, 1.0));
            let w = std::array::from_fn(|i| noise::normal_at(sk, round, t as u32, i as u32, 0.5f64.sqrt()));
            (v, w)
        });
    }

    #[test]
    fn philox_noise_does_not_depend_on_the_rows_drawn_beyond_those_used() {
        let s = setup(3);
        let id = Identity::new(3);
        let six = link(&s.sensor, 3, &id);
        let mut three = link(&s.sensor, 3, &id);
        three.drawn_rows = 3;
        let rounds = |l: Link<'_>, g| {
            run_on(&s, l, 5, Mode::Online, g)
                .rounds
                .iter()
                .map(|r| r.state)
                .collect::<Vec<_>>()
        };
        assert_eq!(rounds(six, Generator::Philox), rounds(three, Generator::Philox));
        // Xoshiro draws every drawn row per step: the same point differs.
        let (six, mut three) = (link(&s.sensor, 3, &id), link(&s.sensor, 3, &id));
        three.drawn_rows = 3;
        assert_ne!(rounds(six, Generator::Xoshiro), rounds(three, Generator::Xoshiro));
    }

    #[test]
    fn rounds_do_not_depend_on_the_chunking_or_the_other_rounds() {
        let s = setup(4);
        for g in [Generator::Xoshiro, Generator::Philox] {
            let (id, copy) = (Identity::new(4), Copy(4));
            let whole = run_on(&s, link(&s.sensor, 4, &id), 10, Mode::Online, g);
            let chunked = run_on(&s, link(&s.sensor, 4, &copy), 10, Mode::Online, g);
            let fewer = run_on(&s, link(&s.sensor, 4, &id), 4, Mode::Online, g);
            for j in 0..10 {
                assert_eq!(whole.rounds[j].state, chunked.rounds[j].state, "{g:?} round {j}");
                assert_eq!(whole.rounds[j].cost, chunked.rounds[j].cost, "{g:?} round {j}");
                assert_eq!(
                    chunked.rounds[j].recon,
                    vec![0.0],
                    "an exact copy reconstructs without error"
                );
            }
            for j in 0..4 {
                assert_eq!(whole.rounds[j].state, fewer.rounds[j].state, "{g:?} round {j}");
            }
            // A block of rounds run on its own (one channel path's) is the
            // same rounds of the whole run.
            let block = run_from(&s, link(&s.sensor, 4, &id), 3..8, Mode::Online, g);
            assert_eq!(block.rounds.len(), 5);
            for (j, r) in block.rounds.iter().enumerate() {
                assert_eq!(whole.rounds[3 + j].state, r.state, "{g:?} round {}", 3 + j);
                assert_eq!(whole.rounds[3 + j].cost, r.cost, "{g:?} round {}", 3 + j);
            }
        }
    }

    #[test]
    fn quantised_rounds_do_not_depend_on_the_chunking_and_dither_is_keyed_per_round() {
        use crate::compress::quantizer::Quantizer;
        let s = setup(4);
        let q = Quantizer::fit(&[0.0; 4], &[1.0; 4], 3, 4.0, true);
        let (id, copy) = (Identity::new(4), Copy(4));
        let with = |c| Link {
            quantizer: Some(&q),
            ..link(&s.sensor, 4, c)
        };
        let whole = run_on(&s, with(&id), 10, Mode::Online, Generator::Philox);
        let chunked = run_on(&s, with(&copy), 10, Mode::Online, Generator::Philox);
        let fewer = run_on(&s, with(&id), 4, Mode::Online, Generator::Philox);
        let exact = run_on(&s, link(&s.sensor, 4, &id), 10, Mode::Online, Generator::Philox);
        for j in 0..10 {
            assert_eq!(whole.rounds[j].state, chunked.rounds[j].state, "round {j}");
            assert_eq!(whole.rounds[j].recon, chunked.rounds[j].recon, "round {j}");
            assert!(whole.rounds[j].recon[0] > 0.0, "quantisation leaves an error");
            assert_ne!(whole.rounds[j].state, exact.rounds[j].state, "and changes the loop");
        }
        for j in 0..4 {
            assert_eq!(whole.rounds[j].cost, fewer.rounds[j].cost, "round {j}");
        }
        assert_eq!(whole.symbols, chunked.symbols);
        let sent: u64 = whole.symbols[0].iter().sum();
        assert_eq!(
            sent,
            (10 * STEPS * 4) as u64,
            "one symbol per component, round and step"
        );
        assert!(exact.symbols[0].is_empty());
    }

    #[test]
    fn offline_with_a_lossless_compressor_is_the_online_loop() {
        let s = setup(4);
        let online = run_with(&s, &Copy(4), 6, Mode::Online);
        let offline = run_with(&s, &Copy(4), 6, Mode::Offline);
        for (a, b) in online.rounds.iter().zip(&offline.rounds) {
            assert_eq!(a.state, b.state);
            assert_eq!(a.cost, b.cost);
        }
    }
}
