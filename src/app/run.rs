//! `isac run`: every config validated first, then each experiment run end
//! to end (its sweep, budget schedules and training snapshots), then its
//! summary table. An experiment's sweep runs in named steps: the resume state (what
//! the results file already holds), the fits (training recordings and
//! compressors), the evaluation of every point in parallel, the greedy
//! searches, and the outputs (the final CSV and the manifest).
//!
//! The data flow is one direction: nothing here is known to the closed loop
//! but the links it is handed, and the compressors never see the filter.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use clap::Args;
use rayon::prelude::*;

use crate::app::{load_all, print, ConfigArgs, ModelArgs};
use crate::base::error::{Error, Result};
use crate::base::interrupt;
use crate::base::point::Mode;
use crate::base::progress::Progress;
use crate::compress::cache::ModelCache;
use crate::config::Experiment;
use crate::experiment::evaluate::Evaluator;
use crate::experiment::fit::{self, FitKey, FitReport, RunEnv};
use crate::experiment::journal::{self, Journal};
use crate::experiment::memory::{self, MemoryEstimate};
use crate::experiment::plan::{Plan, Shard, Unit};
use crate::experiment::row::{self, PointResult, RowContext};
use crate::experiment::search;
use crate::experiment::shared_rows::SharedRows;
use crate::experiment::{schedule, training_curve};
use crate::output::manifest::{Manifest, Runs, ShardRecord};
use crate::output::rounds;
use crate::output::summary;
use crate::system::System;

/// Arguments of `isac run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Configs and overrides.
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Output folder (gitignored by default; the committed reference results in
    /// results/ are written by `isac reproduce`).
    #[arg(long, default_value = "out", value_name = "DIR")]
    pub out: PathBuf,
    /// The model cache.
    #[command(flatten)]
    pub models: ModelArgs,
    /// Run one shard of the sweep: I/N (1 <= I <= N), or `slurm` to take I and N from the
    /// job array (SLURM_ARRAY_TASK_ID, _COUNT, _MIN). Writes OUT/<name>.shard-I-of-N.csv.
    #[arg(long, value_name = "I/N|slurm")]
    pub shard: Option<String>,
    /// Recompute every point, replacing the results file (default: keep the rows already in
    /// it and compute only the missing ones).
    #[arg(long)]
    pub fresh: bool,
    /// Also write OUT/<name>_rounds.csv: L2 and L3 of every test round of every simulated row,
    /// for paired comparisons across configs. Computes every point again (as --fresh).
    #[arg(long)]
    pub rounds: bool,
}

/// `isac run`: every config validated first (a typo in the last one does
/// not cost the first one's run), then each run, then its summary table.
pub fn command(args: &RunArgs, progress: &Progress) -> Result<()> {
    let exps = load_all(&args.config)?;
    interrupt::install();
    let opts = RunOptions {
        shard: args.shard.as_deref().map(Shard::parse).transpose()?,
        fresh: args.fresh,
        rounds: args.rounds,
    };
    for ran in run_all(&exps, &args.out, &args.models, opts, progress)? {
        if progress.quiet() {
            continue;
        }
        if let Some(report) = ran.sweep.filter(|r| !r.computed.is_empty()) {
            print(&summary::table(&report.name, &report.computed, &report.results));
        }
        if let Some(report) = ran.schedule {
            print(&schedule::table(&report.rows));
        }
        if let Some(report) = ran.snapshots {
            print(&training_curve::table(&report.rows));
        }
    }
    Ok(())
}

/// What `isac run` did for one experiment: its sweep (absent when every
/// sweep is a budget schedule) and its budget schedules (if any).
pub(crate) struct Ran {
    pub(crate) sweep: Option<RunReport>,
    pub(crate) schedule: Option<schedule::ScheduleReport>,
    pub(crate) snapshots: Option<training_curve::SnapshotReport>,
}

