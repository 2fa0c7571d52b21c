//! OpenPose JSON keypoint files (`--write_json`), one `*_keypoints.json` per frame, in the
//! format of OpenPose's `doc/02_output.md`:
//!
//! ```json
//! {"version":1.3,"people":[{"person_id":[-1],"pose_keypoints_2d":[x,y,c, ...75],
//!   "face_keypoints_2d":[...210],"hand_left_keypoints_2d":[...63],
//!   "hand_right_keypoints_2d":[...63],"pose_keypoints_3d":[], ...}]}
//! ```
//!
//! A part that OpenPose was not asked for is an empty array and becomes `None`. The pre-1.2
//! names without `_2d` (`pose_keypoints`, ...) are read too. Only BODY_25 is accepted: the
//! COCO-18 and BODY_135 layouts put different joints at the same indices. `person_id` is the
//! person's track ([`Skeleton::id`]): `-1` for none (OpenPose writes `-1` unless its tracker is
//! on; so does our perception when it perceives frames one by one). A person of our perception also has
//! `"face_look": {"camera_from_head": [[..3], [..3], [..3]], "eyes": [[in, out, up, down] x 2]}`
//! (where the face looks; [`FaceLook`]), which OpenPose's readers skip and ours reads back.

use std::path::{Path, PathBuf};

use serde::Serialize;
use serde_json::Value;
use socialteach_types::skeleton::{BODY_25, FACE_70, HAND_21};
use socialteach_types::{FaceLook, Keypoint, Skeleton};

use crate::error::{read_text, FormatError, Result};

/// Suffix OpenPose gives its per-frame JSON files.
pub const FILE_SUFFIX: &str = "_keypoints.json";

/// Reads one OpenPose JSON file.
pub fn read_file(path: &Path) -> Result<Vec<Skeleton>> {
    let text = read_text(path)?;
    parse(&text, path)
}

/// Parses the text of one OpenPose JSON file; `file` names it in errors.
pub fn parse(text: &str, file: &Path) -> Result<Vec<Skeleton>> {
    let root: Value = serde_json::from_str(text).map_err(|e| json_error(text, file, &e))?;
    let Some(obj) = root.as_object() else {
        return Err(FormatError::new(
            file,
            "(root)",
            format!(
                "expected a JSON object with a \"people\" array, found {}",
                kind(&root)
            ),
        ));
    };
    if let Some(v) = obj.get("version") {
        if !v.is_number() {
            return Err(FormatError::new(
                file,
                "version",
                format!("expected a number, found {}", kind(v)),
            ));
        }
    }
    let people = match obj.get("people") {
        Some(Value::Array(p)) => p,
        Some(other) => {
            return Err(FormatError::new(
                file,
                "people",
                format!("expected an array, found {}", kind(other)),
            ))
        }
        None => return Err(FormatError::new(file, "people", "missing")),
    };
    people
        .iter()
        .enumerate()
        .map(|(i, person)| parse_person(person, i, file))
        .collect()
}

fn parse_person(person: &Value, i: usize, file: &Path) -> Result<Skeleton> {
    let Some(obj) = person.as_object() else {
        return Err(FormatError::new(
            file,
            format!("people[{i}]"),
            format!("expected an object, found {}", kind(person)),
        ));
    };
    let part = |name: &str, n: usize, required: bool| -> Result<Option<Vec<Keypoint>>> {
        let legacy = name.trim_end_matches("_2d");
        let (key, value) = match (obj.get(name), obj.get(legacy)) {
            (Some(v), _) => (name, v),
            (None, Some(v)) => (legacy, v),
            (None, None) if required => {
                return Err(FormatError::new(
                    file,
                    format!("people[{i}].{name}"),
                    "missing",
                ))
            }
            (None, None) => return Ok(None),
        };
        keypoints(value, n, file, &format!("people[{i}].{key}"))
    };
    let body = part("pose_keypoints_2d", BODY_25, true)?;
    let face = part("face_keypoints_2d", FACE_70, false)?;
    let hand_left = part("hand_left_keypoints_2d", HAND_21, false)?;
    let hand_right = part("hand_right_keypoints_2d", HAND_21, false)?;
    let mut skeleton = Skeleton::default();
    if let Some(body) = body {
        skeleton.body.copy_from_slice(&body);
    }
    skeleton.face = face.map(boxed);
    skeleton.hand_left = hand_left.map(boxed);
    skeleton.hand_right = hand_right.map(boxed);
    if let Some(v) = obj.get("face_look") {
        skeleton.look = Some(face_look(v, file, i)?);
    }
    if let Some(v) = obj.get("person_id") {
        skeleton.id = person_id(v, file, i)?;
    }
    Ok(skeleton)
}

