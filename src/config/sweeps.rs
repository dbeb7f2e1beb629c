//! Validation of the sweeps: methods, dims, bits and the budgeted
//! allocations.

#[allow(unused_imports)]
use super::*;

/// One `[sweep]`: its methods and modes, obs dims within every sensor's
/// drawn rows, and one allocation rule; `key` names its keys.
pub(super) fn validate_sweep(
    rw: &RawSweep,
    sensors: &[SensorSpec],
    raw: &RawConfig,
    key: &dyn Fn(&str) -> String,
    file: &str,
) -> Result<Sweep> {
    let sim = &raw.simulation;
    let err = |k: &str, msg: String| Error::config(file, key(k), msg);
    if rw.methods.is_empty() {
        return Err(err(
            "methods",
            "is empty: list at least one of uc, pca, ae, task".into(),
        ));
    }
    if rw.modes.is_empty() {
        return Err(err("modes", "is empty: list online, offline and/or predicted".into()));
    }
    if rw.modes.contains(&Mode::Predicted) && rw.methods.contains(&Method::Ae) {
        return Err(err(
            "modes",
            "predicted needs linear compressors (uc, pca, task): the autoencoder's loop is not linear-Gaussian".into(),
        ));
    }
    let obs_dims: Vec<Vec<usize>> = match &rw.obs_dims {
        None => vec![sensors.iter().map(|s| s.obs_dim).collect()],
        Some(list) => {
            if list.is_empty() {
                return Err(err("obs_dims", "is empty".into()));
            }
            let mut out = Vec::new();
            for &o in list {
                if o == 0 {
                    return Err(err("obs_dims", "observation dims must be at least 1".into()));
                }
                if let Some((si, s)) = sensors.iter().enumerate().find(|(_, s)| s.obs_dim < o) {
                    return Err(err(
                        "obs_dims",
                        format!(
                            "obs dim {o} exceeds sensors[{si}].obs_dim = {} (the rows of C drawn)",
                            s.obs_dim
                        ),
                    ));
                }
                out.push(vec![o; sensors.len()]);
            }
            out
        }
    };
    for (si, s) in sensors.iter().enumerate().filter(|(_, s)| s.array.is_some()) {
        if let Some(o) = obs_dims.iter().map(|v| v[si]).find(|&o| o != s.obs_dim) {
            return Err(err(
                "obs_dims",
                format!(
                    "obs dim {o} is not sensors[{si}]'s: an array sensor observes all its {} components",
                    s.obs_dim
                ),
            ));
        }
        let linear_only = [
            (
                "methods",
                rw.methods.contains(&Method::Task),
                "task (its encoder is designed from C)",
            ),
            (
                "methods",
                rw.methods.iter().any(|m| m.is_innovation()),
                "innovation (the rate program it is designed from is linear-Gaussian)",
            ),
            (
                "modes",
                rw.modes.contains(&Mode::Predicted),
                "predicted (the exact predictor is linear-Gaussian)",
            ),
            (
                "search",
                rw.search == Search::Predicted,
                "the predicted search (it runs the linear predictor)",
            ),
        ];
        if let Some((k, _, what)) = linear_only.iter().find(|(_, given, _)| *given) {
            return Err(err(
                k,
                format!("{what} needs linear sensors, but sensors[{si}] is an array"),
            ));
        }
    }
    let allocation = match &rw.budget_schedule {
        Some(schedule) => validate_schedule(rw, schedule, sensors, raw, (&obs_dims, file), &|k, m| err(k, m))?,
        None if !rw.policies.is_empty() => return Err(err("policies", "applies to budget_schedule only".into())),
        None if rw.lookahead.is_some() => return Err(err("lookahead", "applies to budget_schedule only".into())),
        None => validate_allocation(rw, &obs_dims, &|k, m| err(k, m))?,
    };
    let trained = rw.methods.iter().any(|m| matches!(m, Method::Pca | Method::Ae));
    if trained && sim.train_rounds * sim.steps < 2 {
        return Err(Error::config(
            file,
            "simulation.train_rounds",
            "fitting a compressor needs at least 2 training samples",
        ));
    }
    let bits = validate_bits(rw, sensors, raw, key, file)?;
    let (losses, delays, thresholds) = validate_sweep_channel(rw, raw, key, file)?;
    validate_cost_ratios(rw, sensors, raw, &|k, m| err(k, m))?;
    Ok(Sweep {
        methods: rw.methods.clone(),
        modes: rw.modes.clone(),
        obs_dims,
        allocation,
        bits,
        losses,
        delays,
        thresholds,
        cost_ratios: rw.cost_ratios.clone(),
    })
}

