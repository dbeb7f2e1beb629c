//! The state of one chunk of rounds advancing together (structure of
//! arrays), its random streams, and one step of the loop for all of them.

#[allow(unused_imports)]
use super::*;

/// The per-round state of an EKF in a chunk.
pub(super) struct Tracking {
    /// Posterior covariances, one lane per round.
    pub(super) cov: Lanes,
    /// Offline only: the reference filter's.
    pub(super) cov_ref: Lanes,
    /// Every round's stacked Jacobian and innovation, and the corrections
    /// and losses of track of one update ([`EkfModel::update_lanes`]).
    pub(super) jac_lanes: Lanes,
    pub(super) innov_lanes: Lanes,
    pub(super) dx: Vec<f64>,
    pub(super) lost_now: Vec<bool>,
    /// The update's scratch, for the filter fed y^ and the reference filter.
    pub(super) scratch: LaneScratch,
    pub(super) scratch_ref: LaneScratch,
    /// Per round: has it lost track?
    pub(super) lost: Vec<bool>,
    /// Scratch: the stacked Jacobian (`m x N_x`), innovation (`m`) and one
    /// array's observation (`o`) then its Jacobian (`2 o`).
    pub(super) jac: DMatrix<f64>,
    pub(super) innov: DVector<f64>,
    pub(super) buf: Vec<f64>,
    /// Scratch: a linear link's C x^ of one row, every lane.
    pub(super) hx: Vec<f64>,
}

/// A quantised link's state in a chunk: its dither key, the dither of the
/// current step, and the symbol counts.
pub(super) struct Quantising {
    /// Key of the dither stream (Philox, (round, step, component) counters).
    pub(super) dither: Key,
    /// Uniforms of one component pair for every round of the chunk.
    pub(super) u: [Vec<f64>; 2],
    /// Symbol counts (see [`LoopOutput::symbols`]).
    pub(super) counts: Vec<u32>,
    /// With event-triggered sending: this step's symbol of every round,
    /// component by component, so that a silent step's are taken back out
    /// of `counts` (empty otherwise).
    pub(super) symbols: Vec<u32>,
    /// With `[link] coding = "entropy"`: every round's coded stream
    /// ([`Quantizer::symbol_model`]).
    pub(super) streams: Option<RoundStreams>,
}

/// The counter-based noise of a chunk: the normal of (key, round, step,
/// component) is a pure function of them.
pub(super) struct Counter {
    pub(super) process: Key,
    pub(super) sensors: Vec<Key>,
}

pub(super) struct ChunkOutput {
    pub(super) rounds: Vec<RoundSums>,
    /// Per link, the packets sent and those that arrived within the
    /// horizon (lossy links).
    pub(super) sent: Vec<u64>,
    pub(super) used: Vec<u64>,
    pub(super) recordings: Vec<Batch>,
    pub(super) targets: Vec<Targets>,
    pub(super) symbols: Vec<Vec<u32>>,
    /// With an innovation code: its streams' bits and mismatched rounds.
    pub(super) coded: Option<(u64, usize)>,
}

