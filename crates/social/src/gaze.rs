//! Mutual gaze at run time: the calibrated classifier per frame, a 3-frame majority vote, and
//! the eye-contact event that engages the robot.
//!
//! The event (public mutual-gaze code): fire when at least `window_s` (1.5 s) of history has
//! more than `min_fraction` (80 %) eye contact. The history is an episode: it starts at the
//! first raw eye-contact frame of the vote that turns eye contact on, and ends as soon as the
//! non-contact time within the last `window_s` reaches `(1 - min_fraction) * window_s` (from
//! then on no full window of it could pass). The event fires once per episode, when the
//! episode is `window_s` old, and re-arms when the episode ends. Each frame counts for the time
//! since the previous one, so the rule does not depend on the frame rate.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};
use socialteach_types::params::{ParamError, ParamGuard};
use socialteach_types::Skeleton;

use crate::cue_model::{CueKind, CueModel};
use crate::face_look::{skeleton_look, FaceLookParams};
use crate::features::face_feature;
use crate::gaze_ray::{skeleton_contact, GazeRayParams};
use crate::{Result, SocialError};

/// How per-frame probabilities become eye contact and its event.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EyeContactParams {
    /// Frames in the majority vote (odd).
    pub vote_frames: usize,
    /// History needed for the event, seconds.
    pub window_s: f64,
    /// Eye-contact fraction of the history that must be exceeded.
    pub min_fraction: f64,
    /// Probability above which a frame is eye contact.
    pub threshold: f64,
}

impl Default for EyeContactParams {
    fn default() -> Self {
        Self {
            vote_frames: 3,
            window_s: 1.5,
            min_fraction: 0.8,
            threshold: 0.5,
        }
    }
}

impl ParamGuard for EyeContactParams {
    /// The eye-contact event takes its parameters as they are, once checked.
    type Checked = EyeContactParams;

    fn check(&self) -> std::result::Result<EyeContactParams, ParamError> {
        if self.vote_frames == 0 || self.vote_frames.is_multiple_of(2) {
            return Err(ParamError::new(
                "vote_frames",
                self.vote_frames,
                "needs an odd number of frames",
            ));
        }
        if !(self.window_s.is_finite() && self.window_s > 0.0) {
            return Err(ParamError::new(
                "window_s",
                self.window_s,
                "needs a positive duration",
            ));
        }
        for (name, v) in [
            ("min_fraction", self.min_fraction),
            ("threshold", self.threshold),
        ] {
            if !(0.0..1.0).contains(&v) {
                return Err(ParamError::new(name, v, "needs [0, 1)"));
            }
        }
        Ok(*self)
    }
}

/// One frame's mutual-gaze output.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GazeStep {
    /// The classifier's probability of eye contact; `None` without a usable face.
    pub probability: Option<f64>,
    /// After the majority vote.
    pub eye_contact: bool,
    /// Seconds since the current eye-contact episode began.
    pub episode_s: Option<f64>,
    /// The eye-contact event fired on this frame.
    pub event: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Seen {
    Contact,
    Away,
    /// No usable face (the teacher is hidden or not found).
    Unknown,
}

/// What gives the per-frame eye-contact probability.
#[derive(Clone, Debug)]
pub enum GazeEstimator {
    /// The paper's RBF-SVM on the 19 face keypoints (a model file records what it was trained
    /// on; the shipped one on our simulator's keypoints).
    Svm(Box<CueModel>),
    /// The geometric gaze ray ([`crate::gaze_ray`]) on face-70 with pupils (OpenPose's, or
    /// ours): no training.
    Ray(GazeRayParams),
    /// The face landmarker's head pose and eye blend shapes ([`crate::face_look`]), for
    /// perceived people: no training; `None` for a skeleton without a [`FaceLook`].
    ///
    /// [`FaceLook`]: socialteach_types::FaceLook
    Look(FaceLookParams),
}

impl GazeEstimator {
    /// The name reports and cue files give the estimator.
    pub fn name(&self) -> &'static str {
        match self {
            GazeEstimator::Svm(_) => "svm",
            GazeEstimator::Ray(_) => "gaze-ray",
            GazeEstimator::Look(_) => "face-look",
        }
    }

    /// The probability of eye contact for one skeleton; `None` without a usable face.
    pub fn probability(&self, sk: &Skeleton) -> Result<Option<f64>> {
        match self {
            GazeEstimator::Svm(model) => face_feature(sk)
                .map(|f| model.probability_one(&f))
                .transpose(),
            GazeEstimator::Ray(params) => Ok(skeleton_contact(sk, params).map(|(p, _)| p)),
            GazeEstimator::Look(params) => Ok(skeleton_look(sk, params).map(|(p, _)| p)),
        }
    }
}

