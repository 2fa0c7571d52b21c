//! Live hearing: audio of any rate and channel count in (a robot's microphone over YARP, a
//! ROS 2 audio topic, the sound card), mixed to mono and resampled to the recogniser's 16 kHz
//! ([rubato]'s FFT resampler), cut into utterances by voice activity ([`Vad`]), and each
//! utterance decoded under the command grammar on a thread of its own, so that the camera loop
//! never waits for the recogniser.
//!
//! [`Listener::start`] takes a [`Decoder`] maker (run on the decoding thread: pocketsphinx's
//! decoder stays on the thread that made it) and returns the listener; transports push
//! [`Chunk`]s through [`Listener::input`], the loop takes [`Heard`] events with
//! [`Listener::try_next`]. While the robot speaks, [`Listener::mute_for`] makes it deaf to
//! its own voice.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, Sender, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use rubato::audioadapter_buffers::direct::InterleavedSlice;
use rubato::{Fft, FixedSync, Resampler};
use serde::Serialize;

use crate::{Hypothesis, Result};

/// The recogniser's sample rate, Hz.
pub const RATE: u32 = 16_000;
/// Highest input rate accepted, Hz.
pub const MAX_RATE: u32 = 384_000;
/// Most input channels accepted.
pub const MAX_CHANNELS: usize = 64;
/// Chunks that may wait for the listener; a chunk pushed beyond them is lost and counted
/// ([`Heard::Lost`]): a stalled listener never grows memory without bound.
pub const QUEUE_CHUNKS: usize = 1024;
/// Largest chunk accepted, samples over all channels (10 s of 8 channels at 48 kHz).
pub const MAX_CHUNK_SAMPLES: usize = 48_000 * 8 * 10;

/// One block of audio as a transport delivered it.
#[derive(Clone, Debug)]
pub struct Chunk {
    rate: u32,
    channels: usize,
    samples: Vec<i16>,
    arrived: Instant,
}

/// Why audio cannot be heard.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum AudioError {
    /// A sample rate outside what is accepted.
    #[error("audio at {0} Hz: the rate must be 1 to {MAX_RATE} Hz")]
    Rate(u32),
    /// A channel count outside what is accepted.
    #[error("audio with {0} channels: must be 1 to {MAX_CHANNELS}")]
    Channels(usize),
    /// Samples that do not make whole frames.
    #[error("{samples} samples do not make whole frames of {channels} channels")]
    Ragged {
        /// Samples in the chunk.
        samples: usize,
        /// Channels.
        channels: usize,
    },
    /// A chunk above [`MAX_CHUNK_SAMPLES`].
    #[error("a chunk of {0} samples is above the {MAX_CHUNK_SAMPLES}-sample limit")]
    TooLong(usize),
    /// A sample format that is not 16-bit PCM.
    #[error("audio in {0}: only 16-bit signed little-endian PCM is read")]
    Format(String),
}

impl Chunk {
    /// A chunk of interleaved samples that arrived now.
    pub fn new(
        rate: u32,
        channels: usize,
        samples: Vec<i16>,
    ) -> std::result::Result<Chunk, AudioError> {
        Chunk::arrived_at(rate, channels, samples, Instant::now())
    }

    /// A chunk that arrived at `arrived` (its last sample was captured then).
    pub fn arrived_at(
        rate: u32,
        channels: usize,
        samples: Vec<i16>,
        arrived: Instant,
    ) -> std::result::Result<Chunk, AudioError> {
        if rate == 0 || rate > MAX_RATE {
            return Err(AudioError::Rate(rate));
        }
        if channels == 0 || channels > MAX_CHANNELS {
            return Err(AudioError::Channels(channels));
        }
        if samples.len() > MAX_CHUNK_SAMPLES {
            return Err(AudioError::TooLong(samples.len()));
        }
        if !samples.len().is_multiple_of(channels) {
            return Err(AudioError::Ragged {
                samples: samples.len(),
                channels,
            });
        }
        Ok(Chunk {
            rate,
            channels,
            samples,
            arrived,
        })
    }

    /// A chunk from little-endian 16-bit bytes (ROS 2's `AudioData`, a raw stream) that
    /// arrived at `arrived`.
    pub fn from_le_bytes(
        rate: u32,
        channels: usize,
        bytes: &[u8],
        arrived: Instant,
    ) -> std::result::Result<Chunk, AudioError> {
        if bytes.len() > MAX_CHUNK_SAMPLES * 2 {
            return Err(AudioError::TooLong(bytes.len() / 2));
        }
        if !bytes.len().is_multiple_of(2) {
            return Err(AudioError::Ragged {
                samples: bytes.len(),
                channels: 2 * channels,
            });
        }
        let samples = bytes
            .chunks_exact(2)
            .map(|b| i16::from_le_bytes([b[0], b[1]]))
            .collect();
        Chunk::arrived_at(rate, channels, samples, arrived)
    }

    /// Frames in the chunk.
    pub fn frames(&self) -> usize {
        self.samples.len() / self.channels
    }
}

