//! `socialteach perceive`: OpenPose-layout skeletons from real images (MediaPipe's BlazePose
//! and its detector, BlazeFace, FaceMesh V2 and its blend shapes, converted to ONNX, run by
//! tract): BODY_25 and face-70 and the face look for every person found.

use std::path::PathBuf;

use clap::Args;

use crate::args::{BodyModelArg, Tiles};
use crate::Failure;

#[derive(Args)]
pub struct PerceiveArgs {
    /// A folder of PNG / JPEG images.
    #[arg(long, required_unless_present_any = ["session", "yarp"], conflicts_with_all = ["session", "yarp"])]
    images: Option<PathBuf>,
    /// A recorded session (`socialteach record`, or any session folder): its frames' skeletons
    /// and face embeddings are perceived and a copy of the session with them is written to
    /// `--out`, ready for `social` and the teaching loop.
    #[arg(long, conflicts_with = "yarp")]
    session: Option<PathBuf>,
    /// With --yarp: serve perception as a YARP module: camera images in on PREFIX/rgb:i, the
    /// people out on PREFIX/target:o (yarpOpenPose bottles) and PREFIX/faces:o (face
    /// embeddings), both with the image's Stamp, for `socialteach run --from
    /// skeleton=PREFIX/target:o --from faces=PREFIX/faces:o` on another machine.
    #[command(flatten)]
    yarp: crate::args::YarpArgs,
    /// With --yarp: port name prefix.
    #[arg(long, default_value = "/socialteach/perception")]
    prefix: String,
    /// With --yarp: a camera port to subscribe PREFIX/rgb:i to (repeatable).
    #[arg(long = "from", value_name = "PORT")]
    sources: Vec<String>,
    /// With --yarp: reader ports to send PREFIX/target:o to (repeatable).
    #[arg(long = "to-skeleton", value_name = "PORT")]
    skeleton_sinks: Vec<String>,
    /// With --yarp: reader ports to send PREFIX/faces:o to (repeatable).
    #[arg(long = "to-faces", value_name = "PORT")]
    faces_sinks: Vec<String>,
    /// With --yarp: stop after this many images.
    #[arg(long)]
    max_frames: Option<usize>,
    /// With --yarp: stop when no image came for this many seconds (after the first).
    #[arg(long, value_name = "SECONDS")]
    idle_stop: Option<f64>,
    /// With `--images`: folder for the OpenPose JSON files (`NAME_keypoints.json`, BODY_25 and
    /// face-70, one per image), the face embeddings (`NAME_faces.json`, 128-D per person, in
    /// the same order) and the social cues (`NAME_cues.json`: each person's eye-contact
    /// probability by the face look, the estimator `run --perceive` uses, with the gaze's and
    /// the head's angles, yaw and pitch). With `--session`: the new session folder.
    #[arg(long, required_unless_present = "yarp")]
    out: Option<PathBuf>,
    /// Also draw the keypoints on each image into DIR (PNG).
    #[arg(long, value_name = "DIR")]
    draw: Option<PathBuf>,
    /// People whose body (or face) model is less sure than this are left out (or their face).
    #[arg(long, default_value_t = 0.5)]
    min_presence: f32,
    /// Where the person detector looks: `auto` (the whole image, and, when it shows no one or
    /// someone small, a grid of overlapping squares, 2 x 2 at 640 x 480: people 2-3 m away
    /// are found), or N: the whole image and always an N x N grid (1: the whole image only,
    /// fastest). Each square costs a detector run, ~35 ms.
    #[arg(long, default_value = "auto")]
    tiles: Tiles,
    /// Folder with converted models (default: $SOCIALTEACH_MODELS, else the models built into
    /// the binary).
    #[arg(long)]
    models: Option<PathBuf>,
    /// The body landmark model.
    #[arg(long, value_enum, default_value_t = BodyModelArg::Full)]
    body_model: BodyModelArg,
    /// With --images: the folder is one video's frames, in name order: people are followed
    /// from frame to frame (an id per person in `person_id` and the faces file's `ids`) and the
    /// detectors run only to find newcomers. Without it each image is perceived on its own.
    #[arg(long, conflicts_with = "no_track")]
    track: bool,
    /// With --session or --yarp, which follow people from frame to frame by default: perceive
    /// each frame on its own, from scratch.
    #[arg(long)]
    no_track: bool,
}

