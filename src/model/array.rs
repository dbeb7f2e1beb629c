//! An ISAC sensor (`[[sensors]] kind = "array"`): a radar/communication node
//! that sees the plant's 2-D position through a uniform linear array of N
//! antennas and M OFDM subcarriers, the nonlinear sensing model the paper's
//! future work names (Sec. VI).
//!
//! The noiseless observation of the target at p is the real and imaginary
//! parts of g(r) a(theta) (x) b(tau):
//! - r = |p - node|, theta the bearing from the array's boresight (the
//!   direction from the node to the centre of the operating region),
//!   s = sin theta;
//! - steering a_n = exp(j 2 pi d n s), n = 0..N-1, with element spacing d
//!   in wavelengths (d = 1/2: a_n = exp(j pi n s));
//! - delay b_m = exp(-j 2 pi m df tau) with round-trip delay tau = 2r/c,
//!   written with the unambiguous range r_u = c / (2 df) as
//!   b_m = exp(-j 2 pi m r / r_u);
//! - amplitude g(r) = g_0 (r_0 / r)^2 (the radar equation: received power
//!   falls as r^-4), r_0 the node's distance to the region's centre.
//!
//! Component 2k is the real part and 2k + 1 the imaginary part of entry
//! k = n M + m. The observation is unambiguous on the operating region when
//! the region lies in front of the array (|theta| < 90 degrees: a linear
//! array cannot tell front from back), its bearings span less than one
//! grating-lobe period (d (s_max - s_min) < 1) and its ranges stay below r_u;
//! [`ArraySensor::check_region`] refuses a region that breaks one of these.

use std::f64::consts::PI;

/// One array node, its geometry validated.
#[derive(Clone, Debug, PartialEq)]
pub struct ArraySensor {
    /// Node position [px, py].
    pub node: [f64; 2],
    /// Unit boresight vector (node -> region centre).
    pub boresight: [f64; 2],
    /// Antennas N.
    pub antennas: usize,
    /// Subcarriers M.
    pub subcarriers: usize,
    /// Element spacing d, in wavelengths.
    pub spacing: f64,
    /// Unambiguous range r_u = c / (2 df), in position units.
    pub max_range: f64,
    /// Amplitude g_0 at the reference distance.
    pub amplitude: f64,
    /// Reference distance r_0 (the node's distance to the region's centre).
    pub reference_distance: f64,
}

/// The operating region: the box of positions the closed loop must be
/// observed in without ambiguity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Region {
    /// Lower corner [px, py].
    pub lo: [f64; 2],
    /// Upper corner [px, py].
    pub hi: [f64; 2],
}

impl Region {
    /// The box's centre.
    pub fn centre(&self) -> [f64; 2] {
        [(self.lo[0] + self.hi[0]) / 2.0, (self.lo[1] + self.hi[1]) / 2.0]
    }

    /// The four corners.
    pub fn corners(&self) -> [[f64; 2]; 4] {
        let (lo, hi) = (self.lo, self.hi);
        [[lo[0], lo[1]], [hi[0], lo[1]], [lo[0], hi[1]], [hi[0], hi[1]]]
    }

    /// True when `p` lies in the closed box.
    pub fn contains(&self, p: [f64; 2]) -> bool {
        (0..2).all(|i| self.lo[i] <= p[i] && p[i] <= self.hi[i])
    }
}

/// Range r, sin(bearing) s and cos(bearing) of `p` seen from the node.
struct Geometry {
    r: f64,
    s: f64,
    cos: f64,
    /// Unit vector from the node to p.
    u: [f64; 2],
}

impl ArraySensor {
    /// Observation dimension 2 N M.
    pub fn obs_dim(&self) -> usize {
        2 * self.antennas * self.subcarriers
    }

    fn geometry(&self, p: [f64; 2]) -> Geometry {
        let d = [p[0] - self.node[0], p[1] - self.node[1]];
        let r = d[0].hypot(d[1]);
        let u = [d[0] / r, d[1] / r];
        let b = self.boresight;
        Geometry {
            r,
            s: b[0] * u[1] - b[1] * u[0],
            cos: b[0] * u[0] + b[1] * u[1],
            u,
        }
    }

