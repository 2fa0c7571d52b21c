//! `socialteach demo`: the paper's experiment on the simulator, end to end.
//!
//! 1. Enrol the teacher on line from the `test` sequences (the teacher alone).
//! 2. Run every training sequence through the loop twice, each in its own simulation (the
//!    camera follows that robot's gaze): with ours (hand selection + the hand-seeded
//!    extractor) and with the distance-based baseline (the closest blob). Each collected
//!    frame's proposals and features are computed as it comes; one detector per (scenario,
//!    method, object size) is trained from them once its sequences are done.
//! 3. Table I: annotation mAP@0.5 of each method per scenario, against the simulator's truth.
//! 4. Test every detector on `test` and `test-shifted`, each frame's proposals and features
//!    computed once for all detectors: Tables II-IV.
//! 5. Write the report (Markdown, HTML, PNG plots, example frames), the traces, the event logs,
//!    the truth of every sequence and the COCO exports. Frames are written as sessions only with
//!    `keep_frames` (`--keep-frames`): the paper-scale run sees 18,000 of them.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use serde::{Deserialize, Serialize};
use socialteach_detect::detector::{ClassData, Runtime};
use socialteach_detect::features::ClassicalFeatures;
use socialteach_detect::proposals::{DepthProposalParams, DepthProposals};
use socialteach_detect::{DetectorParams, OnlineDetector, ProposalSource, TrainImage, View};
use socialteach_formats::coco::{CocoAnnotation, CocoCategory, CocoGroundTruth, CocoImage};
use socialteach_formats::session::SessionWriter;
use socialteach_sim::objects::{ObjectModel, Size, OBJECTS};
use socialteach_sim::{GroundTruthBuilder, Look, Scenario, SimConfig, SimFrame, Teaching};
use socialteach_social::session::FrameTruth;
use socialteach_social::{
    CueKind, CueModel, EyeContactParams, HandSelector, MutualGaze, RecognizerParams, SocialCues,
    TeacherRecognizer,
};
use socialteach_types::{BBox, Frame, Hand, Intrinsics, Label};

use crate::frames::{self, Thumb};
use crate::profile::{part, Profile, Timed};
use crate::sim_scene::{ObjectBox, SimScene};
use crate::watch::Watch;
use crate::{ExperimentError, Result};
use socialteach_pipeline::live::transport::Sink;
use socialteach_pipeline::machine::MachineParams;
use socialteach_pipeline::teach::{teach_in_each, Learner, Method, ScriptedTeacher, TeachResult};

/// The scenarios the robot is taught in (the paper's three).
pub const TRAIN_SCENARIOS: [Scenario; 3] = [
    Scenario::Constrained,
    Scenario::FromAfar,
    Scenario::WithDistractors,
];
/// The two robots: the baseline and ours.
pub const METHODS: [Method; 2] = [Method::Distance, Method::Ours];
/// The object sizes of Tables II-IV.
pub const SIZES: [Size; 3] = [Size::Small, Size::Medium, Size::Big];

/// The scenario whose frames (those ours collected) train the truth-box detector.
pub const CEILING_SCENARIO: Scenario = Scenario::Constrained;

/// A size's name in the tables.
pub fn size_name(s: Size) -> &'static str {
    match s {
        Size::Small => "small",
        Size::Medium => "medium",
        Size::Big => "big",
    }
}

/// What the demo runs.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DemoConfig {
    /// The output folder.
    pub out: PathBuf,
    /// The quick run: fewer frames and objects, smaller enrolment batches.
    pub quick: bool,
    /// Seed of the simulation.
    pub seed: u64,
    /// Worker threads.
    pub threads: usize,
    /// The mutual-gaze model file (`None`: the shipped one).
    pub mutual_gaze_model: Option<PathBuf>,
    /// The hand-selection model file (`None`: the shipped one).
    pub hand_selection_model: Option<PathBuf>,
    /// Sense-of-agency mode: delay of every robot reaction, seconds.
    #[serde(default)]
    pub reaction_delay_s: f64,
    /// Gaze aversion after this long of eye contact while engaged, seconds.
    #[serde(default)]
    pub gaze_aversion_s: Option<f64>,
    /// Write every frame as a session (PNG colour, depth and mask) under `sessions/`.
    #[serde(default)]
    pub keep_frames: bool,
    /// Sizes other than the paper's (or `--quick`'s), for experiments on the number of frames.
    #[serde(default)]
    pub sizes: Option<DemoSizes>,
    /// The camera experiment: a second ceiling, the true boxes of the same constrained frames
    /// seen by a still camera instead of the one that follows the object.
    #[serde(default)]
    pub still_ceiling: bool,
}

impl socialteach_types::params::ParamGuard for DemoConfig {
    type Checked = ();

    /// The teacher's reaction delay 0 or more seconds, the gaze aversion more than 0, at least
    /// one thread.
    fn check(&self) -> std::result::Result<(), socialteach_types::params::ParamError> {
        use socialteach_types::params::{non_negative, positive, ParamError};
        non_negative("reaction_delay_s (--reaction-delay)", self.reaction_delay_s)?;
        if let Some(g) = self.gaze_aversion_s {
            positive("gaze_aversion_s (--gaze-aversion)", g)?;
        }
        if self.threads == 0 {
            return Err(ParamError::new("threads", 0, "must be at least 1"));
        }
        Ok(())
    }
}

/// The frames of a run, when not the paper's.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct DemoSizes {
    /// Frames per training sequence.
    pub sequence: usize,
    /// Frames the robot collects per sequence (at most `sequence`).
    pub collect: usize,
    /// Frames per object in each test set.
    pub test: usize,
}

impl DemoSizes {
    /// `SEQUENCE,COLLECT,TEST`, checked.
    pub fn parse(s: &str) -> std::result::Result<Self, String> {
        let v: Vec<usize> = s
            .split(',')
            .map(|x| x.trim().parse::<usize>())
            .collect::<std::result::Result<_, _>>()
            .map_err(|e| {
                format!("--sizes {s:?}: {e}; give SEQUENCE,COLLECT,TEST frames, e.g. 300,250,100")
            })?;
        let [sequence, collect, test] = v[..] else {
            return Err(format!(
                "--sizes {s:?}: give three numbers, SEQUENCE,COLLECT,TEST frames, e.g. 300,250,100"
            ));
        };
        if sequence == 0 || collect == 0 || test == 0 || collect > sequence {
            return Err(format!(
                "--sizes {s:?}: every size must be at least 1 and COLLECT at most SEQUENCE"
            ));
        }
        Ok(Self {
            sequence,
            collect,
            test,
        })
    }
}

