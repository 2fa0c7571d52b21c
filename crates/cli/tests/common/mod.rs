//! Shared by the command-line tests: run the built `socialteach` binary.

use std::process::Command;

/// Runs `socialteach ARGS`: (exit code, stdout, stderr).
#[allow(dead_code)] // not every test file uses it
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

/// Runs `socialteach ARGS` in the folder `dir`, as a user outside the repository would, with no
/// `SOCIALTEACH_MODELS`: (exit code, stdout, stderr).
#[allow(dead_code)] // not every test file uses it
pub fn run_in(dir: &std::path::Path, args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_socialteach"))
        .args(args)
        .current_dir(dir)
        .env_remove("SOCIALTEACH_MODELS")
        .output()
        .expect("run socialteach");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}
