//! RGB and depth images on disk.
//!
//! - RGB: PNG or JPEG, 8-bit; grey or RGBA files are converted to RGB.
//! - Depth, RealSense convention: single-channel 16-bit PNG, millimetres, `0` = no measurement.
//! - Depth, Ho3D convention: 8-bit RGB PNG, `depth_m = (R + 256 G) * 0.00012498664727900177`
//!   (Ho3D's `read_depth_img`, which reads BGR with OpenCV and combines channels 2 and 1).

use std::path::Path;

use image::{ColorType, DynamicImage, ImageReader};
use socialteach_types::{DepthImage, Rgb8Image};

use crate::error::{FormatError, Result};

/// Metres per unit of Ho3D's 16-bit depth code.
pub const HO3D_DEPTH_SCALE_M: f64 = 0.000_124_986_647_279_001_77;

/// How a depth PNG encodes distance.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DepthEncoding {
    /// 16-bit single channel, millimetres (RealSense `z16`, the session default).
    Png16Mm,
    /// Ho3D's two-channel 8-bit code.
    Ho3d,
}

fn open(path: &Path) -> Result<DynamicImage> {
    let reader = ImageReader::open(path)
        .map_err(|e| FormatError::io(path, &e))?
        .with_guessed_format()
        .map_err(|e| FormatError::io(path, &e))?;
    if reader.format().is_none() {
        return Err(FormatError::new(path, "(image)", "not a PNG or JPEG file"));
    }
    reader
        .decode()
        .map_err(|e| FormatError::new(path, "(image)", format!("cannot decode: {e}")))
}

fn check_size(path: &Path, w: u32, h: u32, expected: Option<(u32, u32)>) -> Result<()> {
    match expected {
        Some((ew, eh)) if (w, h) != (ew, eh) => Err(FormatError::new(
            path,
            "(image size)",
            format!("image is {w}x{h}; expected {ew}x{eh}"),
        )),
        _ => Ok(()),
    }
}

/// Reads an 8-bit colour or grey PNG/JPEG as RGB. `expected` checks the size.
pub fn read_rgb(path: &Path, expected: Option<(u32, u32)>) -> Result<Rgb8Image> {
    let img = open(path)?;
    check_size(path, img.width(), img.height(), expected)?;
    match img.color() {
        ColorType::L8 | ColorType::La8 | ColorType::Rgb8 | ColorType::Rgba8 => {}
        other => {
            return Err(FormatError::new(
                path,
                "(pixel format)",
                format!("{other:?} is not an 8-bit colour image (a depth map in the RGB slot?)"),
            ))
        }
    }
    let rgb = img.into_rgb8();
    let (w, h) = rgb.dimensions();
    Rgb8Image::from_raw(w, h, rgb.into_raw())
        .map_err(|e| FormatError::new(path, "(image)", e.to_string()))
}

/// Writes an RGB image as PNG.
pub fn write_rgb_png(path: &Path, img: &Rgb8Image) -> Result<()> {
    write_png(
        path,
        img.as_raw(),
        img.width(),
        img.height(),
        image::ExtendedColorType::Rgb8,
    )
}

/// PNG with fast compression (sessions are written at frame rate; size matters less), put in
/// place atomically and durably.
fn write_png(
    path: &Path,
    bytes: &[u8],
    w: u32,
    h: u32,
    ct: image::ExtendedColorType,
) -> Result<()> {
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    use image::ImageEncoder as _;
    let err = |e: &dyn std::fmt::Display| {
        FormatError::new(path, "(image)", format!("cannot write PNG: {e}"))
    };
    // Streamed to a temporary sibling, synced and renamed: a crash leaves the old file or the
    // new one whole, never a torn PNG.
    let mut out =
        socialteach_types::fs::AtomicFile::create(path).map_err(|e| FormatError::io(path, &e))?;
    PngEncoder::new_with_quality(&mut out, CompressionType::Fast, FilterType::Sub)
        .write_image(bytes, w, h, ct)
        .map_err(|e| err(&e))?;
    out.commit().map_err(|e| FormatError::io(path, &e))
}

/// Reads depth in the given encoding. `expected` checks the size.
pub fn read_depth(
    path: &Path,
    encoding: DepthEncoding,
    expected: Option<(u32, u32)>,
) -> Result<DepthImage> {
    match encoding {
        DepthEncoding::Png16Mm => read_depth_png16_mm(path, expected),
        DepthEncoding::Ho3d => read_depth_ho3d(path, expected),
    }
}