/// `person_id`: `[n]` or `n`, with `-1` for no track (read as `None`); other negative
/// numbers, fractions and numbers past `u32` are refused.
fn person_id(v: &Value, file: &Path, i: usize) -> Result<Option<u32>> {
    let field = format!("people[{i}].person_id");
    let n = match v {
        Value::Array(a) if a.len() == 1 => &a[0],
        Value::Array(a) => {
            return Err(FormatError::new(
                file,
                field,
                format!("has {} values; expected one", a.len()),
            ))
        }
        other => other,
    };
    match n.as_i64() {
        Some(-1) => Ok(None),
        Some(id) => u32::try_from(id).map(Some).map_err(|_| {
            FormatError::new(
                file,
                &field,
                format!("{id} is not a track number (0 to 2^32 - 1, or -1 for none)"),
            )
        }),
        None => Err(FormatError::new(
            file,
            field,
            format!("expected an integer, found {}", kind(n)),
        )),
    }
}

/// socialteach's own per-person field (OpenPose readers skip it): where the face looks, as our
/// perception measured it.
fn face_look(v: &Value, file: &Path, i: usize) -> Result<FaceLook> {
    let field = format!("people[{i}].face_look");
    let look: FaceLook = serde_json::from_value(v.clone())
        .map_err(|e| FormatError::new(file, field.clone(), e.to_string()))?;
    if !look
        .camera_from_head
        .iter()
        .flatten()
        .all(|x| x.is_finite())
    {
        return Err(FormatError::new(
            file,
            field,
            "camera_from_head has a value that is not finite",
        ));
    }
    if !look.eyes.iter().flatten().all(|x| (0.0..=1.0).contains(x)) {
        return Err(FormatError::new(
            file,
            field,
            "eyes: every score must be in [0, 1]",
        ));
    }
    Ok(look)
}

fn boxed<const N: usize>(v: Vec<Keypoint>) -> Box<[Keypoint; N]> {
    let mut out = Box::new([Keypoint::MISSING; N]);
    out.copy_from_slice(&v);
    out
}

/// `n` keypoints as `3n` numbers, or an empty array (part disabled).
fn keypoints(value: &Value, n: usize, file: &Path, field: &str) -> Result<Option<Vec<Keypoint>>> {
    let Some(arr) = value.as_array() else {
        return Err(FormatError::new(
            file,
            field,
            format!("expected an array of numbers, found {}", kind(value)),
        ));
    };
    if arr.is_empty() {
        return Ok(None);
    }
    if arr.len() != 3 * n {
        let hint = match (n, arr.len()) {
            (BODY_25, 54) => " (this is COCO-18; export BODY_25)",
            (BODY_25, 405) => " (this is BODY_135; export BODY_25)",
            _ => "",
        };
        return Err(FormatError::new(
            file,
            field,
            format!(
                "has {} numbers; expected {} ({n} keypoints as x, y, confidence) or none when the part is disabled{hint}",
                arr.len(),
                3 * n
            ),
        ));
    }
    let mut out = Vec::with_capacity(n);
    for (k, xyc) in arr.chunks_exact(3).enumerate() {
        let mut v = [0f32; 3];
        for (j, item) in xyc.iter().enumerate() {
            let idx = 3 * k + j;
            let Some(f) = item.as_f64() else {
                return Err(FormatError::new(
                    file,
                    format!("{field}[{idx}]"),
                    format!("expected a number, found {}", kind(item)),
                ));
            };
            let f32v = f as f32;
            if !f32v.is_finite() {
                return Err(FormatError::new(
                    file,
                    format!("{field}[{idx}]"),
                    format!("{f} does not fit a 32-bit float"),
                ));
            }
            v[j] = f32v;
        }
        if v[2] < 0.0 {
            return Err(FormatError::new(
                file,
                format!("{field}[{}]", 3 * k + 2),
                format!(
                    "confidence of keypoint {k} is {}; confidences must be >= 0",
                    v[2]
                ),
            ));
        }
        out.push(Keypoint::new(v[0], v[1], v[2]));
    }
    Ok(Some(out))
}

