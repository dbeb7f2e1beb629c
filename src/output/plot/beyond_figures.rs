//! The figures beyond the paper: the task encoder, the training curves,
//! nonlinear sensing, the rate in bits, the two-sensor case in bits,
//! budgets over time, and links that lose and delay packets.

#[allow(unused_imports)]
use super::*;

/// Beyond the paper (`task.png`): L3 and L2 of UC, PCA, the autoencoder
/// and the task-aware encoder, simulated online, with the nominal filter
/// (`task.csv`) and the distortion-aware one (`task_aware.csv`); against the
/// comp dim at obs 20, and against the obs dim at comp 3.
pub(super) fn task_figure(nominal: &[Row], aware: &[Row]) -> Vec<Panel> {
    let mut panels = Vec::new();
    for (m, y_label) in [("lqr_cost", "L3 LQR cost"), ("state_mse", "L2 state MSE")] {
        for by_comp in [true, false] {
            let mut list = Vec::new();
            let on_panel = move |r: &Row| {
                if by_comp {
                    (r.obs[0] == 20).then_some(r.comp[0] as f64)
                } else {
                    (r.comp[0] == 3).then_some(r.obs[0] as f64)
                }
            };
            for method in ["pca", "ae", "task"] {
                for (filter, rows) in [("nominal", nominal), ("aware", aware)] {
                    list.push(series(
                        format!("{method}-{filter}"),
                        rows,
                        |r| is(r, method, "online") && on_panel(r).is_some(),
                        |r| metric(r, m, 0).and_then(|y| on_panel(r).map(|x| (x, y))),
                    ));
                }
            }
            if by_comp {
                list.push(level(
                    "uc-20",
                    nominal,
                    |r| is(r, "uc", "online") && r.obs[0] == 20,
                    |r| metric(r, m, 0),
                ));
            } else {
                list.push(series(
                    "uc",
                    nominal,
                    |r| is(r, "uc", "online"),
                    |r| metric(r, m, 0).map(|y| (r.obs[0] as f64, y)),
                ));
            }
            panels.push(Panel {
                linear: false,
                title: format!(
                    "{} {}",
                    if m == "lqr_cost" { "L3" } else { "L2" },
                    if by_comp { "at obs 20" } else { "at comp 3" }
                ),
                metric: m,
                x_label: if by_comp { "compression dim" } else { "observation dim" },
                y_label,
                series: list,
            });
        }
    }
    panels
}

/// The configs of the reconstruction-control trade-off over training
/// (`ae_training.png`): one per standardisation.
pub(super) const EPOCH_RUNS: [&str; 2] = ["ae_training", "ae_training_per_component"];

