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
use crate::crop::Region;
use crate::embed::FaceEmbedder;
use crate::face::{face_region, Face, FaceModel};
use crate::faces::FaceDetector;
use crate::objects::ObjectNet;
use crate::persons::{auto_tiles, tile_squares, Person, PersonDetector};
use crate::pose::{BodyModel, PoseModel};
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
    /// The body landmark model.
    pub body_model: BodyModel,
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
            body_model: BodyModel::Full,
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

/// Where a person is looked for in the next frame when perception follows them
/// ([`crate::track::PeopleTracker`]): the regions their landmarks give.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NextRegions {
    /// The body region (from the body model's alignment points); `None` for a person seen by
    /// the face only.
    pub body: Option<Region>,
    /// The face region (from the face mesh); `None` without a face.
    pub face: Option<Region>,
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
    /// Where each skeleton is looked for in the next frame, in their order.
    pub next: Vec<NextRegions>,
    /// Skeletons left out as impossible or as another's duplicate ([`tidy`]).
    pub rejected: usize,
}

impl PeopleFound {
    fn push(&mut self, s: Skeleton, e: Option<Vec<f32>>, next: NextRegions) {
        self.skeletons.push(s);
        self.embeddings.push(e);
        self.next.push(next);
    }

    /// Keeps the people of `keep` (one flag per skeleton).
    pub(crate) fn keep(&mut self, keep: &[bool]) {
        retain_flagged(&mut self.skeletons, keep);
        retain_flagged(&mut self.embeddings, keep);
        retain_flagged(&mut self.next, keep);
        self.rejected += keep.iter().filter(|k| !**k).count();
    }
}

/// Keeps the items of `v` whose flag in `keep` is set (those past its end are kept).
pub(crate) fn retain_flagged<T>(v: &mut Vec<T>, keep: &[bool]) {
    let mut k = keep.iter();
    v.retain(|_| *k.next().unwrap_or(&true));
}

/// A skeleton whose nose is more than this share of its face's width (the jaw's span) from
/// its face mesh's nose: the body model and the face model disagree on where the head is
/// (a body drawn across two faces, or a mesh that went to a neighbour's face).
pub const FACE_BODY_APART: f32 = 0.5;
/// Two faces whose noses are closer than this share of the face's width are the same face.
pub const SAME_FACE: f32 = 0.3;
/// A skeleton whose neck-to-nose line is turned more than this from the image's up (degrees)
/// is upside down: the body model put the head below the neck.
pub const UPSIDE_DOWN_DEG: f32 = 110.0;

/// Whether `s`'s head is below its neck ([`UPSIDE_DOWN_DEG`]).
pub fn upside_down(s: &Skeleton) -> bool {
    let (nose, neck) = (s.body[body::NOSE], s.body[body::NECK]);
    if nose.c <= 0.0 || neck.c <= 0.0 {
        return false;
    }
    let (dx, dy) = (nose.x - neck.x, nose.y - neck.y);
    let len = dx.hypot(dy);
    len > 0.0 && -dy < UPSIDE_DOWN_DEG.to_radians().cos() * len
}

/// Whether `s`'s body nose is far from its face's ([`FACE_BODY_APART`]).
pub fn face_off_body(s: &Skeleton) -> bool {
    let (Some(face), nose) = (s.face.as_deref(), s.body[body::NOSE]) else {
        return false;
    };
    nose.c > 0.0
        && face[30].c > 0.0
        && (face[30].x - nose.x).hypot(face[30].y - nose.y) > FACE_BODY_APART * jaw(face).max(1.0)
}

