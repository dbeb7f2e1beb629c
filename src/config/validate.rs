//! Validation of a raw config into an [`Experiment`]: the name, the plant,
//! the simulation and autoencoder settings, the links and the sensors.

#[allow(unused_imports)]
use super::*;

pub(super) fn validate(mut raw: RawConfig, file: &str, default_name: &str, overrides: &[String]) -> Result<Experiment> {
    if raw.name.is_empty() {
        raw.name = default_name.to_string();
    }
    validate_name(&raw.name, file)?;
    validate_plant(&mut raw.plant, file)?;
    validate_settings(&raw.simulation, &raw.autoencoder, file)?;
    validate_link(&raw.link, file)?;
    if raw.autoencoder.quantizer_training.trains() && raw.link.unquantised() {
        return Err(Error::config(
            file,
            "autoencoder.quantizer_training",
            "trains with the link's quantiser, but links are not quantised: set [link] quantizer = \"uniform\" or \"dithered\"",
        ));
    }
    if raw.autoencoder.quantizer_training.trains() && raw.autoencoder.batch_size < 2 {
        return Err(Error::config(
            file,
            "autoencoder.batch_size",
            "must be at least 2 with quantizer_training (the link's step is set from each batch's spread)",
        ));
    }
    validate_snapshots(&raw, file)?;
    if raw.sensors.is_empty() {
        return Err(Error::config(
            file,
            "sensors",
            "no sensor: add at least one [[sensors]] table with obs_dim",
        ));
    }
    for (i, rs) in raw.sensors.iter_mut().enumerate() {
        resolve_array(rs, &raw.plant, &|k| format!("sensors[{i}].{k}"), file)?;
    }
    let sensors = raw
        .sensors
        .iter()
        .enumerate()
        .map(|(i, rs)| validate_sensor(rs, &raw, &|k| format!("sensors[{i}].{k}"), file))
        .collect::<Result<Vec<_>>>()?;
    if raw.sweep.is_empty() {
        return Err(Error::config(
            file,
            "sweep",
            "no sweep: add a [sweep] table with methods = [...]",
        ));
    }
    let channel = validate_channel(&raw, file)?;
    let multi = raw.sweep.len() > 1;
    let sweeps = raw
        .sweep
        .iter()
        .enumerate()
        .map(|(i, rw)| {
            let key = |k: &str| {
                if multi {
                    format!("sweep[{i}].{k}")
                } else {
                    format!("sweep.{k}")
                }
            };
            validate_sweep(rw, &sensors, &raw, &key, file)
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(Experiment {
        source: file.to_string(),
        raw,
        overrides: overrides.to_vec(),
        sensors,
        sweeps,
        channel,
    })
}

/// The experiment name becomes a file name: letters, digits, `-`, `_`, `.`.
pub(super) fn validate_name(name: &str, file: &str) -> Result<()> {
    if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c)) || name.starts_with('.')
    {
        return Err(Error::config(
            file,
            "name",
            format!("`{name}` is not a usable file name: use letters, digits, `-`, `_`, `.`"),
        ));
    }
    Ok(())
}