#[cfg(not(feature = "perception"))]
pub fn run(_a: PerceiveArgs) -> Result<(), Failure> {
    Err(Failure::other(
        "this build was made without the perception runtime (--no-default-features): build the default binary, `cargo build --release -p socialteach`".into(),
    ))
}

#[cfg(feature = "perception")]
use socialteach_perception::people::{PeopleParams, PeoplePipeline, PersonReport, StageMedians};

/// The people pipeline from the folder `models` (default: `$SOCIALTEACH_MODELS`, else the
/// models built into the binary).
#[cfg(feature = "perception")]
pub(crate) fn pipeline(
    models: Option<PathBuf>,
    min_presence: f32,
    tiles: Tiles,
    body: BodyModelArg,
) -> Result<PeoplePipeline, Failure> {
    let models = models.map_or_else(
        socialteach_perception::Models::from_env,
        socialteach_perception::Models::Dir,
    );
    PeoplePipeline::load(
        &models,
        PeopleParams {
            min_presence,
            tiles: tiles.0,
            body_model: match body {
                BodyModelArg::Full => socialteach_perception::pose::BodyModel::Full,
                BodyModelArg::Lite => socialteach_perception::pose::BodyModel::Lite,
            },
            ..Default::default()
        },
    )
    .map_err(Failure::from)
}

/// `pipeline`, following people from frame to frame when `track` (with the default tracking
/// parameters).
#[cfg(feature = "perception")]
pub(crate) fn perceiver(
    pipeline: PeoplePipeline,
    track: bool,
) -> Result<socialteach_perception::track::Perceiver, Failure> {
    socialteach_perception::track::Perceiver::new(
        pipeline,
        track.then(socialteach_perception::track::TrackParams::default),
    )
    .map_err(Failure::from)
}

/// What the tracker did, for the summaries.
#[cfg(feature = "perception")]
pub(crate) fn tracking_json(
    p: &socialteach_perception::track::Perceiver,
) -> serde_json::Map<String, serde_json::Value> {
    let mut m = serde_json::Map::new();
    m.insert("tracking".into(), p.counts().is_some().into());
    if let Some(c) = p.counts() {
        m.insert(
            "tracks".into(),
            serde_json::json!({
                "frames": c.frames,
                "searched_from_scratch": c.searches,
                "scans": c.scans,
                "started": c.started,
                "merged_or_dropped": c.merged,
                "faces_embedded": c.embedded,
                "embeddings_reused": c.reused,
            }),
        );
    }
    m
}

#[cfg(feature = "perception")]
fn report_json(r: &PersonReport) -> serde_json::Value {
    if r.kept {
        serde_json::json!({"detector": r.detector, "pose": r.pose, "face": r.face})
    } else {
        serde_json::json!({"detector": r.detector, "pose": r.pose})
    }
}

#[cfg(feature = "perception")]
fn timings_json(t: StageMedians) -> serde_json::Map<String, serde_json::Value> {
    let mut m = serde_json::Map::new();
    m.insert("detector_ms_median".into(), t.detector_ms.into());
    m.insert("pose_ms_median".into(), t.pose_ms.into());
    m.insert("face_ms_median".into(), t.face_ms.into());
    m.insert("embed_ms_median".into(), t.embed_ms.into());
    m
}

