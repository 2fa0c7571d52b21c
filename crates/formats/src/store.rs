//! The crash-safe session store: a session folder (every reader of sessions reads it) written
//! frame by frame with an append-only journal.
//!
//! Why a journal and not a database: the frames are image files that other tools read
//! directly, so they stay files; what must be atomic is "this frame, its skeletons, its
//! annotation and events are in". Each commit writes the frame's files to temporary names,
//! fsyncs them, renames them into place, fsyncs the folders, then appends one JSON line to
//! `journal.jsonl` and fsyncs it. A frame is committed when its line is on disk. On opening, a
//! torn last line (a crash mid-append) is cut off, files of uncommitted frames are removed,
//! and the manifest is rebuilt from the journal (written by atomic rename, also every
//! [`Store::manifest_every`] frames while recording), so the folder is a valid session at every
//! instant and acquisition resumes after the last committed frame.

use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use socialteach_types::{BBox, Frame, Intrinsics, Skeleton};

use crate::error::{FormatError, Result};
use crate::images::{self, DepthEncoding};
use crate::openpose;
use crate::session::{
    check_append, FrameEntry, Manifest, Session, FORMAT_NAME, FORMAT_VERSION, MANIFEST,
};

/// The journal's file name: one committed frame per line.
pub const JOURNAL: &str = "journal.jsonl";
/// The automatic annotations, as the loop writes them (`socialteach export` reads this).
pub const ANNOTATIONS: &str = "annotations.json";

/// An automatically collected box.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StoredAnnotation {
    /// The frame.
    pub frame_id: u64,
    /// The object.
    pub label: String,
    /// Its box.
    pub bbox: BBox,
}

/// One committed frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Record {
    /// The frame's manifest entry.
    pub frame: FrameEntry,
    /// Its annotation, if one was collected.
    #[serde(default)]
    pub annotation: Option<StoredAnnotation>,
    /// The loop's events of that frame.
    #[serde(default)]
    pub events: Vec<serde_json::Value>,
}

/// What opening found.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Recovery {
    /// Frames committed before.
    pub committed: usize,
    /// Bytes of a torn journal line that were cut off.
    pub torn_bytes: u64,
    /// Files of frames that never committed, removed.
    pub orphans_removed: Vec<String>,
}

/// A crash-safe session store: frames are committed one by one to a journal.
#[derive(Debug)]
pub struct Store {
    root: PathBuf,
    manifest: Manifest,
    journal: File,
    records: Vec<Record>,
    since_manifest: usize,
    /// Rewrite the manifest after this many commits (the journal is the truth in between).
    pub manifest_every: usize,
}

const SUBDIRS: [&str; 3] = ["rgb", "depth", "skeletons"];

fn sync_dir(dir: &Path) -> Result<()> {
    socialteach_types::fs::sync_dir(dir).map_err(|e| FormatError::io(dir, &e))
}

