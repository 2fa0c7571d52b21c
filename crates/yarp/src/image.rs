//! `yarp::sig::Image` on the wire (YARP 3.5 `Image::write` / `read`, `ImageNetworkHeader`;
//! `shared/yarp/PROTOCOL.md` §8): a 60-byte header that is itself a Bottle prefix
//! (`[mat] [code] (depth imgSize quantum|topIsLow width height) {pixels}`), then the pixels,
//! each row padded to the quantum.

use crate::binary::{vocab_code, vocab_text, TAG_BLOB, TAG_INT32, TAG_LIST, TAG_VOCAB32};

/// Bytes of the image header.
pub const HEADER_LEN: usize = 60;
/// Row alignment this crate writes (YARP_IMAGE_ALIGN).
pub const WRITE_QUANTUM: usize = 8;
/// Largest image accepted (width x height), 8K x 8K: a cap against hostile headers.
pub const MAX_PIXELS: usize = 8192 * 8192;

/// The pixel types socialteach reads and writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PixelType {
    /// `mono`: 8-bit grey.
    Mono,
    /// `mo16`: 16-bit grey (RealSense depth in millimetres).
    Mono16,
    /// `rgb`: 8-bit R, G, B.
    Rgb,
    /// `bgr`: 8-bit B, G, R.
    Bgr,
    /// `rgba`: 8-bit R, G, B, A.
    Rgba,
    /// `dec`: 32-bit float grey (`ImageOf<PixelFloat>`, depth in metres).
    Float,
}

impl PixelType {
    /// The vocab YARP sends for this pixel type.
    pub fn vocab(self) -> &'static str {
        match self {
            PixelType::Mono => "mono",
            PixelType::Mono16 => "mo16",
            PixelType::Rgb => "rgb",
            PixelType::Bgr => "bgr",
            PixelType::Rgba => "rgba",
            PixelType::Float => "dec",
        }
    }

    /// Bytes per pixel.
    pub fn bytes_per_pixel(self) -> usize {
        match self {
            PixelType::Mono => 1,
            PixelType::Mono16 => 2,
            PixelType::Rgb | PixelType::Bgr => 3,
            PixelType::Rgba | PixelType::Float => 4,
        }
    }

    /// The pixel type of a vocab (`None`: not one we read).
    pub fn from_vocab(v: &str) -> Option<PixelType> {
        Some(match v {
            "mono" => PixelType::Mono,
            "mo16" => PixelType::Mono16,
            "rgb" => PixelType::Rgb,
            "bgr" => PixelType::Bgr,
            "rgba" => PixelType::Rgba,
            "dec" => PixelType::Float,
            _ => return None,
        })
    }
}

/// An image with rows packed tightly (no padding), top row first.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Pixel type.
    pub pixel: PixelType,
    /// The pixels, rows packed.
    pub data: Vec<u8>,
}

/// Why bytes are not an image.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("yarp image: {0}")]
pub struct ImageError(pub String);

impl Image {
    /// An image from packed rows; the data length must match.
    pub fn new(
        width: usize,
        height: usize,
        pixel: PixelType,
        data: Vec<u8>,
    ) -> Result<Image, ImageError> {
        let want = width * height * pixel.bytes_per_pixel();
        if data.len() != want {
            return Err(ImageError(format!(
                "{width}x{height} {} needs {want} bytes, got {}",
                pixel.vocab(),
                data.len()
            )));
        }
        Ok(Image {
            width,
            height,
            pixel,
            data,
        })
    }

    /// A float image (depth in metres) from values, row-major.
    pub fn from_f32(width: usize, height: usize, values: &[f32]) -> Result<Image, ImageError> {
        let mut data = vec![0u8; values.len() * 4];
        for (d, v) in data.chunks_exact_mut(4).zip(values) {
            d.copy_from_slice(&v.to_le_bytes());
        }
        Image::new(width, height, PixelType::Float, data)
    }

    /// The pixels of a float image as f32.
    pub fn to_f32(&self) -> Option<Vec<f32>> {
        (self.pixel == PixelType::Float).then(|| {
            self.data
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect()
        })
    }

    /// The pixels of a 16-bit image as u16.
    pub fn to_u16(&self) -> Option<Vec<u16>> {
        (self.pixel == PixelType::Mono16).then(|| {
            self.data
                .chunks_exact(2)
                .map(|c| u16::from_le_bytes([c[0], c[1]]))
                .collect()
        })
    }

