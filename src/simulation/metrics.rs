//! The three error levels of Sec. III-B, accumulated per round and averaged.
//!
//! - L1 `recon_mse` (per sensor): mean over steps, rounds and observation
//!   components of (y^ - y)^2.
//! - L2 `state_mse`: mean over steps, rounds and the N_x state components of
//!   (x^_{t|t} - x_t)^2.
//! - L3 `lqr_cost`: (1/T) sum_t (x~_t' Q_goal x~_t + u_t' R_goal u_t), averaged
//!   over rounds (eq. (4), per step rather than summed to infinity).
//!
//! Beside the means, each point gets the median and the 90th percentile of
//! L2 and L3 over its bounded rounds ([`Quantiles`]: heavy tails show as a
//! mean far above the median), and its per-round values ([`PerRound`]),
//! from which a paired difference to another point on the same rounds
//! (common random numbers) is taken ([`paired`]).
//!
//! Divergence rule: a round whose state or estimate leaves the divergence
//! bound (or turns non-finite) is counted in `diverged_rounds` and left out
//! of every mean; the means are over the rounds that stayed bounded. When
//! every round diverged, the means are empty.

/// Sums over the steps of one round.
#[derive(Clone, Debug)]
pub struct RoundSums {
    /// Per sensor, sum over steps and components of (y^ - y)^2.
    pub recon: Vec<f64>,
    /// Sum over steps and components of (x^ - x)^2.
    pub state: f64,
    /// Sum over steps of the stage cost.
    pub cost: f64,
    /// The round left the divergence bound.
    pub diverged: bool,
    /// The EKF lost track of the round ([`crate::model::ekf`]); it stays in the means.
    pub lost: bool,
}

impl RoundSums {
    /// Zero sums for `sensors` sensors.
    pub fn new(sensors: usize) -> Self {
        RoundSums {
            recon: vec![0.0; sensors],
            state: 0.0,
            cost: 0.0,
            diverged: false,
            lost: false,
        }
    }
}

/// A mean over rounds with its standard error.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Estimate {
    /// Mean over the bounded rounds.
    pub mean: f64,
    /// Standard error of that mean (sample standard deviation / sqrt(rounds)).
    pub std_err: f64,
}

/// The median and the 90th percentile of a per-round level over the
/// bounded rounds (linear interpolation between order statistics, numpy's
/// default).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Quantiles {
    /// The median.
    pub median: f64,
    /// The 90th percentile.
    pub p90: f64,
}

impl Quantiles {
    /// The quantiles of `values` (`None` when empty).
    pub fn of(values: impl Iterator<Item = f64>) -> Option<Quantiles> {
        let mut v: Vec<f64> = values.collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let at = |q: f64| {
            let pos = q * (v.len() - 1) as f64;
            let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
            v[lo] + (v[hi] - v[lo]) * (pos - lo as f64)
        };
        Some(Quantiles {
            median: at(0.5),
            p90: at(0.9),
        })
    }
}

/// L2 and L3 of every round (`None`: the round diverged, or L3 offline).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PerRound {
    /// Per round, its state MSE.
    pub state_mse: Vec<Option<f64>>,
    /// Per round, its mean stage cost.
    pub lqr_cost: Vec<Option<f64>>,
}

impl PerRound {
    /// The per-round levels of a run with `steps` steps of a plant with `nx`
    /// states (`with_cost`: online).
    pub fn of(rounds: &[RoundSums], steps: usize, nx: usize, with_cost: bool) -> Self {
        let t = steps as f64;
        let keep = |r: &RoundSums, v: f64| (!r.diverged).then_some(v);
        PerRound {
            state_mse: rounds.iter().map(|r| keep(r, r.state / (t * nx as f64))).collect(),
            lqr_cost: rounds
                .iter()
                .map(|r| if with_cost { keep(r, r.cost / t) } else { None })
                .collect(),
        }
    }
}

/// The paired difference a - b over the rounds where both are defined: its
/// mean and standard error (`None` when no round has both, or the two runs
/// have different round counts).
pub fn paired(a: &[Option<f64>], b: &[Option<f64>]) -> Option<Estimate> {
    if a.len() != b.len() {
        return None;
    }
    estimate(
        a.iter()
            .zip(b)
            .filter_map(|(x, y)| Some((*x)? - (*y)?))
            .collect::<Vec<_>>()
            .into_iter(),
    )
}

