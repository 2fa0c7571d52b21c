//! What a user can do about a failure, for every library error: the binary chooses its exit
//! code from the kind, not from where the error was met.

/// The kinds of failure a user can act on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// An input (a file's content, a message, an argument, a parameter) is malformed or
    /// inconsistent: fix the input.
    BadInput,
    /// A file or folder named is not there, or cannot be opened: fix the path.
    MissingFile,
    /// Something to install is missing (pocketsphinx, the models, a sound card, YARP's
    /// server): install it.
    MissingInstall,
    /// A peer on the network is unreachable, refused or went away: check the network.
    Network,
    /// None of these: a bug or a failure of the machine (a disk full, a thread that died).
    Internal,
}

impl Kind {
    /// The process's exit code for this kind (documented in docs/commands.md).
    pub fn exit_code(self) -> u8 {
        match self {
            Kind::Internal => 1,
            Kind::BadInput => 2,
            Kind::MissingFile => 3,
            Kind::MissingInstall => 4,
            Kind::Network => 5,
        }
    }

    /// The kind of an I/O failure: a path that is not there or not allowed, a network
    /// failure, data that is not what it should be, or another failure.
    pub fn of_io(e: &std::io::Error) -> Kind {
        use std::io::ErrorKind as E;
        match e.kind() {
            E::NotFound | E::PermissionDenied | E::IsADirectory | E::NotADirectory => {
                Kind::MissingFile
            }
            E::ConnectionRefused
            | E::ConnectionReset
            | E::ConnectionAborted
            | E::NotConnected
            | E::AddrInUse
            | E::AddrNotAvailable
            | E::BrokenPipe
            | E::TimedOut
            | E::HostUnreachable
            | E::NetworkUnreachable
            | E::NetworkDown => Kind::Network,
            E::InvalidData | E::InvalidInput | E::UnexpectedEof => Kind::BadInput,
            _ => Kind::Internal,
        }
    }
}

/// An error that knows its [`Kind`].
pub trait Classify {
    /// What the user can do about it.
    fn kind(&self) -> Kind;
}

impl Classify for std::io::Error {
    fn kind(&self) -> Kind {
        Kind::of_io(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_kind_has_its_own_exit_code_and_io_failures_are_sorted() {
        let all = [
            Kind::Internal,
            Kind::BadInput,
            Kind::MissingFile,
            Kind::MissingInstall,
            Kind::Network,
        ];
        let codes: std::collections::BTreeSet<u8> = all.iter().map(|k| k.exit_code()).collect();
        assert_eq!(codes.len(), all.len());
        assert_eq!(Kind::BadInput.exit_code(), 2, "bad input keeps its code");
        let io = |k| std::io::Error::from(k);
        assert_eq!(
            Kind::of_io(&io(std::io::ErrorKind::NotFound)),
            Kind::MissingFile
        );
        assert_eq!(
            Kind::of_io(&io(std::io::ErrorKind::ConnectionRefused)),
            Kind::Network
        );
        assert_eq!(
            Kind::of_io(&io(std::io::ErrorKind::InvalidData)),
            Kind::BadInput
        );
        assert_eq!(
            Kind::of_io(&io(std::io::ErrorKind::OutOfMemory)),
            Kind::Internal
        );
    }
}
