//! Offline recognition with Debian 12's pocketsphinx (0.8+5prealpha, with sphinxbase).
//!
//! The libraries are loaded at run time (`libloading`), so every build has the recogniser and
//! a machine without pocketsphinx gets a clear message naming the packages to install. The
//! prototypes of [`Api`] match `/usr/include/pocketsphinx/pocketsphinx.h`, `ps_search.h` and
//! sphinxbase's `cmd_ln.h` / `logmath.h` / `fe.h` of that release (the `pocketsphinx-sys`
//! crate's are for an older API). This module is the only unsafe code of the project: each call
//! is wrapped once, pointers never escape, and the decoder is freed on drop.
//!
//! [`Recognizer`] listens for the commands of a [`Vocabulary`]; [`Transcriber`] writes down
//! free speech, with pocketsphinx-en-us's language model or any JSGF grammar, and [`testdata`]
//! scores it on the real recordings of Debian's `pocketsphinx-testdata` (word error rate).
#![allow(unsafe_code)]

use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use crate::{Alternative, Hypothesis, Result, SpeechError, Vocabulary};

/// The library files tried, in order: Debian 12's runtime packages `libpocketsphinx3` and
/// `libsphinxbase3` (the development symlinks last).
const POCKETSPHINX_LIBS: [&str; 2] = ["libpocketsphinx.so.3", "libpocketsphinx.so"];
const SPHINXBASE_LIBS: [&str; 2] = ["libsphinxbase.so.3", "libsphinxbase.so"];

/// How to get the recogniser when it is missing.
pub const INSTALL_HINT: &str =
    "install Debian's pocketsphinx: `apt install libpocketsphinx3 pocketsphinx-en-us`";

/// The functions of pocketsphinx and sphinxbase the recogniser calls, looked up once at run
/// time, so that the binary needs pocketsphinx only when it decodes audio.
struct Api {
    ps_args: unsafe extern "C" fn() -> *const c_void,
    cmd_ln_parse_r: unsafe extern "C" fn(
        inout_cmdln: *mut c_void,
        defn: *const c_void,
        argc: i32,
        argv: *mut *mut c_char,
        strict: i32,
    ) -> *mut c_void,
    cmd_ln_free_r: unsafe extern "C" fn(cmdln: *mut c_void) -> c_int,
    ps_init: unsafe extern "C" fn(config: *mut c_void) -> *mut c_void,
    ps_free: unsafe extern "C" fn(ps: *mut c_void) -> c_int,
    ps_set_jsgf_string:
        unsafe extern "C" fn(ps: *mut c_void, name: *const c_char, jsgf: *const c_char) -> c_int,
    ps_set_lm_file:
        unsafe extern "C" fn(ps: *mut c_void, name: *const c_char, path: *const c_char) -> c_int,
    ps_set_search: unsafe extern "C" fn(ps: *mut c_void, name: *const c_char) -> c_int,
    ps_start_utt: unsafe extern "C" fn(ps: *mut c_void) -> c_int,
    ps_process_raw: unsafe extern "C" fn(
        ps: *mut c_void,
        data: *const i16,
        n_samples: usize,
        no_search: c_int,
        full_utt: c_int,
    ) -> c_int,
    ps_end_utt: unsafe extern "C" fn(ps: *mut c_void) -> c_int,
    ps_get_hyp: unsafe extern "C" fn(ps: *mut c_void, out_best_score: *mut i32) -> *const c_char,
    ps_get_prob: unsafe extern "C" fn(ps: *mut c_void) -> i32,
    ps_get_logmath: unsafe extern "C" fn(ps: *mut c_void) -> *mut c_void,
    logmath_exp: unsafe extern "C" fn(lmath: *mut c_void, logb_p: i32) -> f64,
    ps_nbest: unsafe extern "C" fn(ps: *mut c_void) -> *mut c_void,
    ps_nbest_next: unsafe extern "C" fn(nbest: *mut c_void) -> *mut c_void,
    ps_nbest_hyp: unsafe extern "C" fn(nbest: *mut c_void, out_score: *mut i32) -> *const c_char,
    ps_nbest_free: unsafe extern "C" fn(nbest: *mut c_void),
    /// Seeds the front end's dither generator, one for the whole process (sphinxbase's `fe.h`).
    fe_init_dither: unsafe extern "C" fn(seed: i32),
    // The libraries stay loaded for the life of the process (the `Api` is a static), so the
    // function pointers above stay valid.
    _libs: [libloading::Library; 2],
}

fn open_first(names: &[&str]) -> std::result::Result<libloading::Library, String> {
    let mut why = Vec::new();
    for name in names {
        // SAFETY: loading runs the library's initialisers; pocketsphinx's and sphinxbase's
        // only set up their own static tables.
        match unsafe { libloading::Library::new(name) } {
            Ok(lib) => return Ok(lib),
            Err(e) => why.push(e.to_string()),
        }
    }
    Err(why.join("; "))
}

