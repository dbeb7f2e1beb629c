//! The ziggurat (Marsaglia & Tsang 2000, with Doornik's 2005 ZIGNOR
//! tables): the tables, the vectorised fast path and the scalar slow path.

use super::*;

/// Number of ziggurat layers (8 bits of each 64-bit word select one).
pub const ZIG_LAYERS: usize = 256;
/// Start of the tail (`r` of Marsaglia & Tsang) for 256 layers.
///
/// Source: Doornik (2005), "An Improved Ziggurat Method to Generate Normal
/// Random Samples", ZIGNOR `ZIGNOR_R`; the same constant is `NORM_R` in
/// rust-random/rand `utils/ziggurat_tables.py` (the tables of rand_distr's
/// `StandardNormal`, i.e. of the simulator's current generator) and
/// `ZIGGURAT_NOR_R` in David Bateman's `randmtzig.c` (Octave, Julia;
/// BartMassey/ziggurat `zigconsts.h`).
pub const ZIG_R: f64 = 3.6541528853610088;
/// Area of each layer (`v`) for 256 layers, same sources as [`ZIG_R`]
/// (`NORM_V`, `NOR_SECTION_AREA`).
pub const ZIG_V: f64 = 0.00492867323399;
/// Components `0 .. ZIG_MAX_COMPONENTS` are supported by the ziggurat
/// functions (the top 8 bits of the pair counter word address the
/// slow path's extra Philox blocks, see [`pair_at_r`]).
pub const ZIG_MAX_COMPONENTS: u32 = 1 << 25;
/// Extra Philox blocks available to one rejected draw (see the slow path).
pub(super) const ZIG_MAX_ATTEMPTS: u32 = 64;

/// The ziggurat tables (unnormalised density `f(x) = exp(-x^2/2)`).
///
/// `x[0] = V / f(R)`, `x[1] = R`, `x[i+1] = f^-1(V / x[i] + f(x[i]))`,
/// `x[256] = 0`; `f[i] = f(x[i])` (`f[256] = 1`); `k[i] = x[i+1] / x[i]`.
/// Layer `i >= 1` is the rectangle `[0, x[i]] x [f[i], f[i+1]]`; layer 0 is
/// the base strip `[0, x[0]] x [0, f(R)]` (which contains the tail's area).
/// This is Doornik's `zigNorInit` (and rand's `ziggurat_tables.py`), except
/// that `f[i+1] = V / x[i] + f[i]` is used directly (equal to `f(x[i+1])`
/// in exact arithmetic), so the only transcendental calls are one `exp` for
/// `f(R)` and this crate's [`ln`]; it is evaluated at compile time.
#[derive(Debug)]
pub struct ZigTables {
    /// Layer widths `x[0..=256]` (decreasing, `x[256] = 0`).
    pub x: [f64; ZIG_LAYERS + 1],
    /// `f(x[i])`, `f[0]` unused (0), `f[256] = 1`.
    pub f: [f64; ZIG_LAYERS + 1],
    /// Fast-path acceptance ratios `x[i+1] / x[i]`.
    pub k: [f64; ZIG_LAYERS],
}

/// `sqrt` for the compile-time table construction (Newton from above;
/// within 1 ulp of the correctly rounded root, checked by a test).
pub(super) const fn sqrt_const(a: f64) -> f64 {
    // Start above the root: halve the exponent, round up.
    let mut y = f64::from_bits((a.to_bits() >> 1) + (0x3FF0_0000_0000_0000 >> 1) + (1 << 51));
    let mut i = 0;
    while i < 60 {
        let next = 0.5 * (y + a / y);
        if next >= y {
            break;
        }
        y = next;
        i += 1;
    }
    y
}

/// `exp(t)` for the compile-time table construction (|t| < 700): fdlibm's
/// reduction `t = k ln 2 + r`, a 24-term Taylor series of `exp(r)`, `* 2^k`.
pub(super) const fn exp_const(t: f64) -> f64 {
    const LN2_HI: f64 = 6.93147180369123816490e-01;
    const LN2_LO: f64 = 1.90821492927058770002e-10;
    let kf = t * core::f64::consts::LOG2_E;
    let k = if kf < 0.0 { (kf - 0.5) as i64 } else { (kf + 0.5) as i64 };
    let r = (t - k as f64 * LN2_HI) - k as f64 * LN2_LO;
    // Horner, highest term first.
    let mut s = 1.0;
    let mut n = 24;
    while n > 0 {
        s = 1.0 + s * r / n as f64;
        n -= 1;
    }
    s * f64::from_bits(((1023 + k) as u64) << 52)
}

