//! The loop's own ears: a [`Listener`] on the audio a transport delivers (YARP `Sound` on
//! `audio:i`, a ROS 2 audio topic, the sound card), beside the recognised text that comes on
//! the speech input. [`Hearing`] is the loop's speech [`Source`]: it hands on the text first,
//! then what the listener heard; while the robot speaks it is deaf (no barge-in on itself).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use serde::Serialize;
use socialteach_speech::listen::{AudioIn, Chunk, ListenParams, Listener};
use socialteach_speech::mic::Mic;
use socialteach_speech::sphinx::{ModelPaths, Recognizer};
use socialteach_speech::Vocabulary;

use super::transport::{Msg, Source};
use crate::Result;

/// How the loop hears.
#[derive(Clone, Debug, Serialize)]
pub struct HearingParams {
    /// Voice activity and the n-best list.
    pub listen: ListenParams,
    /// The words the grammar is made of (objects and names).
    #[serde(skip)]
    pub vocabulary: Vocabulary,
    /// A reading is taken without asking back when it beats every reading that means
    /// something else by at least this margin (pocketsphinx log units; as `socialteach speech`).
    pub min_margin: i32,
    /// Deaf while the robot speaks: this long per word it says, seconds ...
    pub mute_per_word_s: f64,
    /// ... plus this (the speech output's start-up and the room's echo), seconds.
    pub mute_margin_s: f64,
    /// A sound card's capture device to hear as well (ALSA's name: `default`, `plughw:1`;
    /// `socialteach run --list-mics`).
    pub microphone: Option<String>,
}

impl Default for HearingParams {
    fn default() -> Self {
        Self {
            listen: ListenParams::default(),
            vocabulary: Vocabulary::default(),
            min_margin: socialteach_speech::dialogue::ConfirmParams::default().min_margin,
            // iSpeak and espeak-ng speak about 160 words a minute.
            mute_per_word_s: 0.4,
            mute_margin_s: 0.5,
            microphone: None,
        }
    }
}

impl socialteach_types::params::ParamGuard for HearingParams {
    type Checked = HearingParams;

    fn check(&self) -> std::result::Result<HearingParams, socialteach_types::params::ParamError> {
        use socialteach_types::params::non_negative;
        self.listen.check()?;
        non_negative("mute_per_word_s", self.mute_per_word_s)?;
        non_negative("mute_margin_s", self.mute_margin_s)?;
        Ok(self.clone())
    }
}

impl HearingParams {
    /// How long the robot is deaf after it starts to say `text`.
    pub fn mute_for(&self, text: &str) -> Duration {
        let words = text.split_whitespace().count() as f64;
        Duration::from_secs_f64((self.mute_margin_s + words * self.mute_per_word_s).max(0.0))
    }
}

/// The speech source with a listener beside it.
pub struct Hearing {
    text: Box<dyn Source>,
    listener: Listener,
    params: HearingParams,
    feeders: Vec<(Arc<AtomicBool>, JoinHandle<()>)>,
}

impl std::fmt::Debug for Hearing {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Hearing")
            .field("listener", &self.listener)
            .finish()
    }
}

impl Hearing {
    /// Starts listening (pocketsphinx loads on the listener's thread; where it is missing the
    /// loop logs why, once, and goes on with the text input), and with
    /// [`HearingParams::microphone`] opens the sound card (an error names the device).
    pub fn start(text: Box<dyn Source>, params: HearingParams) -> Result<Hearing> {
        let vocab = params.vocabulary.clone();
        let listener = Listener::start(params.listen, move || {
            Recognizer::new(&ModelPaths::default(), &vocab)
        });
        let mut h = Hearing {
            text,
            listener,
            params,
            feeders: Vec::new(),
        };
        if let Some(name) = h.params.microphone.clone() {
            // 16 kHz mono, the recogniser's: ALSA's plug layer converts from the card's own.
            let mut mic = Mic::open(&name, socialteach_speech::listen::RATE, 1)?;
            h.feed_with("microphone", move |input, stop| {
                // 50 ms reads: short waits, and the stop flag is seen within one.
                let mut buf = vec![0i16; 800];
                while !stop.load(Ordering::Relaxed) && !input.stopped() {
                    match mic.read(&mut buf) {
                        Ok(0) => {}
                        Ok(n) => match Chunk::new(mic.rate, 1, buf[..n].to_vec()) {
                            Ok(c) => {
                                input.push(c);
                            }
                            Err(e) => input.refuse(format!("microphone {}: {e}", mic.name)),
                        },
                        Err(e) => {
                            input.refuse(e.to_string());
                            return;
                        }
                    }
                }
            })?;
        }
        Ok(h)
    }

    /// Where a transport pushes its audio.
    pub fn input(&self) -> AudioIn {
        self.listener.input()
    }

    /// Runs `feed` on a thread of its own until the loop ends: it reads the transport's audio
    /// and pushes it to `input`, and returns when `stop` is set or the listener is gone.
    pub fn feed_with(
        &mut self,
        name: &str,
        feed: impl FnOnce(AudioIn, Arc<AtomicBool>) + Send + 'static,
    ) -> Result<()> {
        let stop = Arc::new(AtomicBool::new(false));
        let (input, s) = (self.input(), stop.clone());
        let handle = std::thread::Builder::new()
            .name(name.into())
            .spawn(move || feed(input, s))
            .map_err(|source| crate::PipelineError::Thread {
                name: name.into(),
                source,
            })?;
        self.feeders.push((stop, handle));
        Ok(())
    }

    /// What the loop's hearing is set to.
    pub fn params(&self) -> &HearingParams {
        &self.params
    }
}

impl Source for Hearing {
    fn read(&self, timeout: Duration) -> Result<Option<Msg>> {
        if let Some(m) = self.text.read(Duration::ZERO)? {
            return Ok(Some(m));
        }
        if let Some(h) = self.listener.try_next() {
            return Ok(Some(Msg::Heard(Box::new(h))));
        }
        Ok(self
            .listener
            .next_timeout(timeout)
            .map(|h| Msg::Heard(Box::new(h))))
    }
    fn connected(&self) -> bool {
        self.text.connected()
    }
    fn counts(&self) -> (u64, u64) {
        self.text.counts()
    }
    fn robot_speaks(&self, text: &str) {
        self.listener.mute_for(self.params.mute_for(text));
    }
}

impl Drop for Hearing {
    fn drop(&mut self) {
        for (stop, _) in &self.feeders {
            stop.store(true, Ordering::Relaxed);
        }
        for (_, h) in self.feeders.drain(..) {
            let _ = h.join();
        }
    }
}