impl DemoConfig {
    fn objects(&self) -> Vec<ObjectModel> {
        if self.quick {
            ["025_mug", "004_sugar_box", "003_cracker_box"]
                .iter()
                .filter_map(|n| socialteach_sim::objects::by_name(n))
                .collect()
        } else {
            OBJECTS.to_vec()
        }
    }
    /// Frames per training sequence: the paper's 300 (70 in the quick run), or `sizes`.
    pub fn train_frames(&self) -> usize {
        if let Some(z) = self.sizes {
            return z.sequence;
        }
        if self.quick {
            70
        } else {
            300
        }
    }
    /// Frames per object in each test set: the paper's 100 (16 in the quick run), or `sizes`.
    pub fn test_frames(&self) -> usize {
        if let Some(z) = self.sizes {
            return z.test;
        }
        if self.quick {
            16
        } else {
            100
        }
    }
    /// Frames the robot collects per sequence: all it can of 300 after the ~4 s it takes to
    /// engage and hear the name (35 of 70 in the quick run), or `sizes`.
    pub fn target_frames(&self) -> usize {
        if let Some(z) = self.sizes {
            return z.collect;
        }
        if self.quick {
            35
        } else {
            250
        }
    }
}

/// Progress callbacks: a stage name and its size, then one tick per item.
pub trait Progress: Sync {
    /// A stage starts with `len` items.
    fn stage(&self, name: &str, len: usize);
    /// One item is done.
    fn tick(&self);
    /// The stage is done.
    fn done(&self);
    /// The live view the run is shown on (`demo --view`), if any: one sequence at a time
    /// ([`crate::watch`]).
    fn view(&self) -> Option<&(dyn Sink + Sync)> {
        None
    }
}

/// Test set -> training scenario -> method -> object size -> mAP@0.5 (%).
pub type DetectionMap = BTreeMap<String, BTreeMap<String, BTreeMap<String, BTreeMap<String, f64>>>>;

/// What a demo ran: its configuration and the sizes that follow from it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunConfig {
    /// The configuration as given.
    #[serde(flatten)]
    pub demo: DemoConfig,
    /// Frames per training sequence.
    #[serde(default)]
    pub train_frames: usize,
    /// Frames per object in each test set (`test`, `test-shifted`).
    #[serde(default)]
    pub test_frames: usize,
    /// Frames the robot collects per training sequence (before the quality filter).
    #[serde(default)]
    pub target_frames: usize,
}

/// Everything the demo measured.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DemoResults {
    /// What was run.
    pub config: RunConfig,
    /// Table I: scenario -> method -> annotation mAP@0.5 (%).
    pub annotation_map: BTreeMap<String, BTreeMap<String, f64>>,
    /// Tables II-IV: test set -> scenario -> method -> size -> mAP@0.5 (%).
    pub detection_map: DetectionMap,
    /// Per sequence: scenario, object, method, engagement time, annotations kept, rejected.
    pub sequences: Vec<SequenceSummary>,
    /// Seconds per stage.
    pub timings_s: BTreeMap<String, f64>,
    /// Seconds of work per part (rendering, the loop, proposals, features, FALKON, ...),
    /// summed over the worker threads.
    #[serde(default)]
    pub profile_s: BTreeMap<String, f64>,
    /// The example strips drawn.
    #[serde(default)]
    pub strips: Vec<StripFile>,
    /// Test set -> object size -> share of the test frames with the object in view that have
    /// a proposal overlapping its true box by IoU 0.5 or more (%): what any detector on these
    /// proposals can find at most.
    #[serde(default)]
    pub proposal_recall: BTreeMap<String, BTreeMap<String, f64>>,
}

/// An example strip of one scenario and method.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StripFile {
    /// Its scenario.
    pub scenario: String,
    /// Its method.
    pub method: String,
    /// The PNG, relative to the output folder.
    pub path: String,
}

/// One teaching sequence, as the report lists it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SequenceSummary {
    /// Its scenario.
    pub scenario: String,
    /// Its object.
    pub object: String,
    /// Its robot (`distance-based` or `ours`).
    pub method: String,
    /// When the robot engaged with the teacher, seconds.
    pub engaged_at_s: Option<f64>,
    /// When it started collecting, seconds.
    pub acquiring_from_s: Option<f64>,
    /// Annotations kept.
    pub annotations: usize,
    /// Frames not annotated, by reason.
    pub rejected: BTreeMap<String, usize>,
}

/// Runs `f` over `jobs` on `threads` workers, keeping the input order of the results.
fn parallel<J: Sync, R: Send>(
    jobs: &[J],
    threads: usize,
    progress: &dyn Progress,
    f: impl Fn(&J) -> Result<R> + Sync,
) -> Result<Vec<R>> {
    let next = Mutex::new(0usize);
    let results: Mutex<Vec<Option<Result<R>>>> =
        Mutex::new((0..jobs.len()).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..threads.max(1).min(jobs.len().max(1)) {
            s.spawn(|| loop {
                let i = {
                    let Ok(mut n) = next.lock() else { return };
                    let i = *n;
                    *n += 1;
                    i
                };
                if i >= jobs.len() {
                    return;
                }
                let r = f(&jobs[i]);
                let failed = r.is_err();
                if let Ok(mut v) = results.lock() {
                    v[i] = Some(r);
                }
                progress.tick();
                if failed {
                    return;
                }
            });
        }
    });
    let v = results.into_inner().map_err(|_| ExperimentError::Worker)?;
    let mut out = Vec::with_capacity(v.len());
    for r in v {
        match r {
            Some(r) => out.push(r?),
            None => return Err(ExperimentError::Skipped),
        }
    }
    Ok(out)
}

/// A simulated sequence seen by a still camera, frame by frame, as the loop takes it.
fn still_frames(
    config: &SimConfig,
    profile: &Profile,
    mut each: impl FnMut(&SimFrame, Vec<Option<Vec<f32>>>) -> Result<bool>,
) -> Result<()> {
    let mut teaching = Teaching::new(config)?;
    while let Some(f) = profile.time(part::RENDER, || teaching.step(Look::default()))? {
        let truth: FrameTruth = serde_json::from_value(f.truth.clone()).map_err(|source| {
            ExperimentError::SceneTruth {
                frame: f.frame.id as usize,
                source,
            }
        })?;
        let faces = truth.faces(f.skeletons.len());
        if !each(&f, faces)? {
            break;
        }
    }
    Ok(())
}

