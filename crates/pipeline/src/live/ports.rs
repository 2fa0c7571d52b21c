//! The loop's ports: opened under the prefix, wired to the configured sources and sinks, and
//! the pairing of an image with the depth, skeletons and faces of the same Stamp.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use socialteach_types::Detection;
use socialteach_yarp::{NameServer, Port, PortOptions, Stamp, Value};

use std::sync::atomic::{AtomicBool, Ordering};

use socialteach_speech::listen::{AudioIn, Chunk};

use super::hearing::Hearing;
use super::transport::{Inputs, Msg, Sink, Source};
use super::LiveConfig;
use crate::teach::{Annotation, GazeTarget};
use crate::{yarp_err, PipelineError, Result};

/// How long a people source (`skeleton:i`, `faces:i`) may stay silent before the loop calls it
/// lost and steps its frames without waiting for it, seconds (at least twice the pairing wait).
pub const LOST_AFTER_S: f64 = 2.0;

/// The output ports.
pub(super) struct YarpOutputs {
    state: Port,
    detections: Port,
    annotations: Port,
    angles: Port,
    mono: Port,
    speech: Port,
}

/// Opens a port named `prefix/name`.
pub(super) fn open(
    ns: &NameServer,
    config: &LiveConfig,
    name: &str,
    opts: PortOptions,
) -> Result<Port> {
    Port::open(ns, &format!("{}/{name}", config.prefix), opts).map_err(yarp_err)
}

impl Source for Port {
    fn read(&self, timeout: Duration) -> Result<Option<Msg>> {
        Ok(Port::read(self, timeout).map_err(yarp_err)?.map(Msg::Yarp))
    }
    fn connected(&self) -> bool {
        !self.inputs().is_empty()
    }
    fn counts(&self) -> (u64, u64) {
        let st = self.stats();
        (st.received, st.dropped_in)
    }
}

/// Opens the input ports and subscribes them to the configured sources.
pub(super) fn open_inputs(ns: &NameServer, config: &LiveConfig) -> Result<Inputs> {
    let [rgb, depth, skeleton, faces, speech] = [
        ("rgb:i", 1),
        ("depth:i", 4),
        ("skeleton:i", 4),
        ("faces:i", 4),
        ("speech:i", 16),
    ]
    .map(|(name, n)| open(ns, config, name, PortOptions::input(n)));
    let (rgb, depth, skeleton, faces, speech) = (rgb?, depth?, skeleton?, faces?, speech?);
    let mut audio = Vec::new();
    for (kind, src) in &config.sources {
        let port = match kind.as_str() {
            "rgb" => &rgb,
            "depth" => &depth,
            "skeleton" => &skeleton,
            "faces" => &faces,
            "speech" => &speech,
            "audio" => {
                audio.push(src.as_str());
                continue;
            }
            other => {
                return Err(PipelineError::PortKind {
                    role: "source",
                    kind: other.to_string(),
                    known: "rgb, depth, skeleton, faces, speech, audio",
                })
            }
        };
        port.subscribe(src).map_err(yarp_err)?;
    }
    let speech: Box<dyn Source> = if audio.is_empty() && config.hearing.microphone.is_none() {
        Box::new(speech)
    } else {
        let mut hearing = Hearing::start(Box::new(speech), config.hearing.clone())?;
        if !audio.is_empty() {
            // A microphone's Sound, heard by the loop's own listener; a reader thread takes
            // every message at once so that none waits behind a slow frame.
            let port = open(ns, config, "audio:i", PortOptions::input(AUDIO_QUEUE))?;
            for src in audio {
                port.subscribe(src).map_err(yarp_err)?;
            }
            hearing.feed_with("yarp-audio", move |input, stop| {
                read_sound(&port, &input, &stop)
            })?;
        }
        Box::new(hearing)
    };
    Ok(Inputs {
        rgb: Box::new(rgb),
        depth: Box::new(depth),
        skeleton: Box::new(skeleton),
        faces: Box::new(faces),
        speech,
    })
}

/// Sound messages `audio:i` keeps while its reader is busy (at AudioRecorderWrapper's default
/// 11250 samples a message, over a minute).
const AUDIO_QUEUE: usize = 256;

