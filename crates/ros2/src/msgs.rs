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

impl CameraInfo {
    /// The pinhole intrinsics of its image size and matrix `k` (not checked).
    pub fn intrinsics(&self) -> socialteach_types::Intrinsics {
        socialteach_types::Intrinsics {
            width: self.width,
            height: self.height,
            fx: self.k[0],
            fy: self.k[4],
            cx: self.k[2],
            cy: self.k[5],
        }
    }
}

/// `std_msgs/msg/String`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StringMsg {
    /// The text.
    pub data: String,
}

/// `geometry_msgs/msg/Point`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// Metres (camera frame: right).
    pub x: f64,
    /// Metres (camera frame: down).
    pub y: f64,
    /// Metres (camera frame: forward).
    pub z: f64,
}

/// `geometry_msgs/msg/PointStamped`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PointStamped {
    /// Time and frame.
    pub header: Header,
    /// The point.
    pub point: Point,
}

/// `geometry_msgs/msg/Quaternion`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Default for Quaternion {
    /// The identity (as the `.msg` default `w 1`).
    fn default() -> Self {
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

/// `geometry_msgs/msg/Pose`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position.
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}

/// A fixed `float64[36]` (serde derives arrays up to 32 only): 36 doubles, no length, as CDR
/// lays out a fixed array.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Covariance(pub [f64; 36]);

impl Default for Covariance {
    fn default() -> Self {
        Covariance([0.0; 36])
    }
}

impl Serialize for Covariance {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeTuple;
        let mut t = s.serialize_tuple(36)?;
        for v in &self.0 {
            t.serialize_element(v)?;
        }
        t.end()
    }
}

impl<'de> Deserialize<'de> for Covariance {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Covariance;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("36 doubles")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut a: A,
            ) -> Result<Covariance, A::Error> {
                let mut c = [0.0; 36];
                for (i, v) in c.iter_mut().enumerate() {
                    *v = a
                        .next_element()?
                        .ok_or_else(|| serde::de::Error::invalid_length(i, &self))?;
                }
                Ok(Covariance(c))
            }
        }
        d.deserialize_tuple(36, V)
    }
}

/// `geometry_msgs/msg/PoseWithCovariance`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    /// The pose.
    pub pose: Pose,
    /// Row-major 6 x 6.
    pub covariance: Covariance,
}

/// `vision_msgs/msg/Point2D` (vision_msgs 4.x).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Point2D {
    /// Pixels.
    pub x: f64,
    /// Pixels.
    pub y: f64,
}

/// `vision_msgs/msg/Pose2D` (vision_msgs 4.x: a `Point2D` position, where 3.x had `x y theta`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose2D {
    /// The centre.
    pub position: Point2D,
    /// Radians.
    pub theta: f64,
}

/// `vision_msgs/msg/BoundingBox2D`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BoundingBox2D {
    /// The box's centre, pixels.
    pub center: Pose2D,
    /// Width, pixels.
    pub size_x: f64,
    /// Height, pixels.
    pub size_y: f64,
}

/// `vision_msgs/msg/ObjectHypothesis`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ObjectHypothesis {
    /// The class (the object's name).
    pub class_id: String,
    /// The score.
    pub score: f64,
}

/// `vision_msgs/msg/ObjectHypothesisWithPose`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ObjectHypothesisWithPose {
    /// Class and score.
    pub hypothesis: ObjectHypothesis,
    /// Pose (unused by a 2D detector: identity, zero covariance).
    pub pose: PoseWithCovariance,
}

/// `vision_msgs/msg/Detection2D`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Detection2D {
    /// Time and frame.
    pub header: Header,
    /// Class hypotheses.
    pub results: Vec<ObjectHypothesisWithPose>,
    /// The box.
    pub bbox: BoundingBox2D,
    /// A tracking id (empty).
    pub id: String,
}

/// `vision_msgs/msg/Detection2DArray`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Detection2DArray {
    /// Time and frame of the image.
    pub header: Header,
    /// The detections.
    pub detections: Vec<Detection2D>,
}

impl Detection2D {
    /// A box `x0 y0 x1 y1` (pixels) of class `label` with `score`.
    pub fn of_box(header: Header, [x0, y0, x1, y1]: [f64; 4], label: &str, score: f64) -> Self {
        Detection2D {
            header,
            results: vec![ObjectHypothesisWithPose {
                hypothesis: ObjectHypothesis {
                    class_id: label.to_string(),
                    score,
                },
                pose: PoseWithCovariance::default(),
            }],
            bbox: BoundingBox2D {
                center: Pose2D {
                    position: Point2D {
                        x: (x0 + x1) / 2.0,
                        y: (y0 + y1) / 2.0,
                    },
                    theta: 0.0,
                },
                size_x: x1 - x0,
                size_y: y1 - y0,
            },
            id: String::new(),
        }
    }
}

