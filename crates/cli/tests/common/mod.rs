//! Shared by the command-line tests: run the built `socialteach` binary.

use std::process::Command;

/// Runs `socialteach ARGS`: (exit code, stdout, stderr).
pub fn run(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_socialteach"))
        .args(args)
        .output()
        .expect("run socialteach");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}
