//! The exact predictor (the paper's "digital twin", Sec. II): with UC or a
//! linear compressor on every link, the closed loop is a linear system
//! driven by Gaussian noise, so the expected error levels follow from the
//! mean and covariance of the stacked state xi_t = [x_t; x^_{t|t}], with no
//! Monte-Carlo noise.
//!
//! With y^_t = P (C x_t + w_t) + c + D q_t (P = D E, c = (I - P) mu, per
//! sensor; q_t the quantisation noise of a quantised link, independent of
//! everything with variance step^2/12 per component: exact with dither and
//! no overload, an approximation without dither),
//! u_t = -K (x^_{t|t} - x_d) and the filter's gain L_t. An autoencoder's
//! link (in the predicted search only) enters as its best linear model on
//! its training set ([`crate::compress::Linearised`]: P and c fitted, the
//! remainder e added like D q as white noise): a surrogate, not exact,
//! since e depends on the state:
//!
//! - x_t = A x_{t-1} - B K x^_{t-1} + B K x_d + v
//! - x^_t = (I - L C) p_t + L P C x_t + L P w_t + L c, p_t = (A - B K) x^_{t-1} + B K x_d
//!
//! so xi_t = F_t xi_{t-1} + g_t + G_t [v; w]. Mean and covariance are
//! propagated for the configured steps from x_0 = x^_{0|0} = x0 (no
//! spread), and the metrics are the expectations of the simulation's
//! per-step sums, averaged the same way. With the steady-state gain the
//! transition F is constant: its spectral radius says whether the loop is
//! stable (< 1) and how fast it diverges otherwise; when stable, the
//! stationary covariance solves the discrete Lyapunov equation
//! S = F S F' + G N G' (by doubling) and gives the stationary error levels.
//!
//! Divergence: the simulation drops a round once a component of x or x^
//! leaves the bound. The predicted `diverged_rounds` is rounds times the
//! largest probability, over steps and components, that the Gaussian
//! component lies outside the bound: a lower bound of the expected count,
//! and a sharp one when the loop grows exponentially.

use nalgebra::{DMatrix, DVector};

use crate::base::error::{Error, Result};
use crate::model::kalman::GainSchedule;
use crate::model::lqr::Lqr;
use crate::model::Plant;
use crate::simulation::link::Link;
use crate::simulation::metrics::{Estimate, PointMetrics};

/// The stacked links of a point as one linear measurement: y = C x + w,
/// y^ = P y + c + D q.
struct Stacked {
    c: DMatrix<f64>,
    p: DMatrix<f64>,
    offset: DVector<f64>,
    r: DMatrix<f64>,
    /// Covariance of the noise added to y^ independently of the loop: D q,
    /// the quantisation noise, or a linearised autoencoder's remainder e
    /// (`m x m`, zero for unquantised linear links).
    quant: DMatrix<f64>,
    /// Per link: first row and row count.
    blocks: Vec<(usize, usize)>,
    /// Per link: does the fusion centre receive y itself ([`Link::sends_y`]: no recon error)?
    identity: Vec<bool>,
}

