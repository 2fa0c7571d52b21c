//! Teacher recognition (paper Sec. III B) and teacher tracking.
//!
//! **Recognition**, on line: while a teacher is enrolled their face embeddings are collected as
//! positives; negatives are drawn from a bank of other people's faces (LFW in the paper) and
//! from the other enrolled teachers. Each time a batch of `batch` (300) new positives is
//! complete, the data so far (positives and as many negatives) is split 70/30 into training and
//! validation; an RBF-SVM is fitted at `search_points` (C, gamma) points drawn from a grid and
//! the one with the best validation accuracy kept; its validation decisions fit a Platt
//! sigmoid for the score. Enrolment ends when validation accuracy reaches `target_accuracy`
//! (0.99); that last model is used from then on.
//!
//! **Tracking**: while the teacher's face is not recognised (turned away, or the robot looks at
//! the object), follow their MidHip keypoint (BODY_25 index 8; the neck when the hip is not
//! seen): the skeleton whose hip is nearest the last one, relative to the teacher's torso
//! length, and of a similar size. A recognised face always wins. After `timeout_s` without a
//! recognised face, or `lost_s` without any match, the teacher is lost.

use faer::Mat;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};
use socialteach_learn::platt::Platt;
use socialteach_learn::svm::{SvmModel, SvmParams};
use socialteach_learn::{Fit, Kernel, Predict};
use socialteach_types::params::{ParamError, ParamGuard};
use socialteach_types::skeleton::body;
use socialteach_types::Skeleton;

use crate::{Result, SocialError};

/// The on-line recogniser's parameters (the paper's numbers by default).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RecognizerParams {
    /// New positives per training round (and negatives added with them).
    pub batch: usize,
    /// Share of each round's data held out for validation.
    pub validation_fraction: f64,
    /// Validation accuracy that ends enrolment.
    pub target_accuracy: f64,
    /// Grid points tried per round (randomised search).
    pub search_points: usize,
    /// C values of the grid.
    pub cs: Vec<f64>,
    /// Gamma values of the grid.
    pub gammas: Vec<f64>,
    /// Score (calibrated probability) above which a face is the teacher.
    pub threshold: f64,
    /// Seed of the negatives' draw, the split and the grid sample.
    pub seed: u64,
}

impl Default for RecognizerParams {
    fn default() -> Self {
        let log = |lo: f64, hi: f64, n: usize| -> Vec<f64> {
            (0..n)
                .map(|i| 10f64.powf(lo + (hi - lo) * i as f64 / (n - 1) as f64))
                .collect()
        };
        Self {
            batch: 300,
            validation_fraction: 0.3,
            target_accuracy: 0.99,
            search_points: 8,
            cs: log(-1.0, 3.0, 9),
            gammas: log(-1.0, 1.0, 9),
            threshold: 0.5,
            seed: 0,
        }
    }
}

/// How one training round went.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RoundReport {
    /// The teacher's name.
    pub teacher: String,
    /// The round (1 for the first batch).
    pub round: usize,
    /// Positives trained on (all faces so far).
    pub positives: usize,
    /// Negatives drawn for them.
    pub negatives: usize,
    /// The chosen C.
    pub c: f64,
    /// The chosen gamma.
    pub gamma: f64,
    /// Validation accuracy of the chosen point.
    pub validation_accuracy: f64,
    /// Whether it reached the target (enrolment over).
    pub enrolled: bool,
}

#[derive(Clone, Debug)]
pub(crate) struct Teacher {
    pub(crate) name: String,
    pub(crate) positives: Vec<Vec<f64>>,
    pub(crate) pending: usize,
    pub(crate) rounds: usize,
    pub(crate) model: Option<(SvmModel, Platt)>,
    pub(crate) enrolled: bool,
}

/// The recognised teacher in a frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Recognition {
    /// Index of the skeleton (in the frame's list).
    pub skeleton: usize,
    /// The teacher's name.
    pub teacher: String,
    /// The calibrated score of the face.
    pub score: f64,
}

impl ParamGuard for RecognizerParams {
    /// The recogniser takes its parameters as they are, once checked.
    type Checked = RecognizerParams;

