//! The config as written: serde structs that mirror the TOML exactly
//! (`deny_unknown_fields`), with every default filled in; the manifest
//! records them.

#[allow(unused_imports)]
use super::*;

/// The config as written, with every default filled in (recorded in the manifest).
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawConfig {
    /// Experiment name: output files are `OUT/<name>.csv` and `OUT/<name>.json`.
    #[serde(default)]
    pub name: String,
    /// Master seed of every random stream.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// `[plant]`.
    #[serde(default)]
    pub plant: RawPlant,
    /// `[[sensors]]`.
    #[serde(default)]
    pub sensors: Vec<RawSensor>,
    /// `[simulation]`.
    #[serde(default)]
    pub simulation: RawSimulation,
    /// `[autoencoder]`: architecture and training settings.
    #[serde(default)]
    pub autoencoder: AeSettings,
    /// `[filter]`: what the Kalman filter is told about compression.
    #[serde(default)]
    pub filter: RawFilter,
    /// `[task]`: the task-aware encoder's objective.
    #[serde(default)]
    pub task: RawTask,
    /// `[link]`: what a transmitted component is (a real number, or a
    /// quantised symbol of `bits` bits) and the channel it crosses. Left
    /// out of the resolved config when links send real numbers over an
    /// ideal channel, so those rows keep their identities.
    #[serde(default, skip_serializing_if = "RawLink::unquantised_and_ideal")]
    pub link: RawLink,
    /// `[sweep]` or `[[sweep]]` (normalised to a list).
    #[serde(default)]
    pub sweep: Vec<RawSweep>,
}

pub(super) fn default_seed() -> u64 {
    1
}

/// `[plant]`: the double integrator (or explicit A and B), its noise and
/// the LQR weights.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawPlant {
    /// Sampling period Delta t of the double integrator (default 0.1;
    /// none with explicit `a` and `b`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dt: Option<f64>,
    /// Explicit state transition A (rows of N_x numbers), instead of the
    /// double integrator; with `b`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub a: Option<Vec<Vec<f64>>>,
    /// Explicit control input map B (N_x rows of N_u numbers); with `a`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub b: Option<Vec<Vec<f64>>>,
    /// Process-noise variance q (Q = q I).
    pub process_noise: f64,
    /// State weight q_goal (Q_goal = q_goal I).
    pub q_goal: f64,
    /// Control weight r_goal (R_goal = r_goal I).
    pub r_goal: f64,
    /// Initial state x_0 (also x^_{0|0}); default zeros.
    pub initial_state: Vec<f64>,
    /// Target state x_desired; default zeros.
    pub x_desired: Vec<f64>,
    /// Initial error covariance scale (Sigma_{0|0} = s I).
    pub initial_covariance: f64,
}

impl Default for RawPlant {
    fn default() -> Self {
        RawPlant {
            dt: None,
            a: None,
            b: None,
            process_noise: 1.0,
            q_goal: 0.1,
            r_goal: 1.0,
            initial_state: Vec::new(),
            x_desired: Vec::new(),
            initial_covariance: 1e-4,
        }
    }
}

impl RawPlant {
    /// The double integrator's default sampling period.
    pub const DEFAULT_DT: f64 = 0.1;

    /// True for a plant given by `a` and `b`.
    pub fn explicit(&self) -> bool {
        self.a.is_some()
    }

    /// State dimension N_x.
    pub fn nx(&self) -> usize {
        self.a.as_ref().map_or(NX, Vec::len)
    }

    /// The plant these settings describe (validated ones: see [`load`]).
    pub fn model(&self) -> Plant {
        match (&self.a, &self.b) {
            (Some(a), Some(b)) => {
                let n = a.len();
                let nu = b.first().map_or(0, Vec::len);
                Plant::explicit(
                    DMatrix::from_row_slice(n, n, &a.concat()),
                    DMatrix::from_row_slice(n, nu, &b.concat()),
                    self.process_noise,
                )
            }
            _ => Plant::double_integrator(self.dt.unwrap_or(Self::DEFAULT_DT), self.process_noise),
        }
    }
}

/// `[filter]`: the fusion centre's state tracker.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawFilter {
    /// `nominal` (the paper) or `distortion-aware`.
    pub model: crate::model::kalman::FilterModel,
    /// `kalman` (the paper) or `ekf` (the extended Kalman filter, needed by
    /// array sensors). Left out of the resolved config when `kalman`, so
    /// the rows of Kalman-filter configs have identities without it.
    #[serde(skip_serializing_if = "FilterKind::is_kalman")]
    pub kind: FilterKind,
}

