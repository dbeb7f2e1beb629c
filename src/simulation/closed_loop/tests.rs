//! The loop against hand-written references, its streams and its modes.

use std::ops::Range;

use nalgebra::DVector;

use super::*;
use crate::compress::Identity;
use crate::model::channel::LinkChannel;
use crate::model::kalman::FilterModel;
use crate::model::sensor::Sensor;
use crate::model::NX;

/// The identity map, but reconstructing through `reconstruct` in chunks
/// of 3 rounds (so the loop takes its compressed path with another chunking).
struct Copy(usize);

impl Compressor for Copy {
    fn obs_dim(&self) -> usize {
        self.0
    }
    fn latent_dim(&self) -> usize {
        self.0
    }
    fn encode(&self, y: &Batch) -> Batch {
        y.clone()
    }
    fn decode(&self, z: &Batch) -> Batch {
        z.clone()
    }
    fn preferred_chunk(&self) -> usize {
        3
    }
}

struct Setup {
    plant: Plant,
    lqr: Lqr,
    sensor: Sensor,
    gains: GainSchedule,
    obs: usize,
}

const STEPS: usize = 4;
const SEED: u64 = 11;

fn setup(obs: usize) -> Setup {
    let plant = Plant::double_integrator(0.1, 1.0);
    let lqr = Lqr::new(&plant, 1.0, 0.01).unwrap();
    let sensor = Sensor::draw(SEED, 0, 6, crate::model::NX, 0.02, 0.5);
    let id = Identity::new(obs);
    let links = [link(&sensor, obs, &id)];
    let model = crate::simulation::link::measurement_model(&links, |_| 0.5, FilterModel::Nominal);
    let gains = GainSchedule::new(&plant, &model, 1e-4, STEPS).unwrap();
    Setup {
        plant,
        lqr,
        sensor,
        gains,
        obs,
    }
}

fn link<'a>(sensor: &Sensor, obs: usize, c: &'a dyn Compressor) -> Link<'a> {
    Link {
        sensor_index: 0,
        c: sensor.c_rows(obs),
        noise_std: sensor.noise.sqrt(),
        drawn_rows: sensor.rows(),
        compressor: c,
        quantizer: None,
        array: None,
        channel: LinkChannel::ideal(),
    }
}

fn run_with(s: &Setup, c: &dyn Compressor, rounds: usize, mode: Mode) -> LoopOutput {
    run_on(s, link(&s.sensor, s.obs, c), rounds, mode, Generator::Xoshiro)
}

fn run_on(s: &Setup, link: Link<'_>, rounds: usize, mode: Mode, generator: Generator) -> LoopOutput {
    run_from(s, link, 0..rounds, mode, generator)
}

fn run_from(s: &Setup, link: Link<'_>, rounds: Range<usize>, mode: Mode, generator: Generator) -> LoopOutput {
    run(&LoopSpec {
        plant: &s.plant,
        lqr: &s.lqr,
        gains: &s.gains,
        reference_gains: None,
        ekf: None,
        reference_ekf: None,
        links: vec![link],
        x0: &[1.0, -0.5, 0.2, 0.0],
        x_desired: &[0.0, 0.0, 0.3, 0.0],
        rounds: rounds.len(),
        first_round: rounds.start,
        steps: STEPS,
        seed: SEED,
        data: DataSet::Test,
        mode,
        divergence_bound: 1e12,
        record: false,
        record_targets: false,
        generator,
        switching: None,
        channels: None,
        blocks: None,
        innovation: None,
        entropy_coding: false,
    })
}

/// Round 1 of a 2-round run of `generator`, and the same round by hand:
/// x_t = A x + B u + v, y = C x + w (the first 3 of 6 rows), x^ = pred +
/// L (y - C pred), u = -K (x^ - x_d); `draw(t)` gives step t's (v, w).
fn by_hand(generator: Generator, mut draw: impl FnMut(usize) -> ([f64; NX], [f64; 3])) {
    let s = setup(3);
    let id = Identity::new(3);
    let out = run_on(&s, link(&s.sensor, 3, &id), 2, Mode::Online, generator);
    let c = s.sensor.c_rows(3);
    let xd = DVector::from_column_slice(&[0.0, 0.0, 0.3, 0.0]);
    let mut x = DVector::from_column_slice(&[1.0, -0.5, 0.2, 0.0]);
    let mut xh = x.clone();
    let mut u = -&s.lqr.k * (&xh - &xd);
    let (mut state, mut cost) = (0.0, 0.0);
    for t in 1..=STEPS {
        let (v, w) = draw(t);
        x = &s.plant.a * &x + &s.plant.b * &u + DVector::from_column_slice(&v);
        let y = &c * &x + DVector::from_column_slice(&w);
        let pred = &s.plant.a * &xh + &s.plant.b * &u;
        let gain = DMatrix::from_row_slice(NX, 3, s.gains.gain(t));
        let innov = y - &c * &pred;
        xh = pred + gain * innov;
        u = -&s.lqr.k * (&xh - &xd);
        state += (&xh - &x).norm_squared();
        cost += s.lqr.q_goal * (&x - &xd).norm_squared() + s.lqr.r_goal * u.norm_squared();
    }
    let got = &out.rounds[1];
    assert!((got.state - state).abs() <= 1e-12 * state, "{} vs {state}", got.state);
    assert!((got.cost - cost).abs() <= 1e-12 * cost, "{} vs {cost}", got.cost);
    assert!(!got.diverged);
}

