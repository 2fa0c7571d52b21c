//! Offline recognition with Debian 12's pocketsphinx (0.8+5prealpha, with sphinxbase).
//!
//! The `extern "C"` block below matches `/usr/include/pocketsphinx/pocketsphinx.h`,
//! `ps_search.h` and sphinxbase's `cmd_ln.h` / `logmath.h` of that release (the
//! `pocketsphinx-sys` crate's prototypes are for an older API). This module is the only
//! unsafe code of the project: each call is wrapped once, pointers never escape, and the
//! decoder is freed on drop.
#![allow(unsafe_code)]

use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::path::{Path, PathBuf};

use crate::{Alternative, Hypothesis, Result, SpeechError, Vocabulary};

#[link(name = "pocketsphinx")]
#[link(name = "sphinxbase")]
extern "C" {
    fn ps_args() -> *const c_void;
    fn cmd_ln_parse_r(
        inout_cmdln: *mut c_void,
        defn: *const c_void,
        argc: i32,
        argv: *mut *mut c_char,
        strict: i32,
    ) -> *mut c_void;
    fn cmd_ln_free_r(cmdln: *mut c_void) -> c_int;
    fn ps_init(config: *mut c_void) -> *mut c_void;
    fn ps_free(ps: *mut c_void) -> c_int;
    fn ps_set_jsgf_string(ps: *mut c_void, name: *const c_char, jsgf: *const c_char) -> c_int;
    fn ps_set_search(ps: *mut c_void, name: *const c_char) -> c_int;
    fn ps_start_utt(ps: *mut c_void) -> c_int;
    fn ps_process_raw(
        ps: *mut c_void,
        data: *const i16,
        n_samples: usize,
        no_search: c_int,
        full_utt: c_int,
    ) -> c_int;
    fn ps_end_utt(ps: *mut c_void) -> c_int;
    fn ps_get_hyp(ps: *mut c_void, out_best_score: *mut i32) -> *const c_char;
    fn ps_get_prob(ps: *mut c_void) -> i32;
    fn ps_get_logmath(ps: *mut c_void) -> *mut c_void;
    fn logmath_exp(lmath: *mut c_void, logb_p: i32) -> f64;
    fn ps_nbest(ps: *mut c_void) -> *mut c_void;
    fn ps_nbest_next(nbest: *mut c_void) -> *mut c_void;
    fn ps_nbest_hyp(nbest: *mut c_void, out_score: *mut i32) -> *const c_char;
    fn ps_nbest_free(nbest: *mut c_void);
}

/// Where the acoustic model and the dictionary are (Debian's `pocketsphinx-en-us`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ModelPaths {
    pub hmm: PathBuf,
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
                return Err(SpeechError::Missing(format!(
                    "{} is missing: install Debian's pocketsphinx-en-us (or set SOCIALTEACH_SPHINX_MODEL)",
                    p.display()
                )));
            }
        }
        Ok(())
    }
}

/// Words of the grammar that the dictionary lacks.
pub fn missing_words(dict: &Path, vocab: &Vocabulary) -> Result<Vec<String>> {
    let text = std::fs::read_to_string(dict)
        .map_err(|e| SpeechError::Missing(format!("{}: {e}", dict.display())))?;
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

/// A pocketsphinx decoder with the command grammar of one vocabulary (and an object-only
/// grammar for answers).
pub struct Recognizer {
    ps: *mut c_void,
    config: *mut c_void,
    vocab: Vocabulary,
}

impl std::fmt::Debug for Recognizer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recognizer")
            .field("objects", &self.vocab.objects.len())
            .finish()
    }
}

fn cstring(s: &str) -> Result<CString> {
    CString::new(s).map_err(|_| SpeechError::Input(format!("{s:?} holds a NUL byte")))
}

fn text(p: *const c_char) -> String {
    if p.is_null() {
        return String::new();
    }
    // SAFETY: pocketsphinx returns a NUL-terminated string it owns, valid until the next
    // decoder call; it is copied at once.
    unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
}

