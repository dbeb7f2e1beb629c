//! Results do not depend on the CPU's vector units. The same run natively
//! and under `qemu-x86_64 -cpu Haswell` (a CPU with AVX2 and FMA but no
//! AVX-512, emulated instruction by instruction) gives the same rows, and its
//! autoencoder the same training, bit for bit: on an AVX-512 machine this
//! compares the AVX-512 paths (the closed loop's, the noise's, burn's
//! element-wise kernels') with the AVX2 ones. qemu-user is Debian's
//! `qemu-user` package, which `.ci/run` installs.

use crate::util::*;

/// The paper's network (512-1024-512) at obs 20, k = 4, on a few hundred
/// training samples: the products have the paper's widths, and the whole
/// run takes seconds natively and about a minute emulated.
const WIDE: &str = r#"
name = "wide"
seed = 1
[plant]
q_goal = 1.0
r_goal = 0.01
[[sensors]]
obs_dim = 20
[simulation]
train_rounds = 4
test_rounds = 8
steps = 40
[autoencoder]
batch_size = 128
epochs = 1
[[sweep]]
methods = ["uc", "pca", "ae"]
modes = ["online"]
obs_dims = [20]
comp_dims = [4]
"#;

#[cfg(target_arch = "x86_64")]
#[test]
fn rows_and_training_are_the_same_on_a_cpu_without_avx512() {
    let d = Dir::new();
    d.create("wide.toml", WIDE);
    fn run(out: &str) -> Vec<&str> {
        vec!["run", "wide.toml", "--out", out, "--cache", out, "--threads", "2", "-q"]
    }
    d.isac(&run("native")).ok();
    let mut emulated = d.command("qemu-x86_64");
    emulated
        .args(["-cpu", "Haswell", env!("CARGO_BIN_EXE_isac")])
        .args(run("haswell"))
        .env("OPENBLAS_NUM_THREADS", "1");
    emulated.ok();
    let (native, haswell) = (d.manifest("native/wide.json"), d.manifest("haswell/wide.json"));
    let features = |m: &isac::output::manifest::Manifest| m.provenance.cpu.clone().expect("a CPU record").features;
    assert!(
        !features(&haswell).contains(&"avx512f".to_string()),
        "the emulated CPU has no AVX-512"
    );
    assert!(features(&haswell).contains(&"avx2".to_string()));
    assert_eq!(haswell.provenance.cpu.as_ref().unwrap().simd, "avx2");
    assert_eq!(
        rows_without_time(&d.join("native/wide.csv")),
        rows_without_time(&d.join("haswell/wide.csv"))
    );
    let trained = |m: &isac::output::manifest::Manifest| {
        m.fits
            .iter()
            .filter_map(|f| {
                f.training
                    .as_ref()
                    .map(|t| (t.epochs_run, t.best_epoch, t.best_validation_mse))
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(trained(&native).len(), 1);
    assert_eq!(trained(&native), trained(&haswell));
}
