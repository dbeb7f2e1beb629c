//! Training: standardisation, the custom loop (Adam, warm-up and cosine
//! decay, early stopping, warm restarts below PCA's bar, snapshots) and the
//! validation metrics.

#[allow(unused_imports)]
use super::*;

/// Converts a `n x o` batch (column-major) to standardised row-major f32.
pub(super) fn standardise(y: &Batch, mean: &[f64], scale: &[f64]) -> Vec<f32> {
    let (n, o) = y.shape();
    let mut out = vec![0.0f32; n * o];
    for (r, col) in y.column_iter().enumerate() {
        for (j, &v) in col.iter().enumerate() {
            out[j * o + r] = ((v - mean[r]) / scale[r]) as f32;
        }
    }
    out
}

impl Autoencoder {
    /// Trains on the rows of `train` (`N x obs_dim`) with latent dim `k`.
    /// `seed` fixes the initialisation, the validation split and the shuffles
    /// (and, training with the link's quantiser, its noise and dither).
    pub fn train(
        train: &Batch,
        k: usize,
        settings: &AeSettings,
        seed: u64,
        observe: &dyn Fn(TrainEvent),
    ) -> Result<(Self, TrainReport)> {
        Self::train_for(train, k, settings, seed, TrainFor::default(), observe)
    }

    /// [`Autoencoder::train`] with a task loss when `target.task` is given
    /// (`[autoencoder] loss = "state" | "control"`): the batch loss, the
    /// validation loss and early stopping are the task loss's. With
    /// `quantizer_training` the latent of every batch is perturbed as
    /// `target.link` would ([`LinkModel::noise`], [`LinkModel::straight_through`];
    /// a batch of one row, whose spread is undefined, is sent as it is), and validation
    /// (and PCA's bar) sends the validation latents through the link's
    /// quantiser, fitted on their own spread, with one fixed dither.
    pub fn train_for(
        train: &Batch,
        k: usize,
        settings: &AeSettings,
        seed: u64,
        target: TrainFor<'_>,
        observe: &dyn Fn(TrainEvent),
    ) -> Result<(Self, TrainReport)> {
        let started = Instant::now();
        let (n, o) = train.shape();
        if n < 2 || k == 0 || k > o {
            return Err(Error::Numerical(format!(
                "autoencoder needs 1 <= k <= obs dim and at least 2 samples (k = {k}, obs dim = {o}, samples = {n})"
            )));
        }
        let link = trained_link(settings, target)?;
        let through = link.as_ref().map(|l| Through { link: l, seed });
        // At least one validation and one training sample.
        let n_val = ((n as f64 * settings.validation_fraction).round() as usize).clamp(1, n - 1);
        let mean: Vec<f64> = train.column_iter().map(|c| c.mean()).collect();
        let variance: Vec<f64> = train
            .column_iter()
            .zip(&mean)
            .map(|(c, m)| c.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1) as f64)
            .collect();
        let scale: Vec<f64> = match settings.standardise {
            Standardise::PerComponent => variance.iter().map(|v| v.sqrt().max(1e-12)).collect(),
            Standardise::Global => {
                let s = (variance.iter().sum::<f64>() / o as f64).sqrt().max(1e-12);
                vec![s; o]
            }
        };
        let data = standardise(train, &mean, &scale);
        let task = target.task.map(|t| TaskLoss::new(t.targets, t.weight, &scale));
        let mut order: Vec<usize> = (0..n).collect();
        let mut shuffle_rng = streams::stream(seed, Purpose::ModelShuffle, &[]);
        let mut link_rng = streams::stream(seed, Purpose::ModelQuantizer, &[0]);
        order.shuffle(&mut shuffle_rng);
        let (val_idx, train_idx) = order.split_at(n_val);
        let mut train_idx = train_idx.to_vec();
        let gather = |idx: &[usize]| -> Vec<f32> {
            idx.iter()
                .flat_map(|&i| data[i * o..(i + 1) * o].iter().copied())
                .collect()
        };
        let val_data = gather(val_idx);
        let pca_validation_mse = pca_validation_mse(train, val_idx, &train_idx, k, through)?;

