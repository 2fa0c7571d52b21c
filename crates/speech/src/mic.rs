//! The sound card: capture through ALSA (`libasound.so.2`), loaded at run time like
//! pocketsphinx. ALSA's `default` device is routed through PulseAudio or PipeWire where a
//! desktop runs them (their ALSA plugins), so this reaches every Linux microphone.
//!
//! Why not the `cpal` crate: it links ALSA when it is built (`alsa-sys` needs Debian's
//! libasound2-dev through pkg-config), so every build machine would need that package (the
//! README's fresh-machine build would fail without it) and the binary would not start where
//! libasound is absent. Capture needs seven ALSA calls; loading them at run time keeps the one
//! binary building anywhere and says what to install where ALSA is missing. The prototypes
//! are those of `alsa/pcm.h` and `alsa/control.h` of alsa-lib 1.2.
#![allow(unsafe_code)]

use std::ffi::{c_char, c_int, c_long, c_uint, c_ulong, c_void, CStr, CString};
use std::sync::OnceLock;

/// How to get ALSA when it is missing.
pub const INSTALL_HINT: &str = "install ALSA's library: `apt install libasound2`";

const SND_PCM_STREAM_CAPTURE: c_int = 1;
const SND_PCM_FORMAT_S16_LE: c_int = 2;
const SND_PCM_ACCESS_RW_INTERLEAVED: c_int = 3;

struct Api {
    snd_pcm_open: unsafe extern "C" fn(*mut *mut c_void, *const c_char, c_int, c_int) -> c_int,
    snd_pcm_set_params:
        unsafe extern "C" fn(*mut c_void, c_int, c_int, c_uint, c_uint, c_int, c_uint) -> c_int,
    snd_pcm_readi: unsafe extern "C" fn(*mut c_void, *mut c_void, c_ulong) -> c_long,
    snd_pcm_recover: unsafe extern "C" fn(*mut c_void, c_int, c_int) -> c_int,
    snd_pcm_close: unsafe extern "C" fn(*mut c_void) -> c_int,
    snd_strerror: unsafe extern "C" fn(c_int) -> *const c_char,
    snd_device_name_hint:
        unsafe extern "C" fn(c_int, *const c_char, *mut *mut *mut c_void) -> c_int,
    snd_device_name_get_hint: unsafe extern "C" fn(*const c_void, *const c_char) -> *mut c_char,
    snd_device_name_free_hint: unsafe extern "C" fn(*mut *mut c_void) -> c_int,
    // Kept loaded for the life of the process (the Api is a static).
    _lib: libloading::Library,
}

impl Api {
    fn load() -> std::result::Result<Api, String> {
        // SAFETY: loading runs alsa-lib's initialisers, which set up its own state only.
        let lib = unsafe { libloading::Library::new("libasound.so.2") }
            .or_else(|_| unsafe { libloading::Library::new("libasound.so") })
            .map_err(|e| e.to_string())?;
        macro_rules! sym {
            ($name:ident) => {
                // SAFETY: the type is the prototype of alsa-lib 1.2's headers (module docs);
                // the pointer is used only while the library stays loaded.
                *unsafe { lib.get(concat!(stringify!($name), "\0").as_bytes()) }
                    .map_err(|e| format!("{}: {e}", stringify!($name)))?
            };
        }
        Ok(Api {
            snd_pcm_open: sym!(snd_pcm_open),
            snd_pcm_set_params: sym!(snd_pcm_set_params),
            snd_pcm_readi: sym!(snd_pcm_readi),
            snd_pcm_recover: sym!(snd_pcm_recover),
            snd_pcm_close: sym!(snd_pcm_close),
            snd_strerror: sym!(snd_strerror),
            snd_device_name_hint: sym!(snd_device_name_hint),
            snd_device_name_get_hint: sym!(snd_device_name_get_hint),
            snd_device_name_free_hint: sym!(snd_device_name_free_hint),
            _lib: lib,
        })
    }

