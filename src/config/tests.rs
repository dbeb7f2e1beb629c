//! Parsing, overrides and validation of configs.

use super::*;

const BASE: &str = r#"
    [[sensors]]
    obs_dim = 20
    [sweep]
    methods = ["uc", "pca"]
    obs_dims = [20]
    comp_dims = [1, 2]
"#;

fn err_of(text: &str, overrides: &[&str]) -> String {
    let ov: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    parse(text, "x.toml", "x", &ov).unwrap_err().to_string()
}

#[test]
fn defaults_are_the_papers() {
    let e = parse(BASE, "x.toml", "x", &[]).unwrap();
    assert_eq!(e.name(), "x");
    assert_eq!(e.plant().dt, Some(0.1));
    assert_eq!(e.plant().q_goal, 0.1);
    assert_eq!(e.plant().r_goal, 1.0);
    assert_eq!(e.simulation().train_rounds, 1000);
    assert_eq!(e.simulation().steps, 200);
    assert_eq!(e.sensors[0].c_variance, 0.02);
    assert_eq!(e.sweeps[0].modes, vec![Mode::Online]);
}

#[test]
fn overrides_reach_nested_keys_and_lists() {
    let ov = [
        "plant.q_goal=1.0",
        "sensors.0.noise=10",
        "sweep.comp_dims=[3]",
        "name=other",
    ];
    let ov: Vec<String> = ov.iter().map(|s| s.to_string()).collect();
    let e = parse(BASE, "x.toml", "x", &ov).unwrap();
    assert_eq!(e.plant().q_goal, 1.0);
    assert_eq!(e.sensors[0].noise, 10.0);
    assert_eq!(e.sweeps[0].allocation, Allocation::Uniform(vec![3]));
    assert_eq!(e.name(), "other");
}

#[test]
fn errors_name_file_and_key() {
    let e = err_of(BASE, &["plant.q_goal=-1"]);
    assert!(e.starts_with("x.toml: plant.q_goal: must be a positive"), "{e}");
    let e = err_of(&BASE.replace("obs_dim = 20", "obs_dim = 20\nfoo = 1"), &[]);
    assert!(e.contains("sensors[0]") && e.contains("foo"), "{e}");
    let e = err_of(BASE, &["sweep.comp_dims=[25]"]);
    assert!(e.contains("sweep.comp_dims") && e.contains("exceeds"), "{e}");
    let e = err_of(BASE, &["sweep.obs_dims=[30]"]);
    assert!(e.contains("sweep.obs_dims"), "{e}");
    let e = err_of(BASE, &["sweep.methods=[\"zip\"]"]);
    assert!(e.contains("sweep.methods"), "{e}");
    let e = err_of("a = [", &[]);
    assert!(e.starts_with("x.toml: line 1"), "{e}");
    let e = err_of(BASE, &["plant.dt"]);
    assert!(e.starts_with("--set: plant.dt:"), "{e}");
    let e = err_of(BASE, &["autoencoder.validation_fraction=1.5"]);
    assert!(e.starts_with("x.toml: autoencoder.validation_fraction:"), "{e}");
    let e = err_of(BASE, &["autoencoder.epochs=0"]);
    assert!(e.starts_with("x.toml: autoencoder.epochs:"), "{e}");
    let e = err_of(BASE, &["sensors.3.noise=1"]);
    assert!(e.contains("out of range"), "{e}");
    for msg in [
        err_of("", &[]),
        err_of(BASE, &["plant.dt=0"]),
        err_of(BASE, &["simulation.steps=0"]),
    ] {
        assert!(!msg.contains('\n'), "{msg}");
    }
}

#[test]
fn plant_needs_positive_numbers_and_full_states() {
    let mut plant = RawPlant::default();
    assert!(validate_plant(&mut plant, "f").is_ok());
    assert_eq!((plant.dt, plant.x_desired.len()), (Some(0.1), 4), "defaults filled in");
    let e = validate_plant(
        &mut RawPlant {
            dt: Some(f64::INFINITY),
            ..RawPlant::default()
        },
        "f",
    )
    .unwrap_err();
    assert_eq!(e.to_string(), "f: plant.dt: must be a positive finite number, got inf");
    let mut short = RawPlant {
        x_desired: vec![0.0; 3],
        ..RawPlant::default()
    };
    assert!(validate_plant(&mut short, "f")
        .unwrap_err()
        .to_string()
        .starts_with("f: plant.x_desired: expected 4"));
}

#[test]
fn settings_need_counts_of_one_and_a_proper_validation_fraction() {
    let (s, ae) = (RawSimulation::default(), AeSettings::default());
    assert!(validate_settings(&s, &ae, "f").is_ok());
    let none = RawSimulation {
        test_rounds: 0,
        ..s.clone()
    };
    assert_eq!(
        validate_settings(&none, &ae, "f").unwrap_err().to_string(),
        "f: simulation.test_rounds: must be at least 1"
    );
    let all = AeSettings {
        validation_fraction: 1.0,
        ..ae.clone()
    };
    assert!(validate_settings(&s, &all, "f")
        .unwrap_err()
        .to_string()
        .contains("autoencoder.validation_fraction"));
    let zero_width = AeSettings {
        hidden: vec![8, 0],
        ..ae
    };
    assert!(validate_settings(&s, &zero_width, "f")
        .unwrap_err()
        .to_string()
        .contains("autoencoder.hidden"));
}

