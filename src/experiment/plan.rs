//! The run plan: every unit of work of an experiment (one sweep point, or a
//! whole greedy search) with its stable identity, an estimate of its cost,
//! and, when a sweep is split over machines, the shard it belongs to.
//!
//! A point's identity (`point_id`) is a BLAKE3 hash of the resolved config
//! (everything but its `name` and `[sweep]` lists, which decide which points
//! run, not what a point's row is), the isac version, and the point's
//! coordinates (method, mode, obs dims, comp dims, and whether a greedy
//! search found it). Its row depends on nothing else: not on the order,
//! shard or thread count it runs in, so shards merge into exactly the rows
//! of an unsharded run and a resumed run into those of an uninterrupted one.

use std::collections::{BTreeSet, HashMap};

use serde::{Deserialize, Serialize};

use crate::base::error::{Error, Result};
use crate::base::point::{bits_label, join, Method, Mode, Point};
use crate::compress::autoencoder;
use crate::config::points::{self, AllocationSearch};
use crate::config::{Experiment, Search};
use crate::experiment::fit::FitKey;
use crate::random::streams::{self, Purpose};

/// Splits per budget that a predicted search simulates.
pub const CONFIRMED: usize = 3;

/// Version of the row identity; bumped whenever what a row means changes.
pub const ROW_FORMAT: u32 = 2;

/// One unit of work: a point, or a greedy search (its rows are found one
/// budget after another, so it runs as one piece).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", tag = "kind")]
pub enum Unit {
    /// One sweep point.
    Point {
        /// The point.
        point: Point,
        /// Its identity.
        id: String,
        /// Indices of the budget groups it competes in for `best` (under
        /// `at-most` a split competes at its own budget and every larger one).
        #[serde(skip_serializing_if = "Vec::is_empty", default)]
        groups: Vec<usize>,
    },
    /// An allocation search, greedy or local (`kind` in the manifest is
    /// `greedy` for both, as before local searches existed; the search's
    /// own `kind` tells them apart).
    Greedy {
        /// The search.
        search: AllocationSearch,
    },
}

impl Unit {
    /// The compressors this unit needs fitted, in order, without repeats:
    /// a point's fitted sensors, or a greedy search's every (sensor, comp
    /// dim) it may reach; an autoencoder per bits value when `exp` trains
    /// it with the link's quantiser. The cost model and the fitting both use this.
    pub fn fits(&self, exp: &Experiment) -> Vec<FitKey> {
        let training = exp.raw.autoencoder.quantizer_training;
        let key = |obs: &[usize], sensor: usize, method: Method, comp_dim: usize, bits: &[u32]| {
            FitKey::new(obs, sensor, method, comp_dim, bits, training)
        };
        match self {
            Unit::Point { point: p, .. } if p.method.is_fitted() => p
                .comp_dims
                .iter()
                .enumerate()
                .filter(|(_, &k)| k > 0)
                .map(|(s, &k)| key(&p.obs_dims, s, p.method, k, &p.bits))
                .collect(),
            Unit::Greedy { search: g } if g.method.is_fitted() => (0..g.obs_dims.len())
                .flat_map(|s| (1..=g.most().min(g.obs_dims[s])).map(move |k| key(&g.obs_dims, s, g.method, k, &g.bits)))
                .collect(),
            Unit::Point { .. } | Unit::Greedy { .. } => Vec::new(),
        }
    }

    /// The obs dims of a unit whose links are quantised: its quantisers are
    /// fitted on that sensor set's training recording, whatever the method.
    pub fn quantised(&self) -> Option<&[usize]> {
        match self {
            Unit::Point { point: p, .. } => (!p.bits.is_empty()).then_some(&p.obs_dims[..]),
            Unit::Greedy { search: g } => (!g.bits.is_empty()).then_some(&g.obs_dims[..]),
        }
    }

    /// The sensor sets whose training recordings this unit needs, without
    /// repeats: those of its fits, and its own when it is quantised.
    pub fn recordings(&self, exp: &Experiment) -> Vec<Vec<usize>> {
        let mut out: Vec<Vec<usize>> = self.fits(exp).into_iter().map(|k| k.obs_dims).collect();
        out.extend(self.quantised().map(<[usize]>::to_vec));
        out.sort();
        out.dedup();
        out
    }

