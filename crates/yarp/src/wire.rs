//! Framing of the tcp and text carriers (`shared/yarp/PROTOCOL.md` §1, §3-5, §7).
//!
//! tcp: an 8-byte carrier header, the sender's name, an 8-byte reply; then each message is an
//! index (block lengths), the blocks (a port command, then the payload), and an ack from the
//! receiver. Text carriers (`CONNECT `, `CONNACK `) send one command line and one Bottle line per
//! message; `CONNACK` answers every message with an optional reply line and `<ACK>`.

use crate::error::{Error, Result};
use std::io::{BufRead, Read, Write};

/// Largest message accepted on any connection (a 4K RGB frame is 25 MB).
pub const MAX_MESSAGE: usize = 64 << 20;
/// Longest sender name accepted (YARP caps it at 1000 bytes).
pub const MAX_NAME: usize = 1000;
/// Longest text line accepted on a text carrier.
pub const MAX_LINE: usize = 1 << 20;

/// `YA <n> RP`.
pub fn yarp_number(n: i32) -> [u8; 8] {
    let b = n.to_le_bytes();
    [b'Y', b'A', b[0], b[1], b[2], b[3], b'R', b'P']
}

/// The number inside `YA <n> RP`, or `None` when the 8 bytes are not one.
pub fn parse_yarp_number(b: &[u8; 8]) -> Option<i32> {
    (b[0] == b'Y' && b[1] == b'A' && b[6] == b'R' && b[7] == b'P')
        .then(|| i32::from_le_bytes([b[2], b[3], b[4], b[5]]))
}

/// Carrier header of tcp with acks (7777 + 3 + 128), what YARP's ports use.
pub fn tcp_header() -> [u8; 8] {
    yarp_number(7777 + 3 + 128)
}

/// What the first 8 bytes of a connection announce.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Carrier {
    /// tcp (or fast_tcp when `acks` is false).
    Tcp {
        /// Whether every message is acknowledged.
        acks: bool,
    },
    /// `CONNECT `: text, no acks.
    Text,
    /// `CONNACK `: text with `<ACK>` after every message.
    TextAck,
    /// `NAME_SER`: the name server's text protocol (not served by ports).
    NameServer,
}

/// The carrier of a connection from its first 8 bytes.
pub fn identify(header: &[u8; 8]) -> Result<Carrier> {
    match header {
        b"CONNECT " => return Ok(Carrier::Text),
        b"CONNACK " => return Ok(Carrier::TextAck),
        b"NAME_SER" => return Ok(Carrier::NameServer),
        _ => {}
    }
    // The specifier is the number less 7777; numbers below it (down to i32::MIN) are no
    // carrier, and the subtraction must not overflow on them.
    match parse_yarp_number(header) {
        Some(n) if n >= 7777 && (n - 7777) & 0x7f == 3 => Ok(Carrier::Tcp {
            acks: (n - 7777) & 128 != 0,
        }),
        Some(n) => Err(Error::Protocol(format!(
            "carrier {n} (specifier {}) is not tcp; only tcp, text and text_ack are served",
            i64::from(n) - 7777
        ))),
        None => Err(Error::Protocol(format!(
            "connection header {:?} is not a YARP carrier",
            String::from_utf8_lossy(header)
        ))),
    }
}

/// Writes the sender-name frame: i32 length including the NUL, name, NUL.
pub fn write_name<W: Write>(w: &mut W, name: &str) -> Result<()> {
    let mut b = Vec::with_capacity(name.len() + 5);
    b.extend_from_slice(&(name.len() as i32 + 1).to_le_bytes());
    b.extend_from_slice(name.as_bytes());
    b.push(0);
    w.write_all(&b)
        .map_err(Error::io("sending the sender name"))
}

/// Reads the sender's name (length-prefixed).
pub fn read_name<R: Read>(r: &mut R) -> Result<String> {
    let n = read_i32(r, "the sender name length")?;
    if n < 0 || n as usize > MAX_NAME {
        return Err(Error::Protocol(format!(
            "sender name length {n} is outside 0..={MAX_NAME}"
        )));
    }
    let mut b = vec![0u8; n as usize];
    r.read_exact(&mut b)
        .map_err(Error::io("reading the sender name"))?;
    while b.last() == Some(&0) {
        b.pop();
    }
    String::from_utf8(b).map_err(|_| Error::Protocol("sender name is not UTF-8".into()))
}

