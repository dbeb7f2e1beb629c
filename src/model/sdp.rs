//! The minimum-rate semidefinite program of Tanaka, Esfahani and Mitter,
//! "LQG control with minimum directed information: semidefinite programming
//! approach", IEEE TAC 63(1), 2018 (their eq. (9), stationary case).
//!
//! For a fully observed source x_{t+1} = A x_t + B u_t + w_t, w_t ~ N(0, W),
//! W > 0, the least directed information per step from the source to the
//! controller, over every causal scheme whose controller's estimate has a
//! stationary posterior covariance P with tr(Theta P) <= budget, is
//!
//! ```text
//! min  1/2 log det W - 1/2 log det Pi
//! s.t. tr(Theta P) <= budget,   P <= A P A' + W,
//!      [P - Pi, P A'; A P, A P A' + W] >= 0,   Pi > 0,
//! ```
//!
//! (the last LMI is the Schur complement of Pi <= (P^{-1} + A' W^{-1} A)^{-1},
//! so the objective is 1/2 log det(A P A' + W) - 1/2 log det P at the optimum).
//! `log det Pi` is written in conic form with a lower-triangular Z:
//! [Pi, Z; Z', Diag(Z)] >= 0 and t_i <= log Z_ii (exponential cones), and
//! the whole program is solved by Clarabel (an interior-point conic solver
//! with semidefinite cones), not by hand-written code.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
    SupportedConeT::{ExponentialConeT, NonnegativeConeT, PSDTriangleConeT},
};
use nalgebra::DMatrix;

use crate::base::error::{Error, Result};

/// The source of the rate problem: its dynamics, its noise, and the weight
/// of the controller's estimation error in the cost.
#[derive(Clone, Debug)]
pub struct RateProblem {
    /// Source dynamics A (`n x n`).
    pub a: DMatrix<f64>,
    /// Source noise covariance W (`n x n`, positive definite).
    pub w: DMatrix<f64>,
    /// Error weight Theta (`n x n`, positive semidefinite): the cost is
    /// affine in the error covariance P with slope tr(Theta P).
    pub theta: DMatrix<f64>,
}

/// The optimum of [`RateProblem::min_bits`].
#[derive(Clone, Debug)]
pub struct RateSolution {
    /// Least directed information per step, in bits.
    pub bits: f64,
    /// The optimal posterior covariance P of the controller's estimate.
    pub posterior: DMatrix<f64>,
}

/// Position of entry (i, j), i <= j, in a symmetric matrix's upper triangle
/// stored column by column (Clarabel's order for its semidefinite cone).
fn triu(i: usize, j: usize) -> usize {
    j * (j + 1) / 2 + i
}

/// The upper triangle of `m` column by column, off-diagonals scaled by
/// sqrt 2 (so the inner product of vectors is the trace inner product).
fn svec(m: &DMatrix<f64>) -> Vec<f64> {
    let d = m.nrows();
    let mut v = Vec::with_capacity(d * (d + 1) / 2);
    for j in 0..d {
        for i in 0..=j {
            v.push(if i == j {
                m[(i, j)]
            } else {
                std::f64::consts::SQRT_2 * m[(i, j)]
            });
        }
    }
    v
}

/// The variables of the program as matrices: P, Pi (symmetric) and Z
/// (lower triangular), each from n(n+1)/2 entries of `x`.
struct Vars {
    p: DMatrix<f64>,
    pi: DMatrix<f64>,
    z: DMatrix<f64>,
}

impl Vars {
    fn of(x: &[f64], n: usize) -> Vars {
        let nt = n * (n + 1) / 2;
        let sym = |v: &[f64]| DMatrix::from_fn(n, n, |i, j| v[triu(i.min(j), i.max(j))]);
        let z = DMatrix::from_fn(n, n, |i, j| if i >= j { x[2 * nt + triu(j, i)] } else { 0.0 });
        Vars {
            p: sym(&x[..nt]),
            pi: sym(&x[nt..2 * nt]),
            z,
        }
    }
}

impl RateProblem {
    /// The problem for (A, W, Theta); W must be positive definite and all
    /// three square of one size.
    pub fn new(a: DMatrix<f64>, w: DMatrix<f64>, theta: DMatrix<f64>) -> Result<Self> {
        let n = a.nrows();
        if a.ncols() != n || w.shape() != (n, n) || theta.shape() != (n, n) {
            return Err(Error::Numerical(format!(
                "rate bound: A {:?}, W {:?}, Theta {:?} must be square of one size",
                a.shape(),
                w.shape(),
                theta.shape()
            )));
        }
        if w.clone().cholesky().is_none() {
            return Err(Error::Numerical(
                "rate bound: the source noise covariance W is not positive definite".into(),
            ));
        }
        Ok(RateProblem { a, w, theta })
    }

    /// State dimension n.
    pub fn dim(&self) -> usize {
        self.a.nrows()
    }

