//! The people of a camera image, as the teaching loop and `socialteach perceive` see them: the
//! person detector finds each body, BlazePose gives its keypoints (mapped onto BODY_25), the
//! face landmarker its face-70 and face look where the face is seen, and dlib's ResNet the
//! face's 128-D identity embedding. The people of one image run in parallel, a thread each.
//! Then BlazeFace looks for the faces the bodies missed ([`crate::faces`]): each joins the
//! face-less body whose nose it holds, or stands as a head-only person.

use std::time::Instant;

use socialteach_types::params::{ParamError, ParamGuard};
use socialteach_types::skeleton::body;
use socialteach_types::{Keypoint, Rgb8Image, Skeleton};

use crate::blazepose::to_body25;
use crate::embed::FaceEmbedder;
use crate::face::{face_region, Face, FaceModel};
use crate::faces::FaceDetector;
use crate::objects::ObjectNet;
use crate::persons::{auto_tiles, tile_squares, Person, PersonDetector};
use crate::pose::PoseModel;
use crate::{Models, PeoplePerceiver, PerceptionError, Result};

/// How the pipeline decides who is there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PeopleParams {
    /// People whose body model is less sure than this are left out; faces whose face model is
    /// less sure than this are left out of their skeleton (and get no embedding).
    pub min_presence: f32,
    /// The person detector also runs on a `tiles` x `tiles` grid of overlapping squares (1: the
    /// whole image only; see [`PersonDetector::run_tiled`]); `None` (the default): on the grid
    /// of [`auto_tiles`] when the whole image shows no one or someone the models see poorly
    /// ([`PeoplePipeline::people`]), which finds people 2-3 m from the camera.
    pub tiles: Option<u32>,
    /// The person detector also looks at the head of every "person" box of the object
    /// network (CenterNet), which finds people far from the camera; see
    /// [`PersonDetector::head_squares`]. Costs the object network and one detector run per
    /// box.
    pub person_boxes: bool,
}

/// Person boxes under this CenterNet score are not looked at.
pub const PERSON_BOX_SCORE: f32 = 0.3;
/// At most this many person boxes are looked at per image.
pub const PERSON_BOXES_MAX: usize = 8;

impl Default for PeopleParams {
    fn default() -> Self {
        Self {
            min_presence: 0.5,
            tiles: None,
            person_boxes: false,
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
        if let Some(t) = self.tiles.filter(|t| !(1..=4).contains(t)) {
            return Err(ParamError::new("tiles", t, "needs 1 to 4"));
        }
        Ok(*self)
    }
}

/// Every COCO class but "person" (class 0), skipped when the object network's boxes are
/// decoded for people.
const NOT_PERSON: [usize; crate::objects::CLASSES - 1] = {
    let mut v = [0; crate::objects::CLASSES - 1];
    let mut i = 0;
    while i < v.len() {
        v[i] = i + 1;
        i += 1;
    }
    v
};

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
    face_detector: FaceDetector,
    pose: PoseModel,
    faces: FaceModel,
    embedder: FaceEmbedder,
    objects: Option<ObjectNet>,
    params: PeopleParams,
    times: StageTimes,
}

/// A person seen by the face only: BODY_25's nose, eyes and ears from the mesh (confidence
/// the face's presence), the face-70 and the face look.
fn head_only(face: Face) -> Skeleton {
    let mut s = Skeleton::default();
    let at = |i: usize| Keypoint::new(face.mesh[i][0], face.mesh[i][1], face.presence);
    s.body[body::NOSE] = at(4);
    s.body[body::R_EYE] = at(468);
    s.body[body::L_EYE] = at(473);
    s.body[body::R_EAR] = at(234);
    s.body[body::L_EAR] = at(454);
    s.face = Some(face.keypoints);
    s.look = face.look;
    s
}

