//! The autoencoder's settings (`[autoencoder]`): architecture, training
//! protocol, what training minimises, whether the link's quantiser is in
//! the training loop, and their defaults ([`crate::compress::autoencoder`]
//! trains by them).

use crate::model::lqr::Objective;

/// Training settings (`[autoencoder]` in the config).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AeSettings {
    /// Hidden widths of the encoder (the decoder mirrors them).
    pub hidden: Vec<usize>,
    /// Adam learning rate.
    pub learning_rate: f64,
    /// Samples per gradient step.
    pub batch_size: usize,
    /// Maximum number of epochs.
    pub epochs: usize,
    /// L2 weight decay added to the gradient (0: none).
    pub weight_decay: f64,
    /// Share of the training samples held out for validation and early stopping.
    pub validation_fraction: f64,
    /// Stop after this many epochs without a better validation loss.
    pub patience: usize,
    /// Early stopping never ends training before this epoch (a noisy
    /// validation curve cannot end it at epoch 1 or 2).
    pub min_epochs: usize,
    /// Linear learning-rate warm-up over this many epochs (may be fractional; 0: none).
    pub warmup_epochs: f64,
    /// Warm restarts for a model that misses PCA's bar (Sec. IV-B, "at least
    /// match PCA"): while the kept weights' validation MSE is above PCA's on
    /// the same split, training goes on for another cycle of `epochs` epochs
    /// (the same warm-up and decay, Adam's state kept; run to its end, as
    /// its rate starts high again), at most this many times. Not for a task
    /// loss (no PCA bar) or k >= obs dim (PCA exact).
    /// Left out of the serialised settings at its default, so the configs'
    /// fingerprints and row identities do not depend on it; the model cache
    /// key carries it on its own.
    #[serde(skip_serializing_if = "is_default_restarts")]
    pub restarts_below_pca: usize,
    /// Learning-rate decay after the warm-up: `cosine` (to 0 at `epochs`) or `none`.
    pub decay: Decay,
    /// How observations are scaled for training: `global` (one scale for
    /// every component, so the loss is eq. (2)'s plain MSE up to a constant)
    /// or `per-component` (each component by its own standard deviation: a
    /// variance-weighted MSE).
    pub standardise: Standardise,
    /// What training minimises: `reconstruction` (eq. (2), the paper),
    /// `state` or `control` ([`crate::compress::task_loss`]). Left out of the
    /// serialised settings when `reconstruction`, so the cache keys of
    /// reconstruction models do not depend on it.
    #[serde(skip_serializing_if = "AeLoss::is_reconstruction")]
    pub loss: AeLoss,
    /// Whether the link's quantiser is in the training loop: `none` (the
    /// model meets it at evaluation only), `noise` or `straight-through`
    /// ([`crate::compress::quantised_training`]); then one model per bits value.
    /// Left out of the serialised settings when `none` (cache keys unchanged).
    #[serde(skip_serializing_if = "QuantizerTraining::is_none")]
    pub quantizer_training: QuantizerTraining,
    /// The model's own seed: 0 (the default) derives the weight
    /// initialisation, the shuffling and the validation split from the run
    /// seed and the model's identity alone; any other value gives another
    /// model on the same training data (the model-to-model spread in
    /// docs/autoencoder.md). Left out of the serialised settings
    /// when 0 (cache keys unchanged).
    #[serde(skip_serializing_if = "is_zero")]
    pub seed: u64,
    /// Epochs (from 1, ascending) at which training keeps a copy of the
    /// weights, each evaluated in the loop beside the kept model
    /// ([`crate::experiment::training_curve`]); training then runs at least to
    /// the last of them. Left out of the serialised settings when empty.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub snapshots: Vec<usize>,
}

fn is_zero(v: &u64) -> bool {
    *v == 0
}

/// The default of [`AeSettings::restarts_below_pca`].
pub const DEFAULT_RESTARTS: usize = 2;

fn is_default_restarts(v: &usize) -> bool {
    *v == DEFAULT_RESTARTS
}

/// `[autoencoder] standardise`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Standardise {
    /// One scale, the root mean variance over components: the training loss
    /// is the plain reconstruction MSE of eq. (2) divided by a constant.
    #[default]
    Global,
    /// Each component by its own training standard deviation.
    PerComponent,
}

/// `[autoencoder] decay`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Decay {
    /// Half a cosine from the full rate after the warm-up to 0 at the last epoch.
    #[default]
    Cosine,
    /// The full rate after the warm-up.
    None,
}

impl AeSettings {
    /// The learning rate of gradient step `step` (from 0) of `total` steps
    /// over `epochs` epochs: warm-up, then the decay.
    pub fn rate_at(&self, step: usize, total: usize) -> f64 {
        let per_epoch = total as f64 / self.epochs.max(1) as f64;
        let warm = (self.warmup_epochs * per_epoch).round() as usize;
        let lr = self.learning_rate;
        if step < warm {
            return lr * (step + 1) as f64 / warm as f64;
        }
        match self.decay {
            Decay::None => lr,
            Decay::Cosine => {
                let span = total.saturating_sub(warm).max(1) as f64;
                let t = (step - warm) as f64 / span;
                lr * 0.5 * (1.0 + (std::f64::consts::PI * t).cos())
            }
        }
    }
}

/// The defaults were chosen for the validation loss reached per second of
/// training at paper scale (docs/autoencoder.md; `results/tuning/`).
impl Default for AeSettings {
    fn default() -> Self {
        AeSettings {
            hidden: vec![512, 1024, 512],
            learning_rate: 3e-3,
            batch_size: 1024,
            epochs: 12,
            weight_decay: 0.0,
            validation_fraction: 0.1,
            patience: 3,
            min_epochs: 6,
            warmup_epochs: 0.5,
            restarts_below_pca: DEFAULT_RESTARTS,
            decay: Decay::Cosine,
            standardise: Standardise::Global,
            loss: AeLoss::Reconstruction,
            quantizer_training: QuantizerTraining::None,
            seed: 0,
            snapshots: Vec::new(),
        }
    }
}

/// `[autoencoder] loss`: what the autoencoder is trained to minimise.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AeLoss {
    /// The reconstruction MSE of eq. (2) (the paper).
    #[default]
    Reconstruction,
    /// The one-step state-estimation error (W = I).
    State,
    /// The one-step error weighted as L3 weighs it (W = K'(B'PB + R_goal)K).
    Control,
}

impl AeLoss {
    /// True for the paper's reconstruction loss.
    pub fn is_reconstruction(&self) -> bool {
        *self == AeLoss::Reconstruction
    }

    /// The task objective of a task loss (`None`: reconstruction).
    pub fn objective(self) -> Option<Objective> {
        match self {
            AeLoss::Reconstruction => None,
            AeLoss::State => Some(Objective::State),
            AeLoss::Control => Some(Objective::Control),
        }
    }
}

/// `[autoencoder] quantizer_training`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum QuantizerTraining {
    /// Trained on real latents; the link quantises the trained model's
    /// latent at evaluation only (the default).
    #[default]
    None,
    /// Additive uniform noise of the link's step on every latent component.
    Noise,
    /// The link's quantiser in the forward pass, the identity in the backward pass.
    StraightThrough,
}

impl QuantizerTraining {
    /// True for `none`.
    pub fn is_none(&self) -> bool {
        *self == QuantizerTraining::None
    }

    /// True when the quantiser is in the training loop (one model per bits value).
    pub fn trains(&self) -> bool {
        !self.is_none()
    }
}
