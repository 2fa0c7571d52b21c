//! Spoken and typed commands for the teacher-learner loop.
//!
//! - [`command`]: the grammar every input channel shares ("this is the X", "what is this",
//!   "forget the X", "forget all objects", "where is the X", "I am NAME", "yes", "no") and
//!   the text parser.
//! - [`Vocabulary`]: what fills the slots (objects spoken -> label, names) and the JSGF
//!   grammar made from it.
//! - [`wav`]: 16 kHz mono 16-bit WAV input.
//! - `sphinx` (feature `pocketsphinx`): offline recognition with Debian's pocketsphinx.
//! - [`dialogue`]: the confirmation turn ("did you say ...?") when the recogniser is unsure.

#![warn(missing_docs)]

pub mod command;
pub mod dialogue;
pub mod sphinx;
mod vocabulary;
pub mod wav;

use serde::Serialize;

pub use command::{parse, Command};
pub use vocabulary::{ObjectWord, Vocabulary};

/// What went wrong in speech recognition.
#[derive(Debug, thiserror::Error)]
pub enum SpeechError {
    /// Bad input: a file, a vocabulary, audio in the wrong format.
    #[error("{0}")]
    Input(String),
    /// Something the recogniser needs is not here (the feature, the model files).
    #[error("{0}")]
    Missing(String),
    /// The engine failed.
    #[error("pocketsphinx: {0}")]
    Engine(String),
}

/// The crate's result.
pub type Result<T> = std::result::Result<T, SpeechError>;

/// Another reading of the same audio.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Alternative {
    /// The word sequence.
    pub text: String,
    /// The command it parses to (`None`: not a command).
    pub command: Option<Command>,
    /// Path score (log domain, pocketsphinx units).
    pub score: i32,
}

/// What the recogniser heard.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Hypothesis {
    /// The best word sequence ("" when nothing matched the grammar).
    pub text: String,
    /// The command the text parses to (`None`: not a command).
    pub command: Option<Command>,
    /// Path score (log domain, pocketsphinx units).
    pub score: i32,
    /// Posterior probability of the best path, 0..1, as pocketsphinx computes it (under a
    /// grammar it is nearly always 1; [`Hypothesis::margin`] is the useful measure).
    pub confidence: f64,
    /// How much better the best reading scores than the best reading that means something
    /// else (another command or object), in pocketsphinx's log units; `None` when no such
    /// reading came up in the n-best list. Small margins are the unsure ones.
    pub margin: Option<i32>,
    /// Next-best distinct readings, best first.
    pub alternatives: Vec<Alternative>,
}

/// Whether this machine can decode audio (pocketsphinx's libraries and its en-US model), and if
/// not, why and what to install.
pub fn audio_support() -> std::result::Result<(), String> {
    sphinx::library_available().map_err(|e| e.to_string())?;
    sphinx::ModelPaths::default()
        .check()
        .map_err(|e| e.to_string())
}
