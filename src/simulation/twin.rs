//! The fusion centre's digital twin as the allocator of a budget that
//! changes over time (Sec. II gives the twin this job).
//!
//! The twin plans with the distortion-aware filter's model of each split
//! sigma: what the filter processes is z = H_sigma x + noise of covariance
//! R_sigma, so the split's information per step is
//! J_sigma = H_sigma' R_sigma^-1 H_sigma (a sum over the sending sensors,
//! whose noises are independent), and the posterior covariance after a
//! prior Sigma^- is (Sigma^-^-1 + J_sigma)^-1. For linear compressors this
//! is the filter's own covariance, exactly; for an autoencoder it is the
//! filter's model (R plus the measured reconstruction-error covariance).
//!
//! The LQG cost splits into a part no estimate can change and
//! tr(W Sigma_{t|t}) per step, W = K'(B'PB + R_goal)K
//! ([`Lqr::error_weight`]), so every policy minimises that:
//! - static: for each budget level, the split whose stationary
//!   tr(W Sigma_ss) is least, held whenever the level is granted;
//! - dynamic: at each step, the split the step's budget allows whose
//!   posterior tr(W Sigma_{t|t}), from the covariance the twin carries,
//!   is least (one step ahead: the twin does not know future budgets);
//! - lookahead: at each step, the split that minimises the expected sum of
//!   tr(W Sigma_{t|t}) over the next H steps, the later steps' splits
//!   chosen the same way and their budgets averaged over what the channel
//!   can grant next (an expectimin over the Markov chain, or the list's
//!   known budgets). H = 1 is the dynamic policy.
//!
//! None looks at a test round: the covariance recursion of this linear
//! model does not depend on the data.

use nalgebra::DMatrix;

use crate::model::lqr::{self, Lqr};
use crate::model::Plant;

/// The information per step J = H' R^-1 H of a processed measurement
/// (H `m x N_x`, R `m x m`); zero for m = 0 (a split that sends nothing),
/// `None` if R is not positive definite.
pub fn information(h: &DMatrix<f64>, r: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    if h.nrows() == 0 {
        return Some(DMatrix::zeros(h.ncols(), h.ncols()));
    }
    let chol = r.clone().cholesky()?;
    Some(h.transpose() * chol.solve(h))
}

/// The twin of one experiment's plant and controller.
pub struct Twin {
    a: DMatrix<f64>,
    q: DMatrix<f64>,
    /// W = K'(B'PB + R_goal)K, the weight of the posterior error in L3.
    pub weight: DMatrix<f64>,
    /// Sigma_{0|0} = sigma0 I.
    sigma0: f64,
}

/// A trace beyond which a covariance counts as diverged (the split does
/// not make the plant detectable).
const DIVERGED: f64 = 1e15;

impl Twin {
    /// The twin of `plant` under `lqr`, from Sigma_{0|0} = `sigma0` I.
    pub fn new(plant: &Plant, lqr: &Lqr, sigma0: f64) -> Twin {
        Twin {
            a: plant.a.clone(),
            q: plant.q_matrix(),
            weight: lqr.error_weight(plant),
            sigma0,
        }
    }

    /// Sigma^- = A Sigma A' + Q.
    fn prior(&self, post: &DMatrix<f64>) -> DMatrix<f64> {
        &self.a * post * self.a.transpose() + &self.q
    }

    /// Sigma_{0|0} = sigma0 I.
    fn initial(&self) -> DMatrix<f64> {
        DMatrix::identity(self.a.nrows(), self.a.nrows()) * self.sigma0
    }

    /// (Sigma^-^-1 + J)^-1, symmetrised (Q > 0 keeps Sigma^- invertible).
    fn posterior(prior: &DMatrix<f64>, j: &DMatrix<f64>) -> DMatrix<f64> {
        let inv = prior
            .clone()
            .try_inverse()
            .expect("A Sigma A' + Q with Q > 0 is invertible");
        Self::posterior_of(&inv, j)
    }

