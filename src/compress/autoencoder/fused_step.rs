//! The plain reconstruction-MSE training step written out by hand, with
//! burn's bits: the same gemm calls burn-flex makes (same shapes, strides
//! and parallelism), and every element-wise operation of burn's autodiff
//! graph and Adam in burn's order and precision, but fused into fewer
//! passes over buffers that live across steps: bias and ReLU in one pass
//! after each forward product; the squared errors, the loss's gradient and
//! the output layer's bias gradient in one pass (the loss itself through
//! burn's own mean, so that its value is burn's to the bit); the ReLU mask
//! and the bias gradient of each layer below (a sum over the batch, row
//! after row from zero, as burn-flex's scatter-add) in one pass; Adam's
//! moments and update in one pass per parameter. Unit tests hold the
//! parameters and losses of several steps to the bit against burn's step.

use std::ops::Range;

#[allow(unused_imports)]
use super::*;

/// Whether training may take the fused step, and inference the fused
/// forward pass ([`Layers`]): they mirror burn-flex, so not with the
/// `ndarray` backend.
pub(super) const FUSED: bool = !cfg!(feature = "ndarray");

/// Whether a training with `settings`, a task loss (`task`) and the link in
/// training (`link`) takes the fused step: the plain reconstruction MSE
/// without weight decay does; the rest trains by burn's graph.
pub fn trains_fused(settings: &AeSettings, task: bool, link: bool) -> bool {
    FUSED && !task && !link && settings.weight_decay == 0.0
}

/// Products at least this large (m n k) run on every thread, as burn-flex's
/// matmul decides.
const PARALLEL_THRESHOLD: usize = 192 * 192 * 192;

/// Adam's constants, burn's defaults but the epsilon (`AdamConfig` in training).
const BETA_1: f32 = 0.9;
const BETA_2: f32 = 0.999;
const EPSILON: f32 = 1e-8;

/// A network in training by the fused step: parameters, Adam's moments and
/// the activation and gradient buffers of the widest batch.
pub(super) struct FusedStep {
    widths: Vec<usize>,
    /// The parameters in training and the forward pass over them.
    net: Layers,
    moments: Vec<[Vec<f32>; 4]>,
    grads_w: Vec<Vec<f32>>,
    grads_b: Vec<Vec<f32>>,
    /// Outputs of each layer, after its ReLU where it has one.
    acts: Vec<Vec<f32>>,
    /// The gradient at a layer's output and the one below it.
    delta: [Vec<f32>; 2],
    squares: Vec<f32>,
    /// The rows of the batch the last forward pass ran on.
    rows: usize,
    time: i32,
}

/// A matrix operand of [`product`]: a row-major buffer of `cols` columns,
/// read as it is or transposed (burn-flex's `swap_dims`: the same buffer
/// with its strides swapped).
#[derive(Clone, Copy)]
struct Operand<'a> {
    data: &'a [f32],
    cols: usize,
    transposed: bool,
}

impl<'a> Operand<'a> {
    /// The row-major matrix `data` of `cols` columns.
    fn plain(data: &'a [f32], cols: usize) -> Self {
        Operand {
            data,
            cols,
            transposed: false,
        }
    }

    /// The transpose of the row-major matrix `data` of `cols` columns.
    fn transposed(data: &'a [f32], cols: usize) -> Self {
        Operand {
            data,
            cols,
            transposed: true,
        }
    }

    /// The (row, column) strides of the matrix as read.
    fn strides(&self) -> (isize, isize) {
        let c = self.cols as isize;
        if self.transposed {
            (1, c)
        } else {
            (c, 1)
        }
    }

    /// Whether the buffer holds every element of an `r x c` matrix as read.
    fn holds(&self, r: usize, c: usize) -> bool {
        let (rs, cs) = self.strides();
        r == 0 || c == 0 || self.data.len() > (r - 1) * rs as usize + (c - 1) * cs as usize
    }
}

