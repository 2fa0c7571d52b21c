//! The loop's `rpc` port: requests are handed to the loop between frames (the port's own
//! thread never touches the loop's state) and answered from there.

use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::mpsc::{channel, Receiver, Sender};
use std::time::Duration;

use socialteach_detect::OnlineDetector;
use socialteach_types::Label;
use socialteach_yarp::{NameServer, Port, PortOptions, Value};

use super::remote::LoopDetector;
use super::{LiveConfig, LiveSummary};
use crate::machine::{Command, Speaker, Utterance};
use crate::teach::Stepper;
use crate::Result;

/// One request and where its reply goes.
#[derive(Debug)]
pub struct Rpc {
    /// The request's words, as a Bottle.
    pub request: Vec<Value>,
    /// Where the loop sends its reply (`[ok] ...` or `[fail] why`).
    pub reply: Sender<Vec<Value>>,
}

/// Opens `prefix/rpc`; its requests come out of the receiver.
pub(super) fn open(ns: &NameServer, config: &LiveConfig) -> Result<(Port, Receiver<Rpc>)> {
    open_port(ns, &format!("{}/rpc", config.prefix))
}

/// Opens the rpc port `name`: its requests come out of the receiver, to be answered from the
/// owner's loop (a request waits up to 30 s for its reply).
pub(crate) fn open_port(ns: &NameServer, name: &str) -> Result<(Port, Receiver<Rpc>)> {
    let (rpc_tx, rpc_rx) = channel::<Rpc>();
    let rpc_tx = std::sync::Mutex::new(rpc_tx);
    let port = Port::open(
        ns,
        name,
        PortOptions::rpc(move |req| {
            let (tx, rx) = channel();
            let sent = rpc_tx
                .lock()
                .map(|s| {
                    s.send(Rpc {
                        request: req.values.to_vec(),
                        reply: tx,
                    })
                    .is_ok()
                })
                .unwrap_or(false);
            if !sent {
                return vec![Value::Vocab("fail".into()), Value::Str("stopping".into())];
            }
            rx.recv_timeout(Duration::from_secs(30))
                .unwrap_or_else(|_| {
                    vec![
                        Value::Vocab("fail".into()),
                        Value::Str("busy (training?) for 30 s; try again".into()),
                    ]
                })
        }),
    )
    .map_err(crate::yarp_err)?;
    Ok((port, rpc_rx))
}

/// The words of a request (numbers as their text).
pub(crate) fn words(req: &[Value]) -> Vec<String> {
    req.iter()
        .map(|v| match v {
            Value::Str(s) | Value::Vocab(s) => s.clone(),
            other => socialteach_yarp::to_text(std::slice::from_ref(other)),
        })
        .collect()
}

/// An `[ok]` reply.
pub(crate) fn ok(v: Vec<Value>) -> Vec<Value> {
    let mut r = vec![Value::Vocab("ok".into())];
    r.extend(v);
    r
}

/// A `[fail]` reply saying why.
pub(crate) fn fail(msg: &str) -> Vec<Value> {
    vec![Value::Vocab("fail".into()), Value::Str(msg.into())]
}

const HELP: &[&str] = &[
    "help: this list",
    "status: state, frames, labels",
    "teachers: the enrolled teachers",
    "train <label>: learn the object the teacher shows (as if they said \"this is the <label>\")",
    "forget <label> | forget all: remove one or every learnt object",
    "enrol <name>: learn the face of the person in view (as if they said \"I am <name>\")",
    "forget teacher <name>: remove an enrolled teacher",
    "save [path]: write the detector model",
    "load [path]: read a detector model",
    "quit: stop the loop (the trace and model are written)",
];

/// What an rpc request may read and change of the loop.
pub(super) struct Context<'a> {
    pub(super) learner: &'a mut LoopDetector,
    pub(super) stepper: &'a Stepper,
    pub(super) sum: &'a LiveSummary,
    /// Commands for the machine, taken one per frame.
    pub(super) pending: &'a mut VecDeque<Utterance>,
    pub(super) quit: &'a mut bool,
    pub(super) config: &'a LiveConfig,
    /// The enrolled teachers.
    pub(super) teachers: &'a [&'a str],
}

