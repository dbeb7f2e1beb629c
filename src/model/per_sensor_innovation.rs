//! The innovation code with one encoder per sensor: each sensor codes its
//! own observation's innovation against the fusion centre's prediction,
//!
//! ```text
//! e^s_t = y^s_t - C^s x~^-_t,   q^s_{t,i} = f^s_i' e^s_t + v^s_{t,i},
//! ```
//!
//! which it can form because the fusion centre broadcasts its prediction
//! x~^-_t (with u_{t-1}, what it needs to run the fusion centre's filter
//! from the symbols of every sensor). The fusion centre runs the Kalman
//! filter of the measurements q: H = F C (the rows f^s_i' C^s of every
//! sensor), and noise F R F' + V.
//!
//! **Directions.** Per sensor, the generalised eigenvectors of
//! (C^s Pi C^s', R^s), Pi the fusion centre's stationary prior: with
//! R^s = L L' and L^-1 C^s Pi C^s' L^-T = U diag(lambda) U', f_i = L^-T u_i,
//! so f_i' R^s f_i = 1, the components' sensor noises are independent, and
//! their stationary prior variances are 1 + lambda_i. The directions with
//! lambda_i > 0 (at most N_x) carry everything y^s says about x.
//!
//! **Quantiser noise.** Component i is quantised by a subtractively
//! dithered uniform quantiser of step sqrt(12 v_i), so F R F' + V =
//! diag(1 + v_i). Treating the components as independent scalar channels,
//! v_i maximises what q_i says about the state, 1/2 log2((1 + lambda + v) /
//! (1 + v)), less mu times what it costs, 1/2 log2((1 + lambda + v) / v):
//! v_i = mu (1 + lambda_i) / (lambda_i - mu (1 + lambda_i)), and the
//! component is left out when lambda_i / (1 + lambda_i) <= mu (one common
//! mu for every component of every sensor, a reverse water-filling). mu is
//! found by bisection so that the fusion centre's stationary cost
//! J_LQG + tr(Theta (P - Sigma^+)) is the target (P its stationary
//! posterior, Sigma^+ the uncompressed filter's), and Pi is updated from
//! the design a few times (a fixed point: the directions depend on Pi).
//!
//! The components' rate is then about 1/2 log2(1 + (1 + lambda_i) / v_i)
//! each, plus the space-filling loss of a scalar quantiser; the bound of
//! `isac bound` is the centralised one, which a per-sensor code need not
//! reach.

use nalgebra::{DMatrix, DVector, SymmetricEigen};

use crate::base::error::{Error, Result};
use crate::model::innovation::{CodeSource, FusionFilter, InnovationCode, RANK_TOLERANCE};
use crate::model::kalman::{self, MeasurementModel};
use crate::model::Plant;

/// Fixed-point passes of the directions over the fusion centre's prior.
const PASSES: usize = 4;

/// Bisection steps on log mu.
const BISECTION: usize = 80;

/// One sensor's rows: its observation matrix C^s and noise covariance R^s.
pub struct SensorRows<'a> {
    /// C^s (`m_s x N_x`).
    pub c: &'a DMatrix<f64>,
    /// R^s (`m_s x m_s`, positive definite).
    pub r: &'a DMatrix<f64>,
}

/// What the design is asked for and measured against.
pub struct Target<'a> {
    /// The error weight Theta of the cost (eq. of `isac bound`).
    pub theta: &'a DMatrix<f64>,
    /// J_LQG, the uncompressed loop's stationary cost.
    pub j_lqg: f64,
    /// The uncompressed filter's stationary prior Sigma^- (the first Pi).
    pub prior: &'a DMatrix<f64>,
    /// The uncompressed filter's stationary posterior Sigma^+.
    pub posterior: &'a DMatrix<f64>,
    /// The cost to reach, J = ratio x J_LQG.
    pub ratio: f64,
}

/// One sensor's directions: the rows f_i' (`r_s x m_s`) and lambda_i.
struct Directions {
    f: DMatrix<f64>,
    lambda: Vec<f64>,
}

