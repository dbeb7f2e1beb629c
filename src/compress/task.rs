//! The task-aware linear encoder (`method = "task"`): each sensor sends
//! z^s = E^s y^s, with E^s chosen for the estimation error the controller
//! cares about rather than for reconstruction.
//!
//! Reduction: with isotropic noise R^s = r_s I, only the part of z in
//! range(C^s) carries information about x (the rest of y is independent
//! noise). With C^s = U S V' (thin SVD, rank r <= N_x), an encoder's rows
//! can therefore be taken in range(U), E = G U', and all that matters is
//! the row space of G, a k-dimensional subspace of R^r: H = E C = G S V',
//! R_z = r_s G G'. For k >= r the encoder keeps all of range(U) and is
//! exactly lossless (the filter receives a sufficient statistic); below it,
//! the subspace is a point of the Grassmannian Gr(k, r), of dimension
//! k (r - k) <= 4.
//!
//! Objective: J = (1/T) sum_t tr(W Sigma_{t|t}) of the filter over the
//! experiment's horizon, Sigma from the Riccati recursion with (H, R_z).
//! J is minimised directly: started at the one-step optimum (for a prior
//! Sigma, sending z = E y reduces tr(W Sigma_{t|t}) by
//! tr(W Sigma H'(H Sigma H' + R_z)^{-1} H Sigma), maximised by the top-k
//! generalised eigenvectors of (C Sigma W Sigma C', C Sigma C' + R), taken for
//! the horizon's final prior), then refined by Nelder-Mead on a chart of
//! the Grassmannian, restarted at the best point until it stops improving.
//! (Iterating the one-step optimum with the filter Riccati equation to a
//! fixed point, the obvious alternative, oscillates here: what one
//! encoder leaves unmeasured grows, and the next chases it.) With several
//! sensors, each is refined in turn with the others fixed, twice over.
//!
//! W is I for the state objective (L2) and K'(B'PB + R_goal)K for the
//! control objective (L3: the LQG cost is the full-information cost plus
//! tr(W Sigma_{t|t})). The control W has rank N_u = 2, so directions beyond
//! the second would be arbitrary; they are broken towards the state
//! objective by adding 1e-9 (relative) of it.
//!
//! The encoder is model-based: it needs C^s, R^s, the plant and the
//! controller, no training data. It reconstructs y^ = E^+ z (minimum-norm,
//! centred at 0, the observations' mean when x_0 = x_desired = 0), which
//! is what a nominal filter is fed; the distortion-aware filter uses z itself.

use nalgebra::{DMatrix, DVector, SymmetricEigen};
use serde::Serialize;

use super::{sign_fixed, Batch, Compressor, LinearMap};
use crate::base::error::{Error, Result};
use crate::base::point::Point;
use crate::config::Experiment;
#[cfg(test)]
use crate::model::kalman::{self, MeasurementModel};
#[cfg(test)]
use crate::model::lqr::Lqr;
use crate::model::Plant;
use crate::system::System;

/// A designed task-aware encoder of one sensor.
#[derive(Clone, Debug)]
pub struct TaskEncoder {
    map: LinearMap,
    /// P' = (E^+ E)', so that a batch reconstructs as y^ = y P'.
    projector_t: DMatrix<f64>,
}

impl TaskEncoder {
    fn new(encoder: DMatrix<f64>) -> Result<Self> {
        let gram = &encoder * encoder.transpose();
        let inv = gram
            .try_inverse()
            .ok_or_else(|| Error::Numerical("task encoder: rows are linearly dependent".into()))?;
        let decoder = encoder.transpose() * inv;
        let o = encoder.ncols();
        let projector_t = (&decoder * &encoder).transpose();
        Ok(TaskEncoder {
            map: LinearMap {
                encoder,
                decoder,
                mean: DVector::zeros(o),
            },
            projector_t,
        })
    }
}

