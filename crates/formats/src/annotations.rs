//! The loop's `annotations.json`: the boxes it collected, one per frame, in the order it
//! collected them. `socialteach run` and the demo write it; `socialteach export` reads it.

use serde::{Deserialize, Serialize};
use socialteach_types::BBox;

/// A collected annotation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Annotation {
    /// The frame's index in the sequence (0 when a file gives none).
    #[serde(default)]
    pub frame_index: usize,
    /// The frame's id.
    pub frame_id: u64,
    /// The object.
    pub label: String,
    /// Its box.
    pub bbox: BBox,
}
