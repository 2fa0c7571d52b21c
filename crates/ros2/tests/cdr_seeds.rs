#![allow(clippy::unwrap_used)]
//! The seed corpus of the `ros2_cdr` fuzz target (`fuzz/corpus/ros2_cdr`) holds the messages
//! it claims to: a 2 x 1 rgb8 `sensor_msgs/Image` and a `std_msgs/String`, written by hand in
//! little-endian CDR. The fuzzer starts from well-formed messages only if these decode.

use socialteach_ros2::msgs::{from_cdr, Image, StringMsg};

fn seed(name: &str) -> Vec<u8> {
    std::fs::read(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../fuzz/corpus/ros2_cdr")
            .join(name),
    )
    .unwrap()
}

#[test]
fn the_fuzz_seeds_are_the_messages_they_claim() {
    let im: Image = from_cdr(&seed("image_rgb8_2x1.bin")).unwrap();
    assert_eq!((im.width, im.height, im.step), (2, 1, 6));
    assert_eq!(im.encoding, "rgb8");
    assert_eq!(im.header.frame_id, "cam");
    assert_eq!(im.data, vec![10, 20, 30, 40, 50, 60]);
    let s: StringMsg = from_cdr(&seed("string.bin")).unwrap();
    assert_eq!(s.data, "this is the mug");
}
