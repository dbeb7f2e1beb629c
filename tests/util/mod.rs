//! What the test modules share: a folder to run in ([`Dir`]), a command builder
//! for the binary that reports everything on an unexpected outcome
//! ([`TestCommand`]), config edits that must change the text ([`edit`]), CSV
//! rows, the one reader of manifests ([`manifest`] and its accessors), and the
//! library set-up of the model tests.

#![allow(dead_code)] // each test module uses its own part of this

use std::collections::HashMap;
use std::ffi::{OsStr, OsString};
use std::fmt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};

use isac::base::point::Mode;
use isac::compress::{Compressor, Pca};
use isac::config;
use isac::simulation::closed_loop::DataSet;
use isac::simulation::metrics::PointMetrics;
use isac::system::System;

mod configs;
#[allow(unused_imports)] // not every test target runs the shared configs
pub use configs::*;

// ------------------------------------------------------------------ folders

/// A folder the binary runs in: a fresh temporary one (deleted on drop), or
/// the repository's root. Names are relative to the folder.
pub struct Dir {
    root: PathBuf,
    _tmp: Option<tempfile::TempDir>,
}

impl Dir {
    /// A new empty temporary folder.
    pub fn new() -> Dir {
        let tmp = tempfile::tempdir().expect("a temporary folder");
        Dir {
            root: tmp.path().to_path_buf(),
            _tmp: Some(tmp),
        }
    }

    /// The repository's root (committed configs, results and golden rows).
    /// Tests only read here: whatever they write goes to a [`Dir::new`].
    pub fn repo() -> Dir {
        Dir {
            root: PathBuf::from(env!("CARGO_MANIFEST_DIR")),
            _tmp: None,
        }
    }

    pub fn path(&self) -> &Path {
        &self.root
    }

    /// The absolute path of `name`, as a string (for `--out` and the like).
    pub fn path_str(&self, name: &str) -> String {
        self.join(name).to_str().expect("a UTF-8 path").to_string()
    }

    pub fn join(&self, name: impl AsRef<Path>) -> PathBuf {
        self.root.join(name)
    }

