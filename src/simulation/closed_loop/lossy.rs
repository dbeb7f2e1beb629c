//! The fusion centre's filter behind links that lose and delay packets,
//! round by round (each round has its own arrivals, so its own gains).
//!
//! The fusion centre knows which packets arrived (TCP-like
//! acknowledgement, so the controller stays LQR on the estimate). At each
//! step the filter's time update runs; its measurement update uses the
//! rows of the links whose packets have arrived (Sinopoli et al., "Kalman
//! filtering with intermittent observations", IEEE TAC 2004): a lost link's
//! rows of the stacked Jacobian and innovation are zero, so in the
//! information form of [`crate::model::ekf`] it adds nothing (R_z is block
//! diagonal across links). A packet that arrives late is used at the step
//! it belongs to: the filter keeps its posterior D + 1 steps back (the
//! anchor, D the longest delay, final once every packet of that step has
//! arrived) and the controls and packets since, and each step runs the
//! last D + 1 steps again from the anchor with every packet that has
//! arrived by then. With D = 0 this is the intermittent Kalman filter itself.
//! On linear links the filter is the Kalman filter; on an array node the EKF.

#[allow(unused_imports)]
use super::*;

/// A step's packets never arriving.
const NEVER: usize = usize::MAX;

/// What the links did with the packets of a chunk: per window slot (step
/// k at slot k mod (D + 1)), per round and link, the step a packet arrives
/// at, and per link and round the Gilbert-Elliott state and the packets used.
pub(super) struct Arrivals {
    /// D + 1.
    pub(super) window: usize,
    /// Per link, the key of its channel stream.
    keys: Vec<Key>,
    /// `[slot][round * links + link]`: the arrival step of that packet, or [`NEVER`].
    arrive: Vec<Vec<usize>>,
    /// `[link * n + round]`: the Gilbert-Elliott chain is in its bad state.
    bad: Vec<bool>,
    /// `[link * n + round]`: packets sent (every step's, but the silent
    /// steps of event-triggered sending).
    pub(super) sent: Vec<u32>,
    /// `[link * n + round]`: packets sent that arrive within the horizon.
    pub(super) used: Vec<u32>,
    /// `[slot][round * nu ..]`: u_{k-1}, the control step k's prediction uses.
    u_prev: Vec<Vec<f64>>,
}

impl Arrivals {
    /// True when the packet at `index` (`round * links + link`) of window
    /// slot `slot` was never sent or never arrives.
    pub(super) fn silent(&self, slot: usize, index: usize) -> bool {
        self.arrive[slot][index] == NEVER
    }

    pub(super) fn new(spec: &LoopSpec<'_>, channels: &[LinkChannel], data_id: u64, n: usize) -> Self {
        let window = channels.iter().map(|c| c.delay.max()).max().unwrap_or(0) + 1;
        let links = spec.links.len();
        let nu = spec.plant.nu();
        Arrivals {
            window,
            keys: spec
                .links
                .iter()
                .map(|l| {
                    Key::from_u64(streams::derive_seed(
                        spec.seed,
                        Purpose::Channel,
                        &[data_id, l.sensor_index as u64],
                    ))
                })
                .collect(),
            arrive: vec![vec![NEVER; n * links]; window],
            bad: vec![false; links * n],
            sent: vec![0; links * n],
            used: vec![0; links * n],
            u_prev: vec![vec![0.0; n * nu]; window],
        }
    }

    /// Draws the fate of every link's packet of step `t` for every round
    /// and keeps u_{t-1} (`u`, structure of arrays) for step t's prediction.
    pub(super) fn send(
        &mut self,
        spec: &LoopSpec<'_>,
        channels: &[LinkChannel],
        first_round: u64,
        t: usize,
        u: &[f64],
    ) {
        let n = self.bad.len() / channels.len().max(1);
        let slot = t % self.window;
        let links = channels.len();
        for (s, c) in channels.iter().enumerate() {
            for j in 0..n {
                let fate = c.packet(self.keys[s], first_round + j as u64, t as u32, &mut self.bad[s * n + j]);
                let at = fate.map_or(NEVER, |d| t + d);
                self.arrive[slot][j * links + s] = at;
                self.sent[s * n + j] += 1;
                if at <= spec.steps {
                    self.used[s * n + j] += 1;
                }
            }
        }
        let nu = spec.plant.nu();
        let keep = &mut self.u_prev[slot];
        for i in 0..nu {
            for j in 0..n {
                keep[j * nu + i] = u[i * n + j];
            }
        }
    }
}