    /// A short label, e.g. `pca online obs=20 comp=4` or `greedy pca online obs=20;20`.
    pub fn label(&self) -> String {
        match self {
            Unit::Point { point, .. } => point.label(),
            Unit::Greedy { search } => format!(
                "{} {} {} obs={} budgets={}{}",
                search.kind.name(),
                search.method.name(),
                search.mode.name(),
                join(&search.obs_dims),
                join(&search.budgets),
                bits_label(&search.bits)
            ),
        }
    }
}

/// Everything the rows of an experiment depend on, and its units in sweep order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// The isac version whose rows these are.
    pub isac_version: String,
    /// BLAKE3 of the resolved config without `name` and `[sweep]` (hex).
    pub fingerprint: String,
    /// Units, points first (in sweep order), then greedy searches.
    pub units: Vec<Unit>,
    /// The budget of every budget group (indexed as a unit's `groups`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub group_budgets: Vec<usize>,
    /// Per budget group, whether its budget counts bits per step
    /// (`[sweep] bit_budgets`); absent when none does.
    #[serde(default, skip_serializing_if = "no_bits")]
    pub group_in_bits: Vec<bool>,
    /// Estimated cost of each unit on its own (arbitrary units, ~flops).
    pub costs: Vec<f64>,
}

/// A resource several units may share: a training recording (obs dims of
/// the sensor set) or a fitted compressor.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
enum Resource {
    Recording(Vec<usize>),
    Fit(FitKey),
}

/// True when no budget group counts bits (the field is then left out).
fn no_bits(v: &[bool]) -> bool {
    !v.contains(&true)
}

/// Flop-equivalents of one standard normal draw (the loop's main cost).
const NORMAL_DRAW: f64 = 30.0;
/// Flop-equivalents of the per-step work that does not scale with the sensors.
const STEP_BASE: f64 = 200.0;

/// Cost model of an experiment: per-step cost of links, and of fits.
struct CostModel<'a> {
    exp: &'a Experiment,
}

impl CostModel<'_> {
    /// One step of one link: the noise draws, y = Cx, the gain, and the compressor.
    fn link(&self, o: usize, k: usize, method: Method) -> f64 {
        let base = o as f64 * (NORMAL_DRAW + 4.0 * self.exp.nx() as f64);
        base + match method {
            Method::Uc => 0.0,
            Method::Pca => 4.0 * (o * k) as f64,
            Method::Task => 4.0 * (o * k) as f64,
            // The sensor's own filter, the coded directions and the fusion centre's update.
            Method::Innovation | Method::InnovationPerSensor => 4.0 * (o * self.exp.nx()) as f64,
            Method::Ae => autoencoder::forward_flops(o, k, &self.exp.raw.autoencoder.hidden),
        }
    }

    /// Evaluating a point on the test rounds, and on the selection rounds
    /// when `selecting` (or predicting it: a few small matrix products per step).
    fn evaluate(&self, p: &Point, selecting: bool) -> f64 {
        let sim = self.exp.simulation();
        // The task encoder's design: ~600 filter runs over the horizon per sending sensor.
        let design = if p.method == Method::Task {
            let sending = p.comp_dims.iter().filter(|&&k| k > 0).count();
            sending as f64 * 600.0 * sim.steps as f64 * 500.0
        } else {
            0.0
        };
        if p.mode == Mode::Predicted {
            let m: usize = p.obs_dims.iter().sum();
            return design + sim.steps as f64 * (4.0 * (m * m) as f64 + 2000.0);
        }
        let per_step: f64 = STEP_BASE
            + p.obs_dims
                .iter()
                .zip(&p.comp_dims)
                .filter(|(_, &k)| k > 0)
                .map(|(&o, &k)| self.link(o, k, p.method))
                .sum::<f64>();
        let rounds = sim.test_rounds + if selecting { sim.selection_rounds() } else { 0 };
        design + (rounds * sim.steps) as f64 * per_step
    }

    /// A unit's own work: the points it evaluates (a greedy search: at
    /// most one per sensor per budget step).
    fn own(&self, unit: &Unit) -> f64 {
        match unit {
            Unit::Point { point, groups, .. } => self.evaluate(point, !groups.is_empty()),
            Unit::Greedy { search } => search_evaluations(search).iter().map(|p| self.evaluate(p, true)).sum(),
        }
    }

    /// A unit's work on its own: its evaluations and every resource it needs.
    fn unit(&self, unit: &Unit) -> f64 {
        self.own(unit) + resources(unit, self.exp).iter().map(|r| self.resource(r)).sum::<f64>()
    }

    fn resource(&self, r: &Resource) -> f64 {
        let sim = self.exp.simulation();
        let samples = (sim.train_rounds * sim.steps) as f64;
        match r {
            Resource::Recording(obs) => {
                samples * (STEP_BASE + obs.iter().map(|&o| self.link(o, 0, Method::Uc)).sum::<f64>())
            }
            Resource::Fit(key) if key.method == Method::Ae => {
                let ae = &self.exp.raw.autoencoder;
                let flops = autoencoder::forward_flops(key.obs_dims[key.sensor], key.comp_dim, &ae.hidden);
                3.0 * flops * samples * (1.0 - ae.validation_fraction) * ae.epochs as f64
            }
            Resource::Fit(key) => samples * (key.obs_dims[key.sensor] * key.obs_dims[key.sensor]) as f64,
        }
    }
}

