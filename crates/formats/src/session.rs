//! The session folder: one recorded, simulated or replayed teaching session.
//!
//! ```text
//! SESSION/
//!   manifest.json          what is here (format, version, intrinsics, one entry per frame)
//!   rgb/000000.png         colour, 8-bit PNG or JPEG
//!   depth/000000.png       depth aligned to colour (16-bit mm PNG, or Ho3D code)
//!   skeletons/000000_keypoints.json   OpenPose JSON (optional per frame)
//!   faces/000000.json      face embeddings, one per skeleton (optional per frame)
//!   ground_truth.json      COCO boxes, image id = frame id (optional)
//! ```
//! The full description is `docs/session-format.md`. Paths in the manifest are relative to
//! the folder and may not leave it.

use std::collections::HashSet;
use std::path::{Component, Path, PathBuf};

use serde::{Deserialize, Serialize};
use socialteach_types::{Frame, Intrinsics, Skeleton};

use crate::coco::{parse_json, CocoGroundTruth};
use crate::error::{read_text, FormatError, Result};
use crate::images::{self, DepthEncoding};
use crate::openpose;

/// Value of the manifest's `format` field.
pub const FORMAT_NAME: &str = "socialteach-session";
/// Manifest version this build reads and writes.
pub const FORMAT_VERSION: u32 = 1;
/// File name of the manifest inside a session folder.
pub const MANIFEST: &str = "manifest.json";

/// `manifest.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// `socialteach-session`.
    pub format: String,
    /// The format version.
    pub version: u32,
    /// Free text: who, what, where.
    pub name: String,
    /// Where the frames come from: `simulator`, `realsense`, `icub`, `ho3d`, ...
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
    /// Intrinsics shared by the RGB and the (aligned) depth images.
    pub intrinsics: Intrinsics,
    /// How depth images are stored.
    pub depth_encoding: DepthEncoding,
    /// The frames, in time order.
    pub frames: Vec<FrameEntry>,
    /// COCO ground truth, relative path.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ground_truth: Option<String>,
}

/// One frame of the manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameEntry {
    /// Strictly increasing within the session; the COCO image id of this frame.
    pub id: u64,
    /// Capture time in seconds, non-decreasing.
    pub timestamp_s: f64,
    /// The colour image, relative path.
    pub rgb: String,
    /// The depth image, relative path.
    pub depth: String,
    /// The OpenPose JSON of its people, relative path.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub skeletons: Option<String>,
    /// Optional per-frame JSON with exact ground truth and simulated observations (simulator).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub truth: Option<String>,
    /// Optional ground-truth object mask, 8-bit PNG (0 / 255).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mask: Option<String>,
    /// Optional face embeddings, one per skeleton in the skeleton file's order (`null` where
    /// the face was not seen): JSON `{"embeddings": [[f32; D] | null, ...]}`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub faces: Option<String>,
}

impl FrameEntry {
    /// Every file the entry names, with its field name.
    pub fn files(&self) -> Vec<(&'static str, &str)> {
        let mut v = vec![("rgb", self.rgb.as_str()), ("depth", self.depth.as_str())];
        for (k, p) in [
            ("skeletons", &self.skeletons),
            ("truth", &self.truth),
            ("mask", &self.mask),
            ("faces", &self.faces),
        ] {
            if let Some(p) = p {
                v.push((k, p.as_str()));
            }
        }
        v
    }
}

impl Manifest {
    /// Reads and validates a manifest (not the files it names).
    pub fn parse(text: &str, file: &Path) -> Result<Self> {
        let m: Manifest = parse_json(text, file)?;
        m.validate(file)?;
        Ok(m)
    }

