//! The array node's defaults, derived from the plant: the operating region
//! from the full-information LQR loop's stationary position spread.

#[allow(unused_imports)]
use super::*;

/// The operating region of an array with half-width `h`: the box around
/// x_0's and x_desired's positions, `h` either side.
pub(super) fn operating_region(plant: &RawPlant, h: f64) -> crate::model::array::Region {
    let (x0, xd) = (&plant.initial_state, &plant.x_desired);
    crate::model::array::Region {
        lo: [x0[0].min(xd[0]) - h, x0[1].min(xd[1]) - h],
        hi: [x0[0].max(xd[0]) + h, x0[1].max(xd[1]) + h],
    }
}

/// The largest position standard deviation of the full-information LQR
/// loop in its stationary state, Sigma = (A - BK) Sigma (A - BK)' + Q (by
/// doubling); `None` when the controller cannot be solved (the plant's
/// validation reports that).
pub(super) fn stationary_position_std(p: &RawPlant) -> Option<f64> {
    use crate::model::lqr::Lqr;
    let plant = p.model();
    let lqr = Lqr::new(&plant, p.q_goal, p.r_goal).ok()?;
    let mut ak = &plant.a - &plant.b * &lqr.k;
    let mut sigma = plant.q_matrix();
    for _ in 0..64 {
        let next = &sigma + &ak * &sigma * ak.transpose();
        let done = (&next - &sigma).norm() <= 1e-15 * next.norm();
        sigma = next;
        ak = &ak * &ak;
        if done {
            break;
        }
    }
    let v = sigma[(0, 0)].max(sigma[(1, 1)]);
    v.is_finite().then(|| v.sqrt())
}

/// `v` to 3 significant digits, rounded up when `up` (defaults a person reads).
pub(super) fn three_digits(v: f64, up: bool) -> f64 {
    let scale = 10f64.powi(2 - v.abs().log10().floor() as i32);
    let scaled = v * scale;
    (if up { scaled.ceil() } else { scaled.round() }) / scale
}

/// Fills in the defaults of an array sensor's keys (so the manifest records
/// them) and checks their ranges; refuses array keys on a linear sensor.
pub(super) fn resolve_array(
    rs: &mut RawSensor,
    plant: &RawPlant,
    key: &dyn Fn(&str) -> String,
    file: &str,
) -> Result<()> {
    let err = |k: &str, msg: String| Error::config(file, key(k), msg);
    if rs.kind == SensorKind::Linear {
        if let Some(k) = rs.array_keys().first() {
            return Err(err(
                k,
                format!("only an array sensor has `{k}`: set kind = \"array\" or remove it"),
            ));
        }
        return Ok(());
    }
    if rs.c.is_some() {
        return Err(err(
            "c",
            "an array sensor has no C: its observation is h(position) (remove c, or use kind = \"linear\")".into(),
        ));
    }
    if plant.explicit() {
        return Err(err(
            "kind",
            "an array sensor observes the double integrator's position: not available with plant.a and plant.b".into(),
        ));
    }
    for (k, v) in [("antennas", rs.antennas), ("subcarriers", rs.subcarriers)] {
        if let Some(v) = v {
            if !(1..=64).contains(&v) {
                return Err(err(k, format!("must be between 1 and 64, got {v}")));
            }
        }
    }
    for (k, v) in [
        ("spacing", rs.spacing),
        ("max_range", rs.max_range),
        ("amplitude", rs.amplitude),
        ("region", rs.region),
    ] {
        if let Some(v) = v {
            positive(file, &key(k), v)?;
        }
    }
    if let Some(p) = rs.position {
        if p.iter().any(|v| !v.is_finite()) {
            return Err(err("position", format!("expected 2 finite numbers, got {p:?}")));
        }
    }
    let (n, m) = (*rs.antennas.get_or_insert(4), *rs.subcarriers.get_or_insert(4));
    let dim = 2 * n * m;
    match rs.obs_dim {
        Some(o) if o != dim => {
            return Err(err(
                "obs_dim",
                format!("is {o}, but an array of {n} antennas and {m} subcarriers observes 2 x {n} x {m} = {dim} components (leave obs_dim out)"),
            ))
        }
        _ => rs.obs_dim = Some(dim),
    }
    rs.spacing.get_or_insert(0.5);
    rs.amplitude.get_or_insert(2.0);
    let h = match rs.region {
        Some(h) => h,
        None => {
            let std = stationary_position_std(plant).unwrap_or(1.0);
            *rs.region.insert(three_digits(5.0 * std, false))
        }
    };
    let region = operating_region(plant, h);
    let centre = region.centre();
    let half = (0..2).map(|i| (region.hi[i] - region.lo[i]) / 2.0).fold(0.0, f64::max);
    let node = *rs.position.get_or_insert([centre[0], centre[1] - 3.0 * half]);
    if rs.max_range.is_none() {
        let far = region
            .corners()
            .iter()
            .map(|c| (c[0] - node[0]).hypot(c[1] - node[1]))
            .fold(0.0, f64::max);
        rs.max_range = Some(three_digits(1.25 * far, true));
    }
    Ok(())
}

/// The validated array of a resolved array sensor: its geometry, and an
/// operating region it sees without ambiguity.
pub(super) fn array_sensor(
    rs: &RawSensor,
    plant: &RawPlant,
    key: &dyn Fn(&str) -> String,
    file: &str,
) -> Result<crate::model::array::ArraySensor> {
    let resolved = "resolved by resolve_array";
    let region = operating_region(plant, rs.region.expect(resolved));
    let node = rs.position.expect(resolved);
    let centre = region.centre();
    let to_centre = [centre[0] - node[0], centre[1] - node[1]];
    let distance = to_centre[0].hypot(to_centre[1]);
    let array = crate::model::array::ArraySensor {
        node,
        boresight: if distance > 0.0 {
            [to_centre[0] / distance, to_centre[1] / distance]
        } else {
            [0.0, 1.0]
        },
        antennas: rs.antennas.expect(resolved),
        subcarriers: rs.subcarriers.expect(resolved),
        spacing: rs.spacing.expect(resolved),
        max_range: rs.max_range.expect(resolved),
        amplitude: rs.amplitude.expect(resolved),
        reference_distance: distance,
    };
    array
        .check_region(&region)
        .map_err(|(k, msg)| Error::config(file, key(k), msg))?;
    Ok(array)
}