/// The mean of per-round `values` (`None`: left out) whose rounds fall in
/// `blocks` of rounds that share something random (a budget path each):
/// with one block, the mean over rounds and its standard error; with
/// several, the mean of the blocks' means and the standard error of that
/// from their spread (the rounds of a block are not independent of each
/// other, the blocks are). Blocks without a value are left out; when only
/// one is left, the standard error is unknown (NaN).
pub fn clustered(values: &[Option<f64>], blocks: &[std::ops::Range<usize>]) -> Option<Estimate> {
    if blocks.len() <= 1 {
        return estimate(values.iter().flatten().copied());
    }
    let means: Vec<f64> = blocks
        .iter()
        .filter_map(|b| estimate(values[b.clone()].iter().flatten().copied()).map(|e| e.mean))
        .collect();
    let single = means.len() == 1;
    estimate(means.into_iter()).map(|e| Estimate {
        std_err: if single { f64::NAN } else { e.std_err },
        ..e
    })
}

/// [`paired`] for rounds in `blocks` ([`clustered`]).
pub fn paired_in_blocks(a: &[Option<f64>], b: &[Option<f64>], blocks: &[std::ops::Range<usize>]) -> Option<Estimate> {
    if blocks.len() <= 1 {
        return paired(a, b);
    }
    if a.len() != b.len() {
        return None;
    }
    let diffs: Vec<Option<f64>> = a.iter().zip(b).map(|(x, y)| Some((*x)? - (*y)?)).collect();
    clustered(&diffs, blocks)
}

/// A row's levels as a difference to another row sees them: per round
/// where its loop was simulated, the expected levels where it was predicted.
#[derive(Clone, Copy, Debug)]
pub enum Levels<'a> {
    /// Simulated: L2 and L3 of every round.
    Rounds(&'a PerRound),
    /// Predicted: the exact expected levels.
    Expected(&'a PointMetrics),
}

impl<'a> Levels<'a> {
    /// `rounds` when simulated, else the row's expected `metrics`.
    pub fn of(metrics: &'a PointMetrics, rounds: Option<&'a PerRound>) -> Self {
        rounds.map_or(Levels::Expected(metrics), Levels::Rounds)
    }
}

/// The differences a - b in L2 and L3: paired by round when both rows were
/// simulated on the same rounds (in `blocks` of rounds that share a budget
/// path, [`clustered`]; `None`: independent rounds), exact (standard error
/// 0) when both were predicted, none when one was simulated and the other
/// predicted.
pub fn difference(
    a: Levels<'_>,
    b: Levels<'_>,
    blocks: Option<&[std::ops::Range<usize>]>,
) -> (Option<Estimate>, Option<Estimate>) {
    match (a, b) {
        (Levels::Rounds(a), Levels::Rounds(b)) => match blocks {
            Some(blocks) => (
                paired_in_blocks(&a.state_mse, &b.state_mse, blocks),
                paired_in_blocks(&a.lqr_cost, &b.lqr_cost, blocks),
            ),
            None => (paired(&a.state_mse, &b.state_mse), paired(&a.lqr_cost, &b.lqr_cost)),
        },
        (Levels::Expected(a), Levels::Expected(b)) => {
            let exact = |x: Option<Estimate>, y: Option<Estimate>| {
                Some(Estimate {
                    mean: x?.mean - y?.mean,
                    std_err: 0.0,
                })
            };
            (exact(a.state_mse, b.state_mse), exact(a.lqr_cost, b.lqr_cost))
        }
        _ => (None, None),
    }
}

/// The error levels of one evaluated point.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct PointMetrics {
    /// L1 per sensor.
    pub recon_mse: Vec<Option<Estimate>>,
    /// L2.
    pub state_mse: Option<Estimate>,
    /// L3 (`None` offline, where the loop is not affected).
    pub lqr_cost: Option<Estimate>,
    /// Rounds left out of the means.
    pub diverged_rounds: usize,
    /// Median and 90th percentile of L2 over the bounded rounds.
    pub state_mse_quantiles: Option<Quantiles>,
    /// Median and 90th percentile of L3 over the bounded rounds.
    pub lqr_cost_quantiles: Option<Quantiles>,
    /// With the EKF: rounds whose filter lost track (counted, kept in the
    /// means); `None`: the Kalman filter ran.
    pub lost_track_rounds: Option<usize>,
}

/// The mean of `values` and its standard error (`None` when empty): the
/// estimate every row's levels are.
pub fn estimate(values: impl Iterator<Item = f64> + Clone) -> Option<Estimate> {
    let n = values.clone().count();
    if n == 0 {
        return None;
    }
    let mean = values.clone().sum::<f64>() / n as f64;
    let var = if n > 1 {
        values.map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1) as f64
    } else {
        0.0
    };
    Some(Estimate {
        mean,
        std_err: (var / n as f64).sqrt(),
    })
}