    fn check(&self) -> std::result::Result<RecognizerParams, ParamError> {
        if self.batch < 10 {
            return Err(ParamError::new(
                "batch",
                self.batch,
                "needs at least 10 faces",
            ));
        }
        if self.search_points == 0 {
            return Err(ParamError::new("search_points", 0, "needs at least 1"));
        }
        if !(0.05..0.95).contains(&self.validation_fraction) {
            return Err(ParamError::new(
                "validation_fraction",
                self.validation_fraction,
                "needs (0.05, 0.95)",
            ));
        }
        if self.cs.is_empty() || self.gammas.is_empty() {
            return Err(ParamError::new(
                "cs, gammas",
                "[]",
                "the grid needs at least one point",
            ));
        }
        Ok(self.clone())
    }
}

/// Teacher recognition for every enrolled teacher, trained on line.
#[derive(Clone, Debug)]
pub struct TeacherRecognizer {
    params: RecognizerParams,
    pub(crate) dim: usize,
    bank: Vec<Vec<f64>>,
    pub(crate) teachers: Vec<Teacher>,
    rng: rand::rngs::SmallRng,
    /// The embedding space of the bank (and so of every face this recogniser takes).
    embedder: Option<String>,
}

pub(crate) fn check_embedding(e: &[f32], dim: usize, what: &str) -> Result<Vec<f64>> {
    if e.len() != dim {
        return Err(SocialError::EmbeddingLength {
            what: what.into(),
            got: e.len(),
            expected: dim,
        });
    }
    if let Some(i) = e.iter().position(|v| !v.is_finite()) {
        return Err(SocialError::NotFinite {
            what: what.into(),
            index: i,
            value: e[i],
        });
    }
    Ok(e.iter().map(|&v| f64::from(v)).collect())
}

