//! The closed loop of Fig. 2, all rounds of a point in lockstep.
//!
//! Per time step t = 1..T, for every round at once:
//! 1. plant: x_t = A x_{t-1} + B u_{t-1} + v_{t-1}           (Sec. IV-A.1)
//! 2. sensors: y_t^s = C^s x_t + w_t^s                         (eq. (2))
//! 3. compression: y^_t^s = F_rec(F_comp(y_t^s)), one batch call per sensor
//! 4. Kalman update: x^_{t|t} = x^_{t|t-1} + L_t (y^_t - C x^_{t|t-1})
//! 5. control: u_t = -K (x^_{t|t} - x_desired)                 (eq. (4))
//! 6. the three error levels accumulate per round (see [`crate::metrics`]).
//!
//! `online` closes the loop through the compressor. `offline` runs the
//! uncompressed loop (its filter drives the controller) and, beside it, a
//! second filter fed the reconstructed observations and the recorded
//! controls: its estimate gives L2, and the loop itself is unaffected.
//!
//! Rounds are processed in fixed-size chunks spread over the cores with
//! rayon; every round draws from its own random streams, so the result of
//! a round does not depend on the chunking or the thread count.

use nalgebra::DMatrix;
use rayon::prelude::*;

use crate::compress::{Batch, Compressor};
use crate::metrics::RoundSums;
use crate::streams::{self, Purpose, Stream};
use crate::system::kalman::{GainSchedule, MeasurementModel};
use crate::system::lqr::Lqr;
use crate::system::{Plant, NU, NX};

/// Rounds per chunk for compressors without a preference.
pub const DEFAULT_CHUNK: usize = 64;

/// Where the compressor sits (Sec. IV-C, "Evaluated Methods").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Compression inside the loop: reconstruction errors feed back.
    Online,
    /// Compression of the recordings of an uncompressed loop: the loop is unaffected.
    Offline,
}

impl Mode {
    /// The name used in configs and CSV files.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Online => "online",
            Mode::Offline => "offline",
        }
    }
}

/// Which set of random streams a run draws from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DataSet {
    /// The training recordings compressors are fitted on.
    Train,
    /// The evaluation rounds.
    Test,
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
}

impl Link<'_> {
    fn obs_dim(&self) -> usize {
        self.c.nrows()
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
    /// The transmitting sensors, in sensor order.
    pub links: Vec<Link<'a>>,
    /// Initial state x_0 (also x^_{0|0}).
    pub x0: [f64; NX],
    /// Target state x_desired.
    pub x_desired: [f64; NX],
    /// Number of rounds.
    pub rounds: usize,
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
}

impl LoopSpec<'_> {
    /// The stacked measurement model the filter uses for these links.
    pub fn measurement_model(links: &[Link<'_>], noise_var: impl Fn(usize) -> f64) -> MeasurementModel {
        let m: usize = links.iter().map(|l| l.obs_dim()).sum();
        let mut c = DMatrix::<f64>::zeros(m, NX);
        let mut r_diag = Vec::with_capacity(m);
        let mut row = 0;
        for l in links {
            c.rows_mut(row, l.obs_dim()).copy_from(&l.c);
            r_diag.extend(std::iter::repeat_n(noise_var(l.sensor_index), l.obs_dim()));
            row += l.obs_dim();
        }
        MeasurementModel { c, r_diag }
    }
}

/// What a run returns: per-round sums, and the recordings if asked for.
pub struct LoopOutput {
    /// Per-round sums of the three error levels.
    pub rounds: Vec<RoundSums>,
    /// Per link, every observation (`obs_dim x rounds*steps`), chunk by chunk, step-major within a chunk.
    pub recordings: Option<Vec<Batch>>,
}