/// The state of `n` rounds advancing together, structure of arrays: every
/// quantity is stored component by component, each component a contiguous
/// run of `n` values (one per round), so every operation below is a loop
/// over rounds that the compiler vectorises.
pub(super) struct Chunk {
    pub(super) n: usize,
    /// True states x_t (component i at `[i*n..(i+1)*n]`).
    pub(super) x: Vec<f64>,
    /// Estimates x^_{t|t} of the filter fed y^.
    pub(super) xh: Vec<f64>,
    /// Offline only: estimates of the uncompressed filter that drives the loop.
    pub(super) xh_ref: Vec<f64>,
    /// Controls u_t.
    pub(super) u: Vec<f64>,
    /// Scratch: next state / predictions.
    pub(super) tmp: Vec<f64>,
    /// Per link, observations y_t^s (`n x o_s`).
    pub(super) y: Vec<Batch>,
    /// Per link, reconstructions y^_t^s.
    pub(super) yh: Vec<Batch>,
    /// Stacked innovations (`m` components of `n`).
    pub(super) innov: Vec<f64>,
    /// Xoshiro: one stream per round for the process noise, and per link.
    pub(super) process_rng: Vec<Stream>,
    pub(super) sensor_rng: Vec<Vec<Stream>>,
    /// Philox: the keys of the process noise and of every link.
    pub(super) counter: Option<Counter>,
    /// Per-round accumulators.
    pub(super) recon: Vec<Vec<f64>>,
    pub(super) state: Vec<f64>,
    pub(super) cost: Vec<f64>,
    pub(super) diverged: Vec<bool>,
    pub(super) recordings: Vec<Batch>,
    /// Per link: does the fusion centre receive y itself ([`Link::sends_y`])?
    pub(super) identity: Vec<bool>,
    pub(super) noise: Vec<f64>,
    /// Per link: its quantiser's state (`None`: real numbers).
    pub(super) quant: Vec<Option<Quantising>>,
    /// The first round of the chunk, and the SIMD backend of its
    /// counter-based draws (noise and dither).
    pub(super) first_round: u64,
    pub(super) backend: Backend,
    /// The EKF's state (`None`: the Kalman filter's shared gains).
    pub(super) tracking: Option<Tracking>,
    /// Per link, the recorded gains and posterior errors (`record_targets`).
    pub(super) targets: Vec<Targets>,
    /// With the EKF and `record_targets`: every round's gain on y^ this
    /// step (`N_x x m` each, row-major, round after round).
    pub(super) step_gains: Vec<f64>,
    /// Behind lossy or late links: the packets' fates, and the filter fed
    /// y^ (and offline the reference filter fed y).
    pub(super) lossy: Option<(Arrivals, LossyFilter, Option<LossyFilter>)>,
    /// With an innovation code: the fusion centre's estimate and the symbols.
    pub(super) innovation: Option<Innovating>,
}