/// Enrols "teacher" through the loop (the state machine in `enrolling`, the stepper handing
/// it each frame's face) over the `test` sequences played one after the other; the recogniser
/// and the machine's trace.
fn enrol_on_line(
    config: &DemoConfig,
    objects: &[ObjectModel],
    recognizer: TeacherRecognizer,
    (gaze_model, hand_model): (&CueModel, &CueModel),
    machine: MachineParams,
    profile: &Profile,
    watch: Option<&Watch<'_>>,
) -> Result<(
    TeacherRecognizer,
    Vec<socialteach_pipeline::machine::Transition>,
)> {
    use socialteach_pipeline::machine::{Command, Speaker, Utterance};
    use socialteach_pipeline::teach::{NoLearner, Stepper};
    let mut cues = SocialCues::new(
        None,
        recognizer,
        MutualGaze::new(gaze_model.clone(), EyeContactParams::default())?,
        HandSelector::new(hand_model.clone())?,
    )?;
    let mut stepper = Stepper::new(Method::Ours, machine);
    let mut said = Some(Utterance::sure(
        Command::IAm("teacher".into()),
        Speaker::Teacher,
    ));
    // The sequences follow one another: each starts a frame after the last one ended.
    let mut offset = 0.0;
    let shown = watch.and_then(|w| {
        w.take(
            "enrolment: the teacher says \"I am teacher\" and stands alone before the robot".into(),
        )
    });
    for o in objects {
        let (mut last, mut dt) = (0.0, 0.0);
        let sim = SimConfig {
            scenario: Scenario::Test,
            object: *o,
            frames: config.test_frames(),
            seed: config.seed,
        };
        still_frames(&sim, profile, |f, faces| {
            let mut frame = f.frame.clone();
            dt = frame.timestamp_s - last;
            last = frame.timestamp_s;
            frame.timestamp_s += offset;
            let heard = said.take();
            let out = profile.time(part::LOOP, || {
                stepper.step(
                    &mut cues,
                    &frame,
                    &f.skeletons,
                    &faces,
                    heard.as_ref(),
                    &mut NoLearner,
                )
            })?;
            if let Some(v) = &shown {
                v.stepped(&socialteach_pipeline::teach::Stepped {
                    frame: &frame,
                    skeletons: &f.skeletons,
                    out: &out,
                    machine: stepper.machine(),
                    said: heard.as_ref().map(|u| &u.command),
                });
            }
            Ok(!cues.recognizer.is_enrolled("teacher"))
        })?;
        if cues.recognizer.is_enrolled("teacher") {
            break;
        }
        offset += last + f64::max(dt, 0.0);
    }
    if !cues.recognizer.is_enrolled("teacher") {
        return Err(ExperimentError::TooFewFaces);
    }
    Ok((cues.recognizer, stepper.machine().trace().to_vec()))
}

/// Where a sequence's session goes when its frames are kept (`--keep-frames`).
fn session_dir(out: &Path, s: Scenario, object: &str) -> PathBuf {
    out.join("sessions").join(s.name()).join(object)
}

/// A training sequence as the robot running `m` saw it (its camera followed its gaze).
fn seen_dir(out: &Path, s: Scenario, object: &str, m: Method) -> PathBuf {
    session_dir(out, s, object).join(m.name())
}

/// Where a training sequence's trace, event log and truth go.
fn sequence_dir(out: &Path, s: Scenario, object: &str, m: Option<Method>) -> PathBuf {
    let d = out.join("sequences").join(s.name()).join(object);
    match m {
        Some(m) => d.join(m.name()),
        None => d,
    }
}

/// Ground truth and annotations of the collected frames of several sequences, with image ids
/// `sequence * 100000 + frame id` and categories by object name.
struct Merged {
    gt: CocoGroundTruth,
    dt: Vec<serde_json::Value>,
}

fn category_ids(objects: &[ObjectModel]) -> BTreeMap<String, u64> {
    objects
        .iter()
        .enumerate()
        .map(|(i, o)| (o.name.to_string(), i as u64 + 1))
        .collect()
}

fn write_json(path: &Path, v: &impl Serialize) -> Result<()> {
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).map_err(|e| ExperimentError::io(d, e))?;
    }
    let text = serde_json::to_string(v).map_err(|e| ExperimentError::io(path, e.into()))?;
    socialteach_types::fs::write_atomic(path, text.as_bytes())
        .map_err(|e| ExperimentError::io(path, e))
}

fn evaluate(dir: &Path, m: &Merged) -> Result<f64> {
    let gt = dir.join("ground_truth.json");
    let dt = dir.join("detections.json");
    write_json(&gt, &m.gt)?;
    write_json(&dt, &m.dt)?;
    Ok(100.0 * socialteach_eval::evaluate_files(&gt, &dt)?.map50)
}

fn image_entry(id: u64, file: String, k: &Intrinsics) -> CocoImage {
    CocoImage {
        id,
        file_name: file,
        width: k.width,
        height: k.height,
    }
}

/// The ground truth of frame `frame_id` (its COCO annotations).
fn gt_boxes(gt: &CocoGroundTruth, frame_id: u64) -> Vec<&CocoAnnotation> {
    gt.annotations
        .iter()
        .filter(|a| a.image_id == frame_id)
        .collect()
}

/// Where a detector's training boxes come from: a robot's annotations, or the simulator's
/// truth boxes of the frames ours collected (the ceiling of both robots).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Boxes {
    /// The annotations of a robot.
    Method(Method),
    /// The true boxes of the frames ours collected.
    Truth,
    /// The true boxes of the same frames (the same moments of the same sequences) seen by a
    /// still camera.
    TruthStill,
}

impl Boxes {
    /// Its name in `results.json` and the tables.
    pub fn name(&self) -> &'static str {
        match self {
            Boxes::Method(m) => m.name(),
            Boxes::Truth => TRUTH_BOXES,
            Boxes::TruthStill => TRUTH_BOXES_STILL,
        }
    }
}

/// The name of the truth-box detector (the ceiling) in `results.json` and the tables.
pub const TRUTH_BOXES: &str = "truth-boxes";

/// The name of the still-camera ceiling (`--still-ceiling`) in `results.json` and the tables.
pub const TRUTH_BOXES_STILL: &str = "truth-boxes-still-camera";

/// What a teaching sequence leaves for the rest of the demo.
struct Taught {
    result: TeachResult,
    /// The detector's training data from its collected frames.
    data: ClassData,
    /// The same frames' data with the true boxes (when asked for).
    truth: Option<ClassData>,
    /// The ground truth of every frame it saw.
    gt: CocoGroundTruth,
}

/// The learner of a teaching sequence in the demo: proposals and features of each collected
/// frame as it comes (and a thumbnail for the strips), so no frame is kept or read back. The
/// detectors are trained per object size afterwards, as in the paper's tables.
struct Collector<'p> {
    props: Timed<'p, DepthProposals>,
    features: Timed<'p, ClassicalFeatures>,
    params: &'p DetectorParams,
    data: ClassData,
    /// The scene's true box of the frame, and the data from it (for the ceiling).
    truth: Option<(ObjectBox, ClassData)>,
    thumbs: Option<Vec<Thumb>>,
    /// Seconds spent here (inside the loop's step, so taken off the loop's time).
    secs: f64,
}

