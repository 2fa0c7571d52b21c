//! What the recogniser can hear in the slots: object words (spoken form -> label) and names.
//! The default holds the YCB objects of the paper's experiment in plain words (labelled with
//! their YCB ids, as the simulator and the demo name them) and common household objects.
//! A JSON file can replace it: `{"objects": [{"spoken": "mug", "label": "025_mug"}, ...],
//! "names": ["giulia", ...]}`.

use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;
use std::path::Path;

/// Why a vocabulary cannot be heard.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum VocabularyError {
    /// No object words.
    #[error("the vocabulary has no objects")]
    NoObjects,
    /// A spoken form that is not lower-case words.
    #[error("{spoken:?}: spoken words must be lower-case letters separated by spaces")]
    NotWords {
        /// The spoken form.
        spoken: String,
    },
    /// A spoken form given twice (as objects, names or both).
    #[error("{spoken:?} appears twice")]
    Twice {
        /// The spoken form.
        spoken: String,
    },
    /// A label that is not one word.
    #[error("label {label:?} of {spoken:?} must be one word")]
    Label {
        /// The label.
        label: String,
        /// Its spoken form.
        spoken: String,
    },
}

use crate::{Result, SpeechError};

/// One object the robot can be told about: how it is said and which label it is.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ObjectWord {
    /// Lower-case words as spoken ("cracker box").
    pub spoken: String,
    /// The detector label it stands for ("003_cracker_box").
    pub label: String,
}

/// The words the recogniser listens for: object names and teachers' names.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Vocabulary {
    /// The objects, as spoken and as labels.
    pub objects: Vec<ObjectWord>,
    /// Teachers' names ("I am NAME" is in the grammar only when there are some).
    #[serde(default)]
    pub names: Vec<String>,
}

const YCB: &[(&str, &str)] = &[
    ("cracker box", "003_cracker_box"),
    ("sugar box", "004_sugar_box"),
    ("mustard bottle", "006_mustard_bottle"),
    ("banana", "011_banana"),
    ("bleach cleanser", "021_bleach_cleanser"),
    ("mug", "025_mug"),
    ("power drill", "035_power_drill"),
    ("scissors", "037_scissors"),
];

const HOUSEHOLD: &[&str] = &[
    "cup",
    "bottle",
    "book",
    "phone",
    "remote",
    "ball",
    "spoon",
    "bowl",
    "apple",
    "orange",
    "pen",
    "glasses",
    "wallet",
    "keys",
    "toy",
    "plate",
    "box",
    "teddy bear",
    "hammer",
    "lemon",
];

const NAMES: &[&str] = &[
    "alice", "bob", "julia", "marco", "anna", "paul", "maria", "john",
];

impl Default for Vocabulary {
    fn default() -> Self {
        let mut objects: Vec<ObjectWord> = YCB
            .iter()
            .map(|(s, l)| ObjectWord {
                spoken: s.to_string(),
                label: l.to_string(),
            })
            .collect();
        objects.extend(HOUSEHOLD.iter().map(|s| ObjectWord {
            spoken: s.to_string(),
            label: s.replace(' ', "_"),
        }));
        Vocabulary {
            objects,
            names: NAMES.iter().map(|s| s.to_string()).collect(),
        }
    }
}

