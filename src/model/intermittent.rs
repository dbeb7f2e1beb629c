//! The Kalman filter with intermittent observations (Sinopoli, Schenato,
//! Franceschetti, Poolla, Jordan and Sastry, IEEE TAC 2004): bounds on its
//! expected error covariance when each link's packet arrives with
//! probability lambda_s, independently, and the critical arrival
//! probability below which that expectation grows without bound.
//!
//! With the processed model (H, R) split into one block of rows per link,
//! and g_S(P) = P - P H_S'(H_S P H_S' + R_S)^{-1} H_S P the update by the
//! links of S that arrived:
//! - upper bound: the expected prior is at most the fixed point of the
//!   modified algebraic Riccati equation, V = A E_S[g_S(V)] A' + Q, the
//!   expectation over the sets S of links that arrive (for one link:
//!   V = AVA' + Q - lambda AVH'(HVH' + R)^{-1}HVA'); it exists when lambda
//!   is above the upper bound of lambda_c;
//! - lower bound: a step in which no packet arrives (probability p_0 =
//!   prod_s (1 - lambda_s)) only adds Q, and one in which some arrive
//!   leaves at least 0, so the expected prior is at least S, S = p_0 A S A'
//!   + Q (finite when p_0 rho(A)^2 < 1);
//! - the posterior: E[Sigma_{t|t}] lies between p_0 S and E_S[g_S(V)].
//!
//! The critical arrival probability of a common lambda lies between
//! 1 - 1/rho(A)^2 and the least lambda at which the MARE converges, the two
//! equal when C is invertible on the observable subspace (Plarre and
//! Bullo, IEEE TAC 2009).

use std::ops::Range;

use nalgebra::DMatrix;

/// One link's rows of the processed model and its arrival probability.
#[derive(Clone, Debug)]
pub struct Block {
    /// The rows of H (and of R) this link's packet carries.
    pub rows: Range<usize>,
    /// The probability that its packet arrives.
    pub arrival: f64,
}

/// The stationary bounds on the filter's expected error covariances.
#[derive(Clone, Debug, PartialEq)]
pub struct Bounds {
    /// tr(E[Sigma_{t|t}]) is at least this (p_0 tr S).
    pub posterior_lower: f64,
    /// ... and at most this (tr E_S[g_S(V)]); infinite without a MARE fixed point.
    pub posterior_upper: f64,
}

/// 1 - 1/rho(A)^2 (0 when rho(A) <= 1): the least arrival probability at
/// which any filter's expected covariance can stay bounded.
pub fn critical_lower(a: &DMatrix<f64>) -> f64 {
    let rho = spectral_radius(a);
    if rho <= 1.0 {
        0.0
    } else {
        1.0 - 1.0 / (rho * rho)
    }
}

/// The spectral radius of `a`.
pub fn spectral_radius(a: &DMatrix<f64>) -> f64 {
    a.complex_eigenvalues().iter().map(|z| z.norm()).fold(0.0, f64::max)
}

/// E_S[g_S(P)]: the expected posterior after prior `p`, over the sets of
/// links that arrive (each independently).
fn expected_update(p: &DMatrix<f64>, h: &DMatrix<f64>, r: &DMatrix<f64>, blocks: &[Block]) -> Option<DMatrix<f64>> {
    let mut out = DMatrix::zeros(p.nrows(), p.ncols());
    for set in 0u32..(1 << blocks.len()) {
        let mut prob = 1.0;
        let mut rows: Vec<usize> = Vec::new();
        for (i, b) in blocks.iter().enumerate() {
            if set & (1 << i) != 0 {
                prob *= b.arrival;
                rows.extend(b.rows.clone());
            } else {
                prob *= 1.0 - b.arrival;
            }
        }
        if prob == 0.0 {
            continue;
        }
        if rows.is_empty() {
            out += p * prob;
            continue;
        }
        let hs = h.select_rows(&rows);
        let rs = r.select_rows(&rows).select_columns(&rows);
        let s = &hs * p * hs.transpose() + rs;
        let inv = s.cholesky()?.inverse();
        let k = p * hs.transpose() * inv;
        out += (p - &k * &hs * p) * prob;
    }
    Some(out)
}

/// The fixed point V of the modified algebraic Riccati equation
/// V = A E_S[g_S(V)] A' + Q, iterated from Q; `None` when the iteration
/// does not settle (the expected covariance has no bound of this kind).
pub fn mare(
    a: &DMatrix<f64>,
    q: &DMatrix<f64>,
    h: &DMatrix<f64>,
    r: &DMatrix<f64>,
    blocks: &[Block],
) -> Option<DMatrix<f64>> {
    let mut v = q.clone();
    for _ in 0..200_000 {
        let next = a * expected_update(&v, h, r, blocks)? * a.transpose() + q;
        let tr = next.trace();
        if !tr.is_finite() || tr > 1e12 {
            return None;
        }
        if (&next - &v).norm() <= 1e-12 * next.norm() {
            return Some(next);
        }
        v = next;
    }
    None
}

