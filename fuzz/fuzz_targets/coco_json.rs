//! COCO ground truth JSON.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = socialteach_formats::coco::CocoGroundTruth::parse(text, std::path::Path::new("gt.json"));
    }
});