impl ZigTables {
    const fn build() -> Self {
        let mut x = [0.0; ZIG_LAYERS + 1];
        let mut f = [0.0; ZIG_LAYERS + 1];
        let mut k = [0.0; ZIG_LAYERS];
        let fr = exp_const(-0.5 * ZIG_R * ZIG_R);
        x[0] = ZIG_V / fr;
        x[1] = ZIG_R;
        f[1] = fr;
        let mut i = 1;
        while i < ZIG_LAYERS - 1 {
            f[i + 1] = ZIG_V / x[i] + f[i];
            x[i + 1] = sqrt_const(-2.0 * ln(f[i + 1]));
            i += 1;
        }
        x[ZIG_LAYERS] = 0.0;
        f[ZIG_LAYERS] = 1.0;
        let mut i = 0;
        while i < ZIG_LAYERS {
            k[i] = x[i + 1] / x[i];
            i += 1;
        }
        ZigTables { x, f, k }
    }
}

/// The ziggurat tables, built at compile time from [`ZIG_R`] and [`ZIG_V`].
pub static ZIG: ZigTables = ZigTables::build();

/// 1.0's bits.
pub(super) const ONE_BITS: u64 = 0x3FF0_0000_0000_0000;

/// The fast path of one 64-bit word: `(±x, accepted)`.
///
/// Bits 0-7: layer `i`; bit 8: sign; bits 12-63: `u` in [0, 1) (52 bits,
/// exact). `x = u * x[i]`; accepted iff `u < k[i]` (then `x < x[i+1]`, the
/// point is inside the ziggurat's core). Branch-free and table lookups only,
/// so it vectorises (with gathers).
#[inline(always)]
pub(super) fn zig_fast(w: u64) -> (f64, bool) {
    let i = (w & 0xFF) as usize;
    let u = f64::from_bits(ONE_BITS | (w >> 12)) - 1.0;
    let x = u * ZIG.x[i];
    let sign = ((w >> 8) & 1) << 63;
    (f64::from_bits(x.to_bits() ^ sign), u < ZIG.k[i])
}

/// The slow path of a word `w` rejected by [`zig_fast`], already scaled:
/// the wedge test and Marsaglia's tail method, on further Philox blocks.
///
/// Extra block `a` (a = 0, 1, ..., 63) of `(round, step, pair, half)` is
/// Philox4x32-`R` of the counter
/// `[round as u32, step, 2^31 | half << 30 | a << 24 | pair, (round >> 32) as u32]`
/// (`pair < 2^24`, so these counters are disjoint from all main counters and
/// from each other); its words give `v0 = (w0:w1)`, `v1 = (w2:w3)`.
///
/// * layer 0 (`u >= k[0]`: the part of the base strip beyond `R`): the tail,
///   `t = -ln(U(v0)) / R`, `y = -ln(U(v1))`, accept `R + t` if `2y > t^2`,
///   else next block (Marsaglia 1964, as in Marsaglia & Tsang 2000);
/// * layer `i >= 1`: the wedge, accept `x = u x[i]` if
///   `ln(f[i] + U(v0) (f[i+1] - f[i])) < -x^2/2`; otherwise a new draw
///   `(i, u)` from `v1` (sign unchanged) through the fast path, and if
///   that fails too, the next block.
///
/// `U` is [`u01_open_open`]. The sign is the original word's bit 8 (the
/// magnitude is drawn independently of it, so this is exact). The function
/// is scalar, `#[inline(never)]` and compiled once (not per backend), so the
/// backends agree by construction. If all 64 blocks fail (probability below
/// 2^-60), the last candidate `x` is returned.
#[cold]
#[inline(never)]
pub(super) fn zig_slow<const R: usize>(
    key: [u32; 2],
    round: u64,
    step: u32,
    pair: u32,
    half: u32,
    w: u64,
    scale: f64,
) -> f64 {
    let (first, ln_y) = zig_slow_first::<R>(key, round, step, pair, half, w);
    zig_slow_finish::<R>(key, round, step, pair, half, w, scale, first, ln_y)
}

