//! The detection module ([`serve_detection`], `socialteach detect --yarp`): the on-line
//! detector served over YARP in the shape of the iCub detection demo, so that it can run on
//! another machine than the loop. Ports under its prefix (`/socialteach/detection` by default):
//!
//! | port | direction | content |
//! |---|---|---|
//! | `img:i` | in | camera images, as the loop's `rgb:i` takes them, with their Stamp |
//! | `depth:i` | in | the aligned depth (float metres or mono16 millimetres), same Stamps |
//! | `annotations:i` | in | `(frame label x_min y_min x_max y_max)`: the object in the image of Stamp `frame` |
//! | `detections:o` | out | `((x_min y_min x_max y_max score label) ...)` per image once a class is known, with the image's Stamp |
//! | `rpc` | rpc | `help`, `status`, `train <label> [n]`, `forget <label>`, `forget all`, `save [path]`, `load [path]`, `quit` |
//!
//! An annotation is paired with the image and depth of its Stamp, kept for the last
//! [`RING`] images; the features of the annotated region are computed as it comes.
//! `train <label> n` first waits (at most [`TRAIN_WAIT_S`]) until `n` annotations of the label
//! have come, so that a trainer that sends them just before asking loses none
//! (`socialteach run --detector` does). Detection runs on the newest image, skipping the
//! images that came while it was busy. With a model file, the module starts from it and
//! rewrites it (atomically) after every training and forgetting: a module killed and restarted
//! knows what it knew.

use std::collections::{BTreeMap, VecDeque};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};

use serde::Serialize;
use socialteach_detect::{DetectorParams, OnlineDetector};
use socialteach_types::Intrinsics;
use socialteach_yarp::{NameServer, Port, PortOptions, Received, Stamp, Value};

use crate::learner::LiveLearner;
use crate::live::events::{DetectionLog, EventLog};
use crate::live::frame::camera_frame;
/// The annotation Bottle between the loop and this module (on the loop's side of the wire).
pub use crate::live::remote::{annotation_bottle, parse_annotation};
use crate::live::rpc::{self, fail, ok, Rpc};
use crate::teach::{Annotation, Learner};
use crate::{yarp_err, PipelineError, Result};

/// Images (and depth images) kept for the annotations that refer to them: 9 s at 7 fps.
pub const RING: usize = 64;

/// How long `train <label> n` waits for its `n` annotations, seconds.
pub const TRAIN_WAIT_S: f64 = 10.0;

/// How the detection module runs.
#[derive(Clone, Debug)]
pub struct DetectionModule {
    /// Port name prefix.
    pub prefix: String,
    /// Camera ports to subscribe `img:i` to.
    pub rgb_sources: Vec<String>,
    /// Depth ports to subscribe `depth:i` to.
    pub depth_sources: Vec<String>,
    /// Ports to subscribe `annotations:i` to.
    pub annotation_sources: Vec<String>,
    /// Reader ports to connect `detections:o` to.
    pub detections_sinks: Vec<String>,
    /// The detector's parameters (for a new model).
    pub detector: DetectorParams,
    /// Camera intrinsics; default: the D435 at the image's size.
    pub intrinsics: Option<Intrinsics>,
    /// A model to start from when it exists, rewritten after every training and forgetting,
    /// and the default of `save` and `load`.
    pub model: Option<PathBuf>,
    /// Where `events.jsonl`, `detections.jsonl` and `summary.json` go.
    pub out: Option<PathBuf>,
    /// How long an annotation waits for the image of its Stamp, seconds.
    pub pairing_wait_s: f64,
    /// Stop when no image came for this long (after the first).
    pub idle_stop_s: Option<f64>,
}

impl socialteach_types::params::ParamGuard for DetectionModule {
    type Checked = ();

    /// The waits in seconds (the pairing wait 0 or more, the idle stop more than 0) and the
    /// detector's parameters.
    fn check(&self) -> std::result::Result<(), socialteach_types::params::ParamError> {
        crate::live::check_waits(self.pairing_wait_s, self.idle_stop_s)?;
        self.detector.check()?;
        Ok(())
    }
}

impl Default for DetectionModule {
    fn default() -> Self {
        Self {
            prefix: "/socialteach/detection".into(),
            rgb_sources: Vec::new(),
            depth_sources: Vec::new(),
            annotation_sources: Vec::new(),
            detections_sinks: Vec::new(),
            detector: DetectorParams::default(),
            intrinsics: None,
            model: None,
            out: None,
            pairing_wait_s: 2.0,
            idle_stop_s: None,
        }
    }
}

