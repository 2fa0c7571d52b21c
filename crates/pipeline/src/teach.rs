//! One teaching sequence through the whole loop: frames -> social cues -> state machine ->
//! annotation (hand-seeded or distance-based) -> quality filter; the collected annotations go
//! to the detector afterwards. Every cue and action is logged with a millisecond timestamp.

use serde::{Deserialize, Serialize};
use socialteach_annotate::distance::{DispBlobber, DispBlobberParams};
use socialteach_annotate::hand::{extract, HandParams};
use socialteach_annotate::quality::{Implausible, QualityFilter, QualityParams};
use socialteach_social::SocialCues;
use socialteach_types::skeleton::body;
use socialteach_types::{Frame, Hand, Skeleton};

use crate::gaze_ctrl::{GazeController, GazeParams};
use crate::machine::{
    Action, Command, EnrolProgress, Machine, MachineParams, Question, Speaker, State, Transition,
    Utterance,
};
use crate::Result;

/// How the robot segments the shown object.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// The paper's: the object in the hand the teacher looks at.
    Ours,
    /// The baseline: the closest depth blob (dispBlobber).
    Distance,
}

impl std::str::FromStr for Method {
    type Err = String;

    /// `ours`, or `distance` (`distance-based`) for the baseline.
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "ours" => Ok(Method::Ours),
            "distance" | "distance-based" => Ok(Method::Distance),
            m => Err(format!("--method {m}: expected ours or distance")),
        }
    }
}

impl Method {
    /// The method's name in reports.
    pub fn name(self) -> &'static str {
        match self {
            Method::Ours => "ours",
            Method::Distance => "distance-based",
        }
    }
}

/// Why a frame's annotation was not kept.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Rejected {
    /// The teacher was not found.
    NoTeacher,
    /// No object was segmented.
    NoSegment,
    /// The quality filter found the mask implausible ([`socialteach_annotate::quality`]).
    #[serde(untagged)]
    Implausible(Implausible),
}

/// One line of the event log.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LogEvent {
    /// When, milliseconds.
    pub t_ms: i64,
    /// The frame's id.
    pub frame: u64,
    /// What happened (`cues`, `action`, `annotation`, ...).
    pub kind: String,
    /// Its details.
    pub detail: serde_json::Value,
}

/// A collected annotation: the loop's `annotations.json` holds them (the file's type lives
/// with the other file formats).
pub use socialteach_formats::annotations::Annotation;

/// What one teaching sequence gave.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TeachResult {
    /// How the object was segmented.
    pub method: Method,
    /// The object taught.
    pub label: String,
    /// Frames in the sequence.
    pub frames: usize,
    /// When the robot engaged, seconds.
    pub engaged_at_s: Option<f64>,
    /// When the teacher first spoke, seconds.
    pub command_at_s: Option<f64>,
    /// When collecting began, seconds.
    pub acquiring_from_s: Option<f64>,
    /// The annotations kept.
    pub annotations: Vec<Annotation>,
    /// Frames not annotated, by reason.
    pub rejected: std::collections::BTreeMap<String, usize>,
    /// The machine's trace.
    pub trace: Vec<Transition>,
    /// The event log.
    pub events: Vec<LogEvent>,
    /// Seconds spent in cues, machine and annotation (not reading frames).
    pub compute_s: f64,
}

/// A scripted teacher for recorded sessions: says "this is the X" `delay_s` after the robot
/// engages, and answers the robot's confirmation questions `delay_s` after they are asked:
/// "yes" to "did you say the X?", and to "is the X in your left hand?" "yes" or "no" from
/// the hand that really holds it (`holding`; no answer when it is not known).
#[derive(Clone, Debug)]
pub struct ScriptedTeacher {
    /// The object they show.
    pub label: String,
    /// How long they take to answer, seconds.
    pub delay_s: f64,
    /// The hand that holds the object, if known.
    pub holding: Option<Hand>,
    due: Option<f64>,
    answer: Option<(f64, Command)>,
    /// When the last question answered was asked (each is answered once).
    answered: Option<f64>,
}

impl ScriptedTeacher {
    /// A teacher showing `label`, answering after `delay_s`.
    pub fn new(label: &str, delay_s: f64) -> Self {
        Self {
            label: label.into(),
            delay_s,
            holding: None,
            due: None,
            answer: None,
            answered: None,
        }
    }

    /// The teacher knows which hand holds the object (to answer the robot's question).
    pub fn holding(mut self, hand: Option<Hand>) -> Self {
        self.holding = hand;
        self
    }

