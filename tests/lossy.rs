//! Links that lose and delay packets: the ideal link's rows unchanged, the
//! intermittent filter against its theory (the critical arrival
//! probability, the MARE bounds), common losses across schemes, late
//! packets used where they belong, and bad channel keys refused.

use crate::util::*;

/// A scalar unstable plant (a = 1.1, so the critical arrival probability
/// is 1 - 1/1.21), one sensor that sees the state.
const SCALAR: &str = r#"
name = "scalar"
seed = 3
[plant]
a = [[1.1]]
b = [[1.0]]
[[sensors]]
obs_dim = 1
c = [[1.0]]
noise = 0.5
[simulation]
train_rounds = 20
test_rounds = 400
steps = 400
[[sweep]]
methods = ["uc"]
losses = [0.3, 0.6, 0.9]
"#;

fn value(row: &Row, key: &str) -> f64 {
    row[key].parse().unwrap_or_else(|_| panic!("{key} = `{}`", row[key]))
}

#[test]
fn an_ideal_channel_in_the_sweep_gives_the_rows_of_no_channel() {
    let d = Dir::new();
    d.create("small.toml", SMALL);
    let lossless = edit(
        SMALL,
        "comp_dims = [2, 4]",
        "comp_dims = [2, 4]\nlosses = [0.0]\ndelays = [0]",
    );
    d.create("ideal.toml", edit(&lossless, "name = \"small\"", "name = \"ideal\""));
    d.isac(&["run", "small.toml", "--out", "a"]).ok();
    d.isac(&["run", "ideal.toml", "--out", "a"]).ok();
    // Every field but the name and the check (which covers the name).
    let strip = |rows: Vec<String>, name: &str| -> Vec<String> {
        rows.iter()
            .map(|r| {
                r.replacen(&format!("{name},"), "", 1)
                    .rsplit_once(',')
                    .unwrap()
                    .0
                    .to_string()
            })
            .collect()
    };
    let (plain, swept) = (
        strip(d.rows("a/small.csv"), "small"),
        strip(d.rows("a/ideal.csv"), "ideal"),
    );
    // The pca sweep's rows (the uc sweep has no channel lists): field for
    // field, point_id included.
    for row in plain.iter().filter(|r| r.contains(",pca,")) {
        assert!(swept.contains(row), "{row} not among\n{}", swept.join("\n"));
    }
    for r in d.csv("a/ideal.csv") {
        assert_eq!(
            (r["loss"].as_str(), r["delay"].as_str(), r["arrival_rate"].as_str()),
            ("", "", "")
        );
    }
    // A loss too rare to happen takes the round-by-round filter, which
    // agrees with the ideal link's shared gains to rounding.
    let rare = edit(SMALL, "comp_dims = [2, 4]", "comp_dims = [2, 4]\nlosses = [1e-12]");
    d.create("rare.toml", edit(&rare, "name = \"small\"", "name = \"rare\""));
    d.isac(&["run", "rare.toml", "--out", "a"]).ok();
    let (ideal, rare) = (d.csv("a/small.csv"), d.csv("a/rare.csv"));
    let online = |rows: &[Row], k: &str| -> Row {
        rows.iter()
            .find(|r| r["method"] == "pca" && r["mode"] == "online" && r["comp_dims"] == k)
            .cloned()
            .unwrap()
    };
    for k in ["2", "4"] {
        let (a, b) = (online(&ideal, k), online(&rare, k));
        assert_eq!(value(&b, "arrival_rate"), 1.0);
        for key in ["state_mse", "lqr_cost", "recon_mse"] {
            let (x, y) = (value(&a, key), value(&b, key));
            assert!((x - y).abs() <= 1e-12 * x.abs(), "k = {k}, {key}: {x} against {y}");
        }
    }
}

