//! The cue models that ship with socialteach, built into every binary so that it works from any
//! folder: `models/mutual-gaze.json` and `models/hand-selection.json` of the repository
//! (trained by `scripts/train_social_models.sh`). A user's own model files are given by path.

use std::path::Path;

use crate::{CueKind, CueModel, Result};

const MUTUAL_GAZE: &str = include_str!("../../../models/mutual-gaze.json");
const HAND_SELECTION: &str = include_str!("../../../models/hand-selection.json");

/// The shipped model of `kind`.
pub fn cue_model(kind: CueKind) -> Result<CueModel> {
    CueModel::from_json(match kind {
        CueKind::MutualGaze => MUTUAL_GAZE,
        CueKind::HandSelection => HAND_SELECTION,
    })
}

/// The model file at `path` (checked to be of `kind`), or the shipped one without a path.
pub fn cue_model_or(path: Option<&Path>, kind: CueKind) -> Result<CueModel> {
    match path {
        Some(p) => CueModel::load(p, kind),
        None => cue_model(kind),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_models_are_the_repositorys_files() -> Result<()> {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models");
        for (kind, file) in [
            (CueKind::MutualGaze, "mutual-gaze.json"),
            (CueKind::HandSelection, "hand-selection.json"),
        ] {
            let shipped = cue_model(kind)?;
            assert_eq!(shipped.kind, kind);
            assert_eq!(shipped, CueModel::load(&root.join(file), kind)?);
        }
        Ok(())
    }

    #[test]
    fn the_shipped_models_say_they_learnt_the_simulators_keypoints() -> Result<()> {
        for kind in [CueKind::MutualGaze, CueKind::HandSelection] {
            let m = cue_model(kind)?;
            assert_eq!(
                m.keypoints.as_deref(),
                Some(crate::cue_model::SIMULATOR_KEYPOINTS)
            );
            assert_eq!(m.keypoint_mismatch("socialteach-sim"), None);
            let w = m.keypoint_mismatch("socialteach-perception").unwrap();
            assert!(w.contains("trained on keypoints by socialteach-sim"), "{w}");
            // A model that does not say is not warned about.
            let unnamed = CueModel {
                keypoints: None,
                ..m
            };
            assert_eq!(unnamed.keypoint_mismatch("socialteach-perception"), None);
        }
        Ok(())
    }
}