impl Chunk {
    pub(super) fn new(spec: &LoopSpec<'_>, start: usize, n: usize) -> Self {
        let (proc_purpose, sensor_purpose, data_id) = match spec.data {
            DataSet::Train => (Purpose::TrainProcess, Purpose::TrainSensor, 0),
            DataSet::Test => (Purpose::TestProcess, Purpose::TestSensor, 1),
            DataSet::Selection => (Purpose::SelectionProcess, Purpose::SelectionSensor, 2),
        };
        let xoshiro = spec.generator == Generator::Xoshiro;
        let process_rng = (start..start + n)
            .filter(|_| xoshiro)
            .map(|r| streams::stream(spec.seed, proc_purpose, &[r as u64]))
            .collect();
        let sensor_rng = spec
            .links
            .iter()
            .map(|l| {
                (start..start + n)
                    .filter(|_| xoshiro)
                    .map(|r| streams::stream(spec.seed, sensor_purpose, &[l.sensor_index as u64, r as u64]))
                    .collect()
            })
            .collect();
        let key = |purpose: Purpose, owners: &[u64]| Key::from_u64(streams::derive_seed(spec.seed, purpose, owners));
        let backend = isa::backend();
        let counter = (!xoshiro).then(|| Counter {
            process: key(proc_purpose, &[]),
            sensors: spec
                .links
                .iter()
                .map(|l| key(sensor_purpose, &[l.sensor_index as u64]))
                .collect(),
        });
        let quant = spec
            .links
            .iter()
            .map(|l| {
                l.quantizer.map(|q| Quantising {
                    dither: key(Purpose::Dither, &[data_id, l.sensor_index as u64]),
                    u: [vec![0.0; n], vec![0.0; n]],
                    counts: vec![0; q.dim() * q.levels()],
                    symbols: if l.channel.trigger.is_some() || spec.entropy_coding {
                        vec![0; q.dim() * n]
                    } else {
                        Vec::new()
                    },
                    streams: spec
                        .entropy_coding
                        .then(|| RoundStreams::new(n, spec.steps * q.dim(), 0, q.levels() as i32 - 1)),
                })
            })
            .collect();
        let x: Vec<f64> = spec.x0.iter().flat_map(|&v| std::iter::repeat_n(v, n)).collect();
        let m: usize = spec.links.iter().map(|l| l.obs_dim()).sum();
        let mut chunk = Chunk {
            n,
            xh: x.clone(),
            xh_ref: if spec.mode == Mode::Offline {
                x.clone()
            } else {
                Vec::new()
            },
            x,
            u: vec![0.0; spec.plant.nu() * n],
            tmp: vec![0.0; spec.plant.nx() * n],
            y: spec.links.iter().map(|l| Batch::zeros(n, l.obs_dim())).collect(),
            yh: spec.links.iter().map(|l| Batch::zeros(n, l.obs_dim())).collect(),
            innov: vec![0.0; m * n],
            process_rng,
            sensor_rng,
            counter,
            recon: vec![vec![0.0; n]; spec.links.len()],
            state: vec![0.0; n],
            cost: vec![0.0; n],
            diverged: vec![false; n],
            recordings: if spec.record {
                spec.links
                    .iter()
                    .map(|l| Batch::zeros(n * spec.steps, l.obs_dim()))
                    .collect()
            } else {
                Vec::new()
            },
            identity: spec
                .links
                .iter()
                .map(|l| l.sends_y() && spec.switching.is_none())
                .collect(),
            noise: if xoshiro {
                vec![
                    0.0;
                    spec.links
                        .iter()
                        .map(|l| l.drawn_rows)
                        .max()
                        .unwrap_or(0)
                        .max(spec.plant.nx())
                ]
            } else {
                Vec::new()
            },
            quant,
            first_round: start as u64,
            backend,
            tracking: spec.ekf.map(|ekf| Tracking {
                cov: Lanes::broadcast(&ekf.sigma0, n),
                cov_ref: if spec.mode == Mode::Offline {
                    Lanes::broadcast(&spec.reference_ekf.unwrap_or(ekf).sigma0, n)
                } else {
                    Lanes::default()
                },
                jac_lanes: Lanes::broadcast(&constant_jacobian(&spec.links), n),
                innov_lanes: Lanes::zeros(m, 1, n),
                dx: vec![0.0; spec.plant.nx() * n],
                lost_now: vec![false; n],
                scratch: LaneScratch::default(),
                scratch_ref: LaneScratch::default(),
                lost: vec![false; n],
                jac: constant_jacobian(&spec.links),
                innov: DVector::zeros(m),
                buf: vec![0.0; 3 * spec.links.iter().map(|l| l.obs_dim()).max().unwrap_or(0)],
                hx: vec![0.0; n],
            }),
            targets: if spec.record && spec.record_targets {
                spec.links
                    .iter()
                    .map(|l| Targets {
                        gains: vec![0.0; n * spec.steps * spec.plant.nx() * l.obs_dim()],
                        errors: vec![0.0; n * spec.steps * spec.plant.nx()],
                    })
                    .collect()
            } else {
                Vec::new()
            },
            step_gains: if spec.record && spec.record_targets && spec.ekf.is_some() {
                vec![0.0; n * spec.plant.nx() * m]
            } else {
                Vec::new()
            },
            lossy: spec.channels.map(|channels| {
                let ekf = spec.ekf.expect("lossy links run the filter round by round");
                let arrivals = Arrivals::new(spec, channels, data_id, n);
                let main = LossyFilter::new(spec, ekf, arrivals.window, n);
                let reference = (spec.mode == Mode::Offline)
                    .then(|| LossyFilter::new(spec, spec.reference_ekf.unwrap_or(ekf), arrivals.window, n));
                (arrivals, main, reference)
            }),
            innovation: spec.innovation.map(|code| {
                let sensor = spec.links.first().map_or(0, |l| l.sensor_index as u64);
                Innovating::new(spec, code, key(Purpose::Dither, &[data_id, sensor]), n)
            }),
        };
        // u_0 = -K (x^_{0|0} - x_desired)
        control(spec.lqr, &chunk.xh, spec.x_desired, &mut chunk.u, n);
        chunk
    }

    /// Runs all steps, with AVX-512F or AVX2 code where the CPU has it
    /// (the chunk's backend, [`isa::dispatch!`]).
    pub(super) fn run(self, spec: &LoopSpec<'_>) -> ChunkOutput {
        let backend = self.backend;
        isa::dispatch!(backend, fn(chunk: Chunk = self, spec: &LoopSpec<'_> = spec) -> ChunkOutput {
            chunk.run_steps(spec)
        })
    }

