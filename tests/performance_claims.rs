//! The performance claims of the documentation held to the logs that
//! measured them: the EKF's cost (docs/nonlinear-ekf.md), and in
//! docs/performance.md the fused step against burn's graph, trainings side
//! by side, training against PyTorch and the whole paper on two cores.

use crate::docs::{duration, numeric_tokens};
use crate::util::*;

/// The least and the largest of `values`.
fn span(values: &[f64]) -> (f64, f64) {
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (lo, hi)
}

/// `values`' span as the docs print a range, `lo-hi` to `digits` places.
fn range(values: &[f64], digits: usize) -> String {
    let (lo, hi) = span(values);
    format!("{lo:.digits$}-{hi:.digits$}")
}

/// The ns per round-step of `case`'s bench lines in `log`, in order.
fn ns_per_round_step(log: &str, case: &str) -> Vec<f64> {
    log.lines()
        .filter(|l| l.contains(case) && l.contains(" ns per round-step"))
        .map(|l| {
            let at = l.find(" ns per round-step").unwrap();
            l[..at].rsplit('(').next().unwrap().trim().parse().unwrap()
        })
        .collect()
}

/// The summed shares of the profile lines of `log` that end with one of `symbols`.
fn profile_share(log: &str, symbols: &[&str]) -> f64 {
    log.lines()
        .filter(|l| symbols.iter().any(|s| l.ends_with(s)))
        .map(|l| l.trim().split('%').next().unwrap().parse::<f64>().unwrap())
        .sum()
}

/// The symbols of the EKF update's lane loops in a profile.
const UPDATE: &[&str] = &[
    "lanes::mul",
    "EkfModel>::update_lanes",
    "lanes::inverse",
    "lanes::cholesky",
];

/// The C library's trigonometry in a profile.
const TRIG: &[&str] = &["__sincos_fma", "__sin_fma", "__cos_fma"];

/// A's over B's value in each A B pair of `values` (A, B, A, B, ...).
fn pair_ratios(values: &[f64]) -> Vec<f64> {
    values.chunks(2).map(|p| p[0] / p[1]).collect()
}

#[test]
fn the_ekf_cost_claims_are_the_bench_log() {
    // docs/nonlinear-ekf.md, "Cost": the per-pair speed-up of the EKF loop
    // across rounds, and the profile's shares.
    let log = Dir::repo().read("results/logs/bench/ekf-lanes-vs-per-round-epyc-zen4.log");
    let ns = ns_per_round_step(&log, "ekf array");
    assert_eq!(ns.len(), 6, "3 pairs, A then B");
    assert_eq!(range(&pair_ratios(&ns), 2), "1.29-1.32");
    let trig = profile_share(&log, TRIG);
    let entries = profile_share(&log, &["ArraySensor::entries"]);
    let update = profile_share(&log, UPDATE);
    assert_eq!(
        (format!("{trig:.1}"), format!("{entries:.1}"), format!("{update:.1}")),
        ("30.6".into(), "8.3".into(), "27.3".into())
    );
    let page = doc("nonlinear-ekf.md");
    assert!(page.contains("1.29 to 1.32 times") && page.contains("30.6%") && page.contains("27.3%"));
}

