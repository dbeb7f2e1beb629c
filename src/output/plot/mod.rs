//! `isac plot`: one figure per figure of the paper (Figs. 3-7), same panels,
//! axes and log scales, drawn from the CSVs `isac run` wrote, and the
//! task-aware comparison (`task.png`, from `task.csv` and `task_aware.csv`),
//! nonlinear ISAC sensing with the EKF (`nonlinear.png`, from `nonlinear*.csv`),
//! and the rate in bits (`bits.png` and the tables of `bits.md`, from
//! `bits.json`, `bound/fig3_bound.*` and the coded rows of `bits_coded.csv`
//! and `innovation.csv`), and budgets that change over time
//! (`allocation_time.png`, from `fig7_markov_schedule.*` and
//! `alloc8_markov_schedule.*`), and links that lose and delay packets
//! (`lossy.png`, from `lossy.csv` and `lossy_delay.csv`). Our series are
//! lines with filled markers, crosses where the row's steady-state loop is
//! unstable (`spectral_radius` >= 1: its mean depends on the horizon); the
//! paper's values (`results/paper/values.csv`) are hollow markers of the
//! same colour. SVG and PNG; text is rendered
//! from a bundled DejaVu Sans, so no system font is needed.

use std::path::{Path, PathBuf};

use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::base::error::{Error, Result};
use crate::base::point::{join, Method};
use crate::compress::autoencoder::Standardise;
use crate::experiment::bound::{BoundManifest, BoundRow};
use crate::experiment::row;
use crate::experiment::schedule::{PolicyRecord, ScheduleManifest, ScheduleRow};
use crate::experiment::training_curve::EpochRow;
use crate::model::budget::Policy;
use crate::output::manifest::{Manifest, PointRecord};
use crate::output::rate::{self, CodedTable, RateTable};
use crate::output::{paper, summary};

mod beyond_figures;
mod draw;
mod panels;
mod paper_figures;
mod rows;
#[cfg(test)]
mod tests;

use self::beyond_figures::*;
use self::draw::*;
use self::panels::*;
use self::paper_figures::*;
use self::rows::*;

/// The font every label is drawn with.
const FONT: &[u8] = include_bytes!("DejaVuSans.ttf");

/// Pixel size of one panel.
const PANEL: (u32, u32) = (520, 440);

/// Table I as text: every row of `path` (a results CSV, each row checked),
/// with L2 and L3 and the paper's values beside them ([`summary::table`]).
fn table(path: &Path) -> Result<String> {
    let rows = row::read(path)?;
    Ok(summary::table("table1", &rows, &rows))
}

/// Reads the rows of a bound CSV; errors name the file.
fn read_bound(path: &Path) -> Result<Vec<BoundRow>> {
    let bad = |msg: String| Error::io(path, "cannot read the bound", std::io::Error::other(msg));
    let mut reader = csv::Reader::from_path(path).map_err(|e| bad(e.to_string()))?;
    reader
        .deserialize()
        .collect::<std::result::Result<Vec<BoundRow>, _>>()
        .map_err(|e| bad(e.to_string()))
}

/// The panels of figure `fig` from its rows.
fn panels(fig: &str, rows: &[Row]) -> Vec<Panel> {
    match fig {
        "fig6" => fig6(rows),
        "fig7" => fig7(rows),
        _ => single_sensor(fig, rows),
    }
}