/// `dst = lhs rhs` for `lhs` `[m, k]` and `rhs` `[k, n]` (`dst` row-major),
/// as burn-flex's 2-D matmul calls gemm.
fn product(m: usize, n: usize, k: usize, dst: &mut [f32], lhs: Operand<'_>, rhs: Operand<'_>) {
    assert!(dst.len() >= m * n && lhs.holds(m, k) && rhs.holds(k, n));
    let (lhs_rc, rhs_rc) = (lhs.strides(), rhs.strides());
    // Trainings side by side share the threads: a product takes as many as
    // the trainings running now leave it (the bits are the same on any number).
    let parallelism = match crate::base::side_by_side::share() {
        _ if m.saturating_mul(n).saturating_mul(k) < PARALLEL_THRESHOLD => gemm::Parallelism::None,
        Some(1) => gemm::Parallelism::None,
        Some(threads) => gemm::Parallelism::Rayon(threads),
        None => gemm::Parallelism::Rayon(0),
    };
    // SAFETY: dst holds the m n elements (n, 1) reaches, and lhs and rhs
    // every element their strides reach (asserted above); strides are positive.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            n as isize,
            false,
            lhs.data.as_ptr(),
            lhs_rc.1,
            lhs_rc.0,
            rhs.data.as_ptr(),
            rhs_rc.1,
            rhs_rc.0,
            0.0f32,
            1.0f32,
            false,
            false,
            false,
            parallelism,
        );
    }
}

/// burn-flex's ReLU: NaN passes, anything not above zero becomes zero.
fn relu(x: f32) -> f32 {
    if x.is_nan() || x > 0.0 {
        x
    } else {
        0.0
    }
}

/// burn-flex's ReLU backward: the gradient where the output is above zero (or NaN).
fn relu_mask(out: f32, g: f32) -> f32 {
    if out.is_nan() || out > 0.0 {
        g
    } else {
        0.0
    }
}

/// One layer (weights `w` row-major `[d_in, d_out]`, bias `b` of `d_out`,
/// a ReLU after it when `relu_after`) on `rows` rows of `input`, into
/// `out`: the product, then bias and ReLU in one pass, as burn's `Linear`
/// and `Relu` compute them.
fn layer(w: &[f32], b: &[f32], relu_after: bool, input: &[f32], rows: usize, out: &mut Vec<f32>) {
    let dout = b.len();
    let din = w.len() / dout;
    out.resize(rows * dout, 0.0);
    product(
        rows,
        dout,
        din,
        out,
        Operand::plain(input, din),
        Operand::plain(w, dout),
    );
    for row in out.chunks_exact_mut(dout) {
        if relu_after {
            row.iter_mut().zip(b).for_each(|(v, b)| *v = relu(*v + b));
        } else {
            row.iter_mut().zip(b).for_each(|(v, b)| *v += b);
        }
    }
}

/// A network's parameters and the fused forward pass over them, whose
/// outputs are burn's to the bit (one product per layer over the whole
/// batch, as burn's) without burn's allocation and separate bias and ReLU
/// passes per layer: what inference runs (read from burn's network once)
/// and what the fused step trains.
#[derive(Debug)]
pub(super) struct Layers {
    weights: Vec<Vec<f32>>,
    biases: Vec<Vec<f32>>,
    encoder_layers: usize,
}

impl Layers {
    /// The network of parameters `params` (row-major weights `[d_in,
    /// d_out]` and biases, layer by layer), `encoder_layers` of them in the encoder.
    pub(super) fn new(params: Vec<LayerParams>, encoder_layers: usize) -> Self {
        let (weights, biases) = params.into_iter().unzip();
        Layers {
            weights,
            biases,
            encoder_layers,
        }
    }

    /// The encoder's layers.
    pub(super) fn encoder(&self) -> Range<usize> {
        0..self.encoder_layers
    }

    /// The decoder's layers.
    pub(super) fn decoder(&self) -> Range<usize> {
        self.encoder_layers..self.weights.len()
    }

    /// Every layer.
    pub(super) fn all(&self) -> Range<usize> {
        0..self.weights.len()
    }

    /// Whether layer `l` is followed by a ReLU: every layer but the latent and the output one.
    fn has_relu(&self, l: usize) -> bool {
        l != self.encoder_layers - 1 && l != self.weights.len() - 1
    }