    /// Hears the robot: a greeting (looking at the teacher) schedules the teacher's words.
    pub fn hear(&mut self, t: f64, actions: &[Action]) {
        if actions.iter().any(|a| matches!(a, Action::LookAtTeacher)) {
            self.due = Some(t + self.delay_s);
        }
    }

    /// Sees the robot's state: a new confirmation question schedules the answer.
    pub fn see(&mut self, t: f64, state: &State) {
        let State::Confirming { question, since_s } = state else {
            return;
        };
        if self.answered == Some(*since_s) {
            return;
        }
        let answer = match question {
            Question::Label { .. } => Some(Command::Yes),
            Question::Hand { hand, .. } => self.holding.map(|h| {
                if h == *hand {
                    Command::Yes
                } else {
                    Command::No
                }
            }),
        };
        if let Some(a) = answer {
            self.answered = Some(*since_s);
            self.answer = Some((t + self.delay_s, a));
        }
    }

    /// What the teacher says at `t`, if anything.
    pub fn speak(&mut self, t: f64) -> Option<Utterance> {
        if let Some((due, a)) = &self.answer {
            if t >= *due {
                let a = a.clone();
                self.answer = None;
                return Some(Utterance::sure(a, Speaker::Teacher));
            }
        }
        match self.due {
            Some(d) if t >= d => {
                self.due = None;
                Some(Utterance::sure(
                    Command::ThisIs(self.label.clone()),
                    Speaker::Teacher,
                ))
            }
            _ => None,
        }
    }
}

/// A frame, its skeletons and the face embedding of each skeleton (`None`: face not seen).
pub type FrameData = (Frame, Vec<Skeleton>, Vec<Option<Vec<f32>>>);

/// The frames of a sequence with their skeletons and face embeddings.
pub trait FrameSource {
    /// Frames in the sequence.
    fn len(&self) -> usize;
    /// Whether there are none.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Frame `i` with its people.
    fn frame(&self, i: usize) -> Result<FrameData>;
}

impl FrameSource for socialteach_formats::session::Session {
    fn len(&self) -> usize {
        socialteach_formats::session::Session::len(self)
    }

    fn frame(&self, i: usize) -> Result<FrameData> {
        let f = self.read_frame(i)?;
        let sk = self.read_skeletons(i)?;
        // Embeddings from a faces file (`socialteach perceive --session`), else the simulator's
        // truth file.
        let Some(faces) = socialteach_social::session::frame_faces(self, i, sk.len())? else {
            return Err(socialteach_social::SocialError::NoFaces {
                session: self.root().to_path_buf(),
                frame: i,
            }
            .into());
        };
        Ok((f, sk, faces))
    }
}

/// A sequence the robot takes part in: each frame is seen with the robot's gaze at that
/// frame's time, and the scene hears what the teacher said. A recorded sequence ignores both
/// ([`Recorded`]); the simulator turns its camera and its teacher reacts.
pub trait Scene {
    /// Frames in the sequence.
    fn len(&self) -> usize;
    /// Whether there are none.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Frame `i`. `gaze(t)`: where the robot looks at time `t` (azimuth and elevation,
    /// degrees, the gaze controller's convention). `said`: what the teacher said on the frame
    /// before.
    fn frame(
        &mut self,
        i: usize,
        gaze: &dyn Fn(f64) -> (f64, f64),
        said: Option<&Command>,
    ) -> Result<FrameData>;
}

/// A recorded sequence as a [`Scene`]: its frames are what they are.
pub struct Recorded<'a>(pub &'a dyn FrameSource);

impl std::fmt::Debug for Recorded<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Recorded({} frames)", self.0.len())
    }
}

impl Scene for Recorded<'_> {
    fn len(&self) -> usize {
        self.0.len()
    }

    fn frame(
        &mut self,
        i: usize,
        _: &dyn Fn(f64) -> (f64, f64),
        _: Option<&Command>,
    ) -> Result<FrameData> {
        self.0.frame(i)
    }
}

/// Where the robot looks: a pixel with its depth, and the iKinGazeCtrl `angles:i` bottle the
/// gaze controller made of it.
#[derive(Clone, Debug, PartialEq)]
pub struct GazeTarget {
    /// Pixel column.
    pub u: f64,
    /// Pixel row.
    pub v: f64,
    /// Depth, metres.
    pub z_m: f64,
    /// The `angles:i` bottle.
    pub angles: socialteach_yarp::Value,
}

