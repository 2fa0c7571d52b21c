//! Training data for the cue models (`socialteach train-social`): labelled face features
//! gathered from a CSV, from sessions with per-frame truth and from calibration recordings,
//! and the paper's leave-participants-out protocol for hand selection.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use faer::Mat;
use serde::Serialize;
use socialteach_formats::session::Session;
use socialteach_learn::cv::{leave_groups_out, BinaryMetrics, MetricsSummary};
use socialteach_learn::Predict;

use crate::features::N_FEATURES;
use crate::session::{calibration_samples, cue_samples};
use crate::{CueKind, CueModel, CueTraining, Result, SocialError};

/// The group of the CSV's rows: one participant apart from every session.
pub const CSV_GROUP: u32 = u32::MAX - 1;
/// The group of the calibration recordings' frames.
pub const CALIBRATION_GROUP: u32 = u32::MAX;

/// Where the labelled samples come from.
#[derive(Clone, Debug, Default)]
pub struct Sources {
    /// A CSV of 38 feature columns (the face feature) and a 0/1 label.
    pub csv: Option<PathBuf>,
    /// Sessions with per-frame truth (labels from the truth), each one participant.
    pub sessions: Vec<PathBuf>,
    /// Calibration recordings for mutual gaze ("look at the robot for `look_s` seconds, now
    /// look around"), labelled by time.
    pub calibration: Vec<PathBuf>,
    /// Seconds of looking at the robot at the start of each calibration recording.
    pub look_s: f64,
    /// Calibration frames this close to the switch (seconds) are left out.
    pub margin_s: f64,
}

/// Labelled face features with the participant each came from.
#[derive(Clone, Debug, Default)]
pub struct Samples {
    /// The 38-D face features.
    pub x: Vec<[f64; N_FEATURES]>,
    /// Their labels.
    pub y: Vec<bool>,
    /// The participant of each sample: the session's index, [`CSV_GROUP`] or
    /// [`CALIBRATION_GROUP`].
    pub groups: Vec<u32>,
    /// Frames without a usable face (no teacher skeleton, too few face keypoints).
    pub skipped: usize,
}

impl Samples {
    /// The samples of `kind` from every source, the CSV's first.
    pub fn gather(kind: CueKind, sources: &Sources) -> Result<Samples> {
        if !sources.calibration.is_empty() && kind != CueKind::MutualGaze {
            return Err(SocialError::CalibrationCue(kind.name()));
        }
        let mut s = Samples::default();
        if let Some(path) = &sources.csv {
            s.add_csv(path)?;
        }
        for (g, dir) in sources.sessions.iter().enumerate() {
            let got = cue_samples(&Session::open(dir)?, kind)?;
            s.add(got, g as u32);
        }
        for dir in &sources.calibration {
            let got = calibration_samples(&Session::open(dir)?, sources.look_s, sources.margin_s)?;
            s.add(got, CALIBRATION_GROUP);
        }
        Ok(s)
    }

    fn add(&mut self, got: crate::session::CueSamples, group: u32) {
        self.skipped += got.skipped;
        self.groups.extend(std::iter::repeat_n(group, got.y.len()));
        self.x.extend(got.x);
        self.y.extend(got.y);
    }

