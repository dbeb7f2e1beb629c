//! [`System`], the model of one experiment built from its config: the
//! plant, the LQR controller and the sensors (Sec. IV-A and IV-B). The
//! loops it runs are [`crate::simulation::run`]'s.

use nalgebra::DMatrix;

use crate::base::error::{number, Error, Result};
use crate::config::Experiment;
use crate::model::kalman::{self, MeasurementModel};
use crate::model::lqr::Lqr;
use crate::model::sensor::Sensor;
use crate::model::Plant;

/// The plant, controller and sensors of an experiment.
pub struct System {
    /// The plant.
    pub plant: Plant,
    /// The LQR controller.
    pub lqr: Lqr,
    /// The sensors (C^s drawn from the seed or given).
    pub sensors: Vec<Sensor>,
}

impl System {
    /// Builds the system of `exp`: solves the control DARE and draws every C^s.
    pub fn build(exp: &Experiment) -> Result<Self> {
        let p = exp.plant();
        let plant = p.model();
        let lqr = Lqr::new(&plant, p.q_goal, p.r_goal).map_err(|e| {
            if p.explicit() {
                return Error::config(
                    &exp.source,
                    "plant.a",
                    format!(
                        "(A, B) is not stabilisable: the control Riccati equation has no solution (q_goal = {}, r_goal = {})",
                        number(p.q_goal),
                        number(p.r_goal)
                    ),
                );
            }
            // The double integrator is controllable for every dt and the
            // weights are positive, so a failed Riccati solve means values too
            // extreme for floating point: bad input, named by the most extreme.
            let dt = p.dt.unwrap_or(crate::config::RawPlant::DEFAULT_DT);
            let extreme = [("plant.dt", dt), ("plant.q_goal", p.q_goal), ("plant.r_goal", p.r_goal)]
                .into_iter()
                .max_by(|a, b| a.1.log10().abs().total_cmp(&b.1.log10().abs()))
                .expect("three candidates");
            Error::config(
                &exp.source,
                extreme.0,
                format!(
                    "{} is too extreme for the control Riccati equation with dt = {}, q_goal = {}, r_goal = {} ({e})",
                    number(extreme.1),
                    number(dt),
                    number(p.q_goal),
                    number(p.r_goal)
                ),
            )
        })?;
        let nx = plant.nx();
        let sensors: Vec<Sensor> = exp
            .sensors
            .iter()
            .enumerate()
            .map(|(i, s)| match (&s.array, &s.c) {
                (Some(a), _) => {
                    let xd = exp.x_desired();
                    Sensor::array(a.clone(), s.noise, [xd[0], xd[1]], nx)
                }
                (None, Some(rows)) => Sensor {
                    c: DMatrix::from_row_slice(s.obs_dim, nx, rows),
                    noise: s.noise,
                    array: None,
                },
                (None, None) => Sensor::draw(exp.seed(), i, s.obs_dim, nx, s.c_variance, s.noise),
            })
            .collect();
        let system = System { plant, lqr, sensors };
        if p.explicit() {
            // Detectable through every sensor's rows together: the filter
            // Riccati equation (Q = q I > 0) has a stabilising solution.
            let rows: Vec<usize> = system.sensors.iter().map(Sensor::rows).collect();
            if kalman::steady(&system.plant, &system.uncompressed_model(&rows)).is_err() {
                return Err(Error::config(
                    &exp.source,
                    "plant.a",
                    "(A, C) is not detectable through the sensors (every row of every sensor together): \
                     the filter Riccati equation has no solution",
                ));
            }
        }
        Ok(system)
    }

    /// The filter's measurement model of every sensor at `obs_dims[s]` rows,
    /// uncompressed: stacked C and block-diagonal R (the model
    /// [`crate::simulation::link::measurement_model`] gives identity links).
    pub fn uncompressed_model(&self, obs_dims: &[usize]) -> MeasurementModel {
        let m: usize = obs_dims.iter().sum();
        let nx = self.plant.nx();
        let mut c = DMatrix::<f64>::zeros(m, nx);
        let mut r = DMatrix::<f64>::zeros(m, m);
        let mut row = 0;
        for (s, &o) in self.sensors.iter().zip(obs_dims) {
            c.rows_mut(row, o).copy_from(&s.c_rows(o));
            r.view_mut((row, row), (o, o)).fill_diagonal(s.noise);
            row += o;
        }
        MeasurementModel {
            c,
            r,
            project: None,
            added: None,
        }
    }
}