    /// Writes `name` (creating its folder), returning its path.
    pub fn create(&self, name: &str, contents: impl AsRef<[u8]>) -> PathBuf {
        let path = self.join(name);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).unwrap_or_else(|e| panic!("{}: {e}", parent.display()));
        }
        std::fs::write(&path, contents).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        path
    }

    pub fn mkdir(&self, name: &str) {
        let path = self.join(name);
        std::fs::create_dir_all(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    }

    pub fn read(&self, name: &str) -> String {
        let path = self.join(name);
        std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
    }

    pub fn read_bytes(&self, name: &str) -> Vec<u8> {
        let path = self.join(name);
        std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
    }

    pub fn exists(&self, name: &str) -> bool {
        self.join(name).exists()
    }

    pub fn remove(&self, name: &str) {
        let path = self.join(name);
        std::fs::remove_file(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    }

    pub fn rename(&self, from: &str, to: &str) {
        std::fs::rename(self.join(from), self.join(to)).unwrap_or_else(|e| panic!("{from} -> {to}: {e}"));
    }

    /// The names in folder `name`, in the order the file system lists them.
    pub fn list(&self, name: &str) -> Vec<PathBuf> {
        let path = self.join(name);
        std::fs::read_dir(&path)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
            .map(|e| e.unwrap().path())
            .collect()
    }

    /// Lines in `name` (0 when it does not exist).
    pub fn line_count(&self, name: &str) -> usize {
        std::fs::read(self.join(name)).map_or(0, |b| b.iter().filter(|&&c| c == b'\n').count())
    }

    /// The lines of results file `name` without its `seconds` column.
    pub fn rows(&self, name: &str) -> Vec<String> {
        rows_without_time(&self.join(name))
    }

    /// The rows of results file `name` as column -> value maps.
    pub fn csv(&self, name: &str) -> Vec<Row> {
        csv_rows(&self.join(name))
    }

    /// The manifest `name` (see [`manifest`]).
    pub fn manifest(&self, name: &str) -> Manifest {
        manifest(&self.join(name))
    }

    /// `isac ARGS` run in this folder.
    pub fn isac(&self, args: &[&str]) -> TestCommand {
        let mut cmd = self.command(env!("CARGO_BIN_EXE_isac"));
        cmd.args(args);
        cmd
    }

    /// Any other program run in this folder (e.g. `bash` for the sbatch scripts).
    pub fn command(&self, program: impl AsRef<OsStr>) -> TestCommand {
        let mut cmd = Command::new(program.as_ref());
        cmd.current_dir(&self.root);
        TestCommand {
            cmd,
            program: program.as_ref().to_owned(),
            args: vec![],
            dir: self.root.clone(),
        }
    }
}

// ------------------------------------------------------- external tools

/// The variable that turns every skip for a missing external tool into a
/// failure (`.ci/run` sets it, after installing the tools).
pub const REQUIRE_TOOLS: &str = "ISAC_REQUIRE_TOOLS";

/// Whether `program args...` runs and exits 0 here. When it does not, prints
/// why the calling test skips (and passes), as ripgrep's tests do when a
/// decompression tool is missing; with [`REQUIRE_TOOLS`] set to 1 it panics
/// instead, so that CI never skips.
pub fn tool_works(program: &str, args: &[&str], what: &str) -> bool {
    let outcome = Command::new(program)
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .output();
    let why = match outcome {
        Ok(o) if o.status.success() => return true,
        Ok(o) => format!(
            "`{program} {}` failed: {}",
            args.join(" "),
            String::from_utf8_lossy(&o.stderr).trim()
        ),
        Err(e) => format!("`{program}` cannot be run: {e}"),
    };
    if std::env::var(REQUIRE_TOOLS).is_ok_and(|v| v == "1") {
        panic!("{what} needs {why} ({REQUIRE_TOOLS}=1)");
    }
    eprintln!("skipped: {what} needs {why}");
    false
}

// ---------------------------------------------------------------- commands

/// A command to run in a [`Dir`]. [`ok`](Self::ok), [`fails`](Self::fails) and
/// [`exits`](Self::exits) panic on any other outcome with the full command
/// line, the folder, the exit status, stdout and stderr.
pub struct TestCommand {
    cmd: Command,
    program: OsString,
    args: Vec<OsString>,
    dir: PathBuf,
}

impl TestCommand {
    pub fn arg(&mut self, arg: impl AsRef<OsStr>) -> &mut Self {
        self.cmd.arg(arg.as_ref());
        self.args.push(arg.as_ref().to_owned());
        self
    }

    pub fn args<I, S>(&mut self, args: I) -> &mut Self
    where
        I: IntoIterator<Item = S>,
        S: AsRef<OsStr>,
    {
        for a in args {
            self.arg(a);
        }
        self
    }

    pub fn env(&mut self, key: &str, value: impl AsRef<OsStr>) -> &mut Self {
        self.cmd.env(key, value);
        self
    }

    pub fn env_remove(&mut self, key: &str) -> &mut Self {
        self.cmd.env_remove(key);
        self
    }

    pub fn envs(&mut self, vars: &[(&str, &str)]) -> &mut Self {
        for (k, v) in vars {
            self.cmd.env(k, v);
        }
        self
    }

    /// The command line, as a shell would take it.
    pub fn line(&self) -> String {
        std::iter::once(&self.program)
            .chain(&self.args)
            .map(|a| {
                let a = a.to_string_lossy();
                if !a.is_empty() && a.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=,:@+".contains(c)) {
                    a.into_owned()
                } else {
                    format!("'{}'", a.replace('\'', r"'\''"))
                }
            })
            .collect::<Vec<_>>()
            .join(" ")
    }

    /// Runs to the end, whatever the outcome (it panics only if the program
    /// cannot be started).
    pub fn output(&mut self) -> Outcome {
        let out = self
            .cmd
            .output()
            .unwrap_or_else(|e| panic!("cannot run `{}` in {}: {e}", self.line(), self.dir.display()));
        Outcome {
            status: out.status,
            stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
            stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
            line: self.line(),
            dir: self.dir.clone(),
        }
    }

    /// Runs it and expects success (exit 0).
    #[track_caller]
    pub fn ok(&mut self) -> Outcome {
        let out = self.output();
        if !out.status.success() {
            panic!("expected success\n{out}");
        }
        out
    }

    /// Runs it and expects an input error: exit 2.
    #[track_caller]
    pub fn fails(&mut self) -> Outcome {
        self.exits(2)
    }

    /// Runs it and expects exit code `code`.
    #[track_caller]
    pub fn exits(&mut self, code: i32) -> Outcome {
        let out = self.output();
        if out.status.code() != Some(code) {
            panic!("expected exit {code}\n{out}");
        }
        out
    }

    /// Starts it with stdout and stderr piped, without waiting.
    pub fn spawn(&mut self) -> Running {
        let child = self
            .cmd
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start `{}` in {}: {e}", self.line(), self.dir.display()));
        Running {
            child,
            line: self.line(),
            dir: self.dir.clone(),
        }
    }
}