impl Api {
    fn load() -> std::result::Result<Api, String> {
        let sphinxbase = open_first(&SPHINXBASE_LIBS)?;
        let pocketsphinx = open_first(&POCKETSPHINX_LIBS)?;
        macro_rules! sym {
            ($lib:expr, $name:ident) => {
                // SAFETY: the symbol's type is the prototype of Debian 12's headers (see the
                // module docs); the pointer is copied out and used only while the library
                // stays loaded.
                *unsafe { $lib.get(concat!(stringify!($name), "\0").as_bytes()) }
                    .map_err(|e| format!("{}: {e}", stringify!($name)))?
            };
        }
        Ok(Api {
            ps_args: sym!(pocketsphinx, ps_args),
            cmd_ln_parse_r: sym!(sphinxbase, cmd_ln_parse_r),
            cmd_ln_free_r: sym!(sphinxbase, cmd_ln_free_r),
            ps_init: sym!(pocketsphinx, ps_init),
            ps_free: sym!(pocketsphinx, ps_free),
            ps_set_jsgf_string: sym!(pocketsphinx, ps_set_jsgf_string),
            ps_set_lm_file: sym!(pocketsphinx, ps_set_lm_file),
            ps_set_search: sym!(pocketsphinx, ps_set_search),
            ps_start_utt: sym!(pocketsphinx, ps_start_utt),
            ps_process_raw: sym!(pocketsphinx, ps_process_raw),
            ps_end_utt: sym!(pocketsphinx, ps_end_utt),
            ps_get_hyp: sym!(pocketsphinx, ps_get_hyp),
            ps_get_prob: sym!(pocketsphinx, ps_get_prob),
            ps_get_logmath: sym!(pocketsphinx, ps_get_logmath),
            logmath_exp: sym!(sphinxbase, logmath_exp),
            ps_nbest: sym!(pocketsphinx, ps_nbest),
            ps_nbest_next: sym!(pocketsphinx, ps_nbest_next),
            ps_nbest_hyp: sym!(pocketsphinx, ps_nbest_hyp),
            ps_nbest_free: sym!(pocketsphinx, ps_nbest_free),
            fe_init_dither: sym!(sphinxbase, fe_init_dither),
            _libs: [pocketsphinx, sphinxbase],
        })
    }
}

static API: OnceLock<std::result::Result<Api, String>> = OnceLock::new();

fn api() -> Result<&'static Api> {
    API.get_or_init(Api::load)
        .as_ref()
        .map_err(|why| SpeechError::NotInstalled {
            why: why.clone(),
            hint: INSTALL_HINT,
        })
}

/// Whether pocketsphinx's libraries load (not its model files: [`ModelPaths::check`]).
pub fn library_available() -> Result<()> {
    api().map(|_| ())
}

/// Where the acoustic model and the dictionary are (Debian's `pocketsphinx-en-us`; its
/// language model is beside them, [`ModelPaths::language_model`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ModelPaths {
    /// The acoustic model folder (`en-us`).
    pub hmm: PathBuf,
    /// The pronouncing dictionary (`cmudict-en-us.dict`).
    pub dict: PathBuf,
}

impl Default for ModelPaths {
    fn default() -> Self {
        let root = std::env::var_os("SOCIALTEACH_SPHINX_MODEL")
            .map(PathBuf::from)
            .unwrap_or_else(|| PathBuf::from("/usr/share/pocketsphinx/model/en-us"));
        ModelPaths {
            hmm: root.join("en-us"),
            dict: root.join("cmudict-en-us.dict"),
        }
    }
}

impl ModelPaths {
    /// Both present, or an error naming what is missing and the package that has it.
    pub fn check(&self) -> Result<()> {
        for p in [self.hmm.join("mdef"), self.dict.clone()] {
            if !p.exists() {
                return Err(SpeechError::ModelMissing { path: p });
            }
        }
        Ok(())
    }

    /// The en-US trigram language model `pocketsphinx-en-us` ships beside the dictionary
    /// (`en-us.lm.bin`), for [`Transcriber::add_language_model`].
    pub fn language_model(&self) -> PathBuf {
        self.dict.with_file_name("en-us.lm.bin")
    }
}

/// Words of the grammar that the dictionary lacks.
pub fn missing_words(dict: &Path, vocab: &Vocabulary) -> Result<Vec<String>> {
    let text = std::fs::read_to_string(dict).map_err(|source| SpeechError::Io {
        path: dict.to_path_buf(),
        source,
    })?;
    let known: std::collections::HashSet<&str> = text
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .map(|w| w.split('(').next().unwrap_or(w))
        .collect();
    Ok(vocab
        .words()
        .into_iter()
        .filter(|w| !known.contains(w.as_str()))
        .collect())
}

/// Which grammar the decoder listens with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Listen {
    Commands,
    Object,
}

/// One pocketsphinx decoder with the acoustic model and the dictionary of a [`ModelPaths`]
/// (its searches, grammars or a language model, are added by its owner); freed on drop.
struct Decoder {
    api: &'static Api,
    ps: *mut c_void,
    config: *mut c_void,
}