    fn error(&self, code: c_int) -> String {
        // SAFETY: snd_strerror returns a static NUL-terminated string for any code.
        let p = unsafe { (self.snd_strerror)(code) };
        if p.is_null() {
            return format!("ALSA error {code}");
        }
        // SAFETY: as above.
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }
}

static API: OnceLock<std::result::Result<Api, String>> = OnceLock::new();

fn api() -> Result<&'static Api, MicError> {
    API.get_or_init(Api::load)
        .as_ref()
        .map_err(|why| MicError::NoAlsa { why: why.clone() })
}

/// What went wrong with the sound card. The `alsa` fields are ALSA's own words
/// (`snd_strerror`).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum MicError {
    /// ALSA's library is not on this machine.
    #[error("the sound card needs ALSA, which is not here ({why}): {INSTALL_HINT}")]
    NoAlsa {
        /// Why it did not load.
        why: String,
    },
    /// ALSA could not list its devices.
    #[error("ALSA lists no devices: {alsa}")]
    NoDevices {
        /// ALSA's reason.
        alsa: String,
    },
    /// A device name with a NUL byte.
    #[error("{name:?} holds a NUL byte")]
    Name {
        /// The name.
        name: String,
    },
    /// A device that does not open for capture.
    #[error("microphone {name:?}: {alsa} (see --list-mics)")]
    Open {
        /// The device.
        name: String,
        /// ALSA's reason.
        alsa: String,
    },
    /// A device that cannot capture in the format asked for.
    #[error("microphone {name:?}: cannot capture {rate} Hz x{channels} 16-bit: {alsa}")]
    Format {
        /// The device.
        name: String,
        /// Sample rate asked for.
        rate: u32,
        /// Channels asked for.
        channels: usize,
        /// ALSA's reason.
        alsa: String,
    },
    /// A read that failed and could not be recovered from (the device went away).
    #[error("microphone {name:?}: {alsa}")]
    Read {
        /// The device.
        name: String,
        /// ALSA's reason.
        alsa: String,
    },
}

impl socialteach_types::Classify for MicError {
    fn kind(&self) -> socialteach_types::Kind {
        match self {
            MicError::NoAlsa { .. } => socialteach_types::Kind::MissingInstall,
            MicError::NoDevices { .. } | MicError::Read { .. } => socialteach_types::Kind::Internal,
            MicError::Name { .. } | MicError::Open { .. } | MicError::Format { .. } => {
                socialteach_types::Kind::BadInput
            }
        }
    }
}

/// A capture device ALSA knows.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct MicInfo {
    /// The name to open (`default`, `sysdefault:CARD=...`, `plughw:...`).
    pub name: String,
    /// What ALSA says about it.
    pub description: String,
}

/// The devices that can capture (ALSA's hints: the cards, and the PCMs of the configuration
/// that show a hint).
pub fn list() -> Result<Vec<MicInfo>, MicError> {
    let api = api()?;
    let mut hints: *mut *mut c_void = std::ptr::null_mut();
    let pcm = c"pcm";
    // SAFETY: hints receives an array that alsa allocates and is freed below.
    let rc = unsafe { (api.snd_device_name_hint)(-1, pcm.as_ptr(), &mut hints) };
    if rc < 0 || hints.is_null() {
        return Err(MicError::NoDevices {
            alsa: api.error(rc),
        });
    }
    let take = |hint: *const c_void, id: &CStr| -> Option<String> {
        // SAFETY: hint is an element of the array; the returned string is malloc'ed and
        // freed at once after copying.
        let p = unsafe { (api.snd_device_name_get_hint)(hint, id.as_ptr()) };
        if p.is_null() {
            return None;
        }
        // SAFETY: p is a NUL-terminated string from alsa.
        let s = unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned();
        // SAFETY: alsa allocated it with malloc.
        unsafe { free(p.cast()) };
        Some(s)
    };
    let mut out = Vec::new();
    let mut i = 0;
    loop {
        // SAFETY: the array ends with a null pointer.
        let hint = unsafe { *hints.add(i) };
        if hint.is_null() {
            break;
        }
        i += 1;
        let name = take(hint, c"NAME");
        let io = take(hint, c"IOID");
        // No IOID: the device plays and captures.
        if io.as_deref().is_some_and(|d| d != "Input") {
            continue;
        }
        if let Some(name) = name {
            let description = take(hint, c"DESC")
                .unwrap_or_default()
                .split_whitespace()
                .collect::<Vec<_>>()
                .join(" ");
            out.push(MicInfo { name, description });
        }
    }
    // SAFETY: hints came from snd_device_name_hint and is freed once.
    unsafe { (api.snd_device_name_free_hint)(hints) };
    Ok(out)
}