#[test]
fn the_ekf_entries_in_blocks_claims_are_the_zen5_bench_log() {
    // docs/nonlinear-ekf.md, "Cost": the Zen 5 rows of the table, the
    // per-pair speed-up of the entries eight rounds at once in the loop's
    // AVX-512 copy, the profile's shares and what sincos alone costs
    // against the Kalman filter.
    let log = Dir::repo().read("results/logs/bench/ekf-blocks-vs-lanes-epyc-zen5.log");
    let (pairs, rest) = log.split_at(log.find("## where").unwrap());
    let (profile, alone) = rest.split_at(rest.find("## the C library's sincos alone").unwrap());
    let ekf = ns_per_round_step(pairs, "ekf array");
    let kalman = ns_per_round_step(pairs, "kalman linear");
    assert_eq!((ekf.len(), kalman.len()), (6, 6), "3 pairs, A then B");
    let side = |v: &[f64], b: usize| -> Vec<f64> { v.iter().skip(b).step_by(2).copied().collect() };
    let costs: Vec<f64> = pairs
        .lines()
        .filter_map(|l| l.split("the EKF costs ").nth(1))
        .map(|t| t.split('x').next().unwrap().parse().unwrap())
        .collect();
    let ratio = |b: usize| side(&costs, b);
    let page = doc("nonlinear-ekf.md");
    for (b, how) in [
        (0, "the entries round by round"),
        (1, "the entries eight rounds at once"),
    ] {
        let row = format!(
            "| AMD EPYC (Zen 5) with AVX-512F | across rounds, {how} | {} ns | {} ns | {}× |",
            range(&side(&ekf, b), 0),
            range(&side(&kalman, b), 0),
            range(&ratio(b), 1)
        );
        assert!(page.contains(&row), "{row}");
    }
    let speedup = range(&pair_ratios(&ekf), 2).replace('-', " to ");
    assert!(page.contains(&format!("{speedup} times as fast")), "{speedup}");
    let trig = profile_share(profile, TRIG);
    let rest = profile_share(profile, &["Chunk::run::avx512"]);
    for (share, what) in [(trig, "`sincos` takes"), (rest, "among it,")] {
        assert!(page.contains(&format!("{what} {share:.1}%")), "{what} {share:.1}%");
    }
    let times: Vec<f64> = alone
        .lines()
        .filter_map(|l| l.split(" threads (").nth(1))
        .map(|t| t.split('x').next().unwrap().parse().unwrap())
        .collect();
    let per_call: Vec<f64> = alone
        .lines()
        .filter_map(|l| l.split("per round-step at ").nth(1))
        .map(|t| t.split(" ns").next().unwrap().parse().unwrap())
        .collect();
    assert_eq!((times.len(), per_call.len()), (3, 3));
    let (lo, hi) = span(&times);
    assert!(
        page.contains(&format!(
            "{lo:.1} to {hi:.1} times the Kalman filter's whole round-step"
        )) && page.contains(&format!("at {} ns per call", range(&per_call, 1))),
        "{lo} {hi} {per_call:?}"
    );
}

#[test]
fn the_fused_step_claims_are_the_bench_log() {
    // docs/performance.md, "The fused training step against burn's graph":
    // run by run (sitting 3's counted runs), the fused step's share of the
    // graph's forward and Adam times, and the median per-step ratios.
    let log = Dir::repo().read("results/logs/bench/ae-fused-step-epyc-zen4.log");
    let sitting = &log[log.find("## sitting 3").unwrap()..];
    let counted = &sitting[sitting.find("# run 1").unwrap()..];
    let ms = |line: &str, phase: &str| -> f64 {
        let at = line.find(phase).unwrap() + phase.len();
        line[at..].split_whitespace().next().unwrap().parse().unwrap()
    };
    let profile = |step: &str| -> Vec<(f64, f64)> {
        counted
            .lines()
            .filter(|l| l.starts_with(&format!("ae step profile batch 1024 {step}")))
            .map(|l| (ms(l, "forward+loss "), ms(l, "adam ")))
            .collect()
    };
    let (graph, fused) = (profile("burn graph"), profile("fused"));
    assert_eq!((graph.len(), fused.len()), (3, 3), "three counted runs");
    let share_of_graph = |phase: fn(&(f64, f64)) -> f64| -> String {
        let shares: Vec<f64> = graph
            .iter()
            .zip(&fused)
            .map(|(g, f)| 100.0 * phase(f) / phase(g))
            .collect();
        format!("{}%", range(&shares, 0))
    };
    let forward = share_of_graph(|p| p.0);
    let adam = share_of_graph(|p| p.1);
    let ratios: Vec<String> = counted
        .lines()
        .filter(|l| l.starts_with("ae step fused vs burn graph"))
        .map(|l| l.split_whitespace().nth(6).unwrap().trim_end_matches('x').to_string())
        .collect();
    let mut sorted: Vec<f64> = ratios.iter().map(|r| r.parse().unwrap()).collect();
    sorted.sort_by(f64::total_cmp);
    let steps = format!("{:.2}-{:.2}×", sorted[0], sorted[sorted.len() - 1]);
    performance_says([
        format!("{forward} of the graph's time on the forward pass"),
        format!("{adam} of its time on Adam"),
        format!("runs {steps} as fast"),
    ]);
    // The profile's shares: gemm's micro-kernels, its packing, the fused passes.
    let profile = &log[log.find("## perf:").unwrap()..];
    let share = |symbol: &str| -> f64 {
        profile
            .lines()
            .filter(|l| l.contains(symbol))
            .map(|l| l.trim().split('%').next().unwrap().parse::<f64>().unwrap())
            .sum()
    };
    let shares = [
        share("gemm_f32::microkernel::"),
        share("gemm_common::simd::x86::V4::vectorize"),
        share("fused_step::FusedStep::"),
    ];
    let claim = format!(
        "micro-kernels take {:.2}% of the samples and its packing {:.2}%, the fused step's own passes {:.2}%",
        shares[0], shares[1], shares[2]
    );
    performance_says([claim]);
}

