//! The binary Bottle codec (YARP 3.5 `BottleImpl::synch` / `read`, `Storable::createByCode`;
//! `shared/yarp/PROTOCOL.md` §6).
//!
//! A Bottle is `i32 (256 + S)`, `i32 N`, then N elements; S is the common element tag when every
//! element has the same non-list tag (then elements carry no tag of their own), else 0. Nested
//! lists repeat the count-and-elements part after their own element tag. The decoder reads every
//! tag YARP defines (int8/16/32/64, vocab, float32/64, string, blob, list, dict) and strips one
//! trailing NUL from strings (YARP 2 peers); the encoder writes int32 (int64 when the value does
//! not fit), float64, strings without NUL, and specialises homogeneous lists as YARP does.

use crate::bottle::{Value, MAX_DEPTH};
use std::io::Read;

/// Bottle tag: 8-bit integer.
pub const TAG_INT8: i32 = 32;
/// Bottle tag: 16-bit integer.
pub const TAG_INT16: i32 = 64;
/// Bottle tag: 32-bit integer.
pub const TAG_INT32: i32 = 1;
/// Bottle tag: 64-bit integer.
pub const TAG_INT64: i32 = 17;
/// Bottle tag: vocab.
pub const TAG_VOCAB32: i32 = 9;
/// Bottle tag: 32-bit float.
pub const TAG_FLOAT32: i32 = 128;
/// Bottle tag: 64-bit float.
pub const TAG_FLOAT64: i32 = 10;
/// Bottle tag: string.
pub const TAG_STRING: i32 = 4;
/// Bottle tag: blob.
pub const TAG_BLOB: i32 = 12;
/// Bottle tag: list (ORed with the element tag for homogeneous lists).
pub const TAG_LIST: i32 = 256;
/// Bottle tag: dictionary.
pub const TAG_DICT: i32 = 512;
const UNIT_MASK: i32 = !(TAG_LIST | TAG_DICT);

/// Why bytes are not a Bottle.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("binary bottle, byte {offset}: {message}")]
pub struct DecodeError {
    /// Offset of the first byte that could not be read (from the start of the Bottle).
    pub offset: usize,
    /// What is wrong.
    pub message: String,
}

/// Encodes `values` as one top-level Bottle.
pub fn encode(values: &[Value]) -> Vec<u8> {
    let mut out = Vec::with_capacity(16 + 8 * values.len());
    encode_into(&mut out, values);
    out
}

/// Appends the encoding of `values` (one top-level Bottle) to `out`.
pub fn encode_into(out: &mut Vec<u8>, values: &[Value]) {
    let spec = speciality(values);
    put_i32(out, TAG_LIST + spec);
    put_items(out, values, spec);
}

/// Decodes one Bottle that fills `bytes` exactly.
pub fn decode(bytes: &[u8]) -> Result<Vec<Value>, DecodeError> {
    let (values, used) = decode_prefix(bytes)?;
    if used != bytes.len() {
        return Err(DecodeError {
            offset: used,
            message: format!("{} bytes left after the bottle ends", bytes.len() - used),
        });
    }
    Ok(values)
}

/// Decodes the Bottle at the start of `bytes`; returns it and the number of bytes it used.
pub fn decode_prefix(bytes: &[u8]) -> Result<(Vec<Value>, usize), DecodeError> {
    let mut r = Reader {
        src: bytes,
        pos: 0,
        budget: bytes.len(),
    };
    let v = r.bottle()?;
    Ok((v, r.pos))
}

/// Reads one Bottle from a stream that has no framing (an RPC reply), reading at most
/// `max_bytes`; returns the values and the bytes consumed.
pub fn read_from<R: Read>(src: R, max_bytes: usize) -> Result<(Vec<Value>, usize), DecodeError> {
    let mut r = Reader {
        src,
        pos: 0,
        budget: max_bytes,
    };
    let v = r.bottle()?;
    Ok((v, r.pos))
}

