//! The command grammar shared by every input channel (typed text, a YARP port, a file, the
//! recogniser): one list of phrase templates, used by the text parser and by the JSGF grammar.

use serde::{Deserialize, Serialize};

/// What the teacher asked.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "command", content = "label")]
pub enum Command {
    /// "this is the X", "this is a X", "have a look at this X", "look at this X".
    ThisIs(String),
    /// "what is this".
    WhatIsThis,
    /// "forget the X", "forget a X".
    Forget(String),
    /// "forget all objects".
    ForgetAll,
    /// "where is the X".
    WhereIs(String),
    /// "I am NAME": enrol a teacher.
    IAm(String),
    /// "forget teacher NAME", "forget the teacher NAME": remove an enrolled teacher.
    ForgetTeacher(String),
    /// "yes" (confirmation).
    Yes,
    /// "no".
    No,
}

impl Command {
    /// The object or person the command names.
    pub fn argument(&self) -> Option<&str> {
        match self {
            Command::ThisIs(a)
            | Command::Forget(a)
            | Command::WhereIs(a)
            | Command::IAm(a)
            | Command::ForgetTeacher(a) => Some(a),
            _ => None,
        }
    }

    /// The same command about another object (for confirmation alternatives).
    pub fn with_argument(&self, a: &str) -> Command {
        match self {
            Command::ThisIs(_) => Command::ThisIs(a.into()),
            Command::Forget(_) => Command::Forget(a.into()),
            Command::WhereIs(_) => Command::WhereIs(a.into()),
            Command::IAm(_) => Command::IAm(a.into()),
            Command::ForgetTeacher(_) => Command::ForgetTeacher(a.into()),
            other => other.clone(),
        }
    }

    /// The canonical phrase (what a confirmation question repeats).
    pub fn phrase(&self) -> String {
        let s = |l: &str| l.replace('_', " ");
        match self {
            Command::ThisIs(l) => format!("this is the {}", s(l)),
            Command::WhatIsThis => "what is this".into(),
            Command::Forget(l) => format!("forget the {}", s(l)),
            Command::ForgetAll => "forget all objects".into(),
            Command::WhereIs(l) => format!("where is the {}", s(l)),
            Command::IAm(n) => format!("i am {n}"),
            Command::ForgetTeacher(n) => format!("forget teacher {n}"),
            Command::Yes => "yes".into(),
            Command::No => "no".into(),
        }
    }
}

/// Argument slots of the templates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Slot {
    /// An object label ("the mustard bottle").
    Object,
    /// A person's name ("I am Giulia").
    Name,
    /// No argument ("what is this").
    None,
}

/// A phrase template: its words before the slot, the slot, and the command it makes.
pub type Template = (&'static str, Slot, fn(String) -> Command);

/// Every phrase template.
pub const TEMPLATES: &[Template] = &[
    ("this is the", Slot::Object, Command::ThisIs),
    ("this is a", Slot::Object, Command::ThisIs),
    ("have a look at this", Slot::Object, Command::ThisIs),
    ("look at this", Slot::Object, Command::ThisIs),
    ("what is this", Slot::None, |_| Command::WhatIsThis),
    ("forget all objects", Slot::None, |_| Command::ForgetAll),
    // Before "forget the X": "forget the teacher NAME" names a person, not an object.
    ("forget the teacher", Slot::Name, Command::ForgetTeacher),
    ("forget teacher", Slot::Name, Command::ForgetTeacher),
    ("forget the", Slot::Object, Command::Forget),
    ("forget a", Slot::Object, Command::Forget),
    ("where is the", Slot::Object, Command::WhereIs),
    ("i am", Slot::Name, Command::IAm),
    ("yes", Slot::None, |_| Command::Yes),
    ("no", Slot::None, |_| Command::No),
];

/// Lower case, punctuation dropped, words single-spaced.
pub fn normalise(text: &str) -> String {
    text.chars()
        .map(|c| {
            if c.is_alphanumeric() || c == '_' || c == '\'' {
                c.to_ascii_lowercase()
            } else {
                ' '
            }
        })
        .collect::<String>()
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}

/// Parses a typed or recognised phrase. Object labels may be spoken with spaces for
/// underscores ("mustard bottle" -> `mustard_bottle`); `map` turns the spoken words into a
/// label (identity for the text channel, the vocabulary for speech).
pub fn parse_with(text: &str, map: &dyn Fn(Slot, &str) -> Option<String>) -> Option<Command> {
    let t = normalise(text);
    for (prefix, slot, make) in TEMPLATES {
        match slot {
            Slot::None => {
                if t == *prefix {
                    return Some(make(String::new()));
                }
            }
            _ => {
                // The words of a template with nothing in its slot ("forget the teacher"):
                // not another template's argument.
                if t == *prefix {
                    return None;
                }
                if let Some(rest) = t.strip_prefix(prefix).and_then(|r| r.strip_prefix(' ')) {
                    let rest = rest.trim();
                    if rest.is_empty() {
                        return None;
                    }
                    return map(*slot, rest).map(make);
                }
            }
        }
    }
    None
}

/// The text channel: labels are the words as typed, spaces -> underscores; names as typed.
pub fn parse(text: &str) -> Option<Command> {
    parse_with(text, &|slot, w| {
        Some(match slot {
            Slot::Name => w.to_string(),
            _ => w.replace(' ', "_"),
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_every_template() {
        let cases = [
            (
                "This is the mustard bottle.",
                Command::ThisIs("mustard_bottle".into()),
            ),
            ("this is a mug", Command::ThisIs("mug".into())),
            (
                "Have a look at this banana!",
                Command::ThisIs("banana".into()),
            ),
            ("look at this 025_mug", Command::ThisIs("025_mug".into())),
            ("What is this?", Command::WhatIsThis),
            ("forget all objects", Command::ForgetAll),
            (
                "forget the power drill",
                Command::Forget("power_drill".into()),
            ),
            ("Where is the mug?", Command::WhereIs("mug".into())),
            ("I am Giulia", Command::IAm("giulia".into())),
            (
                "Forget the teacher Giulia.",
                Command::ForgetTeacher("giulia".into()),
            ),
            (
                "forget teacher marco",
                Command::ForgetTeacher("marco".into()),
            ),
            ("yes", Command::Yes),
            ("No.", Command::No),
        ];
        for (text, want) in cases {
            assert_eq!(parse(text), Some(want.clone()), "{text}");
            // The canonical phrase parses back to the command.
            assert_eq!(parse(&want.phrase()), Some(want), "{text}");
        }
        for bad in [
            "this is the",
            "hello robot",
            "",
            "forget",
            "yes please",
            "forget the teacher",
        ] {
            assert_eq!(parse(bad), None, "{bad}");
        }
    }
}
