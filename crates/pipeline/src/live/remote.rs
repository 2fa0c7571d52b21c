//! The loop's detector: in process ([`LiveLearner`]) or a detection module over YARP
//! (`socialteach detect --yarp`, [`crate::modules::detection`]) with `run --detector PREFIX`.
//!
//! With a module, the loop's ports `PREFIX_RUN/detector/annotations:o` (to the module's
//! `annotations:i`) and `PREFIX_RUN/detector/detections:i` (from its `detections:o`) carry the
//! annotations out and the detections back; training, forgetting, saving and loading are the
//! module's rpc. The loop never waits for a missing module longer than one rpc timeout: a
//! failed request is logged (`detector_failed`), detections that stop coming are logged
//! (`module_lost`) and so is their return (`module_back`, with the frames missed).

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use socialteach_types::{BBox, Detection, Frame};
use socialteach_yarp::{NameServer, Port, PortOptions, RpcClient, Stamp, Value};

use super::LiveConfig;
use crate::learner::LiveLearner;
use crate::teach::{Annotation, Learner, LogEvent};
use crate::{yarp_err, PipelineError, Result};

/// How long a training request may take on the module, seconds (the in-process training of
/// one object takes about a second).
pub const TRAIN_TIMEOUT_S: f64 = 60.0;

/// How long the other requests may take, seconds.
pub const RPC_TIMEOUT_S: f64 = 5.0;

/// The detector the loop uses.
pub(super) enum LoopDetector {
    /// In process.
    Local(Box<LiveLearner>),
    /// A detection module.
    Remote(Box<RemoteDetector>),
}

/// A detection module seen from the loop.
pub(super) struct RemoteDetector {
    module: String,
    annotations: Port,
    detections: Port,
    rpc: RpcClient,
    train_rpc: RpcClient,
    sent: BTreeMap<String, usize>,
    labels: Vec<String>,
    pub(super) trained: Vec<(String, f64)>,
    /// Events for the loop's log (the learner has no log of its own).
    pub(super) events: Vec<LogEvent>,
    last_seen: Option<Instant>,
    lost: Option<usize>,
    now: (f64, u64),
}

/// How long detections may stop before the module is called lost, seconds.
const LOST_AFTER_S: f64 = 3.0;

impl RemoteDetector {
    /// Opens the loop's side of the module with prefix `module`, and asks its status.
    pub(super) fn open(ns: &NameServer, config: &LiveConfig, module: &str) -> Result<Self> {
        let p = |n: &str| format!("{}/detector/{n}", config.prefix);
        let annotations = Port::open(ns, &p("annotations:o"), PortOptions::strict_output(256))
            .map_err(yarp_err)?;
        annotations
            .connect(&format!("{module}/annotations:i"))
            .map_err(yarp_err)?;
        let detections =
            Port::open(ns, &p("detections:i"), PortOptions::input(8)).map_err(yarp_err)?;
        detections
            .subscribe(&format!("{module}/detections:o"))
            .map_err(yarp_err)?;
        let target = format!("{module}/rpc");
        let rpc = RpcClient::new(
            ns,
            &p("rpc"),
            &target,
            Duration::from_secs_f64(RPC_TIMEOUT_S),
        )
        .map_err(yarp_err)?;
        let train_rpc = RpcClient::new(
            ns,
            &p("train"),
            &target,
            Duration::from_secs_f64(TRAIN_TIMEOUT_S),
        )
        .map_err(yarp_err)?;
        let mut r = Self {
            module: module.to_string(),
            annotations,
            detections,
            rpc,
            train_rpc,
            sent: BTreeMap::new(),
            labels: Vec::new(),
            trained: Vec::new(),
            events: Vec::new(),
            last_seen: None,
            lost: None,
            now: (0.0, 0),
        };
        r.refresh_labels();
        Ok(r)
    }

    fn event(&mut self, kind: &str, detail: serde_json::Value) {
        self.events.push(LogEvent {
            t_ms: (self.now.0 * 1000.0).round() as i64,
            frame: self.now.1,
            kind: kind.into(),
            detail,
        });
    }

