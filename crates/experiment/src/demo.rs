//! `socialteach demo`: the paper's experiment on the simulator, end to end.
//!
//! 1. Simulate the three training scenarios (every object) and the two test sets.
//! 2. Enrol the teacher from the constrained sequences (the teacher alone).
//! 3. Run every training sequence through the loop twice: with ours (hand selection + the
//!    hand-seeded extractor) and with the distance-based baseline (the closest blob).
//! 4. Table I: annotation mAP@0.5 of each method per scenario, against the simulator's truth.
//! 5. Train one detector per (scenario, method, object size) from the collected annotations and
//!    test it on `test` and `test-shifted`: Tables II-IV.
//! 6. Write the report (Markdown, HTML, PNG plots, example frames), the traces, the event logs
//!    and the COCO exports.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use serde::{Deserialize, Serialize};
use socialteach_detect::detector::{ClassData, Runtime};
use socialteach_detect::features::ClassicalFeatures;
use socialteach_detect::proposals::{DepthProposalParams, DepthProposals, Proposal};
use socialteach_detect::{DetectorParams, OnlineDetector, ProposalSource, TrainImage, View};
use socialteach_formats::coco::{CocoAnnotation, CocoCategory, CocoGroundTruth, CocoImage};
use socialteach_formats::session::Session;
use socialteach_sim::objects::{ObjectModel, Size, OBJECTS};
use socialteach_sim::{simulate, Scenario, SimConfig};
use socialteach_social::{
    CueKind, EyeContactParams, HandSelector, MutualGaze, RecognizerParams, SocialCues,
    TeacherRecognizer,
};
use socialteach_types::{BBox, Hand, Label};

