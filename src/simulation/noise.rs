//! Counter-based Gaussian noise: Philox4x32-10 followed by a ziggurat
//! (the default) or by Box–Muller.
//!
//! The standard normal for `(key, round, step, component)` is a pure function
//! of those four values. Nothing is stateful, so
//!
//! * many Monte-Carlo rounds can be drawn at once, lane-parallel (SIMD), and
//! * component `c` of round `j` at step `t` is the same number whether the
//!   caller draws 10 or 50 components ("nested" noise across dimensions).
//!
//! # Two methods, one counter layout
//!
//! A [`Transform`] (`Ziggurat`, the default, or `BoxMuller`) turns the
//! Philox blocks into normals; each has the batched [`Transform::pair`] and
//! [`Transform::fill`] and the scalar references [`Transform::pair_at`] and
//! [`Transform::at`], all generic over the Philox round count `R`. The
//! loop's API is the ziggurat with Philox4x32-10: [`fill`] and its scalar
//! reference [`normal_at`].
//!
//! Both methods read the same Philox block per pair of components (below);
//! they are different functions of it, so one key must be used with one
//! method only. The ziggurat supports components `0 .. 2^25`
//! ([`ZIG_MAX_COMPONENTS`]), Box–Muller `0 .. 2^33`. The ziggurat is
//! described at [`ZigTables`], [`Transform::pair_at`] and in the section on
//! the ziggurat below the Box–Muller one.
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
//! so `round` may be any `u64`, `step` any `u32` and `pair` any `u32`
//! (components `0 .. 2^33`). Different purposes and different sensors must use
//! different keys (see [`Key`]).
//!
//! # From the Philox output to the two normals (Box–Muller)
//!
//! With output words `[w0, w1, w2, w3]`:
//!
//! ```text
//! u1 = (2 * ((w0:w1) >> 12) + 1) / 2^53      (w0 high, w1 low 32 bits)
//! u2 = (2 * ((w2:w3) >> 12) + 1) / 2^53
//! r  = sqrt(-2 ln u1) * scale
//! z0 = r * cos(2 pi u2)      -> component 2p
//! z1 = r * sin(2 pi u2)      -> component 2p + 1
//! ```
//!
//! The uniforms are Random123's `u01fixedpt_open_open_64_double`: the 2^52
//! equally likely values {1, 3, 5, ..., 2^53 - 1} / 2^53, so they are never 0
//! nor 1, and `|z| <= sqrt(106 ln 2) = 8.5716`.
//!
//! # From the Philox output to the two normals (ziggurat, the default)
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
//! # Reproducibility
//!
//! `ln`, `sin` and `cos` are implemented here ([`ln`], [`sincos`]) with only
//! `+ - * /`, `sqrt` and bit manipulation (fdlibm/musl algorithms), never
//! through the platform libm, and no fused multiply-add is used anywhere
//! (Rust never contracts `a * b + c` by itself). All of these are correctly
//! rounded IEEE-754 operations, so the output is bit-identical on every
//! x86-64 CPU and for every [`Backend`] (portable, AVX2, AVX-512F): the three
//! backends are the same generic code compiled three times.
//!
//! # Usage from a lockstep (structure-of-arrays) loop
//!
//! ```
//! use isac::simulation::noise::{self, Key};
//! let backend = isac::simulation::kernels::backend(); // within ISAC_SIMD's cap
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

// ---------------------------------------------------------------------------
// Philox4x32
// ---------------------------------------------------------------------------

/// Philox4x32 multiplier applied to counter word 0.
pub const PHILOX_M0: u32 = 0xD251_1F53;
/// Philox4x32 multiplier applied to counter word 2.
pub const PHILOX_M1: u32 = 0xCD9E_8D57;
/// Philox4x32 Weyl increment of key word 0 (golden ratio).
pub const PHILOX_W0: u32 = 0x9E37_79B9;
/// Philox4x32 Weyl increment of key word 1 (sqrt(3) - 1).
pub const PHILOX_W1: u32 = 0xBB67_AE85;
/// Philox rounds of the loop's API ([`fill`], [`normal_at`]): 10, the
/// Random123 default ("Philox4x32-10"); [`Transform`] takes any count.
pub const ROUNDS: usize = 10;
/// Rounds processed together by the batched kernels (lane width of the
/// fixed-size arrays the compiler vectorises).
pub const LANES: usize = 8;