impl Vocabulary {
    /// Reads a vocabulary file (JSON: `objects` and optional `names`).
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| SpeechError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_json(&text).map_err(|e| match e {
            SpeechError::Json { source, .. } => SpeechError::Json {
                path: Some(path.to_path_buf()),
                source,
            },
            SpeechError::Vocabulary { problem, .. } => SpeechError::Vocabulary {
                path: Some(path.to_path_buf()),
                problem,
            },
            other => other,
        })
    }

    /// A vocabulary from its JSON text, checked.
    pub fn from_json(text: &str) -> Result<Self> {
        let v: Vocabulary = serde_json::from_str(text)
            .map_err(|source| SpeechError::Json { path: None, source })?;
        v.check().map_err(|problem| SpeechError::Vocabulary {
            path: None,
            problem,
        })?;
        Ok(v)
    }

    /// Words are lower-case letters (and apostrophes), spoken forms distinct.
    pub fn check(&self) -> std::result::Result<(), VocabularyError> {
        if self.objects.is_empty() {
            return Err(VocabularyError::NoObjects);
        }
        let mut seen = BTreeSet::new();
        for w in self.objects.iter().map(|o| &o.spoken).chain(&self.names) {
            if w.split_whitespace().count() == 0
                || !w
                    .chars()
                    .all(|c| c.is_ascii_lowercase() || c == ' ' || c == '\'')
            {
                return Err(VocabularyError::NotWords { spoken: w.clone() });
            }
            if !seen.insert(w.as_str()) {
                return Err(VocabularyError::Twice { spoken: w.clone() });
            }
        }
        for o in &self.objects {
            if o.label.is_empty() || o.label.chars().any(char::is_whitespace) {
                return Err(VocabularyError::Label {
                    label: o.label.clone(),
                    spoken: o.spoken.clone(),
                });
            }
        }
        Ok(())
    }

    /// The label of a spoken object.
    pub fn label(&self, spoken: &str) -> Option<&str> {
        self.objects
            .iter()
            .find(|o| o.spoken == spoken)
            .map(|o| o.label.as_str())
    }

    /// How a label is said (for confirmation questions).
    pub fn spoken(&self, label: &str) -> Option<&str> {
        self.objects
            .iter()
            .find(|o| o.label == label)
            .map(|o| o.spoken.as_str())
    }

    /// Every distinct word of the grammar (templates and slots), for the dictionary check.
    pub fn words(&self) -> BTreeSet<String> {
        let mut w: BTreeSet<String> = crate::command::TEMPLATES
            .iter()
            .flat_map(|t| t.0.split_whitespace().map(String::from))
            .collect();
        for o in &self.objects {
            w.extend(o.spoken.split_whitespace().map(String::from));
        }
        for n in &self.names {
            w.extend(n.split_whitespace().map(String::from));
        }
        w
    }

    /// The JSGF grammar of every command over this vocabulary.
    pub fn jsgf(&self) -> String {
        use crate::command::{Slot, TEMPLATES};
        let alt = |v: Vec<&str>| v.join(" | ");
        let mut rules = Vec::new();
        let mut tops = Vec::new();
        for (i, (words, slot, _)) in TEMPLATES.iter().enumerate() {
            let body = match slot {
                Slot::None => words.to_string(),
                Slot::Object => format!("{words} <object>"),
                Slot::Name => {
                    if self.names.is_empty() {
                        continue;
                    }
                    format!("{words} <name>")
                }
            };
            rules.push(format!("<c{i}> = {body};"));
            tops.push(format!("<c{i}>"));
        }
        let mut g = String::from("#JSGF V1.0;\ngrammar socialteach;\n");
        g.push_str(&format!("public <command> = {};\n", tops.join(" | ")));
        g.push_str(&format!(
            "<object> = {};\n",
            alt(self.objects.iter().map(|o| o.spoken.as_str()).collect())
        ));
        if !self.names.is_empty() {
            g.push_str(&format!(
                "<name> = {};\n",
                alt(self.names.iter().map(String::as_str).collect())
            ));
        }
        for r in rules {
            g.push_str(&r);
            g.push('\n');
        }
        g
    }

    /// The JSGF grammar of an object name said alone ("the mug", "mug"): what the robot
    /// listens for after asking which object it is.
    pub fn jsgf_objects(&self) -> String {
        format!(
            "#JSGF V1.0;\ngrammar socialteach_objects;\npublic <answer> = [the | a] <object>;\n<object> = {};\n",
            self.objects
                .iter()
                .map(|o| o.spoken.as_str())
                .collect::<Vec<_>>()
                .join(" | ")
        )
    }

    /// The label of an object said alone (with or without "the" / "a").
    pub fn parse_object(&self, text: &str) -> Option<String> {
        let t = crate::command::normalise(text);
        let t = t
            .strip_prefix("the ")
            .or_else(|| t.strip_prefix("a "))
            .unwrap_or(&t);
        self.label(t).map(String::from)
    }

    /// Parses recognised words: objects through the vocabulary, names as heard.
    pub fn parse(&self, text: &str) -> Option<crate::Command> {
        use crate::command::Slot;
        crate::command::parse_with(text, &|slot, w| match slot {
            Slot::Object => self.label(w).map(String::from),
            Slot::Name => self.names.iter().any(|n| n == w).then(|| w.to_string()),
            Slot::None => None,
        })
    }
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)] // fixtures are written directly
mod tests {
    use super::*;
    use crate::Command;

    #[test]
    fn default_vocabulary_is_valid_and_maps_ycb_names() {
        let v = Vocabulary::default();
        v.check().unwrap();
        assert_eq!(v.label("cracker box"), Some("003_cracker_box"));
        assert_eq!(v.spoken("025_mug"), Some("mug"));
        assert_eq!(
            v.parse("this is the mug"),
            Some(Command::ThisIs("025_mug".into()))
        );
        assert_eq!(v.parse("this is the spaceship"), None);
        assert_eq!(v.parse("i am julia"), Some(Command::IAm("julia".into())));
        let g = v.jsgf();
        assert!(g.starts_with("#JSGF V1.0;"));
        assert!(g.contains("<object> = cracker box | sugar box"));
        assert!(g.contains("= this is the <object>;"));
        assert!(v.words().contains("cleanser"));
    }

    #[test]
    fn bad_vocabularies_are_named() {
        let mut v = Vocabulary::default();
        v.objects.push(ObjectWord {
            spoken: "Mug!".into(),
            label: "x".into(),
        });
        assert!(v.check().unwrap_err().to_string().contains("Mug!"));
        let mut v = Vocabulary::default();
        v.names.push("mug".into());
        assert!(v.check().unwrap_err().to_string().contains("twice"));
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("v.json");
        std::fs::write(&p, r#"{"objects": [], "names": []}"#).unwrap();
        assert!(Vocabulary::load(&p)
            .unwrap_err()
            .to_string()
            .contains("no objects"));
        std::fs::write(
            &p,
            r#"{"objects": [{"spoken": "red cup", "label": "red_cup"}], "colours": []}"#,
        )
        .unwrap();
        assert!(Vocabulary::load(&p).is_err());
    }
}
