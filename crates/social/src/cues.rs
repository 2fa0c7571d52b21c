//! All social cues of one frame: recognition, tracking, mutual gaze and hand selection of the
//! teacher, in that order, and the eye contact of a person the robot does not know. This is a
//! per-frame perception step; what to do with the cues is the state machine's business.
//!
//! Several teachers may be enrolled: the one followed is the one being tracked, else the known
//! teacher whose face scores best above the threshold (the tracker and the gaze history start
//! afresh when the followed teacher changes).

use serde::{Deserialize, Serialize};
use socialteach_types::Skeleton;

use crate::gaze::{EyeContact, GazeStep, MutualGaze};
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
    /// The frame's time, seconds.
    pub t_s: f64,
    /// Face-recognition scores per skeleton (`None`: no face).
    pub scores: Vec<Option<f64>>,
    /// The teacher, recognised or tracked (`None`: not found).
    pub teacher: Option<TeacherObs>,
    /// The teacher's eye contact.
    pub gaze: GazeStep,
    /// The hand the teacher looks towards (only with the teacher's face seen).
    pub hand: Option<HandChoice>,
    /// Several faces scored as the teacher within [`AMBIGUOUS_MARGIN`]: none was recognised.
    #[serde(default)]
    pub ambiguous: bool,
    /// The person in view whom the robot does not know (their face scores at most the
    /// threshold against every teacher) that looks most towards it, and their eye contact.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stranger: Option<Stranger>,
}

/// A face in view that is none of the known teachers.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Stranger {
    /// Index of the skeleton (in the frame's list).
    pub skeleton: usize,
    /// Their eye contact with the robot (the same estimator and episode rule as the
    /// teacher's; an event after `min_episode_s` of contact).
    pub gaze: GazeStep,
}

/// When the cues look for the eye contact of a person the robot does not know (it costs one
/// eye-contact estimate per unknown face).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StrangerWatch {
    /// Only in frames where no teacher is found (the robot may ask who they are).
    #[default]
    WhenNoTeacher,
    /// In every frame (while a new teacher is being enrolled, with others in view).
    Always,
}

/// The social cues and what they remember between frames.
#[derive(Debug)]
pub struct SocialCues {
    /// The teacher followed now (`None` before any is recognised or enrolled).
    pub teacher_name: Option<String>,
    /// Recognition of every enrolled teacher.
    pub recognizer: TeacherRecognizer,
    /// Follows the teacher while their face is not recognised.
    pub tracker: TeacherTracker,
    /// The teacher's eye contact.
    pub gaze: MutualGaze,
    /// Which hand the teacher looks at.
    pub hands: HandSelector,
    /// When to look for a stranger's eye contact.
    pub watch: StrangerWatch,
    /// Eye contact of the person the robot does not know.
    stranger: EyeContact,
}

impl SocialCues {
    /// Cues following `teacher_name` (or, with `None`, whichever known teacher is recognised
    /// first), with the default tracker.
    pub fn new(
        teacher_name: Option<String>,
        recognizer: TeacherRecognizer,
        gaze: MutualGaze,
        hands: HandSelector,
    ) -> Result<Self> {
        let stranger = EyeContact::new(*gaze.params())?;
        Ok(Self {
            teacher_name,
            recognizer,
            tracker: TeacherTracker::new(crate::teacher::TrackerParams::default()),
            gaze,
            hands,
            watch: StrangerWatch::default(),
            stranger,
        })
    }

    /// Forgets teacher `name` (their faces and model); whether there was one. When they are
    /// the one followed, no one is followed any more.
    pub fn forget_teacher(&mut self, name: &str) -> bool {
        if self.teacher_name.as_deref() == Some(name) {
            self.teacher_name = None;
            self.tracker.reset();
            self.gaze.reset();
        }
        self.recognizer.forget(name)
    }

    /// One frame: the skeletons and the face embedding of each (`None` without a visible
    /// face). Times must not decrease.
    pub fn step(
        &mut self,
        t_s: f64,
        skeletons: &[Skeleton],
        faces: &[Option<&[f32]>],
    ) -> Result<FrameCues> {
        let threshold = self.recognizer.params().threshold;
        let names: Vec<String> = self
            .recognizer
            .modelled()
            .into_iter()
            .map(String::from)
            .collect();
        let all = names
            .iter()
            .map(|n| self.recognizer.scores(n, faces))
            .collect::<Result<Vec<_>>>()?;
        let current = self
            .teacher_name
            .as_deref()
            .and_then(|n| names.iter().position(|m| m == n));
        let pick = match current {
            Some(i) if self.tracker.is_tracking() => Some(i),
            _ => best_teacher(&all, threshold).or(current),
        };
        if pick.is_some() && pick != current {
            self.teacher_name = pick.map(|i| names[i].clone());
            self.tracker.reset();
            self.gaze.reset();
        }
        let scores = pick.map_or_else(|| vec![None; faces.len()], |i| all[i].clone());
        let teacher_name = self.teacher_name.clone().unwrap_or_default();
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
                teacher: teacher_name.clone(),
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
        let stranger = if teacher.is_none() || self.watch == StrangerWatch::Always {
            self.stranger(t_s, skeletons, faces, &all, threshold, teacher)?
        } else {
            // Not looked for: the episode's clock runs on without evidence.
            self.stranger.update(t_s, None)?;
            None
        };
        Ok(FrameCues {
            t_s,
            scores,
            teacher,
            gaze,
            hand,
            ambiguous,
            stranger,
        })
    }