/// Mutual gaze for one person (the recognised teacher): the estimator and the eye-contact
/// state.
#[derive(Clone, Debug)]
pub struct MutualGaze {
    estimator: GazeEstimator,
    contact: EyeContact,
}

/// The vote and the eye-contact event over per-frame probabilities (no model).
#[derive(Clone, Debug)]
pub struct EyeContact {
    params: EyeContactParams,
    /// (time, duration, voted eye contact) of the frames in the last window.
    history: VecDeque<(f64, f64, Seen)>,
    /// Raw classifications in the vote window, with their times.
    raw: VecDeque<(f64, bool)>,
    last_dt: f64,
    episode_start: Option<f64>,
    fired: bool,
    last_t: Option<f64>,
}

impl MutualGaze {
    /// Mutual gaze judged by the SVM `model` (checked to be a mutual-gaze model).
    pub fn new(model: CueModel, params: EyeContactParams) -> Result<Self> {
        if model.kind != CueKind::MutualGaze {
            return Err(SocialError::ModelFile(format!(
                "a {} model cannot detect mutual gaze",
                model.kind.name()
            )));
        }
        Ok(Self {
            estimator: GazeEstimator::Svm(Box::new(model)),
            contact: EyeContact::new(params)?,
        })
    }

    /// Mutual gaze by the geometric gaze ray instead of the SVM.
    pub fn with_ray(ray: GazeRayParams, params: EyeContactParams) -> Result<Self> {
        Ok(Self {
            estimator: GazeEstimator::Ray(ray.check()?),
            contact: EyeContact::new(params)?,
        })
    }

    /// Mutual gaze by the face landmarker's head pose and blend shapes.
    pub fn with_look(look: FaceLookParams, params: EyeContactParams) -> Result<Self> {
        Ok(Self {
            estimator: GazeEstimator::Look(look.check()?),
            contact: EyeContact::new(params)?,
        })
    }

    /// What gives the per-frame probability.
    pub fn estimator(&self) -> &GazeEstimator {
        &self.estimator
    }

    /// The eye-contact parameters.
    pub fn params(&self) -> &EyeContactParams {
        &self.contact.params
    }

    /// Forgets all history (e.g. when the teacher changes).
    pub fn reset(&mut self) {
        self.contact.reset();
    }

    /// The probability of eye contact for one skeleton; `None` without a usable face.
    pub fn probability(&self, sk: &Skeleton) -> Result<Option<f64>> {
        self.estimator.probability(sk)
    }

    /// One frame at time `t_s` with the teacher's skeleton (`None` when the teacher is not
    /// seen). Times must not decrease.
    pub fn update(&mut self, t_s: f64, teacher: Option<&Skeleton>) -> Result<GazeStep> {
        let probability = match teacher {
            Some(sk) => self.probability(sk)?,
            None => None,
        };
        self.contact.update(t_s, probability)
    }
}

impl EyeContact {
    /// An eye-contact state with no history.
    pub fn new(params: EyeContactParams) -> Result<Self> {
        let params = params.check()?;
        Ok(Self {
            params,
            history: VecDeque::new(),
            raw: VecDeque::new(),
            last_dt: 0.0,
            episode_start: None,
            fired: false,
            last_t: None,
        })
    }

    /// Forgets all history.
    pub fn reset(&mut self) {
        self.raw.clear();
        self.history.clear();
        self.last_dt = 0.0;
        self.episode_start = None;
        self.fired = false;
        self.last_t = None;
    }

    /// One frame at time `t_s` with the probability of eye contact (`None`: no usable face).
    /// Times must not decrease.
    pub fn update(&mut self, t_s: f64, probability: Option<f64>) -> Result<GazeStep> {
        if let Some(last) = self.last_t {
            if t_s.is_nan() || t_s < last {
                return Err(SocialError::TimeOrder { last_s: last, t_s });
            }
        }
        self.last_dt = self.last_t.map_or(0.0, |l| t_s - l);
        self.last_t = Some(t_s);
        // Frames without a usable face are no evidence either way: they stay out of the vote
        // and have their own budget in the episode.
        let (eye_contact, state, raw_start) = match probability {
            Some(p) => {
                self.raw.push_back((t_s, p > self.params.threshold));
                while self.raw.len() > self.params.vote_frames {
                    self.raw.pop_front();
                }
                let yes = self.raw.iter().filter(|&&(_, v)| v).count();
                let contact = 2 * yes > self.raw.len();
                let raw_start = self.raw.iter().find(|&&(_, v)| v).map(|&(t, _)| t);
                let state = if contact { Seen::Contact } else { Seen::Away };
                (contact, state, raw_start)
            }
            None => (false, Seen::Unknown, None),
        };
        Ok(GazeStep {
            probability,
            eye_contact,
            episode_s: self.push_vote(t_s, state, raw_start),
            event: state == Seen::Contact && self.take_event(t_s),
        })
    }

