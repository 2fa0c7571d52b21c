//! Plays a recorded session over YARP as a camera, yarpOpenPose and a face embedder would, at
//! the recorded rate, with a scripted teacher who answers the robot's greeting.
//!
//! Ports (prefix `/replay` by default): `rgb:o` (rgb image), `depth:o` (float image in metres),
//! `skeleton:o` (yarpOpenPose `target:o` bottles), `faces:o` (one embedding per skeleton, from
//! the session's faces files, else its truth files), `speech:o` (the teacher's words), `hear:i` (the robot's speech).
//! Every message of frame `i` carries the Stamp `(frame id, capture time)`.
//!
//! In lockstep ([`ReplayConfig::lockstep`]) the replay sends a frame only when the loop has
//! said (on its `state:o`) that it is done with the one before, so that no frame is dropped
//! however loaded the machine: the same session gives the same run. The scripted teacher
//! then hears the greeting from that port too and speaks after `say_delay_s` of recorded
//! time, so that what is said falls on the same frame every time. A session with no
//! skeleton files (a camera recording) is played as a camera only: without `skeleton:o` and
//! `faces:o`, so that the loop's people come from elsewhere (`run --perceive`, or a perception
//! module on `skeleton:i` and `faces:i`).

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use serde::Serialize;
use socialteach_formats::session::Session;
use socialteach_social::session::frame_faces;
use socialteach_yarp::{NameServer, Port, PortOptions, Stamp, Value};

use crate::live::faces_bottle;
use crate::live::transport::{Sink, View};
use crate::machine::GREETING;
use crate::{yarp_err, PipelineError, Result};

/// How a session is played.
#[derive(Clone, Debug)]
pub struct ReplayConfig {
    /// Port name prefix.
    pub prefix: String,
    /// Playback speed (1 = the recorded rate).
    pub rate: f64,
    /// Connect to the ports of a live loop with this prefix (`/socialteach`).
    pub connect: Option<String>,
    /// How long to wait for the connections before the first frame.
    pub wait_s: f64,
    /// What the teacher says after the robot's first greeting (`None`: stays silent).
    pub say: Option<String>,
    /// Delay between the greeting and the teacher's words.
    pub say_delay_s: f64,
    /// Wait after each frame until the loop (with `connect`'s prefix) reports it done on its
    /// `state:o`, at most this many seconds (then go on, counted as unacknowledged); the rate
    /// is then ignored.
    pub lockstep: Option<f64>,
}

impl socialteach_types::params::ParamGuard for ReplayConfig {
    type Checked = ();

    /// The rate more than 0, the waits 0 or more, the lockstep wait more than 0.
    fn check(&self) -> std::result::Result<(), socialteach_types::params::ParamError> {
        use socialteach_types::params::{non_negative, positive};
        positive("rate (--rate)", self.rate)?;
        non_negative("wait_s", self.wait_s)?;
        non_negative("say_delay_s", self.say_delay_s)?;
        if let Some(w) = self.lockstep {
            positive("lockstep (--lockstep)", w)?;
        }
        Ok(())
    }
}

impl Default for ReplayConfig {
    fn default() -> Self {
        Self {
            prefix: "/replay".into(),
            rate: 1.0,
            connect: None,
            wait_s: 5.0,
            say: None,
            say_delay_s: 1.0,
            lockstep: None,
        }
    }
}

/// What a replay did.
#[derive(Clone, Debug, Default, Serialize)]
pub struct ReplaySummary {
    /// Frames sent.
    pub frames: usize,
    /// Seconds of playback.
    pub wall_s: f64,
    /// Frames sent later than their due time by more than one frame period.
    pub late_frames: usize,
    /// What the robot said (on hear:i).
    pub heard: Vec<String>,
    /// What the scripted teacher said.
    pub said: Vec<String>,
    /// In lockstep: frames the loop did not report done within the wait.
    pub unacknowledged: usize,
}

/// Plays `session` once (or until `stop`).
pub fn replay(
    ns: &NameServer,
    session: &Session,
    config: &ReplayConfig,
    stop: &AtomicBool,
) -> Result<ReplaySummary> {
    replay_shown(ns, session, config, stop, None)
}