#[test]
fn one_round_follows_the_equations_step_by_step() {
    // Xoshiro: the round's own streams, 6 normals per step for the 6 drawn rows.
    let round = 1u64;
    let mut prng = streams::stream(SEED, Purpose::TestProcess, &[round]);
    let mut srng = streams::stream(SEED, Purpose::TestSensor, &[0, round]);
    by_hand(Generator::Xoshiro, |_| {
        let mut v = [0.0; NX];
        streams::fill_normal(&mut prng, 1.0, &mut v);
        let mut w = [0.0; 6];
        streams::fill_normal(&mut srng, 0.5f64.sqrt(), &mut w);
        (v, [w[0], w[1], w[2]])
    });
    // Philox: the normal of (key, round, step, component), only the 3 used.
    let key = |p: Purpose, owners: &[u64]| Key::from_u64(streams::derive_seed(SEED, p, owners));
    let (pk, sk) = (key(Purpose::TestProcess, &[]), key(Purpose::TestSensor, &[0]));
    by_hand(Generator::Philox, |t| {
        let v = std::array::from_fn(|i| noise::normal_at(pk, round, t as u32, i as u32, 1.0));
        let w = std::array::from_fn(|i| noise::normal_at(sk, round, t as u32, i as u32, 0.5f64.sqrt()));
        (v, w)
    });
}

#[test]
fn philox_noise_does_not_depend_on_the_rows_drawn_beyond_those_used() {
    let s = setup(3);
    let id = Identity::new(3);
    let six = link(&s.sensor, 3, &id);
    let mut three = link(&s.sensor, 3, &id);
    three.drawn_rows = 3;
    let rounds = |l: Link<'_>, g| {
        run_on(&s, l, 5, Mode::Online, g)
            .rounds
            .iter()
            .map(|r| r.state)
            .collect::<Vec<_>>()
    };
    assert_eq!(rounds(six, Generator::Philox), rounds(three, Generator::Philox));
    // Xoshiro draws every drawn row per step: the same point differs.
    let (six, mut three) = (link(&s.sensor, 3, &id), link(&s.sensor, 3, &id));
    three.drawn_rows = 3;
    assert_ne!(rounds(six, Generator::Xoshiro), rounds(three, Generator::Xoshiro));
}

#[test]
fn rounds_do_not_depend_on_the_chunking_or_the_other_rounds() {
    let s = setup(4);
    for g in [Generator::Xoshiro, Generator::Philox] {
        let (id, copy) = (Identity::new(4), Copy(4));
        let whole = run_on(&s, link(&s.sensor, 4, &id), 10, Mode::Online, g);
        let chunked = run_on(&s, link(&s.sensor, 4, &copy), 10, Mode::Online, g);
        let fewer = run_on(&s, link(&s.sensor, 4, &id), 4, Mode::Online, g);
        for j in 0..10 {
            assert_eq!(whole.rounds[j].state, chunked.rounds[j].state, "{g:?} round {j}");
            assert_eq!(whole.rounds[j].cost, chunked.rounds[j].cost, "{g:?} round {j}");
            assert_eq!(
                chunked.rounds[j].recon,
                vec![0.0],
                "an exact copy reconstructs without error"
            );
        }
        for j in 0..4 {
            assert_eq!(whole.rounds[j].state, fewer.rounds[j].state, "{g:?} round {j}");
        }
        // A block of rounds run on its own (one channel path's) is the
        // same rounds of the whole run.
        let block = run_from(&s, link(&s.sensor, 4, &id), 3..8, Mode::Online, g);
        assert_eq!(block.rounds.len(), 5);
        for (j, r) in block.rounds.iter().enumerate() {
            assert_eq!(whole.rounds[3 + j].state, r.state, "{g:?} round {}", 3 + j);
            assert_eq!(whole.rounds[3 + j].cost, r.cost, "{g:?} round {}", 3 + j);
        }
    }
}

#[test]
fn quantised_rounds_do_not_depend_on_the_chunking_and_dither_is_keyed_per_round() {
    use crate::compress::quantizer::Quantizer;
    let s = setup(4);
    let q = Quantizer::fit(&[0.0; 4], &[1.0; 4], 3, 4.0, true);
    let (id, copy) = (Identity::new(4), Copy(4));
    let with = |c| Link {
        quantizer: Some(&q),
        ..link(&s.sensor, 4, c)
    };
    let whole = run_on(&s, with(&id), 10, Mode::Online, Generator::Philox);
    let chunked = run_on(&s, with(&copy), 10, Mode::Online, Generator::Philox);
    let fewer = run_on(&s, with(&id), 4, Mode::Online, Generator::Philox);
    let exact = run_on(&s, link(&s.sensor, 4, &id), 10, Mode::Online, Generator::Philox);
    for j in 0..10 {
        assert_eq!(whole.rounds[j].state, chunked.rounds[j].state, "round {j}");
        assert_eq!(whole.rounds[j].recon, chunked.rounds[j].recon, "round {j}");
        assert!(whole.rounds[j].recon[0] > 0.0, "quantisation leaves an error");
        assert_ne!(whole.rounds[j].state, exact.rounds[j].state, "and changes the loop");
    }
    for j in 0..4 {
        assert_eq!(whole.rounds[j].cost, fewer.rounds[j].cost, "round {j}");
    }
    assert_eq!(whole.symbols, chunked.symbols);
    let sent: u64 = whole.symbols[0].iter().sum();
    assert_eq!(
        sent,
        (10 * STEPS * 4) as u64,
        "one symbol per component, round and step"
    );
    assert!(exact.symbols[0].is_empty());
}

#[test]
fn offline_with_a_lossless_compressor_is_the_online_loop() {
    let s = setup(4);
    let online = run_with(&s, &Copy(4), 6, Mode::Online);
    let offline = run_with(&s, &Copy(4), 6, Mode::Offline);
    for (a, b) in online.rounds.iter().zip(&offline.rounds) {
        assert_eq!(a.state, b.state);
        assert_eq!(a.cost, b.cost);
    }
}
