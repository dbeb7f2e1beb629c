//! Links that lose and delay packets (`[link] loss`, `loss_model`,
//! `delay`): per link, the packet of each step is lost with a probability
//! (independently, Bernoulli, or in bursts, a Gilbert-Elliott chain), and
//! a packet that is not lost arrives after a delay of 0 or more steps
//! (fixed, or drawn from a distribution over 0..=D).
//!
//! Every draw comes from a counter-based stream of its own, keyed by
//! (run seed, data set, sensor) with counters (round, step): a point's
//! losses do not depend on which other points run, and two schemes
//! compared at the same channel see the same packets lost and delayed
//! (common random numbers).

use crate::random::noise::{uniforms_at_r, Key};

/// How packets are lost on a link.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LossModel {
    /// Each packet lost with probability `p`, independently.
    Bernoulli {
        /// The loss probability, in [0, 1).
        p: f64,
    },
    /// A two-state Markov chain (good, bad), a loss probability per state;
    /// the chain starts in its stationary distribution.
    GilbertElliott {
        /// P(good at t + 1 | good at t).
        stay_good: f64,
        /// P(bad at t + 1 | bad at t).
        stay_bad: f64,
        /// The loss probability in the good state.
        loss_good: f64,
        /// The loss probability in the bad state.
        loss_bad: f64,
    },
}

impl LossModel {
    /// The stationary probability that a packet is lost:
    /// p for Bernoulli, pi_bad loss_bad + pi_good loss_good for Gilbert-Elliott.
    pub fn mean_loss(&self) -> f64 {
        match *self {
            LossModel::Bernoulli { p } => p,
            LossModel::GilbertElliott {
                loss_good, loss_bad, ..
            } => {
                let bad = self.stationary_bad();
                bad * loss_bad + (1.0 - bad) * loss_good
            }
        }
    }

    /// The chain's stationary probability of the bad state (0 for Bernoulli).
    pub fn stationary_bad(&self) -> f64 {
        match *self {
            LossModel::Bernoulli { .. } => 0.0,
            LossModel::GilbertElliott {
                stay_good, stay_bad, ..
            } => (1.0 - stay_good) / ((1.0 - stay_good) + (1.0 - stay_bad)),
        }
    }

    /// True when no packet is ever lost.
    pub fn lossless(&self) -> bool {
        self.mean_loss() == 0.0 && matches!(self, LossModel::Bernoulli { .. })
    }
}

/// How long a packet that is not lost takes to arrive, in steps.
#[derive(Clone, Debug, PartialEq)]
pub enum DelayModel {
    /// Every packet arrives `d` steps after it was sent.
    Fixed(usize),
    /// Delay i with probability `probabilities[i]`, i = 0..=D.
    Random {
        /// P(delay = i); they sum to 1.
        probabilities: Vec<f64>,
    },
}

impl DelayModel {
    /// The longest delay D: the fusion centre keeps the filter's last D
    /// steps to place a late packet where it belongs.
    pub fn max(&self) -> usize {
        match self {
            DelayModel::Fixed(d) => *d,
            DelayModel::Random { probabilities } => probabilities.len().saturating_sub(1),
        }
    }

    /// The mean delay in steps.
    pub fn mean(&self) -> f64 {
        match self {
            DelayModel::Fixed(d) => *d as f64,
            DelayModel::Random { probabilities } => probabilities.iter().enumerate().map(|(i, p)| i as f64 * p).sum(),
        }
    }

    /// The delay of a packet whose uniform draw is `u` (inverse CDF).
    fn draw(&self, u: f64) -> usize {
        match self {
            DelayModel::Fixed(d) => *d,
            DelayModel::Random { probabilities } => {
                let mut acc = 0.0;
                for (i, p) in probabilities.iter().enumerate() {
                    acc += p;
                    if u < acc {
                        return i;
                    }
                }
                probabilities.len() - 1
            }
        }
    }
}

/// One link's channel: its losses and its delays, and whether its sensor
/// sends only when its innovation is large.
#[derive(Clone, Debug, PartialEq)]
pub struct LinkChannel {
    /// How packets are lost.
    pub loss: LossModel,
    /// How late the others arrive.
    pub delay: DelayModel,
    /// Event-triggered sending: the sensor sends at a step only when its
    /// whitened innovation's largest component exceeds this threshold
    /// (`None`: every step).
    pub trigger: Option<f64>,
}