impl Store {
    /// Opens the store in `dir`, recovering it after a crash, or creates it.
    pub fn open_or_create(
        dir: &Path,
        name: &str,
        source: Option<&str>,
        intrinsics: Intrinsics,
    ) -> Result<(Store, Recovery)> {
        intrinsics
            .check()
            .map_err(|e| FormatError::new(dir, "intrinsics", e.to_string()))?;
        let jpath = dir.join(JOURNAL);
        if !jpath.exists() && dir.join(MANIFEST).exists() {
            return Err(FormatError::new(
                dir.join(MANIFEST),
                "(file)",
                "a session without a journal is here: it was not recorded by the store; refusing to add to it",
            ));
        }
        for sub in SUBDIRS {
            let p = dir.join(sub);
            std::fs::create_dir_all(&p).map_err(|e| FormatError::io(&p, &e))?;
        }
        let mut rec = Recovery::default();
        let mut records: Vec<Record> = Vec::new();
        let mut good_len: u64 = 0;
        if jpath.exists() {
            let f = File::open(&jpath).map_err(|e| FormatError::io(&jpath, &e))?;
            let total = f.metadata().map_err(|e| FormatError::io(&jpath, &e))?.len();
            let mut r = BufReader::new(f);
            let mut line = Vec::new();
            let mut n = 0usize;
            loop {
                line.clear();
                let got = r
                    .read_until(b'\n', &mut line)
                    .map_err(|e| FormatError::io(&jpath, &e))?;
                if got == 0 {
                    break;
                }
                n += 1;
                // Only whole lines count; a torn one is the last thing a crash left.
                let parsed = (line.last() == Some(&b'\n'))
                    .then(|| serde_json::from_slice::<Record>(&line).ok())
                    .flatten();
                match parsed {
                    Some(x) => {
                        if records.last().is_some_and(|l| l.frame.id >= x.frame.id) {
                            return Err(FormatError::new(
                                &jpath,
                                format!("line {n}"),
                                "frame ids do not increase: the journal is not one session's",
                            ));
                        }
                        good_len += got as u64;
                        records.push(x);
                    }
                    None => {
                        // Anything after a bad line is not trusted either.
                        rec.torn_bytes = total - good_len;
                        break;
                    }
                }
            }
        }
        let journal = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&jpath)
            .map_err(|e| FormatError::io(&jpath, &e))?;
        if rec.torn_bytes > 0 {
            journal
                .set_len(good_len)
                .and_then(|_| journal.sync_all())
                .map_err(|e| FormatError::io(&jpath, &e))?;
        }
        let mut j = journal;
        j.seek(SeekFrom::End(0))
            .map_err(|e| FormatError::io(&jpath, &e))?;
        // Remove what uncommitted frames left.
        let keep: std::collections::HashSet<String> = records
            .iter()
            .flat_map(|r| {
                [
                    Some(&r.frame.rgb),
                    Some(&r.frame.depth),
                    r.frame.skeletons.as_ref(),
                ]
                .into_iter()
                .flatten()
                .cloned()
            })
            .collect();
        for sub in SUBDIRS {
            let d = dir.join(sub);
            let entries = std::fs::read_dir(&d).map_err(|e| FormatError::io(&d, &e))?;
            for e in entries.flatten() {
                let rel = format!("{sub}/{}", e.file_name().to_string_lossy());
                if !keep.contains(&rel) {
                    std::fs::remove_file(e.path()).map_err(|er| FormatError::io(e.path(), &er))?;
                    rec.orphans_removed.push(rel);
                }
            }
        }
        // A temporary sibling of a file of the folder's own (the manifest, rewritten by atomic
        // rename) left by a process killed before its rename.
        let entries = std::fs::read_dir(dir).map_err(|e| FormatError::io(dir, &e))?;
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let temp = name.starts_with('.') && name.contains(".tmp-");
            if temp && e.file_type().is_ok_and(|t| t.is_file()) {
                std::fs::remove_file(e.path()).map_err(|er| FormatError::io(e.path(), &er))?;
                rec.orphans_removed.push(name);
            }
        }
        rec.orphans_removed.sort();
        rec.committed = records.len();
        let manifest = Manifest {
            format: FORMAT_NAME.into(),
            version: FORMAT_VERSION,
            name: name.into(),
            source: source.map(str::to_string),
            intrinsics,
            depth_encoding: DepthEncoding::Png16Mm,
            frames: records.iter().map(|r| r.frame.clone()).collect(),
            ground_truth: None,
        };
        let mut store = Store {
            root: dir.to_path_buf(),
            manifest,
            journal: j,
            records,
            since_manifest: 0,
            manifest_every: 25,
        };
        store.write_manifest()?;
        Ok((store, rec))
    }

    /// The store's folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Every committed frame.
    pub fn records(&self) -> &[Record] {
        &self.records
    }

    fn write_manifest(&mut self) -> Result<()> {
        let path = self.root.join(MANIFEST);
        let text = serde_json::to_string_pretty(&self.manifest)
            .map_err(|e| FormatError::new(&path, "(json)", e.to_string()))?;
        socialteach_types::fs::write_atomic(&path, text.as_bytes())
            .map_err(|e| FormatError::io(&path, &e))?;
        sync_dir(&self.root)?;
        self.since_manifest = 0;
        Ok(())
    }

    /// Stores a frame with its skeletons, annotation and events; returns when it is durable.
    pub fn commit(
        &mut self,
        frame: &Frame,
        skeletons: &[Skeleton],
        annotation: Option<StoredAnnotation>,
        events: Vec<serde_json::Value>,
    ) -> Result<()> {
        let jpath = self.root.join(JOURNAL);
        check_append(&self.manifest, frame, &jpath)?;
        if let Some(a) = &annotation {
            if a.frame_id != frame.id {
                return Err(FormatError::new(
                    &jpath,
                    format!("frame {}", frame.id),
                    format!("annotation is of frame {}", a.frame_id),
                ));
            }
        }
        let stem = format!("{:06}", frame.id);
        let entry = FrameEntry {
            id: frame.id,
            timestamp_s: frame.timestamp_s,
            rgb: format!("rgb/{stem}.png"),
            depth: format!("depth/{stem}.png"),
            skeletons: Some(format!("skeletons/{stem}{}", openpose::FILE_SUFFIX)),
            truth: None,
            mask: None,
            faces: None,
        };
        // Each image streamed to a temporary sibling, synced and renamed into place.
        images::write_rgb_png(&self.root.join(&entry.rgb), &frame.rgb)?;
        images::write_depth_png16_mm(&self.root.join(&entry.depth), &frame.depth)?;
        if let Some(s) = &entry.skeletons {
            openpose::write_file(&self.root.join(s), skeletons)?;
        }
        for sub in SUBDIRS {
            sync_dir(&self.root.join(sub))?;
        }
        let record = Record {
            frame: entry,
            annotation,
            events,
        };
        let mut line = serde_json::to_vec(&record)
            .map_err(|e| FormatError::new(&jpath, "(json)", e.to_string()))?;
        line.push(b'\n');
        self.journal
            .write_all(&line)
            .and_then(|_| self.journal.sync_data())
            .map_err(|e| FormatError::io(&jpath, &e))?;
        self.manifest.frames.push(record.frame.clone());
        self.records.push(record);
        self.since_manifest += 1;
        if self.since_manifest >= self.manifest_every {
            self.write_manifest()?;
        }
        Ok(())
    }

    /// Writes the manifest and `annotations.json`; returns the session.
    pub fn close(mut self) -> Result<Session> {
        self.write_manifest()?;
        let anns: Vec<&StoredAnnotation> = self
            .records
            .iter()
            .filter_map(|r| r.annotation.as_ref())
            .collect();
        let path = self.root.join(ANNOTATIONS);
        let text = serde_json::to_string_pretty(&anns)
            .map_err(|e| FormatError::new(&path, "(json)", e.to_string()))?;
        socialteach_types::fs::write_atomic(&path, text.as_bytes())
            .map_err(|e| FormatError::io(&path, &e))?;
        Session::open(&self.root)
    }
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)] // fixtures are written directly
mod tests {
    use super::*;
    use socialteach_types::{DepthImage, Rgb8Image};

