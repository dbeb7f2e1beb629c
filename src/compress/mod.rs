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
pub mod entropy_coder;
pub mod identity;
pub mod pca;
pub mod quantised_training;
pub mod quantizer;
pub mod targets;
pub mod task;
pub mod task_loss;

use nalgebra::{DMatrix, DVector};

pub use autoencoder::{AeSettings, Autoencoder};
pub use identity::{Identity, Silent};
pub use pca::Pca;
pub use targets::Targets;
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
    /// For a nonlinear compressor, its best linear model on the training
    /// set when it was measured ([`Linearised`]: what the predicted search
    /// predicts an autoencoder's loop with).
    fn linearised(&self) -> Option<&Linearised> {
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

/// The rows of `x` (`n x d`) less their mean.
fn centred(x: &Batch) -> Batch {
    let mean = x.row_mean();
    let mut centred = x.clone();
    for (r, mut col) in centred.column_iter_mut().enumerate() {
        col.add_scalar_mut(-mean[r]);
    }
    centred
}

/// The sample covariance of the rows of `x` (`n x d`), n >= 2.
pub fn covariance(x: &Batch) -> DMatrix<f64> {
    let n = x.nrows();
    let centred = centred(x);
    let mut cov = centred.transpose() * &centred / (n.max(2) - 1) as f64;
    cov = (&cov + cov.transpose()) * 0.5;
    cov
}

/// The best linear model of a nonlinear compressor's reconstruction on its
/// training rows (the Bussgang, or linear least-squares, decomposition):
/// y^ = P y + c + e with P = Cov(y^, y) Cov(y)^-1 and c = E[y^] - P E[y],
/// so that the remainder e has mean 0 and is uncorrelated with y on those
/// rows. The predicted search treats e as white noise of covariance
/// `noise`, independent of the loop (what the linear-Gaussian predictor
/// needs); for a linear compressor P and c are its own map and e = 0.
#[derive(Clone, Debug, PartialEq)]
pub struct Linearised {
    /// P (`o x o`).
    pub p: DMatrix<f64>,
    /// c (`o`).
    pub offset: DVector<f64>,
    /// Cov(e) (`o x o`).
    pub noise: DMatrix<f64>,
}

impl Linearised {
    /// Fits the model to observations `y` and their reconstructions `yhat`
    /// (the same rows, `n x o` each, n > o); `None` when Cov(y) is singular.
    pub fn fit(y: &Batch, yhat: &Batch) -> Option<Linearised> {
        let (n, o) = y.shape();
        let (my, mh) = (y.row_mean().transpose(), yhat.row_mean().transpose());
        let (cy, ch) = (centred(y), centred(yhat));
        let scale = 1.0 / (n.max(2) - 1) as f64;
        let syy = cy.transpose() * &cy * scale;
        let syh = cy.transpose() * &ch * scale; // Cov(y, y^), o x o
        let shh = ch.transpose() * &ch * scale;
        // P' = Cov(y)^-1 Cov(y, y^).
        let p = syy.cholesky()?.solve(&syh).transpose();
        let offset = &mh - &p * &my;
        let noise = &shh - &p * &syh;
        let noise = (&noise + noise.transpose()) * 0.5;
        debug_assert_eq!(p.shape(), (o, o));
        Some(Linearised { p, offset, noise })
    }

    /// The model's numbers (P, c, Cov(e), column-major) as little-endian
    /// bytes, for the model cache.
    pub fn to_bytes(&self) -> Vec<u8> {
        self.p
            .iter()
            .chain(self.offset.iter())
            .chain(self.noise.iter())
            .flat_map(|v| v.to_le_bytes())
            .collect()
    }

    /// The model [`Linearised::to_bytes`] wrote for obs dim `o`; `None`
    /// when the length is not its.
    pub fn from_bytes(bytes: &[u8], o: usize) -> Option<Linearised> {
        if bytes.len() != 8 * (2 * o * o + o) {
            return None;
        }
        let v: Vec<f64> = bytes
            .chunks_exact(8)
            .map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")))
            .collect();
        Some(Linearised {
            p: DMatrix::from_column_slice(o, o, &v[..o * o]),
            offset: DVector::from_column_slice(&v[o * o..o * o + o]),
            noise: DMatrix::from_column_slice(o, o, &v[o * o + o..]),
        })
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};

    fn rows(n: usize, o: usize, seed: u64) -> Batch {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
        let mix = DMatrix::from_fn(o, o, |i, j| if i == j { 2.0 } else { 0.3 * (i + j) as f64 / o as f64 });
        let white = Batch::from_fn(n, o, |_, _| StandardNormal.sample(&mut rng));
        white * mix.transpose() + Batch::from_fn(n, o, |_, j| j as f64)
    }

    #[test]
    fn a_linear_compressors_linear_model_is_its_own_map_with_no_remainder() {
        let y = rows(4000, 6, 1);
        let pca = Pca::fit(&y, 3).unwrap();
        let mut yhat = Batch::zeros(y.nrows(), y.ncols());
        pca.reconstruct(&y, &mut yhat);
        let lin = Linearised::fit(&y, &yhat).unwrap();
        let (p, c) = pca.linear().unwrap().affine();
        assert!((&lin.p - &p).amax() < 1e-9, "{}", (&lin.p - &p).amax());
        assert!((&lin.offset - &c).amax() < 1e-9);
        assert!(lin.noise.amax() < 1e-9);
        assert_eq!(Linearised::from_bytes(&lin.to_bytes(), 6), Some(lin.clone()));
        assert_eq!(Linearised::from_bytes(&lin.to_bytes()[8..], 6), None);
    }

    #[test]
    fn a_nonlinear_maps_remainder_is_uncorrelated_with_its_input() {
        let y = rows(4000, 5, 2);
        let yhat = y.map(|v| v + 0.2 * v * v - (0.5 * v).sin());
        let lin = Linearised::fit(&y, &yhat).unwrap();
        let mut e = yhat.clone();
        for j in 0..e.nrows() {
            let fit = &lin.p * y.row(j).transpose() + &lin.offset;
            for r in 0..e.ncols() {
                e[(j, r)] -= fit[r];
            }
        }
        let mut both = Batch::zeros(y.nrows(), 10);
        both.columns_mut(0, 5).copy_from(&y);
        both.columns_mut(5, 5).copy_from(&e);
        let cov = covariance(&both);
        assert!(
            cov.view((0, 5), (5, 5)).amax() < 1e-9,
            "Cov(y, e) = {}",
            cov.view((0, 5), (5, 5))
        );
        assert!(e.row_mean().amax() < 1e-9);
        assert!((cov.view((5, 5), (5, 5)) - &lin.noise).amax() < 1e-9);
        assert!(lin.noise.trace() > 0.01, "a nonlinear map leaves a remainder");
    }
}