/// Reads a 16-bit millimetre depth PNG.
pub fn read_depth_png16_mm(path: &Path, expected: Option<(u32, u32)>) -> Result<DepthImage> {
    let img = open(path)?;
    check_size(path, img.width(), img.height(), expected)?;
    let DynamicImage::ImageLuma16(buf) = img else {
        return Err(FormatError::new(
            path,
            "(pixel format)",
            format!(
                "depth must be a single-channel 16-bit PNG in millimetres, found {:?}",
                img.color()
            ),
        ));
    };
    let (w, h) = buf.dimensions();
    DepthImage::from_millimetres(w, h, buf.as_raw())
        .map_err(|e| FormatError::new(path, "(image)", e.to_string()))
}

/// Writes depth as a 16-bit millimetre PNG (values beyond 65.535 m saturate).
pub fn write_depth_png16_mm(path: &Path, depth: &DepthImage) -> Result<()> {
    // The encoder takes 16-bit samples in native byte order.
    let bytes: Vec<u8> = depth
        .to_millimetres()
        .iter()
        .flat_map(|v| v.to_ne_bytes())
        .collect();
    write_png(
        path,
        &bytes,
        depth.width(),
        depth.height(),
        image::ExtendedColorType::L16,
    )
}

/// Writes a binary mask as an 8-bit PNG (0 / 255).
pub fn write_mask_png(path: &Path, mask: &socialteach_types::Mask) -> Result<()> {
    let bytes: Vec<u8> = mask.as_raw().iter().map(|&b| b * 255).collect();
    write_png(
        path,
        &bytes,
        mask.width(),
        mask.height(),
        image::ExtendedColorType::L8,
    )
}

/// Reads a mask PNG (8-bit grey; any non-zero pixel is foreground), as
/// [`write_mask_png`] writes it. `expected` checks the size.
pub fn read_mask_png(path: &Path, expected: Option<(u32, u32)>) -> Result<socialteach_types::Mask> {
    let img = open(path)?;
    check_size(path, img.width(), img.height(), expected)?;
    if img.color() != ColorType::L8 {
        return Err(FormatError::new(
            path,
            "(pixel format)",
            format!("{:?} is not an 8-bit grey mask", img.color()),
        ));
    }
    let grey = img.into_luma8();
    let (w, h) = grey.dimensions();
    socialteach_types::Mask::from_raw(w, h, grey.as_raw())
        .map_err(|e| FormatError::new(path, "(mask)", e.to_string()))
}

/// Reads a Ho3D depth PNG.
pub fn read_depth_ho3d(path: &Path, expected: Option<(u32, u32)>) -> Result<DepthImage> {
    let img = open(path)?;
    check_size(path, img.width(), img.height(), expected)?;
    if !matches!(img.color(), ColorType::Rgb8 | ColorType::Rgba8) {
        return Err(FormatError::new(
            path,
            "(pixel format)",
            format!("Ho3D depth is an 8-bit RGB PNG, found {:?}", img.color()),
        ));
    }
    let rgb = img.into_rgb8();
    let (w, h) = rgb.dimensions();
    let depth_m = rgb
        .pixels()
        .map(|p| ((f64::from(p[0]) + 256.0 * f64::from(p[1])) * HO3D_DEPTH_SCALE_M) as f32)
        .collect();
    DepthImage::from_metres(w, h, depth_m)
        .map_err(|e| FormatError::new(path, "(image)", e.to_string()))
}

/// Width, height and pixel format of an image file, read from its header only.
pub fn probe(path: &Path) -> Result<(u32, u32, ColorType)> {
    use image::ImageDecoder as _;
    let reader = ImageReader::open(path)
        .map_err(|e| FormatError::io(path, &e))?
        .with_guessed_format()
        .map_err(|e| FormatError::io(path, &e))?;
    if reader.format().is_none() {
        return Err(FormatError::new(path, "(image)", "not a PNG or JPEG file"));
    }
    let decoder = reader
        .into_decoder()
        .map_err(|e| FormatError::new(path, "(image)", format!("cannot read header: {e}")))?;
    let (w, h) = decoder.dimensions();
    Ok((w, h, decoder.color_type()))
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)] // fixtures are written directly
mod tests {
    use super::*;