impl Stacked {
    fn new(links: &[Link<'_>]) -> Result<Self> {
        let m: usize = links.iter().map(|l| l.c.nrows()).sum();
        let nx = links.first().map_or(0, |l| l.c.ncols());
        let mut c = DMatrix::zeros(m, nx);
        let mut p = DMatrix::zeros(m, m);
        let mut offset = DVector::zeros(m);
        let mut r = DMatrix::zeros(m, m);
        let mut quant = DMatrix::zeros(m, m);
        let mut blocks = Vec::new();
        let mut at = 0;
        for l in links {
            let o = l.c.nrows();
            c.rows_mut(at, o).copy_from(&l.c);
            r.view_mut((at, at), (o, o))
                .copy_from(&(DMatrix::<f64>::identity(o, o) * (l.noise_std * l.noise_std)));
            match (l.compressor.linear(), l.compressor.linearised()) {
                (Some(map), _) => {
                    let (pl, cl) = map.affine();
                    p.view_mut((at, at), (o, o)).copy_from(&pl);
                    offset.rows_mut(at, o).copy_from(&cl);
                    if let Some(q) = l.quantizer {
                        let d = &map.decoder;
                        let cov = d * DMatrix::from_diagonal(&q.noise_variance()) * d.transpose();
                        quant.view_mut((at, at), (o, o)).copy_from(&cov);
                    }
                }
                // A nonlinear compressor by its best linear model, the
                // remainder as white noise (the predicted search's surrogate).
                (None, Some(lin)) if l.quantizer.is_none() => {
                    p.view_mut((at, at), (o, o)).copy_from(&lin.p);
                    offset.rows_mut(at, o).copy_from(&lin.offset);
                    quant.view_mut((at, at), (o, o)).copy_from(&lin.noise);
                }
                _ => {
                    return Err(Error::Numerical(
                        "the predictor needs linear compressors (uc, pca, task) or an autoencoder's linear model on unquantised links".into(),
                    ))
                }
            }
            blocks.push((at, o));
            at += o;
        }
        Ok(Stacked {
            c,
            p,
            offset,
            r,
            quant,
            blocks,
            identity: links.iter().map(Link::sends_y).collect(),
        })
    }
}

/// a b, summed as nalgebra sums products of small matrices (column by
/// column of b, over the inner index in order), whatever the sizes: the
/// stacked 2 N_x products then have the values they had when they were of
/// fixed size (nalgebra hands larger dynamic products to a blocked kernel
/// that sums in another order).
fn product(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    let (rows, inner) = a.shape();
    let mut y = DMatrix::zeros(rows, b.ncols());
    if inner == 0 {
        return y;
    }
    for j in 0..b.ncols() {
        let v = b[(0, j)];
        for i in 0..rows {
            y[(i, j)] = a[(i, 0)] * v;
        }
        for k in 1..inner {
            let v = b[(k, j)];
            for i in 0..rows {
                y[(i, j)] += a[(i, k)] * v;
            }
        }
    }
    y
}

/// One step's transition (F, g, G N G') of the stacked state (2 N_x) for
/// the gain `l` (`N_x x m`).
fn transition(
    plant: &Plant,
    lqr: &Lqr,
    xd: &DVector<f64>,
    st: &Stacked,
    l: &DMatrix<f64>,
) -> (DMatrix<f64>, DVector<f64>, DMatrix<f64>) {
    let n = plant.nx();
    let a = &plant.a;
    let bk = &plant.b * &lqr.k;
    let lp = l * &st.p; // N_x x m
    let lpc = &lp * &st.c;
    let lc = l * &st.c;
    let eye = plant.eye();
    let mut f = DMatrix::zeros(2 * n, 2 * n);
    f.view_mut((0, 0), (n, n)).copy_from(a);
    f.view_mut((0, n), (n, n)).copy_from(&(-&bk));
    f.view_mut((n, 0), (n, n)).copy_from(&(&lpc * a));
    f.view_mut((n, n), (n, n))
        .copy_from(&((&eye - &lc) * (a - &bk) - &lpc * &bk));
    let lcoff = l * &st.offset;
    let mut g = DVector::zeros(2 * n);
    let bkxd = &bk * xd;
    g.rows_mut(0, n).copy_from(&bkxd);
    let est = (&eye - &lc) * &bkxd + &lpc * &bkxd + lcoff;
    g.rows_mut(n, n).copy_from(&est);
    let q = plant.q_matrix();
    let lprl = &lp * &st.r * lp.transpose() + l * &st.quant * l.transpose();
    let mut noise = DMatrix::zeros(2 * n, 2 * n);
    noise.view_mut((0, 0), (n, n)).copy_from(&q);
    noise.view_mut((0, n), (n, n)).copy_from(&(&q * lpc.transpose()));
    noise.view_mut((n, 0), (n, n)).copy_from(&(&lpc * &q));
    noise
        .view_mut((n, n), (n, n))
        .copy_from(&(&lpc * &q * lpc.transpose() + lprl));
    (f, g, noise)
}

/// The expected per-step sums at moments (m, S) of xi_t: (state, cost, recon per link).
fn step_errors(lqr: &Lqr, xd: &DVector<f64>, st: &Stacked, m: &DVector<f64>, s: &DMatrix<f64>) -> (f64, f64, Vec<f64>) {
    let n = xd.len();
    let mx = m.rows(0, n).into_owned();
    let mh = m.rows(n, n).into_owned();
    let sxx = s.view((0, 0), (n, n)).into_owned();
    let shh = s.view((n, n), (n, n)).into_owned();
    let sxh = s.view((0, n), (n, n)).into_owned();
    let e = &mh - &mx;
    let state = (&sxx + &shh - &sxh - sxh.transpose()).trace() + e.norm_squared();
    let dx = &mx - xd;
    let du = &lqr.k * (&mh - xd);
    let cost = lqr.q_goal * (sxx.trace() + dx.norm_squared())
        + lqr.r_goal * ((&lqr.k * &shh * lqr.k.transpose()).trace() + du.norm_squared());
    let recon = st
        .blocks
        .iter()
        .zip(&st.identity)
        .map(|(&(at, o), &id)| {
            if id {
                return 0.0;
            }
            let c = st.c.rows(at, o);
            let p = st.p.view((at, at), (o, o));
            let d = p - DMatrix::<f64>::identity(o, o); // y^ - y = D y + offset
            let cov = c * &sxx * c.transpose() + st.r.view((at, at), (o, o));
            let mean = &d * (c * &mx) + st.offset.rows(at, o);
            (&d * cov * d.transpose()).trace() + st.quant.view((at, at), (o, o)).trace() + mean.norm_squared()
        })
        .collect();
    (state, cost, recon)
}

/// P(|N(mean, var)| >= bound).
fn outside(mean: f64, var: f64, bound: f64) -> f64 {
    if !(mean.is_finite() && var.is_finite()) {
        return 1.0;
    }
    if var <= 0.0 {
        return if mean.abs() >= bound { 1.0 } else { 0.0 };
    }
    let sd = var.sqrt() * std::f64::consts::SQRT_2;
    0.5 * (erfc((bound - mean) / sd) + erfc((bound + mean) / sd))
}

/// The complementary error function (W. J. Cody's rational Chebyshev
/// approximation as in Numerical Recipes' `erfcc`: relative error < 1.2e-7).
pub(crate) fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let r = t
        * (-z * z - 1.265_512_23
            + t * (1.000_023_68
                + t * (0.374_091_96
                    + t * (0.096_784_18
                        + t * (-0.186_288_06
                            + t * (0.278_868_07
                                + t * (-1.135_203_98
                                    + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77)))))))))
            .exp();
    if x >= 0.0 {
        r
    } else {
        2.0 - r
    }
}

