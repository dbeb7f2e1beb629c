//! Entropy coding of a link's symbols: a range coder (constriction, the
//! `DefaultRangeEncoder`: 32-bit words, 24-bit probabilities) with a model
//! both ends compute from what they share, so that the bits counted are
//! those of a stream a real link would carry.
//!
//! Every symbol's model is a Gaussian N(mean, sd^2) in units of the
//! quantiser's step, integrated over the bins [m - 1/2, m + 1/2) of a finite
//! support (the tails go to the end symbols; every symbol of the support
//! keeps a probability of at least 2^-24, constriction's leaky quantiser).
//! Each round is one stream, sealed at its end: the count is the sealed
//! stream's length in 32-bit words, seal included.

use constriction::stream::model::DefaultLeakyQuantizer;
use constriction::stream::queue::{DefaultRangeDecoder, DefaultRangeEncoder};
use constriction::stream::{Decode, Encode};
use probability::distribution::Gaussian;

use crate::base::error::{Error, Result};

/// The smallest standard deviation a symbol's model is given (in steps):
/// below it the Gaussian puts all its mass on one bin anyway.
const MIN_SD: f64 = 1e-6;

/// One symbol's model: a Gaussian of `mean` and standard deviation `sd`,
/// in units of the quantiser's step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SymbolModel {
    /// Mean, in steps.
    pub mean: f64,
    /// Standard deviation, in steps.
    pub sd: f64,
}

impl SymbolModel {
    fn gaussian(self) -> Gaussian {
        Gaussian::new(self.mean, self.sd.max(MIN_SD))
    }
}

/// The encoder of one stream of symbols in `lo..=hi`.
pub struct StreamEncoder {
    coder: DefaultRangeEncoder,
    quantizer: DefaultLeakyQuantizer<f64, i32>,
}

impl StreamEncoder {
    /// An empty stream of symbols in `lo..=hi` (`lo < hi`).
    pub fn new(lo: i32, hi: i32) -> Self {
        StreamEncoder {
            coder: DefaultRangeEncoder::new(),
            quantizer: DefaultLeakyQuantizer::new(lo..=hi),
        }
    }

    /// Appends `symbol` (inside the support) coded with `model`.
    pub fn push(&mut self, symbol: i32, model: SymbolModel) {
        self.coder
            .encode_symbol(symbol, self.quantizer.quantize(model.gaussian()))
            .expect("a symbol inside the support has a nonzero probability");
    }

    /// The stream's length in bits, sealed (a multiple of 32; 0 if empty).
    pub fn bits(&self) -> u64 {
        self.coder.num_bits() as u64
    }

    /// The sealed stream.
    pub fn finish(self) -> Vec<u32> {
        self.coder.into_compressed().expect("a Vec backend does not fail")
    }
}

/// Decodes the stream `words` of symbols in `lo..=hi`, one per model of
/// `models`, in order.
pub fn decode(words: Vec<u32>, lo: i32, hi: i32, models: impl IntoIterator<Item = SymbolModel>) -> Result<Vec<i32>> {
    let quantizer = DefaultLeakyQuantizer::<f64, i32>::new(lo..=hi);
    let mut decoder = DefaultRangeDecoder::from_compressed(words)
        .map_err(|_| Error::Numerical("entropy decoder: the stream is not a sealed range-coder stream".into()))?;
    models
        .into_iter()
        .map(|m| {
            decoder
                .decode_symbol(quantizer.quantize(m.gaussian()))
                .map_err(|e| Error::Numerical(format!("entropy decoder: {e:?}")))
        })
        .collect()
}

/// The information content -log2 p(symbol) of `symbol` under `model` over
/// `lo..=hi`, as the coder's fixed-point model assigns it (the stream's
/// length is their sum plus at most the seal).
pub fn information_bits(symbol: i32, model: SymbolModel, lo: i32, hi: i32) -> f64 {
    use constriction::stream::model::EncoderModel;
    let quantizer = DefaultLeakyQuantizer::<f64, i32>::new(lo..=hi);
    let (_, p) = quantizer
        .quantize(model.gaussian())
        .left_cumulative_and_probability(symbol)
        .expect("a symbol inside the support");
    24.0 - f64::from(p.get()).log2()
}

/// The streams of a chunk of rounds over one support `lo..=hi`: each
/// round's symbols and their models, kept in order, then coded as one
/// sealed stream per round, decoded and compared with the symbols sent.
pub struct RoundStreams {
    lo: i32,
    hi: i32,
    symbols: Vec<Vec<i32>>,
    models: Vec<Vec<SymbolModel>>,
}

impl RoundStreams {
    /// `rounds` empty streams over `lo..=hi`, room for `per_round` symbols each.
    pub fn new(rounds: usize, per_round: usize, lo: i32, hi: i32) -> Self {
        RoundStreams {
            lo,
            hi,
            symbols: vec![Vec::with_capacity(per_round); rounds],
            models: vec![Vec::with_capacity(per_round); rounds],
        }
    }

