//! All social cues of one frame for one teacher: recognition, tracking, mutual gaze and hand
//! selection, in that order. This is a per-frame perception step; what to do with the cues is
//! the state machine's business.

use serde::{Deserialize, Serialize};
use socialteach_types::Skeleton;

use crate::gaze::{GazeStep, MutualGaze};
use crate::hand::{HandChoice, HandSelector};
use crate::teacher::{Recognition, TeacherObs, TeacherRecognizer, TeacherTracker};
use crate::Result;

/// Scores below this mark a visible face as someone else (never taken by tracking).
pub const REJECT_BELOW: f64 = 0.1;
/// Two faces above the threshold closer than this in score are ambiguous.
pub const AMBIGUOUS_MARGIN: f64 = 0.05;

/// What the social cues say about one frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameCues {
    pub t_s: f64,
    /// Face-recognition scores per skeleton (`None`: no face).
    pub scores: Vec<Option<f64>>,
    pub teacher: Option<TeacherObs>,
    pub gaze: GazeStep,
    /// The hand the teacher looks towards (only with the teacher's face seen).
    pub hand: Option<HandChoice>,
    /// Several faces scored as the teacher within [`AMBIGUOUS_MARGIN`]: none was recognised.
    #[serde(default)]
    pub ambiguous: bool,
}

#[derive(Debug)]
pub struct SocialCues {
    pub teacher_name: String,
    pub recognizer: TeacherRecognizer,
    pub tracker: TeacherTracker,
    pub gaze: MutualGaze,
    pub hands: HandSelector,
}

impl SocialCues {
    /// One frame: the skeletons and the face embedding of each (`None` without a visible
    /// face). Times must not decrease.
    pub fn step(
        &mut self,
        t_s: f64,
        skeletons: &[Skeleton],
        faces: &[Option<&[f32]>],
    ) -> Result<FrameCues> {
        let scores = self.recognizer.scores(&self.teacher_name, faces)?;
        let threshold = self.recognizer.params().threshold;
        let mut above: Vec<(usize, f64)> = scores
            .iter()
            .enumerate()
            .filter_map(|(i, s)| s.map(|s| (i, s)))
            .filter(|&(_, s)| s > threshold)
            .collect();
        above.sort_by(|a, b| b.1.total_cmp(&a.1));
        // Two faces that both look like the teacher (a twin, a photo of them): recognition
        // says nothing this frame; tracking keeps whom it already follows.
        let ambiguous = above.len() >= 2 && above[0].1 - above[1].1 < AMBIGUOUS_MARGIN;
        let recognised = above
            .first()
            .filter(|_| !ambiguous)
            .map(|&(skeleton, score)| Recognition {
                skeleton,
                teacher: self.teacher_name.clone(),
                score,
            });
        let rejected: Vec<bool> = scores
            .iter()
            .map(|s| s.is_some_and(|s| s < REJECT_BELOW))
            .collect();
        let teacher = self
            .tracker
            .update(t_s, skeletons, recognised.as_ref(), &rejected);
        let sk = teacher.and_then(|o| skeletons.get(o.skeleton));
        let gaze = self.gaze.update(t_s, sk)?;
        let hand = match sk {
            Some(sk) => self.hands.select(sk)?,
            None => None,
        };
        Ok(FrameCues {
            t_s,
            scores,
            teacher,
            gaze,
            hand,
            ambiguous,
        })
    }

    /// Forgets the tracked teacher and the gaze history.
    pub fn reset(&mut self) {
        self.tracker.reset();
        self.gaze.reset();
    }
}
