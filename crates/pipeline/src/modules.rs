//! socialteach's modules served on their own over YARP, so that one loop can spread over
//! several machines (perception on a machine with the cores, the loop beside the robot).
//!
//! The detection module is [`detection`] (`socialteach detect --yarp`).
//!
//! The perception module ([`serve_perception`], `socialteach perceive --yarp`), ports under its
//! prefix (`/socialteach/perception` by default):
//!
//! | port | direction | content |
//! |---|---|---|
//! | `rgb:i` | in | camera images, as the loop's `rgb:i` takes them, optional Stamp |
//! | `target:o` | out | the people as yarpOpenPose's `target:o` bottles (BODY_25 and face-70) |
//! | `faces:o` | out | one face embedding per skeleton, same order: `((f f ...) () ...)` |
//!
//! Both outputs carry the image's Stamp (a Stamp of the module's own count and clock when the
//! image had none), so that `socialteach run` pairs them with the same image from the camera:
//! `run --from skeleton=PREFIX/target:o --from faces=PREFIX/faces:o` without `--perceive`.
//! An image that cannot be used is counted and logged, and the module goes on.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use serde::Serialize;
use socialteach_yarp::{NameServer, Port, PortOptions, Stamp};

use crate::live::{faces_bottle, to_rgb, PeoplePerceiver};

pub mod detection;
use crate::{yarp_err, PipelineError, Result};
pub use detection::{serve_detection, DetectionModule, DetectionSummary};

/// How the perception module runs.
#[derive(Clone, Debug)]
pub struct PerceptionModule {
    /// Port name prefix.
    pub prefix: String,
    /// Camera ports to subscribe `rgb:i` to.
    pub sources: Vec<String>,
    /// Reader ports to connect `target:o` to.
    pub skeleton_sinks: Vec<String>,
    /// Reader ports to connect `faces:o` to.
    pub faces_sinks: Vec<String>,
    /// Stop after this many images.
    pub max_frames: Option<usize>,
    /// Stop when no image came for this long (after the first).
    pub idle_stop_s: Option<f64>,
}

impl Default for PerceptionModule {
    fn default() -> Self {
        Self {
            prefix: "/socialteach/perception".into(),
            sources: Vec::new(),
            skeleton_sinks: Vec::new(),
            faces_sinks: Vec::new(),
            max_frames: None,
            idle_stop_s: None,
        }
    }
}

/// What the perception module did.
#[derive(Clone, Debug, Default, Serialize)]
pub struct PerceptionSummary {
    /// Images perceived.
    pub frames: usize,
    /// People found over all images.
    pub people: usize,
    /// Images that could not be used (wrong pixel type, a failed model), each logged.
    pub bad_frames: usize,
    /// Images with no Stamp, given one of the module's own.
    pub unstamped: usize,
    /// Median milliseconds of perception per image.
    pub perceive_ms_median: Option<f64>,
}

/// Serves `perceiver` on YARP until `stop` is set, `max_frames` images are perceived or no
/// image came for `idle_stop_s` (see the module documentation).
pub fn serve_perception(
    ns: &NameServer,
    perceiver: &mut dyn PeoplePerceiver,
    config: &PerceptionModule,
    stop: &AtomicBool,
) -> Result<PerceptionSummary> {
    let name = |n: &str| format!("{}/{n}", config.prefix);
    let rgb = Port::open(ns, &name("rgb:i"), PortOptions::input(1)).map_err(yarp_err)?;
    let target = Port::open(ns, &name("target:o"), PortOptions::output()).map_err(yarp_err)?;
    let faces = Port::open(ns, &name("faces:o"), PortOptions::output()).map_err(yarp_err)?;
    for s in &config.sources {
        rgb.subscribe(s).map_err(yarp_err)?;
    }
    for (port, sinks) in [
        (&target, &config.skeleton_sinks),
        (&faces, &config.faces_sinks),
    ] {
        for s in sinks {
            port.connect(s).map_err(yarp_err)?;
        }
    }
    let mut sum = PerceptionSummary::default();
    let mut times = Vec::new();
    let mut last = Instant::now();
    let mut seen_any = false;
    let start = Instant::now();
    while !stop.load(Ordering::SeqCst) && config.max_frames.is_none_or(|m| sum.frames < m) {
        let Some(m) = rgb.read(Duration::from_millis(100)).map_err(yarp_err)? else {
            if seen_any
                && config
                    .idle_stop_s
                    .is_some_and(|s| last.elapsed().as_secs_f64() >= s)
            {
                break;
            }
            continue;
        };
        seen_any = true;
        last = Instant::now();
        let stamp = m.stamp().unwrap_or_else(|| {
            sum.unstamped += 1;
            Stamp {
                seq: (sum.frames + sum.bad_frames) as i64,
                time: start.elapsed().as_secs_f64(),
            }
        });
        let t = Instant::now();
        let people = m
            .image()
            .map_err(|source| PipelineError::Message {
                port: "rgb:i",
                source,
            })
            .and_then(|img| to_rgb(&img))
            .and_then(|rgb| perceiver.people(&rgb).map_err(PipelineError::Perception));
        let (skeletons, embeddings) = match people {
            Ok(p) => p,
            Err(e) => {
                sum.bad_frames += 1;
                log::warn!("{}: image {} skipped: {e}", config.prefix, stamp.seq);
                continue;
            }
        };
        times.push(t.elapsed().as_secs_f64() * 1e3);
        let text = socialteach_formats::yarp_openpose::to_bottle_text(&skeletons);
        let bottle = socialteach_yarp::parse_text(&text).map_err(|source| {
            PipelineError::SkeletonBottle {
                frame: sum.frames,
                source,
            }
        })?;
        // Faces first: a reader pairing by Stamp has them when the skeletons come.
        faces.write_stamped(&faces_bottle(&embeddings), stamp);
        target.write_stamped(&bottle, stamp);
        sum.frames += 1;
        sum.people += skeletons.len();
    }
    times.sort_by(f64::total_cmp);
    sum.perceive_ms_median = times.get(times.len() / 2).copied();
    Ok(sum)
}