#[test]
fn sensors_check_their_rows_and_noise() {
    let key = |k: &str| format!("sensors[1].{k}");
    let raw: RawConfig = toml::from_str("").unwrap();
    let rs = RawSensor {
        obs_dim: Some(2),
        c: Some(vec![vec![1.0, 0.0, 0.0, 0.0], vec![0.0, 1.0, 0.0, 0.0]]),
        ..Default::default()
    };
    let spec = validate_sensor(&rs, &raw, &key, "f").unwrap();
    assert_eq!(spec.c.as_deref(), Some(&[1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0][..]));
    let short = RawSensor {
        c: Some(vec![vec![1.0; 4]]),
        ..rs.clone()
    };
    assert_eq!(
        validate_sensor(&short, &raw, &key, "f").unwrap_err().to_string(),
        "f: sensors[1].c: has 1 rows, obs_dim is 2"
    );
    let narrow = RawSensor {
        c: Some(vec![vec![1.0; 4], vec![1.0; 3]]),
        ..rs.clone()
    };
    assert!(validate_sensor(&narrow, &raw, &key, "f")
        .unwrap_err()
        .to_string()
        .contains("row 1 has 3 entries"));
    let silent = RawSensor { noise: 0.0, ..rs };
    assert!(validate_sensor(&silent, &raw, &key, "f")
        .unwrap_err()
        .to_string()
        .starts_with("f: sensors[1].noise:"));
}

fn sweep_of(text: &str) -> RawSweep {
    toml::from_str(text).unwrap()
}

#[test]
fn one_allocation_rule_per_sweep() {
    let obs = vec![vec![20, 20]];
    let err = |k: &str, m: String| Error::config("f", format!("sweep.{k}"), m);
    let uniform = sweep_of("methods = [\"pca\"]\ncomp_dims = [2, 4]");
    assert_eq!(
        validate_allocation(&uniform, &obs, &err).unwrap(),
        Allocation::Uniform(vec![2, 4])
    );
    let budgets = sweep_of("methods = [\"pca\"]\nbudgets = [3]\nsearch = \"greedy\"");
    assert_eq!(
        validate_allocation(&budgets, &obs, &err).unwrap(),
        Allocation::Budgets(vec![3], Search::Greedy, BudgetRule::AtMost)
    );
    let both = sweep_of("methods = [\"pca\"]\ncomp_dims = [2]\nbudgets = [3]");
    assert_eq!(
        validate_allocation(&both, &obs, &err).unwrap_err().to_string(),
        "f: sweep.budgets: give one of comp_dims, allocations, budgets and bit_budgets, not comp_dims and budgets"
    );
    let too_big = sweep_of("methods = [\"pca\"]\nbudgets = [41]");
    assert!(validate_allocation(&too_big, &obs, &err)
        .unwrap_err()
        .to_string()
        .contains("(40)"));
    let uc_budget = sweep_of("methods = [\"uc\"]\nbudgets = [3]");
    assert!(validate_allocation(&uc_budget, &obs, &err)
        .unwrap_err()
        .to_string()
        .contains("uc sends every"));
    let partial_uc = sweep_of("methods = [\"uc\"]\nallocations = [[20, 3]]");
    assert!(validate_allocation(&partial_uc, &obs, &err)
        .unwrap_err()
        .to_string()
        .contains("or nothing"));
    for (text, needle) in [
        (
            "methods = [\"ae\"]\nbudgets = [3]\nbits = [4]\nsearch = \"predicted\"",
            "the autoencoder on unquantised links only",
        ),
        (
            "methods = [\"pca\"]\nmodes = [\"offline\"]\nbudgets = [3]\nsearch = \"predicted\"",
            "online loops only",
        ),
    ] {
        let e = validate_allocation(&sweep_of(text), &obs, &err)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("f: sweep.search: ") && e.contains(needle), "{e}");
    }
    let stray_search = sweep_of("methods = [\"pca\"]\ncomp_dims = [2]\nsearch = \"greedy\"");
    assert_eq!(
        validate_allocation(&stray_search, &obs, &err).unwrap_err().to_string(),
        "f: sweep.search: applies to budgets only"
    );
}

#[test]
fn sweeps_check_modes_and_obs_dims_against_the_sensors() {
    let sensors = [validate_sensor(
        &RawSensor {
            obs_dim: Some(10),
            ..Default::default()
        },
        &toml::from_str("").unwrap(),
        &|k| format!("sensors[0].{k}"),
        "f",
    )
    .unwrap()];
    let sim: RawConfig = toml::from_str("").unwrap();
    let key = |k: &str| format!("sweep.{k}");
    let ok = sweep_of("methods = [\"uc\"]\nobs_dims = [2, 10]");
    assert_eq!(
        validate_sweep(&ok, &sensors, &sim, &key, "f").unwrap().obs_dims,
        vec![vec![2], vec![10]]
    );
    let over = sweep_of("methods = [\"uc\"]\nobs_dims = [11]");
    assert!(validate_sweep(&over, &sensors, &sim, &key, "f")
        .unwrap_err()
        .to_string()
        .contains("exceeds sensors[0].obs_dim = 10"));
    let ae_predicted = sweep_of("methods = [\"ae\"]\nmodes = [\"predicted\"]\ncomp_dims = [2]");
    assert!(validate_sweep(&ae_predicted, &sensors, &sim, &key, "f")
        .unwrap_err()
        .to_string()
        .starts_with("f: sweep.modes: predicted needs linear"));
}