/// What the detection module did.
#[derive(Clone, Debug, Default, Serialize)]
pub struct DetectionSummary {
    /// Images that came on `img:i`.
    pub images: usize,
    /// Images detected on (the others came while the detector was busy).
    pub detected: usize,
    /// Annotations that came on `annotations:i`.
    pub annotations: usize,
    /// Annotations whose image and depth were found and learnt from.
    pub annotations_used: usize,
    /// Annotations whose image did not come within the pairing wait (each logged).
    pub annotations_unmatched: usize,
    /// Messages that could not be used (each logged with the reason).
    pub bad_messages: usize,
    /// The classes known at the end.
    pub labels: Vec<String>,
    /// Seconds each training took, per object.
    pub train_s: Vec<(String, f64)>,
    /// Median milliseconds of detection per image.
    pub detect_ms_median: Option<f64>,
}

/// An annotation waiting for its image.
struct Waiting {
    since: Instant,
    annotation: Annotation,
    time: f64,
}

/// A `train` request waiting for its annotations.
struct TrainWait {
    label: String,
    count: usize,
    deadline: Instant,
    reply: std::sync::mpsc::Sender<Vec<Value>>,
}

struct Server<'a> {
    config: &'a DetectionModule,
    learner: LiveLearner,
    rgb: BTreeMap<i64, Received>,
    depth: BTreeMap<i64, Received>,
    waiting: VecDeque<Waiting>,
    received: BTreeMap<String, usize>,
    train_wait: Option<TrainWait>,
    last_detected: Option<i64>,
    log: EventLog,
    dets: DetectionLog,
    sum: DetectionSummary,
    times: Vec<f64>,
    quit: bool,
}

/// Serves the detector on YARP until `stop` is set, `quit` is asked or no image came for
/// `idle_stop_s` (see the module documentation).
pub fn serve_detection(
    ns: &NameServer,
    config: &DetectionModule,
    stop: &AtomicBool,
) -> Result<DetectionSummary> {
    let name = |n: &str| format!("{}/{n}", config.prefix);
    let img = Port::open(ns, &name("img:i"), PortOptions::input(32)).map_err(yarp_err)?;
    let depth = Port::open(ns, &name("depth:i"), PortOptions::input(32)).map_err(yarp_err)?;
    let ann = Port::open(ns, &name("annotations:i"), PortOptions::input(256)).map_err(yarp_err)?;
    let out = Port::open(ns, &name("detections:o"), PortOptions::output()).map_err(yarp_err)?;
    let (rpc_port, requests) = rpc::open_port(ns, &name("rpc"))?;
    for (port, sources) in [
        (&img, &config.rgb_sources),
        (&depth, &config.depth_sources),
        (&ann, &config.annotation_sources),
    ] {
        for s in sources {
            port.subscribe(s).map_err(yarp_err)?;
        }
    }
    for s in &config.detections_sinks {
        out.connect(s).map_err(yarp_err)?;
    }
    let mut server = Server {
        config,
        learner: LiveLearner::new(&config.detector, config.model.as_deref())?,
        rgb: BTreeMap::new(),
        depth: BTreeMap::new(),
        waiting: VecDeque::new(),
        received: BTreeMap::new(),
        train_wait: None,
        last_detected: None,
        log: EventLog::open(config.out.as_deref())?,
        dets: DetectionLog::open(config.out.as_deref())?,
        sum: DetectionSummary::default(),
        times: Vec::new(),
        quit: false,
    };
    let mut last_image = Instant::now();
    while !stop.load(Ordering::SeqCst) && !server.quit {
        let got = server.pull(&img, &depth, &ann)?;
        if got {
            last_image = Instant::now();
        } else if server.sum.images > 0
            && config
                .idle_stop_s
                .is_some_and(|s| last_image.elapsed().as_secs_f64() >= s)
        {
            break;
        }
        server.pair_annotations()?;
        server.serve(&requests)?;
        if !server.detect_newest(&out)? && !got {
            // Nothing came and nothing to do: wait for the next image.
            if let Some(m) = img.read(Duration::from_millis(20)).map_err(yarp_err)? {
                server.keep_image(m);
                last_image = Instant::now();
            }
        }
    }
    drop(rpc_port);
    server.finish()
}