/// One filter behind the lossy links, per round: its anchor (the
/// posterior D + 1 steps back) and the packets of the window.
pub(super) struct LossyFilter {
    /// `[round * N_x ..]`: the anchor's mean.
    anchor_x: Vec<f64>,
    /// Per round, the anchor's covariance.
    anchor_cov: Vec<DMatrix<f64>>,
    /// `[slot][round * m ..]`: the stacked observations the links sent at that step.
    y: Vec<Vec<f64>>,
}

impl LossyFilter {
    pub(super) fn new(spec: &LoopSpec<'_>, ekf: &EkfModel, window: usize, n: usize) -> Self {
        let m: usize = spec.links.iter().map(|l| l.obs_dim()).sum();
        LossyFilter {
            anchor_x: (0..n).flat_map(|_| spec.x0.iter().copied()).collect(),
            anchor_cov: vec![ekf.sigma0.clone(); n],
            y: vec![vec![0.0; n * m]; window],
        }
    }

    /// Step `t`: keeps the links' observations `sent` (structure of
    /// arrays), runs the window again from the anchor with the packets that
    /// have arrived, and writes x^_{t|t} into `xh` (structure of arrays);
    /// `track` holds the scratch and the rounds that lost track.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn step(
        &mut self,
        spec: &LoopSpec<'_>,
        ekf: &EkfModel,
        arrivals: &mut Arrivals,
        t: usize,
        sent: &[&Batch],
        xh: &mut [f64],
        track: &mut Tracking,
        count_lost: bool,
    ) {
        let nx = spec.plant.nx();
        let nu = spec.plant.nu();
        let n = self.anchor_cov.len();
        let links = spec.links.len();
        let m: usize = spec.links.iter().map(|l| l.obs_dim()).sum();
        let window = arrivals.window;
        let slot = t % window;
        {
            let keep = &mut self.y[slot];
            let mut row = 0;
            for (link, y) in spec.links.iter().zip(sent) {
                let y = y.as_slice();
                for r in 0..link.obs_dim() {
                    for j in 0..n {
                        keep[j * m + row + r] = y[r * n + j];
                    }
                }
                row += link.obs_dim();
            }
        }
        let start = t.saturating_sub(window - 1).max(1);
        // Q for event-triggered sending's priors, formed once per step.
        let q = match spec.blocks {
            Some(_) => spec.plant.q_matrix(),
            None => DMatrix::zeros(0, 0),
        };
        let mut x = vec![0.0; nx];
        let mut xp = vec![0.0; nx];
        for j in 0..n {
            x.copy_from_slice(&self.anchor_x[j * nx..(j + 1) * nx]);
            let mut cov = self.anchor_cov[j].clone();
            for k in start..=t {
                let ks = k % window;
                let u = &arrivals.u_prev[ks][j * nu..(j + 1) * nu];
                for (i, p) in xp.iter_mut().enumerate() {
                    let mut v = 0.0;
                    for (c, xc) in x.iter().enumerate() {
                        v += spec.plant.a[(i, c)] * xc;
                    }
                    for (c, uc) in u.iter().enumerate() {
                        v += spec.plant.b[(i, c)] * uc;
                    }
                    *p = v;
                }
                let ys = &self.y[ks][j * m..(j + 1) * m];
                // Event-triggered sending (no delay: the window is this step).
                let extra = match spec.blocks.filter(|_| k == t && count_lost) {
                    Some(blocks) => silent_steps(spec, blocks, arrivals, (&cov, &q), &xp, ys, (ks, j, n)),
                    None => None,
                };
                let mut row = 0;
                for (s, link) in spec.links.iter().enumerate() {
                    if arrivals.arrive[ks][j * links + s] <= t {
                        let y = &ys[row..row + link.obs_dim()];
                        observe_link(link, &xp, |r| y[r], row, true, track);
                    } else {
                        drop_link(link, row, track);
                    }
                    row += link.obs_dim();
                }
                let (dx, lost) = match &extra {
                    Some(info) => ekf.update_with_info(&mut cov, &track.jac, &track.innov, info),
                    None => ekf.update(&mut cov, &track.jac, &track.innov),
                };
                for i in 0..nx {
                    x[i] = xp[i] + dx[i];
                }
                // The oldest step of a full window has every packet it will
                // get: it becomes the anchor (and its update is the one
                // whose loss of track counts).
                if k == start && t >= window {
                    self.anchor_x[j * nx..(j + 1) * nx].copy_from_slice(&x);
                    self.anchor_cov[j] = cov.clone();
                    if count_lost {
                        track.lost[j] |= lost;
                    }
                }
            }
            for i in 0..nx {
                xh[i * n + j] = x[i];
            }
        }
    }

    /// A diverged round starts again from x = 0 (its state and estimate
    /// are reset) with its anchor's covariance kept.
    pub(super) fn reset(&mut self, j: usize, nx: usize) {
        self.anchor_x[j * nx..(j + 1) * nx].fill(0.0);
    }
}

