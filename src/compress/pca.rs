//! PCA: mean-centred projection on the top-k eigenvectors of the sample
//! covariance, z = V'(y - mu), y^ = mu + V z (Sec. IV-B, the linear baseline).

use nalgebra::{DMatrix, DVector, SymmetricEigen};

use super::{Batch, Compressor};
use crate::error::{Error, Result};

/// A fitted PCA compressor.
#[derive(Clone, Debug)]
pub struct Pca {
    /// Training mean mu.
    pub mean: DVector<f64>,
    /// Principal directions V (`obs_dim x k`), orthonormal columns, largest variance first.
    pub basis: DMatrix<f64>,
    /// Variance captured by each direction (eigenvalues, descending).
    pub variances: Vec<f64>,
    basis_t: DMatrix<f64>,
    projected_mean: DVector<f64>,
}

impl Pca {
    /// Fits PCA with `k` components to the columns of `train` (`obs_dim x N`).
    ///
    /// Each component's sign is fixed so that its largest-magnitude entry is
    /// positive, so results do not flip between builds.
    pub fn fit(train: &Batch, k: usize) -> Result<Self> {
        let (o, n) = train.shape();
        if n < 2 || k == 0 || k > o {
            return Err(Error::Numerical(format!(
                "PCA needs 1 <= k <= obs dim and at least 2 samples (k = {k}, obs dim = {o}, samples = {n})"
            )));
        }
        let mean = train.column_mean();
        let mut cov = DMatrix::<f64>::zeros(o, o);
        const CHUNK: usize = 4096;
        let mut start = 0;
        while start < n {
            let len = CHUNK.min(n - start);
            let mut centred = train.columns(start, len).into_owned();
            for mut col in centred.column_iter_mut() {
                col -= &mean;
            }
            cov.gemm(1.0, &centred, &centred.transpose(), 1.0);
            start += len;
        }
        cov /= (n - 1) as f64;
        let eig = SymmetricEigen::new(cov);
        let mut order: Vec<usize> = (0..o).collect();
        order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]).then(a.cmp(&b)));
        let mut basis = DMatrix::<f64>::zeros(o, k);
        let mut variances = Vec::with_capacity(k);
        for (j, &idx) in order.iter().take(k).enumerate() {
            let mut v = eig.eigenvectors.column(idx).into_owned();
            let pivot = v.iter().copied().fold(0.0f64, |m, x| if x.abs() > m.abs() { x } else { m });
            if pivot < 0.0 {
                v = -v;
            }
            basis.set_column(j, &v);
            variances.push(eig.eigenvalues[idx]);
        }
        Ok(Self::from_parts(mean, basis, variances))
    }

    fn from_parts(mean: DVector<f64>, basis: DMatrix<f64>, variances: Vec<f64>) -> Self {
        let basis_t = basis.transpose();
        let projected_mean = &basis_t * &mean;
        Pca {
            mean,
            basis,
            variances,
            basis_t,
            projected_mean,
        }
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
        let mut z = &self.basis_t * y;
        for mut col in z.column_iter_mut() {
            col -= &self.projected_mean;
        }
        z
    }
    fn decode(&self, z: &Batch) -> Batch {
        let mut y = &self.basis * z;
        for mut col in y.column_iter_mut() {
            col += &self.mean;
        }
        y
    }
    fn reconstruct(&self, y: &Batch, out: &mut Batch) {
        // Column by column, without temporaries: z = V'y - V'mu, y^ = mu + V z.
        let o = self.obs_dim();
        let v = self.basis.as_slice();
        let mut z = vec![0.0; self.latent_dim()];
        for (yc, oc) in y.as_slice().chunks_exact(o).zip(out.as_mut_slice().chunks_exact_mut(o)) {
            for (j, zj) in z.iter_mut().enumerate() {
                *zj = dot(&v[j * o..(j + 1) * o], yc) - self.projected_mean[j];
            }
            oc.copy_from_slice(self.mean.as_slice());
            for (j, &zj) in z.iter().enumerate() {
                for (oi, vi) in oc.iter_mut().zip(&v[j * o..(j + 1) * o]) {
                    *oi += zj * vi;
                }
            }
        }
    }
}

/// Dot product with four partial sums, so that it vectorises.
#[inline(always)]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ca.remainder().iter().zip(cb.remainder()).map(|(x, y)| x * y).sum();
    for (x, y) in ca.zip(cb) {
        for i in 0..4 {
            acc[i] += x[i] * y[i];
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::streams::{self, Purpose};

    fn data(o: usize, n: usize) -> Batch {
        let mut rng = streams::stream(9, Purpose::TestSensor, &[0, 0]);
        let mut v = vec![0.0; o * n];
        streams::fill_normal(&mut rng, 1.0, &mut v);
        let mut y = Batch::from_column_slice(o, n, &v);
        // Anisotropic: component i scaled by (i + 1), plus an offset.
        for (i, mut row) in y.row_iter_mut().enumerate() {
            row.iter_mut().for_each(|x| *x = *x * (i + 1) as f64 + 3.0);
        }
        y
    }

    #[test]
    fn full_rank_reconstructs_exactly() {
        let y = data(6, 500);
        let pca = Pca::fit(&y, 6).unwrap();
        let mut out = Batch::zeros(6, 500);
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
            let pivot = col.iter().copied().fold(0.0f64, |m, x| if x.abs() > m.abs() { x } else { m });
            assert!(pivot > 0.0);
        }
        // The largest-variance direction is the last coordinate (scale 5).
        assert!(pca.basis[(4, 0)] > 0.99);
        assert!((pca.variances[0] - 25.0).abs() < 2.5);
    }
}