impl Server<'_> {
    /// Takes what came on the inputs; whether an image came.
    fn pull(&mut self, img: &Port, depth: &Port, ann: &Port) -> Result<bool> {
        let mut got = false;
        while let Some(m) = img.read(Duration::ZERO).map_err(yarp_err)? {
            self.keep_image(m);
            got = true;
        }
        while let Some(m) = depth.read(Duration::ZERO).map_err(yarp_err)? {
            match m.stamp() {
                Some(st) => {
                    keep(&mut self.depth, st.seq, m);
                }
                None => self.bad(0.0, 0, "depth:i", "a depth image without a Stamp")?,
            }
        }
        while let Some(m) = ann.read(Duration::ZERO).map_err(yarp_err)? {
            match m.bottle().map_err(|source| PipelineError::Message {
                port: "annotations:i",
                source,
            }) {
                Ok(v) => match parse_annotation(&v) {
                    Ok(a) => {
                        self.sum.annotations += 1;
                        *self.received.entry(a.label.clone()).or_default() += 1;
                        self.waiting.push_back(Waiting {
                            since: Instant::now(),
                            time: m.stamp().map_or(0.0, |s| s.time),
                            annotation: a,
                        });
                    }
                    Err(e) => self.bad(0.0, 0, "annotations:i", &e.to_string())?,
                },
                Err(e) => self.bad(0.0, 0, "annotations:i", &e.to_string())?,
            }
        }
        Ok(got)
    }

    fn keep_image(&mut self, m: Received) {
        self.sum.images += 1;
        // Without a Stamp an image is keyed by its arrival (annotations cannot refer to it).
        let seq = m.stamp().map_or(-(self.sum.images as i64), |s| s.seq);
        if self.rgb.last_key_value().is_some_and(|(&s, _)| seq < s) {
            // The camera (or a replay) started again: the next image is the newest.
            self.last_detected = None;
        }
        keep(&mut self.rgb, seq, m);
    }

    /// Logs and counts a message that cannot be used.
    fn bad(&mut self, t: f64, frame: u64, port: &str, why: &str) -> Result<()> {
        self.sum.bad_messages += 1;
        log::warn!("{}/{port}: {why}", self.config.prefix);
        self.log.event(
            t,
            frame,
            "bad_input",
            serde_json::json!({ "port": port, "error": why }),
        )
    }

    /// Learns from the annotations whose image and depth came; drops (and logs) those that
    /// waited longer than the pairing wait.
    fn pair_annotations(&mut self) -> Result<()> {
        let wait = Duration::try_from_secs_f64(self.config.pairing_wait_s).unwrap_or_default();
        let mut still = VecDeque::new();
        while let Some(w) = self.waiting.pop_front() {
            let seq = w.annotation.frame_id as i64;
            match (self.rgb.get(&seq), self.depth.get(&seq)) {
                (Some(rgb), Some(depth)) => {
                    let t = rgb.stamp().map_or(w.time, |s| s.time);
                    let frame = camera_frame(
                        self.config.intrinsics,
                        w.annotation.frame_id,
                        t,
                        rgb,
                        Some(depth),
                    )
                    .and_then(|f| self.learner.collected(&f, &w.annotation));
                    match frame {
                        Ok(()) => self.sum.annotations_used += 1,
                        Err(e) => {
                            self.bad(t, w.annotation.frame_id, "annotations:i", &e.to_string())?
                        }
                    }
                }
                _ if w.since.elapsed() > wait => {
                    self.sum.annotations_unmatched += 1;
                    let missing = if self.rgb.contains_key(&seq) {
                        "depth:i"
                    } else {
                        "img:i"
                    };
                    log::warn!(
                        "{}: the annotation of frame {seq} ({}) found no image on {missing} within {:.1} s; not learnt",
                        self.config.prefix,
                        w.annotation.label,
                        self.config.pairing_wait_s
                    );
                    self.log.event(
                        w.time,
                        w.annotation.frame_id,
                        "annotation_unmatched",
                        serde_json::json!({ "label": w.annotation.label, "missing": missing }),
                    )?;
                }
                _ => still.push_back(w),
            }
        }
        self.waiting = still;
        Ok(())
    }

    /// Answers the rpc requests; a `train` waits (across calls) for its annotations.
    fn serve(&mut self, requests: &Receiver<Rpc>) -> Result<()> {
        if let Some(tw) = self.train_wait.take() {
            let have = self.received.get(&tw.label).copied().unwrap_or(0);
            let pending = self.waiting.iter().any(|w| w.annotation.label == tw.label);
            if (have >= tw.count && !pending) || Instant::now() >= tw.deadline {
                let reply = self.train(&tw.label, Some((have, tw.count)))?;
                let _ = tw.reply.send(reply);
            } else {
                self.train_wait = Some(tw);
                return Ok(());
            }
        }
        while self.train_wait.is_none() {
            let Ok(r) = requests.try_recv() else {
                break;
            };
            let words = rpc::words(&r.request);
            let arg = words.get(1).cloned();
            let reply = match words.first().map(String::as_str) {
                Some("train") => match (arg, words.get(2).map(|n| n.parse::<usize>())) {
                    (None, _) => fail("train needs a label"),
                    (Some(_), Some(Err(_))) => {
                        fail("train <label> [n]: n is a count of annotations")
                    }
                    (Some(label), Some(Ok(count))) => {
                        self.train_wait = Some(TrainWait {
                            label,
                            count,
                            deadline: Instant::now() + Duration::from_secs_f64(TRAIN_WAIT_S),
                            reply: r.reply,
                        });
                        return self.serve(requests);
                    }
                    (Some(label), None) => self.train(&label, None)?,
                },
                _ => self.command(&words),
            };
            let _ = r.reply.send(reply);
        }
        Ok(())
    }

    /// Trains `label` on what was collected; `waited` is (annotations come, asked for).
    fn train(&mut self, label: &str, waited: Option<(usize, usize)>) -> Result<Vec<Value>> {
        if let Some((have, want)) = waited.filter(|(h, w)| h < w) {
            self.log.event(
                0.0,
                0,
                "annotations_missing",
                serde_json::json!({ "label": label, "came": have, "expected": want }),
            )?;
        }
        let n = self.learner.data.get(label).map_or(0, |d| d.images);
        match self.learner.train(label) {
            Ok(()) => {
                let s = self.learner.trained.last().map_or(0.0, |t| t.1);
                self.log.event(
                    0.0,
                    0,
                    "trained",
                    serde_json::json!({ "label": label, "annotations": n, "train_s": s }),
                )?;
                self.save_model();
                Ok(ok(vec![
                    Value::Str(label.into()),
                    Value::Int(n as i64),
                    Value::Float(s),
                ]))
            }
            Err(e) => Ok(fail(&e.to_string())),
        }
    }

    /// Rewrites the model file (when there is one); a failure is logged, the model stays in
    /// memory.
    fn save_model(&mut self) {
        if let Some(p) = &self.config.model {
            if let Err(e) = self.learner.detector.save(p) {
                log::warn!("{}: {e}", self.config.prefix);
            }
        }
    }

    /// The requests other than `train`.
    fn command(&mut self, words: &[String]) -> Vec<Value> {
        let arg = words.get(1).cloned();
        let default_model = || {
            self.config
                .model
                .clone()
                .or_else(|| self.config.out.as_ref().map(|d| d.join("model.json")))
        };
        match words.first().map(String::as_str) {
            Some("help") => HELP.iter().map(|s| Value::Str(s.to_string())).collect(),
            Some("status") => ok(vec![
                Value::List(
                    std::iter::once(Value::Str("labels".into()))
                        .chain(self.learner.labels().into_iter().map(Value::Str))
                        .collect(),
                ),
                Value::List(vec![
                    Value::Str("images".into()),
                    Value::Int(self.sum.images as i64),
                ]),
                Value::List(
                    std::iter::once(Value::Str("collected".into()))
                        .chain(self.learner.data.iter().map(|(l, d)| {
                            Value::List(vec![Value::Str(l.clone()), Value::Int(d.images as i64)])
                        }))
                        .collect(),
                ),
            ]),
            Some("forget") => {
                let labels = match arg.as_deref() {
                    None => return fail("forget needs a label or all"),
                    Some("all") => self.learner.labels(),
                    Some(l) => vec![l.to_string()],
                };
                for l in &labels {
                    if let Err(e) = self.learner.forget(l) {
                        return fail(&e.to_string());
                    }
                    self.received.remove(l);
                }
                if arg.as_deref() == Some("all") {
                    self.learner.data.clear();
                    self.received.clear();
                }
                self.save_model();
                ok(labels.into_iter().map(Value::Str).collect())
            }
            Some("save") => match arg.map(PathBuf::from).or_else(default_model) {
                Some(p) => match self.learner.detector.save(&p) {
                    Ok(()) => ok(vec![Value::Str(p.display().to_string())]),
                    Err(e) => fail(&e.to_string()),
                },
                None => fail("save needs a path (no --model or --out given)"),
            },
            Some("load") => match arg.map(PathBuf::from).or_else(default_model) {
                Some(p) => match OnlineDetector::load(&p) {
                    Ok(d) => {
                        self.learner.detector = d;
                        ok(vec![Value::Str(p.display().to_string())])
                    }
                    Err(e) => fail(&e.to_string()),
                },
                None => fail("load needs a path"),
            },
            Some("quit") => {
                self.quit = true;
                ok(vec![])
            }
            Some(other) => fail(&format!("unknown command {other:?}; try help")),
            None => fail("empty request; try help"),
        }
    }

    /// Detects on the newest image with its depth, when it is new and a class is known; whether
    /// it did.
    fn detect_newest(&mut self, out: &Port) -> Result<bool> {
        if !self.learner.knows_any() {
            return Ok(false);
        }
        let Some((&seq, rgb)) = self
            .rgb
            .iter()
            .rev()
            .find(|(s, _)| self.depth.contains_key(s))
        else {
            return Ok(false);
        };
        if self.last_detected.is_some_and(|l| l >= seq) {
            return Ok(false);
        }
        self.last_detected = Some(seq);
        let stamp = rgb.stamp().unwrap_or(Stamp { seq, time: 0.0 });
        let t0 = Instant::now();
        let frame = camera_frame(
            self.config.intrinsics,
            seq.max(0) as u64,
            stamp.time,
            rgb,
            self.depth.get(&seq),
        );
        let dets = frame.and_then(|f| self.learner.detect(&f));
        match dets {
            Ok(dets) => {
                self.times.push(t0.elapsed().as_secs_f64() * 1e3);
                out.write_stamped(&crate::live::detections_bottle(&dets), stamp);
                self.dets.write(seq.max(0) as u64, stamp.time, &dets)?;
                self.sum.detected += 1;
            }
            Err(e) => self.bad(stamp.time, seq.max(0) as u64, "img:i", &e.to_string())?,
        }
        Ok(true)
    }

    fn finish(mut self) -> Result<DetectionSummary> {
        self.times.sort_by(f64::total_cmp);
        self.sum.detect_ms_median = self.times.get(self.times.len() / 2).copied();
        self.sum.labels = self.learner.labels();
        self.sum.train_s = self.learner.trained.clone();
        if let Some(dir) = &self.config.out {
            let path = dir.join("summary.json");
            let v =
                serde_json::to_value(&self.sum).map_err(|e| PipelineError::io(&path, e.into()))?;
            crate::write_json_atomic(&path, &v)?;
        }
        Ok(self.sum)
    }
}

