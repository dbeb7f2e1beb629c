//! Experiment configs: raw TOML structs (serde, unknown keys rejected) and
//! their validation into an [`Experiment`] whose invariants hold by
//! construction, so later code never re-checks them.
//!
//! Command-line overrides (`--set plant.q_goal=1.0`) are applied to the
//! parsed TOML tree before it is deserialised, so they are validated like
//! the file and recorded in the manifest's resolved config.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::base::error::{number, Error, Result};
use crate::base::point::{Exact, Method, Mode, Point};
use crate::model::budget::{BudgetSchedule, Policy};
use crate::model::{Plant, NX};
use nalgebra::DMatrix;

mod array;
mod autoencoder;
mod channel;
mod load;
pub mod points;
mod schedules;
mod schema;
pub mod splits;
mod sweeps;
#[cfg(test)]
mod tests;
mod validate;

use self::array::*;
pub use self::autoencoder::*;
use self::channel::*;
pub use self::load::*;
pub use self::schedules::*;
pub use self::schema::*;
use self::sweeps::*;
use self::validate::*;

/// One sensor after validation.
#[derive(Clone, Debug)]
pub struct SensorSpec {
    /// Bits per component of its link (`None`: unquantised links).
    pub bits: Option<u32>,
    /// Rows of C^s.
    pub obs_dim: usize,
    /// r_s.
    pub noise: f64,
    /// Entry variance of a drawn C^s.
    pub c_variance: f64,
    /// Explicit C^s, row-major (`obs_dim x N_x`).
    pub c: Option<Vec<f64>>,
    /// An array node (`kind = "array"`): its observation is h(position).
    pub array: Option<crate::model::array::ArraySensor>,
    /// Its own independent packet-loss probability (`[[sensors]] loss`).
    pub loss: Option<f64>,
}

/// One validated sweep.
#[derive(Clone, Debug)]
pub struct Sweep {
    /// Methods.
    pub methods: Vec<Method>,
    /// Modes.
    pub modes: Vec<Mode>,
    /// Observation dims per point, one entry per sensor.
    pub obs_dims: Vec<Vec<usize>>,
    /// Compression dims per sensor.
    pub allocation: Allocation,
    /// Bits per component of every sensor, one entry per sensor, per point
    /// (a single empty entry: unquantised links).
    pub bits: Vec<Vec<u32>>,
    /// Every link's loss probability per point (`[sweep] losses`; empty:
    /// the config's channel).
    pub losses: Vec<f64>,
    /// Every link's fixed delay per point (`[sweep] delays`; empty: the config's).
    pub delays: Vec<usize>,
    /// Event-triggered sending's thresholds per point (`[sweep]
    /// thresholds`; empty: `[link] trigger`'s).
    pub thresholds: Vec<f64>,
    /// The innovation code's target costs J / J_LQG (`[sweep] cost_ratios`).
    pub cost_ratios: Vec<f64>,
}

/// A validated experiment.
#[derive(Clone, Debug)]
pub struct Experiment {
    /// The config file it came from.
    pub source: String,
    /// The resolved config (defaults and overrides applied).
    pub raw: RawConfig,
    /// The overrides given on the command line.
    pub overrides: Vec<String>,
    /// Sensors.
    pub sensors: Vec<SensorSpec>,
    /// Sweeps.
    pub sweeps: Vec<Sweep>,
    /// The channel of every link (`[link]` loss and delay), unless a
    /// sensor's `loss` or a point's swept loss or delay overrides it.
    pub channel: crate::model::channel::LinkChannel,
}

impl Experiment {
    /// The channel sensor `sensor`'s link crosses at `point`: the loss
    /// model of `[link]` (Bernoulli at the point's `loss`, the swept or the
    /// configured one, or the Gilbert-Elliott chain), a sensor's own
    /// `loss` over it, and the delay (fixed at the point's `delay`, or the
    /// configured distribution).
    pub fn channel(&self, sensor: usize, point: &Point) -> crate::model::channel::LinkChannel {
        use crate::model::channel::{DelayModel, LossModel};
        let mut c = self.channel.clone();
        if let LossModel::Bernoulli { p } = &mut c.loss {
            if let Some(q) = point.loss {
                *p = q.get();
            }
        }
        if let Some(p) = self.sensors[sensor].loss {
            c.loss = LossModel::Bernoulli { p };
        }
        if let (DelayModel::Fixed(d), Some(q)) = (&mut c.delay, point.delay) {
            *d = q;
        }
        if let Some(d) = point.threshold {
            c.trigger = Some(d.get());
        }
        c
    }

