//! The shared vocabulary of a sweep: a point's coordinates (method, mode,
//! obs and comp dims per sensor) and the metrics points are judged by.
//! Every layer speaks it (config, simulation, experiment, outputs), so it
//! depends on none of them.

/// The compression methods a sweep can evaluate (`[sweep] methods`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Uncompressed: z = y, comp dim = obs dim.
    Uc,
    /// Principal component analysis.
    Pca,
    /// The autoencoder (Sec. III-C).
    Ae,
    /// The task-aware linear encoder: designed for the estimation error the
    /// controller weighs (`[task] objective`), not for reconstruction.
    Task,
    /// The innovation code that reaches the rate bound: the sensor codes
    /// its Kalman filter's innovation along the rate program's directions,
    /// dithered and entropy coded, for a target cost ratio
    /// ([`crate::model::innovation`]).
    Innovation,
    /// The innovation code with one encoder per sensor: each sensor codes
    /// its own observation's innovation against the fusion centre's
    /// prediction ([`crate::model::per_sensor_innovation`]).
    #[serde(rename = "innovation-per-sensor")]
    InnovationPerSensor,
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "uc" => Ok(Method::Uc),
            "pca" => Ok(Method::Pca),
            "ae" => Ok(Method::Ae),
            "task" => Ok(Method::Task),
            "innovation" => Ok(Method::Innovation),
            "innovation-per-sensor" => Ok(Method::InnovationPerSensor),
            _ => Err(format!(
                "unknown method `{s}` (expected uc, pca, ae, task, innovation or innovation-per-sensor)"
            )),
        }
    }
}

impl Method {
    /// The name used in configs and CSV files.
    pub fn name(self) -> &'static str {
        match self {
            Method::Uc => "uc",
            Method::Pca => "pca",
            Method::Ae => "ae",
            Method::Task => "task",
            Method::Innovation => "innovation",
            Method::InnovationPerSensor => "innovation-per-sensor",
        }
    }

    /// True for the innovation codes (one encoder, or one per sensor):
    /// their loop is their own, designed for a cost ratio.
    pub fn is_innovation(self) -> bool {
        matches!(self, Method::Innovation | Method::InnovationPerSensor)
    }

    /// True for compressors that are linear maps (UC, PCA, task): the
    /// closed loop is then linear-Gaussian and the predictor is exact. The
    /// innovation code is linear in second moments too, but it is no
    /// compressor of y: its loop is its own ([`Method::Innovation`]).
    pub fn is_linear(self) -> bool {
        matches!(self, Method::Uc | Method::Pca | Method::Task)
    }

    /// True for compressors fitted to training recordings (PCA, AE); UC
    /// needs nothing, the task encoder is designed from the model.
    pub fn is_fitted(self) -> bool {
        matches!(self, Method::Pca | Method::Ae)
    }
}

/// Where the compressor sits (Sec. IV-C, "Evaluated Methods").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Compression inside the loop: reconstruction errors feed back.
    Online,
    /// Compression of the recordings of an uncompressed loop: the loop is unaffected.
    Offline,
    /// Online, but computed exactly rather than simulated: the expected
    /// error levels of the linear-Gaussian loop ([`crate::simulation::predict`]).
    Predicted,
}

impl Mode {
    /// The name used in configs and CSV files.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Online => "online",
            Mode::Offline => "offline",
            Mode::Predicted => "predicted",
        }
    }

    /// The mode named `name` ([`Mode::name`]'s inverse).
    pub fn parse(name: &str) -> Option<Mode> {
        [Mode::Online, Mode::Offline, Mode::Predicted]
            .into_iter()
            .find(|m| m.name() == name)
    }
}

/// One evaluated configuration.
#[derive(Clone, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub struct Point {
    /// Compression method.
    pub method: Method,
    /// Online or offline.
    pub mode: Mode,
    /// Observation dim of each sensor.
    pub obs_dims: Vec<usize>,
    /// Compression dim of each sensor.
    pub comp_dims: Vec<usize>,
    /// Bits per transmitted component of each sensor's link; empty when
    /// links transmit real numbers (`[link] quantizer = "none"`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub bits: Vec<u32>,
    /// Every link's packet-loss probability at this point (`[sweep]
    /// losses`); `None`: the config's `[link]` and `[[sensors]] loss`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss: Option<Exact>,
    /// Every link's delay in steps at this point (`[sweep] delays`);
    /// `None`: the config's `[link] delay`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delay: Option<usize>,
    /// The innovation threshold of event-triggered sending at this point
    /// (`[sweep] thresholds` or `[link] trigger`); `None`: every step sends.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub threshold: Option<Exact>,
    /// The innovation code's target cost J / J_LQG (`[sweep] cost_ratios`);
    /// `None` for every other method.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cost_ratio: Option<Exact>,
}

/// A finite number held by its bits (a loss probability, a trigger's
/// threshold), so that a [`Point`] holding one stays `Eq` and `Hash`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(from = "f64", into = "f64")]
pub struct Exact(u64);

impl Exact {
    /// The number.
    pub fn get(self) -> f64 {
        f64::from_bits(self.0)
    }
}