impl Compressor for TaskEncoder {
    fn obs_dim(&self) -> usize {
        self.map.encoder.ncols()
    }
    fn latent_dim(&self) -> usize {
        self.map.encoder.nrows()
    }
    fn encode(&self, y: &Batch) -> Batch {
        y * self.map.encoder.transpose()
    }
    fn decode(&self, z: &Batch) -> Batch {
        z * self.map.decoder.transpose()
    }
    fn reconstruct(&self, y: &Batch, out: &mut Batch) {
        out.gemm(1.0, y, &self.projector_t, 0.0);
    }
    fn linear(&self) -> Option<LinearMap> {
        Some(self.map.clone())
    }
}

/// One sensor to design for: its C^s rows, noise variance r_s and comp dim.
pub struct TaskSensor<'a> {
    /// C^s (`o x N_x`).
    pub c: &'a DMatrix<f64>,
    /// r_s (R^s = r_s I).
    pub noise: f64,
    /// dim(z^s); 0 sends nothing.
    pub k: usize,
}

/// How the design went.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct DesignReport {
    /// Objective evaluations (filter Riccati runs over the horizon).
    pub evaluations: usize,
    /// The objective (1/T) sum_t tr(W Sigma_{t|t}) of the design.
    pub objective: f64,
}

/// A sensor in the coordinates the design works in: C^s = U S V' (thin
/// SVD). Only the part of z in range(U) carries information about x (the
/// rest of y is independent isotropic noise), so an encoder's rows lie in
/// range(U): E = G U', with G a `k x r` matrix, r = rank C^s <= N_x, whose
/// row space is all that matters.
struct Reduced {
    /// U (`o x r`), then an orthonormal completion to `o x o`.
    basis: DMatrix<f64>,
    /// S V' (`r x N_x`): E C = G S V'.
    sv: DMatrix<f64>,
    noise: f64,
    k: usize,
}

impl Reduced {
    fn new(sensor: &TaskSensor<'_>) -> Self {
        let c = sensor.c;
        let o = c.nrows();
        // Eigenvectors of C C', largest first: range(C), then its complement.
        let eig = SymmetricEigen::new(c * c.transpose());
        let mut order: Vec<usize> = (0..o).collect();
        order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]).then(a.cmp(&b)));
        let mut basis = DMatrix::zeros(o, o);
        for (j, &i) in order.iter().enumerate() {
            basis.set_column(j, &sign_fixed(eig.eigenvectors.column(i).into_owned()));
        }
        let top = eig.eigenvalues[order[0]].max(f64::MIN_POSITIVE);
        let rank = order
            .iter()
            .take(c.ncols())
            .filter(|&&i| eig.eigenvalues[i] > 1e-12 * top)
            .count();
        let sv = basis.columns(0, rank).transpose() * c;
        Reduced {
            basis,
            sv,
            noise: sensor.noise,
            k: sensor.k,
        }
    }

    fn rank(&self) -> usize {
        self.sv.nrows()
    }

    /// True when the encoder is a free choice (0 < k < rank).
    fn free(&self) -> bool {
        self.k > 0 && self.k < self.rank()
    }

    /// The encoder E (`k x o`) for coefficients G (`k x r`); for k >= rank,
    /// range(U) first and then the complement (which carries only noise).
    fn encoder(&self, g: Option<&DMatrix<f64>>) -> DMatrix<f64> {
        match g {
            Some(g) => g * self.basis.columns(0, self.rank()).transpose(),
            None => self.basis.columns(0, self.k).transpose().into_owned(),
        }
    }
}

/// Posterior covariance of `prior` after the measurements (H, R).
fn posterior(prior: &DMatrix<f64>, h: &DMatrix<f64>, r: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    if h.nrows() == 0 {
        return Some(prior.clone());
    }
    let s = h * prior * h.transpose() + r;
    let gain_t = s.cholesky()?.solve(&(h * prior));
    let post = prior - prior * h.transpose() * gain_t;
    Some((&post + post.transpose()) * 0.5)
}

/// The design problem: plant, weight, horizon, sensors.
struct Problem<'a> {
    a: DMatrix<f64>,
    q: DMatrix<f64>,
    w: DMatrix<f64>,
    sigma0: f64,
    steps: usize,
    sensors: &'a [Reduced],
}