impl Learner for Collector<'_> {
    fn collected(
        &mut self,
        frame: &Frame,
        a: &socialteach_pipeline::teach::Annotation,
    ) -> socialteach_pipeline::Result<()> {
        let t = std::time::Instant::now();
        let view = View::of(frame);
        // The frame's proposals once, for the collected box and the true one.
        let mut props = Fixed(self.props.propose(&view)?);
        let mut rt = Runtime {
            proposals: &mut props,
            features: &mut self.features,
        };
        self.data.append(rt.prepare(
            &[TrainImage {
                view,
                boxes: vec![a.bbox],
            }],
            self.params,
        )?);
        if let Some((cell, data)) = self.truth.as_mut() {
            if let Some((_, b)) = cell.get().filter(|(id, _)| *id == frame.id) {
                data.append(rt.prepare(
                    &[TrainImage {
                        view,
                        boxes: vec![b],
                    }],
                    self.params,
                )?);
            }
        }
        if let Some(th) = self.thumbs.as_mut() {
            th.extend(Thumb::of(&frame.rgb, frame.id, a.bbox));
        }
        self.secs += t.elapsed().as_secs_f64();
        Ok(())
    }
    fn train(&mut self, _: &str) -> socialteach_pipeline::Result<()> {
        Ok(())
    }
}

/// Proposals computed already (a frame's, for two sets of boxes).
struct Fixed(Vec<socialteach_detect::proposals::Proposal>);

impl ProposalSource for Fixed {
    fn name(&self) -> &'static str {
        "depth-contrast"
    }
    fn propose(
        &mut self,
        _: &View<'_>,
    ) -> socialteach_detect::Result<Vec<socialteach_detect::proposals::Proposal>> {
        Ok(self.0.clone())
    }
}

/// No progress to show (work inside a stage that has its own).
struct Quiet;

impl Progress for Quiet {
    fn stage(&self, _: &str, _: usize) {}
    fn tick(&self) {}
    fn done(&self) {}
}

/// One test sequence's detections by every detector of its object's size: per detector (its
/// index in the training jobs), per frame (id, detections).
type TestDetections = Vec<(usize, Vec<(u64, Vec<socialteach_types::Detection>)>)>;

/// Runs the whole experiment into `config.out`: enrolment, the teaching loops, Table I, the
/// detectors and Tables II-IV.
pub fn run(config: &DemoConfig, progress: &dyn Progress) -> Result<DemoResults> {
    let out = &config.out;
    std::fs::create_dir_all(out).map_err(|e| ExperimentError::io(out, e))?;
    let objects = config.objects();
    let cats = category_ids(&objects);
    let profile = Profile::default();
    let watch = progress.view().map(Watch::new);
    let run = Run {
        config,
        out,
        objects: &objects,
        cats: &cats,
        threads: config.threads.max(1),
        profile: &profile,
        progress,
        watch: watch.as_ref(),
        k: Intrinsics::default(),
    };
    let mut timings = BTreeMap::new();

    // 1. Social cues, enrolment from the `test` sequences.
    let clock = std::time::Instant::now();
    let (recognizer, gaze_model, hand_model) = enrol(&run)?;
    timings.insert("enrol".into(), clock.elapsed().as_secs_f64());

    // 2. The loop on every training sequence, both methods, and the detectors.
    let clock = std::time::Instant::now();
    let lessons = teach_and_train(&run, &recognizer, &gaze_model, &hand_model)?;
    timings.insert("teach + train".into(), clock.elapsed().as_secs_f64());
    timings.insert(
        "train detectors (FALKON + RLS only)".into(),
        lessons.train_secs,
    );
    let sequences = write_sequences(&run, &lessons)?;

    // 3. Table I, and the collected datasets as COCO.
    let clock = std::time::Instant::now();
    let annotation_map = annotation_quality(&run, &lessons)?;
    timings.insert("annotation quality".into(), clock.elapsed().as_secs_f64());
    save_models(&run, &lessons)?;

    // 4. The test sets, and the detectors evaluated on them.
    let clock = std::time::Instant::now();
    let tested = test_sets(&run, &lessons)?;
    timings.insert(
        "test (render, features, detect)".into(),
        clock.elapsed().as_secs_f64(),
    );
    let clock = std::time::Instant::now();
    let detection_map = evaluate_detectors(&run, &lessons, &tested)?;
    timings.insert("evaluate".into(), clock.elapsed().as_secs_f64());
    let res = DemoResults {
        config: RunConfig {
            demo: config.clone(),
            train_frames: config.train_frames(),
            test_frames: config.test_frames(),
            target_frames: config.target_frames(),
        },
        annotation_map,
        detection_map,
        sequences,
        timings_s: timings,
        profile_s: profile.seconds(),
        strips: lessons.strips,
        proposal_recall: tested.proposal_recall,
    };
    write_json(&out.join("results.json"), &res)?;
    Ok(res)
}

/// What every stage of a run shares.
#[derive(Clone, Copy)]
struct Run<'a> {
    config: &'a DemoConfig,
    out: &'a Path,
    objects: &'a [ObjectModel],
    cats: &'a BTreeMap<String, u64>,
    threads: usize,
    profile: &'a Profile,
    progress: &'a dyn Progress,
    watch: Option<&'a Watch<'a>>,
    k: Intrinsics,
}

/// The COCO categories of the run's objects.
fn coco_categories(cats: &BTreeMap<String, u64>) -> Vec<CocoCategory> {
    cats.iter()
        .map(|(n, &id)| CocoCategory {
            id,
            name: n.clone(),
        })
        .collect()
}

/// Stage 1: the teacher enrolled on line from the `test` sequences; the recogniser and the
/// two cue models.
fn enrol(run: &Run) -> Result<(TeacherRecognizer, CueModel, CueModel)> {
    let Run {
        config,
        out,
        objects,
        profile,
        watch,
        ..
    } = *run;
    let gaze_model = socialteach_social::shipped::cue_model_or(
        config.mutual_gaze_model.as_deref(),
        CueKind::MutualGaze,
    )?;
    let hand_model = socialteach_social::shipped::cue_model_or(
        config.hand_selection_model.as_deref(),
        CueKind::HandSelection,
    )?;
    let bank = socialteach_sim::faces::recogniser_negatives();
    let batch = if config.quick { 40 } else { 300 };
    let recognizer = TeacherRecognizer::new(
        RecognizerParams {
            batch,
            ..RecognizerParams::default()
        },
        &bank,
    )?;
    // The robot has met its teacher before the lessons: on line, as `run` enrols anyone who
    // says "I am NAME". The teacher introduces themselves and stands alone in front of it in
    // the `test` sequences (held out from the training sequences, which the recogniser then
    // runs on, and unrelated to the detector's test); the loop collects their face frame by
    // frame until the recogniser knows them.
    let enrolment = enrol_on_line(
        config,
        objects,
        recognizer,
        (&gaze_model, &hand_model),
        // The simulated teacher stands there as long as it takes.
        MachineParams {
            enrol_timeout_s: 600.0,
            ..MachineParams::default()
        },
        profile,
        watch,
    )?;
    let recognizer = enrolment.0;
    write_json(
        &out.join("sequences").join("enrolment-trace.json"),
        &enrolment.1,
    )?;
    Ok((recognizer, gaze_model, hand_model))
}