    fn validate(&self, file: &Path) -> Result<()> {
        if self.format != FORMAT_NAME {
            return Err(FormatError::new(
                file,
                "format",
                format!(
                    "is {:?}; a session manifest has {FORMAT_NAME:?}",
                    self.format
                ),
            ));
        }
        if self.version != FORMAT_VERSION {
            return Err(FormatError::new(
                file,
                "version",
                format!(
                    "is {}; this build reads version {FORMAT_VERSION}",
                    self.version
                ),
            ));
        }
        self.intrinsics
            .check()
            .map_err(|e| FormatError::new(file, "intrinsics", e.to_string()))?;
        let mut prev: Option<&FrameEntry> = None;
        for (i, f) in self.frames.iter().enumerate() {
            let here = |k: &str| format!("frames[{i}].{k}");
            if !f.timestamp_s.is_finite() {
                return Err(FormatError::new(
                    file,
                    here("timestamp_s"),
                    "must be finite",
                ));
            }
            if let Some(p) = prev {
                if f.id <= p.id {
                    return Err(FormatError::new(
                        file,
                        here("id"),
                        format!("{} follows {}; frame ids must increase", f.id, p.id),
                    ));
                }
                if f.timestamp_s < p.timestamp_s {
                    return Err(FormatError::new(
                        file,
                        here("timestamp_s"),
                        format!(
                            "{} is earlier than the previous frame's {}",
                            f.timestamp_s, p.timestamp_s
                        ),
                    ));
                }
            }
            for (key, path) in [
                ("rgb", Some(&f.rgb)),
                ("depth", Some(&f.depth)),
                ("skeletons", f.skeletons.as_ref()),
            ] {
                if let Some(path) = path {
                    check_relative(path).map_err(|why| FormatError::new(file, here(key), why))?;
                }
            }
            prev = Some(f);
        }
        if let Some(gt) = &self.ground_truth {
            check_relative(gt).map_err(|why| FormatError::new(file, "ground_truth", why))?;
        }
        Ok(())
    }
}

fn create_parent(path: &Path) -> Result<()> {
    match path.parent() {
        Some(dir) => std::fs::create_dir_all(dir).map_err(|e| FormatError::io(dir, &e)),
        None => Ok(()),
    }
}

fn check_relative(path: &str) -> std::result::Result<(), String> {
    let p = Path::new(path);
    if path.is_empty() {
        return Err("path is empty".into());
    }
    if p.is_absolute()
        || p.components()
            .any(|c| !matches!(c, Component::Normal(_) | Component::CurDir))
    {
        return Err(format!(
            "{path:?} must be a relative path inside the session folder"
        ));
    }
    Ok(())
}

/// An opened session folder.
#[derive(Debug, Clone)]
pub struct Session {
    root: PathBuf,
    /// The manifest.
    pub manifest: Manifest,
}

impl Session {
    /// Opens a session folder: reads and validates the manifest and checks that every file it
    /// names exists.
    pub fn open(dir: &Path) -> Result<Self> {
        let manifest_path = dir.join(MANIFEST);
        let text = read_text(&manifest_path)?;
        let manifest = Manifest::parse(&text, &manifest_path)?;
        let session = Self {
            root: dir.to_path_buf(),
            manifest,
        };
        for (i, f) in session.manifest.frames.iter().enumerate() {
            for (key, path) in [
                ("rgb", Some(&f.rgb)),
                ("depth", Some(&f.depth)),
                ("skeletons", f.skeletons.as_ref()),
            ] {
                if let Some(path) = path {
                    if !session.root.join(path).is_file() {
                        return Err(FormatError::new(
                            &manifest_path,
                            format!("frames[{i}].{key}"),
                            format!("{path} does not exist"),
                        ));
                    }
                }
            }
        }
        if let Some(gt) = &session.manifest.ground_truth {
            if !session.root.join(gt).is_file() {
                return Err(FormatError::new(
                    &manifest_path,
                    "ground_truth",
                    format!("{gt} does not exist"),
                ));
            }
        }
        Ok(session)
    }

    /// The session folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Frames.
    pub fn len(&self) -> usize {
        self.manifest.frames.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.manifest.frames.is_empty()
    }

    /// Absolute path of a manifest-relative path.
    pub fn path(&self, relative: &str) -> PathBuf {
        self.root.join(relative)
    }

    fn entry(&self, index: usize) -> Result<&FrameEntry> {
        self.manifest.frames.get(index).ok_or_else(|| {
            FormatError::new(
                self.root.join(MANIFEST),
                "frames",
                format!(
                    "frame index {index} is past the last frame ({} frames)",
                    self.len()
                ),
            )
        })
    }

    /// Reads frame `index` (position in the manifest, not its id).
    pub fn read_frame(&self, index: usize) -> Result<Frame> {
        let e = self.entry(index)?;
        let k = self.manifest.intrinsics;
        let size = Some((k.width, k.height));
        let rgb = images::read_rgb(&self.path(&e.rgb), size)?;
        let depth = images::read_depth(&self.path(&e.depth), self.manifest.depth_encoding, size)?;
        Frame::new(e.id, e.timestamp_s, rgb, depth, k).map_err(|err| {
            FormatError::new(
                self.root.join(MANIFEST),
                format!("frames[{index}]"),
                err.to_string(),
            )
        })
    }