/// Reads a little-endian i32 (`what` names it in errors).
pub fn read_i32<R: Read>(r: &mut R, what: &str) -> Result<i32> {
    let mut b = [0u8; 4];
    r.read_exact(&mut b)
        .map_err(Error::io(&format!("reading {what}")))?;
    Ok(i32::from_le_bytes(b))
}

/// Reads 8 bytes (`what` names them in errors).
pub fn read8<R: Read>(r: &mut R, what: &str) -> Result<[u8; 8]> {
    let mut b = [0u8; 8];
    r.read_exact(&mut b)
        .map_err(Error::io(&format!("reading {what}")))?;
    Ok(b)
}

/// The port command that opens every tcp message (`PortCommand`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Command {
    /// User data; `reply` for `d` (the sender waits for a reply), `envelope` from `D <env>`.
    Data {
        /// Whether the sender waits for a reply.
        reply: bool,
        /// The envelope text, if any.
        envelope: Option<String>,
    },
    /// An admin Bottle follows; a reply is expected.
    Admin,
    /// Close this connection.
    Quit,
    /// Anything else (`r`, legacy text commands), kept for the error message.
    Other(String),
}

impl Command {
    fn from_text(s: &str) -> Command {
        let mut chars = s.chars();
        let first = chars.next().unwrap_or('\0');
        let rest = chars.as_str().trim();
        let envelope = (!rest.is_empty()).then(|| rest.to_string());
        match first {
            'd' | 'D' if s.len() == 1 || s[1..].starts_with(' ') => Command::Data {
                reply: first == 'd',
                envelope,
            },
            'a' if rest.is_empty() => Command::Admin,
            'q' if rest.is_empty() => Command::Quit,
            _ => Command::Other(s.to_string()),
        }
    }

    /// The command's 8-byte (or longer, with an envelope) binary form.
    pub fn encode(&self) -> Vec<u8> {
        let ch = |c: u8| vec![0, 0, 0, 0, b'~', c, 0, 1];
        match self {
            Command::Data {
                reply,
                envelope: None,
            } => ch(if *reply { b'd' } else { b'D' }),
            Command::Admin => ch(b'a'),
            Command::Quit => {
                // YARP closes with the string form "q".
                string_command("q")
            }
            Command::Data {
                reply,
                envelope: Some(env),
            } => string_command(&format!("{} {env}", if *reply { 'd' } else { 'D' })),
            Command::Other(s) => string_command(s),
        }
    }

    /// The command as a text-carrier line.
    pub fn text(&self) -> String {
        match self {
            Command::Data { reply, envelope } => {
                let c = if *reply { "d" } else { "D" };
                match envelope {
                    Some(e) => format!("{c} {e}"),
                    None => c.to_string(),
                }
            }
            Command::Admin => "a".into(),
            Command::Quit => "q".into(),
            Command::Other(s) => s.clone(),
        }
    }

    /// Reads a command from the start of a message; returns it and the bytes it took.
    pub fn decode(b: &[u8]) -> Result<(Command, usize)> {
        if b.len() < 8 {
            return Err(Error::Protocol(format!(
                "message of {} bytes has no 8-byte port command",
                b.len()
            )));
        }
        if b[4] != b'~' {
            return Err(Error::Protocol(format!(
                "port command starts {:02x?}, not <len> '~' <char> 0 1",
                &b[..8]
            )));
        }
        if b[5] != 0 {
            return Ok((Command::from_text(&char::from(b[5]).to_string()), 8));
        }
        let n = i32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        if n < 0 || 8 + n as usize > b.len() {
            return Err(Error::Protocol(format!(
                "port command string of {n} bytes does not fit the {}-byte message",
                b.len()
            )));
        }
        let s = &b[8..8 + n as usize];
        let s = s.strip_suffix(&[0]).unwrap_or(s);
        let s = std::str::from_utf8(s)
            .map_err(|_| Error::Protocol("port command is not UTF-8".into()))?;
        Ok((Command::from_text(s), 8 + n as usize))
    }
}