fn cstring(s: &str) -> Result<CString> {
    CString::new(s).map_err(|_| SpeechError::Nul { text: s.into() })
}

fn text(p: *const c_char) -> String {
    if p.is_null() {
        return String::new();
    }
    // SAFETY: pocketsphinx returns a NUL-terminated string it owns, valid until the next
    // decoder call; it is copied at once.
    unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
}

impl Decoder {
    /// The decoder every search of this module runs in: the acoustic model and dictionary of
    /// `paths`, dithered input, the best path through the lattice.
    fn open(api: &'static Api, paths: &ModelPaths) -> Result<Decoder> {
        let args = [
            "-hmm".to_string(),
            paths.hmm.display().to_string(),
            "-dict".to_string(),
            paths.dict.display().to_string(),
            "-logfn".to_string(),
            "/dev/null".to_string(),
            "-bestpath".to_string(),
            "yes".to_string(),
            // Half-bit dither: digital silence (synthesised or gated audio) otherwise skews
            // the cepstral mean normalisation.
            "-dither".to_string(),
            "yes".to_string(),
        ];
        let owned: Vec<CString> = args.iter().map(|a| cstring(a)).collect::<Result<_>>()?;
        let mut argv: Vec<*mut c_char> = owned.iter().map(|c| c.as_ptr() as *mut c_char).collect();
        // SAFETY: argv points at NUL-terminated strings that outlive the call; cmd_ln copies
        // what it keeps. ps_args() is a static table.
        let config = unsafe {
            (api.cmd_ln_parse_r)(
                std::ptr::null_mut(),
                (api.ps_args)(),
                argv.len() as i32,
                argv.as_mut_ptr(),
                1,
            )
        };
        if config.is_null() {
            return Err(SpeechError::Engine(
                "pocketsphinx rejected its configuration".into(),
            ));
        }
        // SAFETY: config is a valid cmd_ln_t from above; ps_init retains it.
        let ps = unsafe { (api.ps_init)(config) };
        if ps.is_null() {
            // SAFETY: config came from cmd_ln_parse_r and is released once.
            unsafe { (api.cmd_ln_free_r)(config) };
            return Err(SpeechError::Engine(format!(
                "pocketsphinx could not load the model in {}",
                paths.hmm.display()
            )));
        }
        Ok(Decoder { api, ps, config })
    }

    /// Adds (or replaces) the JSGF grammar search `name`.
    fn set_jsgf(&mut self, name: &str, grammar: &str) -> Result<()> {
        let c_name = cstring(name)?;
        let grammar = cstring(grammar)?;
        // SAFETY: ps is live; both strings are NUL-terminated and copied by pocketsphinx.
        if unsafe { (self.api.ps_set_jsgf_string)(self.ps, c_name.as_ptr(), grammar.as_ptr()) } != 0
        {
            return Err(SpeechError::Engine(format!(
                "pocketsphinx rejected the JSGF grammar {name:?} (its syntax, or a word the \
                 dictionary lacks)"
            )));
        }
        Ok(())
    }

    /// Makes the search `name` (added before) the one the next utterance is decoded with.
    fn select(&mut self, name: &str) -> Result<()> {
        let c_name = cstring(name)?;
        // SAFETY: ps is live; pocketsphinx only looks the name up.
        if unsafe { (self.api.ps_set_search)(self.ps, c_name.as_ptr()) } != 0 {
            return Err(SpeechError::Engine(format!(
                "pocketsphinx could not switch to the search {name:?}"
            )));
        }
        Ok(())
    }

    /// Decodes one whole utterance (pocketsphinx then normalises over all of it at once) with
    /// the current search, and ends it: the hypothesis and others are read by the caller.
    fn utterance(&mut self, samples: &[i16]) -> Result<()> {
        // SAFETY: ps is live for &mut self.
        if unsafe { (self.api.ps_start_utt)(self.ps) } < 0 {
            return Err(SpeechError::Engine("ps_start_utt failed".into()));
        }
        // SAFETY: ps is live for &mut self; samples is a valid slice for the call.
        if unsafe { (self.api.ps_process_raw)(self.ps, samples.as_ptr(), samples.len(), 0, 1) } < 0
        {
            return Err(SpeechError::Engine("ps_process_raw failed".into()));
        }
        // SAFETY: ps is live for &mut self.
        if unsafe { (self.api.ps_end_utt)(self.ps) } < 0 {
            return Err(SpeechError::Engine("ps_end_utt failed".into()));
        }
        Ok(())
    }

    /// The best word sequence of the last utterance and its path score.
    fn hypothesis(&mut self) -> (String, i32) {
        let mut score = 0i32;
        // SAFETY: ps is live for &mut self; the string is copied by `text`.
        let hyp = text(unsafe { (self.api.ps_get_hyp)(self.ps, &mut score) });
        (hyp, score)
    }
}

impl Drop for Decoder {
    fn drop(&mut self) {
        // SAFETY: both were created in `open` and are released once, decoder first.
        unsafe {
            (self.api.ps_free)(self.ps);
            (self.api.cmd_ln_free_r)(self.config);
        }
    }
}