impl Recognizer {
    pub fn new(paths: &ModelPaths, vocab: &Vocabulary) -> Result<Self> {
        paths.check()?;
        vocab.check().map_err(SpeechError::Input)?;
        let missing = missing_words(&paths.dict, vocab)?;
        if !missing.is_empty() {
            return Err(SpeechError::Input(format!(
                "the pronunciation dictionary {} lacks {}; choose other words",
                paths.dict.display(),
                missing.join(", ")
            )));
        }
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
            cmd_ln_parse_r(
                std::ptr::null_mut(),
                ps_args(),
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
        let ps = unsafe { ps_init(config) };
        if ps.is_null() {
            // SAFETY: config came from cmd_ln_parse_r and is released once.
            unsafe { cmd_ln_free_r(config) };
            return Err(SpeechError::Engine(format!(
                "pocketsphinx could not load the model in {}",
                paths.hmm.display()
            )));
        }
        let r = Recognizer {
            ps,
            config,
            vocab: vocab.clone(),
        };
        for (name, grammar) in [
            ("objects", vocab.jsgf_objects()),
            ("commands", vocab.jsgf()),
        ] {
            let name = cstring(name)?;
            let grammar = cstring(&grammar)?;
            // SAFETY: ps is live; both strings are NUL-terminated and copied by pocketsphinx.
            if unsafe { ps_set_jsgf_string(r.ps, name.as_ptr(), grammar.as_ptr()) } != 0 {
                return Err(SpeechError::Engine(
                    "pocketsphinx rejected a JSGF grammar".into(),
                ));
            }
        }
        let mut r = r;
        r.listen_for(Listen::Commands)?;
        Ok(r)
    }

    fn listen_for(&mut self, what: Listen) -> Result<()> {
        let name = cstring(match what {
            Listen::Commands => "commands",
            Listen::Object => "objects",
        })?;
        // SAFETY: ps is live; the search was added in `new`.
        if unsafe { ps_set_search(self.ps, name.as_ptr()) } != 0 {
            return Err(SpeechError::Engine(
                "pocketsphinx could not switch grammars".into(),
            ));
        }
        Ok(())
    }

    /// Decodes an object name said alone (the answer to "which object is it?"); the label,
    /// or `None` when nothing in the vocabulary matched.
    pub fn recognize_object(&mut self, samples: &[i16]) -> Result<Option<String>> {
        self.listen_for(Listen::Object)?;
        let h = self.recognize(samples, 0);
        self.listen_for(Listen::Commands)?;
        Ok(self.vocab.parse_object(&h?.text))
    }

    pub fn vocabulary(&self) -> &Vocabulary {
        &self.vocab
    }

    /// Decodes one utterance of 16 kHz mono samples.
    pub fn recognize(&mut self, samples: &[i16], nbest: usize) -> Result<Hypothesis> {
        // SAFETY: ps is live for &mut self; samples is a valid slice for the call.
        unsafe {
            if ps_start_utt(self.ps) < 0 {
                return Err(SpeechError::Engine("ps_start_utt failed".into()));
            }
            if ps_process_raw(self.ps, samples.as_ptr(), samples.len(), 0, 1) < 0 {
                return Err(SpeechError::Engine("ps_process_raw failed".into()));
            }
            if ps_end_utt(self.ps) < 0 {
                return Err(SpeechError::Engine("ps_end_utt failed".into()));
            }
        }
        let mut score = 0i32;
        // SAFETY: as above; the strings are copied by `text`.
        let hyp = text(unsafe { ps_get_hyp(self.ps, &mut score) });
        // SAFETY: the logmath object belongs to the decoder.
        let confidence = unsafe { logmath_exp(ps_get_logmath(self.ps), ps_get_prob(self.ps)) };
        let mut alternatives = Vec::new();
        if nbest > 0 {
            // SAFETY: the n-best iterator is advanced until null (which frees it) or freed
            // when we stop early.
            unsafe {
                let mut it = ps_nbest(self.ps);
                while !it.is_null() {
                    it = ps_nbest_next(it);
                    if it.is_null() {
                        break;
                    }
                    let mut s = 0i32;
                    let t = text(ps_nbest_hyp(it, &mut s));
                    if !t.is_empty() && !alternatives.iter().any(|a: &Alternative| a.text == t) {
                        alternatives.push(Alternative {
                            command: self.vocab.parse(&t),
                            text: t,
                            score: s,
                        });
                    }
                    if alternatives.len() >= nbest {
                        ps_nbest_free(it);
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

impl Drop for Recognizer {
    fn drop(&mut self) {
        // SAFETY: both were created in `new` and are released once, decoder first.
        unsafe {
            ps_free(self.ps);
            cmd_ln_free_r(self.config);
        }
    }
}
