//! The EKF's update ([`EkfModel::update_with_gain`]) for many rounds at
//! once, structure of arrays: every matrix entry is a run of one value per
//! round (a lane), and every operation is a loop over the lanes that the
//! compiler vectorises.
//!
//! Each lane performs the operations of the per-round update in the same
//! order, so its results are that update's to the bit: the products are
//! nalgebra's for these shapes (every product here has a side of N_x <= 5,
//! where nalgebra sums term after term, `y = a_ik b_kj + y`), the
//! factorisations its Cholesky (column by column, `axpy` then a square root
//! and a division), the inverses its two triangular solves on the identity,
//! and the dot products its eight-accumulator loop. Rust does not contract
//! `a * b + c` into a fused multiply-add, so the vector width does not
//! change a bit either. A test compares the two on random rounds.

use nalgebra::DMatrix;

use super::EkfModel;

/// A matrix of lanes: entry (r, c) of lane j at `data[(r * cols + c) * n + j]`.
#[derive(Clone, Debug, Default)]
pub struct Lanes {
    rows: usize,
    cols: usize,
    n: usize,
    data: Vec<f64>,
}

impl Lanes {
    /// A `rows x cols` matrix of zeros in each of `n` lanes.
    pub fn zeros(rows: usize, cols: usize, n: usize) -> Self {
        Lanes {
            rows,
            cols,
            n,
            data: vec![0.0; rows * cols * n],
        }
    }

    /// `m` in every one of `n` lanes.
    pub fn broadcast(m: &DMatrix<f64>, n: usize) -> Self {
        let mut out = Lanes::zeros(m.nrows(), m.ncols(), n);
        for r in 0..m.nrows() {
            for c in 0..m.ncols() {
                out.at_mut(r, c).fill(m[(r, c)]);
            }
        }
        out
    }

    /// Resizes to `rows x cols` in `n` lanes (contents unspecified).
    fn shape(&mut self, rows: usize, cols: usize, n: usize) {
        (self.rows, self.cols, self.n) = (rows, cols, n);
        self.data.resize(rows * cols * n, 0.0);
    }

    /// Entry (r, c) of every lane.
    #[inline(always)]
    pub fn at(&self, r: usize, c: usize) -> &[f64] {
        let i = (r * self.cols + c) * self.n;
        &self.data[i..i + self.n]
    }

    /// Entry (r, c) of every lane, to write.
    #[inline(always)]
    pub fn at_mut(&mut self, r: usize, c: usize) -> &mut [f64] {
        let i = (r * self.cols + c) * self.n;
        &mut self.data[i..i + self.n]
    }

    /// Lane j as a matrix.
    #[cfg(test)]
    pub fn lane(&self, j: usize) -> DMatrix<f64> {
        DMatrix::from_fn(self.rows, self.cols, |r, c| self.at(r, c)[j])
    }

    /// Writes the column vector `v` into lane j of this `len(v) x 1` matrix.
    pub fn set_vector_lane(&mut self, j: usize, v: &[f64]) {
        for (r, &x) in v.iter().enumerate() {
            self.at_mut(r, 0)[j] = x;
        }
    }

    /// Writes `m` into lane j.
    #[cfg(test)]
    pub fn set_lane(&mut self, j: usize, m: &DMatrix<f64>) {
        for r in 0..self.rows {
            for c in 0..self.cols {
                self.at_mut(r, c)[j] = m[(r, c)];
            }
        }
    }
}

