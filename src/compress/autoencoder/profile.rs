//! Measurements for `isac bench --ae`: the training step's profile, the
//! forward pass's FLOPs, the GEMM peak.

#[allow(unused_imports)]
use super::*;

/// Where a training step's time goes, by burn's autodiff graph and by the
/// fused step that training on the plain MSE takes (the same bits): mean
/// seconds per step of the forward pass with the loss, the backward pass and
/// the Adam update, each at `batch` random standardised rows of width
/// `obs_dim`. The two run in turn, one step each, `steps` times after one
/// warm-up step each, so that a drift of the machine's speed meets both.
/// The backends are eager, so the phases time separately.
#[derive(Debug, Clone)]
pub struct StepProfiles {
    /// Forward with loss, backward, Adam: seconds per step on burn's graph.
    pub graph: [f64; 3],
    /// The same for the fused step.
    pub fused: [f64; 3],
    /// Per step, the graph's step time over the fused step's next to it.
    pub ratios: Vec<f64>,
}

/// Measures [`StepProfiles`] (`steps` pairs after one warm-up pair).
pub fn step_profiles(obs_dim: usize, k: usize, hidden: &[usize], batch: usize, steps: usize) -> StepProfiles {
    let device = cpu_device();
    let ad = device.clone().autodiff();
    let mut rng = streams::stream(1, Purpose::ModelInit, &[]);
    let net_widths = widths(obs_dim, k, hidden);
    let params = init_params(&net_widths, &mut rng);
    let mut fused = FusedStep::new(&net_widths, params.clone());
    let mut model = Net::from_params(&net_widths, params, &ad);
    let mut optim = AdamConfig::new().with_epsilon(1e-8).init();
    let u = Uniform::new(-1.0f32, 1.0).expect("valid bounds");
    let rows: Vec<f32> = (0..batch * obs_dim).map(|_| u.sample(&mut rng)).collect();
    let mut graph = [0.0f64; 3];
    let mut fused_total = [0.0f64; 3];
    let mut ratios = Vec::with_capacity(steps);
    for i in 0..=steps {
        let t = Instant::now();
        let x = Tensor::<2>::from_data(TensorData::new(rows.clone(), [batch, obs_dim]), &ad);
        let loss = MseLoss::new().forward(model.forward(x.clone()), x, Reduction::Mean);
        let _ = loss.clone().into_scalar::<f32>();
        let forward = t.elapsed().as_secs_f64();
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        let backward = t.elapsed().as_secs_f64() - forward;
        model = optim.step(1e-3, model, grads);
        // Reading one weight waits for the update to finish.
        let _ = model.layers[0].weight.val().slice([0..1, 0..1]).into_data();
        let g = [forward, backward, t.elapsed().as_secs_f64() - forward - backward];
        let t = Instant::now();
        let _ = fused.forward(&rows, batch, &device);
        let forward = t.elapsed().as_secs_f64();
        fused.backward(&rows);
        let backward = t.elapsed().as_secs_f64() - forward;
        fused.adam(1e-3);
        let f = [forward, backward, t.elapsed().as_secs_f64() - forward - backward];
        if i > 0 {
            for (acc, v) in graph.iter_mut().zip(g) {
                *acc += v / steps as f64;
            }
            for (acc, v) in fused_total.iter_mut().zip(f) {
                *acc += v / steps as f64;
            }
            ratios.push(g.iter().sum::<f64>() / f.iter().sum::<f64>());
        }
    }
    StepProfiles {
        graph,
        fused: fused_total,
        ratios,
    }
}

/// Floating-point operations of one forward pass per sample: 2 * sum of d_in * d_out.
pub fn forward_flops(obs_dim: usize, k: usize, hidden: &[usize]) -> f64 {
    widths(obs_dim, k, hidden)
        .windows(2)
        .map(|w| 2.0 * (w[0] * w[1]) as f64)
        .sum()
}

/// Floating-point operations of the training `report` describes, for a
/// network of `obs_dim`, `k` and `hidden`: three forward passes' worth
/// (forward, backward, weight gradients) per training sample of every epoch
/// run, restarts included.
pub fn training_flops(obs_dim: usize, k: usize, hidden: &[usize], report: &TrainReport) -> f64 {
    let samples = (report.samples_per_second * report.seconds).round();
    3.0 * forward_flops(obs_dim, k, hidden) * samples
}

/// Achieved GFLOP/s of a square f32 matrix product of side `n` on the CPU
/// backend, best of `reps` (the peak the training throughput is compared to).
pub fn gemm_gflops(n: usize, reps: usize) -> f64 {
    let device = cpu_device();
    let a: Vec<f32> = (0..n * n).map(|i| ((i % 97) as f32) * 0.01).collect();
    let x = Tensor::<2>::from_data(TensorData::new(a.clone(), [n, n]), &device);
    let y = Tensor::<2>::from_data(TensorData::new(a, [n, n]), &device);
    let mut best = f64::INFINITY;
    for i in 0..=reps {
        let t = Instant::now();
        let z = x.clone().matmul(y.clone());
        let _ = z.into_data();
        if i > 0 {
            best = best.min(t.elapsed().as_secs_f64());
        }
    }
    2.0 * (n as f64).powi(3) / best / 1e9
}

/// Whether the backend's f32 matrix products run gemm's AVX-512 micro-kernel:
/// on a CPU with AVX-512F unless `ISAC_SIMD` caps it (`avx2`, `portable`).
/// The products are bit-identical either way (vendor/gemm-common/README.md).
pub fn gemm_runs_avx512() -> bool {
    crate::base::isa::Backend::avx512().is_some() && gemm_common::wide_kernels_allowed()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_trainings_flops_are_three_forward_passes_per_sample_seen() {
        // 20-8-4-8-20: 2 (160 + 32 + 32 + 160) = 768 flops per forward pass.
        assert_eq!(forward_flops(20, 4, &[8]), 768.0);
        let report = TrainReport {
            epochs_run: 2,
            best_epoch: 2,
            best_validation_mse: 1.0,
            pca_validation_mse: 1.0,
            seconds: 4.0,
            samples_per_second: 250.0,
            task_loss_uncompressed: None,
            history: Vec::new(),
        };
        // 1000 samples seen (two epochs of 500).
        assert_eq!(training_flops(20, 4, &[8], &report), 3.0 * 768.0 * 1000.0);
    }
}
