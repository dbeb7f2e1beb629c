//! The batched kernels: Philox blocks of `LANES` rounds at once, their
//! uniforms, and the ziggurat normals of a pair or of a range of
//! components (generic; compiled once per backend by `multiversion!`).

use super::*;

/// Philox4x32-`R` of the counters of rounds `base .. base + LANES`.
///
/// Each 32-bit Philox word is kept in the low half of a `u64` lane (the high
/// half may hold garbage, which never reaches a low half: the multiplies read
/// only the low 32 bits, shifts right by 32 take products, and the output is
/// masked). That is the shape of `vpmuludq`, so the compiler vectorises the
/// rounds without any widening or narrowing shuffles.
#[inline(always)]
pub(super) fn philox_lanes<const R: usize>(rk: &[[u32; 2]; R], base: u64, step: u32, pair: u32) -> [[u64; LANES]; 4] {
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
pub(super) fn philox_lanes_isa<const R: usize, const ISA: u8>(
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
pub(super) fn uniform_lanes(w: &[[u64; LANES]; 4]) -> ([f64; LANES], [f64; LANES]) {
    let mut u1 = [0.0; LANES];
    let mut u2 = [0.0; LANES];
    for i in 0..LANES {
        u1[i] = u01_open_open((w[0][i] << 32) | w[1][i]);
        u2[i] = u01_open_open((w[2][i] << 32) | w[3][i]);
    }
    (u1, u2)
}

/// The ziggurat normals of one pair for rounds `first_round .. first_round +
/// n` into the given outputs (`None`: not stored, and not computed); rejected
/// lanes go to the scalar slow path after the vector loop, through
/// `pending`, empty on entry and on return.
#[inline(always)]
pub(super) fn pair_generic<const R: usize, const ISA: u8>(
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
        let (z0, z1) = {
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
    if pending.n != 0 {
        pending.flush::<R>(key, step, pair, first_round, scale, even, odd);
    }
}

/// Generic body of [`pair_r`].
#[inline(always)]
pub(super) fn pair_body<const R: usize, const ISA: u8>(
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
    pair_generic::<R, ISA>(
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

/// Generic body of [`fill_r`].
#[inline(always)]
pub(super) fn fill_body<const R: usize, const ISA: u8>(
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
            pair_generic::<R, ISA>(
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
            pair_generic::<R, ISA>(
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
            pair_generic::<R, ISA>(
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
pub(super) fn uniform_pair_generic<const R: usize>(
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
