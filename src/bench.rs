//! `isac bench`: throughput numbers, printed one line per case.
//!
//! Closed-loop throughput is in round-steps per second (rounds x steps of
//! one point divided by its wall time), best of several repeats after a
//! warm-up. Compare numbers as ratios within one run: this machine is noisy.

use std::time::Instant;

use crate::closed_loop::{DataSet, Mode};
use crate::compress::{Compressor, Identity, Pca};
use crate::config;
use crate::error::Result;
use crate::runner::System;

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
    let rec = system
        .simulate(
            &exp,
            system.links(&[opts.obs_dim], &[&id]),
            DataSet::Train,
            Mode::Online,
            true,
        )?
        .recordings
        .expect("recorded");
    let pca = Pca::fit(&rec[0], 4.min(opts.obs_dim))?;
    let threads = rayon::current_num_threads();
    println!(
        "# isac bench: obs_dim={} rounds={} steps={} threads={} (best of {})",
        opts.obs_dim, opts.rounds, opts.steps, threads, opts.repeat
    );
    let cases: [(&str, &dyn Compressor, Mode); 3] = [
        ("uc", &id, Mode::Online),
        ("pca k=4", &pca, Mode::Online),
        ("pca k=4", &pca, Mode::Offline),
    ];
    for (name, comp, mode) in cases {
        let mut best = f64::INFINITY;
        for i in 0..=opts.repeat {
            let t = Instant::now();
            let out = system.simulate(&exp, system.links(&[opts.obs_dim], &[comp]), DataSet::Test, mode, false)?;
            std::hint::black_box(&out.rounds);
            if i > 0 {
                best = best.min(t.elapsed().as_secs_f64());
            }
        }
        let rs = (opts.rounds * opts.steps) as f64 / best;
        println!(
            "closed_loop {name:<8} {:<7} {:>9.4} s  {:>7.2} M round-steps/s",
            mode.name(),
            best,
            rs / 1e6
        );
    }
    Ok(())
}