/// Runs the closed loop for `spec.rounds` rounds of `spec.steps` steps.
pub fn run(spec: &LoopSpec<'_>) -> LoopOutput {
    let chunk = spec
        .links
        .iter()
        .map(|l| l.compressor.preferred_chunk())
        .min()
        .unwrap_or(DEFAULT_CHUNK)
        .clamp(1, spec.rounds.max(1));
    let starts: Vec<usize> = (0..spec.rounds).step_by(chunk).collect();
    let outs: Vec<ChunkOutput> = starts
        .par_iter()
        .map(|&start| Chunk::new(spec, start, chunk.min(spec.rounds - start)).run(spec))
        .collect();
    let mut rounds = Vec::with_capacity(spec.rounds);
    let mut recordings: Option<Vec<Batch>> = None;
    if spec.record {
        let total = spec.rounds * spec.steps;
        let mut recs: Vec<Batch> = spec.links.iter().map(|l| Batch::zeros(l.obs_dim(), total)).collect();
        let mut col = 0;
        for out in &outs {
            for (rec, part) in recs.iter_mut().zip(&out.recordings) {
                rec.columns_mut(col, part.ncols()).copy_from(part);
            }
            col += out.recordings.first().map_or(0, |p| p.ncols());
        }
        recordings = Some(recs);
    }
    for out in outs {
        rounds.extend(out.rounds);
    }
    LoopOutput { rounds, recordings }
}

/// False when `ISAC_PORTABLE=1` asks for the portable code path (to check
/// that both paths give the same rows).
pub fn simd_allowed() -> bool {
    std::env::var_os("ISAC_PORTABLE").is_none_or(|v| v != "1")
}

struct ChunkOutput {
    rounds: Vec<RoundSums>,
    recordings: Vec<Batch>,
}

/// The state of `n` rounds advancing together.
struct Chunk {
    n: usize,
    /// True states, `N_x x n`.
    x: Vec<f64>,
    /// Estimates x^_{t|t} of the filter fed y^ (`N_x x n`).
    xh: Vec<f64>,
    /// Offline only: estimates of the uncompressed filter that drives the loop.
    xh_ref: Vec<f64>,
    /// Controls u_t, `N_u x n`.
    u: Vec<f64>,
    y: Vec<Batch>,
    yh: Vec<Batch>,
    process_rng: Vec<Stream>,
    sensor_rng: Vec<Vec<Stream>>,
    sums: Vec<RoundSums>,
    recordings: Vec<Batch>,
    /// Per link: is its compressor the identity (then y^ is y itself)?
    identity: Vec<bool>,
    noise: Vec<f64>,
    innov: Vec<f64>,
}

impl Chunk {
    fn new(spec: &LoopSpec<'_>, start: usize, n: usize) -> Self {
        let (proc_purpose, sensor_purpose) = match spec.data {
            DataSet::Train => (Purpose::TrainProcess, Purpose::TrainSensor),
            DataSet::Test => (Purpose::TestProcess, Purpose::TestSensor),
        };
        let process_rng = (start..start + n)
            .map(|r| streams::stream(spec.seed, proc_purpose, &[r as u64]))
            .collect();
        let sensor_rng = spec
            .links
            .iter()
            .map(|l| {
                (start..start + n)
                    .map(|r| streams::stream(spec.seed, sensor_purpose, &[l.sensor_index as u64, r as u64]))
                    .collect()
            })
            .collect();
        let x: Vec<f64> = spec.x0.iter().copied().cycle().take(NX * n).collect();
        let mut chunk = Chunk {
            n,
            xh: x.clone(),
            xh_ref: if spec.mode == Mode::Offline { x.clone() } else { Vec::new() },
            x,
            u: vec![0.0; NU * n],
            y: spec.links.iter().map(|l| Batch::zeros(l.obs_dim(), n)).collect(),
            yh: spec.links.iter().map(|l| Batch::zeros(l.obs_dim(), n)).collect(),
            process_rng,
            sensor_rng,
            sums: vec![RoundSums::new(spec.links.len()); n],
            recordings: if spec.record {
                spec.links.iter().map(|l| Batch::zeros(l.obs_dim(), n * spec.steps)).collect()
            } else {
                Vec::new()
            },
            identity: spec.links.iter().map(|l| l.compressor.is_identity()).collect(),
            noise: vec![0.0; spec.links.iter().map(|l| l.drawn_rows).max().unwrap_or(0).max(NX)],
            innov: vec![0.0; spec.links.iter().map(|l| l.obs_dim()).sum()],
        };
        // u_0 = -K (x^_{0|0} - x_desired)
        for j in 0..n {
            let xh0 = col4(&chunk.xh, j);
            control(spec.lqr, &xh0, &spec.x_desired, &mut chunk.u[NU * j..NU * j + NU]);
        }
        chunk
    }