    /// The bytes YARP sends: header, then padded rows.
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(HEADER_LEN + self.padded_len(WRITE_QUANTUM));
        self.encode_into(&mut out);
        out
    }

    fn padded_len(&self, quantum: usize) -> usize {
        row_stride(self.width * self.pixel.bytes_per_pixel(), quantum) * self.height
    }

    /// Appends the image as YARP sends it (header and pixels) to `out`.
    pub fn encode_into(&self, out: &mut Vec<u8>) {
        // The length was checked when the image was made.
        let _ = encode_pixels(self.width, self.height, self.pixel, &self.data, out);
    }

    /// Reads an image message (header and pixels), honouring the sender's quantum and row order.
    pub fn decode(bytes: &[u8]) -> Result<Image, ImageError> {
        let (image, used) = Image::decode_prefix(bytes)?;
        if used != bytes.len() {
            return Err(ImageError(format!(
                "header promises {} pixel bytes, message has {}",
                used - HEADER_LEN,
                bytes.len() - HEADER_LEN
            )));
        }
        Ok(image)
    }

    /// Reads an image at the start of `bytes` (a Sound's samples are an image followed by a
    /// Bottle) and how many bytes it took.
    pub fn decode_prefix(bytes: &[u8]) -> Result<(Image, usize), ImageError> {
        if bytes.len() < HEADER_LEN {
            return Err(ImageError(format!(
                "{} bytes is shorter than the {HEADER_LEN}-byte image header",
                bytes.len()
            )));
        }
        let i = |off: usize| {
            i32::from_le_bytes([bytes[off], bytes[off + 1], bytes[off + 2], bytes[off + 3]])
        };
        let expect = |off: usize, want: i32, what: &str| {
            if i(off) == want {
                Ok(())
            } else {
                Err(ImageError(format!(
                    "header byte {off}: expected {what} ({want}), found {}",
                    i(off)
                )))
            }
        };
        expect(0, TAG_LIST, "a list tag")?;
        expect(4, 4, "4 header fields")?;
        expect(8, TAG_VOCAB32, "a vocab tag")?;
        expect(12, vocab_code("mat"), "[mat]")?;
        expect(16, TAG_VOCAB32, "a vocab tag")?;
        let code = vocab_text(i(20));
        let pixel = PixelType::from_vocab(&code).ok_or_else(|| {
            ImageError(format!(
                "pixel type [{code}] is not one of mono, mo16, rgb, bgr, rgba, dec"
            ))
        })?;
        expect(24, TAG_LIST + TAG_INT32, "an int list tag")?;
        expect(28, 5, "5 geometry fields")?;
        let depth = i(32);
        let img_size = i(36);
        let quantum = i16::from_le_bytes([bytes[40], bytes[41]]);
        let top_is_low = i16::from_le_bytes([bytes[42], bytes[43]]);
        let (width, height) = (i(44), i(48));
        expect(52, TAG_BLOB, "a blob tag")?;
        let blob_len = i(56);
        if depth as usize != pixel.bytes_per_pixel() {
            return Err(ImageError(format!(
                "[{code}] has {} bytes per pixel, header says {depth}",
                pixel.bytes_per_pixel()
            )));
        }
        if width < 0 || height < 0 || (width as usize) * (height as usize) > MAX_PIXELS {
            return Err(ImageError(format!(
                "image size {width}x{height} is negative or above {MAX_PIXELS} pixels"
            )));
        }
        let (width, height) = (width as usize, height as usize);
        let quantum = if quantum <= 0 { 1 } else { quantum as usize };
        let row = width * pixel.bytes_per_pixel();
        let stride = row_stride(row, quantum);
        if img_size < 0 || img_size as usize != stride * height || blob_len != img_size {
            return Err(ImageError(format!(
                "{width}x{height} [{code}] with quantum {quantum} needs {} bytes; header says \
                 imgSize {img_size}, blob {blob_len}",
                stride * height
            )));
        }
        let used = HEADER_LEN + stride * height;
        if bytes.len() < used {
            return Err(ImageError(format!(
                "header promises {} pixel bytes, message has {}",
                stride * height,
                bytes.len() - HEADER_LEN
            )));
        }
        let pixels = &bytes[HEADER_LEN..used];
        if stride == row && top_is_low == 0 {
            return Ok((
                Image {
                    width,
                    height,
                    pixel,
                    data: pixels.to_vec(),
                },
                used,
            ));
        }
        let mut data = Vec::with_capacity(row * height);
        for r in 0..height {
            // topIsLow is written inverted: 0 means the top row comes first.
            let src = if top_is_low == 0 { r } else { height - 1 - r };
            data.extend_from_slice(&pixels[src * stride..src * stride + row]);
        }
        Ok((
            Image {
                width,
                height,
                pixel,
                data,
            },
            used,
        ))
    }
}