/// Beyond the paper (`ae_training.png`): L1 (offline) and L2
/// (online and offline) and L3 (online) paired to the uncompressed loop on
/// the same rounds (UC is the zero line), of each autoencoder against the
/// training epoch whose weights it uses, one series per (standardisation,
/// comp dim), from the `<name>_epochs.csv` of [`EPOCH_RUNS`]; linear axes.
pub(super) fn epochs_figure(runs: &[Vec<EpochRow>]) -> Vec<Panel> {
    let rows: Vec<&EpochRow> = runs.iter().flatten().collect();
    let first = |s: &str| s.split(';').next().and_then(|v| v.parse::<f64>().ok());
    let mut keys: Vec<(bool, String)> = rows
        .iter()
        .map(|r| (r.standardise != Standardise::Global, r.comp_dims.clone()))
        .collect();
    keys.sort();
    keys.dedup();
    let panel = |title: &str, metric: &'static str, y_label: &'static str, mode: &str| {
        let value = |r: &EpochRow| match metric {
            "recon_mse" => first(&r.recon_mse),
            "state_mse" => r.state_mse_vs_uc,
            _ => r.lqr_cost_vs_uc,
        };
        let mut list: Vec<Series> = keys
            .iter()
            .map(|(per_component, k)| {
                let name = if *per_component { "per-component" } else { "global" };
                let mut points: Vec<(f64, f64)> = rows
                    .iter()
                    .filter(|r| {
                        r.mode == mode && &r.comp_dims == k && (r.standardise != Standardise::Global) == *per_component
                    })
                    .filter_map(|r| value(r).map(|y| (r.epoch as f64, y)))
                    .collect();
                points.sort_by(|a, b| a.0.total_cmp(&b.0));
                Series {
                    name: format!("ae-{name} k={k}"),
                    unstable: vec![false; points.len()],
                    points,
                    ..Series::default()
                }
            })
            .collect();
        if metric != "recon_mse" {
            list.push(Series {
                name: "uc".into(),
                points: vec![(0.0, 0.0)],
                level: true,
                ..Series::default()
            });
        }
        Panel {
            title: title.to_string(),
            linear: true,
            metric,
            x_label: "training epoch of the weights",
            y_label,
            series: list,
        }
    };
    vec![
        panel("(a) L1, offline", "recon_mse", "L1 recon MSE", "offline"),
        panel("(b) L2 - UC, online", "state_mse", "L2 minus UC's (paired)", "online"),
        panel("(c) L2 - UC, offline", "state_mse", "L2 minus UC's (paired)", "offline"),
        panel("(d) L3 - UC, online", "lqr_cost", "L3 minus UC's (paired)", "online"),
    ]
}

/// Reads `OUT/<name>_epochs.csv` (typed rows); errors name the file.
pub(super) fn read_epochs(path: &Path) -> Result<Vec<EpochRow>> {
    let bad = |msg: String| Error::io(path, "cannot read the epoch rows", std::io::Error::other(msg));
    let mut reader = csv::Reader::from_path(path).map_err(|e| bad(e.to_string()))?;
    reader
        .deserialize()
        .map(|r| r.map_err(|e| bad(e.to_string())))
        .collect()
}

/// Beyond the paper (`nonlinear.png`): one ISAC array node
/// tracked by the EKF (`nonlinear.csv`; the distortion-aware EKF from
/// `nonlinear_aware.csv`, and the task-trained autoencoder from
/// `nonlinear_task.csv`, when present): L1, L2 and L3 of PCA and the
/// autoencoder, online, against the comp dim, with UC as a level; and, from
/// `nonlinear_two.csv` when present, L3 of the array node fused with a
/// linear one, both at the comp dim (with the task-trained autoencoder of
/// `nonlinear_two_task.csv`, when present).
pub(super) fn nonlinear_figure(
    one: &[Row],
    aware: Option<&[Row]>,
    task: Option<&[Row]>,
    two: Option<&[Row]>,
    two_task: Option<&[Row]>,
) -> Vec<Panel> {
    let x = |r: &Row| r.comp[0] as f64;
    let mut panels: Vec<Panel> = METRICS
        .iter()
        .map(|&(m, title, y_label)| {
            let mut list = Vec::new();
            for method in ["pca", "ae"] {
                list.push(series(
                    method,
                    one,
                    |r| is(r, method, "online"),
                    |r| metric(r, m, 0).map(|y| (x(r), y)),
                ));
                if let Some(rows) = aware.filter(|_| m != "recon_mse") {
                    list.push(series(
                        format!("{method}-aware"),
                        rows,
                        |r| is(r, method, "online"),
                        |r| metric(r, m, 0).map(|y| (x(r), y)),
                    ));
                }
            }
            if let Some(rows) = task {
                // The task-trained autoencoder (`loss = "control"`).
                list.push(series(
                    "ae-control",
                    rows,
                    |r| is(r, "ae", "online"),
                    |r| metric(r, m, 0).map(|y| (x(r), y)),
                ));
            }
            if m != "recon_mse" {
                list.push(level("uc", one, |r| is(r, "uc", "online"), |r| metric(r, m, 0)));
            }
            Panel {
                linear: false,
                title: format!("{title}, array node"),
                metric: m,
                x_label: "compression dim",
                y_label,
                series: list,
            }
        })
        .collect();
    if let Some(rows) = two {
        let mut list: Vec<Series> = ["pca", "ae"]
            .iter()
            .map(|&method| series(method, rows, |r| is(r, method, "online"), |r| r.lqr.map(|y| (x(r), y))))
            .collect();
        if let Some(task) = two_task {
            list.push(series(
                "ae-control",
                task,
                |r| is(r, "ae", "online"),
                |r| r.lqr.map(|y| (x(r), y)),
            ));
        }
        list.push(level("uc", rows, |r| is(r, "uc", "online"), |r| r.lqr));
        panels.push(Panel {
            linear: false,
            title: "(d) LQR cost, array + linear node".into(),
            metric: "lqr_cost",
            x_label: "compression dim (each sensor)",
            y_label: "L3 LQR cost",
            series: list,
        });
    }
    panels
}