fn tag_of(v: &Value) -> i32 {
    match v {
        Value::Int(i) => {
            if i32::try_from(*i).is_ok() {
                TAG_INT32
            } else {
                TAG_INT64
            }
        }
        Value::Float(_) => TAG_FLOAT64,
        Value::Str(_) => TAG_STRING,
        Value::Vocab(_) => TAG_VOCAB32,
        Value::Blob(_) => TAG_BLOB,
        Value::List(items) => TAG_LIST + speciality(items),
    }
}

/// The common tag of all elements when it is not a list tag, else 0 (`BottleImpl::subCode`).
fn speciality(values: &[Value]) -> i32 {
    let Some(first) = values.first() else {
        return 0;
    };
    let t = tag_of(first);
    if t & TAG_LIST != 0 {
        return 0;
    }
    if values[1..].iter().all(|v| tag_of(v) == t) {
        t
    } else {
        0
    }
}

fn put_i32(out: &mut Vec<u8>, v: i32) {
    out.extend_from_slice(&v.to_le_bytes());
}

fn put_len(out: &mut Vec<u8>, n: usize) {
    put_i32(out, i32::try_from(n).unwrap_or(i32::MAX));
}

fn put_items(out: &mut Vec<u8>, values: &[Value], spec: i32) {
    put_len(out, values.len());
    for v in values {
        let tag = tag_of(v);
        if spec == 0 {
            put_i32(out, tag);
        }
        put_raw(out, v, tag);
    }
}

fn put_raw(out: &mut Vec<u8>, v: &Value, tag: i32) {
    match v {
        Value::Int(i) => {
            if tag == TAG_INT32 {
                put_i32(out, *i as i32);
            } else {
                out.extend_from_slice(&i.to_le_bytes());
            }
        }
        Value::Float(f) => out.extend_from_slice(&f.to_le_bytes()),
        Value::Str(s) => {
            put_len(out, s.len());
            out.extend_from_slice(s.as_bytes());
        }
        Value::Vocab(s) => put_i32(out, vocab_code(s)),
        Value::Blob(b) => {
            put_len(out, b.len());
            out.extend_from_slice(b);
        }
        Value::List(items) => put_items(out, items, tag & UNIT_MASK),
    }
}

/// Packs up to 4 characters low byte first (`yarp::os::createVocab32`).
pub fn vocab_code(s: &str) -> i32 {
    let mut b = [0u8; 4];
    for (d, c) in b.iter_mut().zip(s.bytes()) {
        *d = c;
    }
    i32::from_le_bytes(b)
}

/// The characters of a vocab code, up to the first NUL.
pub fn vocab_text(code: i32) -> String {
    code.to_le_bytes()
        .iter()
        .take_while(|&&b| b != 0)
        .map(|&b| char::from(b))
        .collect()
}

struct Reader<R> {
    src: R,
    pos: usize,
    /// Bytes that may still be read.
    budget: usize,
}

fn fill<R: Read>(src: &mut R, buf: &mut [u8]) -> Result<(), String> {
    src.read_exact(buf).map_err(|e| {
        if e.kind() == std::io::ErrorKind::UnexpectedEof {
            "the bottle is cut short".to_string()
        } else {
            format!("reading the bottle failed: {e}")
        }
    })
}

impl<R: Read> Reader<R> {
    fn err(&self, message: impl Into<String>) -> DecodeError {
        DecodeError {
            offset: self.pos,
            message: message.into(),
        }
    }

    fn bytes(&mut self, n: usize) -> Result<Vec<u8>, DecodeError> {
        if n > self.budget {
            return Err(self.err(format!(
                "an item of {n} bytes is longer than what is left ({} bytes)",
                self.budget
            )));
        }
        let mut buf = vec![0u8; n];
        fill(&mut self.src, &mut buf).map_err(|m| self.err(m))?;
        self.pos += n;
        self.budget -= n;
        Ok(buf)
    }