/// What the predictor says about a point beyond its row.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Outlook {
    /// Spectral radius of the steady-state transition F: < 1 stable.
    pub spectral_radius: f64,
    /// Stationary error levels (`None` when unstable).
    pub stationary: Option<Stationary>,
    /// Behind links that lose packets: the intermittent filter's bounds
    /// ([`crate::model::intermittent`]); the spectral radius and the
    /// stationary levels are then those of the loop whose every packet arrives.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub intermittent: Option<IntermittentOutlook>,
}

/// The stationary bounds of the Kalman filter with intermittent
/// observations at a point's arrival probabilities.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct IntermittentOutlook {
    /// Per sending link, the probability that its packet arrives.
    pub arrival: Vec<f64>,
    /// The critical arrival probability (a common one for every link) is
    /// at least this, 1 - 1/rho(A)^2 ...
    pub critical_lower: f64,
    /// ... and at most this, the least at which the MARE converges.
    pub critical_upper: f64,
    /// The stationary expected L2 is at least this (`null`: unbounded) ...
    pub state_mse_lower: Option<f64>,
    /// ... and at most this (`null`: the MARE has no fixed point).
    pub state_mse_upper: Option<f64>,
}

/// Stationary expected error levels (per step, t -> infinity).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Stationary {
    /// L1 per link.
    pub recon_mse: Vec<f64>,
    /// L2.
    pub state_mse: f64,
    /// L3.
    pub lqr_cost: f64,
}

/// Everything the predictor needs about a point.
pub struct PredictSpec<'a> {
    /// The plant.
    pub plant: &'a Plant,
    /// The controller.
    pub lqr: &'a Lqr,
    /// The transmitting links (linear compressors, or linearised autoencoders).
    pub links: &'a [Link<'a>],
    /// The filter's gains, as the simulation uses them.
    pub gains: &'a GainSchedule,
    /// The filter's steady-state gain (`N_x x m`); the horizon's last gain
    /// when the filter has no steady state.
    pub steady_gain: &'a DMatrix<f64>,
    /// x_0 = x^_{0|0} (N_x numbers).
    pub x0: &'a [f64],
    /// x_desired (N_x numbers).
    pub x_desired: &'a [f64],
    /// Steps T.
    pub steps: usize,
    /// Rounds the simulation would run (scales the divergence estimate).
    pub rounds: usize,
    /// The divergence bound.
    pub divergence_bound: f64,
}