    /// The least bits per step at which tr(Theta P) <= `budget` (> 0).
    pub fn min_bits(&self, budget: f64) -> Result<RateSolution> {
        super::lapack::link();
        if !(budget > 0.0 && budget.is_finite()) {
            return Err(Error::Numerical(format!(
                "rate bound: the error budget {budget} must be positive and finite"
            )));
        }
        let n = self.dim();
        let nt = n * (n + 1) / 2;
        let nvar = 3 * nt + n;
        let t = |i: usize| 3 * nt + i;
        let (a, w) = (&self.a, &self.w);

        // Each cone block is an affine function of the variables; its
        // columns are read off by evaluating it at 0 and at unit vectors.
        type Block<'a> = Box<dyn Fn(&Vars) -> DMatrix<f64> + 'a>;
        let budget_row: Block<'_> = Box::new(|v| DMatrix::from_element(1, 1, budget - (&self.theta * &v.p).trace()));
        let prior_bound: Block<'_> = Box::new(|v| a * &v.p * a.transpose() + w - &v.p);
        let schur: Block<'_> = Box::new(|v| {
            let mut m = DMatrix::zeros(2 * n, 2 * n);
            m.view_mut((0, 0), (n, n)).copy_from(&(&v.p - &v.pi));
            let ap = a * &v.p;
            m.view_mut((n, 0), (n, n)).copy_from(&ap);
            m.view_mut((0, n), (n, n)).copy_from(&ap.transpose());
            m.view_mut((n, n), (n, n)).copy_from(&(&ap * a.transpose() + w));
            m
        });
        let log_det: Block<'_> = Box::new(|v| {
            let mut m = DMatrix::zeros(2 * n, 2 * n);
            m.view_mut((0, 0), (n, n)).copy_from(&v.pi);
            m.view_mut((0, n), (n, n)).copy_from(&v.z);
            m.view_mut((n, 0), (n, n)).copy_from(&v.z.transpose());
            for i in 0..n {
                m[(n + i, n + i)] = v.z[(i, i)];
            }
            m
        });
        let blocks: [(Block<'_>, bool); 4] = [(budget_row, false), (prior_bound, true), (schur, true), (log_det, true)];

        // s = b - A x in the cones: b = block(0), column k of A = block(0) - block(e_k).
        let flat = |block: &Block<'_>, psd: bool, x: &[f64]| {
            let m = block(&Vars::of(x, n));
            if psd {
                svec(&m)
            } else {
                m.as_slice().to_vec()
            }
        };
        let mut b: Vec<f64> = Vec::new();
        let mut triplets: Vec<(usize, usize, f64)> = Vec::new();
        let mut cones: Vec<SupportedConeT<f64>> = Vec::new();
        let zero = vec![0.0; nvar];
        for (block, psd) in &blocks {
            let base = flat(block, *psd, &zero);
            let row0 = b.len();
            for k in 0..3 * nt {
                let mut e = zero.clone();
                e[k] = 1.0;
                for (r, (v, v0)) in flat(block, *psd, &e).iter().zip(&base).enumerate() {
                    let coef = v0 - v;
                    if coef != 0.0 {
                        triplets.push((row0 + r, k, coef));
                    }
                }
            }
            cones.push(if *psd {
                PSDTriangleConeT(block(&Vars::of(&zero, n)).nrows())
            } else {
                NonnegativeConeT(base.len())
            });
            b.extend(base);
        }
        // (t_i, 1, Z_ii) in the exponential cone: exp(t_i) <= Z_ii.
        for i in 0..n {
            let row0 = b.len();
            triplets.push((row0, t(i), -1.0));
            triplets.push((row0 + 2, 2 * nt + triu(i, i), -1.0));
            b.extend([0.0, 1.0, 0.0]);
            cones.push(ExponentialConeT());
        }
        let a_mat = csc(b.len(), nvar, &triplets);
        let mut q = vec![0.0; nvar];
        for i in 0..n {
            q[t(i)] = -1.0;
        }
        let settings = DefaultSettings {
            verbose: false,
            ..DefaultSettings::default()
        };
        let mut solver = DefaultSolver::new(&CscMatrix::zeros((nvar, nvar)), &q, &a_mat, &b, &cones, settings)
            .map_err(|e| Error::Numerical(format!("rate bound: the solver refused the program ({e:?})")))?;
        solver.solve();
        let sol = &solver.solution;
        if !matches!(sol.status, SolverStatus::Solved | SolverStatus::AlmostSolved) {
            return Err(Error::Numerical(format!(
                "rate bound: the conic solver ended with status {:?} at budget {budget}",
                sol.status
            )));
        }
        let log_det_w = w
            .clone()
            .cholesky()
            .expect("checked in new")
            .l()
            .diagonal()
            .map(f64::ln)
            .sum()
            * 2.0;
        let log_det_pi: f64 = (0..n).map(|i| sol.x[t(i)]).sum();
        let nats = 0.5 * (log_det_w - log_det_pi);
        Ok(RateSolution {
            bits: (nats / std::f64::consts::LN_2).max(0.0),
            posterior: Vars::of(&sol.x, n).p,
        })
    }

    /// 1/2 log2 det(A P A' + W) / det P: the bits per step of posterior
    /// covariance `p` (the program's objective at its optimal Pi).
    pub fn bits_of(&self, p: &DMatrix<f64>) -> f64 {
        let prior = &self.a * p * self.a.transpose() + &self.w;
        0.5 * (log_det(&prior) - log_det(p)) / std::f64::consts::LN_2
    }
}

