//! The people of a camera image, as the teaching loop and `socialteach perceive` see them: the
//! person detector finds each body, BlazePose gives its keypoints (mapped onto BODY_25), the
//! face mesh and iris its face-70 where the face is seen, and dlib's ResNet the face's 128-D
//! identity embedding. The people of one image run in parallel, a thread each.

use std::time::Instant;

use socialteach_types::params::{ParamError, ParamGuard};
use socialteach_types::{Rgb8Image, Skeleton};

use crate::blazepose::to_body25;
use crate::embed::FaceEmbedder;
use crate::face::{face_region, FaceModel};
use crate::persons::{Person, PersonDetector};
use crate::pose::PoseModel;
use crate::{Models, PeoplePerceiver, PerceptionError, Result};

/// How the pipeline decides who is there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PeopleParams {
    /// People whose body model is less sure than this are left out; faces whose face model is
    /// less sure than this are left out of their skeleton (and get no embedding).
    pub min_presence: f32,
    /// The person detector also runs on a `tiles` x `tiles` grid of overlapping squares (1: the
    /// whole image only); see [`PersonDetector::run_tiled`].
    pub tiles: u32,
}

impl Default for PeopleParams {
    fn default() -> Self {
        Self {
            min_presence: 0.5,
            tiles: 1,
        }
    }
}

impl ParamGuard for PeopleParams {
    /// The pipeline takes its parameters as they are, once checked.
    type Checked = PeopleParams;

    fn check(&self) -> std::result::Result<PeopleParams, ParamError> {
        if !(0.0..=1.0).contains(&self.min_presence) {
            return Err(ParamError::new(
                "min_presence",
                self.min_presence,
                "needs [0, 1]",
            ));
        }
        if !(1..=4).contains(&self.tiles) {
            return Err(ParamError::new("tiles", self.tiles, "needs 1 to 4"));
        }
        Ok(*self)
    }
}

/// What each model said of one detected person.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PersonReport {
    /// The person detector's score.
    pub detector: f32,
    /// The body model's presence.
    pub pose: f32,
    /// Whether the person was kept (body presence at least `min_presence`).
    pub kept: bool,
    /// The face model's presence, where the face was looked for.
    pub face: Option<f32>,
}

/// The people of one image.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PeopleFound {
    /// BODY_25 with face-70 where the face is seen, one per kept person.
    pub skeletons: Vec<Skeleton>,
    /// The face embedding of each skeleton (128-D), `None` without a face.
    pub embeddings: Vec<Option<Vec<f32>>>,
    /// One per detected person, kept or not, in the detector's order.
    pub reports: Vec<PersonReport>,
}

/// Median milliseconds per stage over every image run so far (`None`: the stage never ran).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageMedians {
    /// Person detector.
    pub detector_ms: Option<f64>,
    /// Pose, per person.
    pub pose_ms: Option<f64>,
    /// Face mesh and iris, per person.
    pub face_ms: Option<f64>,
    /// Face embedding, per person.
    pub embed_ms: Option<f64>,
}

#[derive(Debug, Default)]
struct StageTimes {
    detect_ms: Vec<f64>,
    pose_ms: Vec<f64>,
    face_ms: Vec<f64>,
    embed_ms: Vec<f64>,
}

/// The four models and the per-stage timings.
#[derive(Debug)]
pub struct PeoplePipeline {
    detector: PersonDetector,
    pose: PoseModel,
    faces: FaceModel,
    embedder: FaceEmbedder,
    params: PeopleParams,
    times: StageTimes,
}

/// What one person's thread gives back.
struct One {
    found: Option<(Skeleton, Option<Vec<f32>>)>,
    report: PersonReport,
    pose_ms: f64,
    face_ms: Option<f64>,
    embed_ms: Option<f64>,
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

impl PeoplePipeline {
    /// The four models of `models`.
    pub fn load(models: &Models, params: PeopleParams) -> Result<Self> {
        let params = params.check()?;
        Ok(Self {
            pose: PoseModel::from_models(models)?,
            faces: FaceModel::from_models(models)?,
            embedder: FaceEmbedder::from_models(models)?,
            detector: PersonDetector::from_models(models)?,
            params,
            times: StageTimes::default(),
        })
    }

