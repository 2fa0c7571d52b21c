//! Binary Bottles: decoding never panics, and what decodes re-encodes into bytes that decode.
#![no_main]
use libfuzzer_sys::fuzz_target;
use socialteach_yarp::binary;

fuzz_target!(|data: &[u8]| {
    if let Ok(v) = binary::decode(data) {
        let again = binary::encode(&v);
        assert!(binary::decode(&again).is_ok(), "our own encoding did not decode");
    }
    let _ = binary::decode_prefix(data);
    let _ = binary::read_from(data, 1 << 20);
});
