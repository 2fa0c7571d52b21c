#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! The voice activity detector on real speech in noise (`listen::noise`): the short real
//! recordings of Debian's `pocketsphinx-testdata` (CMU's, BSD-2: goforward, the tidigits
//! utterance, the five cards), each after 1.5 s of silence, white Gaussian noise over the whole
//! stream at each signal-to-noise ratio. Per ratio: utterances found whole, split or missed,
//! false starts in the noise, and how far each found utterance's start (with its pre-roll) and
//! end are from the recording's voiced span. Prints a table (docs/hearing.md).
//!
//!     cargo run --release -p socialteach-speech --example vad_noise [-- ABOVE_NOISE_DB HANGOVER_MS]

use socialteach_speech::listen::noise::{evaluate, Row};
use socialteach_speech::listen::VadParams;
use socialteach_speech::sphinx::testdata;

fn median_worst(v: &[f64]) -> (f64, f64) {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let worst = v
        .iter()
        .copied()
        .fold(0.0f64, |w, e| if e.abs() > w.abs() { e } else { w });
    (v[v.len() / 2], worst)
}

fn main() {
    let sets = testdata::sets(&testdata::default_root()).unwrap();
    let clips = testdata::short_recordings(&sets).unwrap();
    let mut p = VadParams::default();
    let arg = |i: usize| std::env::args().nth(i).and_then(|a| a.parse::<f64>().ok());
    if let (Some(db), Some(h)) = (arg(1), arg(2)) {
        p.above_noise_db = db as f32;
        p.hangover_ms = h as u32;
    }
    println!("{} real utterances; VAD {p:?}", clips.len());
    println!("| SNR dB | found whole | split | missed | false starts | start error ms (median, worst) | end error ms (median, worst) |");
    println!("|---|---|---|---|---|---|---|");
    for snr in [30.0, 20.0, 15.0, 10.0, 5.0, 0.0] {
        let r: Row = evaluate(&clips, p, snr);
        let (sm, sw) = median_worst(&r.start_ms);
        let (em, ew) = median_worst(&r.end_ms);
        println!(
            "| {snr:.0} | {} | {} | {} | {} | {sm:.0}, {sw:.0} | {em:.0}, {ew:.0} |",
            r.found, r.split, r.missed, r.false_starts
        );
    }
}