/// Reads Sound from `port` into the listener until `stop` or the listener is gone; a message
/// that is not a Sound is reported (the listener logs it) and skipped.
fn read_sound(port: &Port, input: &AudioIn, stop: &AtomicBool) {
    while !stop.load(Ordering::Relaxed) && !input.stopped() {
        match Port::read(port, Duration::from_millis(100)) {
            Ok(Some(r)) => {
                let arrived = Instant::now();
                match r.sound() {
                    Ok(s) => match Chunk::arrived_at(s.rate, s.channels, s.samples, arrived) {
                        Ok(c) => {
                            input.push(c);
                        }
                        Err(e) => input.refuse(format!("audio:i from {}: {e}", r.from)),
                    },
                    Err(e) => input.refuse(format!("audio:i from {}: {e}", r.from)),
                }
            }
            Ok(None) => {}
            Err(e) => {
                input.refuse(format!("audio:i: {e}"));
                return;
            }
        }
    }
}

impl YarpOutputs {
    /// Opens the outputs and connects them to the configured sinks.
    pub(super) fn open(ns: &NameServer, config: &LiveConfig) -> Result<Self> {
        let outputs = Self {
            state: open(ns, config, "state:o", PortOptions::strict_output(64))?,
            detections: open(ns, config, "detections:o", PortOptions::output())?,
            annotations: open(ns, config, "annotations:o", PortOptions::strict_output(256))?,
            angles: open(ns, config, "gaze/angles:o", PortOptions::output())?,
            mono: open(ns, config, "gaze/mono:o", PortOptions::output())?,
            speech: open(ns, config, "speech:o", PortOptions::strict_output(64))?,
        };
        for (kind, dst) in &config.sinks {
            let port = match kind.as_str() {
                "detections" => &outputs.detections,
                "annotations" => &outputs.annotations,
                "gaze/angles" => &outputs.angles,
                "gaze/mono" => &outputs.mono,
                "speech" => &outputs.speech,
                other => {
                    return Err(PipelineError::PortKind {
                        role: "sink",
                        kind: other.to_string(),
                        known: "detections, annotations, gaze/angles, gaze/mono, speech",
                    })
                }
            };
            port.connect(dst).map_err(yarp_err)?;
        }
        Ok(outputs)
    }
}

impl Sink for YarpOutputs {
    /// A gaze command to iKinGazeCtrl's `angles:i` and `mono:i`.
    fn gaze(&self, g: &GazeTarget) {
        self.angles.write(std::slice::from_ref(&g.angles));
        self.mono.write(&[
            Value::Str("left".into()),
            Value::Float(g.u),
            Value::Float(g.v),
            Value::Float(g.z_m),
        ]);
    }

    /// The machine's state after frame `id` (`skipped` for a frame not stepped) and what it
    /// said in that frame: `(frame state (said ...))` with the frame's Stamp. A replay in
    /// lockstep waits for it.
    fn state(&self, id: u64, t: f64, state: &str, said: &[&str]) {
        self.state.write_stamped(
            &[
                Value::Int(id as i64),
                Value::Str(state.into()),
                Value::List(said.iter().map(|s| Value::Str(s.to_string())).collect()),
            ],
            Stamp {
                seq: id as i64,
                time: t,
            },
        );
    }

    /// Text for iSpeak.
    fn say(&self, text: &str) {
        self.speech.write(&[Value::Str(text.into())]);
    }

    /// A collected frame's annotation: `(frame label x_min y_min x_max y_max)`.
    fn annotation(&self, a: &Annotation) {
        self.annotations.write(&super::remote::annotation_bottle(a));
    }

    /// A frame's detections above the classifiers' decision boundary (score > 0), with the
    /// frame's Stamp.
    fn detections(&self, dets: &[Detection], stamp: Option<Stamp>) {
        let b = super::convert::detections_bottle(dets);
        match stamp {
            Some(st) => self.detections.write_stamped(&b, st),
            None => self.detections.write(&b),
        }
    }

    /// Detections as they came from a detection module (its Bottle and Stamp), passed on.
    fn forward_detections(&self, values: &[Value], stamp: Option<Stamp>) {
        match stamp {
            Some(st) => self.detections.write_stamped(values, st),
            None => self.detections.write(values),
        }
    }
}

