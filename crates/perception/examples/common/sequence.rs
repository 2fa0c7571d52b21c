//! Videos made from real photos, with the people's positions known from how they were made:
//! each person is a real photo (a crop around them) scaled, turned in the image plane and
//! moved frame by frame over scikit-image's coffee photo stretched to 640 x 480, so that
//! their nose follows a known path at a known face width. 30 frames a second.
//!
//! Each photo's nose and face width are measured once by the per-frame pipeline on the photo
//! at full size (face-70 point 30 and the jaw's span); a frame's true nose is that point moved
//! by the frame's transform, its true face width the measured width times the scale.
//!
//! The people are still photos: they move, turn in the image plane and come closer as the
//! camera would see a card do, but do not turn their heads, blink or move their arms.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)] // shared by examples and tests

use std::path::Path;

use image::imageops::FilterType;
use image::RgbImage;
use socialteach_perception::people::{PeopleParams, PeoplePipeline};
use socialteach_types::Rgb8Image;

pub const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data");
pub const W: u32 = 640;
pub const H: u32 = 480;

/// A person's photo: the crop of a real photo around them, and their nose and face width in
/// it (measured by perception at full size).
pub struct Actor {
    pub name: &'static str,
    pub image: RgbImage,
    pub nose: (f32, f32),
    pub face: f32,
}

/// Where a person is in one frame: nose position, face width (pixels) and in-plane turn
/// (radians).
#[derive(Clone, Copy, Debug)]
pub struct Place {
    pub nose: (f32, f32),
    pub face: f32,
    pub angle: f32,
}

/// One scene: its name and, per frame, each actor's place (actors drawn in order, the last on
/// top).
pub struct Scene {
    pub name: &'static str,
    pub actors: Vec<usize>,
    pub places: Vec<Vec<Place>>,
}

fn to_rgb8(img: &RgbImage) -> Rgb8Image {
    Rgb8Image::from_raw(img.width(), img.height(), img.as_raw().clone()).unwrap()
}

/// The actors: the astronaut (`astronaut.png`, x 96-416), the man of `human-sample-me.jpg`
/// (x 120-580) and the standing man of `biden.jpg` (whole), measured by `pipeline`.
pub fn actors(pipeline: &mut PeoplePipeline) -> Vec<Actor> {
    let load = |file: &str, x0: u32, x1: u32| {
        let img = image::open(Path::new(DATA).join(file)).unwrap().to_rgb8();
        let h = img.height();
        image::imageops::crop_imm(&img, x0, 0, x1 - x0, h).to_image()
    };
    [
        ("astronaut", load("astronaut.png", 96, 416)),
        ("sample-me", load("human-sample-me.jpg", 120, 580)),
        ("standing", load("biden.jpg", 0, 282)),
    ]
    .into_iter()
    .map(|(name, image)| {
        let found = pipeline.people(&to_rgb8(&image), name).unwrap();
        let face = found
            .skeletons
            .iter()
            .filter_map(|s| s.face.as_deref())
            .max_by(|a, b| jaw(a).total_cmp(&jaw(b)))
            .unwrap_or_else(|| panic!("{name}: no face found at full size"));
        Actor {
            name,
            nose: (face[30].x, face[30].y),
            face: jaw(face),
            image,
        }
    })
    .collect()
}

/// The pipeline that measures the actors: 3 x 3 tiles, the full body model.
pub fn measuring_pipeline() -> PeoplePipeline {
    PeoplePipeline::load(
        &socialteach_perception::Models::from_env(),
        PeopleParams {
            tiles: Some(3),
            ..Default::default()
        },
    )
    .unwrap()
}

/// The mean distance of two face-70s' points, pixels.
pub fn face_distance(
    a: &[socialteach_types::Keypoint; 70],
    b: &[socialteach_types::Keypoint; 70],
) -> f32 {
    a.iter()
        .zip(b.iter())
        .map(|(x, y)| (x.x - y.x).hypot(x.y - y.y))
        .sum::<f32>()
        / 70.0
}

pub fn jaw(f: &[socialteach_types::Keypoint; 70]) -> f32 {
    (f[16].x - f[0].x).hypot(f[16].y - f[0].y)
}

/// Goes from `a` to `b` and back over t in [0, 1].
fn there_and_back(a: f32, b: f32, t: f32) -> f32 {
    a + (b - a) * (1.0 - (2.0 * std::f32::consts::PI * t).cos()) / 2.0
}

