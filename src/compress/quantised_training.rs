//! The link's quantiser inside autoencoder training
//! (`[autoencoder] quantizer_training`).
//!
//! A model trained on real latents meets the quantiser only at evaluation,
//! where its decoder sees latents it never saw in training. Two standard
//! ways put the quantiser into the training loop, both on the link's own
//! bits and range:
//!
//! - `noise`: the latent z of each batch gets additive noise
//!   u step_c, u uniform on [-1/2, 1/2), with step_c = 2 range sd_c / 2^bits
//!   and sd_c the batch's standard deviation of component c. With a
//!   dithered link and no overload this is the quantisation error's exact
//!   distribution (uniform, independent of z: Schuchman's condition). The
//!   gradient flows through sd_c as through z: a latent whose spread is
//!   inflated by a few large values (which widens the link's range and so
//!   its step) is penalised for it. (With sd_c held constant in the
//!   backward pass, the training loss of Fig. 3's k = 3 model at 3 bits
//!   rose from 0.67 to 1.00 over the first three epochs.)
//! - `straight-through`: the forward pass sends z through the link's
//!   quantiser ([`Quantizer`], fitted on the batch's mean and sd, with
//!   dither when the link has it); the backward pass treats the rounding
//!   as the identity (Bengio et al. 2013), the batch's sd again not.
//!
//! Both are one form: the latent sent is z + e sd(z), with e the
//! perturbation in units of each component's batch sd ([`LinkModel::noise`],
//! [`LinkModel::straight_through`]), a constant of the batch's graph, and
//! sd(z) differentiable. The step follows the latent's spread batch by
//! batch, so the network cannot outgrow the noise by scaling its latent
//! up: the ratio sd / step is fixed by the bits.

use rand_distr::{Distribution, Uniform};

use super::quantizer::Quantizer;
use crate::random::streams::Stream;

pub use crate::config::QuantizerTraining;

/// The quantised link a model is trained for: the point's bits per
/// component and the `[link]` range and dither.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkModel {
    /// Bits per latent component.
    pub bits: u32,
    /// Clipping range, in standard deviations either side of the mean.
    pub range: f64,
    /// Subtractive dither?
    pub dithered: bool,
}

impl LinkModel {
    /// The quantiser's step per standard deviation of a component, 2 range / 2^bits.
    pub fn step_per_sd(&self) -> f64 {
        2.0 * self.range / f64::from(1u32 << self.bits)
    }

    /// The `noise` perturbation of `len` latent values, in units of their
    /// component's sd: u step / sd = u 2 range / 2^bits, u uniform on [-1/2, 1/2).
    pub fn noise(&self, len: usize, rng: &mut Stream) -> Vec<f32> {
        let u = Uniform::new(-0.5f64, 0.5).expect("valid bounds");
        let width = self.step_per_sd();
        (0..len).map(|_| (u.sample(rng) * width) as f32).collect()
    }

    /// The link's quantiser of the `n x k` latents `z` (row-major): fitted
    /// on their own means and standard deviations (sample, n - 1).
    pub fn quantizer(&self, z: &[f32], k: usize) -> Quantizer {
        let n = z.len() / k;
        let mut mean = vec![0.0f64; k];
        for row in z.chunks_exact(k) {
            for (m, &v) in mean.iter_mut().zip(row) {
                *m += f64::from(v);
            }
        }
        mean.iter_mut().for_each(|m| *m /= n as f64);
        let mut var = vec![0.0f64; k];
        for row in z.chunks_exact(k) {
            for ((s, &v), m) in var.iter_mut().zip(row).zip(&mean) {
                *s += (f64::from(v) - m).powi(2);
            }
        }
        let sd: Vec<f64> = var.iter().map(|s| (s / (n.max(2) - 1) as f64).sqrt()).collect();
        Quantizer::fit(&mean, &sd, self.bits, self.range, self.dithered)
    }

    /// What the link does to the `n x k` latents `z` (row-major): quantised
    /// in place by [`LinkModel::quantizer`] of `z`, with dither drawn from `rng`.
    pub fn quantise(&self, z: &mut [f32], k: usize, rng: &mut Stream) {
        Self::quantise_with(&self.quantizer(z, k), z, k, rng);
    }

    /// `z` (`n x k`, row-major) quantised in place by `q`, with dither drawn from `rng`.
    fn quantise_with(q: &Quantizer, z: &mut [f32], k: usize, rng: &mut Stream) {
        let n = z.len() / k;
        let u = Uniform::new(0.0f64, 1.0).expect("valid bounds");
        let mut counts = vec![0u32; q.levels()];
        for c in 0..k {
            let mut col: Vec<f64> = (0..n).map(|j| f64::from(z[j * k + c])).collect();
            let dither: Vec<f64> = (0..if q.dithered { n } else { 0 }).map(|_| u.sample(rng)).collect();
            q.apply(c, &mut col, &dither, &mut counts);
            for (j, v) in col.into_iter().enumerate() {
                z[j * k + c] = v as f32;
            }
        }
    }

