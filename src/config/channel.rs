//! Validation of the links' channel: `[link] loss`, `loss_model`,
//! `gilbert_elliott` and `delay`, a sensor's `loss`, and `[sweep] losses`
//! and `delays`, into the [`LinkChannel`] every link starts from.

#[allow(unused_imports)]
use super::*;
use crate::model::channel::{DelayModel, LinkChannel, LossModel};

/// A packet-loss probability: in [0, 1).
pub(super) fn check_loss(file: &str, key: &str, p: f64) -> Result<()> {
    if p.is_finite() && (0.0..1.0).contains(&p) {
        Ok(())
    } else {
        Err(Error::config(
            file,
            key,
            format!("must be a loss probability in [0, 1), got {}", number(p)),
        ))
    }
}

/// A delay in steps: at least 0 and shorter than the horizon.
pub(super) fn check_delay(file: &str, key: &str, d: i64, steps: usize) -> Result<usize> {
    if d < 0 {
        return Err(Error::config(file, key, format!("must be at least 0 steps, got {d}")));
    }
    let d = d as usize;
    if d >= steps {
        return Err(Error::config(
            file,
            key,
            format!("{d} steps is not shorter than the horizon ([simulation] steps = {steps})"),
        ));
    }
    Ok(d)
}

/// `[link]`'s channel, every link's unless a sensor or a sweep overrides it.
pub(super) fn validate_channel(raw: &RawConfig, file: &str) -> Result<LinkChannel> {
    let link = &raw.link;
    let steps = raw.simulation.steps;
    check_loss(file, "link.loss", link.loss)?;
    let loss = match (link.loss_model, &link.gilbert_elliott) {
        (LossKind::Bernoulli, None) => LossModel::Bernoulli { p: link.loss },
        (LossKind::Bernoulli, Some(_)) => {
            return Err(Error::config(
                file,
                "link.gilbert_elliott",
                "is given, but link.loss_model is \"bernoulli\": set loss_model = \"gilbert-elliott\"",
            ))
        }
        (LossKind::GilbertElliott, None) => {
            return Err(Error::config(
                file,
                "link.gilbert_elliott",
                "missing: loss_model = \"gilbert-elliott\" needs { stay_good, stay_bad, loss_good, loss_bad }",
            ))
        }
        (LossKind::GilbertElliott, Some(ge)) => {
            if link.loss != 0.0 {
                return Err(Error::config(
                    file,
                    "link.loss",
                    "is set with loss_model = \"gilbert-elliott\", whose mean loss follows from link.gilbert_elliott: remove it",
                ));
            }
            let key = |k: &str| format!("link.gilbert_elliott.{k}");
            for (k, v) in [("stay_good", ge.stay_good), ("stay_bad", ge.stay_bad)] {
                if !(v.is_finite() && (0.0..1.0).contains(&v)) {
                    return Err(Error::config(
                        file,
                        key(k),
                        format!(
                            "must be a probability in [0, 1) (at 1 the chain never leaves the state), got {}",
                            number(v)
                        ),
                    ));
                }
            }
            for (k, v) in [("loss_good", ge.loss_good), ("loss_bad", ge.loss_bad)] {
                if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                    return Err(Error::config(
                        file,
                        key(k),
                        format!("must be a probability in [0, 1], got {}", number(v)),
                    ));
                }
            }
            let model = LossModel::GilbertElliott {
                stay_good: ge.stay_good,
                stay_bad: ge.stay_bad,
                loss_good: ge.loss_good,
                loss_bad: ge.loss_bad,
            };
            if model.mean_loss() >= 1.0 {
                return Err(Error::config(
                    file,
                    key("loss_good"),
                    "every packet would be lost: loss_good or loss_bad must be below 1",
                ));
            }
            model
        }
    };
    let delay = match &link.delay {
        RawDelay::Fixed(d) => DelayModel::Fixed(check_delay(file, "link.delay", *d, steps)?),
        RawDelay::Random(r) => {
            let max = check_delay(file, "link.delay.max", r.max, steps)?;
            let p = &r.probabilities;
            if p.len() != max + 1 {
                return Err(Error::config(
                    file,
                    "link.delay.probabilities",
                    format!(
                        "has {} numbers, max = {max} needs {} (delays 0..={max})",
                        p.len(),
                        max + 1
                    ),
                ));
            }
            if let Some(v) = p.iter().find(|v| !(v.is_finite() && (0.0..=1.0).contains(*v))) {
                return Err(Error::config(
                    file,
                    "link.delay.probabilities",
                    format!("must be probabilities in [0, 1], got {}", number(*v)),
                ));
            }
            let sum: f64 = p.iter().sum();
            if (sum - 1.0).abs() > 1e-9 {
                return Err(Error::config(
                    file,
                    "link.delay.probabilities",
                    format!("must sum to 1, they sum to {}", number(sum)),
                ));
            }
            DelayModel::Random {
                probabilities: p.clone(),
            }
        }
    };
    let trigger = validate_trigger(raw, file)?;
    validate_coding(raw, file)?;
    let channel = LinkChannel { loss, delay, trigger };
    if lossy_config(raw) && raw.sweep.iter().any(|s| s.budget_schedule.is_some()) {
        return Err(Error::config(
            file,
            "sweep.budget_schedule",
            "is not implemented over links that lose or delay packets (its gains are planned for every packet arriving)",
        ));
    }
    Ok(channel)
}