    #[test]
    fn rgb_png_round_trip_and_size_check() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.png");
        let mut img = Rgb8Image::new(4, 3);
        img.put(1, 2, [10, 20, 30]);
        write_rgb_png(&p, &img).unwrap();
        assert_eq!(read_rgb(&p, Some((4, 3))).unwrap(), img);
        let e = read_rgb(&p, Some((640, 480))).unwrap_err();
        assert_eq!(e.field, "(image size)");
        assert!(e.problem.contains("image is 4x3; expected 640x480"));
        assert_eq!(probe(&p).unwrap(), (4, 3, ColorType::Rgb8));
    }

    #[test]
    fn mask_png_round_trip_and_wrong_format() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.png");
        let mut m = socialteach_types::Mask::new(5, 4);
        m.set(1, 2, true);
        m.set(4, 3, true);
        write_mask_png(&p, &m).unwrap();
        assert_eq!(read_mask_png(&p, Some((5, 4))).unwrap(), m);
        assert_eq!(
            read_mask_png(&p, Some((6, 4))).unwrap_err().field,
            "(image size)"
        );
        let rgb = dir.path().join("c.png");
        write_rgb_png(&rgb, &Rgb8Image::new(5, 4)).unwrap();
        let e = read_mask_png(&rgb, None).unwrap_err();
        assert!(e.problem.contains("not an 8-bit grey mask"), "{e}");
    }

    #[test]
    fn jpeg_reads() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.jpg");
        let buf = image::RgbImage::from_pixel(8, 8, image::Rgb([200, 100, 50]));
        buf.save(&p).unwrap();
        let img = read_rgb(&p, None).unwrap();
        let px = img.get(3, 3).unwrap();
        assert!(
            px.iter()
                .zip([200u8, 100, 50])
                .all(|(a, b)| a.abs_diff(b) <= 3),
            "{px:?}"
        );
    }

    #[test]
    fn depth_png16_round_trip_and_wrong_format() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("d.png");
        let d = DepthImage::from_millimetres(3, 2, &[0, 500, 1000, 2500, 65535, 1]).unwrap();
        write_depth_png16_mm(&p, &d).unwrap();
        assert_eq!(read_depth_png16_mm(&p, Some((3, 2))).unwrap(), d);
        let rgb = dir.path().join("c.png");
        write_rgb_png(&rgb, &Rgb8Image::new(3, 2)).unwrap();
        let e = read_depth_png16_mm(&rgb, None).unwrap_err();
        assert!(e.problem.contains("single-channel 16-bit"), "{e}");
        let e = read_rgb(&p, None).unwrap_err();
        assert!(e.problem.contains("not an 8-bit colour image"), "{e}");
    }

    #[test]
    fn ho3d_decoding() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("h.png");
        // code 8000 = 0x1F40: R = 0x40, G = 0x1F -> 8000 * scale = 0.99989 m.
        let buf = image::RgbImage::from_raw(2, 1, vec![0x40, 0x1F, 0, 0, 0, 0]).unwrap();
        buf.save(&p).unwrap();
        let d = read_depth_ho3d(&p, None).unwrap();
        assert!((f64::from(d.get_m(0, 0).unwrap()) - 8000.0 * HO3D_DEPTH_SCALE_M).abs() < 1e-6);
        assert_eq!(d.get_m(1, 0), Some(0.0));
    }

    #[test]
    fn garbage_and_missing_files() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("junk.png");
        std::fs::write(&p, b"\x89PNG\r\n\x1a\nnot really").unwrap();
        assert!(read_rgb(&p, None)
            .unwrap_err()
            .problem
            .starts_with("cannot decode"));
        let txt = dir.path().join("t.png");
        std::fs::write(&txt, b"hello").unwrap();
        assert!(read_rgb(&txt, None)
            .unwrap_err()
            .problem
            .contains("Invalid PNG signature"));
        let noext = dir.path().join("t.bin");
        std::fs::write(&noext, b"hello").unwrap();
        assert_eq!(
            read_rgb(&noext, None).unwrap_err().problem,
            "not a PNG or JPEG file"
        );
        let e = read_rgb(&dir.path().join("none.png"), None).unwrap_err();
        assert_eq!(e.problem, "file not found");
    }
}
