//! CDR (XCDR1, either endianness) decoding bounded by the message's own bytes: every declared
//! length (a string's, a sequence's) is checked against the bytes left in the message before
//! anything is read or allocated for it.
//!
//! Why not the `cdr` crate's decoder: `cdr` 0.2.4 `deserialize` reads a string by allocating
//! (and zeroing) the declared length, up to 4 GiB, before reading it, and its `Bounded` size
//! limit is checked only after that allocation (`Deserializer::read_vec`), so a bound does not
//! help. The layout here is the one `cdr` writes and reads (the 4-byte encapsulation header,
//! then each primitive aligned to its size from the end of that header, a string as a `u32`
//! length counting its NUL then the bytes, a sequence as a `u32` count then the elements, a
//! fixed array or a struct as its elements with no length), so a valid message decodes to the
//! same value (`msgs::tests` check it against `cdr::deserialize`). `cdr` still writes our
//! messages (`msgs::to_cdr`).

use serde::de::{self, DeserializeSeed, SeqAccess, Visitor};

/// Why a message does not decode.
#[derive(Debug)]
pub(crate) struct Error(pub(crate) String);

impl std::fmt::Display for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Error {}

impl de::Error for Error {
    fn custom<T: std::fmt::Display>(msg: T) -> Self {
        Error(msg.to_string())
    }
}

type Result<T> = std::result::Result<T, Error>;

/// Bytes of the encapsulation header (representation identifier and options).
const ENCAPSULATION: usize = 4;

/// A `T` from a CDR message with its encapsulation header (`CDR_BE` / `CDR_LE`, or their
/// parameter-list forms, read as `cdr` reads them). Bytes after the value are ignored (ROS 2
/// pads messages to 4 bytes).
pub(crate) fn from_bytes<'de, T: de::Deserialize<'de>>(bytes: &'de [u8]) -> Result<T> {
    let Some(head) = bytes.get(..ENCAPSULATION) else {
        return Err(Error(format!(
            "{} bytes: shorter than the {ENCAPSULATION}-byte encapsulation header",
            bytes.len()
        )));
    };
    let big = match head[1] {
        0 | 2 => true,
        1 | 3 => false,
        other => {
            return Err(Error(format!(
            "encapsulation {:#04x} {other:#04x}: expected CDR_BE (0x00 0x00) or CDR_LE (0x00 0x01)",
            head[0]
        )))
        }
    };
    let mut r = Reader {
        data: &bytes[ENCAPSULATION..],
        pos: 0,
        big,
    };
    T::deserialize(&mut r)
}

/// The message after its encapsulation header; `pos` counts from there (CDR aligns from it).
struct Reader<'de> {
    data: &'de [u8],
    pos: usize,
    big: bool,
}

impl<'de> Reader<'de> {
    fn left(&self) -> usize {
        self.data.len() - self.pos
    }

    /// The offset in the whole message (with its header), for errors.
    fn at(&self) -> usize {
        self.pos + ENCAPSULATION
    }

    fn take(&mut self, n: usize) -> Result<&'de [u8]> {
        if n > self.left() {
            return Err(Error(format!(
                "the message ends at byte {}: {n} more bytes needed at byte {} (cut short?)",
                self.data.len() + ENCAPSULATION,
                self.at()
            )));
        }
        let s = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    /// `N` bytes aligned to `N`.
    fn word<const N: usize>(&mut self) -> Result<[u8; N]> {
        let pad = (N - self.pos % N) % N;
        self.take(pad)?;
        let mut w = [0u8; N];
        w.copy_from_slice(self.take(N)?);
        Ok(w)
    }

    fn u32(&mut self) -> Result<u32> {
        let w = self.word::<4>()?;
        Ok(if self.big {
            u32::from_be_bytes(w)
        } else {
            u32::from_le_bytes(w)
        })
    }

    /// A declared length, refused when it is more than the bytes left (each element or byte of
    /// what it counts takes at least one byte).
    fn length(&mut self, what: &str, unit: &str) -> Result<usize> {
        let at = self.at();
        let n = self.u32()? as usize;
        if n > self.left() {
            return Err(Error(format!(
                "a {what} of {n} {unit} declared at byte {at}, with only {} bytes left in the message",
                self.left()
            )));
        }
        Ok(n)
    }

    /// A string's bytes without its terminating NUL (the last byte, as `cdr` drops it).
    fn string(&mut self) -> Result<&'de str> {
        let at = self.at();
        let n = self.length("string", "bytes")?;
        let b = self.take(n)?;
        let b = b.split_last().map_or(b, |(_, rest)| rest);
        std::str::from_utf8(b).map_err(|e| Error(format!("the string at byte {at}: {e}")))
    }
}

macro_rules! number {
    ($method:ident, $visit:ident, $t:ty) => {
        fn $method<V: Visitor<'de>>(self, v: V) -> Result<V::Value> {
            let w = self.word::<{ std::mem::size_of::<$t>() }>()?;
            v.$visit(if self.big {
                <$t>::from_be_bytes(w)
            } else {
                <$t>::from_le_bytes(w)
            })
        }
    };
}

