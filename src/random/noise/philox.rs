//! Philox4x32 (Salmon et al. 2011, Random123), the noise's keys and
//! counters, and the uniforms of a block.

#[allow(unused_imports)]
use super::*;

/// Philox4x32 multiplier applied to counter word 0.
pub const PHILOX_M0: u32 = 0xD251_1F53;
/// Philox4x32 multiplier applied to counter word 2.
pub const PHILOX_M1: u32 = 0xCD9E_8D57;
/// Philox4x32 Weyl increment of key word 0 (golden ratio).
pub const PHILOX_W0: u32 = 0x9E37_79B9;
/// Philox4x32 Weyl increment of key word 1 (sqrt(3) - 1).
pub const PHILOX_W1: u32 = 0xBB67_AE85;
/// Philox rounds of the loop's API ([`fill`], [`normal_at`]): 10, the
/// Random123 default ("Philox4x32-10"); [`fill_r`] and [`pair_r`] take any count.
pub const ROUNDS: usize = 10;
/// Rounds processed together by the batched kernels (lane width of the
/// fixed-size arrays the compiler vectorises).
pub const LANES: usize = 8;

/// One Philox4x32 round (Salmon et al. 2011, Random123 `philox4x32round`).
#[inline(always)]
pub(super) fn philox_round(x: [u32; 4], k: [u32; 2]) -> [u32; 4] {
    let p0 = u64::from(x[0]) * u64::from(PHILOX_M0);
    let p1 = u64::from(x[2]) * u64::from(PHILOX_M1);
    [
        ((p1 >> 32) as u32) ^ x[1] ^ k[0],
        p1 as u32,
        ((p0 >> 32) as u32) ^ x[3] ^ k[1],
        p0 as u32,
    ]
}

/// The key schedule: the key of round `r` is `key + r * (W0, W1)` (mod 2^32).
#[inline(always)]
pub(super) fn round_keys<const R: usize>(key: [u32; 2]) -> [[u32; 2]; R] {
    let mut rk = [[0u32; 2]; R];
    let mut k = key;
    for slot in rk.iter_mut() {
        *slot = k;
        k = [k[0].wrapping_add(PHILOX_W0), k[1].wrapping_add(PHILOX_W1)];
    }
    rk
}

/// Philox4x32-`R` of one 128-bit counter under a 64-bit key (scalar reference).
///
/// `philox4x32::<10>` is Random123's `philox4x32_R(10, ctr, key)`; `R = 7` is
/// its `philox4x32_R(7, ...)`. Both are checked against Random123's
/// `tests/kat_vectors`.
pub fn philox4x32<const R: usize>(ctr: [u32; 4], key: [u32; 2]) -> [u32; 4] {
    let mut x = ctr;
    for k in round_keys::<R>(key) {
        x = philox_round(x, k);
    }
    x
}

/// Philox4x32-10 of one counter (the default generator of this module).
pub fn philox4x32_10(ctr: [u32; 4], key: [u32; 2]) -> [u32; 4] {
    philox4x32::<10>(ctr, key)
}

/// The 128-bit Philox counter of `(round, step, pair)` (see the module docs).
pub const fn counter(round: u64, step: u32, pair: u32) -> [u32; 4] {
    [round as u32, step, pair, (round >> 32) as u32]
}

// ---------------------------------------------------------------------------
// Key
// ---------------------------------------------------------------------------

/// A 64-bit Philox key: one independent noise field over (round, step, component).
///
/// Derive one per (seed, purpose, sensor) with a good 64-bit mixer (the
/// simulator's `streams::derive_seed`) and pass it to [`Key::from_u64`]; two
/// consumers that must be independent must never share a key.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Key(pub(super) [u32; 2]);

impl Key {
    /// The key whose words are the low and the high 32 bits of `k`.
    pub const fn from_u64(k: u64) -> Self {
        Key([k as u32, (k >> 32) as u32])
    }

    /// The key with the given Philox key words `[k0, k1]`.
    pub const fn from_words(words: [u32; 2]) -> Self {
        Key(words)
    }

    /// The Philox key words `[k0, k1]`.
    pub const fn words(self) -> [u32; 2] {
        self.0
    }
}

// ---------------------------------------------------------------------------
// Uniforms
// ---------------------------------------------------------------------------

/// 1 - 2^-53, the largest double below 1.
pub(super) const ONE_MINUS_HALF_ULP: f64 = 1.0 - f64::EPSILON / 2.0;

/// The uniform in (0, 1) of 64 random bits: `(2 * (bits >> 12) + 1) / 2^53`.
///
/// This is Random123's `u01fixedpt_open_open_64_double`; it is computed as
/// `(1 + m 2^-52) - (1 - 2^-53)`, which is exact and needs no int-to-float
/// conversion (AVX2 has none for 64-bit integers).
#[inline(always)]
pub fn u01_open_open(bits: u64) -> f64 {
    f64::from_bits(0x3FF0_0000_0000_0000 | (bits >> 12)) - ONE_MINUS_HALF_ULP
}

/// The two uniforms `(u1, u2)` of one Philox output block.
#[inline(always)]
pub(super) fn uniforms_of(w: [u32; 4]) -> (f64, f64) {
    (
        u01_open_open((u64::from(w[0]) << 32) | u64::from(w[1])),
        u01_open_open((u64::from(w[2]) << 32) | u64::from(w[3])),
    )
}

// ---------------------------------------------------------------------------
// Scalar reference
// ---------------------------------------------------------------------------

/// The two uniforms `(u1, u2)` of `(key, round, step, pair)` with Philox4x32-`R`.
pub fn uniforms_at_r<const R: usize>(key: Key, round: u64, step: u32, pair: u32) -> (f64, f64) {
    uniforms_of(philox4x32::<R>(counter(round, step, pair), key.0))
}