    /// Layer `l` on `rows` rows of `input`, into `out` ([`layer`], with its ReLU where it has one).
    fn apply(&self, l: usize, input: &[f32], rows: usize, out: &mut Vec<f32>) {
        layer(&self.weights[l], &self.biases[l], self.has_relu(l), input, rows, out);
    }

    /// The layers `range` on the `rows` rows of `x` (row-major, the first
    /// layer's input width per row): one product per layer over every row,
    /// then bias and ReLU in one pass ([`layer`]), as burn's network on the
    /// same tensor.
    pub(super) fn run(&self, range: Range<usize>, x: &[f32], rows: usize) -> Vec<f32> {
        let (mut here, mut next) = (Vec::new(), Vec::new());
        for l in range.clone() {
            let input: &[f32] = if l == range.start { x } else { &here };
            self.apply(l, input, rows, &mut next);
            std::mem::swap(&mut here, &mut next);
        }
        here
    }
}

impl FusedStep {
    /// A network of `widths` with parameters `params` (row-major weights
    /// `[d_in, d_out]` and biases), Adam not started.
    pub(super) fn new(widths: &[usize], params: Vec<LayerParams>) -> Self {
        let (weights, biases): (Vec<_>, Vec<_>) = params.into_iter().unzip();
        let layers = widths.len() - 1;
        assert_eq!(weights.len(), layers, "one weight and bias per layer");
        for (l, w) in widths.windows(2).enumerate() {
            assert_eq!((weights[l].len(), biases[l].len()), (w[0] * w[1], w[1]), "layer {l}");
        }
        FusedStep {
            widths: widths.to_vec(),
            moments: (0..layers)
                .map(|l| {
                    let (w, b) = (weights[l].len(), biases[l].len());
                    [vec![0.0; w], vec![0.0; w], vec![0.0; b], vec![0.0; b]]
                })
                .collect(),
            grads_w: weights.iter().map(|w| vec![0.0; w.len()]).collect(),
            grads_b: biases.iter().map(|b| vec![0.0; b.len()]).collect(),
            net: Layers {
                weights,
                biases,
                encoder_layers: widths.len() / 2,
            },
            acts: vec![Vec::new(); layers],
            delta: [Vec::new(), Vec::new()],
            squares: Vec::new(),
            rows: 0,
            time: 0,
        }
    }

    /// The parameters, layer by layer.
    pub(super) fn params(&self) -> Vec<LayerParams> {
        let net = &self.net;
        net.weights.iter().cloned().zip(net.biases.iter().cloned()).collect()
    }

    /// One step on the standardised rows `x` (`rows x widths[0]`, row-major)
    /// at learning rate `rate`: the forward pass, the batch MSE (returned, as
    /// burn's `MseLoss` with `Reduction::Mean` gives it), its gradient and
    /// Adam's update.
    pub(super) fn step(&mut self, x: &[f32], rows: usize, rate: f64, device: &Device) -> f32 {
        let loss = self.forward(x, rows, device);
        self.backward(x);
        self.adam(rate);
        loss
    }

    /// The forward pass and the loss on `x`, leaving the loss's gradient at
    /// the output in `delta[0]` and the output layer's bias gradient.
    pub(super) fn forward(&mut self, x: &[f32], rows: usize, device: &Device) -> f32 {
        let layers = self.widths.len() - 1;
        let o = self.widths[0];
        assert_eq!(x.len(), rows * o);
        self.rows = rows;
        for l in 0..layers {
            let (below, here) = self.acts.split_at_mut(l);
            let input: &[f32] = if l == 0 { x } else { &below[l - 1] };
            self.net.apply(l, input, rows, &mut here[0]);
        }
        // MSE: mean of (y - x)^2, through burn's own mean so the value is its
        // to the bit; its gradient per element, as burn's graph forms it:
        // d(mean)/d(square) = (1 / n) in f32, then the square's product rule
        // registers grad d twice and sums the two. The same pass sums the
        // output layer's bias gradient, row after row.
        let n = rows * o;
        let c = (1.0f64 / n as f64) as f32;
        let y = &self.acts[layers - 1];
        self.squares.resize(n, 0.0);
        let dy = &mut self.delta[0];
        dy.resize(n, 0.0);
        let gb = &mut self.grads_b[layers - 1];
        gb.iter_mut().for_each(|g| *g = 0.0);
        let rows_of = self.squares.chunks_exact_mut(o).zip(dy.chunks_exact_mut(o));
        for (((s, g), yr), xr) in rows_of.zip(y.chunks_exact(o)).zip(x.chunks_exact(o)) {
            for j in 0..o {
                let d = yr[j] - xr[j];
                s[j] = d * d;
                let half = c * d;
                g[j] = half + half;
                gb[j] += g[j];
            }
        }
        Tensor::<1>::from_data(TensorData::new(self.squares.clone(), [n]), device)
            .mean()
            .into_scalar::<f32>()
    }

