//! A result row: one point's metrics as the CSV row of the results file
//! (built and read back here, written atomically through
//! [`crate::base::files`]), so a crash or a bad run never leaves a torn or
//! half-overwritten file.
//!
//! CSV columns, in [`COLUMNS`] order (documented in docs/outputs.md):
//! `experiment,method,mode,search,obs_dims,comp_dims,budget,`
//! `bits,bits_per_step,entropy_bits_per_step,cost_ratio,coded_bits_per_step,bound_bits_per_step,seed,rounds,steps,`
//! `loss,delay,arrival_rate,threshold,tx_rate,recon_mse,state_mse,lqr_cost,recon_mse_se,state_mse_se,lqr_cost_se,`
//! `state_mse_vs_uc,state_mse_vs_uc_se,lqr_cost_vs_uc,lqr_cost_vs_uc_se,`
//! `state_mse_median,state_mse_p90,lqr_cost_median,lqr_cost_p90,`
//! `spectral_radius,selection_state_mse,selection_lqr_cost,`
//! `diverged_rounds,seconds,best,point_id,check`.
//! Per-sensor fields are `;`-joined in sensor order; an empty field means
//! "not defined" (e.g. `lqr_cost` offline, or every round diverged, or the
//! recon MSE of a sensor that sends nothing). `*_se` are the standard errors
//! of the means over rounds. `*_vs_uc` is the paired difference to the
//! uncompressed loop with the same sensors and obs dims, per round then
//! averaged, with its standard error (empty for UC itself, offline L3, and
//! without common noise). `*_median` and `*_p90` are over the bounded
//! rounds. `spectral_radius` is that of the steady-state loop of a linear
//! row (UC, PCA, task; offline: the uncompressed loop that runs).
//! `selection_*` are the means on the selection rounds, for the rows a
//! budget search chose among. `search` is `greedy` for rows a greedy
//! allocation search evaluated. `bits` (per sensor), `bits_per_step`
//! (sum_s dim(z^s) b_s, the fixed-rate cost) and `entropy_bits_per_step`
//! (the empirical entropy of the symbols sent, per step: what an ideal
//! entropy coder of each component's marginal would spend; simulated rows
//! only) are empty when links transmit real numbers. `best` lists `metric@budget` marks: the
//! budgets for which the row is the chosen split, by that metric, on the
//! selection rounds. `loss` and `delay` are every link's packet-loss
//! probability and delay in steps on a channel that loses or delays
//! packets (a Gilbert-Elliott chain's mean loss, a random delay's longest;
//! a sensor's own `loss` overrides `loss` for its link), and
//! `arrival_rate` the fraction of each sensor's packets sent that arrived
//! within the horizon (simulated rows); all three are empty on ideal
//! links. `threshold` is event-triggered sending's innovation threshold and
//! `tx_rate` the fraction of steps at which each sensor sent (simulated
//! rows); both empty when every step sends. `cost_ratio` is the innovation
//! code's target J / J_LQG (empty for other methods), `coded_bits_per_step`
//! the length of the coded streams per step (every round's stream, sealed,
//! over rounds times steps), and `bound_bits_per_step` the rate bound at the
//! cost the row reaches (J_LQG times its L3 over the uncompressed loop's on
//! the same rounds); both empty but on innovation rows and entropy-coded
//! links (`[link] coding`).
//! `point_id` is the row's identity
//! ([`crate::experiment::plan`]); `check` is a BLAKE3 checksum of every
//! other field but `seconds`, so a row edited by hand is detected when the
//! file is read back (resume, merge).

use std::sync::Arc;

use crate::base::error::{Error, Result};
use crate::base::point::{join, Best, Exact, Metric, Point};
use crate::config::Search;
use crate::simulation::metrics::{Estimate, PerRound, PointMetrics, Quantiles};

