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

use nalgebra::DMatrix;

pub use autoencoder::{AeSettings, Autoencoder};
pub use identity::Identity;
pub use pca::Pca;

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
        crate::closed_loop::DEFAULT_CHUNK
    }
}

/// The compression methods a sweep can evaluate (`[sweep] methods`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Uncompressed: z = y, comp dim = obs dim.
    Uc,
    /// Principal component analysis.
    Pca,
    /// The autoencoder (Sec. III-C).
    Ae,
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "uc" => Ok(Method::Uc),
            "pca" => Ok(Method::Pca),
            "ae" => Ok(Method::Ae),
            _ => Err(format!("unknown method `{s}` (expected uc, pca or ae)")),
        }
    }
}

impl Method {
    /// The name used in configs and CSV files.
    pub fn name(self) -> &'static str {
        match self {
            Method::Uc => "uc",
            Method::Pca => "pca",
            Method::Ae => "ae",
        }
    }
}
