//! CSV datasets of the classifier commands (features, then the label).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = socialteach_learn::dataset::parse_csv(text, None);
        let _ = socialteach_learn::dataset::parse_csv(text, Some(3));
    }
});