/// The CSV header.
pub const COLUMNS: [&str; 43] = [
    "experiment",
    "method",
    "mode",
    "search",
    "obs_dims",
    "comp_dims",
    "budget",
    "bits",
    "bits_per_step",
    "entropy_bits_per_step",
    "cost_ratio",
    "coded_bits_per_step",
    "bound_bits_per_step",
    "seed",
    "rounds",
    "steps",
    "loss",
    "delay",
    "arrival_rate",
    "threshold",
    "tx_rate",
    "recon_mse",
    "state_mse",
    "lqr_cost",
    "recon_mse_se",
    "state_mse_se",
    "lqr_cost_se",
    "state_mse_vs_uc",
    "state_mse_vs_uc_se",
    "lqr_cost_vs_uc",
    "lqr_cost_vs_uc_se",
    "state_mse_median",
    "state_mse_p90",
    "lqr_cost_median",
    "lqr_cost_p90",
    "spectral_radius",
    "selection_state_mse",
    "selection_lqr_cost",
    "diverged_rounds",
    "seconds",
    "best",
    "point_id",
    "check",
];

/// The index of column `name` (a name of [`COLUMNS`]).
const fn col(name: &str) -> usize {
    let mut i = 0;
    while i < COLUMNS.len() {
        if eq(COLUMNS[i].as_bytes(), name.as_bytes()) {
            return i;
        }
        i += 1;
    }
    panic!("not a column")
}

const fn eq(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

/// Index of the `seconds` column (left out of `check`: it is the one field
/// that differs between two runs of the same point).
const SECONDS: usize = col("seconds");
/// Index of the `check` column.
const CHECK: usize = col("check");

/// Paired differences to the uncompressed loop (CSV `*_vs_uc`).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct VersusUc {
    /// L2 minus UC's L2.
    pub state_mse: Option<Estimate>,
    /// L3 minus UC's L3.
    pub lqr_cost: Option<Estimate>,
}

/// The means on the selection rounds (CSV `selection_*`).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Selection {
    /// L2 on the selection rounds.
    pub state_mse: Option<f64>,
    /// L3 on the selection rounds.
    pub lqr_cost: Option<f64>,
}

/// One evaluated point with its metrics and wall time.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PointResult {
    /// The point.
    pub point: Point,
    /// Its error levels.
    pub metrics: PointMetrics,
    /// Wall time of its evaluation (test and selection rounds; fitting is reported separately).
    pub seconds: f64,
    /// The budgets (and metrics) for which it is the chosen split.
    pub best: Vec<Best>,
    /// The allocation search that found it (CSV `search`: `greedy`, `local`;
    /// `None` for a sweep point).
    pub search: Option<Search>,
    /// Predicted points: the loop's stability and stationary levels
    /// (manifest only; not kept when a row is read back from a CSV).
    pub outlook: Option<crate::simulation::predict::Outlook>,
    /// Paired differences to the uncompressed loop.
    pub vs_uc: VersusUc,
    /// Spectral radius of the steady-state loop (linear rows).
    pub spectral_radius: Option<f64>,
    /// Means on the selection rounds (rows a budget search chose among).
    pub selection: Option<Selection>,
    /// L2 and L3 of every test round (not kept when a row is read back).
    #[serde(skip)]
    pub per_round: Option<Arc<PerRound>>,
    /// Quantised, simulated rows: the empirical entropy of the symbols
    /// sent, bits per step (CSV `entropy_bits_per_step`).
    pub entropy_bits_per_step: Option<f64>,
    /// Simulated rows behind lossy or late links: per sensor, the fraction
    /// of its packets that arrived within the horizon (CSV `arrival_rate`;
    /// `None` for a sensor that sends nothing).
    pub arrival_rate: Option<Vec<Option<f64>>>,
    /// Simulated rows of event-triggered sending: per sensor, the fraction
    /// of steps at which it sent (CSV `tx_rate`).
    pub tx_rate: Option<Vec<Option<f64>>>,
    /// Innovation rows and entropy-coded links: the coded streams' bits per
    /// step (CSV `coded_bits_per_step`).
    pub coded_bits_per_step: Option<f64>,
    /// Innovation rows and entropy-coded links: the rate bound at the cost
    /// reached (CSV `bound_bits_per_step`).
    pub bound_bits_per_step: Option<f64>,
}