    /// The network's outputs for the rows `x` (row-major, `widths[0]` per
    /// row), in chunks of 8192 rows as validation runs them through burn,
    /// so that every product has the shape burn gives it; the training's
    /// buffers are left as they are.
    pub(super) fn outputs(&self, x: &[f32]) -> Vec<f32> {
        let (o, layers) = (self.widths[0], self.widths.len() - 1);
        let n = x.len() / o;
        let mut out = Vec::with_capacity(x.len());
        for start in (0..n).step_by(8192) {
            let len = 8192.min(n - start);
            let rows = &x[start * o..(start + len) * o];
            out.extend(self.net.run(0..layers, rows, len));
        }
        out
    }

    /// The gradients of every parameter, from what [`FusedStep::forward`]
    /// on the same `x` left.
    pub(super) fn backward(&mut self, x: &[f32]) {
        let layers = self.widths.len() - 1;
        let rows = self.rows;
        assert_eq!(x.len(), rows * self.widths[0], "the rows of the last forward pass");
        // Output layer first: delta[0] holds the gradient at the layer's
        // output (after its ReLU mask), delta[1] receives the one below.
        for l in (0..layers).rev() {
            let (din, dout) = (self.widths[l], self.widths[l + 1]);
            let relu_below = l > 0 && self.net.has_relu(l - 1);
            let [dz, below] = &mut self.delta;
            let input: &[f32] = if l == 0 { x } else { &self.acts[l - 1] };
            // dW = input' dz and, below the first layer, dz W'.
            let (input_t, dz_in) = (Operand::transposed(input, din), Operand::plain(dz, dout));
            product(din, dout, rows, &mut self.grads_w[l], input_t, dz_in);
            if l == 0 {
                break;
            }
            below.resize(rows * din, 0.0);
            product(
                rows,
                din,
                dout,
                below,
                dz_in,
                Operand::transposed(&self.net.weights[l], dout),
            );
            // The gradient at layer l - 1's output: its ReLU mask, and its
            // bias gradient (the rows summed in order from zero), in one pass.
            let gb = &mut self.grads_b[l - 1];
            gb.iter_mut().for_each(|g| *g = 0.0);
            for (row, out) in below.chunks_exact_mut(din).zip(self.acts[l - 1].chunks_exact(din)) {
                for ((g, &a), b) in row.iter_mut().zip(out).zip(gb.iter_mut()) {
                    if relu_below {
                        *g = relu_mask(a, *g);
                    }
                    *b += *g;
                }
            }
            self.delta.swap(0, 1);
        }
    }

    /// burn's Adam (no weight decay, no AMSGrad) on every parameter, each
    /// element in one pass: the moments, then `p - (m cf / (sqrt(v) + eps
    /// sqrt(1 - b2^t))) lr` with `cf = sqrt(1 - b2^t) / (1 - b1^t)`.
    pub(super) fn adam(&mut self, rate: f64) {
        self.time += 1;
        let first = self.time == 1;
        let bc2 = (1.0 - BETA_2.powi(self.time)).sqrt();
        let cf = bc2 / (1.0 - BETA_1.powi(self.time));
        let eps = EPSILON * bc2;
        let lr = rate as f32;
        let (f1, f2) = (1.0 - BETA_1, 1.0 - BETA_2);
        // Two loops rather than a test per element, so that each vectorises.
        let update = |p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32]| {
            let elements = p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut());
            if first {
                for (((p, &g), m), v) in elements {
                    *m = g * f1;
                    *v = (g * g) * f2;
                    *p -= ((*m * cf) / (v.sqrt() + eps)) * lr;
                }
            } else {
                for (((p, &g), m), v) in elements {
                    *m = *m * BETA_1 + g * f1;
                    *v = *v * BETA_2 + (g * g) * f2;
                    *p -= ((*m * cf) / (v.sqrt() + eps)) * lr;
                }
            }
        };
        for l in self.net.all() {
            let [mw, vw, mb, vb] = &mut self.moments[l];
            update(&mut self.net.weights[l], &self.grads_w[l], mw, vw);
            update(&mut self.net.biases[l], &self.grads_b[l], mb, vb);
        }
    }
}

