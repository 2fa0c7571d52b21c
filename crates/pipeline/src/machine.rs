//! The state machine (paper Fig. 2): the only orchestrator. It reads each frame's social cues
//! and what was said, and answers with actions; every transition goes to a trace.
//!
//! Idle -> (teacher recognised + eye-contact event) -> Engaged -> ("this is the X") ->
//! SelectingHand (a confident hand choice; else ask again) -> Acquiring (one annotated frame
//! per accepted frame, up to a target) -> Training -> Idle. "What is this?", "forget the X",
//! "forget all objects" and "where is the X" are answered from Engaged. Losing the teacher
//! pauses the current step; losing them for longer aborts it. Timeouts everywhere.
//!
//! Confirmation turns (Confirming): an unsure recognition of "this is the X" makes the robot
//! ask "Did you say the X?" before it starts; a hand choice that stays below the needed
//! confidence but above `confirm_hand_min` makes it ask "Is the X in your left hand?" instead
//! of asking the teacher to look again ("no" means the other hand). An unanswered question
//! times out back to where it was asked.
//!
//! Enrolment (paper Sec. III B, on line): "I am NAME" (from the teacher, or unlocalised with
//! someone in view) starts Enrolling: each frame the face of the person in eye contact (or the
//! only face in view) goes to the recogniser, which retrains after each batch; the robot says
//! when it knows them and goes back to Idle. A person the robot does not know who keeps eye
//! contact with it while it is idle is asked who they are. "Forget teacher NAME" removes one.

use serde::{Deserialize, Serialize};
use socialteach_social::FrameCues;
use socialteach_types::Hand;

/// What the robot says when it engages with the teacher (a scripted teacher waits for it).
pub const GREETING: &str = "Hello! I am listening.";

/// A command, from speech or typed: the one grammar every channel shares.
pub use socialteach_speech::Command;

/// Parses the iCub demos' phrases with the grammar every channel shares
/// (`socialteach_speech::command`; case and punctuation ignored, labels may be spoken with
/// spaces for underscores).
pub fn parse_command(text: &str) -> Option<Command> {
    socialteach_speech::parse(text)
}

/// What the robot says to a person it does not know who keeps eye contact with it.
pub const WHO_ARE_YOU: &str = "Hello! I do not know you yet. Who are you?";

/// Who spoke.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Speaker {
    /// The teacher (localised, or the channel speaks for them: typed, rpc).
    Teacher,
    /// Someone else.
    Other,
    /// No localisation: accepted only while engaged with the teacher.
    Unknown,
}

/// Something said, by whom, and how sure the recogniser was.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Utterance {
    /// The command.
    pub command: Command,
    /// Who said it.
    pub speaker: Speaker,
    /// Whether the recogniser was sure of it (typed commands are); an unsure "this is the X"
    /// is confirmed before the robot acts on it.
    #[serde(default = "sure")]
    pub confident: bool,
}

fn sure() -> bool {
    true
}

impl Utterance {
    /// A command the robot is sure it heard.
    pub fn sure(command: Command, speaker: Speaker) -> Self {
        Self {
            command,
            speaker,
            confident: true,
        }
    }
}