/// Beyond the paper (`bits_alloc.png`): the two-sensor case
/// (Table I's sensors, R1 = I and R2 = 10 I) in bits, from `bits_alloc.json`:
/// simulated L3 against fixed-rate bits per step, as the lower envelope over
/// every (comp dim, bits) choice that sends from the low-noise sensor only,
/// from the noisy one only, and from both, with the unquantised UC loop of
/// both sensors as a level.
pub(super) fn bits_alloc_figure(run: &Manifest) -> Vec<Panel> {
    let (rows, _) = rate::quantised_rows(run, &[20, 20]);
    let online: Vec<&PointRecord> = rows
        .into_iter()
        .filter(|r| r.point.mode == crate::base::point::Mode::Online)
        .collect();
    let uc = online.iter().find_map(|r| rate::uc_lqr_cost(r));
    let cap = COST_SHOWN * uc.unwrap_or(f64::INFINITY);
    let sends = |r: &PointRecord, s: usize| r.point.comp_dims.get(s).is_some_and(|&k| k > 0);
    // 0: the low-noise sensor only, 1: the noisy one only, 2: both.
    let kind = |r: &PointRecord| match (sends(r, 0), sends(r, 1)) {
        (true, false) => Some(0),
        (false, true) => Some(1),
        (true, true) => Some(2),
        (false, false) => None,
    };
    let names = ["sensor 1 only (R = I)", "sensor 2 only (R = 10 I)", "both sensors"];
    let mut series: Vec<Series> = names
        .iter()
        .enumerate()
        .map(|(i, name)| Series {
            name: (*name).into(),
            points: frontier(
                online
                    .iter()
                    .filter(|r| kind(r) == Some(i))
                    .filter_map(|r| Some((rate::fixed_rate(r)?, r.lqr_cost?.mean)))
                    .filter(|p| p.0 <= BITS_SHOWN && p.1 <= cap)
                    .collect(),
            ),
            ..Series::default()
        })
        .collect();
    series.push(Series {
        name: "uc-unquantised".into(),
        points: uc.map(|v| vec![(0.0, v)]).unwrap_or_default(),
        level: true,
        ..Series::default()
    });
    vec![Panel {
        title: "L3, two sensors, PCA dithered (simulated)".into(),
        linear: true,
        metric: "lqr_cost",
        x_label: "bits per step (fixed-rate)",
        y_label: "L3 LQR cost",
        series,
    }]
}

/// The steps the allocation figure's path panels show.
pub(super) const PATH_STEPS: usize = 100;

