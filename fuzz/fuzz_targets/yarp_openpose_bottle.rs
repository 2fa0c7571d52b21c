//! yarpOpenPose `target:o` bottles in text form.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = socialteach_formats::yarp_openpose::parse_bottle(text, std::path::Path::new("fuzz.txt"));
    }
});
