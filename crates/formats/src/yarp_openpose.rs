//! The text form of yarpOpenPose's `/yarpOpenPose/target:o` bottle
//! (robotology/human-sensing, `yarpOpenPose/main.cpp`, `ImageProcessing::work`):
//!
//! ```text
//! ((((Nose 320.0 110.0 0.91) (Neck 321.0 180.0 0.88) ... (RHeel 0.0 0.0 0.0)
//!    (Face (301.2 105.3 0.71) ... 70 triplets))
//!   ((Nose ...) ...)))
//! ```
//!
//! One list holding one list per person; each person holds one `(Name x y c)` list per BODY_25
//! part, in order, and a `(Face (x y c) ...)` list when the face model is on. Hand keypoints are
//! never sent. The upstream module computes the face offset of person >= 1 with the keypoint
//! count where the part count belongs; we read each person's own `Face` list and do not
//! reproduce that. `yarp read` may print the whole bottle in an extra pair of parentheses
//! (the envelope of the top-level bottle); both forms are read. Our perception module adds a
//! `(FaceLook ...)` part ([`FACE_LOOK`]) where it measured where the face looks, and an
//! `(Id n)` part ([`TRACK_ID`]) where it follows the person from frame to frame.

use std::path::Path;

use socialteach_types::skeleton::{BODY_25_NAMES, FACE_70};
use socialteach_types::{FaceLook, Keypoint, Skeleton};
use socialteach_yarp::{parse_text, Value};

use crate::error::{read_text, FormatError, Result};

/// Reads a file holding one bottle per line (blank lines skipped): one frame per bottle.
pub fn read_file(path: &Path) -> Result<Vec<Vec<Skeleton>>> {
    let text = read_text(path)?;
    let mut frames = Vec::new();
    for (n, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        frames.push(parse_bottle(line, path).map_err(|mut e| {
            e.field = format!("line {}: {}", n + 1, e.field);
            e
        })?);
    }
    if frames.is_empty() {
        return Err(FormatError::new(path, "(file)", "no bottle in this file"));
    }
    Ok(frames)
}

/// Parses the text of one `target:o` bottle into the people it carries.
pub fn parse_bottle(text: &str, file: &Path) -> Result<Vec<Skeleton>> {
    let values = parse_text(text)
        .map_err(|e| FormatError::new(file, "(bottle)", format!("not a YARP text bottle: {e}")))?;
    let people = people_list(&values).ok_or_else(|| {
        FormatError::new(
            file,
            "(bottle)",
            format!(
                "expected one list of people, like ((((Nose x y c) ...)) ...), found {}",
                describe(&values)
            ),
        )
    })?;
    people
        .iter()
        .enumerate()
        .map(|(i, p)| parse_person(p, i, file))
        .collect()
}

/// The people list: the bottle's only element, itself a list of lists of parts.
fn people_list(values: &[Value]) -> Option<&[Value]> {
    let [Value::List(main)] = values else {
        return None;
    };
    // `(((Nose ...)))` or, inside `yarp read`'s extra parentheses, `((((Nose ...))))`.
    if let [Value::List(inner)] = main.as_slice() {
        if inner.iter().all(|p| p.as_list().is_some_and(is_person)) && !inner.is_empty() {
            return Some(inner);
        }
    }
    Some(main)
}

fn is_person(parts: &[Value]) -> bool {
    parts
        .first()
        .and_then(Value::as_list)
        .and_then(|p| p.first())
        .and_then(Value::as_str)
        .is_some()
}

fn describe(values: &[Value]) -> String {
    match values {
        [] => "an empty bottle".into(),
        [v] => format!("a single {}", v.kind()),
        _ => format!("{} top-level values", values.len()),
    }
}