/// The training sequences taught, and the detectors trained on what each robot collected.
struct Lessons {
    /// Every (scenario, object, method) taught.
    seqs: Vec<(Scenario, ObjectModel, Method)>,
    /// Every detector: its scenario, object size and the boxes it was trained on.
    train_jobs: Vec<(Scenario, Size, Boxes)>,
    /// Each sequence's loop result and its ground truth, in `seqs`' order.
    taught: Vec<(TeachResult, CocoGroundTruth)>,
    /// The detectors, in `train_jobs`' order.
    detectors: Vec<OnlineDetector>,
    /// The strips of annotated frames drawn.
    strips: Vec<StripFile>,
    /// Seconds of FALKON and RLS training.
    train_secs: f64,
}

/// Stage 2: the loop on every training sequence, both methods, each in its own simulation:
/// the camera follows that robot's gaze, so the two robots see different frames. Each
/// collected frame's proposals and features are taken as it comes; the detectors are trained
/// a scenario and object size at a time (one per method), so only that group's training data
/// is held at once.
fn teach_and_train(
    run: &Run,
    recognizer: &TeacherRecognizer,
    gaze_model: &CueModel,
    hand_model: &CueModel,
) -> Result<Lessons> {
    let Run {
        config,
        out,
        objects,
        threads,
        profile,
        progress,
        watch,
        ..
    } = *run;
    let seqs: Vec<(Scenario, ObjectModel, Method)> = TRAIN_SCENARIOS
        .iter()
        .flat_map(|&s| {
            objects
                .iter()
                .flat_map(move |&o| METHODS.iter().map(move |&m| (s, o, m)))
        })
        .collect();
    let machine = MachineParams {
        target_frames: config.target_frames(),
        reaction_delay_s: config.reaction_delay_s,
        aversion_after_s: config.gaze_aversion_s,
        ..MachineParams::default()
    };
    let params = DetectorParams::default();
    // One detector per scenario, size and robot, and per size the ceiling: trained on the
    // true boxes of the frames ours collected in the constrained scenario.
    let mut train_jobs: Vec<(Scenario, Size, Boxes)> = Vec::new();
    for s in TRAIN_SCENARIOS {
        for z in SIZES {
            if objects.iter().any(|o| o.size == z) {
                for m in METHODS {
                    train_jobs.push((s, z, Boxes::Method(m)));
                }
                if s == CEILING_SCENARIO {
                    train_jobs.push((s, z, Boxes::Truth));
                    if config.still_ceiling {
                        train_jobs.push((s, z, Boxes::TruthStill));
                    }
                }
            }
        }
    }
    let first = objects.first().map(|o| o.name).unwrap_or_default();
    let mut taught: Vec<Option<(TeachResult, CocoGroundTruth)>> =
        (0..seqs.len()).map(|_| None).collect();
    let mut detectors: Vec<Option<OnlineDetector>> = (0..train_jobs.len()).map(|_| None).collect();
    let make_cues = || -> Result<SocialCues> {
        Ok(SocialCues::new(
            Some("teacher".into()),
            recognizer.clone(),
            MutualGaze::new(gaze_model.clone(), EyeContactParams::default())?,
            HandSelector::new(hand_model.clone())?,
        )?)
    };
    let mut strips = Vec::new();
    let mut train_secs = 0.0;
    progress.stage("teach + train", seqs.len());
    for s in TRAIN_SCENARIOS {
        for z in SIZES {
            let group: Vec<usize> = (0..seqs.len())
                .filter(|&i| seqs[i].0 == s && seqs[i].1.size == z)
                .collect();
            if group.is_empty() {
                continue;
            }
            let done: Vec<(Taught, Option<Vec<Thumb>>)> =
                parallel(&group, threads, progress, |&i| {
                    let o = seqs[i].1;
                    let ctx = Context {
                        config,
                        machine: &machine,
                        params: &params,
                        profile,
                        cues: &make_cues,
                        watch,
                    };
                    teach_one(&ctx, seqs[i], o.name == first)
                })?;
            let mut data: BTreeMap<usize, ClassData> = BTreeMap::new();
            let mut truth: BTreeMap<usize, ClassData> = BTreeMap::new();
            for (&i, (t, thumbs)) in group.iter().zip(done) {
                let (s, _, m) = seqs[i];
                if let Some(thumbs) = thumbs {
                    let rel = format!("strips/{}-{}.png", s.name(), m.name());
                    frames::strip(&out.join(&rel), &thumbs, &t.gt, 5)?;
                    strips.push(StripFile {
                        scenario: s.name().into(),
                        method: m.name().into(),
                        path: rel,
                    });
                }
                data.insert(i, t.data);
                if let Some(d) = t.truth {
                    truth.insert(i, d);
                }
                taught[i] = Some((t.result, t.gt));
            }
            // The camera experiment: the frames ours collected, at the same moments of the
            // same sequences, seen by a still camera, with their true boxes.
            let mut still: BTreeMap<usize, ClassData> = BTreeMap::new();
            if config.still_ceiling && s == CEILING_SCENARIO {
                let ours: Vec<usize> = group
                    .iter()
                    .copied()
                    .filter(|&i| seqs[i].2 == Method::Ours)
                    .collect();
                let made = parallel(&ours, threads, &Quiet, |&i| {
                    let ids: std::collections::BTreeSet<u64> = taught[i]
                        .as_ref()
                        .map(|(t, _)| t.annotations.iter().map(|a| a.frame_id).collect())
                        .unwrap_or_default();
                    still_camera_data(config, seqs[i].1, &ids, &params, profile)
                })?;
                still.extend(ours.into_iter().zip(made));
            }
            let jobs: Vec<usize> = (0..train_jobs.len())
                .filter(|&j| train_jobs[j].0 == s && train_jobs[j].1 == z)
                .collect();
            let trained: Vec<(OnlineDetector, f64)> = parallel(&jobs, threads, &Quiet, |&j| {
                let (_, _, boxes) = train_jobs[j];
                let fe = ClassicalFeatures::new();
                let mut det = OnlineDetector::new(params.clone(), &fe)?;
                let mut secs = 0.0;
                for &i in &group {
                    let (_, o, mm) = seqs[i];
                    let d = match boxes {
                        Boxes::Method(m) if m == mm => data.get(&i),
                        Boxes::Truth if mm == Method::Ours => truth.get(&i),
                        Boxes::TruthStill if mm == Method::Ours => still.get(&i),
                        _ => None,
                    };
                    let Some(d) = d.filter(|d| d.images > 0) else {
                        continue;
                    };
                    let label = Label::new(o.name)?;
                    let r = det.add_class(&label, d)?;
                    profile.add(part::FALKON, r.train_s);
                    secs += r.train_s;
                }
                Ok((det, secs))
            })?;
            for (j, (d, secs)) in jobs.into_iter().zip(trained) {
                train_secs += secs;
                detectors[j] = Some(d);
            }
        }
    }
    progress.done();
    let taught: Vec<(TeachResult, CocoGroundTruth)> = taught
        .into_iter()
        .map(|t| t.ok_or(ExperimentError::Skipped))
        .collect::<Result<_>>()?;
    let detectors: Vec<OnlineDetector> = detectors
        .into_iter()
        .map(|d| d.ok_or(ExperimentError::Skipped))
        .collect::<Result<_>>()?;
    Ok(Lessons {
        seqs,
        train_jobs,
        taught,
        detectors,
        strips,
        train_secs,
    })
}

