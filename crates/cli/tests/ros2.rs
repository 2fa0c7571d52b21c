#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! ROS 2 recordings in and out, checked by independent readers and writers from PyPI:
//! `export --format mcap` read back by rosbags and by mcap + mcap-ros2-support; a rosbag2
//! recording written by rosbags from a simulated session imported with `import --mcap`, its
//! frames and stamps equal to the session's; bad bags refused with a clear error and nothing
//! written.
#![allow(clippy::disallowed_methods)] // fixtures are written directly

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

const BIN: &str = env!("CARGO_BIN_EXE_socialteach");

fn script(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../ros2/tests")
        .join(name)
}

/// Whether python3 has rosbags, mcap, mcap-ros2-support, numpy and Pillow (a failure where
/// SOCIALTEACH_REQUIRE_PYTHON is set, as in CI).
fn have_python() -> bool {
    let ok = Command::new("python3")
        .args(["-c", "import rosbags, mcap, mcap_ros2, numpy, PIL"])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        if std::env::var_os("SOCIALTEACH_REQUIRE_PYTHON").is_some() {
            panic!("python3 with rosbags, mcap, mcap-ros2-support, numpy and Pillow is needed (SOCIALTEACH_REQUIRE_PYTHON is set)");
        }
        eprintln!("skipping: python3 with rosbags, mcap and mcap-ros2-support is missing");
    }
    ok
}

fn sim(frames: usize, out: &Path) -> PathBuf {
    let st = Command::new(BIN)
        .args(["sim", "--scenario", "constrained", "--objects", "025_mug"])
        .args(["--frames", &frames.to_string(), "--seed", "3"])
        .arg("--out")
        .arg(out)
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(st.success());
    out.join("025_mug")
}

fn ours(args: &[&str], paths: &[&Path]) -> std::process::Output {
    let mut c = Command::new(BIN);
    c.args(args);
    for p in paths {
        c.arg(p);
    }
    c.output().unwrap()
}

fn python(args: &[&std::ffi::OsStr]) -> std::process::Output {
    Command::new("python3").args(args).output().unwrap()
}

