//! The results file as a journal: while a sweep runs, every finished point
//! is appended to its CSV at once (one `write` of whole lines, never a
//! partial row); a rerun reads the file back, checks every row, and
//! computes only what is missing. When the sweep completes, the file is
//! replaced atomically by its final form (rows in sweep order, best splits
//! marked), so an interrupted and resumed run ends with the same file as an
//! uninterrupted one.
//!
//! Reading back refuses, with the file and line named, a row that does not
//! parse, whose `check` does not match its fields (edited by hand), whose
//! `point_id` is not what this config and isac version give its coordinates
//! (a file of another config or version), that is not a point of this sweep
//! or shard, or that repeats another. The one damage a crash can leave, a
//! last line without its newline, is reported and recomputed.

use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use crate::base::error::{Error, Result};
use crate::config::points::AllocationSearch;
use crate::experiment::plan::{Plan, Unit};
use crate::experiment::row::{self, PointResult, RowContext};

/// What a results file already holds.
#[derive(Debug, Default)]
pub struct Existing {
    /// Rows kept, with their unit and CSV fields, in file order.
    pub rows: Vec<(usize, PointResult, Vec<String>)>,
    /// Per unit of the plan: all its rows are present.
    pub complete: Vec<bool>,
    /// The file's bytes as read (empty when absent).
    pub bytes: Vec<u8>,
    /// Things worth telling the user (a cut-off last line, an incomplete search dropped).
    pub warnings: Vec<String>,
}

/// A row that is not what this config gives: the file is another run's.
fn foreign(path: &Path, line: u64, why: &str) -> Error {
    Error::Io {
        path: path.to_path_buf(),
        message: format!(
            "line {line}: {why}: the file holds results of another config, sweep or isac version; \
             write elsewhere with --out, or rerun with --fresh to replace it (its rows are then lost)"
        ),
    }
}

/// A row that is damaged: it does not parse, or was edited.
fn damaged(path: &Path, line: u64, why: &str) -> Error {
    Error::Io {
        path: path.to_path_buf(),
        message: format!("line {line}: {why}; fix or delete that line, or rerun with --fresh to recompute every point"),
    }
}

/// Reads the results file at `path` (absent: nothing done yet) and checks
/// every row against `plan`; `mine[u]` says whether unit `u` belongs to this
/// run (its shard), `ctx` holds the fields every row must carry.
pub fn read(path: &Path, plan: &Plan, mine: &[bool], ctx: &RowContext) -> Result<Existing> {
    let mut out = Existing {
        complete: vec![false; plan.units.len()],
        ..Existing::default()
    };
    let mut bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(out),
        Err(e) => return Err(Error::io(path, "cannot read the results file", e)),
    };
    out.bytes = bytes.clone();
    if bytes.is_empty() {
        return Ok(out);
    }
    // The header is written atomically with the file: anything else first
    // means the file is not a results file of this isac version.
    let header = row::csv_bytes(&[])?;
    if !bytes.starts_with(&header) {
        return Err(Error::Io {
            path: path.to_path_buf(),
            message: "not a results file of this isac version (its header differs); move it away, \
                      or rerun with --fresh to replace it"
                .into(),
        });
    }
    if bytes.last() != Some(&b'\n') {
        let keep = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        let line = bytes[..keep].iter().filter(|&&b| b == b'\n').count() + 1;
        out.warnings.push(format!(
            "{}: line {line} was cut off (an interrupted write, or truncated by hand): left out, its point is recomputed",
            path.display()
        ));
        bytes.truncate(keep);
    }
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(true)
        .from_reader(bytes.as_slice());
    let records = reader.records();
    let mut seen: HashMap<String, u64> = HashMap::new();
    for rec in records {
        let rec = rec.map_err(|e| {
            let line = e.position().map_or(0, |p| p.line());
            damaged(path, line, &format!("not a CSV row ({e})"))
        })?;
        let line = rec.position().map_or(0, |p| p.line());
        let fields: Vec<String> = rec.iter().map(str::to_string).collect();
        let row = row::parse_record(&fields).map_err(|why| damaged(path, line, &why))?;
        let r = &row.result;
        let label = r.point.label();
        if row.context != *ctx {
            let c = &row.context;
            return Err(foreign(
                path,
                line,
                &format!(
                    "is a row of experiment `{}` (seed {}, {} rounds of {} steps), not of `{}` (seed {}, {} rounds of {} steps)",
                    c.experiment, c.seed, c.rounds, c.steps, ctx.experiment, ctx.seed, ctx.rounds, ctx.steps
                ),
            ));
        }
        if plan.row_id(&r.point, r.search) != row.id {
            return Err(foreign(
                path,
                line,
                &format!("{label}: its point_id is not this config's"),
            ));
        }
        let Some(unit) = plan.unit_of(&r.point, r.search, &row.id) else {
            return Err(foreign(path, line, &format!("{label} is not a point of this sweep")));
        };
        if let Unit::Greedy { search } = &plan.units[unit] {
            if r.point.budget() == 0 || r.point.budget() > search.most() {
                return Err(foreign(
                    path,
                    line,
                    &format!(
                        "{label} ({}) is at a budget this search does not reach",
                        search.kind.name()
                    ),
                ));
            }
        }
        if !mine.get(unit).copied().unwrap_or(false) {
            return Err(foreign(path, line, &format!("{label} belongs to another shard")));
        }
        if let Some(first) = seen.insert(row.id.clone(), line) {
            return Err(damaged(path, line, &format!("{label} repeats line {first}")));
        }
        out.rows.push((unit, row.result, fields));
    }
    for (u, unit) in plan.units.iter().enumerate() {
        let rows = || out.rows.iter().filter(move |(v, ..)| *v == u);
        out.complete[u] = match unit {
            Unit::Point { .. } => rows().next().is_some(),
            Unit::Greedy { search } => {
                let found: Vec<&PointResult> = rows().map(|(_, r, _)| r).collect();
                search_complete(search, &found)
            }
        };
    }
    let partial: Vec<usize> = (0..plan.units.len())
        .filter(|&u| !out.complete[u] && out.rows.iter().any(|(v, ..)| *v == u))
        .collect();
    for &u in &partial {
        out.warnings.push(format!(
            "{}: {} was cut short: its rows are recomputed",
            path.display(),
            plan.units[u].label()
        ));
    }
    out.rows.retain(|(u, ..)| !partial.contains(u));
    Ok(out)
}

