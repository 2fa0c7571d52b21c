//! YARP, the iCub middleware, in pure Rust.
//!
//! This crate starts with YARP's universal message, the Bottle, and its text form (what
//! `yarp read` prints, what `yarp write` and the text carriers accept; YARP 3.5
//! `BottleImpl::fromString` / `toString`, summarised in `shared/yarp/PROTOCOL.md` §6).
//! The name-server client and the tcp carrier come with the YARP networking work.

mod bottle;

pub use bottle::{parse_text, to_text, BottleError, Value, MAX_DEPTH};

/// Result with [`BottleError`].
pub type Result<T> = std::result::Result<T, BottleError>;
