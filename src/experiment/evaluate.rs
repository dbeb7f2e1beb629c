//! Evaluating one point: its compressors (fitted, designed or the
//! identity), its links, then the closed loop on the test rounds (or the
//! exact predictor, for `mode = predicted`) and its three error levels.

use std::time::Instant;

use crate::compress::{Compressor, Identity};
use crate::error::Result;
use crate::experiment::config::Experiment;
use crate::experiment::fit::{FitKey, Fitted};
use crate::experiment::plan::Plan;
use crate::output::results::PointResult;
use crate::point::{Method, Mode, Point};
use crate::simulation::closed_loop::{DataSet, Link};
use crate::simulation::metrics::PointMetrics;
use crate::system::System;

/// What a point is evaluated with: the experiment, its system, the fitted
/// compressors, and where the point's test streams come from.
pub struct Evaluator<'a> {
    /// The experiment.
    pub exp: &'a Experiment,
    /// Its plant, controller and sensors.
    pub system: &'a System,
    /// The compressors fitted for this run.
    pub fitted: &'a Fitted,
    /// The run plan (point identities, for per-point seeds).
    pub plan: &'a Plan,
}

impl Evaluator<'_> {
    /// The master seed of a point's test streams: the run seed (common
    /// random numbers, the default) or the point's own seed
    /// (`[simulation] common_noise = false`).
    pub fn seed(&self, point: &Point, greedy: bool) -> u64 {
        if self.exp.simulation().common_noise {
            self.exp.seed()
        } else {
            self.plan.point_seed(self.exp.seed(), point, greedy)
        }
    }

    /// Evaluates one point on the test rounds (`greedy`: found by a greedy
    /// search, which changes its identity and, without common noise, its
    /// seed). A sensor allocated 0 dims sends nothing: it is left out of the
    /// filter's measurement model, and its recon MSE is empty.
    pub fn evaluate(&self, point: &Point, greedy: bool) -> Result<PointResult> {
        let (exp, system) = (self.exp, self.system);
        let started = Instant::now();
        let identities: Vec<Identity> = point.obs_dims.iter().map(|&o| Identity::new(o)).collect();
        let sends = |s: usize| point.comp_dims[s] > 0;
        let designed = match point.method {
            Method::Task => system.task_encoders(exp, point)?,
            _ => Vec::new(),
        };
        let compressors: Vec<&dyn Compressor> = (0..point.obs_dims.len())
            .map(|s| match point.method {
                Method::Task if sends(s) => {
                    designed[s].as_ref().expect("a sending sensor has an encoder") as &dyn Compressor
                }
                m if m.is_fitted() && sends(s) => {
                    let key = FitKey {
                        obs_dims: point.obs_dims.clone(),
                        sensor: s,
                        method: m,
                        comp_dim: point.comp_dims[s],
                    };
                    self.fitted[&key].as_ref()
                }
                _ => &identities[s] as &dyn Compressor,
            })
            .collect();
        let links: Vec<Link<'_>> = system
            .links(&point.obs_dims, &compressors)
            .into_iter()
            .filter(|l| sends(l.sensor_index))
            .collect();
        let active: Vec<usize> = links.iter().map(|l| l.sensor_index).collect();
        let active_obs: Vec<usize> = active.iter().map(|&s| point.obs_dims[s]).collect();
        let (mut metrics, outlook) = if point.mode == Mode::Predicted {
            let (m, o) = system.predict(exp, &links)?;
            (m, Some(o))
        } else {
            let seed = self.seed(point, greedy);
            let out = system.simulate_seeded(exp, links, DataSet::Test, point.mode, false, seed)?;
            let m = PointMetrics::from_rounds(
                &out.rounds,
                exp.simulation().steps,
                &active_obs,
                point.mode == Mode::Online,
            );
            (m, None)
        };
        let mut recon = vec![None; point.obs_dims.len()];
        for (i, &s) in active.iter().enumerate() {
            recon[s] = metrics.recon_mse[i];
        }
        metrics.recon_mse = recon;
        Ok(PointResult {
            point: point.clone(),
            metrics,
            seconds: started.elapsed().as_secs_f64(),
            best: Vec::new(),
            greedy,
            outlook,
        })
    }
}