    /// The skeletons of frame `index`; empty when the frame has none recorded.
    pub fn read_skeletons(&self, index: usize) -> Result<Vec<Skeleton>> {
        match &self.entry(index)?.skeletons {
            Some(p) => openpose::read_file(&self.path(p)),
            None => Ok(Vec::new()),
        }
    }

    /// The face embeddings of frame `index`, one per skeleton (`None` where no face was seen),
    /// or `None` when the frame has no faces file. A file whose count differs from the
    /// skeletons' is refused.
    pub fn read_faces(&self, index: usize) -> Result<Option<Vec<Option<Vec<f32>>>>> {
        let Some(rel) = &self.entry(index)?.faces else {
            return Ok(None);
        };
        let path = self.path(rel);
        let text = std::fs::read_to_string(&path).map_err(|e| FormatError::io(&path, &e))?;
        let f: FacesFile = parse_json(&text, &path)?;
        let people = self.read_skeletons(index)?.len();
        if f.embeddings.len() != people {
            return Err(FormatError::new(
                &path,
                "embeddings",
                format!(
                    "{} embeddings for {people} skeletons (one per skeleton, null for no face)",
                    f.embeddings.len()
                ),
            ));
        }
        if let Some(ids) = f.ids.as_ref().filter(|ids| ids.len() != people) {
            return Err(FormatError::new(
                &path,
                "ids",
                format!(
                    "{} ids for {people} skeletons (one per skeleton)",
                    ids.len()
                ),
            ));
        }
        if let Some(bad) = f
            .embeddings
            .iter()
            .flatten()
            .position(|e| e.is_empty() || e.iter().any(|v| !v.is_finite()))
        {
            return Err(FormatError::new(
                &path,
                "embeddings",
                format!("embedding {bad} is empty or not finite"),
            ));
        }
        Ok(Some(f.embeddings))
    }

    /// The embedder named in frame `index`'s faces file (`None`: no faces file, or a file that
    /// names none, as those written before embedders were recorded).
    pub fn faces_embedder(&self, index: usize) -> Result<Option<String>> {
        let Some(rel) = &self.entry(index)?.faces else {
            return Ok(None);
        };
        let path = self.path(rel);
        let text = std::fs::read_to_string(&path).map_err(|e| FormatError::io(&path, &e))?;
        let f: FacesFile = parse_json(&text, &path)?;
        Ok(f.embedder)
    }

    /// The COCO ground truth, checked against the frames: every image id must be a frame id.
    pub fn read_ground_truth(&self) -> Result<Option<CocoGroundTruth>> {
        let Some(rel) = &self.manifest.ground_truth else {
            return Ok(None);
        };
        let path = self.path(rel);
        let gt = CocoGroundTruth::read(&path)?;
        let ids: HashSet<u64> = self.manifest.frames.iter().map(|f| f.id).collect();
        if let Some((i, img)) = gt
            .images
            .iter()
            .enumerate()
            .find(|(_, img)| !ids.contains(&img.id))
        {
            return Err(FormatError::new(
                &path,
                format!("images[{i}].id"),
                format!("{} is not the id of any frame in the manifest", img.id),
            ));
        }
        Ok(Some(gt))
    }
}

/// A frame may join a session: same intrinsics, a larger id, no earlier time.
pub(crate) fn check_append(manifest: &Manifest, frame: &Frame, path: &Path) -> Result<()> {
    if frame.intrinsics != manifest.intrinsics {
        return Err(FormatError::new(
            path,
            format!("frame {}", frame.id),
            "intrinsics differ from the session's",
        ));
    }
    if let Some(last) = manifest.frames.last() {
        if frame.id <= last.id || frame.timestamp_s < last.timestamp_s {
            return Err(FormatError::new(
                path,
                format!("frame {}", frame.id),
                format!(
                    "must come after frame {} (t = {} s)",
                    last.id, last.timestamp_s
                ),
            ));
        }
    }
    Ok(())
}

/// Writes a new session folder frame by frame; the manifest is written by [`finish`](Self::finish).
#[derive(Debug)]
pub struct SessionWriter {
    root: PathBuf,
    manifest: Manifest,
}

/// Writes a faces file: `{"embeddings": [[128 values] or null, ...]}`, one entry per skeleton
/// of the frame's keypoint file, in its order (`null`: no face seen).
pub fn write_faces(path: &Path, embeddings: &[Option<Vec<f32>>]) -> Result<()> {
    write_faces_by(path, embeddings, None)
}

