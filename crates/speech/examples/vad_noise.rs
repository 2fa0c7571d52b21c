#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! The voice activity detector on real speech in noise: the real recordings of Debian's
//! `pocketsphinx-testdata` (CMU's, BSD-2: goforward, the tidigits utterance, the five cards),
//! each placed in a stream with 1.5 s of noise before it, white Gaussian noise added over the
//! whole stream at each signal-to-noise ratio (speech power over the voiced frames against the
//! noise's). Per ratio: utterances found, split or missed, false starts in the noise, and how
//! far each found utterance's start (with its pre-roll) and end are from the recording's
//! voiced span. Prints a table.
//!
//!     cargo run --release -p socialteach-speech --example vad_noise [DATA_DIR [ABOVE_NOISE_DB HANGOVER_MS]]

use std::path::{Path, PathBuf};

use socialteach_speech::listen::{Vad, VadParams, VadStep};

fn raw(path: &Path) -> Vec<i16> {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    bytes
        .chunks_exact(2)
        .map(|b| i16::from_le_bytes([b[0], b[1]]))
        .collect()
}

fn wav(path: &Path) -> Vec<i16> {
    let mut r = hound::WavReader::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let spec = r.spec();
    assert!(
        spec.sample_rate == 16_000 && spec.channels == 1,
        "{}",
        path.display()
    );
    r.samples::<i16>().map(Result::unwrap).collect()
}

/// The span of 10 ms frames within 30 dB of the loudest frame: the voiced part.
fn voiced_span(x: &[i16]) -> (usize, usize) {
    let db: Vec<f64> = x
        .chunks(160)
        .map(|f| {
            let e = f
                .iter()
                .map(|&s| (f64::from(s) / 32768.0).powi(2))
                .sum::<f64>()
                / 160.0;
            10.0 * (e + 1e-12).log10()
        })
        .collect();
    let top = db.iter().copied().fold(f64::MIN, f64::max);
    let first = db.iter().position(|&d| d > top - 30.0).unwrap_or(0);
    let last = db.iter().rposition(|&d| d > top - 30.0).unwrap_or(0);
    (first * 160, (last + 1) * 160)
}

/// Deterministic Gaussian noise (Box-Muller over a 64-bit LCG).
struct Noise(u64);
impl Noise {
    fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn gauss(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

fn main() {
    let dir = std::env::args().nth(1).map_or_else(
        || PathBuf::from("/usr/share/pocketsphinx/test/data"),
        PathBuf::from,
    );
    let mut clips = vec![
        ("goforward", raw(&dir.join("goforward.raw"))),
        ("digits", raw(&dir.join("tidigits/dhd.2934z.raw"))),
    ];
    for i in 1..=5 {
        clips.push(("card", wav(&dir.join(format!("cards/00{i}.wav")))));
    }
    let mut p = VadParams::default();
    let arg = |i: usize| std::env::args().nth(i).and_then(|a| a.parse::<f64>().ok());
    if let (Some(db), Some(h)) = (arg(2), arg(3)) {
        p.above_noise_db = db as f32;
        p.hangover_ms = h as u32;
    }
    let gap = 24_000; // 1.5 s
                      // The stream: gap, clip, gap, clip, ..., gap; the voiced spans in stream samples.
    let mut clean = Vec::new();
    let mut spans = Vec::new();
    for (_, c) in &clips {
        clean.extend(std::iter::repeat_n(0i16, gap));
        let (a, b) = voiced_span(c);
        spans.push((clean.len() + a, clean.len() + b));
        clean.extend_from_slice(c);
    }
    clean.extend(std::iter::repeat_n(0i16, gap));
    let speech_power = {
        let (mut e, mut n) = (0.0, 0usize);
        for &(a, b) in &spans {
            e += clean[a..b]
                .iter()
                .map(|&s| f64::from(s).powi(2))
                .sum::<f64>();
            n += b - a;
        }
        e / n as f64
    };
    println!(
        "{} real utterances ({:.1} s of voiced speech) in {:.1} s; VAD {:?}",
        spans.len(),
        spans.iter().map(|(a, b)| b - a).sum::<usize>() as f64 / 16_000.0,
        clean.len() as f64 / 16_000.0,
        p
    );
    println!("| SNR dB | found | split | missed | false starts | start error ms (median, worst) | end error ms (median, worst) |");
    println!("|---|---|---|---|---|---|---|");
    for snr in [30.0, 20.0, 15.0, 10.0, 5.0, 0.0] {
        let sigma = (speech_power / 10f64.powf(snr / 10.0)).sqrt();
        let mut noise = Noise(7);
        let x: Vec<i16> = clean
            .iter()
            .map(|&s| {
                (f64::from(s) + sigma * noise.gauss())
                    .round()
                    .clamp(-32768.0, 32767.0) as i16
            })
            .collect();
        let mut vad = Vad::new(p);
        let f = vad.frame_len();
        let onset = (p.onset_ms as usize * 16).div_ceil(f) * f;
        let pre = (p.pre_roll_ms as usize * 16).div_ceil(f) * f;
        let hang = (p.hangover_ms as usize * 16).div_ceil(f) * f;
        let mut found = Vec::new();
        let mut start = 0;
        for (i, frame) in x.chunks_exact(f).enumerate() {
            let end = (i + 1) * f;
            match vad.step(frame) {
                VadStep::Began => start = end.saturating_sub(onset + pre),
                VadStep::Ended { forced } => {
                    found.push((start, if forced { end } else { end - hang }));
                }
                _ => {}
            }
        }
        let overlaps = |(a, b): (usize, usize), (c, d): (usize, usize)| a < d && c < b;
        let (mut hit, mut split, mut missed) = (0, 0, 0);
        let (mut starts, mut ends) = (Vec::new(), Vec::new());
        for &s in &spans {
            let mine: Vec<_> = found.iter().filter(|&&u| overlaps(u, s)).collect();
            match mine.len() {
                0 => missed += 1,
                1 => hit += 1,
                _ => split += 1,
            }
            if let (Some(first), Some(last)) = (mine.first(), mine.last()) {
                starts.push((first.0 as f64 - s.0 as f64) / 16.0);
                ends.push((last.1 as f64 - s.1 as f64) / 16.0);
            }
        }
        let false_starts = found
            .iter()
            .filter(|&&u| !spans.iter().any(|&s| overlaps(u, s)))
            .count();
        let med = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            if v.is_empty() {
                (f64::NAN, f64::NAN)
            } else {
                let worst = v
                    .iter()
                    .copied()
                    .fold(0.0f64, |w, e| if e.abs() > w.abs() { e } else { w });
                (v[v.len() / 2], worst)
            }
        };
        let (sm, sw) = med(&mut starts);
        let (em, ew) = med(&mut ends);
        println!(
            "| {snr:.0} | {hit} | {split} | {missed} | {false_starts} | {sm:.0}, {sw:.0} | {em:.0}, {ew:.0} |"
        );
    }
}
