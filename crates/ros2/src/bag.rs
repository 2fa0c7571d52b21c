//! ROS 2 recordings and sessions: a session written as an MCAP file with the `ros2` profile
//! (`ros2msg` schemas, CDR messages), as rosbag2 and Foxglove read it, and a user's ROS 2
//! recording (a rosbag2 folder with `metadata.yaml` and MCAP storage, or a bare `.mcap`) turned
//! into a session.
//!
//! Topics default to those of the ROS 2 realsense2_camera wrapper 4.x with
//! `align_depth.enable:=true` ([`Topics::default`]). Colour comes as `rgb8`, `bgr8`, `rgba8`,
//! `bgra8` or `mono8`; aligned depth as `16UC1` / `mono16` millimetres or `32FC1` metres (NaN
//! and negative depth become "no depth"). A colour image is paired with the depth image of the
//! nearest stamp, within half the colour frame period.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Serialize;
use socialteach_formats::session::{Session, SessionWriter};
use socialteach_types::fs::AtomicFile;
use socialteach_types::{DepthImage, Frame, Intrinsics, Rgb8Image};

use crate::msgs::{from_cdr, to_cdr, CameraInfo, Header, Image, RosMessage, Time};
use crate::{Result, Ros2Error};

/// The topics of a recording.
#[derive(Clone, Debug)]
pub struct Topics {
    /// Colour images.
    pub color: String,
    /// Depth aligned to colour.
    pub depth: String,
    /// The colour camera's intrinsics.
    pub camera_info: String,
}

impl Default for Topics {
    fn default() -> Self {
        Self {
            color: "/camera/camera/color/image_raw".into(),
            depth: "/camera/camera/aligned_depth_to_color/image_raw".into(),
            camera_info: "/camera/camera/color/camera_info".into(),
        }
    }
}

/// The optical frame the images are in (realsense2_camera's name for the colour camera).
pub const FRAME_ID: &str = "camera_color_optical_frame";

/// Largest image (width x height) a message or bag may claim: 8K x 8K, as YARP's
/// `socialteach_yarp::image::MAX_PIXELS`. Beyond the largest camera a user has (a 4K UHD camera
/// is 8.3 Mpx, a 12 Mpx still camera 4032 x 3024), well under memory (192 MiB as RGB).
pub const MAX_IMAGE_PIXELS: u64 = 8192 * 8192;

/// Most pixel bytes (`step * height`) an image may claim: `MAX_IMAGE_PIXELS` at 4 bytes a
/// pixel (`rgba8`, `32FC1`, the widest encodings read), 256 MiB.
pub const MAX_IMAGE_BYTES: u64 = MAX_IMAGE_PIXELS * 4;

/// Longest MCAP record read (a message, a schema, a chunk's header; a chunk itself is read as a
/// stream): the largest image message, `MAX_IMAGE_BYTES`, with 1 MiB for its header, strings and
/// the record's own fields. A record claiming more is refused before it is buffered.
pub const MAX_MCAP_RECORD_BYTES: u64 = MAX_IMAGE_BYTES + (1 << 20);

/// Most images an import holds while they wait for their pair (colour for its depth, or depth
/// for its colour): 16 frames, over half a second at 30 fps, where a recorder writes each
/// aligned depth image within a frame or two of its colour image (640 x 480: about 35 MiB).
/// Beyond it (a bag whose colour and depth are far apart in time), the oldest frame not yet
/// written is left out, counted in [`ImportSummary::pending_dropped`] and logged.
pub const MAX_PENDING_IMAGES: usize = 32;

/// What an export wrote.
#[derive(Clone, Debug, Serialize)]
pub struct ExportSummary {
    /// The MCAP file.
    pub path: String,
    /// Frames written (one colour, one depth and one camera info message each).
    pub frames: usize,
    /// Messages written.
    pub messages: usize,
    /// The topics.
    pub topics: Vec<String>,
}

/// What an import read and wrote.
#[derive(Clone, Debug, Serialize)]
pub struct ImportSummary {
    /// The session written.
    pub session: String,
    /// Frames in it.
    pub frames: usize,
    /// Colour images without a depth image near enough in time (not imported).
    pub unpaired: usize,
    /// Messages on other topics (ignored).
    pub other_messages: usize,
    /// First and last stamp, seconds.
    pub span_s: (f64, f64),
    /// The intrinsics, from the camera info.
    pub intrinsics: Intrinsics,
    /// Depth pixels that were NaN or negative (`32FC1`), now "no depth".
    pub depth_replaced: usize,
    /// Frames left out because more than [`MAX_PENDING_IMAGES`] images were waiting for their
    /// pair (colour and depth far apart in the bag).
    pub pending_dropped: usize,
}

/// Why the records of an MCAP file cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum RecordProblem {
    /// The reader's error where the file is cut short or corrupt.
    #[error("{source}{}: the file is truncated or corrupt here; nothing imported", if *.beyond_limit { format!(" (beyond MAX_MCAP_RECORD_BYTES, {MAX_MCAP_RECORD_BYTES} bytes)") } else { String::new() })]
    Corrupt {
        /// The reader's error.
        #[source]
        source: mcap::McapError,
        /// Whether a record claims more than [`MAX_MCAP_RECORD_BYTES`].
        beyond_limit: bool,
    },
    /// The file ends inside a record.
    #[error("the file ends in the middle of a record: truncated (a recording cut short?); nothing imported")]
    Truncated,
    /// A record that does not parse.
    #[error("{source}: a corrupt record; nothing imported")]
    BadRecord {
        /// The parser's error.
        #[source]
        source: mcap::McapError,
    },
    /// A message on a channel no record described.
    #[error("channel {0} was never described")]
    UnknownChannel(u16),
    /// A message of a topic the import reads, with another schema or encoding.
    #[error("{topic} carries {schema:?} in {encoding:?}; expected {want} in cdr")]
    Schema {
        /// The topic.
        topic: String,
        /// Its schema.
        schema: String,
        /// Its encoding.
        encoding: String,
        /// The schema expected.
        want: &'static str,
    },
}

