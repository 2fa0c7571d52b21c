//! Word error rate of the recogniser on real recordings (Debian's `pocketsphinx-testdata`):
//! `cargo run --release -p socialteach-speech --example real_voices [-- --runs N]` (needs
//! libpocketsphinx3, pocketsphinx-en-us and pocketsphinx-testdata).
//!
//! Per recording: the reference, and for each search (the en-US language model, a grammar of
//! the set's sentences, a loop over the set's words) the hypothesis, its word errors, the
//! decoding time (median of N runs, default 3) and the real-time factor; then the totals per
//! set and overall, as Markdown tables.
#![allow(clippy::expect_used, clippy::unwrap_used)]

use socialteach_speech::sphinx::testdata::{self, Search, SetResult};
use socialteach_speech::sphinx::ModelPaths;

fn pct(errors: usize, words: usize) -> String {
    format!("{:.1} %", 100.0 * errors as f64 / words.max(1) as f64)
}

fn main() {
    if let Err(why) = socialteach_speech::audio_support() {
        eprintln!("{why}");
        std::process::exit(1);
    }
    let args: Vec<String> = std::env::args().skip(1).collect();
    let runs = match args.as_slice() {
        [] => 3,
        [flag, n] if flag == "--runs" => n.parse().expect("--runs N"),
        _ => {
            eprintln!("usage: real_voices [--runs N]");
            std::process::exit(2);
        }
    };
    let root = testdata::default_root();
    let sets = match testdata::sets(&root) {
        Ok(s) => s,
        Err(why) => {
            eprintln!("{why}");
            std::process::exit(1);
        }
    };
    let results = testdata::evaluate(&ModelPaths::default(), &sets, runs).expect("decoding");

    println!(
        "Recordings of {} in {}; decoding time: median of {runs} run(s).",
        testdata::PACKAGE,
        root.display()
    );
    for r in &results {
        println!("\n### {} ({})\n", r.set.name, r.set.about);
        println!(
            "| recording | s | search | hypothesis | errors / words | ms | real-time factor |"
        );
        println!("|---|---|---|---|---|---|---|");
        for s in &r.scored {
            println!(
                "| {} | {:.2} | reference | {} | | | |",
                s.recording.id, s.seconds, s.recording.reference
            );
            for d in &s.decoded {
                println!(
                    "| | | {} | {} | {} / {} | {:.0} | {:.3} |",
                    d.search.label(),
                    if d.hypothesis.is_empty() {
                        "(nothing)"
                    } else {
                        &d.hypothesis
                    },
                    d.errors,
                    s.words,
                    d.ms,
                    d.ms / (1e3 * s.seconds)
                );
            }
        }
    }

    println!("\n### Totals\n");
    println!("| set | recordings | words | audio s | LM WER | sentences WER | word-loop WER | LM real-time factor | grammar real-time factor (sentences / words) |");
    println!("|---|---|---|---|---|---|---|---|---|");
    let row = |name: &str, rs: &[&SetResult]| {
        let words: usize = rs.iter().map(|r| r.words()).sum();
        let seconds: f64 = rs.iter().map(|r| r.seconds()).sum();
        let recordings: usize = rs.iter().map(|r| r.scored.len()).sum();
        let errors = |s: Search| rs.iter().map(|r| r.errors(s)).sum::<usize>();
        let rtf = |s: Search| rs.iter().map(|r| r.ms(s)).sum::<f64>() / (1e3 * seconds);
        println!(
            "| {name} | {recordings} | {words} | {seconds:.1} | {} ({}) | {} ({}) | {} ({}) | {:.3} | {:.3} / {:.3} |",
            pct(errors(Search::LanguageModel), words),
            errors(Search::LanguageModel),
            pct(errors(Search::Sentences), words),
            errors(Search::Sentences),
            pct(errors(Search::WordLoop), words),
            errors(Search::WordLoop),
            rtf(Search::LanguageModel),
            rtf(Search::Sentences),
            rtf(Search::WordLoop),
        );
    };
    for r in &results {
        row(r.set.name, &[r]);
    }
    let all: Vec<&SetResult> = results.iter().collect();
    row("**all**", &all);
    println!("\n(WER: word errors over reference words, errors in brackets.)");
}