/// The state tracker (`[filter] kind`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FilterKind {
    /// The Kalman filter (linear sensors only).
    #[default]
    Kalman,
    /// The extended Kalman filter: each sensor's model linearised at the
    /// predicted state of every round (exactly the Kalman filter on linear sensors).
    Ekf,
}

impl FilterKind {
    pub(super) fn is_kalman(&self) -> bool {
        *self == FilterKind::Kalman
    }
}

/// What a sensor observes (`[[sensors]] kind`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SensorKind {
    /// y = C x + w (the paper).
    #[default]
    Linear,
    /// An ISAC array node ([`crate::model::array`]): y = h(position) + w.
    Array,
}

impl SensorKind {
    pub(super) fn is_linear(&self) -> bool {
        *self == SensorKind::Linear
    }
}

/// `[task]`: the task-aware encoder (`method = "task"`).
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawTask {
    /// `state` (minimise L2) or `control` (minimise L3).
    pub objective: crate::model::lqr::Objective,
}

/// `[link]`: the quantiser every link applies to what it transmits
/// ([`crate::compress::quantizer`]), and the channel it crosses: packet
/// losses and delays ([`crate::model::channel`]).
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawLink {
    /// `none` (real numbers, the paper), `uniform` or `dithered`.
    pub quantizer: QuantizerKind,
    /// Bits per transmitted component (1..=16).
    pub bits: u32,
    /// Clipping range, in training standard deviations either side of
    /// each component's training mean.
    pub range: f64,
    /// Each packet is lost with this probability, independently (0: none).
    #[serde(skip_serializing_if = "is_zero_f64")]
    pub loss: f64,
    /// `bernoulli` (independent losses at `loss`, the default) or
    /// `gilbert-elliott` (bursts, `[link.gilbert_elliott]`).
    #[serde(skip_serializing_if = "LossKind::is_bernoulli")]
    pub loss_model: LossKind,
    /// The Gilbert-Elliott chain's stay and loss probabilities.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gilbert_elliott: Option<RawGilbertElliott>,
    /// A packet's delay in steps: a number, or `{ max = D, probabilities =
    /// [p_0, ..., p_D] }` (0: none).
    #[serde(skip_serializing_if = "RawDelay::is_zero")]
    pub delay: RawDelay,
    /// Event-triggered sending: `{ kind = "innovation", threshold = d }`
    /// (none: every step sends).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub trigger: Option<RawTrigger>,
    /// `none` (fixed-rate symbols, the default) or `entropy` (each quantised
    /// link's symbols range coded, one stream per round; CSV
    /// `coded_bits_per_step`).
    #[serde(skip_serializing_if = "LinkCoding::is_none")]
    pub coding: LinkCoding,
}

/// `[link] coding`: how a quantised link's symbols are sent.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LinkCoding {
    /// `bits` bits per component, fixed rate.
    #[default]
    None,
    /// Range coded with the quantiser's training distribution as the model
    /// ([`crate::compress::quantizer::Quantizer::symbol_model`]).
    Entropy,
}

impl LinkCoding {
    fn is_none(&self) -> bool {
        *self == LinkCoding::None
    }
}

/// `[link] trigger`.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawTrigger {
    /// `innovation`: send when the whitened innovation is large.
    pub kind: TriggerKind,
    /// Send when the largest component of the whitened innovation exceeds this (> 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub threshold: Option<f64>,
}

/// `[link] trigger.kind`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum TriggerKind {
    /// The sensor's innovation against the fusion centre's prediction.
    Innovation,
}

impl Default for RawLink {
    fn default() -> Self {
        RawLink {
            quantizer: QuantizerKind::None,
            bits: 8,
            range: 4.0,
            loss: 0.0,
            loss_model: LossKind::Bernoulli,
            gilbert_elliott: None,
            delay: RawDelay::Fixed(0),
            trigger: None,
            coding: LinkCoding::None,
        }
    }
}

fn is_zero_f64(v: &f64) -> bool {
    *v == 0.0
}

/// `[link] loss_model`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum LossKind {
    /// Independent losses at `[link] loss`.
    #[default]
    Bernoulli,
    /// A two-state Markov chain of good and bad states (`[link.gilbert_elliott]`).
    GilbertElliott,
}

