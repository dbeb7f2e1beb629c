//! What a sweep needs in memory, estimated before anything runs, so that a
//! sweep that cannot fit is refused with the key to lower instead of
//! aborting mid-run (`isac check` prints the estimate, the manifest records
//! it, `isac run` refuses a sweep above the machine's memory).
//!
//! How memory scales with the config, part by part:
//! - the sensors' C^s: `obs_dim x N_x` numbers each, drawn up front;
//! - the training recordings: every sensor set with a fitted compressor is
//!   recorded at once and kept while its compressors are fitted, `train_rounds
//!   x steps x sum of its obs dims` numbers (twice, while a recording is
//!   assembled from its chunks); it grows with `train_rounds` and `steps`;
//! - the autoencoders' weights: every fitted model stays loaded, with a copy
//!   per `[autoencoder] snapshots` epoch, and each training's gradients and
//!   Adam moments (three more copies of the largest model per training);
//! - the autoencoder trainings side by side (one per thread, at most one per
//!   model): each one's single-precision copy of the data (twice, standardised
//!   and shuffled) and, at inference, the network's activations for all test
//!   rounds at once;
//! - each point being evaluated (one per thread): its per-round sums (`test_rounds`
//!   of them) and the state of one chunk of 128 rounds, which grows with the
//!   sensors' obs dims, and the Kalman gain schedule (a gain per step, twice
//!   for an offline point's reference filter), which grows with `steps`;
//!   the selection rounds of a budget search count like the test rounds;
//! - the splits of budget groups keep their per-round L2 and L3 (`test_rounds`
//!   of each) until the run ends, for the paired differences to each
//!   budget's choice in the manifest: it grows with `test_rounds` times the
//!   number of splits.

use crate::base::error::{Error, Result};
use crate::base::point::Method;
use crate::base::side_by_side;
use crate::compress::autoencoder::parameter_count;
use crate::config::Experiment;
use crate::experiment::plan::{Plan, Unit};

/// Bytes of one f64.
const F64: f64 = 8.0;
/// Bytes of one f32.
const F32: f64 = 4.0;
/// Rounds per chunk of a linear compressor's loop.
const CHUNK: f64 = crate::compress::DEFAULT_CHUNK as f64;

/// The estimated peak memory of a sweep and its parts.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MemoryEstimate {
    /// The estimated peak, bytes: the sum of the parts.
    pub peak_bytes: f64,
    /// Each part: what it is, the config key that makes it grow, and its bytes.
    pub parts: Vec<MemoryPart>,
}

/// One part of a [`MemoryEstimate`].
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MemoryPart {
    /// What holds the memory.
    pub what: String,
    /// The config key to lower to shrink it.
    pub key: String,
    /// A second key the part grows with, named too when its value is also
    /// beyond the paper's scale (the part is a product of the two).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub also: Option<String>,
    /// Bytes.
    pub bytes: f64,
}

/// The paper's horizon (steps) and its largest observation dimension: the
/// scale against which a product part tells which of its factors is out of
/// proportion.
const PAPER_STEPS: f64 = 200.0;
const PAPER_OBS_DIM: f64 = 50.0;

/// Bytes as `12.3 MiB` / `4.0 GiB`.
pub fn human(bytes: f64) -> String {
    const GIB: f64 = 1024.0 * 1024.0 * 1024.0;
    if bytes >= GIB {
        format!("{:.1} GiB", bytes / GIB)
    } else {
        format!("{:.1} MiB", bytes / (1024.0 * 1024.0))
    }
}