#[test]
fn the_whole_paper_claims_are_the_committed_manifests_and_the_torch_log() {
    // docs/performance.md, "The whole paper on two cores": the distinct
    // models of the paper's manifests (by model file) and their training
    // flops, and the least time that takes at the log's FMA peaks;
    // "Autoencoder training against PyTorch": 1.5x PyTorch on Zen 4.
    let mut models: std::collections::HashMap<String, f64> = Default::default();
    for fig in ["fig3", "fig4", "fig5", "fig6", "fig7", "table1"] {
        let m = manifest(&Dir::repo().join(format!("results/{fig}.json")));
        let hidden = &m.provenance.config.autoencoder.hidden;
        for f in &m.fits {
            let (Some(t), Some(file)) = (&f.training, f.cache.as_ref().and_then(|c| c.file.as_ref())) else {
                continue;
            };
            let name = file.file_name().unwrap().to_string_lossy().into_owned();
            let (obs, k) = (f.key.obs_dims[f.key.sensor], f.key.comp_dim);
            models.insert(name, isac::compress::autoencoder::training_flops(obs, k, hidden, t));
        }
    }
    let tflop = models.values().sum::<f64>() / 1e12;
    let log = Dir::repo().read("results/logs/bench/ae-vs-torch-epyc-zen4-fused.log");
    let last = log.lines().last().unwrap();
    let after = |what: &str| -> Vec<f64> {
        let at = last.find(what).unwrap_or_else(|| panic!("{what} not in {last}")) + what.len();
        last[at..]
            .split_whitespace()
            .next()
            .unwrap()
            .split('-')
            .map(|v| v.parse().unwrap())
            .collect()
    };
    let peak = after("2-thread AVX-512 FMA peak ");
    let minutes = |gflops: f64| tflop * 1e3 / gflops / 60.0;
    let needed = after("samples/s = ")[0];
    let gemm = after("1024^3 gemm ");
    performance_says([
        format!("train {} distinct autoencoders", models.len()),
        format!("is {tflop:.0} TFLOP"),
        format!("{:.1}-{:.1} GFLOP/s (`isac bench --ae`", peak[0], peak[1]),
        format!(
            "arithmetic alone takes {:.0}-{:.0} min",
            minutes(peak[1]),
            minutes(peak[0])
        ),
        format!("that needs {:.0} GFLOP/s sustained", tflop * 1e3 / 3600.0),
        format!("{needed:.1} GFLOP/s at {:.2} MFLOP per sample", after("GFLOP/s at ")[0]),
        format!("1.5 × {:.0} = {:.0} samples/s", after("1.5 x ")[0], after("= ")[0]),
        format!("same runs ({:.1}-{:.1} GFLOP/s)", gemm[0], gemm[1]),
    ]);
    assert_eq!(models.len(), 38);
}

