#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Eye contact and the gaze's direction on real photos, as a user gets them: `socialteach
//! perceive --images` on the real test set (`crates/perception/tests/data`, every face labelled
//! by eye in `eye-contact.json`: looking into the camera, or away and which way), its
//! `NAME_keypoints.json` and `NAME_cues.json` read against the labels. Two estimators side by
//! side on the same perception: the face look (FaceMesh V2's head pose and blend shapes, the
//! default for perceived people) and the geometric gaze ray (head pose and pupils on face-70).
//! Prints, per estimator and per variant of the photos (as they are, mirrored, turned +-20
//! degrees, scaled 0.5 and 2, and from afar: each photo shrunk so that its faces are about 30
//! pixels wide), how many faces are found, right per class, the left/right direction right,
//! and how often the decision holds; asserts the astronaut reads as eye contact in every
//! variant and floors at the figures measured (docs/social.md), one face of slack.
//!
//! `cargo test -p socialteach --test eye_contact -- --nocapture` prints the table.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use image::{Rgb, RgbImage};
use socialteach_social::{face_look, gaze_ray, FaceLookParams, GazeRayParams};
use socialteach_types::Skeleton;

mod common;

fn data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../perception/tests/data")
}

#[derive(Clone, Debug)]
struct Face {
    image: String,
    nose: (f64, f64),
    label: String,
    /// For faces looking away: `left`, `right` (towards the image's side), `down` or `up`.
    direction: Option<String>,
    face_px: Option<f64>,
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
            direction: f["direction"].as_str().map(String::from),
            face_px: f["face_px"].as_f64(),
        })
        .collect();
    (faces, v["match_px"].as_f64().unwrap())
}

/// A point and an image size.
type Point = (f64, f64);

/// A transformed copy of the photos: `image` maps the original to the new image and `at` a
/// point of the original to the new one, given the photo's from-afar factor; `scale` is how
/// much a face's size changes.
struct Variant {
    name: &'static str,
    image: fn(&RgbImage, f64) -> RgbImage,
    at: fn(Point, (u32, u32), f64) -> Point,
    scale: fn(f64) -> f64,
    mirrored: bool,
}

/// Faces of the from-afar variant are about this wide (pixels): 2-3 m from a 640 x 480 camera.
const FAR_FACE_PX: f64 = 30.0;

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

const VARIANTS: [Variant; 7] = [
    Variant {
        name: "original",
        image: |i, _| i.clone(),
        at: |p, _, _| p,
        scale: |_| 1.0,
        mirrored: false,
    },
    Variant {
        name: "mirror",
        image: |i, _| image::imageops::flip_horizontal(i),
        at: |p, (w, _), _| (f64::from(w) - p.0, p.1),
        scale: |_| 1.0,
        mirrored: true,
    },
    Variant {
        name: "rotated +20",
        image: |i, _| rotate(i, 20.0),
        at: |p, d, _| rotated_point(p, d, 20.0),
        scale: |_| 1.0,
        mirrored: false,
    },
    Variant {
        name: "rotated -20",
        image: |i, _| rotate(i, -20.0),
        at: |p, d, _| rotated_point(p, d, -20.0),
        scale: |_| 1.0,
        mirrored: false,
    },
    Variant {
        name: "scale 0.5",
        image: |i, _| scaled(i, 0.5),
        at: |p, _, _| (p.0 * 0.5, p.1 * 0.5),
        scale: |_| 0.5,
        mirrored: false,
    },
    Variant {
        name: "scale 2",
        image: |i, _| scaled(i, 2.0),
        at: |p, _, _| (p.0 * 2.0, p.1 * 2.0),
        scale: |_| 2.0,
        mirrored: false,
    },
    Variant {
        name: "from afar",
        image: scaled,
        at: |p, _, f| (p.0 * f, p.1 * f),
        scale: |f| f,
        mirrored: false,
    },
];

/// What one estimator says of one face: eye contact, the gaze's yaw (degrees, positive
/// towards the image's right) and its angle to the camera.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Said {
    contact: bool,
    yaw_deg: f64,
    angle_deg: f64,
}

/// Both estimators on one labelled face (`None`: not found, or no usable face).
#[derive(Clone, Copy, Debug, Default)]
struct Read {
    look: Option<Said>,
    ray: Option<Said>,
}

/// Each photo's from-afar factor: its labelled faces' median width brought to
/// [`FAR_FACE_PX`], never enlarged.
fn far_factors(faces: &[Face]) -> BTreeMap<String, f64> {
    let mut widths: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for f in faces {
        widths.entry(f.image.clone()).or_default().extend(f.face_px);
    }
    widths
        .into_iter()
        .map(|(image, mut w)| {
            w.sort_by(f64::total_cmp);
            let f = w
                .get(w.len() / 2)
                .map_or(1.0, |&m| (FAR_FACE_PX / m).min(1.0));
            (image, f)
        })
        .collect()
}

