//! The task-driven loss of a task-trained autoencoder (`[autoencoder] loss
//! = "state" | "control"`), the paper's future work ("task-driven losses
//! tied to estimation or control objectives", Sec. VI).
//!
//! Each training observation y_i was recorded in the uncompressed loop with
//! the filter's gain block G_i on it and the posterior error e_i = x^_{t|t} - x_t
//! it led to ([`Targets`]). Decoded with error d_i = y^_i - y_i, the same
//! one-step update from the same prior, gain held fixed per sample, would
//! have left the error e_i + G_i d_i; the loss is its weighted square,
//! mean_i (e_i + G_i d_i)' W (e_i + G_i d_i), differentiable in d_i, with
//! W = I (`state`, L2) or W = K'(B'PB + R_goal)K (`control`, L3, as the
//! linear task encoder weighs it). Written with W = V'V (V the `q x N_x`
//! square root), it is mean_i ||f_i + M_i d_i||^2, f_i = V e_i,
//! M_i = V G_i, computed here once per sample.

use burn::prelude::*;
use nalgebra::DMatrix;

use crate::compress::Targets;
pub use crate::config::AeLoss;

/// The task loss of one sensor's training set, prepared for training: per
/// sample, f_i (`q` values) and M_i (`q x o`, in the standardised units the
/// network sees: G_i times each component's scale).
pub struct TaskLoss {
    q: usize,
    o: usize,
    f: Vec<f32>,
    m: Vec<f32>,
}

impl TaskLoss {
    /// Prepares the loss of `targets` (`n` samples of obs dim `o`) with
    /// weight `w`, for observations standardised by `scale`.
    pub fn new(targets: &Targets, w: &DMatrix<f64>, scale: &[f64]) -> Self {
        let o = scale.len();
        let nx = w.nrows();
        let n = targets.errors.len() / nx;
        let v = square_root(w);
        let q = v.len();
        let mut f = vec![0.0f32; n * q];
        let mut m = vec![0.0f32; n * q * o];
        for i in 0..n {
            let e = &targets.errors[i * nx..(i + 1) * nx];
            let g = &targets.gains[i * nx * o..(i + 1) * nx * o];
            for (a, row) in v.iter().enumerate() {
                f[i * q + a] = (0..nx).map(|k| row[k] * e[k]).sum::<f64>() as f32;
                for r in 0..o {
                    let vg: f64 = (0..nx).map(|k| row[k] * g[k * o + r]).sum();
                    m[(i * q + a) * o + r] = (vg * scale[r]) as f32;
                }
            }
        }
        TaskLoss { q, o, f, m }
    }

    /// The loss of a batch (rows `idx` of the training set): `d` holds the
    /// standardised reconstruction errors (`len x o`).
    pub fn batch(&self, idx: &[usize], d: Tensor<2>, device: &Device) -> Tensor<1> {
        let (q, o, b) = (self.q, self.o, idx.len());
        let mut total: Option<Tensor<1>> = None;
        for a in 0..q {
            let m: Vec<f32> = idx
                .iter()
                .flat_map(|&i| self.m[(i * q + a) * o..(i * q + a + 1) * o].iter().copied())
                .collect();
            let f: Vec<f32> = idx.iter().map(|&i| self.f[i * q + a]).collect();
            let m = Tensor::<2>::from_data(TensorData::new(m, [b, o]), device);
            let f = Tensor::<2>::from_data(TensorData::new(f, [b, 1]), device);
            let r = (m * d.clone()).sum_dim(1) + f;
            let term = (r.clone() * r).mean();
            total = Some(match total {
                None => term,
                Some(t) => t + term,
            });
        }
        total.expect("the weight has rank at least 1")
    }

    /// The loss of the rows `idx` given their standardised errors `d`
    /// (`idx.len() x o`, row-major), in f64 (validation).
    pub fn value(&self, idx: &[usize], d: &[f32]) -> f64 {
        let (q, o) = (self.q, self.o);
        let mut total = 0.0;
        for (row, &i) in idx.iter().enumerate() {
            let di = &d[row * o..(row + 1) * o];
            for a in 0..q {
                let mi = &self.m[(i * q + a) * o..(i * q + a + 1) * o];
                let r = self.f[i * q + a] as f64 + mi.iter().zip(di).map(|(x, y)| *x as f64 * *y as f64).sum::<f64>();
                total += r * r;
            }
        }
        total / idx.len().max(1) as f64
    }

    /// The loss of the uncompressed observations (d = 0) on the rows `idx`:
    /// mean_i ||f_i||^2, the uncompressed filter's own weighted error. Not a
    /// floor: a code that biases y^ against the filter's error goes below it.
    pub fn uncompressed(&self, idx: &[usize]) -> f64 {
        let q = self.q;
        idx.iter()
            .map(|&i| {
                self.f[i * q..(i + 1) * q]
                    .iter()
                    .map(|&v| (v as f64) * (v as f64))
                    .sum::<f64>()
            })
            .sum::<f64>()
            / idx.len().max(1) as f64
    }
}

/// The rows of V with W = V'V: sqrt(lambda) times each eigenvector of the
/// symmetric `w` whose eigenvalue is above 1e-12 of the largest (K'(...)K
/// has rank N_u, so `control` has 2 rows).
fn square_root(w: &DMatrix<f64>) -> Vec<Vec<f64>> {
    let eig = w.clone().symmetric_eigen();
    let top = eig.eigenvalues.iter().copied().fold(0.0, f64::max);
    (0..w.nrows())
        .filter(|&i| eig.eigenvalues[i] > 1e-12 * top)
        .map(|i| {
            let s = eig.eigenvalues[i].sqrt();
            (0..w.nrows()).map(|k| s * eig.eigenvectors[(k, i)]).collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_square_root_reproduces_the_weight() {
        let a = nalgebra::Matrix2x4::new(1.0, 0.5, -0.2, 0.3, 0.0, 2.0, 0.1, -1.0);
        let w = DMatrix::from_column_slice(4, 4, (a.transpose() * a).as_slice());
        let v = square_root(&w);
        assert_eq!(v.len(), 2, "rank 2");
        let back = DMatrix::from_fn(4, 4, |i, j| v.iter().map(|r| r[i] * r[j]).sum());
        assert!((back - &w).norm() < 1e-12 * w.norm());
    }

    #[test]
    fn the_loss_is_the_weighted_one_step_error() {
        // One sample, obs dim 2, W = I: loss = ||e + G (scale d)||^2.
        let targets = Targets {
            gains: vec![1.0, 0.0, 0.0, 2.0, 0.5, 0.5, 0.0, 0.0],
            errors: vec![0.1, -0.2, 0.3, 0.0],
        };
        let loss = TaskLoss::new(&targets, &DMatrix::identity(4, 4), &[2.0, 2.0]);
        let d = [0.25f32, -0.5];
        // G scale d = [0.5, -2.0, -0.25, 0]; e + that = [0.6, -2.2, 0.05, 0].
        let want = 0.36 + 4.84 + 0.0025;
        assert!((loss.value(&[0], &d) - want).abs() < 1e-6, "{}", loss.value(&[0], &d));
        assert!((loss.uncompressed(&[0]) - 0.14).abs() < 1e-6);
        let device = crate::compress::autoencoder::cpu_device();
        let t = Tensor::<2>::from_data(TensorData::new(d.to_vec(), [1, 2]), &device);
        let got = loss.batch(&[0], t, &device).into_scalar::<f32>() as f64;
        assert!((got - want).abs() < 1e-5, "{got}");
    }
}