/// A face-70's width: its jaw's ends (points 0 and 16) apart.
fn jaw(face: &[socialteach_types::Keypoint; 70]) -> f32 {
    (face[16].x - face[0].x).hypot(face[16].y - face[0].y)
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
            face_detector: FaceDetector::from_models(models)?,
            objects: if params.person_boxes {
                Some(ObjectNet::from_models(models)?)
            } else {
                None
            },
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
    ///
    /// With automatic tiles (`tiles: None`), people are first looked for in the whole image;
    /// when it shows no one, or someone the models see poorly (no face-70, or a face narrower
    /// than an eighth of the image's shorter side: 60 pixels at 640 x 480, someone about 1.4 m
    /// from a D435 at that size), the detector also runs on the grid of [`auto_tiles`], and the
    /// people seen poorly are replaced by what the tiles find there (a tile shows them larger,
    /// and its detection gives the body model a better region). A person seen well costs one
    /// detector run.
    pub fn people(&mut self, rgb: &Rgb8Image, what: &str) -> Result<PeopleFound> {
        let named = |e: PerceptionError| PerceptionError::On {
            what: what.to_string(),
            source: Box::new(e),
        };
        let t = Instant::now();
        let auto = self.params.tiles.is_none() && self.objects.is_none();
        let detected = if auto {
            self.detector.run_in(rgb, &[])
        } else {
            self.find(rgb)
        }
        .map_err(named)?;
        let mut detect_ms = ms(t);
        let mut results = self.each(rgb, &detected, what)?;
        let small = rgb.width().min(rgb.height()) as f32 / 8.0;
        let poor = |o: &One| match &o.found {
            Some((s, _)) => s.face.as_deref().is_none_or(|f| jaw(f) < small),
            None => true,
        };
        let tiles = auto_tiles(rgb.width(), rgb.height());
        if auto && tiles > 1 && (results.is_empty() || results.iter().any(poor)) {
            let t = Instant::now();
            let seen_well: Vec<Person> = detected
                .iter()
                .zip(&results)
                .filter(|(_, o)| !poor(o))
                .map(|(p, _)| p.clone())
                .collect();
            let more = self
                .detector
                .run_squares(
                    rgb,
                    &tile_squares(rgb.width(), rgb.height(), tiles),
                    &seen_well,
                )
                .map_err(named)?;
            detect_ms += ms(t);
            let again = self.each(rgb, &more, what)?;
            results.retain(|o| !poor(o));
            results.extend(again);
        }
        self.times.detect_ms.push(detect_ms);
        let mut out = PeopleFound::default();
        for one in results {
            self.times.pose_ms.push(one.pose_ms);
            self.times.face_ms.extend(one.face_ms);
            self.times.embed_ms.extend(one.embed_ms);
            if let Some((s, e)) = one.found {
                out.skeletons.push(s);
                out.embeddings.push(e);
            }
            out.reports.push(one.report);
        }
        self.faces_missed(rgb, &mut out).map_err(named)?;
        Ok(out)
    }

    /// The faces the body path missed (a body the person detector did not find, or whose
    /// face region the body model put off the face): BlazeFace on the whole image and the grid
    /// of [`auto_tiles`]; each face not yet among `out`'s gets the face mesh and, where the
    /// mesh sees a face, joins the face-less body whose nose lies in its box, or stands as a
    /// head-only person (BODY_25 nose, eyes and ears from the mesh; no body).
    fn faces_missed(&self, rgb: &Rgb8Image, out: &mut PeopleFound) -> Result<()> {
        let (w, h) = (rgb.width(), rgb.height());
        let found = self
            .face_detector
            .run_in(rgb, &tile_squares(w, h, auto_tiles(w, h)))?;
        let inside = |b: (f32, f32, f32, f32), k: socialteach_types::Keypoint| {
            k.c > 0.0 && k.x >= b.0 && k.x <= b.2 && k.y >= b.1 && k.y <= b.3
        };
        for f in found {
            let has_face = |s: &Skeleton| {
                s.face
                    .as_deref()
                    .is_some_and(|face| inside(f.face_box, face[30]))
            };
            if out.skeletons.iter().any(has_face) {
                continue;
            }
            let face = self.faces.run(rgb, &f.region)?;
            if face.presence < self.params.min_presence {
                continue;
            }
            // The mesh may settle on a face already found from another detection.
            let nose = face.keypoints[30];
            let seen = out.skeletons.iter().any(|s| {
                s.face.as_deref().is_some_and(|other| {
                    let jaw_w = jaw(other).max(1.0);
                    (other[30].x - nose.x).hypot(other[30].y - nose.y) < 0.3 * jaw_w
                })
            });
            if seen {
                continue;
            }
            let embedding = self.embedder.embed(rgb, &face.keypoints[..])?;
            let body = out
                .skeletons
                .iter()
                .position(|s| s.face.is_none() && inside(f.face_box, s.body[body::NOSE]));
            match body {
                Some(i) => {
                    out.skeletons[i].look = face.look;
                    out.skeletons[i].face = Some(face.keypoints);
                    out.embeddings[i] = Some(embedding);
                }
                None => {
                    out.skeletons.push(head_only(face));
                    out.embeddings.push(Some(embedding));
                }
            }
        }
        Ok(())
    }

    /// The body, face and embedding of each of `detected`, a thread each, in their order.
    fn each(&self, rgb: &Rgb8Image, detected: &[Person], what: &str) -> Result<Vec<One>> {
        let named = |e: PerceptionError| PerceptionError::On {
            what: what.to_string(),
            source: Box::new(e),
        };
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
                    s.look = face.look;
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
        std::thread::scope(|scope| {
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
        })
    }

    /// The people the person detector finds in `rgb` in one pass, with the tiles (for
    /// automatic tiles, always the grid of [`auto_tiles`]) and person boxes of the parameters.
    /// [`PeoplePipeline::people`] with automatic tiles decides on the grid by what the body
    /// and face models make of the whole image's people instead.
    pub fn find(&self, rgb: &Rgb8Image) -> Result<Vec<Person>> {
        let Some(objects) = &self.objects else {
            return match self.params.tiles {
                Some(t) => self.detector.run_tiled(rgb, t),
                None => self
                    .detector
                    .run_tiled(rgb, auto_tiles(rgb.width(), rgb.height())),
            };
        };
        let mut squares = Vec::new();
        if let Some(t) = self.params.tiles.filter(|&t| t > 1) {
            squares.extend(tile_squares(rgb.width(), rgb.height(), t));
        }
        let persons: Vec<_> = objects
            .run(rgb)?
            .boxes(PERSON_BOXES_MAX * 4, &NOT_PERSON)
            .into_iter()
            .filter(|b| b.score >= PERSON_BOX_SCORE)
            .map(|b| b.bbox)
            .collect();
        squares.extend(PersonDetector::head_squares(
            &persons,
            rgb.width(),
            rgb.height(),
            PERSON_BOXES_MAX,
        ));
        self.detector.run_in(rgb, &squares)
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
