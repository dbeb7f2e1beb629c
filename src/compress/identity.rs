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

/// A sensor that sends nothing this step (dim(z^s) = 0 under a budget
/// schedule): z is empty and y^ = 0. As a linear map its encoder has no
/// rows, so the distortion-aware filter processes nothing from it and the
/// filter's gain on its rows is zero.
#[derive(Clone, Debug)]
pub struct Silent {
    dim: usize,
}

impl Silent {
    /// The silent compressor of `dim`-dimensional observations.
    pub fn new(dim: usize) -> Self {
        Silent { dim }
    }
}

impl Compressor for Silent {
    fn obs_dim(&self) -> usize {
        self.dim
    }
    fn latent_dim(&self) -> usize {
        0
    }
    fn encode(&self, y: &Batch) -> Batch {
        Batch::zeros(y.nrows(), 0)
    }
    fn decode(&self, z: &Batch) -> Batch {
        Batch::zeros(z.nrows(), self.dim)
    }
    fn reconstruct(&self, _y: &Batch, out: &mut Batch) {
        out.fill(0.0);
    }
    fn linear(&self) -> Option<LinearMap> {
        Some(LinearMap {
            encoder: DMatrix::zeros(0, self.dim),
            decoder: DMatrix::zeros(self.dim, 0),
            mean: DVector::zeros(self.dim),
        })
    }
}