use crate::sim_scene::SimScene;
use crate::{ExperimentError, Result};
use socialteach_pipeline::machine::MachineParams;
use socialteach_pipeline::teach::{teach_in, Method, ScriptedTeacher, TeachResult};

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
    fn train_frames(&self) -> usize {
        if self.quick {
            70
        } else {
            100
        }
    }
    fn test_frames(&self) -> usize {
        if self.quick {
            16
        } else {
            40
        }
    }
    fn target_frames(&self) -> usize {
        if self.quick {
            35
        } else {
            60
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

/// A test sequence (seen by a still camera).
/// Enrols "teacher" through the loop (the state machine in `enrolling`, the stepper handing
/// it each frame's face) over the `test` sequences played one after the other; the recogniser
/// and the machine's trace.
fn enrol_on_line(
    out: &Path,
    objects: &[ObjectModel],
    recognizer: TeacherRecognizer,
    gaze_model: &socialteach_social::CueModel,
    hand_model: &socialteach_social::CueModel,
    machine: MachineParams,
) -> Result<(
    TeacherRecognizer,
    Vec<socialteach_pipeline::machine::Transition>,
)> {
    use socialteach_pipeline::machine::{Command, Speaker, Utterance};
    use socialteach_pipeline::teach::{FrameSource, NoLearner, Stepper};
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
    'enrol: for o in objects {
        let s = Session::open(&session_dir(out, Scenario::Test, o.name))?;
        let mut last = 0.0;
        for i in 0..s.len() {
            let (mut frame, skeletons, faces) = FrameSource::frame(&s, i)?;
            let dt = frame.timestamp_s - last;
            last = frame.timestamp_s;
            frame.timestamp_s += offset;
            stepper.step(
                &mut cues,
                &frame,
                &skeletons,
                &faces,
                said.take().as_ref(),
                &mut NoLearner,
            )?;
            if cues.recognizer.is_enrolled("teacher") {
                break 'enrol;
            }
            if i + 1 == s.len() {
                offset += last + dt.max(0.0);
            }
        }
    }
    if !cues.recognizer.is_enrolled("teacher") {
        return Err(ExperimentError::TooFewFaces);
    }
    Ok((cues.recognizer, stepper.machine().trace().to_vec()))
}

fn session_dir(out: &Path, s: Scenario, object: &str) -> PathBuf {
    out.join("sessions").join(s.name()).join(object)
}

/// A training sequence as the robot running `m` saw it (its camera followed its gaze).
fn seen_dir(out: &Path, s: Scenario, object: &str, m: Method) -> PathBuf {
    session_dir(out, s, object).join(m.name())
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
    let text = serde_json::to_string(v).map_err(|e| ExperimentError::io(path, e))?;
    std::fs::write(path, text).map_err(|e| ExperimentError::io(path, e))
}

fn evaluate(dir: &Path, m: &Merged) -> Result<f64> {
    let gt = dir.join("ground_truth.json");
    let dt = dir.join("detections.json");
    write_json(&gt, &m.gt)?;
    write_json(&dt, &m.dt)?;
    Ok(100.0 * socialteach_eval::evaluate_files(&gt, &dt)?.map50)
}

fn image_entry(id: u64, file: String, s: &Session) -> CocoImage {
    CocoImage {
        id,
        file_name: file,
        width: s.manifest.intrinsics.width,
        height: s.manifest.intrinsics.height,
    }
}

/// The ground truth of frame `index` of session `s` (its COCO annotations), re-keyed.
fn gt_boxes(gt: &CocoGroundTruth, frame_id: u64) -> Vec<&CocoAnnotation> {
    gt.annotations
        .iter()
        .filter(|a| a.image_id == frame_id)
        .collect()
}

/// Runs the whole experiment into `config.out`: simulation, enrolment, the teaching loops,
/// Table I, the detectors and Tables II-IV.
pub fn run(config: &DemoConfig, progress: &dyn Progress) -> Result<DemoResults> {
    let out = &config.out;
    std::fs::create_dir_all(out).map_err(|e| ExperimentError::io(out, e))?;
    let objects = config.objects();
    let cats = category_ids(&objects);
    let mut timings = BTreeMap::new();
    let threads = config.threads.max(1);

    // 1. Simulation of the test sets (a still camera; the training sequences are simulated
    //    with the loop, in 3).
    let clock = std::time::Instant::now();
    let mut sims: Vec<(Scenario, ObjectModel, usize)> = Vec::new();
    for s in [Scenario::Test, Scenario::TestShifted] {
        for o in &objects {
            sims.push((s, *o, config.test_frames()));
        }
    }
    progress.stage("simulate", sims.len());
    parallel(&sims, threads, progress, |(s, o, frames)| {
        let dir = session_dir(out, *s, o.name);
        if dir.join("manifest.json").is_file() {
            return Ok(());
        }
        simulate(
            &SimConfig {
                scenario: *s,
                object: *o,
                frames: *frames,
                seed: config.seed,
            },
            &dir,
            &mut |_| {},
        )?;
        Ok(())
    })?;
    progress.done();
    timings.insert("simulate".into(), clock.elapsed().as_secs_f64());

    // 2. Social cues, enrolment from the constrained sequences.
    let clock = std::time::Instant::now();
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
        out,
        &objects,
        recognizer,
        &gaze_model,
        &hand_model,
        // The simulated teacher stands there as long as it takes.
        MachineParams {
            enrol_timeout_s: 600.0,
            ..MachineParams::default()
        },
    )?;
    let recognizer = enrolment.0;
    write_json(
        &out.join("sequences").join("enrolment-trace.json"),
        &enrolment.1,
    )?;
    timings.insert("enrol".into(), clock.elapsed().as_secs_f64());

    // 3. The loop on every training sequence, both methods, each in its own simulation: the
    //    camera follows that robot's gaze, so the two robots see different frames.
    let clock = std::time::Instant::now();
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
    progress.stage("teach", seqs.len());
    let results: Vec<TeachResult> = parallel(&seqs, threads, progress, |(s, o, m)| {
        let dir = seen_dir(out, *s, o.name, *m);
        if dir.exists() {
            std::fs::remove_dir_all(&dir).map_err(|e| ExperimentError::io(&dir, e))?;
        }
        let mut scene = SimScene::create(
            &SimConfig {
                scenario: *s,
                object: *o,
                frames: config.train_frames(),
                seed: config.seed,
            },
            &dir,
            &format!(
                "{} / {} as seen by {} (simulated, seed {})",
                s.name(),
                o.name,
                m.name(),
                config.seed
            ),
        )?;
        let mut cues = SocialCues::new(
            Some("teacher".into()),
            recognizer.clone(),
            MutualGaze::new(gaze_model.clone(), EyeContactParams::default())?,
            HandSelector::new(hand_model.clone())?,
        )?;
        // The teacher knows which hand holds the object, to answer "is it in your left hand?".
        let holding = scene.holding_hand().parse::<Hand>().ok();
        let mut teacher = ScriptedTeacher::new(o.name, 0.5).holding(holding);
        let r = teach_in(&mut scene, &mut cues, *m, machine, &mut teacher)?;
        scene.finish()?;
        Ok(r)
    })?;
    progress.done();
    timings.insert("teach".into(), clock.elapsed().as_secs_f64());
    let mut sequences = Vec::new();
    for ((s, o, m), r) in seqs.iter().zip(&results) {
        sequences.push(SequenceSummary {
            scenario: s.name().into(),
            object: o.name.into(),
            method: m.name().into(),
            engaged_at_s: r.engaged_at_s,
            acquiring_from_s: r.acquiring_from_s,
            annotations: r.annotations.len(),
            rejected: r.rejected.clone(),
        });
        let dir = out
            .join("sequences")
            .join(s.name())
            .join(o.name)
            .join(m.name());
        write_json(&dir.join("trace.json"), &r.trace)?;
        let log: String = r
            .events
            .iter()
            .filter_map(|e| serde_json::to_string(e).ok())
            .map(|l| l + "\n")
            .collect();
        std::fs::write(dir.join("events.jsonl"), log).map_err(|e| ExperimentError::io(&dir, e))?;
    }

    // 4. Table I, and the collected datasets as COCO.
    let clock = std::time::Instant::now();
    let mut annotation_map: BTreeMap<String, BTreeMap<String, f64>> = BTreeMap::new();
    let coco_cats: Vec<CocoCategory> = cats
        .iter()
        .map(|(n, &id)| CocoCategory {
            id,
            name: n.clone(),
        })
        .collect();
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
            for (k, ((ss, o, mm), r)) in seqs.iter().zip(&results).enumerate() {
                if *ss != s || *mm != m {
                    continue;
                }
                let dir = seen_dir(out, s, o.name, m);
                let session = Session::open(&dir)?;
                let Some(gt) = session.read_ground_truth()? else {
                    return Err(ExperimentError::NoGroundTruth { session: dir });
                };
                let rel =
                    |f: &str| format!("../../sessions/{}/{}/{}/{f}", s.name(), o.name, m.name());
                for a in &r.annotations {
                    let id = k as u64 * 100_000 + a.frame_id;
                    let file = rel(&session.manifest.frames[a.frame_index].rgb);
                    merged
                        .gt
                        .images
                        .push(image_entry(id, file.clone(), &session));
                    export.images.push(image_entry(id, file, &session));
                    for g in gt_boxes(&gt, a.frame_id) {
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
                evaluate(&dir, &merged)?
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
    timings.insert("annotation quality".into(), clock.elapsed().as_secs_f64());

    // 5. Detection: proposals once per frame, features per (method, frame), one detector per
    //    (scenario, method, size), tested on both test sets.
    let clock = std::time::Instant::now();
    let params = DetectorParams::default();
    let mut train_jobs: Vec<(Scenario, Size, Method)> = Vec::new();
    for s in TRAIN_SCENARIOS {
        for z in SIZES {
            if objects.iter().any(|o| o.size == z) {
                for m in METHODS {
                    train_jobs.push((s, z, m));
                }
            }
        }
    }
    progress.stage("train detectors", train_jobs.len());
    let detectors: Vec<(OnlineDetector, f64)> =
        parallel(&train_jobs, threads, progress, |(s, z, m)| {
            let mut fe = ClassicalFeatures::new();
            let mut det = OnlineDetector::new(params.clone(), &fe)?;
            let mut props = DepthProposals::new(DepthProposalParams::default())?;
            let mut secs = 0.0;
            for ((ss, o, mm), r) in seqs.iter().zip(&results) {
                if ss != s || mm != m || o.size != *z || r.annotations.is_empty() {
                    continue;
                }
                let session = Session::open(&seen_dir(out, *s, o.name, *m))?;
                let mut data = ClassData::default();
                for a in &r.annotations {
                    let f = session.read_frame(a.frame_index)?;
                    let view = View::of(&f);
                    let mut rt = Runtime {
                        proposals: &mut props,
                        features: &mut fe,
                    };
                    data.append(rt.prepare(
                        &[TrainImage {
                            view,
                            boxes: vec![a.bbox],
                        }],
                        &params,
                    )?);
                }
                let label = Label::new(o.name)?;
                secs += det.add_class(&label, &data)?.train_s;
            }
            Ok((det, secs))
        })?;
    progress.done();
    timings.insert("train detectors".into(), clock.elapsed().as_secs_f64());
    timings.insert(
        "train detectors (FALKON + RLS only)".into(),
        detectors.iter().map(|d| d.1).sum(),
    );
    let models_dir = out.join("models");
    std::fs::create_dir_all(&models_dir).map_err(|e| ExperimentError::io(&models_dir, e))?;
    for ((s, z, m), (d, _)) in train_jobs.iter().zip(&detectors) {
        d.save(&out.join("models").join(format!(
            "{}-{}-{}.json",
            s.name(),
            size_name(*z),
            m.name()
        )))?;
    }

    let clock = std::time::Instant::now();
    let tests = [Scenario::Test, Scenario::TestShifted];
    let test_jobs: Vec<(Scenario, ObjectModel)> = tests
        .iter()
        .flat_map(|&t| objects.iter().map(move |&o| (t, o)))
        .collect();
    progress.stage("test", test_jobs.len());
    // Per test session: per frame (id, boxes, features).
    type FrameFeats = (u64, Vec<BBox>, Vec<f64>);
    let test_feats: Vec<Vec<FrameFeats>> = parallel(&test_jobs, threads, progress, |(t, o)| {
        let session = Session::open(&session_dir(out, *t, o.name))?;
        let mut props = DepthProposals::new(DepthProposalParams::default())?;
        let mut fe = ClassicalFeatures::new();
        let mut v = Vec::new();
        for i in 0..session.len() {
            let f = session.read_frame(i)?;
            let view = View {
                rgb: &f.rgb,
                depth: Some(&f.depth),
                intrinsics: &f.intrinsics,
            };
            let ps: Vec<Proposal> = props.propose(&view)?;
            let boxes: Vec<BBox> = ps.iter().map(|p| p.bbox).collect();
            let mut feats = Vec::new();
            socialteach_detect::FeatureExtractor::extract(&mut fe, &view, &boxes, &mut feats)?;
            v.push((f.id, boxes, feats));
        }
        Ok(v)
    })?;
    progress.done();
    timings.insert("test features".into(), clock.elapsed().as_secs_f64());

    let clock = std::time::Instant::now();
    let mut detection_map: DetectionMap = BTreeMap::new();
    let eval_jobs: Vec<(usize, Scenario)> = (0..train_jobs.len())
        .flat_map(|j| tests.iter().map(move |&t| (j, t)))
        .collect();
    progress.stage("evaluate", eval_jobs.len());
    let maps: Vec<f64> = parallel(&eval_jobs, threads, progress, |(j, t)| {
        let (s, z, m) = train_jobs[*j];
        let det = &detectors[*j].0;
        let mut merged = Merged {
            gt: CocoGroundTruth {
                images: Vec::new(),
                annotations: Vec::new(),
                categories: coco_cats.clone(),
            },
            dt: Vec::new(),
        };
        for (k, ((tt, o), frames)) in test_jobs.iter().zip(&test_feats).enumerate() {
            if tt != t || o.size != z {
                continue;
            }
            let dir = session_dir(out, *t, o.name);
            let session = Session::open(&dir)?;
            let Some(gt) = session.read_ground_truth()? else {
                return Err(ExperimentError::NoGroundTruth { session: dir });
            };
            let (w, h) = (
                session.manifest.intrinsics.width,
                session.manifest.intrinsics.height,
            );
            for (idx, (fid, boxes, feats)) in frames.iter().enumerate() {
                let id = k as u64 * 100_000 + fid;
                merged.gt.images.push(image_entry(
                    id,
                    session.manifest.frames[idx].rgb.clone(),
                    &session,
                ));
                for g in gt_boxes(&gt, *fid) {
                    let n = merged.gt.annotations.len() as u64 + 1;
                    merged.gt.annotations.push(CocoAnnotation {
                        id: n,
                        image_id: id,
                        category_id: cats[o.name],
                        ..g.clone()
                    });
                }
                for d in det.detect_features(boxes, feats, w, h)? {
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
        evaluate(&dir, &merged)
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
    timings.insert("detect + evaluate".into(), clock.elapsed().as_secs_f64());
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
    };
    write_json(&out.join("results.json"), &res)?;
    Ok(res)
}
