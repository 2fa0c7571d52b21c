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
//! free speech, with pocketsphinx-en-us's language model or any JSGF grammar.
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
/// [`Recognizer`]'s acoustic model, dictionary and front end, and knows no commands.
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