/// What a finished command did. Its `Display` is the full report.
pub struct Outcome {
    pub status: ExitStatus,
    pub stdout: String,
    pub stderr: String,
    line: String,
    dir: PathBuf,
}

impl Outcome {
    pub fn code(&self) -> Option<i32> {
        self.status.code()
    }
}

impl fmt::Display for Outcome {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(
            f,
            "command: {}\nfolder: {}\nstatus: {}\n--- stdout ---\n{}\n--- stderr ---\n{}",
            self.line,
            self.dir.display(),
            self.status,
            self.stdout,
            self.stderr
        )
    }
}

impl fmt::Debug for Outcome {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        fmt::Display::fmt(self, f)
    }
}

/// A started command (see [`TestCommand::spawn`]).
pub struct Running {
    child: Child,
    line: String,
    dir: PathBuf,
}

impl Running {
    pub fn id(&self) -> u32 {
        self.child.id()
    }

    /// SIGKILL.
    pub fn kill(&mut self) {
        self.child
            .kill()
            .unwrap_or_else(|e| panic!("cannot kill `{}`: {e}", self.line));
    }

    /// Waits for it to end, whatever the outcome.
    pub fn wait(self) -> Outcome {
        let out = self
            .child
            .wait_with_output()
            .unwrap_or_else(|e| panic!("waiting for `{}`: {e}", self.line));
        Outcome {
            status: out.status,
            stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
            stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
            line: self.line,
            dir: self.dir,
        }
    }

    /// Waits for it and expects success.
    #[track_caller]
    pub fn ok(self) -> Outcome {
        let out = self.wait();
        if !out.status.success() {
            panic!("expected success\n{out}");
        }
        out
    }
}

// ------------------------------------------------------------ config edits

/// `text` with every `from` replaced by `to`; panics, naming `from`, when
/// `text` has no `from` (an edit that silently did nothing tests nothing).
#[track_caller]
pub fn edit(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "edit: {from:?} is not in the text:\n{text}");
    text.replace(from, to)
}

// -------------------------------------------------------------- CSV rows

/// A results row: column -> value.
pub type Row = HashMap<String, String>;

/// The rows of a results file as column -> value maps.
pub fn csv_rows(path: &Path) -> Vec<Row> {
    let mut r = csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let header: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    r.records()
        .map(|rec| {
            let rec = rec.unwrap();
            header.iter().cloned().zip(rec.iter().map(String::from)).collect()
        })
        .collect()
}

/// The position of column `name` in the header of CSV `text`.
pub fn column(text: &str, name: &str) -> usize {
    let header = text.lines().next().expect("a header");
    header
        .split(',')
        .position(|c| c == name)
        .unwrap_or_else(|| panic!("no column {name} in {header}"))
}

/// The lines of a CSV file without the `seconds` column (the only one that
/// varies between runs of the same config).
pub fn rows_without_time(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let at = column(&text, "seconds");
    text.lines()
        .map(|l| {
            let mut fields: Vec<&str> = l.split(',').collect();
            fields.remove(at);
            fields.join(",")
        })
        .collect()
}

/// Asserts that an epoch row (`OUT/<name>_epochs.csv`) has the levels of
/// the results row `row` of the same point, number for number (the two
/// files print floats alike; an empty field only matches an empty field).
pub fn assert_same_levels(epoch: &Row, row: &Row, what: &str) {
    for col in [
        "recon_mse",
        "state_mse",
        "lqr_cost",
        "state_mse_vs_uc",
        "lqr_cost_vs_uc",
    ] {
        let (a, b) = (&epoch[col], &row[col]);
        let same = a == b || a.parse::<f64>().ok() == b.parse::<f64>().ok();
        assert!(same, "{what} {col}: epoch row {a} against the results row's {b}");
    }
}

/// Column `col` of a row as a number.
pub fn num(row: &Row, col: &str) -> f64 {
    row[col].parse().unwrap_or_else(|_| panic!("{col} = {:?}", row[col]))
}

/// The cost ratio a paired row reaches: its L3 over the unquantised UC
/// loop's on the same rounds (its L3 less `lqr_cost_vs_uc`).
pub fn cost_ratio_reached(row: &Row) -> f64 {
    num(row, "lqr_cost") / (num(row, "lqr_cost") - num(row, "lqr_cost_vs_uc"))
}