/// Messages of one input kept until paired with an rgb frame.
#[derive(Default)]
pub(super) struct Latest {
    queue: VecDeque<Msg>,
    /// Whether anything ever came on this input, or a writer is connected to it (then its
    /// messages are waited for from the first image on).
    pub(super) ever: bool,
    /// When the last message came.
    last: Option<Instant>,
    /// Frames stepped without this input since it went silent (`None`: not lost).
    lost: Option<usize>,
    /// Set when the input came back after being lost: the frames it missed.
    pub(super) back: Option<usize>,
}

impl Latest {
    /// Whether the input was called lost (and is not waited for).
    pub(super) fn is_lost(&self) -> bool {
        self.lost.is_some()
    }

    /// Calls the input lost when it came before but not for `after_s` seconds; whether it
    /// was just called lost.
    pub(super) fn went_silent(&mut self, after_s: f64) -> bool {
        if self.lost.is_none()
            && self
                .last
                .is_some_and(|l| l.elapsed().as_secs_f64() > after_s)
        {
            self.lost = Some(0);
            return true;
        }
        false
    }

    /// A frame went on without this input.
    pub(super) fn count_missed(&mut self) {
        if let Some(n) = &mut self.lost {
            *n += 1;
        }
    }

    fn pull(&mut self, source: &dyn Source) -> Result<()> {
        if !self.ever && source.connected() {
            self.ever = true;
            self.last = Some(Instant::now());
        }
        while let Some(m) = source.read(Duration::ZERO)? {
            self.ever = true;
            self.last = Some(Instant::now());
            if let Some(missed) = self.lost.take() {
                self.back = Some(missed);
            }
            self.queue.push_back(m);
            while self.queue.len() > 8 {
                self.queue.pop_front();
            }
        }
        Ok(())
    }

    /// Whether the message for Stamp `seq` (or any, without stamps) has come.
    fn arrived(&self, seq: Option<i64>) -> bool {
        match seq {
            Some(q) => self
                .queue
                .iter()
                .any(|m| m.stamp().is_none_or(|st| st.seq >= q)),
            None => !self.queue.is_empty(),
        }
    }

    /// The message for Stamp `seq` (or the newest when stamps are absent), once it is here.
    fn take(&mut self, seq: Option<i64>) -> Option<Msg> {
        match seq {
            Some(s) => {
                while self
                    .queue
                    .front()
                    .is_some_and(|m| m.stamp().is_some_and(|st| st.seq < s))
                {
                    self.queue.pop_front();
                }
                match self.queue.front() {
                    Some(m) if m.stamp().is_none_or(|st| st.seq == s) => self.queue.pop_front(),
                    _ => None,
                }
            }
            None => self.queue.pop_back().inspect(|_| self.queue.clear()),
        }
    }
}

/// What waits to be paired with the next image.
#[derive(Default)]
pub(super) struct Partners {
    pub(super) depth: Latest,
    pub(super) skeleton: Latest,
    pub(super) faces: Latest,
}

/// The depth, skeletons and faces of one image (each absent when it did not come in time).
pub(super) type Paired = (Option<Msg>, Option<Msg>, Option<Msg>);

impl Partners {
    /// Waits (at most `wait`) for the messages of Stamp `seq`; `people` is whether
    /// to read skeletons and faces from their ports (not with a perceiver). Skeletons and faces
    /// are waited for once they have come or a writer is connected to their port (a module
    /// slower than the camera is waited for from the first image on), and not while lost;
    /// depth always (a frame needs it, and the first image may come before the first depth
    /// image).
    pub(super) fn pair(
        &mut self,
        inputs: &Inputs,
        seq: Option<i64>,
        people: bool,
        wait: Duration,
    ) -> Result<Paired> {
        let deadline = Instant::now() + wait;
        loop {
            self.depth.pull(inputs.depth.as_ref())?;
            if people {
                self.skeleton.pull(inputs.skeleton.as_ref())?;
                self.faces.pull(inputs.faces.as_ref())?;
            }
            let ready = |l: &Latest| -> bool { !l.ever || l.is_lost() || l.arrived(seq) };
            if (self.depth.arrived(seq) && ready(&self.skeleton) && ready(&self.faces))
                || Instant::now() >= deadline
            {
                return Ok((
                    self.depth.take(seq),
                    self.skeleton.take(seq),
                    self.faces.take(seq),
                ));
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}