    fn add_csv(&mut self, path: &Path) -> Result<()> {
        let text = std::fs::read_to_string(path).map_err(|source| SocialError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let t = socialteach_learn::dataset::parse_csv(&text, Some(N_FEATURES)).map_err(|e| {
            SocialError::Csv {
                path: path.to_path_buf(),
                source: e,
            }
        })?;
        let Some(labels) = t.y else {
            return Err(SocialError::File {
                path: path.to_path_buf(),
                problem: "no label column".into(),
            });
        };
        for i in 0..t.x.nrows() {
            self.x.push(std::array::from_fn(|j| t.x[(i, j)]));
        }
        self.groups
            .extend(std::iter::repeat_n(CSV_GROUP, labels.len()));
        self.y.extend(labels);
        Ok(())
    }
}

/// The paper's protocol: in each trial, grid search and fit on the training participants,
/// test on `held_out` others.
#[derive(Clone, Debug, Serialize)]
pub struct ProtocolReport {
    /// Participants (groups) in the samples.
    pub participants: usize,
    /// Participants held out per trial.
    pub held_out_per_trial: usize,
    /// Trials.
    pub trials: usize,
    /// The metrics' mean and spread over the trials.
    pub summary: MetricsSummary,
    /// Each trial's metrics on its held-out participants.
    pub per_trial: Vec<BinaryMetrics>,
}

/// Leave-participants-out trials of `kind`'s model on `samples` (the splits seeded by 0, as
/// the public code's).
pub fn leave_participants_out(
    kind: CueKind,
    samples: &Samples,
    held_out: usize,
    trials: usize,
    training: &CueTraining,
) -> Result<ProtocolReport> {
    let splits = leave_groups_out(&samples.groups, held_out, trials, 0)?;
    let mut metrics = Vec::new();
    for (trial, (train, test)) in splits.iter().enumerate() {
        let xt: Vec<_> = train.iter().map(|&i| samples.x[i]).collect();
        let yt: Vec<_> = train.iter().map(|&i| samples.y[i]).collect();
        let (m, _) =
            CueModel::train(kind, &xt, &yt, training).map_err(|e| SocialError::ProtocolTrial {
                trial,
                held_out,
                source: Box::new(e),
            })?;
        let xs = Mat::from_fn(test.len(), N_FEATURES, |i, j| samples.x[test[i]][j]);
        let pred = m.svm.predict(xs.as_ref())?;
        let truth: Vec<bool> = test.iter().map(|&i| samples.y[i]).collect();
        metrics.push(BinaryMetrics::new(&truth, &pred));
    }
    Ok(ProtocolReport {
        participants: samples.groups.iter().collect::<BTreeSet<_>>().len(),
        held_out_per_trial: held_out,
        trials,
        summary: MetricsSummary::of(&metrics),
        per_trial: metrics,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_csv_without_labels_and_calibration_for_hands_are_refused_naming_why() {
        let dir = tempfile::tempdir().unwrap();
        let csv = dir.path().join("x.csv");
        let row: Vec<String> = (0..N_FEATURES).map(|i| format!("{i}")).collect();
        socialteach_types::fs::write_atomic(&csv, format!("{}\n", row.join(",")).as_bytes())
            .unwrap();
        let e = Samples::gather(
            CueKind::MutualGaze,
            &Sources {
                csv: Some(csv.clone()),
                ..Default::default()
            },
        )
        .unwrap_err();
        assert!(e.to_string().contains("x.csv"), "{e}");
        let e = Samples::gather(
            CueKind::HandSelection,
            &Sources {
                calibration: vec![dir.path().into()],
                ..Default::default()
            },
        )
        .unwrap_err();
        assert!(e.to_string().contains("mutual gaze only"), "{e}");
    }

    #[test]
    fn csv_rows_are_one_participant() {
        let dir = tempfile::tempdir().unwrap();
        let csv = dir.path().join("x.csv");
        let mut text = String::new();
        for r in 0..4 {
            let row: Vec<String> = (0..N_FEATURES).map(|i| format!("{}", i + r)).collect();
            text += &format!("{},{}\n", row.join(","), r % 2);
        }
        socialteach_types::fs::write_atomic(&csv, text.as_bytes()).unwrap();
        let s = Samples::gather(
            CueKind::MutualGaze,
            &Sources {
                csv: Some(csv),
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(s.x.len(), 4);
        assert_eq!(s.y, [false, true, false, true]);
        assert_eq!(s.groups, [CSV_GROUP; 4]);
        assert_eq!(s.x[1][0], 1.0);
    }
}
