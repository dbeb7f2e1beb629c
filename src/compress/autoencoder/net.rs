//! The network: an MLP encoder with ReLUs and its mirror as decoder, with
//! `isac`'s own weight initialisation.

#[allow(unused_imports)]
use super::*;

/// The MLP: encoder layers then decoder layers, ReLU between layers except
/// after the latent layer and after the output layer.
#[derive(Module, Debug)]
pub(super) struct Net {
    pub(super) layers: Vec<Linear>,
    pub(super) act: Relu,
    pub(super) encoder_layers: usize,
}

/// Layer widths of the network: obs, h1..hn, k, hn..h1, obs.
pub(super) fn widths(obs_dim: usize, k: usize, hidden: &[usize]) -> Vec<usize> {
    let mut dims = vec![obs_dim];
    dims.extend_from_slice(hidden);
    dims.push(k);
    dims.extend(hidden.iter().rev());
    dims.push(obs_dim);
    dims
}

/// Weights and biases of the network for `obs_dim`, `k` and `hidden`.
pub fn parameter_count(obs_dim: usize, k: usize, hidden: &[usize]) -> usize {
    widths(obs_dim, k, hidden).windows(2).map(|w| w[0] * w[1] + w[1]).sum()
}

/// One layer's parameters, row-major: weight `[d_in, d_out]`, bias `[d_out]`.
pub(super) type LayerParams = (Vec<f32>, Vec<f32>);

/// Fresh parameters for `widths`, drawn from `rng`: every weight and bias of
/// a layer U(-1/sqrt(d_in), 1/sqrt(d_in)), weights first.
pub(super) fn init_params(widths: &[usize], rng: &mut streams::Stream) -> Vec<LayerParams> {
    widths
        .windows(2)
        .map(|w| {
            let (din, dout) = (w[0], w[1]);
            let bound = 1.0 / (din as f32).sqrt();
            let u = Uniform::new(-bound, bound).expect("valid bounds");
            let weight: Vec<f32> = (0..din * dout).map(|_| u.sample(rng)).collect();
            let bias: Vec<f32> = (0..dout).map(|_| u.sample(rng)).collect();
            (weight, bias)
        })
        .collect()
}

impl Net {
    /// The network for `widths` with the given parameters.
    pub(super) fn from_params(widths: &[usize], params: Vec<LayerParams>, device: &Device) -> Self {
        let layers = widths
            .windows(2)
            .zip(params)
            .map(|(w, (weight, bias))| Linear {
                weight: Param::from_tensor(Tensor::<2>::from_data(TensorData::new(weight, [w[0], w[1]]), device)),
                bias: Some(Param::from_tensor(Tensor::<1>::from_data(
                    TensorData::new(bias, [w[1]]),
                    device,
                ))),
            })
            .collect();
        Net {
            layers,
            act: Relu::new(),
            encoder_layers: widths.len() / 2,
        }
    }

    /// The parameters of every layer.
    pub(super) fn params(&self) -> Vec<LayerParams> {
        let vec = |t: Tensor<2>| t.into_data().try_into_vec::<f32>().expect("f32 weights");
        self.layers
            .iter()
            .map(|l| {
                let bias = l.bias.as_ref().expect("layers have a bias").val();
                (
                    vec(l.weight.val()),
                    bias.into_data().try_into_vec::<f32>().expect("f32 bias"),
                )
            })
            .collect()
    }

    pub(super) fn run(&self, mut x: Tensor<2>, layers: std::ops::Range<usize>, last_linear: usize) -> Tensor<2> {
        for i in layers {
            x = self.layers[i].forward(x);
            if i != last_linear {
                x = self.act.forward(x);
            }
        }
        x
    }

    pub(super) fn encode(&self, x: Tensor<2>) -> Tensor<2> {
        self.run(x, 0..self.encoder_layers, self.encoder_layers - 1)
    }

    pub(super) fn decode(&self, z: Tensor<2>) -> Tensor<2> {
        let n = self.layers.len();
        self.run(z, self.encoder_layers..n, n - 1)
    }

    pub(super) fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        self.decode(self.encode(x))
    }
}
