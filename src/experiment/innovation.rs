//! The innovation code of a point (`method = "innovation"`): the rate
//! program of `isac bound` ([`crate::experiment::bound::LqgRate`]) solved at
//! the point's target cost J = ratio x J_LQG, and the code realising its
//! optimum over the experiment's horizon ([`crate::model::innovation`]).
//!
//! One encoder sees every sensor's observation (the centralised encoder of
//! the bound): its Kalman filter is the uncompressed loop's, and its
//! posterior x^_{t|t} is the source the code describes.

use nalgebra::DMatrix;

use crate::base::error::{Error, Result};
use crate::base::point::{Method, Point};
use crate::compress::{Compressor, Identity};
use crate::config::Experiment;
use crate::experiment::bound::LqgRate;
use crate::model::innovation::InnovationCode;
use crate::model::per_sensor_innovation::{SensorRows, Target};
use crate::simulation::link::Link;
use crate::system::System;

/// A point's design: the rate problem at its obs dims, and the code.
pub struct Design {
    /// The rate problem (J_LQG, the source, the error weight).
    pub rate: LqgRate,
    /// The code.
    pub code: InnovationCode,
}

/// The uncompressed links of `point`'s sensors (every sensor sends all its
/// rows to the one encoder), over `identities`.
pub fn links<'a>(system: &System, point: &Point, identities: &'a [Identity]) -> Vec<Link<'a>> {
    let refs: Vec<&dyn Compressor> = identities.iter().map(|c| c as &dyn Compressor).collect();
    system.links(&point.obs_dims, &refs)
}

/// The design of an innovation point of `exp`.
pub fn design(exp: &Experiment, system: &System, point: &Point, links: &[Link<'_>]) -> Result<Design> {
    let ratio = point
        .cost_ratio
        .ok_or_else(|| Error::Numerical(format!("{}: an innovation point needs a cost ratio", point.label())))?
        .get();
    let rate = LqgRate::of(system, &point.obs_dims)?;
    let code = if point.method == Method::InnovationPerSensor {
        // Each sensor's rows and noise, and the cost it is held to.
        let blocks: Vec<_> = system
            .sensors
            .iter()
            .zip(&point.obs_dims)
            .map(|(s, &o)| (s.c_rows(o), DMatrix::identity(o, o) * s.noise))
            .collect();
        let sensors: Vec<SensorRows> = blocks.iter().map(|(c, r)| SensorRows { c, r }).collect();
        let theta = system.lqr.error_weight(&system.plant);
        let target = Target {
            theta: &theta,
            j_lqg: rate.j_lqg,
            prior: &rate.prior,
            posterior: &rate.posterior,
            ratio,
        };
        let (sigma0, steps) = (exp.plant().initial_covariance, exp.simulation().steps);
        InnovationCode::per_sensor(&system.plant, &sensors, &target, sigma0, steps)?
    } else {
        let solution = rate.problem.min_bits((ratio - 1.0) * rate.j_lqg)?;
        let sources = system.innovation_sources(exp, links)?;
        InnovationCode::design(&rate.problem.a, &rate.problem.w, &solution.posterior, &sources)?
    };
    Ok(Design { rate, code })
}
