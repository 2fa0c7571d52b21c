#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! The listener on a stream as a robot's microphone gives it: 44.1 kHz stereo, two commands
//! spoken by espeak-ng in low noise with silence around them, pushed in 50 ms chunks. It must
//! find both utterances, decode them under the grammar as the same words, and be deaf while
//! muted. Skips only where pocketsphinx or the synthesiser is missing
//! (`SOCIALTEACH_REQUIRE_SPEECH=1` turns a skip into a failure).

use std::path::Path;
use std::process::Command as Cmd;
use std::time::Duration;

use socialteach_speech::listen::{Chunk, Heard, ListenParams, Listener};
use socialteach_speech::sphinx::{ModelPaths, Recognizer};
use socialteach_speech::{wav, Command, Vocabulary};

fn skip(why: &str) -> bool {
    if std::env::var_os("SOCIALTEACH_REQUIRE_SPEECH").is_some() {
        panic!("{why}, and SOCIALTEACH_REQUIRE_SPEECH is set");
    }
    eprintln!("skipping the listener test: {why}");
    true
}

fn ready() -> bool {
    if let Err(why) = socialteach_speech::audio_support().map_err(|e| e.to_string()) {
        return !skip(&why);
    }
    let ok = |t: &str| {
        Cmd::new(t)
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success())
    };
    ok("espeak-ng") && ok("sox") || !skip("espeak-ng or sox is not installed")
}

/// `text` said by espeak-ng, at 44.1 kHz stereo.
fn said(dir: &Path, text: &str) -> Vec<i16> {
    let raw = dir.join("raw.wav");
    let out = dir.join("out.wav");
    assert!(Cmd::new("espeak-ng")
        .args(["-v", "en-us", "-w"])
        .arg(&raw)
        .arg(text)
        .status()
        .unwrap()
        .success());
    assert!(Cmd::new("sox")
        .arg(&raw)
        .args(["-r", "44100", "-c", "2", "-b", "16"])
        .arg(&out)
        .status()
        .unwrap()
        .success());
    let mut r = hound::WavReader::open(&out).unwrap();
    r.samples::<i16>().map(|s| s.unwrap()).collect()
}

/// Low noise (about -60 dBFS), stereo.
fn noise(frames: usize, seed: &mut u64) -> Vec<i16> {
    (0..frames * 2)
        .map(|_| {
            *seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((*seed >> 33) % 64) as i16 - 32
        })
        .collect()
}

fn listener() -> Listener {
    Listener::start(ListenParams::default(), || {
        Recognizer::new(&ModelPaths::default(), &Vocabulary::default())
    })
}

/// Pushes the stream in 50 ms chunks, then waits for the listener to report; every report.
fn hear(l: &Listener, stream: &[i16], mute_at: Option<usize>) -> Vec<Heard> {
    let input = l.input();
    for (i, piece) in stream.chunks(4410).enumerate() {
        if mute_at == Some(i) {
            // Long enough to cover the rest of the stream.
            l.mute_for(Duration::from_secs(600));
        }
        assert!(input.push(Chunk::new(44_100, 2, piece.to_vec()).unwrap()));
    }
    let mut out = Vec::new();
    while let Some(h) = l.next_timeout(Duration::from_secs(5)) {
        let done = matches!(h, Heard::Decoded(_)) && mute_at.is_some();
        out.push(h);
        if done {
            break;
        }
        if out
            .iter()
            .filter(|h| matches!(h, Heard::Decoded(_)))
            .count()
            == 2
        {
            break;
        }
    }
    out
}

