//! YARP, the iCub middleware, in pure Rust (std::net, threads, no unsafe).
//!
//! - [`Value`], [`parse_text`], [`to_text`]: the Bottle and its text form (`yarp read` /
//!   `yarp write`, text carriers).
//! - [`binary`]: the Bottle binary codec, every YARP 3.5 tag.
//! - [`image`]: `yarp::sig::Image` messages (rgb, bgr, mono, mono16, float depth, row padding).
//! - [`sound`]: `yarp::sig::Sound` messages (a microphone's `audio:o`).
//! - [`NameServer`]: the `yarpserver` client (text `NAME_SERVER` protocol, address from
//!   `yarp.conf`, no multicast).
//! - [`Port`]: tcp, text and text_ack carriers; buffered input, fan-out outputs, RPC, admin;
//!   re-registration and reconnection. [`RpcClient`] for `yarp rpc`-style calls.
//!
//! The protocol, with bytes captured from real YARP 3.5.0, is in `shared/yarp/PROTOCOL.md`.

#![warn(missing_docs)]

pub mod binary;
mod bottle;
mod error;
pub mod image;
mod name;
mod port;
pub mod sound;
pub mod wire;

pub use bottle::{parse_text, to_text, BottleError, Value, MAX_DEPTH};
pub use error::{Error, Result};
pub use image::{Image, PixelType};
pub use name::{check_name, conf_path, parse_registration, Contact, NameServer};
pub use port::{
    admin_request, connect_ports, Body, Handler, Port, PortOptions, Received, Request, RpcClient,
    Stamp, Stats, MAX_CONNECTIONS,
};
pub use sound::Sound;
