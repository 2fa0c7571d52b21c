//! Scripted sessions through the state machine; the traces are snapshots.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a failure is the report

use socialteach_pipeline::machine::{
    Action, Command, EnrolProgress, Machine, MachineParams, Speaker, Utterance, WHO_ARE_YOU,
};
use socialteach_social::gaze::GazeStep;
use socialteach_social::hand::HandChoice;
use socialteach_social::teacher::{Found, TeacherObs};
use socialteach_social::{FrameCues, Stranger};
use socialteach_types::Hand;

const DT: f64 = 1.0 / 7.0;

/// One scripted frame.
#[derive(Clone, Copy, Default)]
struct F {
    teacher: bool,
    event: bool,
    hand: Option<(Hand, f64)>,
    /// An unknown face in view: `Some(event)` (its eye-contact event on this frame).
    stranger: Option<bool>,
}

fn cues(i: usize, f: F) -> FrameCues {
    FrameCues {
        t_s: i as f64 * DT,
        scores: vec![if f.teacher {
            Some(0.9)
        } else if f.stranger.is_some() {
            Some(0.05)
        } else {
            None
        }],
        teacher: f.teacher.then_some(TeacherObs {
            skeleton: 0,
            found: Found::Face,
            score: 0.9,
        }),
        gaze: GazeStep {
            probability: Some(if f.event { 0.9 } else { 0.1 }),
            eye_contact: f.event,
            episode_s: None,
            event: f.event,
        },
        hand: f
            .hand
            .map(|(hand, confidence)| HandChoice { hand, confidence }),
        ambiguous: false,
        stranger: f.stranger.map(|event| Stranger {
            skeleton: 0,
            gaze: GazeStep {
                probability: Some(0.9),
                eye_contact: true,
                episode_s: None,
                event,
            },
        }),
    }
}

struct Script {
    m: Machine,
    i: usize,
    said: Vec<String>,
}

impl Script {
    fn new(params: MachineParams) -> Self {
        Self {
            m: Machine::new(params),
            i: 0,
            said: Vec::new(),
        }
    }

    fn frames(&mut self, n: usize, f: F, utter: Option<(Command, Speaker)>) -> Vec<Action> {
        self.frames_heard(n, f, utter.map(|(c, s)| Utterance::sure(c, s)))
    }

    /// Like `frames`, with the utterance as the recogniser gave it (sure or not).
    fn frames_heard(&mut self, n: usize, f: F, utter: Option<Utterance>) -> Vec<Action> {
        let mut all = Vec::new();
        for k in 0..n {
            let u = if k == 0 { utter.clone() } else { None };
            let a = self.m.step(&cues(self.i, f), u.as_ref());
            self.i += 1;
            all.extend(a);
        }
        for a in &all {
            if let Action::Say { text } = a {
                self.said.push(text.clone());
            }
        }
        all
    }

    fn t(&self) -> f64 {
        self.i as f64 * DT
    }
}

fn seen() -> F {
    F {
        teacher: true,
        ..F::default()
    }
}

#[test]
fn engages_on_the_teacher_learns_and_goes_back_to_idle() {
    let mut s = Script::new(MachineParams {
        target_frames: 3,
        ..MachineParams::default()
    });
    s.frames(5, seen(), None);
    let a = s.frames(
        1,
        F {
            teacher: true,
            event: true,
            ..F::default()
        },
        None,
    );
    assert!(a.contains(&Action::LookAtTeacher));
    // A bystander speaks: ignored. Then the teacher.
    s.frames(
        2,
        seen(),
        Some((Command::ThisIs("025_mug".into()), Speaker::Other)),
    );
    s.frames(
        2,
        seen(),
        Some((Command::ThisIs("025_mug".into()), Speaker::Teacher)),
    );
    // Unsure, then four confident frames on the right hand.
    s.frames(
        2,
        F {
            teacher: true,
            hand: Some((Hand::Right, 0.6)),
            ..F::default()
        },
        None,
    );
    let a = s.frames(
        4,
        F {
            teacher: true,
            hand: Some((Hand::Right, 0.95)),
            ..F::default()
        },
        None,
    );
    assert!(a.contains(&Action::Collect {
        label: "025_mug".into(),
        hand: Some(Hand::Right)
    }));
    let t = s.t();
    assert!(s.m.collected(t, true).is_empty());
    assert!(s.m.collected(t, false).is_empty());
    assert!(s.m.collected(t, true).is_empty());
    let a = s.m.collected(t, true);
    assert!(a.contains(&Action::Train {
        label: "025_mug".into()
    }));
    s.m.trained(t);
    assert_eq!(s.m.state().name(), "idle");
    insta::assert_json_snapshot!("teach_trace", s.m.trace());
}

