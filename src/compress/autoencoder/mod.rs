//! The autoencoder compressor of Sec. III-C and IV-B: an MLP encoder
//! obs_dim -> hidden... -> k with ReLUs and its mirror as decoder, trained
//! with Adam to minimise the reconstruction MSE of eq. (2) (observations
//! centred per component and divided by one global scale, so the loss is the
//! plain MSE up to a constant; `standardise = "per-component"` weights each
//! component by its own variance instead), with a warm-up and a cosine
//! decay of the learning rate. Trained with burn on the CPU (f32 inside the
//! network; the plant and filter stay f64).
//!
//! With `[autoencoder] loss = "state" | "control"` the same network is
//! trained end to end on the one-step estimation error its reconstructions
//! cause instead ([`super::task_loss`]). With `[autoencoder]
//! quantizer_training = "noise" | "straight-through"` the link's quantiser
//! is in the training loop ([`super::quantised_training`]).
//!
//! Weights are initialised from `isac`'s own random stream (PyTorch's
//! default, U(-1/sqrt(fan_in), 1/sqrt(fan_in))) rather than burn's global
//! RNG, so concurrent trainings cannot disturb each other's seeds.

use std::time::Instant;

use burn::module::Param;
use burn::nn::loss::{MseLoss, Reduction};
use burn::nn::{Linear, Relu};
use burn::optim::decay::WeightDecayConfig;
use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use rand::seq::SliceRandom;
use rand_distr::{Distribution, Uniform};

use super::quantised_training::{LinkModel, QuantizerTraining};
use super::task_loss::TaskLoss;
use super::{cache, Batch, Compressor, Linearised, Moments, Spread};
use crate::base::error::{Error, Result};
use crate::compress::Targets;
use crate::random::streams::{self, Purpose};
use nalgebra::DMatrix;

mod format;
mod fused_step;
mod net;
mod profile;
mod train;
mod train_for;

pub use self::fused_step::trains_fused;
use self::fused_step::*;
pub use self::net::parameter_count;
use self::net::*;
pub use self::profile::*;
use self::train::*;
pub use self::train_for::*;
pub use crate::config::{AeSettings, Decay, Standardise, DEFAULT_RESTARTS};

/// The CPU backend's device; the one place the backend is named (flex; the
/// `ndarray` feature switches to the deprecated burn-ndarray for comparison).
pub fn cpu_device() -> Device {
    #[cfg(feature = "ndarray")]
    #[allow(deprecated)]
    return Device::ndarray();
    #[cfg(not(feature = "ndarray"))]
    Device::flex()
}

/// Name of the backend `cpu_device` returns.
pub const BACKEND: &str = if cfg!(feature = "ndarray") { "ndarray" } else { "flex" };

/// How the backend's matrix products are blocked, part of every model's
/// cache key: the vendored gemm-common blocks for a fixed cache geometry on
/// every x86-64 CPU (a cached model of another blocking has another key
/// and is trained again). Read from the patch itself, so that a build
/// without it does not compile.
pub const BLOCKING: &str = gemm_common::ISAC_BLOCKING;

/// The vendored macerator's mark: burn-flex's reductions (the training
/// loss) sum in AVX2 lanes on every x86-64 CPU. Read so that a build
/// without the patch does not compile.
pub const REDUCTIONS: &str = macerator::ISAC_PATCH;

/// The cache kind of autoencoder models (file prefix).
pub const CACHE_KIND: &str = "ae";

/// What training reports while it runs (progress bars, logs).
#[derive(Clone, Copy, Debug)]
pub enum TrainEvent {
    /// A gradient step finished.
    Step {
        /// Epoch, from 1.
        epoch: usize,
        /// Step within the epoch, from 1.
        step: usize,
        /// Steps per epoch.
        steps: usize,
        /// The step's loss (MSE of the standardised observations).
        loss: f64,
    },
    /// An epoch finished and was validated.
    Epoch {
        /// Epoch, from 1.
        epoch: usize,
        /// Maximum number of epochs.
        epochs: usize,
        /// Mean training loss of the epoch (standardised units).
        train_loss: f64,
        /// Validation reconstruction MSE (observation units).
        validation_mse: f64,
        /// Training samples per second in this epoch.
        samples_per_second: f64,
    },
}

/// What training one model cost and reached.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct TrainReport {
    /// Epochs run (early stopping may end before the maximum).
    pub epochs_run: usize,
    /// The epoch (from 1) whose weights are kept.
    pub best_epoch: usize,
    /// Validation reconstruction MSE of the kept weights, in observation units.
    pub best_validation_mse: f64,
    /// PCA's reconstruction MSE with the same k on the same split (fitted on
    /// the training part, measured on the validation part): the bar a
    /// trained model should reach (Sec. IV-B, "at least match PCA"). With
    /// `quantizer_training`, both this and `best_validation_mse` are
    /// measured through the link (projections and latents quantised alike).
    pub pca_validation_mse: f64,
    /// Wall time, seconds.
    pub seconds: f64,
    /// Training throughput, samples per second.
    pub samples_per_second: f64,
    /// A task loss: `best_validation_mse` is then the validation task loss,
    /// and this is the same loss of the uncompressed observations (the
    /// uncompressed filter's own weighted error), its reference.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub task_loss_uncompressed: Option<f64>,
    /// Every epoch run, in order: its mean training loss and validation
    /// loss, exact (empty when read from a record without it).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub history: Vec<EpochRecord>,
}

/// One epoch of a training, as [`TrainReport::history`] records it.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpochRecord {
    /// Epoch, from 1 (counting on through warm restarts).
    pub epoch: usize,
    /// Mean training loss of the epoch's batches (standardised units; the
    /// task loss for a task-trained model).
    pub train_loss: f64,
    /// Validation loss after the epoch (observation units, as
    /// `best_validation_mse`).
    pub validation_mse: f64,
}