    /// The parameters.
    pub fn params(&self) -> PeopleParams {
        self.params
    }

    /// Every person in `rgb`: BODY_25 (with face-70 where the face is seen), their face
    /// embeddings and what each model said of them. `what` names the image in errors.
    pub fn people(&mut self, rgb: &Rgb8Image, what: &str) -> Result<PeopleFound> {
        let named = |e: PerceptionError| PerceptionError::On {
            what: what.to_string(),
            source: Box::new(e),
        };
        let t = Instant::now();
        let detected = self
            .detector
            .run_tiled(rgb, self.params.tiles)
            .map_err(named)?;
        self.times.detect_ms.push(ms(t));
        let (pose_model, faces, embedder) = (&self.pose, &self.faces, &self.embedder);
        let min_presence = self.params.min_presence;
        let one = |person: &Person| -> Result<One> {
            let t = Instant::now();
            let pose = pose_model.run_region(rgb, &person.region).map_err(named)?;
            let pose_ms = ms(t);
            let mut report = PersonReport {
                detector: person.score,
                pose: pose.presence,
                kept: pose.presence >= min_presence,
                face: None,
            };
            if !report.kept {
                return Ok(One {
                    found: None,
                    report,
                    pose_ms,
                    face_ms: None,
                    embed_ms: None,
                });
            }
            let mut s = to_body25(&pose.landmarks);
            // Face-70 (eye contours and pupils for the gaze features) where the face is seen.
            let (mut face_ms, mut embed_ms, mut embedding) = (None, None, None);
            if let Some(region) = face_region(&pose.landmarks, 0.5) {
                let t = Instant::now();
                let face = faces.run(rgb, &region).map_err(named)?;
                face_ms = Some(ms(t));
                report.face = Some(face.presence);
                if face.presence >= min_presence {
                    let t = Instant::now();
                    embedding = Some(embedder.embed(rgb, &face.keypoints[..]).map_err(named)?);
                    embed_ms = Some(ms(t));
                    s.face = Some(face.keypoints);
                }
            }
            Ok(One {
                found: Some((s, embedding)),
                report,
                pose_ms,
                face_ms,
                embed_ms,
            })
        };
        let results: Vec<Result<One>> = std::thread::scope(|scope| {
            let handles: Vec<_> = detected
                .iter()
                .map(|person| scope.spawn(move || one(person)))
                .collect();
            handles
                .into_iter()
                .map(|h| {
                    h.join().unwrap_or_else(|_| {
                        Err(PerceptionError::Thread {
                            what: what.to_string(),
                        })
                    })
                })
                .collect()
        });
        let mut out = PeopleFound::default();
        for r in results {
            let one = r?;
            self.times.pose_ms.push(one.pose_ms);
            self.times.face_ms.extend(one.face_ms);
            self.times.embed_ms.extend(one.embed_ms);
            if let Some((s, e)) = one.found {
                out.skeletons.push(s);
                out.embeddings.push(e);
            }
            out.reports.push(one.report);
        }
        Ok(out)
    }

    /// Median milliseconds per stage so far.
    pub fn timings(&self) -> StageMedians {
        let median = |v: &[f64]| {
            let mut v = v.to_vec();
            v.sort_by(f64::total_cmp);
            v.get(v.len() / 2).copied()
        };
        StageMedians {
            detector_ms: median(&self.times.detect_ms),
            pose_ms: median(&self.times.pose_ms),
            face_ms: median(&self.times.face_ms),
            embed_ms: median(&self.times.embed_ms),
        }
    }
}

/// The loop's perceiver (`socialteach run --perceive`).
impl PeoplePerceiver for PeoplePipeline {
    fn people(&mut self, rgb: &Rgb8Image) -> Result<(Vec<Skeleton>, Vec<Option<Vec<f32>>>)> {
        PeoplePipeline::people(self, rgb, "rgb:i").map(|f| (f.skeletons, f.embeddings))
    }
}
