//! Counter-based Gaussian noise: Philox4x32-10 followed by a ziggurat.
//!
//! The standard normal for `(key, round, step, component)` is a pure function
//! of those four values. Nothing is stateful, so
//!
//! * many Monte-Carlo rounds can be drawn at once, lane-parallel (SIMD), and
//! * component `c` of round `j` at step `t` is the same number whether the
//!   caller draws 10 or 50 components ("nested" noise across dimensions).
//!
//! The loop's API is [`fill`] (batched) and its scalar reference
//! [`normal_at`]; [`fill_r`], [`pair_r`], [`pair_at_r`] and [`at_r`] are the
//! same functions for any Philox round count `R`, and [`uniform_pair_r`]
//! gives the uniforms of the same blocks (the quantisers' dither). The
//! ziggurat supports components `0 .. 2^25` ([`ZIG_MAX_COMPONENTS`]); it is
//! described at [`ZigTables`], [`pair_at_r`] and in its section below.
//!
//! # Counter layout
//!
//! One Philox4x32 block gives the two normals of one *pair* of components:
//! component `2p` gets `z0`, component `2p + 1` gets `z1`. The 128-bit counter
//! of that block is the four 32-bit words
//!
//! ```text
//! ctr = [ round as u32, step, pair, (round >> 32) as u32 ]
//! key = [ k as u32, (k >> 32) as u32 ]      with k the u64 of a `Key`
//! ```
//!
//! so `round` may be any `u64` and `step` any `u32`. Different purposes and
//! different sensors must use different keys (see [`Key`]).
//!
//! # From the Philox output to the two normals
//!
//! Each 64-bit word (`w0:w1` for component `2p`, `w2:w3` for `2p + 1`) gives
//! a layer `i` (bits 0-7), a sign (bit 8) and `u` in [0, 1) (bits 12-63);
//! the fast path `x = u x[i]`, accepted if `u < x[i+1] / x[i]`, takes 98.5%
//! of the draws (vectorised, with gathers on AVX2 / AVX-512F). The others go
//! to a scalar slow path (wedge test, Marsaglia's tail method) that reads
//! further Philox blocks under counters disjoint from the main ones; it is a
//! single copy of code shared by all backends. 256 layers, Doornik's (2005)
//! ZIGNOR `R` and `V` ([`ZIG_R`], [`ZIG_V`]); tables built at compile time.
//! `|z| <= R + 53 ln 2 / R = 13.71`.
//!
//! The uniforms of a block are Random123's `u01fixedpt_open_open_64_double`
//! of `w0:w1` and `w2:w3` ([`u01_open_open`]): the 2^52 equally likely values
//! {1, 3, 5, ..., 2^53 - 1} / 2^53, never 0 nor 1.
//!
//! # Reproducibility
//!
//! `ln` (for the slow path's wedge and tail tests) is implemented here
//! ([`ln`]) with only `+ - * /` and bit manipulation (fdlibm/musl), never
//! through the platform libm, and no fused multiply-add is used anywhere
//! (Rust never contracts `a * b + c` by itself). All of these are correctly
//! rounded IEEE-754 operations, so the output is bit-identical on every
//! x86-64 CPU and for every [`Backend`] (portable, AVX2, AVX-512F): the three
//! backends are the same generic code compiled three times.
//!
//! # Usage from a lockstep (structure-of-arrays) loop
//!
//! ```
//! use isac::random::noise::{self, Key};
//! let backend = isac::base::isa::backend(); // within ISAC_SIMD's cap
//! let key = Key::from_u64(0x1234_5678_9abc_def0); // e.g. derive_seed(seed, purpose, &[sensor])
//! let (n, obs_dim, step, first_round) = (128, 20, 7, 1024);
//! let mut y = vec![0.0; obs_dim * n]; // component-major: y[c * n + j]
//! noise::fill(backend, key, step, 0..obs_dim as u32, first_round, 0.5, &mut y);
//! assert_eq!(y[3 * n + 5], noise::normal_at(key, first_round + 5, step, 3, 0.5));
//! ```

// Lane loops index several arrays at once, as the SIMD code they become.
#![allow(clippy::needless_range_loop)]
// Kernels take their whole state as arguments so that each backend copy inlines them.
#![allow(clippy::too_many_arguments)]
// The polynomial constants are quoted digit for digit from their sources (fdlibm, Cephes), with their bit patterns.
#![allow(clippy::excessive_precision)]

use core::ops::Range;

pub use crate::base::isa::{Backend, Isa};

#[macro_use]
mod multiversion;
mod lanes;
mod ln;
mod philox;
#[cfg(test)]
mod tests;
#[cfg(target_arch = "x86_64")]
mod x86;
mod ziggurat;

use self::lanes::*;
pub use self::ln::*;
pub use self::philox::*;
pub use self::ziggurat::*;

multiversion!(mv_pair => pair_body[](
    key: Key, step: u32, pair: u32, first_round: u64, scale: f64,
    even: &mut [f64], odd: &mut [f64],
));
multiversion!(mv_fill => fill_body[](
    key: Key, step: u32, comps: Range<u32>, first_round: u64, scale: f64, out: &mut [f64],
));
multiversion!(mv_uniform => uniform_pair_generic(
    key: Key, step: u32, pair: u32, first_round: u64, u1: &mut [f64], u2: &mut [f64],
));

// ---------------------------------------------------------------------------
// Public API, generic over the Philox round count
// ---------------------------------------------------------------------------

