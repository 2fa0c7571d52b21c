//! Hand selection (paper Sec. III D): which of the teacher's hands they look at, from the same
//! 38-D face feature as mutual gaze, by a calibrated RBF-SVM whose positive class is "looks
//! towards the right hand".

use serde::{Deserialize, Serialize};
use socialteach_types::{Hand, Skeleton};

use crate::cue_model::{CueKind, CueModel};
use crate::features::face_feature;
use crate::{Result, SocialError};

/// The selected hand and the confidence in it, in [0.5, 1].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HandChoice {
    /// The hand.
    pub hand: Hand,
    /// The calibrated probability of that hand.
    pub confidence: f64,
}

/// Hand selection: the SVM on the teacher's face feature (right hand positive).
#[derive(Clone, Debug)]
pub struct HandSelector {
    model: CueModel,
}

impl HandSelector {
    /// The cue model behind the choice.
    pub fn model(&self) -> &CueModel {
        &self.model
    }

    /// A selector with `model` (checked to be a hand-selection model).
    pub fn new(model: CueModel) -> Result<Self> {
        if model.kind != CueKind::HandSelection {
            return Err(SocialError::ModelFile(format!(
                "a {} model cannot select hands",
                model.kind.name()
            )));
        }
        Ok(Self { model })
    }

    /// The hand the person looks towards; `None` without a usable face.
    pub fn select(&self, sk: &Skeleton) -> Result<Option<HandChoice>> {
        let Some(f) = face_feature(sk) else {
            return Ok(None);
        };
        let p_right = self.model.probability_one(&f)?;
        Ok(Some(if p_right >= 0.5 {
            HandChoice {
                hand: Hand::Right,
                confidence: p_right,
            }
        } else {
            HandChoice {
                hand: Hand::Left,
                confidence: 1.0 - p_right,
            }
        }))
    }
}