        let device = cpu_device();
        let ad = device.clone().autodiff();
        let mut init_rng = streams::stream(seed, Purpose::ModelInit, &[]);
        let net_widths = widths(o, k, &settings.hidden);
        let params = init_params(&net_widths, &mut init_rng);
        // The plain reconstruction MSE trains by the fused step, burn's bits
        // in fewer passes; the task loss, the link in training and weight
        // decay by burn's graph. Only the one that trains holds the weights.
        let (mut fused, mut model) = if trains_fused(settings, task.is_some(), link.is_some()) {
            (Some(FusedStep::new(&net_widths, params)), None)
        } else {
            (None, Some(Net::from_params(&net_widths, params, &ad)))
        };
        let mut optim = AdamConfig::new()
            .with_epsilon(1e-8)
            .with_weight_decay(
                (settings.weight_decay > 0.0).then(|| WeightDecayConfig::new(settings.weight_decay as f32)),
            )
            .init();
        let mse = MseLoss::new();
        let mut best: Option<(Net, f64, usize)> = None;
        let mut kept: Vec<(usize, f64, Net)> = Vec::new();
        // Early stopping cannot end training before the last snapshot.
        let min_epochs = settings.min_epochs.max(settings.snapshots.last().copied().unwrap_or(0));
        let mut epochs_run = 0;
        let mut history = Vec::new();
        let bs = settings.batch_size.max(1);
        let steps = train_idx.len().div_ceil(bs);
        let total_steps = steps * settings.epochs;
        // Cycle 0 is the schedule; each further one a warm restart while the
        // kept model misses PCA's bar (`restarts_below_pca`).
        let restarts = if task.is_some() || k >= o {
            0
        } else {
            settings.restarts_below_pca
        };
        let stop_after = target.stop_after.unwrap_or(usize::MAX);
        'cycles: for cycle in 0..=restarts {
            if cycle > 0 && best.as_ref().is_some_and(|(_, b, _)| *b <= pca_validation_mse) {
                break;
            }
            let cycle_start = epochs_run;
            for epoch in cycle_start + 1..=cycle_start + settings.epochs {
                epochs_run = epoch;
                let epoch_started = Instant::now();
                let mut loss_sum = 0.0;
                train_idx.shuffle(&mut shuffle_rng);
                for (step, batch) in train_idx.chunks(bs).enumerate() {
                    if crate::base::interrupt::requested() {
                        return Err(Error::Interrupted("training stopped before it finished".into()));
                    }
                    let rate = settings.rate_at((epoch - cycle_start - 1) * steps + step, total_steps);
                    let value = match fused.as_mut() {
                        Some(f) => f.step(&gather(batch), batch.len(), rate, &device) as f64,
                        None => {
                            let net = model.take().expect("burn's graph trains when the fused step does not");
                            let x = Tensor::<2>::from_data(TensorData::new(gather(batch), [batch.len(), o]), &ad);
                            let y = match link.as_ref().filter(|_| batch.len() > 1) {
                                None => net.forward(x.clone()),
                                Some(l) => {
                                    let z = net.encode(x.clone());
                                    let shape = [batch.len(), k];
                                    let constant = |v: Vec<f32>| Tensor::<2>::from_data(TensorData::new(v, shape), &ad);
                                    // z + e sd(z): e a constant of the graph, the batch's sd differentiable.
                                    let e = match settings.quantizer_training {
                                        QuantizerTraining::Noise => l.noise(shape[0] * k, &mut link_rng),
                                        QuantizerTraining::StraightThrough => {
                                            let values =
                                                z.clone().into_data().try_into_vec::<f32>().expect("f32 latents");
                                            l.straight_through(&values, k, &mut link_rng)
                                        }
                                        QuantizerTraining::None => {
                                            unreachable!("a link is modelled only when training with it")
                                        }
                                    };
                                    let sd = z.clone().var(0).add_scalar(1e-12).sqrt().expand(shape);
                                    net.decode(z + constant(e) * sd)
                                }
                            };
                            let loss = match &task {
                                None => mse.forward(y, x, Reduction::Mean),
                                Some(t) => t.batch(batch, y - x, &ad),
                            };
                            let value = loss.clone().into_scalar::<f32>() as f64;
                            let grads = GradientsParams::from_grads(loss.backward(), &net);
                            model = Some(optim.step(rate, net, grads));
                            value
                        }
                    };
                    loss_sum += value * batch.len() as f64;
                    observe(TrainEvent::Step {
                        epoch,
                        step: step + 1,
                        steps,
                        loss: value,
                    });
                }
                let samples_per_second = train_idx.len() as f64 / epoch_started.elapsed().as_secs_f64();
                let plain = match &fused {
                    Some(f) => Net::from_params(&net_widths, f.params(), &device),
                    None => model.as_ref().expect("a model trains").valid(),
                };
                let val = match &task {
                    // The fused step's own forward pass: burn's bits, without
                    // its allocations per operation.
                    None => match &fused {
                        Some(f) => validation_mse(&f.outputs(&val_data), &val_data, o, &scale),
                        None => validation_mse(&outputs(&plain, &val_data, o, &device, through), &val_data, o, &scale),
                    },
                    Some(t) => t.value(val_idx, &errors(&plain, &val_data, o, &device, through)),
                };
                let train_loss = loss_sum / train_idx.len() as f64;
                history.push(EpochRecord {
                    epoch,
                    train_loss,
                    validation_mse: val,
                });
                observe(TrainEvent::Epoch {
                    epoch,
                    epochs: cycle_start + settings.epochs,
                    train_loss,
                    validation_mse: val,
                    samples_per_second,
                });
                if !val.is_finite() {
                    return Err(Error::Numerical(format!(
                        "autoencoder training diverged at epoch {epoch}"
                    )));
                }
                if settings.snapshots.contains(&epoch) {
                    kept.push((epoch, val, plain.clone()));
                }
                let improved = best.as_ref().is_none_or(|(_, b, _)| val < *b);
                if improved {
                    best = Some((plain, val, epoch));
                }
                if epoch >= stop_after {
                    break 'cycles;
                }
                if !improved
                    && cycle == 0
                    && epoch >= min_epochs
                    && epoch - best.as_ref().map_or(0, |b| b.2) >= settings.patience.max(1)
                {
                    break;
                }
            }
        }
        let (net, best_val, best_epoch) =
            best.ok_or_else(|| Error::Numerical("autoencoder: no epoch was run".into()))?;
        let seconds = started.elapsed().as_secs_f64();
        let report = TrainReport {
            epochs_run,
            best_epoch,
            best_validation_mse: best_val,
            pca_validation_mse,
            seconds,
            samples_per_second: (epochs_run * train_idx.len()) as f64 / seconds,
            task_loss_uncompressed: task.as_ref().map(|t| t.uncompressed(val_idx)),
            history,
        };
        let mut ae = Autoencoder {
            net,
            device,
            mean,
            scale,
            k,
            standardise: settings.standardise,
            residual_cov: None,
            linearised: None,
            latent_spread: None,
            snapshots: Vec::new(),
            fused: Default::default(),
        };
        ae.snapshots = kept
            .into_iter()
            .map(|(epoch, validation_mse, net)| ae.snapshot(epoch, validation_mse, net))
            .collect();
        Ok((ae, report))
    }

    /// A snapshot of this model: the weights `net` of epoch `epoch`, with
    /// this model's standardisation.
    pub(super) fn snapshot(&self, epoch: usize, validation_mse: f64, net: Net) -> Snapshot {
        let model = Autoencoder {
            net,
            device: self.device.clone(),
            mean: self.mean.clone(),
            scale: self.scale.clone(),
            k: self.k,
            standardise: self.standardise,
            residual_cov: None,
            linearised: None,
            latent_spread: None,
            snapshots: Vec::new(),
            fused: Default::default(),
        };
        Snapshot {
            epoch,
            validation_mse,
            model: std::sync::Arc::new(model),
        }
    }

    /// The snapshots kept in training (`[autoencoder] snapshots`), by epoch.
    pub fn snapshots(&self) -> &[Snapshot] {
        &self.snapshots
    }
}

