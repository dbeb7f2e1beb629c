//! The rate in bits: from the rows of a quantised sweep
//! (`configs/beyond/bits.toml`) and the bound of the same plant and sensor
//! (`isac bound`), how many bits per step each scheme needs to come within
//! 5% (and 1%) of the unquantised loop, fixed-rate and entropy-coded, and
//! how far that is from the information-theoretic limit.
//!
//! A scheme is a method of one run: Fig. 3's quantised sweep (`bits.json`)
//! and the autoencoders trained with the quantiser in the loop
//! (`bits_ae_noise.json`, `bits_ae_straight.json`) are schemes of their
//! own, named by [`scheme_name`].
//!
//! Like with like: the bound is a stationary cost, so it is compared with
//! the predictor's stationary L3 of each linear scheme (`outlook`); the
//! simulated rows (finite horizon, from x_0) are compared with the
//! unquantised UC loop on the same rounds (`lqr_cost_vs_uc`).
//!
//! Coded rows (`[link] coding = "entropy"`, `configs/beyond/bits_coded.toml`,
//! and the innovation code, `configs/beyond/innovation.toml`) carry the
//! bound at the cost they reach, so [`CodedTable`] gives each scheme's gap
//! to the limit in bits per step.

use crate::base::point::{join, Method, Mode};
use crate::experiment::bound::BoundManifest;
use crate::experiment::row::PointResult;
use crate::output::manifest::{Manifest, PointRecord};

/// The cost ratios a scheme is measured at: within 5% and within 1%.
pub const TOLERANCES: [f64; 2] = [0.05, 0.01];

/// The cheapest row of a scheme that meets a cost target.
#[derive(Clone, Debug, PartialEq)]
pub struct Cheapest {
    /// Its rate, bits per step.
    pub bits_per_step: f64,
    /// Its comp dim and bits per component.
    pub comp_dim: usize,
    /// Bits per component.
    pub bits: u32,
}

/// What one scheme needs, at each of [`TOLERANCES`].
#[derive(Clone, Debug, PartialEq)]
pub struct SchemeRate {
    /// The scheme's name ([`scheme_name`]).
    pub name: String,
    /// The method.
    pub method: Method,
    /// Simulated: fewest fixed-rate bits per step with L3 within the tolerance of UC's.
    pub fixed: [Option<Cheapest>; 2],
    /// Simulated: fewest entropy-coded bits per step (the same rows' entropies).
    pub entropy: [Option<Cheapest>; 2],
    /// Predicted (linear schemes): fewest fixed-rate bits per step with a
    /// stationary L3 within the tolerance of J_LQG.
    pub stationary: [Option<Cheapest>; 2],
}

/// The rate table of a quantised sweep against its bound.
#[derive(Clone, Debug, PartialEq)]
pub struct RateTable {
    /// The obs dims compared.
    pub obs_dims: Vec<usize>,
    /// J_LQG, the stationary cost of the unquantised loop (the bound's).
    pub j_lqg: f64,
    /// The bound's bits per step at each tolerance.
    pub bound: [f64; 2],
    /// One entry per scheme ([`schemes`] order).
    pub schemes: Vec<SchemeRate>,
}

/// The cheapest of `rows` by `rate` among those `meets` accepts.
fn cheapest<'a>(
    rows: impl Iterator<Item = &'a PointRecord>,
    rate: impl Fn(&PointRecord) -> Option<f64>,
    meets: impl Fn(&PointRecord) -> bool,
) -> Option<Cheapest> {
    rows.filter(|r| meets(r))
        .filter_map(|r| rate(r).map(|b| (b, r)))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(b, r)| Cheapest {
            bits_per_step: b,
            comp_dim: r.point.comp_dims[0],
            bits: r.point.bits[0],
        })
}

/// Fixed-rate bits per step of a row.
pub fn fixed_rate(r: &PointRecord) -> Option<f64> {
    r.point.bits_per_step().map(|b| b as f64)
}