/// The state machine's thresholds and timeouts.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MachineParams {
    /// Hand-selection confidence needed.
    pub hand_confidence: f64,
    /// Consecutive confident, agreeing hand choices needed.
    pub hand_frames: usize,
    /// Ask again after this long without a confident hand, seconds; give up after `asks`.
    pub hand_timeout_s: f64,
    /// Times to ask before giving up.
    pub asks: usize,
    /// Accepted frames to collect per object.
    pub target_frames: usize,
    /// Give up acquiring after this long, seconds.
    pub acquire_timeout_s: f64,
    /// After this many frames in a row without an annotation, ask again which object
    /// (back to hand selection): the hand was probably the wrong one.
    pub max_misses: usize,
    /// Back to Idle when no command comes for this long, seconds.
    pub engaged_timeout_s: f64,
    /// Pause after the teacher is lost this long; abort after `abort_s`.
    pub pause_s: f64,
    /// Abort what is under way after the teacher is lost this long, seconds.
    pub abort_s: f64,
    /// Skip hand selection (the distance-based baseline segments the closest blob).
    pub select_hand: bool,
    /// Sense-of-agency experiments: every robot reaction (speech, looking at the teacher,
    /// looking away) is emitted this long after its cause, seconds.
    pub reaction_delay_s: f64,
    /// Gaze aversion: while engaged, look away for `aversion_s` after this long of looking
    /// at the teacher (people break eye contact after 3-4 s), seconds; `None`: never.
    pub aversion_after_s: Option<f64>,
    /// How long the robot looks away, seconds.
    pub aversion_s: f64,
    /// A hand choice at least this confident (but under `hand_confidence`) at the hand
    /// timeout is confirmed by asking ("Is the X in your left hand?").
    pub confirm_hand_min: f64,
    /// An unanswered confirmation question times out after this long, seconds.
    pub confirm_timeout_s: f64,
    /// Give up enrolling a teacher after this long, seconds (a batch of 300 faces takes 10 s
    /// at 30 frames per second).
    #[serde(default = "enrol_timeout_s")]
    pub enrol_timeout_s: f64,
    /// Ask a person the robot does not know who they are after an eye-contact episode.
    #[serde(default = "sure")]
    pub ask_strangers: bool,
}

fn enrol_timeout_s() -> f64 {
    60.0
}

impl socialteach_types::params::ParamGuard for MachineParams {
    type Checked = ();

    /// Confidences 0 to 1 (a `confirm_hand_min` above `hand_confidence` turns the confirmation
    /// off), counts at least 1, times finite (timeouts > 0, delays >= 0).
    fn check(&self) -> std::result::Result<(), socialteach_types::params::ParamError> {
        use socialteach_types::params::{at_least, non_negative, positive, ParamError};
        let unit = |name: &str, v: f64| {
            if (0.0..=1.0).contains(&v) {
                Ok(())
            } else {
                Err(ParamError::new(name, v, "must be 0 to 1"))
            }
        };
        unit("hand_confidence", self.hand_confidence)?;
        unit("confirm_hand_min", self.confirm_hand_min)?;
        at_least("hand_frames", self.hand_frames, 1)?;
        at_least("asks", self.asks, 1)?;
        at_least("target_frames", self.target_frames, 1)?;
        at_least("max_misses", self.max_misses, 1)?;
        for (name, v) in [
            ("hand_timeout_s", self.hand_timeout_s),
            ("acquire_timeout_s", self.acquire_timeout_s),
            ("engaged_timeout_s", self.engaged_timeout_s),
            ("pause_s", self.pause_s),
            ("abort_s", self.abort_s),
            ("confirm_timeout_s", self.confirm_timeout_s),
            ("enrol_timeout_s", self.enrol_timeout_s),
        ] {
            positive(name, v)?;
        }
        non_negative("reaction_delay_s", self.reaction_delay_s)?;
        if let Some(a) = self.aversion_after_s {
            positive("aversion_after_s", a)?;
        }
        non_negative("aversion_s", self.aversion_s)?;
        Ok(())
    }
}

impl Default for MachineParams {
    fn default() -> Self {
        Self {
            hand_confidence: 0.8,
            hand_frames: 4,
            hand_timeout_s: 4.0,
            asks: 2,
            target_frames: 60,
            acquire_timeout_s: 30.0,
            max_misses: 8,
            engaged_timeout_s: 15.0,
            pause_s: 1.0,
            abort_s: 5.0,
            select_hand: true,
            reaction_delay_s: 0.0,
            aversion_after_s: None,
            aversion_s: 1.0,
            confirm_hand_min: 0.55,
            confirm_timeout_s: 6.0,
            enrol_timeout_s: enrol_timeout_s(),
            ask_strangers: true,
        }
    }
}

