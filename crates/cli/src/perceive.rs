//! `socialteach perceive`: OpenPose-layout skeletons from real images (MediaPipe BlazePose,
//! detector, face mesh and iris, converted to ONNX, run by tract): BODY_25 and face-70 for
//! every person the detector finds.

use std::path::PathBuf;

use clap::Args;

use crate::Failure;

#[derive(Args)]
pub struct PerceiveArgs {
    /// A folder of PNG / JPEG images.
    #[arg(long, required_unless_present = "session", conflicts_with = "session")]
    images: Option<PathBuf>,
    /// A recorded session (`socialteach record`, or any session folder): its frames' skeletons
    /// and face embeddings are perceived and a copy of the session with them is written to
    /// `--out`, ready for `social` and the teaching loop.
    #[arg(long)]
    session: Option<PathBuf>,
    /// With `--images`: folder for the OpenPose JSON files (`NAME_keypoints.json`, BODY_25 and
    /// face-70, one per image), the face embeddings (`NAME_faces.json`, 128-D per person, in
    /// the same order) and the social cues (`NAME_cues.json`: each person's eye-contact
    /// probability by the geometric gaze ray, the estimator `run --perceive` uses, with the
    /// ray's angles). With `--session`: the new session folder.
    #[arg(long)]
    out: PathBuf,
    /// Also draw the keypoints on each image into DIR (PNG).
    #[arg(long, value_name = "DIR")]
    draw: Option<PathBuf>,
    /// People whose body (or face) model is less sure than this are left out (or their face).
    #[arg(long, default_value_t = 0.5)]
    min_presence: f32,
    /// Also run the person detector on a TILES x TILES grid of overlapping squares, for groups
    /// whose faces are small in the whole image (1: the whole image only; each square costs a
    /// detector run, ~35 ms).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=4))]
    tiles: u32,
    /// Folder with converted models (default: $SOCIALTEACH_MODELS, else the models built into
    /// the binary).
    #[arg(long)]
    models: Option<PathBuf>,
}

#[cfg(not(feature = "perception"))]
pub fn run(_a: PerceiveArgs) -> Result<(), Failure> {
    Err(Failure::other(
        "this build was made without the perception runtime (--no-default-features): build the default binary, `cargo build --release -p socialteach`".into(),
    ))
}

#[cfg(feature = "perception")]
use socialteach_perception::people::{PeopleParams, PeoplePipeline, PersonReport, StageMedians};

/// A perception failure: bad input (exit 2) or an output that could not be written (exit 1).
#[cfg(feature = "perception")]
pub(crate) fn failure(e: socialteach_perception::PerceptionError) -> Failure {
    if e.is_input() {
        Failure::bad_input(e.to_string())
    } else {
        Failure::other(e.to_string())
    }
}

/// The people pipeline from the folder `models` (default: `$SOCIALTEACH_MODELS`, else the
/// models built into the binary).
#[cfg(feature = "perception")]
pub(crate) fn pipeline(
    models: Option<PathBuf>,
    min_presence: f32,
    tiles: u32,
) -> Result<PeoplePipeline, Failure> {
    let models = models.map_or_else(
        socialteach_perception::Models::from_env,
        socialteach_perception::Models::Dir,
    );
    PeoplePipeline::load(
        &models,
        PeopleParams {
            min_presence,
            tiles,
        },
    )
    .map_err(failure)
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
    let mut p = pipeline(a.models.clone(), a.min_presence, a.tiles)?;
    let draw = a.draw.as_deref();
    let mut summary = match (&a.images, &a.session) {
        (Some(images), _) => {
            let rows = perceive_images(&mut p, images, &a.out, draw).map_err(failure)?;
            // The estimator the loop uses on perceived people.
            let estimator = socialteach_social::GazeEstimator::Ray(Default::default());
            for r in &rows {
                let stem = r
                    .image
                    .file_stem()
                    .and_then(|s| s.to_str())
                    .unwrap_or("image");
                let cues = socialteach_social::cues_file::image_cues(&r.skeletons, &estimator)
                    .map_err(|e| Failure::other(e.to_string()))?;
                socialteach_social::cues_file::write_cues(
                    &a.out.join(format!("{stem}_cues.json")),
                    &cues,
                )
                .map_err(|e| Failure::other(e.to_string()))?;
            }
            serde_json::json!({
                "images": rows.len(),
                "people": rows.iter().map(|r| r.people).sum::<usize>(),
                "out": a.out.display().to_string(),
                "per_image": rows.iter().map(|r| serde_json::json!({
                    "image": r.image.display().to_string(),
                    "people": r.people,
                    "detections": r.reports.iter().map(report_json).collect::<Vec<_>>(),
                })).collect::<Vec<_>>(),
            })
        }
        (None, Some(session)) => {
            let r = perceive_session(&mut p, session, &a.out, draw).map_err(failure)?;
            serde_json::json!({
                "session": session.display().to_string(),
                "frames": r.frames,
                "people": r.people_per_frame.iter().sum::<usize>(),
                "people_per_frame": r.people_per_frame,
                "out": a.out.display().to_string(),
            })
        }
        (None, None) => return Err(Failure::bad_input("give --images or --session".into())),
    };
    if let Some(m) = summary.as_object_mut() {
        m.extend(timings_json(p.timings()));
    }
    outln!("{summary}");
    Ok(())
}