/// The shared resources a unit needs: its fits and their recordings.
fn resources(unit: &Unit, exp: &Experiment) -> Vec<Resource> {
    let mut out: BTreeSet<Resource> = unit.fits(exp).into_iter().map(Resource::Fit).collect();
    out.extend(unit.recordings(exp).into_iter().map(Resource::Recording));
    out.into_iter().collect()
}

/// Hashes `parts`, each length-prefixed, to a 32-byte digest.
fn digest(parts: &[&[u8]]) -> blake3::Hash {
    let mut h = blake3::Hasher::new();
    for p in parts {
        h.update(&(p.len() as u64).to_le_bytes());
        h.update(p);
    }
    h.finalize()
}

/// The bytes of a point's coordinates (and which allocation search found it).
fn coordinates(point: &Point, search: Option<Search>) -> Vec<u8> {
    let mut text = format!(
        "{}|{}|{}|{}|{}",
        point.method.name(),
        point.mode.name(),
        join(&point.obs_dims),
        join(&point.comp_dims),
        search.map_or("", Search::name)
    );
    // Unquantised points' identities leave bits out.
    if !point.bits.is_empty() {
        text += &format!("|bits={}", join(&point.bits));
    }
    text.into_bytes()
}

/// BLAKE3 of the resolved config without `name` and `[sweep]`.
pub fn fingerprint(exp: &Experiment) -> String {
    let mut v = serde_json::to_value(&exp.raw).expect("a config always encodes");
    if let Some(map) = v.as_object_mut() {
        map.remove("name");
        map.remove("sweep");
    }
    // serde_json's maps are sorted by key: the encoding is canonical.
    let bytes = serde_json::to_vec(&v).expect("a config always encodes");
    digest(&[b"isac-config", &bytes]).to_hex().to_string()
}

impl Plan {
    /// The plan of `exp`: its points, then its greedy searches.
    pub fn new(exp: &Experiment) -> Plan {
        let fingerprint = fingerprint(exp);
        let version = env!("CARGO_PKG_VERSION").to_string();
        let groups = points::budget_groups(exp);
        let mut groups_of: HashMap<Point, Vec<usize>> = HashMap::new();
        for (g, group) in groups.iter().enumerate() {
            for p in &group.points {
                let of = groups_of.entry(p.clone()).or_default();
                if !of.contains(&g) {
                    of.push(g);
                }
            }
        }
        let mut units: Vec<Unit> = points::points(exp)
            .into_iter()
            .map(|point| Unit::Point {
                id: row_id(&version, &fingerprint, &point, None),
                groups: groups_of.remove(&point).unwrap_or_default(),
                point,
            })
            .collect();
        units.extend(
            points::allocation_searches(exp)
                .into_iter()
                .map(|search| Unit::Greedy { search }),
        );
        let model = CostModel { exp };
        let costs = units.iter().map(|u| model.unit(u)).collect();
        Plan {
            isac_version: version,
            fingerprint,
            units,
            group_budgets: groups.iter().map(|g| g.budget).collect(),
            group_in_bits: groups.iter().map(|g| g.in_bits).collect(),
            costs,
        }
    }

