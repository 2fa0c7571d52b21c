//! `socialteach demo --quick` end to end, and the detector commands.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failure is the report
#![allow(clippy::disallowed_methods)] // fixtures are written directly

mod common;
use common::run;

fn root(p: &str) -> String {
    format!("{}/../../{p}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn quick_demo_writes_the_report() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("demo").display().to_string();
    let (mg, hs) = (
        root("models/mutual-gaze.json"),
        root("models/hand-selection.json"),
    );
    let (code, stdout, err) = run(&[
        "demo",
        "--quick",
        "--out",
        &out,
        "--mutual-gaze",
        &mg,
        "--hand-selection",
        &hs,
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        stdout.contains("Table I") && stdout.contains("Table IV"),
        "{stdout}"
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(format!("{out}/results.json")).unwrap())
            .unwrap();
    let a = &r["annotation_map"];
    for s in ["constrained", "from-afar", "with-distractors"] {
        for m in ["ours", "distance-based"] {
            let v = a[s][m].as_f64().unwrap();
            assert!((0.0..=100.0).contains(&v), "{s} {m} {v}");
        }
    }
    // With people and a crate nearer than the object the closest blob is never the object.
    assert!(
        a["with-distractors"]["ours"].as_f64().unwrap()
            > a["with-distractors"]["distance-based"].as_f64().unwrap() + 30.0,
        "{a}"
    );
    let d = &r["detection_map"]["test"]["constrained"]["ours"];
    assert!(d["small"].is_number() && d["big"].is_number(), "{d}");
    let md = std::fs::read_to_string(format!("{out}/report.md")).unwrap();
    assert!(md.contains("(84.4)") && md.contains("State traces"), "{md}");
    assert!(
        md.contains("of the 15 cells where the paper shows it ahead"),
        "{md}"
    );
    assert!(
        stdout.contains("gap check: Ours is ahead of the baseline by at least 5 points in"),
        "{stdout}"
    );
    // The sizes it ran with.
    assert_eq!(r["config"]["train_frames"], 70, "{}", r["config"]);
    assert_eq!(r["config"]["test_frames"], 16, "{}", r["config"]);
    let html = std::fs::read_to_string(format!("{out}/report.html")).unwrap();
    assert!(html.contains("<table>") && html.contains("strips/with-distractors-ours.png"));
    let strip = image::open(format!("{out}/strips/with-distractors-ours.png")).unwrap();
    assert_eq!(strip.height(), 160);
    // The bar charts: embedded in both reports, drawn (not blank), one group per cell.
    for plot in [
        "table-1-annotation",
        "detection-test",
        "detection-test-shifted",
    ] {
        let rel = format!("plots/{plot}.png");
        assert!(md.contains(&rel) && html.contains(&rel), "{rel}");
        let img = image::open(format!("{out}/{rel}")).unwrap().to_rgb8();
        let ours_blue = img.pixels().filter(|p| p.0 == [40, 110, 200]).count();
        assert!(
            ours_blue > 1000,
            "{rel}: {ours_blue} pixels of the 'ours' bars"
        );
    }
    let t1 = image::open(format!("{out}/plots/table-1-annotation.png")).unwrap();
    let det = image::open(format!("{out}/plots/detection-test.png")).unwrap();
    assert!(det.width() > 2 * t1.width(), "9 groups against 3");
    let ev = std::fs::read_to_string(format!(
        "{out}/sequences/constrained/025_mug/ours/events.jsonl"
    ))
    .unwrap();
    assert!(ev.lines().any(|l| l.contains("\"kind\":\"annotation\"")));
    assert!(ev.lines().any(|l| l.contains("angles:i")));
    // Frames are not written without --keep-frames; the truth of every frame is.
    assert!(!std::path::Path::new(&format!("{out}/sessions")).exists());
    let truth = std::fs::read_to_string(format!(
        "{out}/sequences/with-distractors/025_mug/distance-based/truth.jsonl"
    ))
    .unwrap();
    assert_eq!(truth.lines().count(), 70);
    let first: serde_json::Value = serde_json::from_str(truth.lines().next().unwrap()).unwrap();
    assert_eq!(first["truth"]["scenario"], "with-distractors", "{first}");
    let gt: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(format!("{out}/sequences/test/025_mug/ground_truth.json"))
            .unwrap(),
    )
    .unwrap();
    assert_eq!(gt["images"].as_array().unwrap().len(), 16);
    // Where the time went, by part, in results.json and the report.
    let p = &r["profile_s"];
    for part in [
        "render frames",
        "proposals",
        "features",
        "FALKON + RLS",
        "detect (scoring)",
    ] {
        assert!(p[part].as_f64().unwrap() > 0.0, "{part}: {p}");
    }
    assert!(p.get("write frames (PNG)").is_none(), "{p}");
    assert!(md.contains("Where the time goes"), "{md}");

    // Without the cue models: a clear error.
    let (code, _, err) = run(&[
        "demo",
        "--quick",
        "--out",
        &out,
        "--mutual-gaze",
        "nope.json",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("nope.json not found"), "{err}");
}

#[test]
fn train_detect_forget_and_bad_inputs() {
    let tmp = tempfile::tempdir().unwrap();
    let p = |n: &str| tmp.path().join(n).display().to_string();
    for (o, frames) in [("025_mug", "12"), ("011_banana", "12")] {
        let (code, _, err) = run(&[
            "sim",
            "--scenario",
            "constrained",
            "--objects",
            o,
            "--frames",
            frames,
            "--seed",
            "3",
            "--out",
            &p("s"),
        ]);
        assert_eq!(code, 0, "{err}");
    }
    let (mug, banana) = (p("s/025_mug"), p("s/011_banana"));
    let (code, out, err) = run(&[
        "train",
        "--annotations",
        &format!("{mug}/ground_truth.json"),
        "--images",
        &mug,
        "--annotations",
        &format!("{banana}/ground_truth.json"),
        "--images",
        &banana,
        "--out",
        &p("m.json"),
    ]);
    assert_eq!(code, 0, "{err}");
    let r: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(r["classes"], serde_json::json!(["011_banana", "025_mug"]));
    let (code, out, err) = run(&[
        "detect",
        "--model",
        &p("m.json"),
        "--images",
        &mug,
        "--out",
        &p("d.json"),
    ]);
    assert_eq!(code, 0, "{err}");
    let r: serde_json::Value = serde_json::from_str(&out).unwrap();
    // The session's own category keeps its id; the other class gets the next one.
    assert_eq!(r["category_ids"]["025_mug"], 1);
    assert_eq!(r["category_ids"]["011_banana"], 2);
    let (code, out, err) = run(&[
        "eval",
        "--gt",
        &format!("{mug}/ground_truth.json"),
        "--dt",
        &p("d.json"),
    ]);
    // Detections of a class the ground truth lacks are left out, as pycocotools leaves them
    // out, and counted.
    assert_eq!(code, 0, "{err}");
    let r: serde_json::Value = serde_json::from_str(&out).unwrap();
    let all: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(p("d.json")).unwrap()).unwrap();
    let banana_dets = all.iter().filter(|d| d["category_id"] == 2).count();
    assert!(
        banana_dets > 0,
        "the banana class gave no detection to leave out"
    );
    assert_eq!(r["ignored_detections"], banana_dets);
    assert_eq!(r["detections"], all.len() - banana_dets);
    assert_eq!(
        r["ap50_per_class"]
            .as_object()
            .unwrap()
            .keys()
            .collect::<Vec<_>>(),
        ["025_mug"]
    );
    assert!(
        err.contains(&format!("note: {banana_dets} detections of categories")),
        "{err}"
    );
    let (code, out, err) = run(&["forget", "--model", &p("m.json"), "--label", "011_banana"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("\"classes\":[\"025_mug\"]"), "{out}");
    let (code, _, err) = run(&["forget", "--model", &p("m.json"), "--label", "011_banana"]);
    assert_eq!(code, 2);
    assert!(err.contains("no class \"011_banana\""), "{err}");

    // Bad inputs.
    let (code, _, err) = run(&[
        "train",
        "--annotations",
        &format!("{mug}/ground_truth.json"),
        "--annotations",
        &format!("{banana}/ground_truth.json"),
        "--images",
        &mug,
        "--out",
        &p("x.json"),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("2 --annotations but 1 --images"), "{err}");
    let (code, out, err) = run(&[
        "train",
        "--annotations",
        &format!("{mug}/ground_truth.json"),
        "--images",
        &mug,
        "--features",
        "cnn",
        "--proposals",
        "cnn",
        "--out",
        &p("cnn.json"),
    ]);
    if cfg!(feature = "perception") {
        // The CNN path end to end: RoI features and proposals of the object network.
        assert_eq!(code, 0, "{err}");
        let r: serde_json::Value = serde_json::from_str(&out).unwrap();
        assert_eq!(r["features"], "centernet-roi", "{r}");
        assert_eq!(r["proposals"], "centernet", "{r}");
        let (code, out, err) = run(&[
            "detect",
            "--model",
            &p("cnn.json"),
            "--images",
            &mug,
            "--proposals",
            "cnn",
            "--out",
            &p("cnn-d.json"),
        ]);
        assert_eq!(code, 0, "{err}");
        assert!(out.contains("\"detections\""), "{out}");
        let (code, out, err) = run(&[
            "eval",
            "--gt",
            &format!("{mug}/ground_truth.json"),
            "--dt",
            &p("cnn-d.json"),
        ]);
        assert_eq!(code, 0, "{err}");
        let e: serde_json::Value = serde_json::from_str(&out).unwrap();
        // On its own training frames the mug is found.
        assert!(e["map50"].as_f64().unwrap() > 0.5, "{e}");
    } else {
        assert_eq!(code, 2);
        assert!(err.contains("need the perception models"), "{err}");
    }
    std::fs::write(
        p("res.json"),
        "[{\"image_id\": 0, \"category_id\": 1, \"bbox\": [1, 2, 3, 4], \"score\": 1}]",
    )
    .unwrap();
    std::fs::create_dir_all(p("plain")).unwrap();
    let (code, _, err) = run(&[
        "train",
        "--annotations",
        &p("res.json"),
        "--images",
        &p("plain"),
        "--out",
        &p("x.json"),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("has no ground_truth.json"), "{err}");
    let mut gt: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(format!("{mug}/ground_truth.json")).unwrap())
            .unwrap();
    gt["annotations"][0]["bbox"] = serde_json::json!([700.0, 10.0, 30.0, 30.0]);
    gt["annotations"][0]["area"] = serde_json::json!(900.0);
    std::fs::write(p("gt-out.json"), gt.to_string()).unwrap();
    let (code, _, err) = run(&[
        "train",
        "--annotations",
        &p("gt-out.json"),
        "--images",
        &mug,
        "--out",
        &p("x.json"),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("outside the 640x480 image"), "{err}");
}
