//! The model cache's key and file format: what a trained model is stored
//! under, and its bytes (weights, standardisation, training report).

#[allow(unused_imports)]
use super::*;

impl Autoencoder {
    /// The key a model trained by `train(train, k, settings, seed)` is cached
    /// under: the backend, the training data (exact bits, which carry the
    /// sensor matrix, noise, plant, weights, data seed, rounds and steps),
    /// `k`, the settings (architecture included) and the seed.
    pub fn cache_key(train: &Batch, k: usize, settings: &AeSettings, seed: u64) -> cache::Key {
        Self::cache_key_for(train, k, settings, seed, TrainFor::default())
    }

    /// [`Autoencoder::cache_key`] of a model trained for `target` (a task
    /// loss's targets and weight hashed too; with `quantizer_training`, the
    /// link's bits, range and dither; neither: the reconstruction key).
    pub fn cache_key_for(
        train: &Batch,
        k: usize,
        settings: &AeSettings,
        seed: u64,
        target: TrainFor<'_>,
    ) -> cache::Key {
        let link = target.link.filter(|_| settings.quantizer_training.trains());
        let restarts = settings.restarts_below_pca as u64;
        let settings = serde_json::to_vec(settings).expect("settings serialise");
        let mut key = cache::KeyBuilder::new(CACHE_KIND);
        key.bytes(BACKEND.as_bytes())
            .bytes(BLOCKING.as_bytes())
            // Models trained before the warm restarts below PCA's bar are trained again.
            .bytes(b"restarts_below_pca")
            .u64(restarts)
            .u64(k as u64)
            .u64(seed)
            .bytes(&settings)
            .u64(train.nrows() as u64)
            .u64(train.ncols() as u64)
            .f64s(train.iter().copied());
        if let Some(t) = target.task {
            key.f64s(t.weight.iter().copied())
                .f64s(t.targets.gains.iter().copied())
                .f64s(t.targets.errors.iter().copied());
        }
        if let Some(l) = link {
            key.u64(u64::from(l.bits))
                .f64s([l.range].into_iter())
                .u64(u64::from(l.dithered));
        }
        if let Some(n) = target.stop_after {
            key.bytes(b"stop_after").u64(n as u64);
        }
        key.finish()
    }

    /// The model and its training report as bytes (for the cache): a JSON
    /// header, then the f64 standardisation statistics, then the f32 layers,
    /// then those of each snapshot (listed in the header only when there are any).
    pub fn to_bytes(&self, report: &TrainReport) -> Vec<u8> {
        let mut header = serde_json::json!({
            "obs_dim": self.obs_dim(),
            "standardise": self.standardise,
            "k": self.k,
            "hidden": self.hidden(),
            "report": report,
        });
        if !self.snapshots.is_empty() {
            let snaps: Vec<SnapshotHeader> = self
                .snapshots
                .iter()
                .map(|s| SnapshotHeader {
                    epoch: s.epoch,
                    validation_mse: s.validation_mse,
                })
                .collect();
            header["snapshots"] = serde_json::to_value(snaps).expect("snapshots serialise");
        }
        let header = serde_json::to_vec(&header).expect("header serialises");
        let mut out = Vec::new();
        out.extend_from_slice(&(header.len() as u64).to_le_bytes());
        out.extend_from_slice(&header);
        for v in self.mean.iter().chain(&self.scale) {
            out.extend_from_slice(&v.to_le_bytes());
        }
        for net in std::iter::once(&self.net).chain(self.snapshots.iter().map(|s| &s.model.net)) {
            for (w, b) in net.params() {
                for v in w.iter().chain(&b) {
                    out.extend_from_slice(&v.to_le_bytes());
                }
            }
        }
        out
    }

    /// Reads what [`Autoencoder::to_bytes`] wrote.
    pub fn from_bytes(bytes: &[u8]) -> std::result::Result<(Self, TrainReport), String> {
        #[derive(serde::Deserialize)]
        struct Header {
            obs_dim: usize,
            k: usize,
            standardise: Standardise,
            hidden: Vec<usize>,
            report: TrainReport,
            #[serde(default)]
            snapshots: Vec<SnapshotHeader>,
        }
        let mut rest = bytes;
        let mut take = |n: usize| -> std::result::Result<&[u8], String> {
            if rest.len() < n {
                return Err("model payload is truncated".into());
            }
            let (a, b) = rest.split_at(n);
            rest = b;
            Ok(a)
        };
        let len = u64::from_le_bytes(take(8)?.try_into().expect("8 bytes")) as usize;
        let h: Header = serde_json::from_slice(take(len)?).map_err(|e| format!("model header: {e}"))?;
        let f64s = |b: &[u8]| -> Vec<f64> {
            b.chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
                .collect()
        };
        let f32s = |b: &[u8]| -> Vec<f32> {
            b.chunks_exact(4)
                .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
                .collect()
        };
        let mean = f64s(take(8 * h.obs_dim)?);
        let scale = f64s(take(8 * h.obs_dim)?);
        let dims = widths(h.obs_dim, h.k, &h.hidden);
        let device = cpu_device();
        let mut nets = Vec::new();
        for _ in 0..=h.snapshots.len() {
            let mut params = Vec::new();
            for w in dims.windows(2) {
                let weight = f32s(take(4 * w[0] * w[1])?);
                let bias = f32s(take(4 * w[1])?);
                params.push((weight, bias));
            }
            nets.push(Net::from_params(&dims, params, &device));
        }
        if !rest.is_empty() {
            return Err(format!("model payload has {} trailing bytes", rest.len()));
        }
        let mut nets = nets.into_iter();
        let mut ae = Autoencoder {
            net: nets.next().expect("the kept model's layers were read"),
            device,
            mean,
            scale,
            k: h.k,
            standardise: h.standardise,
            residual_cov: None,
            linearised: None,
            latent_spread: None,
            snapshots: Vec::new(),
            fused: Default::default(),
        };
        ae.snapshots = h
            .snapshots
            .iter()
            .zip(nets)
            .map(|(s, net)| ae.snapshot(s.epoch, s.validation_mse, net))
            .collect();
        Ok((ae, h.report))
    }

    /// How the observations were scaled for training.
    pub fn standardise(&self) -> Standardise {
        self.standardise
    }

    /// Hidden widths of the encoder.
    pub(super) fn hidden(&self) -> Vec<usize> {
        let enc = self.net.encoder_layers;
        self.net.layers[..enc - 1]
            .iter()
            .map(|l| l.weight.val().dims()[1])
            .collect()
    }

    pub(super) fn forward_rows(
        &self,
        rows: Vec<f32>,
        n: usize,
        f: impl Fn(&Net, Tensor<2>) -> Tensor<2>,
        width: usize,
    ) -> Vec<f32> {
        let x = Tensor::<2>::from_data(TensorData::new(rows, [n, width]), &self.device);
        f(&self.net, x).into_data().try_into_vec::<f32>().expect("f32 output")
    }
}
