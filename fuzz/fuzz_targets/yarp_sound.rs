//! `yarp::sig::Sound` messages (a microphone's `audio:o`): decoding never panics or allocates
//! more than the message holds; what decodes re-encodes and decodes alike, and is a chunk the
//! listener takes or refuses by name.
#![no_main]
use libfuzzer_sys::fuzz_target;
use socialteach_speech::listen::Chunk;
use socialteach_yarp::Sound;

fuzz_target!(|data: &[u8]| {
    if let Ok(s) = Sound::decode(data) {
        let back = Sound::decode(&s.encode().expect("a decoded sound re-encodes"))
            .expect("our own sound encoding");
        assert_eq!(back, s);
        let _ = Chunk::new(s.rate, s.channels, s.samples);
    }
});