    #[inline(always)]
    pub(super) fn run_steps(mut self, spec: &LoopSpec<'_>) -> ChunkOutput {
        for t in 1..=spec.steps {
            self.sense(spec, t);
            if spec.record {
                for (rec, y) in self.recordings.iter_mut().zip(&self.y) {
                    rec.rows_mut((t - 1) * self.n, self.n).copy_from(y);
                }
            }
            for (s, link) in spec.links.iter().enumerate() {
                match (link.quantizer, spec.switching) {
                    (_, Some(w)) => w.phases[w.phase[t - 1]][s].reconstruct(&self.y[s], &mut self.yh[s]),
                    (None, None) if !self.identity[s] => link.compressor.reconstruct(&self.y[s], &mut self.yh[s]),
                    (None, None) => {}
                    (Some(q), None) => self.transmit_quantised(s, link, q, t),
                }
            }
            self.track_and_control(spec, t);
        }
        let rounds = (0..self.n)
            .map(|j| RoundSums {
                recon: self.recon.iter().map(|r| r[j]).collect(),
                state: self.state[j],
                cost: self.cost[j],
                diverged: self.diverged[j],
                lost: self.tracking.as_ref().is_some_and(|t| t.lost[j]),
            })
            .collect();
        let total = |counts: &[u32]| -> Vec<u64> {
            (0..spec.links.len())
                .map(|s| counts[s * self.n..(s + 1) * self.n].iter().map(|&u| u64::from(u)).sum())
                .collect()
        };
        let (sent, used) = match &self.lossy {
            Some((a, ..)) => (total(&a.sent), total(&a.used)),
            None => (Vec::new(), Vec::new()),
        };
        let mut coded = self.innovation.take().map(Innovating::finish);
        for streams in self.quant.iter_mut().flatten().filter_map(|q| q.streams.take()) {
            let (bits, mismatched) = streams.finish();
            let total = coded.get_or_insert((0, 0));
            *total = (total.0 + bits, total.1 + mismatched);
        }
        ChunkOutput {
            rounds,
            sent,
            used,
            recordings: self.recordings,
            targets: self.targets,
            symbols: self
                .quant
                .into_iter()
                .map(|q| q.map_or_else(Vec::new, |q| q.counts))
                .collect(),
            coded,
        }
    }

    /// Step 3 on a quantised link: z = F_comp(y) (y itself for UC, copied
    /// straight into y^), each component quantised with the step's dither,
    /// then y^ = F_rec(z^).
    pub(super) fn transmit_quantised(&mut self, s: usize, link: &Link<'_>, q: &Quantizer, t: usize) {
        let state = self.quant[s].as_mut().expect("a quantised link has its state");
        let (n, at) = (self.n, (self.backend, self.first_round, t as u32));
        if link.compressor.is_identity() {
            self.yh[s].copy_from(&self.y[s]);
            quantise(q, state, self.yh[s].as_mut_slice(), n, at);
        } else {
            let mut z = link.compressor.encode(&self.y[s]);
            quantise(q, state, z.as_mut_slice(), n, at);
            self.yh[s] = link.compressor.decode(&z);
        }
    }

    /// Steps 1-2: advance the plant and observe it.
    #[inline(always)]
    pub(super) fn sense(&mut self, spec: &LoopSpec<'_>, t: usize) {
        let n = self.n;
        let plant = spec.plant;
        let q_std = plant.process_noise.sqrt();
        match &self.counter {
            // Noise for all rounds at once, only the components used.
            Some(c) => {
                let step = t as u32;
                noise::fill(
                    self.backend,
                    c.process,
                    step,
                    0..plant.nx() as u32,
                    self.first_round,
                    q_std,
                    &mut self.tmp,
                );
                for (s, link) in spec.links.iter().enumerate() {
                    let o = link.obs_dim() as u32;
                    let y = self.y[s].as_mut_slice();
                    noise::fill(
                        self.backend,
                        c.sensors[s],
                        step,
                        0..o,
                        self.first_round,
                        link.noise_std,
                        y,
                    );
                }
            }
            // Noise round by round from each round's own streams.
            None => {
                let noise = &mut self.noise;
                for j in 0..n {
                    streams::fill_normal(&mut self.process_rng[j], q_std, &mut noise[..plant.nx()]);
                    for i in 0..plant.nx() {
                        self.tmp[i * n + j] = noise[i];
                    }
                    for (s, link) in spec.links.iter().enumerate() {
                        let o = link.obs_dim();
                        streams::fill_normal(
                            &mut self.sensor_rng[s][j],
                            link.noise_std,
                            &mut noise[..link.drawn_rows],
                        );
                        let y = self.y[s].as_mut_slice();
                        for r in 0..o {
                            y[r * n + j] = noise[r];
                        }
                    }
                }
            }
        }
        // x_t = A x_{t-1} + B u_{t-1} + v_{t-1}
        predict(plant, &self.x, &self.u, &mut self.tmp, n);
        std::mem::swap(&mut self.x, &mut self.tmp);
        // y_t = C x_t + w_t, or h(x_t) + w_t for an array node
        for (s, link) in spec.links.iter().enumerate() {
            let y = self.y[s].as_mut_slice();
            match &link.array {
                None => add_c_times(&link.c, &self.x, y, n, 1.0),
                Some(a) => {
                    a.observe_lanes::<false>(&self.x[..n], &self.x[n..2 * n], |lanes, c, h, _| {
                        for (y, h) in y[c * n..][lanes].iter_mut().zip(h) {
                            *y += h;
                        }
                    });
                }
            }
        }
    }