    /// Sends `request`; the reply after `[ok]`, or `None` with the failure logged.
    fn call(&mut self, request: &[&str], train: bool) -> Option<Vec<Value>> {
        let values: Vec<Value> = request.iter().map(|w| Value::Str(w.to_string())).collect();
        let client = if train {
            &mut self.train_rpc
        } else {
            &mut self.rpc
        };
        let error = match client.call(&values) {
            Ok(v) if matches!(v.first(), Some(Value::Vocab(w) | Value::Str(w)) if w == "ok") => {
                return Some(v[1..].to_vec())
            }
            Ok(v) => socialteach_yarp::to_text(&v),
            Err(e) => e.to_string(),
        };
        log::warn!(
            "detector {}: {} failed: {error}",
            self.module,
            request.join(" ")
        );
        self.event(
            "detector_failed",
            serde_json::json!({ "module": self.module, "request": request.join(" "), "error": error }),
        );
        None
    }

    /// The module's labels, from its `status`.
    fn refresh_labels(&mut self) {
        if let Some(v) = self.call(&["status"], false) {
            if let Some(Value::List(l)) = v.first() {
                self.labels = l
                    .iter()
                    .skip(1)
                    .filter_map(|x| x.as_str().map(String::from))
                    .collect();
            }
        }
    }

    /// The labels the module knows (as of its last answer).
    pub(super) fn labels(&self) -> Vec<String> {
        self.labels.clone()
    }

    /// Forwards `forget <label>` (or `forget all`).
    pub(super) fn forget(&mut self, label: &str) -> bool {
        let ok = self.call(&["forget", label], false).is_some();
        if ok {
            if label == "all" {
                self.labels.clear();
                self.sent.clear();
            } else {
                self.labels.retain(|l| l != label);
                self.sent.remove(label);
            }
        }
        ok
    }

    /// Forwards `save [path]` or `load [path]`: the module's reply, as it gave it.
    pub(super) fn pass(&mut self, request: &[String]) -> Vec<Value> {
        let values: Vec<Value> = request.iter().map(|w| Value::Str(w.clone())).collect();
        let reply = match self.rpc.call(&values) {
            Ok(v) => v,
            Err(e) => super::rpc::fail(&format!("detector {}: {e}", self.module)),
        };
        if request.first().map(String::as_str) == Some("load") {
            self.refresh_labels();
        }
        reply
    }

    /// Takes the detections that came from the module: each with its Stamp, for the loop to
    /// pass on; notes the module lost when they stop while it knows a class, and back when
    /// they come again.
    pub(super) fn take(&mut self, t: f64, frame: u64) -> Result<Vec<(Vec<Value>, Option<Stamp>)>> {
        self.now = (t, frame);
        let mut got = Vec::new();
        while let Some(m) = self.detections.read(Duration::ZERO).map_err(yarp_err)? {
            match m.bottle() {
                Ok(v) => got.push((v, m.stamp())),
                Err(e) => self.event(
                    "bad_input",
                    serde_json::json!({ "port": "detector/detections:i", "error": e.to_string() }),
                ),
            }
        }
        if !got.is_empty() {
            self.last_seen = Some(Instant::now());
            if let Some(missed) = self.lost.take() {
                self.refresh_labels();
                self.event(
                    "module_back",
                    serde_json::json!({ "module": self.module, "port": "detections:o", "missed_frames": missed }),
                );
            }
        } else if let Some(n) = &mut self.lost {
            *n += 1;
        } else if !self.labels.is_empty()
            && self
                .last_seen
                .is_some_and(|s| s.elapsed().as_secs_f64() > LOST_AFTER_S)
        {
            self.lost = Some(1);
            self.event(
                "module_lost",
                serde_json::json!({ "module": self.module, "port": "detections:o", "silent_s": LOST_AFTER_S }),
            );
        }
        Ok(got)
    }
}