fn string_command(s: &str) -> Vec<u8> {
    let mut b = Vec::with_capacity(s.len() + 9);
    b.extend_from_slice(&(s.len() as i32 + 1).to_le_bytes());
    b.extend_from_slice(&[b'~', 0, 0, 1]);
    b.extend_from_slice(s.as_bytes());
    b.push(0);
    b
}

/// Writes one tcp message: index, then the blocks.
pub fn write_message<W: Write>(w: &mut W, blocks: &[&[u8]]) -> Result<()> {
    let mut head = Vec::with_capacity(8 + 10 + 4 * blocks.len() + 4);
    head.extend_from_slice(&yarp_number(10));
    head.push(u8::try_from(blocks.len()).map_err(|_| Error::Protocol("over 255 blocks".into()))?);
    head.push(1);
    head.extend_from_slice(&[0xff; 8]);
    for b in blocks {
        let n = i32::try_from(b.len())
            .map_err(|_| Error::Protocol(format!("block of {} bytes is too big", b.len())))?;
        head.extend_from_slice(&n.to_le_bytes());
    }
    head.extend_from_slice(&0i32.to_le_bytes());
    w.write_all(&head)
        .map_err(Error::io("sending a message index"))?;
    for b in blocks {
        w.write_all(b).map_err(Error::io("sending a message"))?;
    }
    w.flush().map_err(Error::io("sending a message"))
}

/// Reads one tcp message (all blocks joined). `Ok(None)` when the peer closed cleanly before it.
pub fn read_message<R: Read>(r: &mut R) -> Result<Option<Vec<u8>>> {
    let mut first = [0u8; 8];
    match r.read(&mut first[..1]) {
        Ok(0) => return Ok(None),
        Ok(_) => {}
        Err(e) => return Err(Error::io("reading a message index")(e)),
    }
    r.read_exact(&mut first[1..])
        .map_err(Error::io("reading a message index"))?;
    let Some(ilen) = parse_yarp_number(&first) else {
        return Err(Error::Protocol(format!(
            "expected a message index YA..RP, got {:02x?}",
            first
        )));
    };
    if !(2..=64).contains(&ilen) {
        return Err(Error::Protocol(format!("message index of {ilen} bytes")));
    }
    let mut index = vec![0u8; ilen as usize];
    r.read_exact(&mut index)
        .map_err(Error::io("reading a message index"))?;
    let blocks = index[0] as usize + index[1] as usize;
    let mut total: usize = 0;
    for i in 0..blocks {
        let n = read_i32(r, "a block length")?;
        if n < 0 {
            return Err(Error::Protocol(format!("block {i} has length {n}")));
        }
        total = total.saturating_add(n as usize);
    }
    if total > MAX_MESSAGE {
        return Err(Error::Protocol(format!(
            "message of {total} bytes is above the {MAX_MESSAGE}-byte cap"
        )));
    }
    // read_to_end fills spare capacity without zeroing it first (large frames).
    let mut body = Vec::with_capacity(total);
    let n = r
        .take(total as u64)
        .read_to_end(&mut body)
        .map_err(Error::io("reading a message body"))?;
    if n != total {
        return Err(Error::Protocol(format!(
            "connection closed {n} bytes into a {total}-byte message"
        )));
    }
    Ok(Some(body))
}

/// Writes an empty acknowledgement.
pub fn write_ack<W: Write>(w: &mut W) -> Result<()> {
    w.write_all(&yarp_number(0))
        .and_then(|_| w.flush())
        .map_err(Error::io("sending an ack"))
}

/// Reads an ack and any extra bytes it announces.
pub fn read_ack<R: Read>(r: &mut R) -> Result<()> {
    let b = read8(r, "an ack")?;
    let Some(n) = parse_yarp_number(&b) else {
        return Err(Error::Protocol(format!(
            "expected an ack YA..RP, got {b:02x?}"
        )));
    };
    if n > 0 {
        if n as usize > MAX_LINE {
            return Err(Error::Protocol(format!("ack announces {n} extra bytes")));
        }
        let mut skip = vec![0u8; n as usize];
        r.read_exact(&mut skip)
            .map_err(Error::io("reading an ack"))?;
    }
    Ok(())
}