/// Mono at the recogniser's rate from any rate and channel count: channels averaged, then
/// resampled by rubato's synchronous FFT resampler (fixed ratio, anti-aliased).
struct Converter {
    rate: u32,
    channels: usize,
    fft: Option<Fft<f32>>,
    pending: Vec<f32>,
    out: Vec<f32>,
    /// Output frames still to drop: the resampler's delay.
    skip: usize,
}

impl Converter {
    fn new(rate: u32, channels: usize) -> std::result::Result<Self, String> {
        let fft = if rate == RATE {
            None
        } else {
            Some(
                // Blocks of about 20 ms: what waits for the resampler stays short.
                Fft::<f32>::new(
                    rate as usize,
                    RATE as usize,
                    (rate as usize / 50).max(64),
                    1,
                    FixedSync::Input,
                )
                .map_err(|e| format!("no resampler from {rate} Hz: {e}"))?,
            )
        };
        let skip = fft.as_ref().map_or(0, |f| f.output_delay());
        let out = vec![0.0; fft.as_ref().map_or(0, |f| f.output_frames_max())];
        Ok(Converter {
            rate,
            channels,
            fft,
            pending: Vec::new(),
            out,
            skip,
        })
    }

    fn push(&mut self, c: &Chunk, to: &mut Vec<i16>) {
        let mono = c
            .samples
            .chunks_exact(self.channels)
            .map(|f| f.iter().map(|&s| f32::from(s)).sum::<f32>() / self.channels as f32 / 32768.0);
        let Some(fft) = self.fft.as_mut() else {
            to.extend(mono.map(to_i16));
            return;
        };
        self.pending.extend(mono);
        let mut used = 0;
        while self.pending.len() - used >= fft.input_frames_next() {
            let need = fft.input_frames_next();
            let input = &self.pending[used..used + need];
            let Ok(adapter_in) = InterleavedSlice::new(input, 1, need) else {
                break;
            };
            let cap = self.out.len();
            let Ok(mut adapter_out) = InterleavedSlice::new_mut(&mut self.out, 1, cap) else {
                break;
            };
            let Ok((n_in, n_out)) = fft.process_into_buffer(&adapter_in, &mut adapter_out, None)
            else {
                break;
            };
            used += n_in;
            let drop = self.skip.min(n_out);
            self.skip -= drop;
            to.extend(self.out[drop..n_out].iter().copied().map(to_i16));
        }
        self.pending.drain(..used);
    }
}

fn to_i16(v: f32) -> i16 {
    (v * 32768.0).round().clamp(-32768.0, 32767.0) as i16
}

/// How voice activity is found.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct VadParams {
    /// Analysis frame, milliseconds.
    pub frame_ms: u32,
    /// A frame is voiced when its energy is this far above the noise floor, dB.
    pub above_noise_db: f32,
    /// ... and above this absolute level, dB full scale.
    pub min_level_dbfs: f32,
    /// Inside an utterance, a frame this far above the noise floor whose zero-crossing rate
    /// is at least `fricative_zcr` (crossings per sample) counts too: unvoiced consonants
    /// ("s", "f", "th") are quiet but busy.
    pub fricative_db: f32,
    /// See `fricative_db`.
    pub fricative_zcr: f32,
    /// Voiced frames in a row that start an utterance, milliseconds.
    pub onset_ms: u32,
    /// Silence that ends one, milliseconds.
    pub hangover_ms: u32,
    /// Audio kept from before the onset, so that first words are not cut, milliseconds.
    pub pre_roll_ms: u32,
    /// Utterances shorter than this are dropped (a knock, a cough), milliseconds.
    pub min_ms: u32,
    /// Utterances are cut at this length, milliseconds.
    pub max_ms: u32,
}

impl Default for VadParams {
    fn default() -> Self {
        Self {
            frame_ms: 10,
            // Chosen on real speech in white noise (examples/vad_noise, docs/hearing.md): every
            // utterance whole down to 15 dB SNR and no false start down to 0 dB; 12 dB split
            // two of seven at 20 dB, a 200 ms hangover split them at 15 dB.
            above_noise_db: 6.0,
            min_level_dbfs: -55.0,
            fricative_db: 5.0,
            fricative_zcr: 0.25,
            onset_ms: 60,
            hangover_ms: 300,
            pre_roll_ms: 300,
            min_ms: 250,
            max_ms: 8_000,
        }
    }
}

impl socialteach_types::params::ParamGuard for VadParams {
    type Checked = VadParams;

    fn check(&self) -> std::result::Result<VadParams, socialteach_types::params::ParamError> {
        use socialteach_types::params::{non_negative, within, ParamError};
        within("vad.frame_ms", self.frame_ms, 5..=100)?;
        non_negative("vad.above_noise_db", f64::from(self.above_noise_db))?;
        if !(self.min_level_dbfs.is_finite() && self.min_level_dbfs <= 0.0) {
            return Err(ParamError::new(
                "vad.min_level_dbfs",
                self.min_level_dbfs,
                "must be finite and <= 0 (dB full scale)",
            ));
        }
        non_negative("vad.fricative_db", f64::from(self.fricative_db))?;
        if !(0.0..=1.0).contains(&self.fricative_zcr) {
            return Err(ParamError::new(
                "vad.fricative_zcr",
                self.fricative_zcr,
                "must be 0 to 1 (crossings per sample)",
            ));
        }
        within("vad.onset_ms", self.onset_ms, 0..=5000)?;
        within(
            "vad.hangover_ms (--vad-hangover)",
            self.hangover_ms,
            50..=5000,
        )?;
        within("vad.pre_roll_ms", self.pre_roll_ms, 0..=5000)?;
        within("vad.max_ms", self.max_ms, 100..=60_000)?;
        within("vad.min_ms", self.min_ms, 0..=self.max_ms)?;
        Ok(*self)
    }
}