#[test]
fn commands_in_a_stereo_44_khz_stream_are_found_and_decoded() {
    if !ready() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let mut seed = 3;
    let mut stream = noise(44_100, &mut seed);
    let first_at = stream.len() / 2;
    let mug = said(dir.path(), "this is the mug");
    stream.extend(&mug);
    stream.extend(noise(44_100, &mut seed));
    let second_at = stream.len() / 2;
    stream.extend(said(dir.path(), "yes"));
    stream.extend(noise(44_100, &mut seed));

    let l = listener();
    let heard = hear(&l, &stream, None);
    let decoded: Vec<_> = heard
        .iter()
        .filter_map(|h| match h {
            Heard::Decoded(d) => Some(d),
            _ => None,
        })
        .collect();
    assert_eq!(decoded.len(), 2, "{heard:#?}");
    assert_eq!(
        decoded[0].hypothesis.command,
        Some(Command::ThisIs(
            Vocabulary::default().label("mug").unwrap().into()
        )),
        "{:?}",
        decoded[0].hypothesis
    );
    assert_eq!(decoded[1].hypothesis.command, Some(Command::Yes));
    // Each starts before its words (pre-roll), within espeak-ng's own leading silence.
    for (d, at) in decoded.iter().zip([first_at, second_at]) {
        let at_s = at as f64 / 44_100.0;
        assert!(
            d.start_s <= at_s + 0.15 && d.start_s >= at_s - 0.4,
            "{} vs {at_s}",
            d.start_s
        );
        assert!(d.end_s > d.start_s + 0.3);
        eprintln!(
            "{:?} at {:.2}-{:.2} s, final decoding {:.1} ms",
            d.hypothesis.text, d.start_s, d.end_s, d.finish_ms
        );
    }
    assert_eq!(l.lost(), 0);
    let starts = heard
        .iter()
        .filter(|h| matches!(h, Heard::UtteranceStart { .. }))
        .count();
    assert_eq!(starts, 2, "{heard:#?}");
}

#[test]
fn nothing_is_heard_while_muted() {
    if !ready() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let mut seed = 5;
    let mut stream = noise(22_050, &mut seed);
    stream.extend(said(dir.path(), "this is the mug"));
    stream.extend(noise(44_100, &mut seed));
    let mute_chunk = stream.len() / 4410;
    stream.extend(said(dir.path(), "forget the mug"));
    stream.extend(noise(44_100, &mut seed));
    let l = listener();
    let heard = hear(&l, &stream, Some(mute_chunk));
    // Give a wrong late report time to come.
    let late = l.next_timeout(Duration::from_millis(1500));
    let decoded: Vec<_> = heard
        .iter()
        .chain(late.iter())
        .filter_map(|h| match h {
            Heard::Decoded(d) => d.hypothesis.command.clone(),
            _ => None,
        })
        .collect();
    let mug = Vocabulary::default().label("mug").unwrap().to_string();
    assert_eq!(decoded, vec![Command::ThisIs(mug)], "{heard:#?}");
}

#[test]
fn a_wav_file_and_the_stream_read_the_same() {
    if !ready() {
        return;
    }
    // The same words decoded from a 16 kHz file (Recognizer::recognize) and streamed.
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("raw.wav");
    let file = dir.path().join("said.wav");
    assert!(Cmd::new("espeak-ng")
        .args(["-v", "en-us+f3", "-w"])
        .arg(&raw)
        .arg("where is the power drill")
        .status()
        .unwrap()
        .success());
    assert!(Cmd::new("sox")
        .arg(&raw)
        .args(["-r", "16000", "-c", "1", "-b", "16"])
        .arg(&file)
        .status()
        .unwrap()
        .success());
    let samples = wav::read(&file).unwrap();
    let v = Vocabulary::default();
    let mut r = Recognizer::new(&ModelPaths::default(), &v).unwrap();
    let whole = r.recognize(&samples, 0).unwrap();
    let l = listener();
    let input = l.input();
    let mut stream = vec![0i16; 8000];
    stream.extend(&samples);
    stream.extend(vec![0i16; 16_000]);
    for piece in stream.chunks(800) {
        input.push(Chunk::new(16_000, 1, piece.to_vec()).unwrap());
    }
    let got = loop {
        match l.next_timeout(Duration::from_secs(5)) {
            Some(Heard::Decoded(d)) => break d.hypothesis,
            Some(_) => {}
            None => panic!("nothing decoded"),
        }
    };
    assert_eq!(got.command, whole.command);
    assert_eq!(
        got.command,
        Some(Command::WhereIs(v.label("power drill").unwrap().into()))
    );
}