/// `sensor_msgs/msg/CompressedImage`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CompressedImage {
    /// Time and frame.
    pub header: Header,
    /// `jpeg` or `png`.
    pub format: String,
    /// The compressed image.
    pub data: Vec<u8>,
}

/// `audio_common_msgs/msg/AudioData` (ros-drivers/audio_common, its `ros2` branch, as
/// `audio_capture_node` publishes on `audio`): `uint8[] data`, the samples in the format its
/// [`AudioInfo`] gives.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct AudioData {
    /// The samples' bytes.
    pub data: Vec<u8>,
}

/// `audio_common_msgs/msg/AudioInfo` (published every 5 s on `audio_info`, beside `audio`).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct AudioInfo {
    /// Number of channels.
    pub channels: u8,
    /// Sampling rate, Hz.
    pub sample_rate: u32,
    /// Audio format (`S16LE`).
    pub sample_format: String,
    /// Amount of audio data per second, bits/s.
    pub bitrate: u32,
    /// Audio coding format (`wave`, `mp3`).
    pub coding_format: String,
}

/// `socialteach_msgs/msg/Person` (ours: `crates/ros2/msg/socialteach_msgs`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Person {
    /// BODY_25 columns, pixels.
    pub body_x: Vec<f32>,
    /// BODY_25 rows, pixels.
    pub body_y: Vec<f32>,
    /// BODY_25 confidences (0: not seen).
    pub body_confidence: Vec<f32>,
    /// Face-70 columns (empty without a face).
    pub face_x: Vec<f32>,
    /// Face-70 rows.
    pub face_y: Vec<f32>,
    /// Face-70 confidences.
    pub face_confidence: Vec<f32>,
    /// The person's track (`Skeleton::id`), -1 for none.
    pub id: i32,
}

/// `socialteach_msgs/msg/People` (ours).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct People {
    /// The colour image's stamp and frame.
    pub header: Header,
    /// The people.
    pub people: Vec<Person>,
    /// Index of the teacher in `people`, -1 when not found.
    pub teacher: i32,
    /// `recognised`, `tracked` or empty.
    pub teacher_found: String,
    /// The teacher's last face-recognition score.
    pub teacher_score: f64,
    /// The eye-contact probability (NaN without a usable face).
    pub eye_contact_probability: f64,
    /// Whether the robot sees eye contact.
    pub eye_contact: bool,
    /// How long the eye contact has lasted, seconds.
    pub eye_contact_s: f64,
    /// `left`, `right` or empty.
    pub hand: String,
    /// The confidence in the hand.
    pub hand_confidence: f64,
    /// The machine's state after the frame.
    pub state: String,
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

const POINT: &str = "float64 x\nfloat64 y\nfloat64 z\n";
const POINT_STAMPED: &str = "std_msgs/Header header\ngeometry_msgs/Point point\n";
const QUATERNION: &str = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";
const POSE: &str = "Point position\nQuaternion orientation\n";
const POSE_COV: &str = "Pose pose\nfloat64[36] covariance\n";
const POINT2D: &str = "float64 x\nfloat64 y\n";
const POSE2D: &str = "vision_msgs/Point2D position\nfloat64 theta\n";
const BBOX2D: &str = "vision_msgs/Pose2D center\nfloat64 size_x\nfloat64 size_y\n";
const HYPOTHESIS: &str = "string class_id\nfloat64 score\n";
const HYPOTHESIS_POSE: &str =
    "ObjectHypothesis hypothesis\ngeometry_msgs/PoseWithCovariance pose\n";
const DETECTION2D: &str =
    "std_msgs/Header header\nObjectHypothesisWithPose[] results\nBoundingBox2D bbox\nstring id\n";
const DETECTION2D_ARRAY: &str = "std_msgs/Header header\nDetection2D[] detections\n";

const COMPRESSED: &str = "std_msgs/Header header\nstring format\nuint8[] data\n";
/// The `.msg` files of our package, shipped in `crates/ros2/msg/socialteach_msgs`.
const AUDIO_DATA: &str = "uint8[] data\n";
const AUDIO_INFO: &str = "uint8 channels\nuint32 sample_rate\nstring sample_format\nuint32 bitrate\nstring coding_format\n";
const PERSON: &str = include_str!("../msg/socialteach_msgs/msg/Person.msg");
const PEOPLE: &str = include_str!("../msg/socialteach_msgs/msg/People.msg");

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