/// What the voice activity detector saw in a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum VadStep {
    /// Nothing new.
    Quiet,
    /// An utterance began: its onset frames, this one the last.
    Began,
    /// Inside an utterance.
    Going,
    /// The utterance ended a hangover ago, or was cut at the maximum length.
    Ended {
        /// Cut at the maximum length.
        forced: bool,
    },
}

/// Energy and zero-crossing voice activity, on 16 kHz mono, with an adaptive noise floor.
#[derive(Clone, Debug)]
pub struct Vad {
    p: VadParams,
    frame: usize,
    noise_db: Option<f32>,
    voiced_run: usize,
    silent_run: usize,
    speaking: bool,
    length: usize,
}

impl Vad {
    /// A detector with these parameters.
    pub fn new(p: VadParams) -> Self {
        Self {
            frame: (RATE as usize * p.frame_ms.max(1) as usize / 1000).max(1),
            p,
            noise_db: None,
            voiced_run: 0,
            silent_run: 0,
            speaking: false,
            length: 0,
        }
    }

    /// Samples per analysis frame.
    pub fn frame_len(&self) -> usize {
        self.frame
    }

    /// The noise floor now, dB full scale.
    pub fn noise_db(&self) -> Option<f32> {
        self.noise_db
    }

    fn frames(&self, ms: u32) -> usize {
        (ms as usize * RATE as usize / 1000)
            .div_ceil(self.frame)
            .max(1)
    }

    /// Forgets the utterance in progress (the robot began to speak).
    pub fn reset(&mut self) {
        self.voiced_run = 0;
        self.silent_run = 0;
        self.speaking = false;
        self.length = 0;
    }

    /// One frame of [`Vad::frame_len`] samples (16 kHz mono).
    pub fn step(&mut self, frame: &[i16]) -> VadStep {
        let n = frame.len().max(1) as f32;
        let energy = frame
            .iter()
            .map(|&s| (f32::from(s) / 32768.0).powi(2))
            .sum::<f32>()
            / n;
        let db = 10.0 * (energy + 1e-10).log10();
        let crossings = frame
            .windows(2)
            .filter(|w| (w[0] >= 0) != (w[1] >= 0))
            .count() as f32
            / n;
        let noise = *self.noise_db.get_or_insert(db);
        let voiced = db > (noise + self.p.above_noise_db).max(self.p.min_level_dbfs);
        let busy = self.speaking
            && db > (noise + self.p.fricative_db).max(self.p.min_level_dbfs)
            && crossings >= self.p.fricative_zcr;
        // The floor follows quiet frames: down quickly, up slowly (about 1 s), never from
        // inside an utterance.
        if !self.speaking && !voiced {
            let k = if db < noise { 0.3 } else { 0.01 };
            self.noise_db = Some(noise + k * (db - noise));
        }
        if self.speaking {
            self.length += 1;
            if voiced || busy {
                self.silent_run = 0;
            } else {
                self.silent_run += 1;
            }
            if self.length >= self.frames(self.p.max_ms) {
                self.reset();
                return VadStep::Ended { forced: true };
            }
            if self.silent_run >= self.frames(self.p.hangover_ms) {
                self.reset();
                return VadStep::Ended { forced: false };
            }
            return VadStep::Going;
        }
        self.voiced_run = if voiced { self.voiced_run + 1 } else { 0 };
        if self.voiced_run >= self.frames(self.p.onset_ms) {
            self.speaking = true;
            self.length = self.voiced_run;
            self.silent_run = 0;
            return VadStep::Began;
        }
        VadStep::Quiet
    }
}

/// Something that decodes an utterance.
pub trait Decoder {
    /// What was said in `utterance` (16 kHz mono), with up to `nbest` other readings.
    fn decode(&mut self, utterance: &[i16], nbest: usize) -> Result<Hypothesis>;
}

/// An utterance decoded.
#[derive(Clone, Debug, Serialize)]
pub struct Decoded {
    /// Where it starts and ends in the stream (seconds of audio heard since the listener
    /// started, the pre-roll included; the end before the hangover).
    pub start_s: f64,
    /// See `start_s`.
    pub end_s: f64,
    /// What the recogniser made of it.
    pub hypothesis: Hypothesis,
    /// From the detector's end of the utterance to the reading, milliseconds (the decoding).
    pub finish_ms: f64,
    /// When the last voiced sound was captured, as far as the chunks' arrival tells.
    #[serde(skip)]
    pub speech_end_at: Instant,
    /// When the reading was ready.
    #[serde(skip)]
    pub decoded_at: Instant,
}