impl Problem<'_> {
    /// (H, R_z) of the sensors with coefficients `g` (`None`: the sensor's
    /// first k basis directions), leaving out sensor `skip`.
    fn model(&self, g: &[Option<DMatrix<f64>>], skip: Option<usize>) -> (DMatrix<f64>, DMatrix<f64>) {
        let blocks: Vec<(DMatrix<f64>, DMatrix<f64>)> = self
            .sensors
            .iter()
            .zip(g)
            .enumerate()
            .filter(|(i, (s, _))| s.k > 0 && Some(*i) != skip)
            .map(|(_, sg)| sg)
            .map(|(s, g)| match g {
                Some(g) => (g * &s.sv, g * g.transpose() * s.noise),
                None => {
                    let k = s.k.min(s.rank());
                    let eye = DMatrix::<f64>::identity(k, s.rank());
                    (&eye * &s.sv, DMatrix::identity(k, k) * s.noise)
                }
            })
            .collect();
        let rows: usize = blocks.iter().map(|b| b.0.nrows()).sum();
        let mut h = DMatrix::zeros(rows, self.a.nrows());
        let mut r = DMatrix::zeros(rows, rows);
        let mut at = 0;
        for (hb, rb) in blocks {
            let n = hb.nrows();
            h.rows_mut(at, n).copy_from(&hb);
            r.view_mut((at, at), (n, n)).copy_from(&rb);
            at += n;
        }
        (h, r)
    }

    /// (1/T) sum_t tr(W Sigma_{t|t}) of the filter over the horizon (+inf
    /// for a degenerate encoder).
    fn objective(&self, g: &[Option<DMatrix<f64>>]) -> f64 {
        let (h, r) = self.model(g, None);
        let mut post = DMatrix::<f64>::identity(self.a.nrows(), self.a.nrows()) * self.sigma0;
        let mut total = 0.0;
        for _ in 0..self.steps {
            let prior = &self.a * &post * self.a.transpose() + &self.q;
            match posterior(&prior, &h, &r) {
                Some(p) => post = p,
                None => return f64::INFINITY,
            }
            total += (&self.w * &post).trace();
        }
        let v = total / self.steps as f64;
        if v.is_finite() {
            v
        } else {
            f64::INFINITY
        }
    }

    /// The filter's prior at the end of the horizon for coefficients `g`.
    fn prior(&self, g: &[Option<DMatrix<f64>>]) -> DMatrix<f64> {
        let (h, r) = self.model(g, None);
        let mut post = DMatrix::<f64>::identity(self.a.nrows(), self.a.nrows()) * self.sigma0;
        let mut prior = &self.a * &post * self.a.transpose() + &self.q;
        for _ in 0..self.steps {
            post = posterior(&prior, &h, &r).unwrap_or_else(|| prior.clone());
            prior = &self.a * &post * self.a.transpose() + &self.q;
        }
        prior
    }
}

/// The one-step optimum for sensor `s` given the prior `prior` and the
/// other sensors' coefficients: the top-k generalised eigenvectors of
/// (H Sigma W Sigma H', H Sigma H' + R) in the reduced coordinates (see the
/// module docs), as coefficients G (`k x r`).
fn one_step(problem: &Problem<'_>, g: &[Option<DMatrix<f64>>], s: usize, prior: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let sensor = &problem.sensors[s];
    let (h, r) = problem.model(g, Some(s));
    let sigma = posterior(prior, &h, &r)?;
    let rank = sensor.rank();
    let hs = &sensor.sv; // r x N_x (noise in these coordinates: r_s I)
    let m = hs * &sigma * &problem.w * &sigma * hs.transpose();
    let cov = hs * &sigma * hs.transpose() + DMatrix::<f64>::identity(rank, rank) * sensor.noise;
    let l = cov.cholesky()?.l();
    let l_inv = l.try_inverse()?;
    let sym = &l_inv * ((&m + m.transpose()) * 0.5) * l_inv.transpose();
    let eig = SymmetricEigen::new((&sym + sym.transpose()) * 0.5);
    let mut order: Vec<usize> = (0..rank).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]).then(a.cmp(&b)));
    let mut out = DMatrix::zeros(sensor.k, rank);
    for (row, &i) in order.iter().take(sensor.k).enumerate() {
        let v = l_inv.transpose() * eig.eigenvectors.column(i);
        out.set_row(row, &sign_fixed(v.normalize()).transpose());
    }
    Some(out)
}

