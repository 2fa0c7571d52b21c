//! ROS 2 messages with the fields, in the order, of the distro's `.msg` files (CDR carries no
//! field names: the order and the types are the layout), and their `ros2msg` schema texts as
//! rosbag2 writes them (the message's definition, then each type it uses after a line of 80 `=`
//! and `MSG: package/Type`).

use serde::{Deserialize, Serialize};

/// `builtin_interfaces/msg/Time`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, 0 to 999 999 999.
    pub nanosec: u32,
}

impl Time {
    /// The time `t` seconds after the epoch (rounded to the nanosecond; negative and
    /// non-finite times are 0).
    pub fn from_secs(t: f64) -> Time {
        if !(t.is_finite() && t > 0.0) {
            return Time::default();
        }
        // Whole seconds and the fraction apart: nanoseconds since the epoch (1.7e18) are beyond
        // a double's 53 bits.
        let whole = t.floor();
        let mut ns = ((t - whole) * 1e9).round() as u32;
        let mut sec = whole.min(f64::from(i32::MAX)) as i32;
        if ns >= 1_000_000_000 {
            ns -= 1_000_000_000;
            sec = sec.saturating_add(1);
        }
        Time { sec, nanosec: ns }
    }

    /// Nanoseconds since the epoch (0 for a time before it).
    pub fn nanos(&self) -> u64 {
        if self.sec < 0 {
            return 0;
        }
        self.sec as u64 * 1_000_000_000 + u64::from(self.nanosec)
    }

    /// Seconds since the epoch.
    pub fn secs(&self) -> f64 {
        f64::from(self.sec) + f64::from(self.nanosec) * 1e-9
    }
}

/// `std_msgs/msg/Header`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// Acquisition time.
    pub stamp: Time,
    /// The camera's frame.
    pub frame_id: String,
}

/// `sensor_msgs/msg/Image`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Image {
    /// Time and frame.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Pixel encoding (`rgb8`, `bgr8`, `16UC1`, `32FC1`, ...).
    pub encoding: String,
    /// Whether multi-byte pixels are big endian.
    pub is_bigendian: u8,
    /// Row length in bytes.
    pub step: u32,
    /// The pixels, `step * height` bytes.
    pub data: Vec<u8>,
}

/// `sensor_msgs/msg/RegionOfInterest`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RegionOfInterest {
    /// Leftmost pixel.
    pub x_offset: u32,
    /// Topmost pixel.
    pub y_offset: u32,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Whether to rectify.
    pub do_rectify: bool,
}

/// `sensor_msgs/msg/CameraInfo`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CameraInfo {
    /// Time and frame.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// `plumb_bob`, `rational_polynomial`, ...
    pub distortion_model: String,
    /// Distortion coefficients.
    pub d: Vec<f64>,
    /// Intrinsic matrix, row-major 3 x 3.
    pub k: [f64; 9],
    /// Rectification, row-major 3 x 3.
    pub r: [f64; 9],
    /// Projection, row-major 3 x 4.
    pub p: [f64; 12],
    /// Horizontal binning.
    pub binning_x: u32,
    /// Vertical binning.
    pub binning_y: u32,
    /// Region of interest.
    pub roi: RegionOfInterest,
}

/// `std_msgs/msg/String`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StringMsg {
    /// The text.
    pub data: String,
}

const SEP: &str =
    "================================================================================";

const TIME: &str = "int32 sec\nuint32 nanosec\n";
const HEADER: &str = "builtin_interfaces/Time stamp\nstring frame_id\n";
const IMAGE: &str = "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n";
const ROI: &str =
    "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n";
const CAMERA_INFO: &str = "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\nfloat64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\nuint32 binning_y\nRegionOfInterest roi\n";
const STRING: &str = "string data\n";

fn schema(main: &str, deps: &[(&str, &str)]) -> String {
    let mut s = main.to_string();
    for (name, text) in deps {
        s.push_str(&format!("{SEP}\nMSG: {name}\n{text}"));
    }
    s
}

