//! The confirmation turn: when the recogniser is unsure, the robot asks about its best reading
//! ("is this the mug?"); "no" moves to the next distinct reading, "yes" accepts it.

use std::collections::VecDeque;

use crate::{Command, Hypothesis, Vocabulary};

/// When the robot accepts what it heard and when it asks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConfirmParams {
    /// Accept without asking when the best reading beats every other meaning by at least
    /// this margin (pocketsphinx log units; see [`Hypothesis::margin`]).
    pub min_margin: i32,
    /// Questions before giving up.
    pub max_questions: usize,
}

impl socialteach_types::params::ParamGuard for ConfirmParams {
    type Checked = ();

    /// A margin of 0 or more (pocketsphinx's log units), at least one question.
    fn check(&self) -> std::result::Result<(), socialteach_types::params::ParamError> {
        use socialteach_types::params::at_least;
        at_least("min_margin", self.min_margin, 0)?;
        at_least("max_questions", self.max_questions, 1)?;
        Ok(())
    }
}

impl Default for ConfirmParams {
    fn default() -> Self {
        Self {
            min_margin: 1500,
            max_questions: 3,
        }
    }
}

/// What the robot does next.
#[derive(Clone, Debug, PartialEq)]
pub enum Turn {
    /// Act on the command.
    Accept(Command),
    /// Say `question` and wait for yes / no.
    Ask {
        /// What the robot says ("Is this the mug?").
        question: String,
        /// The command a "yes" confirms.
        candidate: Command,
    },
    /// Ask which object it is and listen for an object name alone
    /// ([`Confirmation::object`] takes the answer).
    AskObject {
        /// What the robot says ("Which object is it?").
        question: String,
    },
    /// Say `say`; the teacher should repeat the command.
    GiveUp {
        /// What the robot says before giving up on the utterance.
        say: String,
    },
}

/// One confirmation exchange.
#[derive(Clone, Debug)]
pub struct Confirmation {
    params: ConfirmParams,
    candidates: VecDeque<Command>,
    current: Option<Command>,
    asked: usize,
    /// The best reading's command (its template is kept when asking for the object).
    first: Option<Command>,
    asked_object: bool,
}

fn question(c: &Command, vocab: &Vocabulary) -> String {
    let spoken = |l: &str| {
        vocab
            .spoken(l)
            .map_or_else(|| l.replace('_', " "), String::from)
    };
    match c {
        Command::ThisIs(l) => format!("Is this the {}?", spoken(l)),
        Command::Forget(l) => format!("Shall I forget the {}?", spoken(l)),
        Command::WhereIs(l) => format!("Are you looking for the {}?", spoken(l)),
        Command::IAm(n) => format!("Are you {n}?"),
        other => format!("Did you say: {}?", other.phrase()),
    }
}

impl Confirmation {
    /// The first turn after an utterance.
    pub fn start(h: &Hypothesis, params: ConfirmParams, vocab: &Vocabulary) -> (Self, Turn) {
        let mut candidates: VecDeque<Command> = VecDeque::new();
        for c in h
            .command
            .iter()
            .chain(h.alternatives.iter().filter_map(|a| a.command.as_ref()))
        {
            // Yes / no are answers, not commands to confirm.
            if !matches!(c, Command::Yes | Command::No) && !candidates.contains(c) {
                candidates.push_back(c.clone());
            }
        }
        let mut me = Confirmation {
            params,
            candidates,
            current: None,
            asked: 0,
            first: h.command.clone(),
            asked_object: false,
        };
        let turn = match &h.command {
            Some(c)
                if h.margin.is_none_or(|m| m >= params.min_margin)
                    && !matches!(c, Command::Yes | Command::No) =>
            {
                Turn::Accept(c.clone())
            }
            _ => me.next(vocab),
        };
        (me, turn)
    }

    fn next(&mut self, vocab: &Vocabulary) -> Turn {
        match self.candidates.pop_front() {
            Some(c) if self.asked < self.params.max_questions => {
                self.asked += 1;
                self.current = Some(c.clone());
                Turn::Ask {
                    question: question(&c, vocab),
                    candidate: c,
                }
            }
            // Every reading of a command about an object was wrong: ask for the object alone,
            // once (the command itself is heard right far more often: keep it).
            _ if !self.asked_object && self.template().is_some() => {
                self.asked_object = true;
                Turn::AskObject {
                    question: "Sorry, which object is it?".into(),
                }
            }
            _ => Turn::GiveUp {
                say: "Sorry, I did not understand. Please say it again.".into(),
            },
        }
    }

