//! ROS 2 beside YARP: the distro's message layouts in CDR ([`msgs`]) and ROS 2 recordings
//! ([`bag`]): a session written as an MCAP file with the `ros2` profile, and a user's rosbag2
//! recording turned into a session. Pure Rust, no ROS installation. With feature `dds`
//! ([`dds`], [`view`]): the live loop's inputs and outputs as ROS 2 topics (`run --ros2`).

#![warn(missing_docs)]

pub mod bag;
mod cdr_read;
#[cfg(feature = "dds")]
pub mod dds;
pub mod msgs;
#[cfg(feature = "dds")]
pub mod view;

use std::path::PathBuf;

/// What went wrong with a ROS 2 message or recording.
#[derive(Debug, thiserror::Error)]
pub enum Ros2Error {
    /// A message that does not encode or decode as its type.
    #[error("{what}: {source}")]
    Cdr {
        /// The message type.
        what: &'static str,
        /// Why (the `cdr` crate's error, or our reader's).
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// The MCAP writer failed.
    #[error("{}: {source}", path.display())]
    Mcap {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: mcap::McapError,
    },
    /// A recording whose records cannot be read (truncated, corrupt, too large).
    #[error("{}: message {n}: {problem}", path.display())]
    Record {
        /// The file.
        path: PathBuf,
        /// Messages read before it.
        n: usize,
        /// What is wrong.
        problem: bag::RecordProblem,
    },
    /// A message of a topic the import reads that cannot be used.
    #[error("{}: message {n}: {topic}: {problem}", path.display())]
    Message {
        /// The file.
        path: PathBuf,
        /// The message's place in the file.
        n: usize,
        /// Its topic.
        topic: String,
        /// What is wrong.
        problem: bag::MessageProblem,
    },
    /// A recording that cannot be read as a session.
    #[error("{}: {problem}", path.display())]
    Bag {
        /// The file or folder.
        path: PathBuf,
        /// What is wrong with it.
        problem: bag::BagProblem,
    },
    /// A session that cannot be read or written.
    #[error(transparent)]
    Session(#[from] socialteach_formats::FormatError),
    /// The DDS stack refused (joining the domain, a topic, a publisher).
    #[error("ros2: {what}: {detail}")]
    Dds {
        /// What failed.
        what: String,
        /// The DDS library's words.
        detail: String,
    },
    /// A file that cannot be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The failure.
        #[source]
        source: std::io::Error,
    },
}

impl Ros2Error {
    pub(crate) fn io(path: &std::path::Path, e: std::io::Error) -> Self {
        Ros2Error::Io {
            path: path.to_path_buf(),
            source: e,
        }
    }

    pub(crate) fn bag(path: &std::path::Path, problem: bag::BagProblem) -> Self {
        Ros2Error::Bag {
            path: path.to_path_buf(),
            problem,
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
            Ros2Error::Mcap {
                source: mcap::McapError::Io(e),
                ..
            } => socialteach_types::Kind::of_io(e),
            Ros2Error::Mcap { .. } => socialteach_types::Kind::Internal,
            _ => socialteach_types::Kind::BadInput,
        }
    }
}