impl From<f64> for Exact {
    fn from(p: f64) -> Exact {
        // +0.0 and -0.0 are one number.
        Exact((p + 0.0).to_bits())
    }
}

impl From<Exact> for f64 {
    fn from(p: Exact) -> f64 {
        p.get()
    }
}

impl Point {
    /// Total transmitted dimension sum_s dim(z^s) (Sec. III-A).
    pub fn budget(&self) -> usize {
        self.comp_dims.iter().sum()
    }

    /// Fixed-rate bits per step, sum_s dim(z^s) b_s, of a quantised point.
    pub fn bits_per_step(&self) -> Option<u64> {
        (!self.bits.is_empty()).then(|| {
            self.comp_dims
                .iter()
                .zip(&self.bits)
                .map(|(&k, &b)| k as u64 * u64::from(b))
                .sum()
        })
    }

    /// A short human-readable label, e.g. `pca online obs=20 comp=4` (` bits=8` when quantised).
    pub fn label(&self) -> String {
        let mut channel = match (self.loss, self.delay) {
            (None, None) => String::new(),
            (loss, delay) => format!(" loss={} delay={}", loss.map_or(0.0, Exact::get), delay.unwrap_or(0)),
        };
        if let Some(d) = self.threshold {
            channel += &format!(" threshold={}", d.get());
        }
        if let Some(r) = self.cost_ratio {
            channel += &format!(" cost_ratio={}", r.get());
        }
        format!(
            "{} {} obs={} comp={}{}{channel}",
            self.method.name(),
            self.mode.name(),
            join(&self.obs_dims),
            join(&self.comp_dims),
            bits_label(&self.bits)
        )
    }
}

/// ` bits=8;4` for quantised links' bits, empty for unquantised ones (labels).
pub fn bits_label(bits: &[u32]) -> String {
    if bits.is_empty() {
        String::new()
    } else {
        format!(" bits={}", join(bits))
    }
}

/// Per-sensor values joined with `;`, the CSV convention.
pub fn join<T: ToString>(v: &[T]) -> String {
    v.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(";")
}

/// The error levels a best split or a search is judged by (CSV `best`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Metric {
    /// L3, the mean LQR cost per step (eq. (4)).
    LqrCost,
    /// L2, the state-estimation MSE.
    StateMse,
}

impl Metric {
    /// Every metric a `best` field may name, in the order it lists them.
    pub const ALL: [Metric; 2] = [Metric::LqrCost, Metric::StateMse];

    /// The name used in CSV files (the metric's column).
    pub fn name(self) -> &'static str {
        match self {
            Metric::LqrCost => "lqr_cost",
            Metric::StateMse => "state_mse",
        }
    }

    /// The metric named `name` ([`Metric::name`]'s inverse).
    pub fn parse(name: &str) -> Option<Metric> {
        Metric::ALL.into_iter().find(|m| m.name() == name)
    }

    /// What a search in `mode` minimises: L3 online, L2 offline (an offline
    /// loop has no cost of its own).
    pub fn objective(mode: Mode) -> Metric {
        match mode {
            Mode::Online | Mode::Predicted => Metric::LqrCost,
            Mode::Offline => Metric::StateMse,
        }
    }
}

/// A mark of a row: it is the chosen split of budget `budget` by `metric`
/// (CSV `best`, written `lqr_cost@4`, or `lqr_cost@32bits` for a budget in
/// bits per step).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
pub struct Best {
    /// The metric it is chosen by.
    pub metric: Metric,
    /// The budget r it is chosen for.
    pub budget: usize,
    /// The budget counts bits per step (`[sweep] bit_budgets`), not dims.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub in_bits: bool,
}

impl std::fmt::Display for Best {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let unit = if self.in_bits { "bits" } else { "" };
        write!(f, "{}@{}{unit}", self.metric.name(), self.budget)
    }
}

impl Best {
    /// The mark of budget `budget` (in dims) by `metric`.
    pub fn of(metric: Metric, budget: usize) -> Best {
        Best {
            metric,
            budget,
            in_bits: false,
        }
    }

    /// Parses `metric@budget` or `metric@budgetbits` ([`Best`]'s `Display`).
    pub fn parse(text: &str) -> Option<Best> {
        let (m, b) = text.split_once('@')?;
        let (b, in_bits) = match b.strip_suffix("bits") {
            Some(b) => (b, true),
            None => (b, false),
        };
        Some(Best {
            metric: Metric::parse(m)?,
            budget: b.parse().ok()?,
            in_bits,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn best_marks_read_back() {
        let b = Best::of(Metric::LqrCost, 4);
        assert_eq!(b.to_string(), "lqr_cost@4");
        assert_eq!(Best::parse("lqr_cost@4"), Some(b));
        let bits = Best { in_bits: true, ..b };
        assert_eq!(bits.to_string(), "lqr_cost@4bits");
        assert_eq!(Best::parse("lqr_cost@4bits"), Some(bits));
        for bad in ["lqr_cost", "lqr@4", "lqr_cost@", "state_mse@x"] {
            assert_eq!(Best::parse(bad), None, "{bad}");
        }
    }
}