/// What a confirmation turn asks.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "question", rename_all = "snake_case")]
pub enum Question {
    /// "Did you say the X?"
    Label {
        /// The object heard.
        label: String,
    },
    /// "Is the X in your left hand?"; `asked` carries over from hand selection.
    Hand {
        /// The object.
        label: String,
        /// The hand asked about.
        hand: Hand,
        /// Questions asked so far in this hand selection.
        asked: usize,
    },
}

/// Where the interaction is.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "state", rename_all = "snake_case")]
pub enum State {
    /// Waiting for the teacher's eye contact (or someone's "I am NAME").
    Idle,
    /// Engaged with the teacher, listening.
    Engaged {
        /// Since when.
        since_s: f64,
    },
    /// Told "this is the X": waiting for a confident hand choice.
    SelectingHand {
        /// The object.
        label: String,
        /// Since when.
        since_s: f64,
        /// Times asked to look again.
        asked: usize,
        /// Consecutive confident, agreeing choices.
        streak: usize,
        /// The last confident choice.
        last: Option<Hand>,
    },
    /// Collecting annotated frames of the object.
    Acquiring {
        /// The object.
        label: String,
        /// The hand that holds it (`None`: the baseline's closest blob).
        hand: Option<Hand>,
        /// Since when.
        since_s: f64,
        /// Frames accepted so far.
        collected: usize,
        /// Frames in a row without an annotation.
        misses: usize,
    },
    /// The detector learns the object.
    Training {
        /// The object.
        label: String,
    },
    /// Waiting for the answer to a question.
    Confirming {
        /// The question.
        question: Question,
        /// When it was asked.
        since_s: f64,
    },
    /// Collecting the faces of `name` (after "I am NAME").
    Enrolling {
        /// The name given.
        name: String,
        /// Since when.
        since_s: f64,
        /// Training rounds so far.
        rounds: usize,
    },
}

impl State {
    /// The state's name in traces (`idle`, `engaged`, ...).
    pub fn name(&self) -> &'static str {
        match self {
            State::Idle => "idle",
            State::Engaged { .. } => "engaged",
            State::SelectingHand { .. } => "selecting_hand",
            State::Acquiring { .. } => "acquiring",
            State::Training { .. } => "training",
            State::Confirming { .. } => "confirming",
            State::Enrolling { .. } => "enrolling",
        }
    }
}

/// What the robot does.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "action", rename_all = "snake_case")]
pub enum Action {
    /// Say something (iSpeak).
    Say {
        /// The words.
        text: String,
    },
    /// Look at the teacher's face.
    LookAtTeacher,
    /// Break eye contact (gaze aversion).
    LookAway,
    /// Annotate this frame: the object in `hand` (or the closest blob when `None`).
    Collect {
        /// The object.
        label: String,
        /// Its hand.
        hand: Option<Hand>,
    },
    /// Learn the object from its collected frames.
    Train {
        /// The object.
        label: String,
    },
    /// Say what is in view ("what is this?").
    Detect,
    /// Look for an object ("where is the X?").
    Locate {
        /// The object.
        label: String,
    },
    /// Remove an object from the detector.
    Forget {
        /// The object.
        label: String,
    },
    /// Remove every object.
    ForgetAll,
    /// Give the recogniser this frame's face of the person being enrolled as `name`.
    EnrolFace {
        /// The person.
        name: String,
    },
    /// Enrolment of `name` stopped before it ended: drop the faces collected.
    AbandonEnrolment {
        /// The person.
        name: String,
    },
    /// Remove teacher `name` (their faces and model).
    ForgetTeacher {
        /// The teacher.
        name: String,
    },
}

