//! The one ONNX runtime of the crate (tract-onnx): loading a converted model, running it on one
//! NHWC image, reading its outputs.

use std::path::Path;

use tract_onnx::prelude::*;

use crate::{PerceptionError, Result};

pub(crate) type Plan = Arc<TypedRunnableModel>;

/// Loads and optimises the model at `path`; a missing file says how to get it.
pub(crate) fn load(path: &Path) -> Result<Plan> {
    let err = |m: String| PerceptionError::Model {
        path: path.display().to_string(),
        message: m,
    };
    if !path.is_file() {
        return Err(err(
            "no such model file (run scripts/convert-models, or set SOCIALTEACH_MODELS)".into(),
        ));
    }
    tract_onnx::onnx()
        .model_for_path(path)
        .and_then(|m| m.into_optimized())
        .and_then(|m| m.into_runnable())
        .map_err(|e| err(format!("{e:#}")))
}

/// Loads and optimises the model file `name` of `models`.
pub(crate) fn load_named(models: &crate::Models, name: &str) -> Result<Plan> {
    match models {
        crate::Models::Dir(dir) => load(&dir.join(name)),
        crate::Models::Shipped => shipped_plan(name),
    }
}

#[cfg(feature = "shipped-models")]
fn shipped_plan(name: &str) -> Result<Plan> {
    let err = |m: String| PerceptionError::Model {
        path: format!("(shipped) {name}"),
        message: m,
    };
    let bytes = crate::shipped::bytes(name).ok_or_else(|| err("not a shipped model".into()))?;
    tract_onnx::onnx()
        .model_for_read(&mut std::io::Cursor::new(bytes))
        .and_then(|m| m.into_optimized())
        .and_then(|m| m.into_runnable())
        .map_err(|e| err(format!("{e:#}")))
}

#[cfg(not(feature = "shipped-models"))]
fn shipped_plan(name: &str) -> Result<Plan> {
    Err(PerceptionError::Model {
        path: format!("(shipped) {name}"),
        message: "this build has no models built in (feature shipped-models): give a models folder (--models or SOCIALTEACH_MODELS)".into(),
    })
}

/// Runs `plan` on one `n` x `n` x 3 NHWC image; every output flattened. `what` names the model
/// in errors.
pub(crate) fn run(plan: &Plan, data: Vec<f32>, n: u32, what: &str) -> Result<Vec<Vec<f32>>> {
    run_shaped(plan, data, &[1, n as usize, n as usize, 3], what)
}

/// Runs `plan` on one input of `shape`; every output flattened.
pub(crate) fn run_shaped(
    plan: &Plan,
    data: Vec<f32>,
    shape: &[usize],
    what: &str,
) -> Result<Vec<Vec<f32>>> {
    let tensor = tract_ndarray::ArrayD::from_shape_vec(shape, data).map_err(|e| {
        PerceptionError::Inference {
            model: what.into(),
            message: e.to_string(),
        }
    })?;
    let out =
        plan.run(tvec!(Tensor::from(tensor).into()))
            .map_err(|e| PerceptionError::Inference {
                model: what.into(),
                message: format!("{e:#}"),
            })?;
    out.iter()
        .map(|t| {
            t.to_plain_array_view::<f32>()
                .map(|v| v.iter().copied().collect())
                .map_err(|_| unexpected(what))
        })
        .collect()
}

pub(crate) fn unexpected(what: &str) -> PerceptionError {
    PerceptionError::Outputs { model: what.into() }
}

pub(crate) fn sigmoid(v: f32) -> f32 {
    1.0 / (1.0 + (-v).exp())
}