/// `[link] trigger`: an innovation threshold, alone on its link (no
/// loss, no delay, real numbers, linear sensors).
fn validate_trigger(raw: &RawConfig, file: &str) -> Result<Option<f64>> {
    let Some(t) = &raw.link.trigger else {
        return Ok(None);
    };
    let threshold = t.threshold.ok_or_else(|| {
        Error::config(
            file,
            "link.trigger.threshold",
            "missing: an innovation trigger needs its threshold (in standard deviations of the whitened innovation)",
        )
    })?;
    positive(file, "link.trigger.threshold", threshold)?;
    check_trigger_alone(raw, "link.trigger", file)?;
    Ok(Some(threshold))
}

/// `[link] coding = "entropy"`: a quantised link whose every packet is sent
/// and arrives (its rounds are coded as streams).
fn validate_coding(raw: &RawConfig, file: &str) -> Result<()> {
    if raw.link.coding == LinkCoding::None {
        return Ok(());
    }
    let refuse = |why: &str| Err(Error::config(file, "link.coding", why.to_string()));
    if raw.link.quantizer == QuantizerKind::None {
        return refuse(
            "\"entropy\" codes a quantised link's symbols: set link.quantizer to \"uniform\" or \"dithered\"",
        );
    }
    if lossy_config(raw) || raw.link.trigger.is_some() {
        return refuse("entropy coding over a link that loses, delays or withholds packets is not implemented");
    }
    Ok(())
}

/// Event-triggered sending's limits: a link that sends real numbers to the
/// Kalman filter, every packet arriving at once.
fn check_trigger_alone(raw: &RawConfig, key: &str, file: &str) -> Result<()> {
    let refuse = |why: &str| {
        Err(Error::config(
            file,
            key,
            format!("event-triggered sending {why} is not implemented"),
        ))
    };
    if lossy_config(raw) {
        return refuse("over a link that loses or delays packets");
    }
    if raw.sensors.iter().any(|s| s.kind == SensorKind::Array) {
        return refuse("from an array node");
    }
    Ok(())
}

/// True when the config's own channel loses or delays packets (`[link]`
/// or a sensor's `loss`), whatever the sweeps.
fn lossy_config(raw: &RawConfig) -> bool {
    let link = &raw.link;
    link.loss > 0.0
        || link.loss_model == LossKind::GilbertElliott
        || link.delay != RawDelay::Fixed(0)
        || raw.sensors.iter().any(|s| s.loss.is_some_and(|p| p > 0.0))
}