impl TeacherRecognizer {
    /// A recognizer whose negatives come from `bank` (other people's face embeddings).
    pub fn new(params: RecognizerParams, bank: &[Vec<f32>]) -> Result<Self> {
        let Some(first) = bank.first() else {
            return Err(SocialError::EmptyBank);
        };
        let dim = first.len();
        let params = params.check()?;
        let bank = bank
            .iter()
            .enumerate()
            .map(|(i, e)| check_embedding(e, dim, &format!("bank face {i}")))
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            rng: rand::rngs::SmallRng::seed_from_u64(params.seed),
            params,
            dim,
            bank,
            teachers: Vec::new(),
            embedder: None,
        })
    }

    /// A recognizer whose negatives are `bank`'s, which names its embedder.
    pub fn with_bank(params: RecognizerParams, bank: &crate::bank::FaceBank) -> Result<Self> {
        let mut r = Self::new(params, &bank.embeddings)?;
        r.embedder = Some(bank.embedder.clone());
        Ok(r)
    }

    /// The embedder of the faces this recogniser takes (`None`: not recorded).
    pub fn embedder(&self) -> Option<&str> {
        self.embedder.as_deref()
    }

    /// Refuses faces of another embedding space than the bank's, naming both.
    pub fn check_embedder(&self, faces_by: &str, what: &str) -> Result<()> {
        match &self.embedder {
            Some(mine) if mine != faces_by => Err(SocialError::Embedder {
                what: what.into(),
                got: faces_by.into(),
                model: "this teacher model's negatives",
                expected: mine.clone(),
            }),
            _ => Ok(()),
        }
    }

    /// The parameters.
    pub fn params(&self) -> &RecognizerParams {
        &self.params
    }

    /// Names of the teachers whose enrolment is complete.
    pub fn enrolled(&self) -> Vec<&str> {
        self.teachers
            .iter()
            .filter(|t| t.enrolled)
            .map(|t| t.name.as_str())
            .collect()
    }

    /// Whether `name` is fully enrolled.
    pub fn is_enrolled(&self, name: &str) -> bool {
        self.teachers.iter().any(|t| t.name == name && t.enrolled)
    }

    /// Teachers with a recognition model (enrolled, or with at least one round behind them),
    /// in the order they were first seen.
    pub fn modelled(&self) -> Vec<&str> {
        self.teachers
            .iter()
            .filter(|t| t.model.is_some())
            .map(|t| t.name.as_str())
            .collect()
    }

    /// Removes a teacher (enrolled or not); whether there was one of that name.
    pub fn forget(&mut self, name: &str) -> bool {
        let before = self.teachers.len();
        self.teachers.retain(|t| t.name != name);
        self.teachers.len() != before
    }

    /// Adds a face of teacher `name` seen during enrolment; trains when a batch is complete
    /// and returns that round's report. Faces after enrolment ended are ignored.
    pub fn add_sample(&mut self, name: &str, embedding: &[f32]) -> Result<Option<RoundReport>> {
        let e = check_embedding(embedding, self.dim, "face embedding")?;
        let idx = match self.teachers.iter().position(|t| t.name == name) {
            Some(i) => i,
            None => {
                self.teachers.push(Teacher {
                    name: name.into(),
                    positives: Vec::new(),
                    pending: 0,
                    rounds: 0,
                    model: None,
                    enrolled: false,
                });
                self.teachers.len() - 1
            }
        };
        let t = &mut self.teachers[idx];
        if t.enrolled {
            return Ok(None);
        }
        t.positives.push(e);
        t.pending += 1;
        if t.pending < self.params.batch {
            return Ok(None);
        }
        t.pending = 0;
        self.train(idx).map(Some)
    }

    fn train(&mut self, idx: usize) -> Result<RoundReport> {
        let p = self.params.clone();
        let pos = self.teachers[idx].positives.clone();
        // Negatives: as many as positives, from the bank and the other teachers.
        let mut pool: Vec<&Vec<f64>> = self.bank.iter().collect();
        for (j, t) in self.teachers.iter().enumerate() {
            if j != idx {
                pool.extend(t.positives.iter());
            }
        }
        let neg: Vec<Vec<f64>> = (0..pos.len())
            .map(|_| pool[self.rng.random_range(0..pool.len())].clone())
            .collect();
        let mut rows: Vec<(&Vec<f64>, bool)> = pos
            .iter()
            .map(|e| (e, true))
            .chain(neg.iter().map(|e| (e, false)))
            .collect();
        rows.shuffle(&mut self.rng);
        let n_val = ((rows.len() as f64) * p.validation_fraction).round() as usize;
        let (val, train) = rows.split_at(n_val);
        let to_mat = |r: &[(&Vec<f64>, bool)]| Mat::from_fn(r.len(), self.dim, |i, j| r[i].0[j]);
        let (xt, yt): (Mat<f64>, Vec<bool>) = (to_mat(train), train.iter().map(|r| r.1).collect());
        let (xv, yv): (Mat<f64>, Vec<bool>) = (to_mat(val), val.iter().map(|r| r.1).collect());
        let mut grid: Vec<(f64, f64)> =
            p.cs.iter()
                .flat_map(|&c| p.gammas.iter().map(move |&g| (c, g)))
                .collect();
        grid.shuffle(&mut self.rng);
        grid.truncate(p.search_points);
        let mut best: Option<(f64, f64, f64, SvmModel, Vec<f64>)> = None;
        for (c, gamma) in grid {
            let model = SvmParams {
                c,
                kernel: Kernel::rbf_gamma(gamma)?,
                ..SvmParams::default()
            }
            .check()?
            .fit(xt.as_ref(), &yt)?;
            let dec = model.decision_function(xv.as_ref())?;
            let acc = dec
                .iter()
                .zip(&yv)
                .filter(|(d, y)| (**d > 0.0) == **y)
                .count() as f64
                / yv.len().max(1) as f64;
            if best.as_ref().is_none_or(|b| acc > b.2) {
                best = Some((c, gamma, acc, model, dec));
            }
        }
        let Some((c, gamma, acc, model, dec)) = best else {
            return Err(
                ParamError::new("cs, gammas", "[]", "the grid needs at least one point").into(),
            );
        };
        let platt = Platt::fit(&dec, &yv);
        let t = &mut self.teachers[idx];
        t.rounds += 1;
        t.model = Some((model, platt));
        t.enrolled = acc >= p.target_accuracy;
        Ok(RoundReport {
            teacher: t.name.clone(),
            round: t.rounds,
            positives: pos.len(),
            negatives: neg.len(),
            c,
            gamma,
            validation_accuracy: acc,
            enrolled: t.enrolled,
        })
    }

    /// Scores of every face against teacher `name` (`None` for skeletons without a face).
    /// Works with the latest model even before enrolment ends; errors if there is none.
    pub fn scores(&self, name: &str, faces: &[Option<&[f32]>]) -> Result<Vec<Option<f64>>> {
        let Some((model, platt)) = self
            .teachers
            .iter()
            .find(|t| t.name == name)
            .and_then(|t| t.model.as_ref())
        else {
            return Err(SocialError::NoModel(name.into()));
        };
        let mut out = vec![None; faces.len()];
        let rows: Vec<(usize, Vec<f64>)> = faces
            .iter()
            .enumerate()
            .filter_map(|(i, f)| f.map(|f| (i, f)))
            .map(|(i, f)| Ok((i, check_embedding(f, self.dim, "face embedding")?)))
            .collect::<Result<_>>()?;
        if rows.is_empty() {
            return Ok(out);
        }
        let x = Mat::from_fn(rows.len(), self.dim, |i, j| rows[i].1[j]);
        for ((i, _), d) in rows.iter().zip(model.decision_function(x.as_ref())?) {
            out[*i] = Some(platt.probability(d));
        }
        Ok(out)
    }

    /// The skeleton that is teacher `name`: the best-scoring face above the threshold.
    pub fn recognise(&self, name: &str, faces: &[Option<&[f32]>]) -> Result<Option<Recognition>> {
        let scores = self.scores(name, faces)?;
        Ok(scores
            .iter()
            .enumerate()
            .filter_map(|(i, s)| s.map(|s| (i, s)))
            .filter(|&(_, s)| s > self.params.threshold)
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(skeleton, score)| Recognition {
                skeleton,
                teacher: name.into(),
                score,
            }))
    }
}