    /// The mark of the chosen split of budget group `g` by `metric`.
    pub fn group_mark(&self, g: usize, metric: crate::base::point::Metric) -> crate::base::point::Best {
        crate::base::point::Best {
            metric,
            budget: self.group_budgets[g],
            in_bits: self.group_in_bits.get(g).copied().unwrap_or(false),
        }
    }

    /// The identity of a row of this plan's config with these coordinates.
    pub fn row_id(&self, point: &Point, search: Option<Search>) -> String {
        row_id(&self.isac_version, &self.fingerprint, point, search)
    }

    /// The unit a row belongs to: a point unit by identity, a search's row
    /// by its search (kind, method, mode, obs dims).
    pub fn unit_of(&self, point: &Point, found_by: Option<Search>, id: &str) -> Option<usize> {
        self.units.iter().position(|u| match u {
            Unit::Point { id: uid, .. } => found_by.is_none() && uid == id,
            Unit::Greedy { search } => {
                // A predicted search keeps its predictions beside its simulated rows.
                let predicted = search.kind == Search::Predicted && point.mode == Mode::Predicted;
                found_by == Some(search.kind)
                    && search.method == point.method
                    && (search.mode == point.mode || predicted)
                    && search.obs_dims == point.obs_dims
                    && search.bits == point.bits
            }
        })
    }

    /// The shard (0-based) of every unit when the plan is split into `count`
    /// shards. A recording or trained model costs once per shard that needs
    /// it, so units sharing one should share a shard: units are placed
    /// longest first, each on the shard where it adds the least work (what
    /// the shard does not hold yet), least loaded first among equals, among
    /// the shards whose load would stay within 5% of the larger of the
    /// smallest reachable load and the ideal share (all the work, every
    /// resource counted once, over `count`). Deterministic.
    pub fn assign(&self, exp: &Experiment, count: usize) -> Vec<usize> {
        self.split(exp, count).0
    }

    /// [`Plan::assign`], with the estimated work of every shard (resources
    /// counted once per shard that needs them) and the number of models each trains.
    pub fn split(&self, exp: &Experiment, count: usize) -> (Vec<usize>, Vec<f64>, Vec<usize>) {
        let model = CostModel { exp };
        let count = count.max(1);
        let needs: Vec<Vec<(Resource, f64)>> = self
            .units
            .iter()
            .map(|u| {
                resources(u, exp)
                    .into_iter()
                    .map(|r| {
                        let c = model.resource(&r);
                        (r, c)
                    })
                    .collect()
            })
            .collect();
        let own: Vec<f64> = self.units.iter().map(|u| model.own(u)).collect();
        let distinct: BTreeSet<&Resource> = needs.iter().flatten().map(|(r, _)| r).collect();
        let shared_total: f64 = distinct.iter().map(|r| model.resource(r)).sum();
        let ideal = (own.iter().sum::<f64>() + shared_total) / count as f64;
        let mut order: Vec<usize> = (0..self.units.len()).collect();
        order.sort_by(|&a, &b| self.costs[b].total_cmp(&self.costs[a]).then(a.cmp(&b)));
        let mut load = vec![0.0; count];
        let mut held: Vec<BTreeSet<Resource>> = vec![BTreeSet::new(); count];
        let mut shard_of = vec![0; self.units.len()];
        for u in order {
            let added: Vec<f64> = (0..count)
                .map(|s| {
                    own[u]
                        + needs[u]
                            .iter()
                            .filter(|(r, _)| !held[s].contains(r))
                            .map(|(_, c)| c)
                            .sum::<f64>()
                })
                .collect();
            // Among the shards whose load would stay within 5% of the smallest
            // reachable one (or of the ideal share), the one it adds least to.
            let least = (0..count).map(|s| load[s] + added[s]).fold(f64::INFINITY, f64::min);
            let room = 1.05 * least.max(ideal);
            let best = (0..count)
                .filter(|&s| load[s] + added[s] <= room)
                .min_by(|&a, &b| {
                    added[a]
                        .total_cmp(&added[b])
                        .then(load[a].total_cmp(&load[b]))
                        .then(a.cmp(&b))
                })
                .expect("the least loaded shard is always within room");
            load[best] += added[best];
            held[best].extend(needs[u].iter().map(|(r, _)| r.clone()));
            shard_of[u] = best;
        }
        let models = held
            .iter()
            .map(|h| {
                h.iter()
                    .filter(|r| matches!(r, Resource::Fit(key) if key.method == Method::Ae))
                    .count()
            })
            .collect();
        (shard_of, load, models)
    }