/// Why a message of a topic the import reads cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum MessageProblem {
    /// Its pixels.
    #[error(transparent)]
    Image(#[from] ImageProblem),
    /// It does not decode as its type.
    #[error(transparent)]
    Decode(Box<Ros2Error>),
    /// A camera info whose intrinsics cannot be used.
    #[error(transparent)]
    Intrinsics(#[from] socialteach_types::TypesError),
}

/// Why an Image message's pixels cannot be read (each size checked before anything is
/// allocated for it).
#[derive(Debug, thiserror::Error)]
pub enum ImageProblem {
    /// Too few bytes for an Image's header.
    #[error("a {0}-byte message is too short for an Image")]
    TooShort(usize),
    /// No pixels.
    #[error("an empty {width}x{height} image")]
    Empty {
        /// Width.
        width: u64,
        /// Height.
        height: u64,
    },
    /// More pixels than [`MAX_IMAGE_PIXELS`].
    #[error("a {width}x{height} image claims {pixels} pixels, beyond MAX_IMAGE_PIXELS ({MAX_IMAGE_PIXELS}, 8192 x 8192)")]
    TooManyPixels {
        /// Width.
        width: u64,
        /// Height.
        height: u64,
        /// Their product.
        pixels: u64,
    },
    /// A row step shorter than a row.
    #[error("step {step} is shorter than a row of {width} {encoding} pixels")]
    Step {
        /// The step.
        step: u64,
        /// Width.
        width: u64,
        /// The encoding.
        encoding: String,
    },
    /// More bytes than [`MAX_IMAGE_BYTES`].
    #[error("{height} rows of {step} bytes claim {bytes} bytes, beyond MAX_IMAGE_BYTES ({MAX_IMAGE_BYTES})")]
    TooManyBytes {
        /// Height.
        height: u64,
        /// The step.
        step: u64,
        /// Their product.
        bytes: u64,
    },
    /// Fewer bytes of data than the rows claim.
    #[error("{got} bytes of data for {height} rows of {step} (cut short?)")]
    CutShort {
        /// Bytes of data.
        got: usize,
        /// Height.
        height: u64,
        /// The step.
        step: u64,
    },
    /// A colour encoding the import does not read.
    #[error("colour encoding {0:?}: expected rgb8, bgr8, rgba8, bgra8 or mono8")]
    ColourEncoding(String),
    /// A depth encoding the import does not read.
    #[error("depth encoding {0:?}: expected 16UC1 or mono16 (millimetres) or 32FC1 (metres)")]
    DepthEncoding(String),
    /// The pixels do not make an image (a bug: the sizes were checked).
    #[error(transparent)]
    Pixels(#[from] socialteach_types::TypesError),
}

/// Why a recording cannot be read as a session.
#[derive(Debug, thiserror::Error)]
pub enum BagProblem {
    /// Neither a file nor a rosbag2 folder.
    #[error("neither an .mcap file nor a rosbag2 folder (no metadata.yaml)")]
    NotARecording,
    /// A metadata file larger than [`MAX_METADATA_BYTES`].
    #[error(
        "{0} bytes, beyond MAX_METADATA_BYTES ({MAX_METADATA_BYTES}): not a rosbag2 metadata file"
    )]
    MetadataTooLarge(u64),
    /// Metadata that is not YAML.
    #[error(transparent)]
    Yaml(#[from] serde_yaml::Error),
    /// A bag of another storage than MCAP.
    #[error(
        "storage {0:?}: only MCAP bags are read (ros2 bag convert turns a sqlite3 bag into one)"
    )]
    Storage(String),
    /// A file name that leaves the bag's folder.
    #[error("relative_file_paths: {0:?} is not a file inside the bag's folder")]
    FileOutside(String),
    /// Metadata that lists no file.
    #[error("relative_file_paths lists no file")]
    NoFiles,
    /// The output exists.
    #[error("already exists; refusing to overwrite it")]
    Exists,
    /// No camera info on its topic.
    #[error(
        "no camera info on {0}: the intrinsics are needed (give the topic with --camera-info)"
    )]
    NoCameraInfo(String),
    /// No colour image on its topic.
    #[error("no colour image on {0} (give the topic with --color)")]
    NoColour(String),
    /// No depth image on its topic.
    #[error("no depth image on {0} (record with align_depth.enable:=true, or give the topic with --depth)")]
    NoDepth(String),
    /// A camera info whose intrinsics cannot be used.
    #[error("camera info on {topic}: {source}")]
    CameraInfo {
        /// Its topic.
        topic: String,
        /// Why.
        #[source]
        source: socialteach_types::TypesError,
    },
    /// Colour, depth and camera info of different sizes.
    #[error("colour {}x{}, depth {}x{}, camera info {}x{}: the depth must be aligned to the colour image (align_depth.enable:=true)", .colour.0, .colour.1, .depth.0, .depth.1, .info.0, .info.1)]
    NotAligned {
        /// The colour image's size.
        colour: (u32, u32),
        /// The depth image's.
        depth: (u32, u32),
        /// The camera info's.
        info: (u32, u32),
    },
    /// A frame that cannot be made.
    #[error("frame at {secs:.6} s: {source}")]
    Frame {
        /// Its time.
        secs: f64,
        /// Why.
        #[source]
        source: socialteach_types::TypesError,
    },
    /// The file changed between the import's two readings.
    #[error("the images of {0:.6} s changed between the two readings of the file")]
    Changed(f64),
}

/// The session's frames as an MCAP file at `out` (streamed to a temporary file beside it,
/// synced and renamed: a failed export leaves nothing): colour `rgb8`, aligned depth `16UC1`
/// millimetres (the session's own precision) and the camera info, stamped with each frame's
/// time.
pub fn export(session: &Session, out: &Path, topics: &Topics) -> Result<ExportSummary> {
    write_mcap(session, out, topics)
}

fn partial(p: &Path) -> PathBuf {
    let mut name = p.file_name().unwrap_or_default().to_os_string();
    name.push(".partial");
    p.with_file_name(name)
}

