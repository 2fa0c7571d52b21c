//! Spoken and typed commands for the teacher-learner loop.
//!
//! - [`command`]: the grammar every input channel shares ("this is the X", "what is this",
//!   "forget the X", "forget all objects", "where is the X", "I am NAME", "yes", "no") and
//!   the text parser.
//! - [`Vocabulary`]: what fills the slots (objects spoken -> label, names) and the JSGF
//!   grammar made from it.
//! - [`wav`]: 16 kHz mono 16-bit WAV input.
//! - `sphinx` (feature `pocketsphinx`): offline recognition with Debian's pocketsphinx.
//! - [`listen`]: live audio of any rate in, utterances found by voice activity, decoded as
//!   they are spoken.
//! - [`mic`]: the sound card, through ALSA loaded at run time.
//! - [`dialogue`]: the confirmation turn ("did you say ...?") when the recogniser is unsure.

#![warn(missing_docs)]

pub mod command;
pub mod dialogue;
pub mod listen;
pub mod mic;
pub mod sphinx;
mod vocabulary;
pub mod wav;

use serde::Serialize;
use std::path::PathBuf;

pub use command::{parse, Command};
pub use vocabulary::{ObjectWord, Vocabulary, VocabularyError};

/// What went wrong in speech recognition.
#[derive(Debug, thiserror::Error)]
pub enum SpeechError {
    /// A file that cannot be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// A vocabulary file that is not the vocabulary's JSON.
    #[error("{}{source}", path.as_ref().map(|p| format!("{}: ", p.display())).unwrap_or_default())]
    Json {
        /// The file, when the text came from one.
        path: Option<PathBuf>,
        /// Why.
        #[source]
        source: serde_json::Error,
    },
    /// A vocabulary that cannot be heard.
    #[error("{}{problem}", path.as_ref().map(|p| format!("{}: ", p.display())).unwrap_or_default())]
    Vocabulary {
        /// The file, when the vocabulary came from one.
        path: Option<PathBuf>,
        /// What is wrong.
        problem: VocabularyError,
    },
    /// Words of the grammar the pronunciation dictionary lacks.
    #[error("the pronunciation dictionary {} lacks {}; choose other words", dict.display(), words.join(", "))]
    UnknownWords {
        /// The dictionary.
        dict: PathBuf,
        /// The words.
        words: Vec<String>,
    },
    /// A WAV file that cannot be decoded.
    #[error("{}: {source}", path.display())]
    Wav {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: hound::Error,
    },
    /// A WAV file of another rate or sample format than the recogniser's.
    #[error("{}: {rate} Hz, {channels} channel(s), {bits}-bit {format}: need 16000 Hz mono 16-bit PCM (sox IN -r 16000 -c 1 -b 16 OUT.wav)", path.display())]
    WavFormat {
        /// The file.
        path: PathBuf,
        /// Its sample rate, Hz.
        rate: u32,
        /// Its channels.
        channels: u16,
        /// Its bits per sample.
        bits: u16,
        /// Its sample format (`Int`, `Float`).
        format: String,
    },
    /// A WAV file without samples.
    #[error("{}: no samples", path.display())]
    NoSamples {
        /// The file.
        path: PathBuf,
    },
    /// Text for the engine that holds a NUL byte.
    #[error("{text:?} holds a NUL byte")]
    Nul {
        /// The text.
        text: String,
    },
    /// pocketsphinx's library is not installed here.
    #[error("speech recognition needs pocketsphinx, which is not installed here ({why}): {hint}; typed commands work without it")]
    NotInstalled {
        /// What the loader said.
        why: String,
        /// What to install.
        hint: &'static str,
    },
    /// A file of the acoustic model or the dictionary is not here.
    #[error("{} is missing: install Debian's pocketsphinx-en-us (or set SOCIALTEACH_SPHINX_MODEL)", path.display())]
    ModelMissing {
        /// The file.
        path: PathBuf,
    },
    /// The engine failed.
    #[error("pocketsphinx: {0}")]
    Engine(String),
}

impl SpeechError {
    /// Whether the error is this machine's (something not installed) rather than the input's.
    pub fn is_missing(&self) -> bool {
        matches!(self, Self::NotInstalled { .. } | Self::ModelMissing { .. })
    }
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
pub fn audio_support() -> Result<()> {
    sphinx::library_available()?;
    sphinx::ModelPaths::default().check()
}

impl socialteach_types::Classify for SpeechError {
    fn kind(&self) -> socialteach_types::Kind {
        match self {
            SpeechError::Io { source, .. } => socialteach_types::Kind::of_io(source),
            SpeechError::NotInstalled { .. } | SpeechError::ModelMissing { .. } => {
                socialteach_types::Kind::MissingInstall
            }
            SpeechError::Engine(_) => socialteach_types::Kind::Internal,
            _ => socialteach_types::Kind::BadInput,
        }
    }
}