/// A pocketsphinx decoder with the command grammar of one vocabulary (and an object-only
/// grammar for answers).
pub struct Recognizer {
    dec: Decoder,
    vocab: Vocabulary,
}

impl std::fmt::Debug for Recognizer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recognizer")
            .field("objects", &self.vocab.objects.len())
            .finish()
    }
}

impl Recognizer {
    /// A decoder for the commands of `vocab` (its JSGF grammar), with the models at `paths`;
    /// fails naming what is missing when pocketsphinx or its model is not installed.
    pub fn new(paths: &ModelPaths, vocab: &Vocabulary) -> Result<Self> {
        let api = api()?;
        paths.check()?;
        vocab.check().map_err(|problem| SpeechError::Vocabulary {
            path: None,
            problem,
        })?;
        let missing = missing_words(&paths.dict, vocab)?;
        if !missing.is_empty() {
            return Err(SpeechError::UnknownWords {
                dict: paths.dict.clone(),
                words: missing,
            });
        }
        let mut dec = Decoder::open(api, paths)?;
        for (name, grammar) in [
            ("objects", vocab.jsgf_objects()),
            ("commands", vocab.jsgf()),
        ] {
            dec.set_jsgf(name, &grammar)?;
        }
        let mut r = Recognizer {
            dec,
            vocab: vocab.clone(),
        };
        r.listen_for(Listen::Commands)?;
        Ok(r)
    }

    fn listen_for(&mut self, what: Listen) -> Result<()> {
        self.dec.select(match what {
            Listen::Commands => "commands",
            Listen::Object => "objects",
        })
    }

    /// Decodes an object name said alone (the answer to "which object is it?"); the label,
    /// or `None` when nothing in the vocabulary matched.
    pub fn recognize_object(&mut self, samples: &[i16]) -> Result<Option<String>> {
        self.listen_for(Listen::Object)?;
        let h = self.recognize(samples, 0);
        self.listen_for(Listen::Commands)?;
        Ok(self.vocab.parse_object(&h?.text))
    }

    /// The vocabulary the grammar was made from.
    pub fn vocabulary(&self) -> &Vocabulary {
        &self.vocab
    }

    /// Decodes one utterance of 16 kHz mono samples.
    pub fn recognize(&mut self, samples: &[i16], nbest: usize) -> Result<Hypothesis> {
        // The same audio, the same dither, the same reading (as the Transcriber's).
        // SAFETY: fe_init_dither only seeds sphinxbase's random number generator.
        unsafe { (self.dec.api.fe_init_dither)(DITHER_SEED) };
        self.dec.utterance(samples)?;
        self.finish(nbest)
    }

    /// The ended utterance's best reading and up to `nbest` others.
    fn finish(&mut self, nbest: usize) -> Result<Hypothesis> {
        let (hyp, score) = self.dec.hypothesis();
        let Decoder { api, ps, .. } = self.dec;
        // SAFETY: ps is live for &mut self; the logmath object belongs to the decoder.
        let confidence =
            unsafe { (api.logmath_exp)((api.ps_get_logmath)(ps), (api.ps_get_prob)(ps)) };
        let mut alternatives = Vec::new();
        if nbest > 0 {
            // SAFETY: the n-best iterator is advanced until null (which frees it) or freed
            // when we stop early; the strings are copied by `text`.
            unsafe {
                let mut it = (api.ps_nbest)(ps);
                while !it.is_null() {
                    it = (api.ps_nbest_next)(it);
                    if it.is_null() {
                        break;
                    }
                    let mut s = 0i32;
                    let t = text((api.ps_nbest_hyp)(it, &mut s));
                    if !t.is_empty() && !alternatives.iter().any(|a: &Alternative| a.text == t) {
                        alternatives.push(Alternative {
                            command: self.vocab.parse(&t),
                            text: t,
                            score: s,
                        });
                    }
                    if alternatives.len() >= nbest {
                        (api.ps_nbest_free)(it);
                        break;
                    }
                }
            }
        }
        let command = self.vocab.parse(&hyp);
        let margin = alternatives.first().and_then(|top| {
            alternatives
                .iter()
                .find(|a| a.command != command)
                .map(|a| top.score - a.score)
        });
        Ok(Hypothesis {
            margin,
            command,
            text: hyp,
            score,
            confidence: if confidence.is_finite() {
                confidence
            } else {
                0.0
            },
            alternatives,
        })
    }
}

/// The dither generator's seed at the start of every [`Transcriber`] utterance: the same audio
/// then gets the same dither, so a transcript depends neither on the clock (sphinxbase's
/// default seed) nor on what was decoded before.
const DITHER_SEED: i32 = 1;

/// A pocketsphinx decoder that writes down what was said, under named searches: the en-US
/// language model ([`ModelPaths::language_model`]) or any JSGF grammar. It has the
/// [`Recognizer`]'s acoustic model, dictionary and front end, and knows no commands; the word
/// error rates of [`testdata`] are measured with it.
pub struct Transcriber {
    dec: Decoder,
    searches: Vec<String>,
}