impl MemoryEstimate {
    /// The estimate for running the units of `plan` that `mine` selects (a
    /// shard's, or all) on `threads` threads.
    pub fn of(exp: &Experiment, plan: &Plan, mine: &[bool], threads: usize) -> MemoryEstimate {
        let units: Vec<&Unit> = plan
            .units
            .iter()
            .zip(mine)
            .filter(|(_, &m)| m)
            .map(|(u, _)| u)
            .collect();
        let sim = exp.simulation();
        let (train, steps) = (sim.train_rounds as f64, sim.steps as f64);
        // A point is evaluated on the test rounds, then (in a budget search)
        // on the selection rounds: the larger count sets the peak.
        let (test, rounds_key) = if sim.selection_rounds() > sim.test_rounds {
            (sim.selection_rounds() as f64, "simulation.selection_rounds")
        } else {
            (sim.test_rounds as f64, "simulation.test_rounds")
        };
        let mut parts = Vec::new();
        let matrices: f64 = exp
            .sensors
            .iter()
            .map(|s| s.obs_dim as f64 * exp.nx() as f64 * F64)
            .sum();
        let widest = (0..exp.sensors.len())
            .max_by_key(|&i| exp.sensors[i].obs_dim)
            .unwrap_or(0);
        parts.push(MemoryPart {
            what: "observation matrices C^s (twice while drawn)".into(),
            key: format!("sensors[{widest}].obs_dim"),
            also: None,
            bytes: 2.0 * matrices,
        });
        let fits: Vec<_> = units.iter().flat_map(|u| u.fits(exp)).collect();
        let mut sets: Vec<Vec<usize>> = units.iter().flat_map(|u| u.recordings(exp)).collect();
        sets.sort();
        sets.dedup();
        let recorded: f64 = sets.iter().map(|o| o.iter().sum::<usize>() as f64).sum();
        parts.push(MemoryPart {
            what: "training recordings".into(),
            key: "simulation.train_rounds".into(),
            also: None,
            bytes: 2.0 * train * steps * recorded * F64,
        });
        let ae = &exp.raw.autoencoder;
        if !ae.loss.is_reconstruction() {
            // Per recorded observation, its gain block (N_x per component)
            // and the posterior error, twice while assembled; then the f32
            // task loss of the widest sensor trained.
            parts.push(MemoryPart {
                what: "task-loss targets (gains and errors of the training recordings)".into(),
                key: "simulation.train_rounds".into(),
                also: None,
                bytes: 2.0 * train * steps * (exp.nx() as f64 * recorded + exp.nx() as f64 * sets.len() as f64) * F64,
            });
        }
        let trained = fits
            .iter()
            .filter(|k| k.method == Method::Ae)
            .map(|k| k.obs_dims[k.sensor] as f64)
            .fold(0.0, f64::max);
        // Every fitted autoencoder stays loaded for the run, with a copy of
        // its weights per snapshot; each training side by side adds its
        // gradients and Adam's two moments.
        let mut models: Vec<_> = fits.iter().filter(|k| k.method == Method::Ae).collect();
        models.sort();
        models.dedup();
        let sizes: Vec<f64> = models
            .iter()
            .map(|k| parameter_count(k.obs_dims[k.sensor], k.comp_dim, &ae.hidden) as f64)
            .collect();
        let stored: f64 = sizes.iter().sum();
        let largest = sizes.iter().cloned().fold(0.0, f64::max);
        let at_once = side_by_side::workers(threads, models.len()) as f64;
        if !models.is_empty() {
            let copies = 1.0 + ae.snapshots.len() as f64;
            parts.push(MemoryPart {
                what: "autoencoder weights (every model, its snapshots, the optimiser state of each training side by side)"
                    .into(),
                key: if ae.snapshots.is_empty() {
                    "autoencoder.hidden"
                } else {
                    "autoencoder.snapshots"
                }
                .into(),
                also: None,
                bytes: (copies * stored + 3.0 * largest * at_once) * F32,
            });
        }
        if trained > 0.0 {
            let hidden: f64 = ae.hidden.iter().map(|&h| h as f64).sum();
            parts.push(MemoryPart {
                what: "autoencoder training data (each training side by side)".into(),
                key: "simulation.train_rounds".into(),
                also: None,
                bytes: 2.0 * train * steps * trained * F32 * at_once,
            });
            parts.push(MemoryPart {
                what: "autoencoder activations (all test rounds at once)".into(),
                key: rounds_key.into(),
                also: None,
                bytes: 2.0 * test * (hidden + 2.0 * trained) * F32 * threads as f64,
            });
        }
        let sensors = exp.sensors.len() as f64;
        parts.push(MemoryPart {
            what: "per-round sums of the points in evaluation (one per thread)".into(),
            key: rounds_key.into(),
            also: None,
            bytes: test * (64.0 + 8.0 * sensors) * threads as f64,
        });
        let competing = units
            .iter()
            .filter(|u| matches!(u, Unit::Point { groups, .. } if !groups.is_empty()))
            .count();
        parts.push(MemoryPart {
            what: "per-round L2 and L3 of the splits of budget groups (for paired differences)".into(),
            key: "simulation.test_rounds".into(),
            also: None,
            bytes: sim.test_rounds as f64 * 2.0 * 16.0 * competing as f64,
        });
        // A chunk's state: x, x^, x^_ref, u, scratch, and y, y^ and the
        // innovations of every row the widest point uses, and the buffer its
        // noise is drawn into (every drawn row of a sensor, for nesting).
        let in_use: Vec<usize> = (0..exp.sensors.len())
            .map(|s| {
                units
                    .iter()
                    .map(|u| match u {
                        Unit::Point { point, .. } => point.obs_dims[s],
                        Unit::Greedy { search } => search.obs_dims[s],
                    })
                    .max()
                    .unwrap_or(0)
            })
            .collect();
        let used = in_use.iter().sum::<usize>() as f64;
        let drawn = exp.sensors.iter().map(|s| s.obs_dim).max().unwrap_or(0) as f64;
        parts.push(MemoryPart {
            what: "loop state of a chunk of rounds (one per thread)".into(),
            key: format!("sensors[{widest}].obs_dim"),
            also: None,
            bytes: (CHUNK.min(test) * (5.0 * exp.nx() as f64 + 3.0 * used) + drawn) * F64 * threads as f64,
        });
        // The schedules grow with steps times the obs dims in use: name the
        // factor further beyond the paper's scale, and the other too when it
        // is beyond it as well.
        let widest_used = in_use.iter().copied().max().unwrap_or(0) as f64;
        let (steps_ratio, obs_ratio) = (steps / PAPER_STEPS, widest_used / PAPER_OBS_DIM);
        let (steps_key, obs_key) = ("simulation.steps".to_string(), format!("sensors[{widest}].obs_dim"));
        let (gains_key, other, other_ratio) = if obs_ratio > steps_ratio {
            (obs_key, steps_key, steps_ratio)
        } else {
            (steps_key, obs_key, obs_ratio)
        };
        let gains_also = (other_ratio > 1.0).then_some(other);
        parts.push(MemoryPart {
            what: "Kalman gain schedules (one per thread, two for offline points)".into(),
            key: gains_key,
            also: gains_also,
            bytes: 2.0 * steps * exp.nx() as f64 * used * F64 * threads as f64,
        });
        MemoryEstimate {
            peak_bytes: parts.iter().map(|p| p.bytes).sum(),
            parts,
        }
    }

