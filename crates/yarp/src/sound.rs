//! `yarp::sig::Sound` on the wire (YARP 3.5 `Sound::write` / `read`): a `PortablePair` of
//! an image and a Bottle, `(list 2) <image> (frequency)`. The image is 16-bit mono
//! (`[mo16]`), one row per channel and one column per sample, so the samples travel channel
//! after channel; the Bottle's first integer is the sample rate in Hz. This is what
//! `AudioRecorderWrapper` streams on `NAME/audio:o`.

use crate::binary::{self, TAG_LIST};
use crate::image::{encode_pixels, Image, ImageError, PixelType};
use crate::Value;

/// Largest sample rate accepted, Hz (a cap against hostile headers).
pub const MAX_RATE: u32 = 384_000;
/// Most channels accepted.
pub const MAX_CHANNELS: usize = 64;

/// A block of sound: 16-bit samples, interleaved (`samples[i * channels + c]`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Sound {
    /// Samples per second per channel.
    pub rate: u32,
    /// Channels.
    pub channels: usize,
    /// The samples, interleaved.
    pub samples: Vec<i16>,
}

impl Sound {
    /// Frames (samples per channel).
    pub fn frames(&self) -> usize {
        self.samples.len() / self.channels.max(1)
    }

    /// Reads a Sound message.
    pub fn decode(bytes: &[u8]) -> Result<Sound, ImageError> {
        let err = |m: String| ImageError(format!("sound: {m}"));
        let word = |off: usize| {
            bytes
                .get(off..off + 4)
                .map(|b| i32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        };
        if word(0) != Some(TAG_LIST) || word(4) != Some(2) {
            return Err(err(format!(
                "expected a pair (list tag {TAG_LIST}, 2 items), found {:?} {:?}",
                word(0),
                word(4)
            )));
        }
        let (image, used) = Image::decode_prefix(&bytes[8..]).map_err(|e| err(e.0))?;
        if image.pixel != PixelType::Mono16 {
            return Err(err(format!(
                "samples are [{}], expected 16-bit [mo16]",
                image.pixel.vocab()
            )));
        }
        let channels = image.height;
        if channels == 0 || channels > MAX_CHANNELS {
            return Err(err(format!(
                "{channels} channels; expected 1 to {MAX_CHANNELS}"
            )));
        }
        let rest = &bytes[8 + used..];
        let info = binary::decode(rest).map_err(|e| err(format!("its rate Bottle: {e}")))?;
        let rate = match info.first() {
            Some(Value::Int(r)) if *r > 0 && *r <= i64::from(MAX_RATE) => *r as u32,
            other => {
                return Err(err(format!(
                    "rate {other:?}: expected an integer from 1 to {MAX_RATE} Hz"
                )))
            }
        };
        let frames = image.width;
        let mut samples = vec![0i16; frames * channels];
        for (c, row) in image.data.chunks_exact((frames * 2).max(1)).enumerate() {
            for (i, s) in row.chunks_exact(2).enumerate() {
                samples[i * channels + c] = i16::from_le_bytes([s[0], s[1]]);
            }
        }
        Ok(Sound {
            rate,
            channels,
            samples,
        })
    }

    /// The message YARP sends for this sound (as `AudioRecorderWrapper` writes it).
    pub fn encode(&self) -> Result<Vec<u8>, ImageError> {
        if self.channels == 0 || !self.samples.len().is_multiple_of(self.channels) {
            return Err(ImageError(format!(
                "sound: {} samples do not make whole frames of {} channels",
                self.samples.len(),
                self.channels
            )));
        }
        let frames = self.frames();
        let mut planar = Vec::with_capacity(self.samples.len() * 2);
        for c in 0..self.channels {
            for i in 0..frames {
                planar.extend_from_slice(&self.samples[i * self.channels + c].to_le_bytes());
            }
        }
        let mut out = Vec::with_capacity(planar.len() + 96);
        out.extend_from_slice(&TAG_LIST.to_le_bytes());
        out.extend_from_slice(&2i32.to_le_bytes());
        encode_pixels(frames, self.channels, PixelType::Mono16, &planar, &mut out)?;
        binary::encode_into(&mut out, &[Value::Int(i64::from(self.rate))]);
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sound_survives_the_wire_interleaved() {
        let s = Sound {
            rate: 44_100,
            channels: 2,
            samples: vec![1, -1, 2, -2, 3, -3],
        };
        let bytes = s.encode().unwrap();
        assert_eq!(Sound::decode(&bytes).unwrap(), s);
    }

    #[test]
    fn the_fuzz_seed_as_yarp_writes_it_reads() {
        // fuzz/corpus/yarp_sound/stereo4.bin: a pair, a 4 x 2 [mo16] image with quantum 8 and
        // the rate as a homogeneous int list (tag 257), as YARP's Sound::write sends them.
        let bytes = include_bytes!("../../../fuzz/corpus/yarp_sound/stereo4.bin");
        let s = Sound::decode(bytes).unwrap();
        assert_eq!(s.rate, 16_000);
        assert_eq!(s.channels, 2);
        assert_eq!(s.samples, vec![1, -1, 2, -2, 3, -3, 4, -4]);
    }

    #[test]
    fn bad_sounds_are_refused_naming_what_is_wrong() {
        let s = Sound {
            rate: 16_000,
            channels: 1,
            samples: vec![5; 7],
        };
        let good = s.encode().unwrap();
        let e = Sound::decode(&good[..good.len() - 3]).unwrap_err();
        assert!(e.0.contains("rate Bottle"), "{e}");
        let e = Sound::decode(&good[4..]).unwrap_err();
        assert!(e.0.contains("expected a pair"), "{e}");
        let mut zero = good.clone();
        let n = zero.len();
        zero[n - 4..].copy_from_slice(&0i32.to_le_bytes());
        let e = Sound::decode(&zero).unwrap_err();
        assert!(e.0.contains("rate Some(Int(0))"), "{e}");
        let img = Image::new(2, 2, PixelType::Mono, vec![0; 4]).unwrap();
        let mut mono8 = Vec::new();
        mono8.extend_from_slice(&TAG_LIST.to_le_bytes());
        mono8.extend_from_slice(&2i32.to_le_bytes());
        img.encode_into(&mut mono8);
        binary::encode_into(&mut mono8, &[Value::Int(16_000)]);
        let e = Sound::decode(&mono8).unwrap_err();
        assert!(e.0.contains("[mono]"), "{e}");
        assert!(Sound {
            rate: 1,
            channels: 2,
            samples: vec![0; 3]
        }
        .encode()
        .is_err());
    }
}
