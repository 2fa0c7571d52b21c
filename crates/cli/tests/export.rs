#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! `socialteach export`: COCO that pycocotools loads and YOLO that an independent checker
//! (`scripts/check_yolo.py`) accepts, from ground truth and from the loop's annotations.
#![allow(clippy::disallowed_methods)] // fixtures are written directly

use std::path::Path;
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_socialteach");

fn run(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

fn python_ok() -> bool {
    let ok = Command::new("python3")
        .args(["-c", "import pycocotools, yaml, PIL"])
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        if std::env::var_os("SOCIALTEACH_REQUIRE_PYTHON").is_some() {
            panic!("python3 with pycocotools, PyYAML and Pillow is needed (SOCIALTEACH_REQUIRE_PYTHON is set)");
        }
        eprintln!(
            "skipping the python checks: python3 with pycocotools, PyYAML and Pillow is missing"
        );
    }
    ok
}

fn python(code: &str, arg: &Path) -> String {
    let o = Command::new("python3")
        .arg("-c")
        .arg(code)
        .arg(arg)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn exports_load_in_pycocotools_and_pass_the_yolo_checker() {
    let d = tempfile::tempdir().unwrap();
    let sess = d.path().join("s");
    let o = run(&[
        "sim",
        "--scenario",
        "constrained",
        "--objects",
        "025_mug,011_banana",
        "--frames",
        "12",
        "--out",
        sess.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mug = sess.join("025_mug");
    let coco = d.path().join("coco");
    let o = run(&[
        "export",
        "--session",
        mug.to_str().unwrap(),
        "--format",
        "coco",
        "--out",
        coco.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(summary["images"], 12);
    // Automatic annotations (COCO results) exported as YOLO.
    let ann = d.path().join("ann.json");
    let o = run(&[
        "annotate",
        "--session",
        mug.to_str().unwrap(),
        "--method",
        "distance",
        "--out",
        ann.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let yolo = d.path().join("yolo");
    let o = run(&[
        "export",
        "--session",
        mug.to_str().unwrap(),
        "--format",
        "yolo",
        "--out",
        yolo.to_str().unwrap(),
        "--annotations",
        ann.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // Bad input: a non-empty output folder, an annotation of a frame the session lacks.
    let o = run(&[
        "export",
        "--session",
        mug.to_str().unwrap(),
        "--format",
        "yolo",
        "--out",
        yolo.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not empty"));
    let loop_ann = d.path().join("loop.json");
    std::fs::write(
        &loop_ann,
        r#"[{"frame_id": 999, "label": "mug", "bbox": {"x0": 1, "y0": 1, "x1": 5, "y1": 5}}]"#,
    )
    .unwrap();
    let o = run(&[
        "export",
        "--session",
        mug.to_str().unwrap(),
        "--format",
        "coco",
        "--out",
        d.path().join("x").to_str().unwrap(),
        "--annotations",
        loop_ann.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("frame 999"));
    if !python_ok() {
        return;
    }
    let out = python(
        "import sys, os\nfrom pycocotools.coco import COCO\nc = COCO(sys.argv[1] + '/annotations.json')\nimgs = c.loadImgs(c.getImgIds())\nassert all(os.path.exists(os.path.join(sys.argv[1], i['file_name'])) for i in imgs)\nprint(len(imgs), len(c.getAnnIds()), [x['name'] for x in c.loadCats(c.getCatIds())])",
        &coco,
    );
    assert!(out.contains("12 12 ['025_mug']"), "{out}");
    let checker = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scripts/check_yolo.py");
    let o = Command::new("python3")
        .arg(&checker)
        .arg(&yolo)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(s["splits"]["images/train"]["images"], 12);
    assert!(s["splits"]["images/train"]["boxes"].as_u64().unwrap() > 0);
    // The checker is not a rubber stamp: a broken label fails it.
    let lab = std::fs::read_dir(yolo.join("labels/train"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    std::fs::write(&lab, "0 1.5 0.5 0.1 0.1\n").unwrap();
    let o = Command::new("python3")
        .arg(&checker)
        .arg(&yolo)
        .output()
        .unwrap();
    assert!(!o.status.success());
}