fn parse_person(person: &Value, i: usize, file: &Path) -> Result<Skeleton> {
    let here = format!("person[{i}]");
    let Some(parts) = person.as_list() else {
        return Err(FormatError::new(
            file,
            here,
            format!("expected a list of parts, found {}", person.kind()),
        ));
    };
    let mut skeleton = Skeleton::default();
    let mut seen = [false; BODY_25_NAMES.len()];
    for (j, part) in parts.iter().enumerate() {
        let items = part.as_list().unwrap_or_default();
        let Some(name) = items.first().and_then(Value::as_str) else {
            return Err(FormatError::new(
                file,
                format!("{here}.part[{j}]"),
                "expected a list starting with a part name, like (Nose x y c)",
            ));
        };
        if name == "Face" {
            if skeleton.face.is_some() {
                return Err(FormatError::new(
                    file,
                    format!("{here}.Face"),
                    "appears twice",
                ));
            }
            skeleton.face = Some(parse_face(&items[1..], file, &here)?);
            continue;
        }
        if name == TRACK_ID {
            if skeleton.id.is_some() {
                return Err(FormatError::new(
                    file,
                    format!("{here}.{TRACK_ID}"),
                    "appears twice",
                ));
            }
            skeleton.id = Some(parse_id(&items[1..], file, &here)?);
            continue;
        }
        if name == FACE_LOOK {
            if skeleton.look.is_some() {
                return Err(FormatError::new(
                    file,
                    format!("{here}.{FACE_LOOK}"),
                    "appears twice",
                ));
            }
            skeleton.look = Some(parse_look(&items[1..], file, &here)?);
            continue;
        }
        let Some(index) = BODY_25_NAMES.iter().position(|n| *n == name) else {
            let hint = if name == "Background" {
                ""
            } else {
                "; expected a BODY_25 part name, Face, FaceLook or Id"
            };
            return Err(FormatError::new(
                file,
                format!("{here}.{name}"),
                format!("unknown part {name:?}{hint}"),
            ));
        };
        if std::mem::replace(&mut seen[index], true) {
            return Err(FormatError::new(
                file,
                format!("{here}.{name}"),
                "appears twice",
            ));
        }
        skeleton.body[index] = triplet(&items[1..], file, &format!("{here}.{name}"))?;
    }
    Ok(skeleton)
}

/// The part socialteach's perception adds to a person it follows from frame to frame: its
/// track (`(Id n)`, [`Skeleton::id`]).
pub const TRACK_ID: &str = "Id";

fn parse_id(items: &[Value], file: &Path, here: &str) -> Result<u32> {
    let field = format!("{here}.{TRACK_ID}");
    match items {
        [Value::Int(n)] => u32::try_from(*n).map_err(|_| {
            FormatError::new(
                file,
                &field,
                format!("{n} is not a track number (0 to 2^32 - 1)"),
            )
        }),
        [other] => Err(FormatError::new(
            file,
            field,
            format!("expected an integer, found {}", other.kind()),
        )),
        _ => Err(FormatError::new(
            file,
            field,
            format!("has {} values; expected one integer", items.len()),
        )),
    }
}

/// The part socialteach's perception adds to a person: where the face looks
/// (`(FaceLook r00 r01 r02 r10 r11 r12 r20 r21 r22 in out up down in out up down)`: the
/// head's rotation, row-major, then the right eye's and the left eye's scores; [`FaceLook`]).
/// yarpOpenPose never sends it; its readers see an extra part.
pub const FACE_LOOK: &str = "FaceLook";

fn parse_look(items: &[Value], file: &Path, here: &str) -> Result<FaceLook> {
    let field = format!("{here}.{FACE_LOOK}");
    if items.len() != 17 {
        return Err(FormatError::new(
            file,
            field,
            format!(
                "has {} values; expected 17 (9 of the head's rotation, 8 eye scores)",
                items.len()
            ),
        ));
    }
    let mut v = [0f32; 17];
    for (k, item) in items.iter().enumerate() {
        match item.as_f64().map(|f| f as f32) {
            Some(f) if f.is_finite() => v[k] = f,
            _ => {
                return Err(FormatError::new(
                    file,
                    format!("{field}[{k}]"),
                    format!(
                        "expected a finite number, found {}",
                        socialteach_yarp::to_text(std::slice::from_ref(item))
                    ),
                ))
            }
        }
    }
    if let Some(k) = (9..17).find(|&k| !(0.0..=1.0).contains(&v[k])) {
        return Err(FormatError::new(
            file,
            format!("{field}[{k}]"),
            format!("eye score {}; scores are in [0, 1]", v[k]),
        ));
    }
    let at = |k: usize| [v[k], v[k + 1], v[k + 2], v[k + 3]];
    Ok(FaceLook {
        camera_from_head: [[v[0], v[1], v[2]], [v[3], v[4], v[5]], [v[6], v[7], v[8]]],
        eyes: [at(9), at(13)],
    })
}