#[test]
fn the_simulated_error_lies_in_the_intermittent_filters_bounds_and_grows_below_the_critical_probability() {
    let d = Dir::new();
    d.create("scalar.toml", SCALAR);
    d.isac(&["predict", "scalar.toml", "--out", "p"]).ok();
    d.isac(&["run", "scalar.toml", "--out", "a"]).ok();
    d.create(
        "short.toml",
        edit(&edit(SCALAR, "steps = 400", "steps = 50"), "\"scalar\"", "\"short\""),
    );
    d.isac(&["run", "short.toml", "--out", "a"]).ok();
    let m = d.manifest("p/scalar_predicted.json");
    let rows = d.csv("a/scalar.csv");
    let short = d.csv("a/short.csv");
    let closed = 1.0 - 1.0 / 1.21;
    for (i, row) in rows.iter().enumerate() {
        let b = intermittent(&m, i).expect("a lossy predicted point has bounds");
        assert!((b.critical_lower - closed).abs() < 1e-12, "{b:?}");
        assert!(
            (b.critical_upper - closed).abs() < 2e-3,
            "C is invertible: the bounds meet ({b:?})"
        );
        let loss = value(row, "loss");
        // The packets used: the loss rate, each scheme's own within 3 standard errors.
        let rate = value(row, "arrival_rate");
        let sent = 400.0 * 400.0;
        assert!(
            (rate - (1.0 - loss)).abs() < 3.0 * (loss * (1.0 - loss) / sent).sqrt(),
            "{row:?}"
        );
        let (l2, se) = (value(row, "state_mse"), value(row, "state_mse_se"));
        let arrival = 1.0 - loss;
        if arrival > b.critical_upper {
            let (lo, hi) = (b.state_mse_lower.unwrap(), b.state_mse_upper.unwrap());
            assert!(
                l2 + 3.0 * se >= lo && l2 - 3.0 * se <= hi,
                "loss {loss}: {l2} ± {se} not in [{lo}, {hi}]"
            );
            // Above the critical probability the median settles with the horizon ...
            let grown = value(row, "state_mse_median") / value(&short[i], "state_mse_median");
            assert!(
                grown < 1.5,
                "loss {loss}: the median grew {grown}x from 50 to 400 steps"
            );
        } else {
            // ... below it, it grows (the expected covariance has no bound).
            assert_eq!(b.state_mse_upper, None);
            let grown = value(row, "state_mse_median") / value(&short[i], "state_mse_median");
            assert!(
                grown > 3.0,
                "loss {loss}: the median grew only {grown}x from 50 to 400 steps"
            );
        }
    }
}

#[test]
fn schemes_at_one_loss_see_the_same_losses_and_late_packets_cost_with_their_delay() {
    let d = Dir::new();
    let text = edit(
        SMALL,
        "comp_dims = [2, 4]",
        "comp_dims = [2, 4]\nlosses = [0.25]\ndelays = [0, 1, 2, 3]",
    );
    d.create(
        "late.toml",
        edit(
            &text,
            "methods = [\"uc\"]\nobs_dims = [2, 8]",
            "methods = [\"uc\"]\nobs_dims = [8]\nlosses = [0.25]\ndelays = [0, 1, 2, 3]",
        ),
    );
    d.isac(&["run", "late.toml", "--out", "a"]).ok();
    let rows = d.csv("a/small.csv");
    let steps = 60.0;
    for delay in 0..4 {
        let at: Vec<&Row> = rows
            .iter()
            .filter(|r| r["mode"] == "online" && r["delay"] == delay.to_string())
            .collect();
        assert_eq!(at.len(), 3, "uc and pca at k = 2, 4");
        // Common random numbers: every scheme's packets are lost alike.
        assert!(at.iter().all(|r| r["arrival_rate"] == at[0]["arrival_rate"]), "{at:?}");
        // A packet arrives if it is not lost and not later than the horizon.
        let rate = value(at[0], "arrival_rate");
        assert!(rate <= (steps - delay as f64) / steps && rate > 0.6, "{rate}");
    }
    // The later the packets, the larger the estimation error.
    let l2 = |delay: usize| {
        rows.iter()
            .find(|r| r["method"] == "uc" && r["delay"] == delay.to_string())
            .map(|r| value(r, "state_mse"))
            .unwrap()
    };
    assert!(
        l2(0) < l2(1) && l2(1) < l2(2) && l2(2) < l2(3),
        "{:?}",
        (0..4).map(l2).collect::<Vec<_>>()
    );
}

