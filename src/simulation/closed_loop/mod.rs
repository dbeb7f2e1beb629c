//! The closed loop of Fig. 2, all rounds of a point in lockstep.
//!
//! Per time step t = 1..T, for every round at once:
//! 1. plant: x_t = A x_{t-1} + B u_{t-1} + v_{t-1}           (Sec. IV-A.1)
//! 2. sensors: y_t^s = C^s x_t + w_t^s                         (eq. (2));
//!    an array node: y_t^s = h^s(x_t) + w_t^s ([`crate::model::array`])
//! 3. compression: y^_t^s = F_rec(F_comp(y_t^s)), one batch call per sensor;
//!    on a quantised link, F_rec(Q(F_comp(y_t^s))) with the link's quantiser
//!    Q ([`crate::compress::quantizer`]; UC quantises y itself), every
//!    symbol sent counted for the link's entropy
//! 4. Kalman update: x^_{t|t} = x^_{t|t-1} + L_t (y^_t - C x^_{t|t-1});
//!    with array nodes, the EKF's per-round update ([`crate::model::ekf`])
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

use crate::base::isa::{self, Backend};
use crate::base::lincomb::lincomb;
use crate::base::point::Mode;
use crate::compress::entropy_coder::RoundStreams;
use crate::compress::quantizer::Quantizer;
use crate::compress::Targets;
use crate::compress::{Batch, Compressor};
use crate::model::channel::LinkChannel;
use crate::model::ekf::{EkfModel, LaneScratch, Lanes};
use crate::model::innovation::InnovationCode;
use crate::model::kalman::GainSchedule;
use crate::model::lqr::Lqr;
use crate::model::Plant;
use crate::random::noise::{self, Key};
use crate::random::streams::{self, Generator, Purpose, Stream};
use crate::simulation::link::{Link, LinkBlock};
use crate::simulation::metrics::RoundSums;

#[macro_use]
mod steps;
mod chunk;
mod ekf_step;
mod innovation_step;
mod lossy;
#[cfg(test)]
mod tests;

use self::chunk::*;
use self::ekf_step::*;
use self::innovation_step::*;
use self::lossy::*;
use self::steps::*;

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
    /// Per link, a channel that loses or delays packets (`None`: every link
    /// ideal). The filter is then run round by round ([`LoopSpec::ekf`]
    /// must be given) with the packets that arrived.
    pub channels: Option<&'a [LinkChannel]>,
    /// With event-triggered sending: every link's block of the processed
    /// model, in which its sensor whitens its innovation.
    pub blocks: Option<&'a [LinkBlock]>,
    /// The innovation code (`method = "innovation"`) of the linear,
    /// uncompressed `links`: their filter is the encoder's, and the fusion
    /// centre's estimate from the coded innovations drives the controller.
    pub innovation: Option<&'a InnovationCode>,
    /// Range code every quantised link's symbols, one stream per round and
    /// link ([`Quantizer::symbol_model`]; `[link] coding = "entropy"`).
    pub entropy_coding: bool,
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
    /// With the EKF: the rounds that lost track ([`crate::model::ekf`]);
    /// `None`: the Kalman filter ran.
    pub lost_track_rounds: Option<usize>,
    /// Behind lossy or late links: per link, the fraction of the packets it
    /// sent that arrived within the horizon (`None`: ideal links).
    pub arrival_rate: Option<Vec<f64>>,
    /// With event-triggered sending: per link, the fraction of steps at
    /// which it sent.
    pub tx_rate: Option<Vec<f64>>,
    /// With an innovation code or entropy-coded quantised links: the coded
    /// streams' total length in bits over every round, and the rounds whose
    /// stream did not decode to the symbols sent (0 unless the coder is broken).
    pub coded: Option<(u64, usize)>,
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
    let (mut sent, mut used) = (vec![0u64; spec.links.len()], vec![0u64; spec.links.len()]);
    // The chunks that coded anything say so; their streams' totals add up.
    let mut coded: Option<(u64, usize)> = None;
    for out in outs {
        if let Some(part) = out.coded {
            let total = coded.get_or_insert((0, 0));
            *total = (total.0 + part.0, total.1 + part.1);
        }
        for (total, part) in used.iter_mut().zip(&out.used) {
            *total += part;
        }
        for (total, part) in sent.iter_mut().zip(&out.sent) {
            *total += part;
        }
        rounds.extend(out.rounds);
        for (total, part) in symbols.iter_mut().zip(&out.symbols) {
            for (t, &c) in total.iter_mut().zip(part) {
                *t += u64::from(c);
            }
        }
    }
    let arrays = spec.links.iter().any(|l| l.array.is_some());
    let lost_track_rounds = spec
        .ekf
        .filter(|_| arrays)
        .map(|_| rounds.iter().filter(|r| r.lost).count());
    let arrival_rate = spec.channels.map(|_| {
        used.iter()
            .zip(&sent)
            .map(|(&u, &s)| u as f64 / s.max(1) as f64)
            .collect()
    });
    let tx_rate = spec
        .channels
        .filter(|c| c.iter().any(|c| c.trigger.is_some()))
        .map(|_| {
            let steps = (spec.rounds * spec.steps).max(1) as f64;
            sent.iter().map(|&s| s as f64 / steps).collect()
        });
    LoopOutput {
        rounds,
        recordings,
        targets,
        symbols,
        lost_track_rounds,
        arrival_rate,
        tx_rate,
        coded,
    }
}
