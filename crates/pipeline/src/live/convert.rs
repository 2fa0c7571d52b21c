//! Conversions between YARP's messages and the loop's types: images, face embeddings, speech,
//! detections.

use socialteach_types::{BBox, DepthImage, Detection, Label, Rgb8Image};
use socialteach_yarp::{Image, PixelType, Value};

use crate::{PipelineError, Result};

/// Converts a YARP image to RGB.
pub fn to_rgb(img: &Image) -> Result<Rgb8Image> {
    let (w, h) = (img.width as u32, img.height as u32);
    let data = match img.pixel {
        PixelType::Rgb => img.data.clone(),
        PixelType::Bgr => img
            .data
            .chunks_exact(3)
            .flat_map(|p| [p[2], p[1], p[0]])
            .collect(),
        PixelType::Rgba => img
            .data
            .chunks_exact(4)
            .flat_map(|p| [p[0], p[1], p[2]])
            .collect(),
        PixelType::Mono => img.data.iter().flat_map(|&g| [g, g, g]).collect(),
        other => {
            return Err(PipelineError::Pixel {
                port: "rgb:i",
                got: other.vocab().to_string(),
                expected: "rgb, bgr, rgba or mono",
            })
        }
    };
    Rgb8Image::from_raw(w, h, data).map_err(|source| PipelineError::Image {
        port: "rgb:i",
        source,
    })
}

/// Converts a YARP depth image (float metres or mono16 millimetres); NaN, infinite and
/// negative depths become invalid (0). Returns the map and how many pixels were replaced.
pub fn to_depth(img: &Image) -> Result<(DepthImage, usize)> {
    let (w, h) = (img.width as u32, img.height as u32);
    let bad = |source: socialteach_types::TypesError| PipelineError::Image {
        port: "depth:i",
        source,
    };
    match img.pixel {
        PixelType::Float => {
            DepthImage::from_metres_sanitised(w, h, img.to_f32().unwrap_or_default()).map_err(bad)
        }
        PixelType::Mono16 => DepthImage::from_millimetres(w, h, &img.to_u16().unwrap_or_default())
            .map(|d| (d, 0))
            .map_err(bad),
        other => Err(PipelineError::Pixel {
            port: "depth:i",
            got: other.vocab().to_string(),
            expected: "float metres [dec] or millimetres [mo16]",
        }),
    }
}

/// Face embeddings per skeleton: `((f ...) () ...)`.
pub fn parse_faces(values: &[Value], people: usize) -> Result<Vec<Option<Vec<f32>>>> {
    let list = match values {
        [Value::List(l)] => l.as_slice(),
        [] => &[],
        _ => values,
    };
    if list.len() != people {
        return Err(PipelineError::FaceCount {
            from: "faces:i",
            embeddings: list.len(),
            skeletons: people,
        });
    }
    list.iter()
        .enumerate()
        .map(|(i, v)| match v {
            Value::List(e) if e.is_empty() => Ok(None),
            Value::List(e) => e
                .iter()
                .map(|x| {
                    x.as_f64()
                        .filter(|f| f.is_finite())
                        .map(|f| f as f32)
                        .ok_or_else(|| PipelineError::FaceValue {
                            index: i,
                            kind: x.kind(),
                        })
                })
                .collect::<Result<Vec<f32>>>()
                .map(Some),
            other => Err(PipelineError::FaceItem {
                index: i,
                kind: other.kind(),
            }),
        })
        .collect()
}

/// The embeddings as a Bottle (what a replay sends).
pub fn faces_bottle(faces: &[Option<Vec<f32>>]) -> Vec<Value> {
    vec![Value::List(
        faces
            .iter()
            .map(|f| {
                Value::List(
                    f.iter()
                        .flatten()
                        .map(|&x| Value::Float(f64::from(x)))
                        .collect(),
                )
            })
            .collect(),
    )]
}

/// A recogniser's confidence on `speech:i` below this makes the robot confirm what it heard.
pub const SURE_SPEECH: f64 = 0.5;

/// What `speech:i` carries: the words, and optionally a last number in [0, 1], the
/// recogniser's confidence (`"this is the mug" 0.42`).
pub(super) fn speech_of(values: &[Value]) -> (String, Option<f64>) {
    match values.split_last() {
        Some((Value::Float(c), words)) if !words.is_empty() && (0.0..=1.0).contains(c) => {
            (text_of(words), Some(*c))
        }
        _ => (text_of(values), None),
    }
}

fn text_of(values: &[Value]) -> String {
    values
        .iter()
        .map(|v| match v {
            Value::Str(s) | Value::Vocab(s) => s.clone(),
            other => socialteach_yarp::to_text(std::slice::from_ref(other)),
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// Detections above the classifiers' decision boundary (score > 0) as the detection demo's
/// Bottle: `((x_min y_min x_max y_max score label) ...)`.
pub fn detections_bottle(dets: &[Detection]) -> Vec<Value> {
    let list: Vec<Value> = dets
        .iter()
        .filter(|d| d.score > 0.0)
        .map(|d| {
            Value::List(vec![
                Value::Float(d.bbox.x0),
                Value::Float(d.bbox.y0),
                Value::Float(d.bbox.x1),
                Value::Float(d.bbox.y1),
                Value::Float(d.score),
                Value::Str(d.label.to_string()),
            ])
        })
        .collect();
    vec![Value::List(list)]
}

/// The detections of a [`detections_bottle`]; an item that is not `(x0 y0 x1 y1 score
/// label)` with finite numbers and a valid label is an error naming it.
pub fn parse_detections(values: &[Value]) -> Result<Vec<Detection>> {
    let items: &[Value] = match values {
        [Value::List(items)] => items,
        [] => &[],
        _ => {
            return Err(PipelineError::DetectionsBottle {
                index: 0,
                problem: "expected one list of (x_min y_min x_max y_max score label)".into(),
            })
        }
    };
    items
        .iter()
        .enumerate()
        .map(|(index, item)| {
            let bad = |problem: &str| PipelineError::DetectionsBottle {
                index,
                problem: problem.into(),
            };
            let Value::List(v) = item else {
                return Err(bad("not a list"));
            };
            let [x0, y0, x1, y1, score, label] = v.as_slice() else {
                return Err(bad("not 6 values (x_min y_min x_max y_max score label)"));
            };
            let num = |v: &Value| v.as_f64().filter(|x| x.is_finite());
            let (Some(x0), Some(y0), Some(x1), Some(y1), Some(score)) =
                (num(x0), num(y0), num(x1), num(y1), num(score))
            else {
                return Err(bad("a box or score that is not a finite number"));
            };
            let label = label
                .as_str()
                .ok_or_else(|| bad("a label that is not a string"))
                .and_then(|l| Label::new(l).map_err(|e| bad(&e.to_string())))?;
            let bbox = BBox::new(x0, y0, x1, y1).map_err(|e| bad(&e.to_string()))?;
            Ok(Detection { bbox, label, score })
        })
        .collect()
}
