//! What every manifest opens with: which isac wrote it, on which CPU, from
//! which config, and the model it built (plant, controller, sensors).

use serde::{Deserialize, Serialize};

use crate::base::isa;
use crate::config::{Experiment, RawConfig};
use crate::system::System;

/// What every manifest (a run's, `isac bound`'s) opens with: which writer,
/// which config, and the model it built (its keys at the manifest's top level).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Provenance {
    /// The manifest kind ([`crate::output::manifest::FORMAT`] for a run's).
    pub format: String,
    /// The layout version of that kind ([`crate::output::manifest::VERSION`] for a run's).
    pub format_version: u32,
    /// The isac version that wrote it.
    pub isac_version: String,
    /// The git commit isac was built from (`unknown` outside a checkout).
    pub git_commit: String,
    /// The CPU that ran it: its timings are this CPU's (absent from
    /// some committed manifests, e.g. `results/alloc4.json`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cpu: Option<CpuRecord>,
    /// The config file.
    pub config_file: String,
    /// The command-line overrides (`--set`, `--methods`).
    pub overrides: Vec<String>,
    /// The resolved config (defaults and overrides applied).
    pub config: RawConfig,
    /// The master seed.
    pub seed: u64,
    /// The plant's A and B.
    pub plant: PlantRecord,
    /// The LQR gain and the control DARE's solution.
    pub controller: ControllerRecord,
    /// Every sensor's noise and drawn (or given) C^s.
    pub sensors: Vec<SensorRecord>,
}

/// The CPU a manifest's run ran on, and the code path it chose.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct CpuRecord {
    /// The model name (`/proc/cpuinfo`).
    pub model: String,
    /// Of the vector extensions isac dispatches on, those the CPU has.
    pub features: Vec<String>,
    /// The closed loop's, PCA's and the noise's code path
    /// (`portable`, `avx2`, `avx512f`; see `ISAC_SIMD`).
    pub simd: String,
}

impl CpuRecord {
    /// This CPU, and the path `ISAC_SIMD` lets it take.
    pub fn this() -> Self {
        CpuRecord {
            model: isa::cpu_model(),
            features: isa::cpu_features().into_iter().map(String::from).collect(),
            simd: isa::backend().name().to_string(),
        }
    }
}

impl Provenance {
    /// The provenance of a `format` manifest (layout `version`) of `exp`'s `system`.
    pub fn of(format: &str, version: u32, exp: &Experiment, system: &System) -> Self {
        Provenance {
            format: format.to_string(),
            format_version: version,
            isac_version: env!("CARGO_PKG_VERSION").to_string(),
            git_commit: env!("ISAC_GIT_COMMIT").to_string(),
            cpu: Some(CpuRecord::this()),
            config_file: exp.source.clone(),
            overrides: exp.overrides.clone(),
            config: exp.raw.clone(),
            seed: exp.seed(),
            plant: PlantRecord {
                a: by_rows(&system.plant.a),
                b: by_rows(&system.plant.b),
            },
            controller: ControllerRecord {
                k: by_rows(&system.lqr.k),
                p: by_rows(&system.lqr.p),
            },
            sensors: system
                .sensors
                .iter()
                .enumerate()
                .map(|(index, s)| SensorRecord {
                    index,
                    noise: s.noise,
                    c: s.c.row_iter().map(|r| r.iter().copied().collect()).collect(),
                })
                .collect(),
        }
    }
}

/// `plant`: x_{t+1} = A x_t + B u_t + v_t.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PlantRecord {
    /// A, by rows.
    #[serde(rename = "A")]
    pub a: Vec<Vec<f64>>,
    /// B, by rows.
    #[serde(rename = "B")]
    pub b: Vec<Vec<f64>>,
}

/// `controller`: u = -K (x^ - x_desired), P the control DARE's solution.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ControllerRecord {
    /// K, by rows.
    #[serde(rename = "K")]
    pub k: Vec<Vec<f64>>,
    /// P, by rows.
    #[serde(rename = "P")]
    pub p: Vec<Vec<f64>>,
}

/// `sensors[]`: y^s = C^s x + w^s, w^s ~ N(0, noise I).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SensorRecord {
    /// Sensor index.
    pub index: usize,
    /// r_s.
    pub noise: f64,
    /// C^s, by rows (all `obs_dim` rows drawn).
    #[serde(rename = "C")]
    pub c: Vec<Vec<f64>>,
}

/// A matrix by rows.
pub fn by_rows(m: &nalgebra::DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}