/// [`write_faces`], naming the network that made the embeddings (`"embedder"`), so that a
/// teacher model can refuse embeddings of another embedding space.
pub fn write_faces_by(
    path: &Path,
    embeddings: &[Option<Vec<f32>>],
    embedder: Option<&str>,
) -> Result<()> {
    write_faces_tracked(path, embeddings, embedder, &[])
}

/// [`write_faces_by`], with the track of each skeleton (`"ids"`, the keypoint file's
/// `person_id`s, `null` for none) when `ids` is not empty; it must then have one entry per
/// embedding.
pub fn write_faces_tracked(
    path: &Path,
    embeddings: &[Option<Vec<f32>>],
    embedder: Option<&str>,
    ids: &[Option<u32>],
) -> Result<()> {
    if !ids.is_empty() && ids.len() != embeddings.len() {
        return Err(FormatError::new(
            path,
            "ids",
            format!("{} ids for {} embeddings", ids.len(), embeddings.len()),
        ));
    }
    let mut v = serde_json::json!({ "embeddings": embeddings });
    if let Some(e) = embedder {
        v["embedder"] = e.into();
    }
    if !ids.is_empty() {
        v["ids"] = serde_json::json!(ids);
    }
    let text =
        serde_json::to_string(&v).map_err(|e| FormatError::new(path, "(json)", e.to_string()))?;
    socialteach_types::fs::write_atomic(path, text.as_bytes())
        .map_err(|e| FormatError::io(path, &e))
}

/// A faces file: one embedding per skeleton, and optionally the embedder that made them.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FacesFile {
    embeddings: Vec<Option<Vec<f32>>>,
    #[serde(default)]
    embedder: Option<String>,
    /// The skeletons' tracks, where perception followed them (read and checked, not kept: the
    /// keypoint file's `person_id`s are the ones used).
    #[serde(default)]
    ids: Option<Vec<Option<u32>>>,
}

impl SessionWriter {
    /// Creates `dir` (which must not already hold a session) with its sub-folders.
    pub fn create(
        dir: &Path,
        name: &str,
        source: Option<&str>,
        intrinsics: Intrinsics,
    ) -> Result<Self> {
        if dir.join(MANIFEST).exists() {
            return Err(FormatError::new(
                dir.join(MANIFEST),
                "(file)",
                "a session already exists here; refusing to overwrite it",
            ));
        }
        intrinsics
            .check()
            .map_err(|e| FormatError::new(dir, "intrinsics", e.to_string()))?;
        for sub in ["rgb", "depth", "skeletons"] {
            let p = dir.join(sub);
            std::fs::create_dir_all(&p).map_err(|e| FormatError::io(&p, &e))?;
        }
        Ok(Self {
            root: dir.to_path_buf(),
            manifest: Manifest {
                format: FORMAT_NAME.into(),
                version: FORMAT_VERSION,
                name: name.into(),
                source: source.map(str::to_string),
                intrinsics,
                depth_encoding: DepthEncoding::Png16Mm,
                frames: Vec::new(),
                ground_truth: None,
            },
        })
    }

    /// Adds a frame and the skeletons seen in it (`None`: not recorded).
    pub fn add_frame(&mut self, frame: &Frame, skeletons: Option<&[Skeleton]>) -> Result<()> {
        self.add_frame_with_truth(frame, skeletons, None, None)
    }