/// How enrolment went on a frame, as the recogniser reports it to the machine.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "progress", rename_all = "snake_case")]
pub enum EnrolProgress {
    /// The name is a teacher the recogniser knows already.
    AlreadyKnown,
    /// A batch was complete and the recogniser trained on it.
    Round {
        /// The round's validation accuracy.
        validation_accuracy: f64,
        /// Whether it reached the target (enrolment ends).
        enrolled: bool,
    },
}

/// One line of the trace.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Transition {
    /// When, seconds.
    pub t_s: f64,
    /// The state before.
    pub from: String,
    /// The state after (the same for a note).
    pub to: String,
    /// Why.
    pub why: String,
}

/// The state machine (paper Fig. 2), with its trace.
#[derive(Clone, Debug)]
pub struct Machine {
    /// Its parameters.
    pub params: MachineParams,
    state: State,
    lost_since: Option<f64>,
    paused: bool,
    trace: Vec<Transition>,
    /// Reactions waiting for their delay: (due time, action).
    pending: Vec<(f64, Action)>,
    /// Since when the robot looks at the teacher, and until when it looks away.
    looking_since: Option<f64>,
    averted_until: Option<f64>,
}

impl Machine {
    /// A machine in Idle.
    pub fn new(params: MachineParams) -> Self {
        Self {
            params,
            state: State::Idle,
            lost_since: None,
            paused: false,
            trace: Vec::new(),
            pending: Vec::new(),
            looking_since: None,
            averted_until: None,
        }
    }

    /// The current state.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// Every transition and note so far.
    pub fn trace(&self) -> &[Transition] {
        &self.trace
    }

    /// Whether the teacher is lost and the current step paused.
    pub fn is_paused(&self) -> bool {
        self.paused
    }

    fn go(&mut self, t_s: f64, to: State, why: impl Into<String>) {
        self.trace.push(Transition {
            t_s,
            from: self.state.name().into(),
            to: to.name().into(),
            why: why.into(),
        });
        self.state = to;
    }

    fn note(&mut self, t_s: f64, why: impl Into<String>) {
        let n = self.state.name().to_string();
        self.trace.push(Transition {
            t_s,
            from: n.clone(),
            to: n,
            why: why.into(),
        });
    }

    /// The collector reports whether the frame asked for by `Collect` gave an annotation that
    /// passed the quality filter.
    pub fn collected(&mut self, t_s: f64, accepted: bool) -> Vec<Action> {
        let target = self.params.target_frames;
        let max_misses = self.params.max_misses;
        if let State::Acquiring {
            label,
            collected,
            misses,
            hand,
            ..
        } = &mut self.state
        {
            if accepted {
                *collected += 1;
                *misses = 0;
            } else {
                *misses += 1;
            }
            if *misses >= max_misses && hand.is_some() && *collected == 0 {
                let label = label.clone();
                self.go(
                    t_s,
                    State::SelectingHand {
                        label: label.clone(),
                        since_s: t_s,
                        asked: 0,
                        streak: 0,
                        last: None,
                    },
                    format!("nothing in that hand for {max_misses} frames: select again"),
                );
                return vec![Action::Say {
                    text: format!("I cannot see the {label}; please look at it."),
                }];
            }
            if *collected >= target {
                let label = label.clone();
                self.go(
                    t_s,
                    State::Training {
                        label: label.clone(),
                    },
                    format!("{target} frames collected"),
                );
                return vec![
                    Action::Say {
                        text: format!("I have seen the {label}; let me learn it."),
                    },
                    Action::Train { label },
                ];
            }
        }
        Vec::new()
    }

    /// The detector finished training.
    pub fn trained(&mut self, t_s: f64) -> Vec<Action> {
        if let State::Training { label } = &self.state {
            let label = label.clone();
            self.go(t_s, State::Idle, format!("learnt {label}"));
            return vec![Action::Say {
                text: format!("Now I know the {label}."),
            }];
        }
        Vec::new()
    }