impl RosMessage for PointStamped {
    const NAME: &'static str = "geometry_msgs/msg/PointStamped";
    fn schema() -> String {
        schema(
            POINT_STAMPED,
            &[
                ("std_msgs/Header", HEADER),
                ("builtin_interfaces/Time", TIME),
                ("geometry_msgs/Point", POINT),
            ],
        )
    }
}

impl RosMessage for Detection2DArray {
    const NAME: &'static str = "vision_msgs/msg/Detection2DArray";
    fn schema() -> String {
        schema(
            DETECTION2D_ARRAY,
            &[
                ("std_msgs/Header", HEADER),
                ("builtin_interfaces/Time", TIME),
                ("vision_msgs/Detection2D", DETECTION2D),
                ("vision_msgs/ObjectHypothesisWithPose", HYPOTHESIS_POSE),
                ("vision_msgs/ObjectHypothesis", HYPOTHESIS),
                ("geometry_msgs/PoseWithCovariance", POSE_COV),
                ("geometry_msgs/Pose", POSE),
                ("geometry_msgs/Point", POINT),
                ("geometry_msgs/Quaternion", QUATERNION),
                ("vision_msgs/BoundingBox2D", BBOX2D),
                ("vision_msgs/Pose2D", POSE2D),
                ("vision_msgs/Point2D", POINT2D),
            ],
        )
    }
}

impl RosMessage for CompressedImage {
    const NAME: &'static str = "sensor_msgs/msg/CompressedImage";
    fn schema() -> String {
        schema(
            COMPRESSED,
            &[
                ("std_msgs/Header", HEADER),
                ("builtin_interfaces/Time", TIME),
            ],
        )
    }
}

impl RosMessage for AudioData {
    const NAME: &'static str = "audio_common_msgs/msg/AudioData";
    fn schema() -> String {
        AUDIO_DATA.to_string()
    }
}

impl RosMessage for AudioInfo {
    const NAME: &'static str = "audio_common_msgs/msg/AudioInfo";
    fn schema() -> String {
        AUDIO_INFO.to_string()
    }
}

impl RosMessage for People {
    const NAME: &'static str = "socialteach_msgs/msg/People";
    fn schema() -> String {
        schema(
            PEOPLE,
            &[
                ("std_msgs/Header", HEADER),
                ("builtin_interfaces/Time", TIME),
                ("socialteach_msgs/Person", PERSON),
            ],
        )
    }
}

/// `msg` in CDR, little endian, with its 4-byte encapsulation header, as ROS 2 sends it.
pub fn to_cdr<M: RosMessage>(msg: &M) -> crate::Result<Vec<u8>> {
    cdr::serialize::<_, _, cdr::CdrLe>(msg, cdr::Infinite).map_err(|e| crate::Ros2Error::Cdr {
        what: M::NAME,
        source: Box::new(e),
    })
}