    /// tr(W Sigma).
    fn cost(&self, sigma: &DMatrix<f64>) -> f64 {
        (&self.weight * sigma).trace()
    }

    /// The stationary tr(W Sigma_{t|t}) of a split held for ever
    /// (`f64::INFINITY` when the recursion does not converge: the split
    /// leaves the plant undetectable and the covariance grows without bound).
    pub fn stationary_cost(&self, j: &DMatrix<f64>) -> f64 {
        // The stationary prior solves the filter DARE in information form
        // (the controller's solver, [`lqr::dare_information`]); the
        // posterior follows from it.
        match lqr::dare_information(&self.a.transpose(), j, &self.q) {
            Ok(prior) => {
                let post = Self::posterior(&prior, j);
                let cost = self.cost(&post);
                if cost.is_finite() && post.trace() < DIVERGED {
                    cost
                } else {
                    f64::INFINITY
                }
            }
            Err(_) => f64::INFINITY,
        }
    }

    /// The index of the split with the least stationary cost (the first of
    /// equals). When no split of the level has a stationary cost (none
    /// makes the plant detectable, e.g. a budget of 1 dim for the double
    /// integrator), the one with the least mean cost over `steps` steps held
    /// from Sigma_{0|0}.
    pub fn static_choice(&self, candidates: &[DMatrix<f64>], steps: usize) -> usize {
        let costs: Vec<f64> = candidates.iter().map(|j| self.stationary_cost(j)).collect();
        if costs.iter().any(|c| c.is_finite()) {
            return argmin(&costs);
        }
        let held: Vec<f64> = candidates
            .iter()
            .map(|j| self.follow(&vec![j; steps.max(1)]).0)
            .collect();
        argmin(&held)
    }