/// `out = a b` lane by lane, with `a` read transposed when `ta` and `b`
/// when `tb`: out_ij = a_i0 b_0j, then out_ij = a_ik b_kj + out_ij for
/// k = 1.. (nalgebra's order for a product with a side of at most 5).
#[inline(always)]
fn mul(out: &mut Lanes, a: &Lanes, ta: bool, b: &Lanes, tb: bool) {
    let n = a.n;
    let (ar, ac) = if ta { (a.cols, a.rows) } else { (a.rows, a.cols) };
    let (br, bc) = if tb { (b.cols, b.rows) } else { (b.rows, b.cols) };
    assert_eq!(ac, br, "lanes: product shapes");
    out.shape(ar, bc, n);
    let ea = |i: usize, k: usize| if ta { a.at(k, i) } else { a.at(i, k) };
    let eb = |k: usize, j: usize| if tb { b.at(j, k) } else { b.at(k, j) };
    for i in 0..ar {
        for j in 0..bc {
            let o = (i * bc + j) * n;
            let y = &mut out.data[o..o + n];
            for ((y, &x), &c) in y.iter_mut().zip(ea(i, 0)).zip(eb(0, j)) {
                *y = x * c;
            }
            for k in 1..ac {
                for ((y, &x), &c) in y.iter_mut().zip(ea(i, k)).zip(eb(k, j)) {
                    *y += x * c;
                }
            }
        }
    }
}

/// nalgebra's dot product of two vectors of length `len` (entries `x(i)`,
/// `y(i)`), lane by lane: eight accumulators over whole blocks of eight,
/// folded as (a0 + a4), (a1 + a5), (a2 + a6), (a3 + a7), then the rest one
/// by one.
#[inline(always)]
fn dot<'v>(
    out: &mut [f64],
    acc: &mut Vec<f64>,
    len: usize,
    x: impl Fn(usize) -> &'v [f64],
    y: impl Fn(usize) -> &'v [f64],
) {
    let n = out.len();
    out.fill(0.0);
    let mut i = 0;
    if len >= 8 {
        acc.clear();
        acc.resize(8 * n, 0.0);
        while len - i >= 8 {
            for a in 0..8 {
                let (xa, ya) = (x(i + a), y(i + a));
                let acc = &mut acc[a * n..(a + 1) * n];
                for l in 0..n {
                    acc[l] += xa[l] * ya[l];
                }
            }
            i += 8;
        }
        for a in 0..4 {
            for l in 0..n {
                out[l] += acc[a * n + l] + acc[(a + 4) * n + l];
            }
        }
    }
    for k in i..len {
        let (xk, yk) = (x(k), y(k));
        for l in 0..n {
            out[l] += xk[l] * yk[l];
        }
    }
}

/// nalgebra's Cholesky factorisation of every lane of the square `m`, in
/// place (the factor in the lower triangle); `failed[l]` is set for a lane
/// whose factorisation stops (a pivot that is zero, negative or NaN).
#[inline(always)]
fn cholesky(m: &mut Lanes, failed: &mut [bool]) {
    let (d, n) = (m.rows, m.n);
    let mut factor = vec![0.0; n];
    for j in 0..d {
        for k in 0..j {
            for (f, &v) in factor.iter_mut().zip(m.at(j, k)) {
                *f = -v;
            }
            for i in j..d {
                // Entry (i, k) comes before (i, j) in the storage.
                let (src, dst) = m.data.split_at_mut((i * d + j) * n);
                let src = &src[(i * d + k) * n..][..n];
                for ((y, &x), &f) in dst[..n].iter_mut().zip(src).zip(&factor) {
                    *y += f * x;
                }
            }
        }
        let diag = (j * d + j) * n;
        for (v, failed) in m.data[diag..diag + n].iter_mut().zip(failed.iter_mut()) {
            // f64::try_sqrt: none for a negative or NaN pivot, nor for zero.
            if *v == 0.0 || v.is_nan() || *v < 0.0 {
                *failed = true;
                *v = 1.0;
            } else {
                *v = v.sqrt();
            }
        }
        for i in j + 1..d {
            let (head, tail) = m.data.split_at_mut((i * d + j) * n);
            for (y, &p) in tail[..n].iter_mut().zip(&head[diag..diag + n]) {
                *y /= p;
            }
        }
    }
}