/// A message from CDR (either endianness, as its encapsulation header says). Bounded by the
/// message's own bytes: a string or sequence declared longer than the bytes left is refused
/// before anything is allocated for it (our own reader, `cdr_read`: `cdr` 0.2.4 allocates a
/// string's declared length, up to 4 GiB, before its `Bounded` limit is checked).
pub fn from_cdr<M: RosMessage>(bytes: &[u8]) -> crate::Result<M> {
    crate::cdr_read::from_bytes::<M>(bytes).map_err(|e| crate::Ros2Error::Cdr {
        what: M::NAME,
        source: Box::new(e),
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
    fn a_detection_lays_out_its_fixed_covariance_without_a_length() {
        let h = Header {
            stamp: Time { sec: 1, nanosec: 2 },
            frame_id: "cam".into(),
        };
        let d = Detection2D::of_box(h.clone(), [10.0, 20.0, 30.0, 60.0], "mug", 0.5);
        assert_eq!(d.bbox.center.position, Point2D { x: 20.0, y: 40.0 });
        assert_eq!((d.bbox.size_x, d.bbox.size_y), (20.0, 40.0));
        let a = Detection2DArray {
            header: h,
            detections: vec![d],
        };
        let b = to_cdr(&a).unwrap();
        // header 16, detections' length (20); the detection's header (36), results' length
        // (40), "mug" (48), score (56), pose 7 doubles (112), covariance 36 doubles, no length
        // (400), bbox 5 doubles (440), id's length and NUL (445).
        assert_eq!(b.len(), 4 + 445);
        assert_eq!(&b[4 + 48..4 + 56], &0.5f64.to_le_bytes());
        assert_eq!(&b[4 + 400..4 + 408], &20f64.to_le_bytes());
        assert_eq!(from_cdr::<Detection2DArray>(&b).unwrap(), a);
    }

    /// `m` in CDR in both endiannesses, decoded by our reader and by `cdr`'s: equal to `m`.
    fn decodes_as_cdr_does<M: RosMessage + PartialEq + std::fmt::Debug>(m: &M) {
        let le = to_cdr(m).unwrap();
        let be = cdr::serialize::<_, _, cdr::CdrBe>(m, cdr::Infinite).unwrap();
        assert_eq!(be[1], 0);
        for b in [le, be] {
            let ours: M = from_cdr(&b).unwrap();
            let theirs: M = cdr::deserialize(&b).unwrap();
            assert_eq!(&ours, m);
            assert_eq!(ours, theirs);
        }
    }

    fn header() -> Header {
        Header {
            stamp: Time {
                sec: 1_700_000_000,
                nanosec: 123_456_789,
            },
            frame_id: "camera_color_optical_frame".into(),
        }
    }

    #[test]
    fn every_message_decodes_as_the_cdr_crate_decodes_it() {
        decodes_as_cdr_does(&StringMsg {
            data: "this is the mug: ünïcödé".into(),
        });
        decodes_as_cdr_does(&StringMsg::default());
        decodes_as_cdr_does(&Image {
            header: header(),
            height: 2,
            width: 3,
            encoding: "bgr8".into(),
            is_bigendian: 1,
            step: 9,
            data: (0..18).collect(),
        });
        let k = socialteach_types::Intrinsics::REALSENSE_D435_640X480;
        let mut ci = crate::bag::camera_info(&k, header());
        ci.roi.do_rectify = true;
        ci.binning_y = 2;
        decodes_as_cdr_does(&ci);
        decodes_as_cdr_does(&PointStamped {
            header: header(),
            point: Point {
                x: 0.1,
                y: -0.2,
                z: 1.5,
            },
        });
        decodes_as_cdr_does(&Detection2DArray {
            header: header(),
            detections: vec![
                Detection2D::of_box(header(), [1.0, 2.0, 30.0, 40.0], "mug", 0.75),
                Detection2D::of_box(header(), [5.0, 6.0, 7.0, 8.0], "ball", 0.5),
            ],
        });
        decodes_as_cdr_does(&CompressedImage {
            header: header(),
            format: "jpeg".into(),
            data: vec![0xff, 0xd8, 0xff, 0xd9, 7],
        });
        decodes_as_cdr_does(&People {
            header: header(),
            people: vec![
                Person {
                    body_x: vec![1.0; 25],
                    body_y: vec![2.0; 25],
                    body_confidence: vec![0.5; 25],
                    face_x: vec![3.0; 70],
                    face_y: vec![4.0; 70],
                    face_confidence: vec![0.25; 70],
                    id: 3,
                },
                Person::default(),
            ],
            teacher: 0,
            teacher_found: "recognised".into(),
            teacher_score: 0.9,
            eye_contact_probability: 0.8,
            eye_contact: true,
            eye_contact_s: 1.25,
            hand: "left".into(),
            hand_confidence: 0.7,
            state: "collecting".into(),
        });
    }

    /// A message's error text.
    fn refused<M: RosMessage + std::fmt::Debug>(b: &[u8]) -> String {
        from_cdr::<M>(b).unwrap_err().to_string()
    }

    #[test]
    fn a_string_declared_longer_than_the_message_is_refused_before_it_is_allocated() {
        // std_msgs/String claiming 4 GiB - 1 bytes, with 3 present.
        let mut b = vec![0, 1, 0, 0];
        b.extend_from_slice(&u32::MAX.to_le_bytes());
        b.extend_from_slice(b"hi\0");
        let e = refused::<StringMsg>(&b);
        assert!(e.contains("std_msgs/msg/String"), "{e}");
        assert!(
            e.contains("a string of 4294967295 bytes declared at byte 4"),
            "{e}"
        );
        assert!(e.contains("only 3 bytes left"), "{e}");
        // The same, big endian.
        let mut b = vec![0, 0, 0, 0];
        b.extend_from_slice(&u32::MAX.to_be_bytes());
        let e = refused::<StringMsg>(&b);
        assert!(e.contains("4294967295 bytes declared"), "{e}");
        // An Image whose frame_id, then whose encoding, claims 2 GiB.
        let im = Image {
            header: header(),
            height: 1,
            width: 1,
            encoding: "mono8".into(),
            step: 1,
            data: vec![7],
            ..Image::default()
        };
        let good = to_cdr(&im).unwrap();
        let mut b = good.clone();
        // frame_id's length: after the encapsulation (4) and the stamp (8).
        b[12..16].copy_from_slice(&(1u32 << 31).to_le_bytes());
        let e = refused::<Image>(&b);
        assert!(e.contains("sensor_msgs/msg/Image"), "{e}");
        assert!(
            e.contains("a string of 2147483648 bytes declared at byte 12"),
            "{e}"
        );
        // encoding's length: after frame_id (its length, 27 bytes and a pad byte), height, width.
        let at = 4 + 8 + 4 + 28 + 8;
        assert_eq!(&b[at..at + 4], &6u32.to_le_bytes());
        let mut b = good.clone();
        b[at..at + 4].copy_from_slice(&(1u32 << 31).to_le_bytes());
        let e = refused::<Image>(&b);
        assert!(
            e.contains(&format!("2147483648 bytes declared at byte {at}")),
            "{e}"
        );
        // CameraInfo's distortion_model.
        let ci = CameraInfo {
            header: header(),
            distortion_model: "plumb_bob".into(),
            ..CameraInfo::default()
        };
        let mut b = to_cdr(&ci).unwrap();
        let at = 4 + 8 + 4 + 28 + 8;
        assert_eq!(&b[at..at + 4], &10u32.to_le_bytes());
        b[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
        let e = refused::<CameraInfo>(&b);
        assert!(e.contains("4294967295 bytes declared"), "{e}");
    }

    #[test]
    fn a_sequence_declared_longer_than_the_message_is_refused() {
        // An Image whose data claims u32::MAX bytes: its length is the message's last word.
        let im = Image {
            header: header(),
            encoding: "mono8".into(),
            ..Image::default()
        };
        let mut b = to_cdr(&im).unwrap();
        let at = b.len() - 4;
        b[at..].copy_from_slice(&u32::MAX.to_le_bytes());
        let e = refused::<Image>(&b);
        assert!(
            e.contains("a sequence of 4294967295 elements declared"),
            "{e}"
        );
        assert!(e.contains("only 0 bytes left"), "{e}");
        // People claiming u32::MAX people (its first field after the header).
        let mut b = to_cdr(&People {
            header: header(),
            ..People::default()
        })
        .unwrap();
        let at = 4 + 8 + 4 + 28;
        assert_eq!(&b[at..at + 4], &0u32.to_le_bytes());
        b[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
        let e = refused::<People>(&b);
        assert!(e.contains("a sequence of 4294967295 elements"), "{e}");
    }

    #[test]
    fn truncated_and_garbage_cdr_are_refused_with_their_reason() {
        let good = to_cdr(&PointStamped {
            header: header(),
            ..PointStamped::default()
        })
        .unwrap();
        for n in 0..good.len() {
            assert!(from_cdr::<PointStamped>(&good[..n]).is_err(), "{n} bytes");
        }
        let e = refused::<PointStamped>(&good[..good.len() - 1]);
        assert!(e.contains("cut short"), "{e}");
        assert!(refused::<StringMsg>(&[0, 1]).contains("encapsulation header"));
        assert!(refused::<StringMsg>(&[0, 9, 0, 0, 1, 0, 0, 0, 0]).contains("encapsulation"));
        // A bool that is neither 0 nor 1 (RegionOfInterest.do_rectify, CameraInfo's last byte).
        let mut b = to_cdr(&CameraInfo::default()).unwrap();
        let last = b.len() - 1;
        b[last] = 2;
        assert!(refused::<CameraInfo>(&b).contains("a bool of 2"));
        // Not UTF-8.
        let b = [0, 1, 0, 0, 3, 0, 0, 0, 0xff, 0xfe, 0];
        assert!(refused::<StringMsg>(&b).contains("the string at byte 4"));
    }

    #[test]
    fn times_convert_to_the_nanosecond() {
        let t = Time::from_secs(1_700_000_000.25);
        assert_eq!((t.sec, t.nanosec), (1_700_000_000, 250_000_000));
        assert_eq!(t.nanos(), 1_700_000_000_250_000_000);
        assert_eq!(Time::from_secs(f64::NAN), Time::default());
    }
}