    fn intr() -> Intrinsics {
        Intrinsics::REALSENSE_D435_640X480.scaled(8, 6)
    }

    fn frame(id: u64) -> Frame {
        let mut d = DepthImage::new(8, 6);
        d.put_m(1, 1, 0.5 + id as f32 * 0.01).unwrap();
        Frame::new(id, id as f64 * 0.1, Rgb8Image::new(8, 6), d, intr()).unwrap()
    }

    fn ann(id: u64) -> Option<StoredAnnotation> {
        id.is_multiple_of(2).then(|| StoredAnnotation {
            frame_id: id,
            label: "mug".into(),
            bbox: BBox::new(1.0, 1.0, 5.0, 4.0).unwrap(),
        })
    }

    #[test]
    fn commits_recover_from_a_torn_journal_and_orphans() {
        let d = tempfile::tempdir().unwrap();
        let (mut s, r) = Store::open_or_create(d.path(), "t", None, intr()).unwrap();
        assert_eq!(r.committed, 0);
        for id in 0..5 {
            s.commit(&frame(id), &[], ann(id), vec![serde_json::json!({"k": id})])
                .unwrap();
        }
        drop(s);
        // A crash mid-frame 5: its files written, half a journal line.
        std::fs::write(d.path().join("rgb/000005.png"), b"partial").unwrap();
        std::fs::write(d.path().join("depth/000005.png.tmp"), b"partial").unwrap();
        // The manifest's temporary sibling, as a process killed mid-rewrite leaves it.
        std::fs::write(d.path().join(".manifest.json.tmp-4242"), b"{").unwrap();
        let mut j = OpenOptions::new()
            .append(true)
            .open(d.path().join(JOURNAL))
            .unwrap();
        j.write_all(br#"{"frame":{"id":5,"timestamp_s":0.5,"rgb":"rgb/0"#)
            .unwrap();
        drop(j);
        // The folder is a valid session at this point (manifest by atomic rename).
        Session::open(d.path()).unwrap();
        let (mut s, r) = Store::open_or_create(d.path(), "t", None, intr()).unwrap();
        assert_eq!(r.committed, 5);
        assert!(r.torn_bytes > 0);
        assert_eq!(
            r.orphans_removed,
            vec![
                ".manifest.json.tmp-4242",
                "depth/000005.png.tmp",
                "rgb/000005.png"
            ]
        );
        assert_eq!(s.records()[4].events, vec![serde_json::json!({"k": 4})]);
        // Resuming continues the session.
        s.commit(&frame(5), &[], ann(5), vec![]).unwrap();
        let sess = s.close().unwrap();
        assert_eq!(sess.len(), 6);
        let f = sess.read_frame(5).unwrap();
        assert!((f.depth.get_m(1, 1).unwrap() - 0.55).abs() < 1e-3);
        let anns: Vec<StoredAnnotation> =
            serde_json::from_str(&std::fs::read_to_string(d.path().join(ANNOTATIONS)).unwrap())
                .unwrap();
        assert_eq!(anns.len(), 3);
    }

    #[test]
    fn refuses_out_of_order_frames_and_foreign_sessions() {
        let d = tempfile::tempdir().unwrap();
        let (mut s, _) = Store::open_or_create(d.path(), "t", None, intr()).unwrap();
        s.commit(&frame(3), &[], None, vec![]).unwrap();
        assert!(s.commit(&frame(2), &[], None, vec![]).is_err());
        assert!(s.commit(&frame(4), &[], ann(6), vec![]).is_err());
        let other = tempfile::tempdir().unwrap();
        std::fs::write(other.path().join(MANIFEST), "{}").unwrap();
        let e = Store::open_or_create(other.path(), "t", None, intr()).unwrap_err();
        assert!(e.to_string().contains("journal"), "{e}");
    }
}
