//! People far from the camera, as in the paper's from-afar scenario (the teacher 2-3 m away,
//! faces of 20-30 pixels in a 640 x 480 frame), on real photos: each photo of the real test set
//! (`tests/data/eye-contact.json`: every face of the 12 photos, 25 in all, labelled by its
//! nose) shrunk so that its faces are `FACE` pixels wide and pasted on scikit-image's coffee
//! photo stretched to 640 x 480. For each way of finding people: how many labelled faces get a
//! skeleton (its nose within a face width of the label), how many a skeleton with face-70 (what
//! the gaze needs), other people kept (on no counted face), and the median times of the person
//! detector (all its passes) and of the whole frame (detector, pose, face mesh and embedding,
//! the people in parallel), over `RUNS` passes.
//!
//! The faces counted are those perception finds with face-70 in the photos at full size (3 x 3
//! tiles), their width the jaw's span (face-70 points 0 to 16).
//!
//! `cargo run --release -p socialteach-perception --features onnx --example people_at_distance -- 3`
#![allow(clippy::unwrap_used, clippy::expect_used)] // a benchmark: a failure is the report

use std::path::Path;
use std::time::Instant;

use image::imageops::FilterType;
use image::RgbImage;
use socialteach_perception::people::{PeopleParams, PeoplePipeline};
use socialteach_perception::Models;
use socialteach_types::{Keypoint, Rgb8Image, Skeleton};

mod common;
use common::{ms, stats};

const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data");
const W: u32 = 640;
const H: u32 = 480;

struct Photo {
    name: String,
    image: RgbImage,
    noses: Vec<(f32, f32)>,
}

fn to_rgb8(img: &RgbImage) -> Rgb8Image {
    Rgb8Image::from_raw(img.width(), img.height(), img.as_raw().clone()).unwrap()
}

fn photos() -> Vec<Photo> {
    let labels: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(Path::new(DATA).join("eye-contact.json")).unwrap(),
    )
    .unwrap();
    let mut out: Vec<Photo> = Vec::new();
    for f in labels["faces"].as_array().unwrap() {
        let name = f["image"].as_str().unwrap().to_string();
        let nose = (
            f["nose"][0].as_f64().unwrap() as f32,
            f["nose"][1].as_f64().unwrap() as f32,
        );
        match out.iter_mut().find(|p| p.name == name) {
            Some(p) => p.noses.push(nose),
            None => out.push(Photo {
                image: image::open(Path::new(DATA).join(&name)).unwrap().to_rgb8(),
                name,
                noses: vec![nose],
            }),
        }
    }
    out
}

/// The face-70 nose tip (point 30) of the skeleton nearest `nose`, within `within` pixels.
fn face_at(skeletons: &[Skeleton], nose: (f32, f32), within: f32) -> Option<&[Keypoint; 70]> {
    skeletons
        .iter()
        .filter_map(|s| s.face.as_deref())
        .filter(|f| f[30].c > 0.0 && (f[30].x - nose.0).hypot(f[30].y - nose.1) <= within)
        .min_by(|a, b| {
            let d = |f: &[Keypoint; 70]| (f[30].x - nose.0).hypot(f[30].y - nose.1);
            d(a).total_cmp(&d(b))
        })
}

/// The photo with only the faces that perception finds in it at full size with 3 x 3 tiles
/// (a skeleton with face-70 whose nose tip is within the labels' 30 pixels), and their median
/// width (face-70 points 0 to 16, the jaw's ends); `None` when it finds none of them.
fn found_at_full_size(pipeline: &mut PeoplePipeline, p: &Photo) -> Option<(Photo, f32)> {
    let found = pipeline.people(&to_rgb8(&p.image), &p.name).unwrap();
    let (mut noses, mut w) = (Vec::new(), Vec::new());
    for &n in &p.noses {
        if let Some(f) = face_at(&found.skeletons, n, 30.0) {
            noses.push(n);
            w.push((f[16].x - f[0].x).hypot(f[16].y - f[0].y));
        }
    }
    w.sort_by(f32::total_cmp);
    let width = *w.get(w.len() / 2)?;
    Some((
        Photo {
            name: p.name.clone(),
            image: p.image.clone(),
            noses,
        },
        width,
    ))
}

