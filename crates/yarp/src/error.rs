//! Errors of the YARP networking layer: each says what was being done and what went wrong.

/// A YARP networking error.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A socket call failed while doing `what`.
    #[error("{what}: {source}")]
    Io {
        /// What was being done.
        what: String,
        /// The socket error.
        #[source]
        source: std::io::Error,
    },
    /// The peer sent bytes that break the protocol.
    #[error("protocol: {0}")]
    Protocol(String),
    /// The name server could not be found or refused a command.
    #[error("name server: {0}")]
    NameServer(String),
    /// No port of that name is registered.
    #[error("no port named {0} is registered with the name server")]
    NotFound(String),
    /// Nothing arrived in time.
    #[error("timed out {0}")]
    Timeout(String),
    /// A binary Bottle that cannot be read.
    #[error(transparent)]
    Decode(#[from] crate::binary::DecodeError),
    /// An image that cannot be read.
    #[error(transparent)]
    Image(#[from] crate::image::ImageError),
    /// A text Bottle that cannot be read.
    #[error("text bottle: {0}")]
    Text(#[from] crate::bottle::BottleError),
    /// The port was closed.
    #[error("port {0} is closed")]
    Closed(String),
}

impl PartialEq for Error {
    fn eq(&self, other: &Self) -> bool {
        self.to_string() == other.to_string()
    }
}

impl Error {
    /// Wraps an I/O error with what was being done; timeouts become [`Error::Timeout`].
    pub fn io(what: &str) -> impl FnOnce(std::io::Error) -> Error {
        let what = what.to_string();
        move |source| match source.kind() {
            std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut => Error::Timeout(what),
            _ => Error::Io { what, source },
        }
    }
}

/// Result with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

impl socialteach_types::Classify for Error {
    /// Sockets, the name server, a peer not found or gone, a timeout: the network; a message
    /// that does not decode: bad input.
    fn kind(&self) -> socialteach_types::Kind {
        match self {
            Error::Io { source, .. } => match socialteach_types::Kind::of_io(source) {
                socialteach_types::Kind::BadInput => socialteach_types::Kind::BadInput,
                _ => socialteach_types::Kind::Network,
            },
            Error::NameServer(_) | Error::NotFound(_) | Error::Timeout(_) | Error::Closed(_) => {
                socialteach_types::Kind::Network
            }
            Error::Protocol(_) | Error::Decode(_) | Error::Image(_) | Error::Text(_) => {
                socialteach_types::Kind::BadInput
            }
        }
    }
}