    /// [`add_frame`](Self::add_frame) plus a per-frame truth JSON and an object mask.
    pub fn add_frame_with_truth(
        &mut self,
        frame: &Frame,
        skeletons: Option<&[Skeleton]>,
        truth: Option<&serde_json::Value>,
        mask: Option<&socialteach_types::Mask>,
    ) -> Result<()> {
        check_append(&self.manifest, frame, &self.root.join(MANIFEST))?;
        let stem = format!("{:06}", frame.id);
        let rgb = format!("rgb/{stem}.png");
        let depth = format!("depth/{stem}.png");
        images::write_rgb_png(&self.root.join(&rgb), &frame.rgb)?;
        images::write_depth_png16_mm(&self.root.join(&depth), &frame.depth)?;
        let skeletons = match skeletons {
            Some(people) => {
                let rel = format!("skeletons/{stem}{}", openpose::FILE_SUFFIX);
                openpose::write_file(&self.root.join(&rel), people)?;
                Some(rel)
            }
            None => None,
        };
        let truth = match truth {
            Some(v) => {
                let rel = format!("truth/{stem}.json");
                let path = self.root.join(&rel);
                create_parent(&path)?;
                let text = serde_json::to_string(v)
                    .map_err(|e| FormatError::new(&path, "(json)", e.to_string()))?;
                socialteach_types::fs::write_atomic(&path, text.as_bytes())
                    .map_err(|e| FormatError::io(&path, &e))?;
                Some(rel)
            }
            None => None,
        };
        let mask = match mask {
            Some(m) => {
                let rel = format!("masks/{stem}.png");
                let path = self.root.join(&rel);
                create_parent(&path)?;
                images::write_mask_png(&path, m)?;
                Some(rel)
            }
            None => None,
        };
        self.manifest.frames.push(FrameEntry {
            id: frame.id,
            timestamp_s: frame.timestamp_s,
            rgb,
            depth,
            skeletons,
            truth,
            mask,
            faces: None,
        });
        Ok(())
    }

    /// Writes the face embeddings of the last added frame (one per skeleton, in order).
    pub fn set_faces(&mut self, embeddings: &[Option<Vec<f32>>]) -> Result<()> {
        self.set_faces_by(embeddings, None)
    }

    /// [`set_faces`](Self::set_faces), naming the embedder that made them.
    pub fn set_faces_by(
        &mut self,
        embeddings: &[Option<Vec<f32>>],
        embedder: Option<&str>,
    ) -> Result<()> {
        let root = self.root.join(MANIFEST);
        let Some(entry) = self.manifest.frames.last_mut() else {
            return Err(FormatError::new(
                &root,
                "frames",
                "no frame to attach faces to",
            ));
        };
        let rel = format!("faces/{:06}.json", entry.id);
        let path = self.root.join(&rel);
        create_parent(&path)?;
        write_faces_by(&path, embeddings, embedder)?;
        entry.faces = Some(rel);
        Ok(())
    }

    /// Stores COCO ground truth (validated against the frames when the session is opened).
    pub fn set_ground_truth(&mut self, gt: &CocoGroundTruth) -> Result<()> {
        let rel = "ground_truth.json";
        let path = self.root.join(rel);
        let text = serde_json::to_string(gt)
            .map_err(|e| FormatError::new(&path, "(json)", e.to_string()))?;
        socialteach_types::fs::write_atomic(&path, text.as_bytes())
            .map_err(|e| FormatError::io(&path, &e))?;
        self.manifest.ground_truth = Some(rel.into());
        Ok(())
    }

    /// Writes the manifest atomically and returns the opened session.
    pub fn finish(self) -> Result<Session> {
        let path = self.root.join(MANIFEST);
        let text = serde_json::to_string_pretty(&self.manifest)
            .map_err(|e| FormatError::new(&path, "(json)", e.to_string()))?;
        socialteach_types::fs::write_atomic(&path, text.as_bytes())
            .map_err(|e| FormatError::io(&path, &e))?;
        Session::open(&self.root)
    }
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)] // fixtures are written directly
mod tests {
    use super::*;
    use socialteach_types::{DepthImage, Keypoint, Rgb8Image};

    fn tiny() -> Intrinsics {
        Intrinsics::REALSENSE_D435_640X480.scaled(8, 6)
    }

    fn frame(id: u64) -> Frame {
        let k = tiny();
        let mut rgb = Rgb8Image::new(k.width, k.height);
        rgb.put(1, 1, [id as u8, 2, 3]);
        let mut depth = DepthImage::new(k.width, k.height);
        depth.put_m(2, 3, 1.25).unwrap();
        Frame::new(id, id as f64 / 7.0, rgb, depth, k).unwrap()
    }

    #[test]
    fn write_then_read() {
        let dir = tempfile::tempdir().unwrap();
        let mut w = SessionWriter::create(dir.path(), "unit", Some("test"), tiny()).unwrap();
        let mut s = Skeleton::default();
        s.body[0] = Keypoint::new(3.0, 2.0, 0.9);
        w.add_frame(&frame(0), Some(&[s.clone()])).unwrap();
        w.add_frame(&frame(1), None).unwrap();
        assert!(w.add_frame(&frame(1), None).is_err());
        let session = w.finish().unwrap();
        assert_eq!(session.len(), 2);
        assert_eq!(session.read_frame(1).unwrap(), frame(1));
        assert_eq!(session.read_skeletons(0).unwrap(), vec![s]);
        assert!(session.read_skeletons(1).unwrap().is_empty());
        assert!(session
            .read_frame(2)
            .unwrap_err()
            .problem
            .contains("past the last frame"));
        assert!(SessionWriter::create(dir.path(), "again", None, tiny()).is_err());
    }

