#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! How long the listener takes to hear a command: a 2 s utterance (espeak-ng, "have a look at
//! this power drill", with low noise) streamed in real time in 20 ms chunks at 48 kHz, ROUNDS
//! times; for each, from the arrival of the end of the voice to the reading (the hangover,
//! then the decoding), and the decoding alone. Prints median and worst. The loop adds the wait
//! for its next camera frame on top (docs/hearing.md).
//!
//!     cargo run --release -p socialteach-speech --example listen_latency -- [ROUNDS]

use std::process::Command;
use std::time::{Duration, Instant};

use socialteach_speech::listen::{Chunk, Heard, ListenParams, Listener};
use socialteach_speech::sphinx::{ModelPaths, Recognizer};
use socialteach_speech::Vocabulary;

fn main() {
    let rounds: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(10);
    let dir = std::env::temp_dir().join(format!("listen-latency-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (raw, wav) = (dir.join("raw.wav"), dir.join("said.wav"));
    let text = "have a look at this power drill";
    assert!(Command::new("espeak-ng")
        .args(["-v", "en-us", "-s", "150", "-w"])
        .arg(&raw)
        .arg(text)
        .status()
        .expect("espeak-ng")
        .success());
    assert!(Command::new("sox")
        .arg(&raw)
        .args(["-r", "48000", "-c", "1", "-b", "16"])
        .arg(&wav)
        .args(["pad", "0.5", "1.0"])
        .status()
        .expect("sox")
        .success());
    let mut r = hound::WavReader::open(&wav).unwrap();
    let mut seed = 1u64;
    let samples: Vec<i16> = r
        .samples::<i16>()
        .map(|s| {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            s.unwrap().saturating_add(((seed >> 33) % 64) as i16 - 32)
        })
        .collect();
    let spoken_s = samples.len() as f64 / 48_000.0 - 1.5;
    let vocab = Vocabulary::default();
    let want = vocab.parse(text);
    let l = Listener::start(ListenParams::default(), move || {
        Recognizer::new(&ModelPaths::default(), &vocab)
    });
    let input = l.input();
    let (mut total, mut decode) = (Vec::new(), Vec::new());
    let mut right = 0;
    for _ in 0..rounds {
        let t0 = Instant::now();
        for (k, piece) in samples.chunks(960).enumerate() {
            let due = t0 + Duration::from_secs_f64((k + 1) as f64 * 0.02);
            std::thread::sleep(due.saturating_duration_since(Instant::now()));
            input.push(Chunk::new(48_000, 1, piece.to_vec()).unwrap());
        }
        let deadline = Instant::now() + Duration::from_secs(5);
        while Instant::now() < deadline {
            if let Some(Heard::Decoded(d)) = l.next_timeout(Duration::from_millis(100)) {
                total.push((d.decoded_at - d.speech_end_at).as_secs_f64() * 1e3);
                decode.push(d.finish_ms);
                right += usize::from(d.hypothesis.command == want);
                break;
            }
        }
    }
    let stats = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        (v[v.len() / 2], v[v.len() - 1])
    };
    let (tm, tw) = stats(&mut total);
    let (dm, dw) = stats(&mut decode);
    println!(
        "{} of {rounds} utterances of {spoken_s:.1} s heard ({right} as the command); voice end to reading: median {tm:.0} ms, worst {tw:.0} ms; of which decoding: median {dm:.0} ms, worst {dw:.0} ms (hangover {} ms)",
        total.len(),
        ListenParams::default().vad.hangover_ms
    );
    let _ = std::fs::remove_dir_all(&dir);
}
