//! Random streams: one master seed, one independent stream per consumer.
//!
//! Every consumer of randomness (the draw of C^s, the process noise of a
//! round, the sensor noise of a round, ...) gets its own generator seeded
//! from (master seed, purpose, owner indices). Results therefore depend
//! neither on rayon's scheduling nor on how rounds are chunked, and round i
//! of the test set sees the same noise whichever method, comp dim or mode is
//! evaluated (common random numbers, so rows compare as paired differences).
//!
//! The generator is xoshiro256++ from `rand_xoshiro`, pinned to an exact
//! version together with `rand_distr` (the ziggurat normal sampler), so the
//! rows `isac` writes are stable across builds. It was chosen over ChaCha8
//! because it draws normals 1.6x faster here (336 vs 215 M/s on one core),
//! and the closed loop spends most of its time drawing noise.

use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rand_xoshiro::Xoshiro256PlusPlus;

/// Which generator draws the loop's per-step noise (`[simulation] generator`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Generator {
    /// One xoshiro256++ stream per round and consumer, rand_distr's
    /// ziggurat; every step draws each sensor's full row count, so that
    /// noise is nested across obs dims (the rows of isac 0.1 before the
    /// counter-based default).
    Xoshiro,
    /// Counter-based: the normal of (key, round, step, component) is a pure
    /// function of them ([`crate::random::noise`], Philox4x32-10 and a
    /// ziggurat), drawn for all rounds of a chunk at once in SIMD lanes, and
    /// only for the components a point uses. The default.
    #[default]
    Philox,
}

/// The generator type used everywhere.
pub type Stream = Xoshiro256PlusPlus;

/// What a stream is for; part of its seed, so streams of different purposes never coincide.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u64)]
pub enum Purpose {
    /// Entries of a sensor's observation matrix C^s (owner: sensor index).
    ObservationMatrix = 1,
    /// Process noise v_t of a training round (owner: round index).
    TrainProcess = 2,
    /// Sensor noise w_t^s of a training round (owners: sensor index, round index).
    TrainSensor = 3,
    /// Process noise v_t of a test round (owner: round index).
    TestProcess = 4,
    /// Sensor noise w_t^s of a test round (owners: sensor index, round index).
    TestSensor = 5,
    /// Neural-network weight initialisation (owner: model key hash).
    ModelInit = 6,
    /// Training-set shuffling and validation split (owner: model key hash).
    ModelShuffle = 7,
    /// Master seed of one point's test streams when `[simulation]
    /// common_noise = false` (owner: hash of the point's identity).
    PointStreams = 8,
    /// Process noise v_t of a selection round (owner: round index).
    SelectionProcess = 9,
    /// Sensor noise w_t^s of a selection round (owners: sensor index, round index).
    SelectionSensor = 10,
    /// Subtractive dither of a quantised link, shared by sensor and fusion
    /// centre (owners: data set (0 train, 1 test, 2 selection), sensor index;
    /// counter-based: (round, step, component)).
    Dither = 11,
    /// The Markov budget channel of a time-varying budget (no owners: one
    /// path per run, common to every method and policy).
    BudgetChannel = 12,
    /// The noise or dither of a link's quantiser inside autoencoder
    /// training (owner: none; seeded from the model's seed).
    ModelQuantizer = 13,
    /// The losses and delays of a link's packets (owners: data set (0
    /// train, 1 test, 2 selection), sensor index; counter-based: (round, step)).
    Channel = 14,
}

/// SplitMix64 finaliser: a bijective mixer with good avalanche.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The 64-bit seed of the stream for (master seed, purpose, owners).
pub fn derive_seed(seed: u64, purpose: Purpose, owners: &[u64]) -> u64 {
    let mut h = mix(seed ^ mix(purpose as u64));
    for &o in owners {
        h = mix(h ^ mix(o.wrapping_add(0xA5A5_A5A5)));
    }
    h
}

/// A fresh generator for (master seed, purpose, owners).
pub fn stream(seed: u64, purpose: Purpose, owners: &[u64]) -> Stream {
    Stream::seed_from_u64(derive_seed(seed, purpose, owners))
}

/// Fills `out` with independent N(0, scale^2) draws.
#[inline(always)]
pub fn fill_normal(rng: &mut Stream, scale: f64, out: &mut [f64]) {
    for v in out {
        let g: f64 = StandardNormal.sample(rng);
        *v = scale * g;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_differ_by_purpose_and_owner() {
        let a = derive_seed(7, Purpose::TestProcess, &[0]);
        assert_ne!(a, derive_seed(7, Purpose::TrainProcess, &[0]));
        assert_ne!(a, derive_seed(7, Purpose::TestProcess, &[1]));
        assert_ne!(a, derive_seed(8, Purpose::TestProcess, &[0]));
        assert_ne!(
            derive_seed(7, Purpose::TestSensor, &[0, 1]),
            derive_seed(7, Purpose::TestSensor, &[1, 0])
        );
        assert_eq!(a, derive_seed(7, Purpose::TestProcess, &[0]));
    }

    #[test]
    fn normals_have_unit_variance() {
        let mut rng = stream(1, Purpose::TestProcess, &[0]);
        let mut v = vec![0.0; 200_000];
        fill_normal(&mut rng, 2.0, &mut v);
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64;
        // Standard errors: mean 2/sqrt(n) = 0.0045, variance 4*sqrt(2/n) = 0.0126.
        assert!(mean.abs() < 0.02, "mean {mean}");
        assert!((var - 4.0).abs() < 0.06, "var {var}");
    }
}