#[test]
fn the_side_by_side_claims_are_the_bench_log() {
    // docs/performance.md, "Trainings side by side": the models' training
    // seconds over the counted runs of each binary, and the median wall ratio.
    let log = Dir::repo().read("results/logs/bench/ae-side-by-side-epyc-zen3.log");
    let seconds = |binary: &str| -> Vec<f64> {
        let runs: Vec<&str> = log
            .lines()
            .filter(|l| l.starts_with(&format!("{binary} total ")))
            .collect();
        assert_eq!(runs.len(), 4, "a warm-up and three counted runs of {binary}");
        runs[1..]
            .iter()
            .flat_map(|l| {
                let at = l.find("trainings ").unwrap() + "trainings ".len();
                l[at..]
                    .split(" s")
                    .next()
                    .unwrap()
                    .split_whitespace()
                    .map(|v| v.parse::<f64>().unwrap())
            })
            .collect()
    };
    let wall = log.lines().find(|l| l.starts_with("A/B wall")).unwrap();
    let median: f64 = wall.split_whitespace().nth(3).unwrap().parse().unwrap();
    performance_says([
        format!(
            "each model trains {} s on one thread's products",
            range(&seconds("A"), 0)
        ),
        format!("it trains {} s on two", range(&seconds("B"), 0)),
        format!("finish in {median:.2}× the time"),
    ]);
}

#[test]
fn the_zen5_torch_claims_are_the_bench_log() {
    // docs/performance.md, "Autoencoder training against PyTorch": the
    // medians of the per-pair ratios, and the counted runs' GFLOP/s at
    // batch 1024 with their share of the AVX-512 FMA peak.
    let log = Dir::repo().read("results/logs/bench/ae-vs-torch-epyc-zen5.log");
    let counted = |prefix: &str| -> Vec<Vec<f64>> {
        let runs: Vec<Vec<f64>> = log
            .lines()
            .filter(|l| l.starts_with(prefix))
            .map(|l| {
                numeric_tokens(&l[prefix.len()..], false)
                    .into_iter()
                    .map(|(_, v)| v)
                    .collect()
            })
            .collect();
        assert_eq!(runs.len(), 6, "a warm-up and five counted runs of {prefix}");
        runs[1..].to_vec()
    };
    // "ae train batch 1024  N samples/s  G GFLOP/s  P% of the gemm peak, Q% of the avx512f fma peak"
    let isac = counted("ae train batch 1024 ");
    let torch = counted("torch train batch 1024 ");
    let last = log.lines().last().unwrap();
    let median = |batch: &str| -> String {
        let part = &last[last.find(&format!("batch {batch}:")).unwrap()..];
        let at = part.find("(median ").unwrap() + "(median ".len();
        part[at..].split(')').next().unwrap().to_string()
    };
    performance_says([
        format!("trains at {}× PyTorch at batch 1024", median("1024")),
        format!("and {}× at batch 256", median("256")),
        format!(
            "runs at {} GFLOP/s, {}% of the 2-thread AVX-512 FMA peak",
            range(&isac.iter().map(|r| r[1]).collect::<Vec<_>>(), 1),
            range(&isac.iter().map(|r| r[3]).collect::<Vec<_>>(), 0)
        ),
        format!(
            "PyTorch's at {} GFLOP/s",
            range(&torch.iter().map(|r| r[1]).collect::<Vec<_>>(), 1)
        ),
    ]);
}