/// The model's link in training: the settings' `quantizer_training` needs
/// `target.link`; without it the link is not modelled.
pub(super) fn trained_link(settings: &AeSettings, target: TrainFor<'_>) -> Result<Option<LinkModel>> {
    match (settings.quantizer_training.trains(), target.link) {
        (false, _) => Ok(None),
        (true, Some(l)) => Ok(Some(l)),
        (true, None) => Err(Error::Numerical(
            "quantizer_training needs the quantised link the model is trained for".into(),
        )),
    }
}

/// Validation through a quantised link: the link, and the model seed its
/// fixed validation dither is drawn from.
#[derive(Clone, Copy)]
pub(super) struct Through<'a> {
    pub(super) link: &'a LinkModel,
    pub(super) seed: u64,
}

impl Through<'_> {
    /// The `n x k` latents `z` (row-major) as the link delivers them, with
    /// the same dither at every validation.
    pub(super) fn quantise(&self, z: &mut [f32], k: usize) {
        let mut rng = streams::stream(self.seed, Purpose::ModelQuantizer, &[1]);
        self.link.quantise(z, k, &mut rng);
    }
}

/// PCA's validation MSE with `k` components, fitted on the rows `fit` of
/// `train` and measured on the rows `val`, in observation units; through
/// the link when `through` is given (its projections quantised as the
/// autoencoder's latents are at validation, with the same dither).
pub(super) fn pca_validation_mse(
    train: &Batch,
    val: &[usize],
    fit: &[usize],
    k: usize,
    through: Option<Through<'_>>,
) -> Result<f64> {
    let rows = |idx: &[usize]| Batch::from_fn(idx.len(), train.ncols(), |i, c| train[(idx[i], c)]);
    let pca = crate::compress::Pca::fit(&rows(fit), k)?;
    let val = rows(val);
    let mut rec = match through {
        None => {
            let mut rec = Batch::zeros(val.nrows(), val.ncols());
            pca.reconstruct(&val, &mut rec);
            rec
        }
        Some(t) => {
            let z = pca.encode(&val);
            let mut rows = row_major_f32(&z);
            t.quantise(&mut rows, k);
            pca.decode(&Batch::from_row_iterator(
                z.nrows(),
                k,
                rows.iter().map(|&v| f64::from(v)),
            ))
        }
    };
    rec -= &val;
    Ok(rec.iter().map(|e| e * e).sum::<f64>() / rec.len() as f64)
}

