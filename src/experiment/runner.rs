//! Runs an experiment end to end, in named steps: the resume state (what
//! the results file already holds), the fits (training recordings and
//! compressors), the evaluation of every point in parallel, the greedy
//! searches, and the outputs (the final CSV and the manifest).
//!
//! The data flow is one direction: nothing here is known to the closed loop
//! but the links it is handed, and the compressors never see the filter.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::experiment::config::Experiment;
use crate::experiment::evaluate::Evaluator;
use crate::experiment::fit::{self, FitKey, FitReport, RunEnv};
use crate::experiment::interrupt;
use crate::experiment::journal::{self, Journal};
use crate::experiment::memory::{self, MemoryEstimate};
use crate::experiment::plan::{Plan, Shard, Unit};
use crate::experiment::search;
use crate::output::manifest::{Manifest, Runs, ShardRecord};
use crate::output::results::{self, PointResult, RowContext};
use crate::output::rounds;
use crate::point::Mode;
use crate::system::System;

/// The outcome of a run.
pub struct RunReport {
    /// One result per point, in sweep order.
    pub results: Vec<PointResult>,
    /// The compressor fits.
    pub fits: Vec<FitReport>,
    /// Seconds spent recording training data, summed over sensor sets.
    pub recording_seconds: f64,
    /// Total wall time.
    pub total_seconds: f64,
    /// The CSV written.
    pub csv_path: PathBuf,
    /// The manifest written.
    pub manifest_path: PathBuf,
    /// Rows kept from an earlier, interrupted run of the same config.
    pub reused: usize,
    /// The experiment's name.
    pub name: String,
    /// The rows computed by this invocation, in sweep order (none when
    /// every row was kept).
    pub computed: Vec<PointResult>,
    /// The per-round file written (`--rounds`) and how many rows it holds.
    pub rounds: Option<(PathBuf, usize)>,
}

/// How a run is split over machines and whether it resumes.
#[derive(Clone, Copy, Debug, Default)]
pub struct RunOptions {
    /// Run only this shard of the sweep (`--shard`).
    pub shard: Option<Shard>,
    /// Recompute every point, replacing the results file (`--fresh`).
    pub fresh: bool,
    /// Also write every simulated row's per-round values to
    /// `OUT/<name>_rounds.csv` ([`crate::output::rounds`], `--rounds`).
    /// The results file does not keep them, so every point is computed
    /// again, as with `fresh` (the models come from the cache).
    pub rounds: bool,
}

/// The final bytes of a results file: header and every row.
pub fn final_csv(ctx: &RowContext, plan: &Plan, results: &[PointResult]) -> Result<Vec<u8>> {
    let records: Vec<Vec<String>> = results
        .iter()
        .map(|r| results::csv_record(ctx, r, &plan.row_id(&r.point, r.search)))
        .collect();
    results::csv_bytes(&records)
}

/// Where a run starts: the rows an earlier run left, and the units to compute.
struct Resume {
    /// Per unit, the rows already known.
    rows_of: Vec<Vec<PointResult>>,
    /// The CSV records of the kept rows, in file order.
    kept: Vec<Vec<String>>,
    /// The units to compute, in plan order.
    todo: Vec<usize>,
    /// Every row is there, the file is in its final form and the manifest
    /// written: nothing to do, and these are the final rows.
    finished: Option<Vec<PointResult>>,
}

