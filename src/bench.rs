//! `isac bench`: throughput numbers, printed one line per case.
//!
//! Closed-loop throughput is in round-steps per second (rounds x steps of
//! one point divided by its wall time), best of several repeats after a
//! warm-up. Compare numbers as ratios within one run: this machine is noisy.

use std::time::Instant;

mod fma_peak;

use crate::base::error::Result;
use crate::base::point::Mode;
use crate::compress::{Compressor, Identity, Pca};
use crate::config;
use crate::simulation::closed_loop::DataSet;
use crate::simulation::metrics::Quantiles;
use crate::system::System;

/// Options of `isac bench`.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Test rounds per point.
    pub rounds: usize,
    /// Steps per round.
    pub steps: usize,
    /// Observation dimension.
    pub obs_dim: usize,
    /// Repeats (the best is reported).
    pub repeat: usize,
    /// Also measure autoencoder training and inference (tens of seconds).
    pub autoencoder: bool,
}

/// Runs the benchmarks and prints one line per case.
pub fn run(opts: &BenchOptions) -> Result<()> {
    let text = format!(
        "name = \"bench\"\n[[sensors]]\nobs_dim = {o}\n[simulation]\ntrain_rounds = {r}\ntest_rounds = {r}\nsteps = {s}\n[sweep]\nmethods = [\"uc\"]\n",
        o = opts.obs_dim,
        r = opts.rounds,
        s = opts.steps
    );
    let exp = config::parse(&text, "bench", "bench", &[])?;
    let system = System::build(&exp)?;
    let id = Identity::new(opts.obs_dim);
    let rec = system.record_training(&exp, &[opts.obs_dim])?;
    let pca = Pca::fit(&rec[0], 4.min(opts.obs_dim))?;
    let threads = rayon::current_num_threads();
    println!(
        "# isac bench: obs_dim={} rounds={} steps={} threads={} (best of {})",
        opts.obs_dim, opts.rounds, opts.steps, threads, opts.repeat
    );
    println!("# {}", dispatch());
    let time = |exp: &config::Experiment, system: &System, obs: usize, comp: &dyn Compressor, mode: Mode| {
        let mut best = f64::INFINITY;
        for i in 0..=opts.repeat {
            let t = Instant::now();
            let out = system.simulate(exp, system.links(&[obs], &[comp]), DataSet::Test, mode, false)?;
            std::hint::black_box(&out.rounds);
            if i > 0 {
                best = best.min(t.elapsed().as_secs_f64());
            }
        }
        Ok::<f64, crate::Error>(best)
    };
    let cases: [(&str, &dyn Compressor, Mode); 3] = [
        ("uc", &id, Mode::Online),
        ("pca k=4", &pca, Mode::Online),
        ("pca k=4", &pca, Mode::Offline),
    ];
    for generator in ["xoshiro", "philox"] {
        let exp = config::parse(&text, "bench", "bench", &[format!("simulation.generator={generator}")])?;
        for (name, comp, mode) in cases {
            let best = time(&exp, &system, opts.obs_dim, comp, mode)?;
            let rs = (opts.rounds * opts.steps) as f64 / best;
            println!(
                "closed_loop {name:<8} {:<7} {generator:<7} {:>9.4} s  {:>7.2} M round-steps/s",
                mode.name(),
                best,
                rs / 1e6
            );
        }
        // A point's cost against the rows its sensor draws: UC at obs 10
        // from a sensor of 50 rows, then of 10 rows.
        let small = Identity::new(10.min(opts.obs_dim));
        let o = small.obs_dim();
        let mut seconds = Vec::new();
        for rows in [50.max(o), o] {
            let t = text.replacen(&format!("obs_dim = {}", opts.obs_dim), &format!("obs_dim = {rows}"), 1);
            let exp = config::parse(&t, "bench", "bench", &[format!("simulation.generator={generator}")])?;
            seconds.push(time(&exp, &System::build(&exp)?, o, &small, Mode::Online)?);
        }
        println!(
            "closed_loop uc obs={o} {generator:<7} from 50 rows {:.4} s, from {o} rows {:.4} s: {:.2}x",
            seconds[0],
            seconds[1],
            seconds[0] / seconds[1]
        );
    }
    normals(opts);
    ekf_cases(opts, &time)?;
    // The exact predictor against simulating the same point, in this run.
    let mut simulate = f64::INFINITY;
    let mut predict = f64::INFINITY;
    for i in 0..=opts.repeat {
        let t = Instant::now();
        let out = system.simulate(
            &exp,
            system.links(&[opts.obs_dim], &[&pca]),
            DataSet::Test,
            Mode::Online,
            false,
        )?;
        std::hint::black_box(&out.rounds);
        let s = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let p = system.predict(&exp, &system.links(&[opts.obs_dim], &[&pca]))?;
        std::hint::black_box(&p);
        if i > 0 {
            simulate = simulate.min(s);
            predict = predict.min(t.elapsed().as_secs_f64());
        }
    }
    println!(
        "predict     pca k=4  online  {predict:>9.4} s  ({:.0}x faster than simulating {} rounds)",
        simulate / predict,
        opts.rounds
    );
    if opts.autoencoder {
        autoencoder_cases(&rec[0], opts.obs_dim)?;
    }
    Ok(())
}