    /// The master seed of a point's test streams when `[simulation]
    /// common_noise = false`: derived from the run seed and its identity.
    pub fn point_seed(&self, seed: u64, point: &Point, search: Option<Search>) -> u64 {
        let h = digest(&[self.fingerprint.as_bytes(), &coordinates(point, search)]);
        let owner = u64::from_le_bytes(h.as_bytes()[..8].try_into().expect("8 bytes"));
        streams::derive_seed(seed, Purpose::PointStreams, &[owner])
    }
}

fn row_id(version: &str, fingerprint: &str, point: &Point, search: Option<Search>) -> String {
    let h = digest(&[
        b"isac-row",
        &ROW_FORMAT.to_le_bytes(),
        version.as_bytes(),
        fingerprint.as_bytes(),
        &coordinates(point, search),
    ]);
    h.to_hex()[..16].to_string()
}

/// The points a search evaluates, for its cost estimate. Greedy: along the
/// path that keeps the sensors' dims level (each step grows the sensor with
/// the fewest): the sensors fill up last on that path, so every step has as
/// many candidates as any path can, and the estimate is an upper bound.
/// Local: per budget, its block steps and two rounds of exchanges (a
/// typical search; the exchanges go on while they improve).
fn search_evaluations(g: &AllocationSearch) -> Vec<Point> {
    if g.kind == Search::Predicted {
        // Its local search on the predictor, then CONFIRMED simulations per budget.
        let ahead = AllocationSearch {
            kind: Search::Local,
            mode: Mode::Predicted,
            ..g.clone()
        };
        let mut out = search_evaluations(&ahead);
        for &b in &g.budgets {
            let mut current = vec![0; g.obs_dims.len()];
            while let Some(next) = g.blocks(&current, b).pop() {
                current = next.comp_dims;
            }
            out.extend(std::iter::repeat_n(g.point(current), CONFIRMED));
        }
        return out;
    }
    if g.kind == Search::Local {
        let mut out = Vec::new();
        for &b in &g.budgets {
            let mut current = vec![0; g.obs_dims.len()];
            loop {
                let moves = g.blocks(&current, b);
                let Some(next) = moves.last() else { break };
                current = next.comp_dims.clone();
                out.extend(moves);
            }
            let exchanges = g.exchanges(&current);
            out.extend(exchanges.clone());
            out.extend(exchanges);
        }
        return out;
    }
    let mut current = vec![0; g.obs_dims.len()];
    let mut out = Vec::new();
    for _ in 1..=g.most() {
        let step = g.candidates(&current);
        let Some(next) = step
            .iter()
            .min_by_key(|p| p.comp_dims.iter().zip(&current).find(|(c, o)| c != o).map(|(_, &o)| o))
        else {
            break;
        };
        current = next.comp_dims.clone();
        out.extend(step);
    }
    out
}

/// Most shards a sweep can be split into (far more than any sweep has units).
pub const MAX_SHARDS: usize = 100_000;

/// One shard of a split sweep: `index` of `count`, 1-based.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// Which shard, 1..=count.
    pub index: usize,
    /// How many shards.
    pub count: usize,
}