impl Resume {
    /// Reads the results file (unless `fresh`) and decides what to compute:
    /// every unit of this run without all its rows and, unless the file is
    /// finished, the predicted units too (a predicted row read back has lost
    /// its outlook, which lives in the manifest only; predictions take
    /// milliseconds, so they are made again), and with `tracked` (an array
    /// sensor: the EKF's lost-track counts live in the manifest only) every
    /// unit: their loops are simulated again, their models come from the
    /// cache.
    fn read(
        (csv, manifest): (&Path, &Path),
        plan: &Plan,
        mine: &[bool],
        ctx: &RowContext,
        tracked: bool,
        opts: RunOptions,
        env: RunEnv<'_>,
    ) -> Result<Self> {
        let n = plan.units.len();
        let existing = if opts.fresh || opts.rounds {
            journal::Existing {
                complete: vec![false; n],
                ..Default::default()
            }
        } else {
            journal::read(csv, plan, mine, ctx)?
        };
        for w in &existing.warnings {
            env.progress.warn(w);
        }
        let mut resume = Resume {
            rows_of: vec![Vec::new(); n],
            kept: Vec::new(),
            todo: (0..n).filter(|&u| mine[u] && !existing.complete[u]).collect(),
            finished: None,
        };
        let mut units = Vec::new();
        for (u, r, fields) in existing.rows {
            resume.rows_of[u].push(r);
            resume.kept.push(fields);
            units.push(u);
        }
        if resume.todo.is_empty() {
            let results = search::assemble(plan, resume.rows_of.clone(), mine, opts.shard.is_none());
            if final_csv(ctx, plan, &results)? == existing.bytes && manifest.exists() {
                resume.finished = Some(results);
                return Ok(resume);
            }
        }
        let predicted = |u: usize| matches!(&plan.units[u], Unit::Point { point, .. } if point.mode == Mode::Predicted);
        let again: Vec<usize> = (0..n)
            .filter(|&u| mine[u] && existing.complete[u] && (tracked || predicted(u)))
            .collect();
        if !again.is_empty() {
            for &u in &again {
                resume.rows_of[u].clear();
            }
            resume.kept = resume
                .kept
                .into_iter()
                .zip(units)
                .filter(|(_, u)| !again.contains(u))
                .map(|(f, _)| f)
                .collect();
            resume.todo.extend(again);
            resume.todo.sort_unstable();
        }
        Ok(resume)
    }
}

/// What computes a run's units: the evaluator (with the plan), the journal the
/// rows go to (as CSV records), and where progress is told.
struct Units<'a> {
    eval: Evaluator<'a>,
    journal: Journal,
    record: &'a (dyn Fn(&PointResult) -> Vec<String> + Sync),
    env: RunEnv<'a>,
    /// Keep every row's per-round values (`--rounds`).
    keep_rounds: bool,
}

impl Units<'_> {
    /// Evaluates the point units of `todo` in parallel, appending each row to
    /// the journal as it finishes. Stops taking new points when a stop is asked for.
    fn points(&self, todo: &[usize]) -> Result<Vec<(usize, PointResult)>> {
        let plan = self.eval.plan;
        let units: Vec<usize> = todo
            .iter()
            .copied()
            .filter(|&u| matches!(plan.units[u], Unit::Point { .. }))
            .collect();
        let done = AtomicUsize::new(0);
        let bar = self
            .env
            .progress
            .bar(units.len() as u64, format!("{} sweep", self.eval.exp.name()), "points");
        let computed = units
            .par_iter()
            .map(|&u| {
                let Unit::Point { point: p, groups, .. } = &plan.units[u] else {
                    unreachable!("point units only")
                };
                if interrupt::requested() {
                    return Ok(None);
                }
                let mut r = self.eval.evaluate(p, None, !groups.is_empty())?;
                // Per-round values serve the paired differences to a budget's
                // choice (manifest) only: kept for the rows that compete, and
                // for every row with `--rounds`.
                if groups.is_empty() && !self.keep_rounds {
                    r.per_round = None;
                }
                self.journal.append(&[(self.record)(&r)])?;
                let k = done.fetch_add(1, Ordering::Relaxed) + 1;
                self.env
                    .progress
                    .detail(&format!("[{k}/{}] {} ({:.2} s)", units.len(), p.label(), r.seconds));
                bar.inc(1);
                Ok(Some((u, r)))
            })
            .collect::<Result<Vec<_>>>()?;
        bar.finish_and_clear();
        Ok(computed.into_iter().flatten().collect())
    }

    /// Runs the search units of `todo` one after another (each evaluates its
    /// candidates in parallel), journalling each search's rows in one write.
    fn searches(&self, todo: &[usize]) -> Result<Vec<(usize, Vec<PointResult>)>> {
        let mut out = Vec::new();
        for &u in todo {
            let Unit::Greedy { search } = &self.eval.plan.units[u] else {
                continue;
            };
            self.env.progress.log(&format!(
                "{}: {}",
                self.eval.exp.name(),
                self.eval.plan.units[u].label()
            ));
            let Some(rows) = search::run(&self.eval, search, self.keep_rounds)? else {
                break;
            };
            self.journal.append(&rows.iter().map(self.record).collect::<Vec<_>>())?;
            out.push((u, rows));
        }
        Ok(out)
    }
}

