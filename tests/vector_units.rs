//! Results do not depend on the CPU's vector units. The same run natively
//! and under `qemu-x86_64 -cpu Haswell` (a CPU with AVX2 and FMA but no
//! AVX-512, emulated instruction by instruction) gives the same rows, and its
//! autoencoder the same training, bit for bit: on an AVX-512 machine this
//! compares the AVX-512 paths (the closed loop's, the noise's, burn's
//! element-wise kernels') with the AVX2 ones. Nor do they depend on the
//! CPU's cache geometry, from which gemm would otherwise read the matrix
//! products' blocking (vendor/gemm-common/README.md).
//!
//! Both tests need a tool a bare machine may lack: `qemu-x86_64` (Debian's
//! `qemu-user`) and `unshare` with user namespaces (util-linux). Without it
//! they print why and pass; `.ci/run` installs the tools and sets
//! `ISAC_REQUIRE_TOOLS=1`, which makes a missing tool a failure.

use crate::util::*;

/// The paper's network (512-1024-512) at obs 20, k = 4, on a few hundred
/// training samples: the products have the paper's widths, and the whole
/// run takes seconds natively and about a minute emulated.
pub(crate) const WIDE: &str = r#"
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
restarts_below_pca = 0
[[sweep]]
methods = ["uc", "pca", "ae"]
modes = ["online"]
obs_dims = [20]
comp_dims = [4]
"#;

/// `isac run wide.toml` into (and with its model cache in) `out`.
pub(crate) fn wide_run(out: &str) -> Vec<&str> {
    vec!["run", "wide.toml", "--out", out, "--cache", out, "--threads", "2", "-q"]
}

/// The WIDE runs into `a` and `b` in `d` gave the same rows and the same
/// one training.
pub(crate) fn assert_same_wide_runs(d: &Dir, a: &str, b: &str) {
    assert_eq!(
        rows_without_time(&d.join(format!("{a}/wide.csv"))),
        rows_without_time(&d.join(format!("{b}/wide.csv")))
    );
    let (a, b) = (
        d.manifest(&format!("{a}/wide.json")),
        d.manifest(&format!("{b}/wide.json")),
    );
    assert_eq!(trainings(&a).len(), 1);
    assert_eq!(trainings(&a), trainings(&b));
}

/// The autoencoder's trainings of a manifest: (epochs, best epoch, best
/// validation MSE) per model.
pub(crate) fn trainings(m: &isac::output::manifest::Manifest) -> Vec<(usize, usize, f64)> {
    m.fits
        .iter()
        .filter_map(|f| {
            f.training
                .as_ref()
                .map(|t| (t.epochs_run, t.best_epoch, t.best_validation_mse))
        })
        .collect()
}

#[cfg(target_os = "linux")]
#[test]
fn rows_and_training_are_the_same_whatever_the_cpus_l1_cache() {
    // The same run natively and with /sys/devices/system/cpu replaced (in a
    // mount namespace of its own, `unshare` from util-linux) by a copy whose
    // L1 data caches are 48 KiB 12-way, as on recent Intel and AMD cores:
    // unpatched, gemm blocks the 1024-wide products by 1024 there and by
    // 512 on a 32 KiB 8-way L1, and the trained models differ.
    let namespaces = ["--user", "--map-root-user", "--mount", "true"];
    if !tool_works("unshare", &namespaces, "the L1-geometry test") {
        return;
    }
    let d = Dir::new();
    d.create("wide.toml", WIDE);
    let sys = std::path::Path::new("/sys/devices/system/cpu");
    let mut copied = 0;
    for cpu in std::fs::read_dir(sys).unwrap().map(|e| e.unwrap().path()) {
        let name = cpu.file_name().unwrap().to_string_lossy().into_owned();
        if !name.starts_with("cpu") || !cpu.join("cache").is_dir() {
            continue;
        }
        for index in std::fs::read_dir(cpu.join("cache")).unwrap().map(|e| e.unwrap().path()) {
            let index_name = index.file_name().unwrap().to_string_lossy().into_owned();
            if !index_name.starts_with("index") {
                continue;
            }
            let to = format!("fake/{name}/cache/{index_name}");
            d.mkdir(&to);
            for file in [
                "type",
                "level",
                "size",
                "ways_of_associativity",
                "coherency_line_size",
                "shared_cpu_list",
            ] {
                let text = std::fs::read_to_string(index.join(file)).unwrap_or_default();
                d.create(&format!("{to}/{file}"), text);
            }
            if std::fs::read_to_string(index.join("level")).unwrap().trim() == "1" {
                d.create(&format!("{to}/size"), "48K\n");
                d.create(&format!("{to}/ways_of_associativity"), "12\n");
                copied += 1;
            }
        }
    }
    assert!(copied > 0, "no L1 cache under {}", sys.display());
    d.isac(&wide_run("native")).ok();
    d.command("unshare")
        .args(["--user", "--map-root-user", "--mount", "sh", "-c"])
        .arg(format!(
            "mount --bind fake {} && {} {}",
            sys.display(),
            env!("CARGO_BIN_EXE_isac"),
            wide_run("l1").join(" ")
        ))
        .ok();
    assert_same_wide_runs(&d, "native", "l1");
}

#[cfg(target_arch = "x86_64")]
#[test]
fn rows_and_training_are_the_same_on_a_cpu_without_avx512() {
    if !tool_works(
        "qemu-x86_64",
        &["-cpu", "Haswell", "/bin/true"],
        "the emulated-Haswell test",
    ) {
        return;
    }
    let d = Dir::new();
    d.create("wide.toml", WIDE);
    d.isac(&wide_run("native")).ok();
    let mut emulated = d.command("qemu-x86_64");
    emulated
        .args(["-cpu", "Haswell", env!("CARGO_BIN_EXE_isac")])
        .args(wide_run("haswell"));
    emulated.ok();
    let haswell = d.manifest("haswell/wide.json");
    let features = |m: &isac::output::manifest::Manifest| m.provenance.cpu.clone().expect("a CPU record").features;
    assert!(
        !features(&haswell).contains(&"avx512f".to_string()),
        "the emulated CPU has no AVX-512"
    );
    assert!(features(&haswell).contains(&"avx2".to_string()));
    assert_eq!(haswell.provenance.cpu.as_ref().unwrap().simd, "avx2");
    assert_same_wide_runs(&d, "native", "haswell");
}