    fn array<const N: usize>(&mut self) -> Result<[u8; N], DecodeError> {
        if N > self.budget {
            return Err(self.err("the bottle is cut short"));
        }
        let mut buf = [0u8; N];
        fill(&mut self.src, &mut buf).map_err(|m| self.err(m))?;
        self.pos += N;
        self.budget -= N;
        Ok(buf)
    }

    fn i32(&mut self) -> Result<i32, DecodeError> {
        Ok(i32::from_le_bytes(self.array()?))
    }

    fn len(&mut self, what: &str) -> Result<usize, DecodeError> {
        let at = self.pos;
        let n = self.i32()?;
        usize::try_from(n).map_err(|_| DecodeError {
            offset: at,
            message: format!("negative {what} length {n}"),
        })
    }

    fn bottle(&mut self) -> Result<Vec<Value>, DecodeError> {
        let at = self.pos;
        let code = self.i32()?;
        if code & TAG_LIST == 0 && code != 0 {
            return Err(DecodeError {
                offset: at,
                message: format!("bottle code {code} is not a list code (256 + element tag)"),
            });
        }
        self.items(code & UNIT_MASK, 0)
    }

    fn items(&mut self, spec: i32, depth: usize) -> Result<Vec<Value>, DecodeError> {
        if depth > MAX_DEPTH {
            return Err(self.err(format!("lists nested deeper than {MAX_DEPTH}")));
        }
        let n = self.len("list")?;
        // A count that the bytes left cannot hold is a lie: refuse it before allocating.
        let min_size = match spec {
            0 => 5, // a tag and at least one byte
            TAG_INT8 => 1,
            TAG_INT16 => 2,
            TAG_INT64 | TAG_FLOAT64 => 8,
            _ => 4,
        };
        if n.saturating_mul(min_size) > self.budget {
            return Err(self.err(format!(
                "list claims {n} elements but only {} bytes are left",
                self.budget
            )));
        }
        let mut out = Vec::with_capacity(n.min(4096));
        for _ in 0..n {
            let at = self.pos;
            let tag = if spec == 0 { self.i32()? } else { spec };
            if !is_scalar_tag(tag) && tag & TAG_LIST == 0 {
                return Err(DecodeError {
                    offset: at,
                    message: format!("unknown element tag {tag}"),
                });
            }
            out.push(self.raw(tag, depth)?);
        }
        Ok(out)
    }

    fn raw(&mut self, tag: i32, depth: usize) -> Result<Value, DecodeError> {
        Ok(match tag {
            TAG_INT8 => Value::Int(i8::from_le_bytes(self.array()?).into()),
            TAG_INT16 => Value::Int(i16::from_le_bytes(self.array()?).into()),
            TAG_INT32 => Value::Int(self.i32()?.into()),
            TAG_INT64 => Value::Int(i64::from_le_bytes(self.array()?)),
            TAG_VOCAB32 => Value::Vocab(vocab_text(self.i32()?)),
            TAG_FLOAT32 => Value::Float(f32::from_le_bytes(self.array()?).into()),
            TAG_FLOAT64 => Value::Float(f64::from_le_bytes(self.array()?)),
            TAG_STRING => {
                let n = self.len("string")?;
                let at = self.pos;
                let mut b = self.bytes(n)?;
                if b.last() == Some(&0) {
                    b.pop();
                }
                Value::Str(String::from_utf8(b).map_err(|_| DecodeError {
                    offset: at,
                    message: "string is not UTF-8".into(),
                })?)
            }
            TAG_BLOB => {
                let n = self.len("blob")?;
                Value::Blob(self.bytes(n)?)
            }
            t if t & TAG_DICT != 0 && t & TAG_LIST != 0 => {
                // A dict's payload is a whole Bottle (a Property written as its text bottle).
                let code = self.i32()?;
                Value::List(self.items(code & UNIT_MASK, depth + 1)?)
            }
            t if t & TAG_LIST != 0 => {
                let sub = t & UNIT_MASK;
                if sub != 0 && !is_scalar_tag(sub) {
                    return Err(self.err(format!("list specialised on unknown tag {sub}")));
                }
                Value::List(self.items(sub, depth + 1)?)
            }
            t => return Err(self.err(format!("unknown element tag {t}"))),
        })
    }
}

