//! Text Bottles (`yarp write` syntax): parsing never panics; what parses prints text that parses.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok(v) = socialteach_yarp::parse_text(text) {
            let printed = socialteach_yarp::to_text(&v);
            assert!(socialteach_yarp::parse_text(&printed).is_ok(), "{printed:?} did not parse");
        }
    }
});