impl PointResult {
    /// A result with nothing but its point, metrics and wall time.
    pub fn new(point: Point, metrics: PointMetrics, seconds: f64) -> Self {
        PointResult {
            point,
            metrics,
            seconds,
            best: Vec::new(),
            search: None,
            outlook: None,
            vs_uc: VersusUc::default(),
            spectral_radius: None,
            selection: None,
            per_round: None,
            entropy_bits_per_step: None,
            arrival_rate: None,
            tx_rate: None,
            coded_bits_per_step: None,
            bound_bits_per_step: None,
        }
    }

    /// The mean of `metric` on the test rounds, if defined (not every round
    /// diverged; L3 online only).
    pub fn value(&self, metric: Metric) -> Option<f64> {
        match metric {
            Metric::LqrCost => self.metrics.lqr_cost,
            Metric::StateMse => self.metrics.state_mse,
        }
        .map(|e| e.mean)
    }

    /// The value a choice among splits is made on: the mean on the
    /// selection rounds when the row has them, else on the test rounds.
    pub fn selection_value(&self, metric: Metric) -> Option<f64> {
        match &self.selection {
            Some(s) => match metric {
                Metric::LqrCost => s.lqr_cost,
                Metric::StateMse => s.state_mse,
            },
            None => self.value(metric),
        }
    }

    /// True when the row is the chosen split of some budget by `metric`.
    pub fn is_best_by(&self, metric: Metric) -> bool {
        self.best.iter().any(|b| b.metric == metric)
    }
}

fn fmt_opt(e: Option<Estimate>, part: fn(&Estimate) -> f64) -> String {
    // `Display` of an f64 is the shortest text that parses back to the same
    // bits: rows read back (resume, merge) carry exactly the computed values.
    e.map(|e| part(&e).to_string()).unwrap_or_default()
}

fn fmt_f64(v: Option<f64>) -> String {
    v.map(|v| v.to_string()).unwrap_or_default()
}

/// The `bits_per_step` field of a point: empty when unquantised.
fn fmt_bits_per_step(p: &Point) -> String {
    p.bits_per_step().map(|b| b.to_string()).unwrap_or_default()
}

fn mean(e: &Estimate) -> f64 {
    e.mean
}

fn std_err(e: &Estimate) -> f64 {
    e.std_err
}

/// The per-sensor recon field: empty when no sensor has one.
fn fmt_recon(recon: &[Option<Estimate>], part: fn(&Estimate) -> f64) -> String {
    let fields: Vec<String> = recon.iter().map(|e| fmt_opt(*e, part)).collect();
    if fields.iter().all(|s| s.is_empty()) {
        String::new()
    } else {
        fields.join(";")
    }
}

/// The columns hashed only when given: the channel columns (`loss`,
/// `delay`, `arrival_rate`, `threshold`, `tx_rate`), then the innovation
/// code's (`cost_ratio`, `coded_bits_per_step`, `bound_bits_per_step`).
const OPTIONAL: [usize; 8] = [
    col("loss"),
    col("delay"),
    col("arrival_rate"),
    col("threshold"),
    col("tx_rate"),
    col("cost_ratio"),
    col("coded_bits_per_step"),
    col("bound_bits_per_step"),
];