/// Orthonormal rows spanning the row space of `g` (`k x r`), completed to an
/// `r x r` orthogonal matrix: the chart G(X) = [I X] R' has G(0) = g's span.
fn chart(g: &DMatrix<f64>) -> DMatrix<f64> {
    let r = g.ncols();
    let mut rows: Vec<DVector<f64>> = Vec::new();
    let candidates = g
        .row_iter()
        .map(|row| row.transpose())
        .chain((0..r).map(|i| DVector::from_fn(r, |j, _| if i == j { 1.0 } else { 0.0 })));
    for mut v in candidates {
        for u in &rows {
            let d = u.dot(&v);
            v -= u * d;
        }
        if v.norm() > 1e-8 && rows.len() < r {
            rows.push(v.normalize());
        }
        if rows.len() == r {
            break;
        }
    }
    let mut out = DMatrix::zeros(r, r);
    for (i, v) in rows.iter().enumerate() {
        out.set_column(i, v);
    }
    out
}

/// Coefficients on the chart of `rot`: G = [I_k X] rot'.
fn on_chart(rot: &DMatrix<f64>, k: usize, x: &[f64]) -> DMatrix<f64> {
    let r = rot.nrows();
    let mut g = DMatrix::zeros(k, r);
    for i in 0..k {
        g[(i, i)] = 1.0;
        for j in 0..r - k {
            g[(i, k + j)] = x[i * (r - k) + j];
        }
    }
    g * rot.transpose()
}

/// Nelder-Mead minimisation of `f` from `x0` with initial step `step`.
fn nelder_mead(f: &mut dyn FnMut(&[f64]) -> f64, x0: &[f64], step: f64, max_evals: usize) -> (Vec<f64>, f64, usize) {
    let n = x0.len();
    let mut evals = 0;
    let mut eval = |x: &[f64], evals: &mut usize| {
        *evals += 1;
        f(x)
    };
    let mut simplex: Vec<(Vec<f64>, f64)> = Vec::with_capacity(n + 1);
    let v0 = eval(x0, &mut evals);
    simplex.push((x0.to_vec(), v0));
    for i in 0..n {
        let mut x = x0.to_vec();
        x[i] += step;
        let v = eval(&x, &mut evals);
        simplex.push((x, v));
    }
    while evals < max_evals {
        simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
        let (best, worst) = (simplex[0].1, simplex[n].1);
        if (worst - best).abs() <= 1e-12 * best.abs().max(1e-300) {
            break;
        }
        let centroid: Vec<f64> = (0..n)
            .map(|j| simplex[..n].iter().map(|p| p.0[j]).sum::<f64>() / n as f64)
            .collect();
        let along = |t: f64| -> Vec<f64> {
            (0..n)
                .map(|j| centroid[j] + t * (simplex[n].0[j] - centroid[j]))
                .collect()
        };
        let xr = along(-1.0);
        let vr = eval(&xr, &mut evals);
        if vr < simplex[0].1 {
            let xe = along(-2.0);
            let ve = eval(&xe, &mut evals);
            simplex[n] = if ve < vr { (xe, ve) } else { (xr, vr) };
        } else if vr < simplex[n - 1].1 {
            simplex[n] = (xr, vr);
        } else {
            let xc = if vr < worst { along(-0.5) } else { along(0.5) };
            let vc = eval(&xc, &mut evals);
            if vc < worst.min(vr) {
                simplex[n] = (xc, vc);
            } else {
                let x0 = simplex[0].0.clone();
                for p in simplex.iter_mut().skip(1) {
                    let x: Vec<f64> = p.0.iter().zip(&x0).map(|(a, b)| b + 0.5 * (a - b)).collect();
                    let v = eval(&x, &mut evals);
                    *p = (x, v);
                }
            }
        }
    }
    simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
    let (x, v) = simplex.swap_remove(0);
    (x, v, evals)
}