    /// Appends `symbol`, to be coded with `model`, to round `round`'s stream.
    #[inline]
    pub fn push(&mut self, round: usize, symbol: i32, model: SymbolModel) {
        self.symbols[round].push(symbol);
        self.models[round].push(model);
    }

    /// Codes every round's stream: the total length in bits (seals
    /// included), and the number of rounds whose stream did not decode to
    /// the symbols sent.
    pub fn finish(self) -> (u64, usize) {
        let (mut bits, mut mismatched) = (0, 0);
        for (symbols, models) in self.symbols.iter().zip(self.models) {
            let mut enc = StreamEncoder::new(self.lo, self.hi);
            for (&s, &m) in symbols.iter().zip(&models) {
                enc.push(s, m);
            }
            bits += enc.bits();
            if decode(enc.finish(), self.lo, self.hi, models).map_or(true, |d| &d != symbols) {
                mismatched += 1;
            }
        }
        (bits, mismatched)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A reproducible sequence of symbols from a Gaussian of `sd` steps,
    /// shifted by a dither, and their models.
    fn stream(count: usize, sd: f64) -> (Vec<i32>, Vec<SymbolModel>) {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut uniform = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..count)
            .map(|_| {
                // Box-Muller from two uniforms: a test-only normal.
                let (u1, u2) = (uniform().max(1e-300), uniform());
                let z = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos() * sd;
                let d = uniform() - 0.5;
                let model = SymbolModel { mean: d, sd };
                (((z + d).round() as i32).clamp(-64, 64), model)
            })
            .unzip()
    }

    #[test]
    fn streams_decode_to_the_symbols_sent() {
        for sd in [0.05, 0.4, 1.0, 3.0, 20.0] {
            let (symbols, models) = stream(5000, sd);
            let mut enc = StreamEncoder::new(-64, 64);
            for (&s, &m) in symbols.iter().zip(&models) {
                enc.push(s, m);
            }
            let bits = enc.bits();
            let words = enc.finish();
            assert_eq!(bits, 32 * words.len() as u64);
            assert_eq!(decode(words, -64, 64, models).unwrap(), symbols, "sd {sd}");
        }
    }

    #[test]
    fn the_stream_is_its_symbols_information_plus_at_most_the_seal() {
        for sd in [0.3, 2.0] {
            let (symbols, models) = stream(20_000, sd);
            let mut enc = StreamEncoder::new(-64, 64);
            let mut info = 0.0;
            for (&s, &m) in symbols.iter().zip(&models) {
                enc.push(s, m);
                info += information_bits(s, m, -64, 64);
            }
            let bits = enc.bits() as f64;
            assert!(
                bits >= info - 1.0 && bits <= info + 96.0,
                "sd {sd}: {bits} bits, {info} information"
            );
            // The dithered quantiser's entropy per symbol, I(X; X + U), lies
            // between the Gaussian capacity ½ log2(1 + 12 sd^2) and it plus
            // the space-filling loss ½ log2(2 pi e / 12) = 0.254 bits.
            let per = bits / symbols.len() as f64;
            let capacity = 0.5 * (1.0 + 12.0 * sd * sd).log2();
            assert!(
                per > capacity - 0.01 && per < capacity + 0.254 + 0.02,
                "sd {sd}: {per} vs {capacity}"
            );
        }
    }

    #[test]
    fn round_streams_code_each_round_alone() {
        // Two rounds coded together equal each coded in a stream of its own.
        let (a, ma) = stream(300, 1.5);
        let (b, mb) = stream(700, 0.2);
        let mut both = RoundStreams::new(2, 700, -64, 64);
        let mut alone = [RoundStreams::new(1, 300, -64, 64), RoundStreams::new(1, 700, -64, 64)];
        for (round, (symbols, models)) in [(&a, &ma), (&b, &mb)].into_iter().enumerate() {
            for (&s, &m) in symbols.iter().zip(models) {
                both.push(round, s, m);
                alone[round].push(0, s, m);
            }
        }
        let [first, second] = alone.map(RoundStreams::finish);
        assert_eq!(both.finish(), (first.0 + second.0, 0));
        assert!(first.0 > 0 && second.0 > 0);
    }

    #[test]
    fn a_damaged_stream_does_not_decode_to_the_symbols_sent() {
        let (symbols, models) = stream(500, 2.0);
        let mut enc = StreamEncoder::new(-64, 64);
        for (&s, &m) in symbols.iter().zip(&models) {
            enc.push(s, m);
        }
        let mut words = enc.finish();
        words[3] ^= 0x0400_0000;
        let decoded = decode(words, -64, 64, models);
        assert!(decoded.map_or(true, |d| d != symbols));
    }
}