fn write_mcap(session: &Session, path: &Path, topics: &Topics) -> Result<ExportSummary> {
    let file = AtomicFile::create(path).map_err(|e| Ros2Error::io(path, e))?;
    let mcap_err = |source: mcap::McapError| Ros2Error::Mcap {
        path: path.to_path_buf(),
        source,
    };
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .library("socialteach")
        .create(file)
        .map_err(mcap_err)?;
    let image_schema = w
        .add_schema(Image::NAME, "ros2msg", Image::schema().as_bytes())
        .map_err(mcap_err)?;
    let info_schema = w
        .add_schema(CameraInfo::NAME, "ros2msg", CameraInfo::schema().as_bytes())
        .map_err(mcap_err)?;
    let no_metadata = BTreeMap::new();
    let color = w
        .add_channel(image_schema, &topics.color, "cdr", &no_metadata)
        .map_err(mcap_err)?;
    let depth = w
        .add_channel(image_schema, &topics.depth, "cdr", &no_metadata)
        .map_err(mcap_err)?;
    let info = w
        .add_channel(info_schema, &topics.camera_info, "cdr", &no_metadata)
        .map_err(mcap_err)?;
    let mut messages = 0;
    for i in 0..session.len() {
        let f = session.read_frame(i)?;
        let stamp = Time::from_secs(f.timestamp_s);
        let header = Header {
            stamp,
            frame_id: FRAME_ID.into(),
        };
        let (w_px, h_px) = (f.rgb.width(), f.rgb.height());
        let rgb = Image {
            header: header.clone(),
            height: h_px,
            width: w_px,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: 3 * w_px,
            data: f.rgb.as_raw().to_vec(),
        };
        let mm: Vec<u8> = f
            .depth
            .to_millimetres()
            .iter()
            .flat_map(|d| d.to_le_bytes())
            .collect();
        let d = Image {
            header: header.clone(),
            height: f.depth.height(),
            width: f.depth.width(),
            encoding: "16UC1".into(),
            is_bigendian: 0,
            step: 2 * f.depth.width(),
            data: mm,
        };
        let ci = camera_info(&f.intrinsics, header);
        for (channel, bytes) in [
            (color, to_cdr(&rgb)?),
            (depth, to_cdr(&d)?),
            (info, to_cdr(&ci)?),
        ] {
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence: i as u32,
                    log_time: stamp.nanos(),
                    publish_time: stamp.nanos(),
                },
                &bytes,
            )
            .map_err(mcap_err)?;
            messages += 1;
        }
    }
    w.finish().map_err(mcap_err)?;
    w.into_inner()
        .commit()
        .map_err(|e| Ros2Error::io(path, e))?;
    Ok(ExportSummary {
        path: path.display().to_string(),
        frames: session.len(),
        messages,
        topics: vec![
            topics.color.clone(),
            topics.depth.clone(),
            topics.camera_info.clone(),
        ],
    })
}

/// The camera info of pinhole intrinsics without distortion (as the sessions assume).
pub fn camera_info(k: &Intrinsics, header: Header) -> CameraInfo {
    CameraInfo {
        header,
        height: k.height,
        width: k.width,
        distortion_model: "plumb_bob".into(),
        d: vec![0.0; 5],
        k: [k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [
            k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0,
        ],
        ..CameraInfo::default()
    }
}

/// The MCAP files of a recording: `path` itself, or those a rosbag2 folder's `metadata.yaml`
/// lists (its storage must be MCAP).
pub fn bag_files(path: &Path) -> Result<Vec<PathBuf>> {
    if path.is_file() {
        return Ok(vec![path.to_path_buf()]);
    }
    let meta = path.join("metadata.yaml");
    if !meta.is_file() {
        return Err(Ros2Error::bag(path, BagProblem::NotARecording));
    }
    let len = std::fs::metadata(&meta)
        .map_err(|e| Ros2Error::io(&meta, e))?
        .len();
    if len > MAX_METADATA_BYTES {
        return Err(Ros2Error::bag(&meta, BagProblem::MetadataTooLarge(len)));
    }
    let text = std::fs::read_to_string(&meta).map_err(|e| Ros2Error::io(&meta, e))?;
    metadata_files(&text, path, &meta)
}

/// A rosbag2 `metadata.yaml` is read only up to this size (ROS 2's own are a few kB; one per
/// topic and file).
pub const MAX_METADATA_BYTES: u64 = 1 << 20;

/// The MCAP files a rosbag2 folder `dir`'s metadata (`text`, read from `meta`) lists. A file
/// name that leaves the folder (absolute, or with `..`) is refused.
pub fn metadata_files(text: &str, dir: &Path, meta: &Path) -> Result<Vec<PathBuf>> {
    let v: serde_yaml::Value =
        serde_yaml::from_str(text).map_err(|e| Ros2Error::bag(meta, e.into()))?;
    let info = &v["rosbag2_bagfile_information"];
    let storage = info["storage_identifier"].as_str().unwrap_or("");
    if storage != "mcap" {
        return Err(Ros2Error::bag(meta, BagProblem::Storage(storage.into())));
    }
    let names: Vec<&str> = info["relative_file_paths"]
        .as_sequence()
        .map(|s| s.iter().filter_map(serde_yaml::Value::as_str).collect())
        .unwrap_or_default();
    let mut files = Vec::with_capacity(names.len());
    for name in names {
        let rel = Path::new(name);
        let inside = rel.components().all(|c| {
            matches!(
                c,
                std::path::Component::Normal(_) | std::path::Component::CurDir
            )
        });
        if !inside || name.is_empty() {
            return Err(Ros2Error::bag(meta, BagProblem::FileOutside(name.into())));
        }
        files.push(dir.join(rel));
    }
    if files.is_empty() {
        return Err(Ros2Error::bag(meta, BagProblem::NoFiles));
    }
    Ok(files)
}

/// A message of a recording, as [`each_message`] hands it over.
struct Msg<'a> {
    /// Its place in its file.
    n: usize,
    topic: &'a str,
    schema: &'a str,
    encoding: &'a str,
    data: &'a [u8],
}