/// A trained autoencoder.
#[derive(Debug)]
pub struct Autoencoder {
    net: Net,
    device: Device,
    mean: Vec<f64>,
    scale: Vec<f64>,
    k: usize,
    standardise: Standardise,
    residual_cov: Option<DMatrix<f64>>,
    /// The reconstruction's best linear model on the training set, when measured.
    linearised: Option<Linearised>,
    latent_spread: Option<Spread>,
    snapshots: Vec<Snapshot>,
    /// The network as the fused forward pass runs it, read from `net` at
    /// the first inference.
    fused: std::sync::OnceLock<Layers>,
}

/// The weights at one epoch of a training (`[autoencoder] snapshots`): a
/// model of its own, with the kept model's standardisation.
#[derive(Debug, Clone)]
pub struct Snapshot {
    /// The epoch (from 1) the weights are from.
    pub epoch: usize,
    /// Their validation loss at that epoch (observation units; the task
    /// loss for a task-trained model).
    pub validation_mse: f64,
    /// The model with those weights.
    pub model: std::sync::Arc<Autoencoder>,
}

/// What the model file records of a snapshot (its weights follow the kept model's).
#[derive(serde::Serialize, serde::Deserialize)]
pub(super) struct SnapshotHeader {
    pub(super) epoch: usize,
    pub(super) validation_mse: f64,
}

impl Compressor for Autoencoder {
    fn obs_dim(&self) -> usize {
        self.mean.len()
    }
    fn latent_dim(&self) -> usize {
        self.k
    }
    fn encode(&self, y: &Batch) -> Batch {
        let (n, o) = y.shape();
        let x = standardise(y, &self.mean, &self.scale);
        let z = self.infer(x, n, o, Layers::encoder, |net, x| net.encode(x));
        Batch::from_row_iterator(n, self.k, z.iter().map(|&v| v as f64))
    }
    fn decode(&self, z: &Batch) -> Batch {
        let n = z.nrows();
        let y = self.infer(row_major_f32(z), n, self.k, Layers::decoder, |net, x| net.decode(x));
        let o = self.obs_dim();
        Batch::from_fn(n, o, |j, r| y[j * o + r] as f64 * self.scale[r] + self.mean[r])
    }
    fn reconstruct(&self, y: &Batch, out: &mut Batch) {
        let (n, o) = y.shape();
        let x = standardise(y, &self.mean, &self.scale);
        let yh = self.infer(x, n, o, Layers::all, |net, x| net.forward(x));
        for (r, col) in out.column_iter_mut().enumerate() {
            for (j, v) in col.into_iter().enumerate() {
                *v = yh[j * o + r] as f64 * self.scale[r] + self.mean[r];
            }
        }
    }
    fn preferred_chunk(&self) -> usize {
        usize::MAX
    }
    fn residual_covariance(&self) -> Option<&DMatrix<f64>> {
        self.residual_cov.as_ref()
    }
    fn linearised(&self) -> Option<&Linearised> {
        self.linearised.as_ref()
    }
    fn latent_spread(&self, _observations: &Moments) -> Option<Spread> {
        self.latent_spread.clone()
    }
}

impl Autoencoder {
    /// The layers `part` picks (the encoder, the decoder or all) on the `n`
    /// rows `x` (row-major, `width` per row): by the fused forward pass,
    /// burn's bits without burn's tensors, or by burn's network (`burn`)
    /// with a backend the fused pass does not mirror.
    fn infer(
        &self,
        x: Vec<f32>,
        n: usize,
        width: usize,
        part: fn(&Layers) -> std::ops::Range<usize>,
        burn: impl Fn(&Net, Tensor<2>) -> Tensor<2>,
    ) -> Vec<f32> {
        if !FUSED {
            return self.forward_rows(x, n, burn, width);
        }
        let layers = self
            .fused
            .get_or_init(|| Layers::new(self.net.params(), self.net.encoder_layers));
        layers.run(part(layers), &x, n)
    }

    /// Measures the covariance of the reconstruction error y^ - y over the
    /// rows of `train` (for the distortion-aware filter).
    pub fn measure_residuals(&mut self, train: &Batch) {
        let mut err = Batch::zeros(train.nrows(), train.ncols());
        self.reconstruct(train, &mut err);
        err -= train;
        self.residual_cov = Some(crate::compress::covariance(&err));
    }

    /// Fits the reconstruction's best linear model on the rows of `train`
    /// ([`Linearised`], for the predicted search); left unset when their
    /// covariance is singular.
    pub fn measure_linearised(&mut self, train: &Batch) {
        let mut yhat = Batch::zeros(train.nrows(), train.ncols());
        self.reconstruct(train, &mut yhat);
        self.linearised = Linearised::fit(train, &yhat);
    }

    /// Sets the linear model (one fitted before by
    /// [`Autoencoder::measure_linearised`] on the same training rows).
    pub fn set_linearised(&mut self, model: Linearised) {
        self.linearised = Some(model);
    }

    /// Sets the reconstruction-error covariance (one measured before by
    /// [`Autoencoder::measure_residuals`] on the same training rows).
    pub fn set_residual_covariance(&mut self, cov: DMatrix<f64>) {
        self.residual_cov = Some(cov);
    }

    /// Measures the mean and standard deviation of every latent component
    /// over the rows of `train` (what a quantised link's range is set from).
    pub fn measure_latents(&mut self, train: &Batch) {
        self.latent_spread = Some(Spread::of(&self.encode(train)));
    }
}
