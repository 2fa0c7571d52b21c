//! Audio input: 16 kHz mono 16-bit PCM WAV (what pocketsphinx's en-us model expects).

use std::path::Path;

use crate::{Result, SpeechError};

/// The sample rate the recogniser takes, Hz.
pub const RATE: u32 = 16_000;

/// Reads a WAV file's samples; stereo is averaged to mono. Other rates or formats are refused
/// with the sox command that converts them.
pub fn read(path: &Path) -> Result<Vec<i16>> {
    let bad = |source: hound::Error| SpeechError::Wav {
        path: path.to_path_buf(),
        source,
    };
    let mut r = hound::WavReader::open(path).map_err(bad)?;
    let spec = r.spec();
    if spec.sample_rate != RATE
        || spec.bits_per_sample != 16
        || spec.sample_format != hound::SampleFormat::Int
        || !(1..=2).contains(&spec.channels)
    {
        return Err(SpeechError::WavFormat {
            path: path.to_path_buf(),
            rate: spec.sample_rate,
            channels: spec.channels,
            bits: spec.bits_per_sample,
            format: format!("{:?}", spec.sample_format),
        });
    }
    let samples: Vec<i16> = r
        .samples::<i16>()
        .collect::<std::result::Result<_, _>>()
        .map_err(bad)?;
    if samples.is_empty() {
        return Err(SpeechError::NoSamples {
            path: path.to_path_buf(),
        });
    }
    Ok(if spec.channels == 2 {
        samples
            .chunks_exact(2)
            .map(|p| ((i32::from(p[0]) + i32::from(p[1])) / 2) as i16)
            .collect()
    } else {
        samples
    })
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)] // fixtures are written directly
mod tests {
    use super::*;

    fn write(path: &Path, rate: u32, channels: u16, n: usize) {
        let spec = hound::WavSpec {
            channels,
            sample_rate: rate,
            bits_per_sample: 16,
            sample_format: hound::SampleFormat::Int,
        };
        let mut w = hound::WavWriter::create(path, spec).unwrap();
        for i in 0..n * channels as usize {
            w.write_sample((i % 100) as i16).unwrap();
        }
        w.finalize().unwrap();
    }

    #[test]
    fn reads_mono_and_stereo_refuses_other_rates() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("a.wav");
        write(&p, 16_000, 1, 320);
        assert_eq!(read(&p).unwrap().len(), 320);
        write(&p, 16_000, 2, 320);
        assert_eq!(read(&p).unwrap().len(), 320);
        write(&p, 44_100, 1, 320);
        let e = read(&p).unwrap_err().to_string();
        assert!(e.contains("44100 Hz") && e.contains("sox"), "{e}");
        std::fs::write(&p, b"RIFF nonsense").unwrap();
        assert!(read(&p).is_err());
    }
}
