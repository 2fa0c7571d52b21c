#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Eye contact on real photos, as a user gets it: `socialteach perceive --images` on the real
//! test set (`crates/perception/tests/data`, every face labelled by eye in `eye-contact.json`),
//! its `NAME_cues.json` read against the labels. Prints the accuracy on both classes and how
//! often the decision holds under a mirror image, in-plane rotation of +-20 degrees and scale
//! 0.5 and 2; asserts the astronaut reads as eye contact under all of them, and floors under
//! the figures measured when the estimator was written (README, docs/social.md).
//!
//! `cargo test -p socialteach --test eye_contact -- --nocapture` prints the table.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use image::{Rgb, RgbImage};

const BIN: &str = env!("CARGO_BIN_EXE_socialteach");

fn data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../perception/tests/data")
}

#[derive(Clone, Debug)]
struct Face {
    image: String,
    nose: (f64, f64),
    label: String,
}

fn labels() -> (Vec<Face>, f64) {
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(data().join("eye-contact.json")).unwrap())
            .unwrap();
    let faces = v["faces"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| Face {
            image: f["image"].as_str().unwrap().into(),
            nose: (
                f["nose"][0].as_f64().unwrap(),
                f["nose"][1].as_f64().unwrap(),
            ),
            label: f["label"].as_str().unwrap().into(),
        })
        .collect();
    (faces, v["match_px"].as_f64().unwrap())
}

/// A point and an image size.
type Point = (f64, f64);

/// A transformed copy of the photos: `f` maps the original to the new image and `at` a point
/// of the original to the new one.
struct Variant {
    name: &'static str,
    image: fn(&RgbImage) -> RgbImage,
    at: fn(Point, (u32, u32)) -> Point,
}

fn rotate(img: &RgbImage, deg: f64) -> RgbImage {
    // Bilinear, about the centre, grey outside.
    let (w, h) = img.dimensions();
    let (cx, cy) = (f64::from(w) / 2.0, f64::from(h) / 2.0);
    let (c, s) = (deg.to_radians().cos(), deg.to_radians().sin());
    let mut out = RgbImage::from_pixel(w, h, Rgb([128, 128, 128]));
    for (x, y, p) in out.enumerate_pixels_mut() {
        let (dx, dy) = (f64::from(x) + 0.5 - cx, f64::from(y) + 0.5 - cy);
        // Inverse rotation of the output pixel into the source.
        let (sx, sy) = (c * dx + s * dy + cx - 0.5, -s * dx + c * dy + cy - 0.5);
        if sx < 0.0 || sy < 0.0 || sx > f64::from(w - 1) || sy > f64::from(h - 1) {
            continue;
        }
        let (x0, y0) = (sx.floor() as u32, sy.floor() as u32);
        let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
        let (fx, fy) = (sx - f64::from(x0), sy - f64::from(y0));
        let g = |xx, yy, k: usize| f64::from(img.get_pixel(xx, yy)[k]);
        for k in 0..3 {
            let v = g(x0, y0, k) * (1.0 - fx) * (1.0 - fy)
                + g(x1, y0, k) * fx * (1.0 - fy)
                + g(x0, y1, k) * (1.0 - fx) * fy
                + g(x1, y1, k) * fx * fy;
            p[k] = v.round().clamp(0.0, 255.0) as u8;
        }
    }
    out
}

fn rotated_point(p: (f64, f64), (w, h): (u32, u32), deg: f64) -> (f64, f64) {
    let (cx, cy) = (f64::from(w) / 2.0, f64::from(h) / 2.0);
    let (c, s) = (deg.to_radians().cos(), deg.to_radians().sin());
    let (dx, dy) = (p.0 - cx, p.1 - cy);
    (c * dx - s * dy + cx, s * dx + c * dy + cy)
}

fn scaled(img: &RgbImage, f: f64) -> RgbImage {
    let (w, h) = img.dimensions();
    image::imageops::resize(
        img,
        (f64::from(w) * f).round() as u32,
        (f64::from(h) * f).round() as u32,
        image::imageops::FilterType::Lanczos3,
    )
}

const VARIANTS: [Variant; 6] = [
    Variant {
        name: "original",
        image: |i| i.clone(),
        at: |p, _| p,
    },
    Variant {
        name: "mirror",
        image: image::imageops::flip_horizontal,
        at: |p, (w, _)| (f64::from(w) - p.0, p.1),
    },
    Variant {
        name: "rotated +20",
        image: |i| rotate(i, 20.0),
        at: |p, d| rotated_point(p, d, 20.0),
    },
    Variant {
        name: "rotated -20",
        image: |i| rotate(i, -20.0),
        at: |p, d| rotated_point(p, d, -20.0),
    },
    Variant {
        name: "scale 0.5",
        image: |i| scaled(i, 0.5),
        at: |p, _| (p.0 * 0.5, p.1 * 0.5),
    },
    Variant {
        name: "scale 2",
        image: |i| scaled(i, 2.0),
        at: |p, _| (p.0 * 2.0, p.1 * 2.0),
    },
];