    /// The unknown face that looks most towards the robot, and its eye-contact state.
    fn stranger(
        &mut self,
        t_s: f64,
        skeletons: &[Skeleton],
        faces: &[Option<&[f32]>],
        all: &[Vec<Option<f64>>],
        threshold: f64,
        teacher: Option<TeacherObs>,
    ) -> Result<Option<Stranger>> {
        let mut best: Option<(usize, Option<f64>)> = None;
        for (i, sk) in skeletons.iter().enumerate() {
            let known = all
                .iter()
                .any(|s| s.get(i).copied().flatten().is_some_and(|v| v > threshold));
            let face = faces.get(i).is_some_and(|f| f.is_some());
            if !face || known || teacher.is_some_and(|o| o.skeleton == i) {
                continue;
            }
            let p = self.gaze.probability(sk)?;
            if best.is_none_or(|(_, b)| p.unwrap_or(-1.0) > b.unwrap_or(-1.0)) {
                best = Some((i, p));
            }
        }
        let gaze = self.stranger.update(t_s, best.and_then(|b| b.1))?;
        Ok(best.map(|(skeleton, _)| Stranger { skeleton, gaze }))
    }

    /// Forgets the tracked teacher and the gaze histories.
    pub fn reset(&mut self) {
        self.tracker.reset();
        self.gaze.reset();
        self.stranger.reset();
    }
}

/// The teacher whose best face scores highest above `threshold`, if any.
fn best_teacher(all: &[Vec<Option<f64>>], threshold: f64) -> Option<usize> {
    all.iter()
        .enumerate()
        .filter_map(|(i, s)| {
            s.iter()
                .flatten()
                .copied()
                .filter(|&v| v > threshold)
                .max_by(f64::total_cmp)
                .map(|v| (i, v))
        })
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(i, _)| i)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::teacher::RecognizerParams;
    use crate::{shipped, CueKind, EyeContactParams};
    use rand::{Rng, SeedableRng};

    /// Faces of one person: `centre` in every dimension, jittered.
    fn faces(centre: f32, n: usize, rng: &mut rand::rngs::SmallRng) -> Vec<Vec<f32>> {
        (0..n)
            .map(|_| {
                (0..8)
                    .map(|_| centre + rng.random_range(-0.1..0.1))
                    .collect()
            })
            .collect()
    }

    fn cues(teachers: &[(&str, f32)]) -> SocialCues {
        let mut rng = rand::rngs::SmallRng::seed_from_u64(3);
        let params = RecognizerParams {
            batch: 30,
            ..RecognizerParams::default()
        };
        let mut r = TeacherRecognizer::new(params, &faces(0.0, 60, &mut rng)).unwrap();
        for (name, centre) in teachers {
            for f in faces(*centre, 30, &mut rng) {
                r.add_sample(name, &f).unwrap();
            }
            assert!(r.is_enrolled(name));
        }
        SocialCues::new(
            None,
            r,
            MutualGaze::with_ray(Default::default(), EyeContactParams::default()).unwrap(),
            HandSelector::new(shipped::cue_model(CueKind::HandSelection).unwrap()).unwrap(),
        )
        .unwrap()
    }

    #[test]
    fn follows_whichever_known_teacher_is_recognised_and_marks_the_stranger() {
        let mut c = cues(&[("giulia", 1.0), ("marco", -1.0)]);
        c.watch = StrangerWatch::Always;
        let people = vec![Skeleton::default(), Skeleton::default()];
        let (marco, stranger) = (vec![-1.0f32; 8], vec![0.02f32; 8]);
        let f = c
            .step(0.0, &people, &[Some(&stranger), Some(&marco)])
            .unwrap();
        assert_eq!(c.teacher_name.as_deref(), Some("marco"));
        assert_eq!(f.teacher.map(|o| o.skeleton), Some(1));
        assert_eq!(f.stranger.map(|s| s.skeleton), Some(0));
        // Forgetting the followed teacher: no one is followed, and marco's face is a
        // stranger's now.
        assert!(c.forget_teacher("marco"));
        assert!(!c.forget_teacher("marco"));
        let f = c.step(0.1, &people, &[None, Some(&marco)]).unwrap();
        assert_eq!(c.teacher_name, None);
        assert_eq!(f.teacher, None);
        assert_eq!(f.stranger.map(|s| s.skeleton), Some(1));
    }

    #[test]
    fn a_stranger_beside_the_teacher_is_looked_for_only_when_asked() {
        let mut c = cues(&[("marco", -1.0)]);
        let people = vec![Skeleton::default(), Skeleton::default()];
        let (marco, stranger) = (vec![-1.0f32; 8], vec![0.02f32; 8]);
        let f = c
            .step(0.0, &people, &[Some(&stranger), Some(&marco)])
            .unwrap();
        assert_eq!(f.teacher.map(|o| o.skeleton), Some(1));
        assert_eq!(f.stranger, None);
        c.watch = StrangerWatch::Always;
        let f = c
            .step(0.1, &people, &[Some(&stranger), Some(&marco)])
            .unwrap();
        assert_eq!(f.stranger.map(|s| s.skeleton), Some(0));
    }

    #[test]
    fn with_no_teacher_known_every_face_is_a_stranger() {
        let mut c = cues(&[]);
        let people = vec![Skeleton::default()];
        let face = vec![0.5f32; 8];
        let f = c.step(0.0, &people, &[Some(&face)]).unwrap();
        assert_eq!(f.teacher, None);
        assert_eq!(f.scores, vec![None]);
        assert_eq!(f.stranger.map(|s| s.skeleton), Some(0));
        // No face, no stranger.
        let f = c.step(0.1, &people, &[None]).unwrap();
        assert_eq!(f.stranger, None);
    }
}
