//! What the view's tests hand the hub: a blank 640x480 frame and its step.
#![allow(dead_code, clippy::unwrap_used)] // each test binary uses some of it

use socialteach_pipeline::live::transport::{Sink, View};
use socialteach_types::{DepthImage, Detection, Frame, Intrinsics, Rgb8Image};

/// A blank 640x480 frame, 30 a second.
pub fn frame(id: u64) -> Frame {
    let rgb = Rgb8Image::new(640, 480);
    let depth = DepthImage::from_metres(640, 480, vec![1.0; 640 * 480]).unwrap();
    Frame::new(id, id as f64 / 30.0, rgb, depth, Intrinsics::default()).unwrap()
}

/// The loop's step of `f` in the Idle state, with nothing seen.
pub fn step(sink: &dyn Sink, f: &Frame) {
    step_with(sink, f, &[]);
}

/// A frame with these detections (a large snapshot when there are many).
pub fn step_with(sink: &dyn Sink, f: &Frame, detections: &[Detection]) {
    sink.seen(&View {
        title: None,
        frame: f,
        skeletons: &[],
        cues: None,
        teacher_name: None,
        state: "Idle",
        annotation: None,
        detections,
        rejected: None,
        heard: &[],
        trained: &[],
        timings_ms: &[("frame", 1.0)],
    });
}