/// The checksum of a row's fields, `seconds` and `check` left out. Each
/// field is hashed with its index among the other columns, the optional
/// columns numbered after them, in [`OPTIONAL`] order, and left out when
/// empty, so that a row without them has the checksum of a file without
/// those columns.
fn row_check(fields: &[String]) -> String {
    let mut h = blake3::Hasher::new();
    let mut index = 0u64;
    let mut channel = Vec::new();
    for (i, f) in fields.iter().enumerate() {
        if let Some(k) = OPTIONAL.iter().position(|&c| c == i) {
            if !f.is_empty() {
                channel.push(((COLUMNS.len() - OPTIONAL.len() + k) as u64, f));
            }
            continue;
        }
        if i != SECONDS && i != CHECK {
            h.update(&index.to_le_bytes());
            h.update(&(f.len() as u64).to_le_bytes());
            h.update(f.as_bytes());
        }
        index += 1;
    }
    for (i, f) in channel {
        h.update(&i.to_le_bytes());
        h.update(&(f.len() as u64).to_le_bytes());
        h.update(f.as_bytes());
    }
    h.finalize().to_hex()[..16].to_string()
}

/// A per-sensor rate column: `;`-joined, an empty entry for a sensor that
/// sends nothing, an empty field when the row has none.
fn per_sensor(rates: Option<&[Option<f64>]>) -> String {
    rates.map_or(String::new(), |a| {
        a.iter()
            .map(|v| v.map_or(String::new(), |v| v.to_string()))
            .collect::<Vec<_>>()
            .join(";")
    })
}

/// The fields every row of an experiment shares.
#[derive(Clone, Debug, PartialEq)]
pub struct RowContext {
    /// Experiment name.
    pub experiment: String,
    /// Run seed.
    pub seed: u64,
    /// Test rounds per point.
    pub rounds: usize,
    /// Steps per round.
    pub steps: usize,
}

impl RowContext {
    /// The context of the rows of the (resolved) config `raw`.
    pub fn of(raw: &crate::config::RawConfig) -> Self {
        RowContext {
            experiment: raw.name.clone(),
            seed: raw.seed,
            rounds: raw.simulation.test_rounds,
            steps: raw.simulation.steps,
        }
    }
}

/// The CSV fields of one result whose identity is `id`.
pub fn csv_record(ctx: &RowContext, r: &PointResult, id: &str) -> Vec<String> {
    let m = &r.metrics;
    let q = |q: Option<Quantiles>, part: fn(&Quantiles) -> f64| fmt_f64(q.as_ref().map(part));
    let sel = r.selection.unwrap_or_default();
    let mut fields = vec![
        ctx.experiment.clone(),
        r.point.method.name().to_string(),
        r.point.mode.name().to_string(),
        r.search.map_or("", Search::name).to_string(),
        join(&r.point.obs_dims),
        join(&r.point.comp_dims),
        r.point.budget().to_string(),
        join(&r.point.bits),
        fmt_bits_per_step(&r.point),
        fmt_f64(r.entropy_bits_per_step),
        r.point.cost_ratio.map_or(String::new(), |c| c.get().to_string()),
        fmt_f64(r.coded_bits_per_step),
        fmt_f64(r.bound_bits_per_step),
        ctx.seed.to_string(),
        ctx.rounds.to_string(),
        ctx.steps.to_string(),
        r.point.loss.map_or(String::new(), |p| p.get().to_string()),
        r.point.delay.map_or(String::new(), |d| d.to_string()),
        per_sensor(r.arrival_rate.as_deref()),
        r.point.threshold.map_or(String::new(), |d| d.get().to_string()),
        per_sensor(r.tx_rate.as_deref()),
        fmt_recon(&m.recon_mse, mean),
        fmt_opt(m.state_mse, mean),
        fmt_opt(m.lqr_cost, mean),
        fmt_recon(&m.recon_mse, std_err),
        fmt_opt(m.state_mse, std_err),
        fmt_opt(m.lqr_cost, std_err),
        fmt_opt(r.vs_uc.state_mse, mean),
        fmt_opt(r.vs_uc.state_mse, std_err),
        fmt_opt(r.vs_uc.lqr_cost, mean),
        fmt_opt(r.vs_uc.lqr_cost, std_err),
        q(m.state_mse_quantiles, |q| q.median),
        q(m.state_mse_quantiles, |q| q.p90),
        q(m.lqr_cost_quantiles, |q| q.median),
        q(m.lqr_cost_quantiles, |q| q.p90),
        fmt_f64(r.spectral_radius),
        if r.selection.is_some() {
            fmt_f64(sel.state_mse)
        } else {
            String::new()
        },
        if r.selection.is_some() {
            fmt_f64(sel.lqr_cost)
        } else {
            String::new()
        },
        m.diverged_rounds.to_string(),
        format!("{:.3}", r.seconds),
        join(&r.best),
        id.to_string(),
        String::new(),
    ];
    debug_assert_eq!(fields.len(), COLUMNS.len());
    fields[CHECK] = row_check(&fields);
    fields
}