#[test]
fn the_whole_paper_rerun_claims_are_its_log_and_the_zen5_bench_log() {
    // docs/performance.md, "The whole paper on two cores": the run's minutes,
    // the training's sustained rate (its work over half the training
    // seconds: two trainings side by side), that rate and the rate an hour
    // needs as shares of the FMA peaks measured on the same host.
    let Rerun {
        whole,
        sustained,
        rest,
        needed,
    } = rerun("results/logs/runs/paper-epyc-zen5/reproduce.log");
    // The first of the log's six runs is the warm-up.
    let peaks = fma_peaks("results/logs/bench/ae-vs-torch-epyc-zen5.log", 1);
    assert_eq!(peaks.len(), 5, "five counted runs");
    let (lo, hi) = span(&peaks);
    performance_says([
        format!("takes {}", duration(whole)),
        format!("about {sustained:.0} GFLOP/s over the two threads"),
        format!(
            "{:.0}-{:.0}% of the 2-thread AVX-512 FMA peak",
            100.0 * sustained / hi,
            100.0 * sustained / lo
        ),
        format!("({lo:.1}-{hi:.1} GFLOP/s,"),
        format!("(about {rest:.0} s of points"),
        format!(
            "need {needed:.0} GFLOP/s through every training, {:.0}-{:.0}%",
            100.0 * needed / hi,
            100.0 * needed / lo
        ),
    ]);
}

#[test]
fn the_second_whole_paper_rerun_claims_are_its_log_and_the_bench_after_it() {
    // docs/performance.md, "The whole paper on two cores": the rerun with
    // the binary of 2192303, its minutes, the training's sustained rate, and
    // that rate and the rate an hour needs as shares of the FMA peak
    // measured right after it.
    let Rerun {
        whole,
        sustained,
        rest,
        needed,
    } = rerun("results/logs/runs/paper-epyc-zen5-2192303/reproduce.log");
    let peak = fma_peak_of_one_run("results/logs/bench/ae-epyc-zen5-after-paper-rerun.log");
    performance_says([
        format!("takes {} on the same host class", duration(whole)),
        format!("ran at about {sustained:.0} GFLOP/s over the two threads"),
        format!(
            "{:.0}% of the 2-thread AVX-512 FMA peak `isac bench --ae` measured right after it ({peak:.1} GFLOP/s,",
            100.0 * sustained / peak
        ),
        format!(
            "(about {rest:.0} s of points, recordings and figures), an hour would need {needed:.0} GFLOP/s through every training, {:.0}% of that peak",
            100.0 * needed / peak
        ),
    ]);
}

#[test]
fn the_third_whole_paper_rerun_claims_are_its_log_its_rows_and_the_bench_after_it() {
    // docs/performance.md, "The whole paper on two cores": the rerun with
    // the binary of 2476183, the rows its configs shared, its minutes, the
    // training's sustained rate and the rate an hour needs as shares of the
    // FMA peak measured right after it, and two configs' training seconds
    // against the second rerun's.
    let z = zen5_rerun("2476183");
    let (this, peak, ids) = (&z.configs, z.peak, |name: &str| z.ids(name));
    let Rerun {
        whole,
        sustained,
        rest,
        needed,
    } = z.totals;
    let second = config_lines("results/logs/runs/paper-epyc-zen5-2192303/reproduce.log");
    // Table I's shared rows are Fig. 7's: their row ids are among Fig. 7's.
    let table1 = &this["table1"];
    assert_eq!(ids("table1").intersection(&ids("fig7")).count(), table1.shared);
    performance_says([
        format!("Table I takes {} of its {} rows from Fig. 7", table1.shared, table1.points),
        format!(
            "Figs. 4 and 5 take {} and {} rows from the figures before them",
            this["fig4"].shared, this["fig5"].shared
        ),
        format!("the whole paper takes {} on the same host class", duration(whole)),
        format!(
            "about {sustained:.0} GFLOP/s over the two threads, {:.0}% of the 2-thread AVX-512 FMA peak `isac bench --ae` measured right after it ({peak:.1} GFLOP/s,",
            100.0 * sustained / peak
        ),
        format!(
            "about {rest:.0} s: an hour would need {needed:.0} GFLOP/s through every training, {:.0}% of that peak",
            100.0 * needed / peak
        ),
        format!(
            "Fig. 3's six models trained in {:.1} s against {:.1} s",
            this["fig3"].training, second["fig3"].training
        ),
        format!(
            "Fig. 7's six in {:.1} s against {:.1} s",
            this["fig7"].training, second["fig7"].training
        ),
    ]);
    assert_eq!((this["fig3"].models, this["fig7"].models), (6, 6));
}

