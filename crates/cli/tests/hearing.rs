#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! The sound card from the command line: `run --list-mics` names ALSA's capture devices (a
//! file-backed PCM in the user's `.asoundrc` stands in for a microphone: this machine has
//! none), and `run --mic DEVICE` refuses a device that cannot capture before anything starts,
//! naming it.
#![allow(clippy::disallowed_methods)] // fixtures are written directly

use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_socialteach");

fn alsa_here() -> bool {
    let ok = std::path::Path::new("/usr/share/alsa/alsa.conf").exists();
    if !ok {
        assert!(
            std::env::var_os("SOCIALTEACH_REQUIRE_SPEECH").is_none(),
            "ALSA (libasound2) is missing, and SOCIALTEACH_REQUIRE_SPEECH is set"
        );
        eprintln!("skipping: ALSA is not installed");
    }
    ok
}

#[test]
fn list_mics_names_the_capture_devices_and_a_bad_mic_is_refused() {
    if !alsa_here() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("said.raw");
    std::fs::write(&raw, vec![0u8; 32_000]).unwrap();
    std::fs::write(
        dir.path().join(".asoundrc"),
        format!(
            "pcm.teacher {{\n type file\n slave.pcm \"null\"\n file \"/dev/null\"\n infile \"{}\"\n format \"raw\"\n hint {{ show on description \"the teacher, from a file\" }}\n}}\n",
            raw.display()
        ),
    )
    .unwrap();
    let o = Command::new(BIN)
        .args(["run", "--list-mics"])
        .env("HOME", dir.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8(o.stdout).unwrap();
    assert!(
        out.lines()
            .any(|l| l == "teacher\tthe teacher, from a file"),
        "{out}"
    );
    let o = Command::new(BIN)
        .args(["run", "--yarp", "--mic", "no-such-microphone"])
        .args(["--name-server", "127.0.0.1:9"])
        .env("HOME", dir.path())
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("microphone \"no-such-microphone\"") && err.contains("--list-mics"),
        "{err}"
    );
    assert!(!err.contains("name server"), "{err}");
}