fn is_scalar_tag(t: i32) -> bool {
    matches!(
        t,
        TAG_INT8
            | TAG_INT16
            | TAG_INT32
            | TAG_INT64
            | TAG_VOCAB32
            | TAG_FLOAT32
            | TAG_FLOAT64
            | TAG_STRING
            | TAG_BLOB
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bottle::parse_text;
    use proptest::prelude::*;

    fn hex(s: &str) -> Vec<u8> {
        s.split_whitespace()
            .map(|b| u8::from_str_radix(b, 16).unwrap())
            .collect()
    }

    /// Byte strings captured from YARP 3.5 (`shared/yarp/PROTOCOL.md` §6).
    #[test]
    fn matches_captured_bytes() {
        let cases = [
            (
                "hello world",
                "04 01 00 00 02 00 00 00 05 00 00 00 68 65 6c 6c 6f 05 00 00 00 77 6f 72 6c 64",
            ),
            (
                "1 2 3",
                "01 01 00 00 03 00 00 00 01 00 00 00 02 00 00 00 03 00 00 00",
            ),
            (
                "1.5 2.5",
                "0a 01 00 00 02 00 00 00 00 00 00 00 00 00 f8 3f 00 00 00 00 00 00 04 40",
            ),
            (
                r#"42 -7 3.14159 "a string" word (nested 1 2 (deep 2.5)) [vocb] {1 2 255}"#,
                "00 01 00 00 08 00 00 00 01 00 00 00 2a 00 00 00 01 00 00 00 f9 ff ff ff \
                 0a 00 00 00 6e 86 1b f0 f9 21 09 40 04 00 00 00 08 00 00 00 \
                 61 20 73 74 72 69 6e 67 04 00 00 00 04 00 00 00 77 6f 72 64 \
                 00 01 00 00 04 00 00 00 04 00 00 00 06 00 00 00 6e 65 73 74 65 64 \
                 01 00 00 00 01 00 00 00 01 00 00 00 02 00 00 00 00 01 00 00 02 00 00 00 \
                 04 00 00 00 04 00 00 00 64 65 65 70 0a 00 00 00 00 00 00 00 00 00 04 40 \
                 09 00 00 00 76 6f 63 62 0c 00 00 00 03 00 00 00 01 02 ff",
            ),
        ];
        for (text, bytes) in cases {
            let v = parse_text(text).unwrap();
            let b = hex(bytes);
            assert_eq!(encode(&v), b, "{text}");
            assert_eq!(decode(&b).unwrap(), v, "{text}");
        }
    }

    #[test]
    fn reads_every_tag_and_yarp2_strings() {
        let mut b = Vec::new();
        put_i32(&mut b, TAG_LIST);
        put_i32(&mut b, 6);
        put_i32(&mut b, TAG_INT8);
        b.push(0xfe);
        put_i32(&mut b, TAG_INT16);
        b.extend_from_slice(&(-300i16).to_le_bytes());
        put_i32(&mut b, TAG_FLOAT32);
        b.extend_from_slice(&0.5f32.to_le_bytes());
        put_i32(&mut b, TAG_STRING);
        put_i32(&mut b, 4);
        b.extend_from_slice(b"abc\0");
        put_i32(&mut b, TAG_LIST | TAG_DICT);
        put_i32(&mut b, TAG_LIST);
        put_i32(&mut b, 1);
        put_i32(&mut b, TAG_LIST + TAG_INT64);
        put_i32(&mut b, 2);
        b.extend_from_slice(&5i64.to_le_bytes());
        b.extend_from_slice(&(1i64 << 40).to_le_bytes());
        put_i32(&mut b, TAG_LIST + TAG_FLOAT32);
        put_i32(&mut b, 1);
        b.extend_from_slice(&2.0f32.to_le_bytes());
        let v = decode(&b).unwrap();
        assert_eq!(
            v,
            vec![
                Value::Int(-2),
                Value::Int(-300),
                Value::Float(0.5),
                Value::Str("abc".into()),
                Value::List(vec![Value::List(vec![Value::Int(5), Value::Int(1 << 40)])]),
                Value::List(vec![Value::Float(2.0)]),
            ]
        );
    }

    #[test]
    fn bad_bytes_say_what_and_where() {
        let e = decode(&hex("01 01 00 00 03 00 00 00 01 00 00 00")).unwrap_err();
        assert!(e.message.contains("claims 3 elements"), "{e}");
        let e = decode(&hex("00 01 00 00 01 00 00 00 01 00 00 00 02 00")).unwrap_err();
        assert!(e.message.contains("cut short"), "{e}");
        let e = decode(&hex("00 01 00 00 01 00 00 00 07 00 00 00 00")).unwrap_err();
        assert_eq!(e.offset, 8);
        assert!(e.message.contains("unknown element tag 7"), "{e}");
        let e = decode(&hex("04 01 00 00 01 00 00 00 ff ff ff ff")).unwrap_err();
        assert!(e.message.contains("negative string length"), "{e}");
        let e = decode(&hex("04 01 00 00 01 00 00 00 00 00 00 7f")).unwrap_err();
        assert!(e.message.contains("longer than what is left"), "{e}");
        let e = decode(&hex("01 01 00 00 00 00 00 00 00")).unwrap_err();
        assert!(e.message.contains("left after"), "{e}");
        // Deep nesting is refused, not recursed into without end.
        let mut deep = Vec::new();
        put_i32(&mut deep, TAG_LIST);
        for _ in 0..(MAX_DEPTH + 2) {
            put_i32(&mut deep, 1);
            put_i32(&mut deep, TAG_LIST);
        }
        put_i32(&mut deep, 0);
        assert!(decode(&deep).unwrap_err().message.contains("nested"));
    }

    #[test]
    fn reads_from_a_stream_without_framing() {
        let v = parse_text("[ver] 1 2 3").unwrap();
        let mut bytes = encode(&v);
        bytes.extend_from_slice(b"YA\0\0\0\0RP");
        let mut cursor = std::io::Cursor::new(bytes);
        let (back, used) = read_from(&mut cursor, 1 << 20).unwrap();
        assert_eq!(back, v);
        assert_eq!(used, 40);
        let mut rest = Vec::new();
        cursor.read_to_end(&mut rest).unwrap();
        assert_eq!(rest, b"YA\0\0\0\0RP");
    }

    fn value() -> impl Strategy<Value = Value> {
        let leaf = prop_oneof![
            any::<i64>().prop_map(Value::Int),
            any::<i32>().prop_map(|i| Value::Int(i.into())),
            any::<f64>()
                .prop_filter("NaN never equals itself", |f| !f.is_nan())
                .prop_map(Value::Float),
            "[^\0]{0,8}".prop_map(Value::Str),
            "[a-z0-9]{0,4}".prop_map(Value::Vocab),
            proptest::collection::vec(any::<u8>(), 0..8).prop_map(Value::Blob),
        ];
        leaf.prop_recursive(4, 32, 6, |inner| {
            proptest::collection::vec(inner, 0..6).prop_map(Value::List)
        })
    }

    proptest! {
        #[test]
        fn binary_round_trips(values in proptest::collection::vec(value(), 0..6)) {
            let b = encode(&values);
            prop_assert_eq!(decode(&b).unwrap(), values);
        }

        #[test]
        fn never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
            let _ = decode(&bytes);
        }
    }
}