/// The normals `(z0, z1)` of components `2 pair` and `2 pair + 1` of one
/// round at step `step`, scaled by `scale`, with Philox4x32-`R` (the scalar
/// reference: the batched forms equal it bit for bit).
///
/// # Panics
/// If `pair >= 2^24` (components beyond [`ZIG_MAX_COMPONENTS`]).
pub fn pair_at_r<const R: usize>(key: Key, round: u64, step: u32, pair: u32, scale: f64) -> (f64, f64) {
    ziggurat_pair_at::<R>(key, round, step, pair, scale)
}

/// Component `comp` of round `round` at step `step`, scaled by `scale`
/// (scalar reference of [`fill_r`]).
///
/// # Panics
/// As [`pair_at_r`].
pub fn at_r<const R: usize>(key: Key, round: u64, step: u32, comp: u32, scale: f64) -> f64 {
    let (z0, z1) = pair_at_r::<R>(key, round, step, comp / 2, scale);
    if comp.is_multiple_of(2) {
        z0
    } else {
        z1
    }
}

/// Components `2 pair` (into `even`) and `2 pair + 1` (into `odd`) at
/// step `step` for rounds `first_round .. first_round + n`, `n =
/// even.len()`, scaled by `scale`, with Philox4x32-`R` (`R = 7` is the
/// faster Random123 variant, which the Philox paper reports to pass
/// BigCrush; 10 is the default). `even[j]` is `pair_at_r(key, first_round +
/// j, step, pair, scale).0` bit for bit, whatever the backend and whatever
/// `n` (any `n`, not only multiples of [`LANES`]). Rounds wrap modulo 2^64.
///
/// # Panics
/// If `odd.len() != even.len()`, and as [`pair_at_r`].
#[allow(clippy::too_many_arguments)]
pub fn pair_r<const R: usize>(
    backend: Backend,
    key: Key,
    step: u32,
    pair: u32,
    first_round: u64,
    scale: f64,
    even: &mut [f64],
    odd: &mut [f64],
) {
    assert_eq!(even.len(), odd.len(), "normal pair: even and odd lengths differ");
    assert!(pair < ZIG_MAX_COMPONENTS / 2, "ziggurat: component out of range");
    mv_pair::run::<R>(backend, key, step, pair, first_round, scale, even, odd)
}

/// Components `comps` at step `step` for `n` rounds from `first_round`,
/// scaled by `scale`, component-major: `out[(c - comps.start) * n + j]`
/// is component `c` of round `first_round + j`, with `n = out.len() /
/// comps.len()`; Philox4x32-`R`. Each value equals `at_r(key, first_round +
/// j, step, c, scale)` bit for bit, so it does not depend on `comps`
/// (nested noise). When `comps` starts or ends in the middle of a pair, the
/// other half of that pair is not computed.
///
/// # Panics
/// If `out.len()` is not a multiple of `comps.len()` (or not 0 when
/// `comps` is empty), and as [`pair_at_r`].
pub fn fill_r<const R: usize>(
    backend: Backend,
    key: Key,
    step: u32,
    comps: Range<u32>,
    first_round: u64,
    scale: f64,
    out: &mut [f64],
) {
    if !fill_layout("fill", &comps, out) {
        return;
    }
    assert!(comps.end <= ZIG_MAX_COMPONENTS, "ziggurat: component out of range");
    mv_fill::run::<R>(backend, key, step, comps, first_round, scale, out)
}

/// Checks a fill's layout (`out` holds `comps.len()` components of equal
/// length); false when there is nothing to fill.
///
/// # Panics
/// If `out.len()` is not a multiple of `comps.len()` (or not 0 when `comps` is empty).
fn fill_layout(name: &str, comps: &Range<u32>, out: &[f64]) -> bool {
    let nc = comps.len();
    if nc == 0 {
        assert!(out.is_empty(), "{name}: empty component range but non-empty output");
        return false;
    }
    assert_eq!(
        out.len() % nc,
        0,
        "{name}: out.len() is not a multiple of the component count"
    );
    true
}

/// The uniforms `(u1, u2)` of pair `pair` at step `step` for rounds
/// `first_round .. first_round + u1.len()` (Philox4x32-`R` and the conversion
/// only; for measurements and tests).
///
/// # Panics
/// If `u2.len() != u1.len()`.
pub fn uniform_pair_r<const R: usize>(
    backend: Backend,
    key: Key,
    step: u32,
    pair: u32,
    first_round: u64,
    u1: &mut [f64],
    u2: &mut [f64],
) {
    assert_eq!(u1.len(), u2.len(), "uniform_pair: lengths differ");
    mv_uniform::run::<R>(backend, key, step, pair, first_round, u1, u2)
}

// ---------------------------------------------------------------------------
// The loop's API: the ziggurat with Philox4x32-10
// ---------------------------------------------------------------------------

/// [`fill_r`] with Philox4x32-10: `out[(c - comps.start) * n + j]` is
/// `normal_at(key, first_round + j, step, c, scale)`.
///
/// # Panics
/// As [`fill_r`].
pub fn fill(backend: Backend, key: Key, step: u32, comps: Range<u32>, first_round: u64, scale: f64, out: &mut [f64]) {
    fill_r::<ROUNDS>(backend, key, step, comps, first_round, scale, out)
}

/// Scalar reference of [`fill`].
pub fn normal_at(key: Key, round: u64, step: u32, comp: u32, scale: f64) -> f64 {
    at_r::<ROUNDS>(key, round, step, comp, scale)
}