/// Calls `f` on every message of the MCAP file `path`, read as a stream (chunks decompressed
/// one at a time: memory stays bounded however long the recording).
fn each_message(path: &Path, f: impl FnMut(Msg<'_>) -> Result<()>) -> Result<()> {
    let file = std::fs::File::open(path).map_err(|e| Ros2Error::io(path, e))?;
    each_message_in(file, path, f)
}

/// [`each_message`] on the MCAP bytes `file` reads; `path` names them in errors.
fn each_message_in(
    mut file: impl std::io::Read,
    path: &Path,
    mut f: impl FnMut(Msg<'_>) -> Result<()>,
) -> Result<()> {
    use mcap::records::Record;
    use mcap::sans_io::{LinearReadEvent, LinearReader};
    let bad = |n: usize, problem: RecordProblem| Ros2Error::Record {
        path: path.to_path_buf(),
        n,
        problem,
    };
    // A corrupt record length must not size the reader's buffer.
    let limit = usize::try_from(MAX_MCAP_RECORD_BYTES).unwrap_or(usize::MAX);
    let mut reader = LinearReader::new_with_options(
        mcap::sans_io::LinearReaderOptions::default().with_record_length_limit(limit),
    );
    let mut schemas: BTreeMap<u16, String> = BTreeMap::new();
    let mut channels: BTreeMap<u16, (String, u16, String)> = BTreeMap::new();
    let mut n = 0;
    while let Some(event) = reader.next_event() {
        let event = event.map_err(|source| {
            let beyond_limit = matches!(
                source,
                mcap::McapError::RecordTooLarge { .. } | mcap::McapError::ChunkTooLarge(_)
            );
            bad(
                n,
                RecordProblem::Corrupt {
                    source,
                    beyond_limit,
                },
            )
        })?;
        match event {
            LinearReadEvent::ReadRequest(need) => {
                // In steps of at most 1 MiB: a record's claimed length sizes the reader's
                // buffer only as far as the file really holds bytes (a corrupt length in a
                // short file is refused as truncated without a buffer of that length).
                let got = file
                    .read(reader.insert(need.min(1 << 20)))
                    .map_err(|e| Ros2Error::io(path, e))?;
                if got == 0 {
                    return Err(bad(n, RecordProblem::Truncated));
                }
                reader.notify_read(got);
            }
            LinearReadEvent::Record { opcode, data } => {
                // Only the records the import uses are parsed: mcap 0.26's parser panics on
                // some corrupt others (an attachment shorter than its own header; found by
                // the fuzzer), and the rest (indexes, attachments, metadata, statistics) say
                // nothing the import needs.
                use mcap::records::op;
                if !matches!(opcode, op::SCHEMA | op::CHANNEL | op::MESSAGE) {
                    continue;
                }
                let record = mcap::parse_record(opcode, data)
                    .map_err(|source| bad(n, RecordProblem::BadRecord { source }))?;
                match record {
                    Record::Schema { header, .. } => {
                        schemas.insert(header.id, header.name);
                    }
                    Record::Channel(c) => {
                        channels.insert(c.id, (c.topic, c.schema_id, c.message_encoding));
                    }
                    Record::Message { header, data } => {
                        let Some((topic, schema_id, encoding)) = channels.get(&header.channel_id)
                        else {
                            return Err(bad(n, RecordProblem::UnknownChannel(header.channel_id)));
                        };
                        let schema = schemas.get(schema_id).map_or("", String::as_str);
                        f(Msg {
                            n,
                            topic,
                            schema,
                            encoding,
                            data: &data,
                        })?;
                        n += 1;
                    }
                    _ => {}
                }
            }
        }
    }
    Ok(())
}

/// The stamp of an Image's header without decoding its pixels: `sec` and `nanosec` right after
/// the CDR encapsulation (either endianness).
fn image_stamp(data: &[u8]) -> std::result::Result<u64, ImageProblem> {
    if data.len() < 12 {
        return Err(ImageProblem::TooShort(data.len()));
    }
    let big = data[1] == 0;
    let word = |b: &[u8]| -> [u8; 4] { [b[0], b[1], b[2], b[3]] };
    let (sec, ns) = if big {
        (
            i32::from_be_bytes(word(&data[4..8])),
            u32::from_be_bytes(word(&data[8..12])),
        )
    } else {
        (
            i32::from_le_bytes(word(&data[4..8])),
            u32::from_le_bytes(word(&data[8..12])),
        )
    };
    Ok(Time { sec, nanosec: ns }.nanos())
}

/// Seconds of a stamp in nanoseconds, whole seconds and fraction apart (epoch nanoseconds are
/// beyond a double's 53 bits).
fn secs_of(ns: u64) -> f64 {
    (ns / 1_000_000_000) as f64 + (ns % 1_000_000_000) as f64 * 1e-9
}

/// Which of our topics a message is on: 0 colour, 1 depth, 2 camera info, `None` another; an
/// error when it is ours but of another type or encoding.
fn kind_of(m: &Msg<'_>, topics: &Topics, file: &Path) -> Result<Option<u8>> {
    let kind = if m.topic == topics.color {
        0
    } else if m.topic == topics.depth {
        1
    } else if m.topic == topics.camera_info {
        2
    } else {
        return Ok(None);
    };
    let want = if kind == 2 {
        CameraInfo::NAME
    } else {
        Image::NAME
    };
    if m.schema != want || m.encoding != "cdr" {
        return Err(Ros2Error::Record {
            path: file.to_path_buf(),
            n: m.n,
            problem: RecordProblem::Schema {
                topic: m.topic.to_string(),
                schema: m.schema.to_string(),
                encoding: m.encoding.to_string(),
                want,
            },
        });
    }
    Ok(Some(kind))
}

/// What [`scan_mcap`] found in an MCAP recording.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct McapScan {
    /// Colour images decoded.
    pub colour: usize,
    /// Depth images decoded.
    pub depth: usize,
    /// Camera infos decoded (with usable intrinsics).
    pub camera_info: usize,
    /// Messages on other topics.
    pub other: usize,
}

/// Every message of the MCAP bytes `data` decoded as [`import`] decodes them (the images of
/// `topics` to pixels, the camera info to intrinsics), nothing written: the import's reading
/// of outside bytes on its own, for `fuzz/` and checks. `name` names the bytes in errors.
pub fn scan_mcap(data: &[u8], name: &Path, topics: &Topics) -> Result<McapScan> {
    let mut scan = McapScan::default();
    each_message_in(data, name, |m| {
        let at = |problem: MessageProblem| Ros2Error::Message {
            path: name.to_path_buf(),
            n: m.n,
            topic: m.topic.to_string(),
            problem,
        };
        match kind_of(&m, topics, name)? {
            None => scan.other += 1,
            Some(k) if k < 2 => {
                image_stamp(m.data).map_err(|e| at(e.into()))?;
                let im: Image =
                    from_cdr(m.data).map_err(|e| at(MessageProblem::Decode(Box::new(e))))?;
                if k == 0 {
                    to_rgb(&im).map_err(|e| at(e.into()))?;
                    scan.colour += 1;
                } else {
                    to_depth(&im).map_err(|e| at(e.into()))?;
                    scan.depth += 1;
                }
            }
            Some(_) => {
                let info: CameraInfo =
                    from_cdr(m.data).map_err(|e| at(MessageProblem::Decode(Box::new(e))))?;
                info.intrinsics().check().map_err(|e| at(e.into()))?;
                scan.camera_info += 1;
            }
        }
        Ok(())
    })?;
    Ok(scan)
}

/// Turns the recording at `bag` into a session at `out` (built in a temporary folder beside it
/// and renamed: a bad bag leaves nothing behind). Two passes over the files, each a stream:
/// the stamps and the camera info first (to pair colour with depth), then the images, written
/// frame by frame as their pairs complete.
pub fn import(bag: &Path, out: &Path, topics: &Topics) -> Result<ImportSummary> {
    if out.exists() {
        return Err(Ros2Error::bag(out, BagProblem::Exists));
    }
    let files = bag_files(bag)?;
    let bag_name = bag.display().to_string();
    let in_bag = |problem| Ros2Error::bag(bag, problem);
    // Pass 1: stamps and the camera info.
    let (mut colour, mut depth): (Vec<u64>, Vec<u64>) = (Vec::new(), Vec::new());
    let mut info: Option<CameraInfo> = None;
    let mut other = 0;
    for file in &files {
        each_message(file, |m| {
            let at = |problem: MessageProblem| Ros2Error::Message {
                path: file.to_path_buf(),
                n: m.n,
                topic: m.topic.to_string(),
                problem,
            };
            match kind_of(&m, topics, file)? {
                None => other += 1,
                Some(0) => colour.push(image_stamp(m.data).map_err(|e| at(e.into()))?),
                Some(1) => depth.push(image_stamp(m.data).map_err(|e| at(e.into()))?),
                Some(_) => {
                    if info.is_none() {
                        info = Some(
                            from_cdr(m.data)
                                .map_err(|e| at(MessageProblem::Decode(Box::new(e))))?,
                        );
                    }
                }
            }
            Ok(())
        })?;
    }
    let Some(info) = info else {
        return Err(in_bag(BagProblem::NoCameraInfo(topics.camera_info.clone())));
    };
    if colour.is_empty() {
        return Err(in_bag(BagProblem::NoColour(topics.color.clone())));
    }
    if depth.is_empty() {
        return Err(in_bag(BagProblem::NoDepth(topics.depth.clone())));
    }
    let intrinsics = info.intrinsics();
    intrinsics.check().map_err(|source| {
        in_bag(BagProblem::CameraInfo {
            topic: topics.camera_info.clone(),
            source,
        })
    })?;
    colour.sort_unstable();
    colour.dedup();
    depth.sort_unstable();
    depth.dedup();
    // Half the median colour period: how far in time a depth image may be from its colour one.
    let mut gaps: Vec<u64> = colour.windows(2).map(|w| w[1] - w[0]).collect();
    gaps.sort_unstable();
    let tolerance = gaps.get(gaps.len() / 2).map_or(0, |g| g / 2);
    // Each colour stamp's depth stamp (the nearest, if near enough).
    let mut pairs: BTreeMap<u64, u64> = BTreeMap::new();
    let mut j = 0;
    for &t in &colour {
        while j + 1 < depth.len() && depth[j + 1].abs_diff(t) <= depth[j].abs_diff(t) {
            j += 1;
        }
        if depth[j].abs_diff(t) <= tolerance {
            pairs.insert(t, depth[j]);
        }
    }
    let wanted_depth: std::collections::BTreeSet<u64> = pairs.values().copied().collect();
    let unpaired = colour.len() - pairs.len();

    // Pass 2: the images, written in colour-stamp order as each pair completes.
    let tmp = partial(out);
    let _ = std::fs::remove_dir_all(&tmp);
    let result = (|| -> Result<ImportSummary> {
        let name = out
            .file_name()
            .map_or_else(|| "ros2".into(), |n| n.to_string_lossy().into_owned());
        let mut w = SessionWriter::create(
            &tmp,
            &name,
            Some(&format!("ros2 bag {bag_name}")),
            intrinsics,
        )?;
        let mut next = pairs.iter().peekable();
        let mut colours: BTreeMap<u64, Rgb8Image> = BTreeMap::new();
        let mut depths: BTreeMap<u64, (DepthImage, usize)> = BTreeMap::new();
        let (mut frames, mut replaced, mut pending_dropped) = (0u64, 0usize, 0usize);
        for file in &files {
            each_message(file, |m| {
                let at = |problem: MessageProblem| Ros2Error::Message {
                    path: file.to_path_buf(),
                    n: m.n,
                    topic: m.topic.to_string(),
                    problem,
                };
                // The frame to write next: images of frames before it are no longer wanted
                // (written, or left out below).
                let head = next.peek().map(|(&c, &d)| (c, d));
                match kind_of(&m, topics, file)? {
                    Some(0) => {
                        let t = image_stamp(m.data).map_err(|e| at(e.into()))?;
                        if head.is_some_and(|(c, _)| t >= c)
                            && pairs.contains_key(&t)
                            && !colours.contains_key(&t)
                        {
                            let im: Image = from_cdr(m.data)
                                .map_err(|e| at(MessageProblem::Decode(Box::new(e))))?;
                            colours.insert(t, to_rgb(&im).map_err(|e| at(e.into()))?);
                        }
                    }
                    Some(1) => {
                        let t = image_stamp(m.data).map_err(|e| at(e.into()))?;
                        if head.is_some_and(|(_, d)| t >= d)
                            && wanted_depth.contains(&t)
                            && !depths.contains_key(&t)
                        {
                            let im: Image = from_cdr(m.data)
                                .map_err(|e| at(MessageProblem::Decode(Box::new(e))))?;
                            depths.insert(t, to_depth(&im).map_err(|e| at(e.into()))?);
                        }
                    }
                    _ => return Ok(()),
                }
                // Too many images waiting for their pair: leave out the oldest frames not yet
                // written, up to one the loop below can write.
                while colours.len() + depths.len() > MAX_PENDING_IMAGES {
                    let Some((&tc, &td)) = next.peek() else {
                        break;
                    };
                    if colours.contains_key(&tc) && depths.contains_key(&td) {
                        break;
                    }
                    next.next();
                    colours.remove(&tc);
                    if !matches!(next.peek(), Some((_, &d2)) if d2 == td) {
                        depths.remove(&td);
                    }
                    pending_dropped += 1;
                    if pending_dropped == 1 {
                        eprintln!(
                            "{bag_name}: more than MAX_PENDING_IMAGES ({MAX_PENDING_IMAGES}) images \
                             wait for their pair (colour and depth far apart in the bag): leaving \
                             out the oldest frames (counted in pending_dropped)"
                        );
                    }
                }
                // Write every frame whose colour and depth have both come, in order.
                while let Some((&tc, &td)) = next.peek() {
                    let (Some(c), Some(d)) = (colours.get(&tc), depths.get(&td)) else {
                        break;
                    };
                    let (dimg, r) = d;
                    if (dimg.width(), dimg.height()) != (c.width(), c.height())
                        || (c.width(), c.height()) != (intrinsics.width, intrinsics.height)
                    {
                        return Err(in_bag(BagProblem::NotAligned {
                            colour: (c.width(), c.height()),
                            depth: (dimg.width(), dimg.height()),
                            info: (intrinsics.width, intrinsics.height),
                        }));
                    }
                    let secs = secs_of(tc);
                    let f = Frame::new(frames, secs, c.clone(), dimg.clone(), intrinsics)
                        .map_err(|source| in_bag(BagProblem::Frame { secs, source }))?;
                    w.add_frame(&f, None)?;
                    replaced += r;
                    frames += 1;
                    colours.remove(&tc);
                    next.next();
                    // A depth image may serve the next colour image too.
                    if !matches!(next.peek(), Some((_, &d2)) if d2 == td) {
                        depths.remove(&td);
                    }
                }
                Ok(())
            })?;
        }
        if let Some((&tc, _)) = next.peek() {
            return Err(in_bag(BagProblem::Changed(secs_of(tc))));
        }
        w.finish()?;
        Ok(ImportSummary {
            session: out.display().to_string(),
            frames: frames as usize,
            unpaired,
            other_messages: other,
            span_s: (secs_of(colour[0]), secs_of(colour[colour.len() - 1])),
            intrinsics,
            depth_replaced: replaced,
            pending_dropped,
        })
    })();
    match result {
        Ok(sum) => {
            socialteach_types::fs::persist_dir(&tmp, out).map_err(|e| Ros2Error::io(out, e))?;
            Ok(sum)
        }
        Err(e) => {
            let _ = std::fs::remove_dir_all(&tmp);
            Err(e)
        }
    }
}

/// The rows of an image, `bpp` bytes a pixel, checked against its step and size. The size the
/// message claims is checked (in `u64`: `u32::MAX` squared does not overflow it) against
/// [`MAX_IMAGE_PIXELS`], [`MAX_IMAGE_BYTES`] and the data present before anything is allocated
/// for the image, so an output sized by the claim is at most 3 bytes for each byte present.
fn rows(im: &Image, bpp: usize) -> std::result::Result<Vec<&[u8]>, ImageProblem> {
    let (w, h, step) = (
        u64::from(im.width),
        u64::from(im.height),
        u64::from(im.step),
    );
    if w == 0 || h == 0 {
        return Err(ImageProblem::Empty {
            width: w,
            height: h,
        });
    }
    let pixels = w * h;
    if pixels > MAX_IMAGE_PIXELS {
        return Err(ImageProblem::TooManyPixels {
            width: w,
            height: h,
            pixels,
        });
    }
    let row = w * bpp as u64;
    if step < row {
        return Err(ImageProblem::Step {
            step,
            width: w,
            encoding: im.encoding.clone(),
        });
    }
    let bytes = step * h;
    if bytes > MAX_IMAGE_BYTES {
        return Err(ImageProblem::TooManyBytes {
            height: h,
            step,
            bytes,
        });
    }
    if (im.data.len() as u64) < bytes {
        return Err(ImageProblem::CutShort {
            got: im.data.len(),
            height: h,
            step,
        });
    }
    // Each value is at most `bytes`, itself at most the data's length: they fit a usize.
    let (step, row) = (step as usize, row as usize);
    Ok(im
        .data
        .chunks(step)
        .take(h as usize)
        .map(|r| &r[..row])
        .collect())
}

pub(crate) fn to_rgb(im: &Image) -> std::result::Result<Rgb8Image, ImageProblem> {
    let (bpp, order): (usize, [usize; 3]) = match im.encoding.as_str() {
        "rgb8" => (3, [0, 1, 2]),
        "bgr8" => (3, [2, 1, 0]),
        "rgba8" => (4, [0, 1, 2]),
        "bgra8" => (4, [2, 1, 0]),
        "mono8" | "8UC1" => (1, [0, 0, 0]),
        other => return Err(ImageProblem::ColourEncoding(other.into())),
    };
    // The size is checked before the output is allocated.
    let rows = rows(im, bpp)?;
    let mut out = Vec::with_capacity(im.width as usize * im.height as usize * 3);
    for row in rows {
        for px in row.chunks_exact(bpp) {
            out.extend(order.iter().map(|&k| px[k]));
        }
    }
    Ok(Rgb8Image::from_raw(im.width, im.height, out)?)
}

pub(crate) fn to_depth(im: &Image) -> std::result::Result<(DepthImage, usize), ImageProblem> {
    let big = im.is_bigendian != 0;
    match im.encoding.as_str() {
        "16UC1" | "mono16" => {
            let rows = rows(im, 2)?;
            let mut mm = Vec::with_capacity(im.width as usize * im.height as usize);
            for row in rows {
                for b in row.chunks_exact(2) {
                    let b = [b[0], b[1]];
                    mm.push(if big {
                        u16::from_be_bytes(b)
                    } else {
                        u16::from_le_bytes(b)
                    });
                }
            }
            Ok(DepthImage::from_millimetres(im.width, im.height, &mm).map(|d| (d, 0))?)
        }
        "32FC1" => {
            let rows = rows(im, 4)?;
            let mut m = Vec::with_capacity(im.width as usize * im.height as usize);
            for row in rows {
                for b in row.chunks_exact(4) {
                    let b = [b[0], b[1], b[2], b[3]];
                    m.push(if big {
                        f32::from_be_bytes(b)
                    } else {
                        f32::from_le_bytes(b)
                    });
                }
            }
            Ok(DepthImage::from_metres_sanitised(im.width, im.height, m)?)
        }
        other => Err(ImageProblem::DepthEncoding(other.into())),
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::disallowed_methods)] // fixtures are written directly
    use super::*;

    fn image(width: u32, height: u32, encoding: &str, step: u32, data: Vec<u8>) -> Image {
        Image {
            header: Header::default(),
            height,
            width,
            encoding: encoding.into(),
            is_bigendian: 0,
            step,
            data,
        }
    }

    #[test]
    fn an_image_claiming_more_pixels_than_the_limit_is_refused_before_it_is_allocated() {
        // 65535 x 65535 would be 13 GB of RGB; u32::MAX squared overflows a 64-bit usize
        // product (the "capacity overflow" panic this replaces). 300 bytes of data each.
        for side in [65_535, u32::MAX] {
            for (enc, bpp) in [("rgb8", 3), ("mono8", 1), ("bgra8", 4)] {
                let im = image(side, side, enc, side.saturating_mul(bpp), vec![0; 300]);
                let e = to_rgb(&im).unwrap_err();
                let e = e.to_string();
                assert!(e.contains("MAX_IMAGE_PIXELS"), "{e}");
                assert!(e.contains(&format!("{side}x{side}")), "{e}");
            }
            for (enc, bpp) in [("16UC1", 2), ("32FC1", 4)] {
                let im = image(side, side, enc, side.saturating_mul(bpp), vec![0; 300]);
                let e = to_depth(&im).unwrap_err();
                let e = e.to_string();
                assert!(e.contains("MAX_IMAGE_PIXELS"), "{e}");
            }
        }
        // One row the full width of a u32: the pixels are over the limit too.
        let e = to_rgb(&image(u32::MAX, 1, "mono8", u32::MAX, vec![0; 300])).unwrap_err();
        let e = e.to_string();
        assert!(e.contains("MAX_IMAGE_PIXELS"), "{e}");
    }

    #[test]
    fn an_image_claiming_more_bytes_than_the_limit_or_than_it_carries_is_refused() {
        // Within the pixel limit, but rows of u32::MAX bytes.
        let im = image(8192, 8192, "rgb8", u32::MAX, vec![0; 300]);
        let e = to_rgb(&im).unwrap_err();
        let e = e.to_string();
        assert!(e.contains("MAX_IMAGE_BYTES"), "{e}");
        assert!(e.contains(&(u64::from(u32::MAX) * 8192).to_string()), "{e}");
        // Within both limits, but with less data than it claims.
        let e = to_depth(&image(640, 480, "16UC1", 1280, vec![0; 300])).unwrap_err();
        let e = e.to_string();
        assert!(e.contains("300 bytes of data for 480 rows of 1280"), "{e}");
        let e = to_rgb(&image(4, 2, "rgb8", 11, vec![0; 24])).unwrap_err();
        let e = e.to_string();
        assert!(e.contains("step 11 is shorter"), "{e}");
        // The largest image allowed is only refused for its missing data.
        let e = to_rgb(&image(8192, 8192, "rgba8", 4 * 8192, vec![0; 300])).unwrap_err();
        let e = e.to_string();
        assert!(e.contains("300 bytes of data"), "{e}");
    }

    #[test]
    fn valid_images_convert_as_before_with_padded_rows() {
        // bgr8, 2x2, rows padded to 8 bytes.
        let data = vec![1, 2, 3, 4, 5, 6, 99, 99, 7, 8, 9, 10, 11, 12, 99, 99];
        let rgb = to_rgb(&image(2, 2, "bgr8", 8, data)).unwrap();
        assert_eq!(rgb.as_raw(), &[3, 2, 1, 6, 5, 4, 9, 8, 7, 12, 11, 10]);
        let mono = to_rgb(&image(3, 1, "mono8", 4, vec![5, 6, 7, 0])).unwrap();
        assert_eq!(mono.as_raw(), &[5, 5, 5, 6, 6, 6, 7, 7, 7]);
        let mm: Vec<u8> = [1000u16, 0, 2500, 65535]
            .iter()
            .flat_map(|d| d.to_le_bytes())
            .collect();
        let (d, replaced) = to_depth(&image(2, 2, "16UC1", 4, mm)).unwrap();
        assert_eq!(replaced, 0);
        assert_eq!(d.to_millimetres(), [1000, 0, 2500, 65535]);
        let m: Vec<u8> = [1.5f32, f32::NAN, -1.0, 0.25]
            .iter()
            .flat_map(|d| d.to_be_bytes())
            .collect();
        let mut im = image(2, 2, "32FC1", 8, m);
        im.is_bigendian = 1;
        let (d, replaced) = to_depth(&im).unwrap();
        assert_eq!(replaced, 2);
        assert_eq!(d.to_millimetres(), [1500, 0, 0, 250]);
    }

    /// The MCAP magic, then one record: `opcode` and its claimed length, and `body`.
    fn mcap_claiming(opcode: u8, len: u64, body: &[u8]) -> Vec<u8> {
        let mut b = b"\x89MCAP0\r\n".to_vec();
        b.push(opcode);
        b.extend_from_slice(&len.to_le_bytes());
        b.extend_from_slice(body);
        b
    }

    #[test]
    fn an_mcap_record_claiming_2_to_the_40_bytes_is_refused_not_buffered() {
        let dir = tempfile::tempdir().unwrap();
        // A header record (0x01), a message record (0x05), a schema record (0x03).
        for opcode in [0x01, 0x05, 0x03] {
            let bag = dir.path().join(format!("huge{opcode}.mcap"));
            std::fs::write(&bag, mcap_claiming(opcode, 1 << 40, &[0; 64])).unwrap();
            let e = import(&bag, &dir.path().join("out"), &Topics::default()).unwrap_err();
            let e = e.to_string();
            assert!(e.contains("MAX_MCAP_RECORD_BYTES"), "{e}");
            assert!(e.contains("1099511627776"), "{e}");
            assert!(!dir.path().join("out").exists());
        }
        // At the limit: read as far as the file goes (in steps of 1 MiB, not a 257 MiB
        // buffer at once), then refused as truncated.
        let bag = dir.path().join("cut.mcap");
        std::fs::write(&bag, mcap_claiming(0x01, MAX_MCAP_RECORD_BYTES, &[0; 64])).unwrap();
        let e = import(&bag, &dir.path().join("out"), &Topics::default()).unwrap_err();
        assert!(e.to_string().contains("truncated"), "{e}");
    }

    #[test]
    fn a_scan_decodes_every_message_as_the_import_does_and_refuses_what_it_refuses() {
        let dir = tempfile::tempdir().unwrap();
        let bag = dir.path().join("b.mcap");
        write_bag(&bag, 3, true);
        let bytes = std::fs::read(&bag).unwrap();
        let scan = scan_mcap(&bytes, &bag, &Topics::default()).unwrap();
        assert_eq!(
            scan,
            McapScan {
                colour: 3,
                depth: 3,
                camera_info: 1,
                other: 0
            }
        );
        // Cut short: refused as the import refuses it.
        let e = scan_mcap(&bytes[..bytes.len() / 2], &bag, &Topics::default()).unwrap_err();
        assert!(e.to_string().contains("truncated"), "{e}");
        let e = scan_mcap(
            &mcap_claiming(0x05, 1 << 40, &[0; 8]),
            &bag,
            &Topics::default(),
        )
        .unwrap_err();
        assert!(e.to_string().contains("MAX_MCAP_RECORD_BYTES"), "{e}");
    }

    #[test]
    fn a_record_past_its_chunk_is_refused_not_a_panic() {
        // Found by the fuzzer: an uncompressed chunk whose record claims more bytes than the
        // chunk holds (mcap 0.26 subtracts without a check).
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/data/chunk-record-past-its-chunk.mcap");
        let bytes = std::fs::read(&path).unwrap();
        let e = scan_mcap(&bytes, &path, &Topics::default()).unwrap_err();
        assert!(e.to_string().contains("nothing imported"), "{e}");
    }

    #[test]
    fn a_corrupt_attachment_is_skipped_not_a_panic() {
        // Found by the fuzzer: an attachment record (0x09) of 28 bytes, shorter than its own
        // header and CRC, which mcap 0.26's `parse_record` slices past its end.
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/data/attachment-shorter-than-its-header.mcap");
        let bytes = std::fs::read(&path).unwrap();
        let e = scan_mcap(&bytes, &path, &Topics::default()).unwrap_err();
        assert!(e.to_string().contains("truncated"), "{e}");
    }

    #[test]
    fn the_fuzz_seed_is_a_small_bag() {
        let seed = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../fuzz/corpus/ros2_mcap/bag_2_frames.mcap");
        let bytes = std::fs::read(&seed).unwrap();
        assert!(bytes.len() < 4096, "{}", bytes.len());
        let scan = scan_mcap(&bytes, &seed, &Topics::default()).unwrap();
        assert_eq!((scan.colour, scan.depth, scan.camera_info), (2, 2, 1));
    }

    #[test]
    fn a_rosbag2_folder_lists_only_files_inside_it() {
        let dir = Path::new("/bags/b");
        let meta = dir.join("metadata.yaml");
        let yaml = |files: &str| {
            format!("rosbag2_bagfile_information:\n  storage_identifier: mcap\n  relative_file_paths: [{files}]\n")
        };
        assert_eq!(
            metadata_files(&yaml("b_0.mcap, ./b_1.mcap"), dir, &meta).unwrap(),
            [dir.join("b_0.mcap"), dir.join("./b_1.mcap")]
        );
        for bad in ["../other/x.mcap", "/etc/passwd", "a/../../x.mcap", "''"] {
            let e = metadata_files(&yaml(bad), dir, &meta)
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("is not a file inside the bag's folder"),
                "{bad}: {e}"
            );
        }
        let e = metadata_files(&yaml(""), dir, &meta)
            .unwrap_err()
            .to_string();
        assert!(e.contains("lists no file"), "{e}");
        let e = metadata_files(
            "rosbag2_bagfile_information: {storage_identifier: sqlite3}",
            dir,
            &meta,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("only MCAP bags are read"), "{e}");
        assert!(metadata_files("[", dir, &meta).is_err());
        // A metadata file past the limit is not read.
        let tmp = tempfile::tempdir().unwrap();
        let big = tmp.path().join("metadata.yaml");
        std::fs::write(&big, vec![b'#'; (MAX_METADATA_BYTES + 1) as usize]).unwrap();
        let e = bag_files(tmp.path()).unwrap_err().to_string();
        assert!(e.contains("MAX_METADATA_BYTES"), "{e}");
    }

    /// A bag of `n` 4x4 frames, colour and depth interleaved or all the colour first.
    fn write_bag(path: &Path, n: usize, interleaved: bool) {
        let topics = Topics::default();
        let mut w = mcap::WriteOptions::new()
            .profile("ros2")
            .create(std::io::BufWriter::new(
                std::fs::File::create(path).unwrap(),
            ))
            .unwrap();
        let image_schema = w
            .add_schema(Image::NAME, "ros2msg", Image::schema().as_bytes())
            .unwrap();
        let info_schema = w
            .add_schema(CameraInfo::NAME, "ros2msg", CameraInfo::schema().as_bytes())
            .unwrap();
        let none = BTreeMap::new();
        let colour = w
            .add_channel(image_schema, &topics.color, "cdr", &none)
            .unwrap();
        let depth = w
            .add_channel(image_schema, &topics.depth, "cdr", &none)
            .unwrap();
        let info = w
            .add_channel(info_schema, &topics.camera_info, "cdr", &none)
            .unwrap();
        let k = Intrinsics {
            width: 4,
            height: 4,
            fx: 4.0,
            fy: 4.0,
            cx: 2.0,
            cy: 2.0,
        };
        let header = |i: usize| Header {
            stamp: Time::from_secs(1.0 + i as f64 / 30.0),
            frame_id: FRAME_ID.into(),
        };
        let colour_msg = |i: usize| Image {
            header: header(i),
            height: 4,
            width: 4,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: 12,
            data: vec![i as u8; 48],
        };
        let depth_msg = |i: usize| Image {
            header: header(i),
            height: 4,
            width: 4,
            encoding: "16UC1".into(),
            is_bigendian: 0,
            step: 8,
            data: vec![1; 32],
        };
        let mut order = vec![(info, to_cdr(&camera_info(&k, header(0))).unwrap(), 0)];
        for i in 0..n {
            order.push((colour, to_cdr(&colour_msg(i)).unwrap(), i));
            if interleaved {
                order.push((depth, to_cdr(&depth_msg(i)).unwrap(), i));
            }
        }
        if !interleaved {
            for i in 0..n {
                order.push((depth, to_cdr(&depth_msg(i)).unwrap(), i));
            }
        }
        for (seq, (channel, bytes, i)) in order.into_iter().enumerate() {
            let t = header(i).stamp.nanos();
            let h = mcap::records::MessageHeader {
                channel_id: channel,
                sequence: seq as u32,
                log_time: t,
                publish_time: t,
            };
            w.write_to_known_channel(&h, &bytes).unwrap();
        }
        w.finish().unwrap();
    }

    #[test]
    fn an_import_holds_at_most_max_pending_images_waiting_for_their_pair() {
        let dir = tempfile::tempdir().unwrap();
        let n = MAX_PENDING_IMAGES + 8;
        // Interleaved: every frame comes through.
        let bag = dir.path().join("interleaved.mcap");
        write_bag(&bag, n, true);
        let sum = import(&bag, &dir.path().join("a"), &Topics::default()).unwrap();
        assert_eq!((sum.frames, sum.pending_dropped), (n, 0));
        // All the colour first: the oldest frames are left out, counted, and the session holds
        // the last MAX_PENDING_IMAGES frames in order.
        let bag = dir.path().join("apart.mcap");
        write_bag(&bag, n, false);
        let out = dir.path().join("b");
        let sum = import(&bag, &out, &Topics::default()).unwrap();
        assert_eq!((sum.frames, sum.pending_dropped), (MAX_PENDING_IMAGES, 8));
        let s = Session::open(&out).unwrap();
        assert_eq!(s.len(), MAX_PENDING_IMAGES);
        let first = s.read_frame(0).unwrap();
        assert_eq!(first.rgb.as_raw()[0], 8);
        let last = s.read_frame(s.len() - 1).unwrap();
        assert_eq!(last.rgb.as_raw()[0], (n - 1) as u8);
    }
}