/// Per labelled face: what both estimators make of the perceived person at its nose.
fn decisions(dir: &Path, v: &Variant, faces: &[Face], match_px: f64) -> Vec<Read> {
    let images = dir.join(format!("images-{}", v.name.replace(' ', "_")));
    let out = dir.join(format!("out-{}", v.name.replace(' ', "_")));
    std::fs::create_dir_all(&images).unwrap();
    let far = far_factors(faces);
    let mut sizes = BTreeMap::new();
    for f in faces {
        if sizes.contains_key(&f.image) {
            continue;
        }
        let img = image::open(data().join(&f.image)).unwrap().to_rgb8();
        sizes.insert(f.image.clone(), img.dimensions());
        let stem = Path::new(&f.image).file_stem().unwrap().to_str().unwrap();
        (v.image)(&img, far[&f.image])
            .save(images.join(format!("{stem}.png")))
            .unwrap();
    }
    let (code, _, err) = common::run(&[
        "perceive",
        "--images",
        images.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let (look_params, ray_params) = (FaceLookParams::default(), GazeRayParams::default());
    faces
        .iter()
        .map(|f| {
            let stem = Path::new(&f.image).file_stem().unwrap().to_str().unwrap();
            let people: Vec<Skeleton> = socialteach_formats::openpose::read_file(
                &out.join(format!("{stem}_keypoints.json")),
            )
            .unwrap();
            let cues: serde_json::Value = serde_json::from_str(
                &std::fs::read_to_string(out.join(format!("{stem}_cues.json"))).unwrap(),
            )
            .unwrap();
            assert_eq!(people.len(), cues["people"].as_array().unwrap().len());
            assert_eq!(cues["estimator"], "face-look");
            let factor = (v.scale)(far[&f.image]);
            let want = (v.at)(f.nose, sizes[&f.image], far[&f.image]);
            // The perceived nose: the face's (30) when the face is seen, else the body's (0).
            let nose = |p: &Skeleton| {
                let k = match p.face.as_ref() {
                    Some(face) if face[30].c > 0.0 => face[30],
                    _ => p.body[0],
                };
                (k.c > 0.0).then_some((f64::from(k.x), f64::from(k.y)))
            };
            let best = people
                .iter()
                .enumerate()
                .filter_map(|(i, p)| nose(p).map(|n| (i, (n.0 - want.0).hypot(n.1 - want.1))))
                .filter(|&(_, d)| d < match_px * factor.max(0.25))
                .min_by(|a, b| a.1.total_cmp(&b.1));
            let Some((i, _)) = best else {
                return Read::default();
            };
            let sk = &people[i];
            let look = face_look::skeleton_look(sk, &look_params).map(|(p, g)| {
                // The cues file holds the same figure as the library gives.
                let written = cues["people"][i]["eye_contact"].as_f64().unwrap();
                assert!((written - p).abs() < 1e-9, "{written} against {p}");
                Said {
                    contact: p > 0.5,
                    yaw_deg: g.yaw_deg,
                    angle_deg: g.angle_deg,
                }
            });
            let ray = gaze_ray::skeleton_contact(sk, &ray_params).map(|(p, r)| Said {
                contact: p > 0.5,
                yaw_deg: face_look::yaw_pitch(r.direction).0,
                angle_deg: r.angle_deg,
            });
            Read { look, ray }
        })
        .collect()
}

/// One row of the table: (right, found, labelled) per class, the left/right direction
/// (right, found, labelled), the decision the same as the original's (same, found in both).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Row {
    contact: (usize, usize, usize),
    away: (usize, usize, usize),
    side: (usize, usize, usize),
    same: (usize, usize),
}

fn row(
    faces: &[Face],
    judged: &[usize],
    dec: &[Option<Said>],
    original: &[Option<Said>],
    mirrored: bool,
) -> Row {
    let count = |label: &str| {
        let of: Vec<usize> = judged
            .iter()
            .copied()
            .filter(|&i| faces[i].label == label)
            .collect();
        let found = of.iter().filter(|&&i| dec[i].is_some()).count();
        let right = of
            .iter()
            .filter(|&&i| dec[i].map(|s| s.contact) == Some(label == "contact"))
            .count();
        (right, found, of.len())
    };
    let sided: Vec<(usize, bool)> = judged
        .iter()
        .filter_map(|&i| match faces[i].direction.as_deref() {
            Some("left") => Some((i, !mirrored)),
            Some("right") => Some((i, mirrored)),
            _ => None,
        })
        .collect();
    let side = (
        sided
            .iter()
            .filter(|&&(i, left)| dec[i].is_some_and(|s| (s.yaw_deg < 0.0) == left))
            .count(),
        sided.iter().filter(|&&(i, _)| dec[i].is_some()).count(),
        sided.len(),
    );
    let both: Vec<usize> = judged
        .iter()
        .copied()
        .filter(|&i| original[i].is_some() && dec[i].is_some())
        .collect();
    let same = both
        .iter()
        .filter(|&&i| original[i].map(|s| s.contact) == dec[i].map(|s| s.contact))
        .count();
    Row {
        contact: count("contact"),
        away: count("away"),
        side,
        same: (same, both.len()),
    }
}

#[test]
fn eye_contact_on_the_real_test_set_holds_under_mirror_rotation_and_scale() {
    let (faces, match_px) = labels();
    let d = tempfile::tempdir().unwrap();
    let all: Vec<Vec<Read>> = VARIANTS
        .iter()
        .map(|v| decisions(d.path(), v, &faces, match_px))
        .collect();
    let judged: Vec<usize> = (0..faces.len())
        .filter(|&i| faces[i].label != "unclear")
        .collect();
    // Each face as the face look and the gaze ray read it in the original photos.
    for &i in &judged {
        let f = &faces[i];
        let show = |s: Option<Said>| {
            s.map_or("not found".to_string(), |s| {
                format!("{:5.1} deg, yaw {:6.1}", s.angle_deg, s.yaw_deg)
            })
        };
        println!(
            "{:24} {:7} {:5} | look {} | ray {}",
            format!("{} {:?}", f.image, f.nose),
            f.label,
            f.direction.as_deref().unwrap_or(""),
            show(all[0][i].look),
            show(all[0][i].ray)
        );
    }
    let mut rows: BTreeMap<&str, Vec<Row>> = BTreeMap::new();
    println!("estimator | variant | contact: right / found / labelled | away: right / found / labelled | left/right: right / found / labelled | same decision as the original");
    println!("---|---|---|---|---|---");
    for (name, pick) in [
        (
            "face look",
            (|r: &Read| r.look) as fn(&Read) -> Option<Said>,
        ),
        ("gaze ray", |r: &Read| r.ray),
    ] {
        let original: Vec<Option<Said>> = all[0].iter().map(pick).collect();
        for (v, reads) in VARIANTS.iter().zip(&all) {
            let dec: Vec<Option<Said>> = reads.iter().map(pick).collect();
            let r = row(&faces, &judged, &dec, &original, v.mirrored);
            println!(
                "{name} | {} | {} / {} / {} | {} / {} / {} | {} / {} / {} | {} of {}",
                v.name,
                r.contact.0,
                r.contact.1,
                r.contact.2,
                r.away.0,
                r.away.1,
                r.away.2,
                r.side.0,
                r.side.1,
                r.side.2,
                r.same.0,
                r.same.1
            );
            rows.entry(name).or_default().push(r);
        }
    }
    // The astronaut looks straight into the camera: eye contact in every variant.
    let astro = faces
        .iter()
        .position(|f| f.image == "astronaut.png")
        .unwrap();
    for (v, reads) in VARIANTS.iter().zip(&all) {
        assert_eq!(
            reads[astro].look.map(|s| s.contact),
            Some(true),
            "the astronaut in the {} image",
            v.name
        );
    }
    check_floors(&rows["face look"]);
}

/// The face look's figures on the original photos as measured (docs/social.md, "Eye contact
/// on real faces"): faces found and right per class, left/right right; and per variant the
/// faces whose decision held. One face of slack.
const FLOOR_CONTACT: (usize, usize) = (39, 39);
const FLOOR_AWAY: (usize, usize) = (17, 20);
const FLOOR_SIDE: usize = 2;
/// Per variant in [`VARIANTS`] order, the faces whose decision held as in the original.
const FLOOR_SAME: [usize; 7] = [59, 58, 59, 56, 46, 56, 46];

fn check_floors(rows: &[Row]) {
    let o = rows[0];
    assert!(
        o.contact.0 + 1 >= FLOOR_CONTACT.0 && o.contact.1 + 1 >= FLOOR_CONTACT.1,
        "faces looking into the camera: {} read as eye contact of {} found",
        o.contact.0,
        o.contact.1
    );
    assert!(
        o.away.0 + 1 >= FLOOR_AWAY.0 && o.away.1 + 1 >= FLOOR_AWAY.1,
        "faces looking away: {} read as no eye contact of {} found",
        o.away.0,
        o.away.1
    );
    assert!(
        o.side.0 + 1 >= FLOOR_SIDE,
        "only {} faces looking left or right read so",
        o.side.0
    );
    for ((v, r), floor) in VARIANTS.iter().zip(rows).zip(FLOOR_SAME) {
        assert!(
            r.same.0 + 1 >= floor,
            "{}: the decision held for {} of {} faces",
            v.name,
            r.same.0,
            r.same.1
        );
    }
}