/// The scenes, `frames` frames each:
/// - `one near`: the astronaut, face 90 -> 130 -> 90 pixels, moving 160 pixels across and
///   back, turning by up to 6 degrees;
/// - `two near`: the astronaut and the man of the sample photo (faces 95 and 100 pixels)
///   coming together until their noses are 170 pixels apart, then going apart;
/// - `far`: the standing man 2-3 m away, face 22 -> 28 -> 22 pixels, moving 80 pixels across;
/// - `closer and away`: the standing man coming from a 20-pixel face to a 200-pixel one and
///   going back (the face size changing geometrically).
pub fn scenes(frames: usize) -> Vec<Scene> {
    let t = |i: usize| i as f32 / frames.max(1) as f32;
    let turn = |i: usize, deg: f32| deg.to_radians() * (2.0 * std::f32::consts::PI * t(i)).sin();
    let all = |f: &dyn Fn(usize) -> Vec<Place>| (0..frames).map(f).collect::<Vec<_>>();
    vec![
        Scene {
            name: "one near",
            actors: vec![0],
            places: all(&|i| {
                vec![Place {
                    nose: (there_and_back(240.0, 400.0, t(i)), 170.0),
                    face: there_and_back(90.0, 130.0, t(i)),
                    angle: turn(i, 6.0),
                }]
            }),
        },
        Scene {
            name: "two near",
            actors: vec![0, 1],
            places: all(&|i| {
                vec![
                    Place {
                        nose: (there_and_back(150.0, 235.0, t(i)), 180.0),
                        face: 95.0,
                        angle: turn(i, 4.0),
                    },
                    Place {
                        nose: (there_and_back(490.0, 405.0, t(i)), 190.0),
                        face: 100.0,
                        angle: -turn(i, 4.0),
                    },
                ]
            }),
        },
        Scene {
            name: "far",
            actors: vec![2],
            places: all(&|i| {
                vec![Place {
                    nose: (there_and_back(280.0, 360.0, t(i)), 150.0),
                    face: there_and_back(22.0, 28.0, t(i)),
                    angle: turn(i, 3.0),
                }]
            }),
        },
        Scene {
            name: "closer and away",
            actors: vec![2],
            places: all(&|i| {
                let k = (1.0 - (2.0 * std::f32::consts::PI * t(i)).cos()) / 2.0;
                vec![Place {
                    nose: (320.0, there_and_back(150.0, 200.0, t(i))),
                    face: 20.0 * 10f32.powf(k),
                    angle: 0.0,
                }]
            }),
        },
    ]
}

/// The background: scikit-image's coffee photo stretched to 640 x 480.
pub fn background() -> RgbImage {
    image::imageops::resize(
        &image::open(Path::new(DATA).join("coffee.png"))
            .unwrap()
            .to_rgb8(),
        W,
        H,
        FilterType::Triangle,
    )
}

