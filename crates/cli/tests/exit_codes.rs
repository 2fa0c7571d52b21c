#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failure is the report
#![allow(clippy::disallowed_methods)] // fixtures are written directly
//! The exit code follows from what went wrong, not from the command (docs/commands.md): bad
//! input 2, a missing file 3, a peer on the network that is not there 5; and the whole chain
//! of causes is printed.

use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_socialteach");

fn run(args: &[&str]) -> (Option<i32>, String) {
    let o = Command::new(BIN)
        .args(args)
        .env("RUST_LOG", "error")
        .output()
        .unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn each_kind_of_failure_has_its_exit_code_and_its_causes() {
    let tmp = tempfile::tempdir().unwrap();
    // Bad input: a keypoint file that is not JSON.
    let bad = tmp.path().join("x_keypoints.json");
    std::fs::write(&bad, "{ not json").unwrap();
    let (code, err) = run(&["inspect", bad.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.starts_with("error: "), "{err}");
    // A parameter out of its range, checked by the configuration's own guard.
    let (code, err) = run(&[
        "demo",
        "--quick",
        "--reaction-delay=-1",
        "--out",
        tmp.path().join("demo").to_str().unwrap(),
    ]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("reaction_delay_s (--reaction-delay) = -1: must be finite and >= 0"),
        "{err}"
    );
    // A missing file: exit 3, and the system's own reason as the cause.
    let gone = tmp.path().join("nothing.json");
    let (code, err) = run(&[
        "eval",
        "--gt",
        gone.to_str().unwrap(),
        "--dt",
        gone.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(3), "{err}");
    assert!(err.contains("file not found"), "{err}");
    assert!(err.contains("because: "), "the cause is printed: {err}");
    // A missing detector model and a missing CSV: exit 3 too, from the libraries' own errors.
    let (code, err) = run(&[
        "detect",
        "--model",
        gone.to_str().unwrap(),
        "--images",
        tmp.path().to_str().unwrap(),
        "--out",
        tmp.path().join("dt.json").to_str().unwrap(),
    ]);
    assert_eq!(code, Some(3), "{err}");
    assert!(err.contains("nothing.json"), "{err}");
    let (code, err) = run(&[
        "classifier",
        "fit",
        "--method",
        "svm",
        "--data",
        gone.to_str().unwrap(),
        "--out",
        tmp.path().join("m.json").to_str().unwrap(),
    ]);
    assert_eq!(code, Some(3), "{err}");
    // The network: a name server that is not there.
    let (code, err) = run(&[
        "run",
        "--yarp",
        "--name-server",
        "127.0.0.1:9",
        "--out",
        tmp.path().join("run").to_str().unwrap(),
    ]);
    assert_eq!(code, Some(5), "{err}");
}
