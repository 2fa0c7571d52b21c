//! People followed from frame to frame, as MediaPipe's trackers do: each person's landmarks in
//! one frame give their regions in the next (the body model's alignment points the body
//! region, the face mesh the face region), so a followed person costs the body model, one pass
//! of the face mesh and the blend shapes, and no detector. The detectors run only
//!
//! - when no one is followed: the whole per-frame search of [`PeoplePipeline::people`]
//!   (the whole image, the tiles where someone is seen poorly, BlazeFace on all of them);
//! - every [`TrackParams::scan_every`] frames, on one square of the scan cycle (the whole
//!   image, then each tile of [`auto_tiles`] in turn): the person detector and BlazeFace there,
//!   for people who came in; those already followed are skipped. A person 2-3 m away, found
//!   once on a tile, is then followed at the cost of a near one.
//!
//! A track ends when the body model no longer sees its person (presence under
//! [`crate::people::PeopleParams::min_presence`]; for a person seen by the face only, when the mesh no longer
//! sees the face). A face followed off its body (a mesh that went to a neighbour) is looked for
//! again from the body's landmarks, with the mesh's two passes. Tracks that come onto the same
//! person are merged into the older one, and impossible skeletons are dropped, by the same
//! rules as per frame ([`tidy`]).
//!
//! The face embedding of a followed person is reused while the face stays as it was embedded:
//! it is computed again every [`TrackParams::embed_every`] frames, or sooner when the face's
//! width changes by more than [`TrackParams::embed_resize`] or the head turns by more than
//! [`TrackParams::embed_turn_deg`] (an embedding of a face at another size or pose is another
//! sample of the person, which the teacher model should see). Identity cannot change within a
//! track unless the track jumps to another person, which the regular re-embedding bounds.

use std::time::Instant;

use socialteach_types::params::{ParamError, ParamGuard};
use socialteach_types::{FaceLook, Rgb8Image, Skeleton};

use crate::blazepose::to_body25;
use crate::crop::Region;
use crate::face::{face_region, Face};
use crate::people::{
    face_off_body, head_only, jaw, ms, retain_flagged, tidy, whole_square, NextRegions,
    PeopleFound, PeoplePipeline,
};
use crate::persons::{auto_tiles, tile_squares};
use crate::{PeoplePerceiver, PerceptionError, Result};

/// How people are followed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackParams {
    /// While someone is followed, new people are looked for every this many frames, on one
    /// square of the scan cycle at a time.
    pub scan_every: u32,
    /// A followed face is embedded again at least every this many frames.
    pub embed_every: u32,
    /// ... or when its width changes by more than this share since its last embedding.
    pub embed_resize: f32,
    /// ... or when the head turns by more than this (degrees) since its last embedding.
    pub embed_turn_deg: f32,
}

impl Default for TrackParams {
    /// Scan every 3rd frame (at 15 frames a second, the whole image five times a second; with
    /// the two tiles of 640 x 480, every square within 0.6 s); embed at least every 15 frames
    /// (once a second at 15 frames a second), on a 20 % change of size or a 15-degree turn.
    fn default() -> Self {
        Self {
            scan_every: 3,
            embed_every: 15,
            embed_resize: 0.2,
            embed_turn_deg: 15.0,
        }
    }
}

impl ParamGuard for TrackParams {
    type Checked = TrackParams;

    fn check(&self) -> std::result::Result<TrackParams, ParamError> {
        if !(1..=1000).contains(&self.scan_every) {
            return Err(ParamError::new(
                "scan_every",
                self.scan_every,
                "needs 1 to 1000",
            ));
        }
        if !(1..=1000).contains(&self.embed_every) {
            return Err(ParamError::new(
                "embed_every",
                self.embed_every,
                "needs 1 to 1000",
            ));
        }
        if !(self.embed_resize > 0.0 && self.embed_resize.is_finite()) {
            return Err(ParamError::new(
                "embed_resize",
                self.embed_resize,
                "needs a positive share",
            ));
        }
        if !(self.embed_turn_deg > 0.0 && self.embed_turn_deg <= 180.0) {
            return Err(ParamError::new(
                "embed_turn_deg",
                self.embed_turn_deg,
                "needs (0, 180] degrees",
            ));
        }
        Ok(*self)
    }
}

/// The face as it was last embedded.
#[derive(Clone, Debug, PartialEq)]
struct Embedded {
    vector: Vec<f32>,
    frame: u64,
    width: f32,
    forward: Option<[f32; 3]>,
}