/// A message type: its ROS 2 name (`sensor_msgs/msg/Image`) and `ros2msg` schema.
pub trait RosMessage: Serialize + for<'de> Deserialize<'de> {
    /// `package/msg/Type`.
    const NAME: &'static str;
    /// The `ros2msg` schema text.
    fn schema() -> String;
}

impl RosMessage for Image {
    const NAME: &'static str = "sensor_msgs/msg/Image";
    fn schema() -> String {
        schema(
            IMAGE,
            &[
                ("std_msgs/Header", HEADER),
                ("builtin_interfaces/Time", TIME),
            ],
        )
    }
}

impl RosMessage for CameraInfo {
    const NAME: &'static str = "sensor_msgs/msg/CameraInfo";
    fn schema() -> String {
        schema(
            CAMERA_INFO,
            &[
                ("std_msgs/Header", HEADER),
                ("builtin_interfaces/Time", TIME),
                ("sensor_msgs/RegionOfInterest", ROI),
            ],
        )
    }
}

impl RosMessage for StringMsg {
    const NAME: &'static str = "std_msgs/msg/String";
    fn schema() -> String {
        STRING.to_string()
    }
}

/// `msg` in CDR, little endian, with its 4-byte encapsulation header, as ROS 2 sends it.
pub fn to_cdr<M: RosMessage>(msg: &M) -> crate::Result<Vec<u8>> {
    cdr::serialize::<_, _, cdr::CdrLe>(msg, cdr::Infinite).map_err(|e| crate::Ros2Error::Cdr {
        what: M::NAME,
        problem: e.to_string(),
    })
}

/// A message from CDR (either endianness, as its encapsulation header says).
pub fn from_cdr<M: RosMessage>(bytes: &[u8]) -> crate::Result<M> {
    cdr::deserialize::<M>(bytes).map_err(|e| crate::Ros2Error::Cdr {
        what: M::NAME,
        problem: e.to_string(),
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn a_string_message_is_ros_2_cdr_byte_for_byte() {
        // rclcpp's std_msgs/String "hi": encapsulation CDR_LE, length 3 (with the NUL), "hi\0".
        let b = to_cdr(&StringMsg { data: "hi".into() }).unwrap();
        assert_eq!(b, [0, 1, 0, 0, 3, 0, 0, 0, b'h', b'i', 0]);
        assert_eq!(from_cdr::<StringMsg>(&b).unwrap().data, "hi");
    }

    #[test]
    fn camera_info_aligns_its_doubles_on_eight_bytes_after_the_header() {
        let ci = CameraInfo {
            header: Header {
                stamp: Time { sec: 1, nanosec: 2 },
                frame_id: "cam".into(),
            },
            height: 480,
            width: 640,
            distortion_model: "plumb_bob".into(),
            d: vec![0.0; 5],
            k: [1.0; 9],
            ..CameraInfo::default()
        };
        let b = to_cdr(&ci).unwrap();
        // After the encapsulation: sec, nanosec (8), "cam\0" (4+4 = 16), height, width (24),
        // "plumb_bob\0" (4+10 = 38), pad to 40, d's length (44), pad to 48: d[0] at 48.
        assert_eq!(&b[4 + 40..4 + 44], &5u32.to_le_bytes());
        assert_eq!(&b[4 + 48..4 + 56], &0f64.to_le_bytes());
        assert_eq!(from_cdr::<CameraInfo>(&b).unwrap(), ci);
    }

    #[test]
    fn times_convert_to_the_nanosecond() {
        let t = Time::from_secs(1_700_000_000.25);
        assert_eq!((t.sec, t.nanosec), (1_700_000_000, 250_000_000));
        assert_eq!(t.nanos(), 1_700_000_000_250_000_000);
        assert_eq!(Time::from_secs(f64::NAN), Time::default());
    }
}