    /// The `straight-through` perturbation of the `n x k` latents `z`
    /// (row-major), in units of each component's sd: (Q(z) - z) / sd, with
    /// Q the link's quantiser of z (0 for a constant component).
    pub fn straight_through(&self, z: &[f32], k: usize, rng: &mut Stream) -> Vec<f32> {
        let q = self.quantizer(z, k);
        let per_sd = self.step_per_sd();
        let mut sent = z.to_vec();
        Self::quantise_with(&q, &mut sent, k, rng);
        sent.iter()
            .zip(z)
            .enumerate()
            .map(|(i, (a, b))| {
                let sd = q.step[i % k] / per_sd;
                if sd > 0.0 {
                    ((f64::from(*a) - f64::from(*b)) / sd) as f32
                } else {
                    0.0
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::random::streams::{stream, Purpose};

    /// 4000 rows of two components with sds 1 and 10, row-major.
    fn latents() -> Vec<f32> {
        let mut rng = stream(3, Purpose::TestProcess, &[]);
        let u = Uniform::new(-1.0f32, 1.0).unwrap();
        (0..4000)
            .flat_map(|_| {
                let a = u.sample(&mut rng) * 3f32.sqrt();
                let b = 5.0 + 10.0 * u.sample(&mut rng) * 3f32.sqrt();
                [a, b]
            })
            .collect()
    }

    fn variance(v: impl Iterator<Item = f64>) -> f64 {
        let v: Vec<f64> = v.collect();
        let m = v.iter().sum::<f64>() / v.len() as f64;
        v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64
    }

    #[test]
    fn noise_is_one_step_wide_and_the_step_follows_the_spread() {
        let link = LinkModel {
            bits: 3,
            range: 4.0,
            dithered: true,
        };
        let z = latents();
        let q = link.quantizer(&z, 2);
        assert_eq!(link.step_per_sd(), 1.0);
        assert!((q.step[0] - 1.0).abs() < 0.03, "{:?}", q.step);
        assert!((q.step[1] - 10.0).abs() < 0.3, "{:?}", q.step);
        let mut rng = stream(1, Purpose::ModelQuantizer, &[]);
        // Times sd, one step wide: component 1's noise is 10 times component 0's.
        let u = link.noise(4000, &mut rng);
        assert!(u.iter().all(|v| (-0.5..0.5).contains(v)));
        // 4000 draws: the variance's relative standard error is about 2%.
        let var = variance(u.iter().map(|&v| f64::from(v)));
        assert!((var - 1.0 / 12.0).abs() < 0.08 / 12.0, "{var}");
    }

    #[test]
    fn straight_through_sends_the_links_levels() {
        // Uniform latents span +-sqrt(3) sd; a range of 3 sd plus half a
        // step of dither (0.75 sd at 2 bits) never overloads.
        for dithered in [false, true] {
            let link = LinkModel {
                bits: 2,
                range: 3.0,
                dithered,
            };
            let z = latents();
            let q = link.quantizer(&z, 2);
            let mut rng = stream(1, Purpose::ModelQuantizer, &[]);
            // In units of sd; times sd, the quantisation error.
            let sd = |c: usize| q.step[c] / link.step_per_sd();
            let d: Vec<f32> = link
                .straight_through(&z, 2, &mut rng)
                .iter()
                .enumerate()
                .map(|(i, e)| e * sd(i % 2) as f32)
                .collect();
            for c in 0..2 {
                let err = || d.iter().skip(c).step_by(2).map(|&v| f64::from(v));
                assert!(
                    err().all(|e| e.abs() <= q.step[c] / 2.0 * (1.0 + 1e-5)),
                    "dithered {dithered}"
                );
                if dithered {
                    // Subtractive dither: the error is uniform on one step.
                    let want = q.step[c] * q.step[c] / 12.0;
                    assert!((variance(err()) - want).abs() < 0.08 * want, "component {c}");
                }
            }
            if !dithered {
                // Without dither every value sent is one of the 4 levels.
                for (i, (a, b)) in z.iter().zip(&d).enumerate() {
                    let c = i % 2;
                    let level = (f64::from(a + b) - q.lo[c]) / q.step[c] - 0.5;
                    assert!((level - level.round()).abs() < 1e-3, "{} is not a level", a + b);
                    assert!((0.0..=3.0).contains(&level.round()));
                }
            }
        }
    }
}