#[test]
fn a_distractor_gaze_or_speech_does_not_engage() {
    let mut s = Script::new(MachineParams::default());
    // An eye-contact event while the teacher is not found (someone else's gaze).
    s.frames(
        3,
        F {
            teacher: false,
            event: true,
            ..F::default()
        },
        Some((Command::ThisIs("011_banana".into()), Speaker::Other)),
    );
    // Unlocalised speech while idle does not count either.
    s.frames(3, seen(), Some((Command::WhatIsThis, Speaker::Unknown)));
    assert_eq!(s.m.state().name(), "idle");
    insta::assert_json_snapshot!("distractor_trace", s.m.trace());
}

#[test]
fn teacher_loss_pauses_resumes_and_aborts() {
    let mut s = Script::new(MachineParams::default());
    s.frames(
        1,
        F {
            teacher: true,
            event: true,
            ..F::default()
        },
        None,
    );
    s.frames(
        1,
        seen(),
        Some((Command::ThisIs("004_sugar_box".into()), Speaker::Teacher)),
    );
    // Lost for 1.3 s: paused; found again: resumes.
    s.frames(9, F::default(), None);
    assert!(s.m.is_paused());
    s.frames(1, seen(), None);
    assert!(!s.m.is_paused());
    assert_eq!(s.m.state().name(), "selecting_hand");
    // Lost for 5 s: abort.
    s.frames(40, F::default(), None);
    assert_eq!(s.m.state().name(), "idle");
    assert!(s.said.iter().any(|t| t.contains("lost you")));
    insta::assert_json_snapshot!("loss_trace", s.m.trace());
}

#[test]
fn nothing_in_the_chosen_hand_sends_back_to_hand_selection() {
    let mut s = Script::new(MachineParams::default());
    s.frames(
        1,
        F {
            teacher: true,
            event: true,
            ..F::default()
        },
        None,
    );
    s.frames(
        1,
        seen(),
        Some((Command::ThisIs("037_scissors".into()), Speaker::Teacher)),
    );
    s.frames(
        4,
        F {
            teacher: true,
            hand: Some((Hand::Left, 0.9)),
            ..F::default()
        },
        None,
    );
    assert_eq!(s.m.state().name(), "acquiring");
    let t = s.t();
    for _ in 0..7 {
        assert!(s.m.collected(t, false).is_empty());
    }
    let a = s.m.collected(t, false);
    assert!(matches!(&a[0], Action::Say { .. }));
    assert_eq!(s.m.state().name(), "selecting_hand");
    // No confident hand for 4 s: it asks again, twice, then gives up.
    s.frames(90, seen(), None);
    assert_eq!(s.m.state().name(), "idle");
    insta::assert_json_snapshot!("reselect_trace", s.m.trace());
}

#[test]
fn reactions_wait_for_the_delay_and_gaze_is_averted() {
    let mut s = Script::new(MachineParams {
        reaction_delay_s: 0.5,
        aversion_after_s: Some(3.5),
        aversion_s: 1.0,
        ..MachineParams::default()
    });
    let mut when = Vec::new();
    let ev = F {
        teacher: true,
        event: true,
        ..F::default()
    };
    for k in 0..60 {
        let f = if k == 0 { ev } else { seen() };
        let t = s.t();
        for a in s.frames(1, f, None) {
            when.push((format!("{t:.2}"), a));
        }
    }
    // Looked at the teacher 0.5 s after the event (first frame at or after 0.5 s), away 3.5 s
    // after that (plus the delay), back 1 s later (plus the delay).
    let looks: Vec<&(String, Action)> = when
        .iter()
        .filter(|(_, a)| matches!(a, Action::LookAtTeacher | Action::LookAway))
        .collect();
    assert_eq!(looks[0].0, "0.57", "{when:?}");
    assert!(matches!(looks[1].1, Action::LookAway), "{when:?}");
    insta::assert_json_snapshot!("agency_actions", when);
}

