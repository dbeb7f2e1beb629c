//! PCA: mean-centred projection on the top-k eigenvectors of the sample
//! covariance, z = V'(y - mu), y^ = mu + V z (Sec. IV-B, the linear baseline).

use nalgebra::{DMatrix, DVector, SymmetricEigen};

use super::{sign_fixed, Batch, Compressor, LinearMap};
use crate::base::error::{Error, Result};
use crate::base::isa;
use crate::base::lincomb::lincomb;

/// A fitted PCA compressor.
#[derive(Clone, Debug)]
pub struct Pca {
    /// Training mean mu.
    pub mean: DVector<f64>,
    /// Principal directions V (`obs_dim x k`), orthonormal columns, largest variance first.
    pub basis: DMatrix<f64>,
    /// Variance captured by each direction (eigenvalues, descending).
    pub variances: Vec<f64>,
    projected_mean: DVector<f64>,
    /// V row-major, for the decoder's per-component sums.
    basis_rows: Vec<f64>,
}

impl Pca {
    /// Fits PCA with `k` components to the rows of `train` (`N x obs_dim`).
    ///
    /// Each component's sign is fixed so that its largest-magnitude entry is
    /// positive, so results do not flip between builds.
    pub fn fit(train: &Batch, k: usize) -> Result<Self> {
        let (n, o) = train.shape();
        if n < 2 || k == 0 || k > o {
            return Err(Error::Numerical(format!(
                "PCA needs 1 <= k <= obs dim and at least 2 samples (k = {k}, obs dim = {o}, samples = {n})"
            )));
        }
        let mean = train.row_mean().transpose();
        let mut cov = DMatrix::<f64>::zeros(o, o);
        const CHUNK: usize = 4096;
        let mut start = 0;
        while start < n {
            let len = CHUNK.min(n - start);
            let mut centred = train.rows(start, len).into_owned();
            for (r, mut col) in centred.column_iter_mut().enumerate() {
                col.add_scalar_mut(-mean[r]);
            }
            cov.gemm_tr(1.0, &centred, &centred, 1.0);
            start += len;
        }
        cov /= (n - 1) as f64;
        let cov = (&cov + cov.transpose()) * 0.5;
        let eig = SymmetricEigen::new(cov);
        let mut order: Vec<usize> = (0..o).collect();
        order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]).then(a.cmp(&b)));
        let mut basis = DMatrix::<f64>::zeros(o, k);
        let mut variances = Vec::with_capacity(k);
        for (j, &idx) in order.iter().take(k).enumerate() {
            basis.set_column(j, &sign_fixed(eig.eigenvectors.column(idx).into_owned()));
            variances.push(eig.eigenvalues[idx]);
        }
        let projected_mean = basis.transpose() * &mean;
        let basis_rows = basis.transpose().as_slice().to_vec();
        Ok(Pca {
            mean,
            basis,
            variances,
            projected_mean,
            basis_rows,
        })
    }
}

impl Compressor for Pca {
    fn obs_dim(&self) -> usize {
        self.basis.nrows()
    }
    fn latent_dim(&self) -> usize {
        self.basis.ncols()
    }
    fn encode(&self, y: &Batch) -> Batch {
        // z = (y - mu) V, row by row
        let mut z = y * &self.basis;
        for (j, mut col) in z.column_iter_mut().enumerate() {
            col.add_scalar_mut(-self.projected_mean[j]);
        }
        z
    }
    fn decode(&self, z: &Batch) -> Batch {
        let mut y = z * self.basis.transpose();
        for (r, mut col) in y.column_iter_mut().enumerate() {
            col.add_scalar_mut(self.mean[r]);
        }
        y
    }
    fn reconstruct(&self, y: &Batch, out: &mut Batch) {
        isa::dispatch!(isa::backend(), fn(pca: &Pca = self, y: &Batch = y, out: &mut Batch = out) -> () {
            pca.reconstruct_rounds(y, out)
        })
    }

    fn linear(&self) -> Option<LinearMap> {
        Some(LinearMap {
            encoder: self.basis.transpose(),
            decoder: self.basis.clone(),
            mean: self.mean.clone(),
        })
    }
}

impl Pca {
    /// Component by component over all rounds: z_j = sum_r V[r,j] y_r - (V'mu)_j,
    /// y^_r = mu_r + sum_j V[r,j] z_j.
    #[inline(always)]
    fn reconstruct_rounds(&self, y: &Batch, out: &mut Batch) {
        let n = y.nrows();
        let k = self.latent_dim();
        let mut z = vec![0.0; k * n];
        for (j, zj) in z.chunks_exact_mut(n).enumerate() {
            zj.fill(-self.projected_mean[j]);
            lincomb(zj, self.basis.column(j).as_slice(), y.as_slice(), n);
        }
        for (r, outr) in out.as_mut_slice().chunks_exact_mut(n).enumerate() {
            outr.fill(self.mean[r]);
            lincomb(outr, &self.basis_rows[r * k..(r + 1) * k], &z, n);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::random::streams::{self, Purpose};

    fn data(o: usize, n: usize) -> Batch {
        let mut rng = streams::stream(9, Purpose::TestSensor, &[0, 0]);
        let mut v = vec![0.0; o * n];
        streams::fill_normal(&mut rng, 1.0, &mut v);
        let mut y = Batch::from_column_slice(n, o, &v);
        // Anisotropic: component i scaled by (i + 1), plus an offset.
        for (i, mut col) in y.column_iter_mut().enumerate() {
            col.iter_mut().for_each(|x| *x = *x * (i + 1) as f64 + 3.0);
        }
        y
    }

    #[test]
    fn full_rank_reconstructs_exactly() {
        let y = data(6, 500);
        let pca = Pca::fit(&y, 6).unwrap();
        let mut out = Batch::zeros(500, 6);
        pca.reconstruct(&y, &mut out);
        assert!((&out - &y).amax() < 1e-10);
        let back = pca.decode(&pca.encode(&y));
        assert!((&back - &y).amax() < 1e-10);
    }

    #[test]
    fn components_are_sorted_orthonormal_and_sign_fixed() {
        let y = data(5, 4000);
        let pca = Pca::fit(&y, 3).unwrap();
        assert!(pca.variances.windows(2).all(|w| w[0] >= w[1]));
        let gram = pca.basis.transpose() * &pca.basis;
        assert!((gram - DMatrix::<f64>::identity(3, 3)).amax() < 1e-12);
        for col in pca.basis.column_iter() {
            let pivot = col
                .iter()
                .copied()
                .fold(0.0f64, |m, x| if x.abs() > m.abs() { x } else { m });
            assert!(pivot > 0.0);
        }
        // The largest-variance direction is the last coordinate (scale 5).
        assert!(pca.basis[(4, 0)] > 0.99);
        assert!((pca.variances[0] - 25.0).abs() < 2.5);
    }
}