#[test]
fn an_exported_recording_reads_back_in_rosbags_and_mcap_ros2() {
    if !have_python() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let s = sim(12, &dir.path().join("sim"));
    let file = dir.path().join("session.mcap");
    let o = ours(
        &["export", "--format", "mcap", "--session"],
        &[&s, Path::new("--out"), &file],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let sum: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(sum["frames"], 12, "{sum}");
    assert_eq!(sum["messages"], 36, "{sum}");
    assert!(!dir.path().join("session.mcap.partial").exists());
    let c = python(&[
        script("check_mcap.py").as_os_str(),
        file.as_os_str(),
        s.as_os_str(),
    ]);
    assert!(
        c.status.success(),
        "{}{}",
        String::from_utf8_lossy(&c.stdout),
        String::from_utf8_lossy(&c.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&c.stdout).unwrap();
    assert_eq!(v["profile"], "ros2");
    assert_eq!(v["counts"]["rosbags"]["/camera/camera/color/image_raw"], 12);
    assert_eq!(
        v["counts"]["mcap_ros2"]["/camera/camera/color/camera_info"],
        12
    );
    eprintln!("{v}");
}

/// The frames of a session: (time, rgb bytes, depth in millimetres).
fn frames(s: &Path) -> Vec<(f64, Vec<u8>, Vec<u16>)> {
    let s = socialteach_formats::session::Session::open(s).unwrap();
    (0..s.len())
        .map(|i| {
            let f = s.read_frame(i).unwrap();
            (
                f.timestamp_s,
                f.rgb.as_raw().to_vec(),
                f.depth.to_millimetres(),
            )
        })
        .collect()
}

#[test]
fn a_recording_written_by_rosbags_imports_as_the_session_it_came_from() {
    if !have_python() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let s = sim(10, &d.join("sim"));
    let want = frames(&s);
    // bgr8 colour and 32FC1 metres (NaN where there is no depth), rosbag2 folder, Jazzy;
    // rgb8 and 16UC1 millimetres, Humble.
    for (color, depth, distro) in [
        ("bgr8", "32FC1", "ros2_jazzy"),
        ("rgb8", "16UC1", "ros2_humble"),
    ] {
        let bag = d.join(format!("bag-{depth}"));
        let w = python(&[
            script("write_bag.py").as_os_str(),
            s.as_os_str(),
            bag.as_os_str(),
            "--color".as_ref(),
            color.as_ref(),
            "--depth".as_ref(),
            depth.as_ref(),
            "--distro".as_ref(),
            distro.as_ref(),
        ]);
        assert!(w.status.success(), "{}", String::from_utf8_lossy(&w.stderr));
        let out = d.join(format!("imported-{depth}"));
        let o = ours(&["import", "--mcap"], &[&bag, Path::new("--out"), &out]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let sum: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(sum["frames"], 10, "{sum}");
        assert_eq!(sum["unpaired"], 0, "{sum}");
        let got = frames(&out);
        assert_eq!(got.len(), want.len());
        for (i, (g, w)) in got.iter().zip(&want).enumerate() {
            assert!(
                (g.0 - w.0).abs() < 1e-9,
                "frame {i}: time {} vs {}",
                g.0,
                w.0
            );
            assert!(g.1 == w.1, "frame {i}: colour differs ({color})");
            assert!(g.2 == w.2, "frame {i}: depth differs ({depth})");
        }
        // Every command that takes a session takes it: the baseline annotation on depth.
        let a = ours(
            &["annotate", "--method", "distance", "--session"],
            &[
                &out,
                Path::new("--out"),
                &d.join(format!("ann-{depth}.json")),
            ],
        );
        assert!(a.status.success(), "{}", String::from_utf8_lossy(&a.stderr));
        eprintln!("{color} + {depth} ({distro}): {sum}");
    }
}

#[test]
fn bad_recordings_are_refused_with_the_reason_and_nothing_is_written() {
    if !have_python() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let s = sim(4, &d.join("sim"));
    let write = |name: &str, extra: &[&str]| -> PathBuf {
        let bag = d.join(name);
        let writer = script("write_bag.py");
        let mut args: Vec<&std::ffi::OsStr> =
            vec![writer.as_os_str(), s.as_os_str(), bag.as_os_str()];
        args.extend(extra.iter().map(|a| std::ffi::OsStr::new(*a)));
        let w = python(&args);
        assert!(w.status.success(), "{}", String::from_utf8_lossy(&w.stderr));
        bag
    };
    let refused = |bag: &Path, says: &str| {
        let out = d.join("out");
        let o = ours(&["import", "--mcap"], &[bag, Path::new("--out"), &out]);
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(says), "{bag:?}: {err}");
        assert!(!out.exists() && !d.join("out.partial").exists(), "{err}");
        err
    };
    let no_info = write("no-info", &["--no-camera-info"]);
    refused(
        &no_info,
        "no camera info on /camera/camera/color/camera_info",
    );
    let yuv = write("yuv", &["--color", "yuv422"]);
    refused(&yuv, "colour encoding \"yuv422\"");
    // A bare .mcap cut in half.
    let good = write("good", &[]);
    let mcap = std::fs::read_dir(&good)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|x| x == "mcap"))
        .unwrap();
    let bytes = std::fs::read(&mcap).unwrap();
    let cut = d.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let e = refused(&cut, "cut.mcap");
    eprintln!("truncated: {e}");
    refused(&d.join("sim"), "no metadata.yaml");
    // The whole file imports.
    let o = ours(
        &["import", "--mcap"],
        &[&mcap, Path::new("--out"), &d.join("ok")],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn record_writes_what_it_acquired_as_a_ros_2_recording_too() {
    if !have_python() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let s = sim(8, &d.join("sim"));
    let enrol = {
        let st = Command::new(BIN)
            .args(["sim", "--scenario", "constrained", "--objects", "025_mug"])
            .args(["--frames", "400", "--seed", "1", "--out"])
            .arg(d.join("enrol"))
            .stdout(Stdio::null())
            .status()
            .unwrap();
        assert!(st.success());
        d.join("enrol/025_mug")
    };
    let (store, file) = (d.join("store"), d.join("store.mcap"));
    let o = ours(
        &["record", "--from"],
        &[
            &s,
            Path::new("--out"),
            &store,
            Path::new("--mcap"),
            &file,
            Path::new("--enrol"),
            &enrol,
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let c = python(&[
        script("check_mcap.py").as_os_str(),
        file.as_os_str(),
        store.as_os_str(),
    ]);
    assert!(
        c.status.success(),
        "{}{}",
        String::from_utf8_lossy(&c.stdout),
        String::from_utf8_lossy(&c.stderr)
    );
}