    /// Runs all steps, with AVX2 code where the CPU has it. AVX2 without FMA
    /// only widens the vectors: every operation and its order stay the same,
    /// so the rows are bit-identical to the portable path.
    fn run(self, spec: &LoopSpec<'_>) -> ChunkOutput {
        #[cfg(target_arch = "x86_64")]
        if simd_allowed() && std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2, checked just above.
            return unsafe { self.run_avx2(spec) };
        }
        self.run_portable(spec)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn run_avx2(self, spec: &LoopSpec<'_>) -> ChunkOutput {
        self.run_portable(spec)
    }

    #[inline(always)]
    fn run_portable(mut self, spec: &LoopSpec<'_>) -> ChunkOutput {
        for t in 1..=spec.steps {
            self.sense(spec);
            if spec.record {
                for (rec, y) in self.recordings.iter_mut().zip(&self.y) {
                    rec.columns_mut((t - 1) * self.n, self.n).copy_from(y);
                }
            }
            for (s, link) in spec.links.iter().enumerate() {
                if !self.identity[s] {
                    link.compressor.reconstruct(&self.y[s], &mut self.yh[s]);
                }
            }
            self.track_and_control(spec, t);
        }
        ChunkOutput {
            rounds: self.sums,
            recordings: self.recordings,
        }
    }

    /// Steps 1-2: advance the plant and observe it.
    #[inline(always)]
    fn sense(&mut self, spec: &LoopSpec<'_>) {
        let plant = spec.plant;
        let q_std = plant.process_noise.sqrt();
        let noise = &mut self.noise;
        for j in 0..self.n {
            let x = col4(&self.x, j);
            let u = [self.u[NU * j], self.u[NU * j + 1]];
            streams::fill_normal(&mut self.process_rng[j], q_std, &mut noise[..NX]);
            let mut next = [0.0; NX];
            for (i, v) in next.iter_mut().enumerate() {
                *v = plant.a[(i, 0)] * x[0]
                    + plant.a[(i, 1)] * x[1]
                    + plant.a[(i, 2)] * x[2]
                    + plant.a[(i, 3)] * x[3]
                    + plant.b[(i, 0)] * u[0]
                    + plant.b[(i, 1)] * u[1]
                    + noise[i];
            }
            self.x[NX * j..NX * j + NX].copy_from_slice(&next);
            for (s, link) in spec.links.iter().enumerate() {
                let o = link.obs_dim();
                streams::fill_normal(&mut self.sensor_rng[s][j], link.noise_std, &mut noise[..link.drawn_rows]);
                let y = &mut self.y[s].as_mut_slice()[o * j..o * j + o];
                y.copy_from_slice(&noise[..o]);
                add_c_times(&link.c, &next, y);
            }
        }
    }

    /// Steps 4-6: Kalman update, control, error accumulation, divergence check.
    #[inline(always)]
    fn track_and_control(&mut self, spec: &LoopSpec<'_>, t: usize) {
        let plant = spec.plant;
        let gain = spec.gains.gain(t);
        let innov = &mut self.innov;
        let identity = &self.identity;
        let offline = spec.mode == Mode::Offline;
        let bound = spec.divergence_bound;
        for j in 0..self.n {
            let u_prev = [self.u[NU * j], self.u[NU * j + 1]];
            let sums = &mut self.sums[j];
            // L1 per sensor
            for (s, link) in spec.links.iter().enumerate() {
                if identity[s] {
                    continue;
                }
                let o = link.obs_dim();
                let y = &self.y[s].as_slice()[o * j..o * j + o];
                let yh = &self.yh[s].as_slice()[o * j..o * j + o];
                sums.recon[s] += y.iter().zip(yh).map(|(a, b)| (a - b) * (a - b)).sum::<f64>();
            }
            // The filter fed the reconstructions.
            let received = |s: usize| if identity[s] { &self.y[s] } else { &self.yh[s] };
            let xh = kalman_update(plant, spec, gain, &col4(&self.xh, j), &u_prev, j, received, innov);
            self.xh[NX * j..NX * j + NX].copy_from_slice(&xh);
            let drive = if offline {
                let xr = kalman_update(plant, spec, gain, &col4(&self.xh_ref, j), &u_prev, j, |s| &self.y[s], innov);
                self.xh_ref[NX * j..NX * j + NX].copy_from_slice(&xr);
                xr
            } else {
                xh
            };
            let mut u = [0.0; NU];
            control(spec.lqr, &drive, &spec.x_desired, &mut u);
            self.u[NU * j..NU * j + NU].copy_from_slice(&u);

            let x = col4(&self.x, j);
            let mut est = 0.0;
            let mut dev = 0.0;
            for i in 0..NX {
                est += (xh[i] - x[i]) * (xh[i] - x[i]);
                dev += (x[i] - spec.x_desired[i]) * (x[i] - spec.x_desired[i]);
            }
            sums.state += est;
            sums.cost += spec.lqr.q_goal * dev + spec.lqr.r_goal * (u[0] * u[0] + u[1] * u[1]);

            let blown = x.iter().chain(&xh).chain(&drive).any(|v| !(v.abs() <= bound));
            let recon_bad = sums.recon.iter().any(|v| !v.is_finite());
            if blown || recon_bad || !sums.cost.is_finite() || !sums.state.is_finite() {
                // Counted in `diverged_rounds`, left out of the means; its
                // state is reset so that the numbers stay finite.
                sums.diverged = true;
                for v in self.x[NX * j..NX * j + NX]
                    .iter_mut()
                    .chain(&mut self.xh[NX * j..NX * j + NX])
                    .chain(&mut self.u[NU * j..NU * j + NU])
                {
                    *v = 0.0;
                }
                if offline {
                    self.xh_ref[NX * j..NX * j + NX].fill(0.0);
                }
                sums.recon.iter_mut().for_each(|v| *v = 0.0);
                sums.state = 0.0;
                sums.cost = 0.0;
            }
        }
    }
}