    /// The amplitude g(r).
    fn gain(&self, r: f64) -> f64 {
        let q = self.reference_distance / r;
        self.amplitude * q * q
    }

    /// The phase of entry (n, m): 2 pi (d n s - m r / r_u).
    fn phase(&self, n: usize, m: usize, g: &Geometry) -> f64 {
        2.0 * PI * (self.spacing * n as f64 * g.s - m as f64 * g.r / self.max_range)
    }

    /// The noiseless observation h(p) (`obs_dim` values) of the target at `p`.
    pub fn observe(&self, p: [f64; 2], out: &mut [f64]) {
        self.entries(p, Some(out), None);
    }

    /// The Jacobian dh/dp at `p` (`obs_dim x 2`, row-major: the derivatives
    /// of component i by px and py at `2i`, `2i + 1`); h does not depend on
    /// the velocity.
    pub fn jacobian(&self, p: [f64; 2], out: &mut [f64]) {
        self.entries(p, None, Some(out));
    }

    /// h(p) into `h` and its Jacobian into `jac` in one pass over the
    /// entries (the same values as [`ArraySensor::observe`] and
    /// [`ArraySensor::jacobian`]).
    pub fn observe_with_jacobian(&self, p: [f64; 2], h: &mut [f64], jac: &mut [f64]) {
        self.entries(p, Some(h), Some(jac));
    }

    /// One pass over the entries (n, m): h(p) into `h` and the Jacobian into
    /// `jac`, each when given.
    fn entries(&self, p: [f64; 2], mut h: Option<&mut [f64]>, mut jac: Option<&mut [f64]>) {
        let g = self.geometry(p);
        let amp = self.gain(g.r);
        let (u, b) = (g.u, self.boresight);
        // ds/dp = (b_perp - s u) / r, b_perp = (-b_y, b_x); dg/dp = -2 g u / r.
        let ds = [(-b[1] - g.s * u[0]) / g.r, (b[0] - g.s * u[1]) / g.r];
        let dg = [-2.0 * amp * u[0] / g.r, -2.0 * amp * u[1] / g.r];
        for n in 0..self.antennas {
            for m in 0..self.subcarriers {
                let (sin, cos) = self.phase(n, m, &g).sin_cos();
                let k = n * self.subcarriers + m;
                if let Some(h) = h.as_deref_mut() {
                    h[2 * k] = amp * cos;
                    h[2 * k + 1] = amp * sin;
                }
                if let Some(out) = jac.as_deref_mut() {
                    for i in 0..2 {
                        let dpsi = 2.0 * PI * (self.spacing * n as f64 * ds[i] - m as f64 * u[i] / self.max_range);
                        out[2 * (2 * k) + i] = cos * dg[i] - amp * sin * dpsi;
                        out[2 * (2 * k + 1) + i] = sin * dg[i] + amp * cos * dpsi;
                    }
                }
            }
        }
    }