/// The rows of `z` (`n x k`, column-major f64) as row-major f32, the network's layout.
pub(super) fn row_major_f32(z: &Batch) -> Vec<f32> {
    (0..z.nrows())
        .flat_map(|j| (0..z.ncols()).map(move |c| z[(j, c)] as f32))
        .collect()
}

/// `f` of the rows `rows` (row-major, `width` per row), in chunks of 8192 rows.
pub(super) fn chunked(rows: &[f32], width: usize, f: impl Fn(Tensor<2>) -> Tensor<2>, device: &Device) -> Vec<f32> {
    let n = rows.len() / width;
    let mut out = Vec::new();
    for start in (0..n).step_by(8192) {
        let len = 8192.min(n - start);
        let part = &rows[start * width..(start + len) * width];
        let x = Tensor::<2>::from_data(TensorData::new(part.to_vec(), [len, width]), device);
        out.extend(f(x).into_data().try_into_vec::<f32>().expect("f32 output"));
    }
    out
}

/// The network's outputs for the rows `val` (row-major, `o` per row);
/// `through` a quantised link when given (the latents of all rows
/// quantised together, [`Through::quantise`]).
pub(super) fn outputs(net: &Net, val: &[f32], o: usize, device: &Device, through: Option<Through<'_>>) -> Vec<f32> {
    match through {
        None => chunked(val, o, |x| net.forward(x), device),
        Some(t) => {
            let mut z = chunked(val, o, |x| net.encode(x), device);
            let k = z.len() / (val.len() / o).max(1);
            t.quantise(&mut z, k);
            chunked(&z, k, |x| net.decode(x), device)
        }
    }
}

/// The standardised reconstruction errors y^ - y of the rows `val`.
pub(super) fn errors(net: &Net, val: &[f32], o: usize, device: &Device, through: Option<Through<'_>>) -> Vec<f32> {
    outputs(net, val, o, device, through)
        .iter()
        .zip(val)
        .map(|(a, b)| a - b)
        .collect()
}

/// Validation MSE in observation units (standardised error times scale^2)
/// of the network's outputs `y` for the rows `val` (row-major, `o` per row).
pub(super) fn validation_mse(y: &[f32], val: &[f32], o: usize, scale: &[f64]) -> f64 {
    let mut total = 0.0f64;
    for (i, (a, b)) in y.iter().zip(val).enumerate() {
        let d = (*a as f64 - *b as f64) * scale[i % o];
        total += d * d;
    }
    total / val.len().max(1) as f64
}
