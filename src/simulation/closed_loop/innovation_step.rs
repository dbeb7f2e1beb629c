//! The innovation code's step ([`crate::model::innovation`]), all rounds
//! of a chunk at once: the sensor's own Kalman filter has updated x^_{t|t}
//! (the chunk's `xh`); the sensor forms the innovation of the coded
//! directions against the fusion centre's prediction, quantises it with
//! subtractive dither, and the fusion centre updates its estimate x~, which
//! drives the controller. Each round's symbols are range coded as one
//! stream at the chunk's end ([`crate::compress::entropy_coder`]), and the
//! stream is decoded and checked against the symbols sent.

#[allow(unused_imports)]
use super::*;

use crate::compress::entropy_coder::{RoundStreams, SymbolModel};
use crate::model::innovation::{CodeSource, InnovationCode};

/// The largest |symbol| of a coded component: a quantised innovation
/// beyond SUPPORT steps is clipped (both ends use the clipped symbol).
pub const SUPPORT: i32 = 4096;

/// The innovation code's state in a chunk.
pub(super) struct Innovating {
    /// The fusion centre's estimates x~_t (component-major, `N_x x n`).
    pub(super) xc: Vec<f64>,
    /// Scratch: the prediction x~^-_t, x^_{t|t} - x~^-_t (`N_x x n` each),
    /// and the quantised innovations (`r x n`).
    pred: Vec<f64>,
    diff: Vec<f64>,
    q: Vec<f64>,
    /// Key of the dither stream, and one component pair's uniforms.
    dither: Key,
    u: [Vec<f64>; 2],
    /// Per round, its symbols and their models (mean d / Delta, sd the
    /// innovation's prior sd in steps), step by step, component by component.
    streams: RoundStreams,
}

impl Innovating {
    pub(super) fn new(spec: &LoopSpec<'_>, code: &InnovationCode, dither: Key, n: usize) -> Self {
        let per_round = spec.steps * code.rank();
        Innovating {
            xc: spec.x0.iter().flat_map(|&v| std::iter::repeat_n(v, n)).collect(),
            pred: vec![0.0; spec.plant.nx() * n],
            diff: vec![0.0; code.c.ncols() * n],
            q: vec![0.0; code.rank() * n],
            dither,
            u: [vec![0.0; n], vec![0.0; n]],
            streams: RoundStreams::new(n, per_round, -SUPPORT, SUPPORT),
        }
    }

    /// Step t: code x^_{t|t} (`xh`), or with one encoder per sensor each
    /// link's observation (`y`), against the prediction from x~_{t-1} and
    /// u_{t-1} (`u`), and update x~_t.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn step(
        &mut self,
        spec: &LoopSpec<'_>,
        code: &InnovationCode,
        xh: &[f64],
        y: &[Batch],
        u: &[f64],
        t: usize,
        at: (Backend, u64),
    ) {
        let n = self.u[0].len();
        let nx = spec.plant.nx();
        self.pred.fill(0.0);
        predict(spec.plant, &self.xc, u, &mut self.pred, n);
        match code.source {
            CodeSource::Estimate => {
                for ((d, &x), &p) in self.diff.iter_mut().zip(xh).zip(&self.pred) {
                    *d = x - p;
                }
            }
            CodeSource::Observations => {
                // e^s = y^s - C^s x~^-, link after link.
                let mut row = 0;
                for (link, y) in spec.links.iter().zip(y) {
                    let o = link.obs_dim();
                    let e = &mut self.diff[row * n..(row + o) * n];
                    e.copy_from_slice(y.as_slice());
                    add_c_times(&link.c, &self.pred, e, n, -1.0);
                    row += o;
                }
            }
        }
        let d = code.c.ncols();
        for i in 0..code.rank() {
            if i % 2 == 0 {
                let [u1, u2] = &mut self.u;
                noise::uniform_pair_r::<{ noise::ROUNDS }>(at.0, self.dither, t as u32, (i / 2) as u32, at.1, u1, u2);
            }
            let q = &mut self.q[i * n..(i + 1) * n];
            q.fill(0.0);
            with_coeffs!(d, |k| code.c[(i, k)], |c| lincomb(q, c, &self.diff, n));
            let (step, uniform) = (code.step[i], &self.u[i % 2]);
            let sd = code.sd[t - 1][i] / step;
            let top = f64::from(SUPPORT);
            for j in 0..n {
                let shift = uniform[j] - 0.5;
                let m = (q[j] / step + shift).round().clamp(-top, top);
                self.streams.push(j, m as i32, SymbolModel { mean: shift, sd });
                q[j] = (m - shift) * step;
            }
        }
        // x~_t = x~^-_t + K_t q_t
        let gain = &code.gains[t - 1];
        self.xc.copy_from_slice(&self.pred);
        for k in 0..nx {
            let xc = &mut self.xc[k * n..(k + 1) * n];
            with_coeffs!(code.rank(), |i| gain[(k, i)], |g| lincomb(xc, g, &self.q, n));
        }
    }

    /// Round j diverged: its estimate restarts at 0, like the loop's.
    pub(super) fn reset(&mut self, j: usize) {
        let n = self.u[0].len();
        for col in self.xc.chunks_exact_mut(n) {
            col[j] = 0.0;
        }
    }

    /// Codes every round's symbols as one stream: the total length in bits,
    /// and the rounds whose stream did not decode to the symbols sent.
    pub(super) fn finish(self) -> (u64, usize) {
        self.streams.finish()
    }
}