/// How the teacher is followed while their face is not recognised.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrackerParams {
    /// Largest hip displacement between matches, in torso lengths.
    pub max_jump: f64,
    /// Largest torso-length ratio between matches (and its inverse).
    pub max_size_ratio: f64,
    /// Give up after this long without a recognised face, seconds.
    pub timeout_s: f64,
    /// Give up after this long without any match, seconds.
    pub lost_s: f64,
}

impl socialteach_types::params::ParamGuard for TrackerParams {
    type Checked = ();

    /// The jump and times finite and > 0, the size ratio at least 1.
    fn check(&self) -> std::result::Result<(), socialteach_types::params::ParamError> {
        use socialteach_types::params::{positive, ParamError};
        positive("max_jump", self.max_jump)?;
        if !(self.max_size_ratio.is_finite() && self.max_size_ratio >= 1.0) {
            return Err(ParamError::new(
                "max_size_ratio",
                self.max_size_ratio,
                "a ratio and its inverse: at least 1",
            ));
        }
        positive("timeout_s", self.timeout_s)?;
        positive("lost_s", self.lost_s)?;
        Ok(())
    }
}

impl Default for TrackerParams {
    fn default() -> Self {
        Self {
            max_jump: 0.6,
            max_size_ratio: 1.3,
            timeout_s: 20.0,
            lost_s: 2.0,
        }
    }
}

/// How the teacher was found in a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Found {
    /// By a recognised face.
    Face,
    /// By the body, since the last recognised face.
    Tracking,
}

/// The teacher in one frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TeacherObs {
    /// Index of the skeleton (in the frame's list).
    pub skeleton: usize,
    /// How they were found.
    pub found: Found,
    /// The recognition score of the last recognised face.
    pub score: f64,
}

/// Torso keypoints that stand in for the MidHip when neither it nor the neck is seen (a
/// robot looking at the held object often has only one side of the body in view).
const STAND_INS: [usize; 4] = [body::R_SHOULDER, body::L_SHOULDER, body::R_HIP, body::L_HIP];

/// Where each stand-in sits from the MidHip, in torso lengths, as last seen on the teacher.
type Offsets = [Option<(f64, f64)>; 4];

fn seen(sk: &Skeleton, i: usize) -> Option<(f64, f64)> {
    let k = sk.body_kp(i);
    (k.is_detected(0.1) && k.x.is_finite() && k.y.is_finite())
        .then(|| (f64::from(k.x), f64::from(k.y)))
}