/// True when `rows` hold every candidate of a greedy search: walking the
/// path from nothing sent, the rows at each budget 1..=most are exactly the
/// step's candidates ([`AllocationSearch::candidates`] of the split kept at the
/// budget before, the step winner on the selection rounds). The rows of a
/// search are appended in one write, so a file cut inside them lacks a
/// later step's candidates.
fn search_complete(search: &AllocationSearch, rows: &[&PointResult]) -> bool {
    if search.kind != crate::config::Search::Greedy {
        return replay_complete(search, rows);
    }
    let objective = crate::base::point::Metric::objective(search.mode);
    let mut current = vec![0; search.obs_dims.len()];
    for budget in 1..=search.most() {
        let expected = search.candidates(&current);
        if expected.is_empty() {
            return true;
        }
        let at: Vec<PointResult> = expected
            .iter()
            .filter_map(|p| rows.iter().find(|r| r.point == *p).map(|r| (*r).clone()))
            .collect();
        let count = rows.iter().filter(|r| r.point.budget() == budget).count();
        if at.len() != expected.len() || count != expected.len() {
            return false;
        }
        current = at[crate::experiment::search::step_winner(&at, objective)]
            .point
            .comp_dims
            .clone();
    }
    true
}

/// True when `rows` are exactly the splits a local or predicted search
/// evaluates: replayed on the stored rows' values
/// ([`crate::experiment::search::local`], [`crate::experiment::search::predicted`]),
/// it finds every split it asks for among them, and there are no others.
fn replay_complete(search: &AllocationSearch, rows: &[&PointResult]) -> bool {
    let lookup = |points: &[crate::base::point::Point]| {
        let found: Option<Vec<PointResult>> = points
            .iter()
            .map(|p| rows.iter().find(|r| r.point == *p).map(|r| (*r).clone()))
            .collect();
        Ok(found)
    };
    let replay = match search.kind {
        crate::config::Search::Predicted => crate::experiment::search::predicted(search, lookup, lookup),
        _ => crate::experiment::search::local(search, lookup),
    };
    matches!(replay, Ok(Some(found)) if found.len() == rows.len())
}

/// An open results journal: appends whole rows, one `write` per batch.
pub struct Journal {
    path: PathBuf,
    file: Mutex<std::fs::File>,
}

/// The CSV lines of `records`, without a header.
fn lines(records: &[Vec<String>]) -> Result<Vec<u8>> {
    let mut w = csv::WriterBuilder::new().has_headers(false).from_writer(Vec::new());
    for r in records {
        w.write_record(r).map_err(|e| Error::encoding("CSV", e))?;
    }
    w.into_inner().map_err(|e| Error::encoding("CSV", e))
}