fn engaged() -> Script {
    let mut s = Script::new(MachineParams::default());
    s.frames(
        1,
        F {
            teacher: true,
            event: true,
            ..F::default()
        },
        None,
    );
    s
}

fn unsure(command: Command) -> Option<Utterance> {
    Some(Utterance {
        command,
        speaker: Speaker::Teacher,
        confident: false,
    })
}

#[test]
fn unsure_speech_is_confirmed_before_the_robot_acts() {
    // "Did you say the mug?" "Yes." -> hand selection.
    let mut s = engaged();
    let a = s.frames_heard(1, seen(), unsure(Command::ThisIs("025_mug".into())));
    assert!(!a.iter().any(|a| matches!(a, Action::Collect { .. })));
    assert_eq!(s.m.state().name(), "confirming");
    s.frames(3, seen(), Some((Command::Yes, Speaker::Teacher)));
    assert_eq!(s.m.state().name(), "selecting_hand");
    // "No." -> listening again; an unanswered question times out the same way.
    let mut n = engaged();
    n.frames_heard(1, seen(), unsure(Command::ThisIs("011_banana".into())));
    n.frames(1, seen(), Some((Command::No, Speaker::Teacher)));
    assert_eq!(n.m.state().name(), "engaged");
    n.frames_heard(1, seen(), unsure(Command::ThisIs("011_banana".into())));
    n.frames(50, seen(), None);
    assert_eq!(n.m.state().name(), "engaged");
    // A bystander's "yes" is not an answer.
    let mut b = engaged();
    b.frames_heard(1, seen(), unsure(Command::ThisIs("025_mug".into())));
    b.frames(1, seen(), Some((Command::Yes, Speaker::Other)));
    assert_eq!(b.m.state().name(), "confirming");
    assert!(s.said.contains(&"Did you say the 025_mug?".to_string()));
    assert!(n.said.contains(&"Sorry. Please tell me again.".to_string()));
    insta::assert_json_snapshot!("confirm_speech_trace", (s.m.trace(), n.m.trace()));
}

#[test]
fn an_unsure_hand_is_confirmed_and_no_means_the_other_hand() {
    let unsure_left = F {
        teacher: true,
        hand: Some((Hand::Left, 0.65)),
        ..F::default()
    };
    let mut s = engaged();
    s.frames(
        1,
        seen(),
        Some((Command::ThisIs("004_sugar_box".into()), Speaker::Teacher)),
    );
    // 4 s of a left-hand guess under the needed confidence: the robot asks.
    s.frames(30, unsure_left, None);
    assert_eq!(s.m.state().name(), "confirming");
    assert!(s
        .said
        .contains(&"Is the 004_sugar_box in your left hand?".to_string()));
    let a = s.frames(1, unsure_left, Some((Command::No, Speaker::Teacher)));
    assert!(a.contains(&Action::Collect {
        label: "004_sugar_box".into(),
        hand: Some(Hand::Right)
    }));
    // "Yes" keeps the asked hand.
    let mut y = engaged();
    y.frames(
        1,
        seen(),
        Some((Command::ThisIs("004_sugar_box".into()), Speaker::Teacher)),
    );
    y.frames(30, unsure_left, None);
    let a = y.frames(1, unsure_left, Some((Command::Yes, Speaker::Teacher)));
    assert!(a.contains(&Action::Collect {
        label: "004_sugar_box".into(),
        hand: Some(Hand::Left)
    }));
    // No answer: back to hand selection; a guess under confirm_hand_min is not asked about.
    let mut q = engaged();
    q.frames(
        1,
        seen(),
        Some((Command::ThisIs("004_sugar_box".into()), Speaker::Teacher)),
    );
    q.frames(30, unsure_left, None);
    q.frames(45, seen(), None);
    assert_eq!(q.m.state().name(), "selecting_hand");
    let mut w = engaged();
    w.frames(
        1,
        seen(),
        Some((Command::ThisIs("004_sugar_box".into()), Speaker::Teacher)),
    );
    w.frames(
        30,
        F {
            teacher: true,
            hand: Some((Hand::Left, 0.4)),
            ..F::default()
        },
        None,
    );
    assert!(w
        .said
        .contains(&"Please look at the 004_sugar_box you are holding.".to_string()));
    insta::assert_json_snapshot!("confirm_hand_trace", (s.m.trace(), q.m.trace()));
}