/// Each sequence's summary, and its trace and events written.
fn write_sequences(run: &Run, lessons: &Lessons) -> Result<Vec<SequenceSummary>> {
    let out = run.out;
    let Lessons { seqs, taught, .. } = lessons;
    let mut sequences = Vec::new();
    for ((s, o, m), (r, _)) in seqs.iter().zip(taught) {
        sequences.push(SequenceSummary {
            scenario: s.name().into(),
            object: o.name.into(),
            method: m.name().into(),
            engaged_at_s: r.engaged_at_s,
            acquiring_from_s: r.acquiring_from_s,
            annotations: r.annotations.len(),
            rejected: r.rejected.clone(),
        });
        let dir = sequence_dir(out, *s, o.name, Some(*m));
        write_json(&dir.join("trace.json"), &r.trace)?;
        let log: String = r
            .events
            .iter()
            .filter_map(|e| serde_json::to_string(e).ok())
            .map(|l| l + "\n")
            .collect();
        let p = dir.join("events.jsonl");
        socialteach_types::fs::write_atomic(&p, log.as_bytes())
            .map_err(|e| ExperimentError::io(&p, e))?;
    }
    Ok(sequences)
}

/// Stage 3: Table I (each method's collected boxes against the truth), and the collected
/// datasets as COCO.
fn annotation_quality(
    run: &Run,
    lessons: &Lessons,
) -> Result<BTreeMap<String, BTreeMap<String, f64>>> {
    let Run {
        out,
        cats,
        profile,
        k,
        ..
    } = *run;
    let Lessons { seqs, taught, .. } = lessons;
    let mut annotation_map: BTreeMap<String, BTreeMap<String, f64>> = BTreeMap::new();
    let coco_cats = coco_categories(cats);
    for s in TRAIN_SCENARIOS {
        for m in METHODS {
            let mut merged = Merged {
                gt: CocoGroundTruth {
                    images: Vec::new(),
                    annotations: Vec::new(),
                    categories: coco_cats.clone(),
                },
                dt: Vec::new(),
            };
            let mut export = CocoGroundTruth {
                images: Vec::new(),
                annotations: Vec::new(),
                categories: coco_cats.clone(),
            };
            for (i, ((ss, o, mm), (r, gt))) in seqs.iter().zip(taught).enumerate() {
                if *ss != s || *mm != m {
                    continue;
                }
                // Where the frame is with `--keep-frames`.
                let rel = |id: u64| {
                    format!(
                        "../../sessions/{}/{}/{}/rgb/{id:06}.png",
                        s.name(),
                        o.name,
                        m.name()
                    )
                };
                for a in &r.annotations {
                    let id = i as u64 * 100_000 + a.frame_id;
                    merged.gt.images.push(image_entry(id, rel(a.frame_id), &k));
                    export.images.push(image_entry(id, rel(a.frame_id), &k));
                    for g in gt_boxes(gt, a.frame_id) {
                        let n = merged.gt.annotations.len() as u64 + 1;
                        merged.gt.annotations.push(CocoAnnotation {
                            id: n,
                            image_id: id,
                            category_id: cats[o.name],
                            ..g.clone()
                        });
                    }
                    let b = a.bbox.to_xywh();
                    merged.dt.push(serde_json::json!({
                        "image_id": id, "category_id": cats[o.name], "bbox": b, "score": 1.0
                    }));
                    let n = export.annotations.len() as u64 + 1;
                    export.annotations.push(CocoAnnotation {
                        id: n,
                        image_id: id,
                        category_id: cats[o.name],
                        bbox: b,
                        area: Some(b[2] * b[3]),
                        iscrowd: 0,
                    });
                }
            }
            let dir = out.join("annotation-quality").join(s.name()).join(m.name());
            let map = if merged.dt.is_empty() {
                0.0
            } else {
                profile.time(part::EVALUATE, || evaluate(&dir, &merged))?
            };
            write_json(
                &out.join("datasets")
                    .join(s.name())
                    .join(format!("{}.json", m.name())),
                &export,
            )?;
            annotation_map
                .entry(s.name().into())
                .or_default()
                .insert(m.name().into(), map);
        }
    }
    Ok(annotation_map)
}

/// Every detector's model file.
fn save_models(run: &Run, lessons: &Lessons) -> Result<()> {
    let out = run.out;
    let Lessons {
        train_jobs,
        detectors,
        ..
    } = lessons;
    let models_dir = out.join("models");
    std::fs::create_dir_all(&models_dir).map_err(|e| ExperimentError::io(&models_dir, e))?;
    for ((s, z, m), d) in train_jobs.iter().zip(detectors) {
        d.save(&out.join("models").join(format!(
            "{}-{}-{}.json",
            s.name(),
            size_name(*z),
            m.name()
        )))?;
    }
    Ok(())
}

/// The test sets' detections by every detector, their ground truth, and the proposals'
/// recall.
struct Tested {
    /// The two test scenarios.
    tests: [Scenario; 2],
    /// Every (test scenario, object).
    test_jobs: Vec<(Scenario, ObjectModel)>,
    /// Per test job: each detector's detections, the ground truth, and (frames with the
    /// object, those with a proposal on it).
    tested: Vec<(TestDetections, CocoGroundTruth, (usize, usize))>,
    /// Per test scenario and size, the share of frames with a proposal on the object.
    proposal_recall: BTreeMap<String, BTreeMap<String, f64>>,
}