/// The exact expected error levels of a point (standard errors 0) and its outlook.
pub fn predict(spec: &PredictSpec<'_>) -> Result<(PointMetrics, Outlook)> {
    let st = Stacked::new(spec.links)?;
    let metrics = horizon(spec, std::slice::from_ref(&st), |_| 0);
    let xd = DVector::from_column_slice(spec.x_desired);
    Ok((metrics, outlook(spec, &st, &xd)))
}

/// The exact expected L2 and L3 of a loop whose split changes per step (a
/// budget schedule): step t (from 1) runs `phases[phase[t - 1]]` (every
/// sensor's link, a silent one for a sensor that sends nothing), with
/// `spec.gains` computed for the same sequence. `spec.links` is unused; no
/// L1 (a link's comp dim changes under it) and no outlook (no steady state).
pub fn predict_switching(spec: &PredictSpec<'_>, phases: &[Vec<Link<'_>>], phase: &[usize]) -> Result<PointMetrics> {
    let stacks = phases.iter().map(|l| Stacked::new(l)).collect::<Result<Vec<_>>>()?;
    let mut metrics = horizon(spec, &stacks, |t| phase[t - 1]);
    metrics.recon_mse.clear();
    Ok(metrics)
}

/// Mean and covariance of xi_t propagated over the horizon, step t through
/// `stacks[stack_of(t)]` and the gain L_t, and the expected per-step sums
/// averaged as the simulation averages them.
fn horizon(spec: &PredictSpec<'_>, stacks: &[Stacked], stack_of: impl Fn(usize) -> usize) -> PointMetrics {
    let n = spec.plant.nx();
    let xd = DVector::from_column_slice(spec.x_desired);
    let mut m = DVector::zeros(2 * n);
    m.rows_mut(0, n).copy_from_slice(spec.x0);
    m.rows_mut(n, n).copy_from_slice(spec.x0);
    let mut s = DMatrix::zeros(2 * n, 2 * n);
    let (mut state, mut cost) = (0.0, 0.0);
    let mut recon = vec![0.0; stacks[0].blocks.len()];
    let mut p_out: f64 = 0.0;
    for t in 1..=spec.steps {
        let st = &stacks[stack_of(t)];
        let (f, g, noise) = transition(spec.plant, spec.lqr, &xd, st, &spec.gains.gain_matrix(t));
        m = &f * m + g;
        s = product(&product(&f, &s), &f.transpose()) + noise;
        s = (&s + s.transpose()) * 0.5;
        let (e, c, r) = step_errors(spec.lqr, &xd, st, &m, &s);
        state += e;
        cost += c;
        for (acc, v) in recon.iter_mut().zip(r) {
            *acc += v;
        }
        for i in 0..2 * n {
            p_out = p_out.max(outside(m[i], s[(i, i)], spec.divergence_bound));
        }
    }
    let steps = spec.steps as f64;
    let diverged = ((spec.rounds as f64) * p_out.min(1.0)).round() as usize;
    let exact = |v: f64| (v.is_finite() && diverged < spec.rounds).then_some(Estimate { mean: v, std_err: 0.0 });
    PointMetrics {
        recon_mse: recon
            .iter()
            .zip(&stacks[0].blocks)
            .map(|(v, &(_, o))| exact(v / (steps * o as f64)))
            .collect(),
        state_mse: exact(state / (steps * n as f64)),
        lqr_cost: exact(cost / steps),
        diverged_rounds: diverged.min(spec.rounds),
        ..Default::default()
    }
}

/// The largest modulus of the eigenvalues of `f`.
fn radius_of(f: &DMatrix<f64>) -> f64 {
    f.complex_eigenvalues().iter().map(|z| z.norm()).fold(0.0, f64::max)
}