/// Event-triggered sending at one round's step (Wu, Jia, Johansson and
/// Shi, IEEE TAC 2013): each triggered sensor whitens its innovation
/// e_s = T_s (y^_s - C_s x^-) with S_s = H_s P- H_s' + R_s (it can compute
/// the fusion centre's prediction: the fusion centre broadcasts u) and
/// sends only when a component of L_s^{-1} e_s (S_s = L_s L_s') exceeds its
/// threshold d. A silent step tells the filter that every whitened
/// component lay in [-d, d]: under the Gaussian approximation of the
/// prior, that is a measurement equal to the prediction whose covariance
/// is (1 - beta(d)) S_s, beta(d) = 2 d phi(d) / (1 - 2 Q(d)), so the mean
/// stays and P loses (1 - beta) P- H_s' S_s^{-1} H_s P-. In information
/// form that is H_s' R'^{-1} H_s with R' = (R_s + beta H_s P- H_s') /
/// (1 - beta), returned summed over the silent links (`None`: none). A
/// silent link's packet is marked as never arriving. `(post, q)` is the
/// round's last posterior and Q; `at` is (window slot, round, rounds).
#[allow(clippy::too_many_arguments)]
fn silent_steps(
    spec: &LoopSpec<'_>,
    blocks: &[LinkBlock],
    arrivals: &mut Arrivals,
    (post, q): (&DMatrix<f64>, &DMatrix<f64>),
    xp: &[f64],
    ys: &[f64],
    at: (usize, usize, usize),
) -> Option<DMatrix<f64>> {
    let (slot, j, n) = at;
    let channels = spec.channels.expect("triggered links have channels");
    let links = spec.links.len();
    let plant = spec.plant;
    let prior = &plant.a * post * plant.a.transpose() + q;
    let mut extra: Option<DMatrix<f64>> = None;
    let mut row = 0;
    for (s, (link, b)) in spec.links.iter().zip(blocks).enumerate() {
        let o = link.obs_dim();
        let y = &ys[row..row + o];
        row += o;
        let Some(d) = channels[s].trigger else { continue };
        let raw = DVector::from_fn(o, |r, _| {
            y[r] - (0..xp.len()).map(|k| link.c[(r, k)] * xp[k]).sum::<f64>()
        });
        let e = match &b.project {
            Some(t) => t * raw,
            None => raw,
        };
        let hp = &b.h * &prior;
        let hph = &hp * b.h.transpose();
        let Some(chol) = (&hph + &b.r).cholesky() else { continue };
        let Some(w) = chol.l().solve_lower_triangular(&e) else {
            continue;
        };
        if w.iter().any(|v| v.abs() > d) {
            continue;
        }
        arrivals.arrive[slot][j * links + s] = NEVER;
        arrivals.sent[s * n + j] -= 1;
        arrivals.used[s * n + j] -= 1;
        let beta = truncated_variance_loss(d);
        let Some(r_inv) = ((&b.r + hph * beta) / (1.0 - beta)).cholesky().map(|c| c.inverse()) else {
            continue;
        };
        let add = b.h.transpose() * r_inv * &b.h;
        extra = Some(match extra {
            Some(x) => x + add,
            None => add,
        });
    }
    extra
}

/// beta(d) = 2 d phi(d) / (1 - 2 Q(d)): the share of a standard normal's
/// variance lost by knowing it lies in [-d, d] (its variance there is 1 - beta).
pub(super) fn truncated_variance_loss(d: f64) -> f64 {
    let phi = (-0.5 * d * d).exp() / (2.0 * std::f64::consts::PI).sqrt();
    let inside = 1.0 - crate::simulation::predict::erfc(d / std::f64::consts::SQRT_2);
    2.0 * d * phi / inside
}

/// Rows `row..row + o` of the stacked Jacobian and innovation of a link
/// whose packet has not arrived: zero, so that it adds nothing.
fn drop_link(link: &Link<'_>, row: usize, t: &mut Tracking) {
    for r in row..row + link.obs_dim() {
        t.jac.row_mut(r).fill(0.0);
        t.innov[r] = 0.0;
    }
}
