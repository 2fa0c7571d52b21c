//! `yarp::sig::Image` messages: decoding never panics; what decodes re-encodes and decodes alike.
#![no_main]
use libfuzzer_sys::fuzz_target;
use socialteach_yarp::Image;

fuzz_target!(|data: &[u8]| {
    if let Ok(img) = Image::decode(data) {
        let back = Image::decode(&img.encode()).expect("our own image encoding");
        assert_eq!(back, img);
    }
});
