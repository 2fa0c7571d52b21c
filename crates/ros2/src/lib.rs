//! ROS 2 beside YARP: the distro's message layouts in CDR ([`msgs`]) and ROS 2 recordings
//! ([`bag`]): a session written as an MCAP file with the `ros2` profile, and a user's rosbag2
//! recording turned into a session. Pure Rust, no ROS installation.
//!
//! Not yet here: the live DDS transport (`run --ros2`).

#![warn(missing_docs)]

pub mod bag;
mod cdr_read;
#[cfg(feature = "dds")]
pub mod dds;
pub mod msgs;
#[cfg(feature = "dds")]
pub mod view;

/// What went wrong with a ROS 2 message or recording.
#[derive(Debug, thiserror::Error)]
pub enum Ros2Error {
    /// A message that does not encode or decode as its type.
    #[error("{what}: {problem}")]
    Cdr {
        /// The message type.
        what: &'static str,
        /// Why.
        problem: String,
    },
    /// The MCAP writer failed.
    #[error("{path}: {problem}")]
    Mcap {
        /// The file.
        path: String,
        /// Why.
        problem: String,
    },
    /// A recording that cannot be read as a session.
    #[error("{path}: {problem}")]
    Bag {
        /// The file or folder.
        path: String,
        /// What is wrong with it.
        problem: String,
    },
    /// A session that cannot be read or written.
    #[error(transparent)]
    Session(#[from] socialteach_formats::FormatError),
    /// The DDS stack refused (joining the domain, a topic, a publisher).
    #[error("ros2: {problem}")]
    Dds {
        /// What failed, and why.
        problem: String,
    },
    /// A file that cannot be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The failure.
        #[source]
        source: std::io::Error,
    },
}

impl Ros2Error {
    pub(crate) fn io(path: &std::path::Path, e: std::io::Error) -> Self {
        Ros2Error::Io {
            path: path.display().to_string(),
            source: e,
        }
    }
}

/// The crate's result.
pub type Result<T> = std::result::Result<T, Ros2Error>;

impl socialteach_types::Classify for Ros2Error {
    fn kind(&self) -> socialteach_types::Kind {
        match self {
            Ros2Error::Session(e) => e.kind(),
            Ros2Error::Io { source, .. } => socialteach_types::Kind::of_io(source),
            Ros2Error::Dds { .. } => socialteach_types::Kind::Network,
            _ => socialteach_types::Kind::BadInput,
        }
    }
}