/// The row of `rows` in `mode` that agrees with `row` on every column of
/// `same` (a simulated row's predicted partner, say).
pub fn partner<'a>(rows: &'a [Row], row: &Row, mode: &str, same: &[&str]) -> &'a Row {
    rows.iter()
        .find(|r| r["mode"] == mode && same.iter().all(|&c| r[c] == row[c]))
        .unwrap_or_else(|| panic!("no {mode} row with the {same:?} of {row:?}"))
}

/// The value of `col` in the one row with these coordinates.
pub fn at(rows: &[Row], method: &str, mode: &str, obs: &str, comp: &str, col: &str) -> f64 {
    let hits: Vec<_> = rows
        .iter()
        .filter(|r| r["method"] == method && r["mode"] == mode && r["obs_dims"] == obs && r["comp_dims"] == comp)
        .collect();
    assert_eq!(hits.len(), 1, "{method} {mode} obs={obs} comp={comp}");
    num(hits[0], col)
}

/// The committed run manifests, results/*.json in name order (a budget
/// schedule's `*_schedule.json` has a format of its own and is left out:
/// tests/schedule.rs reruns those).
pub fn committed_manifests() -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = Dir::repo()
        .list("results")
        .into_iter()
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        // The budget-schedule and epoch files have manifests of their own kinds.
        .filter(|p| {
            !["_schedule.json", "_epochs.json"]
                .iter()
                .any(|s| p.to_string_lossy().ends_with(s))
        })
        .collect();
    out.sort();
    out
}

/// The text of the documentation page `docs/<page>` (or `README.md`).
pub fn doc(page: &str) -> String {
    let path = if page == "README.md" {
        Dir::repo().join(page)
    } else {
        Dir::repo().join("docs").join(page)
    };
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The committed rows of results/<name>.csv.
pub fn committed(name: &str) -> Vec<Row> {
    Dir::repo().csv(&format!("results/{name}.csv"))
}

/// The configs whose autoencoder rows are not committed, only their UC,
/// PCA and task rows (`--methods uc,pca,task`); docs/paper.md says which.
/// `ae_rows_are_committed_for_every_config_but_the_pending_ones` holds this
/// list to the files both ways.
pub const AE_PENDING: &[&str] = &[];

/// A committed autoencoder that does not reach PCA's validation MSE (PCA's
/// bar), and the sentence of docs/autoencoder.md that reports it.
#[derive(Debug)]
pub struct BelowBar {
    /// The manifests (results/<name>.json) it is in; empty: any.
    pub configs: &'static [&'static str],
    pub obs_dims: &'static [usize],
    pub sensor: usize,
    pub comp_dim: usize,
    pub doc: &'static str,
}

/// The committed models below PCA's bar, reported in docs/autoencoder.md:
/// the k = obs dim models of `alloc4_ae_small`, where PCA is the identity
/// (error 0), which a ReLU network only approaches; every other committed
/// model reaches the bar (with the warm restarts of `[autoencoder]
/// restarts_below_pca` where its first training does not).
pub const BELOW_PCA_BAR: &[BelowBar] = &[
    BelowBar {
        configs: &["alloc4_ae_small"],
        obs_dims: &[10, 10, 10, 10],
        sensor: 0,
        comp_dim: 10,
        doc: "`alloc4_ae_small`'s four models at k = obs dim = 10 miss it",
    },
    BelowBar {
        configs: &["alloc4_ae_small"],
        obs_dims: &[10, 10, 10, 10],
        sensor: 1,
        comp_dim: 10,
        doc: "`alloc4_ae_small`'s four models at k = obs dim = 10 miss it",
    },
    BelowBar {
        configs: &["alloc4_ae_small"],
        obs_dims: &[10, 10, 10, 10],
        sensor: 2,
        comp_dim: 10,
        doc: "`alloc4_ae_small`'s four models at k = obs dim = 10 miss it",
    },
    BelowBar {
        configs: &["alloc4_ae_small"],
        obs_dims: &[10, 10, 10, 10],
        sensor: 3,
        comp_dim: 10,
        doc: "`alloc4_ae_small`'s four models at k = obs dim = 10 miss it",
    },
];

/// The committed rows of results/<name>.csv when its autoencoder rows are
/// committed; `None` for a config of [`AE_PENDING`].
pub fn committed_ae(name: &str) -> Option<Vec<Row>> {
    (!AE_PENDING.contains(&name)).then(|| committed(name))
}

