//! Requests to the view (`run --view`): whatever a client sends on one connection is read
//! under the server's limits and answered with status lines it knows, or closed without an
//! answer; never a panic. Commands are on (the token cannot be guessed, so each command is
//! refused by name) so that every refusal is reached.
#![no_main]
use std::sync::{Mutex, OnceLock};

use libfuzzer_sys::fuzz_target;
use socialteach_view::ViewServer;

static VIEW: OnceLock<Mutex<ViewServer>> = OnceLock::new();

fuzz_target!(|data: &[u8]| {
    let view = VIEW.get_or_init(|| {
        Mutex::new(ViewServer::start("127.0.0.1:0", true, 1.5).expect("a view on loopback"))
    });
    let Ok(view) = view.lock() else { return };
    let out = view.answer_bytes(data);
    assert!(
        out.is_empty() || out.starts_with(b"HTTP/1.1 "),
        "{:?}",
        String::from_utf8_lossy(&out)
    );
});
