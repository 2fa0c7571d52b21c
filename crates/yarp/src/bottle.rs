use std::fmt::Write as _;

/// Deepest list nesting accepted by the text parser (keeps hostile input off the stack).
pub const MAX_DEPTH: usize = 64;

/// A Bottle value.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// Any YARP integer (int8 ... int64).
    Int(i64),
    /// float32 or float64.
    Float(f64),
    /// A string.
    Str(String),
    /// A vocab: up to 4 ASCII characters packed in an i32 (`[ok]`, `[rgb]`).
    Vocab(String),
    /// Raw bytes.
    Blob(Vec<u8>),
    /// A nested list.
    List(Vec<Value>),
}

impl Value {
    /// The list, if this is one.
    pub fn as_list(&self) -> Option<&[Value]> {
        match self {
            Value::List(v) => Some(v),
            _ => None,
        }
    }

    /// The string, if this is one.
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Value::Str(s) => Some(s),
            _ => None,
        }
    }

    /// The value as a number: ints and floats both convert (YARP's `asFloat64`).
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Value::Int(i) => Some(*i as f64),
            Value::Float(f) => Some(*f),
            _ => None,
        }
    }

    /// Short name of the value's type, for error messages.
    pub fn kind(&self) -> &'static str {
        match self {
            Value::Int(_) => "int",
            Value::Float(_) => "float",
            Value::Str(_) => "string",
            Value::Vocab(_) => "vocab",
            Value::Blob(_) => "blob",
            Value::List(_) => "list",
        }
    }
}

/// Why a text Bottle could not be read.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("line {line}, column {column}: {message}")]
pub struct BottleError {
    /// Line of the problem (from 1).
    pub line: usize,
    /// Column of the problem (from 1).
    pub column: usize,
    /// What is wrong.
    pub message: String,
}

/// Parses the text form of a Bottle: the top-level values, space separated.
pub fn parse_text(text: &str) -> Result<Vec<Value>, BottleError> {
    let mut p = Parser {
        src: text,
        bytes: text.as_bytes(),
        pos: 0,
    };
    let values = p.values(0)?;
    if p.pos < p.bytes.len() {
        return Err(p.error("unexpected ')' with no open list"));
    }
    Ok(values)
}

/// Writes values in the text form that [`parse_text`] (and YARP) read back.
pub fn to_text(values: &[Value]) -> String {
    let mut out = String::new();
    write_values(&mut out, values);
    out
}

fn write_values(out: &mut String, values: &[Value]) {
    for (i, v) in values.iter().enumerate() {
        if i > 0 {
            out.push(' ');
        }
        write_value(out, v);
    }
}

fn write_value(out: &mut String, v: &Value) {
    match v {
        Value::Int(i) => {
            let _ = write!(out, "{i}");
        }
        Value::Float(f) => {
            if f.is_nan() {
                out.push_str("nan");
            } else if f.is_infinite() {
                out.push_str(if *f > 0.0 { "inf" } else { "-inf" });
            } else {
                // `{:?}` is the shortest text that reads back to the same f64 and always
                // carries a '.' or an exponent, so it stays a float.
                let _ = write!(out, "{f:?}");
            }
        }
        Value::Str(s) => {
            if is_bare_word(s) {
                out.push_str(s);
            } else {
                out.push('"');
                for c in s.chars() {
                    match c {
                        '"' => out.push_str("\\\""),
                        '\\' => out.push_str("\\\\"),
                        '\n' => out.push_str("\\n"),
                        '\r' => out.push_str("\\r"),
                        '\t' => out.push_str("\\t"),
                        '\0' => out.push_str("\\0"),
                        c => out.push(c),
                    }
                }
                out.push('"');
            }
        }
        Value::Vocab(s) => {
            let _ = write!(out, "[{s}]");
        }
        Value::Blob(b) => {
            out.push('{');
            for (i, byte) in b.iter().enumerate() {
                if i > 0 {
                    out.push(' ');
                }
                let _ = write!(out, "{byte}");
            }
            out.push('}');
        }
        Value::List(items) => {
            out.push('(');
            write_values(out, items);
            out.push(')');
        }
    }
}

/// A string that reads back as itself without quotes.
fn is_bare_word(s: &str) -> bool {
    let mut chars = s.chars();
    let Some(first) = chars.next() else {
        return false;
    };
    (first.is_ascii_alphabetic() || first == '/' || first == '_')
        && s.chars()
            .all(|c| c.is_ascii_graphic() && !is_delimiter(c) && c != '\\')
        && matches!(classify_word(s), Word::Str)
}