/// [`replay`], each frame also shown on `view` (`replay --view`) after it is sent: the
/// frame and its people, what the teacher said and what the robot said back, and, in
/// lockstep, the loop's state as it reported it.
pub fn replay_shown(
    ns: &NameServer,
    session: &Session,
    config: &ReplayConfig,
    stop: &AtomicBool,
    view: Option<&dyn Sink>,
) -> Result<ReplaySummary> {
    if !(config.rate.is_finite() && config.rate > 0.0) {
        return Err(PipelineError::Rate { rate: config.rate });
    }
    let p = |s: &str| format!("{}/{s}", config.prefix);
    let open = |name: &str, opts: PortOptions| Port::open(ns, &p(name), opts).map_err(yarp_err);
    let rgb = open("rgb:o", PortOptions::output())?;
    let depth = open("depth:o", PortOptions::output())?;
    let people = session
        .manifest
        .frames
        .iter()
        .any(|f| f.skeletons.is_some());
    let (skel, faces) = if people {
        (
            Some(open("skeleton:o", PortOptions::output())?),
            Some(open("faces:o", PortOptions::output())?),
        )
    } else {
        (None, None)
    };
    let speech = open("speech:o", PortOptions::strict_output(64))?;
    let hear = open("hear:i", PortOptions::input(16))?;
    let ack = match (&config.lockstep, &config.connect) {
        (Some(_), Some(_)) => Some(open("ack:i", PortOptions::input(256))?),
        (Some(_), None) => return Err(PipelineError::LockstepAlone),
        _ => None,
    };
    if let Some(live) = &config.connect {
        let mut pairs = vec![(&rgb, "rgb:i"), (&depth, "depth:i")];
        if let (Some(s), Some(f)) = (&skel, &faces) {
            pairs.extend([(s, "skeleton:i"), (f, "faces:i")]);
        }
        pairs.push((&speech, "speech:i"));
        for (port, input) in &pairs {
            port.connect(&format!("{live}/{input}")).map_err(yarp_err)?;
        }
        hear.subscribe(&format!("{live}/speech:o"))
            .map_err(yarp_err)?;
        let wait = Duration::from_secs_f64(config.wait_s.max(0.0));
        for (port, input) in pairs {
            let target = format!("{live}/{input}");
            if !port.wait_connected(&target, wait) {
                return Err(PipelineError::NoPeer {
                    port: port.name().to_string(),
                    target: target.to_string(),
                    wait_s: config.wait_s,
                });
            }
        }
        hear.wait_input(&format!("{live}/speech:o"), wait);
        if let Some(ack) = &ack {
            let state = format!("{live}/state:o");
            ack.subscribe(&state).map_err(yarp_err)?;
            if !ack.wait_input(&state, wait) {
                return Err(PipelineError::NoPeer {
                    port: state,
                    target: ack.name().to_string(),
                    wait_s: config.wait_s,
                });
            }
        }
    }
    let mut sum = ReplaySummary::default();
    let start = Instant::now();
    let t0 = session
        .manifest
        .frames
        .first()
        .map_or(0.0, |f| f.timestamp_s);
    let period = if session.len() > 1 {
        let last = session.manifest.frames[session.len() - 1].timestamp_s;
        (last - t0) / (session.len() - 1) as f64 / config.rate
    } else {
        0.0
    };
    let mut due_say: Option<Instant> = None;
    // In lockstep: the recorded time at which the teacher speaks.
    let mut due_say_at: Option<f64> = None;
    for i in 0..session.len() {
        if stop.load(Ordering::SeqCst) {
            break;
        }
        let frame = session.read_frame(i)?;
        let frame_people = session.read_skeletons(i)?;
        // The session's faces file (a perceived or recorded session), else its truth.
        let face_list = frame_faces(session, i, frame_people.len())?;
        let due =
            start + Duration::from_secs_f64(((frame.timestamp_s - t0) / config.rate).max(0.0));
        let now = Instant::now();
        if ack.is_some() {
            // Paced by the loop, not the clock.
        } else if due > now {
            std::thread::sleep(due - now);
        } else if (now - due).as_secs_f64() > period {
            sum.late_frames += 1;
        }
        let (heard_before, said_before) = (sum.heard.len(), sum.said.len());
        // The robot's speech: the teacher answers the greeting.
        while let Some(m) = hear.read(Duration::ZERO).map_err(yarp_err)? {
            let text = m
                .bottle()
                .map(|v| {
                    v.iter()
                        .filter_map(|x| x.as_str().map(String::from))
                        .collect::<Vec<_>>()
                        .join(" ")
                })
                .unwrap_or_default();
            // The scripted teacher shows one object: they answer the first greeting only.
            if ack.is_none()
                && text == GREETING
                && config.say.is_some()
                && sum.said.is_empty()
                && due_say.is_none()
            {
                due_say = Some(
                    Instant::now() + Duration::from_secs_f64(config.say_delay_s / config.rate),
                );
            }
            sum.heard.push(text);
        }
        let lockstep_say = due_say_at.is_some_and(|d| frame.timestamp_s >= d);
        if lockstep_say || due_say.is_some_and(|d| Instant::now() >= d) {
            due_say = None;
            due_say_at = None;
            if let Some(words) = &config.say {
                speech.write(&[Value::Str(words.clone())]);
                sum.said.push(words.clone());
            }
        }
        let stamp = Stamp {
            seq: frame.id as i64,
            time: frame.timestamp_s,
        };
        // Depth, skeletons and faces first: the live loop keys each frame on its rgb image.
        depth
            .write_depth(
                frame.depth.width() as usize,
                frame.depth.height() as usize,
                frame.depth.as_metres(),
                Some(stamp),
            )
            .map_err(yarp_err)?;
        if let (Some(skel), Some(faces)) = (&skel, &faces) {
            let text = socialteach_formats::yarp_openpose::to_bottle_text(&frame_people);
            let bottle = socialteach_yarp::parse_text(&text)
                .map_err(|source| PipelineError::SkeletonBottle { frame: i, source })?;
            skel.write_stamped(&bottle, stamp);
            if let Some(f) = &face_list {
                faces.write_stamped(&faces_bottle(f), stamp);
            }
        }
        rgb.write_pixels(
            frame.rgb.width() as usize,
            frame.rgb.height() as usize,
            socialteach_yarp::PixelType::Rgb,
            frame.rgb.as_raw(),
            Some(stamp),
        )
        .map_err(yarp_err)?;
        sum.frames += 1;
        let mut loop_state = None;
        if let (Some(ack), Some(wait_s)) = (&ack, config.lockstep) {
            let done = wait_done(ack, frame.id as i64, wait_s)?;
            match done {
                None => {
                    sum.unacknowledged += 1;
                    // No report, and the loop's colour input is gone: stop, rather than wait
                    // out every frame left.
                    if let Some(live) = &config.connect {
                        let target = format!("{live}/rgb:i");
                        if !rgb.outputs().iter().any(|(t, up)| *up && *t == target) {
                            return Err(PipelineError::PeerGone {
                                target,
                                frame: frame.id,
                                frames: sum.frames,
                            });
                        }
                    }
                }
                Some((state, said)) => {
                    loop_state = state;
                    let greeted = said.iter().any(|s| s == GREETING);
                    if greeted
                        && config.say.is_some()
                        && sum.said.is_empty()
                        && due_say_at.is_none()
                    {
                        due_say_at = Some(frame.timestamp_s + config.say_delay_s);
                    }
                }
            }
        }
        if let Some(v) = view {
            let robot: Vec<&str> = sum.heard[heard_before..]
                .iter()
                .map(String::as_str)
                .collect();
            let state = loop_state.as_deref().unwrap_or("Replaying");
            v.state(frame.id, frame.timestamp_s, state, &robot);
            let title = format!(
                "replaying {} ({} of {} frames{})",
                session.root().display(),
                i + 1,
                session.len(),
                if ack.is_some() { ", in lockstep" } else { "" }
            );
            v.seen(&View {
                title: Some(&title),
                frame: &frame,
                skeletons: &frame_people,
                cues: None,
                teacher_name: None,
                state,
                annotation: None,
                detections: &[],
                rejected: None,
                heard: &sum.said[said_before..],
                trained: &[],
                timings_ms: &[],
            });
        }
    }
    // Let the last messages leave before the ports close.
    std::thread::sleep(Duration::from_millis(200));
    while let Some(m) = hear.read(Duration::ZERO).map_err(yarp_err)? {
        if let Ok(v) = m.bottle() {
            sum.heard.push(socialteach_yarp::to_text(&v));
        }
    }
    sum.wall_s = start.elapsed().as_secs_f64();
    Ok(sum)
}

/// Waits (at most `wait_s`) for the loop's report of frame `seq` on `ack`; the machine's state
/// and what the robot said in that frame, or `None` when no report came.
fn wait_done(ack: &Port, seq: i64, wait_s: f64) -> Result<Option<(Option<String>, Vec<String>)>> {
    let deadline = Instant::now() + Duration::from_secs_f64(wait_s.max(0.0));
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        let Some(m) = ack
            .read(left.min(Duration::from_millis(100)))
            .map_err(yarp_err)?
        else {
            if left.is_zero() {
                return Ok(None);
            }
            continue;
        };
        let Ok(v) = m.bottle() else { continue };
        let frame = v.first().and_then(Value::as_f64).map(|f| f as i64);
        if frame.is_some_and(|f| f >= seq) {
            let said = match v.get(2) {
                Some(Value::List(l)) => l
                    .iter()
                    .filter_map(|x| x.as_str().map(String::from))
                    .collect(),
                _ => Vec::new(),
            };
            let state = v.get(1).and_then(Value::as_str).map(String::from);
            return Ok(Some((state, said)));
        }
    }
}