fn parse_face(entries: &[Value], file: &Path, here: &str) -> Result<Box<[Keypoint; FACE_70]>> {
    if entries.len() != FACE_70 {
        return Err(FormatError::new(
            file,
            format!("{here}.Face"),
            format!("has {} keypoints; expected {FACE_70}", entries.len()),
        ));
    }
    let mut face = Box::new([Keypoint::MISSING; FACE_70]);
    for (k, entry) in entries.iter().enumerate() {
        let field = format!("{here}.Face[{k}]");
        let Some(xyc) = entry.as_list() else {
            return Err(FormatError::new(
                file,
                field,
                format!("expected a list (x y c), found {}", entry.kind()),
            ));
        };
        face[k] = triplet(xyc, file, &field)?;
    }
    Ok(face)
}

fn triplet(items: &[Value], file: &Path, field: &str) -> Result<Keypoint> {
    if items.len() != 3 {
        return Err(FormatError::new(
            file,
            field,
            format!("has {} values; expected 3 (x y confidence)", items.len()),
        ));
    }
    let mut v = [0f32; 3];
    for (j, (item, axis)) in items.iter().zip(["x", "y", "c"]).enumerate() {
        let Some(f) = item.as_f64() else {
            return Err(FormatError::new(
                file,
                format!("{field}.{axis}"),
                format!(
                    "expected a number, found {} {}",
                    item.kind(),
                    socialteach_yarp::to_text(std::slice::from_ref(item))
                ),
            ));
        };
        if !(f as f32).is_finite() {
            return Err(FormatError::new(
                file,
                format!("{field}.{axis}"),
                format!("{f} is not a finite 32-bit number"),
            ));
        }
        v[j] = f as f32;
    }
    if v[2] < 0.0 {
        return Err(FormatError::new(
            file,
            format!("{field}.c"),
            format!("confidence is {}; confidences must be >= 0", v[2]),
        ));
    }
    Ok(Keypoint::new(v[0], v[1], v[2]))
}