/// The unquantised UC loop's L3 on a simulated row's test rounds: its L3
/// minus its paired difference to UC.
pub fn uc_lqr_cost(r: &PointRecord) -> Option<f64> {
    Some(r.lqr_cost?.mean - r.vs_uc.lqr_cost?.mean)
}

/// The quantised rows of `run` at `obs_dims`, and their methods in
/// [`Method`] order.
pub fn quantised_rows<'a>(run: &'a Manifest, obs_dims: &[usize]) -> (Vec<&'a PointRecord>, Vec<Method>) {
    let rows: Vec<&PointRecord> = run
        .points
        .iter()
        .filter(|r| r.point.obs_dims == obs_dims && !r.point.bits.is_empty())
        .collect();
    let mut methods: Vec<Method> = rows.iter().map(|r| r.point.method).collect();
    methods.sort();
    methods.dedup();
    (rows, methods)
}

/// The name of `method`'s scheme in `run`: the method's, and for an
/// autoencoder trained with the link's quantiser, the training too
/// (`ae-noise`, `ae-straight-through`).
pub fn scheme_name(run: &Manifest, method: Method) -> String {
    let training = run.provenance.config.autoencoder.quantizer_training;
    if method == Method::Ae && training.trains() {
        let mode = serde_json::to_value(training).expect("serialises");
        format!("{}-{}", method.name(), mode.as_str().unwrap_or_default())
    } else {
        method.name().to_string()
    }
}

/// One scheme's quantised rows at some obs dims: its name, method and rows.
pub struct Scheme<'a> {
    /// [`scheme_name`].
    pub name: String,
    /// The method.
    pub method: Method,
    /// Its quantised rows, every mode.
    pub rows: Vec<&'a PointRecord>,
}

/// The schemes of `runs` at `obs_dims`: each run's methods in [`Method`]
/// order, the runs in the order given.
pub fn schemes<'a>(runs: &[&'a Manifest], obs_dims: &[usize]) -> Vec<Scheme<'a>> {
    let mut out = Vec::new();
    for &run in runs {
        let (rows, methods) = quantised_rows(run, obs_dims);
        for method in methods {
            out.push(Scheme {
                name: scheme_name(run, method),
                method,
                rows: rows.iter().copied().filter(|r| r.point.method == method).collect(),
            });
        }
    }
    out
}

impl RateTable {
    /// The table of the single-sensor quantised rows of `runs` (their
    /// [`schemes`]) at the bound curve of `bound` with the same obs dims
    /// (`None` when the bound has no such curve or the runs no quantised
    /// rows there).
    pub fn of(runs: &[&Manifest], bound: &BoundManifest, obs_dims: &[usize]) -> Option<RateTable> {
        let curve = bound.curves.iter().find(|c| c.obs_dims == obs_dims)?;
        let bound_bits = milestones(bound, obs_dims)?;
        let schemes = schemes(runs, obs_dims);
        if schemes.is_empty() {
            return None;
        }
        let within_uc = |r: &PointRecord, tol: f64| match (r.vs_uc.lqr_cost, uc_lqr_cost(r)) {
            (Some(d), Some(uc)) => d.mean <= tol * uc,
            _ => false,
        };
        let stationary_within = |r: &PointRecord, tol: f64| {
            r.outlook
                .as_ref()
                .and_then(|o| o.stationary.as_ref())
                .is_some_and(|s| s.lqr_cost <= (1.0 + tol) * curve.j_lqg)
        };
        let schemes = schemes
            .into_iter()
            .map(|scheme| {
                let of = |mode: Mode| scheme.rows.iter().copied().filter(move |r| r.point.mode == mode);
                let per_tol = |f: &dyn Fn(f64) -> Option<Cheapest>| [f(TOLERANCES[0]), f(TOLERANCES[1])];
                SchemeRate {
                    name: scheme.name.clone(),
                    method: scheme.method,
                    fixed: per_tol(&|t| cheapest(of(Mode::Online), fixed_rate, |r| within_uc(r, t))),
                    entropy: per_tol(&|t| cheapest(of(Mode::Online), |r| r.entropy_bits_per_step, |r| within_uc(r, t))),
                    stationary: per_tol(&|t| cheapest(of(Mode::Predicted), fixed_rate, |r| stationary_within(r, t))),
                }
            })
            .collect();
        Some(RateTable {
            obs_dims: obs_dims.to_vec(),
            j_lqg: curve.j_lqg,
            bound: bound_bits,
            schemes,
        })
    }

