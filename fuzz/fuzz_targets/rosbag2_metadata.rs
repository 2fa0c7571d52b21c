//! A rosbag2 folder's `metadata.yaml`, as `socialteach import` reads it: the storage and the
//! files it lists (`socialteach_ros2::bag::metadata_files`), which must stay inside the folder.
//! Each input must be read or refused without a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let dir = Path::new("/bag");
    if let Ok(files) =
        socialteach_ros2::bag::metadata_files(text, dir, &dir.join("metadata.yaml"))
    {
        assert!(files.iter().all(|f| f.starts_with(dir)), "{files:?}");
    }
});