/// Beyond the paper (`allocation_time.png`): under the Markov
/// budget of `fig7_markov`, (a) the budget and the split the dynamic
/// policy gives each sensor over the first steps of the first channel
/// path (PCA), (b) the static
/// policy's; (c) online L3 of every policy for every method of
/// `fig7_markov` and, when present, `alloc8_markov` (paired standard
/// errors in the CSVs).
pub(super) fn allocation_figure(two: &ScheduleRun, eight: Option<&ScheduleRun>) -> Vec<Panel> {
    let path_panel = |policy: Policy, title: &str| {
        let mut list = Vec::new();
        let record = two
            .0
            .policies
            .iter()
            .find(|p| p.policy == policy && p.method == Method::Pca);
        let channel = |p: &PolicyRecord| two.0.channels.iter().find(|c| c.sweep == p.sweep);
        if let Some((rec, path)) = record.and_then(|p| Some((p.paths.first()?, channel(p)?.paths.first()?))) {
            let steps = path.budgets.len().min(PATH_STEPS);
            list.push(Series {
                name: "budget".into(),
                points: (0..steps).map(|t| ((t + 1) as f64, path.budgets[t] as f64)).collect(),
                bare: true,
                ..Default::default()
            });
            for s in 0..rec.splits.first().map_or(0, Vec::len) {
                list.push(Series {
                    name: format!("sensor {}", s + 1),
                    points: (0..steps)
                        .map(|t| ((t + 1) as f64, rec.splits[rec.split_of_step[t]][s] as f64))
                        .collect(),
                    bare: true,
                    ..Default::default()
                });
            }
        }
        Panel {
            title: title.into(),
            linear: true,
            metric: "",
            x_label: "step",
            y_label: "dims sent",
            series: list,
        }
    };
    // One case per (experiment, method), in row order; each policy's point
    // at its case (a policy a case did not run is left out).
    let online: Vec<&ScheduleRow> = std::iter::once(two)
        .chain(eight)
        .flat_map(|run| run.1.iter().filter(|r| r.mode == "online"))
        .collect();
    let mut cases: Vec<(&str, &str)> = Vec::new();
    for r in &online {
        if !cases.contains(&(r.experiment.as_str(), r.method.as_str())) {
            cases.push((&r.experiment, &r.method));
        }
    }
    let mut cost = Vec::new();
    for policy in [Policy::Static, Policy::Dynamic, Policy::Lookahead] {
        let (mut points, mut labels) = (Vec::new(), Vec::new());
        for r in online.iter().filter(|r| r.policy == policy.name()) {
            if let Some(y) = r.lqr_cost {
                let case = cases
                    .iter()
                    .position(|c| *c == (r.experiment.as_str(), r.method.as_str()));
                points.push(((case.unwrap_or(0) + 1) as f64, y));
                let sensors = r.obs_dims.split(';').count();
                labels.push(if policy == Policy::Dynamic {
                    format!("{} S={sensors}", r.method)
                } else {
                    String::new()
                });
            }
        }
        if !points.is_empty() {
            cost.push(Series {
                name: policy.name().into(),
                points,
                labels,
                scatter: true,
                ..Default::default()
            });
        }
    }
    vec![
        path_panel(Policy::Dynamic, "(a) dynamic split, PCA, 2 sensors"),
        path_panel(Policy::Static, "(b) static split, PCA, 2 sensors"),
        Panel {
            title: "(c) L3 online, per policy".into(),
            linear: true,
            metric: "lqr_cost",
            x_label: "case",
            y_label: "L3 LQR cost",
            series: cost,
        },
    ]
}

/// A budget-schedule run: its manifest and rows.
type ScheduleRun = (ScheduleManifest, Vec<ScheduleRow>);