/// `[sweep] cost_ratios` and the innovation code's other needs: ratios
/// above 1, given exactly when the sweep has `innovation`; online only;
/// the Kalman filter; ideal links.
fn validate_cost_ratios(
    rw: &RawSweep,
    sensors: &[SensorSpec],
    raw: &RawConfig,
    err: &dyn Fn(&str, String) -> Error,
) -> Result<()> {
    let innovation = rw.methods.iter().any(|m| m.is_innovation());
    if !innovation {
        return match rw.cost_ratios.is_empty() {
            true => Ok(()),
            false => Err(err(
                "cost_ratios",
                "applies to methods innovation and innovation-per-sensor only".into(),
            )),
        };
    }
    if rw.cost_ratios.is_empty() {
        return Err(err(
            "cost_ratios",
            "is empty: method innovation is designed for target costs J / J_LQG, e.g. cost_ratios = [1.05, 1.10]"
                .into(),
        ));
    }
    if let Some(r) = rw.cost_ratios.iter().find(|r| !(r.is_finite() && **r > 1.0)) {
        return Err(err(
            "cost_ratios",
            format!("{r} must be a number above 1: at J_LQG itself (ratio 1) no finite rate suffices"),
        ));
    }
    if rw.modes.iter().any(|&m| m != Mode::Online) {
        return Err(err(
            "modes",
            "method innovation is simulated online only (modes = [\"online\"])".into(),
        ));
    }
    if raw.filter.kind == FilterKind::Ekf {
        return Err(err(
            "methods",
            "innovation needs the Kalman filter (filter.kind = \"kalman\"): its rate program is linear-Gaussian".into(),
        ));
    }
    let lossy = !raw.link.ideal()
        || sensors.iter().any(|s| s.loss.is_some())
        || !rw.losses.is_empty()
        || !rw.delays.is_empty()
        || !rw.thresholds.is_empty();
    if lossy {
        return Err(err(
            "methods",
            "innovation over links that lose, delay or trigger packets is not implemented: its coded stream needs every packet".into(),
        ));
    }
    if !rw.budgets.is_empty() || !rw.bit_budgets.is_empty() || rw.budget_schedule.is_some() {
        return Err(err(
            "methods",
            "innovation sends its coded innovation, not a split: list it in a sweep without budgets".into(),
        ));
    }
    Ok(())
}

/// A sweep's bits per sensor: one setting per `[sweep] bits` value (every
/// sensor alike), or the sensors' own; a single empty setting when links
/// are not quantised.
pub(super) fn validate_bits(
    rw: &RawSweep,
    sensors: &[SensorSpec],
    raw: &RawConfig,
    key: &dyn Fn(&str) -> String,
    file: &str,
) -> Result<Vec<Vec<u32>>> {
    let err = |k: &str, msg: String| Error::config(file, key(k), msg);
    let link = &raw.link;
    if !link.quantised() {
        if !rw.bits.is_empty() {
            return Err(unquantised(file, key("bits")));
        }
        return Ok(vec![Vec::new()]);
    }
    if raw.filter.model == crate::model::kalman::FilterModel::DistortionAware && rw.methods.contains(&Method::Ae) {
        return Err(Error::config(
            file,
            "link.quantizer",
            "the distortion-aware filter of a quantised autoencoder link is not implemented (its \
             quantisation noise would need the decoder's Jacobian): use [filter] model = \"nominal\"",
        ));
    }
    if rw.bits.is_empty() {
        return Ok(vec![sensors.iter().map(|s| s.bits.unwrap_or(link.bits)).collect()]);
    }
    if let Some(i) = raw.sensors.iter().position(|s| s.bits.is_some()) {
        return Err(err(
            "bits",
            format!("sweeps every sensor's bits, but sensors[{i}].bits sets its own: give one or the other"),
        ));
    }
    let mut out: Vec<Vec<u32>> = Vec::new();
    for &b in &rw.bits {
        check_bits(b, &|m| err("bits", m))?;
        let setting = vec![b; sensors.len()];
        if !out.contains(&setting) {
            out.push(setting);
        }
    }
    Ok(out)
}