/// Encodes packed rows (`width * bytes_per_pixel` bytes each) as an image message, straight
/// from the caller's buffer.
pub fn encode_pixels(
    width: usize,
    height: usize,
    pixel: PixelType,
    data: &[u8],
    out: &mut Vec<u8>,
) -> Result<(), ImageError> {
    let row = width * pixel.bytes_per_pixel();
    if data.len() != row * height {
        return Err(ImageError(format!(
            "{width}x{height} {} needs {} bytes, got {}",
            pixel.vocab(),
            row * height,
            data.len()
        )));
    }
    let stride = row_stride(row, WRITE_QUANTUM);
    write_header(out, width, height, pixel, stride * height);
    if stride == row {
        out.extend_from_slice(&data[..row * height]);
    } else {
        for r in 0..height {
            out.extend_from_slice(&data[r * row..(r + 1) * row]);
            out.resize(out.len() + stride - row, 0);
        }
    }
    Ok(())
}

/// Encodes depth in metres as a float image, converting straight into the message.
pub fn encode_f32(
    width: usize,
    height: usize,
    values: &[f32],
    out: &mut Vec<u8>,
) -> Result<(), ImageError> {
    if values.len() != width * height {
        return Err(ImageError(format!(
            "{width}x{height} depth needs {} values, got {}",
            width * height,
            values.len()
        )));
    }
    // 4-byte pixels: a row is always a multiple of the 8-byte quantum or padded by 4.
    let row = width * 4;
    let stride = row_stride(row, WRITE_QUANTUM);
    write_header(out, width, height, PixelType::Float, stride * height);
    let start = out.len();
    out.resize(start + stride * height, 0);
    for (r, src) in values.chunks_exact(width.max(1)).enumerate().take(height) {
        let dst = &mut out[start + r * stride..start + r * stride + row];
        for (d, v) in dst.chunks_exact_mut(4).zip(src) {
            d.copy_from_slice(&v.to_le_bytes());
        }
    }
    Ok(())
}

fn write_header(out: &mut Vec<u8>, width: usize, height: usize, pixel: PixelType, size: usize) {
    out.reserve(HEADER_LEN + size);
    let i = |out: &mut Vec<u8>, v: i32| out.extend_from_slice(&v.to_le_bytes());
    i(out, TAG_LIST);
    i(out, 4);
    i(out, TAG_VOCAB32);
    i(out, vocab_code("mat"));
    i(out, TAG_VOCAB32);
    i(out, vocab_code(pixel.vocab()));
    i(out, TAG_LIST + TAG_INT32);
    i(out, 5);
    i(out, pixel.bytes_per_pixel() as i32);
    i(out, size as i32);
    out.extend_from_slice(&(WRITE_QUANTUM as i16).to_le_bytes());
    out.extend_from_slice(&0i16.to_le_bytes()); // topIsLow: 0 = top row first
    i(out, width as i32);
    i(out, height as i32);
    i(out, TAG_BLOB);
    i(out, size as i32);
}