impl std::fmt::Debug for Transcriber {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Transcriber")
            .field("searches", &self.searches)
            .finish()
    }
}

impl Transcriber {
    /// A decoder with the models at `paths` and no search yet; fails naming what is missing
    /// when pocketsphinx or its model is not installed.
    pub fn new(paths: &ModelPaths) -> Result<Self> {
        let api = api()?;
        paths.check()?;
        Ok(Transcriber {
            dec: Decoder::open(api, paths)?,
            searches: Vec::new(),
        })
    }

    /// Adds the search `name`: the statistical language model in `lm` (an ARPA or binary
    /// file, such as [`ModelPaths::language_model`]).
    pub fn add_language_model(&mut self, name: &str, lm: &Path) -> Result<()> {
        self.check_new(name)?;
        if !lm.exists() {
            return Err(SpeechError::ModelMissing {
                path: lm.to_path_buf(),
            });
        }
        let c_name = cstring(name)?;
        let c_path = cstring(&lm.display().to_string())?;
        // SAFETY: ps is live; both strings are NUL-terminated and copied by pocketsphinx,
        // which reads the file during the call.
        if unsafe { (self.dec.api.ps_set_lm_file)(self.dec.ps, c_name.as_ptr(), c_path.as_ptr()) }
            != 0
        {
            return Err(SpeechError::Engine(format!(
                "pocketsphinx could not load the language model {}",
                lm.display()
            )));
        }
        self.searches.push(name.to_string());
        Ok(())
    }

    /// Adds the search `name`: a JSGF grammar (its public rules are what can be said).
    pub fn add_grammar(&mut self, name: &str, jsgf: &str) -> Result<()> {
        self.check_new(name)?;
        self.dec.set_jsgf(name, jsgf)?;
        self.searches.push(name.to_string());
        Ok(())
    }

    /// Names are unique: pocketsphinx frees a search replaced under its name, and the decoder
    /// may still point at it.
    fn check_new(&self, name: &str) -> Result<()> {
        if self.searches.iter().any(|s| s == name) {
            return Err(SpeechError::Engine(format!(
                "a search named {name:?} was already added"
            )));
        }
        Ok(())
    }

    /// The searches added, in order.
    pub fn searches(&self) -> &[String] {
        &self.searches
    }

    /// Decodes one utterance of 16 kHz mono samples with the search `name`: the words heard
    /// ("" when nothing fitted).
    pub fn transcribe(&mut self, name: &str, samples: &[i16]) -> Result<String> {
        if !self.searches.iter().any(|s| s == name) {
            return Err(SpeechError::Engine(format!("no search named {name:?}")));
        }
        self.dec.select(name)?;
        // SAFETY: fe_init_dither only seeds sphinxbase's random number generator.
        unsafe { (self.dec.api.fe_init_dither)(DITHER_SEED) };
        self.dec.utterance(samples)?;
        Ok(self.dec.hypothesis().0)
    }
}

impl crate::listen::Decoder for Recognizer {
    fn decode(&mut self, utterance: &[i16], nbest: usize) -> Result<Hypothesis> {
        self.recognize(utterance, nbest)
    }
}

pub mod testdata {
    //! Real recordings with their transcripts, from Debian's `pocketsphinx-testdata`
    //! (0.8+5prealpha+1-15, BSD-2, the source package of `libpocketsphinx3`), and the word
    //! error rate of the [`Transcriber`] on them: under the en-US language model, under a
    //! grammar of each set's sentences, and under a loop over each set's words.
    //!
    //! Four sets: `goforward.raw` ("go forward ten meters"), the TIDIGITS-named
    //! `tidigits/dhd.2934z.raw` (five digits), five card names in `cards/` and five read
    //! sentences of a LibriVox "Sense and Sensibility" in `librivox/`. The raw files are
    //! headerless 16 kHz 16-bit little-endian mono, the WAV files 16 kHz mono.

    use std::path::{Path, PathBuf};
    use std::time::Instant;

    use super::{ModelPaths, Transcriber};
    use crate::{wav, Result, SpeechError};

    /// The Debian package with the recordings.
    pub const PACKAGE: &str = "pocketsphinx-testdata";

    /// How to get the recordings when they are missing.
    pub const INSTALL_HINT: &str =
        "install Debian's pocketsphinx-testdata: `apt install pocketsphinx-testdata`";

    /// Where the package puts them, or `SOCIALTEACH_SPHINX_TESTDATA`.
    pub fn default_root() -> PathBuf {
        std::env::var_os("SOCIALTEACH_SPHINX_TESTDATA")
            .map(PathBuf::from)
            .unwrap_or_else(|| PathBuf::from("/usr/share/pocketsphinx/test/data"))
    }

    /// One recording and what was said.
    #[derive(Clone, Debug, PartialEq, Eq)]
    pub struct Recording {
        /// Its name in the set (the transcript's utterance id, or the file's stem).
        pub id: String,
        /// The audio file.
        pub path: PathBuf,
        /// The words said, lower case, as the package transcribes them.
        pub reference: String,
    }