/// The counter-based rounds of a Philox draw of the channel (the noise's).
const ROUNDS: usize = 10;

impl LinkChannel {
    /// The ideal link: nothing lost, nothing late.
    pub fn ideal() -> Self {
        LinkChannel {
            loss: LossModel::Bernoulli { p: 0.0 },
            delay: DelayModel::Fixed(0),
            trigger: None,
        }
    }

    /// True for the ideal link that sends every step.
    pub fn is_ideal(&self) -> bool {
        self.loss.lossless() && self.delay == DelayModel::Fixed(0) && self.trigger.is_none()
    }

    /// The fate of the packet a link sends at `step` (from 1) of `round`:
    /// `None` if lost, else its delay in steps. `bad` is the round's
    /// Gilbert-Elliott state, carried from step to step (ignored by
    /// Bernoulli losses). The draws are (round, step) counters of `key`:
    /// pair 0 decides the chain's move and the loss, pair 1 the delay.
    pub fn packet(&self, key: Key, round: u64, step: u32, bad: &mut bool) -> Option<usize> {
        let (a, b) = uniforms_at_r::<ROUNDS>(key, round, step, 0);
        let lost = match self.loss {
            LossModel::Bernoulli { p } => a < p,
            LossModel::GilbertElliott {
                stay_good,
                stay_bad,
                loss_good,
                loss_bad,
            } => {
                *bad = if step <= 1 {
                    a < self.loss.stationary_bad()
                } else if *bad {
                    a < stay_bad
                } else {
                    a >= stay_good
                };
                b < if *bad { loss_bad } else { loss_good }
            }
        };
        if lost {
            return None;
        }
        Some(match &self.delay {
            DelayModel::Fixed(d) => *d,
            random => random.draw(uniforms_at_r::<ROUNDS>(key, round, step, 1).0),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fates(c: &LinkChannel, rounds: u64, steps: u32) -> Vec<Option<usize>> {
        let key = Key::from_u64(7);
        let mut out = Vec::new();
        for r in 0..rounds {
            let mut bad = false;
            for t in 1..=steps {
                out.push(c.packet(key, r, t, &mut bad));
            }
        }
        out
    }

    #[test]
    fn losses_and_delays_have_their_configured_rates() {
        let c = LinkChannel {
            loss: LossModel::Bernoulli { p: 0.3 },
            delay: DelayModel::Random {
                probabilities: vec![0.5, 0.25, 0.25],
            },
            trigger: None,
        };
        let f = fates(&c, 200, 200);
        let n = f.len() as f64;
        let lost = f.iter().filter(|x| x.is_none()).count() as f64 / n;
        // 40,000 draws: the standard error of a rate is below 0.0025.
        assert!((lost - 0.3).abs() < 0.01, "loss rate {lost}");
        let late: Vec<usize> = f.iter().flatten().copied().collect();
        let mean = late.iter().sum::<usize>() as f64 / late.len() as f64;
        assert!((mean - c.delay.mean()).abs() < 0.02, "mean delay {mean}");
        assert!(late.iter().all(|&d| d <= 2));
        assert!(LinkChannel::ideal().is_ideal() && !c.is_ideal());
    }

    #[test]
    fn gilbert_elliott_losses_come_in_bursts_at_the_stationary_rate() {
        let ge = LossModel::GilbertElliott {
            stay_good: 0.95,
            stay_bad: 0.8,
            loss_good: 0.0,
            loss_bad: 1.0,
        };
        // pi_bad = 0.05 / 0.25 = 0.2.
        assert!((ge.mean_loss() - 0.2).abs() < 1e-15);
        let c = LinkChannel {
            loss: ge,
            delay: DelayModel::Fixed(0),
            trigger: None,
        };
        let f = fates(&c, 200, 200);
        let lost: Vec<bool> = f.iter().map(Option::is_none).collect();
        let rate = lost.iter().filter(|&&l| l).count() as f64 / lost.len() as f64;
        assert!((rate - 0.2).abs() < 0.02, "loss rate {rate}");
        // A loss follows a loss with P(stay bad) = 0.8, not 0.2 as it would
        // under independent losses at the same rate.
        let pairs = lost.windows(2).filter(|w| w[0]).count() as f64;
        let both = lost.windows(2).filter(|w| w[0] && w[1]).count() as f64;
        assert!((both / pairs - 0.8).abs() < 0.03, "P(lost | lost) {}", both / pairs);
    }
}