impl PointMetrics {
    /// Averages per-round sums of a run with `steps` steps of a plant with
    /// `nx` states; `obs_dims[s]` is sensor s's observation dimension;
    /// `with_cost` is false offline.
    pub fn from_rounds(rounds: &[RoundSums], steps: usize, nx: usize, obs_dims: &[usize], with_cost: bool) -> Self {
        let ok: Vec<&RoundSums> = rounds.iter().filter(|r| !r.diverged).collect();
        let t = steps as f64;
        let recon_mse = obs_dims
            .iter()
            .enumerate()
            .map(|(s, &o)| estimate(ok.iter().map(move |r| r.recon[s] / (t * o as f64))))
            .collect();
        PointMetrics {
            recon_mse,
            state_mse: estimate(ok.iter().map(|r| r.state / (t * nx as f64))),
            lqr_cost: if with_cost {
                estimate(ok.iter().map(|r| r.cost / t))
            } else {
                None
            },
            diverged_rounds: rounds.len() - ok.len(),
            state_mse_quantiles: Quantiles::of(ok.iter().map(|r| r.state / (t * nx as f64))),
            lqr_cost_quantiles: if with_cost {
                Quantiles::of(ok.iter().map(|r| r.cost / t))
            } else {
                None
            },
            lost_track_rounds: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clustered_estimates_average_block_means() {
        let v = [Some(1.0), Some(3.0), None, Some(10.0), Some(14.0), Some(12.0)];
        // One block: the plain mean over the rounds with a value.
        let whole = std::iter::once(0..6).collect::<Vec<_>>();
        let one = clustered(&v, &whole).unwrap();
        assert_eq!(one, estimate([1.0, 3.0, 10.0, 14.0, 12.0].into_iter()).unwrap());
        // Blocks {0,1,2} and {3,4,5}: means 2 and 12, spread sd sqrt(50).
        let two = clustered(&v, &[0..3, 3..6]).unwrap();
        assert_eq!(two.mean, 7.0);
        assert!((two.std_err - 5.0).abs() < 1e-12, "{}", two.std_err);
        let b = [Some(0.0); 6];
        let d = paired_in_blocks(&v, &b, &[0..3, 3..6]).unwrap();
        assert_eq!(d, two);
        assert_eq!(paired_in_blocks(&v, &b, &whole), paired(&v, &b));
    }

    #[test]
    fn diverged_rounds_are_left_out() {
        let mut a = RoundSums::new(1);
        a.recon[0] = 20.0;
        a.state = 8.0;
        a.cost = 10.0;
        let mut b = a.clone();
        b.state = 16.0;
        let mut c = a.clone();
        c.diverged = true;
        c.state = 1e300;
        let m = PointMetrics::from_rounds(&[a, b, c], 10, 4, &[2], true);
        assert_eq!(m.diverged_rounds, 1);
        assert_eq!(m.recon_mse[0].unwrap().mean, 1.0);
        assert!((m.state_mse.unwrap().mean - 0.3).abs() < 1e-15);
        assert_eq!(m.lqr_cost.unwrap().mean, 1.0);
        assert!((m.state_mse.unwrap().std_err - 0.1).abs() < 1e-12);
        let all_bad = PointMetrics::from_rounds(
            &[RoundSums {
                diverged: true,
                ..RoundSums::new(1)
            }],
            10,
            4,
            &[2],
            true,
        );
        assert_eq!(all_bad.state_mse, None);
        assert_eq!(all_bad.state_mse_quantiles, None);
    }

    #[test]
    fn quantiles_interpolate_between_order_statistics() {
        // numpy: median([4, 1, 3, 2]) = 2.5, percentile(.., 90) = 3.7.
        let q = Quantiles::of([4.0, 1.0, 3.0, 2.0].into_iter()).unwrap();
        assert_eq!(q.median, 2.5);
        assert!((q.p90 - 3.7).abs() < 1e-12);
        assert_eq!(Quantiles::of([5.0].into_iter()).unwrap().p90, 5.0);
        assert_eq!(Quantiles::of(std::iter::empty()), None);
    }

    #[test]
    fn paired_differences_use_the_rounds_both_have() {
        let a = [Some(3.0), Some(5.0), None, Some(4.0)];
        let b = [Some(1.0), Some(2.0), Some(9.0), None];
        // Differences 2 and 3: mean 2.5, sd 0.7071, se 0.5.
        let d = paired(&a, &b).unwrap();
        assert_eq!(d.mean, 2.5);
        assert!((d.std_err - 0.5).abs() < 1e-12);
        assert_eq!(paired(&a[..2], &b), None);
        assert_eq!(paired(&[None], &[Some(1.0)]), None);
    }
}