fn row_stride(row: usize, quantum: usize) -> usize {
    row.div_ceil(quantum) * quantum
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::binary;
    use crate::bottle::Value;

    /// The 4x3 red image `fakeFrameGrabber` sent (`PROTOCOL.md` §8b), header and rows.
    fn captured() -> Vec<u8> {
        let mut b: Vec<u8> = [
            "00 01 00 00 04 00 00 00 09 00 00 00 6d 61 74 00 09 00 00 00 72 67 62 00",
            "01 01 00 00 05 00 00 00 03 00 00 00 30 00 00 00 08 00 00 00 04 00 00 00",
            "03 00 00 00 0c 00 00 00 30 00 00 00",
        ]
        .join(" ")
        .split_whitespace()
        .map(|h| u8::from_str_radix(h, 16).unwrap())
        .collect();
        for _ in 0..3 {
            for _ in 0..4 {
                b.extend_from_slice(&[255, 0, 0]);
            }
            b.extend_from_slice(&[0; 4]);
        }
        b
    }

    #[test]
    fn reads_and_writes_the_captured_image() {
        let img = Image::decode(&captured()).unwrap();
        assert_eq!((img.width, img.height, img.pixel), (4, 3, PixelType::Rgb));
        assert_eq!(img.data.len(), 36);
        assert!(img.data.chunks(3).all(|p| p == [255, 0, 0]));
        assert_eq!(img.encode(), captured());
        // The header is a Bottle prefix: a plain Bottle reader reads the whole image.
        let v = binary::decode(&captured()).unwrap();
        assert_eq!(v[0], Value::Vocab("mat".into()));
        assert_eq!(v[1], Value::Vocab("rgb".into()));
    }

    #[test]
    fn honours_quantum_and_row_order() {
        let data: Vec<u8> = (0..2 * 3).map(|v| v as u8).collect();
        let img = Image::new(3, 2, PixelType::Mono, data.clone()).unwrap();
        // Re-pack with quantum 4 and bottom row first, as a YARP 3.4 peer may.
        let mut b = img.encode();
        b[40..42].copy_from_slice(&4i16.to_le_bytes());
        b[42..44].copy_from_slice(&1i16.to_le_bytes());
        b[36..40].copy_from_slice(&8i32.to_le_bytes());
        b[56..60].copy_from_slice(&8i32.to_le_bytes());
        b.truncate(HEADER_LEN);
        b.extend_from_slice(&[3, 4, 5, 0, 0, 1, 2, 0]);
        let back = Image::decode(&b).unwrap();
        assert_eq!(back.data, data);
    }

    #[test]
    fn float_depth_round_trips() {
        let d = [0.5f32, f32::NAN, 2.25, 0.0, 1.0, 3.5];
        let img = Image::from_f32(3, 2, &d).unwrap();
        let back = Image::decode(&img.encode()).unwrap().to_f32().unwrap();
        assert_eq!(back[0], 0.5);
        assert!(back[1].is_nan());
        assert_eq!(&back[2..], &d[2..]);
    }

    #[test]
    fn direct_encoders_match_the_image_encoder() {
        for (w, h) in [(3, 2), (5, 1), (640, 480)] {
            let d: Vec<f32> = (0..w * h).map(|i| i as f32 * 0.25).collect();
            let mut out = Vec::new();
            encode_f32(w, h, &d, &mut out).unwrap();
            assert_eq!(out, Image::from_f32(w, h, &d).unwrap().encode());
            let px: Vec<u8> = (0..w * h * 3).map(|i| i as u8).collect();
            let mut out = Vec::new();
            encode_pixels(w, h, PixelType::Bgr, &px, &mut out).unwrap();
            assert_eq!(out, Image::new(w, h, PixelType::Bgr, px).unwrap().encode());
        }
        assert!(encode_f32(2, 2, &[1.0], &mut Vec::new()).is_err());
        assert!(encode_pixels(2, 2, PixelType::Rgb, &[0; 3], &mut Vec::new()).is_err());
    }

    #[test]
    fn bad_headers_are_named() {
        let mut b = captured();
        b[20..24].copy_from_slice(&vocab_code("yuva").to_le_bytes());
        assert!(Image::decode(&b).unwrap_err().0.contains("[yuva]"));
        let mut b = captured();
        b[44..48].copy_from_slice(&6i32.to_le_bytes());
        assert!(Image::decode(&b).unwrap_err().0.contains("needs"));
        let b = captured();
        assert!(Image::decode(&b[..70]).unwrap_err().0.contains("promises"));
        assert!(Image::decode(&b[..20]).unwrap_err().0.contains("shorter"));
        let mut b = captured();
        b[44..48].copy_from_slice(&i32::MAX.to_le_bytes());
        assert!(Image::decode(&b).unwrap_err().0.contains("above"));
        assert!(Image::new(2, 2, PixelType::Rgb, vec![0; 5]).is_err());
    }
}
