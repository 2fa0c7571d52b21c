//! MCAP recordings, as `socialteach import` reads users' bags from other people's robots: every
//! record read with the record-length limit, every message on the camera topics decoded to
//! pixels or intrinsics (`socialteach_ros2::bag::scan_mcap`, the import's reading without its
//! writing). Each input must decode or be refused without a panic or an allocation sized by
//! the input.
#![no_main]
use libfuzzer_sys::fuzz_target;
use socialteach_ros2::bag::{scan_mcap, Topics};

fuzz_target!(|data: &[u8]| {
    let _ = scan_mcap(data, std::path::Path::new("fuzz.mcap"), &Topics::default());
});
