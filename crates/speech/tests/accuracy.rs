#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Spoken-command accuracy on a test set made here with espeak-ng and sox: 6 voices x every
//! command template x 10 objects (plus the commands without objects), clean and with light
//! noise (white, 20 dB below the utterance); then the confirmation turn, with the scripted
//! teacher's "yes" / "no" synthesised in the same voice and recognised by the same decoder.
//! Prints the per-voice table. Skips (with the reason) only where the recogniser or the
//! synthesiser is missing; `SOCIALTEACH_REQUIRE_SPEECH=1` (CI) turns a skip into a failure.

use socialteach_speech::dialogue::{ConfirmParams, Confirmation, Turn};
use socialteach_speech::sphinx::{ModelPaths, Recognizer};
use socialteach_speech::{wav, Command, Vocabulary};
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command as Cmd;

/// The test set's voices: the accents the en-US acoustic model is for (American, and British
/// Received Pronunciation), male and female variants. The accuracy target holds on these.
const VOICES: &[&str] = &[
    "en-us",
    "en-us+f3",
    "en-us+m3",
    "en-us-nyc",
    "en-gb-x-rp",
    "en-gb-x-rp+f2",
];
/// Accents the model was not trained for: measured and printed, not held to the target.
const OTHER_ACCENTS: &[&str] = &["en-gb", "en-gb-scotland", "en-029"];
const OBJECTS: &[&str] = &[
    "mug",
    "cracker box",
    "banana",
    "power drill",
    "scissors",
    "sugar box",
    "bleach cleanser",
    "bottle",
    "book",
    "apple",
];

fn skip(why: &str) -> bool {
    if std::env::var_os("SOCIALTEACH_REQUIRE_SPEECH").is_some() {
        panic!("{why}, and SOCIALTEACH_REQUIRE_SPEECH is set");
    }
    eprintln!("skipping the speech accuracy test: {why}");
    true
}

fn tool(name: &str) -> bool {
    Cmd::new(name)
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}

/// Every phrase of the test set with the command it must give.
fn phrases(v: &Vocabulary) -> Vec<(String, Command)> {
    let mut out = Vec::new();
    for o in OBJECTS {
        let label = v.label(o).expect("object in the vocabulary").to_string();
        for t in [
            "this is the",
            "this is a",
            "have a look at this",
            "look at this",
        ] {
            out.push((format!("{t} {o}"), Command::ThisIs(label.clone())));
        }
        out.push((format!("forget the {o}"), Command::Forget(label.clone())));
        out.push((format!("where is the {o}"), Command::WhereIs(label.clone())));
    }
    out.push(("what is this".into(), Command::WhatIsThis));
    out.push(("forget all objects".into(), Command::ForgetAll));
    out.push(("i am julia".into(), Command::IAm("julia".into())));
    out.push(("i am marco".into(), Command::IAm("marco".into())));
    out.push(("yes".into(), Command::Yes));
    out.push(("no".into(), Command::No));
    out
}

/// Synthesises `text` in `voice` at 16 kHz mono; `noisy` adds white noise 20 dB down.
fn speak(dir: &Path, voice: &str, text: &str, noisy: bool, seed: u64) -> Vec<i16> {
    let stem = format!("{}-{}", voice.replace('+', "_"), text.replace(' ', "_"));
    let raw = dir.join(format!("{stem}.raw.wav"));
    let out = dir.join(format!("{stem}.wav"));
    if !out.exists() {
        let st = Cmd::new("espeak-ng")
            .args(["-v", voice, "-w"])
            .arg(&raw)
            .arg(text)
            .status()
            .unwrap();
        assert!(st.success(), "espeak-ng failed on {text:?}");
        let st = Cmd::new("sox")
            .arg(&raw)
            .args(["-r", "16000", "-c", "1", "-b", "16"])
            .arg(&out)
            .status()
            .unwrap();
        assert!(st.success(), "sox failed");
    }
    let mut s = wav::read(&out).unwrap();
    if noisy {
        let rms = (s.iter().map(|&x| f64::from(x).powi(2)).sum::<f64>() / s.len() as f64).sqrt();
        let amp = rms * 0.1 * 3f64.sqrt(); // uniform noise with RMS = rms / 10 (20 dB down)
        let mut state = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        for x in &mut s {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let u = ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0;
            *x = (f64::from(*x) + u * amp).clamp(-32768.0, 32767.0) as i16;
        }
    }
    s
}

#[derive(Default)]
struct Tally {
    n: usize,
    first: usize,
    after: usize,
    asked: usize,
    wrong_accepted: usize,
}