    /// Adds the voted frame at `t_s`; `raw_start` is the time of the first raw eye-contact
    /// frame in the vote window (an episode starts there, not one vote later). Returns the
    /// current episode's age.
    fn push_vote(&mut self, t_s: f64, state: Seen, raw_start: Option<f64>) -> Option<f64> {
        let dt = self.last_dt;
        if self.episode_start.is_none() {
            if state != Seen::Contact {
                return None;
            }
            self.episode_start = Some(raw_start.unwrap_or(t_s));
            self.history.clear();
        }
        self.history.push_back((t_s, dt, state));
        while self
            .history
            .front()
            .is_some_and(|&(t, _, _)| t <= t_s - self.params.window_s)
        {
            self.history.pop_front();
        }
        // Once the non-contact time in the window reaches (1 - min_fraction) of it, no full
        // window of this episode can exceed min_fraction: the episode is over.
        let time_in = |which: Seen| -> f64 {
            self.history
                .iter()
                .filter(|&&(_, _, s)| s == which)
                .map(|&(_, dt, _)| dt)
                .sum()
        };
        let budget = (1.0 - self.params.min_fraction) * self.params.window_s - 1e-9;
        if time_in(Seen::Away) >= budget || time_in(Seen::Unknown) >= budget {
            self.episode_start = None;
            self.fired = false;
            self.history.clear();
            // Votes from before the break must not date the next episode back.
            self.raw.clear();
            return None;
        }
        self.episode_start.map(|s| t_s - s)
    }

    fn take_event(&mut self, t_s: f64) -> bool {
        match self.episode_start {
            // A hair of slack so that 1.5 s at 7 fps (10.5 frame periods) is not lost to
            // rounding of timestamps.
            Some(s) if !self.fired && t_s - s >= self.params.window_s - 1e-6 => {
                self.fired = true;
                true
            }
            _ => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 1.0 / 7.0;

    /// Runs a script of (frames, probability) at 7 fps; returns the event times.
    fn events(script: &[(usize, Option<f64>)]) -> Vec<f64> {
        let mut ec = EyeContact::new(EyeContactParams::default()).unwrap();
        let mut out = Vec::new();
        let mut f = 0;
        for &(n, p) in script {
            for _ in 0..n {
                let t = f as f64 * DT;
                if ec.update(t, p).unwrap().event {
                    out.push(t);
                }
                f += 1;
            }
        }
        out
    }

    #[test]
    fn fires_once_per_episode_after_the_window() {
        let ev = events(&[
            (10, Some(0.1)),
            (40, Some(0.9)),
            (10, Some(0.1)),
            (20, Some(0.9)),
        ]);
        assert_eq!(ev.len(), 2, "{ev:?}");
        // 10 frames away, contact from t = 10/7 s: the event 1.5 s later (11 frame periods).
        assert!((ev[0] - 10.0 * DT - 11.0 * DT).abs() < 1e-9, "{ev:?}");
        assert!((ev[1] - 60.0 * DT - 11.0 * DT).abs() < 1e-9, "{ev:?}");
    }

    #[test]
    fn short_looks_and_sparse_contact_do_not_fire() {
        assert!(events(&[(10, Some(0.9)), (3, Some(0.1)), (10, Some(0.9))]).is_empty());
        // Alternating 2 in, 1 out: the vote says contact most of the time but the raw
        // misses add up past the 20 % budget.
        let mut s = Vec::new();
        for _ in 0..30 {
            s.push((1, Some(0.9)));
            s.push((1, Some(0.1)));
            s.push((1, Some(0.1)));
        }
        assert!(events(&s).is_empty());
    }

    #[test]
    fn single_misses_and_brief_occlusion_are_tolerated() {
        let ev = events(&[(5, Some(0.9)), (1, Some(0.1)), (2, None), (12, Some(0.9))]);
        assert_eq!(ev.len(), 1, "{ev:?}");
        // A long occlusion ends the episode.
        assert!(events(&[(6, Some(0.9)), (6, None), (4, Some(0.9))]).is_empty());
    }

    #[test]
    fn rejects_time_going_back_and_bad_params() {
        let mut ec = EyeContact::new(EyeContactParams::default()).unwrap();
        ec.update(1.0, Some(0.9)).unwrap();
        assert!(ec.update(0.5, Some(0.9)).is_err());
        let bad = EyeContactParams {
            vote_frames: 2,
            ..EyeContactParams::default()
        };
        assert!(EyeContact::new(bad).is_err());
    }
}
