//! Perception over recorded inputs (`socialteach perceive`): a folder of images becomes OpenPose
//! JSON and faces files, a session becomes a copy of itself with perceived skeletons and face
//! embeddings.

use std::path::{Path, PathBuf};

use socialteach_formats::session::{write_faces_tracked, Session, SessionWriter};
use socialteach_types::{Rgb8Image, Skeleton};

use crate::draw::draw_people;
use crate::people::PersonReport;
use crate::track::Perceiver;
use crate::{PerceptionError, Result};

/// What perception found in one image of a folder.
#[derive(Clone, Debug, PartialEq)]
pub struct ImageResult {
    /// The image file.
    pub image: PathBuf,
    /// People kept (skeletons written).
    pub people: usize,
    /// Every detected person, kept or not.
    pub reports: Vec<PersonReport>,
    /// The people kept, in the keypoint file's order.
    pub skeletons: Vec<Skeleton>,
}

/// What perception found in a session.
#[derive(Clone, Debug, PartialEq)]
pub struct SessionResult {
    /// Frames read.
    pub frames: usize,
    /// People kept in each frame.
    pub people_per_frame: Vec<usize>,
}

fn write_err(e: socialteach_formats::FormatError) -> PerceptionError {
    PerceptionError::Write(e)
}

/// The PNG and JPEG files of `dir`, sorted by name.
pub fn image_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|source| PerceptionError::Open {
            path: dir.to_path_buf(),
            source,
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .and_then(|x| x.to_str())
                .is_some_and(|x| matches!(x.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg"))
        })
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(PerceptionError::NoImages {
            dir: dir.to_path_buf(),
        });
    }
    Ok(files)
}

fn draw_into(dir: Option<&Path>, stem: &str, rgb: &Rgb8Image, people: &[Skeleton]) -> Result<()> {
    if let Some(dir) = dir {
        let png = dir.join(format!("{stem}.png"));
        let drawn = draw_people(rgb, people);
        let (w, h) = drawn.dimensions();
        let drawn = Rgb8Image::from_raw(w, h, drawn.into_raw()).map_err(|e| {
            PerceptionError::Write(socialteach_formats::FormatError::new(
                &png,
                "(image)",
                e.to_string(),
            ))
        })?;
        socialteach_formats::images::write_rgb_png(&png, &drawn).map_err(PerceptionError::Write)?;
    }
    Ok(())
}

fn create_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|source| PerceptionError::Io {
        path: dir.display().to_string(),
        source,
    })
}

/// Every image of the folder `images`: `out/NAME_keypoints.json` (OpenPose BODY_25 and face-70)
/// and `out/NAME_faces.json` (the face embedding of each person, in the keypoint file's order;
/// `null`: no face); with `draw`, the keypoints drawn on each image into `draw/NAME.png`.
pub fn perceive_images(
    p: &mut Perceiver,
    images: &Path,
    out: &Path,
    draw: Option<&Path>,
) -> Result<Vec<ImageResult>> {
    let files = image_files(images)?;
    create_dir(out)?;
    if let Some(d) = draw {
        create_dir(d)?;
    }
    let mut rows = Vec::with_capacity(files.len());
    for path in files {
        let rgb = socialteach_formats::images::read_rgb(&path, None)?;
        let found = p.people(&rgb, &path.display().to_string())?;
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("image");
        socialteach_formats::openpose::write_file(
            &out.join(format!("{stem}_keypoints.json")),
            &found.skeletons,
        )
        .map_err(write_err)?;
        let ids: Vec<Option<u32>> = found.skeletons.iter().map(|s| s.id).collect();
        write_faces_tracked(
            &out.join(format!("{stem}_faces.json")),
            &found.embeddings,
            Some(crate::embed::EMBEDDER),
            if ids.iter().any(Option::is_some) {
                &ids
            } else {
                &[]
            },
        )
        .map_err(write_err)?;
        draw_into(draw, stem, &rgb, &found.skeletons)?;
        rows.push(ImageResult {
            people: found.skeletons.len(),
            reports: found.reports,
            image: path,
            skeletons: found.skeletons,
        });
    }
    Ok(rows)
}

/// A copy of the session in `dir` at `out` with perceived skeletons and face embeddings (a faces
/// file per frame): the frames, the per-frame truth and masks and the ground truth carried over;
/// skeletons already there are replaced. With `draw`, each frame's keypoints into
/// `draw/ID.png`.
pub fn perceive_session(
    p: &mut Perceiver,
    dir: &Path,
    out: &Path,
    draw: Option<&Path>,
) -> Result<SessionResult> {
    let s = Session::open(dir)?;
    let m = &s.manifest;
    if let Some(d) = draw {
        create_dir(d)?;
    }
    let mut w = SessionWriter::create(
        out,
        &format!("{} (skeletons by socialteach perceive)", m.name),
        m.source.as_deref(),
        m.intrinsics,
    )?;
    let mut per_frame = Vec::with_capacity(s.len());
    for (i, entry) in m.frames.iter().enumerate() {
        let f = s.read_frame(i)?;
        let found = p.people(&f.rgb, &format!("{} frame {}", dir.display(), f.id))?;
        per_frame.push(found.skeletons.len());
        let truth = match &entry.truth {
            Some(rel) => {
                let path = s.path(rel);
                let text =
                    std::fs::read_to_string(&path).map_err(|source| PerceptionError::Open {
                        path: path.clone(),
                        source,
                    })?;
                Some(
                    serde_json::from_str::<serde_json::Value>(&text).map_err(|source| {
                        PerceptionError::Json {
                            path: path.clone(),
                            source,
                        }
                    })?,
                )
            }
            None => None,
        };
        let mask = match &entry.mask {
            Some(rel) => Some(socialteach_formats::images::read_mask_png(
                &s.path(rel),
                Some((f.rgb.width(), f.rgb.height())),
            )?),
            None => None,
        };
        w.add_frame_with_truth(&f, Some(&found.skeletons), truth.as_ref(), mask.as_ref())
            .map_err(write_err)?;
        w.set_faces_by(&found.embeddings, Some(crate::embed::EMBEDDER))
            .map_err(write_err)?;
        draw_into(draw, &format!("{:06}", f.id), &f.rgb, &found.skeletons)?;
    }
    if let Some(gt) = s.read_ground_truth()? {
        w.set_ground_truth(&gt).map_err(write_err)?;
    }
    w.finish().map_err(write_err)?;
    Ok(SessionResult {
        frames: s.len(),
        people_per_frame: per_frame,
    })
}