/// The MidHip point of a skeleton (or its neck shifted down by `torso` when the hip is not
/// seen, people being upright, or else the stand-ins shifted by their learnt offsets), and its
/// torso length when hip and neck are both seen.
fn anchor(sk: &Skeleton, torso: f64, offsets: &Offsets) -> Option<((f64, f64), Option<f64>)> {
    match (seen(sk, body::MID_HIP), seen(sk, body::NECK)) {
        (Some(h), Some(n)) => {
            let t = (h.0 - n.0).hypot(h.1 - n.1);
            Some((h, (t > 1.0).then_some(t)))
        }
        (Some(h), None) => Some((h, None)),
        (None, Some(n)) => Some(((n.0, n.1 + torso), None)),
        (None, None) => {
            let guesses: Vec<(f64, f64)> = STAND_INS
                .iter()
                .zip(offsets)
                .filter_map(|(&i, o)| {
                    let (x, y) = seen(sk, i)?;
                    let (dx, dy) = (*o)?;
                    Some((x - dx * torso, y - dy * torso))
                })
                .collect();
            if guesses.is_empty() || torso <= 0.0 {
                return None;
            }
            let n = guesses.len() as f64;
            let x = guesses.iter().map(|g| g.0).sum::<f64>() / n;
            let y = guesses.iter().map(|g| g.1).sum::<f64>() / n;
            Some(((x, y), None))
        }
    }
}

/// Learns the stand-ins' offsets from a skeleton whose MidHip is seen.
fn learn_offsets(sk: &Skeleton, torso: f64, offsets: &mut Offsets) {
    let Some(h) = seen(sk, body::MID_HIP) else {
        return;
    };
    if torso <= 1.0 {
        return;
    }
    for (&i, o) in STAND_INS.iter().zip(offsets.iter_mut()) {
        if let Some(p) = seen(sk, i) {
            *o = Some(((p.0 - h.0) / torso, (p.1 - h.1) / torso));
        }
    }
}

/// Follows the teacher's body between recognised faces.
#[derive(Clone, Debug)]
pub struct TeacherTracker {
    params: TrackerParams,
    /// Last hip point and torso length.
    last: Option<((f64, f64), f64)>,
    last_face_t: f64,
    last_match_t: f64,
    score: f64,
    offsets: Offsets,
}

impl TeacherTracker {
    /// A tracker following no one yet.
    pub fn new(params: TrackerParams) -> Self {
        Self {
            params,
            last: None,
            last_face_t: f64::NEG_INFINITY,
            last_match_t: f64::NEG_INFINITY,
            score: 0.0,
            offsets: [None; 4],
        }
    }

    /// Forgets the teacher.
    pub fn reset(&mut self) {
        *self = Self::new(self.params);
    }

    /// Whether a teacher is being followed.
    pub fn is_tracking(&self) -> bool {
        self.last.is_some()
    }

