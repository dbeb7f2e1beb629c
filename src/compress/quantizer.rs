//! Quantised links: what a sensor transmits is a symbol of
//! `bits` bits per component, not a real number.
//!
//! Each component c of the transmitted vector z (the raw observation for UC,
//! the projection for PCA and the task encoder, the latent for the
//! autoencoder) is quantised by a uniform mid-rise quantiser of `2^bits`
//! levels over [mu_c - range sd_c, mu_c + range sd_c], with mu_c and sd_c
//! the component's mean and standard deviation on the training set (the
//! data the compressor is fitted on):
//!
//! ```text
//! step_c = 2 range sd_c / 2^bits
//! i      = clamp(floor((z_c + d - lo_c) / step_c), 0, 2^bits - 1)     (the symbol sent)
//! z^_c   = lo_c + (i + 1/2) step_c - d                               (what the fusion centre uses)
//! ```
//!
//! With `uniform`, d = 0. With `dithered` (subtractive dither), d is drawn
//! uniformly on [-step_c/2, step_c/2) from a stream sensor and fusion
//! centre share ([`crate::random::streams::Purpose`] `Dither`): while
//! z_c + d stays inside the range (no overload) the error z^_c - z_c is
//! then exactly uniform on [-step_c/2, step_c/2) and independent of z
//! (Schuchman 1964), so the loop stays linear-Gaussian in second moments
//! with an added noise of variance step_c^2/12 per component: what the
//! predictor and the distortion-aware filter assume
//! ([`Quantizer::noise_variance`]).

use nalgebra::DVector;

use super::entropy_coder::SymbolModel;
use super::Spread;

pub use crate::config::{QuantizerKind, MAX_BITS};

/// A fitted quantiser of one link's `dim` components.
#[derive(Clone, Debug, PartialEq)]
pub struct Quantizer {
    /// Subtractive dither?
    pub dithered: bool,
    /// Bits per component.
    pub bits: u32,
    /// Lower end of each component's range, mu_c - range sd_c.
    pub lo: Vec<f64>,
    /// Step of each component, 2 range sd_c / 2^bits (0 for a constant component).
    pub step: Vec<f64>,
    /// The clipping range, in training standard deviations either side of the mean.
    pub range: f64,
}

impl Quantizer {
    /// The quantiser of components with training means `mean` and
    /// standard deviations `sd`, `bits` bits each over `range` standard
    /// deviations either side of the mean.
    pub fn fit(mean: &[f64], sd: &[f64], bits: u32, range: f64, dithered: bool) -> Quantizer {
        assert!((1..=MAX_BITS).contains(&bits), "bits {bits} out of 1..={MAX_BITS}");
        let levels = f64::from(1u32 << bits);
        Quantizer {
            dithered,
            bits,
            lo: mean.iter().zip(sd).map(|(m, s)| m - range * s).collect(),
            step: sd.iter().map(|s| 2.0 * range * s / levels).collect(),
            range,
        }
    }

    /// The model both ends of an entropy-coded link give a symbol
    /// (`[link] coding = "entropy"`), from what they share: the component
    /// as its training distribution N(mu_c, sd_c^2), in symbol units. With
    /// v = (z_c - lo_c) / step_c ~ N(2^bits / 2, (2^bits / (2 range))^2)
    /// and the symbol floor(v + u - 1/2) for the dither uniform u (1/2
    /// undithered), the symbol is m when v + u - 1 lies in [m - 1/2, m + 1/2):
    /// a Gaussian of mean 2^bits / 2 + u - 1 over unit bins. The same for
    /// every non-constant component.
    pub fn symbol_model(&self, u: f64) -> SymbolModel {
        let levels = self.levels() as f64;
        let u = if self.dithered { u } else { 0.5 };
        SymbolModel {
            mean: levels / 2.0 + u - 1.0,
            sd: levels / (2.0 * self.range),
        }
    }

    /// The quantiser of latents spread as `spread` (the training set's).
    pub fn of_spread(spread: &Spread, bits: u32, range: f64, dithered: bool) -> Quantizer {
        Quantizer::fit(&spread.mean, &spread.sd, bits, range, dithered)
    }

    /// The number of components.
    pub fn dim(&self) -> usize {
        self.step.len()
    }

    /// The number of levels 2^bits.
    pub fn levels(&self) -> usize {
        1 << self.bits
    }

    /// The variance step_c^2 / 12 the quantisation adds to each component
    /// (exact with dither and no overload).
    pub fn noise_variance(&self) -> DVector<f64> {
        DVector::from_iterator(self.dim(), self.step.iter().map(|s| s * s / 12.0))
    }

    /// Quantises component `c` of every round in `z` in place, with the
    /// dither `dither` (uniform on [0, 1), one per round; ignored unless
    /// dithered), and counts each symbol sent in `counts` (`levels()` bins).
    #[inline]
    pub fn apply(&self, c: usize, z: &mut [f64], dither: &[f64], counts: &mut [u32]) {
        self.apply_keeping(c, z, dither, counts, None)
    }

    /// [`Quantizer::apply`], also writing each round's symbol into `symbols`
    /// when given (one per entry of `z`).
    pub fn apply_keeping(
        &self,
        c: usize,
        z: &mut [f64],
        dither: &[f64],
        counts: &mut [u32],
        mut symbols: Option<&mut [u32]>,
    ) {
        let (lo, step) = (self.lo[c], self.step[c]);
        if step <= 0.0 {
            // A constant component: its training value is sent, in one symbol.
            z.fill(lo);
            counts[0] += z.len() as u32;
            if let Some(s) = symbols {
                s.fill(0);
            }
            return;
        }
        let top = (self.levels() - 1) as f64;
        let inv = 1.0 / step;
        for (j, v) in z.iter_mut().enumerate() {
            let d = if self.dithered { (dither[j] - 0.5) * step } else { 0.0 };
            let i = ((*v + d - lo) * inv).floor().clamp(0.0, top);
            counts[i as usize] += 1;
            if let Some(s) = symbols.as_deref_mut() {
                s[j] = i as u32;
            }
            *v = lo + (i + 0.5) * step - d;
        }
    }
}