/// One Philox4x32 round (Salmon et al. 2011, Random123 `philox4x32round`).
#[inline(always)]
fn philox_round(x: [u32; 4], k: [u32; 2]) -> [u32; 4] {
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
fn round_keys<const R: usize>(key: [u32; 2]) -> [[u32; 2]; R] {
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
pub struct Key([u32; 2]);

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
const ONE_MINUS_HALF_ULP: f64 = 1.0 - f64::EPSILON / 2.0;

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
fn uniforms_of(w: [u32; 4]) -> (f64, f64) {
    (
        u01_open_open((u64::from(w[0]) << 32) | u64::from(w[1])),
        u01_open_open((u64::from(w[2]) << 32) | u64::from(w[3])),
    )
}

// ---------------------------------------------------------------------------
// Elementary functions (fdlibm / musl algorithms, no libm, no FMA)
// ---------------------------------------------------------------------------

/// Natural logarithm of a positive, finite, normal `x` (fdlibm/musl `log`).
///
/// Branch-free, so it vectorises. Measured error against std's `f64::ln`:
/// see the `ln_accuracy` test (below 1 ulp). Zero, subnormal, negative,
/// infinite and NaN inputs give meaningless results (the generator never
/// produces them: its `u1 >= 2^-53`).
#[inline(always)]
pub const fn ln(x: f64) -> f64 {
    const LN2_HI: f64 = 6.93147180369123816490e-01; // 0x3FE62E42FEE00000
    const LN2_LO: f64 = 1.90821492927058770002e-10; // 0x3DEA39EF35793C76
    const LG1: f64 = 6.666666666666735130e-01;
    const LG2: f64 = 3.999999999940941908e-01;
    const LG3: f64 = 2.857142874366239149e-01;
    const LG4: f64 = 2.222219843214978396e-01;
    const LG5: f64 = 1.818357216161805012e-01;
    const LG6: f64 = 1.531383769920937332e-01;
    const LG7: f64 = 1.479819860511658591e-01;
    // x = 2^k * m with m in [sqrt(2)/2, sqrt(2)).
    let ix = x.to_bits().wrapping_add((0x3FF0_0000_u64 - 0x3FE6_A09E) << 32);
    let biased = ix >> 52;
    // k as a double without an int-to-float instruction: exact.
    let dk = f64::from_bits(0x4330_0000_0000_0000 | biased) - (4_503_599_627_370_496.0 + 1023.0);
    let m = f64::from_bits((ix & 0x000F_FFFF_FFFF_FFFF) + (0x3FE6_A09E_u64 << 32));
    let f = m - 1.0;
    let hfsq = 0.5 * f * f;
    let s = f / (2.0 + f);
    let z = s * s;
    let w = z * z;
    let t1 = w * (LG2 + w * (LG4 + w * LG6));
    let t2 = z * (LG1 + w * (LG3 + w * (LG5 + w * LG7)));
    let r = t2 + t1;
    s * (hfsq + r) + dk * LN2_LO - hfsq + f + dk * LN2_HI
}

/// fdlibm `__kernel_sin(x, y)` on [-pi/4, pi/4], `y` the tail of the argument.
#[inline(always)]
fn kernel_sin(x: f64, y: f64) -> f64 {
    const S1: f64 = -1.66666666666666324348e-01;
    const S2: f64 = 8.33333333332248946124e-03;
    const S3: f64 = -1.98412698298579493134e-04;
    const S4: f64 = 2.75573137070700676789e-06;
    const S5: f64 = -2.50507602534068634195e-08;
    const S6: f64 = 1.58969099521155010221e-10;
    let z = x * x;
    let w = z * z;
    let r = S2 + z * (S3 + z * S4) + z * w * (S5 + z * S6);
    let v = z * x;
    x - ((z * (0.5 * y - v * r) - y) - v * S1)
}

/// fdlibm/musl `__kernel_cos(x, y)` on [-pi/4, pi/4], `y` the tail of the argument.
#[inline(always)]
fn kernel_cos(x: f64, y: f64) -> f64 {
    const C1: f64 = 4.16666666666666019037e-02;
    const C2: f64 = -1.38888888888741095749e-03;
    const C3: f64 = 2.48015872894767294178e-05;
    const C4: f64 = -2.75573143513906633035e-07;
    const C5: f64 = 2.08757232129817482790e-09;
    const C6: f64 = -1.13596475577881948265e-11;
    let z = x * x;
    let w = z * z;
    let r = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    w + (((1.0 - w) - hz) + (z * r - x * y))
}

/// 2/pi.
const INV_PIO2: f64 = core::f64::consts::FRAC_2_PI;
/// First 32 bits of pi/2 (fdlibm `pio2_1`): `n * PIO2_1` is exact for |n| < 2^20.
const PIO2_1: f64 = f64::from_bits(0x3FF9_21FB_5440_0000);
/// Next 32 bits of pi/2 (fdlibm `pio2_2`).
const PIO2_2: f64 = f64::from_bits(0x3DD0_B461_1A60_0000);
/// pi/2 - PIO2_1 - PIO2_2 rounded (fdlibm `pio2_2t`).
const PIO2_2T: f64 = f64::from_bits(0x3BA3_198A_2E03_7073);
/// 1.5 * 2^52: adding and subtracting it rounds to the nearest integer.
const TOINT: f64 = 1.5 / f64::EPSILON;

/// `(sin x, cos x)` for |x| < 1e5 (tested; the generator uses [0, 2 pi)).
///
/// Cody–Waite reduction by pi/2 to a double-double remainder (about 118 bits
/// of pi/2, an error-free two-sum), then the fdlibm kernels; branch-free
/// (quadrant selection by selects and sign-bit flips), so it vectorises.
/// Measured error against std's `f64::sin`/`f64::cos`: see the
/// `sincos_accuracy` test (about 1 ulp).
#[inline(always)]
pub fn sincos(x: f64) -> (f64, f64) {
    let t = x * INV_PIO2 + TOINT;
    let q = t.to_bits(); // the low bits hold n mod 2^k (two's complement)
    let n = t - TOINT;
    let r0 = x - n * PIO2_1; // exact (Sterbenz; n * PIO2_1 exact)
    let w = n * PIO2_2; // exact
                        // Two-sum s + err = r0 - w, exactly.
    let s = r0 - w;
    let bb = s - r0;
    let err = (r0 - (s - bb)) + (-w - bb);
    let e = err - n * PIO2_2T;
    let y0 = s + e;
    let y1 = (s - y0) + e;
    let ks = kernel_sin(y0, y1);
    let kc = kernel_cos(y0, y1);
    // Quadrant n mod 4: sin = ks, kc, -ks, -kc; cos = kc, -ks, -kc, ks.
    let odd = q & 1 != 0;
    let sin_mag = if odd { kc } else { ks };
    let cos_mag = if odd { ks } else { kc };
    let sin_flip = (q & 2) << 62;
    let cos_flip = (q.wrapping_add(1) & 2) << 62;
    (
        f64::from_bits(sin_mag.to_bits() ^ sin_flip),
        f64::from_bits(cos_mag.to_bits() ^ cos_flip),
    )
}

/// `sin x` via [`sincos`].
#[inline]
pub fn sin(x: f64) -> f64 {
    sincos(x).0
}

/// `cos x` via [`sincos`].
#[inline]
pub fn cos(x: f64) -> f64 {
    sincos(x).1
}

/// Box–Muller: `(r cos(2 pi u2), r sin(2 pi u2))` with `r = sqrt(-2 ln u1) * scale`.
///
/// `u1` must be in (0, 1]; the multiplication by `scale` is applied to `r`
/// (so `scale = 1.0` changes nothing). This is exactly what the batched
/// functions compute for each lane.
#[inline(always)]
pub fn box_muller(u1: f64, u2: f64, scale: f64) -> (f64, f64) {
    let r = (-2.0 * ln(u1)).sqrt() * scale;
    let (s, c) = sincos(core::f64::consts::TAU * u2);
    (r * c, r * s)
}

// ---------------------------------------------------------------------------
// Scalar reference
// ---------------------------------------------------------------------------

/// The two uniforms `(u1, u2)` of `(key, round, step, pair)` with Philox4x32-`R`.
pub fn uniforms_at_r<const R: usize>(key: Key, round: u64, step: u32, pair: u32) -> (f64, f64) {
    uniforms_of(philox4x32::<R>(counter(round, step, pair), key.0))
}

/// The Box–Muller normals `(z0, z1)` of components `2 pair` and `2 pair + 1`,
/// scaled by `scale`, with Philox4x32-`R`.
fn box_muller_pair_at<const R: usize>(key: Key, round: u64, step: u32, pair: u32, scale: f64) -> (f64, f64) {
    let (u1, u2) = uniforms_at_r::<R>(key, round, step, pair);
    box_muller(u1, u2, scale)
}

// ---------------------------------------------------------------------------
// Lane kernels (generic; compiled once per backend)
// ---------------------------------------------------------------------------

/// Philox4x32-`R` of the counters of rounds `base .. base + LANES`.
///
/// Each 32-bit Philox word is kept in the low half of a `u64` lane (the high
/// half may hold garbage, which never reaches a low half: the multiplies read
/// only the low 32 bits, shifts right by 32 take products, and the output is
/// masked). That is the shape of `vpmuludq`, so the compiler vectorises the
/// rounds without any widening or narrowing shuffles.
#[inline(always)]
fn philox_lanes<const R: usize>(rk: &[[u32; 2]; R], base: u64, step: u32, pair: u32) -> [[u64; LANES]; 4] {
    const LO: u64 = 0xFFFF_FFFF;
    let mut x0 = [0u64; LANES];
    let mut x1 = [u64::from(step); LANES];
    let mut x2 = [u64::from(pair); LANES];
    let mut x3 = [0u64; LANES];
    for i in 0..LANES {
        let r = base.wrapping_add(i as u64);
        x0[i] = r & LO;
        x3[i] = r >> 32;
    }
    for k in rk {
        let (k0, k1) = (u64::from(k[0]), u64::from(k[1]));
        for i in 0..LANES {
            let p0 = (x0[i] & LO) * u64::from(PHILOX_M0);
            let p1 = (x2[i] & LO) * u64::from(PHILOX_M1);
            let n0 = (p1 >> 32) ^ x1[i] ^ k0;
            let n2 = (p0 >> 32) ^ x3[i] ^ k1;
            x1[i] = p1;
            x3[i] = p0;
            x0[i] = n0;
            x2[i] = n2;
        }
    }
    for i in 0..LANES {
        x0[i] &= LO;
        x1[i] &= LO;
        x2[i] &= LO;
        x3[i] &= LO;
    }
    [x0, x1, x2, x3]
}

/// [`philox_lanes`] in the backend `ISA`: the AVX-512F copy uses explicit
/// intrinsics that take a product's high word with a dword shuffle instead
/// of a 64-bit shift (both leave it in the low half; the 512-bit shuffle
/// runs on another port than the multiply and the shift): the same integer
/// results bit for bit, 11% more normals per second in `isac bench` on an
/// AVX-512 Xeon. The same in AVX2 was slower than LLVM's own vector code
/// (272 against 311 M/s), so the AVX2 copy keeps the generic code.
#[inline(always)]
fn philox_lanes_isa<const R: usize, const ISA: u8>(
    rk: &[[u32; 2]; R],
    base: u64,
    step: u32,
    pair: u32,
) -> [[u64; LANES]; 4] {
    #[cfg(target_arch = "x86_64")]
    if ISA == ISA_AVX512 {
        // SAFETY: only instantiated in the AVX-512F copy (see `multiversion!`).
        return unsafe { x86::philox8_avx512::<R>(rk, base, step, pair) };
    }
    philox_lanes::<R>(rk, base, step, pair)
}

/// The uniforms of `LANES` Philox blocks (words as returned by `philox_lanes`).
#[inline(always)]
fn uniform_lanes(w: &[[u64; LANES]; 4]) -> ([f64; LANES], [f64; LANES]) {
    let mut u1 = [0.0; LANES];
    let mut u2 = [0.0; LANES];
    for i in 0..LANES {
        u1[i] = u01_open_open((w[0][i] << 32) | w[1][i]);
        u2[i] = u01_open_open((w[2][i] << 32) | w[3][i]);
    }
    (u1, u2)
}

/// Box–Muller on `LANES` uniform pairs.
#[inline(always)]
fn box_muller_lanes(u1: &[f64; LANES], u2: &[f64; LANES], scale: f64) -> ([f64; LANES], [f64; LANES]) {
    let mut z0 = [0.0; LANES];
    let mut z1 = [0.0; LANES];
    for i in 0..LANES {
        let (a, b) = box_muller(u1[i], u2[i], scale);
        z0[i] = a;
        z1[i] = b;
    }
    (z0, z1)
}

/// Normals of one pair for rounds `first_round .. first_round + n` into the
/// given outputs (`None`: not stored), Box–Muller (`ZIG = false`) or the
/// ziggurat (`ZIG = true`; it skips an unneeded half and defers rejected
/// lanes to the scalar slow path after the vector loop, through `pending`,
/// empty on entry and on return).
#[inline(always)]
fn pair_generic<const R: usize, const ZIG: bool, const ISA: u8>(
    key: [u32; 2],
    rk: &[[u32; 2]; R],
    step: u32,
    pair: u32,
    first_round: u64,
    scale: f64,
    n: usize,
    mut even: Option<&mut [f64]>,
    mut odd: Option<&mut [f64]>,
    pending: &mut Pending,
) {
    let mut j = 0;
    while j < n {
        let m = (n - j).min(LANES);
        let keep = if m == LANES { u32::MAX } else { (1u32 << m) - 1 };
        let base = first_round.wrapping_add(j as u64);
        let w = philox_lanes_isa::<R, ISA>(rk, base, step, pair);
        let (z0, z1) = if ZIG {
            if pending.n > PENDING - 2 * LANES {
                pending.flush::<R>(
                    key,
                    step,
                    pair,
                    first_round,
                    scale,
                    even.as_deref_mut(),
                    odd.as_deref_mut(),
                );
            }
            let z0 = if even.is_some() {
                let (ww, z, mask) = zig_fast_lanes::<ISA>(&w[0], &w[1], scale);
                if mask & keep != 0 {
                    pending.push(mask & keep, j, 0, &ww);
                }
                z
            } else {
                [0.0; LANES]
            };
            let z1 = if odd.is_some() {
                let (ww, z, mask) = zig_fast_lanes::<ISA>(&w[2], &w[3], scale);
                if mask & keep != 0 {
                    pending.push(mask & keep, j, 1, &ww);
                }
                z
            } else {
                [0.0; LANES]
            };
            (z0, z1)
        } else {
            let (u1, u2) = uniform_lanes(&w);
            box_muller_lanes(&u1, &u2, scale)
        };
        if m == LANES {
            if let Some(e) = even.as_deref_mut() {
                e[j..j + LANES].copy_from_slice(&z0);
            }
            if let Some(o) = odd.as_deref_mut() {
                o[j..j + LANES].copy_from_slice(&z1);
            }
        } else {
            if let Some(e) = even.as_deref_mut() {
                e[j..n].copy_from_slice(&z0[..m]);
            }
            if let Some(o) = odd.as_deref_mut() {
                o[j..n].copy_from_slice(&z1[..m]);
            }
        }
        j += LANES;
    }
    if ZIG && pending.n != 0 {
        pending.flush::<R>(key, step, pair, first_round, scale, even, odd);
    }
}

/// Generic body of [`Transform::pair`] (`ZIG`: the ziggurat, else Box–Muller).
#[inline(always)]
fn pair_body<const R: usize, const ZIG: bool, const ISA: u8>(
    key: Key,
    step: u32,
    pair: u32,
    first_round: u64,
    scale: f64,
    even: &mut [f64],
    odd: &mut [f64],
) {
    let rk = round_keys::<R>(key.0);
    let n = even.len();
    pair_generic::<R, ZIG, ISA>(
        key.0,
        &rk,
        step,
        pair,
        first_round,
        scale,
        n,
        Some(even),
        Some(odd),
        &mut Pending::new(),
    );
}

/// Generic body of [`Transform::fill`] (`ZIG`: the ziggurat, else Box–Muller).
#[inline(always)]
fn fill_body<const R: usize, const ZIG: bool, const ISA: u8>(
    key: Key,
    step: u32,
    comps: Range<u32>,
    first_round: u64,
    scale: f64,
    out: &mut [f64],
) {
    let n = out.len() / comps.len().max(1);
    let rk = round_keys::<R>(key.0);
    // One slow-path queue for all pairs (each pair empties it before the next).
    let mut pending = Pending::new();
    let mut rest = out;
    let mut c = comps.start;
    // Three calls, each with its constant `None`/`Some` pattern, so that each
    // copy of `pair_generic` drops the half it does not store (one call with
    // the pattern as data ran 1.4% more instructions under callgrind).
    while c < comps.end {
        let pair = c / 2;
        if c % 2 == 1 {
            let (o, r) = rest.split_at_mut(n);
            pair_generic::<R, ZIG, ISA>(
                key.0,
                &rk,
                step,
                pair,
                first_round,
                scale,
                n,
                None,
                Some(o),
                &mut pending,
            );
            rest = r;
            c += 1;
        } else if c + 1 < comps.end {
            let (e, r) = rest.split_at_mut(n);
            let (o, r) = r.split_at_mut(n);
            pair_generic::<R, ZIG, ISA>(
                key.0,
                &rk,
                step,
                pair,
                first_round,
                scale,
                n,
                Some(e),
                Some(o),
                &mut pending,
            );
            rest = r;
            c += 2;
        } else {
            let (e, r) = rest.split_at_mut(n);
            pair_generic::<R, ZIG, ISA>(
                key.0,
                &rk,
                step,
                pair,
                first_round,
                scale,
                n,
                Some(e),
                None,
                &mut pending,
            );
            rest = r;
            c += 1;
        }
    }
}

/// Generic body of [`uniform_pair_r`].
#[inline(always)]
fn uniform_pair_generic<const R: usize>(
    key: Key,
    step: u32,
    pair: u32,
    first_round: u64,
    u1: &mut [f64],
    u2: &mut [f64],
) {
    let rk = round_keys::<R>(key.0);
    let n = u1.len();
    let mut j = 0;
    while j < n {
        let m = (n - j).min(LANES);
        let w = philox_lanes::<R>(&rk, first_round.wrapping_add(j as u64), step, pair);
        let (a, b) = uniform_lanes(&w);
        if m == LANES {
            u1[j..j + LANES].copy_from_slice(&a);
            u2[j..j + LANES].copy_from_slice(&b);
        } else {
            u1[j..n].copy_from_slice(&a[..m]);
            u2[j..n].copy_from_slice(&b[..m]);
        }
        j += LANES;
    }
}

/// Generic body of [`box_muller_slices`].
#[inline(always)]
fn box_muller_generic(scale: f64, u1: &[f64], u2: &[f64], z0: &mut [f64], z1: &mut [f64]) {
    let n = u1.len();
    let full = n / LANES * LANES;
    let mut j = 0;
    while j < full {
        let a: &[f64; LANES] = u1[j..j + LANES].try_into().unwrap();
        let b: &[f64; LANES] = u2[j..j + LANES].try_into().unwrap();
        let (c, s) = box_muller_lanes(a, b, scale);
        z0[j..j + LANES].copy_from_slice(&c);
        z1[j..j + LANES].copy_from_slice(&s);
        j += LANES;
    }
    for j in full..n {
        let (c, s) = box_muller(u1[j], u2[j], scale);
        z0[j] = c;
        z1[j] = s;
    }
}

// ---------------------------------------------------------------------------
// Ziggurat (Marsaglia & Tsang 2000, with Doornik's 2005 ZIGNOR tables)
// ---------------------------------------------------------------------------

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
/// slow path's extra Philox blocks, see [`Transform::pair_at`]).
pub const ZIG_MAX_COMPONENTS: u32 = 1 << 25;
/// Extra Philox blocks available to one rejected draw (see the slow path).
const ZIG_MAX_ATTEMPTS: u32 = 64;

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
const fn sqrt_const(a: f64) -> f64 {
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
const fn exp_const(t: f64) -> f64 {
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
const ONE_BITS: u64 = 0x3FF0_0000_0000_0000;

/// The fast path of one 64-bit word: `(±x, accepted)`.
///
/// Bits 0-7: layer `i`; bit 8: sign; bits 12-63: `u` in [0, 1) (52 bits,
/// exact). `x = u * x[i]`; accepted iff `u < k[i]` (then `x < x[i+1]`, the
/// point is inside the ziggurat's core). Branch-free and table lookups only,
/// so it vectorises (with gathers).
#[inline(always)]
fn zig_fast(w: u64) -> (f64, bool) {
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
fn zig_slow<const R: usize>(key: [u32; 2], round: u64, step: u32, pair: u32, half: u32, w: u64, scale: f64) -> f64 {
    let (first, ln_y) = zig_slow_first::<R>(key, round, step, pair, half, w);
    zig_slow_finish::<R>(key, round, step, pair, half, w, scale, first, ln_y)
}

/// Philox4x32-`R` of extra block `a` of `(round, step, pair, half)`.
#[inline(always)]
fn zig_extra_block<const R: usize>(key: [u32; 2], round: u64, step: u32, pair: u32, half: u32, a: u32) -> [u32; 4] {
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
fn zig_wedge_ln(i: usize, v0: u64) -> f64 {
    ln(ZIG.f[i] + u01_open_open(v0) * (ZIG.f[i + 1] - ZIG.f[i]))
}

/// First, branch-free part of the slow path of `w`: extra block 0 and the
/// wedge test's `ln` for it (computed even for layer 0, where it is unused),
/// so that [`Pending::flush`] can overlap many of them.
#[inline(always)]
fn zig_slow_first<const R: usize>(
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
fn zig_slow_finish<const R: usize>(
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
fn zig_normal<const R: usize>(key: [u32; 2], round: u64, step: u32, pair: u32, half: u32, w: u64, scale: f64) -> f64 {
    let (x, ok) = zig_fast(w);
    if ok {
        x * scale
    } else {
        zig_slow::<R>(key, round, step, pair, half, w, scale)
    }
}

/// Instruction set of a compiled copy (const generic of the ziggurat kernels).
const ISA_PORTABLE: u8 = 0;
const ISA_AVX2: u8 = 1;
const ISA_AVX512: u8 = 2;

/// The fast path of `LANES` words (`hi:lo` in the low halves of the lanes):
/// the words, `±x * scale` per lane (garbage where rejected) and the mask of
/// rejected lanes. The AVX2 / AVX-512F copies use explicit gathers and
/// compare-to-mask (LLVM does not gather both tables by itself); they
/// perform the same IEEE operations as [`zig_fast`], lane by lane.
#[inline(always)]
fn zig_fast_lanes<const ISA: u8>(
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

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{LANES, ONE_BITS, PHILOX_M0, PHILOX_M1, ZIG};
    use core::arch::x86_64::*;

    const _: () = assert!(LANES == 8);

    /// [`super::philox_lanes`] with AVX-512F: one 64-bit lane per block,
    /// its Philox word in the low half (the high half is don't-care until
    /// the final mask, as in the generic code).
    #[target_feature(enable = "avx512f")]
    #[inline]
    pub(super) unsafe fn philox8_avx512<const R: usize>(
        rk: &[[u32; 2]; R],
        base: u64,
        step: u32,
        pair: u32,
    ) -> [[u64; LANES]; 4] {
        let lo = _mm512_set1_epi64(0xFFFF_FFFF);
        let rounds = _mm512_add_epi64(_mm512_set1_epi64(base as i64), _mm512_set_epi64(7, 6, 5, 4, 3, 2, 1, 0));
        let mut x0 = rounds;
        let mut x1 = _mm512_set1_epi64(i64::from(step));
        let mut x2 = _mm512_set1_epi64(i64::from(pair));
        let mut x3 = _mm512_srli_epi64::<32>(rounds);
        let (m0, m1) = (
            _mm512_set1_epi64(i64::from(PHILOX_M0)),
            _mm512_set1_epi64(i64::from(PHILOX_M1)),
        );
        for k in rk {
            let (k0, k1) = (_mm512_set1_epi64(i64::from(k[0])), _mm512_set1_epi64(i64::from(k[1])));
            let p0 = _mm512_mul_epu32(x0, m0);
            let p1 = _mm512_mul_epu32(x2, m1);
            // The high words of the products into the low halves.
            let h0 = _mm512_shuffle_epi32::<0b10_11_00_01>(p0);
            let h1 = _mm512_shuffle_epi32::<0b10_11_00_01>(p1);
            // a ^ b ^ c
            x0 = _mm512_ternarylogic_epi64::<0x96>(h1, x1, k0);
            x2 = _mm512_ternarylogic_epi64::<0x96>(h0, x3, k1);
            x1 = p1;
            x3 = p0;
        }
        let mut out = [[0u64; LANES]; 4];
        for (o, x) in out.iter_mut().zip([x0, x1, x2, x3]) {
            _mm512_storeu_si512(o.as_mut_ptr().cast(), _mm512_and_si512(x, lo));
        }
        out
    }

    /// [`super::zig_fast`] on 8 lanes with AVX-512F.
    #[target_feature(enable = "avx512f")]
    #[inline]
    pub(super) unsafe fn zig_fast8_avx512(w: &[u64; LANES], scale: f64) -> ([f64; LANES], u32) {
        let w = _mm512_loadu_si512(w.as_ptr().cast());
        let idx = _mm512_and_si512(w, _mm512_set1_epi64(0xFF));
        let ubits = _mm512_or_si512(_mm512_srli_epi64::<12>(w), _mm512_set1_epi64(ONE_BITS as i64));
        let u = _mm512_sub_pd(_mm512_castsi512_pd(ubits), _mm512_set1_pd(1.0));
        let xi = _mm512_i64gather_pd::<8>(idx, ZIG.x.as_ptr());
        let ki = _mm512_i64gather_pd::<8>(idx, ZIG.k.as_ptr());
        let x = _mm512_mul_pd(u, xi);
        let sign = _mm512_slli_epi64::<55>(_mm512_and_si512(w, _mm512_set1_epi64(0x100)));
        let xs = _mm512_castsi512_pd(_mm512_xor_si512(_mm512_castpd_si512(x), sign));
        let z = _mm512_mul_pd(xs, _mm512_set1_pd(scale));
        // Rejected: !(u < k).
        let rej = _mm512_cmp_pd_mask::<_CMP_NLT_UQ>(u, ki);
        let mut out = [0.0; LANES];
        _mm512_storeu_pd(out.as_mut_ptr(), z);
        (out, u32::from(rej))
    }

    /// [`super::zig_fast`] on 8 lanes (two halves of 4) with AVX2.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) unsafe fn zig_fast8_avx2(w: &[u64; LANES], scale: f64) -> ([f64; LANES], u32) {
        let mut out = [0.0; LANES];
        let mut mask = 0u32;
        for h in 0..2 {
            let w = _mm256_loadu_si256(w.as_ptr().add(4 * h).cast());
            let idx = _mm256_and_si256(w, _mm256_set1_epi64x(0xFF));
            let ubits = _mm256_or_si256(_mm256_srli_epi64::<12>(w), _mm256_set1_epi64x(ONE_BITS as i64));
            let u = _mm256_sub_pd(_mm256_castsi256_pd(ubits), _mm256_set1_pd(1.0));
            let xi = _mm256_i64gather_pd::<8>(ZIG.x.as_ptr(), idx);
            let ki = _mm256_i64gather_pd::<8>(ZIG.k.as_ptr(), idx);
            let x = _mm256_mul_pd(u, xi);
            let sign = _mm256_slli_epi64::<55>(_mm256_and_si256(w, _mm256_set1_epi64x(0x100)));
            let xs = _mm256_castsi256_pd(_mm256_xor_si256(_mm256_castpd_si256(x), sign));
            let z = _mm256_mul_pd(xs, _mm256_set1_pd(scale));
            let rej = _mm256_cmp_pd::<_CMP_NLT_UQ>(u, ki);
            _mm256_storeu_pd(out.as_mut_ptr().add(4 * h), z);
            mask |= (_mm256_movemask_pd(rej) as u32) << (4 * h);
        }
        (out, mask)
    }
}

/// Rejected lanes waiting for the slow path: (round offset, half, word).
struct Pending {
    j: [u32; PENDING],
    half: [u32; PENDING],
    w: [u64; PENDING],
    n: usize,
}

/// Capacity of [`Pending`] (flushed when fewer than `2 LANES` slots remain).
const PENDING: usize = 64;

impl Pending {
    #[inline(always)]
    fn new() -> Self {
        Pending {
            j: [0; PENDING],
            half: [0; PENDING],
            w: [0; PENDING],
            n: 0,
        }
    }

    /// Records the lanes of `mask` (block at round offset `j`).
    #[inline(always)]
    fn push(&mut self, mut mask: u32, j: usize, half: u32, w: &[u64; LANES]) {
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
    fn flush<const R: usize>(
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
/// scaled, with Philox4x32-`R` (scalar reference of [`Transform::pair`]).
///
/// The main block is the same Philox4x32-`R` block as Box–Muller's,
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
fn ziggurat_pair_at<const R: usize>(key: Key, round: u64, step: u32, pair: u32, scale: f64) -> (f64, f64) {
    assert!(pair < ZIG_MAX_COMPONENTS / 2, "ziggurat: component out of range");
    let w = philox4x32::<R>(counter(round, step, pair), key.0);
    let v0 = (u64::from(w[0]) << 32) | u64::from(w[1]);
    let v1 = (u64::from(w[2]) << 32) | u64::from(w[3]);
    (
        zig_normal::<R>(key.0, round, step, pair, 0, v0, scale),
        zig_normal::<R>(key.0, round, step, pair, 1, v1, scale),
    )
}

// ---------------------------------------------------------------------------
// Backends and run-time dispatch
// ---------------------------------------------------------------------------

/// The instruction sets a [`Backend`] is compiled for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Isa {
    /// Baseline code (SSE2 on x86-64).
    Portable,
    /// AVX2 (4 lanes of f64).
    Avx2,
    /// AVX-512F (8 lanes of f64).
    Avx512,
}

/// Which compiled copy of the kernels to run. All give bit-identical results;
/// only the speed differs.
///
/// A `Backend` other than [`Backend::portable`] can only be obtained after the
/// CPU was found to support it, which is what makes the dispatch sound.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Backend(Isa);

impl Backend {
    /// The portable copy (baseline x86-64 SSE2, or any other target).
    pub const fn portable() -> Self {
        Backend(Isa::Portable)
    }

    /// The AVX2 copy, if this CPU has AVX2.
    pub fn avx2() -> Option<Self> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            return Some(Backend(Isa::Avx2));
        }
        None
    }

    /// The AVX-512F copy, if this CPU has AVX-512F.
    pub fn avx512() -> Option<Self> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx512f") {
            return Some(Backend(Isa::Avx512));
        }
        None
    }

    /// The fastest copy this CPU supports (AVX-512F, else AVX2, else portable).
    pub fn best() -> Self {
        Self::avx512().or_else(Self::avx2).unwrap_or(Self::portable())
    }

    /// The instruction set this copy uses; the CPU is known to have it.
    pub fn isa(self) -> Isa {
        self.0
    }

    /// The fastest copy this CPU supports that is at most `cap`.
    pub fn at_most(cap: Isa) -> Self {
        match cap {
            Isa::Avx512 => Self::best(),
            Isa::Avx2 => Self::avx2().unwrap_or(Self::portable()),
            Isa::Portable => Self::portable(),
        }
    }

    /// "portable", "avx2" or "avx512f".
    pub fn name(self) -> &'static str {
        match self.0 {
            Isa::Portable => "portable",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512f",
        }
    }
}

/// Compiles a generic body three times (plain, AVX2, AVX-512F) and
/// dispatches on a [`Backend`]. No FMA is enabled, and Rust never contracts
/// `a * b + c`, so the three copies compute bit-identical results. With
/// `[extra, ...]` after the body's name, the body takes those const generics
/// after `R` and then the instruction set (`ISA_PORTABLE`, `ISA_AVX2`,
/// `ISA_AVX512`), so that it can use explicit intrinsics in the copy
/// compiled for them.
macro_rules! multiversion {
    ($name:ident => $generic:ident ($($arg:ident : $ty:ty),* $(,)?)) => {
        multiversion!(@emit $name, $generic, (), ($($arg : $ty),*));
    };
    ($name:ident => $generic:ident [$($extra:tt),*] ($($arg:ident : $ty:ty),* $(,)?)) => {
        multiversion!(@emit $name, $generic, ([$($extra),*]), ($($arg : $ty),*));
    };
    (@call $generic:ident, $isa:ident, (), ($($arg:ident),*)) => { $generic::<R>($($arg),*) };
    (@call $generic:ident, $isa:ident, ([$($extra:tt),*]), ($($arg:ident),*)) => {
        $generic::<R, $($extra,)* $isa>($($arg),*)
    };
    (@emit $name:ident, $generic:ident, ($($with:tt)?), ($($arg:ident : $ty:ty),*)) => {
        mod $name {
            #[allow(unused_imports)]
            use super::*;

            #[inline(never)]
            fn portable<const R: usize>($($arg: $ty),*) {
                multiversion!(@call $generic, ISA_PORTABLE, ($($with)?), ($($arg),*))
            }

            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2")]
            #[inline(never)]
            unsafe fn avx2<const R: usize>($($arg: $ty),*) {
                multiversion!(@call $generic, ISA_AVX2, ($($with)?), ($($arg),*))
            }

            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx512f")]
            #[inline(never)]
            unsafe fn avx512<const R: usize>($($arg: $ty),*) {
                multiversion!(@call $generic, ISA_AVX512, ($($with)?), ($($arg),*))
            }

            #[inline(always)]
            pub(super) fn run<const R: usize>(backend: Backend, $($arg: $ty),*) {
                match backend.0 {
                    Isa::Portable => portable::<R>($($arg),*),
                    // SAFETY: `Backend(Isa::Avx2)` is only built by
                    // `Backend::avx2` after `is_x86_feature_detected!("avx2")`.
                    #[cfg(target_arch = "x86_64")]
                    Isa::Avx2 => unsafe { avx2::<R>($($arg),*) },
                    // SAFETY: likewise, after detecting "avx512f".
                    #[cfg(target_arch = "x86_64")]
                    Isa::Avx512 => unsafe { avx512::<R>($($arg),*) },
                    #[cfg(not(target_arch = "x86_64"))]
                    _ => portable::<R>($($arg),*),
                }
            }
        }
    };
}

multiversion!(mv_pair => pair_body[false](
    key: Key, step: u32, pair: u32, first_round: u64, scale: f64,
    even: &mut [f64], odd: &mut [f64],
));
multiversion!(mv_fill => fill_body[false](
    key: Key, step: u32, comps: Range<u32>, first_round: u64, scale: f64, out: &mut [f64],
));
multiversion!(mv_zig_pair => pair_body[true](
    key: Key, step: u32, pair: u32, first_round: u64, scale: f64,
    even: &mut [f64], odd: &mut [f64],
));
multiversion!(mv_zig_fill => fill_body[true](
    key: Key, step: u32, comps: Range<u32>, first_round: u64, scale: f64, out: &mut [f64],
));
multiversion!(mv_uniform => uniform_pair_generic(
    key: Key, step: u32, pair: u32, first_round: u64, u1: &mut [f64], u2: &mut [f64],
));

/// `box_muller_generic` with a (unused) rounds parameter, for the macro.
#[inline(always)]
fn box_muller_generic_r<const R: usize>(scale: f64, u1: &[f64], u2: &[f64], z0: &mut [f64], z1: &mut [f64]) {
    box_muller_generic(scale, u1, u2, z0, z1)
}
multiversion!(mv_box_muller => box_muller_generic_r(
    scale: f64, u1: &[f64], u2: &[f64], z0: &mut [f64], z1: &mut [f64],
));

// ---------------------------------------------------------------------------
// Public API: the two transforms
// ---------------------------------------------------------------------------

/// How the Philox block of a pair of components becomes its two normals.
/// Both read the same block: use one transform for a given key, not both.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Transform {
    /// The ziggurat (the default): exact, a scalar slow path for a few
    /// percent of draws; components `0 .. 2^25` ([`ZIG_MAX_COMPONENTS`]).
    Ziggurat,
    /// Box–Muller: one `ln` and one `sincos` per pair; components `0 .. 2^33`.
    BoxMuller,
}

impl Transform {
    /// The normals `(z0, z1)` of components `2 pair` and `2 pair + 1` of one
    /// round at step `step`, scaled by `scale`, with Philox4x32-`R` (the
    /// scalar reference: the batched forms equal it bit for bit).
    ///
    /// # Panics
    /// Ziggurat: if `pair >= 2^24` (components beyond [`ZIG_MAX_COMPONENTS`]).
    pub fn pair_at<const R: usize>(self, key: Key, round: u64, step: u32, pair: u32, scale: f64) -> (f64, f64) {
        match self {
            Transform::Ziggurat => ziggurat_pair_at::<R>(key, round, step, pair, scale),
            Transform::BoxMuller => box_muller_pair_at::<R>(key, round, step, pair, scale),
        }
    }

    /// Component `comp` of round `round` at step `step`, scaled by `scale`
    /// (scalar reference of [`Transform::fill`]).
    ///
    /// # Panics
    /// As [`Transform::pair_at`].
    pub fn at<const R: usize>(self, key: Key, round: u64, step: u32, comp: u32, scale: f64) -> f64 {
        let (z0, z1) = self.pair_at::<R>(key, round, step, comp / 2, scale);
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
    /// BigCrush; 10 is the default). `even[j]` is `self.pair_at(key,
    /// first_round + j, step, pair, scale).0` bit for bit, whatever the
    /// backend and whatever `n` (any `n`, not only multiples of [`LANES`]).
    /// Rounds wrap modulo 2^64.
    ///
    /// # Panics
    /// If `odd.len() != even.len()`, and as [`Transform::pair_at`].
    #[allow(clippy::too_many_arguments)]
    pub fn pair<const R: usize>(
        self,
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
        match self {
            Transform::Ziggurat => {
                assert!(pair < ZIG_MAX_COMPONENTS / 2, "ziggurat: component out of range");
                mv_zig_pair::run::<R>(backend, key, step, pair, first_round, scale, even, odd)
            }
            Transform::BoxMuller => mv_pair::run::<R>(backend, key, step, pair, first_round, scale, even, odd),
        }
    }

    /// Components `comps` at step `step` for `n` rounds from `first_round`,
    /// scaled by `scale`, component-major: `out[(c - comps.start) * n + j]`
    /// is component `c` of round `first_round + j`, with `n = out.len() /
    /// comps.len()`; Philox4x32-`R`. Each value equals `self.at(key,
    /// first_round + j, step, c, scale)` bit for bit, so it does not depend
    /// on `comps` (nested noise). When `comps` starts or ends in the middle
    /// of a pair, the other half of that pair is computed and discarded.
    ///
    /// # Panics
    /// If `out.len()` is not a multiple of `comps.len()` (or not 0 when
    /// `comps` is empty), and as [`Transform::pair_at`].
    #[allow(clippy::too_many_arguments)]
    pub fn fill<const R: usize>(
        self,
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
        match self {
            Transform::Ziggurat => {
                assert!(comps.end <= ZIG_MAX_COMPONENTS, "ziggurat: component out of range");
                mv_zig_fill::run::<R>(backend, key, step, comps, first_round, scale, out)
            }
            Transform::BoxMuller => mv_fill::run::<R>(backend, key, step, comps, first_round, scale, out),
        }
    }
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

/// Box–Muller of the uniform slices `u1`, `u2` (in (0, 1]) into `z0` (cos) and
/// `z1` (sin), scaled by `scale` (the transcendental part only; for
/// measurements and tests). Lane `j` equals `box_muller(u1[j], u2[j], scale)`.
///
/// # Panics
/// If the four slices do not all have the same length.
pub fn box_muller_slices(backend: Backend, scale: f64, u1: &[f64], u2: &[f64], z0: &mut [f64], z1: &mut [f64]) {
    let n = u1.len();
    assert!(
        u2.len() == n && z0.len() == n && z1.len() == n,
        "box_muller_slices: lengths differ"
    );
    mv_box_muller::run::<0>(backend, scale, u1, u2, z0, z1)
}

// ---------------------------------------------------------------------------
// The loop's API: the ziggurat with Philox4x32-10
// ---------------------------------------------------------------------------

/// [`Transform::fill`] of the ziggurat with Philox4x32-10: `out[(c -
/// comps.start) * n + j]` is `normal_at(key, first_round + j, step, c, scale)`.
///
/// # Panics
/// As [`Transform::fill`].
pub fn fill(backend: Backend, key: Key, step: u32, comps: Range<u32>, first_round: u64, scale: f64, out: &mut [f64]) {
    Transform::Ziggurat.fill::<ROUNDS>(backend, key, step, comps, first_round, scale, out)
}

/// Scalar reference of [`fill`].
pub fn normal_at(key: Key, round: u64, step: u32, comp: u32, scale: f64) -> f64 {
    Transform::Ziggurat.at::<ROUNDS>(key, round, step, comp, scale)
}

// ---------------------------------------------------------------------------
// Tests: known answers, accuracy of ln/sin/cos, bit-identity of the backends
// ---------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;

    /// Random123 `tests/kat_vectors` (github.com/DEShawResearch/random123,
    /// commit 9545ff6413f258be2f04c1d319d99aaef7521150, lines 24-29):
    /// rounds, CTR (4 words), KEY (2 words), EXPECTED (4 words).
    /// (rounds, counter, key, expected output).
    type Kat = (usize, [u32; 4], [u32; 2], [u32; 4]);
    const KAT: [Kat; 6] = [
        (
            7,
            [0, 0, 0, 0],
            [0, 0],
            [0x5f6fb709, 0x0d893f64, 0x4f121f81, 0x4f730a48],
        ),
        (
            7,
            [0xffffffff; 4],
            [0xffffffff; 2],
            [0x5207ddc2, 0x45165e59, 0x4d8ee751, 0x8c52f662],
        ),
        (
            7,
            [0x243f6a88, 0x85a308d3, 0x13198a2e, 0x03707344],
            [0xa4093822, 0x299f31d0],
            [0x4dfccaba, 0x190a87f0, 0xc47362ba, 0xb6b5242a],
        ),
        (
            10,
            [0, 0, 0, 0],
            [0, 0],
            [0x6627e8d5, 0xe169c58d, 0xbc57ac4c, 0x9b00dbd8],
        ),
        (
            10,
            [0xffffffff; 4],
            [0xffffffff; 2],
            [0x408f276d, 0x41c83b0e, 0xa20bc7c6, 0x6d5451fd],
        ),
        (
            10,
            [0x243f6a88, 0x85a308d3, 0x13198a2e, 0x03707344],
            [0xa4093822, 0x299f31d0],
            [0xd16cfe09, 0x94fdcceb, 0x5001e420, 0x24126ea1],
        ),
    ];

    #[test]
    fn philox_known_answers() {
        for (rounds, ctr, key, want) in KAT {
            let got = match rounds {
                7 => philox4x32::<7>(ctr, key),
                10 => philox4x32_10(ctr, key),
                _ => unreachable!(),
            };
            assert_eq!(got, want, "philox4x32-{rounds} ctr {ctr:08x?} key {key:08x?}");
        }
    }

    #[test]
    fn lane_kernel_matches_scalar_philox() {
        // Counters straddling the 2^32 boundary of the round.
        let key = [0xa4093822, 0x299f31d0];
        let rk = round_keys::<10>(key);
        let base = (1u64 << 32) - 3;
        let w = philox_lanes::<10>(&rk, base, 0x85a308d3, 0x13198a2e);
        for i in 0..LANES {
            let r = base + i as u64;
            let want = philox4x32_10(counter(r, 0x85a308d3, 0x13198a2e), key);
            let got = [w[0][i], w[1][i], w[2][i], w[3][i]].map(|v| u32::try_from(v).unwrap());
            assert_eq!(got, want);
        }
    }

    /// SplitMix64, for test inputs.
    struct Sm(u64);
    impl Sm {
        fn next(&mut self) -> u64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        }
        fn unit(&mut self) -> f64 {
            (self.next() >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// |got - want| in units of the last place of `want`.
    fn ulps(got: f64, want: f64) -> f64 {
        if got == want {
            return 0.0;
        }
        let a = want.abs();
        let ulp = if a < f64::MIN_POSITIVE {
            f64::from_bits(1)
        } else {
            f64::from_bits(a.to_bits() + 1) - a
        };
        (got - want).abs() / ulp
    }

    #[test]
    fn uniforms_are_open_and_exact() {
        assert_eq!(u01_open_open(0), 2f64.powi(-53));
        assert_eq!(u01_open_open(u64::MAX), 1.0 - 2f64.powi(-53));
        let mut g = Sm(1);
        for _ in 0..100_000 {
            let b = g.next();
            let want = ((b >> 12) as f64 + 0.5) * 2f64.powi(-52); // exact: 53-bit odd integer
            assert_eq!(u01_open_open(b), want);
        }
    }

    #[test]
    fn reduction_constants() {
        // PIO2_1 + PIO2_2 + PIO2_2T is pi/2 to ~118 bits; as a double, pi/2.
        assert_eq!(PIO2_1 + (PIO2_2 + PIO2_2T), core::f64::consts::FRAC_PI_2);
        // 31 significant bits in PIO2_1, 32 in PIO2_2: n * PIO2_x is exact for |n| < 2^20.
        assert_eq!(PIO2_1.to_bits() & 0x3F_FFFF, 0);
        assert_eq!(PIO2_2.to_bits() & 0x1F_FFFF, 0);
    }

    /// Max ulp error of `ln` against std over edge and random inputs.
    pub(crate) fn ln_max_ulp() -> (f64, f64) {
        let mut worst: f64 = 0.0;
        let mut arg = 1.0;
        let mut check = |x: f64| {
            let e = ulps(ln(x), x.ln());
            if e > worst {
                worst = e;
                arg = x;
            }
        };
        // Edges: powers of two, around 1, around sqrt(2)/2 and sqrt(2), extremes.
        for k in -1022..=1023 {
            let p = 2f64.powi(k);
            check(p);
            for d in 1..4u64 {
                check(f64::from_bits(p.to_bits() + d));
                check(f64::from_bits(p.to_bits() - d));
            }
        }
        for b in [
            1.0f64,
            core::f64::consts::SQRT_2,
            core::f64::consts::FRAC_1_SQRT_2,
            0.5,
            2.0,
        ] {
            for d in 0..2000u64 {
                check(f64::from_bits(b.to_bits() + d));
                check(f64::from_bits(b.to_bits() - d));
            }
        }
        check(f64::MIN_POSITIVE);
        check(f64::MAX);
        check(2f64.powi(-53));
        check(1.0 - 2f64.powi(-53));
        let mut g = Sm(7);
        for _ in 0..2_000_000 {
            // The generator's own inputs (the u1 grid) ...
            check(u01_open_open(g.next()));
            // ... uniform on (0, 4) ...
            check(4.0 * g.unit() + f64::MIN_POSITIVE);
            // ... and random normal bit patterns over the whole exponent range.
            let bits = g.next() & 0x7FFF_FFFF_FFFF_FFFF;
            let x = f64::from_bits(bits);
            if x.is_normal() {
                check(x);
            }
        }
        (worst, arg)
    }

    /// Max ulp errors of (sin, cos) against std, and the worst arguments.
    pub(crate) fn sincos_max_ulp(lo: f64, hi: f64, random: usize) -> (f64, f64, f64, f64) {
        let (mut ws, mut wc, mut xs, mut xc) = (0.0f64, 0.0f64, 0.0, 0.0);
        let mut check = |x: f64| {
            let (s, c) = sincos(x);
            let es = ulps(s, x.sin());
            let ec = ulps(c, x.cos());
            if es > ws {
                ws = es;
                xs = x;
            }
            if ec > wc {
                wc = ec;
                xc = x;
            }
        };
        // Neighbourhoods of the multiples of pi/4 in range (incl. the nearest
        // doubles to k pi/2, where sin or cos is tiny).
        let k_lo = (lo / core::f64::consts::FRAC_PI_4).floor() as i64;
        let k_hi = (hi / core::f64::consts::FRAC_PI_4).ceil() as i64;
        for k in k_lo.max(-4000)..=k_hi.min(4000) {
            let c = k as f64 * core::f64::consts::FRAC_PI_4;
            for d in 0..64u64 {
                for x in [
                    f64::from_bits(c.to_bits() + d),
                    f64::from_bits(c.to_bits().wrapping_sub(d)),
                ] {
                    if x >= lo && x <= hi && x.is_finite() {
                        check(x);
                    }
                }
            }
        }
        for x in [
            0.0,
            -0.0,
            1e-300,
            1e-20,
            1e-9,
            0.1,
            core::f64::consts::PI,
            core::f64::consts::TAU,
        ] {
            if x >= lo && x <= hi {
                check(x);
            }
        }
        let mut g = Sm(11);
        for _ in 0..random {
            check(lo + (hi - lo) * g.unit());
            if lo <= 0.0 && hi >= core::f64::consts::TAU {
                // The generator's own arguments 2 pi u2.
                check(core::f64::consts::TAU * u01_open_open(g.next()));
            }
        }
        (ws, xs, wc, xc)
    }

    #[test]
    fn ln_accuracy() {
        let (worst, arg) = ln_max_ulp();
        println!("ln: max error {worst:.3} ulp vs std at x = {arg:e}");
        assert!(worst <= 1.0, "ln: {worst} ulp at {arg:e}");
    }

    #[test]
    fn sincos_accuracy() {
        for (lo, hi, n) in [
            (0.0, core::f64::consts::TAU, 2_000_000),
            (-core::f64::consts::TAU, core::f64::consts::TAU, 500_000),
            (-1e5, 1e5, 500_000),
        ] {
            let (ws, xs, wc, xc) = sincos_max_ulp(lo, hi, n);
            println!("sincos on [{lo:e}, {hi:e}]: sin max {ws:.3} ulp (x = {xs:e}), cos max {wc:.3} ulp (x = {xc:e})");
            assert!(
                ws <= 1.5 && wc <= 1.5,
                "sincos on [{lo}, {hi}]: {ws} ulp at {xs}, {wc} ulp at {xc}"
            );
        }
    }

    fn backends() -> Vec<Backend> {
        let mut v = vec![Backend::portable()];
        v.extend(Backend::avx2());
        v.extend(Backend::avx512());
        v
    }

    /// Checks `t`'s batched pairs against its scalar reference on every
    /// backend, over `trials` random keys, steps, pairs (some at the top of
    /// the ziggurat's range when `top`), first rounds and lengths; returns
    /// (normals, through the ziggurat's slow path, beyond its tail start).
    fn pairs_match_reference(t: Transform, seed: u64, trials: usize, top: bool) -> (usize, usize, usize) {
        let mut g = Sm(seed);
        let bs = backends();
        println!("backends tested: {:?}", bs.iter().map(|b| b.name()).collect::<Vec<_>>());
        let (mut slow, mut tails, mut total) = (0usize, 0usize, 0usize);
        for trial in 0..trials {
            let key = Key::from_u64(g.next());
            let step = g.next() as u32;
            let pair = match trial % 4 {
                0 if top => (1 << 24) - 1 - (g.next() % 3) as u32,
                _ => (g.next() % 40) as u32,
            };
            let first_round = match trial % 3 {
                0 => g.next() % 10_000,
                1 => (1u64 << 32) - (g.next() % 20), // straddles the 2^32 boundary
                _ => g.next(),
            };
            let n = [0, 1, 3, 7, 8, 9, 15, 16, 17, 100, 127, 128, 129, 1000, 2000][trial % 15];
            let scale = if trial % 2 == 0 { 1.0 } else { 0.37 };
            let mut reference: Option<(Vec<f64>, Vec<f64>)> = None;
            for &b in &bs {
                let mut e = vec![f64::NAN; n];
                let mut o = vec![f64::NAN; n];
                t.pair::<ROUNDS>(b, key, step, pair, first_round, scale, &mut e, &mut o);
                for j in 0..n {
                    let r = first_round.wrapping_add(j as u64);
                    let (z0, z1) = t.pair_at::<ROUNDS>(key, r, step, pair, scale);
                    assert_eq!(e[j].to_bits(), z0.to_bits(), "{t:?} {} trial {trial} j {j}", b.name());
                    assert_eq!(o[j].to_bits(), z1.to_bits(), "{t:?} {} trial {trial} j {j}", b.name());
                    if b == Backend::portable() && t == Transform::Ziggurat {
                        for (c, z) in [(2 * pair, z0), (2 * pair + 1, z1)] {
                            total += 1;
                            slow += usize::from(ziggurat_takes_slow_path_r::<10>(key, r, step, c));
                            tails += usize::from(z.abs() > ZIG_R * scale);
                        }
                    }
                }
                match &reference {
                    None => reference = Some((e, o)),
                    Some((re, ro)) => {
                        assert!(re.iter().zip(&e).all(|(a, b)| a.to_bits() == b.to_bits()));
                        assert!(ro.iter().zip(&o).all(|(a, b)| a.to_bits() == b.to_bits()));
                    }
                }
            }
        }
        (total, slow, tails)
    }

    #[test]
    fn batched_paths_match_scalar_reference_bit_for_bit() {
        pairs_match_reference(Transform::BoxMuller, 3, 300, false);
        let (total, slow, tails) = pairs_match_reference(Transform::Ziggurat, 13, 400, true);
        println!("{total} ziggurat normals per backend, {slow} through the slow path, {tails} in the tail");
        assert!(slow > 1000 && tails > 20, "slow path not exercised enough");
    }

    #[test]
    fn seven_round_option_matches_its_reference() {
        let key = Key::from_u64(99);
        for t in [Transform::BoxMuller, Transform::Ziggurat] {
            for &b in &backends() {
                let mut e = vec![0.0; 1037];
                let mut o = vec![0.0; 1037];
                t.pair::<7>(b, key, 5, 2, 1000, 1.0, &mut e, &mut o);
                let mut differs = 0;
                for j in 0..1037 {
                    let (z0, z1) = t.pair_at::<7>(key, 1000 + j as u64, 5, 2, 1.0);
                    assert_eq!((e[j].to_bits(), o[j].to_bits()), (z0.to_bits(), z1.to_bits()));
                    differs += usize::from(z0 != t.pair_at::<ROUNDS>(key, 1000 + j as u64, 5, 2, 1.0).0);
                }
                assert!(differs > 1000, "{t:?}: 7 and 10 rounds are different generators");
                let mut out = vec![0.0; 7 * 19];
                t.fill::<7>(b, key, 3, 5..12, 40, 1.0, &mut out);
                for (ci, c) in (5..12).enumerate() {
                    for j in 0..19 {
                        assert_eq!(
                            out[ci * 19 + j].to_bits(),
                            t.at::<7>(key, 40 + j as u64, 3, c, 1.0).to_bits()
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn fill_is_nested_and_matches_reference() {
        let key = Key::from_u64(0xDEAD_BEEF);
        for t in [Transform::BoxMuller, Transform::Ziggurat] {
            for &b in &backends() {
                let mut wide = vec![f64::NAN; 50 * 300];
                t.fill::<ROUNDS>(b, key, 42, 0..50, 77, 2.0, &mut wide);
                for (comps, n) in [
                    (0..50u32, 300usize),
                    (0..24, 128),
                    (0..10, 300),
                    (3..8, 13),
                    (4..5, 9),
                    (7..8, 1),
                    (0..1, 130),
                    (49..50, 300),
                ] {
                    let nc = comps.len();
                    let mut out = vec![f64::NAN; nc * n];
                    t.fill::<ROUNDS>(b, key, 42, comps.clone(), 77, 2.0, &mut out);
                    for (ci, c) in comps.clone().enumerate() {
                        for j in 0..n {
                            let want = t.at::<ROUNDS>(key, 77 + j as u64, 42, c, 2.0);
                            assert_eq!(out[ci * n + j].to_bits(), want.to_bits(), "{t:?} comp {c} round {j}");
                            if j < 300 {
                                assert_eq!(out[ci * n + j].to_bits(), wide[c as usize * 300 + j].to_bits());
                            }
                        }
                    }
                }
            }
            let mut out: [f64; 0] = [];
            t.fill::<ROUNDS>(Backend::portable(), key, 0, 3..3, 0, 1.0, &mut out);
        }
        let top = ZIG_MAX_COMPONENTS;
        let mut out = vec![0.0; 2 * 5];
        Transform::Ziggurat.fill::<ROUNDS>(Backend::best(), key, 0, top - 2..top, 0, 1.0, &mut out);
        assert_eq!(out[5 + 4], Transform::Ziggurat.at::<ROUNDS>(key, 4, 0, top - 1, 1.0));
    }

    #[test]
    fn uniform_and_box_muller_slices_match_reference() {
        let key = Key::from_u64(5);
        for &b in &backends() {
            let n = 131;
            let (mut u1, mut u2) = (vec![0.0; n], vec![0.0; n]);
            uniform_pair_r::<10>(b, key, 3, 4, 10, &mut u1, &mut u2);
            let (mut z0, mut z1) = (vec![0.0; n], vec![0.0; n]);
            box_muller_slices(b, 1.5, &u1, &u2, &mut z0, &mut z1);
            for j in 0..n {
                let (a, c) = uniforms_at_r::<10>(key, 10 + j as u64, 3, 4);
                assert_eq!((u1[j], u2[j]), (a, c));
                let (x, y) = Transform::BoxMuller.pair_at::<ROUNDS>(key, 10 + j as u64, 3, 4, 1.5);
                assert_eq!((z0[j].to_bits(), z1[j].to_bits()), (x.to_bits(), y.to_bits()));
            }
        }
    }

    #[test]
    fn ziggurat_tables_are_consistent() {
        let z = &ZIG;
        assert_eq!(z.x[1], ZIG_R);
        assert_eq!(z.x[ZIG_LAYERS], 0.0);
        assert_eq!(z.f[ZIG_LAYERS], 1.0);
        // Compile-time sqrt and exp agree with std to 1 ulp.
        for i in 2..ZIG_LAYERS {
            let a = -2.0 * ln(z.f[i]);
            assert!(ulps(sqrt_const(a), a.sqrt()) <= 1.0, "sqrt_const({a})");
        }
        for t in [-0.5 * ZIG_R * ZIG_R, -1.0, -0.001, 0.5, 3.0] {
            assert!(ulps(exp_const(t), t.exp()) <= 2.0, "exp_const({t})");
        }
        // x strictly decreasing, f increasing, f[i] = exp(-x^2/2), every
        // layer has area V, and the base strip equals R f(R) + the tail.
        let tail = (core::f64::consts::PI / 2.0).sqrt() * erfc_cf(ZIG_R / core::f64::consts::SQRT_2);
        assert!(
            ((z.x[0] * z.f[1]) - (ZIG_R * z.f[1] + tail)).abs() < 1e-11 * ZIG_V,
            "base strip"
        );
        for i in 1..ZIG_LAYERS {
            assert!(z.x[i + 1] < z.x[i] && z.f[i + 1] > z.f[i]);
            let e = (-0.5 * z.x[i] * z.x[i]).exp();
            assert!(((z.f[i] - e) / e).abs() < 1e-14, "f[{i}]");
            if i < ZIG_LAYERS - 1 {
                let area = z.x[i] * (z.f[i + 1] - z.f[i]);
                assert!((area - ZIG_V).abs() < 1e-13, "layer {i} area {area}");
            }
            assert_eq!(z.k[i], z.x[i + 1] / z.x[i]);
        }
        // The top layer closes the curve: its area is V to the precision of V.
        let top = z.x[ZIG_LAYERS - 1] * (1.0 - z.f[ZIG_LAYERS - 1]);
        assert!((top - ZIG_V).abs() < 1e-11, "top layer area {top}");
        // Against rand_distr 0.6's ziggurat_tables.rs (the same ZIGNOR tables,
        // printed to 18 digits by rand's utils/ziggurat_tables.py).
        for (i, want) in [
            (0, 3.910757959537090045),
            (2, 3.449278298560964462),
            (100, 1.731792314050707216),
            (255, 0.215241895913273806),
        ] {
            assert!((z.x[i] - want).abs() < 1e-12 * want, "x[{i}] {} vs {want}", z.x[i]);
        }
        let p = ziggurat_slow_path_probability();
        println!("slow-path probability {p:.6}, top layer area {top:.3e} vs V {ZIG_V:e}");
        assert!(p > 0.005 && p < 0.03);
    }

    /// erfc by its continued fraction (for x >= 2, error ~1e-16 relative).
    fn erfc_cf(x: f64) -> f64 {
        let mut f = 0.0;
        for k in (1..200).rev() {
            f = (k as f64 / 2.0) / (x + f);
        }
        (-x * x).exp() / core::f64::consts::PI.sqrt() / (x + f)
    }

    #[test]
    #[should_panic(expected = "component out of range")]
    fn ziggurat_rejects_components_beyond_the_limit() {
        let mut out = vec![0.0; 4];
        Transform::Ziggurat.fill::<ROUNDS>(
            Backend::portable(),
            Key::from_u64(1),
            0,
            ZIG_MAX_COMPONENTS - 1..ZIG_MAX_COMPONENTS + 1,
            0,
            1.0,
            &mut out,
        );
    }

    #[test]
    fn ziggurat_slow_path_sign_is_fair() {
        // The slow path keeps the main word's sign bit: it must stay fair.
        let key = Key::from_u64(0xABCD);
        let (mut pos, mut neg) = (0usize, 0usize);
        for r in 0..400_000u64 {
            for c in 0..2 {
                if ziggurat_takes_slow_path_r::<10>(key, r, 1, c) {
                    if Transform::Ziggurat.at::<ROUNDS>(key, r, 1, c, 1.0) > 0.0 {
                        pos += 1;
                    } else {
                        neg += 1;
                    }
                }
            }
        }
        let n = (pos + neg) as f64;
        println!("slow path: {pos} positive, {neg} negative");
        assert!(((pos as f64) - n / 2.0).abs() < 4.5 * (n / 4.0).sqrt());
    }

    #[test]
    fn defaults_are_the_ziggurat() {
        let key = Key::from_u64(0xFEED);
        let b = Backend::best();
        let mut a = vec![0.0; 6 * 33];
        let mut z = vec![0.0; 6 * 33];
        fill(b, key, 9, 2..8, 500, 0.5, &mut a);
        Transform::Ziggurat.fill::<ROUNDS>(b, key, 9, 2..8, 500, 0.5, &mut z);
        assert!(a.iter().zip(&z).all(|(x, y)| x.to_bits() == y.to_bits()));
        assert_eq!(
            normal_at(key, 7, 9, 3, 1.0),
            Transform::Ziggurat.at::<ROUNDS>(key, 7, 9, 3, 1.0)
        );
        assert_ne!(
            normal_at(key, 7, 9, 3, 1.0),
            Transform::BoxMuller.at::<ROUNDS>(key, 7, 9, 3, 1.0)
        );
    }

    #[test]
    fn round_high_word_is_used() {
        let key = Key::from_u64(1);
        assert_ne!(
            Transform::BoxMuller.pair_at::<ROUNDS>(key, 5, 0, 0, 1.0),
            Transform::BoxMuller.pair_at::<ROUNDS>(key, 5 + (1 << 32), 0, 0, 1.0)
        );
        assert_ne!(
            Transform::Ziggurat.pair_at::<ROUNDS>(key, 5, 0, 0, 1.0),
            Transform::Ziggurat.pair_at::<ROUNDS>(key, 5 + (1 << 32), 0, 0, 1.0)
        );
    }
}