/// Runs `exp` (or one shard of it) and writes `OUT/<name>.csv` and
/// `OUT/<name>.json` (`OUT/<name>.shard-I-of-N.*` for a shard). Points
/// already in the results file are kept and not recomputed, unless
/// `opts.fresh`; each point is appended to the file as it finishes.
pub fn run(exp: &Experiment, out_dir: &Path, env: RunEnv<'_>, opts: RunOptions) -> Result<RunReport> {
    let started = Instant::now();
    let plan = Plan::new(exp);
    let n = plan.units.len();
    let shard_of = opts.shard.map(|s| plan.assign(exp, s.count));
    let mine: Vec<bool> = (0..n)
        .map(|u| match (&shard_of, opts.shard) {
            (Some(of), Some(s)) => of[u] + 1 == s.index,
            _ => true,
        })
        .collect();
    // Refused before anything is written: a sweep that would not fit, then
    // a config the model rejects (before the results file is read).
    let memory = MemoryEstimate::of(exp, &plan, &mine, rayon::current_num_threads());
    memory.check(memory::machine_limit()?, &exp.source)?;
    let system = System::build(exp)?;
    results::prepare_dir(out_dir)?;
    let mark = opts.shard.is_none();
    let ctx = RowContext::of(&exp.raw);
    let stem = opts
        .shard
        .map_or_else(|| exp.name().to_string(), |s| s.stem(exp.name()));
    let csv_path = out_dir.join(format!("{stem}.csv"));
    let manifest_path = out_dir.join(format!("{stem}.json"));
    let rounds_path = out_dir.join(format!("{stem}_rounds.csv"));
    let report =
        |results: Vec<PointResult>, fits: Vec<FitReport>, recording_seconds: f64, reused, computed, rounds| RunReport {
            results,
            fits,
            recording_seconds,
            total_seconds: started.elapsed().as_secs_f64(),
            csv_path: csv_path.clone(),
            manifest_path: manifest_path.clone(),
            reused,
            name: exp.name().to_string(),
            computed,
            rounds,
        };

    // 1. Resume state.
    let tracked = exp.sensors.iter().any(|s| s.array.is_some());
    let mut resume = Resume::read((&csv_path, &manifest_path), &plan, &mine, &ctx, tracked, opts, env)?;
    let reused = resume.kept.len();
    if let Some(results) = resume.finished {
        env.progress.log(&format!(
            "{}: all {} rows already in {} (--fresh recomputes them)",
            exp.name(),
            results.len(),
            csv_path.display()
        ));
        return Ok(report(results, Vec::new(), 0.0, reused, Vec::new(), None));
    }
    if reused > 0 {
        env.progress.log(&format!(
            "{}: resuming: {reused} rows kept from {}, {} units to compute",
            exp.name(),
            csv_path.display(),
            resume.todo.len()
        ));
    }

    // 2. Fits: every compressor the units to compute need, once.
    let keys: Vec<FitKey> = resume.todo.iter().flat_map(|&u| plan.units[u].fits(exp)).collect();
    let quantised: Vec<Vec<usize>> = resume
        .todo
        .iter()
        .filter_map(|&u| plan.units[u].quantised().map(<[usize]>::to_vec))
        .collect();
    let fits =
        fit::fit_all(exp, &system, &keys, &quantised, env).map_err(|e| fit::resumable(e, exp, reused, &csv_path))?;

    // 3. Evaluations and 4. searches, journalled as they finish.
    let record = |r: &PointResult| results::csv_record(&ctx, r, &plan.row_id(&r.point, r.search));
    let units = Units {
        eval: Evaluator::new(exp, &system, &fits, &plan),
        journal: Journal::start(&csv_path, &resume.kept)?,
        record: &record,
        env,
        keep_rounds: opts.rounds,
    };
    for (u, r) in units.points(&resume.todo)? {
        resume.rows_of[u].push(r);
    }
    for (u, rows) in units.searches(&resume.todo)? {
        resume.rows_of[u] = rows;
    }
    if interrupt::requested() {
        let have: usize = resume.rows_of.iter().map(Vec::len).sum();
        return Err(Error::Interrupted(format!(
            "{have} rows of {} are in {}; rerun the same command to compute the rest",
            exp.name(),
            csv_path.display()
        )));
    }

    // 5. Outputs: the final CSV (sweep order, best marked) and the manifest.
    let results = search::assemble(&plan, resume.rows_of, &mine, mark);
    let csv = final_csv(&ctx, &plan, &results)?;
    let shard = opts.shard.map(|s| ShardRecord {
        index: s.index,
        count: s.count,
        units: (0..n).filter(|&u| mine[u]).collect(),
    });
    let all_fits = with_kept_fits(&manifest_path, fits.reports.clone(), &plan, exp, &mine, &resume.todo);
    let runs = Runs {
        memory,
        fits: &all_fits,
        recording_seconds: fits.recording_seconds,
        total_seconds: started.elapsed().as_secs_f64(),
        reused,
    };
    let manifest = Manifest::new(exp, &system, &plan, shard, &results, &runs);
    results::write_atomic(&csv_path, &csv)?;
    manifest.write(&manifest_path)?;
    let rounds = opts
        .rounds
        .then(|| rounds::write(&rounds_path, &plan, &results).map(|n| (rounds_path.clone(), n)))
        .transpose()?;
    let mut computing = vec![false; n];
    for &u in &resume.todo {
        computing[u] = true;
    }
    let computed = results
        .iter()
        .filter(|r| {
            let id = plan.row_id(&r.point, r.search);
            plan.unit_of(&r.point, r.search, &id).is_some_and(|u| computing[u])
        })
        .cloned()
        .collect();
    Ok(report(
        results,
        fits.reports,
        fits.recording_seconds,
        reused,
        computed,
        rounds,
    ))
}