    /// The part that holds the most memory.
    pub fn largest(&self) -> &MemoryPart {
        self.parts
            .iter()
            .max_by(|a, b| a.bytes.total_cmp(&b.bytes))
            .expect("an estimate has parts")
    }

    /// One line for `isac check`: the peak and its largest part.
    pub fn summary(&self) -> String {
        let big = self.largest();
        format!(
            "memory: about {} at peak ({}: {}, grows with {})",
            human(self.peak_bytes),
            big.what,
            human(big.bytes),
            big.key
        )
    }

    /// Refuses the sweep when its peak exceeds the `limit` (bytes, and what
    /// set it), naming the key to lower; `file` is the config.
    pub fn check(&self, limit: Option<Limit>, file: &str) -> Result<()> {
        let Some(Limit { bytes: limit, source }) = limit else {
            return Ok(());
        };
        if self.peak_bytes <= limit {
            return Ok(());
        }
        let big = self.largest();
        Err(Error::config(
            file,
            big.key.clone(),
            format!(
                "the sweep would need about {} of memory ({}: {}), more than {source}'s {}: lower {}{}",
                human(self.peak_bytes),
                big.what,
                human(big.bytes),
                human(limit),
                big.key,
                big.also.as_ref().map(|k| format!(" or {k}")).unwrap_or_default()
            ),
        ))
    }
}

/// The memory a sweep may use, and what set it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limit {
    /// Bytes.
    pub bytes: f64,
    /// `this machine` (`MemTotal`) or `ISAC_MEMORY_LIMIT`.
    pub source: &'static str,
}