/// What one frame produced.
#[derive(Clone, Debug, Default)]
pub struct StepOut {
    /// Every action the machine took, in order: first the frame's own step, then those that
    /// followed `Collect` / `Train`.
    pub actions: Vec<Action>,
    /// How many of `actions` came from the frame's own step.
    pub first: usize,
    /// Where the robot looked.
    pub gaze: Vec<GazeTarget>,
    /// The frame's annotation, if it was collected and passed.
    pub annotation: Option<Annotation>,
    /// Why a collected frame gave none.
    pub rejected: Option<Rejected>,
    /// The frame's events.
    pub events: Vec<LogEvent>,
    /// A teacher was enrolled or forgotten: the teachers file is out of date.
    pub teachers_changed: bool,
    /// The frame's social cues (the teacher, their eye contact, the hand).
    pub cues: Option<socialteach_social::FrameCues>,
}

impl StepOut {
    /// What the robot said on the frame, in order.
    pub fn said(&self) -> Vec<&str> {
        self.actions
            .iter()
            .filter_map(|a| match a {
                Action::Say { text } => Some(text.as_str()),
                _ => None,
            })
            .collect()
    }
}

/// What learns from the loop's annotations: features of each accepted frame, then a class
/// on `Action::Train`.
pub trait Learner {
    /// An annotation passed the filter: learn from its frame.
    fn collected(&mut self, frame: &Frame, annotation: &Annotation) -> Result<()>;
    /// Train class `label` on what was collected.
    fn train(&mut self, label: &str) -> Result<()>;
}

/// Learns nothing (recorded sequences train afterwards, from all annotations at once).
#[derive(Clone, Copy, Debug, Default)]
pub struct NoLearner;

impl Learner for NoLearner {
    fn collected(&mut self, _: &Frame, _: &Annotation) -> Result<()> {
        Ok(())
    }
    fn train(&mut self, _: &str) -> Result<()> {
        Ok(())
    }
}

/// The per-frame loop of one teaching session: cues -> machine -> annotation -> quality
/// filter -> gaze. Used by [`teach`] on recorded sequences and by the live YARP loop.
#[derive(Debug)]
pub struct Stepper {
    machine: Machine,
    blobber: DispBlobber,
    hand_params: HandParams,
    quality: QualityFilter,
    gaze: GazeController,
    last_t: Option<f64>,
    frames: usize,
}

impl Stepper {
    /// A stepper for `method` (hand selection only for ours).
    pub fn new(method: Method, machine_params: MachineParams) -> Self {
        Self {
            machine: Machine::new(MachineParams {
                select_hand: method == Method::Ours,
                ..machine_params
            }),
            blobber: DispBlobber::new(DispBlobberParams::default()),
            hand_params: HandParams::default(),
            quality: QualityFilter::new(QualityParams::default()),
            gaze: GazeController::new(GazeParams::default()),
            last_t: None,
            frames: 0,
        }
    }

    /// The state machine.
    pub fn machine(&self) -> &Machine {
        &self.machine
    }

    /// Where the gaze will be at time `t` (azimuth, elevation in degrees) if no new target
    /// comes before: the controller's dynamics run on from the last frame.
    pub fn gaze_at(&self, t: f64) -> (f64, f64) {
        let mut g = self.gaze.clone();
        if let Some(l) = self.last_t {
            g.advance((t - l).max(0.0));
        }
        g.state.gaze()
    }