/// Designs every sensor's encoder for the weight `w` (`None` for sensors
/// with k = 0), for the filter over the experiment's horizon (`steps`
/// steps from Sigma_{0|0} = `sigma0` I).
///
/// Each free sensor's subspace is started at the one-step optimum (the
/// top-k generalised eigenvectors for the horizon's final prior of the
/// current design) and refined by Nelder-Mead on its chart, with restarts
/// re-centred on the best point; sensors are refined in turn (block
/// coordinate descent), twice over.
pub fn design(
    plant: &Plant,
    w: &DMatrix<f64>,
    sensors: &[TaskSensor<'_>],
    sigma0: f64,
    steps: usize,
) -> Result<(Vec<Option<TaskEncoder>>, DesignReport)> {
    let nx = plant.nx();
    // Directions W does not weigh are ranked by the state objective (module docs).
    let w_eff = w + plant.eye() * (1e-9 * w.trace() / nx as f64);
    let reduced: Vec<Reduced> = sensors.iter().map(Reduced::new).collect();
    let problem = Problem {
        a: plant.a.clone(),
        q: plant.q_matrix(),
        w: w_eff,
        sigma0,
        steps: steps.max(1),
        sensors: &reduced,
    };
    let mut g: Vec<Option<DMatrix<f64>>> = vec![None; reduced.len()];
    let mut evaluations = 0;
    let free: Vec<usize> = (0..reduced.len()).filter(|&s| reduced[s].free()).collect();
    for _sweep in 0..if free.len() > 1 { 2 } else { 1 } {
        for &s in &free {
            let (k, r) = (reduced[s].k, reduced[s].rank());
            let prior = problem.prior(&g);
            let mut start = one_step(&problem, &g, s, &prior).unwrap_or_else(|| DMatrix::identity(k, r));
            let mut best = f64::INFINITY;
            for _restart in 0..4 {
                let rot = chart(&start);
                let mut f = |x: &[f64]| {
                    let mut trial = g.clone();
                    trial[s] = Some(on_chart(&rot, k, x));
                    problem.objective(&trial)
                };
                let (x, v, n) = nelder_mead(&mut f, &vec![0.0; k * (r - k)], 0.5, 600);
                evaluations += n;
                let improved = v < best * (1.0 - 1e-10);
                if v < best {
                    best = v;
                    start = on_chart(&rot, k, &x);
                }
                if !improved {
                    break;
                }
            }
            g[s] = Some(start);
        }
    }
    // Reported with the objective's own W (without the tie-break).
    let objective = Problem {
        w: w.clone(),
        ..problem
    }
    .objective(&g);
    let out = reduced
        .iter()
        .zip(&g)
        .map(|(s, g)| {
            if s.k == 0 {
                return Ok(None);
            }
            let g = g.as_ref().map(|g| {
                // Orthonormal rows: a well-conditioned encoder for the same subspace.
                chart(g).columns(0, s.k).transpose().into_owned()
            });
            TaskEncoder::new(s.encoder(g.as_ref())).map(Some)
        })
        .collect::<Result<Vec<_>>>()?;
    Ok((out, DesignReport { evaluations, objective }))
}

impl System {
    /// The task-aware encoders of a point (`None` for sensors that send nothing).
    pub fn task_encoders(&self, exp: &Experiment, point: &Point) -> Result<Vec<Option<TaskEncoder>>> {
        let rows: Vec<DMatrix<f64>> = self
            .sensors
            .iter()
            .zip(&point.obs_dims)
            .map(|(s, &o)| s.c_rows(o))
            .collect();
        let sensors: Vec<TaskSensor<'_>> = rows
            .iter()
            .zip(&self.sensors)
            .zip(&point.comp_dims)
            .map(|((c, s), &k)| TaskSensor { c, noise: s.noise, k })
            .collect();
        let w = exp.raw.task.objective.weight(&self.plant, &self.lqr);
        let (sigma0, steps) = (exp.plant().initial_covariance, exp.simulation().steps);
        Ok(design(&self.plant, &w, &sensors, sigma0, steps)?.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::lqr::Objective;
    use crate::model::sensor::Sensor;

    #[test]
    fn lossless_at_the_state_dimension_and_best_below_it() {
        let plant = Plant::double_integrator(0.1, 1.0);
        let lqr = Lqr::new(&plant, 1.0, 0.01).unwrap();
        let sensor = Sensor::draw(1, 0, 20, crate::model::NX, 0.02, 1.0);
        let full = {
            let model = MeasurementModel::diagonal(sensor.c.clone(), &[1.0; 20]);
            kalman::steady(&plant, &model).unwrap().posterior
        };
        for objective in [Objective::State, Objective::Control] {
            let w = objective.weight(&plant, &lqr);
            let all = [TaskSensor {
                c: &sensor.c,
                noise: 1.0,
                k: 20,
            }];
            // k = obs dim sends everything: the UC filter's objective.
            let uc = design(&plant, &w, &all, 1e-4, 2000).unwrap().1.objective;
            let steady = (&w * &full).trace();
            assert!(
                (uc - steady).abs() < 0.01 * steady,
                "horizon average {uc} vs steady state {steady}"
            );
            let mut previous = f64::INFINITY;
            for k in 1..=6 {
                let one = [TaskSensor {
                    c: &sensor.c,
                    noise: 1.0,
                    k,
                }];
                let (enc, report) = design(&plant, &w, &one, 1e-4, 2000).unwrap();
                assert_eq!(enc[0].as_ref().unwrap().latent_dim(), k);
                assert!(report.objective <= previous * (1.0 + 1e-9), "more dims never hurt");
                previous = report.objective;
                if k >= crate::model::NX {
                    let gap = (report.objective - uc) / uc;
                    assert!(gap.abs() < 1e-9, "{objective:?} k={k}: lossless, gap {gap:e}");
                } else {
                    assert!(
                        report.objective > uc * (1.0 + 1e-6),
                        "{objective:?} k={k}: lossy below N_x"
                    );
                }
            }
        }
    }
}

#[cfg(test)]
mod search {
    use super::*;
    use crate::model::sensor::Sensor;

    #[test]
    fn the_design_is_no_worse_than_a_grid_over_every_subspace() {
        // k = 3 of rank 4: a subspace is its unit normal in R^4, so a grid
        // over the normal's hyperspherical angles covers Gr(3, 4). (A
        // 40 x 40 x 80 grid gave 11.5820 against the design's 11.5798.)
        let plant = Plant::double_integrator(0.1, 1.0);
        let sensor = Sensor::draw(1, 0, 20, crate::model::NX, 0.02, 1.0);
        let one = [TaskSensor {
            c: &sensor.c,
            noise: 1.0,
            k: 3,
        }];
        let (_, report) = design(&plant, &plant.eye(), &one, 1e-4, 200).unwrap();
        let reduced = vec![Reduced::new(&one[0])];
        let problem = Problem {
            a: plant.a.clone(),
            q: plant.q_matrix(),
            w: plant.eye(),
            sigma0: 1e-4,
            steps: 200,
            sensors: &reduced,
        };
        let n = 12;
        let angle = |i: usize, m: usize| std::f64::consts::PI * (i as f64 + 0.5) / m as f64;
        let mut grid = f64::INFINITY;
        for i in 0..n {
            for j in 0..n {
                for l in 0..2 * n {
                    let (a, b, c) = (angle(i, n), angle(j, n), angle(l, n));
                    let normal = [
                        a.cos(),
                        a.sin() * b.cos(),
                        a.sin() * b.sin() * c.cos(),
                        a.sin() * b.sin() * c.sin(),
                    ];
                    let rot = chart(&DMatrix::from_row_slice(1, crate::model::NX, &normal));
                    let g = rot.columns(1, 3).transpose().into_owned();
                    grid = grid.min(problem.objective(&[Some(g)]));
                }
            }
        }
        assert!(
            report.objective <= grid * (1.0 + 1e-9),
            "design {} vs grid {grid}",
            report.objective
        );
    }
}
