//! Labelled images as the detector's commands take them: a session folder (RGB + depth) or a
//! plain image folder named by a COCO file, and the boxes of a COCO ground truth or results
//! file grouped per class and image.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use socialteach_types::{BBox, DepthImage, Intrinsics, Rgb8Image};

use crate::coco::{read_detections, CocoGroundTruth, CocoImage};
use crate::error::{read_text, FormatError, Result};
use crate::session::{Session, MANIFEST};

/// The images one annotations file refers to.
#[derive(Debug)]
pub enum ImageSource {
    /// A session folder: colour, depth and intrinsics per frame, image id = frame id.
    Session(Session),
    /// A folder of images, named by a COCO `images` list (no depth; the intrinsics are a
    /// default pinhole centred on the image).
    Folder {
        /// The folder.
        dir: PathBuf,
        /// Its images by id.
        images: BTreeMap<u64, CocoImage>,
    },
}

/// One image of a source.
#[derive(Debug)]
pub struct SourceImage {
    /// The colour image.
    pub rgb: Rgb8Image,
    /// Sessions only.
    pub depth: Option<DepthImage>,
    /// The camera.
    pub intrinsics: Intrinsics,
}

impl ImageSource {
    /// A session when `dir` holds a session manifest, else an image folder whose files
    /// `images` names.
    pub fn open(dir: &Path, images: &[CocoImage]) -> Result<Self> {
        if dir.join(MANIFEST).is_file() {
            Ok(ImageSource::Session(Session::open(dir)?))
        } else if dir.is_dir() {
            Ok(ImageSource::Folder {
                dir: dir.to_path_buf(),
                images: images.iter().map(|i| (i.id, i.clone())).collect(),
            })
        } else {
            Err(FormatError::new(dir, "(folder)", "not a folder"))
        }
    }

    /// The image with id `id`.
    pub fn load(&self, id: u64) -> Result<SourceImage> {
        match self {
            ImageSource::Session(s) => {
                let idx = s
                    .manifest
                    .frames
                    .iter()
                    .position(|f| f.id == id)
                    .ok_or_else(|| {
                        FormatError::new(s.root(), "frames", format!("no frame with id {id}"))
                    })?;
                let f = s.read_frame(idx)?;
                Ok(SourceImage {
                    rgb: f.rgb,
                    depth: Some(f.depth),
                    intrinsics: f.intrinsics,
                })
            }
            ImageSource::Folder { dir, images } => {
                let im = images.get(&id).ok_or_else(|| {
                    FormatError::new(
                        dir,
                        "image_id",
                        format!("annotation image_id {id} is not in the COCO images list"),
                    )
                })?;
                let rgb =
                    crate::images::read_rgb(&dir.join(&im.file_name), Some((im.width, im.height)))?;
                let intrinsics = Intrinsics {
                    width: im.width,
                    height: im.height,
                    cx: f64::from(im.width) / 2.0,
                    cy: f64::from(im.height) / 2.0,
                    ..Intrinsics::default()
                };
                Ok(SourceImage {
                    rgb,
                    depth: None,
                    intrinsics,
                })
            }
        }
    }

    /// Every image id, in order.
    pub fn ids(&self) -> Vec<u64> {
        match self {
            ImageSource::Session(s) => s.manifest.frames.iter().map(|f| f.id).collect(),
            ImageSource::Folder { images, .. } => images.keys().copied().collect(),
        }
    }

    /// The source's own ground truth: a session's (where its manifest names one).
    pub fn ground_truth(&self) -> Result<Option<CocoGroundTruth>> {
        match self {
            ImageSource::Session(s) => s.read_ground_truth(),
            ImageSource::Folder { .. } => Ok(None),
        }
    }
}

/// The ground truth of the session in `dir`, where `dir` is a session whose manifest names
/// one; `None` for anything else.
pub fn session_ground_truth(dir: &Path) -> Result<Option<CocoGroundTruth>> {
    if dir.join(MANIFEST).is_file() {
        Session::open(dir)?.read_ground_truth()
    } else {
        Ok(None)
    }
}

/// Boxes per class name and image id.
pub type Boxes = BTreeMap<String, BTreeMap<u64, Vec<BBox>>>;

/// The boxes of a COCO ground truth (crowds left out) or results file (as written by
/// `socialteach annotate`; the category names then come from the session's ground truth), and
/// the images they refer to, in `dir`.
pub fn read_boxes(path: &Path, dir: &Path) -> Result<(Boxes, ImageSource)> {
    let text = read_text(path)?;
    let is_results = text.trim_start().starts_with('[');
    let (gt, results) = if is_results {
        let gt = session_ground_truth(dir)?.ok_or_else(|| {
            FormatError::new(
                path,
                "(file)",
                format!(
                    "a results file has no category names; {} has no ground_truth.json (it is not a session with a ground truth) to take them from",
                    dir.display()
                ),
            )
        })?;
        let dets = read_detections(path, &gt)?;
        (gt, Some(dets))
    } else {
        (CocoGroundTruth::parse(&text, path)?, None)
    };
    let names: BTreeMap<u64, &str> = gt
        .categories
        .iter()
        .map(|c| (c.id, c.name.as_str()))
        .collect();
    let mut boxes: Boxes = BTreeMap::new();
    let mut add = |cat: u64, image: u64, b: [f64; 4], i: usize| -> Result<()> {
        let at = format!("annotations[{i}]");
        let name = names
            .get(&cat)
            .ok_or_else(|| FormatError::new(path, &at, format!("unknown category {cat}")))?;
        let bb = BBox::from_xywh(b[0], b[1], b[2], b[3])
            .map_err(|e| FormatError::new(path, &at, e.to_string()))?;
        boxes
            .entry((*name).to_string())
            .or_default()
            .entry(image)
            .or_default()
            .push(bb);
        Ok(())
    };
    match &results {
        Some(dets) => {
            for (i, d) in dets.iter().enumerate() {
                add(d.category_id, d.image_id, d.bbox, i)?;
            }
        }
        None => {
            for (i, a) in gt.annotations.iter().enumerate() {
                if a.iscrowd == 0 {
                    add(a.category_id, a.image_id, a.bbox, i)?;
                }
            }
        }
    }
    let source = ImageSource::open(dir, &gt.images)?;
    Ok((boxes, source))
}