impl Shard {
    /// Parses `I/N` (1 <= I <= N), or `slurm` (read from the job array's
    /// environment, see [`Shard::from_slurm`]).
    pub fn parse(spec: &str) -> Result<Shard> {
        if spec == "slurm" {
            return Shard::from_slurm(|k| std::env::var(k).ok());
        }
        let bad = |m: String| Error::config("--shard", "shard", m);
        let (i, n) = spec
            .split_once('/')
            .ok_or_else(|| bad(format!("`{spec}`: expected I/N (e.g. 2/8) or slurm")))?;
        let num = |s: &str| {
            s.trim()
                .parse::<usize>()
                .map_err(|_| bad(format!("`{spec}`: `{s}` is not a whole number")))
        };
        let (index, count) = (num(i)?, num(n)?);
        if count == 0 || index == 0 || index > count {
            return Err(bad(format!("`{spec}`: need 1 <= I <= N")));
        }
        if count > MAX_SHARDS {
            return Err(bad(format!("`{spec}`: at most {MAX_SHARDS} shards")));
        }
        Ok(Shard { index, count })
    }

    /// The shard of a SLURM job-array task: `SLURM_ARRAY_TASK_ID` counted
    /// from `SLURM_ARRAY_TASK_MIN` (0 when unset) in steps of
    /// `SLURM_ARRAY_TASK_STEP` (1 when unset), of `SLURM_ARRAY_TASK_COUNT`.
    pub fn from_slurm(var: impl Fn(&str) -> Option<String>) -> Result<Shard> {
        let get = |name: &str, default: Option<usize>| -> Result<usize> {
            match var(name) {
                Some(v) => v
                    .trim()
                    .parse()
                    .map_err(|_| Error::config("--shard slurm", name, format!("`{v}` is not a whole number"))),
                None => default.ok_or_else(|| {
                    Error::config(
                        "--shard slurm",
                        name,
                        "is not set: run inside a SLURM job array (sbatch --array=...)".to_string(),
                    )
                }),
            }
        };
        let id = get("SLURM_ARRAY_TASK_ID", None)?;
        let count = get("SLURM_ARRAY_TASK_COUNT", None)?;
        let min = get("SLURM_ARRAY_TASK_MIN", Some(0))?;
        let step = get("SLURM_ARRAY_TASK_STEP", Some(1))?.max(1);
        let bad = |m: String| Error::config("--shard slurm", "SLURM_ARRAY_TASK_ID", m);
        if id < min || (id - min) % step != 0 {
            return Err(bad(format!(
                "task {id} is not on the array's grid (min {min}, step {step})"
            )));
        }
        let index = (id - min) / step + 1;
        if count > MAX_SHARDS {
            return Err(bad(format!("{count} tasks: at most {MAX_SHARDS} shards")));
        }
        if count == 0 || index > count {
            return Err(bad(format!(
                "task {id} is shard {index} but the array has {count} tasks: use a contiguous --array (e.g. 1-{count})"
            )));
        }
        Ok(Shard { index, count })
    }