fn is_delimiter(c: char) -> bool {
    matches!(c, '(' | ')' | '[' | ']' | '{' | '}' | '"')
}

enum Word {
    Int(i64),
    Float(f64),
    Vocab(&'static str),
    Str,
    BadInt,
}

fn classify_word(w: &str) -> Word {
    match w {
        "true" => return Word::Vocab("1"),
        "false" => return Word::Vocab(""),
        "inf" | "+inf" => return Word::Float(f64::INFINITY),
        "-inf" => return Word::Float(f64::NEG_INFINITY),
        "nan" | "-nan" => return Word::Float(f64::NAN),
        _ => {}
    }
    let digits = w.strip_prefix(['+', '-']).unwrap_or(w);
    if !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit()) {
        return w.parse().map_or(Word::BadInt, Word::Int);
    }
    let starts_numeric = digits
        .bytes()
        .next()
        .is_some_and(|b| b.is_ascii_digit() || b == b'.');
    if starts_numeric
        && digits
            .bytes()
            .all(|b| b.is_ascii_digit() || matches!(b, b'.' | b'e' | b'E' | b'+' | b'-'))
    {
        if let Ok(f) = w.parse::<f64>() {
            return Word::Float(f);
        }
    }
    Word::Str
}

struct Parser<'a> {
    src: &'a str,
    bytes: &'a [u8],
    pos: usize,
}

