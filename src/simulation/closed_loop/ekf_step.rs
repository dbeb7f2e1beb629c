//! The EKF's measurement update of a chunk, all rounds at once
//! ([`EkfModel::update_lanes`]: each round's bits are the per-round update's).

#[allow(unused_imports)]
use super::*;

/// One EKF measurement update for all rounds of a chunk.
pub(super) struct EkfStep<'s, 'a> {
    pub(super) spec: &'s LoopSpec<'a>,
    pub(super) ekf: &'s EkfModel,
    pub(super) u: &'s [f64],
    pub(super) pred: &'s mut [f64],
    pub(super) track: &'s mut Tracking,
}

impl EkfStep<'_, '_> {
    /// Predicts x^_{t|t-1} from `xh` and the controls, then corrects each
    /// round with the stacked `received` observations, linearised at its
    /// prediction; `reference`: the offline reference filter (its own
    /// covariances; its losses of track are not counted); `gains`: every
    /// round's gain on y^ (`N_x x m`, row-major, round after round).
    #[inline(always)]
    pub(super) fn update(&mut self, xh: &mut [f64], received: &[&Batch], reference: bool, gains: Option<&mut [f64]>) {
        let nx = self.spec.plant.nx();
        let n = xh.len() / nx;
        self.pred.fill(0.0);
        predict(self.spec.plant, xh, self.u, self.pred, n);
        let t = &mut *self.track;
        let mut row = 0;
        for (link, y) in self.spec.links.iter().zip(received) {
            // The rows that do not change were set once ([`constant_jacobian`]),
            // in every lane: only an array's position columns move.
            observe_lanes(link, self.pred, y.as_slice(), row, t);
            row += link.obs_dim();
        }
        let (cov, scratch) = if reference {
            (&mut t.cov_ref, &mut t.scratch_ref)
        } else {
            (&mut t.cov, &mut t.scratch)
        };
        self.ekf.update_lanes(
            cov,
            &t.jac_lanes,
            &t.innov_lanes,
            scratch,
            &mut t.dx,
            &mut t.lost_now,
            gains,
        );
        for (x, (p, d)) in xh
            .chunks_exact_mut(n)
            .zip(self.pred.chunks_exact(n).zip(t.dx.chunks_exact(n)))
        {
            for j in 0..n {
                x[j] = p[j] + d[j];
            }
        }
        if !reference {
            for (l, &now) in t.lost.iter_mut().zip(&t.lost_now) {
                *l |= now;
            }
        }
    }
}

/// Rows `row..row + o` of every lane's stacked Jacobian and innovation
/// (`t.jac_lanes`, `t.innov_lanes`) for one link, linearised at each lane's
/// prediction (`pred`, `N_x` runs of n) with its observation (`y`, `o` runs
/// of n): each lane's values are [`observe_link`]'s for that round, to the
/// bit, computed for all lanes at once ([`crate::model::array::ArraySensor::observe_lanes`] for an array).
#[inline(always)]
fn observe_lanes(link: &Link<'_>, pred: &[f64], y: &[f64], row: usize, t: &mut Tracking) {
    let n = t.hx.len();
    let nx = pred.len() / n;
    match &link.array {
        None => {
            for r in 0..link.obs_dim() {
                t.hx.fill(0.0);
                for k in 0..nx {
                    let c = link.c[(r, k)];
                    for (h, &x) in t.hx.iter_mut().zip(&pred[k * n..(k + 1) * n]) {
                        *h += c * x;
                    }
                }
                let innov = t.innov_lanes.at_mut(row + r, 0);
                for ((e, &y), &h) in innov.iter_mut().zip(&y[r * n..(r + 1) * n]).zip(&t.hx) {
                    *e = y - h;
                }
            }
        }
        Some(a) => {
            a.observe_lanes::<true>(&pred[..n], &pred[n..2 * n], |lanes, c, h, d| {
                let innov = &mut t.innov_lanes.at_mut(row + c, 0)[lanes.clone()];
                for ((e, &y), h) in innov.iter_mut().zip(&y[c * n..][lanes.clone()]).zip(h) {
                    *e = y - h;
                }
                for (i, d) in d.iter().enumerate() {
                    t.jac_lanes.at_mut(row + c, i)[lanes.clone()].copy_from_slice(&d[..lanes.len()]);
                }
            });
        }
    }
}

/// Rows `row..row + o` of the stacked Jacobian and innovation for one
/// link, linearised at the prediction `xp` with its observation `y(r)`,
/// r < o: y - C xp for a linear link, y - h(xp) and h's Jacobian in the
/// position columns for an array node. With `all_rows`, also the rows that
/// do not change (a linear link's C, an array's zero velocity columns);
/// without, they are left as they are.
#[inline(always)]
pub(super) fn observe_link(
    link: &Link<'_>,
    xp: &[f64],
    y: impl Fn(usize) -> f64,
    row: usize,
    all_rows: bool,
    t: &mut Tracking,
) {
    let o = link.obs_dim();
    let nx = xp.len();
    match &link.array {
        None => {
            for r in 0..o {
                let mut hx = 0.0;
                for k in 0..nx {
                    if all_rows {
                        t.jac[(row + r, k)] = link.c[(r, k)];
                    }
                    hx += link.c[(r, k)] * xp[k];
                }
                t.innov[row + r] = y(r) - hx;
            }
        }
        Some(a) => {
            let (h, jac) = t.buf.split_at_mut(o);
            a.observe_with_jacobian([xp[0], xp[1]], h, &mut jac[..2 * o]);
            for r in 0..o {
                t.jac[(row + r, 0)] = jac[2 * r];
                t.jac[(row + r, 1)] = jac[2 * r + 1];
                if all_rows {
                    for k in 2..nx {
                        t.jac[(row + r, k)] = 0.0;
                    }
                }
                t.innov[row + r] = y(r) - h[r];
            }
        }
    }
}
