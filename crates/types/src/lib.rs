//! Core data types shared by every socialteach crate.
//!
//! Nothing here depends on an image library, and the only I/O is [`fs::write_atomic`], the
//! project's one durable file replacement: readers and writers live in `socialteach-formats`. Units are in the names: `_px` pixels, `_m` metres, `_s` seconds.

#![warn(missing_docs)]

mod bbox;
mod camera;
mod error;
mod frame;
pub mod fs;
mod image;
pub mod kind;
mod label;
mod mask;
pub mod params;
pub mod skeleton;

pub use bbox::{BBox, Detection};
pub use camera::{Intrinsics, Point3};
pub use error::{Result, TypesError};
pub use frame::Frame;
pub use image::{DepthImage, Rgb8Image};
pub use kind::{Classify, Kind};
pub use label::Label;
pub use mask::Mask;
pub use skeleton::{FaceLook, Hand, Keypoint, Skeleton};