// The fused step mirrors burn-flex; burn-ndarray's graph has other bits.
#[cfg(all(test, not(feature = "ndarray")))]
mod tests {
    use super::*;

    /// Burn's step as training runs it (`train.rs`): forward, MSE, backward, Adam.
    fn burn_steps(widths: &[usize], batches: &[(Vec<f32>, usize)], rates: &[f64]) -> (Vec<LayerParams>, Vec<f32>) {
        let ad = cpu_device().autodiff();
        let mut rng = streams::stream(7, Purpose::ModelInit, &[]);
        let mut model = Net::from_params(widths, init_params(widths, &mut rng), &ad);
        let mut optim = AdamConfig::new().with_epsilon(1e-8).with_weight_decay(None).init();
        let mut losses = Vec::new();
        for ((x, rows), &rate) in batches.iter().zip(rates) {
            let x = Tensor::<2>::from_data(TensorData::new(x.clone(), [*rows, widths[0]]), &ad);
            let loss = MseLoss::new().forward(model.forward(x.clone()), x, Reduction::Mean);
            losses.push(loss.clone().into_scalar::<f32>());
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            model = optim.step(rate, model, grads);
        }
        (model.valid().params(), losses)
    }

    fn fused_steps(widths: &[usize], batches: &[(Vec<f32>, usize)], rates: &[f64]) -> (Vec<LayerParams>, Vec<f32>) {
        let device = cpu_device();
        let mut rng = streams::stream(7, Purpose::ModelInit, &[]);
        let mut step = FusedStep::new(widths, init_params(widths, &mut rng));
        let losses = batches
            .iter()
            .zip(rates)
            .map(|((x, rows), &rate)| step.step(x, *rows, rate, &device))
            .collect();
        (step.params(), losses)
    }

    fn bits(params: &[LayerParams]) -> Vec<u32> {
        params
            .iter()
            .flat_map(|(w, b)| w.iter().chain(b).map(|v| v.to_bits()))
            .collect()
    }

    #[test]
    fn the_fused_forward_pass_gives_burns_validation_outputs_to_the_bit() {
        // Validation's outputs, through burn's network in chunks of 8192
        // rows and through the fused step's own pass: the same bits, over a
        // chunk boundary, before training and after two steps.
        let device = cpu_device();
        for (widths, rows) in [(widths(6, 1, &[9, 5]), 8200), (widths(20, 4, &[256, 128]), 300)] {
            let mut rng = streams::stream(5, Purpose::ModelShuffle, &[]);
            let u = Uniform::new(-2.0f32, 2.0).expect("valid bounds");
            let x: Vec<f32> = (0..rows * widths[0]).map(|_| u.sample(&mut rng)).collect();
            let mut step = FusedStep::new(
                &widths,
                init_params(&widths, &mut streams::stream(7, Purpose::ModelInit, &[])),
            );
            for trained in [false, true] {
                if trained {
                    step.step(&x[..64 * widths[0]], 64, 1e-3, &device);
                    step.step(&x[..64 * widths[0]], 64, 1e-3, &device);
                }
                let net = Net::from_params(&widths, step.params(), &device);
                let burn = outputs(&net, &x, widths[0], &device, None);
                let fused = step.outputs(&x);
                assert_eq!(burn.len(), fused.len());
                let differ = burn
                    .iter()
                    .zip(&fused)
                    .filter(|(a, b)| a.to_bits() != b.to_bits())
                    .count();
                assert_eq!(differ, 0, "{widths:?}, trained {trained}: {differ} outputs differ");
            }
        }
    }