/// `[plant]`: the double integrator's dt or explicit A and B (square, N_x
/// rows, finite), positive weights and noise, states of N_x finite numbers
/// (zeros when left out). Fills in the defaults so the manifest records them.
pub(super) fn validate_plant(p: &mut RawPlant, file: &str) -> Result<()> {
    match (&p.a, &p.b) {
        (None, None) => {
            let dt = *p.dt.get_or_insert(RawPlant::DEFAULT_DT);
            positive(file, "plant.dt", dt)?;
            // B = [dt^2/2 I; dt I] must be finite.
            if !(dt * dt).is_finite() {
                return Err(Error::config(
                    file,
                    "plant.dt",
                    format!(
                        "{} is too large: dt^2/2 in B overflows (dt must be below 1e150)",
                        number(dt)
                    ),
                ));
            }
        }
        (Some(_), None) => {
            return Err(Error::config(
                file,
                "plant.b",
                "missing: plant.a needs plant.b (N_x rows of N_u numbers)",
            ))
        }
        (None, Some(_)) => {
            return Err(Error::config(
                file,
                "plant.a",
                "missing: plant.b needs plant.a (N_x rows of N_x numbers)",
            ))
        }
        (Some(a), Some(b)) => {
            if p.dt.is_some() {
                return Err(Error::config(
                    file,
                    "plant.dt",
                    "is the double integrator's sampling period: a plant given by plant.a and plant.b has none (remove it)",
                ));
            }
            let n = a.len();
            if n == 0 {
                return Err(Error::config(file, "plant.a", "is empty: give N_x rows of N_x numbers"));
            }
            if let Some((r, row)) = a.iter().enumerate().find(|(_, r)| r.len() != n) {
                return Err(Error::config(
                    file,
                    "plant.a",
                    format!("is not square: row {r} has {} entries, A has {n} rows", row.len()),
                ));
            }
            if b.len() != n {
                return Err(Error::config(
                    file,
                    "plant.b",
                    format!("has {} rows, A has {n} (B is N_x x N_u)", b.len()),
                ));
            }
            let nu = b[0].len();
            if nu == 0 {
                return Err(Error::config(
                    file,
                    "plant.b",
                    "has empty rows: give N_u >= 1 numbers per row",
                ));
            }
            if let Some((r, row)) = b.iter().enumerate().find(|(_, r)| r.len() != nu) {
                return Err(Error::config(
                    file,
                    "plant.b",
                    format!("row {r} has {} entries, row 0 has {nu}", row.len()),
                ));
            }
            for (key, m) in [("plant.a", a), ("plant.b", b)] {
                if m.iter().flatten().any(|v| !v.is_finite()) {
                    return Err(Error::config(file, key, "entries must be finite numbers"));
                }
            }
        }
    }
    positive(file, "plant.process_noise", p.process_noise)?;
    positive(file, "plant.q_goal", p.q_goal)?;
    positive(file, "plant.r_goal", p.r_goal)?;
    positive(file, "plant.initial_covariance", p.initial_covariance)?;
    let nx = p.nx();
    for (key, v) in [
        ("plant.initial_state", &mut p.initial_state),
        ("plant.x_desired", &mut p.x_desired),
    ] {
        if v.is_empty() {
            *v = vec![0.0; nx];
        }
        if v.len() != nx || v.iter().any(|x| !x.is_finite()) {
            return Err(Error::config(
                file,
                key,
                format!("expected {nx} finite numbers (N_x), got {v:?}"),
            ));
        }
    }
    Ok(())
}

/// `[simulation]` and `[autoencoder]`: counts of at least 1, positive rates,
/// a validation fraction strictly inside (0, 1).
pub(super) fn validate_settings(s: &RawSimulation, ae: &AeSettings, file: &str) -> Result<()> {
    for (key, v) in [
        ("simulation.train_rounds", s.train_rounds),
        ("simulation.test_rounds", s.test_rounds),
        ("simulation.selection_rounds", s.selection_rounds()),
        ("simulation.steps", s.steps),
        ("autoencoder.batch_size", ae.batch_size),
        ("autoencoder.epochs", ae.epochs),
        ("autoencoder.patience", ae.patience),
    ] {
        if v == 0 {
            return Err(Error::config(file, key, "must be at least 1"));
        }
    }
    positive(file, "simulation.divergence_bound", s.divergence_bound)?;
    if ae.hidden.contains(&0) {
        return Err(Error::config(file, "autoencoder.hidden", "widths must be at least 1"));
    }
    positive(file, "autoencoder.learning_rate", ae.learning_rate)?;
    if !(ae.weight_decay.is_finite() && ae.weight_decay >= 0.0) {
        return Err(Error::config(
            file,
            "autoencoder.weight_decay",
            format!("must be >= 0, got {}", ae.weight_decay),
        ));
    }
    if !(ae.validation_fraction > 0.0 && ae.validation_fraction < 1.0) {
        return Err(Error::config(
            file,
            "autoencoder.validation_fraction",
            format!("must be strictly between 0 and 1, got {}", ae.validation_fraction),
        ));
    }
    if !(ae.warmup_epochs.is_finite() && ae.warmup_epochs >= 0.0 && ae.warmup_epochs <= ae.epochs as f64) {
        return Err(Error::config(
            file,
            "autoencoder.warmup_epochs",
            format!("must be between 0 and epochs ({}), got {}", ae.epochs, ae.warmup_epochs),
        ));
    }
    Ok(())
}