/// Reads one text line (without CR LF); `Ok(None)` at end of stream.
pub fn read_line<R: BufRead>(r: &mut R) -> Result<Option<String>> {
    let mut buf = Vec::new();
    let n = r
        .by_ref()
        .take(MAX_LINE as u64 + 1)
        .read_until(b'\n', &mut buf)
        .map_err(Error::io("reading a text line"))?;
    if n == 0 {
        return Ok(None);
    }
    if buf.len() > MAX_LINE {
        return Err(Error::Protocol(format!(
            "text line longer than {MAX_LINE} bytes"
        )));
    }
    while matches!(buf.last(), Some(b'\n' | b'\r')) {
        buf.pop();
    }
    String::from_utf8(buf)
        .map(Some)
        .map_err(|_| Error::Protocol("text line is not UTF-8".into()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn headers_and_numbers() {
        assert_eq!(tcp_header(), [0x59, 0x41, 0xe4, 0x1e, 0, 0, 0x52, 0x50]);
        assert_eq!(identify(&tcp_header()), Ok(Carrier::Tcp { acks: true }));
        assert_eq!(
            identify(&yarp_number(7777 + 3)),
            Ok(Carrier::Tcp { acks: false })
        );
        assert_eq!(identify(b"CONNACK "), Ok(Carrier::TextAck));
        assert!(identify(&yarp_number(7777)).is_err());
        // Numbers far below the carriers' (found by the fuzzer's unoptimised build, where the
        // subtraction overflowed) are refused, not a panic.
        for n in [i32::MIN, i32::MIN + 3, -1, 0, 7776] {
            let e = identify(&yarp_number(n)).unwrap_err().to_string();
            assert!(e.contains("is not tcp"), "{n}: {e}");
        }
        assert!(identify(b"GET / HT").is_err());
    }

    #[test]
    fn captured_message_reads_back() {
        // `yarp write /w` sending "hello world" (PROTOCOL.md §4).
        let hex = "59 41 0a 00 00 00 52 50 02 01 ff ff ff ff ff ff ff ff 08 00 00 00 1a 00 00 00 \
                   00 00 00 00 00 00 00 00 7e 44 00 01 04 01 00 00 02 00 00 00 05 00 00 00 68 65 \
                   6c 6c 6f 05 00 00 00 77 6f 72 6c 64";
        let b: Vec<u8> = hex
            .split_whitespace()
            .map(|h| u8::from_str_radix(h, 16).unwrap())
            .collect();
        let body = read_message(&mut &b[..]).unwrap().unwrap();
        let (cmd, used) = Command::decode(&body).unwrap();
        assert_eq!(
            cmd,
            Command::Data {
                reply: false,
                envelope: None
            }
        );
        let v = crate::binary::decode(&body[used..]).unwrap();
        assert_eq!(crate::to_text(&v), "hello world");
        // Our writer produces the same bytes.
        let mut out = Vec::new();
        write_message(&mut out, &[&cmd.encode(), &body[used..]]).unwrap();
        assert_eq!(out, b);
    }

    #[test]
    fn envelope_and_quit_commands() {
        let c = Command::Data {
            reply: false,
            envelope: Some("232 1797172319.02832".into()),
        };
        let b = c.encode();
        assert_eq!(&b[..8], &[23, 0, 0, 0, b'~', 0, 0, 1]);
        assert_eq!(&b[8..], b"D 232 1797172319.02832\0");
        assert_eq!(Command::decode(&b).unwrap(), (c, b.len()));
        let q = Command::Quit.encode();
        assert_eq!(q, [2, 0, 0, 0, 0x7e, 0, 0, 1, 0x71, 0]);
        assert_eq!(Command::decode(&q).unwrap().0, Command::Quit);
        assert!(Command::decode(&[1, 2, 3]).is_err());
        assert!(Command::decode(&[0xff, 0, 0, 0, b'~', 0, 0, 1]).is_err());
    }

    #[test]
    fn caps_hostile_lengths() {
        let mut b = yarp_number(10).to_vec();
        b.extend_from_slice(&[1, 0]);
        b.extend_from_slice(&[0xff; 8]);
        b.extend_from_slice(&i32::MAX.to_le_bytes());
        let e = read_message(&mut &b[..]).unwrap_err();
        assert!(e.to_string().contains("cap"), "{e}");
        let mut n = (5000i32).to_le_bytes().to_vec();
        n.extend_from_slice(b"/w");
        assert!(read_name(&mut &n[..]).is_err());
    }
}