/// Renders every figure whose CSV is in `results` to `out` as
/// `<fig>.svg` and `<fig>.png`; returns the files written.
pub fn run(results: &Path, out: &Path, log: &dyn Fn(&str)) -> Result<Vec<PathBuf>> {
    // Registering twice (a second call in one process) is harmless.
    plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
        .map_err(|_| Error::Numerical("the bundled font does not load".into()))?;
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, "cannot create the figure folder", e))?;
    let mut written = Vec::new();
    let mut figures: Vec<(&str, Vec<Panel>)> = Vec::new();
    // The rows of an optional results file of `results`.
    let optional = |name: &str| -> Result<Option<Vec<Row>>> {
        let path = results.join(name);
        path.exists().then(|| read_rows(&path)).transpose()
    };
    for fig in ["fig3", "fig4", "fig5", "fig6", "fig7"] {
        let csv = results.join(format!("{fig}.csv"));
        if !csv.exists() {
            log(&format!("{}: not found, {fig} skipped", csv.display()));
            continue;
        }
        figures.push((fig, panels(fig, &read_rows(&csv)?)));
    }
    let (nominal, aware) = (results.join("task.csv"), results.join("task_aware.csv"));
    if nominal.exists() && aware.exists() {
        figures.push(("task", task_figure(&read_rows(&nominal)?, &read_rows(&aware)?)));
    }
    let nonlinear = results.join("nonlinear.csv");
    if nonlinear.exists() {
        let (aware, two) = (optional("nonlinear_aware.csv")?, optional("nonlinear_two.csv")?);
        // Its autoencoder rows may still be pending (UC only): no series then.
        let has_ae = |rows: &Vec<Row>| rows.iter().any(|r| r.method == "ae");
        let task = optional("nonlinear_task.csv")?.filter(has_ae);
        let two_task = optional("nonlinear_two_task.csv")?.filter(has_ae);
        figures.push((
            "nonlinear",
            nonlinear_figure(
                &read_rows(&nonlinear)?,
                aware.as_deref(),
                task.as_deref(),
                two.as_deref(),
                two_task.as_deref(),
            ),
        ));
    }
    let (bits, bound) = (results.join("bits.json"), results.join("bound").join("fig3_bound"));
    let bound_csv = bound.with_extension("csv");
    if bits.exists() && bound_csv.exists() {
        // Fig. 3's quantised sweep, then the autoencoders trained with the
        // quantiser in the loop, where their rows are committed.
        let mut runs = vec![Manifest::read(&bits)?];
        for name in QUANTISER_TRAINED {
            let path = results.join(format!("{name}.json"));
            if path.exists() {
                runs.push(Manifest::read(&path)?);
            }
        }
        let runs: Vec<&Manifest> = runs.iter().collect();
        let curve = read_bound(&bound_csv)?;
        // The entropy-coded links and the innovation code, where committed.
        let mut coded = Vec::new();
        for name in CODED {
            let path = results.join(format!("{name}.csv"));
            if path.exists() {
                coded.extend(row::read(&path)?);
            }
        }
        let mut panels = bits_figure(&runs, &curve, &[20]);
        if !coded.is_empty() {
            panels.push(coded_panel(&coded, &curve, &[20]));
        }
        figures.push(("bits", panels));
        let bound = BoundManifest::read(&bound.with_extension("json"))?;
        if let Some(table) = RateTable::of(&runs, &bound, &[20]) {
            let mut text = table.markdown();
            if let Some(coded) = CodedTable::of(&coded, &bound, &[20]) {
                text += "\n";
                text += &coded.markdown();
            }
            let path = out.join("bits.md");
            crate::base::files::write_atomic(&path, text.as_bytes())?;
            log(&format!("bits: {}", path.display()));
            written.push(path);
        }
    }
    let lossy = results.join("lossy.csv");
    if lossy.exists() {
        let (delays, trigger) = (optional("lossy_delay.csv")?, optional("lossy_trigger.csv")?);
        figures.push((
            "lossy",
            lossy_figure(&read_rows(&lossy)?, delays.as_deref(), trigger.as_deref()),
        ));
    }
    let bits_alloc = results.join("bits_alloc.json");
    if bits_alloc.exists() {
        figures.push(("bits_alloc", bits_alloc_figure(&Manifest::read(&bits_alloc)?)));
    }
    if let Some(two) = read_schedule(results, "fig7_markov")? {
        let eight = read_schedule(results, "alloc8_markov")?;
        figures.push(("allocation_time", allocation_figure(&two, eight.as_ref())));
    }
    let epoch_runs = EPOCH_RUNS
        .iter()
        .map(|name| results.join(format!("{name}_epochs.csv")))
        .filter(|p| p.exists())
        .map(|p| read_epochs(&p))
        .collect::<Result<Vec<_>>>()?;
    if !epoch_runs.is_empty() {
        figures.push(("ae_training", epochs_figure(&epoch_runs)));
    }
    let table1 = results.join("table1.csv");
    if table1.exists() {
        let text = table(&table1)?;
        let path = out.join("table1.txt");
        crate::base::files::write_atomic(&path, text.as_bytes())?;
        log(&format!("table1: {}", path.display()));
        written.push(path);
    }
    for (fig, panels) in figures {
        let size = (PANEL.0 * panels.len() as u32, PANEL.1);
        let svg = out.join(format!("{fig}.svg"));
        let png = out.join(format!("{fig}.png"));
        let fail = |path: &Path, e: String| Error::io(path, "cannot draw the figure", std::io::Error::other(e));
        // Both drawn aside and moved into place, so an old figure is replaced whole.
        let mut text = String::new();
        draw(
            &SVGBackend::with_string(&mut text, size).into_drawing_area(),
            fig,
            &panels,
        )
        .map_err(|e| fail(&svg, e.to_string()))?;
        crate::base::files::write_atomic(&svg, text.as_bytes())?;
        let tmp = out.join(format!(".{fig}.tmp.png"));
        draw(&BitMapBackend::new(&tmp, size).into_drawing_area(), fig, &panels)
            .map_err(|e| fail(&png, e.to_string()))?;
        std::fs::rename(&tmp, &png).map_err(|e| Error::io(&png, "cannot write the figure", e))?;
        log(&format!("{fig}: {} and {}", svg.display(), png.display()));
        written.push(svg);
        written.push(png);
    }
    Ok(written)
}
