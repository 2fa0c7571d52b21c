//! `socialteach speech`: a spoken (WAV) or typed command, as JSON.

use std::path::PathBuf;

use clap::Args;
use socialteach_speech::Vocabulary;

use crate::{bad, Failure};

#[derive(Args)]
pub struct SpeechArgs {
    /// A 16 kHz mono 16-bit WAV file to recognise (needs Debian's libpocketsphinx3 and
    /// pocketsphinx-en-us).
    #[arg(long, conflicts_with = "text")]
    wav: Option<PathBuf>,
    /// A typed command instead (always available).
    #[arg(long)]
    text: Option<String>,
    /// Vocabulary JSON (`{"objects": [{"spoken": .., "label": ..}], "names": [..]}`);
    /// default: the YCB objects in plain words and common household objects.
    #[arg(long)]
    vocabulary: Option<PathBuf>,
    /// Print the JSGF grammar made from the vocabulary and stop.
    #[arg(long)]
    grammar: bool,
}

pub fn run(a: SpeechArgs) -> Result<(), Failure> {
    let vocab = match &a.vocabulary {
        Some(p) => Vocabulary::load(p)?,
        None => Vocabulary::default(),
    };
    if a.grammar {
        out!("{}", vocab.jsgf());
        return Ok(());
    }
    let out = match (&a.wav, &a.text) {
        (None, Some(t)) => {
            // Typed: objects may be given as spoken words or as labels.
            let command = vocab.parse(t).or_else(|| socialteach_speech::parse(t));
            serde_json::json!({ "channel": "text", "text": t, "command": command })
        }
        (Some(w), None) => recognise(w, &vocab)?,
        _ => return Err(bad("give --wav FILE or --text \"...\" (or --grammar)")),
    };
    outln!(
        "{}",
        serde_json::to_string_pretty(&out).map_err(|e| Failure::other(e.to_string()))?
    );
    Ok(())
}

fn recognise(w: &std::path::Path, vocab: &Vocabulary) -> Result<serde_json::Value, Failure> {
    use socialteach_speech::sphinx::{ModelPaths, Recognizer};
    let samples = socialteach_speech::wav::read(w)?;
    let mut r = Recognizer::new(&ModelPaths::default(), vocab).map_err(|e| match e {
        socialteach_speech::SpeechError::Engine(m) => Failure::other(m),
        // Not installed here: the machine, not the input.
        e if e.is_missing() => Failure::other(e.to_string()),
        other => bad(other),
    })?;
    let t = std::time::Instant::now();
    let h = r.recognize(&samples, 5)?;
    let (_, turn) = socialteach_speech::dialogue::Confirmation::start(
        &h,
        socialteach_speech::dialogue::ConfirmParams::default(),
        vocab,
    );
    let next = match turn {
        socialteach_speech::dialogue::Turn::Accept(_) => serde_json::json!("accept"),
        socialteach_speech::dialogue::Turn::Ask { question, .. } => {
            serde_json::json!({ "ask": question })
        }
        socialteach_speech::dialogue::Turn::AskObject { question } => {
            serde_json::json!({ "ask": question })
        }
        socialteach_speech::dialogue::Turn::GiveUp { say } => serde_json::json!({ "say": say }),
    };
    Ok(serde_json::json!({
        "channel": "audio",
        "file": w.display().to_string(),
        "audio_s": samples.len() as f64 / 16_000.0,
        "decode_ms": t.elapsed().as_secs_f64() * 1e3,
        "hypothesis": h,
        "next": next,
    }))
}