/// Times one point (experiment, system, obs dim, compressor, mode): best of the repeats.
type Timer<'a> = dyn Fn(&config::Experiment, &System, usize, &dyn Compressor, Mode) -> Result<f64> + 'a;

/// The EKF's cost: UC on an array node of 4 x 4 (obs 32, the
/// per-round EKF) against UC on a linear sensor of 32 rows (the Kalman
/// filter's shared gains), Fig. 3's weights, in this run.
fn ekf_cases(opts: &BenchOptions, time: &Timer<'_>) -> Result<()> {
    let common = format!(
        "name = \"bench\"\n[plant]\nq_goal = 1.0\nr_goal = 0.01\n[simulation]\ntrain_rounds = {r}\ntest_rounds = {r}\nsteps = {s}\n[sweep]\nmethods = [\"uc\"]\n",
        r = opts.rounds,
        s = opts.steps
    );
    let mut seconds = Vec::new();
    for (name, sensor) in [
        ("kalman linear", "[[sensors]]\nobs_dim = 32\n"),
        ("ekf array", "[filter]\nkind = \"ekf\"\n[[sensors]]\nkind = \"array\"\n"),
    ] {
        let exp = config::parse(&format!("{common}{sensor}"), "bench", "bench", &[])?;
        let system = System::build(&exp)?;
        let best = time(&exp, &system, 32, &Identity::new(32), Mode::Online)?;
        let rs = (opts.rounds * opts.steps) as f64 / best;
        println!(
            "closed_loop uc obs=32 {name:<13} {best:>9.4} s  {:>7.3} M round-steps/s  ({:.0} ns per round-step)",
            rs / 1e6,
            1e9 / rs
        );
        seconds.push(best);
    }
    println!(
        "closed_loop uc obs=32 the EKF costs {:.1}x the Kalman filter's shared gains",
        seconds[1] / seconds[0]
    );
    // What the C library's trigonometry alone costs the EKF loop: one sincos
    // per entry (16 at obs 32) for the sensor and again for the filter.
    let (calls, threads) = (32, rayon::current_num_threads());
    let ns = sincos_ns(opts.repeat);
    let kalman = seconds[0] * 1e9 / (opts.rounds * opts.steps) as f64;
    let floor = calls as f64 * ns / threads as f64;
    println!(
        "closed_loop uc obs=32 sincos alone: {calls} calls per round-step at {ns:.1} ns, {floor:.0} ns per round-step on {threads} threads ({:.1}x the Kalman filter's)",
        floor / kalman
    );
    Ok(())
}

/// Nanoseconds per call of the C library's sincos on phases of the array
/// node's range (|x| < 28), one thread, best of `repeat` timed passes.
fn sincos_ns(repeat: usize) -> f64 {
    use crate::model::array::sincos;
    let phases: Vec<f64> = (0..4096)
        .map(|i| -28.0 + 56.0 * ((i as f64 * 0.618_034) % 1.0))
        .collect();
    let passes = 64;
    let mut best = f64::INFINITY;
    for _ in 0..repeat.max(1) + 1 {
        let t = Instant::now();
        let mut acc = 0.0;
        for _ in 0..passes {
            for &x in &phases {
                let (s, c) = sincos(std::hint::black_box(x));
                acc += s + c;
            }
        }
        std::hint::black_box(acc);
        best = best.min(t.elapsed().as_secs_f64());
    }
    best * 1e9 / (passes * phases.len()) as f64
}