    /// The table as Markdown (what `isac plot` writes to `bits.md` and
    /// docs/quantised-links.md quotes): per scheme and tolerance, the fewest
    /// bits per step (with comp dim x bits) simulated fixed-rate,
    /// entropy-coded, and stationary (predicted), and the stationary rate's
    /// gap to the bound.
    pub fn markdown(&self) -> String {
        let cell = |c: &Option<Cheapest>| match c {
            Some(c) => format!("{} ({} x {})", fmt_bits(c.bits_per_step), c.comp_dim, c.bits),
            None => "not reached".to_string(),
        };
        let gap = |c: &Option<Cheapest>, bound: f64| match c {
            Some(c) => format!("{:.2}", c.bits_per_step - bound),
            None => "-".to_string(),
        };
        let mut out = String::from(
            "| scheme | within | simulated, fixed-rate | simulated, entropy-coded | stationary, fixed-rate | gap to the bound (bits) |\n\
             |---|---|---|---|---|---|\n",
        );
        for (i, tol) in TOLERANCES.iter().enumerate() {
            out += &format!(
                "| bound | {:.0}% | | | {} | 0 |\n",
                tol * 100.0,
                fmt_bits(self.bound[i])
            );
            for s in &self.schemes {
                out += &format!(
                    "| {} | {:.0}% | {} | {} | {} | {} |\n",
                    s.name,
                    tol * 100.0,
                    cell(&s.fixed[i]),
                    cell(&s.entropy[i]),
                    if s.method.is_linear() {
                        cell(&s.stationary[i])
                    } else {
                        "-".into()
                    },
                    gap(&s.stationary[i], self.bound[i])
                );
            }
        }
        out
    }
}

/// Bits per step as printed: integers as they are, others to two decimals.
fn fmt_bits(b: f64) -> String {
    if (b - b.round()).abs() < 1e-9 {
        format!("{b:.0}")
    } else {
        format!("{b:.2}")
    }
}

/// One entropy-coded row against the limit: its coded rate, the cost
/// ratio it reaches and the bound at that cost (CSV
/// `coded_bits_per_step`, `bound_bits_per_step`).
#[derive(Clone, Debug, PartialEq)]
pub struct CodedRow {
    /// The coded streams' bits per step.
    pub coded_bits_per_step: f64,
    /// Its L3 over the unquantised UC loop's on the same rounds.
    pub cost_ratio: f64,
    /// The rate bound at that cost ratio times J_LQG (`None` at or below 1).
    pub bound_bits_per_step: Option<f64>,
    /// What the row sends: `k x b` on a quantised link, the design cost
    /// ratio for the innovation code (`design 1.05`).
    pub label: String,
}

impl CodedRow {
    /// The row of `r`, when it is an online row at `obs_dims` with coded
    /// streams and a paired L3.
    pub fn of(r: &PointResult, obs_dims: &[usize]) -> Option<CodedRow> {
        if r.point.obs_dims != obs_dims || r.point.mode != Mode::Online {
            return None;
        }
        let own = r.metrics.lqr_cost?.mean;
        let uc = own - r.vs_uc.lqr_cost?.mean;
        let label = match r.point.cost_ratio {
            Some(ratio) => format!("design {}", ratio.get()),
            None => format!("{} x {}", join(&r.point.comp_dims), join(&r.point.bits)),
        };
        Some(CodedRow {
            coded_bits_per_step: r.coded_bits_per_step?,
            cost_ratio: own / uc,
            bound_bits_per_step: r.bound_bits_per_step,
            label,
        })
    }

    /// Coded minus bound, bits per step: the row's gap to the limit.
    pub fn gap(&self) -> Option<f64> {
        self.bound_bits_per_step.map(|b| self.coded_bits_per_step - b)
    }
}

