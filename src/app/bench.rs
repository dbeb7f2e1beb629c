//! `isac bench`: closed-loop throughput, and with `--ae` the autoencoder's
//! training and the CPU's FMA peak ([`crate::bench`]).

use clap::Args;

use crate::base::error::Result;

/// Arguments of `isac bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Rounds per point.
    #[arg(long, default_value_t = 1000)]
    pub rounds: usize,
    /// Steps per round.
    #[arg(long, default_value_t = 200)]
    pub steps: usize,
    /// Observation dimension.
    #[arg(long, default_value_t = 20)]
    pub obs_dim: usize,
    /// Timed repeats after one warm-up; the best is reported.
    #[arg(long, default_value_t = 5)]
    pub repeat: usize,
    /// Also measure autoencoder training (batch 256 and 1024), inference, the GEMM peak and the
    /// CPU's FP32 FMA peak.
    #[arg(long)]
    pub ae: bool,
}

/// `isac bench`: measures and prints.
pub fn command(args: &BenchArgs) -> Result<()> {
    crate::bench::run(&crate::bench::BenchOptions {
        rounds: args.rounds,
        steps: args.steps,
        obs_dim: args.obs_dim,
        repeat: args.repeat.max(1),
        autoencoder: args.ae,
    })
}
