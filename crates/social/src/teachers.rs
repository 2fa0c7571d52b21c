//! The teachers file: every enrolled teacher of a recogniser (name, the faces that enrolled
//! them and their last model), kept between runs so that the robot still knows its teachers
//! after a restart (paper Sec. III B: recognition "works completely online").
//!
//! ```json
//! {"format": "socialteach-teachers", "version": 1,
//!  "embedder": "dlib-resnet/face-api-1.7.15", "dim": 128,
//!  "teachers": [{"name": "giulia", "rounds": 1, "faces": [[...128 values...], ...],
//!                "model": {...SVM...}, "platt": {"a": ..., "b": ...}}]}
//! ```
//!
//! Only teachers whose enrolment is complete are written; one still being enrolled is
//! enrolled again from the start after a restart. The faces are kept so that teachers enrolled
//! later take earlier ones as negatives, as they do within a run. The file is replaced
//! atomically (written beside, synced, renamed), so a crash leaves the old file or the new one.

use std::path::Path;

use serde::{Deserialize, Serialize};
use socialteach_learn::platt::Platt;
use socialteach_learn::svm::SvmModel;

use crate::teacher::{Teacher, TeacherRecognizer};
use crate::{Result, SocialError};

/// The `format` field of a teachers file.
pub const FORMAT: &str = "socialteach-teachers";
/// The version this build writes and reads.
pub const VERSION: u32 = 1;

#[derive(Serialize, Deserialize)]
struct TeachersFile {
    format: String,
    version: u32,
    /// The embedding space of the faces (the bank's embedder); `null`: not recorded.
    embedder: Option<String>,
    dim: usize,
    teachers: Vec<TeacherEntry>,
}

#[derive(Serialize, Deserialize)]
struct TeacherEntry {
    name: String,
    rounds: usize,
    /// The faces that enrolled them (embeddings as the embedder gave them).
    faces: Vec<Vec<f32>>,
    model: SvmModel,
    platt: Platt,
}

/// Writes every enrolled teacher of `recognizer` to `path` (atomically); how many.
pub fn save(recognizer: &TeacherRecognizer, path: &Path) -> Result<usize> {
    let teachers: Vec<TeacherEntry> = recognizer
        .teachers
        .iter()
        .filter(|t| t.enrolled)
        .filter_map(|t| {
            t.model.as_ref().map(|(model, platt)| TeacherEntry {
                name: t.name.clone(),
                rounds: t.rounds,
                // The faces came in as f32: the round trip is exact.
                faces: t
                    .positives
                    .iter()
                    .map(|e| e.iter().map(|&v| v as f32).collect())
                    .collect(),
                model: model.clone(),
                platt: *platt,
            })
        })
        .collect();
    let n = teachers.len();
    let file = TeachersFile {
        format: FORMAT.into(),
        version: VERSION,
        embedder: recognizer.embedder().map(String::from),
        dim: recognizer.dim,
        teachers,
    };
    let text = serde_json::to_string(&file).map_err(|source| SocialError::Json {
        path: path.into(),
        source,
    })?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| SocialError::Io {
            path: dir.into(),
            source,
        })?;
    }
    socialteach_types::fs::write_atomic(path, text.as_bytes()).map_err(|source| {
        SocialError::Io {
            path: path.into(),
            source,
        }
    })?;
    Ok(n)
}

