//! The rows of a results CSV as the figures need them.

#[allow(unused_imports)]
use super::*;

/// One row of a results CSV, as the plots need it.
#[derive(Clone, Debug)]
pub(super) struct Row {
    pub(super) method: String,
    pub(super) mode: String,
    pub(super) obs: Vec<usize>,
    pub(super) comp: Vec<usize>,
    pub(super) budget: usize,
    pub(super) recon: Vec<Option<f64>>,
    pub(super) state: Option<f64>,
    pub(super) lqr: Option<f64>,
    pub(super) best: String,
    /// Spectral radius of the steady-state loop (linear rows).
    pub(super) radius: Option<f64>,
    /// Every link's loss probability and delay (lossy links; `None`: ideal).
    pub(super) loss: Option<f64>,
    pub(super) delay: Option<usize>,
    /// Event-triggered sending's threshold (`None`: every step sends).
    pub(super) threshold: Option<f64>,
    /// Dims sent per step on average: sum_s comp_s times its sensor's
    /// fraction of steps sent.
    pub(super) dims_per_step: f64,
}

impl Row {
    /// The steady-state loop is unstable (spectral radius >= 1): its means
    /// grow with the horizon. Drawn as a cross instead of a filled marker.
    pub(super) fn unstable(&self) -> bool {
        self.radius.is_some_and(|r| r >= 1.0)
    }
}

/// Reads the rows of `path` through the typed results reader (every row
/// checked); errors name the file.
pub(super) fn read_rows(path: &Path) -> Result<Vec<Row>> {
    Ok(row::read(path)?
        .into_iter()
        .map(|r| Row {
            method: r.point.method.name().to_string(),
            mode: r.point.mode.name().to_string(),
            budget: r.point.budget(),
            recon: r.metrics.recon_mse.iter().map(|e| e.map(|e| e.mean)).collect(),
            state: r.metrics.state_mse.map(|e| e.mean),
            lqr: r.metrics.lqr_cost.map(|e| e.mean),
            best: join(&r.best),
            radius: r.spectral_radius,
            loss: r.point.loss.map(|p| p.get()),
            delay: r.point.delay,
            threshold: r.point.threshold.map(|d| d.get()),
            dims_per_step: r
                .point
                .comp_dims
                .iter()
                .enumerate()
                .map(|(s, &k)| k as f64 * r.tx_rate.as_ref().and_then(|t| t[s]).unwrap_or(1.0))
                .sum(),
            obs: r.point.obs_dims,
            comp: r.point.comp_dims,
        })
        .collect())
}
