//! People followed from frame to frame against people found in every frame, side by side on
//! videos made from real photos (`common/sequence.rs`: one near person, two near people
//! coming together, a person 2-3 m away, a person coming from a 20-pixel face to a 200-pixel
//! one and back; 640 x 480, 30 frames a second, the people's noses known from how the frames
//! were made). For each scene and mode: frames a second over the whole video, latency per frame
//! (median and 95th percentile), the frames where every person is found exactly once (no
//! duplicate, no skeleton on no one), the frames where each person has face-70, and the
//! face-70 points' distance to the per-frame mode's (mean over the 70 points, in face widths;
//! median and 95th percentile over the people of the frames where both modes have the face).
//!
//! `cargo run --release -p socialteach-perception --features onnx --example tracking_speed -- 90`
//! (frames per scene, default 90); `--body lite` runs the lite body model in the tracking mode
//! (the per-frame mode, the reference, runs the full one);
//! `--only SCENE` runs one scene (`two-near`, ...); `--faults` prints the skeletons of every frame where someone is not found once;
//! `--write DIR` also writes each scene's frames as PNG files to `DIR/SCENE/`, and as a session
//! (30 frames a second, flat depth at 1.5 m, no skeletons: what a camera gives) to
//! `DIR/SCENE-session/`, for `scripts/bench-perceive`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // a benchmark: a failure is the report

use std::time::Instant;

use socialteach_perception::people::{PeopleParams, PeoplePipeline};
use socialteach_perception::pose::BodyModel;
use socialteach_perception::track::{PeopleTracker, TrackParams};
use socialteach_perception::Models;
use socialteach_types::Skeleton;

mod common;
use common::ms;
#[path = "common/sequence.rs"]
mod sequence;

struct Mode {
    times: Vec<f64>,
    once: usize,
    missed: usize,
    duplicated: usize,
    extra: usize,
    faces: usize,
    people: usize,
    ids: Vec<Vec<Option<u32>>>,
}