/// Stage 4: the test sets (a still camera): each frame's proposals and features once, scored
/// by every detector of its object's size as it comes.
fn test_sets(run: &Run, lessons: &Lessons) -> Result<Tested> {
    let Run {
        config,
        out,
        objects,
        threads,
        profile,
        progress,
        watch,
        k,
        ..
    } = *run;
    let Lessons {
        train_jobs,
        detectors,
        ..
    } = lessons;
    let tests = [Scenario::Test, Scenario::TestShifted];
    let test_jobs: Vec<(Scenario, ObjectModel)> = tests
        .iter()
        .flat_map(|&t| objects.iter().map(move |&o| (t, o)))
        .collect();
    progress.stage("test", test_jobs.len());
    let tested: Vec<(TestDetections, CocoGroundTruth, (usize, usize))> =
        parallel(&test_jobs, threads, progress, |&(t, o)| {
            let sim = SimConfig {
                scenario: t,
                object: o,
                frames: config.test_frames(),
                seed: config.seed,
            };
            let mine: Vec<usize> = (0..train_jobs.len())
                .filter(|&j| train_jobs[j].1 == o.size)
                .collect();
            let mut props = Timed::new(
                DepthProposals::new(DepthProposalParams::default())?,
                profile,
            );
            let mut fe = Timed::new(ClassicalFeatures::new(), profile);
            let mut writer = match config.keep_frames {
                true => Some(SessionWriter::create(
                    &session_dir(out, t, o.name),
                    &format!(
                        "{} / {} (simulated, seed {})",
                        t.name(),
                        o.name,
                        config.seed
                    ),
                    Some("simulator"),
                    k,
                )?),
                false => None,
            };
            // The view shows ours' detector trained in the constrained scenario.
            let shown_det = mine.iter().copied().find(|&j| {
                train_jobs[j] == (CEILING_SCENARIO, o.size, Boxes::Method(Method::Ours))
            });
            let shown = watch.and_then(|w| {
                w.take(format!(
                    "testing on {} / {}: the detector ours trained in {}",
                    t.name(),
                    o.name,
                    CEILING_SCENARIO.name()
                ))
            });
            let mut gt = GroundTruthBuilder::new(o.name);
            let mut truth = Vec::new();
            let mut dets: TestDetections = mine.iter().map(|&j| (j, Vec::new())).collect();
            // Frames with the object in view, and those with a proposal on it (IoU >= 0.5).
            let mut recall = (0usize, 0usize);
            still_frames(&sim, profile, |f, _| {
                if let Some(w) = writer.as_mut() {
                    profile.time(part::WRITE, || {
                        w.add_frame_with_truth(
                            &f.frame,
                            Some(&f.skeletons),
                            Some(&f.truth),
                            Some(&f.mask),
                        )
                    })?;
                }
                gt.add(f);
                truth.push(serde_json::json!({
                    "id": f.frame.id, "timestamp_s": f.frame.timestamp_s, "truth": &f.truth
                }));
                let view = View::of(&f.frame);
                let boxes: Vec<BBox> = props.propose(&view)?.iter().map(|p| p.bbox).collect();
                if let Some((b, _)) = f.object {
                    recall.0 += 1;
                    recall.1 += usize::from(boxes.iter().any(|p| p.iou(&b) >= 0.5));
                }
                let mut feats = Vec::new();
                socialteach_detect::FeatureExtractor::extract(&mut fe, &view, &boxes, &mut feats)?;
                let (w, h) = (f.frame.rgb.width(), f.frame.rgb.height());
                for (j, d) in dets.iter_mut() {
                    let found = profile.time(part::SCORE, || {
                        detectors[*j].detect_features(&boxes, &feats, w, h)
                    })?;
                    if let (Some(v), true) = (&shown, shown_det == Some(*j)) {
                        v.tested(&f.frame, &f.skeletons, &found);
                    }
                    d.push((f.frame.id, found));
                }
                Ok(true)
            })?;
            let gt = gt.finish();
            if let Some(mut w) = writer {
                w.set_ground_truth(&gt)?;
                w.finish()?;
            }
            let dir = sequence_dir(out, t, o.name, None);
            let lines: String = truth.iter().map(|l| format!("{l}\n")).collect();
            std::fs::create_dir_all(&dir).map_err(|e| ExperimentError::io(&dir, e))?;
            socialteach_types::fs::write_atomic(&dir.join("truth.jsonl"), lines.as_bytes())
                .map_err(|e| ExperimentError::io(&dir, e))?;
            write_json(&dir.join("ground_truth.json"), &gt)?;
            Ok((dets, gt, recall))
        })?;
    let mut proposal_recall: BTreeMap<String, BTreeMap<String, f64>> = BTreeMap::new();
    for t in tests {
        for z in SIZES {
            let (n, hit) = test_jobs
                .iter()
                .zip(&tested)
                .filter(|((tt, o), _)| *tt == t && o.size == z)
                .fold((0, 0), |(n, h), (_, (_, _, r))| (n + r.0, h + r.1));
            if n > 0 {
                proposal_recall
                    .entry(t.name().into())
                    .or_default()
                    .insert(size_name(z).into(), 100.0 * hit as f64 / n as f64);
            }
        }
    }
    progress.done();
    Ok(Tested {
        tests,
        test_jobs,
        tested,
        proposal_recall,
    })
}

/// Every detector's mAP on each test scenario (Tables II-IV).
fn evaluate_detectors(run: &Run, lessons: &Lessons, tested: &Tested) -> Result<DetectionMap> {
    let Run {
        out,
        cats,
        threads,
        profile,
        progress,
        k,
        ..
    } = *run;
    let train_jobs = &lessons.train_jobs;
    let Tested {
        tests,
        test_jobs,
        tested,
        ..
    } = tested;
    let coco_cats = coco_categories(cats);
    let mut detection_map: DetectionMap = BTreeMap::new();
    let eval_jobs: Vec<(usize, Scenario)> = (0..train_jobs.len())
        .flat_map(|j| tests.iter().map(move |&t| (j, t)))
        .collect();
    progress.stage("evaluate", eval_jobs.len());
    let maps: Vec<f64> = parallel(&eval_jobs, threads, progress, |&(j, t)| {
        let (s, z, m) = train_jobs[j];
        let mut merged = Merged {
            gt: CocoGroundTruth {
                images: Vec::new(),
                annotations: Vec::new(),
                categories: coco_cats.clone(),
            },
            dt: Vec::new(),
        };
        for (i, ((tt, o), (dets, gt, _))) in test_jobs.iter().zip(tested).enumerate() {
            if *tt != t || o.size != z {
                continue;
            }
            let Some((_, frames)) = dets.iter().find(|(jj, _)| *jj == j) else {
                continue;
            };
            for (fid, found) in frames {
                let id = i as u64 * 100_000 + fid;
                let file = format!("../../../sessions/{}/{}/rgb/{fid:06}.png", t.name(), o.name);
                merged.gt.images.push(image_entry(id, file, &k));
                for g in gt_boxes(gt, *fid) {
                    let n = merged.gt.annotations.len() as u64 + 1;
                    merged.gt.annotations.push(CocoAnnotation {
                        id: n,
                        image_id: id,
                        category_id: cats[o.name],
                        ..g.clone()
                    });
                }
                for d in found {
                    merged.dt.push(serde_json::json!({
                        "image_id": id,
                        "category_id": cats[d.label.as_str()],
                        "bbox": d.bbox.to_xywh(),
                        "score": d.score,
                    }));
                }
            }
        }
        let dir = out.join("detection").join(t.name()).join(format!(
            "{}-{}-{}",
            s.name(),
            size_name(z),
            m.name()
        ));
        if merged.dt.is_empty() {
            write_json(&dir.join("ground_truth.json"), &merged.gt)?;
            return Ok(0.0);
        }
        profile.time(part::EVALUATE, || evaluate(&dir, &merged))
    })?;
    progress.done();
    for ((j, t), map) in eval_jobs.iter().zip(maps) {
        let (s, z, m) = train_jobs[*j];
        detection_map
            .entry(t.name().into())
            .or_default()
            .entry(s.name().into())
            .or_default()
            .entry(m.name().into())
            .or_default()
            .insert(size_name(z).into(), map);
    }
    Ok(detection_map)
}

