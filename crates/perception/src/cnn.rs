//! The object network as the detector's [`ProposalSource`] and [`FeatureExtractor`]: CNN region
//! proposals (CenterNet's centres, every COCO class but people, one box per peak) and RoI
//! features (RoIAlign on the stride-16 feature map, 1024 values), from one run of the network
//! per image — the two share it through [`Cnn`], which keeps the last image's maps.
//!
//! People are left out of the proposals: the detector learns hand-held objects, and the
//! teacher's own box would take slots from them.

use std::cell::RefCell;
use std::hash::{Hash, Hasher};
use std::path::Path;
use std::rc::Rc;

use socialteach_detect::features::FeatureExtractor;
use socialteach_detect::proposals::{nms_top_k, Proposal, ProposalSource};
use socialteach_detect::{DetectError, View};
use socialteach_types::BBox;

use crate::objects::{ObjectMaps, ObjectNet, ROI_DIM};
use crate::Result;

/// Proposal settings.
#[derive(Clone, Debug, PartialEq)]
pub struct CnnProposalParams {
    /// Peaks decoded per image (over all classes but people).
    pub peaks: usize,
    /// Suppression among the decoded boxes (class-agnostic).
    pub nms_iou: f64,
    /// Proposals kept per image.
    pub top_k: usize,
}

impl socialteach_types::params::ParamGuard for CnnProposalParams {
    type Checked = ();

    /// Peaks and kept boxes at least 1, the NMS overlap 0 to 1.
    fn check(&self) -> std::result::Result<(), socialteach_types::params::ParamError> {
        use socialteach_types::params::{at_least, ParamError};
        at_least("peaks", self.peaks, 1)?;
        at_least("top_k", self.top_k, 1)?;
        if !(0.0..=1.0).contains(&self.nms_iou) {
            return Err(ParamError::new("nms_iou", self.nms_iou, "must be 0 to 1"));
        }
        Ok(())
    }
}

impl Default for CnnProposalParams {
    fn default() -> Self {
        Self {
            peaks: 1000,
            nms_iou: 0.7,
            top_k: 300,
        }
    }
}

struct Shared {
    net: ObjectNet,
    last: RefCell<Option<(u64, Rc<ObjectMaps>)>>,
    runs: RefCell<usize>,
}

/// The object network with the last image's outputs; hands out the proposal source and the
/// feature extractor that share it.
#[derive(Clone)]
pub struct Cnn {
    shared: Rc<Shared>,
}

impl std::fmt::Debug for Cnn {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Cnn")
            .field("runs", &*self.shared.runs.borrow())
            .finish()
    }
}

fn key(view: &View<'_>) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    (view.rgb.width(), view.rgb.height()).hash(&mut h);
    view.rgb.as_raw().hash(&mut h);
    h.finish()
}

fn detect_err(e: crate::PerceptionError) -> DetectError {
    DetectError::External(Box::new(e))
}

impl Cnn {
    /// Loads `centernet.onnx` from `dir`.
    pub fn load(dir: &Path) -> Result<Self> {
        Self::from_models(&crate::Models::Dir(dir.to_path_buf()))
    }

    /// Loads `centernet.onnx` of `models`.
    pub fn from_models(models: &crate::Models) -> Result<Self> {
        Ok(Self {
            shared: Rc::new(Shared {
                net: ObjectNet::from_models(models)?,
                last: RefCell::new(None),
                runs: RefCell::new(0),
            }),
        })
    }

    /// The network's outputs for `view`'s image (from the last run when it is the same image).
    pub fn maps(&self, view: &View<'_>) -> Result<Rc<ObjectMaps>> {
        let k = key(view);
        if let Some((last, maps)) = &*self.shared.last.borrow() {
            if *last == k {
                return Ok(maps.clone());
            }
        }
        let maps = Rc::new(self.shared.net.run(view.rgb)?);
        *self.shared.runs.borrow_mut() += 1;
        *self.shared.last.borrow_mut() = Some((k, maps.clone()));
        Ok(maps)
    }

    /// How many times the network has run.
    pub fn runs(&self) -> usize {
        *self.shared.runs.borrow()
    }

    /// The network's object boxes as region proposals for the detector.
    pub fn proposals(&self, params: CnnProposalParams) -> CnnProposals {
        CnnProposals {
            cnn: self.clone(),
            params,
        }
    }

    /// The network's RoI features for the detector.
    pub fn features(&self) -> CnnFeatures {
        CnnFeatures { cnn: self.clone() }
    }
}

/// CNN region proposals (see the module docs).
#[derive(Debug)]
pub struct CnnProposals {
    cnn: Cnn,
    params: CnnProposalParams,
}

/// COCO's "person".
const PERSON: usize = 0;

impl ProposalSource for CnnProposals {
    fn name(&self) -> &'static str {
        "centernet"
    }

    fn propose(&mut self, view: &View<'_>) -> socialteach_detect::Result<Vec<Proposal>> {
        let maps = self.cnn.maps(view).map_err(detect_err)?;
        let cands = maps
            .boxes(self.params.peaks, &[PERSON])
            .into_iter()
            .map(|b| Proposal {
                bbox: b.bbox,
                score: f64::from(b.score),
            })
            .collect();
        Ok(nms_top_k(cands, self.params.nms_iou, self.params.top_k))
    }
}

/// CNN RoI features (see the module docs).
#[derive(Debug)]
pub struct CnnFeatures {
    cnn: Cnn,
}

impl FeatureExtractor for CnnFeatures {
    fn name(&self) -> &'static str {
        "centernet-roi"
    }

    fn dim(&self) -> usize {
        ROI_DIM
    }

    fn extract(
        &mut self,
        view: &View<'_>,
        boxes: &[BBox],
        out: &mut Vec<f64>,
    ) -> socialteach_detect::Result<()> {
        if boxes.is_empty() {
            return Ok(());
        }
        let maps = self.cnn.maps(view).map_err(detect_err)?;
        let mut one = Vec::with_capacity(ROI_DIM);
        out.reserve(boxes.len() * ROI_DIM);
        for b in boxes {
            one.clear();
            maps.roi_feature(b, &mut one);
            out.extend(one.iter().map(|&v| f64::from(v)));
        }
        Ok(())
    }
}
