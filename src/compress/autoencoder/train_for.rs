//! What one training is for beyond eq. (2): a task loss's data, the
//! quantised link the latent is sent over, and where to stop early.

#[allow(unused_imports)]
use super::*;

/// What a model is trained for beyond eq. (2): a task loss's data, and the
/// quantised link its latent is sent over (used when the settings'
/// `quantizer_training` is not `none`).
#[derive(Clone, Copy, Default)]
pub struct TrainFor<'a> {
    /// A task loss's data (`None`: the settings' reconstruction loss).
    pub task: Option<TaskData<'a>>,
    /// The link the latent is quantised on.
    pub link: Option<LinkModel>,
    /// End training after this many epochs, the schedule (warm-up, decay
    /// over `epochs`) unchanged: the start of a training, to hold it to a
    /// committed record (`history`) without running it all. `None`: train
    /// to the end.
    pub stop_after: Option<usize>,
}

/// A task loss's training data: each sample's filter gain and posterior
/// error ([`Targets`]) and the weight W of the error.
#[derive(Clone, Copy)]
pub struct TaskData<'a> {
    /// The recorded gains and posterior errors, sample by sample.
    pub targets: &'a Targets,
    /// W (I for `state`, K'(B'PB + R_goal)K for `control`).
    pub weight: &'a nalgebra::DMatrix<f64>,
}