    /// The dynamic policy's choice at every step: `candidates(t)` lists the
    /// information of the splits step t (from 0) allows; returns, per step,
    /// the index of the one chosen.
    pub fn dynamic<'c>(&self, steps: usize, candidates: impl Fn(usize) -> &'c [DMatrix<f64>]) -> Vec<usize> {
        let mut post = self.initial();
        (0..steps)
            .map(|t| {
                let prior = self.prior(&post);
                let mut posts: Vec<DMatrix<f64>> = candidates(t).iter().map(|j| Self::posterior(&prior, j)).collect();
                let i = argmin(&posts.iter().map(|p| self.cost(p)).collect::<Vec<_>>());
                post = posts.swap_remove(i);
                i
            })
            .collect()
    }

    /// The lookahead policy's choice at every step: `levels[l]` lists the
    /// information of the splits budget level l allows, `path[t]` is step
    /// t's level (from 0; the twin sees it before choosing), and `next(t, l)`
    /// the distribution of step t + 1's level given level l at step t, as
    /// (level, probability). Each step's split minimises the expected sum
    /// of tr(W Sigma_{t|t}) over steps t .. t + `horizon` - 1 (cut at the
    /// end of the path), later steps choosing alike; returns, per step, the
    /// index of the chosen split among `levels[path[t]]`.
    pub fn lookahead(
        &self,
        levels: &[Vec<DMatrix<f64>>],
        path: &[usize],
        horizon: usize,
        next: &dyn Fn(usize, usize) -> Vec<(usize, f64)>,
    ) -> Vec<usize> {
        let steps = path.len();
        let mut post = self.initial();
        (0..steps)
            .map(|t| {
                let inv = self.prior_inverse(&post);
                let mut options: Vec<(f64, DMatrix<f64>)> = levels[path[t]]
                    .iter()
                    .map(|j| {
                        let p = Self::posterior_of(&inv, j);
                        let v = self.cost(&p) + self.expected(&p, t, path[t], horizon.max(1) - 1, levels, steps, next);
                        (v, p)
                    })
                    .collect();
                // The least (first of equals; NaN never wins), as `dynamic` picks.
                let best = argmin(&options.iter().map(|o| o.0).collect::<Vec<_>>());
                post = options.swap_remove(best).1;
                best
            })
            .collect()
    }

    /// The expected least sum of tr(W Sigma) over the `left` steps after
    /// step t (at level `level`, posterior `post`), the budgets drawn by
    /// `next` (a level whose every split gives NaN counts as infinite).
    #[allow(clippy::too_many_arguments)]
    fn expected(
        &self,
        post: &DMatrix<f64>,
        t: usize,
        level: usize,
        left: usize,
        levels: &[Vec<DMatrix<f64>>],
        steps: usize,
        next: &dyn Fn(usize, usize) -> Vec<(usize, f64)>,
    ) -> f64 {
        if left == 0 || t + 1 >= steps {
            return 0.0;
        }
        let inv = self.prior_inverse(post);
        next(t, level)
            .into_iter()
            .filter(|&(_, q)| q > 0.0)
            .map(|(l, q)| {
                let best = levels[l]
                    .iter()
                    .map(|j| {
                        let p = Self::posterior_of(&inv, j);
                        self.cost(&p) + self.expected(&p, t + 1, l, left - 1, levels, steps, next)
                    })
                    .fold(f64::INFINITY, f64::min);
                q * best
            })
            .sum()
    }

    /// (A Sigma A' + Q)^-1.
    fn prior_inverse(&self, post: &DMatrix<f64>) -> DMatrix<f64> {
        self.prior(post)
            .try_inverse()
            .expect("A Sigma A' + Q with Q > 0 is invertible")
    }

    /// (inv + J)^-1, symmetrised: the posterior after a prior of inverse `inv`.
    fn posterior_of(inv: &DMatrix<f64>, j: &DMatrix<f64>) -> DMatrix<f64> {
        let post = (inv + j).try_inverse().expect("Sigma^-^-1 + J is positive definite");
        (&post + post.transpose()) * 0.5
    }

    /// The mean over steps of tr(W Sigma_{t|t}) when step t's split has
    /// information `info[t]`: what the twin expects a policy's estimation
    /// part of L3 to be, and its final posterior.
    pub fn follow(&self, info: &[&DMatrix<f64>]) -> (f64, DMatrix<f64>) {
        let mut post = self.initial();
        let mut total = 0.0;
        for j in info {
            post = Self::posterior(&self.prior(&post), j);
            total += self.cost(&post);
        }
        (total / info.len().max(1) as f64, post)
    }
}

