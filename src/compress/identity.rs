//! UC: the uncompressed case, z = y (its comp dim equals its obs dim).

use nalgebra::{DMatrix, DVector};

use super::{Batch, Compressor, LinearMap};

/// The identity compressor.
#[derive(Clone, Debug)]
pub struct Identity {
    dim: usize,
}

impl Identity {
    /// Identity on `dim`-dimensional observations.
    pub fn new(dim: usize) -> Self {
        Identity { dim }
    }
}

impl Compressor for Identity {
    fn obs_dim(&self) -> usize {
        self.dim
    }
    fn latent_dim(&self) -> usize {
        self.dim
    }
    fn encode(&self, y: &Batch) -> Batch {
        y.clone()
    }
    fn decode(&self, z: &Batch) -> Batch {
        z.clone()
    }
    fn reconstruct(&self, y: &Batch, out: &mut Batch) {
        out.copy_from(y);
    }
    fn is_identity(&self) -> bool {
        true
    }
    fn linear(&self) -> Option<LinearMap> {
        Some(LinearMap {
            encoder: DMatrix::identity(self.dim, self.dim),
            decoder: DMatrix::identity(self.dim, self.dim),
            mean: DVector::zeros(self.dim),
        })
    }
}