fn pct(v: &[f64], q: f64) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    v[((v.len() as f64 * q) as usize).min(v.len() - 1)]
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let frames: usize = args
        .first()
        .and_then(|a| a.parse().ok())
        .unwrap_or(90)
        .max(2);
    let flag = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let body_model = match flag("--body").as_deref() {
        Some("lite") => BodyModel::Lite,
        Some("full") | None => BodyModel::Full,
        Some(other) => panic!("--body {other}: expected full or lite"),
    };
    let write = flag("--write").map(std::path::PathBuf::from);
    let show_faults = args.iter().any(|a| a == "--faults");
    let only = flag("--only");
    let models = Models::from_env();
    let params = PeopleParams {
        body_model,
        ..Default::default()
    };
    let actors = sequence::actors(&mut sequence::measuring_pipeline());
    for a in &actors {
        println!(
            "actor {}: nose ({:.0}, {:.0}), face {:.0} px in its {} x {} photo",
            a.name,
            a.nose.0,
            a.nose.1,
            a.face,
            a.image.width(),
            a.image.height()
        );
    }
    let background = sequence::background();
    // The per-frame mode, the reference, always runs the full body model.
    let mut per_frame = PeoplePipeline::load(&models, PeopleParams::default()).unwrap();
    let mut tracker = PeopleTracker::new(
        PeoplePipeline::load(&models, params).unwrap(),
        TrackParams::default(),
    )
    .unwrap();
    println!(
        "\n{frames} frames per scene, 640 x 480, tracking with body model {body_model:?}, per frame with Full, {} threads available\n",
        std::thread::available_parallelism().map_or(1, |n| n.get())
    );
    println!("| scene | mode | frames/s | latency median / p95 (ms) | found once (frames with a miss / a duplicate / a skeleton on no one) | with face-70 | face-70 to per-frame, median / p95 (face widths; body points seen by both, wrists) | tracks started |");
    println!("|---|---|---|---|---|---|---|---|");
    for scene in sequence::scenes(frames).into_iter().filter(|s| {
        only.as_deref()
            .is_none_or(|o| o == s.name.replace(' ', "-"))
    }) {
        tracker.reset();
        let started0 = tracker.counts().started;
        let frames_of: Vec<_> = (0..frames)
            .map(|i| sequence::frame(&background, &actors, &scene, i))
            .collect();
        if let Some(dir) = &write {
            let d = dir.join(scene.name.replace(' ', "-"));
            std::fs::create_dir_all(&d).unwrap();
            let session = dir.join(format!("{}-session", scene.name.replace(' ', "-")));
            let _ = std::fs::remove_dir_all(&session);
            let intrinsics = socialteach_types::Intrinsics::default();
            let mut w = socialteach_formats::session::SessionWriter::create(
                &session,
                scene.name,
                Some("tracking_speed: real photos moved frame by frame"),
                intrinsics,
            )
            .unwrap();
            for (i, (rgb, _)) in frames_of.iter().enumerate() {
                socialteach_formats::images::write_rgb_png(
                    &d.join(format!("frame_{i:04}.png")),
                    rgb,
                )
                .unwrap();
                let depth = socialteach_types::DepthImage::from_metres(
                    rgb.width(),
                    rgb.height(),
                    vec![1.5; (rgb.width() * rgb.height()) as usize],
                )
                .unwrap();
                let f = socialteach_types::Frame::new(
                    i as u64,
                    i as f64 / 30.0,
                    rgb.clone(),
                    depth,
                    intrinsics,
                )
                .unwrap();
                w.add_frame(&f, None).unwrap();
            }
            w.finish().unwrap();
        }
        let mut modes: Vec<(Mode, Vec<Vec<Skeleton>>)> = Vec::new();
        for tracking in [false, true] {
            let mut m = Mode {
                times: Vec::new(),
                once: 0,
                missed: 0,
                duplicated: 0,
                extra: 0,
                faces: 0,
                people: 0,
                ids: Vec::new(),
            };
            let mut all = Vec::new();
            let t_all = Instant::now();
            for (i, (rgb, truth)) in frames_of.iter().enumerate() {
                let what = format!("{} frame {i}", scene.name);
                let t = Instant::now();
                let found = if tracking {
                    tracker.people(rgb, &what).unwrap()
                } else {
                    per_frame.people(rgb, &what).unwrap()
                };
                m.times.push(ms(t));
                let (on, faults) = sequence::matched(&found.skeletons, truth);
                m.once += usize::from(faults == sequence::Faults::default());
                if show_faults && faults != sequence::Faults::default() {
                    let noses: Vec<String> = found
                        .skeletons
                        .iter()
                        .map(|s| {
                            let n = s.body[0];
                            let f = s
                                .face
                                .as_deref()
                                .map(|f| (f[30].x, f[30].y, sequence::jaw(f)));
                            format!(
                                "body nose ({:.0}, {:.0}) face {f:.0?} id {:?}",
                                n.x, n.y, s.id
                            )
                        })
                        .collect();
                    let t: Vec<_> = truth.iter().map(|p| (p.nose, p.face)).collect();
                    eprintln!("{what}: {faults:?}; truth {t:.0?}; skeletons {noses:?}");
                }
                m.missed += usize::from(faults.missed > 0);
                m.duplicated += usize::from(faults.duplicates > 0);
                m.extra += usize::from(faults.extra > 0);
                m.faces += usize::from(
                    on.iter()
                        .all(|k| k.is_some_and(|k| found.skeletons[k].face.is_some())),
                );
                m.people += found.skeletons.len();
                m.ids.push(
                    on.iter()
                        .map(|k| k.and_then(|k| found.skeletons[k].id))
                        .collect(),
                );
                all.push(
                    on.iter()
                        .map(|k| k.map(|k| found.skeletons[k].clone()).unwrap_or_default())
                        .collect(),
                );
            }
            let total = t_all.elapsed().as_secs_f64();
            m.times.push(total * 1e3 / frames as f64); // the mean, for frames a second below
            modes.push((m, all));
        }
        // Face-70 distance of tracking to per-frame, per person and frame; and the body's
        // (BODY_25 points both see, and the wrists alone), in face widths.
        let mut dist = Vec::new();
        let (mut body_d, mut wrist_d) = (Vec::new(), Vec::new());
        for (i, places) in scene.places.iter().enumerate() {
            for (p, place) in places.iter().enumerate() {
                let (a, b) = (&modes[0].1[i][p], &modes[1].1[i][p]);
                for (j, (x, y)) in a.body.iter().zip(&b.body).enumerate() {
                    if x.c > 0.5 && y.c > 0.5 {
                        let d = f64::from((x.x - y.x).hypot(x.y - y.y) / place.face);
                        body_d.push(d);
                        if j == 4 || j == 7 {
                            wrist_d.push(d);
                        }
                    }
                }
                if let (Some(fa), Some(fb)) = (a.face.as_deref(), b.face.as_deref()) {
                    dist.push(f64::from(sequence::face_distance(fa, fb) / place.face));
                }
            }
        }
        for (k, (m, _)) in modes.iter_mut().enumerate() {
            let mean_ms = m.times.pop().unwrap_or(f64::NAN);
            let tracks = if k == 1 {
                format!("{}", tracker.counts().started - started0)
            } else {
                "-".into()
            };
            let d = if k == 1 {
                format!(
                    "{:.3} / {:.3} (body {:.2} / {:.2}, wrists {:.2} / {:.2})",
                    pct(&dist, 0.5),
                    pct(&dist, 0.95),
                    pct(&body_d, 0.5),
                    pct(&body_d, 0.95),
                    pct(&wrist_d, 0.5),
                    pct(&wrist_d, 0.95)
                )
            } else {
                "-".into()
            };
            println!(
                "| {} | {} | {:.1} | {:.0} / {:.0} | {}/{frames} ({:.0} %; {} / {} / {}) | {}/{frames} | {d} | {tracks} |",
                scene.name,
                if k == 1 { "tracking" } else { "per frame" },
                1000.0 / mean_ms,
                pct(&m.times, 0.5),
                pct(&m.times, 0.95),
                m.once,
                100.0 * m.once as f64 / frames as f64,
                m.missed,
                m.duplicated,
                m.extra,
                m.faces,
            );
        }
        // Each person's ids over the video (tracking).
        let ids = &modes[1].0.ids;
        for p in 0..scene.actors.len() {
            let mut seen: Vec<u32> = ids.iter().filter_map(|f| f[p]).collect();
            seen.dedup();
            println!(
                "  {}: person {p}'s ids over the video: {seen:?}",
                scene.name
            );
        }
    }
    let c = tracker.counts();
    println!(
        "\ntracking: {} frames, {} searched from scratch, {} scans, {} faces embedded, {} embeddings reused, {} tracks started, {} merged or dropped, {} faces looked for again from the body",
        c.frames, c.searches, c.scans, c.embedded, c.reused, c.started, c.merged, c.faces_refound
    );
}
