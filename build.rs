//! Records the git commit of the build (for manifests); "unknown" outside a git checkout.
//!
//! Also links the `driftsweep` binary as a position-dependent executable (`-no-pie`): a PIE of
//! this size (polars is linked in) carries 56 k relative relocations that the dynamic loader applies
//! at every start, writing about 340 pages of `.data.rel.ro` (one copy-on-write page fault each).
//! A `driftsweep run` is a short process (issue 15 measures whole processes), and without them it
//! takes 0.8 M fewer instructions and 346 fewer page faults (838 → 492). Only the binary is
//! affected (`rustc-link-arg-bins`, on Linux); the library, tests and benches link as before.
fn main() {
    let commit = std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".to_string());
    println!("cargo:rustc-env=DRIFTSWEEP_GIT_COMMIT={commit}");
    if std::env::var("CARGO_CFG_TARGET_OS").as_deref() == Ok("linux") {
        println!("cargo:rustc-link-arg-bins=-no-pie");
    }
    println!("cargo:rerun-if-changed=.git/HEAD");
    println!("cargo:rerun-if-changed=.git/refs/heads");
}