/// Philox4x32-`R` of extra block `a` of `(round, step, pair, half)`.
#[inline(always)]
pub(super) fn zig_extra_block<const R: usize>(
    key: [u32; 2],
    round: u64,
    step: u32,
    pair: u32,
    half: u32,
    a: u32,
) -> [u32; 4] {
    let mut b = [
        round as u32,
        step,
        0x8000_0000 | (half << 30) | (a << 24) | pair,
        (round >> 32) as u32,
    ];
    for k in round_keys::<R>(key) {
        b = philox_round(b, k);
    }
    b
}

/// The wedge ordinate's `ln(f[i] + U(v0) (f[i+1] - f[i]))` of layer `i`.
#[inline(always)]
pub(super) fn zig_wedge_ln(i: usize, v0: u64) -> f64 {
    ln(ZIG.f[i] + u01_open_open(v0) * (ZIG.f[i + 1] - ZIG.f[i]))
}

/// First, branch-free part of the slow path of `w`: extra block 0 and the
/// wedge test's `ln` for it (computed even for layer 0, where it is unused),
/// so that [`Pending::flush`] can overlap many of them.
#[inline(always)]
pub(super) fn zig_slow_first<const R: usize>(
    key: [u32; 2],
    round: u64,
    step: u32,
    pair: u32,
    half: u32,
    w: u64,
) -> ([u32; 4], f64) {
    let b = zig_extra_block::<R>(key, round, step, pair, half, 0);
    let v0 = (u64::from(b[0]) << 32) | u64::from(b[1]);
    (b, zig_wedge_ln((w & 0xFF) as usize, v0))
}

/// The rest of the slow path, given [`zig_slow_first`]'s results.
#[inline(always)]
pub(super) fn zig_slow_finish<const R: usize>(
    key: [u32; 2],
    round: u64,
    step: u32,
    pair: u32,
    half: u32,
    w: u64,
    scale: f64,
    first: [u32; 4],
    first_ln_y: f64,
) -> f64 {
    let sign = ((w >> 8) & 1) << 63;
    let mut i = (w & 0xFF) as usize;
    let mut u = f64::from_bits(ONE_BITS | (w >> 12)) - 1.0;
    let mut mag = u * ZIG.x[i];
    let mut a = 0;
    while a < ZIG_MAX_ATTEMPTS {
        let b = if a == 0 {
            first
        } else {
            zig_extra_block::<R>(key, round, step, pair, half, a)
        };
        let v0 = (u64::from(b[0]) << 32) | u64::from(b[1]);
        let v1 = (u64::from(b[2]) << 32) | u64::from(b[3]);
        if i == 0 {
            let t = -ln(u01_open_open(v0)) / ZIG_R;
            let y = -ln(u01_open_open(v1));
            mag = ZIG_R + t;
            a += 1;
            if y + y > t * t {
                break;
            }
            continue;
        }
        mag = u * ZIG.x[i];
        let ln_y = if a == 0 { first_ln_y } else { zig_wedge_ln(i, v0) };
        a += 1;
        if ln_y < -0.5 * mag * mag {
            break;
        }
        i = (v1 & 0xFF) as usize;
        u = f64::from_bits(ONE_BITS | (v1 >> 12)) - 1.0;
        mag = u * ZIG.x[i];
        if u < ZIG.k[i] {
            break;
        }
    }
    f64::from_bits(mag.to_bits() ^ sign) * scale
}

/// The ziggurat normal of word `w` (component `2 pair + half`), scaled.
#[inline(always)]
pub(super) fn zig_normal<const R: usize>(
    key: [u32; 2],
    round: u64,
    step: u32,
    pair: u32,
    half: u32,
    w: u64,
    scale: f64,
) -> f64 {
    let (x, ok) = zig_fast(w);
    if ok {
        x * scale
    } else {
        zig_slow::<R>(key, round, step, pair, half, w, scale)
    }
}

