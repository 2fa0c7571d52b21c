//! Configuration and model files: the speech vocabulary, cue models, detector models.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok(v) = socialteach_speech::Vocabulary::from_json(text) {
            // A checked vocabulary always makes a grammar and parses its own phrases.
            let _ = v.jsgf();
            for o in &v.objects {
                let _ = v.parse(&format!("this is the {}", o.spoken));
            }
        }
        let _ = socialteach_social::CueModel::from_json(text);
        let _ = socialteach_detect::OnlineDetector::from_json(text);
    }
});