    /// Recordings of one kind, with the words of their task.
    #[derive(Clone, Debug, PartialEq, Eq)]
    pub struct Set {
        /// Short name (`goforward`, `tidigits`, `cards`, `librivox`).
        pub name: &'static str,
        /// What it is.
        pub about: &'static str,
        /// The recordings, in the package's order.
        pub recordings: Vec<Recording>,
        /// The words the set's word-loop grammar loops over: the task's vocabulary where the
        /// package has a grammar for it (`goforward.gram`, `cards.gram`) or the task is
        /// digits, else the words of the transcripts.
        pub vocabulary: Vec<String>,
    }

    /// The words of `goforward.gram`.
    const GOFORWARD_WORDS: &str =
        "go forward backward one two three four five six seven eight nine ten meter meters";
    /// The TIDIGITS vocabulary ("oh" and "zero" both for 0).
    const DIGIT_WORDS: &str = "zero oh one two three four five six seven eight nine";
    /// The words of `cards/cards.gram`.
    const CARD_WORDS: &str = "ace two three four five six seven eight nine ten jack queen \
                              king lady of clubs hearts diamonds spades";

    fn words(s: &str) -> Vec<String> {
        s.split_whitespace().map(str::to_string).collect()
    }

    fn missing(path: &Path) -> SpeechError {
        SpeechError::Io {
            path: path.to_path_buf(),
            source: std::io::Error::new(
                std::io::ErrorKind::NotFound,
                format!("not found; {INSTALL_HINT}"),
            ),
        }
    }