/// Instruction set of a compiled copy (const generic of the ziggurat kernels).
pub(super) const ISA_PORTABLE: u8 = 0;
pub(super) const ISA_AVX2: u8 = 1;
pub(super) const ISA_AVX512: u8 = 2;

/// The fast path of `LANES` words (`hi:lo` in the low halves of the lanes):
/// the words, `±x * scale` per lane (garbage where rejected) and the mask of
/// rejected lanes. The AVX2 / AVX-512F copies use explicit gathers and
/// compare-to-mask (LLVM does not gather both tables by itself); they
/// perform the same IEEE operations as [`zig_fast`], lane by lane.
#[inline(always)]
pub(super) fn zig_fast_lanes<const ISA: u8>(
    hi: &[u64; LANES],
    lo: &[u64; LANES],
    scale: f64,
) -> ([u64; LANES], [f64; LANES], u32) {
    let mut w = [0u64; LANES];
    for l in 0..LANES {
        w[l] = (hi[l] << 32) | lo[l];
    }
    #[cfg(target_arch = "x86_64")]
    {
        if ISA == ISA_AVX512 {
            // SAFETY: only instantiated in the AVX-512F copy (see `multiversion!`).
            let (z, m) = unsafe { x86::zig_fast8_avx512(&w, scale) };
            return (w, z, m);
        }
        if ISA == ISA_AVX2 {
            // SAFETY: only instantiated in the AVX2 copy.
            let (z, m) = unsafe { x86::zig_fast8_avx2(&w, scale) };
            return (w, z, m);
        }
    }
    let mut z = [0.0; LANES];
    let mut mask = 0u32;
    for l in 0..LANES {
        let (x, ok) = zig_fast(w[l]);
        z[l] = x * scale;
        mask |= u32::from(!ok) << l;
    }
    (w, z, mask)
}

/// Rejected lanes waiting for the slow path: (round offset, half, word).
pub(super) struct Pending {
    j: [u32; PENDING],
    half: [u32; PENDING],
    w: [u64; PENDING],
    pub(super) n: usize,
}

/// Capacity of [`Pending`] (flushed when fewer than `2 LANES` slots remain).
pub(super) const PENDING: usize = 64;

impl Pending {
    #[inline(always)]
    pub(super) fn new() -> Self {
        Pending {
            j: [0; PENDING],
            half: [0; PENDING],
            w: [0; PENDING],
            n: 0,
        }
    }

    /// Records the lanes of `mask` (block at round offset `j`).
    #[inline(always)]
    pub(super) fn push(&mut self, mut mask: u32, j: usize, half: u32, w: &[u64; LANES]) {
        while mask != 0 {
            let l = mask.trailing_zeros() as usize;
            mask &= mask - 1;
            let k = self.n;
            self.j[k] = (j + l) as u32;
            self.half[k] = half;
            self.w[k] = w[l];
            self.n = k + 1;
        }
    }

    /// Resolves all pending lanes into `even` / `odd` (scalar, shared code).
    #[cold]
    #[inline(never)]
    pub(super) fn flush<const R: usize>(
        &mut self,
        key: [u32; 2],
        step: u32,
        pair: u32,
        first_round: u64,
        scale: f64,
        even: Option<&mut [f64]>,
        odd: Option<&mut [f64]>,
    ) {
        let (mut even, mut odd) = (even, odd);
        // In batches of 8 (small scratch arrays, nothing large to clear).
        const BATCH: usize = 8;
        for start in (0..self.n).step_by(BATCH) {
            let batch = start..(start + BATCH).min(self.n);
            // Phase 1: independent, branch-free (the Philox and ln latencies overlap).
            let mut first = [[0u32; 4]; BATCH];
            let mut ln_y = [0.0; BATCH];
            for (i, k) in batch.clone().enumerate() {
                let round = first_round.wrapping_add(u64::from(self.j[k]));
                (first[i], ln_y[i]) = zig_slow_first::<R>(key, round, step, pair, self.half[k], self.w[k]);
            }
            // Phase 2: the decisions (and, rarely, further blocks).
            for (i, k) in batch.enumerate() {
                let j = self.j[k] as usize;
                let round = first_round.wrapping_add(j as u64);
                let z = zig_slow_finish::<R>(
                    key,
                    round,
                    step,
                    pair,
                    self.half[k],
                    self.w[k],
                    scale,
                    first[i],
                    ln_y[i],
                );
                let dst = if self.half[k] == 0 {
                    even.as_deref_mut()
                } else {
                    odd.as_deref_mut()
                };
                if let Some(d) = dst {
                    d[j] = z;
                }
            }
        }
        self.n = 0;
    }
}