impl Embedded {
    /// `vector`, the embedding of `s`'s face in `frame`.
    fn of(vector: Vec<f32>, frame: u64, s: &Skeleton) -> Self {
        Self {
            vector,
            frame,
            width: s.face.as_deref().map_or(0.0, jaw),
            forward: forward(&s.look),
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
struct Track {
    id: u32,
    next: NextRegions,
    embedded: Option<Embedded>,
    /// Where its nose was last, and its face width.
    last: Option<((f32, f32), f32)>,
}

/// What the tracker did, over every frame so far.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TrackCounts {
    /// Frames seen.
    pub frames: u64,
    /// Frames searched from scratch (no one followed).
    pub searches: u64,
    /// Scans of one square for new people.
    pub scans: u64,
    /// Faces embedded.
    pub embedded: u64,
    /// Embeddings reused from an earlier frame.
    pub reused: u64,
    /// Tracks started.
    pub started: u64,
    /// Tracks merged into an older one or dropped as impossible.
    pub merged: u64,
    /// Followed faces looked for again from the body's landmarks (the mesh lost the face, or
    /// went off the body).
    pub faces_refound: u64,
}

/// [`PeoplePipeline`] following people from frame to frame; every skeleton it gives has its
/// track's [`Skeleton::id`].
#[derive(Debug)]
pub struct PeopleTracker {
    pipeline: PeoplePipeline,
    params: TrackParams,
    tracks: Vec<Track>,
    next_id: u32,
    scan_at: usize,
    counts: TrackCounts,
    lost: Vec<Lost>,
}

/// A track lost lately: its id is given back to a person found again where it was lost.
#[derive(Clone, Debug, PartialEq)]
struct Lost {
    id: u32,
    nose: (f32, f32),
    width: f32,
    frame: u64,
}

/// A lost track's id is given back to a person found within this many frames ...
pub const LOST_FRAMES: u64 = 30;
/// ... whose nose is within this many face widths of where it was lost.
pub const LOST_WITHIN: f32 = 1.0;

/// A skeleton's nose: face-70 point 30, else the body's; and its face width (the jaw's span,
/// else the ears' distance, else 0).
fn nose_and_width(s: &Skeleton) -> Option<((f32, f32), f32)> {
    use socialteach_types::skeleton::body;
    let ears = {
        let (l, r) = (s.body[body::L_EAR], s.body[body::R_EAR]);
        if l.c > 0.0 && r.c > 0.0 {
            (l.x - r.x).hypot(l.y - r.y)
        } else {
            0.0
        }
    };
    match s.face.as_deref() {
        Some(f) if f[30].c > 0.0 => Some(((f[30].x, f[30].y), jaw(f))),
        _ => {
            let n = s.body[body::NOSE];
            (n.c > 0.0).then_some(((n.x, n.y), ears))
        }
    }
}

/// The head's forward axis in the camera (the rotation's third column).
fn forward(look: &Option<FaceLook>) -> Option<[f32; 3]> {
    look.map(|l| {
        let r = l.camera_from_head;
        [r[0][2], r[1][2], r[2][2]]
    })
}

/// One followed person in this frame.
struct Followed {
    skeleton: Skeleton,
    next: NextRegions,
    embedding: Option<Vec<f32>>,
    embedded: Option<Embedded>,
    reused: bool,
    refound: bool,
}

impl PeopleTracker {
    /// A tracker over `pipeline`, following no one yet.
    pub fn new(pipeline: PeoplePipeline, params: TrackParams) -> Result<Self> {
        Ok(Self {
            pipeline,
            params: params.check()?,
            tracks: Vec::new(),
            next_id: 0,
            scan_at: 0,
            counts: TrackCounts::default(),
            lost: Vec::new(),
        })
    }

    /// The pipeline (its parameters and stage timings).
    pub fn pipeline(&self) -> &PeoplePipeline {
        &self.pipeline
    }

    /// The tracking parameters.
    pub fn params(&self) -> TrackParams {
        self.params
    }

    /// What the tracker did so far.
    pub fn counts(&self) -> TrackCounts {
        self.counts
    }

    /// Forgets every track (a new video); ids keep counting up.
    pub fn reset(&mut self) {
        self.tracks.clear();
        self.lost.clear();
    }

    /// The people of `rgb`, the next frame of the video: the people followed from the last
    /// frame, and those the search or this frame's scan finds. `what` names the image in
    /// errors.
    pub fn people(&mut self, rgb: &Rgb8Image, what: &str) -> Result<PeopleFound> {
        self.counts.frames += 1;
        let frame = self.counts.frames;
        let named = |e: PerceptionError| PerceptionError::On {
            what: what.to_string(),
            source: Box::new(e),
        };
        if self.tracks.is_empty() {
            self.counts.searches += 1;
            let found = self.pipeline.people(rgb, what)?;
            return Ok(self.adopt(found, frame));
        }
        let followed = self.follow_all(rgb, frame).map_err(named)?;
        let any_lost = followed.iter().any(Option::is_none);
        let mut out = PeopleFound::default();
        let mut from: Vec<Option<usize>> = Vec::new();
        let mut embedded: Vec<Option<Embedded>> = Vec::new();
        for (i, f) in followed.into_iter().enumerate() {
            let Some(f) = f else { continue };
            self.counts.faces_refound += u64::from(f.refound);
            if f.reused {
                self.counts.reused += 1;
            } else if f.embedding.is_some() {
                self.counts.embedded += 1;
            }
            out.skeletons.push(f.skeleton);
            out.embeddings.push(f.embedding);
            out.next.push(f.next);
            from.push(Some(i));
            embedded.push(f.embedded);
        }
        if any_lost {
            // Someone was lost: look at the whole image now rather than at the next scan.
            let (w, h) = (rgb.width(), rgb.height());
            self.scan_square(rgb, &mut out, whole_square(w, h), what)?;
        } else if frame.is_multiple_of(u64::from(self.params.scan_every)) {
            self.scan(rgb, &mut out, what)?;
        }
        from.resize(out.skeletons.len(), None);
        embedded.resize(out.skeletons.len(), None);
        let keep = tidy(&out.skeletons);
        retain_flagged(&mut from, &keep);
        retain_flagged(&mut embedded, &keep);
        self.counts.merged += keep.iter().filter(|k| !**k).count() as u64;
        out.keep(&keep);
        // New people (from the scan) are embedded where their face was.
        for (e, (v, s)) in embedded
            .iter_mut()
            .zip(out.embeddings.iter().zip(&out.skeletons))
        {
            if e.is_none() {
                *e = v.clone().map(|vector| Embedded::of(vector, frame, s));
            }
        }
        let tracks = std::mem::take(&mut self.tracks);
        // The tracks that did not come through this frame are remembered for a while.
        for (i, t) in tracks.iter().enumerate() {
            if !from.contains(&Some(i)) {
                if let Some((nose, width)) = t.last {
                    self.lost.push(Lost {
                        id: t.id,
                        nose,
                        width,
                        frame,
                    });
                }
            }
        }
        self.lost
            .retain(|l| frame.saturating_sub(l.frame) <= LOST_FRAMES);
        let mut next_tracks = Vec::with_capacity(out.skeletons.len());
        for ((s, next), (src, emb)) in out
            .skeletons
            .iter_mut()
            .zip(&out.next)
            .zip(from.into_iter().zip(embedded))
        {
            let id = match src.and_then(|i| tracks.get(i)) {
                Some(t) => t.id,
                None => self.found_again(s).unwrap_or_else(|| self.new_id()),
            };
            s.id = Some(id);
            next_tracks.push(Track {
                id,
                next: *next,
                embedded: emb,
                last: nose_and_width(s),
            });
        }
        self.tracks = next_tracks;
        Ok(out)
    }

    /// The id of the lost track nearest where `s` is found ([`LOST_WITHIN`]), taken off the
    /// lost ones.
    fn found_again(&mut self, s: &Skeleton) -> Option<u32> {
        let (nose, width) = nose_and_width(s)?;
        let (k, _) = self
            .lost
            .iter()
            .enumerate()
            .map(|(k, l)| (k, (l.nose.0 - nose.0).hypot(l.nose.1 - nose.1)))
            .filter(|&(k, d)| d <= LOST_WITHIN * self.lost[k].width.max(width).max(8.0))
            .min_by(|a, b| a.1.total_cmp(&b.1))?;
        Some(self.lost.remove(k).id)
    }

    fn new_id(&mut self) -> u32 {
        let id = self.next_id;
        self.next_id = self.next_id.wrapping_add(1);
        self.counts.started += 1;
        id
    }

    /// Tracks for every person of a per-frame search.
    fn adopt(&mut self, mut found: PeopleFound, frame: u64) -> PeopleFound {
        self.tracks.clear();
        self.lost
            .retain(|l| frame.saturating_sub(l.frame) <= LOST_FRAMES);
        for i in 0..found.skeletons.len() {
            let id = self
                .found_again(&found.skeletons[i])
                .unwrap_or_else(|| self.new_id());
            let s = &mut found.skeletons[i];
            s.id = Some(id);
            let embedded = found.embeddings[i]
                .clone()
                .map(|vector| Embedded::of(vector, frame, s));
            if embedded.is_some() {
                self.counts.embedded += 1;
            }
            self.tracks.push(Track {
                id,
                next: found.next.get(i).copied().unwrap_or_default(),
                embedded,
                last: nose_and_width(s),
            });
        }
        found
    }

    /// This frame's scan: the person detector and BlazeFace on the next square of the cycle;
    /// people not yet in `out` are added to it.
    fn scan(&mut self, rgb: &Rgb8Image, out: &mut PeopleFound, what: &str) -> Result<()> {
        let (w, h) = (rgb.width(), rgb.height());
        let mut cycle = vec![whole_square(w, h)];
        cycle.extend(tile_squares(w, h, auto_tiles(w, h)));
        let square = cycle[self.scan_at % cycle.len()];
        self.scan_at = self.scan_at.wrapping_add(1);
        self.scan_square(rgb, out, square, what)
    }

    /// The person detector and BlazeFace on `square`; people not yet in `out` are added to it.
    fn scan_square(
        &mut self,
        rgb: &Rgb8Image,
        out: &mut PeopleFound,
        square: Region,
        what: &str,
    ) -> Result<()> {
        let named = |e: PerceptionError| PerceptionError::On {
            what: what.to_string(),
            source: Box::new(e),
        };
        self.counts.scans += 1;
        let t = Instant::now();
        let found = self
            .pipeline
            .detector()
            .run_squares(rgb, &[square], &[])
            .map_err(named)?;
        self.pipeline.detected_in(ms(t));
        // Those whose face box is centred near a followed person's nose (within 0.75 of the
        // box's side or of the face's width) are followed already.
        let noses: Vec<((f32, f32), f32)> =
            out.skeletons.iter().filter_map(nose_and_width).collect();
        let new: Vec<_> = found
            .into_iter()
            .filter(|p| {
                let b = p.face_box;
                let (cx, cy) = ((b.0 + b.2) / 2.0, (b.1 + b.3) / 2.0);
                let side = (b.2 - b.0).max(b.3 - b.1);
                !noses
                    .iter()
                    .any(|&((x, y), width)| (x - cx).hypot(y - cy) <= 0.75 * side.max(width))
            })
            .collect();
        if !new.is_empty() {
            let results = self.pipeline.each(rgb, &new, what)?;
            self.pipeline.gather(results, out);
        }
        self.pipeline
            .faces_missed(rgb, out, &[square])
            .map_err(named)
    }

    /// Each track followed into `rgb`, a thread each, in their order; `None` for a track lost.
    fn follow_all(&self, rgb: &Rgb8Image, frame: u64) -> Result<Vec<Option<Followed>>> {
        std::thread::scope(|scope| {
            let handles: Vec<_> = self
                .tracks
                .iter()
                .map(|t| scope.spawn(move || self.follow(rgb, t, frame)))
                .collect();
            handles
                .into_iter()
                .map(|h| {
                    h.join().unwrap_or_else(|_| {
                        Err(PerceptionError::Thread {
                            what: "a followed person".into(),
                        })
                    })
                })
                .collect()
        })
    }

    /// One track in `rgb`.
    fn follow(&self, rgb: &Rgb8Image, track: &Track, frame: u64) -> Result<Option<Followed>> {
        let (pose_model, faces, embedder) = self.pipeline.models();
        let min = self.pipeline.params().min_presence;
        let mut next = NextRegions::default();
        let mut body = None;
        let mut pose_face = None;
        if let Some(region) = &track.next.body {
            let pose = pose_model.run_region(rgb, region)?;
            if pose.presence < min {
                return Ok(None);
            }
            next.body = pose.next_region;
            pose_face = face_region(&pose.landmarks, 0.5);
            body = Some(to_body25(&pose.landmarks));
        }
        let seen = |f: &Face| f.presence >= min;
        let mut face = None;
        if let Some(region) = &track.next.face {
            let f = faces.run_once(rgb, region)?;
            if seen(&f) {
                let on_body = body.as_ref().is_none_or(|b: &Skeleton| {
                    let mut s = b.clone();
                    s.face = Some(f.keypoints.clone());
                    !face_off_body(&s)
                });
                if on_body {
                    face = Some(f);
                }
            }
        }
        let refound = face.is_none() && pose_face.is_some();
        if face.is_none() {
            if let Some(region) = &pose_face {
                let f = faces.run(rgb, region)?;
                if seen(&f) {
                    face = Some(f);
                }
            }
        }
        let mut skeleton = match (body, face.as_ref()) {
            (Some(b), _) => b,
            (None, Some(f)) => head_only(f.clone()),
            (None, None) => return Ok(None),
        };
        let mut embedding = None;
        let mut embedded = track.embedded.clone();
        let mut reused = false;
        if let Some(f) = face {
            next.face = f.next_region;
            let width = jaw(&f.keypoints);
            let fwd = forward(&f.look);
            let still = |e: &Embedded| {
                let turned = match (e.forward, fwd) {
                    (Some(a), Some(b)) => {
                        let dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
                        dot.clamp(-1.0, 1.0).acos().to_degrees() > self.params.embed_turn_deg
                    }
                    _ => false,
                };
                frame.saturating_sub(e.frame) < u64::from(self.params.embed_every)
                    && (width - e.width).abs() <= self.params.embed_resize * e.width.max(1.0)
                    && !turned
            };
            match embedded.as_ref().filter(|e| still(e)) {
                Some(e) => {
                    embedding = Some(e.vector.clone());
                    reused = true;
                }
                None => {
                    let vector = embedder.embed(rgb, &f.keypoints[..])?;
                    embedded = Some(Embedded {
                        vector: vector.clone(),
                        frame,
                        width,
                        forward: fwd,
                    });
                    embedding = Some(vector);
                }
            }
            skeleton.face = Some(f.keypoints);
            skeleton.look = f.look;
        }
        Ok(Some(Followed {
            skeleton,
            next,
            embedding,
            embedded,
            reused,
            refound,
        }))
    }
}

/// People found in every frame anew, or followed from frame to frame: what `socialteach
/// perceive` and the loop run (`--track` / `--no-track`).
#[derive(Debug)]
pub enum Perceiver {
    /// Every frame from scratch ([`PeoplePipeline::people`]).
    PerFrame(PeoplePipeline),
    /// Frames as one video ([`PeopleTracker::people`]).
    Tracking(PeopleTracker),
}

impl Perceiver {
    /// `pipeline`, following people when `track`.
    pub fn new(pipeline: PeoplePipeline, track: Option<TrackParams>) -> Result<Self> {
        Ok(match track {
            Some(params) => Perceiver::Tracking(PeopleTracker::new(pipeline, params)?),
            None => Perceiver::PerFrame(pipeline),
        })
    }

    /// The people of `rgb` (the next frame, when tracking); `what` names it in errors.
    pub fn people(&mut self, rgb: &Rgb8Image, what: &str) -> Result<PeopleFound> {
        match self {
            Perceiver::PerFrame(p) => p.people(rgb, what),
            Perceiver::Tracking(t) => t.people(rgb, what),
        }
    }

    /// The pipeline underneath.
    pub fn pipeline(&self) -> &PeoplePipeline {
        match self {
            Perceiver::PerFrame(p) => p,
            Perceiver::Tracking(t) => t.pipeline(),
        }
    }

    /// What the tracker did, when tracking.
    pub fn counts(&self) -> Option<TrackCounts> {
        match self {
            Perceiver::PerFrame(_) => None,
            Perceiver::Tracking(t) => Some(t.counts()),
        }
    }
}

impl PeoplePerceiver for Perceiver {
    fn people(&mut self, rgb: &Rgb8Image) -> Result<crate::People> {
        Perceiver::people(self, rgb, "rgb:i").map(|f| (f.skeletons, f.embeddings))
    }
}

/// The loop's perceiver (`socialteach run --perceive`, which tracks by default).
impl PeoplePerceiver for PeopleTracker {
    fn people(&mut self, rgb: &Rgb8Image) -> Result<crate::People> {
        PeopleTracker::people(self, rgb, "rgb:i").map(|f| (f.skeletons, f.embeddings))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tracking_parameters_are_checked() {
        assert!(TrackParams::default().check().is_ok());
        for bad in [
            TrackParams {
                scan_every: 0,
                ..TrackParams::default()
            },
            TrackParams {
                embed_every: 0,
                ..TrackParams::default()
            },
            TrackParams {
                embed_resize: f32::NAN,
                ..TrackParams::default()
            },
            TrackParams {
                embed_turn_deg: 0.0,
                ..TrackParams::default()
            },
        ] {
            assert!(bad.check().is_err(), "{bad:?}");
        }
    }

    #[test]
    fn the_head_axis_is_the_rotations_third_column() {
        let look = Some(FaceLook {
            camera_from_head: [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]],
            eyes: [[0.0; 4]; 2],
        });
        assert_eq!(forward(&look), Some([0.0, -1.0, 0.0]));
    }
}
