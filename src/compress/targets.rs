//! What a task-trained autoencoder is trained on: the filter's gain on
//! each recorded observation and the posterior error it led to, recorded
//! by the closed loop ([`crate::simulation::closed_loop`]).

/// What the filter did with one link's recorded observations, sample by
/// sample in the recordings' order: the gain on them and the posterior
/// error they led to, so that the posterior error an observation's
/// reconstruction error d would have caused, in a one-step update from the
/// same prior with the gain held fixed, is `error + gain d`.
#[derive(Clone, Debug, Default)]
pub struct Targets {
    /// Per sample i, the link's block of the gain, G_i (`N_x x o`, row-major
    /// at `[i * N_x * o ..]`).
    pub gains: Vec<f64>,
    /// Per sample i, x^_{t|t} - x_t (`N_x` values at `[i * N_x ..]`).
    pub errors: Vec<f64>,
}