fn kind(v: &Value) -> String {
    match v {
        Value::Null => "null".into(),
        Value::Bool(b) => format!("boolean {b}"),
        Value::Number(n) => format!("number {n}"),
        Value::String(s) if s.chars().count() <= 24 => format!("string {s:?}"),
        Value::String(_) => "a string".into(),
        Value::Array(a) => format!("an array of {}", a.len()),
        Value::Object(_) => "an object".into(),
    }
}

/// Turns a serde_json syntax error into a one-line message naming the nearest field.
pub(crate) fn json_error(text: &str, file: &Path, e: &serde_json::Error) -> FormatError {
    let offset = byte_offset(text, e.line(), e.column());
    let field = nearest_key(&text[..offset])
        .map_or_else(|| "(json)".to_string(), |k| format!("{k} (near)"));
    let place = format!("line {}, column {}", e.line(), e.column());
    let window_start = floor_char_boundary(text, offset.saturating_sub(12));
    let window_end = floor_char_boundary(text, (offset + 9).min(text.len()));
    let window = &text[window_start..window_end];
    let problem = if e.classify() == serde_json::error::Category::Eof {
        format!("truncated JSON: the file ends at {place} before the document is complete")
    } else if let Some(tok) = ["NaN", "Infinity"].iter().find(|t| window.contains(**t)) {
        format!("{tok} at {place} is not a number JSON allows; keypoint values must be finite")
    } else {
        format!(
            "invalid JSON at {place}: {}",
            strip_position(&e.to_string())
        )
    };
    FormatError::new(file, field, problem)
}

fn strip_position(msg: &str) -> &str {
    msg.find(" at line ").map_or(msg, |i| &msg[..i])
}

fn floor_char_boundary(text: &str, mut i: usize) -> usize {
    while i > 0 && !text.is_char_boundary(i) {
        i -= 1;
    }
    i
}

fn byte_offset(text: &str, line: usize, column: usize) -> usize {
    let line_start = text
        .split_inclusive('\n')
        .take(line.saturating_sub(1))
        .map(str::len)
        .sum::<usize>();
    floor_char_boundary(text, (line_start + column).min(text.len()))
}

/// The last `"key":` before the end of `prefix`.
fn nearest_key(prefix: &str) -> Option<&str> {
    let mut rest = prefix;
    while let Some(colon) = rest.rfind(':') {
        let before = rest[..colon].trim_end();
        if let Some(stripped) = before.strip_suffix('"') {
            if let Some(open) = stripped.rfind('"') {
                let key = &stripped[open + 1..];
                if !key.is_empty() && key.len() <= 64 {
                    return Some(key);
                }
            }
        }
        rest = &rest[..colon];
    }
    None
}

#[derive(Serialize)]
struct JsonFile<'a> {
    version: f32,
    people: Vec<JsonPerson<'a>>,
}

#[derive(Serialize)]
struct JsonPerson<'a> {
    person_id: [i64; 1],
    pose_keypoints_2d: Vec<f32>,
    face_keypoints_2d: Vec<f32>,
    hand_left_keypoints_2d: Vec<f32>,
    hand_right_keypoints_2d: Vec<f32>,
    pose_keypoints_3d: &'a [f32],
    face_keypoints_3d: &'a [f32],
    hand_left_keypoints_3d: &'a [f32],
    hand_right_keypoints_3d: &'a [f32],
    #[serde(skip_serializing_if = "Option::is_none")]
    face_look: Option<FaceLook>,
}

