//! `socialteach`: the command line of the socialteach system.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Writes to stdout like `print!`, but a reader that has gone away (`socialteach inspect ... |
/// head`) ends the command quietly instead of a panic; every command prints its summary last,
/// after its files are written.
macro_rules! out {
    ($($t:tt)*) => { $crate::write_stdout(format_args!($($t)*), false) };
}

/// `println!` with [`out!`]'s handling of a closed stdout.
macro_rules! outln {
    ($($t:tt)*) => { $crate::write_stdout(format_args!($($t)*), true) };
}

/// See [`out!`].
fn write_stdout(args: std::fmt::Arguments<'_>, newline: bool) {
    use std::io::Write as _;
    let mut o = std::io::stdout().lock();
    let written = o
        .write_fmt(args)
        .and_then(|()| if newline { o.write_all(b"\n") } else { Ok(()) })
        .and_then(|()| o.flush());
    match written {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => std::process::exit(0),
        Err(e) => {
            eprintln!("error: cannot write to stdout: {e}");
            std::process::exit(1)
        }
    }
}

mod annotate;
mod args;
mod classifier;
mod demo;
mod detect;
mod export;
mod live;
mod perceive;
mod record;
mod ros2;
mod sim;
mod social;
mod speech;

use socialteach_types::{Classify, Kind};

#[derive(Parser)]
#[command(
    name = "socialteach",
    version,
    about = "Teach a robot new objects through social cues"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The paper's experiment on the built-in simulator: every scenario through the whole
    /// loop with ours and the distance-based baseline, annotation and detection tables side by
    /// side with the paper's, and a report (Markdown, HTML, plots, example frames).
    Demo(demo::DemoArgs),
    /// Validate an input and print a JSON summary: an OpenPose JSON file or folder of
    /// `*_keypoints.json`, a text file of yarpOpenPose `target:o` bottles (one per line), or a
    /// session folder. Bad input exits with code 2 and one line naming file, field and problem.
    Inspect {
        /// File or folder to check.
        path: PathBuf,
    },
    /// Train and apply the learning core's classifiers (RBF-SVM, FALKON) on CSV data.
    #[command(subcommand)]
    Classifier(classifier::ClassifierCmd),
    /// Write simulated RGB-D teaching sessions (the paper's scenarios) with exact ground truth.
    Sim(sim::SimArgs),
    /// Automatic ground truth for a session's frames, written as COCO results JSON.
    Annotate(annotate::AnnotateArgs),
    /// Train the mutual-gaze or hand-selection classifier (grid search, Platt calibration)
    /// from sessions with truth or a labelled CSV; prints the cross-validation report.
    TrainSocial(social::TrainSocialArgs),
    /// Run all social cues (teacher recognition and tracking, mutual gaze, hand selection)
    /// over a session; prints what they found and, with truth, how well.
    Social(social::SocialArgs),
    /// Train the on-line detector (one FALKON per class, minibootstrap, box refinement) from
    /// COCO annotations of sessions or image folders.
    Train(detect::TrainArgs),
    /// Run a detector model over a session or image folder; writes COCO results JSON. With
    /// --yarp: serve the detector as a YARP module (images and annotations in, detections
    /// out, rpc train / forget / save / load / status) for `run --detector` on this or another
    /// machine.
    Detect(detect::DetectArgs),
    /// Remove a class from a detector model (the others are untouched).
    Forget(detect::ForgetArgs),
    /// The teacher-learner loop live over YARP: camera, depth, yarpOpenPose skeletons, face
    /// embeddings and speech in; detections, annotations, gaze targets (iKinGazeCtrl) and
    /// speech (iSpeak) out; an rpc port with train / forget / save / load / status / help.
    Run(Box<live::RunArgs>),
    /// Play a session over YARP as a camera, yarpOpenPose and face embedder, at the recorded
    /// rate, with a scripted teacher who answers the robot's greeting.
    Replay(live::ReplayArgs),
    /// Recognise a spoken command (16 kHz WAV; needs Debian's pocketsphinx) or parse
    /// a typed one; prints the command, the n-best readings and whether the robot would ask
    /// for confirmation, as JSON.
    Speech(speech::SpeechArgs),
    /// Export a session's images and boxes (ground truth, `annotate` results or a loop's
    /// annotations.json) as a COCO dataset or a YOLO dataset (images, labels, data.yaml), or
    /// its frames as a ROS 2 recording (MCAP).
    Export(export::ExportArgs),
    /// Turn a ROS 2 recording (a rosbag2 folder with MCAP storage, or a bare .mcap: colour,
    /// aligned depth and camera info) into a session, for every command that takes one.
    Import(ros2::ImportArgs),
    /// Acquire a session into the crash-safe store: every frame through the teaching loop,
    /// committed with its skeletons, annotation and events; after a crash, run it again to
    /// recover the store and resume after the last committed frame.
    Record(record::RecordArgs),
    /// OpenPose-layout skeletons (BODY_25 and face-70) and where each face looks, from real
    /// images with MediaPipe's person and face detectors, pose and face landmarker (FaceMesh
    /// V2 and its blend shapes), every person found; writes NAME_keypoints.json,
    /// NAME_faces.json and NAME_cues.json.
    Perceive(perceive::PerceiveArgs),
    /// COCO bbox evaluation: prints the 12 COCO stats, AP@0.5 per class and mAP@0.5 as JSON.
    Eval {
        /// Ground truth, COCO JSON.
        #[arg(long)]
        gt: PathBuf,
        /// Detections, COCO results JSON (array of image_id, category_id, bbox, score).
        #[arg(long)]
        dt: PathBuf,
    },
}