/// The photo shrunk so that its faces are `face` pixels wide, on the background; the noses
/// moved with it.
fn frame(background: &RgbImage, p: &Photo, width: f32, face: f32) -> (Rgb8Image, Vec<(f32, f32)>) {
    let s = (face / width)
        .min(0.9 * W as f32 / p.image.width() as f32)
        .min(0.9 * H as f32 / p.image.height() as f32);
    let (w, h) = (
        ((p.image.width() as f32 * s).round() as u32).max(1),
        ((p.image.height() as f32 * s).round() as u32).max(1),
    );
    let small = image::imageops::resize(&p.image, w, h, FilterType::Triangle);
    let mut canvas = background.clone();
    let (ox, oy) = ((W - w) / 2, (H - h) / 2);
    image::imageops::overlay(&mut canvas, &small, i64::from(ox), i64::from(oy));
    let noses = p
        .noses
        .iter()
        .map(|&(x, y)| (x * s + ox as f32, y * s + oy as f32))
        .collect();
    (to_rgb8(&canvas), noses)
}

fn main() {
    let runs = common::runs(3);
    let models = Models::from_env();
    let background = image::imageops::resize(
        &image::open(Path::new(DATA).join("coffee.png"))
            .unwrap()
            .to_rgb8(),
        W,
        H,
        FilterType::Triangle,
    );
    let all = photos();
    let mut reference = PeoplePipeline::load(
        &models,
        PeopleParams {
            tiles: Some(3),
            ..Default::default()
        },
    )
    .unwrap();
    let (photos, widths): (Vec<Photo>, Vec<f32>) = all
        .iter()
        .filter_map(|p| found_at_full_size(&mut reference, p))
        .unzip();
    let labelled: usize = photos.iter().map(|p| p.noses.len()).sum();
    println!(
        "{labelled} of the {} labelled faces are perceived with face-70 in their photos at full size \
         with 3 x 3 tiles ({} of {} photos), {:.0}-{:.0} px wide there (median per photo); those \
         faces are the ones counted",
        all.iter().map(|p| p.noses.len()).sum::<usize>(),
        photos.len(),
        all.len(),
        widths.iter().copied().fold(f32::INFINITY, f32::min),
        widths.iter().copied().fold(0.0, f32::max),
    );
    let ways: [(&str, PeopleParams); 6] = [
        (
            "whole image",
            PeopleParams {
                tiles: Some(1),
                ..Default::default()
            },
        ),
        ("automatic", PeopleParams::default()),
        (
            "tiles 2",
            PeopleParams {
                tiles: Some(2),
                ..Default::default()
            },
        ),
        (
            "tiles 3",
            PeopleParams {
                tiles: Some(3),
                ..Default::default()
            },
        ),
        (
            "tiles 4",
            PeopleParams {
                tiles: Some(4),
                ..Default::default()
            },
        ),
        (
            "person boxes",
            PeopleParams {
                tiles: Some(1),
                person_boxes: true,
                ..Default::default()
            },
        ),
    ];
    for face in [80.0, 40.0, 30.0, 20.0] {
        let frames: Vec<_> = photos
            .iter()
            .zip(&widths)
            .map(|(p, &w)| frame(&background, p, w, face))
            .collect();
        println!("faces {face} px wide on a 640 x 480 frame ({runs} passes):");
        println!("  way            found  with face-70  other people  detector ms  frame ms");
        for (name, params) in &ways {
            let mut pipeline = PeoplePipeline::load(&models, *params).unwrap();
            let (mut found, mut faced, mut extra) = (0, 0, 0);
            let mut whole = Vec::new();
            for pass in 0..runs {
                for (rgb, noses) in &frames {
                    let t = Instant::now();
                    let out = pipeline.people(rgb, "frame").unwrap();
                    whole.push(ms(t));
                    if pass > 0 {
                        continue;
                    }
                    // A kept skeleton whose body nose is within a face width of the labelled
                    // nose; with face-70, whose face nose tip is.
                    found += noses
                        .iter()
                        .filter(|n| {
                            out.skeletons.iter().any(|s| {
                                let k = &s.body[0];
                                k.c > 0.0 && (k.x - n.0).hypot(k.y - n.1) <= face
                            })
                        })
                        .count();
                    faced += noses
                        .iter()
                        .filter(|&&n| face_at(&out.skeletons, n, face).is_some())
                        .count();
                    // Skeletons kept whose body nose is a face width or more from every counted
                    // face: someone else (a face not counted) or no one.
                    extra += out
                        .skeletons
                        .iter()
                        .filter(|s| {
                            let k = &s.body[0];
                            k.c <= 0.0 || noses.iter().all(|n| (k.x - n.0).hypot(k.y - n.1) > face)
                        })
                        .count();
                }
            }
            let sm = pipeline.timings().detector_ms.unwrap_or(f64::NAN);
            let (wm, _) = stats(whole);
            println!(
                "  {name:<14} {found:>2}/{labelled}  {faced:>2}/{labelled}         {extra:>3}           {sm:>7.1}   {wm:>7.1}"
            );
        }
    }
}