/// Writes people as a `target:o` bottle in text form (what yarpOpenPose would send).
pub fn to_bottle_text(people: &[Skeleton]) -> String {
    let person = |s: &Skeleton| {
        let mut parts: Vec<Value> = BODY_25_NAMES
            .iter()
            .zip(&s.body)
            .map(|(name, k)| {
                Value::List(vec![
                    Value::Str((*name).to_string()),
                    Value::Float(f64::from(k.x)),
                    Value::Float(f64::from(k.y)),
                    Value::Float(f64::from(k.c)),
                ])
            })
            .collect();
        if let Some(face) = &s.face {
            let mut list = vec![Value::Str("Face".into())];
            list.extend(face.iter().map(|k| {
                Value::List(vec![
                    Value::Float(f64::from(k.x)),
                    Value::Float(f64::from(k.y)),
                    Value::Float(f64::from(k.c)),
                ])
            }));
            parts.push(Value::List(list));
        }
        if let Some(look) = &s.look {
            let mut list = vec![Value::Str(FACE_LOOK.into())];
            list.extend(
                look.camera_from_head
                    .iter()
                    .flatten()
                    .chain(look.eyes.iter().flatten())
                    .map(|&x| Value::Float(f64::from(x))),
            );
            parts.push(Value::List(list));
        }
        if let Some(id) = s.id {
            parts.push(Value::List(vec![
                Value::Str(TRACK_ID.into()),
                Value::Int(i64::from(id)),
            ]));
        }
        Value::List(parts)
    };
    socialteach_yarp::to_text(&[Value::List(people.iter().map(person).collect())])
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn f() -> &'static Path {
        Path::new("target.txt")
    }

    fn sample_person(dx: f32, with_face: bool) -> Skeleton {
        let mut s = Skeleton::default();
        for (i, k) in s.body.iter_mut().enumerate().take(19) {
            *k = Keypoint::new(300.0 + dx + i as f32, 100.0 + 10.0 * i as f32, 0.8);
        }
        if with_face {
            let mut face = Box::new([Keypoint::MISSING; FACE_70]);
            for (i, k) in face.iter_mut().enumerate() {
                *k = Keypoint::new(290.0 + dx + i as f32 * 0.5, 95.0, 0.6);
            }
            s.face = Some(face);
        }
        s
    }

    #[test]
    fn the_track_id_goes_and_comes_back_and_a_bad_one_is_refused() {
        let mut person = sample_person(0.0, false);
        person.id = Some(7);
        let text = to_bottle_text(std::slice::from_ref(&person));
        assert!(text.contains("(Id 7))"), "{text}");
        assert_eq!(parse_bottle(&text, f()).unwrap(), vec![person]);
        let e = |t: &str| parse_bottle(t, f()).unwrap_err().to_string();
        assert!(e(&text.replace("(Id 7)", "(Id -1)")).contains("Id: -1 is not a track number"));
        assert!(e(&text.replace("(Id 7)", "(Id 7.5)")).contains("Id: expected an integer"));
        assert!(e(&text.replace("(Id 7)", "(Id 7 8)")).contains("has 2 values"));
        assert!(e(&text.replace("(Id 7)", "(Id 7) (Id 8)")).contains("Id: appears twice"));
        assert!(e(&text.replace("(Id 7)", "(Id 4294967296)")).contains("not a track number"));
    }

    #[test]
    fn round_trips_people() {
        let people = vec![sample_person(0.0, true), sample_person(150.5, false)];
        let text = to_bottle_text(&people);
        assert!(text.starts_with("(((Nose 300.0 100.0 0.800000011920929) (Neck 301.0"));
        assert_eq!(parse_bottle(&text, f()).unwrap(), people);
        // `yarp read` style: the whole bottle in one more pair of parentheses.
        assert_eq!(parse_bottle(&format!("({text})"), f()).unwrap(), people);
        assert!(parse_bottle("()", f()).unwrap().is_empty());
    }

    #[test]
    fn the_face_look_goes_and_comes_back_and_a_bad_one_is_refused() {
        let mut person = sample_person(0.0, true);
        person.look = Some(FaceLook {
            camera_from_head: [[1.0, 0.0, 0.0], [0.0, 0.5, -0.5], [0.0, 0.5, 0.5]],
            eyes: [[0.25, 0.0, 0.5, 1.0], [0.0, 0.75, 0.0, 0.125]],
        });
        let text = to_bottle_text(std::slice::from_ref(&person));
        assert!(text.contains("(FaceLook 1.0 0.0 0.0 0.0 0.5 -0.5 0.0 0.5 0.5 0.25"));
        assert_eq!(parse_bottle(&text, f()).unwrap(), vec![person]);
        let e = |t: &str| parse_bottle(t, f()).unwrap_err().to_string();
        assert!(e(&text.replace("0.75", "1.5")).contains("FaceLook[14]: eye score 1.5"));
        assert!(e(&text.replace("(FaceLook 1.0 ", "(FaceLook ")).contains("has 16 values"));
        assert!(
            e(&text.replace("0.125", "oops")).contains("FaceLook[16]: expected a finite number")
        );
    }

    #[test]
    fn reads_integers_and_partial_people() {
        let p = parse_bottle("(((Nose 320 240 1) (LWrist 10.5 20.25 0.3)))", f()).unwrap();
        assert_eq!(p.len(), 1);
        assert_eq!(p[0].body[0], Keypoint::new(320.0, 240.0, 1.0));
        assert_eq!(p[0].body[7], Keypoint::new(10.5, 20.25, 0.3));
        assert_eq!(p[0].count_detected(0.0), 2);
    }

    fn err(text: &str) -> String {
        parse_bottle(text, f()).unwrap_err().to_string()
    }

    #[test]
    fn rejects_bad_bottles() {
        assert_eq!(
            err("(((Nose 1.0 2.0)))"),
            "target.txt: person[0].Nose: has 2 values; expected 3 (x y confidence)"
        );
        assert_eq!(
            err("(((Nose 1.0 2.0 -0.1)))"),
            "target.txt: person[0].Nose.c: confidence is -0.1; confidences must be >= 0"
        );
        assert_eq!(
            err("(((Nose 1.0 nan 0.5)))"),
            "target.txt: person[0].Nose.y: NaN is not a finite 32-bit number"
        );
        assert_eq!(
            err("(((Nose 1.0 abc 0.5)))"),
            "target.txt: person[0].Nose.y: expected a number, found string abc"
        );
        assert!(err("(((Elbow 1 2 3)))").contains("unknown part \"Elbow\""));
        assert!(err("(((Nose 1 2 0.5) (Nose 1 2 0.5)))").contains("appears twice"));
        assert!(err("(((Face (1 2 3))))").contains("Face: has 1 keypoints; expected 70"));
        assert!(err("(((Nose 1 2 0.5))").contains("never closed"));
        assert!(err("1 2").contains("2 top-level values"));
    }

    proptest! {
        #[test]
        fn never_panics(text in "[()\" a-zA-Z0-9.-]{0,300}") {
            let _ = parse_bottle(&text, f());
        }
    }
}