/// Runs `exps` in order, logging one line per experiment.
pub(crate) fn run_all(
    exps: &[Experiment],
    out: &Path,
    models: &ModelArgs,
    opts: RunOptions,
    progress: &Progress,
) -> Result<Vec<Ran>> {
    let cache = (!models.no_cache).then(|| ModelCache::resolve(models.cache.as_deref()));
    let trained = crate::experiment::fit::Trained::default();
    let rows = SharedRows::default();
    let env = crate::experiment::fit::RunEnv {
        progress,
        cache: cache.as_ref(),
        trained: Some(&trained),
        rows: Some(&rows),
    };
    let mut reports = Vec::new();
    for exp in exps {
        let points = !Plan::new(exp).units.is_empty();
        let sweep = (points || !schedule::has_schedules(exp))
            .then(|| run(exp, out, env, opts))
            .transpose()?;
        if let Some(report) = &sweep {
            progress.log(&format!(
                "{}: {} points in {:.2} s -> {}, {}",
                exp.name(),
                report.results.len(),
                report.total_seconds,
                report.csv_path.display(),
                report.manifest_path.display()
            ));
            if let Some((path, rows)) = &report.rounds {
                progress.log(&format!(
                    "{}: the test rounds of {rows} rows -> {}",
                    exp.name(),
                    path.display()
                ));
            }
        }
        // One shard runs the budget schedules (they are not split: seconds of work).
        let schedule = match opts.shard {
            Some(s) if s.index != 1 => None,
            _ => schedule::run(exp, out, env)?,
        };
        if let Some(report) = &schedule {
            progress.log(&format!(
                "{}: {} budget-schedule rows -> {}, {}",
                exp.name(),
                report.rows.len(),
                report.csv_path.display(),
                report.manifest_path.display()
            ));
        }
        // After the sweep, whose training kept the snapshots in the cache; not
        // in a shard, which has not trained every model (an unsharded rerun
        // after the merge writes them from the cache).
        let snapshots = match opts.shard {
            Some(_) => None,
            None => training_curve::run(exp, out, env)?,
        };
        if let Some(report) = &snapshots {
            progress.log(&format!(
                "{}: {} training-snapshot rows -> {}, {}",
                exp.name(),
                report.rows.len(),
                report.csv_path.display(),
                report.manifest_path.display()
            ));
        }
        reports.push(Ran {
            sweep,
            schedule,
            snapshots,
        });
    }
    Ok(reports)
}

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
    /// Rows taken, wholly or for their test rounds, from an earlier config
    /// of this invocation with the same fingerprint ([`SharedRows`]), and
    /// the seconds the shared part took there.
    pub shared: (usize, f64),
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
        .map(|r| row::csv_record(ctx, r, &plan.row_id(&r.point, r.search)))
        .collect();
    row::csv_bytes(&records)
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
    /// the journal as it finishes; a point an earlier config of this
    /// invocation evaluated is taken from [`SharedRows`], and one it
    /// evaluated without the selection rounds this config needs takes the
    /// test rounds' result from there and simulates the selection rounds
    /// only (each marked with the seconds the shared part took there).
    /// Stops taking new points when a stop is asked for.
    fn points(&self, todo: &[usize]) -> Result<Vec<(usize, PointResult, Option<f64>)>> {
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
                let Unit::Point { point: p, groups, id } = &plan.units[u] else {
                    unreachable!("point units only")
                };
                if interrupt::requested() {
                    return Ok(None);
                }
                let selecting = !groups.is_empty();
                let rows = self.env.rows;
                let earlier = rows.and_then(|rows| rows.get(id, p, selecting));
                // Without it, the test rounds an earlier config evaluated
                // without selection rounds, to which only those are added.
                let tested = match earlier {
                    None if selecting => rows.and_then(|rows| rows.get(id, p, false)),
                    _ => None,
                };
                let shared = earlier.as_ref().or(tested.as_ref()).map(|r| r.seconds);
                let partly = tested.is_some();
                let mut r = match (earlier, tested) {
                    (Some(r), _) => r,
                    (None, tested) => {
                        let r = match tested {
                            Some(t) => self.eval.add_selection(t)?,
                            None => self.eval.evaluate(p, None, selecting)?,
                        };
                        if let Some(rows) = rows {
                            rows.keep(id, p, selecting, &r);
                        }
                        r
                    }
                };
                // Per-round values serve the paired differences to a budget's
                // choice (manifest) only: kept for the rows that compete, and
                // for every row with `--rounds`.
                if groups.is_empty() && !self.keep_rounds {
                    r.per_round = None;
                }
                self.journal.append(&[(self.record)(&r)])?;
                let k = done.fetch_add(1, Ordering::Relaxed) + 1;
                let took = match shared {
                    Some(s) if partly => format!("test rounds shared with an earlier config, {:.2} s", r.seconds - s),
                    Some(_) => "shared with an earlier config".to_string(),
                    None => format!("{:.2} s", r.seconds),
                };
                self.env
                    .progress
                    .detail(&format!("[{k}/{}] {} ({took})", units.len(), p.label()));
                bar.inc(1);
                Ok(Some((u, r, shared)))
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
    crate::base::files::prepare_dir(out_dir)?;
    let mark = opts.shard.is_none();
    let ctx = RowContext::of(&exp.raw);
    let stem = opts
        .shard
        .map_or_else(|| exp.name().to_string(), |s| s.stem(exp.name()));
    let csv_path = out_dir.join(format!("{stem}.csv"));
    let manifest_path = out_dir.join(format!("{stem}.json"));
    let rounds_path = out_dir.join(format!("{stem}_rounds.csv"));
    let report = |results: Vec<PointResult>,
                  fits: Vec<FitReport>,
                  recording_seconds: f64,
                  (reused, shared),
                  computed,
                  rounds| RunReport {
        results,
        fits,
        recording_seconds,
        total_seconds: started.elapsed().as_secs_f64(),
        csv_path: csv_path.clone(),
        manifest_path: manifest_path.clone(),
        reused,
        shared,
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
        return Ok(report(results, Vec::new(), 0.0, (reused, (0, 0.0)), Vec::new(), None));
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
    let record = |r: &PointResult| row::csv_record(&ctx, r, &plan.row_id(&r.point, r.search));
    let units = Units {
        eval: Evaluator::new(exp, &system, &fits, &plan),
        journal: Journal::start(&csv_path, &resume.kept)?,
        record: &record,
        env,
        keep_rounds: opts.rounds,
    };
    let mut shared = (0, 0.0);
    for (u, r, from_earlier) in units.points(&resume.todo)? {
        if let Some(seconds) = from_earlier {
            shared = (shared.0 + 1, shared.1 + seconds);
        }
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
        shared: shared.0,
    };
    let manifest = Manifest::new(exp, &system, &plan, shard, &results, &runs);
    crate::base::files::write_atomic(&csv_path, &csv)?;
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
        (reused, shared),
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
