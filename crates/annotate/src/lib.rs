//! Automatic ground truth from RGB-D frames.
//!
//! [`distance`]: the distance-based baseline of the paper (the closest depth blob).
//! [`hand`]: the hand-seeded extractor (the paper's method), given the teacher's skeleton and the
//! selected hand.
//! [`quality`]: the filter that rejects implausible annotations before they become training data.

#![warn(missing_docs)]

pub mod distance;
pub mod hand;
pub mod quality;
