//! Decodes WAV files with the default vocabulary and prints one JSON line each:
//! `cargo run --release -p socialteach-speech --example decode -- A.wav ...` (needs Debian's
//! libpocketsphinx3 and pocketsphinx-en-us).
//! With `--bench N` first, decodes each file N times and prints the median time and the
//! real-time factor (pocketsphinx decodes on one thread).
#![allow(clippy::expect_used, clippy::unwrap_used)]

fn main() {
    if let Err(why) = socialteach_speech::audio_support() {
        eprintln!("{why}");
        std::process::exit(1);
    }
    {
        use socialteach_speech::{sphinx, wav, Vocabulary};
        let mut r = sphinx::Recognizer::new(&sphinx::ModelPaths::default(), &Vocabulary::default())
            .expect("recogniser");
        let mut args: Vec<String> = std::env::args().skip(1).collect();
        if args.first().map(String::as_str) == Some("--bench") {
            let n: usize = args.get(1).and_then(|s| s.parse().ok()).expect("--bench N");
            for p in &args[2..] {
                let s = wav::read(std::path::Path::new(p)).expect("wav");
                let mut t: Vec<f64> = (0..n)
                    .map(|_| {
                        let c = std::time::Instant::now();
                        r.recognize(&s, 5).expect("decode");
                        c.elapsed().as_secs_f64() * 1e3
                    })
                    .collect();
                t.sort_by(f64::total_cmp);
                let audio_ms = s.len() as f64 / 16.0;
                println!(
                    "{p}: {audio_ms:.0} ms of audio, decode median {:.1} ms (min {:.1}, max {:.1}) over {n}, real-time factor {:.3}",
                    t[n / 2],
                    t[0],
                    t[n - 1],
                    t[n / 2] / audio_ms
                );
            }
            return;
        }
        for p in args.drain(..) {
            let s = wav::read(std::path::Path::new(&p)).expect("wav");
            let t = std::time::Instant::now();
            let h = r.recognize(&s, 5).expect("decode");
            let ms = t.elapsed().as_secs_f64() * 1e3;
            println!("{p}\t{ms:.1} ms\t{}", serde_json::to_string(&h).unwrap());
        }
    }
}