    /// The recogniser's answer to `EnrolFace`: a round trained, or the name already known.
    pub fn enrol_progress(&mut self, t_s: f64, progress: EnrolProgress) -> Vec<Action> {
        let State::Enrolling { name, rounds, .. } = &mut self.state else {
            return Vec::new();
        };
        let name = name.clone();
        match progress {
            EnrolProgress::AlreadyKnown => {
                self.go(t_s, State::Idle, format!("{name} is already a teacher"));
                vec![Action::Say {
                    text: format!("I know you already, {name}."),
                }]
            }
            EnrolProgress::Round {
                validation_accuracy,
                enrolled,
            } => {
                *rounds += 1;
                let round = *rounds;
                if enrolled {
                    self.go(
                        t_s,
                        State::Idle,
                        format!(
                            "enrolled {name}: validation accuracy {validation_accuracy:.3} after {round} round(s)"
                        ),
                    );
                    vec![Action::Say {
                        text: format!("Nice to meet you, {name}. Now I know you."),
                    }]
                } else {
                    self.note(
                        t_s,
                        format!(
                            "{name}: round {round}, validation accuracy {validation_accuracy:.3}: more faces"
                        ),
                    );
                    Vec::new()
                }
            }
        }
    }

    /// One frame: the social cues and, possibly, an utterance. Robot reactions come out after
    /// `reaction_delay_s`; collection and training requests at once.
    pub fn step(&mut self, cues: &FrameCues, said: Option<&Utterance>) -> Vec<Action> {
        let t = cues.t_s;
        let mut out = self.decide(cues, said);
        self.aversion(t, &mut out);
        let delay = self.params.reaction_delay_s;
        let (react, now): (Vec<Action>, Vec<Action>) = out.into_iter().partition(|a| {
            matches!(
                a,
                Action::Say { .. } | Action::LookAtTeacher | Action::LookAway
            )
        });
        self.pending
            .extend(react.into_iter().map(|a| (t + delay, a)));
        let mut released = Vec::new();
        self.pending.retain(|(due, a)| {
            if *due <= t + 1e-9 {
                released.push(a.clone());
                false
            } else {
                true
            }
        });
        released.extend(now);
        released
    }

    /// Gaze aversion while engaged: look away after `aversion_after_s` of looking at the
    /// teacher, back after `aversion_s`.
    fn aversion(&mut self, t: f64, out: &mut Vec<Action>) {
        if out.contains(&Action::LookAtTeacher) {
            self.looking_since = Some(t);
            self.averted_until = None;
        }
        if !matches!(self.state, State::Engaged { .. }) {
            self.looking_since = None;
            self.averted_until = None;
            return;
        }
        let Some(after) = self.params.aversion_after_s else {
            return;
        };
        if let Some(until) = self.averted_until {
            if t >= until {
                self.averted_until = None;
                self.looking_since = Some(t);
                self.note(t, "gaze aversion over: look at the teacher again");
                out.push(Action::LookAtTeacher);
            }
        } else if let Some(since) = self.looking_since {
            if t - since >= after {
                self.averted_until = Some(t + self.params.aversion_s);
                self.note(
                    t,
                    format!("gaze aversion after {:.1} s of eye contact", t - since),
                );
                out.push(Action::LookAway);
            }
        }
    }