/// The empirical entropy, in bits, of a histogram of symbols: what an ideal
/// entropy coder of the component's marginal distribution spends per symbol.
pub fn entropy_bits(counts: &[u64]) -> f64 {
    let total: u64 = counts.iter().sum();
    if total == 0 {
        return 0.0;
    }
    let n = total as f64;
    counts
        .iter()
        .filter(|&&c| c > 0)
        .map(|&c| {
            let p = c as f64 / n;
            -p * p.log2()
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn uniform01(n: usize, seed: u64) -> Vec<f64> {
        // A fixed low-discrepancy sequence is enough here (no statistics on it).
        (0..n)
            .map(|j| ((j as f64 + 0.5) * 0.618_033_988_749_895 + seed as f64 * 0.1).fract())
            .collect()
    }

    #[test]
    fn uniform_quantiser_error_is_at_most_half_a_step_inside_the_range() {
        let q = Quantizer::fit(&[1.0], &[2.0], 4, 4.0, false);
        assert_eq!(q.step, vec![2.0 * 4.0 * 2.0 / 16.0]);
        let mut counts = vec![0u32; q.levels()];
        let xs: Vec<f64> = (0..1000).map(|i| -6.9 + 15.8 * i as f64 / 999.0).collect();
        let mut z = xs.clone();
        q.apply(0, &mut z, &[], &mut counts);
        for (x, v) in xs.iter().zip(&z) {
            assert!((v - x).abs() <= q.step[0] / 2.0 + 1e-12, "{x} -> {v}");
        }
        assert_eq!(counts.iter().sum::<u32>(), 1000);
        // Overload clips to the end levels.
        let mut z = vec![-100.0, 100.0];
        q.apply(0, &mut z, &[], &mut counts);
        assert_eq!(z, vec![-7.0 + 0.5, 9.0 - 0.5]);
    }

    #[test]
    fn dithered_error_is_uniform_whatever_the_input() {
        // A constant input: without dither the error is one number, with it
        // uniform on [-step/2, step/2): mean 0, variance step^2/12.
        let q = Quantizer::fit(&[0.0], &[1.0], 3, 4.0, true);
        let n = 100_000;
        let mut z = vec![0.3217; n];
        let mut counts = vec![0u32; q.levels()];
        q.apply(0, &mut z, &uniform01(n, 1), &mut counts);
        let err: Vec<f64> = z.iter().map(|v| v - 0.3217).collect();
        let mean = err.iter().sum::<f64>() / n as f64;
        let var = err.iter().map(|e| e * e).sum::<f64>() / n as f64;
        let want = q.noise_variance()[0];
        assert!(mean.abs() < 1e-3 * q.step[0], "mean {mean}");
        assert!((var - want).abs() < 1e-3 * want, "var {var} vs {want}");
        assert!(err.iter().all(|e| e.abs() <= q.step[0] / 2.0 + 1e-12));
        // Two symbols are used (the input sits between two levels).
        assert_eq!(counts.iter().filter(|&&c| c > 0).count(), 2);
    }

    #[test]
    fn a_constant_component_is_sent_exactly_in_one_symbol() {
        let q = Quantizer::fit(&[2.5], &[0.0], 8, 4.0, true);
        let mut z = vec![2.5; 10];
        let mut counts = vec![0u32; q.levels()];
        q.apply(0, &mut z, &[0.9; 10], &mut counts);
        assert_eq!(z, vec![2.5; 10]);
        assert_eq!(entropy_bits(&counts.iter().map(|&c| c as u64).collect::<Vec<_>>()), 0.0);
    }

    #[test]
    fn a_linear_encoders_spread_comes_from_the_observations_moments() {
        use crate::compress::{Compressor, Moments, Pca};
        use nalgebra::DMatrix;
        // The spread derived from the moments is the spread of the encoded set.
        let y = DMatrix::from_fn(400, 3, |j, r| {
            ((j * 7 + r * 13) % 17) as f64 + (r as f64) * (j % 5) as f64
        });
        let pca = Pca::fit(&y, 2).unwrap();
        let derived = pca.latent_spread(&Moments::of(&y)).unwrap();
        let measured = Spread::of(&pca.encode(&y));
        for (a, b) in derived.mean.iter().zip(&measured.mean) {
            assert!((a - b).abs() < 1e-9, "{a} vs {b}");
        }
        for (a, b) in derived.sd.iter().zip(&measured.sd) {
            assert!((a - b).abs() < 1e-9 * b, "{a} vs {b}");
        }
        let q = Quantizer::of_spread(&derived, 2, 3.0, false);
        assert_eq!((q.dim(), q.bits), (2, 2));
        assert!((q.step[0] - 6.0 * derived.sd[0] / 4.0).abs() < 1e-12);
    }

    #[test]
    fn entropy_of_known_histograms() {
        assert_eq!(entropy_bits(&[5, 0, 0]), 0.0);
        assert!((entropy_bits(&[1, 1, 1, 1]) - 2.0).abs() < 1e-12);
        assert!((entropy_bits(&[3, 1]) - 0.811_278_124_459_132_8).abs() < 1e-12);
        assert_eq!(entropy_bits(&[]), 0.0);
    }
}