    /// Frames stepped so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// One frame. The learner hears of every accepted annotation and trains on
    /// `Action::Train`; the machine goes on when it returns.
    pub fn step(
        &mut self,
        cues: &mut SocialCues,
        frame: &Frame,
        skeletons: &[Skeleton],
        faces: &[Option<Vec<f32>>],
        said: Option<&Utterance>,
        learner: &mut dyn Learner,
    ) -> Result<StepOut> {
        let index = self.frames;
        self.frames += 1;
        let mut out = StepOut::default();
        let t = frame.timestamp_s;
        let ms = (t * 1000.0).round() as i64;
        let events = &mut out.events;
        let mut log = |kind: &str, detail: serde_json::Value| {
            events.push(LogEvent {
                t_ms: ms,
                frame: frame.id,
                kind: kind.into(),
                detail,
            })
        };
        if let Some(l) = self.last_t {
            self.gaze.advance(t - l);
        }
        self.last_t = Some(t);
        let refs: Vec<Option<&[f32]>> = faces.iter().map(|f| f.as_deref()).collect();
        // While enrolling, the newcomer is looked for even with a teacher in view.
        cues.watch = if matches!(self.machine.state(), State::Enrolling { .. }) {
            socialteach_social::StrangerWatch::Always
        } else {
            socialteach_social::StrangerWatch::WhenNoTeacher
        };
        let c = cues.step(t, skeletons, &refs)?;
        let mut detail = serde_json::json!({
            "people": skeletons.len(),
            "teacher": c.teacher,
            "eye_contact": c.gaze.eye_contact,
            "eye_contact_event": c.gaze.event,
            "hand": c.hand,
        });
        if c.ambiguous {
            detail["ambiguous_faces"] = serde_json::Value::Bool(true);
        }
        log("cues", detail);
        out.cues = Some(c.clone());
        if let Some(u) = said {
            log("speech", serde_json::to_value(u).unwrap_or_default());
        }
        let mut actions = self.machine.step(&c, said);
        out.first = actions.len();
        let teacher_sk = c.teacher.and_then(|o| skeletons.get(o.skeleton));
        let mut k = 0;
        while k < actions.len() {
            let a = actions[k].clone();
            k += 1;
            log("action", serde_json::to_value(&a).unwrap_or_default());
            match a {
                Action::LookAtTeacher => {
                    if let Some((nose, (u, v))) = teacher_sk.and_then(upper_body) {
                        let z = frame
                            .depth
                            .get_m(nose.x as u32, nose.y as u32)
                            .unwrap_or(0.0);
                        if z > 0.0 {
                            let z = f64::from(z);
                            if let Some(b) = self.gaze.look_at(&frame.intrinsics, u, v, z) {
                                log(
                                    "gaze",
                                    serde_json::json!({"angles:i": socialteach_yarp::to_text(std::slice::from_ref(&b))}),
                                );
                                out.gaze.push(GazeTarget {
                                    u,
                                    v,
                                    z_m: z,
                                    angles: b,
                                });
                            }
                        }
                    }
                }
                Action::Collect { label, hand } => {
                    let seg = match (hand, teacher_sk) {
                        (Some(h), Some(sk)) => extract(
                            &frame.intrinsics,
                            &frame.rgb,
                            &frame.depth,
                            sk,
                            h,
                            &self.hand_params,
                        )
                        .ok()
                        .map(|e| (e.bbox, e.mask))
                        .ok_or(Rejected::NoSegment),
                        (Some(_), None) => Err(Rejected::NoTeacher),
                        (None, _) => self
                            .blobber
                            .run(&frame.depth)
                            .map(|b| (b.bbox, b.mask))
                            .ok_or(Rejected::NoSegment),
                    };
                    let verdict = seg.and_then(|(b, mask)| {
                        self.quality
                            .check(&frame.intrinsics, &frame.depth, &b, &mask, t)
                            .map(|_| b)
                            .map_err(Rejected::Implausible)
                    });
                    match verdict {
                        Ok(b) => {
                            let (cx, cy) = b.centre();
                            let z = frame.depth.get_m(cx as u32, cy as u32).unwrap_or(0.0);
                            if z > 0.0 {
                                if let Some(bt) =
                                    self.gaze.look_at(&frame.intrinsics, cx, cy, f64::from(z))
                                {
                                    log(
                                        "gaze",
                                        serde_json::json!({"angles:i": socialteach_yarp::to_text(std::slice::from_ref(&bt))}),
                                    );
                                    out.gaze.push(GazeTarget {
                                        u: cx,
                                        v: cy,
                                        z_m: f64::from(z),
                                        angles: bt,
                                    });
                                }
                            }
                            log("annotation", serde_json::json!({"bbox_xywh": b.to_xywh()}));
                            let a = Annotation {
                                frame_index: index,
                                frame_id: frame.id,
                                label,
                                bbox: b,
                            };
                            learner.collected(frame, &a)?;
                            out.annotation = Some(a);
                            actions.extend(self.machine.collected(t, true));
                        }
                        Err(why) => {
                            out.rejected = Some(why);
                            actions.extend(self.machine.collected(t, false));
                        }
                    }
                }
                Action::Train { label } => {
                    learner.train(&label)?;
                    actions.extend(self.machine.trained(t));
                }
                Action::EnrolFace { name } => {
                    if cues.recognizer.is_enrolled(&name) {
                        actions.extend(self.machine.enrol_progress(t, EnrolProgress::AlreadyKnown));
                    } else if let Some((i, face)) = enrol_target(&c, faces) {
                        if let Some(r) = cues.recognizer.add_sample(&name, face)? {
                            log(
                                "enrol_round",
                                serde_json::json!({ "skeleton": i, "round": r }),
                            );
                            out.teachers_changed |= r.enrolled;
                            actions.extend(self.machine.enrol_progress(
                                t,
                                EnrolProgress::Round {
                                    validation_accuracy: r.validation_accuracy,
                                    enrolled: r.enrolled,
                                },
                            ));
                        }
                    }
                }
                Action::AbandonEnrolment { name } if !cues.recognizer.is_enrolled(&name) => {
                    cues.recognizer.forget(&name);
                }
                Action::ForgetTeacher { name } => {
                    if cues.forget_teacher(&name) {
                        out.teachers_changed = true;
                    } else {
                        log(
                            "forget_teacher_failed",
                            serde_json::json!({ "name": name, "error": "no teacher of that name" }),
                        );
                    }
                }
                _ => {}
            }
        }
        out.actions = actions;
        Ok(out)
    }
}

