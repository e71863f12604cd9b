//! Running the real `rfog` binary from the repository root, as a user would.
#![allow(dead_code)] // each test binary uses its own subset

use std::path::PathBuf;
use std::process::{Command, Output};

/// The repository root (where `examples/` is).
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Runs `rfog` with arguments from the repository root.
pub fn rfog(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rfog"))
        .current_dir(repo())
        .args(args)
        .output()
        .unwrap()
}

/// The JSON on stdout of a successful run.
pub fn json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}