/// Spectral radius of the steady-state transition F of the loop on `links`
/// (linear compressors) with the filter's steady-state gain `steady_gain`:
/// [`Outlook::spectral_radius`] without the horizon's prediction.
pub fn spectral_radius(
    plant: &Plant,
    lqr: &Lqr,
    links: &[Link<'_>],
    x_desired: &[f64],
    steady_gain: &DMatrix<f64>,
) -> Result<f64> {
    let st = Stacked::new(links)?;
    let xd = DVector::from_column_slice(x_desired);
    Ok(radius_of(&transition(plant, lqr, &xd, &st, steady_gain).0))
}

/// Spectral radius of the steady-state loop and, if stable, its stationary levels.
fn outlook(spec: &PredictSpec<'_>, st: &Stacked, xd: &DVector<f64>) -> Outlook {
    let (f, g, noise) = transition(spec.plant, spec.lqr, xd, st, spec.steady_gain);
    let radius = radius_of(&f);
    let stationary = (radius < 1.0)
        .then(|| {
            let eye = DMatrix::identity(f.nrows(), f.ncols());
            let mean = (eye - &f).try_inverse()? * g;
            // Doubling: S = sum_k F^k W F'^k, squared each pass.
            let (mut s, mut fk) = (noise, f);
            for _ in 0..64 {
                let next = &s + product(&product(&fk, &s), &fk.transpose());
                fk = product(&fk, &fk);
                let done = (&next - &s).norm() <= 1e-15 * next.norm();
                s = next;
                if done {
                    break;
                }
            }
            let (e, c, r) = step_errors(spec.lqr, xd, st, &mean, &s);
            Some(Stationary {
                recon_mse: r.iter().zip(&st.blocks).map(|(v, &(_, o))| v / o as f64).collect(),
                state_mse: e / xd.len() as f64,
                lqr_cost: c,
            })
        })
        .flatten();
    Outlook {
        spectral_radius: radius,
        stationary,
        intermittent: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn erfc_matches_known_values() {
        for (x, want) in [
            (0.0, 1.0),
            (0.5, 0.479_500_122),
            (1.0, 0.157_299_207),
            (2.0, 0.004_677_735),
            (-1.0, 1.842_700_793),
        ] {
            assert!(
                (erfc(x) - want).abs() < 2e-7 * want.max(1e-3),
                "erfc({x}) = {}",
                erfc(x)
            );
        }
        assert!((outside(0.0, 1.0, 1.96) - 0.05).abs() < 1e-3);
    }
}

#[cfg(test)]
mod steady_tests {
    use crate::compress::{Compressor, Identity};
    use crate::config::parse;
    use crate::model::kalman::{self, FilterModel};
    use crate::model::NX;
    use crate::system::System;

    #[test]
    fn uc_predictions_reach_the_filter_and_control_riccati_steady_state() {
        let text = "[[sensors]]\nobs_dim = 6\n[simulation]\nsteps = 4000\n[sweep]\nmethods = [\"uc\"]\n";
        let exp = parse(text, "t.toml", "t", &[]).unwrap();
        let system = System::build(&exp).unwrap();
        let id = Identity::new(6);
        let links = system.links(&[6], &[&id as &dyn Compressor]);
        let (metrics, outlook) = system.predict(&exp, &links).unwrap();
        let model =
            crate::simulation::link::measurement_model(&links, |s| system.sensors[s].noise, FilterModel::Nominal);
        let ss = kalman::steady(&system.plant, &model).unwrap();
        let l2 = ss.posterior.trace() / NX as f64;
        let stationary = outlook.stationary.expect("UC at obs 6 is stable");
        assert!(outlook.spectral_radius < 1.0);
        assert!(
            (stationary.state_mse - l2).abs() < 1e-9 * l2,
            "{} vs {l2}",
            stationary.state_mse
        );
        // L3 = tr(P Q) + tr(K'(B'PB + R_goal)K Sigma_{t|t}) (the LQG cost split).
        let (plant, lqr) = (&system.plant, &system.lqr);
        let w = lqr.k.transpose()
            * (plant.b.transpose() * &lqr.p * &plant.b + nalgebra::DMatrix::identity(2, 2) * lqr.r_goal)
            * &lqr.k;
        let l3 = (&lqr.p * plant.q_matrix()).trace() + (w * &ss.posterior).trace();
        assert!(
            (stationary.lqr_cost - l3).abs() < 1e-9 * l3,
            "{} vs {l3}",
            stationary.lqr_cost
        );
        // Over a long horizon from x_0 = x_desired the finite-horizon means approach them.
        let got = metrics.state_mse.unwrap().mean;
        assert!((got - l2).abs() < 0.01 * l2, "{got} vs {l2}");
        let got = metrics.lqr_cost.unwrap().mean;
        assert!((got - l3).abs() < 0.01 * l3, "{got} vs {l3}");
    }
}