/// The camera experiment's training data for one object: its constrained sequence seen by a
/// still camera, the frames `ids` (those ours collected) with the simulator's true boxes.
fn still_camera_data(
    config: &DemoConfig,
    o: ObjectModel,
    ids: &std::collections::BTreeSet<u64>,
    params: &DetectorParams,
    profile: &Profile,
) -> Result<ClassData> {
    let mut props = Timed::new(
        DepthProposals::new(DepthProposalParams::default())?,
        profile,
    );
    let mut fe = Timed::new(ClassicalFeatures::new(), profile);
    let mut data = ClassData::default();
    let Some(&last) = ids.last() else {
        return Ok(data);
    };
    let sim = SimConfig {
        scenario: CEILING_SCENARIO,
        object: o,
        frames: config.train_frames(),
        seed: config.seed,
    };
    still_frames(&sim, profile, |f, _| {
        if let (true, Some((b, _))) = (ids.contains(&f.frame.id), f.object) {
            let view = View::of(&f.frame);
            let mut fixed = Fixed(props.propose(&view)?);
            let mut rt = Runtime {
                proposals: &mut fixed,
                features: &mut fe,
            };
            data.append(rt.prepare(
                &[TrainImage {
                    view,
                    boxes: vec![b],
                }],
                params,
            )?);
        }
        Ok(f.frame.id < last)
    })?;
    Ok(data)
}

/// What every teaching sequence shares.
#[derive(Clone, Copy)]
struct Context<'a> {
    config: &'a DemoConfig,
    machine: &'a MachineParams,
    params: &'a DetectorParams,
    profile: &'a Profile,
    cues: &'a (dyn Fn() -> Result<SocialCues> + Sync),
    watch: Option<&'a Watch<'a>>,
}

/// One training sequence through the loop, collecting the detector's training data as it
/// goes; its truth and (with `--keep-frames`) its frames written.
fn teach_one(
    ctx: &Context<'_>,
    (s, o, m): (Scenario, ObjectModel, Method),
    thumbs: bool,
) -> Result<(Taught, Option<Vec<Thumb>>)> {
    let Context {
        config,
        machine,
        params,
        profile,
        cues,
        watch,
    } = *ctx;
    let out = &config.out;
    let frames_dir = seen_dir(out, s, o.name, m);
    if frames_dir.exists() {
        std::fs::remove_dir_all(&frames_dir).map_err(|e| ExperimentError::io(&frames_dir, e))?;
    }
    let seq_dir = sequence_dir(out, s, o.name, Some(m));
    let mut scene = SimScene::create(
        &SimConfig {
            scenario: s,
            object: o,
            frames: config.train_frames(),
            seed: config.seed,
        },
        config.keep_frames.then_some(frames_dir.as_path()),
        &seq_dir.join("truth.jsonl"),
        &format!(
            "{} / {} as seen by {} (simulated, seed {})",
            s.name(),
            o.name,
            m.name(),
            config.seed
        ),
        profile,
    )?;
    let mut cues = cues()?;
    // The teacher knows which hand holds the object, to answer "is it in your left hand?".
    let holding = scene.holding_hand().parse::<Hand>().ok();
    let mut teacher = ScriptedTeacher::new(o.name, 0.5).holding(holding);
    let mut learner = Collector {
        props: Timed::new(
            DepthProposals::new(DepthProposalParams::default())?,
            profile,
        ),
        features: Timed::new(ClassicalFeatures::new(), profile),
        params,
        data: ClassData::default(),
        truth: (s == CEILING_SCENARIO && m == Method::Ours)
            .then(|| (scene.object_box(), ClassData::default())),
        thumbs: thumbs.then(Vec::new),
        secs: 0.0,
    };
    let shown = watch.and_then(|w| {
        w.take(format!(
            "teaching: {} / {} / {} (seed {})",
            s.name(),
            o.name,
            m.name(),
            config.seed
        ))
    });
    let r = teach_in_each(
        &mut scene,
        &mut cues,
        m,
        *machine,
        &mut teacher,
        &mut learner,
        &mut |st| {
            if let Some(v) = &shown {
                v.stepped(&st);
            }
        },
    )?;
    drop(shown);
    profile.add(part::LOOP, (r.compute_s - learner.secs).max(0.0));
    let gt = scene.finish()?;
    write_json(&seq_dir.join("ground_truth.json"), &gt)?;
    Ok((
        Taught {
            result: r,
            data: learner.data,
            truth: learner.truth.map(|t| t.1),
            gt,
        },
        learner.thumbs,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_and_bad_ones_say_why() {
        let z = DemoSizes::parse("100, 60,40").unwrap();
        assert_eq!((z.sequence, z.collect, z.test), (100, 60, 40));
        for (bad, why) in [
            ("100,60", "three numbers"),
            ("100,x,40", "SEQUENCE,COLLECT,TEST"),
            ("50,60,10", "COLLECT at most SEQUENCE"),
            ("0,0,1", "at least 1"),
        ] {
            let e = DemoSizes::parse(bad).unwrap_err();
            assert!(e.contains(why), "{bad}: {e}");
        }
        let mut c = DemoConfig {
            out: "x".into(),
            quick: false,
            seed: 0,
            threads: 1,
            mutual_gaze_model: None,
            hand_selection_model: None,
            reaction_delay_s: 0.0,
            gaze_aversion_s: None,
            keep_frames: false,
            sizes: None,
            still_ceiling: false,
        };
        assert_eq!(
            (c.train_frames(), c.target_frames(), c.test_frames()),
            (300, 250, 100)
        );
        c.quick = true;
        assert_eq!(
            (c.train_frames(), c.target_frames(), c.test_frames()),
            (70, 35, 16)
        );
        c.sizes = Some(z);
        assert_eq!(
            (c.train_frames(), c.target_frames(), c.test_frames()),
            (100, 60, 40)
        );
    }
}