// --------------------------------------------------------------- manifests
//
// The only code that knows the manifest's layout (its key names): every test
// reads a manifest through `manifest` and the accessors below.

/// A manifest (`<name>.json` beside the results): the library's typed struct.
pub use isac::output::manifest::Manifest;

/// Reads and parses the manifest at `path`.
pub fn manifest(path: &Path) -> Manifest {
    Manifest::read(path).unwrap_or_else(|e| panic!("{e}"))
}

pub fn format_version(m: &Manifest) -> u32 {
    m.provenance.format_version
}

/// The config file the run read, as it was named on the command line.
pub fn config_file(m: &Manifest) -> String {
    m.provenance.config_file.clone()
}

/// The experiment's name (the results' file stem).
pub fn config_name(m: &Manifest) -> String {
    m.provenance.config.name.clone()
}

/// A value of the config the run used, by its dotted config key (e.g. `plant.q_goal`).
pub fn config_value(m: &Manifest, key: &str) -> serde_json::Value {
    let config = serde_json::to_value(&m.provenance.config).expect("a config encodes");
    key.split('.').fold(&config, |v, k| &v[k]).clone()
}

/// The `--set` overrides of the run, in order.
pub fn overrides(m: &Manifest) -> Vec<String> {
    m.provenance.overrides.clone()
}

/// The number of rows of sensor `s`'s observation matrix C.
pub fn sensor_rows(m: &Manifest, s: usize) -> usize {
    m.provenance.sensors[s].c.len()
}

/// Whether the manifest records the controller's gain K (2 rows of N_x).
pub fn has_controller_gain(m: &Manifest) -> bool {
    m.provenance.controller.k.len() == 2 && m.provenance.controller.k.iter().all(|r| r.len() == 4)
}

/// The number of points (one per results row, in row order).
pub fn point_count(m: &Manifest) -> usize {
    m.points.len()
}

/// Point `i`'s method and mode.
pub fn point_kind(m: &Manifest, i: usize) -> (String, String) {
    let p = &m.points[i].point;
    (p.method.name().to_string(), p.mode.name().to_string())
}

/// The standard error of point `i`'s `metric` (`state_mse`, `lqr_cost`).
pub fn point_std_err(m: &Manifest, i: usize, metric: &str) -> f64 {
    let p = &m.points[i];
    match metric {
        "state_mse" => p.state_mse,
        "lqr_cost" => p.lqr_cost,
        _ => panic!("no metric {metric}"),
    }
    .unwrap_or_else(|| panic!("points[{i}].{metric} is undefined"))
    .std_err
}

/// Predicted point `i`'s intermittent-filter bounds, behind lossy links.
pub fn intermittent(m: &Manifest, i: usize) -> Option<isac::simulation::predict::IntermittentOutlook> {
    m.points[i].outlook.as_ref().and_then(|o| o.intermittent.clone())
}

/// The spectral radius of predicted point `i`'s closed loop, if it has an outlook.
pub fn spectral_radius(m: &Manifest, i: usize) -> Option<f64> {
    m.points[i].outlook.as_ref().map(|o| o.spectral_radius)
}

/// Predicted point `i`'s stationary LQR cost, if it has an outlook.
pub fn stationary_lqr_cost(m: &Manifest, i: usize) -> Option<f64> {
    m.points[i].outlook.as_ref()?.stationary.as_ref().map(|s| s.lqr_cost)
}

/// The cache statuses of the manifest's fits, in order (`trained`, `loaded`, ...).
pub fn cache_statuses(m: &Manifest) -> Vec<String> {
    m.fits
        .iter()
        .map(|f| {
            let status = f.cache.as_ref().expect("a trained fit has a cache status").status;
            serde_json::to_value(status).unwrap().as_str().unwrap().to_string()
        })
        .collect()
}

/// insta settings for a manifest snapshot: timings, the git commit and
/// the CPU redacted, and `dir` (where the run wrote) replaced by `[DIR]`.
pub fn manifest_snapshot_settings(dir: &Dir) -> insta::Settings {
    let mut s = snapshot_settings(dir);
    for selector in [
        ".total_seconds",
        ".recording_seconds",
        ".points[].seconds",
        ".fits[].seconds",
    ] {
        s.add_redaction(selector, "[seconds]");
    }
    s.add_redaction(".git_commit", "[commit]");
    s.add_redaction(".cpu", "[cpu]");
    s
}