impl Learner for RemoteDetector {
    fn collected(&mut self, frame: &Frame, a: &Annotation) -> Result<()> {
        self.now = (frame.timestamp_s, frame.id);
        let stamp = Stamp {
            seq: frame.id as i64,
            time: frame.timestamp_s,
        };
        self.annotations.write_stamped(&annotation_bottle(a), stamp);
        *self.sent.entry(a.label.clone()).or_default() += 1;
        Ok(())
    }

    fn train(&mut self, label: &str) -> Result<()> {
        let n = self.sent.get(label).copied().unwrap_or(0).to_string();
        let t0 = Instant::now();
        if let Some(v) = self.call(&["train", label, &n], true) {
            let s = v
                .get(2)
                .and_then(Value::as_f64)
                .unwrap_or_else(|| t0.elapsed().as_secs_f64());
            self.trained.push((label.to_string(), s));
            if !self.labels.iter().any(|l| l == label) {
                self.labels.push(label.to_string());
            }
        }
        Ok(())
    }
}

impl Learner for LoopDetector {
    fn collected(&mut self, frame: &Frame, a: &Annotation) -> Result<()> {
        match self {
            LoopDetector::Local(l) => l.collected(frame, a),
            LoopDetector::Remote(r) => r.collected(frame, a),
        }
    }

    fn train(&mut self, label: &str) -> Result<()> {
        match self {
            LoopDetector::Local(l) => l.train(label),
            LoopDetector::Remote(r) => r.train(label),
        }
    }
}

impl LoopDetector {
    /// The labels known.
    pub(super) fn labels(&self) -> Vec<String> {
        match self {
            LoopDetector::Local(l) => l.labels(),
            LoopDetector::Remote(r) => r.labels(),
        }
    }

    /// Seconds each training took.
    pub(super) fn trained(&self) -> Vec<(String, f64)> {
        match self {
            LoopDetector::Local(l) => l.trained.clone(),
            LoopDetector::Remote(r) => r.trained.clone(),
        }
    }

    /// The in-process detector's detections of `frame` (none with a module: its detections
    /// come on their own port).
    pub(super) fn detect(&mut self, frame: &Frame) -> Result<Option<Vec<Detection>>> {
        match self {
            LoopDetector::Local(l) if l.knows_any() => l.detect(frame).map(Some),
            _ => Ok(None),
        }
    }
}

/// `(frame label x_min y_min x_max y_max)`, as the loop's `annotations:o` sends it.
pub fn parse_annotation(v: &[Value]) -> Result<Annotation> {
    let bad = |problem: &str| PipelineError::AnnotationBottle {
        problem: problem.into(),
        text: socialteach_yarp::to_text(v),
    };
    let [frame, label, x0, y0, x1, y1] = v else {
        return Err(bad(
            "expected 6 values (frame label x_min y_min x_max y_max)",
        ));
    };
    let Some(frame) = frame.as_f64().filter(|f| *f >= 0.0 && f.fract() == 0.0) else {
        return Err(bad("a frame that is not a count"));
    };
    let Some(label) = label.as_str() else {
        return Err(bad("a label that is not a string"));
    };
    socialteach_types::Label::new(label).map_err(|e| bad(&e.to_string()))?;
    let num = |v: &Value| v.as_f64().filter(|x| x.is_finite());
    let (Some(x0), Some(y0), Some(x1), Some(y1)) = (num(x0), num(y0), num(x1), num(y1)) else {
        return Err(bad("a box that is not four finite numbers"));
    };
    let bbox = BBox::new(x0, y0, x1, y1).map_err(|e| bad(&e.to_string()))?;
    Ok(Annotation {
        frame_index: 0,
        frame_id: frame as u64,
        label: label.to_string(),
        bbox,
    })
}

/// The annotation Bottle of [`parse_annotation`].
pub fn annotation_bottle(a: &Annotation) -> Vec<Value> {
    let b = a.bbox;
    vec![
        Value::Int(a.frame_id as i64),
        Value::Str(a.label.clone()),
        Value::Float(b.x0),
        Value::Float(b.y0),
        Value::Float(b.x1),
        Value::Float(b.y1),
    ]
}