fn flat(kps: &[Keypoint]) -> Vec<f32> {
    kps.iter().flat_map(|k| [k.x, k.y, k.c]).collect()
}

/// Serialises people in OpenPose's JSON format (version 1.3, one line, as OpenPose writes it).
pub fn to_json(people: &[Skeleton]) -> String {
    let file = JsonFile {
        version: 1.3,
        people: people
            .iter()
            .map(|s| JsonPerson {
                person_id: [s.id.map_or(-1, i64::from)],
                pose_keypoints_2d: flat(&s.body),
                face_keypoints_2d: s.face.as_deref().map_or_else(Vec::new, |f| flat(f)),
                hand_left_keypoints_2d: s.hand_left.as_deref().map_or_else(Vec::new, |h| flat(h)),
                hand_right_keypoints_2d: s.hand_right.as_deref().map_or_else(Vec::new, |h| flat(h)),
                pose_keypoints_3d: &[],
                face_keypoints_3d: &[],
                hand_left_keypoints_3d: &[],
                hand_right_keypoints_3d: &[],
                face_look: s.look,
            })
            .collect(),
    };
    // Serialising plain structs of finite f32 cannot fail; fall back to an empty document
    // rather than panic if it ever did.
    serde_json::to_string(&file).unwrap_or_else(|_| "{\"version\":1.3,\"people\":[]}".into())
}

/// Writes one OpenPose JSON file atomically. Non-finite keypoints are rejected, since JSON
/// cannot hold them.
pub fn write_file(path: &Path, people: &[Skeleton]) -> Result<()> {
    for (i, s) in people.iter().enumerate() {
        if let Some(k) = s
            .all_keypoints()
            .find(|k| !(k.x.is_finite() && k.y.is_finite() && k.c.is_finite()))
        {
            return Err(FormatError::new(
                path,
                format!("people[{i}]"),
                format!("keypoint {k:?} is not finite; JSON cannot store it"),
            ));
        }
    }
    socialteach_types::fs::write_atomic(path, to_json(people).as_bytes())
        .map_err(|e| FormatError::io(path, &e))
}

