//! The step kernels shared by every chunk: the plant's prediction, the
//! Kalman update with shared gains, the control, and a quantised link's
//! symbols.

#[allow(unused_imports)]
use super::*;

/// Quantises the `n` rounds of every component of `z` (component-major) in
/// place with `q`, drawing the dither of step `at.2` for the rounds from
/// `at.1` on with backend `at.0`, and counts the symbols in `state`.
pub(super) fn quantise(q: &Quantizer, state: &mut Quantising, z: &mut [f64], n: usize, at: (Backend, u64, u32)) {
    let (backend, first_round, step) = at;
    let levels = q.levels();
    for c in 0..q.dim() {
        if q.dithered && c % 2 == 0 {
            let [u1, u2] = &mut state.u;
            noise::uniform_pair_r::<{ noise::ROUNDS }>(
                backend,
                state.dither,
                step,
                (c / 2) as u32,
                first_round,
                u1,
                u2,
            );
        }
        let symbols = (!state.symbols.is_empty()).then(|| &mut state.symbols[c * n..(c + 1) * n]);
        q.apply_keeping(
            c,
            &mut z[c * n..(c + 1) * n],
            &state.u[c % 2],
            &mut state.counts[c * levels..(c + 1) * levels],
            symbols,
        );
        if let Some(streams) = state.streams.as_mut().filter(|_| q.step[c] > 0.0) {
            // A constant component's one symbol costs nothing: both ends know it.
            let (symbols, u) = (&state.symbols[c * n..(c + 1) * n], &state.u[c % 2]);
            for j in 0..n {
                streams.push(j, symbols[j] as i32, q.symbol_model(u[j]));
            }
        }
    }
}

/// Runs `$body` with `$c` bound to the `$len` coefficients `$coeff` (of
/// `$k` in `0..$len`) in a slice: on the stack, and of constant length for
/// the double integrator's 4 states and 2 inputs, so the kernels in `$body`
/// are unrolled for them. A macro, not a function taking a closure: the
/// body is then compiled inside the caller's instruction set (the loop's
/// AVX2 version), which a closure that is not inlined would not be.
macro_rules! with_coeffs {
    ($len:expr, |$k:ident| $coeff:expr, |$c:ident| $body:expr) => {{
        let len: usize = $len;
        const ON_STACK: usize = 16;
        if len == 4 {
            let $c: &[f64] = &std::array::from_fn::<f64, 4, _>(|$k| $coeff);
            $body
        } else if len == 2 {
            let $c: &[f64] = &std::array::from_fn::<f64, 2, _>(|$k| $coeff);
            $body
        } else if len <= ON_STACK {
            let buf: [f64; ON_STACK] = std::array::from_fn(|$k| if $k < len { $coeff } else { 0.0 });
            let $c: &[f64] = &buf[..len];
            $body
        } else {
            let buf: Vec<f64> = (0..len).map(|$k| $coeff).collect();
            let $c: &[f64] = &buf;
            $body
        }
    }};
}

/// out = A x + B u (+ out, which holds the process noise or zeros), all rounds.
#[inline(always)]
pub(super) fn predict(plant: &Plant, x: &[f64], u: &[f64], out: &mut [f64], n: usize) {
    for i in 0..plant.nx() {
        let o = &mut out[i * n..(i + 1) * n];
        with_coeffs!(plant.nx(), |k| plant.a[(i, k)], |a| lincomb(o, a, x, n));
        with_coeffs!(plant.nu(), |k| plant.b[(i, k)], |b| lincomb(o, b, u, n));
    }
}

/// One Kalman measurement update for all rounds: predicts x^_{t|t-1} from
/// `xh` and `u`, then corrects with the stacked `received` observations.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn kalman_update(
    spec: &LoopSpec<'_>,
    gain: &[f64],
    xh: &mut [f64],
    u: &[f64],
    received: &[&Batch],
    pred: &mut [f64],
    innov: &mut [f64],
    n: usize,
) {
    pred.fill(0.0);
    predict(spec.plant, xh, u, pred, n);
    let mut row = 0;
    for (link, y) in spec.links.iter().zip(received) {
        let o = link.obs_dim();
        let e = &mut innov[row * n..(row + o) * n];
        e.copy_from_slice(y.as_slice());
        add_c_times(&link.c, pred, e, n, -1.0);
        row += o;
    }
    let m = row;
    xh.copy_from_slice(pred);
    for k in 0..spec.plant.nx() {
        lincomb(
            &mut xh[k * n..(k + 1) * n],
            &gain[k * m..(k + 1) * m],
            &innov[..m * n],
            n,
        );
    }
}

/// The stacked Jacobian's rows that do not change (`m x N_x`): each linear
/// link's C; an array link's rows are zero, to be filled per round in their
/// position columns.
pub(super) fn constant_jacobian(links: &[Link<'_>]) -> DMatrix<f64> {
    let m: usize = links.iter().map(|l| l.obs_dim()).sum();
    let nx = links.first().map_or(0, |l| l.c.ncols());
    let mut jac = DMatrix::zeros(m, nx);
    let mut row = 0;
    for link in links {
        if link.array.is_none() {
            jac.rows_mut(row, link.obs_dim()).copy_from(&link.c);
        }
        row += link.obs_dim();
    }
    jac
}

/// u = -K (xh - x_desired), all rounds.
#[inline(always)]
pub(super) fn control(lqr: &Lqr, xh: &[f64], xd: &[f64], u: &mut [f64], n: usize) {
    let (nu, nx) = lqr.k.shape();
    for i in 0..nu {
        let offset: f64 = (0..nx).map(|k| lqr.k[(i, k)] * xd[k]).sum();
        let ui = &mut u[i * n..(i + 1) * n];
        ui.fill(offset);
        with_coeffs!(nx, |k| -lqr.k[(i, k)], |neg_k| lincomb(ui, neg_k, xh, n));
    }
}

/// y += sign * C x for all rounds (C is `o x N_x`; y has `o` components of `n`).
#[inline(always)]
pub(super) fn add_c_times(c: &DMatrix<f64>, x: &[f64], y: &mut [f64], n: usize, sign: f64) {
    for r in 0..c.nrows() {
        let out = &mut y[r * n..(r + 1) * n];
        with_coeffs!(c.ncols(), |k| sign * c[(r, k)], |coeffs| lincomb(out, coeffs, x, n));
    }
}
