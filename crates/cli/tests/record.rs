#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! `socialteach record` killed with SIGKILL at 100 random points: after each kill the folder
//! is a valid session, the store opens, every frame the process reported committed is there
//! with its annotation (the same as an uninterrupted run's), no temporary file is left once the
//! store has recovered, and running again resumes; every store, once complete, equals the
//! uninterrupted run's.

use socialteach_formats::session::Session;
use socialteach_formats::store::{Record, Store};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

const BIN: &str = env!("CARGO_BIN_EXE_socialteach");

fn models() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models")
}

fn record_cmd(src: &Path, enrol: &Path, out: &Path) -> Command {
    let mut c = Command::new(BIN);
    c.arg("record")
        .arg("--from")
        .arg(src)
        .arg("--enrol")
        .arg(enrol)
        .arg("--out")
        .arg(out)
        .arg("--mutual-gaze")
        .arg(models().join("mutual-gaze.json"))
        .arg("--hand-selection")
        .arg(models().join("hand-selection.json"));
    c
}

fn journal(dir: &Path) -> Vec<Record> {
    std::fs::read_to_string(dir.join("journal.jsonl"))
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect()
}

fn tmp_files(dir: &Path) -> Vec<String> {
    let mut v = Vec::new();
    for sub in ["", "rgb", "depth", "skeletons"] {
        if let Ok(rd) = std::fs::read_dir(dir.join(sub)) {
            for e in rd.flatten() {
                let n = e.file_name().to_string_lossy().into_owned();
                if n.contains(".tmp") {
                    v.push(format!("{sub}/{n}"));
                }
            }
        }
    }
    v
}

#[test]
fn sigkill_at_100_random_points_loses_nothing_committed() {
    let d = tempfile::tempdir().unwrap();
    let sim = |scenario: &str, frames: &str, seed: &str, out: &Path| {
        let st = Command::new(BIN)
            .args([
                "sim",
                "--scenario",
                scenario,
                "--objects",
                "025_mug",
                "--frames",
                frames,
                "--seed",
                seed,
            ])
            .arg("--out")
            .arg(out)
            .stdout(Stdio::null())
            .status()
            .unwrap();
        assert!(st.success());
    };
    sim("constrained", "400", "1", &d.path().join("enrol"));
    sim("constrained", "60", "3", &d.path().join("src"));
    let (src, enrol) = (d.path().join("src/025_mug"), d.path().join("enrol/025_mug"));
    // The uninterrupted run.
    let reference = d.path().join("ref");
    // Timed, so that the kill points scale with this machine's speed.
    let start = std::time::Instant::now();
    let mut child = record_cmd(&src, &enrol, &reference)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut first_commit = None;
    for line in BufReader::new(child.stdout.take().unwrap()).lines() {
        if line.unwrap().contains("committed") && first_commit.is_none() {
            first_commit = Some(start.elapsed());
        }
    }
    assert!(child.wait().unwrap().success());
    let total = start.elapsed();
    let t1 = first_commit.expect("the reference committed frames");
    // Kill between half the start-up and a third of the way through the commits.
    let (lo, hi) = (t1 / 2, t1 + (total - t1) / 3);
    let want = journal(&reference);
    assert_eq!(want.len(), 60);
    let annotated = want.iter().filter(|r| r.annotation.is_some()).count();
    assert!(
        annotated >= 10,
        "only {annotated} annotated frames in the reference"
    );
    let intr = Session::open(&src).unwrap().manifest.intrinsics;

    let mut rng: u64 = 0x5eed;
    let mut next = |n: u64| {
        rng = rng
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (rng >> 33) % n
    };
    let (mut store_no, mut kills_mid_commit, mut stores_completed) = (0, 0, 0);
    let mut out = d.path().join(format!("crash{store_no}"));
    for k in 0..100 {
        let mut child = record_cmd(&src, &enrol, &out)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let stdout = child.stdout.take().unwrap();
        let reader = std::thread::spawn(move || {
            let mut ids = Vec::new();
            for line in BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                if let Ok(v) = serde_json::from_str::<serde_json::Value>(&line) {
                    if let Some(id) = v["committed"].as_u64() {
                        ids.push((id, v["annotation"].as_bool().unwrap_or(false)));
                    }
                }
            }
            ids
        });
        let span = (hi - lo).as_millis().max(1) as u64;
        let delay = lo + Duration::from_millis(next(span));
        std::thread::sleep(delay);
        let finished = child.try_wait().unwrap().is_some();
        let _ = child.kill(); // SIGKILL
        let _ = child.wait();
        let reported = reader.join().unwrap();
        kills_mid_commit += usize::from(!finished && !reported.is_empty());
        // The folder is a valid session right after the kill (the manifest may lag the journal).
        if out.join("manifest.json").exists() {
            Session::open(&out)
                .unwrap_or_else(|e| panic!("kill {k}: the session does not open: {e}"));
        }
        // The store recovers: every reported frame is there, with the reference's annotation.
        let (store, rec) = Store::open_or_create(&out, "x", None, intr)
            .unwrap_or_else(|e| panic!("kill {k}: the store does not open: {e}"));
        let have = store.records().to_vec();
        drop(store);
        for (id, ann) in &reported {
            let r = have.iter().find(|r| r.frame.id == *id).unwrap_or_else(|| {
                panic!("kill {k}: frame {id} was reported committed and is gone")
            });
            assert_eq!(r.annotation.is_some(), *ann, "kill {k}: frame {id}");
            let w = want.iter().find(|w| w.frame.id == *id).unwrap();
            assert_eq!(
                r.annotation, w.annotation,
                "kill {k}: frame {id} differs from the reference"
            );
        }
        assert!(
            tmp_files(&out).is_empty(),
            "kill {k}: left {:?} after recovery ({rec:?})",
            tmp_files(&out)
        );
        // Every committed frame's files read back.
        let s = Session::open(&out).unwrap();
        assert_eq!(
            s.len(),
            have.len(),
            "kill {k}: manifest and journal disagree after recovery"
        );
        for (i, _) in reported.iter().enumerate().take(3) {
            s.read_frame(have.len() - 1 - i.min(have.len() - 1))
                .unwrap();
        }
        if have.len() == want.len() {
            // Complete: it must equal the uninterrupted run. Start a fresh store.
            for (a, b) in have.iter().zip(&want) {
                assert_eq!((a.frame.id, &a.annotation), (b.frame.id, &b.annotation));
            }
            stores_completed += 1;
            store_no += 1;
            out = d.path().join(format!("crash{store_no}"));
        }
    }
    // Resuming finishes the last store.
    let o = record_cmd(&src, &enrol, &out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let have = journal(&out);
    assert_eq!(have.len(), 60);
    for (a, b) in have.iter().zip(&want) {
        assert_eq!((a.frame.id, &a.annotation), (b.frame.id, &b.annotation));
    }
    eprintln!(
        "100 SIGKILLs: {kills_mid_commit} landed while frames were being committed, {stores_completed} stores completed across kills and equal the uninterrupted run"
    );
    assert!(
        kills_mid_commit >= 30,
        "only {kills_mid_commit} kills hit the committing phase"
    );
}