/// One Kalman measurement update for round `j`: predicts from `prev` and
/// `u_prev`, then corrects with the stacked observations of `received(s)`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn kalman_update<'b>(
    plant: &Plant,
    spec: &LoopSpec<'_>,
    gain: &[f64],
    prev: &[f64; NX],
    u_prev: &[f64; NU],
    j: usize,
    received: impl Fn(usize) -> &'b Batch,
    innov: &mut [f64],
) -> [f64; NX] {
    let mut pred = [0.0; NX];
    for (i, v) in pred.iter_mut().enumerate() {
        *v = plant.a[(i, 0)] * prev[0]
            + plant.a[(i, 1)] * prev[1]
            + plant.a[(i, 2)] * prev[2]
            + plant.a[(i, 3)] * prev[3]
            + plant.b[(i, 0)] * u_prev[0]
            + plant.b[(i, 1)] * u_prev[1];
    }
    let mut row = 0;
    for (s, link) in spec.links.iter().enumerate() {
        let o = link.obs_dim();
        let e = &mut innov[row..row + o];
        e.copy_from_slice(&received(s).as_slice()[o * j..o * j + o]);
        sub_c_times(&link.c, &pred, e);
        row += o;
    }
    let mut xh = pred;
    for (k, row) in gain.chunks_exact(innov.len()).enumerate() {
        xh[k] += crate::compress::pca::dot(row, innov);
    }
    xh
}

/// u = -K (xh - x_desired).
#[inline(always)]
fn control(lqr: &Lqr, xh: &[f64; NX], xd: &[f64; NX], u: &mut [f64]) {
    for (i, v) in u.iter_mut().enumerate().take(NU) {
        let mut acc = 0.0;
        for k in 0..NX {
            acc -= lqr.k[(i, k)] * (xh[k] - xd[k]);
        }
        *v = acc;
    }
}

#[inline(always)]
fn col4(buf: &[f64], j: usize) -> [f64; NX] {
    [buf[NX * j], buf[NX * j + 1], buf[NX * j + 2], buf[NX * j + 3]]
}

/// y += C x, with C column-major (`o x N_x`): vectorises over the rows.
#[inline(always)]
fn add_c_times(c: &DMatrix<f64>, x: &[f64; NX], y: &mut [f64]) {
    let o = y.len();
    let cs = c.as_slice();
    for (k, &xk) in x.iter().enumerate() {
        for (yi, ci) in y.iter_mut().zip(&cs[k * o..(k + 1) * o]) {
            *yi += ci * xk;
        }
    }
}

/// e -= C x, with C column-major (`o x N_x`).
#[inline(always)]
fn sub_c_times(c: &DMatrix<f64>, x: &[f64; NX], e: &mut [f64]) {
    let o = e.len();
    let cs = c.as_slice();
    for (k, &xk) in x.iter().enumerate() {
        for (ei, ci) in e.iter_mut().zip(&cs[k * o..(k + 1) * o]) {
            *ei -= ci * xk;
        }
    }
}