/// The `*_keypoints.json` files of a folder, in name order (OpenPose zero-pads frame numbers).
pub fn list_folder(dir: &Path) -> Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(dir).map_err(|e| FormatError::io(dir, &e))?;
    let mut files = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| FormatError::io(dir, &e))?;
        let name = entry.file_name();
        if name.to_string_lossy().ends_with(FILE_SUFFIX) {
            files.push(entry.path());
        }
    }
    files.sort();
    if files.is_empty() {
        return Err(FormatError::new(
            dir,
            "(folder)",
            format!("no OpenPose files (*{FILE_SUFFIX}) in this folder"),
        ));
    }
    Ok(files)
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)] // fixtures are written directly
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn f() -> &'static Path {
        Path::new("x_keypoints.json")
    }

    fn person_json(pose: usize, face: usize) -> String {
        let nums = |n: usize| {
            (0..n)
                .map(|i| {
                    if i % 3 == 2 {
                        "0.5".to_string()
                    } else {
                        format!("{}.25", i)
                    }
                })
                .collect::<Vec<_>>()
                .join(",")
        };
        format!(
            r#"{{"person_id":[-1],"pose_keypoints_2d":[{}],"face_keypoints_2d":[{}],"hand_left_keypoints_2d":[],"hand_right_keypoints_2d":[]}}"#,
            nums(pose),
            nums(face)
        )
    }

    #[test]
    fn reads_zero_one_many() {
        assert!(parse(r#"{"version":1.3,"people":[]}"#, f())
            .unwrap()
            .is_empty());
        let one = format!(r#"{{"version":1.3,"people":[{}]}}"#, person_json(75, 210));
        let p = parse(&one, f()).unwrap();
        assert_eq!(p.len(), 1);
        assert_eq!(p[0].body[1], Keypoint::new(3.25, 4.25, 0.5));
        assert_eq!(p[0].face_kp(69), Keypoint::new(207.25, 208.25, 0.5));
        assert!(p[0].hand_left.is_none());
        let three = format!(
            r#"{{"version":1.3,"people":[{},{},{}]}}"#,
            person_json(75, 0),
            person_json(75, 210),
            person_json(0, 210)
        );
        let p = parse(&three, f()).unwrap();
        assert_eq!(p.len(), 3);
        assert!(p[0].face.is_none());
        assert_eq!(p[2].count_detected(0.0), 70);
    }

    #[test]
    fn reads_legacy_names() {
        let nums = vec!["1"; 75].join(",");
        let text = format!(r#"{{"version":1.0,"people":[{{"pose_keypoints":[{nums}]}}]}}"#);
        assert_eq!(
            parse(&text, f()).unwrap()[0].body[24],
            Keypoint::new(1.0, 1.0, 1.0)
        );
    }

    fn err(text: &str) -> String {
        parse(text, f()).unwrap_err().to_string()
    }

    #[test]
    fn rejects_bad_files_with_clear_messages() {
        let good = format!(r#"{{"version":1.3,"people":[{}]}}"#, person_json(75, 210));
        let truncated = &good[..good.len() / 2];
        let e = err(truncated);
        assert!(
            e.starts_with("x_keypoints.json: face_keypoints_2d (near): truncated JSON"),
            "{e}"
        );

        let e = err(&format!(r#"{{"people":[{}]}}"#, person_json(74, 0)));
        assert_eq!(
            e,
            "x_keypoints.json: people[0].pose_keypoints_2d: has 74 numbers; expected 75 (25 keypoints as x, y, confidence) or none when the part is disabled"
        );
        let e = err(&format!(r#"{{"people":[{}]}}"#, person_json(54, 0)));
        assert!(e.contains("COCO-18"), "{e}");
        let e = err(&format!(r#"{{"people":[{}]}}"#, person_json(75, 209)));
        assert!(e.contains("people[0].face_keypoints_2d: has 209"), "{e}");

        let bad = good.replacen("3.25", "\"3.25\"", 1);
        assert_eq!(
            err(&bad),
            "x_keypoints.json: people[0].pose_keypoints_2d[3]: expected a number, found string \"3.25\""
        );
        let nan = good.replacen("3.25", "NaN", 1);
        let e = err(&nan);
        assert!(e.contains("pose_keypoints_2d (near): NaN at line 1"), "{e}");
        let neg = good.replacen("0.5", "-0.5", 1);
        assert_eq!(
            err(&neg),
            "x_keypoints.json: people[0].pose_keypoints_2d[2]: confidence of keypoint 0 is -0.5; confidences must be >= 0"
        );
        assert_eq!(
            err(r#"{"version":1.3}"#),
            "x_keypoints.json: people: missing"
        );
        assert!(err("[1,2]").contains("(root): expected a JSON object"));
        assert!(err(r#"{"people":[{"face_keypoints_2d":[]}]}"#)
            .contains("people[0].pose_keypoints_2d: missing"));
        assert!(err(r#"{"people":{}}"#).contains("people: expected an array"));
        assert!(err(&format!(
            r#"{{"people":[{}]}}"#,
            person_json(75, 0).replace("1.25", "1e39")
        ))
        .contains("does not fit a 32-bit float"));
    }

    #[test]
    fn the_track_id_is_person_id_and_a_bad_one_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x_keypoints.json");
        let mut a = Skeleton::default();
        a.body[0] = Keypoint::new(1.0, 2.0, 0.5);
        let mut b = a.clone();
        b.id = Some(12);
        write_file(&path, &[a.clone(), b.clone()]).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.contains(r#"{"person_id":[-1],"#) && text.contains(r#"{"person_id":[12],"#));
        assert_eq!(read_file(&path).unwrap(), vec![a, b]);
        let bad = |id: &str| {
            std::fs::write(&path, text.replace(r#""person_id":[12]"#, id)).unwrap();
            read_file(&path).unwrap_err().to_string()
        };
        assert!(
            bad(r#""person_id":[-2]"#).contains("people[1].person_id: -2 is not a track number")
        );
        assert!(bad(r#""person_id":[1.5]"#)
            .contains("person_id: expected an integer, found number 1.5"));
        assert!(bad(r#""person_id":[1,2]"#).contains("person_id: has 2 values; expected one"));
        assert!(bad(r#""person_id":"a""#)
            .contains("person_id: expected an integer, found string \"a\""));
        // A bare number is read too.
        std::fs::write(
            &path,
            text.replace(r#""person_id":[12]"#, r#""person_id":12"#),
        )
        .unwrap();
        assert_eq!(read_file(&path).unwrap()[1].id, Some(12));
    }

    #[test]
    fn write_then_read_is_identity() {
        let one = format!(
            r#"{{"version":1.3,"people":[{},{}]}}"#,
            person_json(75, 210),
            person_json(75, 0)
        );
        let people = parse(&one, f()).unwrap();
        let text = to_json(&people);
        assert!(text.starts_with(
            r#"{"version":1.3,"people":[{"person_id":[-1],"pose_keypoints_2d":[0.25,1.25,0.5,"#
        ));
        assert_eq!(parse(&text, f()).unwrap(), people);
    }

    #[test]
    fn the_face_look_goes_and_comes_back_and_a_bad_one_is_refused() {
        let mut people = parse(
            &format!(r#"{{"version":1.3,"people":[{}]}}"#, person_json(75, 210)),
            f(),
        )
        .unwrap();
        people[0].look = Some(FaceLook {
            camera_from_head: [[1.0, 0.0, 0.0], [0.0, 0.5, -0.5], [0.0, 0.5, 0.5]],
            eyes: [[0.25, 0.0, 0.5, 1.0], [0.0, 0.75, 0.0, 0.125]],
        });
        let text = to_json(&people);
        assert!(text.contains(r#""face_look":{"camera_from_head":[[1.0,0.0,0.0],"#));
        assert_eq!(parse(&text, f()).unwrap(), people);
        let bad = text.replace("0.75", "1.5");
        assert!(err(&bad).contains("people[0].face_look: eyes: every score must be in [0, 1]"));
        let bad = text.replace(r#""eyes":"#, r#""eye":"#);
        assert!(
            err(&bad).contains("people[0].face_look: missing field `eyes`"),
            "{}",
            err(&bad)
        );
    }

    proptest! {
        #[test]
        fn never_panics_on_any_text(text in ".{0,300}") {
            let _ = parse(&text, f());
        }

        #[test]
        fn never_panics_on_json_like(text in "[\\[\\]{}\",:0-9.eE+-a-z_ ]{0,300}") {
            let _ = parse(&text, f());
        }

        #[test]
        fn never_panics_on_mutated_file(cut in 0usize..2000, byte in any::<u8>()) {
            let good = format!(r#"{{"version":1.3,"people":[{}]}}"#, person_json(75, 210));
            let mut bytes = good.into_bytes();
            let i = cut % bytes.len();
            bytes[i] = byte;
            if let Ok(text) = String::from_utf8(bytes) {
                let _ = parse(&text, f());
            }
        }

        #[test]
        fn round_trips_random_people(vals in proptest::collection::vec((-1e4f32..1e4, -1e4f32..1e4, 0f32..1.0), 25)) {
            let mut s = Skeleton::default();
            for (k, (x, y, c)) in s.body.iter_mut().zip(vals) {
                *k = Keypoint::new(x, y, c);
            }
            let back = parse(&to_json(std::slice::from_ref(&s)), f()).unwrap();
            prop_assert_eq!(back, vec![s]);
        }
    }
}