#[test]
fn spoken_commands_are_recognised() {
    if let Err(why) = socialteach_speech::audio_support().map_err(|e| e.to_string()) {
        if skip(&why) {
            return;
        }
    }
    if !(tool("espeak-ng") && tool("sox")) && skip("espeak-ng or sox is not installed") {
        return;
    }
    let v = Vocabulary::default();
    let mut r = Recognizer::new(&ModelPaths::default(), &v).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let set = phrases(&v);
    let params = ConfirmParams::default();
    let mut by_voice: BTreeMap<(String, bool), Tally> = BTreeMap::new();
    let mut confusions: Vec<String> = Vec::new();
    let mut seed = 1u64;
    for voice in VOICES.iter().chain(OTHER_ACCENTS) {
        for noisy in [false, true] {
            let t = by_voice.entry((voice.to_string(), noisy)).or_default();
            for (text, want) in &set {
                seed += 1;
                let s = speak(dir.path(), voice, text, noisy, seed);
                let h = r.recognize(&s, 5).unwrap();
                t.n += 1;
                if h.command.as_ref() == Some(want) {
                    t.first += 1;
                } else if VOICES.contains(voice) {
                    confusions.push(format!(
                        "{voice}{}: {text:?} -> {:?}",
                        if noisy { " noisy" } else { "" },
                        h.text
                    ));
                }
                // Yes / no are answers: they are scored on the first reading only.
                if matches!(want, Command::Yes | Command::No) {
                    if h.command.as_ref() == Some(want) {
                        t.after += 1;
                    }
                    continue;
                }
                // The confirmation turn, answered by the scripted teacher.
                let (mut c, mut turn) = Confirmation::start(&h, params, &v);
                let mut questions = 0;
                let result = loop {
                    match turn {
                        Turn::Accept(cmd) => break Some(cmd),
                        Turn::GiveUp { .. } => break None,
                        Turn::Ask { candidate, .. } => {
                            questions += 1;
                            let answer = if &candidate == want { "yes" } else { "no" };
                            seed += 1;
                            let a = speak(dir.path(), voice, answer, noisy, seed);
                            let ha = r.recognize(&a, 0).unwrap();
                            turn = c.answer(ha.command.as_ref(), &v);
                        }
                        Turn::AskObject { .. } => {
                            questions += 1;
                            // The teacher names the object alone.
                            let spoken = want.argument().and_then(|l| v.spoken(l)).unwrap_or("it");
                            seed += 1;
                            let a = speak(dir.path(), voice, &format!("the {spoken}"), noisy, seed);
                            let label = r.recognize_object(&a).unwrap();
                            turn = c.object(label.as_deref(), &v);
                        }
                    }
                };
                t.asked += usize::from(questions > 0);
                match result {
                    Some(cmd) if &cmd == want => t.after += 1,
                    Some(_) => t.wrong_accepted += 1,
                    None => {}
                }
            }
        }
    }
    let mut all = Tally::default();
    let mut other = Tally::default();
    println!("| voice | noise | utterances | first reading | after confirmation | asked | wrong accepted |");
    println!("|---|---|---|---|---|---|---|");
    let row = |name: &str, noise: &str, t: &Tally| {
        println!(
            "| {name} | {noise} | {} | {:.1} % | {:.1} % | {} | {} |",
            t.n,
            100.0 * t.first as f64 / t.n as f64,
            100.0 * t.after as f64 / t.n as f64,
            t.asked,
            t.wrong_accepted
        )
    };
    let add = |sum: &mut Tally, t: &Tally| {
        sum.n += t.n;
        sum.first += t.first;
        sum.after += t.after;
        sum.asked += t.asked;
        sum.wrong_accepted += t.wrong_accepted;
    };
    for voice in VOICES.iter().chain(OTHER_ACCENTS) {
        for noisy in [false, true] {
            let t = &by_voice[&(voice.to_string(), noisy)];
            row(voice, if noisy { "20 dB" } else { "clean" }, t);
            if VOICES.contains(voice) {
                add(&mut all, t);
            } else {
                add(&mut other, t);
            }
        }
        if voice == VOICES.last().unwrap() {
            row("**test set (6 voices)**", "both", &all);
        }
    }
    row("other accents (not held to the target)", "both", &other);
    let first = all.first as f64 / all.n as f64;
    let after = all.after as f64 / all.n as f64;
    println!("first-reading errors ({}):", confusions.len());
    for c in confusions.iter().take(40) {
        println!("  {c}");
    }
    assert!(
        first >= 0.90,
        "command + label accuracy {:.1} % is below 90 %",
        100.0 * first
    );
    assert!(after >= first, "the confirmation turn made things worse");
}
