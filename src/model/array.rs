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

/// Targets per block of [`ArraySensor::observe_block`]: one AVX-512 vector of `f64`.
pub const BLOCK: usize = 8;

/// sin x and cos x by the C library's `sincos`, one call with the bits of
/// its `sin` and `cos` (which [`f64::sin_cos`] calls one after the other).
#[cfg(all(target_os = "linux", target_env = "gnu"))]
pub fn sincos(x: f64) -> (f64, f64) {
    extern "C" {
        fn sincos(x: f64, sin: *mut f64, cos: *mut f64);
    }
    let (mut s, mut c) = (0.0, 0.0);
    // SAFETY: glibc's sincos writes one f64 through each pointer, both valid.
    unsafe { sincos(x, &mut s, &mut c) };
    (s, c)
}

/// sin x and cos x ([`f64::sin_cos`]) where the C library is not glibc.
#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
pub fn sincos(x: f64) -> (f64, f64) {
    x.sin_cos()
}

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
        }
    }

    /// The amplitude g(r).
    fn gain(&self, r: f64) -> f64 {
        let q = self.reference_distance / r;
        self.amplitude * q * q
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
    /// `jac`, each when given ([`ArraySensor::observe_block`] of one target).
    fn entries(&self, p: [f64; 2], mut h: Option<&mut [f64]>, mut jac: Option<&mut [f64]>) {
        let with_jacobian = jac.is_some();
        let mut emit = |c: usize, v: &[f64; BLOCK], d: &[[f64; BLOCK]; 2]| {
            if let Some(h) = h.as_deref_mut() {
                h[c] = v[0];
            }
            if let Some(out) = jac.as_deref_mut() {
                out[2 * c] = d[0][0];
                out[2 * c + 1] = d[1][0];
            }
        };
        if with_jacobian {
            self.observe_block::<true>(&[p[0]], &[p[1]], &mut emit);
        } else {
            self.observe_block::<false>(&[p[0]], &[p[1]], &mut emit);
        }
    }

    /// [`ArraySensor::observe_block`] over any number of targets, block
    /// after block of [`BLOCK`]: `emit(lanes, c, v, d)` receives component c
    /// of the targets `lanes` (`v[l]`, `d[i][l]` for target `lanes.start + l`).
    #[inline(always)]
    pub fn observe_lanes<const JAC: bool>(
        &self,
        px: &[f64],
        py: &[f64],
        mut emit: impl FnMut(std::ops::Range<usize>, usize, &[f64; BLOCK], &[[f64; BLOCK]; 2]),
    ) {
        let n = px.len();
        for j0 in (0..n).step_by(BLOCK) {
            let lanes = j0..n.min(j0 + BLOCK);
            self.observe_block::<JAC>(&px[lanes.clone()], &py[lanes.clone()], |c, v, d| {
                emit(lanes.clone(), c, v, d)
            });
        }
    }

    /// h and, with `JAC`, its Jacobian for up to [`BLOCK`] targets at once,
    /// target l at (`px[l]`, `py[l]`): `emit(c, v, d)` receives component c
    /// of every target (`v[l]`) and its derivatives by px and py (`d[0][l]`,
    /// `d[1][l]`; zeros without `JAC`). Each target's values are computed
    /// by the same operations in the same order as one target's, so they
    /// are the same to the bit; the element-wise work runs as vectors and
    /// the C library's `sincos` per target.
    #[inline(always)]
    pub fn observe_block<const JAC: bool>(
        &self,
        px: &[f64],
        py: &[f64],
        mut emit: impl FnMut(usize, &[f64; BLOCK], &[[f64; BLOCK]; 2]),
    ) {
        let len = px.len();
        assert!(
            (1..=BLOCK).contains(&len) && py.len() == len,
            "array: 1..={BLOCK} targets per block"
        );
        // Lanes past `len` repeat the last target (finite values, never emitted as theirs).
        let lane = |v: &[f64], l: usize| v[l.min(len - 1)];
        let (n0, n1) = (self.node[0], self.node[1]);
        let d0: [f64; BLOCK] = std::array::from_fn(|l| lane(px, l) - n0);
        let d1: [f64; BLOCK] = std::array::from_fn(|l| lane(py, l) - n1);
        let mut r = [0.0; BLOCK];
        for l in 0..len {
            r[l] = d0[l].hypot(d1[l]);
        }
        for l in len..BLOCK {
            r[l] = r[len - 1];
        }
        let b = self.boresight;
        let u0: [f64; BLOCK] = std::array::from_fn(|l| d0[l] / r[l]);
        let u1: [f64; BLOCK] = std::array::from_fn(|l| d1[l] / r[l]);
        let s: [f64; BLOCK] = std::array::from_fn(|l| b[0] * u1[l] - b[1] * u0[l]);
        let amp: [f64; BLOCK] = std::array::from_fn(|l| self.gain(r[l]));
        // ds/dp = (b_perp - s u) / r, b_perp = (-b_y, b_x); dg/dp = -2 g u / r.
        let ds: [[f64; BLOCK]; 2] = [
            std::array::from_fn(|l| (-b[1] - s[l] * u0[l]) / r[l]),
            std::array::from_fn(|l| (b[0] - s[l] * u1[l]) / r[l]),
        ];
        let dg: [[f64; BLOCK]; 2] = [
            std::array::from_fn(|l| -2.0 * amp[l] * u0[l] / r[l]),
            std::array::from_fn(|l| -2.0 * amp[l] * u1[l] / r[l]),
        ];
        let u = [u0, u1];
        let (mut sin, mut cos) = ([0.0; BLOCK], [0.0; BLOCK]);
        let (mut re, mut im) = ([0.0; BLOCK], [0.0; BLOCK]);
        let (mut d_re, mut d_im) = ([[0.0; BLOCK]; 2], [[0.0; BLOCK]; 2]);
        for n in 0..self.antennas {
            for m in 0..self.subcarriers {
                let (nf, mf) = (n as f64, m as f64);
                // The phase of entry (n, m): 2 pi (d n s - m r / r_u).
                let phase: [f64; BLOCK] =
                    std::array::from_fn(|l| 2.0 * PI * (self.spacing * nf * s[l] - mf * r[l] / self.max_range));
                for l in 0..len {
                    (sin[l], cos[l]) = sincos(phase[l]);
                }
                for l in 0..BLOCK {
                    re[l] = amp[l] * cos[l];
                    im[l] = amp[l] * sin[l];
                }
                if JAC {
                    for i in 0..2 {
                        for l in 0..BLOCK {
                            let dpsi = 2.0 * PI * (self.spacing * nf * ds[i][l] - mf * u[i][l] / self.max_range);
                            d_re[i][l] = cos[l] * dg[i][l] - amp[l] * sin[l] * dpsi;
                            d_im[i][l] = sin[l] * dg[i][l] + amp[l] * cos[l] * dpsi;
                        }
                    }
                }
                let k = n * self.subcarriers + m;
                emit(2 * k, &re, &d_re);
                emit(2 * k + 1, &im, &d_im);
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

    /// The entries of one target by the formulas term by term, with the
    /// standard library's sine and cosine.
    fn reference(a: &ArraySensor, p: [f64; 2]) -> (Vec<f64>, Vec<f64>) {
        let o = a.obs_dim();
        let (mut h, mut jac) = (vec![0.0; o], vec![0.0; 2 * o]);
        let g = a.geometry(p);
        let amp = a.gain(g.r);
        let d = [p[0] - a.node[0], p[1] - a.node[1]];
        let (u, b) = ([d[0] / g.r, d[1] / g.r], a.boresight);
        let ds = [(-b[1] - g.s * u[0]) / g.r, (b[0] - g.s * u[1]) / g.r];
        let dg = [-2.0 * amp * u[0] / g.r, -2.0 * amp * u[1] / g.r];
        for n in 0..a.antennas {
            for m in 0..a.subcarriers {
                let psi = 2.0 * PI * (a.spacing * n as f64 * g.s - m as f64 * g.r / a.max_range);
                let (sin, cos) = (psi.sin(), psi.cos());
                let k = n * a.subcarriers + m;
                h[2 * k] = amp * cos;
                h[2 * k + 1] = amp * sin;
                for i in 0..2 {
                    let dpsi = 2.0 * PI * (a.spacing * n as f64 * ds[i] - m as f64 * u[i] / a.max_range);
                    jac[2 * (2 * k) + i] = cos * dg[i] - amp * sin * dpsi;
                    jac[2 * (2 * k + 1) + i] = sin * dg[i] + amp * cos * dpsi;
                }
            }
        }
        (h, jac)
    }

    #[test]
    fn a_block_of_targets_gives_each_the_bits_of_the_formulas_for_one() {
        let a = sensor();
        let o = a.obs_dim();
        let targets: Vec<[f64; 2]> = (0..13)
            .map(|i| [-9.0 + 1.37 * i as f64, 8.0 - 1.11 * i as f64])
            .collect();
        for len in [1, 5, BLOCK] {
            for block in targets.chunks(len) {
                let px: Vec<f64> = block.iter().map(|p| p[0]).collect();
                let py: Vec<f64> = block.iter().map(|p| p[1]).collect();
                let (mut h, mut jac) = (vec![0.0; o * block.len()], vec![0.0; 2 * o * block.len()]);
                a.observe_block::<true>(&px, &py, |c, v, d| {
                    for l in 0..block.len() {
                        h[l * o + c] = v[l];
                        jac[l * 2 * o + 2 * c] = d[0][l];
                        jac[l * 2 * o + 2 * c + 1] = d[1][l];
                    }
                });
                for (l, &p) in block.iter().enumerate() {
                    let (rh, rj) = reference(&a, p);
                    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(&h[l * o..(l + 1) * o]), bits(&rh), "h at {p:?}, block of {len}");
                    assert_eq!(
                        bits(&jac[l * 2 * o..(l + 1) * 2 * o]),
                        bits(&rj),
                        "jacobian at {p:?}, block of {len}"
                    );
                    let mut alone = vec![0.0; o];
                    a.observe(p, &mut alone);
                    assert_eq!(bits(&alone), bits(&rh), "observe at {p:?}");
                }
            }
        }
    }

    #[test]
    fn one_sincos_call_has_the_bits_of_sin_and_cos() {
        // Phases of every size the array produces and beyond (|x| up to 1e4).
        let mut x = 0.123_456_789_f64;
        for i in 0..200_000 {
            x = (x * 3.987_654_321 + 0.5).fract();
            let v = (x - 0.5) * [6.0, 60.0, 2e4][i % 3];
            let (s, c) = sincos(v);
            assert_eq!(
                (s.to_bits(), c.to_bits()),
                (v.sin().to_bits(), v.cos().to_bits()),
                "x = {v:e}"
            );
        }
    }
}