/// nalgebra's `Cholesky::inverse` of every lane: the identity solved with
/// the factor `l` (lower triangle), forward then with its transpose.
#[inline(always)]
fn inverse(out: &mut Lanes, l: &Lanes) {
    let (d, n) = (l.rows, l.n);
    out.shape(d, d, n);
    out.data.fill(0.0);
    for i in 0..d {
        out.at_mut(i, i).fill(1.0);
    }
    let mut coeff = vec![0.0; n];
    let mut acc = vec![0.0; n];
    for c in 0..d {
        for i in 0..d {
            for ((b, cf), &p) in out.at_mut(i, c).iter_mut().zip(coeff.iter_mut()).zip(l.at(i, i)) {
                *cf = *b / p;
                *b = *cf;
            }
            for r in i + 1..d {
                for ((y, &cf), &x) in out.at_mut(r, c).iter_mut().zip(&coeff).zip(l.at(r, i)) {
                    *y += -cf * x;
                }
            }
        }
        for i in (0..d).rev() {
            acc.fill(0.0);
            for r in i + 1..d {
                for ((a, &x), &y) in acc.iter_mut().zip(l.at(r, i)).zip(out.at(r, c)) {
                    *a += x * y;
                }
            }
            for ((b, &a), &p) in out.at_mut(i, c).iter_mut().zip(&acc).zip(l.at(i, i)) {
                *b = (*b - a) / p;
            }
        }
    }
}

/// The scratch of [`EkfModel::update_lanes`], kept between steps.
#[derive(Debug, Default)]
pub struct LaneScratch {
    a: Lanes,
    q: Lanes,
    project: Option<Lanes>,
    r_inv: Option<Lanes>,
    g: Lanes,
    ez: Lanes,
    w: Lanes,
    info: Lanes,
    b: Lanes,
    tmp: Lanes,
    prior: Lanes,
    inv: Lanes,
    post: Lanes,
    dx: Lanes,
    weighted: Lanes,
    nis: Vec<f64>,
    bdx: Vec<f64>,
    acc: Vec<f64>,
    failed: Vec<bool>,
}