    fn decide(&mut self, cues: &FrameCues, said: Option<&Utterance>) -> Vec<Action> {
        let t = cues.t_s;
        let p = self.params;
        let mut out = Vec::new();
        // Teacher loss: pause, then abort whatever is under way.
        let teacher_seen = cues.teacher.is_some();
        if teacher_seen {
            if self.paused {
                self.paused = false;
                self.note(t, "teacher found again: resume");
            }
            self.lost_since = None;
        } else if !matches!(
            self.state,
            State::Idle | State::Training { .. } | State::Enrolling { .. }
        ) {
            let since = *self.lost_since.get_or_insert(t);
            if t - since >= p.abort_s {
                self.paused = false;
                self.lost_since = None;
                self.go(
                    t,
                    State::Idle,
                    format!("teacher lost for {:.1} s: abort", t - since),
                );
                out.push(Action::Say {
                    text: "I lost you; let us start again.".into(),
                });
                return out;
            }
            if t - since >= p.pause_s && !self.paused {
                self.paused = true;
                self.note(t, "teacher lost: pause");
            }
        }
        if self.paused {
            return out;
        }
        // Speech counts only from the teacher (or unlocalised while engaged with them); a
        // person introducing themselves, or asking to forget a teacher, needs only to be in
        // view.
        let someone_in_view = cues.scores.iter().any(Option::is_some);
        let command = said.and_then(|u| match (u.speaker, &u.command) {
            (Speaker::Teacher, _) => Some(u.command.clone()),
            (Speaker::Unknown, Command::IAm(_) | Command::ForgetTeacher(_)) if someone_in_view => {
                Some(u.command.clone())
            }
            (Speaker::Unknown, _) if teacher_seen && !matches!(self.state, State::Idle) => {
                Some(u.command.clone())
            }
            _ => None,
        });
        if said.is_some() && command.is_none() {
            self.note(t, "speech not from the teacher: ignored");
        }
        match self.state.clone() {
            State::Idle => {
                match command {
                    Some(Command::IAm(name)) => {
                        self.start_enrolling(t, name, &mut out);
                        return out;
                    }
                    Some(Command::ForgetTeacher(name)) => {
                        self.forget_teacher(t, name, &mut out);
                        return out;
                    }
                    _ => {}
                }
                if cues.gaze.event && !teacher_seen {
                    self.note(t, "eye contact without a recognised teacher: ignored");
                }
                let stranger_event = cues.stranger.is_some_and(|s| s.gaze.event);
                if stranger_event && p.ask_strangers && !teacher_seen {
                    self.note(t, "eye contact with someone unknown: ask who they are");
                    out.push(Action::Say {
                        text: WHO_ARE_YOU.into(),
                    });
                }
                if cues.gaze.event && teacher_seen {
                    self.go(
                        t,
                        State::Engaged { since_s: t },
                        "eye contact with the teacher",
                    );
                    out.push(Action::LookAtTeacher);
                    out.push(Action::Say {
                        text: GREETING.into(),
                    });
                }
            }
            State::Engaged { since_s } => match command {
                Some(Command::ThisIs(label)) => self.told(t, label, said, &mut out),
                Some(Command::WhatIsThis) => out.push(Action::Detect),
                Some(Command::WhereIs(label)) => out.push(Action::Locate { label }),
                Some(Command::Forget(label)) => out.push(Action::Forget { label }),
                Some(Command::ForgetAll) => out.push(Action::ForgetAll),
                Some(Command::Yes | Command::No) => {
                    self.note(t, "yes / no with no question asked: ignored");
                }
                Some(Command::IAm(name)) => self.start_enrolling(t, name, &mut out),
                Some(Command::ForgetTeacher(name)) => self.forget_teacher(t, name, &mut out),
                None => {
                    if t - since_s >= p.engaged_timeout_s {
                        self.go(t, State::Idle, "no command: timeout");
                    }
                }
            },
            State::SelectingHand {
                label,
                since_s,
                asked,
                streak,
                last,
            } => {
                let choice = cues
                    .hand
                    .filter(|h| h.confidence >= p.hand_confidence)
                    .map(|h| h.hand);
                let streak = match (choice, last) {
                    (Some(c), Some(l)) if c == l => streak + 1,
                    (Some(_), _) => 1,
                    (None, _) => 0,
                };
                if let (Some(hand), true) = (choice, streak >= p.hand_frames) {
                    let why = format!("the teacher looks at their {} hand", hand.name());
                    self.acquire_with(t, label, hand, why, &mut out);
                } else if t - since_s >= p.hand_timeout_s {
                    let unsure = cues.hand.filter(|h| {
                        h.confidence >= p.confirm_hand_min && h.confidence < p.hand_confidence
                    });
                    if let (Some(h), true) = (unsure, asked < p.asks) {
                        self.go(
                            t,
                            State::Confirming {
                                question: Question::Hand {
                                    label: label.clone(),
                                    hand: h.hand,
                                    asked: asked + 1,
                                },
                                since_s: t,
                            },
                            format!(
                                "unsure of the hand ({} at {:.2}): ask",
                                h.hand.name(),
                                h.confidence
                            ),
                        );
                        out.push(Action::Say {
                            text: format!("Is the {label} in your {} hand?", h.hand.name()),
                        });
                    } else if asked >= p.asks {
                        self.go(t, State::Idle, "no confident hand: give up");
                        out.push(Action::Say {
                            text: "I cannot tell which object you mean.".into(),
                        });
                    } else {
                        self.go(
                            t,
                            State::SelectingHand {
                                label: label.clone(),
                                since_s: t,
                                asked: asked + 1,
                                streak: 0,
                                last: None,
                            },
                            "no confident hand: ask again",
                        );
                        out.push(Action::Say {
                            text: format!("Please look at the {label} you are holding."),
                        });
                    }
                } else {
                    self.state = State::SelectingHand {
                        label,
                        since_s,
                        asked,
                        streak,
                        last: choice,
                    };
                }
            }
            State::Acquiring {
                label,
                hand,
                since_s,
                ..
            } => {
                if t - since_s >= p.acquire_timeout_s {
                    self.go(t, State::Idle, "acquisition timeout");
                    out.push(Action::Say {
                        text: format!("I could not see the {label} well enough."),
                    });
                } else {
                    out.push(Action::Collect { label, hand });
                }
            }
            State::Training { .. } => {}
            State::Confirming { question, since_s } => {
                self.confirming(t, question, since_s, command, said, &mut out);
            }
            State::Enrolling { name, since_s, .. } => {
                if t - since_s >= p.enrol_timeout_s {
                    self.go(t, State::Idle, format!("enrolment of {name}: timeout"));
                    out.push(Action::AbandonEnrolment { name: name.clone() });
                    out.push(Action::Say {
                        text: format!("Sorry, {name}, I could not see your face well enough."),
                    });
                } else {
                    out.push(Action::EnrolFace { name });
                }
            }
        }
        out
    }