    /// The file stem of this shard's results: `<name>.shard-I-of-N`.
    pub fn stem(&self, name: &str) -> String {
        format!("{name}.shard-{}-of-{}", self.index, self.count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::parse;

    const TEXT: &str = r#"
        [[sensors]]
        obs_dim = 20
        [simulation]
        train_rounds = 10
        test_rounds = 10
        steps = 10
        [[sweep]]
        methods = ["uc"]
        obs_dims = [1, 10, 20]
        [[sweep]]
        methods = ["pca", "ae"]
        modes = ["online", "offline"]
        obs_dims = [10, 20]
        comp_dims = [1, 2, 3]
    "#;

    #[test]
    fn identity_ignores_name_and_sweep_but_not_the_rest() {
        let a = Plan::new(&parse(TEXT, "a.toml", "a", &[]).unwrap());
        let renamed = Plan::new(&parse(TEXT, "b.toml", "b", &["sweep.1.comp_dims=[3]".into()]).unwrap());
        let id_of = |p: &Plan, label: &str| {
            p.units
                .iter()
                .find(|u| u.label() == label)
                .map(|u| match u {
                    Unit::Point { id, .. } => id.clone(),
                    Unit::Greedy { .. } => unreachable!(),
                })
                .unwrap()
        };
        let label = "pca online obs=20 comp=3";
        assert_eq!(id_of(&a, label), id_of(&renamed, label));
        let reseeded = Plan::new(&parse(TEXT, "a.toml", "a", &["seed=2".into()]).unwrap());
        assert_ne!(id_of(&a, label), id_of(&reseeded, label));
        let ids: BTreeSet<String> = a
            .units
            .iter()
            .map(|u| match u {
                Unit::Point { id, .. } => id.clone(),
                Unit::Greedy { .. } => unreachable!(),
            })
            .collect();
        assert_eq!(ids.len(), a.units.len(), "identities are unique");
    }

    #[test]
    fn shards_cover_every_unit_once_and_balance_cost() {
        let exp = parse(TEXT, "a.toml", "a", &[]).unwrap();
        let plan = Plan::new(&exp);
        for count in 1..=5 {
            let shard_of = plan.assign(&exp, count);
            assert_eq!(shard_of.len(), plan.units.len());
            assert!(shard_of.iter().all(|&s| s < count));
        }
        // AE points cost far more than UC ones: 3 shards each get AE work.
        let shard_of = plan.assign(&exp, 3);
        for s in 0..3 {
            let has_ae = plan
                .units
                .iter()
                .zip(&shard_of)
                .any(|(u, &t)| t == s && matches!(u, Unit::Point { point, .. } if point.method == Method::Ae));
            assert!(has_ae, "shard {s} has no AE point: {shard_of:?}");
        }
        // No model is trained twice: 6 models (each with an online and an
        // offline point) over 4 shards go 2, 2, 1, 1 or so, 6 in all.
        for count in [2, 4, 5, 6] {
            let (_, _, models) = plan.split(&exp, count);
            assert_eq!(models.iter().sum::<usize>(), 6, "{count} shards: {models:?}");
        }
        // Online and offline points of one AE model share a shard.
        let shard_by_label: HashMap<String, usize> = plan.units.iter().map(|u| u.label()).zip(shard_of).collect();
        assert_eq!(
            shard_by_label["ae online obs=20 comp=3"],
            shard_by_label["ae offline obs=20 comp=3"]
        );
    }

    #[test]
    fn shard_specs_and_slurm_arrays() {
        assert_eq!(Shard::parse("2/3").unwrap(), Shard { index: 2, count: 3 });
        for bad in ["0/3", "4/3", "1/0", "x/3", "3", ""] {
            let e = Shard::parse(bad).unwrap_err().to_string();
            assert!(e.starts_with("--shard: shard:"), "{e}");
        }
        let env = |pairs: &'static [(&'static str, &'static str)]| {
            move |k: &str| pairs.iter().find(|(n, _)| *n == k).map(|(_, v)| v.to_string())
        };
        let s = Shard::from_slurm(env(&[
            ("SLURM_ARRAY_TASK_ID", "0"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
        ]));
        assert_eq!(s.unwrap(), Shard { index: 1, count: 4 });
        let s = Shard::from_slurm(env(&[
            ("SLURM_ARRAY_TASK_ID", "7"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
            ("SLURM_ARRAY_TASK_MIN", "5"),
        ]));
        assert_eq!(s.unwrap(), Shard { index: 3, count: 3 });
        let s = Shard::from_slurm(env(&[
            ("SLURM_ARRAY_TASK_ID", "14"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
            ("SLURM_ARRAY_TASK_MIN", "10"),
            ("SLURM_ARRAY_TASK_STEP", "2"),
        ]));
        assert_eq!(s.unwrap(), Shard { index: 3, count: 3 });
        let e = Shard::from_slurm(env(&[("SLURM_ARRAY_TASK_COUNT", "3")])).unwrap_err();
        assert!(e.to_string().contains("SLURM_ARRAY_TASK_ID: is not set"), "{e}");
        let e = Shard::from_slurm(env(&[
            ("SLURM_ARRAY_TASK_ID", "9"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
        ]))
        .unwrap_err();
        assert!(e.to_string().contains("contiguous"), "{e}");
    }
}