    #[test]
    fn inference_by_the_fused_layers_gives_burns_outputs_to_the_bit() {
        // Encoder, decoder and the whole network on one batch, as inference
        // runs them: through burn's network on one tensor of every row and
        // through Layers, for a single row (gemm's vector path), a few rows
        // and a closed loop's batch of rounds.
        let device = cpu_device();
        for widths in [widths(6, 1, &[9, 5]), widths(20, 4, &[512, 256])] {
            let params = init_params(&widths, &mut streams::stream(7, Purpose::ModelInit, &[]));
            let net = Net::from_params(&widths, params.clone(), &device);
            let layers = Layers::new(params, net.encoder_layers);
            for rows in [1, 7, 1000] {
                let mut rng = streams::stream(5, Purpose::ModelShuffle, &[]);
                let u = Uniform::new(-2.0f32, 2.0).expect("valid bounds");
                let x: Vec<f32> = (0..rows * widths[0]).map(|_| u.sample(&mut rng)).collect();
                let burn = |x: &[f32], width: usize, f: &dyn Fn(Tensor<2>) -> Tensor<2>| -> Vec<u32> {
                    let t = Tensor::<2>::from_data(TensorData::new(x.to_vec(), [rows, width]), &device);
                    let out = f(t).into_data().try_into_vec::<f32>().expect("f32 output");
                    out.iter().map(|v| v.to_bits()).collect()
                };
                let bits = |v: Vec<f32>| -> Vec<u32> { v.iter().map(|v| v.to_bits()).collect() };
                let z = layers.run(layers.encoder(), &x, rows);
                let k = widths[widths.len() / 2];
                assert_eq!(
                    bits(z.clone()),
                    burn(&x, widths[0], &|t| net.encode(t)),
                    "{widths:?} encode {rows}"
                );
                assert_eq!(
                    bits(layers.run(layers.decoder(), &z, rows)),
                    burn(&z, k, &|t| net.decode(t)),
                    "{widths:?} decode {rows}"
                );
                assert_eq!(
                    bits(layers.run(layers.all(), &x, rows)),
                    burn(&x, widths[0], &|t| net.forward(t)),
                    "{widths:?} forward {rows}"
                );
            }
        }
    }

    #[test]
    fn the_fused_step_gives_burns_parameters_and_losses_to_the_bit() {
        // Three shapes: a latent of 1 with a ragged batch; no hidden layer,
        // with batches of one row; products large enough to run on every
        // thread. Six steps each.
        for (widths, rows) in [
            (widths(6, 1, &[9, 5]), vec![13, 13, 13, 7, 13, 13]),
            (widths(5, 2, &[]), vec![4, 1, 4, 4, 1, 4]),
            (widths(20, 4, &[256, 128]), vec![300, 300, 300, 57, 300, 300]),
        ] {
            let mut rng = streams::stream(3, Purpose::ModelShuffle, &[]);
            let u = Uniform::new(-2.0f32, 2.0).expect("valid bounds");
            let batches: Vec<(Vec<f32>, usize)> = rows
                .iter()
                .map(|&r| ((0..r * widths[0]).map(|_| u.sample(&mut rng)).collect(), r))
                .collect();
            let rates = [1e-3, 3e-3, 2e-3, 5e-4, 1e-3, 2e-4];
            let (burn_params, burn_losses) = burn_steps(&widths, &batches, &rates);
            let (fused_params, fused_losses) = fused_steps(&widths, &batches, &rates);
            let lb: Vec<u32> = burn_losses.iter().map(|v| v.to_bits()).collect();
            let lf: Vec<u32> = fused_losses.iter().map(|v| v.to_bits()).collect();
            assert_eq!(lb, lf, "{widths:?}: losses {burn_losses:?} against {fused_losses:?}");
            let (pb, pf) = (bits(&burn_params), bits(&fused_params));
            let differ = pb.iter().zip(&pf).filter(|(a, b)| a != b).count();
            assert_eq!(differ, 0, "{widths:?}: {differ} of {} parameters differ", pb.len());
            // The steps moved the parameters.
            let start = init_params(&widths, &mut streams::stream(7, Purpose::ModelInit, &[]));
            assert_ne!(pb, bits(&start));
        }
    }
}