/// Whose face enrols a new teacher: the person the robot does not know who is in eye contact
/// with it, else the only face in view.
fn enrol_target<'a>(
    c: &socialteach_social::FrameCues,
    faces: &'a [Option<Vec<f32>>],
) -> Option<(usize, &'a [f32])> {
    let face = |i: usize| faces.get(i).and_then(|f| f.as_deref()).map(|f| (i, f));
    if let Some(s) = c.stranger.filter(|s| s.gaze.eye_contact) {
        if let Some(f) = face(s.skeleton) {
            return Some(f);
        }
    }
    let mut seen = (0..faces.len()).filter_map(face);
    match (seen.next(), seen.next()) {
        (Some(f), None) => Some(f),
        _ => None,
    }
}

/// Where to look to see the teacher: the middle of the face and the hands (the hand selection
/// needs both in view; a camera centred on the face loses the hands of someone close), or the
/// nose when no wrist is seen. Returns the nose (for the depth) and the pixel.
fn upper_body(sk: &Skeleton) -> Option<(socialteach_types::Keypoint, (f64, f64))> {
    let nose = sk.body_kp(body::NOSE);
    if nose.c <= 0.0 {
        return None;
    }
    let wrists: Vec<_> = [body::R_WRIST, body::L_WRIST]
        .iter()
        .map(|&i| sk.body_kp(i))
        .filter(|k| k.c > 0.0)
        .collect();
    let (u, v) = (f64::from(nose.x), f64::from(nose.y));
    if wrists.is_empty() {
        return Some((nose, (u, v)));
    }
    let n = wrists.len() as f64;
    let wu = wrists.iter().map(|k| f64::from(k.x)).sum::<f64>() / n;
    let wv = wrists.iter().map(|k| f64::from(k.y)).sum::<f64>() / n;
    Some((nose, (0.5 * (u + wu), 0.5 * (v + wv))))
}

impl Stepper {
    /// One frame of a recorded sequence with a scripted teacher, who speaks when due and hears
    /// the frame's actions; nothing is learnt on the way. Returns what the teacher said.
    pub fn step_scripted(
        &mut self,
        cues: &mut SocialCues,
        frame: &Frame,
        skeletons: &[Skeleton],
        faces: &[Option<Vec<f32>>],
        teacher: &mut ScriptedTeacher,
    ) -> Result<(Option<Command>, StepOut)> {
        self.step_scripted_with(cues, (frame, skeletons, faces), teacher, &mut NoLearner)
    }

    /// [`Stepper::step_scripted`] with a learner that hears of every accepted annotation.
    pub fn step_scripted_with(
        &mut self,
        cues: &mut SocialCues,
        (frame, skeletons, faces): (&Frame, &[Skeleton], &[Option<Vec<f32>>]),
        teacher: &mut ScriptedTeacher,
        learner: &mut dyn Learner,
    ) -> Result<(Option<Command>, StepOut)> {
        let said = teacher.speak(frame.timestamp_s);
        let out = self.step(cues, frame, skeletons, faces, said.as_ref(), learner)?;
        teacher.hear(frame.timestamp_s, &out.actions[..out.first]);
        teacher.see(frame.timestamp_s, self.machine.state());
        Ok((said.map(|u| u.command), out))
    }
}

