//! The innovation code (`method = "innovation"`): on a scalar plant its
//! coded rate against the rate bound's closed form, its simulated cost
//! against the cost it is designed for, the same for one encoder per
//! sensor (`innovation-per-sensor`), and bad input refused.

use isac::experiment::bound::BoundManifest;

use crate::util::*;

/// A scalar unstable plant (a = 1.2) seen by one noisy sensor, over a long
/// horizon (the stationary regime dominates the per-step averages).
const SCALAR: &str = r#"
name = "scalar"
seed = 5
[plant]
a = [[1.2]]
b = [[1.0]]
q_goal = 1.0
r_goal = 0.1
[[sensors]]
obs_dim = 1
c = [[1.0]]
noise = 0.5
[simulation]
train_rounds = 10
test_rounds = 200
steps = 2000
[[sweep]]
methods = ["uc"]
[[sweep]]
methods = ["innovation"]
cost_ratios = [1.05, 1.2, 1.5]
"#;

fn value(row: &Row, key: &str) -> f64 {
    row[key].parse().unwrap_or_else(|_| panic!("{key} = `{}`", row[key]))
}

#[test]
fn on_a_scalar_plant_the_code_comes_within_a_bit_of_the_closed_form_bound_at_its_designed_cost() {
    let d = Dir::new();
    d.create("scalar.toml", SCALAR);
    d.isac(&["run", "scalar.toml", "--out", "a", "-q"]).ok();
    d.isac(&["bound", "scalar.toml", "--out", "a", "-q"]).ok();
    let bound = BoundManifest::read(&d.join("a/scalar_bound.json")).unwrap();
    let curve = &bound.curves[0];
    let (j_lqg, theta) = (curve.j_lqg, curve.error_weight[0][0]);
    let source = curve.filter_prior[0][0] - curve.filter_posterior[0][0];
    let rows = d.csv("a/scalar.csv");
    let uc = rows.iter().find(|r| r["method"] == "uc").unwrap();
    let uc_cost = value(uc, "lqr_cost");
    let coded: Vec<&Row> = rows.iter().filter(|r| r["method"] == "innovation").collect();
    assert_eq!(coded.len(), 3);
    for r in coded {
        let ratio = value(r, "cost_ratio");
        // The cost reached, over the uncompressed loop's on the same rounds,
        // and the bound's closed form there: 1/2 log2(a^2 + W~ / P) at the
        // controller's error variance P = (J - J_LQG) / Theta.
        let reached = value(r, "lqr_cost") / uc_cost;
        let p = (reached - 1.0) * j_lqg / theta;
        let closed = 0.5 * (1.44 + source / p).log2();
        let bound_bits = value(r, "bound_bits_per_step");
        assert!(
            (bound_bits - closed).abs() < 1e-4 * closed.max(1.0),
            "ratio {ratio}: {bound_bits} vs {closed}"
        );
        let bits = value(r, "coded_bits_per_step");
        assert!(
            bits > closed - 0.02 && bits < closed + 1.0,
            "ratio {ratio}: {bits} coded bits per step against the bound {closed}"
        );
        // The cost it is designed for, J_LQG + tr(Theta P) = ratio J_LQG,
        // within 4 standard errors (dithered quantisation is exact in
        // second moments; the horizon's transient is short).
        let (cost, se) = (value(r, "lqr_cost"), value(r, "lqr_cost_se"));
        assert!(
            (cost - ratio * j_lqg).abs() < 4.0 * se,
            "ratio {ratio}: L3 {cost} +- {se} against {}",
            ratio * j_lqg
        );
        assert_eq!(r["bits"], "", "the code has no fixed bits per component");
    }
}

#[test]
fn one_encoder_per_sensor_reaches_its_designed_cost_above_the_centralised_bound() {
    // Two sensors of the scalar plant, each coding its own observation's
    // innovation against the fusion centre's prediction.
    let two = edit(
        SCALAR,
        "[simulation]",
        "[[sensors]]\nobs_dim = 1\nc = [[1.0]]\nnoise = 2.0\n[simulation]",
    )
    .replace("methods = [\"innovation\"]", "methods = [\"innovation-per-sensor\"]");
    let d = Dir::new();
    d.create("scalar.toml", &two);
    d.isac(&["run", "scalar.toml", "--out", "a", "-q"]).ok();
    d.isac(&["bound", "scalar.toml", "--out", "a", "-q"]).ok();
    let bound = BoundManifest::read(&d.join("a/scalar_bound.json")).unwrap();
    let j_lqg = bound.curves[0].j_lqg;
    let rows = d.csv("a/scalar.csv");
    let coded: Vec<&Row> = rows.iter().filter(|r| r["method"] == "innovation-per-sensor").collect();
    assert_eq!(coded.len(), 3);
    for r in coded {
        let ratio = value(r, "cost_ratio");
        let (cost, se) = (value(r, "lqr_cost"), value(r, "lqr_cost_se"));
        assert!(
            (cost - ratio * j_lqg).abs() < 4.0 * se,
            "ratio {ratio}: L3 {cost} +- {se} against {}",
            ratio * j_lqg
        );
        // No causal scheme goes below the bound at the cost it reaches.
        let (bits, bound_bits) = (value(r, "coded_bits_per_step"), value(r, "bound_bits_per_step"));
        assert!(
            bits > bound_bits,
            "ratio {ratio}: {bits} coded against the bound {bound_bits}"
        );
    }
}

#[test]
fn bad_innovation_input_is_a_one_line_error_naming_the_key() {
    let d = Dir::new();
    d.create("out/scalar.csv", "precious");
    let ratios = |list: &str| {
        edit(
            SCALAR,
            "cost_ratios = [1.05, 1.2, 1.5]",
            &format!("cost_ratios = {list}"),
        )
    };
    let cases: Vec<(&str, String, &str)> = vec![
        ("a cost ratio of 1", ratios("[1.0]"), "sweep[1].cost_ratios"),
        ("a cost ratio below 1", ratios("[1.05, 0.9]"), "sweep[1].cost_ratios"),
        (
            "no cost ratios",
            edit(SCALAR, "cost_ratios = [1.05, 1.2, 1.5]\n", ""),
            "sweep[1].cost_ratios",
        ),
        (
            "cost ratios of another method",
            edit(SCALAR, "methods = [\"uc\"]", "methods = [\"uc\"]\ncost_ratios = [1.1]"),
            "sweep[0].cost_ratios",
        ),
        (
            "offline",
            edit(
                SCALAR,
                "methods = [\"innovation\"]",
                "methods = [\"innovation\"]\nmodes = [\"offline\"]",
            ),
            "sweep[1].modes",
        ),
        (
            "the EKF",
            edit(SCALAR, "[[sensors]]", "[filter]\nkind = \"ekf\"\n[[sensors]]"),
            "sweep[1].methods",
        ),
        (
            "a lossy link",
            format!("{SCALAR}\n[link]\nloss = 0.1\n"),
            "sweep[1].methods",
        ),
        (
            "one encoder per sensor under the EKF",
            edit(SCALAR, "[[sensors]]", "[filter]\nkind = \"ekf\"\n[[sensors]]")
                .replace("\"innovation\"", "\"innovation-per-sensor\""),
            "sweep[1].methods",
        ),
        (
            "an array sensor",
            format!("{ARRAY}\n[[sweep]]\nmethods = [\"innovation\"]\ncost_ratios = [1.1]\n")
                .replace("name = \"array\"", "name = \"scalar\""),
            "sweep[2].methods",
        ),
    ];
    assert_refused(&d, "scalar", cases);
}