/// The index of the least value (the first of equals; NaN never wins).
fn argmin(values: &[f64]) -> usize {
    let mut best = 0;
    for (i, v) in values.iter().enumerate() {
        if v < &values[best] || values[best].is_nan() {
            best = i;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::kalman::{GainSchedule, MeasurementModel};
    use crate::model::sensor::Sensor;

    #[test]
    fn the_stationary_cost_is_the_limit_of_the_recursion_held() {
        let plant = Plant::double_integrator(0.1, 1.0);
        let lqr = Lqr::new(&plant, 1.0, 0.01).unwrap();
        let twin = Twin::new(&plant, &lqr, 1e-4);
        let s = Sensor::draw(3, 0, 6, crate::model::NX, 0.02, 2.0);
        for rows in [2, 3, 6] {
            let model = MeasurementModel::diagonal(s.c_rows(rows), &vec![2.0; rows]);
            let (h, r) = model.processed();
            let j = information(&h, &r).unwrap();
            let (_, held) = twin.follow(&vec![&j; 20_000]);
            let (limit, stationary) = (twin.cost(&held), twin.stationary_cost(&j));
            assert!(
                (stationary - limit).abs() <= 1e-9 * limit,
                "{rows} rows: stationary {stationary}, recursion {limit}"
            );
        }
    }

    #[test]
    fn the_twin_carries_the_kalman_filters_covariance() {
        let plant = Plant::double_integrator(0.1, 1.0);
        let lqr = Lqr::new(&plant, 1.0, 0.01).unwrap();
        let twin = Twin::new(&plant, &lqr, 1e-4);
        let s = Sensor::draw(3, 0, 6, crate::model::NX, 0.02, 2.0);
        let models: Vec<MeasurementModel> = [2, 6]
            .iter()
            .map(|&o| {
                let mut c = s.c_rows(6);
                c.rows_mut(o, 6 - o).fill(0.0);
                MeasurementModel::diagonal(c, &[2.0; 6])
            })
            .collect();
        let phase: Vec<usize> = (0..40).map(|t| usize::from(t % 3 == 0)).collect();
        let gains = GainSchedule::switching(&plant, &models, &phase, 1e-4).unwrap();
        let info: Vec<DMatrix<f64>> = models
            .iter()
            .map(|m| {
                let (h, r) = m.processed();
                information(&h, &r).unwrap()
            })
            .collect();
        let (_, post) = twin.follow(&phase.iter().map(|&p| &info[p]).collect::<Vec<_>>());
        let diff = (&post - &gains.final_posterior).norm() / post.norm();
        assert!(diff < 1e-9, "information form vs Joseph form: {diff:e}");
        // More information never costs more, stationary or step by step.
        assert!(twin.stationary_cost(&info[1]) < twin.stationary_cost(&info[0]));
        assert_eq!(twin.static_choice(&info, 40), 1);
        // No split detectable (one sees the x position only, one nothing):
        // the one that is least bad over the horizon, not the first.
        let zero = DMatrix::zeros(4, 4);
        let mut x_only = zero.clone();
        x_only[(0, 0)] = 1.0;
        let blind = [zero.clone(), x_only.clone()];
        assert!(blind.iter().all(|j| twin.stationary_cost(j).is_infinite()));
        assert_eq!(twin.static_choice(&blind, 40), 1);
        assert!(twin.dynamic(10, |_| &info[..]).iter().all(|&i| i == 1));
        // Lookahead: one step is the dynamic policy; over the whole of a
        // known path it is the least total the twin can reach, never above
        // the greedy policy's.
        let mut y_only = zero.clone();
        y_only[(2, 2)] = 1.0;
        let levels = vec![vec![x_only, y_only, info[0].clone(), zero.clone()], info.clone()];
        let path: Vec<usize> = [0, 0, 0, 1, 0, 0, 0, 0].to_vec();
        let known = |t: usize, _: usize| vec![(path[t + 1], 1.0)];
        let greedy = twin.dynamic(path.len(), |t| &levels[path[t]][..]);
        assert_eq!(twin.lookahead(&levels, &path, 1, &known), greedy);
        let total = |choice: &[usize]| {
            let info: Vec<&DMatrix<f64>> = choice.iter().zip(&path).map(|(&k, &l)| &levels[l][k]).collect();
            twin.follow(&info).0
        };
        let planned = twin.lookahead(&levels, &path, path.len(), &known);
        assert!(total(&planned) <= total(&greedy) + 1e-12);
        // ... and the least over every choice sequence (4^7 x 2 of them).
        let sizes: Vec<usize> = path.iter().map(|&l| levels[l].len()).collect();
        let mut least = f64::INFINITY;
        for code in 0..sizes.iter().product::<usize>() {
            let mut c = code;
            let choice: Vec<usize> = sizes
                .iter()
                .map(|&n| {
                    let k = c % n;
                    c /= n;
                    k
                })
                .collect();
            least = least.min(total(&choice));
        }
        assert!(
            (total(&planned) - least).abs() <= 1e-9 * least,
            "{} vs {least}",
            total(&planned)
        );
        // Nothing sent: the double integrator's covariance grows without bound.
        assert_eq!(twin.stationary_cost(&zero), f64::INFINITY);
    }
}
