#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
#![allow(clippy::disallowed_methods)]
// fixtures are written directly
// HOME is set for alsa-lib (std::env::set_var is unsafe); see the test.
#![allow(unsafe_code)]
//! The sound card path through real ALSA: this machine has no microphone, so ALSA's own
//! `file` plugin stands in for one (a PCM in the user's `.asoundrc` that captures from a raw
//! file, over the `null` device). `list` must show it, `Mic` must capture the words at the rate
//! asked for, and the listener must hear the command in them. Skips only where libasound,
//! pocketsphinx or the synthesiser is missing (`SOCIALTEACH_REQUIRE_SPEECH=1`: a failure).

use std::process::Command;
use std::time::Duration;

use socialteach_speech::listen::{Chunk, Heard, ListenParams, Listener};
use socialteach_speech::mic::{self, Mic};
use socialteach_speech::sphinx::{ModelPaths, Recognizer};
use socialteach_speech::{Command as Said, Vocabulary};

fn skip(why: &str) -> bool {
    if std::env::var_os("SOCIALTEACH_REQUIRE_SPEECH").is_some() {
        panic!("{why}, and SOCIALTEACH_REQUIRE_SPEECH is set");
    }
    eprintln!("skipping the microphone test: {why}");
    true
}

#[test]
fn a_file_microphone_through_alsa_is_heard() {
    if let Err(why) = socialteach_speech::audio_support().map_err(|e| e.to_string()) {
        if skip(&why) {
            return;
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let raw = d.join("said.raw");
    let ok = Command::new("espeak-ng")
        .args(["-v", "en-us", "-w"])
        .arg(d.join("said.wav"))
        .arg("this is the mug")
        .status()
        .is_ok_and(|s| s.success())
        && Command::new("sox")
            .arg(d.join("said.wav"))
            .args([
                "-t",
                "raw",
                "-r",
                "16000",
                "-c",
                "1",
                "-b",
                "16",
                "-e",
                "signed-integer",
            ])
            .arg(&raw)
            .args(["pad", "0.5", "1.5"])
            .status()
            .is_ok_and(|s| s.success());
    if !ok && skip("espeak-ng or sox is missing") {
        return;
    }
    // A microphone never gives digital silence: low noise (about -60 dBFS) over it all.
    let mut seed = 11u64;
    let noisy: Vec<u8> = std::fs::read(&raw)
        .unwrap()
        .chunks_exact(2)
        .flat_map(|b| {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let n = ((seed >> 33) % 64) as i16 - 32;
            i16::from_le_bytes([b[0], b[1]])
                .saturating_add(n)
                .to_le_bytes()
        })
        .collect();
    std::fs::write(&raw, noisy).unwrap();
    std::fs::write(
        d.join(".asoundrc"),
        format!(
            "pcm.teacher {{\n type file\n slave.pcm \"null\"\n file \"/dev/null\"\n infile \"{}\"\n format \"raw\"\n hint {{ show on description \"the teacher, from a file\" }}\n}}\n",
            raw.display()
        ),
    )
    .unwrap();
    // alsa-lib reads ~/.asoundrc when it first loads its configuration, in this process.
    // SAFETY: this test binary holds this one test, which sets HOME before it starts any
    // thread or reads the environment.
    unsafe { std::env::set_var("HOME", d) };
    let devices = match mic::list() {
        Ok(d) => d,
        Err(why) => {
            if skip(&why.to_string()) {
                return;
            }
            unreachable!()
        }
    };
    let teacher = devices.iter().find(|m| m.name == "teacher");
    assert!(teacher.is_some(), "{devices:?}");
    assert_eq!(teacher.unwrap().description, "the teacher, from a file");

    let mut m = Mic::open("teacher", 16_000, 1).unwrap();
    let l = Listener::start(ListenParams::default(), || {
        Recognizer::new(&ModelPaths::default(), &Vocabulary::default())
    });
    let input = l.input();
    let want = std::fs::metadata(&raw).unwrap().len() as usize / 2;
    let mut got = 0;
    let mut buf = vec![0i16; 1600];
    while got < want {
        let n = m.read(&mut buf).unwrap();
        got += n;
        input.push(Chunk::new(16_000, 1, buf[..n].to_vec()).unwrap());
    }
    let heard = loop {
        match l.next_timeout(Duration::from_secs(10)) {
            Some(Heard::Decoded(d)) => break d.hypothesis,
            Some(_) => {}
            None => panic!("nothing heard from the ALSA microphone"),
        }
    };
    assert_eq!(
        heard.command,
        Some(Said::ThisIs(
            Vocabulary::default().label("mug").unwrap().into()
        )),
        "{heard:?}"
    );
    // A device that does not exist is refused naming it.
    let e = Mic::open("no-such-microphone", 16_000, 1).unwrap_err();
    assert!(
        matches!(&e, mic::MicError::Open { name, .. } if name == "no-such-microphone"),
        "{e}"
    );
    assert!(e.to_string().contains("no-such-microphone"), "{e}");
}