    /// Steps 4-6: Kalman update, control, error accumulation, divergence check.
    #[inline(always)]
    pub(super) fn track_and_control(&mut self, spec: &LoopSpec<'_>, t: usize) {
        let n = self.n;
        let gain = spec.gains.gain(t);
        // L1 per sensor
        for (s, acc) in self.recon.iter_mut().enumerate() {
            if self.identity[s] || spec.switching.is_some() {
                continue;
            }
            for (yc, hc) in self.y[s]
                .as_slice()
                .chunks_exact(n)
                .zip(self.yh[s].as_slice().chunks_exact(n))
            {
                for j in 0..n {
                    acc[j] += (hc[j] - yc[j]) * (hc[j] - yc[j]);
                }
            }
        }
        // The filter fed the reconstructions.
        let received: Vec<&Batch> = (0..spec.links.len())
            .map(|s| if self.identity[s] { &self.y[s] } else { &self.yh[s] })
            .collect();
        let offline = spec.mode == Mode::Offline;
        let measured: Vec<&Batch> = self.y.iter().collect();
        match (spec.ekf, self.tracking.as_mut(), self.lossy.as_mut()) {
            (Some(ekf), Some(track), Some((arrivals, main, reference))) => {
                let channels = spec.channels.expect("lossy links have channels");
                arrivals.send(spec, channels, self.first_round, t, &self.u);
                main.step(spec, ekf, arrivals, t, &received, &mut self.xh, track, true);
                // A silent step's symbols were not sent: out of the counts.
                let slot = t % arrivals.window;
                let links = spec.links.len();
                for (s, state) in self.quant.iter_mut().enumerate() {
                    let (Some(state), Some(q)) = (state.as_mut(), spec.links[s].quantizer) else {
                        continue;
                    };
                    if state.symbols.is_empty() {
                        continue;
                    }
                    let levels = q.levels();
                    for j in (0..n).filter(|&j| arrivals.silent(slot, j * links + s)) {
                        for c in 0..q.dim() {
                            state.counts[c * levels + state.symbols[c * n + j] as usize] -= 1;
                        }
                    }
                }
                if let Some(reference) = reference {
                    let ekf = spec.reference_ekf.unwrap_or(ekf);
                    reference.step(spec, ekf, arrivals, t, &measured, &mut self.xh_ref, track, false);
                }
            }
            (Some(ekf), Some(track), None) => {
                let mut filter = EkfStep {
                    spec,
                    ekf,
                    u: &self.u,
                    pred: &mut self.tmp,
                    track,
                };
                let gains = (!self.step_gains.is_empty()).then_some(&mut self.step_gains[..]);
                filter.update(&mut self.xh, &received, false, gains);
                if offline {
                    filter.ekf = spec.reference_ekf.unwrap_or(ekf);
                    filter.update(&mut self.xh_ref, &measured, true, None);
                }
            }
            _ => {
                kalman_update(
                    spec,
                    gain,
                    &mut self.xh,
                    &self.u,
                    &received,
                    &mut self.tmp,
                    &mut self.innov,
                    n,
                );
                if offline {
                    kalman_update(
                        spec,
                        spec.reference_gains.map_or(gain, |g| g.gain(t)),
                        &mut self.xh_ref,
                        &self.u,
                        &measured,
                        &mut self.tmp,
                        &mut self.innov,
                        n,
                    );
                }
            }
        }
        if !self.targets.is_empty() {
            self.record_targets(spec, gain, t);
        }
        // The innovation code: the fusion centre's estimate drives the
        // controller and is the one L2 measures.
        if let (Some(code), Some(state)) = (spec.innovation, self.innovation.as_mut()) {
            state.step(
                spec,
                code,
                &self.xh,
                &self.y,
                &self.u,
                t,
                (self.backend, self.first_round),
            );
        }
        let estimate = self.innovation.as_ref().map_or(&self.xh, |s| &s.xc);
        let drive = if offline { &self.xh_ref } else { estimate };
        control(spec.lqr, drive, spec.x_desired, &mut self.u, n);

        let xd = spec.x_desired;
        let (q_goal, r_goal) = (spec.lqr.q_goal, spec.lqr.r_goal);
        let (state, cost) = (&mut self.state[..n], &mut self.cost[..n]);
        for (i, (x, xh)) in self.x.chunks_exact(n).zip(estimate.chunks_exact(n)).enumerate() {
            let xdi = xd[i];
            for (((s, c), &x), &xh) in state.iter_mut().zip(cost.iter_mut()).zip(x).zip(xh) {
                *s += (xh - x) * (xh - x);
                *c += q_goal * ((x - xdi) * (x - xdi));
            }
        }
        for u in self.u.chunks_exact(n) {
            for (c, &u) in cost.iter_mut().zip(u) {
                *c += r_goal * (u * u);
            }
        }
        self.check_divergence(spec.divergence_bound, offline);
    }