/// A row read back from a results file.
#[derive(Clone, Debug)]
pub struct ParsedRow {
    /// The result it records.
    pub result: PointResult,
    /// Its `point_id`.
    pub id: String,
    /// Its `experiment`, `seed`, `rounds`, `steps` fields.
    pub context: RowContext,
}

/// Reads one CSV row (fields in [`COLUMNS`] order). The error says what is
/// wrong, for a message naming the file and line.
pub fn parse_record(fields: &[String]) -> std::result::Result<ParsedRow, String> {
    if fields.len() != COLUMNS.len() {
        return Err(format!("has {} fields, expected {}", fields.len(), COLUMNS.len()));
    }
    if row_check(fields) != fields[CHECK] {
        return Err("its check does not match its fields (edited by hand?)".into());
    }
    let f = |name: &str| fields[col(name)].as_str();
    let bad = |name: &str| format!("{name} `{}` does not parse", f(name));
    let num = |name: &str| f(name).parse::<usize>().map_err(|_| bad(name));
    let dims = |name: &str| -> std::result::Result<Vec<usize>, String> {
        f(name)
            .split(';')
            .map(|d| d.parse::<usize>().map_err(|_| bad(name)))
            .collect()
    };
    let float = |name: &str, text: &str| text.parse::<f64>().map_err(|_| bad(name));
    let opt = |name: &str| -> std::result::Result<Option<f64>, String> {
        if f(name).is_empty() {
            Ok(None)
        } else {
            float(name, f(name)).map(Some)
        }
    };
    let estimate = |mn: &str, sn: &str, m: &str, s: &str| -> std::result::Result<Option<Estimate>, String> {
        match (m.is_empty(), s.is_empty()) {
            (true, true) => Ok(None),
            (false, false) => Ok(Some(Estimate {
                mean: float(mn, m)?,
                std_err: float(sn, s)?,
            })),
            _ => Err(format!("{mn} and {sn} disagree on being defined")),
        }
    };
    let pair = |mn: &str, sn: &str| estimate(mn, sn, f(mn), f(sn));
    let quantiles = |a: &str, b: &str| -> std::result::Result<Option<Quantiles>, String> {
        match (opt(a)?, opt(b)?) {
            (None, None) => Ok(None),
            (Some(median), Some(p90)) => Ok(Some(Quantiles { median, p90 })),
            _ => Err(format!("{a} and {b} disagree on being defined")),
        }
    };
    let obs_dims = dims("obs_dims")?;
    let comp_dims = dims("comp_dims")?;
    if comp_dims.len() != obs_dims.len() {
        return Err("obs_dims and comp_dims have different sensor counts".into());
    }
    let sensors = obs_dims.len();
    let split = |name: &str| -> std::result::Result<Vec<String>, String> {
        if f(name).is_empty() {
            return Ok(vec![String::new(); sensors]);
        }
        let parts: Vec<String> = f(name).split(';').map(str::to_string).collect();
        if parts.len() != sensors {
            return Err(format!("{name} has {} entries for {sensors} sensors", parts.len()));
        }
        Ok(parts)
    };
    let (recon_m, recon_s) = (split("recon_mse")?, split("recon_mse_se")?);
    let recon_mse = recon_m
        .iter()
        .zip(&recon_s)
        .map(|(m, s)| estimate("recon_mse", "recon_mse_se", m, s))
        .collect::<std::result::Result<Vec<_>, _>>()?;
    let bits: Vec<u32> = if f("bits").is_empty() {
        Vec::new()
    } else {
        f("bits")
            .split(';')
            .map(|b| b.parse::<u32>().map_err(|_| bad("bits")))
            .collect::<std::result::Result<_, _>>()?
    };
    if !bits.is_empty() && bits.len() != sensors {
        return Err(format!("bits has {} entries for {sensors} sensors", bits.len()));
    }
    let loss = opt("loss")?;
    if loss.is_some_and(|p| !(0.0..1.0).contains(&p)) {
        return Err(bad("loss"));
    }
    let delay = match f("delay") {
        "" => None,
        d => Some(d.parse::<usize>().map_err(|_| bad("delay"))?),
    };
    if loss.is_some() != delay.is_some() {
        return Err("loss and delay disagree on being defined".into());
    }
    let rates = |name: &str| -> std::result::Result<Option<Vec<Option<f64>>>, String> {
        let parsed = match f(name) {
            "" => None,
            a => Some(
                a.split(';')
                    .map(|v| {
                        if v.is_empty() {
                            Ok(None)
                        } else {
                            float(name, v).map(Some)
                        }
                    })
                    .collect::<std::result::Result<Vec<Option<f64>>, _>>()?,
            ),
        };
        if parsed.as_ref().is_some_and(|a| a.len() != sensors) {
            return Err(format!("{name} has entries for other than {sensors} sensors"));
        }
        Ok(parsed)
    };
    let (arrival_rate, tx_rate) = (rates("arrival_rate")?, rates("tx_rate")?);
    let threshold = opt("threshold")?;
    if threshold.is_some_and(|d| d <= 0.0) {
        return Err(bad("threshold"));
    }
    let cost_ratio = opt("cost_ratio")?;
    if cost_ratio.is_some_and(|r| r <= 1.0) {
        return Err(bad("cost_ratio"));
    }
    let point = Point {
        method: f("method").parse().map_err(|_| bad("method"))?,
        mode: crate::base::point::Mode::parse(f("mode")).ok_or_else(|| bad("mode"))?,
        obs_dims,
        comp_dims,
        bits,
        loss: loss.map(Exact::from),
        delay,
        threshold: threshold.map(Exact::from),
        cost_ratio: cost_ratio.map(Exact::from),
    };
    let total = point.comp_dims.iter().try_fold(0usize, |a, &k| a.checked_add(k));
    if total != Some(num("budget")?) {
        return Err("budget is not the sum of comp_dims".into());
    }
    if fmt_bits_per_step(&point) != f("bits_per_step") {
        return Err("bits_per_step is not the sum of comp_dims times bits".into());
    }
    let search = match f("search") {
        "" => None,
        "greedy" => Some(Search::Greedy),
        "local" => Some(Search::Local),
        "predicted" => Some(Search::Predicted),
        _ => return Err(bad("search")),
    };
    let best = if f("best").is_empty() {
        Vec::new()
    } else {
        f("best")
            .split(';')
            .map(|b| Best::parse(b).ok_or_else(|| bad("best")))
            .collect::<std::result::Result<Vec<_>, _>>()?
    };
    let (sel_l2, sel_l3) = (opt("selection_state_mse")?, opt("selection_lqr_cost")?);
    let metrics = PointMetrics {
        recon_mse,
        state_mse: pair("state_mse", "state_mse_se")?,
        lqr_cost: pair("lqr_cost", "lqr_cost_se")?,
        diverged_rounds: num("diverged_rounds")?,
        state_mse_quantiles: quantiles("state_mse_median", "state_mse_p90")?,
        lqr_cost_quantiles: quantiles("lqr_cost_median", "lqr_cost_p90")?,
        // Not a CSV column: the manifest has it for the rows this run computed.
        lost_track_rounds: None,
    };
    Ok(ParsedRow {
        result: PointResult {
            best,
            search,
            vs_uc: VersusUc {
                state_mse: pair("state_mse_vs_uc", "state_mse_vs_uc_se")?,
                lqr_cost: pair("lqr_cost_vs_uc", "lqr_cost_vs_uc_se")?,
            },
            spectral_radius: opt("spectral_radius")?,
            entropy_bits_per_step: opt("entropy_bits_per_step")?,
            arrival_rate,
            tx_rate,
            coded_bits_per_step: opt("coded_bits_per_step")?,
            bound_bits_per_step: opt("bound_bits_per_step")?,
            selection: (sel_l2.is_some() || sel_l3.is_some()).then_some(Selection {
                state_mse: sel_l2,
                lqr_cost: sel_l3,
            }),
            ..PointResult::new(point, metrics, float("seconds", f("seconds"))?)
        },
        id: f("point_id").to_string(),
        context: RowContext {
            experiment: f("experiment").to_string(),
            seed: f("seed").parse().map_err(|_| bad("seed"))?,
            rounds: num("rounds")?,
            steps: num("steps")?,
        },
    })
}