// ------------------------------------------------------------- bad input

/// Runs each bad input `(what, config text, subcommand args, needle)` as
/// `isac ARGS FILE --out out` in `d` (the config written to `file`) and
/// asserts the standard's refusal: exit 2, one line naming the file and
/// `needle`, and `unwritten` (under `d`) not written. Returns the report of
/// every command and error line, for a snapshot.
pub fn refusals(d: &Dir, file: &str, unwritten: &str, cases: &[(&str, String, Vec<&str>, &str)]) -> String {
    let mut report = String::new();
    for (what, text, cmd, needle) in cases {
        d.create(file, text);
        let mut args = cmd.clone();
        args.extend([file, "--out", "out"]);
        let out = d.isac(&args).output();
        let err = &out.stderr;
        assert_eq!(out.code(), Some(2), "{what}: {out}");
        assert_eq!(err.trim_end().lines().count(), 1, "{what}: one line: {out}");
        assert!(
            err.contains(needle) && err.contains(file),
            "{what}: `{needle}` not in {err}"
        );
        assert!(!d.exists(unwritten), "{what}: nothing written");
        report.push_str(&format!(
            "{what}\n  $ isac {}\n  exit 2: {}\n",
            args.join(" "),
            err.trim_end()
        ));
    }
    report
}

// --------------------------------------------------------------- snapshots

/// insta settings for a snapshot of what ran in `dir`: its path, which
/// differs on every run, replaced by `[DIR]`.
pub fn snapshot_settings(dir: &Dir) -> insta::Settings {
    let mut s = insta::Settings::clone_current();
    s.add_filter(&regex_literal(&dir.path().display().to_string()), "[DIR]");
    s
}

/// A regex matching `text` literally.
pub fn regex_literal(text: &str) -> String {
    text.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '/' || c == '_' {
                c.to_string()
            } else {
                format!("\\x{{{:x}}}", c as u32)
            }
        })
        .collect()
}

// ------------------------------------------------------------ the library

/// A single-sensor experiment with the paper's model and a small data set.
pub fn small(obs_dim: usize, rounds: usize, steps: usize, extra: &str) -> config::Experiment {
    let text = format!(
        "name = \"t\"\nseed = 5\n[[sensors]]\nobs_dim = {obs_dim}\n[simulation]\ntrain_rounds = {rounds}\ntest_rounds = {rounds}\nsteps = {steps}\n[sweep]\nmethods = [\"uc\"]\n{extra}"
    );
    config::parse(&text, "test.toml", "t", &[]).unwrap()
}

/// Evaluates one compressor per sensor on the test rounds.
pub fn evaluate(
    exp: &config::Experiment,
    system: &System,
    obs: usize,
    comp: &dyn Compressor,
    mode: Mode,
) -> PointMetrics {
    let out = system
        .simulate(exp, system.links(&[obs], &[comp]), DataSet::Test, mode, false)
        .unwrap();
    PointMetrics::from_rounds(
        &out.rounds,
        exp.simulation().steps,
        exp.nx(),
        &[obs],
        mode == Mode::Online,
    )
}

/// PCA fitted to `k` dims on the training rounds of an `obs`-row sensor.
pub fn fit_pca(exp: &config::Experiment, system: &System, obs: usize, k: usize) -> Pca {
    let rec = system.record_training(exp, &[obs]).unwrap();
    Pca::fit(&rec[0], k).unwrap()
}

/// Runs `isac run NAME.toml --out out` in `d` on each case's config text
/// (what it is, the text, the key its error must name) and requires each to
/// fail with exit 2 and one line naming the key and the file, without a
/// panic, leaving `out/NAME.csv` (written by the caller) as `precious`.
pub fn assert_refused(d: &Dir, name: &str, cases: Vec<(&str, String, &str)>) {
    let (file, csv) = (format!("{name}.toml"), format!("out/{name}.csv"));
    for (what, text, key) in cases {
        d.create(&file, &text);
        let out = d.isac(&["run", &file, "--out", "out"]).output();
        assert_eq!(out.code(), Some(2), "{what}: {out}");
        let err = out.stderr.trim_end();
        assert_eq!(err.lines().count(), 1, "{what}: one line: {out}");
        assert!(
            err.contains(key) && err.contains(&file),
            "{what}: names {key} and the file: {err}"
        );
        assert!(!err.contains("panicked"), "{what}: {out}");
        assert_eq!(d.read(&csv), "precious", "{what}");
    }
}