    #[test]
    fn faces_one_per_skeleton() {
        let dir = tempfile::tempdir().unwrap();
        let mut w = SessionWriter::create(dir.path(), "unit", Some("test"), tiny()).unwrap();
        let s = Skeleton::default();
        w.add_frame(&frame(0), Some(&[s.clone(), s.clone()]))
            .unwrap();
        w.set_faces(&[Some(vec![0.5, -0.25]), None]).unwrap();
        w.add_frame(&frame(1), Some(std::slice::from_ref(&s)))
            .unwrap();
        w.set_faces(&[None, None]).unwrap();
        w.add_frame(&frame(2), None).unwrap();
        let session = w.finish().unwrap();
        assert_eq!(
            session.read_faces(0).unwrap(),
            Some(vec![Some(vec![0.5, -0.25]), None])
        );
        let e = session.read_faces(1).unwrap_err();
        assert!(e.problem.contains("2 embeddings for 1 skeletons"), "{e}");
        assert_eq!(session.read_faces(2).unwrap(), None);
        std::fs::write(
            dir.path().join("faces/000000.json"),
            r#"{"embeddings":[[],null]}"#,
        )
        .unwrap();
        let e = session.read_faces(0).unwrap_err();
        assert!(e.problem.contains("embedding 0 is empty"), "{e}");
    }

    fn manifest_err(edit: impl Fn(&mut serde_json::Value)) -> String {
        let dir = tempfile::tempdir().unwrap();
        let mut w = SessionWriter::create(dir.path(), "unit", None, tiny()).unwrap();
        w.add_frame(&frame(0), None).unwrap();
        w.add_frame(&frame(1), None).unwrap();
        w.finish().unwrap();
        let p = dir.path().join(MANIFEST);
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
        edit(&mut v);
        std::fs::write(&p, v.to_string()).unwrap();
        let e = Session::open(dir.path()).unwrap_err();
        assert!(e.file.ends_with(MANIFEST));
        format!("{}: {}", e.field, e.problem)
    }

    #[test]
    fn manifest_errors_name_the_field() {
        assert_eq!(
            manifest_err(|v| v["version"] = 2.into()),
            "version: is 2; this build reads version 1"
        );
        assert_eq!(
            manifest_err(|v| v["frames"][1]["id"] = 0.into()),
            "frames[1].id: 0 follows 0; frame ids must increase"
        );
        assert!(
            manifest_err(|v| v["frames"][1]["timestamp_s"] = (-1.0).into())
                .starts_with("frames[1].timestamp_s: -1 is earlier")
        );
        assert_eq!(
            manifest_err(|v| v["frames"][0]["rgb"] = "rgb/nope.png".into()),
            "frames[0].rgb: rgb/nope.png does not exist"
        );
        assert!(
            manifest_err(|v| v["frames"][0]["depth"] = "../x.png".into())
                .contains("must be a relative path inside")
        );
        assert!(manifest_err(|v| v["intrinsics"]["fx"] = (-3.0).into())
            .starts_with("intrinsics: intrinsics.fx is -3"));
        let e = manifest_err(|v| v["frames"][0]["timestamp"] = 1.into());
        assert!(e.contains("unknown field `timestamp`"), "{e}");
        assert!(manifest_err(|v| v["depth_encoding"] = "png8".into())
            .starts_with("depth_encoding: unknown variant `png8`"));
        assert_eq!(
            manifest_err(|v| v["format"] = "x".into()),
            "format: is \"x\"; a session manifest has \"socialteach-session\""
        );
    }

    #[test]
    fn wrong_image_size_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let mut w = SessionWriter::create(dir.path(), "unit", None, tiny()).unwrap();
        w.add_frame(&frame(0), None).unwrap();
        let s = w.finish().unwrap();
        images::write_rgb_png(&dir.path().join("rgb/000000.png"), &Rgb8Image::new(4, 4)).unwrap();
        let e = s.read_frame(0).unwrap_err();
        assert!(e.file.ends_with("rgb/000000.png"));
        assert_eq!(e.problem, "image is 4x4; expected 8x6");
    }
}