/// Every row of the results file `path`, each parsed and checked
/// ([`parse_record`]); errors name the file and line.
pub fn read(path: &std::path::Path) -> Result<Vec<PointResult>> {
    let bad = |msg: String| Error::io(path, "cannot read results", std::io::Error::other(msg));
    let mut reader = csv::Reader::from_path(path).map_err(|e| bad(e.to_string()))?;
    let mut rows = Vec::new();
    for rec in reader.records() {
        let rec = rec.map_err(|e| bad(e.to_string()))?;
        let fields: Vec<String> = rec.iter().map(str::to_string).collect();
        let line = rec.position().map_or(0, |p| p.line());
        rows.push(
            parse_record(&fields)
                .map_err(|why| bad(format!("line {line}: {why}")))?
                .result,
        );
    }
    Ok(rows)
}

/// The whole CSV file as bytes.
pub fn csv_bytes(records: &[Vec<String>]) -> Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(COLUMNS).map_err(|e| Error::encoding("CSV", e))?;
    for r in records {
        w.write_record(r).map_err(|e| Error::encoding("CSV", e))?;
    }
    w.into_inner().map_err(|e| Error::encoding("CSV", e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::point::Method;
    use crate::base::point::Mode;

    #[test]
    fn record_follows_the_documented_columns() {
        let e = |mean, std_err| Some(Estimate { mean, std_err });
        let r = PointResult {
            best: vec![Best::of(Metric::StateMse, 6)],
            vs_uc: VersusUc {
                state_mse: e(0.25, 0.05),
                lqr_cost: None,
            },
            spectral_radius: Some(0.5),
            entropy_bits_per_step: Some(30.5),
            selection: Some(Selection {
                state_mse: Some(1.75),
                lqr_cost: None,
            }),
            ..PointResult::new(
                Point {
                    method: Method::Pca,
                    mode: Mode::Offline,
                    obs_dims: vec![20, 20],
                    comp_dims: vec![4, 2],
                    bits: vec![8, 3],
                    loss: None,
                    delay: None,
                    threshold: None,
                    cost_ratio: None,
                },
                PointMetrics {
                    recon_mse: vec![e(0.5, 0.0), e(1.25, 0.0)],
                    state_mse: e(1.5, 0.1),
                    lqr_cost: None,
                    diverged_rounds: 0,
                    state_mse_quantiles: Some(Quantiles { median: 1.0, p90: 2.5 }),
                    lqr_cost_quantiles: None,
                    lost_track_rounds: None,
                },
                0.1234,
            )
        };
        let ctx = RowContext {
            experiment: "e".into(),
            seed: 7,
            rounds: 10,
            steps: 20,
        };
        let rec = csv_record(&ctx, &r, "00ff");
        assert_eq!(rec.len(), COLUMNS.len());
        let check = rec[CHECK].clone();
        assert_eq!(
            rec.join(","),
            format!(
                "e,pca,offline,,20;20,4;2,6,8;3,38,30.5,,,,7,10,20,,,,,,0.5;1.25,1.5,,0;0,0.1,,0.25,0.05,,,1,2.5,,,0.5,\
                 1.75,,0,0.123,state_mse@6,00ff,{check}"
            )
        );
        let bytes = csv_bytes(std::slice::from_ref(&rec)).unwrap();
        let text = String::from_utf8(bytes).unwrap();
        assert!(text.starts_with("experiment,method,mode,search,obs_dims,comp_dims,budget,bits,bits_per_step,"));
        assert_eq!(COLUMNS[SECONDS], "seconds");
        assert_eq!(COLUMNS[CHECK], "check");

        // Read back: the same result; any edited field but `seconds` is caught.
        let back = parse_record(&rec).unwrap();
        assert_eq!(back.result.point, r.point);
        assert_eq!(back.result.metrics, r.metrics);
        assert_eq!(back.result.best, r.best);
        assert_eq!(back.result.vs_uc, r.vs_uc);
        assert_eq!(back.result.spectral_radius, r.spectral_radius);
        assert_eq!(back.result.selection, r.selection);
        assert_eq!(back.result.entropy_bits_per_step, r.entropy_bits_per_step);
        assert_eq!(back.id, "00ff");
        assert_eq!(back.context, ctx);
        let mut slower = rec.clone();
        slower[SECONDS] = "9.000".into();
        assert!(parse_record(&slower).is_ok());
        for i in (0..COLUMNS.len()).filter(|&i| i != SECONDS) {
            let mut edited = rec.clone();
            edited[i].push('1');
            assert!(parse_record(&edited).is_err(), "edit of {} not caught", COLUMNS[i]);
        }

        // Behind a lossy link: the channel columns round-trip, and are part
        // of the check; an ideal row's check is the one it had without them.
        let lossy = PointResult {
            point: Point {
                loss: Some(Exact::from(0.25)),
                delay: Some(2),
                ..r.point.clone()
            },
            arrival_rate: Some(vec![Some(0.75), None]),
            ..r.clone()
        };
        let rec = csv_record(&ctx, &lossy, "00ff");
        let at = |name: &str| rec[col(name)].as_str();
        assert_eq!((at("loss"), at("delay"), at("arrival_rate")), ("0.25", "2", "0.75;"));
        let back = parse_record(&rec).unwrap();
        assert_eq!(back.result.point, lossy.point);
        assert_eq!(back.result.arrival_rate, lossy.arrival_rate);
        let mut edited = rec.clone();
        edited[col("arrival_rate")] = "0.5;".into();
        assert!(parse_record(&edited).is_err(), "an edited arrival rate is caught");
        // The checksum of the layout without channel columns (each field
        // hashed with its index there): an ideal row's check is unchanged.
        let ideal = csv_record(&ctx, &r, "00ff");
        let legacy: Vec<&String> = ideal
            .iter()
            .enumerate()
            .filter(|(i, _)| !OPTIONAL.contains(i))
            .map(|(_, f)| f)
            .collect();
        let (seconds, checked) = (SECONDS - OPTIONAL.len(), CHECK - OPTIONAL.len());
        let mut h = blake3::Hasher::new();
        for (i, f) in legacy
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != seconds && *i != checked)
        {
            h.update(&(i as u64).to_le_bytes());
            h.update(&(f.len() as u64).to_le_bytes());
            h.update(f.as_bytes());
        }
        assert_eq!(check, h.finalize().to_hex()[..16], "an ideal row's check");
    }
}