/// The limit: the `ISAC_MEMORY_LIMIT` environment variable (bytes) when set,
/// else this machine's memory (`MemTotal` of /proc/meminfo), else `None`
/// (then nothing is refused). A value that is not a number is an input error.
pub fn machine_limit() -> Result<Option<Limit>> {
    if let Some(v) = std::env::var_os("ISAC_MEMORY_LIMIT") {
        let text = v.to_string_lossy();
        let bytes = text.trim().parse::<f64>().ok().filter(|b| b.is_finite() && *b > 0.0);
        return match bytes {
            Some(bytes) => Ok(Some(Limit {
                bytes,
                source: "ISAC_MEMORY_LIMIT",
            })),
            None => Err(Error::config(
                "environment",
                "ISAC_MEMORY_LIMIT",
                format!("`{text}` is not a positive number of bytes (e.g. 8e9)"),
            )),
        };
    }
    let text = std::fs::read_to_string("/proc/meminfo").ok();
    let kib = text.as_deref().and_then(|t| {
        let line = t.lines().find(|l| l.starts_with("MemTotal:"))?;
        line.split_whitespace().nth(1)?.parse::<f64>().ok()
    });
    Ok(kib.map(|k| Limit {
        bytes: k * 1024.0,
        source: "this machine",
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::parse;

    const TEXT: &str = r#"
        [[sensors]]
        obs_dim = 50
        [sweep]
        methods = ["uc", "pca"]
        obs_dims = [20, 50]
        comp_dims = [4]
    "#;

    #[test]
    fn recordings_dominate_a_paper_scale_sweep_and_scale_with_training_rounds() {
        let exp = parse(TEXT, "t.toml", "t", &[]).unwrap();
        let all = |e: &Experiment| vec![true; Plan::new(e).units.len()];
        let m = MemoryEstimate::of(&exp, &Plan::new(&exp), &all(&exp), 2);
        // Sets obs 20 and 50: 2 x 1000 x 200 x 70 x 8 bytes.
        let rec = m.parts.iter().find(|p| p.what == "training recordings").unwrap();
        assert_eq!(rec.bytes, 2.0 * 1000.0 * 200.0 * 70.0 * 8.0);
        assert_eq!(m.largest().key, "simulation.train_rounds");
        let more = parse(TEXT, "t.toml", "t", &["simulation.train_rounds=4000".into()]).unwrap();
        let m4 = MemoryEstimate::of(&more, &Plan::new(&more), &all(&more), 2);
        let rec4 = m4.parts.iter().find(|p| p.what == "training recordings").unwrap();
        assert_eq!(rec4.bytes, 4.0 * rec.bytes);
        // Where nothing is recorded, steps grow the gain schedules only:
        // 2 threads x 2 schedules x steps x N_x x 50 rows x 8 bytes.
        let uc = parse(
            &TEXT.replace("\"uc\", \"pca\"", "\"uc\""),
            "t.toml",
            "t",
            &["simulation.steps=100000".into()],
        )
        .unwrap();
        let m = MemoryEstimate::of(&uc, &Plan::new(&uc), &all(&uc), 2);
        assert_eq!(m.largest().key, "simulation.steps");
        assert_eq!(m.largest().bytes, 2.0 * 2.0 * 1e5 * 4.0 * 50.0 * 8.0);
        // Obs dims far beyond the paper's scale at its horizon: the
        // schedules name the obs dim, not the steps; with both beyond it,
        // the refusal names both.
        let wide = |sets: &[&str]| {
            let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
            let e = parse(
                &TEXT
                    .replace("\"uc\", \"pca\"", "\"uc\"")
                    .replace("obs_dim = 50", "obs_dim = 30000000")
                    .replace("[20, 50]", "[30000000]"),
                "t.toml",
                "t",
                &sets,
            )
            .unwrap();
            let m = MemoryEstimate::of(&e, &Plan::new(&e), &all(&e), 2);
            let limit = Some(Limit {
                bytes: 1e9,
                source: "this machine",
            });
            (m.largest().clone(), m.check(limit, "t.toml").unwrap_err().to_string())
        };
        let (part, text) = wide(&[]);
        assert_eq!((part.key.as_str(), part.also), ("sensors[0].obs_dim", None));
        assert!(text.ends_with("lower sensors[0].obs_dim"), "{text}");
        let (part, text) = wide(&["simulation.steps=2000"]);
        assert_eq!(part.also.as_deref(), Some("simulation.steps"));
        assert!(text.ends_with("lower sensors[0].obs_dim or simulation.steps"), "{text}");
        // A shard's estimate counts its own units only.
        let plan = Plan::new(&exp);
        let mut first = vec![false; plan.units.len()];
        first[0] = true;
        assert!(MemoryEstimate::of(&exp, &plan, &first, 2).peak_bytes < m4.peak_bytes);
    }

    #[test]
    fn autoencoder_weights_count_every_model_and_each_snapshot() {
        let ae = TEXT.replace("\"uc\", \"pca\"", "\"ae\"");
        let part = |sets: &[String], threads: usize, what: &str| {
            let exp = parse(&ae, "t.toml", "t", sets).unwrap();
            let plan = Plan::new(&exp);
            let m = MemoryEstimate::of(&exp, &plan, &vec![true; plan.units.len()], threads);
            m.parts.into_iter().find(|p| p.what.starts_with(what)).unwrap()
        };
        // obs 20 and 50 at k = 4 through one hidden layer of 8:
        // 20-8-4-8-20 and 50-8-4-8-50.
        let w = |o: f64| (o * 8.0 + 8.0) + (8.0 * 4.0 + 4.0) + (4.0 * 8.0 + 8.0) + (8.0 * o + o);
        let (w20, w50) = (w(20.0), w(50.0));
        let hidden = ["autoencoder.hidden=[8]".to_string()];
        // On one thread one training at a time holds gradients and Adam's
        // moments; on two (or more), the two models train side by side.
        let one = part(&hidden, 1, "autoencoder weights");
        assert_eq!(one.key, "autoencoder.hidden");
        assert_eq!(one.bytes, (w20 + w50 + 3.0 * w50) * 4.0);
        for threads in [2, 8] {
            let plain = part(&hidden, threads, "autoencoder weights");
            assert_eq!(plain.bytes, (w20 + w50 + 2.0 * 3.0 * w50) * 4.0, "{threads} threads");
        }
        let snaps = part(
            &[hidden[0].clone(), "autoencoder.snapshots=[1, 2]".into()],
            2,
            "autoencoder weights",
        );
        assert_eq!(snaps.key, "autoencoder.snapshots");
        assert_eq!(snaps.bytes, (3.0 * (w20 + w50) + 2.0 * 3.0 * w50) * 4.0);
        // Each training side by side holds its copy of the data (twice), of
        // the widest sensor trained: train_rounds x steps x 50 f32.
        let sim = parse(&ae, "t.toml", "t", &hidden).unwrap().simulation().clone();
        let data = 2.0 * (sim.train_rounds * sim.steps) as f64 * 50.0 * 4.0;
        assert_eq!(part(&hidden, 1, "autoencoder training data").bytes, data);
        assert_eq!(part(&hidden, 2, "autoencoder training data").bytes, 2.0 * data);
    }

    #[test]
    fn a_sweep_above_the_limit_is_refused_naming_the_key_to_lower() {
        let exp = parse(TEXT, "t.toml", "t", &["simulation.test_rounds=100000000000".into()]).unwrap();
        let plan = Plan::new(&exp);
        let m = MemoryEstimate::of(&exp, &plan, &vec![true; plan.units.len()], 2);
        let limit = |bytes, source| Some(Limit { bytes, source });
        let e = m
            .check(limit(24.0 * 1024.0 * 1024.0 * 1024.0, "this machine"), "t.toml")
            .unwrap_err();
        let text = e.to_string();
        assert!(e.is_input());
        assert!(
            text.starts_with("t.toml: simulation.test_rounds: the sweep would need about"),
            "{text}"
        );
        assert!(
            text.ends_with("more than this machine's 24.0 GiB: lower simulation.test_rounds"),
            "{text}"
        );
        assert!(m.check(None, "t.toml").is_ok());
        let fine = parse(TEXT, "t.toml", "t", &[]).unwrap();
        let plan = Plan::new(&fine);
        let m = MemoryEstimate::of(&fine, &plan, &vec![true; plan.units.len()], 2);
        assert!(m.check(limit(24e9, "this machine"), "t.toml").is_ok());
        let e = m
            .check(limit(1e6, "ISAC_MEMORY_LIMIT"), "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("more than ISAC_MEMORY_LIMIT's 1.0 MiB"), "{e}");
    }
}