impl Journal {
    /// Starts the journal at `path`: atomically writes the header and the
    /// `kept` rows (the valid rows of a previous run, or none), then opens
    /// the file for appending.
    pub fn start(path: &Path, kept: &[Vec<String>]) -> Result<Journal> {
        let mut bytes = row::csv_bytes(&[])?;
        bytes.extend(lines(kept)?);
        crate::base::files::write_atomic(path, &bytes)?;
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|e| Error::write(path, "cannot open the results file for appending", e))?;
        Ok(Journal {
            path: path.to_path_buf(),
            file: Mutex::new(file),
        })
    }

    /// Appends `records` in one write (they land together or, after a crash
    /// mid-write, as whole lines and at most one cut-off last line).
    pub fn append(&self, records: &[Vec<String>]) -> Result<()> {
        let bytes = lines(records)?;
        let mut f = self.file.lock().unwrap_or_else(|p| p.into_inner());
        f.write_all(&bytes)
            .and_then(|_| f.flush())
            .map_err(|e| Error::write(&self.path, "cannot append to the results file", e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::point::{Method, Mode, Point};
    use crate::config::Search;
    use crate::experiment::row::Selection;
    use crate::simulation::metrics::PointMetrics;

    /// A greedy row with selection L3 `sel`.
    fn row(comp_dims: &[usize], sel: f64) -> PointResult {
        let point = Point {
            method: Method::Pca,
            mode: Mode::Online,
            obs_dims: vec![1, 3],
            comp_dims: comp_dims.to_vec(),
            bits: Vec::new(),
            loss: None,
            delay: None,
            threshold: None,
            cost_ratio: None,
        };
        PointResult {
            search: Some(Search::Greedy),
            selection: Some(Selection {
                state_mse: None,
                lqr_cost: Some(sel),
            }),
            ..PointResult::new(point, PointMetrics::default(), 0.0)
        }
    }

    #[test]
    fn a_greedy_search_is_complete_with_every_step_of_its_path() {
        let search = AllocationSearch {
            kind: Search::Greedy,
            method: Method::Pca,
            mode: Mode::Online,
            obs_dims: vec![1, 3],
            budgets: vec![1, 3],
            rule: Default::default(),
            bits: Vec::new(),
            state_dim: crate::model::NX,
            loss: None,
            delay: None,
            threshold: None,
        };
        // Budget 1 from (0,0): (1,0) wins over (0,1); budget 2 from (1,0):
        // only (1,1), sensor 0 being full; budget 3: only (1,2).
        let rows = [
            row(&[1, 0], 1.0),
            row(&[0, 1], 2.0),
            row(&[1, 1], 3.0),
            row(&[1, 2], 4.0),
        ];
        let all: Vec<&PointResult> = rows.iter().collect();
        assert!(search_complete(&search, &all));
        // Cut before the last budget, or inside a step.
        assert!(!search_complete(&search, &all[..3]));
        assert!(!search_complete(&search, &[&rows[0], &rows[2], &rows[3]]));
        // Had (0,1) won the first step, budget 2 would hold (1,1) and (0,2).
        let other = [row(&[1, 0], 2.0), row(&[0, 1], 1.0)];
        assert!(!search_complete(&search, &[&other[0], &other[1], &rows[2], &rows[3]]));
        // A row the path never reaches.
        let stray = row(&[0, 3], 1.0);
        assert!(!search_complete(
            &search,
            &[&rows[0], &rows[1], &rows[2], &rows[3], &stray]
        ));
    }

    #[test]
    fn a_local_search_is_complete_with_exactly_the_splits_it_evaluates() {
        let search = AllocationSearch {
            kind: Search::Local,
            method: Method::Pca,
            mode: Mode::Online,
            obs_dims: vec![1, 3],
            budgets: vec![2],
            rule: Default::default(),
            bits: Vec::new(),
            state_dim: crate::model::NX,
            loss: None,
            delay: None,
            threshold: None,
        };
        // Budget 2: blocks (1,0) and (0,2); from (0,2) the block (1,2) does
        // not fit, so (0,2) is kept; its exchanges: (1,1).
        let sel = |c: &[usize]| match c {
            [1, 0] => 3.0,
            [0, 2] => 2.0,
            _ => 1.0,
        };
        let rows: Vec<PointResult> = [[1, 0], [0, 2], [1, 1]].iter().map(|c| row(c, sel(c))).collect();
        let mut all: Vec<&PointResult> = rows.iter().collect();
        assert!(search_complete(&search, &all));
        assert!(!search_complete(&search, &all[..2]), "the exchange step is missing");
        let stray = row(&[0, 1], 1.0);
        all.push(&stray);
        assert!(!search_complete(&search, &all), "a split the search never asks for");
    }
}