impl EkfModel {
    /// [`EkfModel::update_with_gain`] (without extra information) for `n`
    /// rounds at once: `cov` holds each lane's P+ of the last step
    /// (`N_x x N_x`) and is replaced by this step's, `h` is the stacked
    /// Jacobians (`m x N_x`) and `e` the innovations (`m x 1`). Writes the
    /// corrections x^+ - x^- into `dx_out` (`N_x` runs of `n`), sets `lost`
    /// for the lanes that lost track at this step, and writes each lane's
    /// gain on y^ (`N_x x m`, row-major, lane after lane) into `gain` when
    /// given. Each lane's results equal the per-round update's to the bit.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn update_lanes(
        &self,
        cov: &mut Lanes,
        h: &Lanes,
        e: &Lanes,
        s: &mut LaneScratch,
        dx_out: &mut [f64],
        lost: &mut [bool],
        gain: Option<&mut [f64]>,
    ) {
        let (nx, n) = (self.a.nrows(), cov.n);
        // Above 5 nalgebra would hand the products to matrixmultiply; the
        // EKF runs on array nodes, which observe the 4-state double integrator.
        assert!(nx <= 5, "lanes: the per-round order holds for N_x <= 5");
        if s.a.n != n || s.a.rows != nx {
            s.a = Lanes::broadcast(&self.a, n);
            s.q = Lanes::broadcast(&self.q, n);
            s.project = self.project.as_ref().map(|t| Lanes::broadcast(t, n));
            s.r_inv = Some(Lanes::broadcast(&self.r_inv, n));
        }
        // G = T H, e_z = T e (or H and e themselves).
        let (g, ez) = match &s.project {
            Some(t) => {
                mul(&mut s.g, t, false, h, false);
                mul(&mut s.ez, t, false, e, false);
                (&s.g, &s.ez)
            }
            None => (h, e),
        };
        let mz = g.rows;
        // W = R_z^{-1} G.
        match &self.r_inv_diagonal {
            Some(d) => {
                s.w.shape(mz, nx, n);
                for i in 0..mz {
                    let di = d[i];
                    for k in 0..nx {
                        let o = (i * nx + k) * n;
                        for (w, &x) in s.w.data[o..o + n].iter_mut().zip(g.at(i, k)) {
                            *w = di * x;
                        }
                    }
                }
            }
            None => mul(&mut s.w, s.r_inv.as_ref().expect("broadcast"), false, g, false),
        }
        mul(&mut s.info, g, true, &s.w, false);
        mul(&mut s.b, &s.w, true, ez, false);
        // The prior A P A' + Q.
        mul(&mut s.tmp, &s.a, false, cov, false);
        mul(&mut s.prior, &s.tmp, false, &s.a, true);
        for (p, q) in s.prior.data.iter_mut().zip(&s.q.data) {
            *p += *q;
        }
        s.failed.clear();
        s.failed.resize(n, false);
        // (P-^{-1} + info)^{-1} through two factorisations.
        s.tmp.clone_from(&s.prior);
        cholesky(&mut s.tmp, &mut s.failed);
        inverse(&mut s.inv, &s.tmp);
        for (v, i) in s.inv.data.iter_mut().zip(&s.info.data) {
            *v += *i;
        }
        cholesky(&mut s.inv, &mut s.failed);
        inverse(&mut s.post, &s.inv);
        // Symmetrised: (P + P') / 2.
        s.tmp.clone_from(&s.post);
        for r in 0..nx {
            for c in 0..nx {
                let (o, t) = ((r * nx + c) * n, (c * nx + r) * n);
                for l in 0..n {
                    s.post.data[o + l] = (s.tmp.data[o + l] + s.tmp.data[t + l]) * 0.5;
                }
            }
        }
        if let Some(out) = gain {
            // L = P+ W' (T), lane j's `N_x x m` block row-major.
            mul(&mut s.tmp, &s.post, false, &s.w, true);
            let l = match &s.project {
                Some(t) => {
                    mul(&mut s.dx, &s.tmp, false, t, false);
                    &s.dx
                }
                None => &s.tmp,
            };
            let m = l.cols;
            for k in 0..nx {
                for c in 0..m {
                    for (j, &v) in l.at(k, c).iter().enumerate() {
                        out[(j * nx + k) * m + c] = if s.failed[j] { 0.0 } else { v };
                    }
                }
            }
        }
        mul(&mut s.dx, &s.post, false, &s.b, false);
        match &self.r_inv_diagonal {
            Some(d) => {
                s.weighted.shape(mz, 1, n);
                for i in 0..mz {
                    let (o, di) = (i * n, d[i]);
                    for (w, &x) in s.weighted.data[o..o + n].iter_mut().zip(ez.at(i, 0)) {
                        *w = x * di;
                    }
                }
            }
            None => mul(&mut s.weighted, s.r_inv.as_ref().expect("broadcast"), false, ez, false),
        }
        s.nis.resize(n, 0.0);
        s.bdx.resize(n, 0.0);
        dot(&mut s.nis, &mut s.acc, mz, |i| ez.at(i, 0), |i| s.weighted.at(i, 0));
        dot(&mut s.bdx, &mut s.acc, nx, |i| s.b.at(i, 0), |i| s.dx.at(i, 0));
        for (j, lost) in lost.iter_mut().enumerate().take(n) {
            let nis = s.nis[j] - s.bdx[j];
            *lost = s.failed[j] || nis.is_nan() || nis > self.lost_above;
        }
        for i in 0..nx {
            let (src, out) = (s.dx.at(i, 0), &mut dx_out[i * n..(i + 1) * n]);
            for j in 0..n {
                out[j] = if s.failed[j] { 0.0 } else { src[j] };
            }
        }
        // The posterior, or where a factorisation failed, the prior.
        for (c, (p, pr)) in cov
            .data
            .chunks_exact_mut(n)
            .zip(s.post.data.chunks_exact(n).zip(s.prior.data.chunks_exact(n)))
        {
            for (((c, &p), &pr), &failed) in c.iter_mut().zip(p).zip(pr).zip(&s.failed) {
                *c = if failed { pr } else { p };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::DVector;

    use super::*;
    use crate::model::kalman::MeasurementModel;
    use crate::model::sensor::Sensor;
    use crate::model::{Plant, NX};

    /// Random rounds through both updates, step after step: every lane's
    /// covariance, correction, gain and loss of track equal the per-round
    /// update's to the bit.
    fn same_bits(model: &MeasurementModel, m: usize, n: usize, steps: usize) {
        let plant = Plant::double_integrator(0.1, 1.0);
        let ekf = EkfModel::new(&plant, model, 1e-4).unwrap();
        let mut covs = vec![ekf.sigma0.clone(); n];
        let mut lanes = Lanes::broadcast(&ekf.sigma0, n);
        let mut scratch = LaneScratch::default();
        let (mut h, mut e) = (Lanes::zeros(m, NX, n), Lanes::zeros(m, 1, n));
        let (mut dx, mut lost) = (vec![0.0; NX * n], vec![false; n]);
        let mut gains = vec![0.0; n * NX * m];
        let mut draw = 0.37_f64;
        let mut next = || {
            draw = (draw * 7919.0 + 0.123).fract();
            draw * 2.0 - 1.0
        };
        for t in 0..steps {
            let mut per_round = Vec::new();
            for (j, cov) in covs.iter_mut().enumerate() {
                let hj = DMatrix::from_fn(m, NX, |_, _| next());
                // Some rounds far off their covariance: they lose track.
                let scale = if j % 5 == 0 && t % 3 == 0 { 1e3 } else { 1.0 };
                let ej = DMatrix::from_fn(m, 1, |_, _| scale * next());
                h.set_lane(j, &hj);
                e.set_lane(j, &ej);
                let mut g = DMatrix::zeros(NX, m);
                let ev = DVector::from_column_slice(ej.as_slice());
                let (d, l) = ekf.update_with_gain(cov, &hj, &ev, Some(&mut g), None);
                per_round.push((d, l, g));
            }
            ekf.update_lanes(&mut lanes, &h, &e, &mut scratch, &mut dx, &mut lost, Some(&mut gains));
            for (j, (d, l, g)) in per_round.iter().enumerate() {
                let bits = |m: &DMatrix<f64>| m.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&lanes.lane(j)), bits(&covs[j]), "step {t} round {j}: covariance");
                for i in 0..NX {
                    assert_eq!(dx[i * n + j].to_bits(), d[i].to_bits(), "step {t} round {j}: dx");
                }
                assert_eq!(lost[j], *l, "step {t} round {j}: lost");
                for k in 0..NX {
                    for c in 0..m {
                        assert_eq!(
                            gains[(j * NX + k) * m + c].to_bits(),
                            g[(k, c)].to_bits(),
                            "step {t} round {j}: gain"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn lanes_are_the_per_round_update_to_the_bit_nominal() {
        // A diagonal R: the nominal filter's row scalings; m >= 8 exercises
        // the dot product's eight accumulators, 7 lanes a remainder.
        let s = Sensor::draw(5, 0, 20, NX, 0.02, 0.7);
        let noise: Vec<f64> = (0..20).map(|i| 0.5 + 0.1 * i as f64).collect();
        same_bits(&MeasurementModel::diagonal(s.c.clone(), &noise), 20, 7, 12);
        let s = Sensor::draw(5, 0, 3, NX, 0.02, 0.7);
        same_bits(&MeasurementModel::diagonal(s.c.clone(), &[0.3, 0.6, 0.9]), 3, 9, 12);
    }

    #[test]
    fn lanes_are_the_per_round_update_to_the_bit_projected() {
        // A projection T and a dense R_z: the distortion-aware filter's shape.
        let s = Sensor::draw(5, 0, 10, NX, 0.02, 0.7);
        let project = DMatrix::from_fn(4, 10, |r, c| ((r * 10 + c) as f64 * 0.7).sin());
        let r = DMatrix::from_fn(10, 10, |r, c| if r == c { 1.5 } else { 0.2 });
        let model = MeasurementModel {
            c: s.c.clone(),
            r,
            project: Some(project),
            added: None,
        };
        same_bits(&model, 10, 6, 10);
    }
}