fn stranger(event: bool) -> F {
    F {
        stranger: Some(event),
        ..F::default()
    }
}

#[test]
fn a_stranger_is_asked_who_they_are_and_enrolled_by_i_am() {
    let mut s = Script::new(MachineParams::default());
    s.frames(3, stranger(false), None);
    assert!(s.said.is_empty());
    s.frames(1, stranger(true), None);
    assert_eq!(s.said, [WHO_ARE_YOU]);
    // A bystander's words do not enrol anyone; the stranger's (unlocalised) do.
    s.frames(
        1,
        stranger(false),
        Some((Command::IAm("giulia".into()), Speaker::Other)),
    );
    assert_eq!(s.m.state().name(), "idle");
    s.frames(
        1,
        stranger(false),
        Some((Command::IAm("giulia".into()), Speaker::Unknown)),
    );
    assert_eq!(s.m.state().name(), "enrolling");
    // Every frame asks for the face; the teacher-loss rule does not apply to a stranger.
    let a = s.frames(50, stranger(false), None);
    assert_eq!(
        a.iter()
            .filter(|a| **a
                == Action::EnrolFace {
                    name: "giulia".into()
                })
            .count(),
        50
    );
    let t = s.t();
    let not_yet = EnrolProgress::Round {
        validation_accuracy: 0.97,
        enrolled: false,
    };
    assert!(s.m.enrol_progress(t, not_yet).is_empty());
    assert_eq!(s.m.state().name(), "enrolling");
    let done = EnrolProgress::Round {
        validation_accuracy: 1.0,
        enrolled: true,
    };
    let said = s.m.enrol_progress(t, done);
    assert_eq!(
        said,
        [Action::Say {
            text: "Nice to meet you, giulia. Now I know you.".into()
        }]
    );
    assert_eq!(s.m.state().name(), "idle");
    // The same name again: already known.
    s.frames(
        1,
        stranger(false),
        Some((Command::IAm("giulia".into()), Speaker::Teacher)),
    );
    let a = s.m.enrol_progress(s.t(), EnrolProgress::AlreadyKnown);
    assert_eq!(
        a,
        [Action::Say {
            text: "I know you already, giulia.".into()
        }]
    );
    // Forgetting a teacher, typed.
    let a = s.frames(
        1,
        seen(),
        Some((Command::ForgetTeacher("giulia".into()), Speaker::Teacher)),
    );
    assert!(a.contains(&Action::ForgetTeacher {
        name: "giulia".into()
    }));
    insta::assert_json_snapshot!("enrol_trace", s.m.trace());
}

#[test]
fn enrolment_without_a_face_times_out_and_drops_what_it_collected() {
    let mut s = Script::new(MachineParams {
        enrol_timeout_s: 2.0,
        ..MachineParams::default()
    });
    s.frames(
        1,
        stranger(false),
        Some((Command::IAm("marco".into()), Speaker::Teacher)),
    );
    let a = s.frames(20, F::default(), None);
    assert!(a.contains(&Action::AbandonEnrolment {
        name: "marco".into()
    }));
    assert_eq!(s.m.state().name(), "idle");
    // With no one in view an unlocalised "I am" is not taken.
    s.frames(
        1,
        F::default(),
        Some((Command::IAm("marco".into()), Speaker::Unknown)),
    );
    assert_eq!(s.m.state().name(), "idle");
}

#[test]
fn the_teacher_seen_is_not_asked_who_they_are() {
    let mut s = Script::new(MachineParams::default());
    // A stranger's event while the teacher is in view: no question (the teacher comes first).
    s.frames(
        1,
        F {
            teacher: true,
            stranger: Some(true),
            ..F::default()
        },
        None,
    );
    assert!(s.said.is_empty());
    let mut quiet = Script::new(MachineParams {
        ask_strangers: false,
        ..MachineParams::default()
    });
    quiet.frames(1, stranger(true), None);
    assert!(quiet.said.is_empty());
}
