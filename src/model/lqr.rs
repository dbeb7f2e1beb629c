//! The controller: LQR gain from the discrete algebraic Riccati equation
//! for the cost of eq. (4), J = sum_t x~_t' Q_goal x~_t + u_t' R_goal u_t.

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::base::error::{Error, Result};
use crate::model::Plant;

/// Solves the DARE P = A'PA - A'PB (R + B'PB)^{-1} B'PA + Q by the
/// structure-preserving doubling algorithm (quadratic convergence), and
/// checks the relative residual.
///
/// The filter Riccati equation is the same equation for (A', C', Q, R).
pub fn dare(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, r: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let r_inv = r
        .clone()
        .cholesky()
        .ok_or_else(|| Error::Numerical("DARE: R is not positive definite".into()))?
        .inverse();
    let p = doubling(a, b * r_inv * b.transpose(), q)?;
    let res = dare_residual(a, b, q, r, &p);
    if !res.is_finite() || res > 1e-9 {
        return Err(not_converged(res));
    }
    Ok(p)
}

/// The DARE of [`dare`] in information form, G = B R^{-1} B' given:
/// P = A'P(I + G P)^{-1}A + Q. For the filter, (A', G = J, Q) with J =
/// H' R^{-1} H the information a measurement adds per step (which may be
/// singular: a split that leaves states unobserved); its solution is the
/// stationary prior covariance, and an error means no stationary
/// covariance exists ((A, H) not detectable).
pub fn dare_information(a: &DMatrix<f64>, g: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let p = doubling(a, g.clone(), q)?;
    let n = a.nrows();
    // A'P(I + GP)^{-1}A + Q - P, relative to max(1, ||P||).
    let res = match (DMatrix::<f64>::identity(n, n) + g * &p).lu().try_inverse() {
        Some(inv) => (a.transpose() * &p * inv * a + q - &p).norm() / p.norm().max(1.0),
        None => f64::INFINITY,
    };
    if !res.is_finite() || res > 1e-9 {
        return Err(not_converged(res));
    }
    Ok(p)
}

/// The error of a DARE whose solution fails its residual check.
fn not_converged(res: f64) -> Error {
    Error::Numerical(format!(
        "DARE did not converge (relative residual {res:e}); is (A, B) stabilisable?"
    ))
}

/// The doubling iteration of [`dare`] on (A, G, Q): at most 100 doublings
/// (2^100 steps of the Riccati recursion), until H_k settles.
fn doubling(a: &DMatrix<f64>, g: DMatrix<f64>, q: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let n = a.nrows();
    let mut ak = a.clone();
    let mut gk = g;
    let mut hk = q.clone();
    let eye = DMatrix::<f64>::identity(n, n);
    for _ in 0..100 {
        let w = (&eye + &gk * &hk)
            .lu()
            .try_inverse()
            .ok_or_else(|| Error::Numerical("DARE: doubling step is singular".into()))?;
        let a_next = &ak * &w * &ak;
        let g_next = &gk + &ak * &w * &gk * ak.transpose();
        let h_next = &hk + ak.transpose() * &hk * &w * &ak;
        let change = (&h_next - &hk).norm();
        ak = a_next;
        gk = (&g_next + g_next.transpose()) * 0.5;
        hk = (&h_next + h_next.transpose()) * 0.5;
        if change <= 1e-14 * hk.norm().max(1.0) {
            break;
        }
    }
    Ok(hk)
}

/// Relative residual ||A'PA - A'PB(R + B'PB)^{-1}B'PA + Q - P|| / max(1, ||P||).
pub fn dare_residual(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, r: &DMatrix<f64>, p: &DMatrix<f64>) -> f64 {
    let bpb = r + b.transpose() * p * b;
    let Some(inv) = bpb.try_inverse() else {
        return f64::INFINITY;
    };
    let apb = a.transpose() * p * b;
    let rhs = a.transpose() * p * a - &apb * inv * apb.transpose() + q;
    (rhs - p).norm() / p.norm().max(1.0)
}

/// The LQR controller u_t = -K (x^_{t|t} - x_desired) (Sec. IV-A.3).
#[derive(Clone, Debug)]
pub struct Lqr {
    /// Feedback gain K = (R_goal + B'PB)^{-1} B'PA (`N_u x N_x`).
    pub k: DMatrix<f64>,
    /// Riccati solution P (`N_x x N_x`).
    pub p: DMatrix<f64>,
    /// State weight Q_goal = q_goal I.
    pub q_goal: f64,
    /// Control weight R_goal = r_goal I.
    pub r_goal: f64,
}