#[test]
fn the_fourth_whole_paper_rerun_claims_are_its_log_its_rows_and_the_bench_after_it() {
    // docs/performance.md, "The whole paper on two cores": the rerun with
    // the binary of 86621b5, the rows Fig. 7 took from Fig. 6, its minutes,
    // the FMA peak measured right after it, the training's sustained rate
    // and the rate an hour needs as shares of that peak, and Fig. 3's
    // training seconds against the third rerun's.
    let z = zen5_rerun("86621b5");
    let (this, peak, ids) = (&z.configs, z.peak, |name: &str| z.ids(name));
    let Rerun {
        whole,
        sustained,
        rest,
        needed,
    } = z.totals;
    let third = config_lines("results/logs/runs/paper-epyc-zen5-2476183/reproduce.log");
    // Fig. 7's shared rows are Fig. 6's, each of which Fig. 7 also
    // evaluates on its selection rounds.
    let fig7 = &this["fig7"];
    assert_eq!(ids("fig6").intersection(&ids("fig7")).count(), fig7.shared);
    let rows = Dir::repo().csv(&format!("{}/fig7.csv", z.dir));
    for id in ids("fig6") {
        let r = rows.iter().find(|r| r["point_id"] == id).unwrap();
        assert!(!r["selection_lqr_cost"].is_empty(), "fig7 {id}: no selection rounds");
    }
    performance_says([
        format!(
            "Fig. 7 takes the test rounds of the {} splits it has in common with Fig. 6",
            fig7.shared
        ),
        format!("Its run (the table's fourth row) took {}", duration(whole)),
        format!("a 2-thread AVX-512 FMA peak of {peak:.1} GFLOP/s right after it"),
        format!(
            "Fig. 3's six models trained in {:.1} s against {:.1} s",
            this["fig3"].training, third["fig3"].training
        ),
        format!(
            "about {sustained:.0} GFLOP/s over the two threads, {:.0}% of that peak",
            100.0 * sustained / peak
        ),
        format!(
            "about {rest:.0} s: an hour would have needed {needed:.0} GFLOP/s through every training, {:.0}% of that peak",
            100.0 * needed / peak
        ),
    ]);
    assert!(whole > 3600.0, "the claim is that this run missed the hour");
}

/// A Zen 5 paper rerun: its folder, its config lines, the 2-thread
/// AVX-512 FMA peak of the one-run `isac bench --ae` log taken right after
/// it, and its log's totals.
struct Zen5Rerun {
    dir: String,
    configs: std::collections::HashMap<String, ConfigLine>,
    peak: f64,
    totals: Rerun,
}

impl Zen5Rerun {
    /// The row ids of the rerun's results file of config `name`.
    fn ids(&self, name: &str) -> std::collections::BTreeSet<String> {
        row_ids(&format!("{}/{name}.csv", self.dir))
    }
}

/// The Zen 5 paper rerun with the binary of `commit`.
fn zen5_rerun(commit: &str) -> Zen5Rerun {
    let dir = format!("results/logs/runs/paper-epyc-zen5-{commit}");
    let log = format!("{dir}/reproduce.log");
    let peak = fma_peak_of_one_run(&format!(
        "results/logs/bench/ae-epyc-zen5-after-paper-rerun-{commit}.log"
    ));
    Zen5Rerun {
        configs: config_lines(&log),
        totals: rerun(&log),
        dir,
        peak,
    }
}

