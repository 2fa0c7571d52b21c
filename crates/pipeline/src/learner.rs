//! The loop's detector: features of each collected frame as it comes, a class trained on
//! `Train`, detections on the frames that follow.

use std::collections::BTreeMap;

use socialteach_detect::features::ClassicalFeatures;
use socialteach_detect::proposals::{DepthProposalParams, DepthProposals};
use socialteach_detect::{ClassData, DetectorParams, OnlineDetector, Runtime, TrainImage, View};
use socialteach_types::{Detection, Frame, Label};

use crate::teach::{Annotation, Learner};
use crate::{PipelineError, Result};

/// Collects features of annotated frames as they come and trains the detector on `Train`.
pub(crate) struct LiveLearner {
    pub(crate) detector: OnlineDetector,
    params: DetectorParams,
    features: ClassicalFeatures,
    proposals: DepthProposals,
    pub(crate) data: BTreeMap<String, ClassData>,
    pub(crate) trained: Vec<(String, f64)>,
}

impl Learner for LiveLearner {
    fn collected(&mut self, frame: &Frame, a: &Annotation) -> Result<()> {
        let view = View::of(frame);
        let mut rt = Runtime {
            proposals: &mut self.proposals,
            features: &mut self.features,
        };
        let d = rt.prepare(
            &[TrainImage {
                view,
                boxes: vec![a.bbox],
            }],
            &self.params,
        )?;
        self.data.entry(a.label.clone()).or_default().append(d);
        Ok(())
    }

    fn train(&mut self, label: &str) -> Result<()> {
        let Some(data) = self.data.get(label) else {
            return Err(PipelineError::NothingToTrain {
                label: label.to_string(),
            });
        };
        let l = Label::new(label)?;
        let r = self.detector.add_class(&l, data)?;
        self.trained.push((label.to_string(), r.train_s));
        Ok(())
    }
}

impl LiveLearner {
    /// A learner starting from `model` when that file exists, else from nothing.
    pub(crate) fn new(params: &DetectorParams, model: Option<&std::path::Path>) -> Result<Self> {
        let features = ClassicalFeatures::new();
        let detector = match model {
            Some(m) if m.exists() => OnlineDetector::load(m)?,
            _ => OnlineDetector::new(params.clone(), &features)?,
        };
        Ok(Self {
            detector,
            params: params.clone(),
            features,
            proposals: DepthProposals::new(DepthProposalParams::default())?,
            data: BTreeMap::new(),
            trained: Vec::new(),
        })
    }

    /// Whether any class is known.
    pub(crate) fn knows_any(&self) -> bool {
        !self.detector.classes.is_empty()
    }

    /// The known labels.
    pub(crate) fn labels(&self) -> Vec<String> {
        self.detector
            .labels()
            .iter()
            .map(|s| s.to_string())
            .collect()
    }

    /// Forgets `label` (its class and collected data); the error says why the detector could
    /// not (an unknown label), the data is dropped either way.
    pub(crate) fn forget(&mut self, label: &str) -> Result<()> {
        self.data.remove(label);
        self.detector.forget(label)?;
        Ok(())
    }

    /// The detections in `frame`.
    pub(crate) fn detect(&mut self, frame: &Frame) -> Result<Vec<Detection>> {
        let view = View::of(frame);
        let mut rt = Runtime {
            proposals: &mut self.proposals,
            features: &mut self.features,
        };
        Ok(rt.detect(&self.detector, &view)?)
    }
}
