//! Records the git commit the binary was built from (manifest `git_commit`),
//! and links the system's OpenBLAS, which provides the BLAS and LAPACK the
//! conic solver (clarabel, for `isac bound`) calls.

use std::process::Command;

fn main() {
    let commit = Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".to_string());
    println!("cargo:rustc-env=ISAC_GIT_COMMIT={commit}");
    println!("cargo:rustc-link-lib=dylib=openblas");
    println!("cargo:rerun-if-changed=.git/HEAD");
    println!("cargo:rerun-if-changed=.git/refs/heads");
}