impl Lqr {
    /// Solves the control DARE for (A, B, q_goal I, r_goal I).
    pub fn new(plant: &Plant, q_goal: f64, r_goal: f64) -> Result<Self> {
        let a = plant.a.clone();
        let b = plant.b.clone();
        let q = DMatrix::<f64>::identity(plant.nx(), plant.nx()) * q_goal;
        let r = DMatrix::<f64>::identity(plant.nu(), plant.nu()) * r_goal;
        let p = dare(&a, &b, &q, &r)?;
        let bpb = &r + b.transpose() * &p * &b;
        let k = bpb
            .try_inverse()
            .ok_or_else(|| Error::Numerical("LQR: R_goal + B'PB is singular".into()))?
            * b.transpose()
            * &p
            * &a;
        Ok(Lqr { k, p, q_goal, r_goal })
    }

    /// Weight of the posterior estimation error in the stationary cost:
    /// K'(B'PB + R_goal)K, so that J_ss = tr(P Q) + tr(W Sigma_{t|t}).
    pub fn error_weight(&self, plant: &Plant) -> DMatrix<f64> {
        let bpb = plant.b.transpose() * &self.p * &plant.b + DMatrix::identity(plant.nu(), plant.nu()) * self.r_goal;
        self.k.transpose() * bpb * &self.k
    }

    /// Stationary expected cost per step of the LQG loop with posterior error
    /// covariance `sigma`: tr(P Q) + tr(K'(B'PB + R_goal)K Sigma).
    pub fn stationary_cost(&self, plant: &Plant, sigma: &DMatrix<f64>) -> f64 {
        (&self.p * plant.q_matrix()).trace() + (self.error_weight(plant) * sigma).trace()
    }
}

/// What the task-aware encoder minimises (`[task] objective`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Objective {
    /// L2: tr(Sigma_{t|t}).
    State,
    /// L3: tr(K'(B'PB + R_goal)K Sigma_{t|t}).
    #[default]
    Control,
}

impl Objective {
    /// The weight W of the posterior error.
    pub fn weight(self, plant: &Plant, lqr: &Lqr) -> DMatrix<f64> {
        match self {
            Objective::State => plant.eye(),
            Objective::Control => lqr.error_weight(plant),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assert_close(got: &[f64], want: &[f64], tol: f64) {
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < tol, "got {got:?}\nwant {want:?}");
        }
    }

    #[test]
    fn paper_weights_match_independent_solver() {
        let plant = Plant::double_integrator(0.1, 1.0);
        let lqr = Lqr::new(&plant, 0.1, 1.0).unwrap();
        #[rustfmt::skip]
        let p = [2.756999, 0.0, 3.162673, 0.0,  0.0, 2.756999, 0.0, 3.162673,
                 3.162673, 0.0, 8.611354, 0.0,  0.0, 3.162673, 0.0, 8.611354];
        assert_close(lqr.p.as_slice(), &p, 1e-5);
        let k = nalgebra::Matrix2x4::new(0.302982, 0.0, 0.835322, 0.0, 0.0, 0.302982, 0.0, 0.835322);
        assert_close(lqr.k.as_slice(), k.as_slice(), 1e-5);
        let res = dare_residual(
            &plant.a,
            &plant.b,
            &(DMatrix::identity(4, 4) * 0.1),
            &DMatrix::identity(2, 2),
            &lqr.p,
        );
        assert!(res < 1e-9, "residual {res:e}");
    }

    #[test]
    fn figure_weights_match_independent_solver() {
        let plant = Plant::double_integrator(0.1, 1.0);
        let lqr = Lqr::new(&plant, 1.0, 0.01).unwrap();
        let k = nalgebra::Matrix2x4::new(5.893855, 0.0, 6.820941, 0.0, 0.0, 5.893855, 0.0, 6.820941);
        assert_close(lqr.k.as_slice(), k.as_slice(), 1e-5);
    }

    #[test]
    fn unstabilisable_pair_is_an_error() {
        // x_{t+1} = 2 x_t with no control authority.
        let a = DMatrix::from_element(1, 1, 2.0);
        let b = DMatrix::from_element(1, 1, 0.0);
        let q = DMatrix::from_element(1, 1, 1.0);
        let r = DMatrix::from_element(1, 1, 1.0);
        assert!(dare(&a, &b, &q, &r).is_err());
    }
}