/// What the listener reports.
#[derive(Clone, Debug, Serialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum Heard {
    /// Voice began (the pre-roll before it is part of the utterance).
    UtteranceStart {
        /// Stream time, seconds.
        at_s: f64,
    },
    /// Voice ended (or the utterance reached its maximum length).
    UtteranceEnd {
        /// Stream time of the start, seconds.
        start_s: f64,
        /// Stream time of the end, seconds.
        end_s: f64,
        /// Cut at the maximum length.
        forced: bool,
    },
    /// An utterance not decoded: too short to be speech, or already going when the audio
    /// began (its first words were never heard).
    UtteranceDropped {
        /// Stream time of the start, seconds.
        start_s: f64,
        /// Stream time of the end, seconds.
        end_s: f64,
        /// Why.
        why: &'static str,
    },
    /// An utterance decoded.
    Decoded(Box<Decoded>),
    /// Chunks lost because the listener fell behind.
    Lost {
        /// How many, since the start.
        chunks: u64,
    },
    /// Audio that cannot be heard (an impossible format), or a failing decoder.
    Error {
        /// What is wrong.
        problem: String,
    },
}

enum ToDecoder {
    Begin,
    Feed(Vec<i16>),
    End {
        start_s: f64,
        end_s: f64,
        speech_end_at: Instant,
        ended_at: Instant,
    },
    Abort,
}

/// How the listener listens.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ListenParams {
    /// Voice activity.
    pub vad: VadParams,
    /// Other readings kept per utterance (the margin and the confirmation turn use them).
    pub nbest: usize,
}

impl Default for ListenParams {
    fn default() -> Self {
        Self {
            vad: VadParams::default(),
            nbest: 10,
        }
    }
}

impl socialteach_types::params::ParamGuard for ListenParams {
    type Checked = ListenParams;

    fn check(&self) -> std::result::Result<ListenParams, socialteach_types::params::ParamError> {
        use socialteach_types::params::within;
        self.vad.check()?;
        within("nbest", self.nbest, 1..=100)?;
        Ok(*self)
    }
}

/// A running listener: a thread that finds utterances in the audio and one that decodes them.
/// Dropping it stops both (the transports' [`AudioIn`]s then refuse audio).
pub struct Listener {
    input: SyncSender<Chunk>,
    events: Mutex<Receiver<Heard>>,
    events_tx: Sender<Heard>,
    mute: Arc<Mutex<Option<(Instant, Instant)>>>,
    lost: Arc<AtomicU64>,
    stopped: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
}

impl std::fmt::Debug for Listener {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Listener")
            .field("lost", &self.lost.load(Ordering::Relaxed))
            .finish()
    }
}

/// Where a transport pushes audio (cheap to clone; pushing never blocks).
#[derive(Clone, Debug)]
pub struct AudioIn {
    tx: SyncSender<Chunk>,
    lost: Arc<AtomicU64>,
    stopped: Arc<AtomicBool>,
    events: Sender<Heard>,
}

impl AudioIn {
    /// Hands a chunk to the listener; when it is too far behind the chunk is lost and counted.
    /// False once the listener is gone.
    pub fn push(&self, chunk: Chunk) -> bool {
        if self.stopped.load(Ordering::Relaxed) {
            return false;
        }
        match self.tx.try_send(chunk) {
            Ok(()) => true,
            Err(TrySendError::Full(_)) => {
                let n = self.lost.fetch_add(1, Ordering::Relaxed) + 1;
                // One report per 64 lost chunks at most.
                if n == 1 || n.is_multiple_of(64) {
                    let _ = self.events.send(Heard::Lost { chunks: n });
                }
                true
            }
            Err(TrySendError::Disconnected(_)) => false,
        }
    }

    /// Reports audio that came but cannot be heard (it is not pushed).
    pub fn refuse(&self, problem: String) {
        let _ = self.events.send(Heard::Error { problem });
    }

    /// Whether the listener is gone.
    pub fn stopped(&self) -> bool {
        self.stopped.load(Ordering::Relaxed)
    }
}

impl Listener {
    /// Starts listening; `make` builds the decoder on the decoding thread (a failure there is
    /// reported as [`Heard::Error`]; utterances are then still found, not decoded).
    pub fn start<D, F>(params: ListenParams, make: F) -> Listener
    where
        D: Decoder,
        F: FnOnce() -> Result<D> + Send + 'static,
    {
        let (input, chunks) = mpsc::sync_channel::<Chunk>(QUEUE_CHUNKS);
        let (events_tx, events) = mpsc::channel::<Heard>();
        let (dec_tx, dec_rx) = mpsc::channel::<ToDecoder>();
        let mute = Arc::new(Mutex::new(None));
        let stopped = Arc::new(AtomicBool::new(false));
        let tx = events_tx.clone();
        let nbest = params.nbest;
        let decoder = std::thread::Builder::new()
            .name("listen-decode".into())
            .spawn(move || decode_thread(make, dec_rx, tx, nbest));
        let tx = events_tx.clone();
        let (m, st) = (mute.clone(), stopped.clone());
        let finder = std::thread::Builder::new()
            .name("listen-vad".into())
            .spawn(move || vad_thread(params.vad, chunks, dec_tx, tx, m, st));
        let mut threads = Vec::new();
        for t in [decoder, finder] {
            match t {
                Ok(h) => threads.push(h),
                Err(e) => {
                    let _ = events_tx.send(Heard::Error {
                        problem: format!("cannot start a listening thread: {e}"),
                    });
                }
            }
        }
        Listener {
            input,
            events: Mutex::new(events),
            events_tx,
            mute,
            lost: Arc::new(AtomicU64::new(0)),
            stopped,
            threads,
        }
    }