/// Frame `i` of `scene`, and each actor's true nose and face width.
pub fn frame(
    background: &RgbImage,
    actors: &[Actor],
    scene: &Scene,
    i: usize,
) -> (Rgb8Image, Vec<Place>) {
    let mut canvas = background.clone();
    let mut truth = Vec::new();
    for (&a, place) in scene.actors.iter().zip(&scene.places[i]) {
        let actor = &actors[a];
        let s = place.face / actor.face;
        let (w, h) = (
            ((actor.image.width() as f32 * s).round() as u32).max(1),
            ((actor.image.height() as f32 * s).round() as u32).max(1),
        );
        let small = image::imageops::resize(&actor.image, w, h, FilterType::Triangle);
        let (sx, sy) = (
            w as f32 / actor.image.width() as f32,
            h as f32 / actor.image.height() as f32,
        );
        // The scaled photo's nose goes to the place's nose, turned around it.
        let src_nose = (actor.nose.0 * sx, actor.nose.1 * sy);
        let (sin, cos) = place.angle.sin_cos();
        // Bounding box of the turned photo in the frame.
        let corners = [
            (0.0, 0.0),
            (w as f32, 0.0),
            (0.0, h as f32),
            (w as f32, h as f32),
        ];
        let to_frame = |(u, v): (f32, f32)| {
            let (du, dv) = (u - src_nose.0, v - src_nose.1);
            (
                place.nose.0 + cos * du - sin * dv,
                place.nose.1 + sin * du + cos * dv,
            )
        };
        let (mut x0, mut y0, mut x1, mut y1) = (f32::MAX, f32::MAX, f32::MIN, f32::MIN);
        for c in corners {
            let (x, y) = to_frame(c);
            x0 = x0.min(x);
            y0 = y0.min(y);
            x1 = x1.max(x);
            y1 = y1.max(y);
        }
        let (xa, xb) = (x0.floor().max(0.0) as u32, (x1.ceil().min(W as f32)) as u32);
        let (ya, yb) = (y0.floor().max(0.0) as u32, (y1.ceil().min(H as f32)) as u32);
        for y in ya..yb {
            for x in xa..xb {
                // Frame pixel centre back into the scaled photo.
                let (dx, dy) = (x as f32 + 0.5 - place.nose.0, y as f32 + 0.5 - place.nose.1);
                let u = src_nose.0 + cos * dx + sin * dy - 0.5;
                let v = src_nose.1 - sin * dx + cos * dy - 0.5;
                if u < 0.0 || v < 0.0 || u > (w - 1) as f32 || v > (h - 1) as f32 {
                    continue;
                }
                let (u0, v0) = (u.floor() as u32, v.floor() as u32);
                let (u1, v1) = ((u0 + 1).min(w - 1), (v0 + 1).min(h - 1));
                let (fu, fv) = (u - u0 as f32, v - v0 as f32);
                let p = |uu: u32, vv: u32| small.get_pixel(uu, vv).0;
                let mut rgb = [0u8; 3];
                for (ch, out) in rgb.iter_mut().enumerate() {
                    let top = f32::from(p(u0, v0)[ch]) * (1.0 - fu) + f32::from(p(u1, v0)[ch]) * fu;
                    let bottom =
                        f32::from(p(u0, v1)[ch]) * (1.0 - fu) + f32::from(p(u1, v1)[ch]) * fu;
                    *out = (top * (1.0 - fv) + bottom * fv).round().clamp(0.0, 255.0) as u8;
                }
                canvas.put_pixel(x, y, image::Rgb(rgb));
            }
        }
        truth.push(*place);
    }
    (to_rgb8(&canvas), truth)
}

/// Which skeleton is on each true person: the one whose nose (face-70 point 30, else the body's)
/// is nearest their nose, within half their face width (at least 8 pixels); and whether every
/// person has exactly one skeleton on them and no skeleton is on no one (found once).
pub fn matches(
    skeletons: &[socialteach_types::Skeleton],
    truth: &[Place],
) -> (Vec<Option<usize>>, bool) {
    let (per_person, faults) = matched(skeletons, truth);
    (per_person, faults == Faults::default())
}

/// What keeps a frame from having everyone found once.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Faults {
    /// People with no skeleton on them.
    pub missed: usize,
    /// Skeletons on a person who already has one.
    pub duplicates: usize,
    /// Skeletons on no one (or with no nose).
    pub extra: usize,
}

/// [`matches`]' skeleton per person, and the faults.
pub fn matched(
    skeletons: &[socialteach_types::Skeleton],
    truth: &[Place],
) -> (Vec<Option<usize>>, Faults) {
    let nose = |s: &socialteach_types::Skeleton| match s.face.as_deref() {
        Some(f) if f[30].c > 0.0 => Some((f[30].x, f[30].y)),
        _ => {
            let n = s.body[socialteach_types::skeleton::body::NOSE];
            (n.c > 0.0).then_some((n.x, n.y))
        }
    };
    let mut owner = vec![None; skeletons.len()];
    for (k, s) in skeletons.iter().enumerate() {
        let Some(n) = nose(s) else { continue };
        owner[k] = truth
            .iter()
            .enumerate()
            .map(|(p, t)| (p, (n.0 - t.nose.0).hypot(n.1 - t.nose.1), t.face))
            .filter(|&(_, d, w)| d <= (0.5 * w).max(8.0))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(p, _, _)| p);
    }
    let mut per_person: Vec<Option<usize>> = vec![None; truth.len()];
    let mut faults = Faults {
        extra: owner.iter().filter(|o| o.is_none()).count(),
        ..Faults::default()
    };
    for (k, o) in owner.iter().enumerate() {
        if let Some(p) = *o {
            match per_person[p] {
                Some(_) => faults.duplicates += 1,
                None => per_person[p] = Some(k),
            }
        }
    }
    faults.missed = per_person.iter().filter(|p| p.is_none()).count();
    (per_person, faults)
}