    /// "I am NAME": collect their faces from the next frame on.
    fn start_enrolling(&mut self, t: f64, name: String, out: &mut Vec<Action>) {
        self.go(
            t,
            State::Enrolling {
                name: name.clone(),
                since_s: t,
                rounds: 0,
            },
            format!("told: I am {name}"),
        );
        out.push(Action::Say {
            text: format!("Hello, {name}! Please look at me while I learn your face."),
        });
    }

    /// "Forget teacher NAME".
    fn forget_teacher(&mut self, t: f64, name: String, out: &mut Vec<Action>) {
        self.note(t, format!("told: forget teacher {name}"));
        out.push(Action::ForgetTeacher { name: name.clone() });
        out.push(Action::Say {
            text: format!("I will not recognise {name} any more."),
        });
    }

    /// "This is the X": asked back when the recogniser was unsure, else teaching starts.
    fn told(&mut self, t: f64, label: String, said: Option<&Utterance>, out: &mut Vec<Action>) {
        if said.is_some_and(|u| !u.confident) {
            out.push(Action::Say {
                text: format!("Did you say the {label}?"),
            });
            let why = format!("unsure it heard: this is the {label}");
            self.go(
                t,
                State::Confirming {
                    question: Question::Label { label },
                    since_s: t,
                },
                why,
            );
        } else {
            let why = format!("told: this is the {label}");
            self.start_teaching(t, label, why, out);
        }
    }

