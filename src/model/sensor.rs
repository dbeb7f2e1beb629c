//! Sensors: y_t^s = C^s x_t + w_t^s, w_t^s ~ N(0, r_s I) (eq. (2), Sec. IV-A),
//! or, for an array node, y_t^s = h^s(x_t) + w_t^s ([`crate::model::array`]).

use nalgebra::DMatrix;

use crate::model::array::ArraySensor;
use crate::random::streams::{self, Purpose};

/// One sensor: its full observation matrix and its noise variance.
///
/// `c` has as many rows as the largest observation dimension the sensor is
/// used at; a point with observation dimension o uses its first o rows, so
/// sweeps over o are nested.
#[derive(Clone, Debug)]
pub struct Sensor {
    /// Observation matrix C^s, `rows x N_x`.
    pub c: DMatrix<f64>,
    /// Noise variance r_s: R^s = r_s I.
    pub noise: f64,
    /// An array node: y = h(position) + w, and `c` is h's Jacobian at the
    /// target position (what a filter linearised there would use).
    pub array: Option<ArraySensor>,
}

impl Sensor {
    /// Draws C^s (`rows x nx`) with i.i.d. N(0, `variance`) entries (the
    /// paper: 1/50), row by row from the stream of sensor `index`, so its
    /// first o rows do not depend on how many rows are drawn.
    pub fn draw(seed: u64, index: usize, rows: usize, nx: usize, variance: f64, noise: f64) -> Self {
        let mut rng = streams::stream(seed, Purpose::ObservationMatrix, &[index as u64]);
        let mut row_major = vec![0.0; rows * nx];
        streams::fill_normal(&mut rng, variance.sqrt(), &mut row_major);
        Sensor {
            c: DMatrix::from_row_slice(rows, nx, &row_major),
            noise,
            array: None,
        }
    }

    /// An array node with noise variance `noise`, `c` its Jacobian at
    /// position `at` (the first two of the plant's `nx` states).
    pub fn array(array: ArraySensor, noise: f64, at: [f64; 2], nx: usize) -> Self {
        let o = array.obs_dim();
        let mut jac = vec![0.0; 2 * o];
        array.jacobian(at, &mut jac);
        let c = DMatrix::from_fn(o, nx, |r, k| if k < 2 { jac[2 * r + k] } else { 0.0 });
        Sensor {
            c,
            noise,
            array: Some(array),
        }
    }

    /// Number of rows drawn (the largest usable observation dimension).
    pub fn rows(&self) -> usize {
        self.c.nrows()
    }

    /// The first `obs_dim` rows of C^s.
    pub fn c_rows(&self, obs_dim: usize) -> DMatrix<f64> {
        self.c.rows(0, obs_dim).into_owned()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::NX;

    #[test]
    fn draws_are_nested_and_seeded() {
        let a = Sensor::draw(3, 0, 20, NX, 1.0 / 50.0, 1.0);
        let b = Sensor::draw(3, 0, 50, NX, 1.0 / 50.0, 1.0);
        assert_eq!(a.c, b.c_rows(20));
        let other = Sensor::draw(3, 1, 20, NX, 1.0 / 50.0, 1.0);
        assert_ne!(a.c, other.c);
        let var = b.c.iter().map(|v| v * v).sum::<f64>() / b.c.len() as f64;
        assert!((var - 0.02).abs() < 0.006, "entry variance {var}");
    }
}
