//! Automatic ground truth from RGB-D frames.
//!
//! [`distance`]: the distance-based baseline of the paper (the closest depth blob).
//! The hand-seeded extractor of the paper is not written yet.

pub mod distance;