/// `[autoencoder] snapshots`: ascending epochs within 1..=epochs, and only
/// where a snapshot's loop is the kept model's (unquantised links, the
/// nominal filter).
pub(super) fn validate_snapshots(raw: &RawConfig, file: &str) -> Result<()> {
    let (snaps, epochs) = (&raw.autoencoder.snapshots, raw.autoencoder.epochs);
    let err = |m: String| Err(Error::config(file, "autoencoder.snapshots", m));
    if let Some(&e) = snaps.iter().find(|&&e| e == 0 || e > epochs) {
        return err(format!("epochs count from 1 to epochs ({epochs}), got {e}"));
    }
    if let Some(w) = snaps.windows(2).find(|w| w[0] >= w[1]) {
        return err(format!("must be strictly ascending, got {} then {}", w[0], w[1]));
    }
    if !snaps.is_empty() && !raw.link.unquantised() {
        return err(
            "snapshots over a quantised link are not implemented (each would need its own latent spread)".into(),
        );
    }
    if !snaps.is_empty() && raw.filter.model == crate::model::kalman::FilterModel::DistortionAware {
        return err(
            "snapshots with the distortion-aware filter are not implemented (each would need its own error covariance)"
                .into(),
        );
    }
    Ok(())
}

/// `[link]`: bits within 1..=16, a positive range.
pub(super) fn validate_link(link: &RawLink, file: &str) -> Result<()> {
    check_bits(link.bits, &|m| Error::config(file, "link.bits", m))?;
    positive(file, "link.range", link.range)
}

/// Bits per component: 1 ..= [`MAX_BITS`].
pub(super) fn check_bits(bits: u32, err: &dyn Fn(String) -> Error) -> Result<()> {
    if (1..=MAX_BITS).contains(&bits) {
        Ok(())
    } else {
        Err(err(format!(
            "must be between 1 and {MAX_BITS} bits per component, got {bits}"
        )))
    }
}

/// The error of a bits key given while `[link]` transmits real numbers.
pub(super) fn unquantised(file: &str, key: String) -> Error {
    Error::config(
        file,
        key,
        "sets bits, but links are not quantised: set [link] quantizer = \"uniform\" or \"dithered\"",
    )
}

/// One `[[sensors]]` table; `key` names its keys (`sensors[i].noise`).
/// An array sensor's keys have been resolved by [`resolve_array`].
pub(super) fn validate_sensor(
    rs: &RawSensor,
    raw: &RawConfig,
    key: &dyn Fn(&str) -> String,
    file: &str,
) -> Result<SensorSpec> {
    let link = &raw.link;
    let err = |k: &str, msg: String| Error::config(file, key(k), msg);
    let obs_dim = rs.obs_dim.ok_or_else(|| {
        err(
            "obs_dim",
            "missing: a linear sensor needs the number of rows of C to draw".into(),
        )
    })?;
    if obs_dim == 0 {
        return Err(err("obs_dim", "must be at least 1".into()));
    }
    if let Some(b) = rs.bits {
        if !link.quantised() {
            return Err(unquantised(file, key("bits")));
        }
        check_bits(b, &|m| err("bits", m))?;
    }
    positive(file, &key("noise"), rs.noise)?;
    positive(file, &key("c_variance"), rs.c_variance)?;
    if let Some(p) = rs.loss {
        check_loss(file, &key("loss"), p)?;
    }
    let c = match &rs.c {
        None => None,
        Some(rows) => {
            if rows.len() != obs_dim {
                return Err(err("c", format!("has {} rows, obs_dim is {obs_dim}", rows.len())));
            }
            let nx = raw.plant.nx();
            if let Some((r, row)) = rows.iter().enumerate().find(|(_, r)| r.len() != nx) {
                return Err(err(
                    "c",
                    format!("row {r} has {} entries, expected N_x = {nx}", row.len()),
                ));
            }
            if rows.iter().flatten().any(|v| !v.is_finite()) {
                return Err(err("c", "entries must be finite".into()));
            }
            Some(rows.iter().flatten().copied().collect())
        }
    };
    let array = match rs.kind {
        SensorKind::Linear => None,
        SensorKind::Array => {
            if raw.filter.kind != FilterKind::Ekf {
                return Err(Error::config(
                    file,
                    "filter.kind",
                    format!(
                        "is \"kalman\", but {} is an array sensor, whose observation is nonlinear: set [filter] kind = \"ekf\"",
                        key("kind").trim_end_matches(".kind")
                    ),
                ));
            }
            Some(array_sensor(rs, &raw.plant, key, file)?)
        }
    };
    Ok(SensorSpec {
        bits: link.quantised().then(|| rs.bits.unwrap_or(link.bits)),
        obs_dim,
        noise: rs.noise,
        c_variance: rs.c_variance,
        c,
        array,
        loss: rs.loss,
    })
}

pub(super) fn positive(file: &str, key: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(Error::config(
            file,
            key,
            format!("must be a positive finite number, got {v}"),
        ))
    }
}