impl LossKind {
    fn is_bernoulli(&self) -> bool {
        *self == LossKind::Bernoulli
    }
}

/// `[link.gilbert_elliott]`: the bursty channel's two states.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawGilbertElliott {
    /// P(good at t + 1 | good at t), in [0, 1).
    pub stay_good: f64,
    /// P(bad at t + 1 | bad at t), in [0, 1).
    pub stay_bad: f64,
    /// The loss probability in the good state (default 0).
    #[serde(default)]
    pub loss_good: f64,
    /// The loss probability in the bad state (default 1).
    #[serde(default = "one")]
    pub loss_bad: f64,
}

/// `[link] delay`: fixed steps, or a distribution over 0..=max steps.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(untagged)]
pub enum RawDelay {
    /// Every packet `d` steps late (a negative value is refused by validation).
    Fixed(i64),
    /// Delay i with probability `probabilities[i]`.
    Random(RawRandomDelay),
}

impl Default for RawDelay {
    fn default() -> Self {
        RawDelay::Fixed(0)
    }
}

impl RawDelay {
    fn is_zero(&self) -> bool {
        *self == RawDelay::Fixed(0)
    }
}

/// `[link] delay = { max, probabilities }`.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawRandomDelay {
    /// The longest delay D.
    pub max: i64,
    /// P(delay = i) for i = 0..=D (D + 1 numbers summing to 1).
    pub probabilities: Vec<f64>,
}

impl RawLink {
    /// True when links transmit real numbers (the paper).
    pub fn unquantised(&self) -> bool {
        self.quantizer == QuantizerKind::None
    }

    /// True when links transmit quantised symbols.
    pub fn quantised(&self) -> bool {
        !self.unquantised()
    }

    /// True when links transmit real numbers over an ideal channel (the
    /// paper): the table is then left out of the resolved config.
    pub fn unquantised_and_ideal(&self) -> bool {
        self.unquantised() && self.ideal()
    }

    /// True when the link loses, delays and withholds no packet (no loss,
    /// no Gilbert-Elliott chain, no delay, no trigger).
    pub fn ideal(&self) -> bool {
        self.loss == 0.0
            && self.loss_model == LossKind::Bernoulli
            && self.gilbert_elliott.is_none()
            && self.delay.is_zero()
            && self.trigger.is_none()
    }
}

/// `[[sensors]]`: one sensor.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawSensor {
    /// `linear` (default) or `array`.
    #[serde(default, skip_serializing_if = "SensorKind::is_linear")]
    pub kind: SensorKind,
    /// Rows of C^s drawn (the largest observation dimension it is used at);
    /// for an array, 2 x antennas x subcarriers (derived when absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub obs_dim: Option<usize>,
    /// Noise variance r_s (R^s = r_s I).
    #[serde(default = "one")]
    pub noise: f64,
    /// Variance of the entries of a drawn C^s (the paper: 1/50).
    #[serde(default = "default_c_variance")]
    pub c_variance: f64,
    /// An explicit C^s (`obs_dim` rows of N_x numbers) instead of a draw.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub c: Option<Vec<Vec<f64>>>,
    /// Bits per component of this sensor's link (quantised links only;
    /// absent: `[link] bits`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bits: Option<u32>,
    /// This sensor's packet-loss probability (independent losses),
    /// overriding `[link]`'s loss model and `[sweep] losses`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss: Option<f64>,
    /// Array: the node's position [px, py] (default: 3 H below the
    /// region's centre, H the region's larger half-extent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position: Option<[f64; 2]>,
    /// Array: antennas N (default 4).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub antennas: Option<usize>,
    /// Array: OFDM subcarriers M (default 4).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub subcarriers: Option<usize>,
    /// Array: element spacing in wavelengths (default 0.5).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spacing: Option<f64>,
    /// Array: unambiguous range c / (2 df), position units (default 1.25
    /// times the region's farthest range, to 3 significant digits, up).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_range: Option<f64>,
    /// Array: amplitude g_0 at the node's distance to the region's centre (default 2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub amplitude: Option<f64>,
    /// Array: half-width of the operating region, the box around x_0's and
    /// x_desired's positions it must see without ambiguity (default: 5
    /// stationary position standard deviations of the full-information
    /// LQR loop, to 3 significant digits).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub region: Option<f64>,
}