/// Training throughput of the paper's network (k = 4) at batch 256 and
/// 1024, inference of a 1000-row batch, and the GEMM peak, in one run.
fn autoencoder_cases(train: &crate::compress::Batch, obs_dim: usize) -> Result<()> {
    use crate::compress::autoencoder::{self, AeSettings, Autoencoder};
    let k = 4.min(obs_dim);
    let settings = AeSettings::default();
    let fwd = autoencoder::forward_flops(obs_dim, k, &settings.hidden);
    let peak = autoencoder::gemm_gflops(1024, 5);
    println!(
        "gemm f32 1024^3 (burn {:<7})   {peak:>7.1} GFLOP/s  (peak; allocator {})",
        autoencoder::BACKEND,
        if cfg!(feature = "mimalloc") {
            "mimalloc"
        } else {
            "system"
        }
    );
    let threads = rayon::current_num_threads();
    let mut fma = None;
    for width in [fma_peak::Width::Avx2, fma_peak::Width::Avx512] {
        let Some(g) = fma_peak::gflops(width, threads, 3) else {
            println!("fma f32 peak {:<8} not on this CPU", width.name());
            continue;
        };
        let wide = autoencoder::gemm_runs_avx512();
        let used = (width == fma_peak::Width::Avx512) == wide;
        if used {
            fma = Some((g, width.name()));
        }
        println!(
            "fma f32 peak {:<8} {threads} threads {g:>7.1} GFLOP/s  ({:.1} on 1 thread; {})",
            width.name(),
            fma_peak::gflops(width, 1, 3).unwrap_or(0.0),
            if used {
                "the width gemm's kernels run at"
            } else if wide {
                "not used by training: gemm runs AVX-512"
            } else {
                "not used by training: ISAC_SIMD caps gemm at AVX2"
            }
        );
    }
    let mut last = None;
    for batch in [256, 1024] {
        let s = AeSettings {
            batch_size: batch,
            epochs: 1,
            validation_fraction: 0.01,
            restarts_below_pca: 0,
            ..settings.clone()
        };
        let (ae, report) = Autoencoder::train(train, k, &s, 1, &|_| {})?;
        let gflops = report.samples_per_second * 3.0 * fwd / 1e9;
        println!(
            "ae train batch {batch:<5}            {:>7.0} samples/s  {gflops:>6.1} GFLOP/s  {:.0}% of the gemm peak, {}",
            report.samples_per_second,
            100.0 * gflops / peak,
            fma.map_or("no fma peak".into(), |(f, name)| format!("{:.0}% of the {name} fma peak", 100.0 * gflops / f))
        );
        last = Some(ae);
    }
    let profiles = autoencoder::step_profiles(obs_dim, k, &settings.hidden, 1024, 20);
    for (name, [fwd_s, bwd_s, upd_s]) in [("burn graph", profiles.graph), ("fused     ", profiles.fused)] {
        let step = fwd_s + bwd_s + upd_s;
        println!(
            "ae step profile batch 1024 {name} forward+loss {:.1} ms ({:.0} GFLOP/s), backward {:.1} ms ({:.0} GFLOP/s), adam {:.1} ms; {:.0} samples/s",
            fwd_s * 1e3,
            1024.0 * fwd / fwd_s / 1e9,
            bwd_s * 1e3,
            1024.0 * 2.0 * fwd / bwd_s / 1e9,
            upd_s * 1e3,
            1024.0 / step
        );
    }
    println!(
        "ae step fused vs burn graph      {:.2}x (median over 20 steps taken in turn, one of each; {})",
        Quantiles::of(profiles.ratios.iter().copied()).map_or(f64::NAN, |q| q.median),
        if autoencoder::BACKEND == "flex" {
            "the same bits"
        } else {
            "the fused step mirrors flex, not this backend"
        }
    );
    let n_val = ((train.nrows() as f64 * 0.01).round() as usize).clamp(1, train.nrows() - 1);
    println!(
        "ae vs PyTorch (same sitting):    python3 src/bench/ae_torch.py --obs {obs_dim} --k {k} --samples {} --threads {}",
        train.nrows() - n_val,
        rayon::current_num_threads()
    );
    let ae = last.expect("trained");
    let probe = train.rows(0, 1000.min(train.nrows())).into_owned();
    let mut out = probe.clone();
    let mut best = f64::INFINITY;
    for i in 0..=10 {
        let t = Instant::now();
        ae.reconstruct(&probe, &mut out);
        if i > 0 {
            best = best.min(t.elapsed().as_secs_f64());
        }
    }
    let sps = probe.nrows() as f64 / best;
    println!(
        "ae inference batch {:<5}        {sps:>7.0} samples/s  {:>6.1} GFLOP/s",
        probe.nrows(),
        sps * fwd / 1e9
    );
    Ok(())
}