    /// Checks that every position of `region` is seen without ambiguity;
    /// the error names the key at fault and says why.
    ///
    /// The box is convex and the node outside it, so the bearings and the
    /// largest range over the box are attained at its corners.
    pub fn check_region(&self, region: &Region) -> std::result::Result<(), (&'static str, String)> {
        if region.contains(self.node) {
            return Err((
                "position",
                format!(
                    "the node [{}, {}] is inside the operating region [{}, {}] x [{}, {}]",
                    self.node[0], self.node[1], region.lo[0], region.hi[0], region.lo[1], region.hi[1]
                ),
            ));
        }
        let corners: Vec<Geometry> = region.corners().iter().map(|&c| self.geometry(c)).collect();
        if let Some(g) = corners.iter().find(|g| g.cos <= 0.0) {
            return Err((
                "position",
                format!(
                    "part of the operating region is beside or behind the array (bearing {:.1} degrees): a linear array cannot tell front from back",
                    g.s.atan2(g.cos).to_degrees()
                ),
            ));
        }
        let (lo, hi) = corners.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), g| {
            (lo.min(g.s), hi.max(g.s))
        });
        if self.spacing * (hi - lo) >= 1.0 {
            return Err((
                "spacing",
                format!(
                    "{} wavelengths makes bearings ambiguous over the operating region (sin of the bearing spans {:.3}; spacing times that span must stay below 1)",
                    self.spacing,
                    hi - lo
                ),
            ));
        }
        let far = corners.iter().map(|g| g.r).fold(0.0, f64::max);
        if far >= self.max_range {
            return Err((
                "max_range",
                format!(
                    "{} is below the farthest range of the operating region ({far:.3}): ranges beyond it alias",
                    self.max_range
                ),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sensor() -> ArraySensor {
        ArraySensor {
            node: [0.5, -30.0],
            boresight: [0.0, 1.0],
            antennas: 4,
            subcarriers: 3,
            spacing: 0.5,
            max_range: 60.0,
            amplitude: 1.5,
            reference_distance: 30.0,
        }
    }

    #[test]
    fn the_jacobian_matches_central_finite_differences() {
        let a = sensor();
        let o = a.obs_dim();
        for p in [[0.0, 0.0], [3.0, -4.0], [-7.5, 6.0]] {
            let mut jac = vec![0.0; 2 * o];
            a.jacobian(p, &mut jac);
            let h = 1e-5;
            for i in 0..2 {
                let (mut plus, mut minus) = (p, p);
                plus[i] += h;
                minus[i] -= h;
                let (mut yp, mut ym) = (vec![0.0; o], vec![0.0; o]);
                a.observe(plus, &mut yp);
                a.observe(minus, &mut ym);
                for c in 0..o {
                    let fd = (yp[c] - ym[c]) / (2.0 * h);
                    let an = jac[2 * c + i];
                    assert!((fd - an).abs() < 1e-8, "p {p:?} comp {c} d/dp{i}: {an} vs {fd}");
                }
            }
        }
    }

    #[test]
    fn one_pass_gives_the_observation_and_the_jacobian_of_two() {
        let a = sensor();
        let o = a.obs_dim();
        let p = [1.5, -2.0];
        let (mut h, mut jac) = (vec![0.0; o], vec![0.0; 2 * o]);
        a.observe_with_jacobian(p, &mut h, &mut jac);
        let (mut h2, mut jac2) = (vec![0.0; o], vec![0.0; 2 * o]);
        a.observe(p, &mut h2);
        a.jacobian(p, &mut jac2);
        assert_eq!((h, jac), (h2, jac2));
    }

    #[test]
    fn the_observation_is_the_steering_times_the_delay_signature() {
        let a = sensor();
        let p = [2.0, 1.0];
        let mut y = vec![0.0; a.obs_dim()];
        a.observe(p, &mut y);
        let d: [f64; 2] = [p[0] - a.node[0], p[1] - a.node[1]];
        let r = d[0].hypot(d[1]);
        let s = -d[0] / r; // boresight (0, 1): s = b_x u_y - b_y u_x
        let g = 1.5 * (30.0 / r).powi(2);
        for n in 0..4 {
            for m in 0..3 {
                let psi = PI * n as f64 * s - 2.0 * PI * m as f64 * r / 60.0;
                let k = n * 3 + m;
                assert!((y[2 * k] - g * psi.cos()).abs() < 1e-12);
                assert!((y[2 * k + 1] - g * psi.sin()).abs() < 1e-12);
            }
        }
        // Magnitude of every entry is g(r): the amplitude law.
        assert!((y[0].hypot(y[1]) - g).abs() < 1e-12);
    }

    #[test]
    fn ambiguous_regions_are_refused() {
        let a = sensor();
        let ok = Region {
            lo: [-10.0, -10.0],
            hi: [10.0, 10.0],
        };
        a.check_region(&ok).unwrap();
        let inside = Region {
            lo: [-10.0, -40.0],
            hi: [10.0, 10.0],
        };
        assert_eq!(a.check_region(&inside).unwrap_err().0, "position");
        let beside = Region {
            lo: [-10.0, -35.0],
            hi: [-5.0, -25.0],
        };
        assert_eq!(a.check_region(&beside).unwrap_err().0, "position");
        let wide = ArraySensor {
            spacing: 2.0,
            ..a.clone()
        };
        assert_eq!(wide.check_region(&ok).unwrap_err().0, "spacing");
        let short = ArraySensor { max_range: 35.0, ..a };
        assert_eq!(short.check_region(&ok).unwrap_err().0, "max_range");
    }
}