impl Default for RawSensor {
    fn default() -> Self {
        RawSensor {
            kind: SensorKind::Linear,
            obs_dim: None,
            noise: one(),
            c_variance: default_c_variance(),
            c: None,
            bits: None,
            loss: None,
            position: None,
            antennas: None,
            subcarriers: None,
            spacing: None,
            max_range: None,
            amplitude: None,
            region: None,
        }
    }
}

impl RawSensor {
    /// The array keys given, by name (for refusing them on a linear sensor).
    pub(super) fn array_keys(&self) -> Vec<&'static str> {
        [
            ("position", self.position.is_some()),
            ("antennas", self.antennas.is_some()),
            ("subcarriers", self.subcarriers.is_some()),
            ("spacing", self.spacing.is_some()),
            ("max_range", self.max_range.is_some()),
            ("amplitude", self.amplitude.is_some()),
            ("region", self.region.is_some()),
        ]
        .into_iter()
        .filter_map(|(k, given)| given.then_some(k))
        .collect()
    }
}

pub(super) fn one() -> f64 {
    1.0
}

pub(super) fn default_c_variance() -> f64 {
    1.0 / 50.0
}

/// `[simulation]`: data-set sizes and the divergence rule.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawSimulation {
    /// Rounds of the uncompressed loop recorded for fitting compressors.
    pub train_rounds: usize,
    /// Rounds evaluated per point.
    pub test_rounds: usize,
    /// Rounds, on their own random streams, that a best split of a budget
    /// and every step of a greedy search are chosen on (the reported values
    /// come from the test rounds, so the choice does not peek at them);
    /// absent: as many as `test_rounds`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub selection_rounds: Option<usize>,
    /// Steps per round T.
    pub steps: usize,
    /// A round with |x_i| or |x^_i| above this has diverged.
    pub divergence_bound: f64,
    /// Every point sees the same test noise (common random numbers, for
    /// paired comparisons); `false`: each point draws its own, from a seed
    /// derived from the run seed and the point's identity.
    pub common_noise: bool,
    /// The generator of the loop's per-step noise: `philox` (default:
    /// counter-based, drawn only where used) or `xoshiro` (one stream per
    /// round, every drawn row at every step).
    pub generator: crate::random::streams::Generator,
}

impl RawSimulation {
    /// The selection rounds: `selection_rounds`, or as many as `test_rounds`.
    pub fn selection_rounds(&self) -> usize {
        self.selection_rounds.unwrap_or(self.test_rounds)
    }
}

impl Default for RawSimulation {
    fn default() -> Self {
        RawSimulation {
            train_rounds: 1000,
            test_rounds: 1000,
            selection_rounds: None,
            steps: 200,
            divergence_bound: 1e12,
            common_noise: true,
            generator: Default::default(),
        }
    }
}

/// `[sweep]`: the points to evaluate (the product of its lists).
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RawSweep {
    /// Compression methods: `uc`, `pca`, `ae`.
    pub methods: Vec<Method>,
    /// `online` and/or `offline` (UC is always evaluated online only).
    #[serde(default = "default_modes")]
    pub modes: Vec<Mode>,
    /// Observation dims, applied to every sensor; absent: each sensor's `obs_dim`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub obs_dims: Option<Vec<usize>>,
    /// Compression dims, the same for every sensor (ignored by `uc`, whose
    /// comp dim is its obs dim).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub comp_dims: Vec<usize>,
    /// Explicit splits: one comp dim per sensor, 0 = the sensor sends nothing.
    /// For `uc` an entry is 0 or the sensor's obs dim.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub allocations: Vec<Vec<usize>>,
    /// Total budgets r: every split with sum_s dim(z^s) <= r (or = r, see
    /// `budget_rule`) is evaluated (or the greedy path, see `search`), and
    /// the best, chosen on the selection rounds, is marked.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub budgets: Vec<usize>,
    /// Which splits a budget r allows: `at-most` (sum_s dim(z^s) <= r, the
    /// paper's constraint, Sec. III-A; the default) or `exact` (= r).
    #[serde(default)]
    pub budget_rule: BudgetRule,
    /// Budgets in bits per step (quantised links): every choice of comp
    /// dim k_s and bits b_s (from `bits`) per sensor with sum_s k_s b_s <= B
    /// (or = B, see `budget_rule`) is evaluated, and the best, chosen on
    /// the selection rounds, is marked (`lqr_cost@32bits`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub bit_budgets: Vec<usize>,
    /// Bits per component to sweep (quantised links only): each value is
    /// every sensor's bits, overriding `[link] bits`; absent: `[link] bits`
    /// and each sensor's `bits`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub bits: Vec<u32>,
    /// How `budgets` are searched: `exhaustive` (every split), `greedy`
    /// (one dimension at a time to the sensor that lowers the cost most),
    /// `local` (blocks of N_x dimensions, then exchanges between sensors) or
    /// `predicted` (the local search on the exact predictor, then simulated).
    #[serde(default)]
    pub search: Search,
    /// A budget per step instead of one for the whole run: a list of
    /// `steps` budgets, or a Markov channel `{ levels, stay }`
    /// ([`crate::model::budget`]); each step's split is chosen by
    /// `policies` and its rows go to `OUT/<name>_schedule.csv`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub budget_schedule: Option<BudgetSchedule>,
    /// With `budget_schedule`: `static`, `dynamic` and/or `lookahead`
    /// (default static and dynamic).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub policies: Vec<Policy>,
    /// With the `lookahead` policy: the steps it plans over (default 3).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lookahead: Option<usize>,
    /// Packet-loss probabilities to sweep: each value is every link's
    /// independent loss, overriding `[link] loss` (not a sensor's own).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub losses: Vec<f64>,
    /// Fixed delays in steps to sweep, overriding `[link] delay`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub delays: Vec<i64>,
    /// Event-triggered sending's thresholds to sweep, overriding `[link] trigger`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub thresholds: Vec<f64>,
    /// The innovation code's target costs J / J_LQG (each above 1), one
    /// point per ratio (`method = "innovation"` only).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub cost_ratios: Vec<f64>,
}