    /// The lines `<s> words </s> (id)` of a Sphinx transcription file, as (id, words).
    fn transcription(path: &Path) -> Result<Vec<(String, String)>> {
        if !path.exists() {
            return Err(missing(path));
        }
        let text = std::fs::read_to_string(path).map_err(|source| SpeechError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let bad = |line: &str| {
            SpeechError::Engine(format!(
                "{}: not a transcription line: {line:?}",
                path.display()
            ))
        };
        let mut out = Vec::new();
        for line in text.lines().filter(|l| !l.trim().is_empty()) {
            let (said, id) = line.rsplit_once('(').ok_or_else(|| bad(line))?;
            let id = id.trim().strip_suffix(')').ok_or_else(|| bad(line))?;
            let said: Vec<&str> = said
                .split_whitespace()
                .filter(|w| *w != "<s>" && *w != "</s>")
                .collect();
            out.push((id.to_string(), said.join(" ").to_lowercase()));
        }
        Ok(out)
    }

    /// The digits a TIDIGITS file name spells (`2934z`: "two nine three four zero"; `o` is
    /// "oh", `z` "zero").
    pub fn tidigits_words(name: &str) -> Option<String> {
        const DIGITS: [&str; 10] = [
            "zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine",
        ];
        name.chars()
            .map(|c| match c {
                'z' => Some("zero"),
                'o' => Some("oh"),
                _ => c.to_digit(10).map(|d| DIGITS[d as usize]),
            })
            .collect::<Option<Vec<_>>>()
            .map(|w| w.join(" "))
    }

    /// The four sets under `root` (the package's data folder); an error names the first file
    /// missing.
    pub fn sets(root: &Path) -> Result<Vec<Set>> {
        if !root.is_dir() {
            return Err(missing(root));
        }
        let file = |rel: &str| {
            let p = root.join(rel);
            if p.exists() {
                Ok(p)
            } else {
                Err(missing(&p))
            }
        };
        let listed = |dir: &str| -> Result<Vec<Recording>> {
            transcription(&root.join(dir).join(if dir == "cards" {
                "cards.transcription"
            } else {
                "transcription"
            }))?
            .into_iter()
            .map(|(id, reference)| {
                Ok(Recording {
                    path: file(&format!("{dir}/{id}.wav"))?,
                    id,
                    reference,
                })
            })
            .collect()
        };
        let digits = "2934z";
        let cards = listed("cards")?;
        let librivox = listed("librivox")?;
        let mut librivox_words: Vec<String> =
            librivox.iter().flat_map(|r| words(&r.reference)).collect();
        librivox_words.sort();
        librivox_words.dedup();
        Ok(vec![
            Set {
                name: "goforward",
                about: "a command to a robot (the transcript is goforward.gram's first rule, \
                        which the package's tests decode it to)",
                recordings: vec![Recording {
                    id: "goforward".into(),
                    path: file("goforward.raw")?,
                    reference: "go forward ten meters".into(),
                }],
                vocabulary: words(GOFORWARD_WORDS),
            },
            Set {
                name: "tidigits",
                about: "connected digits (the transcript is the TIDIGITS file name)",
                recordings: vec![Recording {
                    id: format!("dhd.{digits}"),
                    path: file(&format!("tidigits/dhd.{digits}.raw"))?,
                    reference: tidigits_words(digits).unwrap_or_default(),
                }],
                vocabulary: words(DIGIT_WORDS),
            },
            Set {
                name: "cards",
                about: "playing-card names (cards.transcription)",
                recordings: cards,
                vocabulary: words(CARD_WORDS),
            },
            Set {
                name: "librivox",
                about: "one reader, read sentences of Sense and Sensibility, chapter 1 \
                        (librivox/transcription)",
                recordings: librivox,
                vocabulary: librivox_words,
            },
        ])
    }

    /// The samples of every recording but the long read sentences (librivox): the short
    /// utterances the voice-activity measure uses (`listen::noise`).
    pub fn short_recordings(sets: &[Set]) -> Result<Vec<Vec<i16>>> {
        sets.iter()
            .filter(|s| s.name != "librivox")
            .flat_map(|s| s.recordings.iter())
            .map(|r| read_samples(&r.path))
            .collect()
    }

    /// A recording's samples: headerless 16 kHz 16-bit little-endian mono (`.raw`) or WAV.
    pub fn read_samples(path: &Path) -> Result<Vec<i16>> {
        if path.extension().is_some_and(|e| e == "raw") {
            let bytes = std::fs::read(path).map_err(|source| SpeechError::Io {
                path: path.to_path_buf(),
                source,
            })?;
            if bytes.len() < 2 {
                return Err(SpeechError::NoSamples {
                    path: path.to_path_buf(),
                });
            }
            Ok(bytes
                .chunks_exact(2)
                .map(|b| i16::from_le_bytes([b[0], b[1]]))
                .collect())
        } else {
            wav::read(path)
        }
    }

    /// Word errors of `hypothesis` against `reference`: substitutions, deletions and
    /// insertions, the fewest that turn one word sequence into the other (Levenshtein over
    /// words split at white space; case and spelling count as they are).
    pub fn word_errors(reference: &str, hypothesis: &str) -> usize {
        let r: Vec<&str> = reference.split_whitespace().collect();
        let h: Vec<&str> = hypothesis.split_whitespace().collect();
        // prev[j]: the distance between the reference so far and the first j hypothesis words.
        let mut prev: Vec<usize> = (0..=h.len()).collect();
        for (i, rw) in r.iter().enumerate() {
            let mut row = Vec::with_capacity(h.len() + 1);
            row.push(i + 1);
            for (j, hw) in h.iter().enumerate() {
                let substitute = prev[j] + usize::from(rw != hw);
                row.push(substitute.min(prev[j + 1] + 1).min(row[j] + 1));
            }
            prev = row;
        }
        prev[h.len()]
    }

    /// Word error rate: the errors over the reference's word count (0 for an empty reference
    /// and hypothesis).
    pub fn word_error_rate(reference: &str, hypothesis: &str) -> f64 {
        let n = reference.split_whitespace().count();
        let e = word_errors(reference, hypothesis);
        if n == 0 {
            return if e == 0 { 0.0 } else { f64::INFINITY };
        }
        e as f64 / n as f64
    }

    /// A JSGF grammar whose one public rule is any one of `sentences`.
    pub fn sentence_grammar(sentences: &[&str]) -> String {
        let alternatives: Vec<&str> = sentences.iter().map(|s| s.trim()).collect();
        format!(
            "#JSGF V1.0;\ngrammar sentences;\npublic <sentence> = {};\n",
            alternatives.join(" | ")
        )
    }

    /// A JSGF grammar of one or more words of `vocabulary`, in any order.
    pub fn word_loop_grammar(vocabulary: &[String]) -> String {
        format!(
            "#JSGF V1.0;\ngrammar words;\npublic <words> = ( {} )+;\n",
            vocabulary.join(" | ")
        )
    }

    /// What a recording is decoded with.
    #[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
    pub enum Search {
        /// pocketsphinx-en-us's trigram language model (`en-us.lm.bin`), any English.
        LanguageModel,
        /// Any one of the set's transcripts ([`sentence_grammar`]).
        Sentences,
        /// Any sequence of the set's words ([`word_loop_grammar`] of [`Set::vocabulary`]).
        WordLoop,
    }

    impl Search {
        /// All three, in the order they are reported.
        pub const ALL: [Search; 3] = [Search::LanguageModel, Search::Sentences, Search::WordLoop];

        /// Short name for tables.
        pub fn label(self) -> &'static str {
            match self {
                Search::LanguageModel => "language model",
                Search::Sentences => "sentences",
                Search::WordLoop => "word loop",
            }
        }
    }

    /// One recording decoded with one search.
    #[derive(Clone, Debug, PartialEq)]
    pub struct Decoded {
        /// The search.
        pub search: Search,
        /// The words heard.
        pub hypothesis: String,
        /// Word errors against the reference ([`word_errors`]).
        pub errors: usize,
        /// Decoding time, the median over the runs, milliseconds.
        pub ms: f64,
    }

    /// One recording's results.
    #[derive(Clone, Debug, PartialEq)]
    pub struct Scored {
        /// The recording.
        pub recording: Recording,
        /// Its length, seconds.
        pub seconds: f64,
        /// Words in its reference.
        pub words: usize,
        /// One per [`Search::ALL`], in that order.
        pub decoded: Vec<Decoded>,
    }