/// The least common arrival probability at which the MARE has a fixed
/// point, to within 1e-4 by bisection (1 if it has none even then): the
/// upper bound of the critical arrival probability.
pub fn critical_upper(a: &DMatrix<f64>, q: &DMatrix<f64>, h: &DMatrix<f64>, r: &DMatrix<f64>, blocks: &[Block]) -> f64 {
    let at = |lambda: f64| -> Vec<Block> {
        blocks
            .iter()
            .map(|b| Block {
                rows: b.rows.clone(),
                arrival: lambda,
            })
            .collect()
    };
    let (mut lo, mut hi) = (critical_lower(a), 1.0);
    if mare(a, q, h, r, &at(hi)).is_none() {
        return 1.0;
    }
    if mare(a, q, h, r, &at(lo.max(1e-9))).is_some() {
        return lo;
    }
    while hi - lo > 1e-4 {
        let mid = 0.5 * (lo + hi);
        if mare(a, q, h, r, &at(mid)).is_some() {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

/// The stationary bounds on tr E[Sigma_{t|t}] for links arriving with
/// `blocks`' probabilities.
pub fn bounds(a: &DMatrix<f64>, q: &DMatrix<f64>, h: &DMatrix<f64>, r: &DMatrix<f64>, blocks: &[Block]) -> Bounds {
    let p_none: f64 = blocks.iter().map(|b| 1.0 - b.arrival).product();
    // S = p_0 A S A' + Q, iterated (it converges when p_0 rho(A)^2 < 1).
    let rho = spectral_radius(a);
    let lower = if p_none * rho * rho < 1.0 {
        let mut s = q.clone();
        for _ in 0..200_000 {
            let next = a * &s * a.transpose() * p_none + q;
            let done = (&next - &s).norm() <= 1e-12 * next.norm();
            s = next;
            if done {
                break;
            }
        }
        p_none * s.trace()
    } else {
        f64::INFINITY
    };
    let upper = mare(a, q, h, r, blocks)
        .and_then(|v| expected_update(&v, h, r, blocks))
        .map_or(f64::INFINITY, |p| p.trace());
    Bounds {
        posterior_lower: lower,
        posterior_upper: upper,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one(lambda: f64, rows: usize) -> Vec<Block> {
        vec![Block {
            rows: 0..rows,
            arrival: lambda,
        }]
    }

    #[test]
    fn the_critical_probability_is_one_minus_one_over_rho_squared_when_c_is_invertible() {
        // Scalar: a = 1.2, lambda_c = 1 - 1/1.44.
        let (a, q, c, r) = (
            DMatrix::from_element(1, 1, 1.2),
            DMatrix::from_element(1, 1, 1.0),
            DMatrix::from_element(1, 1, 1.0),
            DMatrix::from_element(1, 1, 0.5),
        );
        let closed = 1.0 - 1.0 / 1.44;
        assert!((critical_lower(&a) - closed).abs() < 1e-12);
        let upper = critical_upper(&a, &q, &c, &r, &one(0.5, 1));
        assert!((upper - closed).abs() < 2e-3, "MARE threshold {upper} against {closed}");
        // Diagonal, two unstable modes: rho = 1.3 decides.
        let a = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1.1, 1.3]));
        let eye = DMatrix::<f64>::identity(2, 2);
        let closed = 1.0 - 1.0 / 1.69;
        assert!((critical_lower(&a) - closed).abs() < 1e-12);
        let upper = critical_upper(&a, &eye, &eye, &eye, &one(0.5, 2));
        assert!((upper - closed).abs() < 2e-3, "MARE threshold {upper} against {closed}");
        // A stable plant: any arrival rate keeps the covariance bounded.
        assert_eq!(critical_lower(&DMatrix::from_element(1, 1, 0.9)), 0.0);
    }

    #[test]
    fn the_bounds_bracket_the_simulated_expected_covariance() {
        // Scalar a = 1.1, arrivals 0.6: simulate the covariance recursion
        // over many arrival sequences and average its posterior.
        let (a, q, c, r) = (1.1f64, 1.0, 1.0, 0.5);
        let m = |v: f64| DMatrix::from_element(1, 1, v);
        let b = bounds(&m(a), &m(q), &m(c), &m(r), &one(0.6, 1));
        assert!(b.posterior_lower < b.posterior_upper);
        let key = crate::random::noise::Key::from_u64(11);
        let (mut sum, mut n) = (0.0, 0usize);
        for round in 0..4000u64 {
            let mut post = 0.0;
            for t in 1..=200u32 {
                let prior = a * post * a + q;
                let arrived = crate::random::noise::uniforms_at_r::<10>(key, round, t, 0).0 < 0.6;
                post = if arrived {
                    prior - prior * c * c * prior / (c * prior * c + r)
                } else {
                    prior
                };
                if t > 100 {
                    sum += post;
                    n += 1;
                }
            }
        }
        let mean = sum / n as f64;
        assert!(
            b.posterior_lower <= mean && mean <= b.posterior_upper,
            "{} <= {mean} <= {}",
            b.posterior_lower,
            b.posterior_upper
        );
        // No arrivals below the critical probability: no upper bound.
        let below = bounds(&m(1.2), &m(q), &m(c), &m(r), &one(0.2, 1));
        assert!(below.posterior_upper.is_infinite());
    }
}