    /// Records step t's gain block and posterior error of every round, per
    /// link ([`Targets`]): the shared gain `gain` of the Kalman filter, or
    /// each round's EKF gain.
    pub(super) fn record_targets(&mut self, spec: &LoopSpec<'_>, gain: &[f64], t: usize) {
        let n = self.n;
        let m: usize = spec.links.iter().map(|l| l.obs_dim()).sum();
        let nx = spec.plant.nx();
        let mut col = 0;
        for (link, rec) in spec.links.iter().zip(&mut self.targets) {
            let o = link.obs_dim();
            for j in 0..n {
                let sample = (t - 1) * n + j;
                let round_gain = if self.step_gains.is_empty() {
                    gain
                } else {
                    &self.step_gains[j * nx * m..(j + 1) * nx * m]
                };
                for k in 0..nx {
                    let at = (sample * nx + k) * o;
                    rec.gains[at..at + o].copy_from_slice(&round_gain[k * m + col..k * m + col + o]);
                    rec.errors[sample * nx + k] = self.xh[k * n + j] - self.x[k * n + j];
                }
            }
            col += o;
        }
    }

    /// A round whose state or estimate leaves the bound, or whose sums turn
    /// non-finite, is marked diverged (left out of the means) and reset so
    /// that its numbers stay finite. One vectorised pass finds whether any
    /// round is bad; only then are the rounds looked at one by one.
    #[inline(always)]
    pub(super) fn check_divergence(&mut self, bound: f64, offline: bool) {
        let n = self.n;
        let mut any = false;
        // Out of bounds, or NaN.
        let out = |v: f64| v.is_nan() || v.abs() > bound;
        let coded: &[f64] = self.innovation.as_ref().map_or(&[], |s| &s.xc);
        let buffers: [&[f64]; 4] = [&self.x, &self.xh, if offline { &self.xh_ref } else { &[] }, coded];
        for buf in buffers {
            any |= buf.iter().fold(false, |a, &v| a | out(v));
        }
        let finite = |acc: &[f64]| acc.iter().fold(true, |a, v| a & v.is_finite());
        any |= !finite(&self.state) || !finite(&self.cost) || !self.recon.iter().all(|acc| finite(acc));
        if !any {
            return;
        }
        let mut bad = vec![false; n];
        for buf in buffers {
            for col in buf.chunks_exact(n) {
                for j in 0..n {
                    bad[j] |= out(col[j]);
                }
            }
        }
        for j in 0..n {
            bad[j] |= !(self.state[j].is_finite() && self.cost[j].is_finite());
        }
        for acc in &self.recon {
            for j in 0..n {
                bad[j] |= !acc[j].is_finite();
            }
        }
        for (j, _) in bad.iter().enumerate().filter(|(_, b)| **b) {
            self.diverged[j] = true;
            if let Some(state) = &mut self.innovation {
                state.reset(j);
            }
            if let Some((_, main, reference)) = &mut self.lossy {
                let nx = self.x.len() / n;
                main.reset(j, nx);
                if let Some(r) = reference {
                    r.reset(j, nx);
                }
            }
            for buf in [&mut self.x, &mut self.xh, &mut self.xh_ref, &mut self.u] {
                for col in buf.chunks_exact_mut(n) {
                    col[j] = 0.0;
                }
            }
            for acc in &mut self.recon {
                acc[j] = 0.0;
            }
            self.state[j] = 0.0;
            self.cost[j] = 0.0;
        }
    }
}