    /// One frame: the skeletons and the face recognition result. `rejected[i]` marks skeletons
    /// whose face was seen and scored as someone else; they are never taken by tracking.
    pub fn update(
        &mut self,
        t_s: f64,
        skeletons: &[Skeleton],
        recognised: Option<&Recognition>,
        rejected: &[bool],
    ) -> Option<TeacherObs> {
        if let Some(r) = recognised {
            if let Some(sk) = skeletons.get(r.skeleton) {
                let torso = self.last.map_or(0.0, |l| l.1);
                match anchor(sk, torso, &self.offsets) {
                    Some((p, Some(t))) => self.last = Some((p, t)),
                    Some((p, None)) if torso > 0.0 => self.last = Some((p, torso)),
                    _ => {}
                }
                if let Some((_, t)) = self.last {
                    learn_offsets(sk, t, &mut self.offsets);
                }
                self.last_face_t = t_s;
                self.last_match_t = t_s;
                self.score = r.score;
                return Some(TeacherObs {
                    skeleton: r.skeleton,
                    found: Found::Face,
                    score: r.score,
                });
            }
        }
        let ((hx, hy), torso) = self.last?;
        if t_s - self.last_face_t > self.params.timeout_s
            || t_s - self.last_match_t > self.params.lost_s
        {
            self.last = None;
            return None;
        }
        let best = skeletons
            .iter()
            .enumerate()
            .filter(|(i, _)| !rejected.get(*i).copied().unwrap_or(false))
            .filter_map(|(i, sk)| anchor(sk, torso, &self.offsets).map(|a| (i, a)))
            .filter(|(_, (_, t))| {
                t.is_none_or(|t| {
                    let r = t / torso;
                    r <= self.params.max_size_ratio && r >= 1.0 / self.params.max_size_ratio
                })
            })
            .map(|(i, ((x, y), t))| {
                (
                    i,
                    (x - hx).hypot(y - hy) / torso,
                    ((x, y), t.unwrap_or(torso)),
                )
            })
            .filter(|&(_, d, _)| d <= self.params.max_jump)
            .min_by(|a, b| a.1.total_cmp(&b.1))?;
        self.last = Some(best.2);
        self.last_match_t = t_s;
        if let Some(sk) = skeletons.get(best.0) {
            learn_offsets(sk, best.2 .1, &mut self.offsets);
        }
        Some(TeacherObs {
            skeleton: best.0,
            found: Found::Tracking,
            score: self.score,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use socialteach_types::Keypoint;

    fn person(x: f32, torso: f32) -> Skeleton {
        let mut sk = Skeleton::default();
        sk.body[body::NECK] = Keypoint::new(x, 100.0, 0.9);
        sk.body[body::MID_HIP] = Keypoint::new(x, 100.0 + torso, 0.9);
        sk
    }

    #[test]
    fn follows_one_side_of_the_body_when_hip_and_neck_leave_the_view() {
        let mut tr = TeacherTracker::new(TrackerParams::default());
        let mut full = person(300.0, 100.0);
        full.body[body::R_SHOULDER] = Keypoint::new(260.0, 105.0, 0.9);
        full.body[body::R_HIP] = Keypoint::new(280.0, 200.0, 0.9);
        let r = Recognition {
            skeleton: 0,
            teacher: "t".into(),
            score: 0.9,
        };
        assert!(tr.update(0.0, &[full], Some(&r), &[]).is_some());
        // Only the right side left in view, moved a little; another person far away.
        let mut side = Skeleton::default();
        side.body[body::R_SHOULDER] = Keypoint::new(250.0, 110.0, 0.9);
        side.body[body::R_HIP] = Keypoint::new(270.0, 205.0, 0.9);
        let o = tr.update(0.1, &[person(600.0, 100.0), side.clone()], None, &[]);
        assert_eq!(o.map(|o| (o.skeleton, o.found)), Some((1, Found::Tracking)));
        // Without learnt offsets (a fresh tracker seeded on a skeleton without the side
        // points) the same side view is not taken.
        let mut tr = TeacherTracker::new(TrackerParams::default());
        assert!(tr
            .update(0.0, &[person(300.0, 100.0)], Some(&r), &[])
            .is_some());
        assert!(tr.update(0.1, &[side], None, &[]).is_none());
    }

    #[test]
    fn tracks_the_hip_and_ignores_others() {
        let mut tr = TeacherTracker::new(TrackerParams::default());
        let people = vec![person(100.0, 100.0), person(400.0, 100.0)];
        let r = Recognition {
            skeleton: 1,
            teacher: "t".into(),
            score: 0.9,
        };
        assert_eq!(tr.update(0.0, &people, Some(&r), &[]).unwrap().skeleton, 1);
        // Order shuffled, no face: the hip near 400 wins.
        let people = vec![person(410.0, 100.0), person(110.0, 100.0)];
        let o = tr.update(0.1, &people, None, &[]).unwrap();
        assert_eq!((o.skeleton, o.found), (0, Found::Tracking));
        // A much bigger person at the same place is not the teacher.
        let people = vec![person(412.0, 200.0)];
        assert!(tr.update(0.2, &people, None, &[]).is_none());
        // Rejected by face: not taken.
        let people = vec![person(412.0, 100.0)];
        assert!(tr.update(0.3, &people, None, &[true]).is_none());
        // Lost after lost_s without a match.
        assert!(tr.update(0.4, &people, None, &[]).is_some());
        assert!(tr.update(3.0, &[], None, &[]).is_none());
        assert!(!tr.is_tracking());
        assert!(tr.update(3.1, &people, None, &[]).is_none());
    }
}
