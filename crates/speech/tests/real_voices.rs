#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Word error rates on real human recordings (Debian's `pocketsphinx-testdata`: one robot
//! command, five digits, five card names, five read sentences), as docs/speech.md states
//! them: under the en-US language model, under a grammar of each set's sentences, and under a
//! loop over each set's words. Each figure holds to within one word. Skips (with the reason)
//! where the recogniser or the recordings are missing; `SOCIALTEACH_REQUIRE_SPEECH=1` (CI)
//! turns a skip into a failure. The table: `cargo run --release -p socialteach-speech
//! --example real_voices`.

use socialteach_speech::sphinx::testdata::{self, Search};
use socialteach_speech::sphinx::ModelPaths;

fn skip(why: &str) -> bool {
    if std::env::var_os("SOCIALTEACH_REQUIRE_SPEECH").is_some() {
        panic!("{why}, and SOCIALTEACH_REQUIRE_SPEECH is set");
    }
    eprintln!("skipping the real-voice test: {why}");
    true
}

/// Per set: reference words, then word errors under the language model, the sentence grammar
/// and the word loop (docs/speech.md, "Real voices").
const DOCUMENTED: &[(&str, usize, [usize; 3])] = &[
    ("goforward", 4, [0, 0, 0]),
    ("tidigits", 5, [0, 0, 0]),
    ("cards", 21, [1, 0, 2]),
    ("librivox", 71, [20, 0, 14]),
];

/// How far a set's measured errors may be from the documented ones: one word.
const SLACK: usize = 1;

#[test]
fn real_voices_are_transcribed_as_documented() {
    if let Err(why) = socialteach_speech::audio_support().map_err(|e| e.to_string()) {
        if skip(&why) {
            return;
        }
    }
    let sets = match testdata::sets(&testdata::default_root()) {
        Ok(s) => s,
        Err(why) => {
            if skip(&why.to_string()) {
                return;
            }
            unreachable!()
        }
    };
    let results = testdata::evaluate(&ModelPaths::default(), &sets, 1).unwrap();
    assert_eq!(
        results.iter().map(|r| r.set.name).collect::<Vec<_>>(),
        DOCUMENTED.iter().map(|d| d.0).collect::<Vec<_>>()
    );
    let mut failures = Vec::new();
    for (r, (name, words, errors)) in results.iter().zip(DOCUMENTED) {
        for s in &r.scored {
            for d in &s.decoded {
                println!(
                    "{name} {} {}: {:?} -> {:?} ({} errors, {:.0} ms, real-time factor {:.3})",
                    s.recording.id,
                    d.search.label(),
                    s.recording.reference,
                    d.hypothesis,
                    d.errors,
                    d.ms,
                    d.ms / (1e3 * s.seconds)
                );
            }
        }
        // The recordings and transcripts are the package's: a different count means another
        // version of it, and figures that are not the documented ones.
        assert_eq!(r.words(), *words, "{name}: reference words");
        for (search, want) in Search::ALL.into_iter().zip(errors) {
            let got = r.errors(search);
            println!(
                "{name} {}: {got} word errors of {words} ({:.1} %), documented {want}",
                search.label(),
                100.0 * got as f64 / *words as f64
            );
            if got.abs_diff(*want) > SLACK {
                failures.push(format!(
                    "{name} {}: {got} word errors, documented {want}",
                    search.label()
                ));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "figures differ from docs/speech.md: {failures:#?}"
    );
}