/// Reads `OUT/<name>_schedule.{json,csv}`; `None` when absent.
pub(super) fn read_schedule(results: &Path, name: &str) -> Result<Option<ScheduleRun>> {
    let (json, csv) = (
        results.join(format!("{name}_schedule.json")),
        results.join(format!("{name}_schedule.csv")),
    );
    if !(json.exists() && csv.exists()) {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&json).map_err(|e| Error::io(&json, "cannot read", e))?;
    let manifest: ScheduleManifest = serde_json::from_str(&text)
        .map_err(|e| Error::io(&json, "cannot read the schedule manifest", std::io::Error::other(e)))?;
    let bad = |e: csv::Error| Error::io(&csv, "cannot read schedule rows", std::io::Error::other(e));
    let rows = csv::Reader::from_path(&csv)
        .map_err(bad)?
        .deserialize()
        .collect::<std::result::Result<Vec<ScheduleRow>, _>>()
        .map_err(bad)?;
    Ok(Some((manifest, rows)))
}

/// The lower envelope of `points`: sorted by x, each kept when its y is
/// below every point with a smaller or equal x (what the cheapest scheme at
/// each rate achieves).
pub(super) fn frontier(mut points: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    points.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let mut out: Vec<(f64, f64)> = Vec::new();
    for p in points {
        if out.last().is_none_or(|q| p.1 < q.1) {
            out.push(p);
        }
    }
    out
}

/// The runs of the autoencoder trained with the link's quantiser
/// (`configs/bits_ae_*.toml`) that the bits figure and table add to `bits.json`'s schemes.
pub(super) const QUANTISER_TRAINED: [&str; 2] = ["bits_ae_noise", "bits_ae_straight"];

/// The runs with coded streams (entropy-coded links, the innovation code)
/// that the bits figure's coded panel and `bits.md`'s second table read.
pub(super) const CODED: [&str; 2] = ["bits_coded", "innovation"];

/// The bits figure's x range: rates above this are off the panel.
pub(super) const BITS_SHOWN: f64 = 64.0;

/// The bits figure's y range: costs above this multiple of the reference
/// (unquantised UC, or J_LQG) are off the panel.
pub(super) const COST_SHOWN: f64 = 2.0;

/// Beyond the paper (`bits.png`): L3 against bits per step at
/// obs 20 for every quantised scheme of `runs` (`bits.json`, then the
/// quantiser-trained autoencoders' runs; [`rate::schemes`]), as the lower
/// envelope over comp dims and bits per component: simulated against
/// fixed-rate and entropy-coded bits, with the unquantised UC loop; and the
/// predictor's stationary L3 of the linear schemes against fixed-rate bits,
/// with the bound of `isac bound` (`bound`, its curve at the same obs dims)
/// and J_LQG.
pub(super) fn bits_figure(runs: &[&Manifest], bound: &[BoundRow], obs: &[usize]) -> Vec<Panel> {
    use crate::base::point::Mode;
    let schemes = rate::schemes(runs, obs);
    let envelope = |scheme: &rate::Scheme,
                    mode: Mode,
                    x: &dyn Fn(&PointRecord) -> Option<f64>,
                    y: &dyn Fn(&PointRecord) -> Option<f64>,
                    cap: f64| {
        let points: Vec<(f64, f64)> = scheme
            .rows
            .iter()
            .filter(|r| r.point.mode == mode)
            .filter_map(|r| Some((x(r)?, y(r)?)))
            .filter(|p| p.0 <= BITS_SHOWN && p.1 <= cap)
            .collect();
        Series {
            name: format!("{}-dithered", scheme.name),
            points: frontier(points),
            ..Series::default()
        }
    };
    let fixed = rate::fixed_rate;
    let entropy = |r: &PointRecord| r.entropy_bits_per_step;
    let l3 = |r: &PointRecord| r.lqr_cost.map(|e| e.mean);
    let stationary = |r: &PointRecord| r.outlook.as_ref()?.stationary.as_ref().map(|s| s.lqr_cost);
    // UC's unquantised L3 on the same rounds.
    let uc = schemes
        .iter()
        .flat_map(|s| &s.rows)
        .find(|r| r.point.mode == Mode::Online)
        .and_then(|r| rate::uc_lqr_cost(r));
    let uc_level = || Series {
        name: "uc-unquantised".into(),
        points: uc.map(|v| vec![(0.0, v)]).unwrap_or_default(),
        level: true,
        ..Series::default()
    };
    let label = join(obs);
    let mut panels = Vec::new();
    for (title, x, x_label) in [
        (
            "L3, fixed-rate",
            &fixed as &dyn Fn(&PointRecord) -> Option<f64>,
            "bits per step (fixed-rate)",
        ),
        ("L3, entropy-coded", &entropy, "bits per step (empirical entropy)"),
    ] {
        let mut series: Vec<Series> = schemes
            .iter()
            .map(|s| envelope(s, Mode::Online, x, &l3, COST_SHOWN * uc.unwrap_or(f64::INFINITY)))
            .collect();
        series.push(uc_level());
        panels.push(Panel {
            title: format!("{title}, obs {label} (simulated)"),
            linear: true,
            metric: "lqr_cost",
            x_label,
            y_label: "L3 LQR cost",
            series,
        });
    }
    let curve: Vec<(f64, f64)> = bound
        .iter()
        .filter(|b| b.obs_dims == label && b.bits_per_step <= BITS_SHOWN)
        .map(|b| (b.bits_per_step, b.lqr_cost))
        .collect();
    let j_lqg = curve.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
    let cap = COST_SHOWN * j_lqg;
    let mut series: Vec<Series> = schemes
        .iter()
        .filter(|s| s.method.is_linear())
        .map(|s| envelope(s, Mode::Predicted, &fixed, &stationary, cap))
        .collect();
    let curve: Vec<(f64, f64)> = curve.into_iter().filter(|p| p.1 <= cap).collect();
    series.push(Series {
        name: "bound".into(),
        points: curve,
        ..Series::default()
    });
    if j_lqg.is_finite() {
        series.push(Series {
            name: "J_LQG".into(),
            points: vec![(0.0, j_lqg)],
            level: true,
            ..Series::default()
        });
    }
    panels.push(Panel {
        title: format!("stationary L3, obs {label} (predicted)"),
        linear: true,
        metric: "lqr_cost",
        x_label: "bits per step (fixed-rate)",
        y_label: "L3 LQR cost",
        series,
    });
    panels
}

