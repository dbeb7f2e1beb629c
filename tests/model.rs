//! The model on small experiments through the library: UC against the
//! steady-state Riccati predictions, PCA's losslessness at the state
//! dimension, common random numbers, and divergence counting.

use isac::base::point::Mode;
use isac::compress::Identity;
use isac::config;
use isac::model::kalman;
use isac::system::System;

use crate::util::*;

#[test]
fn uc_converges_to_the_steady_state_riccati_predictions() {
    // Long horizon: the start-up transient (tens of steps) weighs < 0.5% of T.
    let exp = small(20, 100, 20_000, "");
    let system = System::build(&exp).unwrap();
    let m = evaluate(&exp, &system, 20, &Identity::new(20), Mode::Online);
    let model = kalman::MeasurementModel::diagonal(system.sensors[0].c.clone(), &[1.0; 20]);
    let (_, post) = kalman::steady_state(&system.plant, &model).unwrap();
    let want_l2 = post.trace() / 4.0;
    let want_l3 = system.lqr.stationary_cost(&system.plant, &post);
    let l2 = m.state_mse.unwrap();
    let l3 = m.lqr_cost.unwrap();
    // Tolerance: 4 standard errors of the simulated mean, plus 0.5% for the transient.
    assert!(
        (l2.mean - want_l2).abs() < 4.0 * l2.std_err + 0.005 * want_l2,
        "L2 {l2:?} vs {want_l2}"
    );
    assert!(
        (l3.mean - want_l3).abs() < 4.0 * l3.std_err + 0.005 * want_l3,
        "L3 {l3:?} vs {want_l3}"
    );
    assert_eq!(m.diverged_rounds, 0);
}

#[test]
fn pca_is_lossless_for_control_at_the_state_dimension_and_lossy_below() {
    let exp = small(20, 200, 200, "");
    let system = System::build(&exp).unwrap();
    let uc = evaluate(&exp, &system, 20, &Identity::new(20), Mode::Online);
    let (uc2, uc3) = (uc.state_mse.unwrap().mean, uc.lqr_cost.unwrap().mean);
    let at4 = evaluate(&exp, &system, 20, &fit_pca(&exp, &system, 20, 4), Mode::Online);
    let (l2, l3) = (at4.state_mse.unwrap().mean, at4.lqr_cost.unwrap().mean);
    assert!((l2 / uc2 - 1.0).abs() < 0.01, "state_mse {l2} vs UC {uc2}");
    assert!((l3 / uc3 - 1.0).abs() < 0.01, "lqr_cost {l3} vs UC {uc3}");
    let at2 = evaluate(&exp, &system, 20, &fit_pca(&exp, &system, 20, 2), Mode::Online);
    assert!(at2.state_mse.unwrap().mean > 3.0 * uc2, "{at2:?}");
    assert!(at2.lqr_cost.unwrap().mean > 1.5 * uc3, "{at2:?}");
}

#[test]
fn full_rank_pca_reproduces_uc_exactly_on_common_random_numbers() {
    // Same noise in every round whichever method runs: a lossless
    // compressor gives UC's numbers up to rounding.
    let exp = small(6, 50, 100, "");
    let system = System::build(&exp).unwrap();
    let uc = evaluate(&exp, &system, 6, &Identity::new(6), Mode::Online);
    let pca = evaluate(&exp, &system, 6, &fit_pca(&exp, &system, 6, 6), Mode::Online);
    assert!(pca.recon_mse[0].unwrap().mean < 1e-20);
    let rel = |a: f64, b: f64| (a - b).abs() / b;
    assert!(rel(pca.state_mse.unwrap().mean, uc.state_mse.unwrap().mean) < 1e-9);
    assert!(rel(pca.lqr_cost.unwrap().mean, uc.lqr_cost.unwrap().mean) < 1e-9);
    // Offline leaves the loop alone: its estimate is the compressed filter's.
    let off = evaluate(&exp, &system, 6, &fit_pca(&exp, &system, 6, 2), Mode::Offline);
    assert!(off.lqr_cost.is_none());
    assert!(off.state_mse.unwrap().mean > uc.state_mse.unwrap().mean);
}

#[test]
fn divergence_is_counted_and_kept_out_of_the_means() {
    // A tiny bound makes every round "diverge" at once.
    let exp = small(6, 20, 50, "");
    let mut raw = exp.raw.clone();
    raw.simulation.divergence_bound = 1e-9;
    let exp = config::Experiment { raw, ..exp };
    let system = System::build(&exp).unwrap();
    let m = evaluate(&exp, &system, 6, &Identity::new(6), Mode::Online);
    assert_eq!(m.diverged_rounds, 20);
    assert_eq!(m.state_mse, None);
    assert_eq!(m.lqr_cost, None);
}
