//! Readers and writers for what socialteach consumes and produces.
//!
//! Every reader validates what it reads and reports a problem as a [`FormatError`] naming the
//! file, the field and what was wrong, in one line; none panics, whatever the bytes.
//!
//! - [`openpose`]: OpenPose `*_keypoints.json` (read and write).
//! - [`yarp_openpose`]: the text form of yarpOpenPose's `target:o` bottle.
//! - [`images`]: RGB PNG/JPEG, 16-bit millimetre depth PNG (RealSense), Ho3D depth PNG.
//! - [`coco`]: COCO ground truth and results files, validated.
//! - [`dataset`]: labelled images for the detector (a session or an image folder, boxes per
//!   class).
//! - [`session`]: the on-disk session folder (see `docs/session-format.md`).
//! - [`inspect`]: validation summaries behind `socialteach inspect`.

#![warn(missing_docs)]

pub mod annotations;
pub mod coco;
pub mod dataset;
mod error;
pub mod export;
pub mod images;
pub mod inspect;
pub mod openpose;
pub mod session;
pub mod store;
pub mod yarp_openpose;

pub use error::{FormatError, Result};
