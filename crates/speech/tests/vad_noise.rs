#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
//! Holds docs/hearing.md's voice-activity table on real speech in noise (`listen::noise`, the
//! seven short real recordings of Debian's `pocketsphinx-testdata`): every utterance whole and
//! no false start down to 15 dB SNR, no false start at any ratio, and the rows below within one
//! recording of the documented ones. Skips only where the package is missing
//! (`SOCIALTEACH_REQUIRE_SPEECH=1`: a failure).

use socialteach_speech::listen::noise::evaluate;
use socialteach_speech::listen::VadParams;
use socialteach_speech::sphinx::testdata;

#[test]
fn the_documented_voice_activity_table_holds() {
    let sets = match testdata::sets(&testdata::default_root()) {
        Ok(s) => s,
        Err(e) => {
            assert!(
                std::env::var_os("SOCIALTEACH_REQUIRE_SPEECH").is_none(),
                "{e}, and SOCIALTEACH_REQUIRE_SPEECH is set"
            );
            eprintln!("skipping: {e}");
            return;
        }
    };
    let clips = testdata::short_recordings(&sets).unwrap();
    assert_eq!(clips.len(), 7);
    // (SNR, found whole) as docs/hearing.md gives them.
    for (snr, whole) in [
        (30.0, 7),
        (20.0, 7),
        (15.0, 7),
        (10.0, 5),
        (5.0, 4),
        (0.0, 3),
    ] {
        let r = evaluate(&clips, VadParams::default(), snr);
        eprintln!("{r:?}");
        assert_eq!(r.false_starts, 0, "{r:?}");
        if snr >= 15.0 {
            assert_eq!((r.found, r.split, r.missed), (7, 0, 0), "{r:?}");
            // The pre-roll keeps the start before the voice (at 20 dB one start falls 10 ms
            // after the quietest voiced frame), the end within half a second of the voice's.
            assert!(
                r.start_ms.iter().all(|&s| (-310.0..=20.0).contains(&s)),
                "{r:?}"
            );
            assert!(r.end_ms.iter().all(|&e| e.abs() <= 500.0), "{r:?}");
        } else {
            assert!(r.found + 1 >= whole, "{r:?}");
        }
    }
}