/// This run's fits and, when it resumed, the earlier manifest's records of
/// the fits behind the rows it kept (fitted by the earlier run, not again),
/// so that the manifest describes every model behind its file's rows.
fn with_kept_fits(
    manifest_path: &Path,
    mut fits: Vec<FitReport>,
    plan: &Plan,
    exp: &Experiment,
    mine: &[bool],
    todo: &[usize],
) -> Vec<FitReport> {
    let kept: std::collections::BTreeSet<FitKey> = (0..plan.units.len())
        .filter(|u| mine[*u] && !todo.contains(u))
        .flat_map(|u| plan.units[u].fits(exp))
        .collect();
    if kept.is_empty() {
        return fits;
    }
    let Ok(earlier) = Manifest::read(manifest_path) else {
        return fits;
    };
    for f in earlier.fits {
        if kept.contains(&f.key) && !fits.iter().any(|r| r.key == f.key) {
            fits.push(f);
        }
    }
    // In the order a fresh run lists them.
    let needed: Vec<FitKey> = (0..plan.units.len())
        .filter(|u| mine[*u])
        .flat_map(|u| plan.units[u].fits(exp))
        .collect();
    let order: Vec<&FitKey> = fit::by_sensor_set(&needed).into_values().flatten().collect();
    let at = |k: &FitKey| order.iter().position(|o| *o == k).unwrap_or(usize::MAX);
    fits.sort_by_key(|f| at(&f.key));
    fits
}