unsafe extern "C" {
    fn free(p: *mut c_void);
}

/// An open capture device, 16-bit interleaved at the rate and channels asked for (ALSA's
/// plug layer converts where the card differs).
#[derive(Debug)]
pub struct Mic {
    pcm: *mut c_void,
    api: &'static Api,
    /// The device's name.
    pub name: String,
    /// Samples per second per channel.
    pub rate: u32,
    /// Channels.
    pub channels: usize,
}

// SAFETY: the PCM handle is used by one thread at a time (`&mut self`), as alsa allows.
unsafe impl Send for Mic {}

impl std::fmt::Debug for Api {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("alsa")
    }
}

impl Mic {
    /// Opens `name` for capture at `rate` Hz, `channels` channels.
    pub fn open(name: &str, rate: u32, channels: usize) -> Result<Mic, MicError> {
        let api = api()?;
        let cname = CString::new(name).map_err(|_| MicError::Name { name: name.into() })?;
        let mut pcm: *mut c_void = std::ptr::null_mut();
        // SAFETY: pcm receives a handle that Drop closes; cname outlives the call.
        let rc = unsafe { (api.snd_pcm_open)(&mut pcm, cname.as_ptr(), SND_PCM_STREAM_CAPTURE, 0) };
        if rc < 0 || pcm.is_null() {
            return Err(MicError::Open {
                name: name.into(),
                alsa: api.error(rc),
            });
        }
        let mic = Mic {
            pcm,
            api,
            name: name.into(),
            rate,
            channels,
        };
        // 100 ms of buffering: short enough for the latency, long enough not to overrun.
        // SAFETY: pcm is open.
        let rc = unsafe {
            (api.snd_pcm_set_params)(
                pcm,
                SND_PCM_FORMAT_S16_LE,
                SND_PCM_ACCESS_RW_INTERLEAVED,
                channels as c_uint,
                rate,
                1,
                100_000,
            )
        };
        if rc < 0 {
            return Err(MicError::Format {
                name: name.into(),
                rate,
                channels,
                alsa: api.error(rc),
            });
        }
        Ok(mic)
    }

    /// Reads up to `buf.len() / channels` frames, waiting for them; the frames read. An
    /// overrun (the reader was late) is recovered from and reported as `Ok(0)`.
    pub fn read(&mut self, buf: &mut [i16]) -> Result<usize, MicError> {
        let frames = buf.len() / self.channels.max(1);
        // SAFETY: buf holds frames * channels samples; pcm is open.
        let n = unsafe {
            (self.api.snd_pcm_readi)(self.pcm, buf.as_mut_ptr().cast(), frames as c_ulong)
        };
        if n >= 0 {
            return Ok(n as usize);
        }
        let code = n as c_int;
        // SAFETY: as above; recover handles overruns and suspends.
        if unsafe { (self.api.snd_pcm_recover)(self.pcm, code, 1) } >= 0 {
            return Ok(0);
        }
        Err(MicError::Read {
            name: self.name.clone(),
            alsa: self.api.error(code),
        })
    }
}

impl Drop for Mic {
    fn drop(&mut self) {
        // SAFETY: opened in `open`, closed once.
        unsafe { (self.api.snd_pcm_close)(self.pcm) };
    }
}
