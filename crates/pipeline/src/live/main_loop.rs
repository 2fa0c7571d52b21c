//! The loop itself: between frames it answers rpc requests; per frame it pairs the image with
//! its partners, builds the frame (perceiving its people when asked), hears speech, steps the
//! state machine, sends what the step produced and, once a class is known, the detections.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};

use socialteach_social::SocialCues;
use socialteach_types::{Frame, Skeleton};
use socialteach_yarp::Stamp;

use super::convert::{parse_detections, speech_of, SURE_SPEECH};
use super::events::{DetectionLog, EventLog};
use super::frame::{build_frame, perceive, Built};
use super::ports::Partners;
use super::remote::LoopDetector;
use super::rpc::{self, Rpc};
use super::transport::{Inputs, Msg, Sink, View};
use super::{LiveConfig, LiveSummary, PeoplePerceiver};
use crate::machine::{Action, Speaker, Utterance};
use crate::teach::{Annotation, StepOut, Stepper};
use crate::{PipelineError, Result};
use socialteach_speech::listen::Heard;

/// The loop's state between frames.
struct Loop<'a> {
    config: &'a LiveConfig,
    learner: LoopDetector,
    stepper: Stepper,
    log: EventLog,
    dets: DetectionLog,
    sum: LiveSummary,
    partners: Partners,
    start: Instant,
    last_frame: Instant,
    last_t: f64,
    counter: u64,
    pending: VecDeque<Utterance>,
    quit: bool,
    annotations: Vec<Annotation>,
    /// What was heard since the last stepped frame (for the view).
    heard_now: Vec<String>,
    /// This frame's time per stage, milliseconds.
    timings: Vec<(&'static str, f64)>,
}

fn ms_since(t0: Instant) -> f64 {
    t0.elapsed().as_secs_f64() * 1e3
}

/// A frame read and paired: its time (s) and id, and the messages it is built from.
struct Incoming {
    t: f64,
    id: u64,
    rgb: Msg,
    partners: super::ports::Paired,
}

/// The loop's ports and its rpc requests.
pub(super) struct Io<'a> {
    pub(super) inputs: &'a Inputs,
    pub(super) outputs: &'a dyn Sink,
    pub(super) requests: &'a Receiver<Rpc>,
    /// Requests from elsewhere (a view's buttons), served as the rpc port's.
    pub(super) more_requests: Option<&'a Receiver<Rpc>>,
}

/// Runs the loop until `stop`, `quit`, the frame limit or the idle limit; writes the trace,
/// annotations, summary and model to the output folder.
pub(super) fn run(
    cues: &mut SocialCues,
    config: &LiveConfig,
    stop: &AtomicBool,
    io: Io<'_>,
    learner: LoopDetector,
    mut perceiver: Option<&mut dyn PeoplePerceiver>,
) -> Result<LiveSummary> {
    let Io {
        inputs,
        outputs,
        requests,
        more_requests,
    } = io;
    cues.reset();
    let mut lp = Loop {
        config,
        learner,
        stepper: Stepper::new(config.method, config.machine),
        log: EventLog::open(config.out.as_deref())?,
        dets: DetectionLog::open(config.out.as_deref())?,
        sum: LiveSummary::default(),
        partners: Partners::default(),
        start: Instant::now(),
        last_frame: Instant::now(),
        last_t: f64::NEG_INFINITY,
        counter: 0,
        pending: VecDeque::new(),
        quit: false,
        annotations: Vec::new(),
        heard_now: Vec::new(),
        timings: Vec::new(),
    };
    while !stop.load(Ordering::SeqCst) && !lp.quit {
        lp.serve(requests, cues);
        if let Some(more) = more_requests {
            lp.serve(more, cues);
        }
        let Some(msg) = inputs.rgb.read(Duration::from_millis(100))? else {
            if lp.idle_for_too_long() {
                break;
            }
            continue;
        };
        let Some(incoming) = lp.pair(inputs, outputs, msg, perceiver.is_none())? else {
            continue;
        };
        let (t, id) = (incoming.t, incoming.id);
        // Heard before the frame is built (perception is the slow part): what was said
        // reaches the machine at this frame's step, and the log says when it was heard.
        lp.hear(inputs, t, id)?;
        let t0 = Instant::now();
        let built = lp.build(incoming, perceiver.as_deref_mut())?;
        lp.timings.clear();
        lp.timings.push(("frame", ms_since(t0)));
        let Some((frame, skeletons, faces)) = built else {
            outputs.state(id, t, "skipped", &[]);
            lp.last_frame = Instant::now();
            continue;
        };
        let said = lp.pending.pop_front();
        let t0 = Instant::now();
        let out = lp.stepper.step(
            cues,
            &frame,
            &skeletons,
            &faces,
            said.as_ref(),
            &mut lp.learner,
        )?;
        lp.timings.push(("step", ms_since(t0)));
        lp.sum.frames += 1;
        // Deaf to its own voice: the listener (when there is one) stops hearing while the
        // robot says this.
        for a in &out.actions {
            if let Action::Say { text } = a {
                inputs.speech.robot_speaks(text);
            }
        }
        lp.send(
            outputs,
            &frame,
            &skeletons,
            &out,
            cues.teacher_name.as_deref(),
        )?;
        // Idle time counts from when the loop is free again: a long step (a training, a
        // remote detector's rpc) is not a silent camera.
        lp.last_frame = Instant::now();
        if out.teachers_changed {
            lp.save_teachers(cues, &frame)?;
        }
        if config.max_frames.is_some_and(|m| lp.sum.frames >= m) {
            break;
        }
    }
    lp.finish(inputs, cues)
}