/// Which of `people` to keep, the first of duplicates winning: a skeleton is left out when it
/// is upside down ([`upside_down`]), when its body and face disagree ([`face_off_body`]),
/// when its face is an earlier skeleton's ([`SAME_FACE`]), or when it has no face and its
/// nose lies on an earlier skeleton's face or near an earlier face-less one's nose (a fifth of
/// that one's shoulder width).
pub fn tidy(people: &[Skeleton]) -> Vec<bool> {
    let mut keep = vec![true; people.len()];
    let nose_of = |s: &Skeleton| match s.face.as_deref() {
        Some(f) if f[30].c > 0.0 => Some((f[30].x, f[30].y)),
        _ => {
            let n = s.body[body::NOSE];
            (n.c > 0.0).then_some((n.x, n.y))
        }
    };
    for (i, s) in people.iter().enumerate() {
        if upside_down(s) || face_off_body(s) {
            keep[i] = false;
            continue;
        }
        let Some(nose) = nose_of(s) else {
            continue;
        };
        let dup = people[..i].iter().zip(&keep).any(|(o, &kept)| {
            let Some(other) = nose_of(o).filter(|_| kept) else {
                return false;
            };
            let d = (other.0 - nose.0).hypot(other.1 - nose.1);
            match (o.face.as_deref(), s.face.as_deref()) {
                (Some(f), Some(_)) => d < SAME_FACE * jaw(f).max(1.0),
                (Some(f), None) => d < FACE_BODY_APART * jaw(f).max(1.0),
                (None, Some(f)) => d < FACE_BODY_APART * jaw(f).max(1.0),
                (None, None) => {
                    let (l, r) = (o.body[body::L_SHOULDER], o.body[body::R_SHOULDER]);
                    let width = if l.c > 0.0 && r.c > 0.0 {
                        (l.x - r.x).hypot(l.y - r.y)
                    } else {
                        0.0
                    };
                    d < 0.2 * width.max(1.0)
                }
            }
        });
        if dup {
            keep[i] = false;
        }
    }
    keep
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
pub(crate) fn head_only(face: Face) -> Skeleton {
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
pub(crate) fn jaw(face: &[socialteach_types::Keypoint; 70]) -> f32 {
    (face[16].x - face[0].x).hypot(face[16].y - face[0].y)
}

/// What one person's thread gives back.
pub(crate) struct One {
    found: Option<(Skeleton, Option<Vec<f32>>)>,
    next: NextRegions,
    report: PersonReport,
    pose_ms: f64,
    face_ms: Option<f64>,
    embed_ms: Option<f64>,
}

pub(crate) fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

impl PeoplePipeline {
    /// The four models of `models`.
    pub fn load(models: &Models, params: PeopleParams) -> Result<Self> {
        let params = params.check()?;
        Ok(Self {
            pose: PoseModel::variant(models, params.body_model)?,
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
        self.gather(results, &mut out);
        let keep = tidy(&out.skeletons);
        out.keep(&keep);
        let (w, h) = (rgb.width(), rgb.height());
        let mut squares = vec![whole_square(w, h)];
        squares.extend(tile_squares(w, h, auto_tiles(w, h)));
        self.faces_missed(rgb, &mut out, &squares).map_err(named)?;
        Ok(out)
    }

    /// Adds the people of `results` to `out`, and their times to the stage timings.
    pub(crate) fn gather(&mut self, results: Vec<One>, out: &mut PeopleFound) {
        for one in results {
            self.times.pose_ms.push(one.pose_ms);
            self.times.face_ms.extend(one.face_ms);
            self.times.embed_ms.extend(one.embed_ms);
            if let Some((s, e)) = one.found {
                out.push(s, e, one.next);
            }
            out.reports.push(one.report);
        }
    }

    /// Records a person detector's time.
    pub(crate) fn detected_in(&mut self, ms: f64) {
        self.times.detect_ms.push(ms);
    }

    pub(crate) fn detector(&self) -> &PersonDetector {
        &self.detector
    }

    pub(crate) fn models(&self) -> (&PoseModel, &FaceModel, &FaceEmbedder) {
        (&self.pose, &self.faces, &self.embedder)
    }

    /// The faces the body path missed (a body the person detector did not find, or whose
    /// face region the body model put off the face): BlazeFace on `squares` (per frame: the
    /// whole image and the grid of [`auto_tiles`]); each face not yet among `out`'s gets the
    /// face mesh and, where the mesh sees a face, joins the face-less body whose nose lies in
    /// its box, or stands as a head-only person (BODY_25 nose, eyes and ears from the mesh; no
    /// body).
    pub(crate) fn faces_missed(
        &self,
        rgb: &Rgb8Image,
        out: &mut PeopleFound,
        squares: &[Region],
    ) -> Result<()> {
        let found = self.face_detector.run_on(rgb, squares)?;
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
                    out.next[i].face = face.next_region;
                    out.skeletons[i].look = face.look;
                    out.skeletons[i].face = Some(face.keypoints);
                    out.embeddings[i] = Some(embedding);
                }
                None => {
                    let next = NextRegions {
                        body: None,
                        face: face.next_region,
                    };
                    out.push(head_only(face), Some(embedding), next);
                }
            }
        }
        Ok(())
    }

    /// The body, face and embedding of each of `detected`, a thread each, in their order.
    pub(crate) fn each(
        &self,
        rgb: &Rgb8Image,
        detected: &[Person],
        what: &str,
    ) -> Result<Vec<One>> {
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
                    next: NextRegions::default(),
                    report,
                    pose_ms,
                    face_ms: None,
                    embed_ms: None,
                });
            }
            let mut s = to_body25(&pose.landmarks);
            let mut next = NextRegions {
                body: pose.next_region,
                face: None,
            };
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
                    next.face = face.next_region;
                    s.face = Some(face.keypoints);
                    s.look = face.look;
                }
            }
            Ok(One {
                found: Some((s, embedding)),
                next,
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

/// The square of the whole `width` x `height` image (letterboxed for the detectors).
pub fn whole_square(width: u32, height: u32) -> Region {
    let (w, h) = (width as f32, height as f32);
    Region {
        centre: (w / 2.0, h / 2.0),
        size: w.max(h),
        angle: 0.0,
    }
}

/// The loop's perceiver (`socialteach run --perceive --no-track`).
impl PeoplePerceiver for PeoplePipeline {
    fn people(&mut self, rgb: &Rgb8Image) -> Result<(Vec<Skeleton>, Vec<Option<Vec<f32>>>)> {
        PeoplePipeline::people(self, rgb, "rgb:i").map(|f| (f.skeletons, f.embeddings))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use socialteach_types::skeleton::FACE_70;

    /// A standing person with the nose at (x, 100), shoulders 80 pixels apart, and a face-70
    /// 60 pixels wide whose nose tip is at (face_x, 100).
    fn person(x: f32, face_x: Option<f32>) -> Skeleton {
        let mut s = Skeleton::default();
        s.body[body::NOSE] = Keypoint::new(x, 100.0, 0.9);
        s.body[body::NECK] = Keypoint::new(x, 160.0, 0.9);
        s.body[body::R_SHOULDER] = Keypoint::new(x - 40.0, 160.0, 0.9);
        s.body[body::L_SHOULDER] = Keypoint::new(x + 40.0, 160.0, 0.9);
        if let Some(fx) = face_x {
            let mut f = Box::new([Keypoint::new(fx, 100.0, 0.9); FACE_70]);
            f[0] = Keypoint::new(fx - 30.0, 90.0, 0.9);
            f[16] = Keypoint::new(fx + 30.0, 90.0, 0.9);
            s.face = Some(f);
        }
        s
    }

    #[test]
    fn tidy_keeps_people_and_drops_duplicates_and_impossible_skeletons() {
        let a = person(100.0, Some(100.0));
        let b = person(300.0, Some(300.0));
        assert_eq!(tidy(&[a.clone(), b.clone()]), [true, true]);
        // The same face again, a few pixels off (under 0.3 of its 60-pixel width): dropped.
        let again = person(105.0, Some(110.0));
        assert_eq!(tidy(&[a.clone(), again, b.clone()]), [true, false, true]);
        // Its body without a face, nose on a's face: dropped; one a face width away: kept.
        assert_eq!(tidy(&[a.clone(), person(120.0, None)]), [true, false]);
        assert_eq!(tidy(&[a.clone(), person(170.0, None)]), [true, true]);
        // Upside down: the nose 60 pixels below the neck.
        let mut flipped = person(500.0, None);
        flipped.body[body::NOSE].y = 220.0;
        assert!(upside_down(&flipped));
        assert_eq!(tidy(&[a.clone(), flipped]), [true, false]);
        // Leaning 60 degrees is not upside down.
        let mut leaning = person(500.0, None);
        leaning.body[body::NOSE] = Keypoint::new(500.0 + 52.0, 130.0, 0.9);
        assert!(!upside_down(&leaning));
        // A body between two faces whose mesh went to one of them (its nose 40 pixels, 0.67
        // of the face's width, from the body's): dropped, and the face stays with a.
        let across = person(200.0, Some(240.0));
        assert!(face_off_body(&across));
        assert_eq!(tidy(&[across, a]), [false, true]);
        // Missing keypoints decide nothing.
        assert_eq!(
            tidy(&[Skeleton::default(), Skeleton::default()]),
            [true, true]
        );
    }
}