/// The directions of every sensor under the prior `pi`.
fn directions(sensors: &[SensorRows<'_>], pi: &DMatrix<f64>) -> Result<Vec<Directions>> {
    sensors
        .iter()
        .map(|s| {
            let l = s
                .r
                .clone()
                .cholesky()
                .ok_or_else(|| {
                    Error::Numerical("per-sensor innovation code: a noise covariance is not positive definite".into())
                })?
                .l();
            let l_inv = l
                .try_inverse()
                .ok_or_else(|| Error::Numerical("per-sensor innovation code: singular noise factor".into()))?;
            let signal = s.c * pi * s.c.transpose();
            let m = &l_inv * signal * l_inv.transpose();
            let eig = SymmetricEigen::new((&m + m.transpose()) * 0.5);
            let mut order: Vec<usize> = (0..m.nrows()).collect();
            order.sort_by(|&i, &j| eig.eigenvalues[j].total_cmp(&eig.eigenvalues[i]));
            let top = eig.eigenvalues[order[0]].max(0.0);
            let kept: Vec<usize> = order
                .into_iter()
                .filter(|&i| eig.eigenvalues[i] > RANK_TOLERANCE * top.max(1.0))
                .take(pi.nrows())
                .collect();
            let mut f = DMatrix::zeros(kept.len(), m.nrows());
            for (row, &i) in kept.iter().enumerate() {
                // f_i' = u_i' L^-1, so f_i' R f_i = u_i' u_i = 1.
                f.row_mut(row)
                    .copy_from(&(eig.eigenvectors.column(i).transpose() * &l_inv));
            }
            Ok(Directions {
                f,
                lambda: kept.iter().map(|&i| eig.eigenvalues[i]).collect(),
            })
        })
        .collect()
}

/// The quantiser noise of a component of `lambda` at slope `mu`
/// (`None`: left out).
fn noise(lambda: f64, mu: f64) -> Option<f64> {
    let share = lambda / (1.0 + lambda);
    (share > mu).then(|| mu * (1.0 + lambda) / (lambda - mu * (1.0 + lambda)))
}

/// The fusion centre's measurement model at slope `mu`: H, the noise
/// variances 1 + v_i, and per row (sensor, row of its directions, v_i).
type Design = (DMatrix<f64>, Vec<f64>, Vec<(usize, usize, f64)>);

fn at_slope(sensors: &[SensorRows<'_>], dirs: &[Directions], mu: f64, nx: usize) -> Design {
    let mut rows = Vec::new();
    for (s, d) in dirs.iter().enumerate() {
        for (i, &lambda) in d.lambda.iter().enumerate() {
            if let Some(v) = noise(lambda, mu) {
                rows.push((s, i, v));
            }
        }
    }
    let mut h = DMatrix::zeros(rows.len(), nx);
    for (row, &(s, i, _)) in rows.iter().enumerate() {
        h.row_mut(row).copy_from(&(dirs[s].f.row(i) * sensors[s].c));
    }
    let var = rows.iter().map(|r| 1.0 + r.2).collect();
    (h, var, rows)
}

/// The fusion centre's stationary prior and cost for `h` with noise `var`
/// (`None` when the plant is not detectable through h).
fn stationary(plant: &Plant, h: &DMatrix<f64>, var: &[f64], target: &Target<'_>) -> Option<(DMatrix<f64>, f64)> {
    if h.nrows() == 0 {
        return None;
    }
    let model = MeasurementModel::diagonal(h.clone(), var);
    let s = kalman::steady(plant, &model).ok()?;
    let cost = target.j_lqg + (target.theta * (&s.posterior - target.posterior)).trace();
    cost.is_finite().then_some((s.prior, cost))
}

impl InnovationCode {
    /// The per-sensor code for `plant` observed by `sensors` (their rows in
    /// the order they are stacked), at the cost `target`, run over `steps`
    /// steps from Sigma_0 = `sigma0` I. Its `c` acts on the stacked
    /// innovation y - C x~^- (`r x m`, each row on one sensor's rows).
    pub fn per_sensor(
        plant: &Plant,
        sensors: &[SensorRows<'_>],
        target: &Target<'_>,
        sigma0: f64,
        steps: usize,
    ) -> Result<Self> {
        let nx = plant.nx();
        let want = target.ratio * target.j_lqg;
        // The uncompressed filter's prior is the first Pi.
        let mut pi = target.prior.clone();
        let mut best = None;
        for _ in 0..PASSES {
            let dirs = directions(sensors, &pi)?;
            let top = dirs
                .iter()
                .flat_map(|d| d.lambda.iter().map(|l| l / (1.0 + l)))
                .fold(0.0, f64::max);
            if top <= 0.0 {
                return Err(Error::Numerical(
                    "per-sensor innovation code: no sensor sees the state".into(),
                ));
            }
            // Bisection on log mu in (0, top): the cost grows with mu.
            let (mut lo, mut hi) = ((top * 1e-12).ln(), top.ln());
            for _ in 0..BISECTION {
                let mid = 0.5 * (lo + hi);
                let (h, var, _) = at_slope(sensors, &dirs, mid.exp(), nx);
                match stationary(plant, &h, &var, target) {
                    Some((_, cost)) if cost <= want => lo = mid,
                    _ => hi = mid,
                }
            }
            let design = at_slope(sensors, &dirs, lo.exp(), nx);
            let prior = match stationary(plant, &design.0, &design.1, target) {
                Some((prior, cost)) if cost <= want * (1.0 + 1e-9) => prior,
                _ => {
                    return Err(Error::Numerical(format!(
                        "per-sensor innovation code: no design reaches {} J_LQG",
                        target.ratio
                    )))
                }
            };
            pi = prior;
            best = Some((dirs, design));
        }
        let (dirs, (h, var, rows)) = best.expect("at least one pass");
        let m: usize = sensors.iter().map(|s| s.c.nrows()).sum();
        let offsets: Vec<usize> = sensors
            .iter()
            .scan(0, |o, s| {
                let at = *o;
                *o += s.c.nrows();
                Some(at)
            })
            .collect();
        let r = rows.len();
        let mut c = DMatrix::zeros(r, m);
        for (row, &(s, i, _)) in rows.iter().enumerate() {
            let f = dirs[s].f.row(i);
            c.view_mut((row, offsets[s]), (1, f.ncols())).copy_from(&f);
        }
        let step: Vec<f64> = rows.iter().map(|&(_, _, v)| (12.0 * v).sqrt()).collect();
        let snr: Vec<f64> = rows.iter().map(|&(s, i, v)| (1.0 + dirs[s].lambda[i]) / v).collect();
        // The fusion centre's filter over the horizon from Sigma_0; each
        // component's prior adds its unit sensor noise to (H Pi_t H')_ii.
        let q = plant.q_matrix();
        let rq = DMatrix::from_diagonal(&DVector::from_vec(var));
        let fusion = FusionFilter {
            a: &plant.a,
            h: &h,
            v: &rq,
            added: 1.0,
        };
        let (gains, sd, posterior) = fusion.run(plant.eye() * sigma0, std::iter::repeat_n(&q, steps))?;
        Ok(InnovationCode {
            c,
            step,
            snr,
            gains,
            sd,
            posterior,
            source: CodeSource::Observations,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::lqr::Lqr;
    use crate::model::sensor::Sensor;
    use crate::model::NX;

    /// The stacked uncompressed model of `sensors` (block-diagonal noise).
    fn stack(sensors: &[SensorRows<'_>]) -> MeasurementModel {
        let m: usize = sensors.iter().map(|s| s.c.nrows()).sum();
        let nx = sensors.first().map_or(0, |s| s.c.ncols());
        let (mut c, mut r) = (DMatrix::zeros(m, nx), DMatrix::zeros(m, m));
        let mut row = 0;
        for s in sensors {
            let o = s.c.nrows();
            c.rows_mut(row, o).copy_from(s.c);
            r.view_mut((row, row), (o, o)).copy_from(s.r);
            row += o;
        }
        MeasurementModel {
            c,
            r,
            project: None,
            added: None,
        }
    }

    /// Each sensor's (C, R).
    type Rows = Vec<(DMatrix<f64>, DMatrix<f64>)>;

    fn two_sensors() -> (Plant, Rows) {
        let plant = Plant::double_integrator(0.1, 1.0);
        let s1 = Sensor::draw(1, 0, 20, NX, 0.02, 1.0);
        let s2 = Sensor::draw(1, 1, 20, NX, 0.02, 10.0);
        let rows = vec![
            (s1.c.clone(), DMatrix::identity(20, 20)),
            (s2.c.clone(), DMatrix::identity(20, 20) * 10.0),
        ];
        (plant, rows)
    }

    #[test]
    fn the_design_reaches_its_target_with_one_block_per_sensor() {
        let (plant, rows) = two_sensors();
        let sensors: Vec<SensorRows> = rows.iter().map(|(c, r)| SensorRows { c, r }).collect();
        let stacked = stack(&sensors);
        let lqr = Lqr::new(&plant, 1.0, 0.01).unwrap();
        let steady = kalman::steady(&plant, &stacked).unwrap();
        let theta = lqr.error_weight(&plant);
        let j_lqg = (&lqr.p * plant.q_matrix()).trace() + (&theta * &steady.posterior).trace();
        for ratio in [1.01, 1.05, 1.2] {
            let target = Target {
                theta: &theta,
                j_lqg,
                prior: &steady.prior,
                posterior: &steady.posterior,
                ratio,
            };
            let code = InnovationCode::per_sensor(&plant, &sensors, &target, 1e-4, 3000).unwrap();
            // The horizon's recursion settles at the designed cost.
            let last = code.posterior.last().unwrap();
            let cost = j_lqg + (&theta * (last - &steady.posterior)).trace();
            assert!((cost / j_lqg - ratio).abs() < 1e-6 * ratio, "{ratio}: {}", cost / j_lqg);
            // Each row reads one sensor's rows only.
            for i in 0..code.rank() {
                let on = |s: usize| (0..20).any(|c| code.c[(i, 20 * s + c)] != 0.0);
                assert!(on(0) != on(1), "row {i} reads both sensors");
            }
            // Unit sensor noise per component: f' R f = 1.
            for i in 0..code.rank() {
                let f = code.c.row(i);
                let r = if (0..20).any(|c| f[c] != 0.0) { 1.0 } else { 10.0 };
                assert!((f.norm_squared() * r - 1.0).abs() < 1e-9);
            }
            // Coarser at a looser target.
            assert!(code.design_bits() > 0.0);
        }
    }
}