const HELP: &[&str] = &[
    "help: this list",
    "status: labels, images, annotations collected per label",
    "train <label> [n]: learn the label from its annotations (first waiting for n of them)",
    "forget <label> | forget all: remove one or every learnt object",
    "save [path]: write the model",
    "load [path]: read a model",
    "quit: stop the module",
];

/// Keeps message `m` of Stamp `seq` among the newest [`RING`]; a Stamp lower than the newest
/// kept means its source started again, and what came before it is dropped.
fn keep(ring: &mut BTreeMap<i64, Received>, seq: i64, m: Received) {
    if ring.last_key_value().is_some_and(|(&s, _)| seq < s) {
        ring.clear();
    }
    ring.insert(seq, m);
    while ring.len() > RING {
        ring.pop_first();
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use socialteach_types::BBox;

    #[test]
    fn annotations_round_trip_and_bad_ones_say_why() {
        let a = Annotation {
            frame_index: 0,
            frame_id: 42,
            label: "025_mug".into(),
            bbox: BBox::new(10.0, 20.5, 110.0, 90.25).unwrap(),
        };
        let back = parse_annotation(&annotation_bottle(&a)).unwrap();
        assert_eq!(back, a);
        let text = |s: &str| socialteach_yarp::parse_text(s).unwrap();
        for (bottle, says) in [
            ("42 mug 1 2 3", "expected 6 values"),
            ("-1 mug 1 2 3 4", "not a count"),
            ("4.5 mug 1 2 3 4", "not a count"),
            ("42 7 1 2 3 4", "label that is not a string"),
            ("42 mug 1 2 x 4", "four finite numbers"),
            ("42 mug 10 2 3 4", "annotations:i"),
        ] {
            let e = parse_annotation(&text(bottle)).unwrap_err().to_string();
            assert!(e.contains(says), "{bottle}: {e}");
        }
    }
}