#[test]
fn bad_channel_keys_are_one_line_errors_naming_the_key() {
    let d = Dir::new();
    d.create("out/small.csv", "precious");
    let link = |extra: &str| format!("{SMALL}\n[link]\n{extra}\n");
    let cases: Vec<(&str, String, &str)> = vec![
        ("loss of 1", link("loss = 1.0"), "link.loss"),
        ("negative loss", link("loss = -0.1"), "link.loss"),
        ("sensor loss", edit(SMALL, "obs_dim = 8", "obs_dim = 8\nloss = 1.5"), "sensors[0].loss"),
        ("swept loss", edit(SMALL, "comp_dims = [2, 4]", "comp_dims = [2, 4]\nlosses = [0.2, 1.2]"), "sweep[1].losses"),
        ("negative delay", link("delay = -1"), "link.delay"),
        ("delay beyond the horizon", link("delay = 60"), "link.delay"),
        ("swept delay", edit(SMALL, "comp_dims = [2, 4]", "comp_dims = [2, 4]\ndelays = [-2]"), "sweep[1].delays"),
        (
            "delay probabilities",
            link("delay = { max = 2, probabilities = [0.5, 0.2] }"),
            "link.delay.probabilities",
        ),
        (
            "delay sum",
            link("delay = { max = 1, probabilities = [0.5, 0.2] }"),
            "link.delay.probabilities",
        ),
        ("bursty without its chain", link("loss_model = \"gilbert-elliott\""), "link.gilbert_elliott"),
        (
            "absorbing state",
            link("loss_model = \"gilbert-elliott\"\ngilbert_elliott = { stay_good = 1.0, stay_bad = 0.5 }"),
            "link.gilbert_elliott.stay_good",
        ),
        (
            "loss probability of a state",
            link("loss_model = \"gilbert-elliott\"\ngilbert_elliott = { stay_good = 0.9, stay_bad = 0.5, loss_bad = 2.0 }"),
            "link.gilbert_elliott.loss_bad",
        ),
        (
            "chain without its model",
            link("gilbert_elliott = { stay_good = 0.9, stay_bad = 0.5 }"),
            "link.gilbert_elliott",
        ),
        (
            "bursty and a loss",
            link("loss = 0.2\nloss_model = \"gilbert-elliott\"\ngilbert_elliott = { stay_good = 0.9, stay_bad = 0.5 }"),
            "link.loss",
        ),
        ("a trigger without a threshold", link("trigger = { kind = \"innovation\" }"), "link.trigger.threshold"),
        ("a trigger's threshold", link("trigger = { kind = \"innovation\", threshold = -1 }"), "link.trigger.threshold"),
        ("an unknown trigger", link("trigger = { kind = \"clock\", threshold = 1 }"), "trigger"),
        (
            "a trigger behind a lossy link",
            link("loss = 0.1\ntrigger = { kind = \"innovation\", threshold = 1 }"),
            "link.trigger",
        ),
        (
            "a trigger offline",
            edit(SMALL, "comp_dims = [2, 4]", "comp_dims = [2, 4]\nthresholds = [1.0]"),
            "sweep[1].modes",
        ),
    ];
    assert_refused(&d, "small", cases);
}