/// Every method's coded rows at some obs dims, in [`Method`] order.
pub fn coded_schemes(rows: &[PointResult], obs_dims: &[usize]) -> Vec<(Method, Vec<CodedRow>)> {
    let mut methods: Vec<Method> = rows.iter().map(|r| r.point.method).collect();
    methods.sort();
    methods.dedup();
    methods
        .into_iter()
        .map(|m| {
            let coded = rows
                .iter()
                .filter(|r| r.point.method == m)
                .filter_map(|r| CodedRow::of(r, obs_dims))
                .collect();
            (m, coded)
        })
        .filter(|(_, c): &(Method, Vec<CodedRow>)| !c.is_empty())
        .collect()
}

/// The coded rates against the bound: per method, the fewest coded bits
/// per step among the rows within each of [`TOLERANCES`] of UC on the same
/// rounds, with the bound at the cost each reaches.
#[derive(Clone, Debug, PartialEq)]
pub struct CodedTable {
    /// The bound's bits per step at each tolerance.
    pub bound: [f64; 2],
    /// Per method, its cheapest coded row at each tolerance.
    pub schemes: Vec<(Method, [Option<CodedRow>; 2])>,
}

impl CodedTable {
    /// The table of the coded rows of `rows` (any number of runs' CSV rows)
    /// at the bound curve of `bound` with the same obs dims (`None` when the
    /// bound has no such curve or no row is coded there).
    pub fn of(rows: &[PointResult], bound: &BoundManifest, obs_dims: &[usize]) -> Option<CodedTable> {
        let bound = milestones(bound, obs_dims)?;
        let cheapest = |coded: &[CodedRow], tol: f64| {
            coded
                .iter()
                .filter(|c| c.cost_ratio <= 1.0 + tol)
                .min_by(|a, b| a.coded_bits_per_step.total_cmp(&b.coded_bits_per_step))
                .cloned()
        };
        let schemes: Vec<_> = coded_schemes(rows, obs_dims)
            .into_iter()
            .map(|(m, coded)| (m, [cheapest(&coded, TOLERANCES[0]), cheapest(&coded, TOLERANCES[1])]))
            .collect();
        (!schemes.is_empty()).then_some(CodedTable { bound, schemes })
    }

    /// The table as Markdown (the second table of `bits.md`): per method
    /// and tolerance, the cheapest coded row, the cost ratio it reaches,
    /// the bound there and the gap.
    pub fn markdown(&self) -> String {
        let mut out = String::from(
            "| scheme | within | coded, bits per step | sends | cost ratio reached | bound at that cost | gap (bits) |\n\
             |---|---|---|---|---|---|---|\n",
        );
        let opt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.2}"));
        for (i, tol) in TOLERANCES.iter().enumerate() {
            out += &format!(
                "| bound | {:.0}% | {} | | {:.2} | | 0 |\n",
                tol * 100.0,
                fmt_bits(self.bound[i]),
                1.0 + tol
            );
            for (method, rows) in &self.schemes {
                out += &match &rows[i] {
                    Some(c) => format!(
                        "| {} | {:.0}% | {:.2} | {} | {:.4} | {} | {} |\n",
                        method.name(),
                        tol * 100.0,
                        c.coded_bits_per_step,
                        c.label,
                        c.cost_ratio,
                        opt(c.bound_bits_per_step),
                        opt(c.gap())
                    ),
                    None => format!("| {} | {:.0}% | not reached | | | | |\n", method.name(), tol * 100.0),
                };
            }
        }
        out
    }
}

/// The bound's bits per step at each of [`TOLERANCES`], on its curve at `obs_dims`.
fn milestones(bound: &BoundManifest, obs_dims: &[usize]) -> Option<[f64; 2]> {
    let curve = bound.curves.iter().find(|c| c.obs_dims == obs_dims)?;
    let at = |tol: f64| {
        curve
            .milestones
            .iter()
            .find(|m| (m.cost_ratio - (1.0 + tol)).abs() < 1e-9)
            .map(|m| m.bits_per_step)
    };
    Some([at(TOLERANCES[0])?, at(TOLERANCES[1])?])
}
