//! Observation compressors (Sec. III-A): each sensor encodes its observation
//! y^s into z^s = F_comp(y^s) of dimension dim(z^s), and the fusion centre
//! reconstructs y^^s = F_rec(z^s).
//!
//! A batch is a `rounds x dim` matrix, one row per round, stored
//! column-major: each component is a contiguous run over the rounds, so the
//! closed loop and PCA vectorise over rounds. Compressors map whole
//! batches, one call per time step for all rounds.

pub mod autoencoder;
pub mod cache;
pub mod identity;
pub mod pca;
pub mod quantised_training;
pub mod quantizer;
pub mod task;
pub mod task_loss;

use nalgebra::{DMatrix, DVector};

pub use autoencoder::{AeSettings, Autoencoder};
pub use identity::{Identity, Silent};
pub use pca::Pca;
pub use task::TaskEncoder;

/// Rounds per call for compressors without a preference (the closed loop's
/// chunk: small enough to spread linear compressors over the cores).
pub const DEFAULT_CHUNK: usize = 128;

/// A batch of vectors, one row per round (`rounds x dim`).
pub type Batch = DMatrix<f64>;

/// An encoder/decoder pair fitted to one sensor's observations.
pub trait Compressor: Send + Sync {
    /// Observation dimension N_y^s it accepts.
    fn obs_dim(&self) -> usize;
    /// Compression (latent) dimension dim(z^s).
    fn latent_dim(&self) -> usize;
    /// z = F_comp(y) for every row of `y` (`n x obs_dim` -> `n x latent_dim`).
    fn encode(&self, y: &Batch) -> Batch;
    /// y^ = F_rec(z) for every row of `z` (`n x latent_dim` -> `n x obs_dim`).
    fn decode(&self, z: &Batch) -> Batch;
    /// y^ = F_rec(F_comp(y)), written into `out` (same shape as `y`).
    fn reconstruct(&self, y: &Batch, out: &mut Batch) {
        *out = self.decode(&self.encode(y));
    }
    /// True for the uncompressed case, which the closed loop skips entirely.
    fn is_identity(&self) -> bool {
        false
    }
    /// How many rounds the closed loop should hand over per call: small
    /// chunks spread linear compressors over the cores; a neural network
    /// prefers the whole batch in one forward pass.
    fn preferred_chunk(&self) -> usize {
        DEFAULT_CHUNK
    }
    /// For linear compressors, their maps (what the exact predictor and the
    /// distortion-aware filter use); `None` for nonlinear ones.
    fn linear(&self) -> Option<LinearMap> {
        None
    }
    /// The covariance of the reconstruction error y^ - y on the training
    /// set, when it was measured (the distortion-aware filter of a nonlinear
    /// compressor adds it to R).
    fn residual_covariance(&self) -> Option<&DMatrix<f64>> {
        None
    }
    /// The mean and standard deviation of each latent component on the
    /// training set, given the moments of the training observations: what
    /// a quantised link's range is fitted on. A linear compressor derives
    /// them from its map (z = E (y - mu): mean E (y_mean - mu), variances
    /// the diagonal of E Cov(y) E'); a nonlinear one returns what it
    /// measured when fitted (`None` if it did not).
    fn latent_spread(&self, observations: &Moments) -> Option<Spread> {
        let map = self.linear()?;
        let e = &map.encoder;
        Some(Spread::of_moments(&Moments {
            mean: e * (&observations.mean - &map.mean),
            cov: e * &observations.cov * e.transpose(),
        }))
    }
}

/// The mean and covariance of one sensor's training observations.
#[derive(Clone, Debug, PartialEq)]
pub struct Moments {
    /// Mean (`o`).
    pub mean: DVector<f64>,
    /// Sample covariance (`o x o`).
    pub cov: DMatrix<f64>,
}

impl Moments {
    /// The moments of the rows of `x` (`n x o`, n >= 2).
    pub fn of(x: &Batch) -> Moments {
        Moments {
            mean: x.row_mean().transpose(),
            cov: covariance(x),
        }
    }
}

/// Per-component mean and standard deviation of a batch of latents.
#[derive(Clone, Debug, PartialEq)]
pub struct Spread {
    /// Means.
    pub mean: Vec<f64>,
    /// Standard deviations (sample, n - 1).
    pub sd: Vec<f64>,
}

impl Spread {
    /// The spread of the columns of `z` (`n x k`, n >= 2).
    pub fn of(z: &Batch) -> Spread {
        Spread::of_moments(&Moments::of(z))
    }

    /// The means and standard deviations of `m` (the root of its covariance's diagonal).
    pub fn of_moments(m: &Moments) -> Spread {
        Spread {
            mean: m.mean.iter().copied().collect(),
            sd: (0..m.cov.nrows()).map(|i| m.cov[(i, i)].max(0.0).sqrt()).collect(),
        }
    }
}

/// `v` with its sign fixed so that its largest-magnitude entry is positive
/// (eigenvectors are defined up to sign; this keeps results from flipping
/// between builds).
pub fn sign_fixed(mut v: DVector<f64>) -> DVector<f64> {
    let pivot = v
        .iter()
        .copied()
        .fold(0.0f64, |p, x| if x.abs() > p.abs() { x } else { p });
    if pivot < 0.0 {
        v = -v;
    }
    v
}

/// The sample covariance of the rows of `x` (`n x d`), n >= 2.
pub fn covariance(x: &Batch) -> DMatrix<f64> {
    let (n, d) = x.shape();
    let mean = x.row_mean();
    let mut centred = x.clone();
    for r in 0..d {
        let m = mean[r];
        centred.column_mut(r).add_scalar_mut(-m);
    }
    let mut cov = centred.transpose() * &centred / (n.max(2) - 1) as f64;
    cov = (&cov + cov.transpose()) * 0.5;
    cov
}

/// A linear compressor: z = E (y - mu) and y^ = mu + D z.
#[derive(Clone, Debug)]
pub struct LinearMap {
    /// Encoder E (`k x o`).
    pub encoder: DMatrix<f64>,
    /// Decoder D (`o x k`).
    pub decoder: DMatrix<f64>,
    /// Centre mu (`o`).
    pub mean: DVector<f64>,
}

impl LinearMap {
    /// y^ = P y + c, with P = D E and c = mu - P mu.
    pub fn affine(&self) -> (DMatrix<f64>, DVector<f64>) {
        let p = &self.decoder * &self.encoder;
        let c = &self.mean - &p * &self.mean;
        (p, c)
    }
}