    /// Where transports push audio.
    pub fn input(&self) -> AudioIn {
        AudioIn {
            tx: self.input.clone(),
            lost: self.lost.clone(),
            stopped: self.stopped.clone(),
            events: self.events_tx.clone(),
        }
    }

    /// The next report, if one is ready.
    pub fn try_next(&self) -> Option<Heard> {
        self.events
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .try_recv()
            .ok()
    }

    /// Waits up to `timeout` for the next report.
    pub fn next_timeout(&self, timeout: Duration) -> Option<Heard> {
        self.events
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .recv_timeout(timeout)
            .ok()
    }

    /// Deaf for `d` from now (the robot speaks): what is heard meanwhile is dropped, and an
    /// utterance in progress is abandoned.
    pub fn mute_for(&self, d: Duration) {
        let now = Instant::now();
        let until = now + d;
        let mut m = self.mute.lock().unwrap_or_else(|p| p.into_inner());
        *m = Some(match *m {
            // Still deaf from before: one longer window.
            Some((from, u)) if u >= now => (from, u.max(until)),
            _ => (now, until),
        });
    }

    /// Chunks lost so far because the listener fell behind.
    pub fn lost(&self) -> u64 {
        self.lost.load(Ordering::Relaxed)
    }
}

impl Drop for Listener {
    fn drop(&mut self) {
        self.stopped.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

/// Seconds of 16 kHz audio.
fn secs(samples: u64) -> f64 {
    samples as f64 / f64::from(RATE)
}

/// Finds utterances: converts each chunk, runs the detector frame by frame, and streams each
/// utterance (pre-roll first) to the decoder.
fn vad_thread(
    params: VadParams,
    chunks: Receiver<Chunk>,
    dec: Sender<ToDecoder>,
    events: Sender<Heard>,
    mute: Arc<Mutex<Option<(Instant, Instant)>>>,
    stopped: Arc<AtomicBool>,
) {
    let mut vad = Vad::new(params);
    let frame = vad.frame_len();
    // The pre-roll, and the onset frames before the one that starts an utterance.
    let pre_roll = (params.pre_roll_ms as usize * RATE as usize / 1000).div_ceil(frame) * frame
        + vad.frames(params.onset_ms) * frame;
    let hangover = vad.frames(params.hangover_ms) * frame;
    let mut converter: Option<Converter> = None;
    let mut mono = Vec::new();
    // Converted audio not yet framed, and the recent past for the pre-roll.
    let mut unframed: VecDeque<i16> = VecDeque::new();
    let mut past: VecDeque<i16> = VecDeque::with_capacity(pre_roll + frame);
    // Stream time: samples framed so far; where the utterance began.
    let mut heard: u64 = 0;
    let mut began: Option<u64> = None;
    let mut began_cut = false;
    let mut last_voiced_at = Instant::now();
    while !stopped.load(Ordering::Relaxed) {
        let chunk = match chunks.recv_timeout(Duration::from_millis(50)) {
            Ok(c) => c,
            Err(mpsc::RecvTimeoutError::Timeout) => continue,
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        };
        let muted = mute
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .is_some_and(|(from, until)| chunk.arrived >= from && chunk.arrived <= until);
        if converter
            .as_ref()
            .is_none_or(|c| c.rate != chunk.rate || c.channels != chunk.channels)
        {
            match Converter::new(chunk.rate, chunk.channels) {
                Ok(c) => converter = Some(c),
                Err(problem) => {
                    let _ = events.send(Heard::Error { problem });
                    continue;
                }
            }
        }
        mono.clear();
        if let Some(c) = converter.as_mut() {
            c.push(&chunk, &mut mono);
        }
        if muted {
            heard += (mono.len() + unframed.len()) as u64;
            if began.take().is_some() {
                vad.reset();
                let _ = dec.send(ToDecoder::Abort);
            }
            past.clear();
            unframed.clear();
            continue;
        }
        // The chunk's last sample arrived at `chunk.arrived`; earlier ones by their offset.
        let chunk_end = heard + (unframed.len() + mono.len()) as u64;
        unframed.extend(mono.iter().copied());
        while unframed.len() >= frame {
            let f: Vec<i16> = unframed.drain(..frame).collect();
            let step = vad.step(&f);
            let frame_end = heard + frame as u64;
            let at = |sample: u64| {
                chunk.arrived - Duration::from_secs_f64(secs(chunk_end.saturating_sub(sample)))
            };
            match step {
                VadStep::Quiet => {
                    past.extend(f.iter().copied());
                    while past.len() > pre_roll {
                        past.pop_front();
                    }
                }
                VadStep::Began => {
                    let start = frame_end.saturating_sub((past.len() + frame) as u64);
                    began = Some(start);
                    // Voiced from the stream's first frame: its beginning was not heard.
                    began_cut = frame_end <= (vad.frames(params.onset_ms) * frame) as u64;
                    last_voiced_at = at(frame_end);
                    let _ = events.send(Heard::UtteranceStart { at_s: secs(start) });
                    let _ = dec.send(ToDecoder::Begin);
                    let mut first: Vec<i16> = past.drain(..).collect();
                    first.extend_from_slice(&f);
                    let _ = dec.send(ToDecoder::Feed(first));
                }
                VadStep::Going => {
                    let _ = dec.send(ToDecoder::Feed(f));
                    if vad.silent_run == 0 {
                        last_voiced_at = at(frame_end);
                    }
                }
                VadStep::Ended { forced } => {
                    let _ = dec.send(ToDecoder::Feed(f.clone()));
                    let start = began.take().unwrap_or(heard);
                    let end = if forced {
                        frame_end
                    } else {
                        frame_end.saturating_sub(hangover as u64)
                    };
                    let (start_s, end_s) = (secs(start), secs(end));
                    let _ = events.send(Heard::UtteranceEnd {
                        start_s,
                        end_s,
                        forced,
                    });
                    let why = if end.saturating_sub(start)
                        < u64::from(params.min_ms) * u64::from(RATE) / 1000
                    {
                        Some("shorter than the shortest utterance")
                    } else if began_cut {
                        Some("already going when the audio began")
                    } else {
                        None
                    };
                    if let Some(why) = why {
                        let _ = dec.send(ToDecoder::Abort);
                        let _ = events.send(Heard::UtteranceDropped {
                            start_s,
                            end_s,
                            why,
                        });
                    } else {
                        let _ = dec.send(ToDecoder::End {
                            start_s,
                            end_s,
                            speech_end_at: last_voiced_at,
                            ended_at: Instant::now(),
                        });
                    }
                    past.clear();
                    past.extend(f.iter().copied());
                }
            }
            heard = frame_end;
        }
    }
}

/// Decodes utterances as they stream in.
fn decode_thread<D, F>(make: F, rx: Receiver<ToDecoder>, events: Sender<Heard>, nbest: usize)
where
    D: Decoder,
    F: FnOnce() -> Result<D>,
{
    let mut decoder = match make() {
        Ok(d) => Some(d),
        Err(e) => {
            let _ = events.send(Heard::Error {
                problem: format!("no recogniser: {e}"),
            });
            None
        }
    };
    // The utterance so far: decoded whole when it ends, so that pocketsphinx normalises over
    // all of it as it does for a file (decoding while it streams in, with the live
    // normalisation, read "where is the power drill" as "where is the bottle" on a first
    // utterance).
    let mut utterance: Option<Vec<i16>> = None;
    for msg in rx {
        match msg {
            ToDecoder::Begin => utterance = Some(Vec::new()),
            ToDecoder::Feed(samples) => {
                if let Some(u) = utterance.as_mut() {
                    u.extend_from_slice(&samples);
                }
            }
            ToDecoder::Abort => utterance = None,
            ToDecoder::End {
                start_s,
                end_s,
                speech_end_at,
                ended_at,
            } => {
                let (Some(u), Some(d)) = (utterance.take(), decoder.as_mut()) else {
                    continue;
                };
                match d.decode(&u, nbest) {
                    Ok(hypothesis) => {
                        let decoded_at = Instant::now();
                        let _ = events.send(Heard::Decoded(Box::new(Decoded {
                            start_s,
                            end_s,
                            hypothesis,
                            finish_ms: (decoded_at - ended_at).as_secs_f64() * 1e3,
                            speech_end_at,
                            decoded_at,
                        })));
                    }
                    Err(e) => {
                        let _ = events.send(Heard::Error {
                            problem: e.to_string(),
                        });
                    }
                }
            }
        }
    }
}

/// The voice activity detector measured on speech in noise: clips placed after 1.5 s gaps,
/// white Gaussian noise over the whole stream at a ratio of speech power (over each clip's
/// voiced span) to noise power, the detector run frame by frame (`examples/vad_noise`,
/// `tests/vad_noise.rs`, docs/hearing.md).
pub mod noise {
    use super::{Vad, VadParams, VadStep, RATE};

    /// Silence before each clip, samples (1.5 s).
    pub const GAP: usize = 24_000;

    /// What the detector made of the stream at one ratio.
    #[derive(Clone, Debug, PartialEq)]
    pub struct Row {
        /// Signal-to-noise ratio, dB.
        pub snr_db: f64,
        /// Clips found as one utterance.
        pub found: usize,
        /// Clips found as more than one.
        pub split: usize,
        /// Clips not found.
        pub missed: usize,
        /// Utterances over no clip.
        pub false_starts: usize,
        /// Per found clip, its first utterance's start (pre-roll included) minus the voiced
        /// span's, milliseconds.
        pub start_ms: Vec<f64>,
        /// Per found clip, its last utterance's end minus the voiced span's, milliseconds.
        pub end_ms: Vec<f64>,
    }

    /// The span of 10 ms frames within 30 dB of the loudest: the voiced part of a clip.
    pub fn voiced_span(x: &[i16]) -> (usize, usize) {
        let db: Vec<f64> = x
            .chunks(160)
            .map(|f| {
                let e = f
                    .iter()
                    .map(|&s| (f64::from(s) / 32768.0).powi(2))
                    .sum::<f64>()
                    / 160.0;
                10.0 * (e + 1e-12).log10()
            })
            .collect();
        let top = db.iter().copied().fold(f64::MIN, f64::max);
        let first = db.iter().position(|&d| d > top - 30.0).unwrap_or(0);
        let last = db.iter().rposition(|&d| d > top - 30.0).unwrap_or(0);
        (first * 160, (last + 1) * 160)
    }

    /// Deterministic Gaussian noise (Box-Muller over a 64-bit LCG): every run the same draws.
    struct Gauss(u64);
    impl Gauss {
        fn uniform(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        }
        fn next(&mut self) -> f64 {
            let (u, v) = (self.uniform(), self.uniform());
            (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        }
    }

    /// The stream of `clips` (16 kHz mono) with their gaps, and each clip's voiced span in it.
    pub fn stream(clips: &[Vec<i16>]) -> (Vec<i16>, Vec<(usize, usize)>) {
        let mut clean = Vec::new();
        let mut spans = Vec::new();
        for c in clips {
            clean.extend(std::iter::repeat_n(0i16, GAP));
            let (a, b) = voiced_span(c);
            spans.push((clean.len() + a, clean.len() + b));
            clean.extend_from_slice(c);
        }
        clean.extend(std::iter::repeat_n(0i16, GAP));
        (clean, spans)
    }

    /// The detector with `p` on `clips` in noise at `snr_db`.
    pub fn evaluate(clips: &[Vec<i16>], p: VadParams, snr_db: f64) -> Row {
        let (clean, spans) = stream(clips);
        let (mut e, mut n) = (0.0, 0usize);
        for &(a, b) in &spans {
            e += clean[a..b]
                .iter()
                .map(|&s| f64::from(s).powi(2))
                .sum::<f64>();
            n += b - a;
        }
        let sigma = (e / n.max(1) as f64 / 10f64.powf(snr_db / 10.0)).sqrt();
        let mut g = Gauss(7);
        let x: Vec<i16> = clean
            .iter()
            .map(|&s| {
                (f64::from(s) + sigma * g.next())
                    .round()
                    .clamp(-32768.0, 32767.0) as i16
            })
            .collect();
        let mut vad = Vad::new(p);
        let f = vad.frame_len();
        let ms = |v: u32| (v as usize * RATE as usize / 1000).div_ceil(f) * f;
        let (onset, pre, hang) = (ms(p.onset_ms), ms(p.pre_roll_ms), ms(p.hangover_ms));
        let mut found = Vec::new();
        let mut start = 0;
        for (i, frame) in x.chunks_exact(f).enumerate() {
            let end = (i + 1) * f;
            match vad.step(frame) {
                VadStep::Began => start = end.saturating_sub(onset + pre),
                VadStep::Ended { forced } => {
                    found.push((start, if forced { end } else { end - hang }));
                }
                _ => {}
            }
        }
        let overlaps = |(a, b): (usize, usize), (c, d): (usize, usize)| a < d && c < b;
        let mut row = Row {
            snr_db,
            found: 0,
            split: 0,
            missed: 0,
            false_starts: found
                .iter()
                .filter(|&&u| !spans.iter().any(|&s| overlaps(u, s)))
                .count(),
            start_ms: Vec::new(),
            end_ms: Vec::new(),
        };
        let per_ms = f64::from(RATE) / 1000.0;
        for &s in &spans {
            let mine: Vec<_> = found.iter().filter(|&&u| overlaps(u, s)).collect();
            match mine.len() {
                0 => row.missed += 1,
                1 => row.found += 1,
                _ => row.split += 1,
            }
            if let (Some(first), Some(last)) = (mine.first(), mine.last()) {
                row.start_ms.push((first.0 as f64 - s.0 as f64) / per_ms);
                row.end_ms.push((last.1 as f64 - s.1 as f64) / per_ms);
            }
        }
        row
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn tone(rate: u32, channels: usize, hz: f32, amp: f32, secs: f32) -> Vec<i16> {
        let n = (rate as f32 * secs) as usize;
        let mut out = Vec::with_capacity(n * channels);
        for i in 0..n {
            let v = (amp * (std::f32::consts::TAU * hz * i as f32 / rate as f32).sin() * 32767.0)
                as i16;
            out.extend(std::iter::repeat_n(v, channels));
        }
        out
    }

    #[test]
    fn any_rate_and_channels_become_16_khz_mono_of_the_same_tone() {
        for (rate, channels) in [(44_100, 2), (48_000, 1), (8_000, 1), (16_000, 3)] {
            let mut c = Converter::new(rate, channels).unwrap();
            let input = tone(rate, channels, 440.0, 0.5, 1.0);
            let mut out = Vec::new();
            for piece in input.chunks(channels * 441) {
                let chunk = Chunk::new(rate, channels, piece.to_vec()).unwrap();
                c.push(&chunk, &mut out);
            }
            // All but the last partial block (20 ms) and the delay: about one second.
            assert!(
                (15_400..=16_000).contains(&out.len()),
                "{rate}: {}",
                out.len()
            );
            let mid = &out[2000..out.len() - 2000];
            let crossings = mid
                .windows(2)
                .filter(|w| (w[0] >= 0) != (w[1] >= 0))
                .count();
            let hz = crossings as f32 / 2.0 / (mid.len() as f32 / 16_000.0);
            assert!((hz - 440.0).abs() < 3.0, "{rate} Hz x{channels}: {hz} Hz");
            let peak = mid.iter().map(|s| s.unsigned_abs()).max().unwrap();
            assert!(
                (f32::from(peak) / 32767.0 - 0.5).abs() < 0.02,
                "{rate}: peak {peak}"
            );
        }
    }

    #[test]
    fn chunks_of_impossible_formats_are_refused() {
        assert_eq!(Chunk::new(0, 1, vec![]).unwrap_err(), AudioError::Rate(0));
        assert_eq!(
            Chunk::new(16_000, 0, vec![]).unwrap_err(),
            AudioError::Channels(0)
        );
        assert_eq!(
            Chunk::new(16_000, 2, vec![1, 2, 3]).unwrap_err(),
            AudioError::Ragged {
                samples: 3,
                channels: 2
            }
        );
        assert!(matches!(
            Chunk::from_le_bytes(16_000, 1, &[0; 3], Instant::now()),
            Err(AudioError::Ragged { .. })
        ));
        assert_eq!(
            Chunk::from_le_bytes(16_000, 1, &[1, 0, 255, 255], Instant::now())
                .unwrap()
                .samples,
            vec![1, -1]
        );
    }

    /// Runs the detector over `audio` frame by frame: (start, end) sample of each utterance.
    fn utterances(p: VadParams, audio: &[i16]) -> Vec<(usize, usize)> {
        let mut v = Vad::new(p);
        let f = v.frame_len();
        let mut out = Vec::new();
        let mut start = None;
        for (i, frame) in audio.chunks_exact(f).enumerate() {
            match v.step(frame) {
                VadStep::Began => start = Some((i + 1) * f),
                VadStep::Ended { .. } => out.push((start.take().unwrap(), (i + 1) * f)),
                _ => {}
            }
        }
        out
    }

    #[test]
    fn tone_bursts_in_noise_are_found_with_the_documented_delays() {
        let p = VadParams::default();
        // Noise 40 dB below the bursts, two 0.5 s bursts.
        let mut state = 7u64;
        let mut noise = |n: usize| -> Vec<i16> {
            (0..n)
                .map(|_| {
                    state = state.wrapping_mul(6364136223846793005).wrapping_add(1);
                    ((state >> 33) as i64 % 200 - 100) as i16
                })
                .collect()
        };
        let mut audio = noise(16_000);
        let burst = tone(16_000, 1, 300.0, 0.3, 0.5);
        audio.extend(burst.iter().zip(noise(burst.len())).map(|(a, b)| a + b));
        audio.extend(noise(16_000));
        audio.extend(burst.iter().zip(noise(burst.len())).map(|(a, b)| a + b));
        audio.extend(noise(16_000));
        let found = utterances(p, &audio);
        assert_eq!(found.len(), 2, "{found:?}");
        // Began after the onset; ended after the hangover.
        let onset = p.onset_ms as usize * 16;
        let hang = p.hangover_ms as usize * 16;
        for (k, (s, e)) in found.iter().enumerate() {
            let (bs, be) = (16_000 + k * 24_000, 24_000 + k * 24_000);
            assert!(s.abs_diff(bs + onset) <= 160, "start {s} vs {}", bs + onset);
            assert!(e.abs_diff(be + hang) <= 160, "end {e} vs {}", be + hang);
        }
        // Nothing in noise alone, however loud it is overall.
        let loud: Vec<i16> = noise(48_000).iter().map(|s| s * 50).collect();
        assert!(utterances(p, &loud).is_empty());
    }

    #[test]
    fn a_long_sound_is_cut_at_the_maximum() {
        let p = VadParams {
            max_ms: 1000,
            ..VadParams::default()
        };
        let mut audio = vec![0i16; 8000];
        audio.extend(tone(16_000, 1, 300.0, 0.3, 3.0));
        let found = utterances(p, &audio);
        assert!(found.len() >= 2, "{found:?}");
        assert_eq!(found[0].1 - found[0].0, 16_000 - p.onset_ms as usize * 16);
    }

    #[test]
    fn the_listeners_parameters_are_checked_naming_the_one_out_of_range() {
        use socialteach_types::params::ParamGuard;
        ListenParams::default().check().unwrap();
        crate::dialogue::ConfirmParams::default().check().unwrap();
        let mut p = ListenParams::default();
        p.vad.min_ms = p.vad.max_ms + 1;
        assert_eq!(p.check().unwrap_err().name, "vad.min_ms");
        let e = ListenParams {
            nbest: 0,
            ..ListenParams::default()
        }
        .check()
        .unwrap_err();
        assert_eq!(e.name, "nbest", "{e}");
        let e = crate::dialogue::ConfirmParams {
            max_questions: 0,
            ..Default::default()
        }
        .check()
        .unwrap_err();
        assert_eq!(e.name, "max_questions", "{e}");
    }
}