/// Adds the teachers of the file at `path` to `recognizer` (one of the same name is
/// replaced); their names. Refuses a file of another kind or version, of another embedding
/// space than the recogniser's bank, or with embeddings of another length.
pub fn load(recognizer: &mut TeacherRecognizer, path: &Path) -> Result<Vec<String>> {
    let text = std::fs::read_to_string(path).map_err(|source| SocialError::Io {
        path: path.into(),
        source,
    })?;
    let file: TeachersFile = serde_json::from_str(&text).map_err(|source| SocialError::Json {
        path: path.into(),
        source,
    })?;
    let problem = |problem: String| SocialError::File {
        path: path.into(),
        problem,
    };
    if file.format != FORMAT {
        return Err(problem(format!(
            "format {:?}: not a teachers file (expected {FORMAT:?})",
            file.format
        )));
    }
    if file.version != VERSION {
        return Err(problem(format!(
            "version {}: this build reads version {VERSION}",
            file.version
        )));
    }
    if let Some(by) = &file.embedder {
        recognizer.check_embedder(by, &path.display().to_string())?;
    }
    if file.dim != recognizer.dim {
        return Err(SocialError::EmbeddingLength {
            what: format!("{}: the teachers' faces", path.display()),
            got: file.dim,
            expected: recognizer.dim,
        });
    }
    let mut names = Vec::new();
    for t in file.teachers {
        if t.model.support_vectors.ncols() != recognizer.dim {
            return Err(problem(format!(
                "teacher {:?}: a model of {}-D faces",
                t.name,
                t.model.support_vectors.ncols()
            )));
        }
        let mut positives = Vec::with_capacity(t.faces.len());
        for (i, f) in t.faces.iter().enumerate() {
            positives.push(crate::teacher::check_embedding(
                f,
                recognizer.dim,
                &format!("{}: teacher {:?} face {i}", path.display(), t.name),
            )?);
        }
        recognizer.forget(&t.name);
        names.push(t.name.clone());
        recognizer.teachers.push(Teacher {
            name: t.name,
            positives,
            pending: 0,
            rounds: t.rounds,
            model: Some((t.model, t.platt)),
            enrolled: true,
        });
    }
    Ok(names)
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)] // fixtures are written directly
mod tests {
    use super::*;
    use crate::teacher::RecognizerParams;
    use rand::{Rng, SeedableRng};

    fn faces(centre: f32, n: usize, seed: u64) -> Vec<Vec<f32>> {
        let mut rng = rand::rngs::SmallRng::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                (0..8)
                    .map(|_| centre + rng.random_range(-0.1..0.1))
                    .collect()
            })
            .collect()
    }

    fn recognizer() -> TeacherRecognizer {
        let params = RecognizerParams {
            batch: 20,
            ..RecognizerParams::default()
        };
        TeacherRecognizer::new(params, &faces(0.0, 40, 1)).unwrap()
    }

    #[test]
    fn a_saved_teacher_is_recognised_after_loading() {
        let mut r = recognizer();
        for f in faces(1.0, 20, 2) {
            r.add_sample("giulia", &f).unwrap();
        }
        assert!(r.is_enrolled("giulia"));
        // One still being enrolled is not written.
        r.add_sample("marco", &faces(-1.0, 1, 3)[0]).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sub/teachers.json");
        assert_eq!(save(&r, &path).unwrap(), 1);
        let mut fresh = recognizer();
        assert_eq!(load(&mut fresh, &path).unwrap(), vec!["giulia".to_string()]);
        assert!(fresh.is_enrolled("giulia"));
        assert!(!fresh.is_enrolled("marco"));
        let probe = faces(1.0, 3, 4);
        let refs: Vec<Option<&[f32]>> = probe.iter().map(|f| Some(f.as_slice())).collect();
        assert_eq!(
            fresh.scores("giulia", &refs).unwrap(),
            r.scores("giulia", &refs).unwrap()
        );
    }

    #[test]
    fn refuses_another_kind_of_file_and_another_length() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.json");
        std::fs::write(
            &path,
            r#"{"format":"x","version":1,"embedder":null,"dim":8,"teachers":[]}"#,
        )
        .unwrap();
        let e = load(&mut recognizer(), &path).unwrap_err().to_string();
        assert!(e.contains("not a teachers file"), "{e}");
        std::fs::write(
            &path,
            format!(r#"{{"format":"{FORMAT}","version":1,"embedder":null,"dim":4,"teachers":[]}}"#),
        )
        .unwrap();
        let e = load(&mut recognizer(), &path).unwrap_err().to_string();
        assert!(e.contains("has 4 values; the embeddings have 8"), "{e}");
        std::fs::write(&path, "{").unwrap();
        let e = load(&mut recognizer(), &path).unwrap_err().to_string();
        assert!(e.contains("t.json"), "{e}");
    }
}