    /// The channel coordinates of a point with the swept `loss` and `delay`
    /// (`None`: not swept): both `None` on an ideal channel, else every
    /// link's loss probability (the Gilbert-Elliott chain's mean) and its
    /// delay (a random delay's longest), the swept values over the config's.
    pub fn channel_coordinates(&self, loss: Option<f64>, delay: Option<usize>) -> (Option<Exact>, Option<usize>) {
        let link_loss = loss.unwrap_or_else(|| self.channel.loss.mean_loss());
        let link_delay = delay.unwrap_or_else(|| self.channel.delay.max());
        let own = self.sensors.iter().any(|s| s.loss.is_some_and(|p| p > 0.0));
        let random_delay = matches!(self.channel.delay, crate::model::channel::DelayModel::Random { .. });
        let bursty = !matches!(self.channel.loss, crate::model::channel::LossModel::Bernoulli { .. });
        if link_loss == 0.0 && link_delay == 0 && !own && !random_delay && !bursty {
            return (None, None);
        }
        (Some(Exact::from(link_loss)), Some(link_delay))
    }

    /// True when some link of `point` loses or delays packets.
    pub fn lossy(&self, point: &Point) -> bool {
        (0..self.sensors.len()).any(|s| !self.channel(s, point).is_ideal())
    }

    /// Leaves out every point whose method is not in `methods` (`--methods`).
    pub fn keep_methods(&mut self, methods: &[Method]) {
        for sw in &mut self.sweeps {
            sw.methods.retain(|m| methods.contains(m));
        }
    }

    /// The experiment `isac predict` runs: every sweep's linear methods in
    /// mode `predicted` only (the autoencoder left out), named `<name>_predicted`.
    pub fn predicted(&self) -> Experiment {
        let mut exp = self.clone();
        exp.raw.name = format!("{}_predicted", self.raw.name);
        for rw in &mut exp.raw.sweep {
            rw.methods.retain(|m| m.is_linear());
            rw.modes = vec![Mode::Predicted];
        }
        for sw in &mut exp.sweeps {
            sw.methods.retain(|m| m.is_linear());
            sw.modes = vec![Mode::Predicted];
        }
        exp.raw.sweep.retain(|rw| !rw.methods.is_empty());
        exp.sweeps.retain(|sw| !sw.methods.is_empty());
        exp
    }

    /// Whether a sweep searches the autoencoder's splits on the predictor
    /// (`search = "predicted"`, [`crate::compress::Linearised`]): its models
    /// then need their linear models measured.
    pub fn predicts_autoencoders(&self) -> bool {
        self.sweeps.iter().any(|sw| {
            matches!(sw.allocation, Allocation::Budgets(_, Search::Predicted, _)) && sw.methods.contains(&Method::Ae)
        })
    }

    /// Refuses an experiment with an array sensor for `what` (a command
    /// built on the linear-Gaussian model: `isac predict`, `isac bound`).
    pub fn require_linear_sensors(&self, what: &str) -> Result<()> {
        match self.sensors.iter().position(|s| s.array.is_some()) {
            None => Ok(()),
            Some(i) => Err(Error::config(
                &self.source,
                format!("sensors[{i}].kind"),
                format!("is \"array\": {what} needs linear sensors (it is built on the linear-Gaussian model)"),
            )),
        }
    }

    /// Experiment name.
    pub fn name(&self) -> &str {
        &self.raw.name
    }
    /// Master seed.
    pub fn seed(&self) -> u64 {
        self.raw.seed
    }
    /// Plant settings.
    pub fn plant(&self) -> &RawPlant {
        &self.raw.plant
    }
    /// Simulation settings.
    pub fn simulation(&self) -> &RawSimulation {
        &self.raw.simulation
    }
    /// x_0 (N_x numbers).
    pub fn x0(&self) -> &[f64] {
        &self.raw.plant.initial_state
    }
    /// x_desired (N_x numbers).
    pub fn x_desired(&self) -> &[f64] {
        &self.raw.plant.x_desired
    }
    /// State dimension N_x of the plant.
    pub fn nx(&self) -> usize {
        self.raw.plant.nx()
    }
}