/// The first budget of `budgets` that no split meets (0, or above the sum
/// of the obs dims, the least over the sweep's obs-dims settings), with
/// that sum.
pub(super) fn unmet_budget(budgets: &[usize], obs_dims: &[Vec<usize>]) -> Option<(usize, usize)> {
    let most = obs_dims.iter().map(|o| o.iter().sum::<usize>()).min().unwrap_or(0);
    budgets.iter().find(|&&r| r == 0 || r > most).map(|&r| (r, most))
}

/// Which of a sweep's fixed-budget allocation keys are given.
pub(super) fn allocation_keys(rw: &RawSweep) -> [(&'static str, bool); 4] {
    [
        ("comp_dims", !rw.comp_dims.is_empty()),
        ("allocations", !rw.allocations.is_empty()),
        ("budgets", !rw.budgets.is_empty()),
        ("bit_budgets", !rw.bit_budgets.is_empty()),
    ]
}

/// A sweep's allocation rule: one of `comp_dims` (every sensor alike),
/// `allocations` (explicit splits) and `budgets` (with their `search`).
pub(super) fn validate_allocation(
    rw: &RawSweep,
    obs_dims: &[Vec<usize>],
    err: &dyn Fn(&str, String) -> Error,
) -> Result<Allocation> {
    let given = allocation_keys(rw);
    let named: Vec<&str> = given.iter().filter(|g| g.1).map(|g| g.0).collect();
    if named.len() > 1 {
        return Err(err(
            named[1],
            format!(
                "give one of comp_dims, allocations, budgets and bit_budgets, not {}",
                named.join(" and ")
            ),
        ));
    }
    if !rw.bit_budgets.is_empty() {
        return validate_bit_budgets(rw, obs_dims, err);
    }
    if rw.search != Search::Exhaustive && rw.budgets.is_empty() {
        return Err(err("search", "applies to budgets only".into()));
    }
    if rw.search == Search::Predicted {
        if let Some(m) = rw
            .methods
            .iter()
            .find(|m| !matches!(m, Method::Pca | Method::Task | Method::Ae))
        {
            return Err(err(
                "search",
                format!(
                    "predicted drives the search by the predictor, which needs a compressor (pca, task, ae), not {}",
                    m.name()
                ),
            ));
        }
        if rw.methods.contains(&Method::Ae) && !rw.bits.is_empty() {
            return Err(err(
                "search",
                "predicted searches the autoencoder on unquantised links only (leave out bits)".into(),
            ));
        }
        if rw.modes.iter().any(|&m| m != Mode::Online) {
            return Err(err(
                "search",
                "predicted searches online loops only (modes = [\"online\"])".into(),
            ));
        }
    }
    if !rw.allocations.is_empty() {
        for a in &rw.allocations {
            check_split(a, obs_dims, &rw.methods, &|m| err("allocations", m))?;
        }
        return Ok(Allocation::Explicit(rw.allocations.clone()));
    }
    if !rw.budgets.is_empty() {
        if rw.methods.contains(&Method::Uc) {
            return Err(err(
                "budgets",
                "uc sends every dimension: list its splits under allocations instead".into(),
            ));
        }
        if let Some((r, most)) = unmet_budget(&rw.budgets, obs_dims) {
            return Err(err(
                "budgets",
                format!("no split meets budget {r}: it must be between 1 and the sum of the obs dims ({most})"),
            ));
        }
        return Ok(Allocation::Budgets(rw.budgets.clone(), rw.search, rw.budget_rule));
    }
    let compressing = rw.methods.iter().any(|m| !(*m == Method::Uc || m.is_innovation()));
    if compressing && rw.comp_dims.is_empty() {
        return Err(err(
            "comp_dims",
            "is empty: methods other than uc need comp_dims, allocations or budgets".into(),
        ));
    }
    for &k in &rw.comp_dims {
        if k == 0 {
            return Err(err("comp_dims", "compression dims must be at least 1".into()));
        }
        if let Some(o) = obs_dims.iter().flatten().find(|&&o| k > o) {
            return Err(err("comp_dims", format!("comp dim {k} exceeds obs dim {o}")));
        }
    }
    Ok(Allocation::Uniform(rw.comp_dims.clone()))
}