    /// From "this is the X" (heard, or confirmed): hand selection, or for the baseline the
    /// closest blob at once.
    fn start_teaching(&mut self, t: f64, label: String, why: String, out: &mut Vec<Action>) {
        if self.params.select_hand {
            self.go(
                t,
                State::SelectingHand {
                    label,
                    since_s: t,
                    asked: 0,
                    streak: 0,
                    last: None,
                },
                why,
            );
        } else {
            self.go(
                t,
                State::Acquiring {
                    label: label.clone(),
                    hand: None,
                    since_s: t,
                    collected: 0,
                    misses: 0,
                },
                format!("{why} (closest blob)"),
            );
            out.push(Action::Collect { label, hand: None });
        }
    }

    fn acquire_with(
        &mut self,
        t: f64,
        label: String,
        hand: Hand,
        why: String,
        out: &mut Vec<Action>,
    ) {
        self.go(
            t,
            State::Acquiring {
                label: label.clone(),
                hand: Some(hand),
                since_s: t,
                collected: 0,
                misses: 0,
            },
            why,
        );
        out.push(Action::Collect {
            label,
            hand: Some(hand),
        });
    }

    /// The answer (or its absence) to a confirmation question.
    fn confirming(
        &mut self,
        t: f64,
        question: Question,
        since_s: f64,
        command: Option<Command>,
        said: Option<&Utterance>,
        out: &mut Vec<Action>,
    ) {
        let timeout = self.params.confirm_timeout_s;
        match (question, command) {
            (Question::Label { label }, Some(Command::Yes)) => {
                self.start_teaching(
                    t,
                    label.clone(),
                    format!("confirmed: this is the {label}"),
                    out,
                );
            }
            (Question::Label { .. }, Some(Command::No)) => {
                self.go(
                    t,
                    State::Engaged { since_s: t },
                    "not what was said: listen again",
                );
                out.push(Action::Say {
                    text: "Sorry. Please tell me again.".into(),
                });
            }
            // Said again instead of yes / no: as if heard anew.
            (Question::Label { .. }, Some(Command::ThisIs(label))) => {
                self.told(t, label, said, out);
            }
            (Question::Hand { label, hand, .. }, Some(Command::Yes)) => {
                let why = format!("confirmed: the {label} is in the {} hand", hand.name());
                self.acquire_with(t, label, hand, why, out);
            }
            (Question::Hand { label, hand, .. }, Some(Command::No)) => {
                let other = match hand {
                    Hand::Left => Hand::Right,
                    Hand::Right => Hand::Left,
                };
                let why = format!("not the {} hand: the {} one", hand.name(), other.name());
                out.push(Action::Say {
                    text: format!("The one in your {} hand, then.", other.name()),
                });
                self.acquire_with(t, label, other, why, out);
            }
            (question, _) if t - since_s >= timeout => match question {
                Question::Label { .. } => {
                    self.go(t, State::Engaged { since_s: t }, "no answer: listen again");
                }
                Question::Hand { label, asked, .. } => {
                    self.go(
                        t,
                        State::SelectingHand {
                            label,
                            since_s: t,
                            asked,
                            streak: 0,
                            last: None,
                        },
                        "no answer: select the hand again",
                    );
                }
            },
            (question, other) => {
                if other.is_some() {
                    self.note(t, "not an answer to the question: ignored");
                }
                self.state = State::Confirming { question, since_s };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_demo_phrases() {
        assert_eq!(
            parse_command("This is the mustard bottle."),
            Some(Command::ThisIs("mustard_bottle".into()))
        );
        assert_eq!(parse_command("what is this?"), Some(Command::WhatIsThis));
        assert_eq!(
            parse_command("Forget all objects"),
            Some(Command::ForgetAll)
        );
        assert_eq!(
            parse_command("where is the 025_mug"),
            Some(Command::WhereIs("025_mug".into()))
        );
        assert_eq!(
            parse_command("I am Giulia"),
            Some(Command::IAm("giulia".into()))
        );
        assert_eq!(parse_command("this is the "), None);
        assert_eq!(parse_command("hello robot"), None);
    }
}