/// The allocation search over a budget (`[sweep] search`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Search {
    /// Every split of the budget.
    #[default]
    Exhaustive,
    /// Marginal gain: from the best split of r - 1, add one dimension to
    /// each sensor in turn and keep the best.
    Greedy,
    /// Block step, then exchanges: from nothing sent, add a block of N_x
    /// dimensions (or what the budget and the sensor allow) to the sensor
    /// where it lowers the cost most, until the budget is spent; then move
    /// 1 or N_x dimensions from one sensor to another while that lowers it.
    Local,
    /// The local search on the exact predictor (linear methods, online
    /// only; milliseconds per split), then the best few predicted splits of
    /// every budget simulated and chosen among on the selection rounds.
    Predicted,
}

impl Search {
    /// The CSV `search` value of the rows it finds (`greedy`, `local`;
    /// empty for exhaustive, whose rows are sweep points).
    pub fn name(self) -> &'static str {
        match self {
            Search::Exhaustive => "",
            Search::Greedy => "greedy",
            Search::Local => "local",
            Search::Predicted => "predicted",
        }
    }
}

/// Which splits a budget allows (`[sweep] budget_rule`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum BudgetRule {
    /// sum_s dim(z^s) <= r: a budget's best is never worse than a smaller budget's.
    #[default]
    AtMost,
    /// sum_s dim(z^s) = r.
    Exact,
}

/// How a sweep assigns compression dims to sensors.
#[derive(Clone, Debug, PartialEq)]
pub enum Allocation {
    /// The same comp dim for every sensor (`comp_dims`).
    Uniform(Vec<usize>),
    /// Explicit splits (`allocations`).
    Explicit(Vec<Vec<usize>>),
    /// Budgets, their search and their rule (`budgets`, `search`, `budget_rule`).
    Budgets(Vec<usize>, Search, BudgetRule),
    /// Budgets in bits per step, their rule, and the bits per component
    /// each sensor chooses from (`bit_budgets`, `budget_rule`, `bits`).
    BitBudgets(Vec<usize>, BudgetRule, Vec<u32>),
    /// A budget per step, the policies that split it and the lookahead
    /// policy's horizon (`budget_schedule`, `policies`, `lookahead`): no
    /// sweep points; the schedule's rows are computed by
    /// [`crate::experiment::schedule`].
    Schedule(BudgetSchedule, Vec<Policy>, usize),
}

pub(super) fn default_modes() -> Vec<Mode> {
    vec![Mode::Online]
}

/// The quantiser of a link (`[link] quantizer`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum QuantizerKind {
    /// Real numbers are transmitted (the paper; the default).
    #[default]
    None,
    /// A uniform mid-rise quantiser without dither.
    Uniform,
    /// The uniform quantiser with subtractive dither.
    Dithered,
}

/// The largest `bits` per component (the symbol histograms have 2^bits bins).
pub const MAX_BITS: u32 = 16;
