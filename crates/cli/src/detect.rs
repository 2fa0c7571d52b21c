//! `socialteach train`, `socialteach detect`, `socialteach forget`: the on-line detector on
//! COCO annotations and image folders or sessions.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;
use socialteach_detect::detector::Runtime;
use socialteach_detect::features::{ClassicalFeatures, FeatureExtractor};
use socialteach_detect::proposals::DepthOrGrid;
use socialteach_detect::{DetectorParams, OnlineDetector, ProposalSource};
use socialteach_experiment::detection::{detect_images, train_detector};

use crate::{bad, Failure};

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Features {
    /// HOG + hue-saturation histogram + physical size (no model file needed).
    Classical,
    /// RoIAlign on the object CNN's stride-16 feature map (1024 values; needs a build with the
    /// `perception` feature and its models).
    Cnn,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Proposals {
    /// Depth-contrast windows (plain multi-scale windows for images without depth).
    Depth,
    /// The object CNN's centres, every COCO class but people (needs a build with the
    /// `perception` feature and its models).
    Cnn,
}

/// The proposal source and feature extractor a command runs with.
struct Parts {
    proposals: Box<dyn ProposalSource>,
    features: Box<dyn FeatureExtractor>,
}

#[cfg(feature = "perception")]
fn cnn(
    shared: &mut Option<socialteach_perception::cnn::Cnn>,
) -> Result<socialteach_perception::cnn::Cnn, Failure> {
    if let Some(c) = shared {
        return Ok(c.clone());
    }
    let c =
        socialteach_perception::cnn::Cnn::from_models(&socialteach_perception::Models::from_env())?;
    *shared = Some(c.clone());
    Ok(c)
}

impl Parts {
    fn new(features: Features, proposals: Proposals) -> Result<Self, Failure> {
        #[cfg(feature = "perception")]
        {
            let mut shared = None;
            let proposals: Box<dyn ProposalSource> = match proposals {
                Proposals::Depth => Box::new(DepthOrGrid::new()?),
                Proposals::Cnn => Box::new(
                    cnn(&mut shared)?
                        .proposals(socialteach_perception::cnn::CnnProposalParams::default()),
                ),
            };
            let features: Box<dyn FeatureExtractor> = match features {
                Features::Classical => Box::new(ClassicalFeatures::new()),
                Features::Cnn => Box::new(cnn(&mut shared)?.features()),
            };
            Ok(Self {
                proposals,
                features,
            })
        }
        #[cfg(not(feature = "perception"))]
        {
            if features == Features::Cnn || proposals == Proposals::Cnn {
                return Err(bad(
                    "the CNN features and proposals need the perception models and runtime, which this build was made without (--no-default-features): build the default binary (cargo build --release -p socialteach), or use --features classical --proposals depth",
                ));
            }
            Ok(Self {
                proposals: Box::new(DepthOrGrid::new()?),
                features: Box::new(ClassicalFeatures::new()),
            })
        }
    }
}

#[derive(Args)]
pub struct TrainArgs {
    /// COCO annotations: ground truth (images, annotations, categories) or results (as written
    /// by `socialteach annotate`; category names then come from the session's ground truth).
    /// Repeat together with --images.
    #[arg(long, required = true)]
    annotations: Vec<PathBuf>,
    /// The session folder (RGB + depth) or image folder each annotations file refers to.
    #[arg(long, required = true)]
    images: Vec<PathBuf>,
    #[arg(long, value_enum, default_value = "classical")]
    features: Features,
    #[arg(long, value_enum, default_value = "depth")]
    proposals: Proposals,
    /// Add the classes to this model instead of starting a new one.
    #[arg(long)]
    model: Option<PathBuf>,
    #[arg(long)]
    out: PathBuf,
    /// Train on all negatives at once instead of minibootstrap.
    #[arg(long)]
    no_bootstrap: bool,
    #[arg(long, default_value_t = 1)]
    threads: usize,
}

#[derive(Args)]
pub struct DetectArgs {
    /// The model to detect with; with --yarp: the model to start from when it exists, rewritten
    /// after every training and forgetting (a restarted module knows what it knew), and the
    /// default path of the rpc `save` and `load`.
    #[arg(long, required_unless_present = "yarp")]
    model: Option<PathBuf>,
    /// A session folder (uses depth) or an image folder with a COCO file naming the images.
    #[arg(long, required_unless_present = "yarp", conflicts_with = "yarp")]
    images: Option<PathBuf>,
    /// For an image folder: a COCO ground truth whose `images` list the files and ids.
    #[arg(long, conflicts_with = "yarp")]
    coco: Option<PathBuf>,
    /// COCO results JSON to write; with --yarp: a folder for events.jsonl, detections.jsonl
    /// (every image's detections as sent) and summary.json.
    #[arg(long, required_unless_present = "yarp")]
    out: Option<PathBuf>,
    // With --yarp: the detector as a YARP module in the iCub detection demo's shape: images in
    // on PREFIX/img:i and PREFIX/depth:i, annotations `(frame label x_min y_min x_max y_max)`
    // on PREFIX/annotations:i, detections out on PREFIX/detections:o with the image's Stamp,
    // rpc on PREFIX/rpc; classical features and depth proposals, as the loop's own detector.
    #[command(flatten)]
    yarp: crate::args::YarpArgs,
    /// With --yarp: port name prefix.
    #[arg(long, default_value = "/socialteach/detection")]
    prefix: String,
    /// With --yarp: a camera port to subscribe PREFIX/img:i to (repeatable).
    #[arg(long = "from", value_name = "PORT")]
    rgb_sources: Vec<String>,
    /// With --yarp: a depth port to subscribe PREFIX/depth:i to (repeatable).
    #[arg(long = "from-depth", value_name = "PORT")]
    depth_sources: Vec<String>,
    /// With --yarp: an annotations port to subscribe PREFIX/annotations:i to (repeatable).
    #[arg(long = "from-annotations", value_name = "PORT")]
    annotation_sources: Vec<String>,
    /// With --yarp: reader ports to send PREFIX/detections:o to (repeatable).
    #[arg(long = "to", value_name = "PORT")]
    sinks: Vec<String>,
    /// With --yarp: how long an annotation waits for the image and depth of its Stamp, seconds.
    #[arg(long, value_name = "SECONDS", default_value_t = 2.0)]
    pairing_wait: f64,
    /// With --yarp: stop when no image came for this many seconds (after the first).
    #[arg(long, value_name = "SECONDS")]
    idle_stop: Option<f64>,
    /// Region proposals (the features are those the model was trained on).
    #[arg(long, value_enum, default_value = "depth")]
    proposals: Proposals,
}

#[derive(Args)]
pub struct ForgetArgs {
    #[arg(long)]
    model: PathBuf,
    #[arg(long)]
    label: String,
}

fn bar(n: usize, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(n as u64);
    if let Ok(style) =
        ProgressStyle::with_template("{msg:>12} [{bar:30}] {pos}/{len} {elapsed}/{eta}")
    {
        pb.set_style(style.progress_chars("=> "));
    }
    pb.set_message(what.to_string());
    pb
}

pub fn train(a: TrainArgs) -> Result<(), Failure> {
    if a.annotations.len() != a.images.len() {
        return Err(bad(format!(
            "{} --annotations but {} --images: give one images folder per annotations file",
            a.annotations.len(),
            a.images.len()
        )));
    }
    let mut parts = Parts::new(a.features, a.proposals)?;
    let mut detector = match &a.model {
        Some(p) => OnlineDetector::load(p)?,
        None => {
            let params = DetectorParams {
                bootstrap: if a.no_bootstrap {
                    None
                } else {
                    DetectorParams::default().bootstrap
                },
                threads: a.threads.max(1),
                ..DetectorParams::default()
            };
            OnlineDetector::new(params, parts.features.as_ref())?
        }
    };
    let sets: Vec<(PathBuf, PathBuf)> = a
        .annotations
        .iter()
        .cloned()
        .zip(a.images.iter().cloned())
        .collect();
    let pb = bar(0, "features");
    let trained = train_detector(
        &mut detector,
        &sets,
        &mut Runtime {
            proposals: parts.proposals.as_mut(),
            features: parts.features.as_mut(),
        },
        &mut |done, total| {
            pb.set_length(total as u64);
            pb.set_position(done as u64);
        },
    )?;
    pb.finish_and_clear();
    detector.save(&a.out)?;
    let report = json!({
        "model": a.out.display().to_string(),
        "classes": detector.labels(),
        "features": parts.features.name(),
        "proposals": parts.proposals.name(),
        "trained": trained.trained,
        "features_s": trained.features_s,
        "train_s": trained.trained.iter().map(|r| r.train_s).sum::<f64>(),
    });
    outln!(
        "{}",
        serde_json::to_string_pretty(&report).map_err(|e| Failure::other(e.to_string()))?
    );
    Ok(())
}

/// `detect --yarp`: the detection module until Ctrl-C, rpc `quit` or `--idle-stop`; prints
/// its summary.
fn serve(a: DetectArgs) -> Result<(), Failure> {
    use socialteach_pipeline::modules::{serve_detection, DetectionModule};
    let ns = a.yarp.name_server("detect --yarp")?;
    let config = DetectionModule {
        prefix: a.prefix,
        rgb_sources: a.rgb_sources,
        depth_sources: a.depth_sources,
        annotation_sources: a.annotation_sources,
        detections_sinks: a.sinks,
        model: a.model,
        out: a.out,
        pairing_wait_s: a.pairing_wait,
        idle_stop_s: a.idle_stop,
        ..DetectionModule::default()
    };
    socialteach_types::params::ParamGuard::check(&config)?;
    eprintln!(
        "socialteach detect: images in on {0}/img:i and {0}/depth:i, annotations on {0}/annotations:i, detections out on {0}/detections:o, rpc {0}/rpc; ports on {1} registered with the name server at {2} (Ctrl-C stops)",
        config.prefix,
        ns.host.map_or_else(|| "?".to_string(), |h| h.to_string()),
        ns.addr
    );
    let stop = crate::args::stop_on_ctrl_c();
    let sum = serve_detection(&ns, &config, &stop)?;
    let text = serde_json::to_string_pretty(&sum).map_err(|e| Failure::other(e.to_string()))?;
    outln!("{text}");
    Ok(())
}

pub fn detect(a: DetectArgs) -> Result<(), Failure> {
    if a.yarp.enabled() {
        return serve(a);
    }
    let (Some(model_path), Some(images), Some(out_path)) = (&a.model, &a.images, &a.out) else {
        return Err(bad("detect needs --model, --images and --out (or --yarp)"));
    };
    let model = OnlineDetector::load(model_path)?;
    let features = match model.features.as_str() {
        "classical" => Features::Classical,
        "centernet-roi" => Features::Cnn,
        other => {
            return Err(bad(format!(
                "{}: trained on unknown features {other:?}",
                model_path.display()
            )))
        }
    };
    let mut parts = Parts::new(features, a.proposals)?;
    let pb = bar(0, "detect");
    let got = detect_images(
        &model,
        images,
        a.coco.as_deref(),
        &mut Runtime {
            proposals: parts.proposals.as_mut(),
            features: parts.features.as_mut(),
        },
        out_path,
        &mut |done, total| {
            pb.set_length(total as u64);
            pb.set_position(done as u64);
        },
    )?;
    pb.finish_and_clear();
    outln!(
        "{}",
        json!({"detections": got.detections.len(), "category_ids": got.category_ids, "seconds": got.seconds, "out": out_path.display().to_string()})
    );
    Ok(())
}

pub fn forget(a: ForgetArgs) -> Result<(), Failure> {
    let mut model = OnlineDetector::load(&a.model)?;
    model.forget(&a.label)?;
    model.save(&a.model)?;
    outln!(
        "{}",
        json!({"model": a.model.display().to_string(), "classes": model.labels()})
    );
    Ok(())
}
