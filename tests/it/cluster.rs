//! The distributed path on a real engine: `tests/cluster/slurm.sh` starts a single-node Slurm
//! cluster (installing Debian's slurm-wlm and munge if needed, which needs root), submits the
//! shipped `sweeps/cluster/slurm.sbatch` as a 3-task array job on the smoke sweep, merges the
//! shards and checks the tables against a single-process run, then stops its daemons.
//!
//! It runs when `CI=true` (as in `.ci/run`) or `DRIFTSWEEP_SLURM_TEST=1`; elsewhere it says how
//! to opt in, because it installs system packages and starts daemons.

use crate::support::root;
use std::process::Command;

#[test]
fn slurm_array_job_shards_merge_into_the_single_run() {
    let opted_in =
        std::env::var("CI").is_ok_and(|v| v == "true") || std::env::var_os("DRIFTSWEEP_SLURM_TEST").is_some();
    if !opted_in {
        eprintln!(
            "slurm integration test not run: set DRIFTSWEEP_SLURM_TEST=1 (needs root; installs slurm-wlm and munge)"
        );
        return;
    }
    let o = Command::new("bash")
        .arg(root().join("tests/cluster/slurm.sh"))
        .arg(env!("CARGO_BIN_EXE_driftsweep"))
        .current_dir(root())
        .output()
        .expect("bash runs");
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "slurm.sh failed:\n{out}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        out.contains("merged episodes.csv is identical") && out.contains("merged cells.csv is identical"),
        "{out}"
    );
}