/// Per labelled face: the perceived decision (`None`: not found or no usable face).
fn decisions(dir: &Path, v: &Variant, faces: &[Face], match_px: f64) -> Vec<Option<bool>> {
    let images = dir.join(format!("images-{}", v.name.replace(' ', "_")));
    let out = dir.join(format!("out-{}", v.name.replace(' ', "_")));
    std::fs::create_dir_all(&images).unwrap();
    let mut sizes = BTreeMap::new();
    for f in faces {
        if sizes.contains_key(&f.image) {
            continue;
        }
        let img = image::open(data().join(&f.image)).unwrap().to_rgb8();
        sizes.insert(f.image.clone(), img.dimensions());
        let stem = Path::new(&f.image).file_stem().unwrap().to_str().unwrap();
        (v.image)(&img)
            .save(images.join(format!("{stem}.png")))
            .unwrap();
    }
    let st = Command::new(BIN)
        .args(["perceive", "--images"])
        .arg(&images)
        .arg("--out")
        .arg(&out)
        .env("RUST_LOG", "error")
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    faces
        .iter()
        .map(|f| {
            let stem = Path::new(&f.image).file_stem().unwrap().to_str().unwrap();
            let read = |name: &str| -> serde_json::Value {
                serde_json::from_str(&std::fs::read_to_string(out.join(name)).unwrap()).unwrap()
            };
            let kp = read(&format!("{stem}_keypoints.json"));
            let cues = read(&format!("{stem}_cues.json"));
            let people = kp["people"].as_array().unwrap();
            assert_eq!(people.len(), cues["people"].as_array().unwrap().len());
            assert_eq!(cues["estimator"], "gaze-ray");
            let want = (v.at)(f.nose, sizes[&f.image]);
            let scale = if v.name == "scale 0.5" {
                0.5
            } else if v.name == "scale 2" {
                2.0
            } else {
                1.0
            };
            // The perceived nose: the face's (30) when the face is seen, else the body's (0).
            let nose = |p: &serde_json::Value| -> Option<(f64, f64)> {
                let f = p["face_keypoints_2d"].as_array().filter(|f| f.len() >= 93);
                let k = match f {
                    Some(f) if f[92].as_f64().unwrap() > 0.0 => &f[90..92],
                    _ => &p["pose_keypoints_2d"].as_array().unwrap()[0..2],
                };
                Some((k[0].as_f64()?, k[1].as_f64()?))
            };
            let best = people
                .iter()
                .enumerate()
                .filter_map(|(i, p)| nose(p).map(|n| (i, (n.0 - want.0).hypot(n.1 - want.1))))
                .filter(|&(_, d)| d < match_px * scale)
                .min_by(|a, b| a.1.total_cmp(&b.1));
            best.and_then(|(i, _)| {
                let p = cues["people"][i]["eye_contact"].as_f64()?;
                assert!((0.0..=1.0).contains(&p), "{p}");
                Some(p > 0.5)
            })
        })
        .collect()
}

#[test]
fn eye_contact_on_the_real_test_set_holds_under_mirror_rotation_and_scale() {
    let (faces, match_px) = labels();
    let d = tempfile::tempdir().unwrap();
    let all: Vec<Vec<Option<bool>>> = VARIANTS
        .iter()
        .map(|v| decisions(d.path(), v, &faces, match_px))
        .collect();
    let judged: Vec<usize> = (0..faces.len())
        .filter(|&i| faces[i].label != "unclear")
        .collect();
    println!("variant       | contact: right / found / labelled | away: right / found / labelled | same decision as the original");
    let mut rows = Vec::new();
    for (v, dec) in VARIANTS.iter().zip(&all) {
        let count = |label: &str| {
            let of: Vec<usize> = judged
                .iter()
                .copied()
                .filter(|&i| faces[i].label == label)
                .collect();
            let found = of.iter().filter(|&&i| dec[i].is_some()).count();
            let right = of
                .iter()
                .filter(|&&i| dec[i] == Some(label == "contact"))
                .count();
            (right, found, of.len())
        };
        let (c, a) = (count("contact"), count("away"));
        let both: Vec<usize> = judged
            .iter()
            .copied()
            .filter(|&i| all[0][i].is_some() && dec[i].is_some())
            .collect();
        let same = both.iter().filter(|&&i| all[0][i] == dec[i]).count();
        println!(
            "{:13} | {:2} / {:2} / {:2} | {:2} / {:2} / {:2} | {same} of {}",
            v.name,
            c.0,
            c.1,
            c.2,
            a.0,
            a.1,
            a.2,
            both.len()
        );
        rows.push((c, a, same, both.len()));
    }
    // The astronaut looks straight into the camera: eye contact in every variant.
    let astro = faces
        .iter()
        .position(|f| f.image == "astronaut.png")
        .unwrap();
    for (v, dec) in VARIANTS.iter().zip(&all) {
        assert_eq!(
            dec[astro],
            Some(true),
            "the astronaut in the {} image",
            v.name
        );
    }
    // Floors just under the figures measured on the original photos when the estimator was
    // made (contact 10 of the 13 found right, away 3 of 5; docs/social.md): a regression shows
    // here.
    let ((c, _, _), (a, _, _), _, _) = rows[0];
    assert!(
        c >= 9,
        "only {c} faces looking into the camera read as eye contact"
    );
    assert!(a >= 2, "only {a} faces looking away read as no eye contact");
    // The decision holds under the transforms for most faces found in both (measured: 64 % to
    // 83 %; a mirror image changes what the models see, and faces near the threshold flip).
    for (v, &(_, _, same, both)) in VARIANTS.iter().zip(&rows) {
        assert!(
            same * 10 >= both * 6,
            "{}: the decision held for {same} of {both} faces",
            v.name
        );
    }
}