/// A failed command: what kind of failure it is (the exit code follows from it, see
/// docs/commands.md) and the error, whose source chain is printed.
#[derive(Debug)]
pub struct Failure {
    kind: Kind,
    error: Box<dyn std::error::Error + Send + Sync>,
}

/// A failure the binary itself finds (arguments that do not go together, ...).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
struct Message(String);

/// Every library error becomes a failure of its own kind.
impl<E: std::error::Error + Classify + Send + Sync + 'static> From<E> for Failure {
    fn from(e: E) -> Self {
        Failure {
            kind: e.kind(),
            error: Box::new(e),
        }
    }
}

/// Bad input that the binary itself finds (arguments that do not go together, a file the
/// command reads itself); errors of the libraries carry their own kind and come through `?`.
pub fn bad(message: impl std::fmt::Display) -> Failure {
    Failure::bad_input(message.to_string())
}

impl Failure {
    /// A failure of `kind` with this message.
    pub fn new(kind: Kind, message: String) -> Self {
        Self {
            kind,
            error: Box::new(Message(message)),
        }
    }

    /// Input that is malformed or inconsistent (exit code 2).
    pub fn bad_input(message: String) -> Self {
        Self::new(Kind::BadInput, message)
    }

    /// Anything else (exit code 1).
    pub fn other(message: String) -> Self {
        Self::new(Kind::Internal, message)
    }

    /// The first line printed.
    pub fn message(&self) -> String {
        self.error.to_string()
    }

    /// The lines printed: the error, then each cause whose text the line before does not
    /// already hold.
    fn lines(&self) -> Vec<String> {
        let mut lines = vec![self.error.to_string()];
        let mut cause = self.error.source();
        while let Some(c) = cause {
            let text = c.to_string();
            if lines.last().is_none_or(|l| !l.contains(&text)) {
                lines.push(text);
            }
            cause = c.source();
        }
        lines
    }
}

fn inspect(path: PathBuf) -> Result<(), Failure> {
    let summary = socialteach_formats::inspect::inspect(&path)?;
    let text = serde_json::to_string_pretty(&summary)
        .map_err(|e| Failure::other(format!("cannot print the summary: {e}")))?;
    outln!("{text}");
    Ok(())
}

fn eval(gt: PathBuf, dt: PathBuf) -> Result<(), Failure> {
    let report = socialteach_eval::evaluate_files(&gt, &dt)?;
    if report.ignored_detections > 0 {
        eprintln!(
            "note: {} detections of categories that {} does not have were left out, as pycocotools leaves them out",
            report.ignored_detections,
            gt.display()
        );
    }
    let text = serde_json::to_string_pretty(&report).map_err(|e| Failure::other(e.to_string()))?;
    outln!("{text}");
    Ok(())
}

fn main() -> ExitCode {
    // Library warnings (a YARP peer that vanished, ...) on stderr; `RUST_LOG=error` quiets them,
    // `RUST_LOG=info` or `debug` says more.
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn"))
        .format_timestamp(None)
        .init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Inspect { path } => inspect(path),
        Command::Demo(a) => demo::run(a),
        Command::Classifier(cmd) => classifier::run(cmd),
        Command::Sim(a) => sim::run(a),
        Command::Annotate(a) => annotate::run(a),
        Command::Eval { gt, dt } => eval(gt, dt),
        Command::TrainSocial(a) => social::train(a),
        Command::Train(a) => detect::train(a),
        Command::Detect(a) => detect::detect(a),
        Command::Forget(a) => detect::forget(a),
        Command::Social(a) => social::run(a),
        Command::Run(a) => live::run(*a),
        Command::Record(a) => record::run(a),
        Command::Export(a) => export::run(a),
        Command::Import(a) => ros2::import(a),
        Command::Speech(a) => speech::run(a),
        Command::Replay(a) => live::replay(a),
        Command::Perceive(a) => perceive::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            let lines = f.lines();
            eprintln!("error: {}", lines[0]);
            for l in &lines[1..] {
                eprintln!("  because: {l}");
            }
            ExitCode::from(f.kind.exit_code())
        }
    }
}