impl Loop<'_> {
    /// Answers the rpc requests that came since the last frame.
    fn serve(&mut self, requests: &Receiver<Rpc>, cues: &SocialCues) {
        while let Ok(r) = requests.try_recv() {
            let teachers = cues.recognizer.enrolled();
            let reply = rpc::command(
                &r.request,
                rpc::Context {
                    learner: &mut self.learner,
                    stepper: &self.stepper,
                    sum: &self.sum,
                    pending: &mut self.pending,
                    quit: &mut self.quit,
                    config: self.config,
                    teachers: &teachers,
                },
            );
            if r.reply.send(reply).is_err() {
                // The rpc connection closed before its reply: there is no one to tell.
            }
        }
    }

    /// Whether no image came for longer than the idle limit (after the first frame).
    fn idle_for_too_long(&self) -> bool {
        self.config.idle_stop_s.is_some_and(|idle| {
            self.sum.frames > 0 && self.last_frame.elapsed().as_secs_f64() > idle
        })
    }

    /// Waits (briefly) for the depth, skeletons and faces of image `msg`; `None` (logged as
    /// `unpaired`) when depth or skeletons stream but not this image's.
    fn pair(
        &mut self,
        inputs: &Inputs,
        outputs: &dyn Sink,
        msg: Msg,
        people: bool,
    ) -> Result<Option<Incoming>> {
        self.last_frame = Instant::now();
        let stamp = msg.stamp();
        let seq = stamp.map(|s| s.seq);
        // A colour image its source already refused (over the limits, an unknown encoding):
        // logged at once, with no wait for partners it cannot use.
        if let Msg::Bad { .. } = &msg {
            let t = stamp.map_or(self.last_t, |s| s.time).max(self.last_t);
            self.counter += 1;
            let id = seq.map_or(self.counter, |s| s.max(0) as u64);
            let error = super::transport::rgb_of(&msg)
                .err()
                .map_or_else(String::new, |e| e.to_string());
            self.sum.bad_frames += 1;
            self.log.event(
                t,
                id,
                "bad_input",
                serde_json::json!({ "port": "rgb:i", "error": error }),
            )?;
            return Ok(None);
        }
        // A wait that is not a finite number of seconds (the CLI refuses them) waits not at all.
        let wait = Duration::try_from_secs_f64(self.config.pairing_wait_s).unwrap_or_default();
        let partners = self.partners.pair(inputs, seq, people, wait)?;
        let t = stamp
            .map_or_else(|| self.start.elapsed().as_secs_f64(), |s| s.time)
            .max(self.last_t);
        self.last_t = t;
        self.counter += 1;
        let id = seq.map_or(self.counter, |s| s.max(0) as u64);
        // depth:i (or skeleton:i) streams, but not this frame's message: skip the image
        // without calling it bad (its faces without its skeletons would not match up).
        let lost_after = (2.0 * self.config.pairing_wait_s).max(super::ports::LOST_AFTER_S);
        for (port, l) in [
            ("skeleton:i", &mut self.partners.skeleton),
            ("faces:i", &mut self.partners.faces),
        ] {
            if let Some(missed) = l.back.take() {
                self.log.event(
                    t,
                    id,
                    "source_back",
                    serde_json::json!({ "port": port, "missed_frames": missed }),
                )?;
            }
            if people && l.went_silent(lost_after) {
                self.log.event(
                    t,
                    id,
                    "source_lost",
                    serde_json::json!({ "port": port, "silent_s": lost_after }),
                )?;
            }
        }
        let missing = if partners.0.is_none() && self.partners.depth.ever {
            Some("depth:i")
        } else if people
            && partners.1.is_none()
            && self.partners.skeleton.ever
            && !self.partners.skeleton.is_lost()
        {
            Some("skeleton:i")
        } else {
            None
        };
        if people {
            for (l, got) in [
                (&mut self.partners.skeleton, partners.1.is_some()),
                (&mut self.partners.faces, partners.2.is_some()),
            ] {
                if !got {
                    l.count_missed();
                }
            }
        }
        if let Some(missing) = missing {
            self.sum.unpaired_frames += 1;
            self.log.event(
                t,
                id,
                "unpaired",
                serde_json::json!({
                    "missing": missing,
                    "waited_ms": wait.as_millis() as u64,
                }),
            )?;
            outputs.state(id, t, "skipped", &[]);
            return Ok(None);
        }
        Ok(Some(Incoming {
            t,
            id,
            rgb: msg,
            partners,
        }))
    }

    /// The frame and its people, from the ports or, with a perceiver, from the image; `None`
    /// (logged as `bad_input` with the reason) when the input is bad.
    fn build(
        &mut self,
        inc: Incoming,
        perceiver: Option<&mut (dyn PeoplePerceiver + '_)>,
    ) -> Result<Option<Built>> {
        let (d, s, f) = &inc.partners;
        let built = build_frame(
            self.config,
            inc.id,
            inc.t,
            &inc.rgb,
            d.as_ref(),
            s.as_ref(),
            f.as_ref(),
        )
        .and_then(|b| match perceiver {
            None => {
                self.sum.port_people += b.1.len();
                Ok(b)
            }
            Some(p) => perceive(p, b, &mut self.sum),
        });
        match built {
            Ok(b) => Ok(Some(b)),
            Err(e) => {
                self.sum.bad_frames += 1;
                self.log.event(
                    inc.t,
                    inc.id,
                    "bad_input",
                    serde_json::json!({ "error": e.to_string() }),
                )?;
                Ok(None)
            }
        }
    }

    /// Speech heard on speech:i (no speaker localisation: accepted while engaged), queued as
    /// commands; what is not a command is logged.
    fn hear(&mut self, inputs: &Inputs, t: f64, id: u64) -> Result<()> {
        while let Some(m) = inputs.speech.read(Duration::ZERO)? {
            let (text, confidence) = match m {
                Msg::Text { text, confidence } => (text, confidence),
                Msg::Yarp(r) => r.bottle().map(|v| speech_of(&v)).unwrap_or_default(),
                Msg::Heard(h) => {
                    self.heard_audio(t, id, *h)?;
                    continue;
                }
                _ => Default::default(),
            };
            self.sum.heard.push(text.clone());
            self.heard_now.push(text.clone());
            match crate::machine::parse_command(&text) {
                Some(command) => self.pending.push_back(Utterance {
                    command,
                    speaker: Speaker::Unknown,
                    confident: confidence.is_none_or(|c| c >= SURE_SPEECH),
                }),
                None => self.log.event(
                    t,
                    id,
                    "speech_not_understood",
                    serde_json::json!({ "text": text }),
                )?,
            }
        }
        Ok(())
    }

    /// What the loop's listener heard: each report logged; a reading that is a command queued
    /// (sure when its margin over every other meaning is at least the configured one, else
    /// the machine asks back); a reading that is not a command logged as not understood.
    fn heard_audio(&mut self, t: f64, id: u64, h: Heard) -> Result<()> {
        let d = match h {
            Heard::Decoded(d) => d,
            other => {
                let kind = match &other {
                    Heard::UtteranceStart { .. } => "utterance_start",
                    Heard::UtteranceEnd { .. } => "utterance_end",
                    Heard::UtteranceDropped { .. } => "utterance_dropped",
                    Heard::Lost { .. } => "audio_lost",
                    _ => "audio_error",
                };
                if let Heard::Lost { chunks } = other {
                    self.sum.audio_lost = chunks;
                }
                let mut v = serde_json::to_value(&other).unwrap_or_default();
                if let Some(o) = v.as_object_mut() {
                    o.remove("event");
                }
                return self.log.event(t, id, kind, v);
            }
        };
        let now = std::time::Instant::now();
        let latency_ms = now.saturating_duration_since(d.speech_end_at).as_secs_f64() * 1e3;
        let hyp = &d.hypothesis;
        let sure = hyp
            .margin
            .is_none_or(|m| m >= self.config.hearing.min_margin);
        let did = match (&hyp.command, sure) {
            (Some(_), true) => "queued",
            (Some(_), false) => "queued unsure: the robot asks back",
            (None, _) => "not a command",
        };
        self.log.event(
            t,
            id,
            "heard",
            serde_json::json!({
                "text": hyp.text,
                "command": hyp.command,
                "margin": hyp.margin,
                "score": hyp.score,
                "nbest": hyp.alternatives,
                "start_s": d.start_s,
                "end_s": d.end_s,
                "decode_ms": d.finish_ms,
                "latency_ms": latency_ms,
                "did": did,
            }),
        )?;
        self.sum.utterances += 1;
        self.sum.heard_latency_ms.push(latency_ms);
        self.sum.heard.push(hyp.text.clone());
        self.heard_now.push(match hyp.margin {
            Some(m) => format!("{} (margin {m})", hyp.text),
            None => hyp.text.clone(),
        });
        match &hyp.command {
            Some(command) => self.pending.push_back(Utterance {
                command: command.clone(),
                speaker: Speaker::Unknown,
                confident: sure,
            }),
            None => self.log.event(
                t,
                id,
                "speech_not_understood",
                serde_json::json!({ "text": hyp.text }),
            )?,
        }
        Ok(())
    }

    /// Sends what a step produced (gaze, speech, the annotation), carries out forgetting,
    /// logs the step's events and, once a class is known and not while collecting, sends the
    /// frame's detections.
    fn send(
        &mut self,
        outputs: &dyn Sink,
        frame: &Frame,
        skeletons: &[Skeleton],
        out: &StepOut,
        teacher_name: Option<&str>,
    ) -> Result<()> {
        let (t, id) = (frame.timestamp_s, frame.id);
        for g in &out.gaze {
            outputs.gaze(g);
        }
        for a in &out.actions {
            match a {
                Action::Say { text } => {
                    outputs.say(text);
                    self.sum.said.push(text.clone());
                }
                Action::Forget { label } => self.forget(t, id, label)?,
                Action::ForgetAll => {
                    if let LoopDetector::Remote(r) = &mut self.learner {
                        r.forget("all");
                    } else {
                        for l in self.learner.labels() {
                            self.forget(t, id, &l)?;
                        }
                        if let LoopDetector::Local(learner) = &mut self.learner {
                            learner.data.clear();
                        }
                    }
                }
                _ => {}
            }
        }
        if let Some(a) = &out.annotation {
            outputs.annotation(a);
            self.annotations.push(a.clone());
        }
        self.log.write(&out.events)?;
        let collecting = out
            .actions
            .iter()
            .any(|a| matches!(a, Action::Collect { .. }));
        let stamp = Stamp {
            seq: id as i64,
            time: t,
        };
        let mut detected = Vec::new();
        if !collecting {
            let t0 = Instant::now();
            let dets = self.learner.detect(frame)?;
            self.timings.push(("detect", ms_since(t0)));
            if let Some(dets) = dets {
                outputs.detections(&dets, Some(stamp));
                self.dets.write(id, t, &dets)?;
                self.sum.detections_sent += 1;
                detected = dets.into_iter().filter(|d| d.score > 0.0).collect();
            }
        }
        if let LoopDetector::Remote(r) = &mut self.learner {
            for (values, st) in r.take(t, id)? {
                outputs.forward_detections(&values, st);
                let st = st.unwrap_or(stamp);
                match parse_detections(&values) {
                    Ok(dets) => self.dets.write(st.seq.max(0) as u64, st.time, &dets)?,
                    Err(e) => self.log.event(
                        t,
                        id,
                        "bad_input",
                        serde_json::json!({ "port": "detector/detections:i", "error": e.to_string() }),
                    )?,
                }
                self.sum.detections_sent += 1;
            }
            let events = std::mem::take(&mut r.events);
            self.log.write(&events)?;
        }
        let said = out.said();
        let state = format!("{:?}", self.stepper.machine().state());
        outputs.state(id, t, &state, &said);
        let rejected = out.rejected.as_ref().map(|r| format!("{r:?}"));
        let trained = self.learner.trained();
        outputs.seen(&View {
            title: None,
            frame,
            skeletons,
            teacher_name,
            cues: out.cues.as_ref(),
            state: &state,
            annotation: out.annotation.as_ref(),
            detections: &detected,
            rejected: rejected.as_deref(),
            heard: &self.heard_now,
            trained: &trained,
            timings_ms: &self.timings,
        });
        self.heard_now.clear();
        Ok(())
    }

    /// Rewrites the teachers file (when there is one) after an enrolment or a "forget
    /// teacher"; a file that cannot be written is logged (`teachers_not_saved`) and the loop
    /// goes on with the teachers in memory.
    fn save_teachers(&mut self, cues: &SocialCues, frame: &Frame) -> Result<()> {
        let Some(path) = &self.config.teachers else {
            return Ok(());
        };
        let (kind, detail) = match socialteach_social::teachers::save(&cues.recognizer, path) {
            Ok(n) => (
                "teachers_saved",
                serde_json::json!({ "path": path.display().to_string(), "teachers": n }),
            ),
            Err(e) => {
                log::warn!("{e}");
                (
                    "teachers_not_saved",
                    serde_json::json!({ "path": path.display().to_string(), "error": e.to_string() }),
                )
            }
        };
        self.log.event(frame.timestamp_s, frame.id, kind, detail)
    }

    /// Forgets `label`; "forget the X" for an X the detector does not know is said in the log.
    fn forget(&mut self, t: f64, id: u64, label: &str) -> Result<()> {
        match &mut self.learner {
            LoopDetector::Local(learner) => {
                if let Err(e) = learner.forget(label) {
                    self.log.event(
                        t,
                        id,
                        "forget_failed",
                        serde_json::json!({ "label": label, "error": e.to_string() }),
                    )?;
                }
            }
            LoopDetector::Remote(r) => {
                // A failure is logged as detector_failed.
                r.forget(label);
                let events = std::mem::take(&mut r.events);
                self.log.write(&events)?;
            }
        }
        Ok(())
    }

    /// The summary, and the trace, annotations, summary and model written to the output
    /// folder.
    fn finish(mut self, inputs: &Inputs, cues: &SocialCues) -> Result<LiveSummary> {
        let (received, dropped) = inputs.rgb.counts();
        let sum = &mut self.sum;
        sum.rgb_received = received;
        sum.rgb_dropped = dropped;
        sum.annotations = self.annotations.len();
        sum.labels = self.learner.labels();
        sum.final_state = format!("{:?}", self.stepper.machine().state());
        if !sum.perceive_ms.is_empty() {
            let mut v = sum.perceive_ms.clone();
            v.sort_by(f64::total_cmp);
            sum.perceive_ms_median = Some(v[v.len() / 2]);
        }
        sum.train_s = self.learner.trained();
        sum.teachers = cues
            .recognizer
            .enrolled()
            .into_iter()
            .map(String::from)
            .collect();
        if let Some(dir) = &self.config.out {
            let write =
                |name: &str, v: std::result::Result<serde_json::Value, serde_json::Error>| {
                    let path = dir.join(name);
                    let v = v.map_err(|e| PipelineError::io(&path, e.into()))?;
                    crate::write_json_atomic(&path, &v)
                };
            write(
                "trace.json",
                serde_json::to_value(self.stepper.machine().trace()),
            )?;
            write("annotations.json", serde_json::to_value(&self.annotations))?;
            write("summary.json", serde_json::to_value(&*sum))?;
            if let LoopDetector::Local(learner) = &self.learner {
                if learner.knows_any() {
                    learner.detector.save(&dir.join("model.json"))?;
                }
            }
        }
        Ok(self.sum)
    }
}