/// The CPU features found and the code paths they select.
fn dispatch() -> String {
    use crate::base::isa::{self, Isa};
    let features = isa::cpu_features().join(" ");
    let cap = isa::simd_cap();
    format!(
        "cpu features: {features}; loop kernels and counter-based noise: {}{}",
        isa::backend().name(),
        match cap {
            Isa::Avx512 => "",
            Isa::Avx2 => " (ISAC_SIMD=avx2)",
            Isa::Portable => " (ISAC_SIMD=portable or ISAC_PORTABLE=1)",
        }
    )
}

/// Normal draws per second on one thread, in the loop's pattern (a chunk of
/// 128 rounds, `obs_dim + N_x` components per step, component-major): the
/// per-round xoshiro256++ streams with rand_distr's ziggurat (`generator =
/// "xoshiro"`), against the counter-based Philox4x32-10 ziggurat of
/// [`crate::random::noise`] (the default) on the backend this CPU dispatches to.
fn normals(opts: &BenchOptions) {
    use crate::base::isa;
    use crate::random::{noise, streams};
    const N: usize = 128;
    let comps = opts.obs_dim + crate::model::NX;
    let steps = 200;
    let mut out = vec![0.0; comps * N];
    let time = |f: &mut dyn FnMut()| {
        let mut best = f64::INFINITY;
        for i in 0..=opts.repeat {
            let t = Instant::now();
            f();
            if i > 0 {
                best = best.min(t.elapsed().as_secs_f64());
            }
        }
        (comps * N * steps) as f64 / best
    };
    let mut rngs: Vec<streams::Stream> = (0..N)
        .map(|r| streams::stream(1, streams::Purpose::TestSensor, &[0, r as u64]))
        .collect();
    let mut scratch = vec![0.0; comps];
    let streams_rate = time(&mut || {
        for _ in 0..steps {
            for (j, rng) in rngs.iter_mut().enumerate() {
                streams::fill_normal(rng, 1.0, &mut scratch);
                for (c, v) in scratch.iter().enumerate() {
                    out[c * N + j] = *v;
                }
            }
        }
        std::hint::black_box(&out);
    });
    let backend = isa::backend();
    let key = noise::Key::from_u64(streams::derive_seed(1, streams::Purpose::TestSensor, &[0]));
    let philox_rate = time(&mut || {
        for t in 0..steps {
            noise::fill(backend, key, t as u32, 0..comps as u32, 0, 1.0, &mut out);
        }
        std::hint::black_box(&out);
    });
    println!(
        "normals  xoshiro256++ ziggurat per round   {:>7.1} M/s (1 thread, {comps} components x {N} rounds)",
        streams_rate / 1e6
    );
    // Philox4x32-7 (Random123's other tested round count): not a generator
    // isac offers (it would change every row), measured to show what fewer
    // rounds would give.
    let philox7_rate = time(&mut || {
        for t in 0..steps {
            noise::fill_r::<7>(backend, key, t as u32, 0..comps as u32, 0, 1.0, &mut out);
        }
        std::hint::black_box(&out);
    });
    println!(
        "normals  philox4x32-10 ziggurat, {:<8} {:>7.1} M/s ({:.2}x; [simulation] generator = philox)",
        backend.name(),
        philox_rate / 1e6,
        philox_rate / streams_rate
    );
    println!(
        "normals  philox4x32-7 ziggurat, {:<8}  {:>7.1} M/s ({:.2}x the 10-round rate; not offered: other streams)",
        backend.name(),
        philox7_rate / 1e6,
        philox7_rate / philox_rate
    );
}