    /// The best reading's command when it names an object.
    fn template(&self) -> Option<&Command> {
        self.first.as_ref().filter(|c| {
            matches!(
                c,
                Command::ThisIs(_) | Command::Forget(_) | Command::WhereIs(_)
            )
        })
    }

    /// The answer to [`Turn::AskObject`]: the label heard alone (`None`: nothing matched).
    pub fn object(&mut self, label: Option<&str>, vocab: &Vocabulary) -> Turn {
        match (label, self.template().cloned()) {
            (Some(l), Some(t)) => {
                let c = t.with_argument(l);
                self.asked += 1;
                self.current = Some(c.clone());
                Turn::Ask {
                    question: question(&c, vocab),
                    candidate: c,
                }
            }
            _ => Turn::GiveUp {
                say: "Sorry, I did not understand. Please say it again.".into(),
            },
        }
    }

    /// The teacher's answer (what the recogniser made of it).
    pub fn answer(&mut self, heard: Option<&Command>, vocab: &Vocabulary) -> Turn {
        match (heard, &self.current) {
            (Some(Command::Yes), Some(c)) => Turn::Accept(c.clone()),
            (Some(Command::No), _) => self.next(vocab),
            // Anything else: ask the same question again, once more at most.
            (_, Some(c)) if self.asked < self.params.max_questions => {
                self.asked += 1;
                Turn::Ask {
                    question: question(c, vocab),
                    candidate: c.clone(),
                }
            }
            _ => Turn::GiveUp {
                say: "Sorry, I did not understand. Please say it again.".into(),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Alternative;

    fn hyp(best: &str, margin: i32, alts: &[&str]) -> Hypothesis {
        let v = Vocabulary::default();
        Hypothesis {
            text: best.into(),
            command: v.parse(best),
            score: 0,
            confidence: 1.0,
            margin: Some(margin),
            alternatives: alts
                .iter()
                .map(|a| Alternative {
                    text: a.to_string(),
                    command: v.parse(a),
                    score: 0,
                })
                .collect(),
        }
    }

    #[test]
    fn confident_readings_are_accepted_unsure_ones_asked_about() {
        let v = Vocabulary::default();
        let p = ConfirmParams::default();
        let (_, t) = Confirmation::start(&hyp("this is the mug", 2000, &[]), p, &v);
        assert_eq!(t, Turn::Accept(Command::ThisIs("025_mug".into())));
        let (mut c, t) = Confirmation::start(
            &hyp(
                "this is the cup",
                40,
                &["this is the cup", "this is the mug"],
            ),
            p,
            &v,
        );
        assert_eq!(
            t,
            Turn::Ask {
                question: "Is this the cup?".into(),
                candidate: Command::ThisIs("cup".into())
            }
        );
        let t = c.answer(Some(&Command::No), &v);
        assert_eq!(
            t,
            Turn::Ask {
                question: "Is this the mug?".into(),
                candidate: Command::ThisIs("025_mug".into())
            }
        );
        assert_eq!(
            c.answer(Some(&Command::Yes), &v),
            Turn::Accept(Command::ThisIs("025_mug".into()))
        );
        // Out of candidates: ask for the object alone, then about what was heard.
        let (mut c, _) = Confirmation::start(&hyp("this is the cup", 40, &[]), p, &v);
        assert!(matches!(
            c.answer(Some(&Command::No), &v),
            Turn::AskObject { .. }
        ));
        assert_eq!(
            c.object(Some("025_mug"), &v),
            Turn::Ask {
                question: "Is this the mug?".into(),
                candidate: Command::ThisIs("025_mug".into())
            }
        );
        assert!(matches!(
            c.answer(Some(&Command::No), &v),
            Turn::GiveUp { .. }
        ));
        let (mut c, _) = Confirmation::start(&hyp("what is this", 40, &[]), p, &v);
        assert!(matches!(
            c.answer(Some(&Command::No), &v),
            Turn::GiveUp { .. }
        ));
        // A lone "yes" is not a command.
        let (_, t) = Confirmation::start(&hyp("yes", 2000, &[]), p, &v);
        assert!(matches!(t, Turn::GiveUp { .. }));
    }
}