/// Answers one request.
pub(super) fn command(req: &[Value], cx: Context<'_>) -> Vec<Value> {
    let Context {
        learner,
        stepper,
        sum,
        pending,
        quit,
        config,
        teachers,
    } = cx;
    let words = words(req);
    // A detection module saves and loads on its own machine, with its own default path.
    if let LoopDetector::Remote(r) = &mut *learner {
        if matches!(words.first().map(String::as_str), Some("save" | "load")) {
            return r.pass(&words);
        }
    }
    let arg = words.get(1).cloned();
    let default_model = || {
        config
            .model
            .clone()
            .or_else(|| config.out.as_ref().map(|d| d.join("model.json")))
    };
    match words.first().map(String::as_str) {
        Some("help") => HELP.iter().map(|s| Value::Str(s.to_string())).collect(),
        Some("status") => ok(vec![
            Value::List(vec![
                Value::Str("state".into()),
                Value::Str(format!("{:?}", stepper.machine().state())),
            ]),
            Value::List(vec![
                Value::Str("frames".into()),
                Value::Int(sum.frames as i64),
            ]),
            Value::List(
                std::iter::once(Value::Str("labels".into()))
                    .chain(learner.labels().into_iter().map(Value::Str))
                    .collect(),
            ),
        ]),
        Some("train") => match arg {
            Some(l) if Label::new(&l).is_ok() => {
                pending.push_back(Utterance::sure(
                    Command::ThisIs(l.clone()),
                    Speaker::Teacher,
                ));
                ok(vec![Value::Str(l)])
            }
            Some(l) => fail(&format!("{l:?} is not a valid label")),
            None => fail("train needs a label"),
        },
        Some("teachers") => ok(teachers.iter().map(|t| Value::Str(t.to_string())).collect()),
        Some("enrol") => match arg {
            Some(n) if !n.trim().is_empty() => {
                pending.push_back(Utterance::sure(Command::IAm(n.clone()), Speaker::Teacher));
                ok(vec![Value::Str(n)])
            }
            _ => fail("enrol needs a name"),
        },
        Some("forget") => match arg.as_deref() {
            Some("teacher") => match words.get(2) {
                Some(n) if teachers.contains(&n.as_str()) => {
                    pending.push_back(Utterance::sure(
                        Command::ForgetTeacher(n.clone()),
                        Speaker::Teacher,
                    ));
                    ok(vec![Value::Str(n.clone())])
                }
                Some(n) => fail(&format!("{n} is not a known teacher")),
                None => fail("forget teacher needs a name"),
            },
            Some("all") => {
                pending.push_back(Utterance::sure(Command::ForgetAll, Speaker::Teacher));
                ok(vec![])
            }
            Some(l) => {
                if learner.labels().iter().any(|k| k == l) {
                    pending.push_back(Utterance::sure(
                        Command::Forget(l.to_string()),
                        Speaker::Teacher,
                    ));
                    ok(vec![Value::Str(l.into())])
                } else {
                    fail(&format!("{l} is not a known object"))
                }
            }
            None => fail("forget needs a label or all"),
        },
        Some("save") => match arg.map(PathBuf::from).or_else(default_model) {
            Some(p) => match learner {
                LoopDetector::Local(l) => match l.detector.save(&p) {
                    Ok(()) => ok(vec![Value::Str(p.display().to_string())]),
                    Err(e) => fail(&e.to_string()),
                },
                LoopDetector::Remote(r) => r.pass(&words),
            },
            None => fail("save needs a path (no --model or --out given)"),
        },
        Some("load") => match arg.map(PathBuf::from).or_else(default_model) {
            Some(p) => match learner {
                LoopDetector::Local(l) => match OnlineDetector::load(&p) {
                    Ok(d) => {
                        l.detector = d;
                        ok(vec![Value::Str(p.display().to_string())])
                    }
                    Err(e) => fail(&e.to_string()),
                },
                LoopDetector::Remote(r) => r.pass(&words),
            },
            None => fail("load needs a path"),
        },
        Some("quit") => {
            *quit = true;
            ok(vec![])
        }
        Some(other) => fail(&format!("unknown command {other:?}; try help")),
        None => fail("empty request; try help"),
    }
}