    impl Scored {
        /// The result of `search`.
        pub fn get(&self, search: Search) -> Option<&Decoded> {
            self.decoded.iter().find(|d| d.search == search)
        }
    }

    /// One set's results.
    #[derive(Clone, Debug, PartialEq)]
    pub struct SetResult {
        /// The set.
        pub set: Set,
        /// Its recordings' results, in order.
        pub scored: Vec<Scored>,
    }

    impl SetResult {
        /// Reference words of the set.
        pub fn words(&self) -> usize {
            self.scored.iter().map(|s| s.words).sum()
        }

        /// Word errors of the set under `search`.
        pub fn errors(&self, search: Search) -> usize {
            self.scored
                .iter()
                .filter_map(|s| s.get(search))
                .map(|d| d.errors)
                .sum()
        }

        /// Seconds of audio in the set.
        pub fn seconds(&self) -> f64 {
            self.scored.iter().map(|s| s.seconds).sum()
        }

        /// Decoding time of the set under `search`, milliseconds (sum of the medians).
        pub fn ms(&self, search: Search) -> f64 {
            self.scored
                .iter()
                .filter_map(|s| s.get(search))
                .map(|d| d.ms)
                .sum()
        }
    }

    /// Decodes every recording of `sets` with every [`Search`], `runs` times each (the
    /// transcript is the same every run: the dither is reseeded), with one [`Transcriber`] of
    /// the models at `paths`.
    pub fn evaluate(paths: &ModelPaths, sets: &[Set], runs: usize) -> Result<Vec<SetResult>> {
        let runs = runs.max(1);
        let mut t = Transcriber::new(paths)?;
        t.add_language_model("lm", &paths.language_model())?;
        let mut out = Vec::new();
        for set in sets {
            let sentences: Vec<&str> = set
                .recordings
                .iter()
                .map(|r| r.reference.as_str())
                .collect();
            let sentences_name = format!("{}/sentences", set.name);
            let loop_name = format!("{}/words", set.name);
            t.add_grammar(&sentences_name, &sentence_grammar(&sentences))?;
            t.add_grammar(&loop_name, &word_loop_grammar(&set.vocabulary))?;
            let mut scored = Vec::new();
            for rec in &set.recordings {
                let samples = read_samples(&rec.path)?;
                let mut decoded = Vec::new();
                for search in Search::ALL {
                    let name = match search {
                        Search::LanguageModel => "lm",
                        Search::Sentences => &sentences_name,
                        Search::WordLoop => &loop_name,
                    };
                    let mut times = Vec::with_capacity(runs);
                    let mut hypothesis = String::new();
                    for _ in 0..runs {
                        let clock = Instant::now();
                        hypothesis = t.transcribe(name, &samples)?;
                        times.push(clock.elapsed().as_secs_f64() * 1e3);
                    }
                    times.sort_by(f64::total_cmp);
                    decoded.push(Decoded {
                        search,
                        errors: word_errors(&rec.reference, &hypothesis),
                        hypothesis,
                        ms: times[times.len() / 2],
                    });
                }
                scored.push(Scored {
                    seconds: samples.len() as f64 / f64::from(wav::RATE),
                    words: rec.reference.split_whitespace().count(),
                    recording: rec.clone(),
                    decoded,
                });
            }
            out.push(SetResult {
                set: set.clone(),
                scored,
            });
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::testdata::*;

    #[test]
    fn word_errors_count_substitutions_deletions_and_insertions() {
        assert_eq!(
            word_errors("go forward ten meters", "go forward ten meters"),
            0
        );
        assert_eq!(
            word_errors("go forward ten meters", "go forward two meters"),
            1
        );
        assert_eq!(word_errors("go forward ten meters", "go ten meters"), 1);
        assert_eq!(
            word_errors("go forward ten meters", "go go forward ten meters"),
            1
        );
        assert_eq!(word_errors("ten of clubs", "i've been up close"), 4);
        assert_eq!(word_errors("ten of clubs", ""), 3);
        assert_eq!(word_errors("", "five"), 1);
        assert_eq!(word_errors("a b c d", "b c d e"), 2);
        assert!((word_error_rate("five five", "five") - 0.5).abs() < 1e-12);
        assert_eq!(word_error_rate("", ""), 0.0);
    }

    #[test]
    fn digits_are_spelled_from_tidigits_names() {
        assert_eq!(
            tidigits_words("2934z").as_deref(),
            Some("two nine three four zero")
        );
        assert_eq!(tidigits_words("o1").as_deref(), Some("oh one"));
        assert_eq!(tidigits_words("2x"), None);
    }

    #[test]
    fn grammars_are_jsgf() {
        let g = sentence_grammar(&["ten of clubs", "five five"]);
        assert!(g.starts_with("#JSGF V1.0;"));
        assert!(g.contains("public <sentence> = ten of clubs | five five;"));
        let g = word_loop_grammar(&["five".into(), "of".into()]);
        assert!(g.contains("public <words> = ( five | of )+;"));
    }
}