#[cfg(feature = "perception")]
pub fn run(a: PerceiveArgs) -> Result<(), Failure> {
    use socialteach_perception::batch::{perceive_images, perceive_session};
    let pipe = pipeline(a.models.clone(), a.min_presence, a.tiles, a.body_model)?;
    if a.track && a.images.is_none() {
        return Err(Failure::bad_input(
            "--track is for --images (a folder of one video's frames); --session and --yarp track by default (--no-track turns it off)".into(),
        ));
    }
    if a.no_track && a.images.is_some() {
        return Err(Failure::bad_input(
            "--no-track is for --session and --yarp; --images perceives each image on its own unless --track".into(),
        ));
    }
    let track = if a.images.is_some() {
        a.track
    } else {
        !a.no_track
    };
    let mut p = perceiver(pipe, track)?;
    if a.yarp.enabled() {
        return serve(a, p);
    }
    let draw = a.draw.as_deref();
    let Some(out) = a.out.clone() else {
        return Err(Failure::bad_input("give --out".into()));
    };
    let mut summary = match (&a.images, &a.session) {
        (Some(images), _) => {
            let rows = perceive_images(&mut p, images, &out, draw)?;
            // The estimator the loop uses on perceived people.
            let estimator = socialteach_social::GazeEstimator::Look(Default::default());
            for r in &rows {
                let stem = r
                    .image
                    .file_stem()
                    .and_then(|s| s.to_str())
                    .unwrap_or("image");
                let cues = socialteach_social::cues_file::image_cues(&r.skeletons, &estimator)?;
                socialteach_social::cues_file::write_cues(
                    &out.join(format!("{stem}_cues.json")),
                    &cues,
                )?;
            }
            serde_json::json!({
                "images": rows.len(),
                "people": rows.iter().map(|r| r.people).sum::<usize>(),
                "out": out.display().to_string(),
                "per_image": rows.iter().map(|r| serde_json::json!({
                    "image": r.image.display().to_string(),
                    "people": r.people,
                    "detections": r.reports.iter().map(report_json).collect::<Vec<_>>(),
                })).collect::<Vec<_>>(),
            })
        }
        (None, Some(session)) => {
            let r = perceive_session(&mut p, session, &out, draw)?;
            serde_json::json!({
                "session": session.display().to_string(),
                "frames": r.frames,
                "people": r.people_per_frame.iter().sum::<usize>(),
                "people_per_frame": r.people_per_frame,
                "out": out.display().to_string(),
            })
        }
        (None, None) => return Err(Failure::bad_input("give --images or --session".into())),
    };
    if let Some(m) = summary.as_object_mut() {
        m.extend(timings_json(p.pipeline().timings()));
        m.extend(tracking_json(&p));
    }
    outln!("{summary}");
    Ok(())
}

/// `perceive --yarp`: the perception module on YARP until Ctrl-C, `--max-frames` or
/// `--idle-stop`; prints its summary with the stage timings.
#[cfg(feature = "perception")]
fn serve(a: PerceiveArgs, mut p: socialteach_perception::track::Perceiver) -> Result<(), Failure> {
    use socialteach_pipeline::modules::{serve_perception, PerceptionModule};
    let ns = a.yarp.name_server("perceive --yarp")?;
    let config = PerceptionModule {
        prefix: a.prefix,
        sources: a.sources,
        skeleton_sinks: a.skeleton_sinks,
        faces_sinks: a.faces_sinks,
        max_frames: a.max_frames,
        idle_stop_s: a.idle_stop,
    };
    eprintln!(
        "socialteach perceive: images in on {0}/rgb:i, people out on {0}/target:o and {0}/faces:o; ports on {1} registered with the name server at {2} (Ctrl-C stops)",
        config.prefix,
        ns.host.map_or_else(|| "?".to_string(), |h| h.to_string()),
        ns.addr
    );
    let stop = crate::args::stop_on_ctrl_c();
    let sum = serve_perception(&ns, &mut p, &config, &stop)?;
    let mut v = serde_json::to_value(&sum).map_err(|e| Failure::other(e.to_string()))?;
    if let Some(m) = v.as_object_mut() {
        m.extend(timings_json(p.pipeline().timings()));
        m.extend(tracking_json(&p));
    }
    outln!("{v}");
    Ok(())
}