/// log det of a symmetric positive definite matrix (-inf if it is not).
fn log_det(m: &DMatrix<f64>) -> f64 {
    match m.clone().cholesky() {
        Some(c) => 2.0 * c.l().diagonal().map(f64::ln).sum(),
        None => f64::NEG_INFINITY,
    }
}

/// A compressed-sparse-column matrix from (row, column, value) triplets.
fn csc(rows: usize, cols: usize, triplets: &[(usize, usize, f64)]) -> CscMatrix<f64> {
    let mut sorted = triplets.to_vec();
    sorted.sort_by_key(|&(r, c, _)| (c, r));
    let mut colptr = vec![0usize; cols + 1];
    for &(_, c, _) in &sorted {
        colptr[c + 1] += 1;
    }
    for c in 0..cols {
        colptr[c + 1] += colptr[c];
    }
    let rowval = sorted.iter().map(|t| t.0).collect();
    let nzval = sorted.iter().map(|t| t.2).collect();
    CscMatrix::new(rows, cols, colptr, rowval, nzval)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scalar(a: f64, w: f64, theta: f64) -> RateProblem {
        let m = |v| DMatrix::from_element(1, 1, v);
        RateProblem::new(m(a), m(w), m(theta)).unwrap()
    }

    #[test]
    fn scalar_rate_is_the_closed_form() {
        // rate = 1/2 log2(a^2 + W / P) at the posterior variance P = budget / Theta.
        let (a, w, theta) = (1.2, 1.0, 2.0);
        let problem = scalar(a, w, theta);
        for budget in [0.01, 0.1, 0.5, 2.0, 10.0] {
            let p = budget / theta;
            let want = 0.5 * (a * a + w / p).log2();
            let got = problem.min_bits(budget).unwrap();
            assert!(
                (got.bits - want).abs() < 1e-6 * want.max(1.0),
                "budget {budget}: {} vs {want}",
                got.bits
            );
            assert!(
                (got.posterior[(0, 0)] - p).abs() < 1e-6 * p,
                "P {} vs {p}",
                got.posterior[(0, 0)]
            );
        }
    }

    #[test]
    fn a_stable_scalar_source_needs_no_bits_beyond_its_stationary_variance() {
        // |a| < 1: with no information P = W / (1 - a^2); any larger budget costs 0 bits.
        let problem = scalar(0.5, 1.0, 1.0);
        let free = 1.0 / (1.0 - 0.25);
        assert!(problem.min_bits(2.0 * free).unwrap().bits < 1e-6);
        assert!(problem.min_bits(0.5 * free).unwrap().bits > 0.1);
    }

    #[test]
    fn rate_never_falls_below_the_data_rate_theorem() {
        // Unstable eigenvalues 2 and 1.5 (coupled, so not diagonal): at least
        // log2 2 + log2 1.5 bits per step, approached as the budget grows.
        #[rustfmt::skip]
        let a = DMatrix::from_row_slice(3, 3, &[
            2.0, 0.3, 0.0,
            0.0, 1.5, 0.2,
            0.0, 0.0, 0.5,
        ]);
        let floor = 2f64.log2() + 1.5f64.log2();
        let problem = RateProblem::new(a, DMatrix::identity(3, 3), DMatrix::identity(3, 3)).unwrap();
        let mut last = f64::INFINITY;
        for budget in [0.5, 1.0, 3.0, 10.0, 100.0, 1e4] {
            let s = problem.min_bits(budget).unwrap();
            assert!(s.bits >= floor - 1e-6, "budget {budget}: {} < {floor}", s.bits);
            assert!(s.bits < last, "budget {budget}: {} not below {last}", s.bits);
            // The program's objective is the rate of its own optimal P.
            // (Clarabel's default tolerances: agreement to 1e-3 bits.)
            let direct = problem.bits_of(&s.posterior);
            assert!((direct - s.bits).abs() < 1e-3, "{direct} vs {}", s.bits);
            last = s.bits;
        }
        assert!(last - floor < 0.01, "{last} vs the floor {floor}");
    }

    #[test]
    fn bad_problems_are_errors() {
        let m = |v| DMatrix::from_element(1, 1, v);
        assert!(RateProblem::new(m(1.0), m(0.0), m(1.0)).is_err());
        assert!(RateProblem::new(DMatrix::identity(2, 2), m(1.0), m(1.0)).is_err());
        assert!(scalar(1.0, 1.0, 1.0).min_bits(0.0).is_err());
    }
}