fn unsupported<T>(what: &str) -> Result<T> {
    Err(Error(format!(
        "{what}: not a type of the ROS 2 messages read here"
    )))
}

impl<'de> de::Deserializer<'de> for &mut Reader<'de> {
    type Error = Error;

    number!(deserialize_u8, visit_u8, u8);
    number!(deserialize_u16, visit_u16, u16);
    number!(deserialize_u32, visit_u32, u32);
    number!(deserialize_u64, visit_u64, u64);
    number!(deserialize_i8, visit_i8, i8);
    number!(deserialize_i16, visit_i16, i16);
    number!(deserialize_i32, visit_i32, i32);
    number!(deserialize_i64, visit_i64, i64);
    number!(deserialize_f32, visit_f32, f32);
    number!(deserialize_f64, visit_f64, f64);

    fn deserialize_bool<V: Visitor<'de>>(self, v: V) -> Result<V::Value> {
        let at = self.at();
        match self.take(1)?[0] {
            0 => v.visit_bool(false),
            1 => v.visit_bool(true),
            other => Err(Error(format!(
                "a bool of {other} at byte {at}: expected 0 or 1"
            ))),
        }
    }

    fn deserialize_char<V: Visitor<'de>>(self, v: V) -> Result<V::Value> {
        let at = self.at();
        let c = self.take(1)?[0];
        if c.is_ascii() {
            v.visit_char(char::from(c))
        } else {
            Err(Error(format!("a char of {c:#04x} at byte {at}: not ASCII")))
        }
    }

    fn deserialize_str<V: Visitor<'de>>(self, v: V) -> Result<V::Value> {
        v.visit_borrowed_str(self.string()?)
    }

    fn deserialize_string<V: Visitor<'de>>(self, v: V) -> Result<V::Value> {
        v.visit_borrowed_str(self.string()?)
    }

    fn deserialize_bytes<V: Visitor<'de>>(self, v: V) -> Result<V::Value> {
        let n = self.length("byte string", "bytes")?;
        v.visit_borrowed_bytes(self.take(n)?)
    }

    fn deserialize_byte_buf<V: Visitor<'de>>(self, v: V) -> Result<V::Value> {
        self.deserialize_bytes(v)
    }

    fn deserialize_unit<V: Visitor<'de>>(self, v: V) -> Result<V::Value> {
        v.visit_unit()
    }

    fn deserialize_unit_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        v: V,
    ) -> Result<V::Value> {
        v.visit_unit()
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        v: V,
    ) -> Result<V::Value> {
        v.visit_newtype_struct(self)
    }

    fn deserialize_seq<V: Visitor<'de>>(self, v: V) -> Result<V::Value> {
        // Our sequences' elements take at least a byte each, so a count beyond the bytes left
        // cannot be read; serde preallocates at most 1 MiB of a count anyway.
        let n = self.length("sequence", "elements")?;
        self.deserialize_tuple(n, v)
    }

    fn deserialize_tuple<V: Visitor<'de>>(self, len: usize, v: V) -> Result<V::Value> {
        v.visit_seq(Elements { r: self, len })
    }

    fn deserialize_tuple_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        len: usize,
        v: V,
    ) -> Result<V::Value> {
        self.deserialize_tuple(len, v)
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        fields: &'static [&'static str],
        v: V,
    ) -> Result<V::Value> {
        self.deserialize_tuple(fields.len(), v)
    }

    fn deserialize_option<V: Visitor<'de>>(self, _v: V) -> Result<V::Value> {
        unsupported("an option")
    }

    fn deserialize_map<V: Visitor<'de>>(self, _v: V) -> Result<V::Value> {
        unsupported("a map")
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        name: &'static str,
        _variants: &'static [&'static str],
        _v: V,
    ) -> Result<V::Value> {
        unsupported(&format!("the enum {name}"))
    }

    fn deserialize_identifier<V: Visitor<'de>>(self, _v: V) -> Result<V::Value> {
        unsupported("an identifier")
    }

    fn deserialize_ignored_any<V: Visitor<'de>>(self, _v: V) -> Result<V::Value> {
        unsupported("an ignored field")
    }

    fn deserialize_any<V: Visitor<'de>>(self, _v: V) -> Result<V::Value> {
        unsupported("a self-describing value")
    }

    fn is_human_readable(&self) -> bool {
        false
    }
}

/// The elements of a sequence, fixed array or struct.
struct Elements<'a, 'de> {
    r: &'a mut Reader<'de>,
    len: usize,
}

impl<'de> SeqAccess<'de> for Elements<'_, 'de> {
    type Error = Error;

    fn next_element_seed<T: DeserializeSeed<'de>>(&mut self, seed: T) -> Result<Option<T::Value>> {
        if self.len == 0 {
            return Ok(None);
        }
        self.len -= 1;
        seed.deserialize(&mut *self.r).map(Some)
    }

    fn size_hint(&self) -> Option<usize> {
        Some(self.len)
    }
}
