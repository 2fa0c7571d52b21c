//! ROS 2 messages in CDR, as any participant on the DDS domain or a bag may send them: the
//! bounded reader (`socialteach_ros2::msgs::from_cdr`) on every message type the loop reads
//! or writes. Each must decode or refuse without a panic or an allocation sized by the input.
#![no_main]
use libfuzzer_sys::fuzz_target;
use socialteach_ros2::msgs::{
    from_cdr, AudioData, AudioInfo, CameraInfo, CompressedImage, Detection2DArray, Image, People,
    StringMsg,
};

fuzz_target!(|data: &[u8]| {
    let _ = from_cdr::<Image>(data);
    let _ = from_cdr::<CameraInfo>(data);
    let _ = from_cdr::<StringMsg>(data);
    let _ = from_cdr::<People>(data);
    let _ = from_cdr::<Detection2DArray>(data);
    let _ = from_cdr::<CompressedImage>(data);
    let _ = from_cdr::<AudioData>(data);
    let _ = from_cdr::<AudioInfo>(data);
});