impl Parser<'_> {
    fn error(&self, message: impl Into<String>) -> BottleError {
        let upto = &self.src[..self.pos.min(self.src.len())];
        let line = upto.matches('\n').count() + 1;
        let column = upto.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        BottleError {
            line,
            column,
            message: message.into(),
        }
    }

    fn skip_ws(&mut self) {
        while self.pos < self.bytes.len() && self.bytes[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
    }

    /// Values until end of input or a ')' (left unconsumed).
    fn values(&mut self, depth: usize) -> Result<Vec<Value>, BottleError> {
        let mut out = Vec::new();
        loop {
            self.skip_ws();
            match self.bytes.get(self.pos) {
                None | Some(b')') => return Ok(out),
                Some(_) => out.push(self.value(depth)?),
            }
        }
    }

    fn value(&mut self, depth: usize) -> Result<Value, BottleError> {
        match self.bytes[self.pos] {
            b'(' => {
                if depth >= MAX_DEPTH {
                    return Err(self.error(format!("lists nested deeper than {MAX_DEPTH}")));
                }
                let open = self.pos;
                self.pos += 1;
                let items = self.values(depth + 1)?;
                if self.pos >= self.bytes.len() {
                    self.pos = open;
                    return Err(self.error("list opened here is never closed"));
                }
                self.pos += 1;
                Ok(Value::List(items))
            }
            b'"' => self.quoted(),
            b'[' => {
                let open = self.pos;
                let end = self.src[open..].find(']').map(|i| open + i);
                let Some(end) = end else {
                    return Err(self.error("vocab '[' is never closed"));
                };
                let word = &self.src[open + 1..end];
                if word.len() > 4 || !word.bytes().all(|b| b.is_ascii_graphic()) {
                    return Err(self.error(format!(
                        "vocab [{word}] must be at most 4 printable ASCII characters"
                    )));
                }
                self.pos = end + 1;
                Ok(Value::Vocab(word.to_string()))
            }
            b'{' => {
                let open = self.pos;
                let Some(end) = self.src[open..].find('}').map(|i| open + i) else {
                    return Err(self.error("blob '{' is never closed"));
                };
                let mut blob = Vec::new();
                for tok in self.src[open + 1..end].split_ascii_whitespace() {
                    match tok.parse::<u8>() {
                        Ok(b) => blob.push(b),
                        Err(_) => {
                            return Err(self
                                .error(format!("blob byte {tok:?} is not an integer in 0..=255")))
                        }
                    }
                }
                self.pos = end + 1;
                Ok(Value::Blob(blob))
            }
            b']' | b'}' => {
                Err(self.error(format!("unexpected '{}'", char::from(self.bytes[self.pos]))))
            }
            _ => {
                let start = self.pos;
                while self.pos < self.bytes.len() {
                    let b = self.bytes[self.pos];
                    if b.is_ascii_whitespace() || (b.is_ascii() && is_delimiter(char::from(b))) {
                        break;
                    }
                    self.pos += 1;
                }
                let word = &self.src[start..self.pos];
                match classify_word(word) {
                    Word::Int(i) => Ok(Value::Int(i)),
                    Word::Float(f) => Ok(Value::Float(f)),
                    Word::Vocab(v) => Ok(Value::Vocab(v.to_string())),
                    Word::Str => Ok(Value::Str(word.to_string())),
                    Word::BadInt => {
                        self.pos = start;
                        Err(self.error(format!("integer {word} does not fit in 64 bits")))
                    }
                }
            }
        }
    }

    fn quoted(&mut self) -> Result<Value, BottleError> {
        let open = self.pos;
        self.pos += 1;
        let mut s = String::new();
        let mut chars = self.src[self.pos..].char_indices();
        while let Some((i, c)) = chars.next() {
            match c {
                '"' => {
                    self.pos += i + 1;
                    return Ok(Value::Str(s));
                }
                '\\' => match chars.next() {
                    Some((_, 'n')) => s.push('\n'),
                    Some((_, 'r')) => s.push('\r'),
                    Some((_, 't')) => s.push('\t'),
                    Some((_, '0')) => s.push('\0'),
                    Some((_, c @ ('"' | '\\'))) => s.push(c),
                    Some((_, c)) => {
                        s.push('\\');
                        s.push(c);
                    }
                    None => break,
                },
                c => s.push(c),
            }
        }
        self.pos = open;
        Err(self.error("string opened here is never closed"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn parses_every_kind() {
        let v =
            parse_text(r#"1 -2 3.5 1e3 word "two words" [ok] {1 2 255} (a (b 2.0)) true"#).unwrap();
        assert_eq!(
            v,
            vec![
                Value::Int(1),
                Value::Int(-2),
                Value::Float(3.5),
                Value::Float(1000.0),
                Value::Str("word".into()),
                Value::Str("two words".into()),
                Value::Vocab("ok".into()),
                Value::Blob(vec![1, 2, 255]),
                Value::List(vec![
                    Value::Str("a".into()),
                    Value::List(vec![Value::Str("b".into()), Value::Float(2.0)])
                ]),
                Value::Vocab("1".into()),
            ]
        );
    }

    #[test]
    fn prints_yarp_text() {
        let v = vec![
            Value::List(vec![
                Value::Str("Nose".into()),
                Value::Float(320.0),
                Value::Int(3),
            ]),
            Value::Str("hand made\0".into()),
            Value::Str("12".into()),
            Value::Vocab("rgb".into()),
        ];
        assert_eq!(to_text(&v), r#"(Nose 320.0 3) "hand made\0" "12" [rgb]"#);
        assert_eq!(parse_text(&to_text(&v)).unwrap(), v);
    }

    #[test]
    fn errors_name_the_place() {
        let e = parse_text("(a b\n (c 1.0)").unwrap_err();
        assert_eq!((e.line, e.column), (1, 1));
        assert!(e.message.contains("never closed"));
        let e = parse_text("(a) )").unwrap_err();
        assert_eq!((e.line, e.column), (1, 5));
        assert!(parse_text("\"abc").is_err());
        assert!(parse_text("[toolong]").is_err());
        assert!(parse_text("{1 256}").is_err());
        assert!(parse_text("99999999999999999999").is_err());
        let deep = "(".repeat(MAX_DEPTH + 1) + &")".repeat(MAX_DEPTH + 1);
        assert!(parse_text(&deep).unwrap_err().message.contains("nested"));
    }

    fn value() -> impl Strategy<Value = Value> {
        let leaf = prop_oneof![
            any::<i64>().prop_map(Value::Int),
            any::<f64>()
                .prop_filter("NaN never equals itself", |f| !f.is_nan())
                .prop_map(Value::Float),
            ".*".prop_map(Value::Str),
            "[a-z0-9]{0,4}".prop_map(Value::Vocab),
            proptest::collection::vec(any::<u8>(), 0..8).prop_map(Value::Blob),
        ];
        leaf.prop_recursive(4, 32, 6, |inner| {
            proptest::collection::vec(inner, 0..6).prop_map(Value::List)
        })
    }

    proptest! {
        #[test]
        fn text_round_trips(values in proptest::collection::vec(value(), 0..6)) {
            let text = to_text(&values);
            let back = parse_text(&text).unwrap();
            // "" vocab prints as [] and "1"/"" come back from true/false only when typed so.
            prop_assert_eq!(back, values);
        }

        #[test]
        fn never_panics(text in ".{0,200}") {
            let _ = parse_text(&text);
        }

        #[test]
        fn never_panics_on_bottle_like(text in "[()\\[\\]{}\" a-z0-9.e+-]{0,200}") {
            let _ = parse_text(&text);
        }
    }
}