/// `[sweep] losses` and `delays` of one sweep: valid values, Bernoulli
/// losses only; `key` names the sweep's keys.
pub(super) fn validate_sweep_channel(
    rw: &RawSweep,
    raw: &RawConfig,
    key: &dyn Fn(&str) -> String,
    file: &str,
) -> Result<(Vec<f64>, Vec<usize>, Vec<f64>)> {
    if !rw.losses.is_empty() && raw.link.loss_model == LossKind::GilbertElliott {
        return Err(Error::config(
            file,
            key("losses"),
            "sweeps independent losses, but link.loss_model is \"gilbert-elliott\"",
        ));
    }
    for &p in &rw.losses {
        check_loss(file, &key("losses"), p)?;
    }
    if !rw.delays.is_empty() && matches!(raw.link.delay, RawDelay::Random(_)) {
        return Err(Error::config(
            file,
            key("delays"),
            "sweeps fixed delays, but link.delay is a random delay",
        ));
    }
    let delays = rw
        .delays
        .iter()
        .map(|&d| check_delay(file, &key("delays"), d, raw.simulation.steps))
        .collect::<Result<Vec<usize>>>()?;
    for &d in &rw.thresholds {
        positive(file, &key("thresholds"), d)?;
    }
    let triggered = !rw.thresholds.is_empty() || raw.link.trigger.is_some();
    if triggered {
        check_trigger_alone(
            raw,
            &if rw.thresholds.is_empty() {
                "link.trigger".to_string()
            } else {
                key("thresholds")
            },
            file,
        )?;
        if !rw.losses.is_empty() || !rw.delays.is_empty() {
            return Err(Error::config(
                file,
                key("thresholds"),
                "event-triggered sending over swept losses or delays is not implemented",
            ));
        }
        if rw.modes.contains(&Mode::Predicted) || rw.modes.contains(&Mode::Offline) {
            return Err(Error::config(
                file,
                key("modes"),
                "event-triggered sending runs online only (predicted: the silent steps make the filter nonlinear; offline: the loop's own filter would decide)",
            ));
        }
    }
    let channel_swept = !rw.losses.is_empty() || !rw.delays.is_empty() || !rw.thresholds.is_empty();
    if channel_swept && raw.link.coding == LinkCoding::Entropy {
        return Err(Error::config(
            file,
            "link.coding",
            "entropy coding over swept losses, delays or thresholds is not implemented",
        ));
    }
    if channel_swept && rw.budget_schedule.is_some() {
        return Err(Error::config(
            file,
            key("budget_schedule"),
            "is not implemented over links that lose or delay packets (its gains are planned for every packet arriving)",
        ));
    }
    if channel_swept && !rw.budgets.is_empty() && rw.search != Search::Exhaustive {
        return Err(Error::config(
            file,
            key("search"),
            "a greedy, local or predicted search over swept losses or delays is not implemented: use \"exhaustive\"",
        ));
    }
    let lossy = channel_swept || lossy_config(raw);
    let delayed = !rw.delays.iter().all(|&d| d == 0) || raw.link.delay != RawDelay::Fixed(0);
    if rw.modes.contains(&Mode::Predicted) && (delayed || raw.link.loss_model == LossKind::GilbertElliott) {
        return Err(Error::config(
            file,
            key("modes"),
            "predicted under delays or bursty losses is not implemented: the intermittent filter's bounds assume independent losses and no delay",
        ));
    }
    if lossy && !rw.budgets.is_empty() && rw.search == Search::Predicted {
        return Err(Error::config(
            file,
            key("search"),
            "\"predicted\" needs the exact predictor, which has no closed form under packet loss or delay: use \"local\"",
        ));
    }
    Ok((rw.losses.clone(), delays, rw.thresholds.clone()))
}