#[test]
fn event_triggered_sending_sends_at_the_rate_its_threshold_gives_and_costs_with_it() {
    // UC of 8 rows: under the Gaussian approximation of the prior the
    // whitened innovation's 8 components are independent standard
    // normals, so a step sends with probability 1 - (1 - 2 Q(d))^8 (Wu et
    // al., IEEE TAC 2013).
    let d = Dir::new();
    let text = edit(
        SMALL,
        "methods = [\"uc\"]\nobs_dims = [2, 8]",
        "methods = [\"uc\"]\nobs_dims = [8]\nthresholds = [1.0, 1.5, 2.0]",
    );
    d.create("small.toml", edit(&text, "test_rounds = 30", "test_rounds = 300"));
    d.isac(&["run", "small.toml", "--out", "a"]).ok();
    let rows = d.csv("a/small.csv");
    let uc: Vec<&Row> = rows.iter().filter(|r| r["method"] == "uc").collect();
    assert_eq!(uc.len(), 3);
    let mut last = (1.0, 0.0);
    for r in &uc {
        let threshold = value(r, "threshold");
        // erf(d / sqrt 2) by its series, to 1e-12 for d <= 3.
        let x = threshold / std::f64::consts::SQRT_2;
        let mut term = x;
        let mut erf = 0.0;
        for n in 0..60 {
            erf += term / (2 * n + 1) as f64;
            term *= -x * x / (n + 1) as f64;
        }
        erf *= 2.0 / std::f64::consts::PI.sqrt();
        let predicted = 1.0 - erf.powi(8);
        let tx = value(r, "tx_rate");
        assert!(
            (tx - predicted).abs() < 0.05,
            "threshold {threshold}: sends {tx}, predicted {predicted}"
        );
        // Every packet sent arrives (no loss), and the rarer the sending,
        // the larger the error.
        assert_eq!(value(r, "arrival_rate"), 1.0);
        let l2 = value(r, "state_mse");
        assert!(tx < last.0 && l2 > last.1, "{r:?}");
        last = (tx, l2);
    }
}

#[test]
fn the_ekf_of_an_array_node_and_the_distortion_aware_filter_run_behind_lossy_links() {
    let array = edit(ARRAY, "comp_dims = [1, 8]", "comp_dims = [8]\nlosses = [0.0, 0.3]");
    let aware = edit(
        &edit(
            SMALL,
            "[simulation]",
            "[filter]\nmodel = \"distortion-aware\"\n[simulation]",
        ),
        "comp_dims = [2, 4]",
        "comp_dims = [2, 4]\nlosses = [0.0, 0.3]",
    );
    let d = Dir::new();
    for (name, text) in [("array", array), ("small", aware)] {
        d.create(&format!("{name}.toml"), text.as_str());
        d.isac(&["run", &format!("{name}.toml"), "--out", "a"]).ok();
        for r in d.csv(&format!("a/{name}.csv")).iter().filter(|r| r["loss"] == "0.3") {
            let ideal = d
                .csv(&format!("a/{name}.csv"))
                .into_iter()
                .find(|i| {
                    i["loss"].is_empty()
                        && i["method"] == r["method"]
                        && i["comp_dims"] == r["comp_dims"]
                        && i["mode"] == r["mode"]
                })
                .unwrap();
            let rate = value(r, "arrival_rate");
            assert!((rate - 0.7).abs() < 0.05, "{name}: {r:?}");
            assert!(
                value(r, "state_mse") > value(&ideal, "state_mse"),
                "{name}: {r:?} against {ideal:?}"
            );
        }
    }
}

#[test]
fn a_triggered_quantised_link_counts_the_bits_of_the_steps_it_sends() {
    let d = Dir::new();
    let text = format!(
        "{}\n[link]\nquantizer = \"dithered\"\nbits = 4\n",
        edit(
            &edit(SMALL, "modes = [\"online\", \"offline\"]\n", ""),
            "comp_dims = [2, 4]",
            "comp_dims = [4]\nthresholds = [1.0, 2.0]",
        )
    );
    d.create("small.toml", text.as_str());
    d.isac(&["run", "small.toml", "--out", "a"]).ok();
    let rows: Vec<Row> = d
        .csv("a/small.csv")
        .into_iter()
        .filter(|r| r["method"] == "pca")
        .collect();
    assert_eq!(rows.len(), 2);
    for r in &rows {
        let (tx, fixed, entropy) = (
            value(r, "tx_rate"),
            value(r, "bits_per_step"),
            value(r, "entropy_bits_per_step"),
        );
        assert_eq!(fixed, 16.0, "4 components at 4 bits when a step sends");
        // The entropy of the symbols sent, at most their fixed rate, times
        // the share of steps sent.
        assert!(entropy > 0.0 && entropy <= fixed * tx + 1e-9, "{r:?}");
    }
    assert!(value(&rows[1], "tx_rate") < value(&rows[0], "tx_rate"));
}