/// Runs one recorded sequence.
pub fn teach(
    source: &dyn FrameSource,
    cues: &mut SocialCues,
    method: Method,
    machine_params: MachineParams,
    teacher: &mut ScriptedTeacher,
) -> Result<TeachResult> {
    teach_in(&mut Recorded(source), cues, method, machine_params, teacher)
}

/// Runs one sequence in a scene that sees where the robot looks and hears the teacher.
pub fn teach_in(
    source: &mut dyn Scene,
    cues: &mut SocialCues,
    method: Method,
    machine_params: MachineParams,
    teacher: &mut ScriptedTeacher,
) -> Result<TeachResult> {
    teach_in_with(
        source,
        cues,
        method,
        machine_params,
        teacher,
        &mut NoLearner,
    )
}

/// [`teach_in`] with a learner that hears of every accepted annotation with its frame as it
/// is made (so a caller keeps what it needs of a frame, its features or a thumbnail, without
/// keeping or writing every frame). Its `train` is called when the machine trains.
pub fn teach_in_with(
    source: &mut dyn Scene,
    cues: &mut SocialCues,
    method: Method,
    machine_params: MachineParams,
    teacher: &mut ScriptedTeacher,
    learner: &mut dyn Learner,
) -> Result<TeachResult> {
    teach_in_each(
        source,
        cues,
        method,
        machine_params,
        teacher,
        learner,
        &mut |_| {},
    )
}

/// One stepped frame of [`teach_in_each`], for a caller that shows the loop as it runs.
#[derive(Debug)]
pub struct Stepped<'a> {
    /// The frame.
    pub frame: &'a Frame,
    /// Its people.
    pub skeletons: &'a [Skeleton],
    /// What the step made of it.
    pub out: &'a StepOut,
    /// The machine after it.
    pub machine: &'a Machine,
    /// What the scripted teacher said on it.
    pub said: Option<&'a Command>,
}

/// [`teach_in_with`], handing `each` every frame after its step (the demo's live view).
pub fn teach_in_each(
    source: &mut dyn Scene,
    cues: &mut SocialCues,
    method: Method,
    machine_params: MachineParams,
    teacher: &mut ScriptedTeacher,
    learner: &mut dyn Learner,
    each: &mut dyn FnMut(Stepped<'_>),
) -> Result<TeachResult> {
    cues.reset();
    let mut stepper = Stepper::new(method, machine_params);
    let mut res = TeachResult {
        method,
        label: teacher.label.clone(),
        frames: source.len(),
        engaged_at_s: None,
        command_at_s: None,
        acquiring_from_s: None,
        annotations: Vec::new(),
        rejected: Default::default(),
        trace: Vec::new(),
        events: Vec::new(),
        compute_s: 0.0,
    };
    let mut said: Option<Command> = None;
    for i in 0..source.len() {
        let (frame, skeletons, faces) = source.frame(i, &|t| stepper.gaze_at(t), said.as_ref())?;
        let clock = std::time::Instant::now();
        let t = frame.timestamp_s;
        // The detector is trained by the caller from the annotations afterwards; the loop
        // goes on at once.
        let out;
        (said, out) =
            stepper.step_scripted_with(cues, (&frame, &skeletons, &faces), teacher, learner)?;
        // What `each` does (drawing the frame for a view) is not the loop's time.
        let shown = std::time::Instant::now();
        each(Stepped {
            frame: &frame,
            skeletons: &skeletons,
            out: &out,
            machine: stepper.machine(),
            said: said.as_ref(),
        });
        let shown = shown.elapsed();
        if said.is_some() {
            res.command_at_s.get_or_insert(t);
        }
        for a in &out.actions {
            match a {
                Action::LookAtTeacher => {
                    res.engaged_at_s.get_or_insert(t);
                }
                Action::Collect { .. } => {
                    res.acquiring_from_s.get_or_insert(t);
                }
                _ => {}
            }
        }
        if let Some(a) = out.annotation {
            res.annotations.push(a);
        }
        if let Some(why) = out.rejected {
            *res.rejected
                .entry(
                    serde_json::to_value(why)
                        .ok()
                        .and_then(|v| v.as_str().map(String::from))
                        .unwrap_or_default(),
                )
                .or_default() += 1;
        }
        res.events.extend(out.events);
        res.compute_s += clock.elapsed().saturating_sub(shown).as_secs_f64();
    }
    res.trace = stepper.machine().trace().to_vec();
    Ok(res)
}
