//! One frame of the loop from its messages: the image, its depth, and the people, from
//! `skeleton:i` and `faces:i` or from a perceiver run on the image.

use std::path::Path;
use std::time::Instant;

use socialteach_types::{DepthImage, Frame, Intrinsics, Rgb8Image, Skeleton};
use socialteach_yarp::Received;

use super::convert::{parse_faces, to_depth, to_rgb};
use super::transport::{bottle_of, depth_of, rgb_of, Msg};
use super::{LiveConfig, LiveSummary, PeoplePerceiver};
use crate::{PipelineError, Result};

/// A frame with its skeletons and one optional face embedding per skeleton.
pub(super) type Built = (Frame, Vec<Skeleton>, Vec<Option<Vec<f32>>>);

pub(super) fn build_frame(
    config: &LiveConfig,
    id: u64,
    t: f64,
    rgb: &Msg,
    depth: Option<&Msg>,
    skel: Option<&Msg>,
    faces: Option<&Msg>,
) -> Result<Built> {
    let intrinsics = match rgb {
        Msg::Rgb {
            intrinsics: Some(i),
            ..
        } => Some(*i),
        _ => config.intrinsics,
    };
    let frame = frame_of(
        intrinsics,
        id,
        t,
        rgb_of(rgb)?,
        depth.map(depth_of).transpose()?,
    )?;
    let skeletons = match skel {
        Some(m) => {
            let v = bottle_of(m, "skeleton:i")?;
            socialteach_formats::yarp_openpose::parse_bottle(
                &socialteach_yarp::to_text(&v),
                Path::new("skeleton:i"),
            )?
        }
        None => Vec::new(),
    };
    let face_list = match faces {
        Some(m) => parse_faces(&bottle_of(m, "faces:i")?, skeletons.len())?,
        None => vec![None; skeletons.len()],
    };
    Ok((frame, skeletons, face_list))
}

/// The frame of an image and its depth (`intrinsics` default: the D435's at the image's size).
pub(crate) fn camera_frame(
    intrinsics: Option<Intrinsics>,
    id: u64,
    t: f64,
    rgb: &Received,
    depth: Option<&Received>,
) -> Result<Frame> {
    let rgb_img = to_rgb(&rgb.image().map_err(|source| PipelineError::Message {
        port: "rgb:i",
        source,
    })?)?;
    let depth_img = match depth {
        Some(depth) => Some(
            to_depth(&depth.image().map_err(|source| PipelineError::Message {
                port: "depth:i",
                source,
            })?)?
            .0,
        ),
        None => None,
    };
    frame_of(intrinsics, id, t, rgb_img, depth_img)
}

/// The frame of decoded images (`intrinsics` default: the D435's at the image's size).
fn frame_of(
    intrinsics: Option<Intrinsics>,
    id: u64,
    t: f64,
    rgb_img: Rgb8Image,
    depth_img: Option<DepthImage>,
) -> Result<Frame> {
    let Some(depth_img) = depth_img else {
        return Err(PipelineError::NoDepth);
    };
    let intr = intrinsics
        .unwrap_or_default()
        .scaled(rgb_img.width(), rgb_img.height());
    Frame::new(id, t, rgb_img, depth_img, intr)
        .map_err(|source| PipelineError::Frame { id, source })
}

/// The people in `frame` found by `perceiver`, with its time counted in `sum`.
pub(super) fn perceive(
    perceiver: &mut (dyn PeoplePerceiver + '_),
    built: Built,
    sum: &mut LiveSummary,
) -> Result<Built> {
    let (frame, _, _) = built;
    let t0 = Instant::now();
    let (sk, fs) = perceiver
        .people(&frame.rgb)
        .map_err(PipelineError::Perception)?;
    if sk.len() != fs.len() {
        return Err(PipelineError::FaceCount {
            from: "perception",
            embeddings: fs.len(),
            skeletons: sk.len(),
        });
    }
    sum.perceived_people += sk.len();
    sum.perceive_ms.push(t0.elapsed().as_secs_f64() * 1e3);
    Ok((frame, sk, fs))
}