/// The coded panel of `bits.png`: each coded scheme's cost ratio reached
/// (L3 over the unquantised UC loop's on the same rounds) against the
/// coded streams' bits per step (`bits_coded.csv`, `innovation.csv`;
/// [`rate::coded_schemes`]), as the lower envelope, with the bound's
/// J / J_LQG against its bits: the horizontal distance from a scheme's
/// curve to the bound's is its gap to the limit.
pub(super) fn coded_panel(coded: &[row::PointResult], bound: &[BoundRow], obs: &[usize]) -> Panel {
    let label = join(obs);
    let mut series: Vec<Series> = rate::coded_schemes(coded, obs)
        .into_iter()
        .map(|(method, rows)| Series {
            // A quantised link's scheme keeps its colour of the other panels.
            name: match method.is_innovation() {
                true => method.name().to_string(),
                false => format!("{}-dithered", method.name()),
            },
            points: frontier(
                rows.iter()
                    .map(|c| (c.coded_bits_per_step, c.cost_ratio))
                    .filter(|p| p.0 <= BITS_SHOWN && p.1 <= CODED_RATIO_SHOWN)
                    .collect(),
            ),
            ..Series::default()
        })
        .collect();
    let curve: Vec<&BoundRow> = bound.iter().filter(|b| b.obs_dims == label).collect();
    let j_lqg = curve.iter().map(|b| b.lqr_cost).fold(f64::INFINITY, f64::min);
    series.push(Series {
        name: "bound".into(),
        points: curve
            .iter()
            .map(|b| (b.bits_per_step, b.lqr_cost / j_lqg))
            .filter(|p| p.0 <= BITS_SHOWN && p.1 <= CODED_RATIO_SHOWN)
            .collect(),
        ..Series::default()
    });
    Panel {
        title: format!("cost ratio, coded, obs {label} (simulated)"),
        linear: true,
        metric: "cost_ratio",
        x_label: "bits per step (range-coded streams)",
        y_label: "L3 / L3 of the unquantised loop",
        series,
    }
}