/// Whether the ziggurat draw of `(key, round, step, comp)` leaves the fast
/// path (for tests of the rejection rate; see [`ziggurat_slow_path_probability`]).
pub fn ziggurat_takes_slow_path_r<const R: usize>(key: Key, round: u64, step: u32, comp: u32) -> bool {
    let w = philox4x32::<R>(counter(round, step, comp / 2), key.0);
    let v = if comp.is_multiple_of(2) {
        (u64::from(w[0]) << 32) | u64::from(w[1])
    } else {
        (u64::from(w[2]) << 32) | u64::from(w[3])
    };
    !zig_fast(v).1
}

/// The probability that a draw leaves the fast path, `1 - mean(k[i])`
/// (about 1.1% for these tables).
pub fn ziggurat_slow_path_probability() -> f64 {
    1.0 - ZIG.k.iter().sum::<f64>() / ZIG_LAYERS as f64
}

/// The ziggurat normals `(z0, z1)` of components `2 pair` and `2 pair + 1`,
/// scaled, with Philox4x32-`R` (scalar reference of [`pair_r`]).
///
/// The main block is the Philox4x32-`R` block of
/// `counter(round, step, pair)`; `z0` uses its word `w0:w1`, `z1` `w2:w3`.
///
/// **Fast path** of a word `w`: layer `i = w & 0xFF`, sign bit `w >> 8 & 1`,
/// `u = (w >> 12) 2^-52` in [0, 1); `x = u * x[i]` (tables [`ZIG`]), accepted
/// iff `u < k[i]`; the result is `(±x) * scale`.
///
/// **Slow path** (probability [`ziggurat_slow_path_probability`], 1.49%):
/// extra block `a = 0, 1, ..., 63` of component `2 pair + half` is
/// Philox4x32-`R` of the counter
/// `[round as u32, step, 2^31 | half << 30 | a << 24 | pair, (round >> 32) as u32]`
/// (`pair < 2^24`, so these never coincide with a main counter or with each
/// other); its words give `v0 = w0:w1`, `v1 = w2:w3`, and `U(v)` is
/// [`u01_open_open`].
/// * Layer 0 (the base strip beyond `R`): Marsaglia's tail method,
///   `t = -ln U(v0) / R`, `y = -ln U(v1)`; accept `R + t` if `2y > t^2`,
///   otherwise the next block.
/// * Layer `i >= 1`: the wedge test, accept `x = u x[i]` if
///   `ln(f[i] + U(v0) (f[i+1] - f[i])) < -x^2 / 2`; otherwise a fresh
///   `(i, u)` from `v1` (same bit layout, sign kept) through the fast path,
///   and if that fails too, the next block.
///
/// The sign is the main word's (the magnitude is drawn independently of
/// it, so the result is exactly symmetric). If all 64 blocks fail
/// (probability below 2^-60), the last candidate is returned. The slow
/// path is scalar and compiled once for all backends.
///
/// # Panics
/// If `pair >= 2^24` (components beyond [`ZIG_MAX_COMPONENTS`]).
pub(super) fn ziggurat_pair_at<const R: usize>(key: Key, round: u64, step: u32, pair: u32, scale: f64) -> (f64, f64) {
    assert!(pair < ZIG_MAX_COMPONENTS / 2, "ziggurat: component out of range");
    let w = philox4x32::<R>(counter(round, step, pair), key.0);
    let v0 = (u64::from(w[0]) << 32) | u64::from(w[1]);
    let v1 = (u64::from(w[2]) << 32) | u64::from(w[3]);
    (
        zig_normal::<R>(key.0, round, step, pair, 0, v0, scale),
        zig_normal::<R>(key.0, round, step, pair, 1, v1, scale),
    )
}
