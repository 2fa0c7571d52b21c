//! Where the demo's time goes: seconds of work per part (rendering, writing frames, the
//! loop, proposals, features, FALKON, scoring, evaluation), summed over the worker threads,
//! so the parts add up to about the run's wall time times its workers.

use std::collections::BTreeMap;
use std::sync::Mutex;
use std::time::Instant;

use socialteach_detect::proposals::Proposal;
use socialteach_detect::{FeatureExtractor, ProposalSource, View};
use socialteach_types::BBox;

/// The parts of the demo that are timed.
pub mod part {
    /// The simulator's rendering of a frame (scene, people, depth noise).
    pub const RENDER: &str = "render frames";
    /// Writing frames as session files (PNG, JSON): `--keep-frames` only.
    pub const WRITE: &str = "write frames (PNG)";
    /// The robot's loop on a frame: social cues, the state machine, the annotation.
    pub const LOOP: &str = "loop (cues, machine, annotation)";
    /// Region proposals from depth.
    pub const PROPOSALS: &str = "proposals";
    /// Features of the proposals.
    pub const FEATURES: &str = "features";
    /// FALKON with minibootstrap and the box regression (`add_class`).
    pub const FALKON: &str = "FALKON + RLS";
    /// The trained classifiers scoring test proposals.
    pub const SCORE: &str = "detect (scoring)";
    /// COCO evaluation and the files it reads.
    pub const EVALUATE: &str = "COCO evaluation";
}

/// Seconds per part, added to from any thread.
#[derive(Debug, Default)]
pub struct Profile(Mutex<BTreeMap<&'static str, f64>>);

impl Profile {
    /// Adds `secs` to `part`.
    pub fn add(&self, part: &'static str, secs: f64) {
        if let Ok(mut m) = self.0.lock() {
            *m.entry(part).or_default() += secs;
        }
    }

    /// Runs `f`, adding its time to `part`.
    pub fn time<T>(&self, part: &'static str, f: impl FnOnce() -> T) -> T {
        let t = Instant::now();
        let r = f();
        self.add(part, t.elapsed().as_secs_f64());
        r
    }

    /// The seconds so far, by part.
    pub fn seconds(&self) -> BTreeMap<String, f64> {
        self.0
            .lock()
            .map(|m| m.iter().map(|(k, v)| ((*k).to_string(), *v)).collect())
            .unwrap_or_default()
    }
}

/// A proposal source or feature extractor whose calls are timed into a [`Profile`].
#[derive(Debug)]
pub struct Timed<'p, T> {
    /// What is timed.
    pub inner: T,
    profile: &'p Profile,
}

impl<'p, T> Timed<'p, T> {
    /// `inner`, timed into `profile`.
    pub fn new(inner: T, profile: &'p Profile) -> Self {
        Self { inner, profile }
    }
}

impl<T: ProposalSource> ProposalSource for Timed<'_, T> {
    fn name(&self) -> &'static str {
        self.inner.name()
    }
    fn propose(&mut self, view: &View<'_>) -> socialteach_detect::Result<Vec<Proposal>> {
        let p = self.profile;
        p.time(part::PROPOSALS, || self.inner.propose(view))
    }
}

impl<T: FeatureExtractor> FeatureExtractor for Timed<'_, T> {
    fn name(&self) -> &'static str {
        self.inner.name()
    }
    fn dim(&self) -> usize {
        self.inner.dim()
    }
    fn extract(
        &mut self,
        view: &View<'_>,
        boxes: &[BBox],
        out: &mut Vec<f64>,
    ) -> socialteach_detect::Result<()> {
        let p = self.profile;
        p.time(part::FEATURES, || self.inner.extract(view, boxes, out))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parts_add_up_across_threads() {
        let p = Profile::default();
        std::thread::scope(|s| {
            for _ in 0..4 {
                s.spawn(|| {
                    for _ in 0..10 {
                        p.add(part::RENDER, 0.5);
                    }
                });
            }
        });
        let v = p.time(part::LOOP, || 7);
        assert_eq!(v, 7);
        let secs = p.seconds();
        assert_eq!(secs[part::RENDER], 20.0);
        assert!(secs[part::LOOP] >= 0.0 && secs[part::LOOP] < 1.0);
        assert!(!secs.contains_key(part::WRITE));
    }
}
