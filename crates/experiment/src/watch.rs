//! The demo seen live (`socialteach demo --view`): its frames handed to a view ([`Sink`]) as
//! the loop steps them, one sequence at a time.
//!
//! The demo runs several sequences at once (one per worker); a view shows one. The first
//! sequence to start while no other is shown takes the view until it ends, and the others run
//! unseen: the page follows one lesson through (enrolment, a training sequence with its
//! machine, eye contact and collected boxes, or a test sequence with a detector's boxes), then
//! whichever starts next. Nothing waits for the view (the sink keeps the newest frame).

use std::sync::Mutex;

use socialteach_pipeline::live::transport::{Sink, View};
use socialteach_pipeline::teach::Stepped;
use socialteach_types::{Detection, Frame, Skeleton};

/// A view and which sequence holds it.
pub struct Watch<'a> {
    sink: &'a (dyn Sink + Sync),
    holder: Mutex<Option<u64>>,
    next: Mutex<u64>,
}

impl std::fmt::Debug for Watch<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Watch").finish_non_exhaustive()
    }
}

/// A sequence's hold on the view, let go when dropped.
pub struct Shown<'w, 'a> {
    watch: &'w Watch<'a>,
    id: u64,
    title: String,
}

impl std::fmt::Debug for Shown<'_, '_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Shown").field("title", &self.title).finish()
    }
}

impl<'a> Watch<'a> {
    /// The demo shown on `sink`.
    pub fn new(sink: &'a (dyn Sink + Sync)) -> Self {
        Self {
            sink,
            holder: Mutex::new(None),
            next: Mutex::new(0),
        }
    }

    /// The view for the sequence `title`, if no other holds it.
    pub fn take(&self, title: String) -> Option<Shown<'_, 'a>> {
        let id = {
            let mut n = self.next.lock().ok()?;
            *n += 1;
            *n
        };
        let mut h = self.holder.lock().ok()?;
        if h.is_some() {
            return None;
        }
        *h = Some(id);
        Some(Shown {
            watch: self,
            id,
            title,
        })
    }
}

impl Drop for Shown<'_, '_> {
    fn drop(&mut self) {
        if let Ok(mut h) = self.watch.holder.lock() {
            if *h == Some(self.id) {
                *h = None;
            }
        }
    }
}

impl Shown<'_, '_> {
    /// A frame the loop stepped: the machine's state and what it said, the collected box,
    /// then the frame with its people and cues.
    pub fn stepped(&self, s: &Stepped<'_>) {
        let sink = self.watch.sink;
        let state = format!("{:?}", s.machine.state());
        let said = s.out.said();
        sink.state(s.frame.id, s.frame.timestamp_s, &state, &said);
        if let Some(a) = &s.out.annotation {
            sink.annotation(a);
        }
        let heard: Vec<String> = s.said.map(|c| c.phrase()).into_iter().collect();
        let rejected = s.out.rejected.as_ref().map(|r| format!("{r:?}"));
        sink.seen(&View {
            title: Some(&self.title),
            frame: s.frame,
            skeletons: s.skeletons,
            cues: s.out.cues.as_ref(),
            teacher_name: Some("teacher"),
            state: &state,
            annotation: s.out.annotation.as_ref(),
            detections: &[],
            rejected: rejected.as_deref(),
            heard: &heard,
            trained: &[],
            timings_ms: &[],
        });
    }

    /// A test frame with the shown detector's detections (those above its decision
    /// boundary, score > 0).
    pub fn tested(&self, frame: &Frame, skeletons: &[Skeleton], found: &[Detection]) {
        let kept: Vec<Detection> = found.iter().filter(|d| d.score > 0.0).cloned().collect();
        self.watch.sink.seen(&View {
            title: Some(&self.title),
            frame,
            skeletons,
            cues: None,
            teacher_name: None,
            state: "Testing",
            annotation: None,
            detections: &kept,
            rejected: None,
            heard: &[],
            trained: &[],
            timings_ms: &[],
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use socialteach_pipeline::teach::{Annotation, GazeTarget};

    #[derive(Default)]
    struct Titles(Mutex<Vec<(String, String)>>);

    impl Sink for Titles {
        fn seen(&self, v: &View<'_>) {
            if let Ok(mut t) = self.0.lock() {
                t.push((v.title.unwrap_or("").to_string(), v.state.to_string()));
            }
        }
        fn gaze(&self, _: &GazeTarget) {}
        fn state(&self, _: u64, _: f64, _: &str, _: &[&str]) {}
        fn say(&self, _: &str) {}
        fn annotation(&self, _: &Annotation) {}
        fn detections(&self, _: &[Detection], _: Option<socialteach_yarp::Stamp>) {}
    }

    #[test]
    fn one_sequence_holds_the_view_until_it_ends() {
        let sink = Titles::default();
        let w = Watch::new(&sink);
        let a = w.take("a".into()).expect("a free view");
        assert!(w.take("b".into()).is_none(), "a holds it");
        let frame = socialteach_types::Frame::new(
            0,
            0.0,
            socialteach_types::Rgb8Image::new(8, 8),
            socialteach_types::DepthImage::from_metres(8, 8, vec![1.0; 64]).unwrap(),
            socialteach_types::Intrinsics {
                width: 8,
                height: 8,
                cx: 4.0,
                cy: 4.0,
                ..Default::default()
            },
        )
        .unwrap();
        a.tested(&frame, &[], &[]);
        drop(a);
        let c = w.take("c".into()).expect("free again");
        c.tested(&frame, &[], &[]);
        let seen = sink.0.lock().unwrap().clone();
        assert_eq!(
            seen,
            vec![
                ("a".to_string(), "Testing".to_string()),
                ("c".to_string(), "Testing".to_string())
            ]
        );
    }
}