/// The coded panel's y range: cost ratios above it are off the panel.
pub(super) const CODED_RATIO_SHOWN: f64 = 1.3;

/// One x axis of the lossy figure: its rows, its label, and each row's x.
type Axis<'r> = (&'r [Row], &'static str, fn(&Row) -> f64);

/// Beyond the paper (`lossy.png`): L2 and L3 of UC, PCA, the task-aware
/// encoder and the autoencoder at each comp dim, online at obs 20, against
/// every link's loss probability (`lossy.csv`; an ideal row is loss 0) and
/// against its delay in steps (`lossy_delay.csv`, when present); log
/// axes (the unstable loops' costs are orders of magnitude above the
/// others'). With `lossy_trigger.csv`: L3 against the dims sent per step, each
/// event-triggered scheme over its thresholds beside each scheme sending
/// every step over its comp dims (log axis).
pub(super) fn lossy_figure(losses: &[Row], delays: Option<&[Row]>, trigger: Option<&[Row]>) -> Vec<Panel> {
    let mut panels = Vec::new();
    let axes: [Axis<'_>; 2] = [
        (losses, "loss probability", |r| r.loss.unwrap_or(0.0)),
        (delays.unwrap_or(&[]), "delay (steps)", |r| r.delay.unwrap_or(0) as f64),
    ];
    for (rows, x_label, x) in axes.into_iter().filter(|a| !a.0.is_empty()) {
        for (m, y_label) in [("state_mse", "L2 state MSE"), ("lqr_cost", "L3 LQR cost")] {
            let mut list = vec![series(
                "uc",
                rows,
                |r| is(r, "uc", "online"),
                |r| metric(r, m, 0).map(|y| (x(r), y)),
            )];
            for method in ["pca", "task", "ae"] {
                let mut ks: Vec<usize> = rows.iter().filter(|r| r.method == method).map(|r| r.comp[0]).collect();
                ks.sort_unstable();
                ks.dedup();
                for k in ks {
                    list.push(series(
                        format!("{method} k={k}"),
                        rows,
                        |r| is(r, method, "online") && r.comp[0] == k,
                        |r| metric(r, m, 0).map(|y| (x(r), y)),
                    ));
                }
            }
            panels.push(Panel {
                linear: false,
                title: format!("{} against the {}", if m == "lqr_cost" { "L3" } else { "L2" }, x_label),
                metric: m,
                x_label,
                y_label,
                series: list,
            });
        }
    }
    if let Some(rows) = trigger {
        let mut list = Vec::new();
        for method in ["uc", "pca", "task", "ae"] {
            let mut ks: Vec<usize> = rows
                .iter()
                .filter(|r| r.method == method && r.threshold.is_some())
                .map(|r| r.comp[0])
                .collect();
            ks.sort_unstable();
            ks.dedup();
            for k in ks {
                list.push(series(
                    format!("{method} k={k} triggered"),
                    rows,
                    |r| is(r, method, "online") && r.comp[0] == k && r.threshold.is_some(),
                    |r| r.lqr.map(|y| (r.dims_per_step, y)),
                ));
            }
            if method != "uc" {
                list.push(series(
                    format!("{method} every step"),
                    rows,
                    |r| is(r, method, "online") && r.threshold.is_none(),
                    |r| r.lqr.map(|y| (r.dims_per_step, y)),
                ));
            }
        }
        panels.push(Panel {
            linear: false,
            title: "L3 against the dims sent per step".into(),
            metric: "lqr_cost",
            x_label: "dims sent per step",
            y_label: "L3 LQR cost",
            series: list,
        });
    }
    panels
}