/// The row ids (`point_id`) of the results file at `path`.
fn row_ids(path: &str) -> std::collections::BTreeSet<String> {
    Dir::repo()
        .csv(path)
        .into_iter()
        .map(|r| r["point_id"].clone())
        .collect()
}

/// A config's line of `isac reproduce`'s log: its points, the models it
/// trained and their training seconds, and the rows it took from an
/// earlier config (0 where the line does not say).
struct ConfigLine {
    points: usize,
    models: usize,
    training: f64,
    shared: usize,
}

/// The config lines of the log at `path`, by config name.
fn config_lines(path: &str) -> std::collections::HashMap<String, ConfigLine> {
    let log = Dir::repo().read(path);
    let word_before = |line: &str, what: &str| -> Option<f64> {
        let (head, _) = line.split_once(what)?;
        head.split_whitespace().last()?.parse().ok()
    };
    log.lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with("reproduced "))
        .map(|l| {
            let (name, rest) = l.split_once(": ").unwrap_or_else(|| panic!("{path}: {l}"));
            let models_at = rest.find(" models trained in ").unwrap();
            let training = rest[models_at + " models trained in ".len()..]
                .split_whitespace()
                .next()
                .unwrap()
                .parse()
                .unwrap();
            let line = ConfigLine {
                points: word_before(rest, " points in ").unwrap() as usize,
                models: word_before(rest, " models trained in ").unwrap() as usize,
                training,
                shared: word_before(rest, " shared with an earlier config").unwrap_or(0.0) as usize,
            };
            (name.to_string(), line)
        })
        .collect()
}

/// What the docs say of a whole-paper rerun, from the closing line of
/// `isac reproduce`'s log: the whole run's seconds, the training's
/// sustained GFLOP/s (its work over half the training seconds: two
/// trainings side by side), the seconds of everything else, and the
/// GFLOP/s every training would need for the whole run to take an hour.
struct Rerun {
    whole: f64,
    sustained: f64,
    rest: f64,
    needed: f64,
}

fn rerun(path: &str) -> Rerun {
    let log = Dir::repo().read(path);
    let last = log.lines().last().unwrap();
    let after = |what: &str| -> f64 {
        let at = last.find(what).unwrap_or_else(|| panic!("{what} not in {last}")) + what.len();
        last[at..]
            .split_whitespace()
            .next()
            .unwrap()
            .trim_start_matches('(')
            .parse()
            .unwrap()
    };
    let (whole, training, tflop) = (after(" configs in "), after(" models trained in "), after(" s ("));
    let rest = whole - training / 2.0;
    Rerun {
        whole,
        sustained: tflop * 1e3 / (training / 2.0),
        rest,
        needed: tflop * 1e3 / (3600.0 - rest),
    }
}

/// Asserts that docs/performance.md (its lines joined) says every claim.
fn performance_says(claims: impl IntoIterator<Item = String>) {
    let page = doc("performance.md").replace('\n', " ");
    for claim in claims {
        assert!(page.contains(&claim), "performance.md does not say \"{claim}\"");
    }
}

/// The 2-thread AVX-512 FMA peak of the log at `path`, which holds one run
/// of `isac bench --ae`.
fn fma_peak_of_one_run(path: &str) -> f64 {
    let peaks = fma_peaks(path, 0);
    assert_eq!(peaks.len(), 1, "{path}: one run");
    peaks[0]
}

/// The 2-thread AVX-512 FMA peaks `isac bench --ae` printed into the log at
/// `path`, the first `skip` (warm-up runs) left out.
fn fma_peaks(path: &str, skip: usize) -> Vec<f64> {
    Dir::repo()
        .read(path)
        .lines()
        .filter(|l| l.starts_with("fma f32 peak avx512f  2 threads"))
        .skip(skip)
        .map(|l| l.split_whitespace().nth(6).unwrap().parse().unwrap())
        .collect()
}
