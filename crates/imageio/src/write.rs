//! Encoding 8-bit buffers as PNG and JPEG.

use std::io::{Cursor, Write};

use image::codecs::jpeg::JpegEncoder;
use image::codecs::png::PngEncoder;
use image::{ExtendedColorType, ImageEncoder};

use crate::error::{one_line, ImageError};

fn check_len(width: u32, height: u32, channels: u8, actual: usize) -> Result<(), ImageError> {
    let need = u64::from(width) * u64::from(height) * u64::from(channels);
    if need != actual as u64 {
        return Err(ImageError::DimensionMismatch {
            width,
            height,
            channels,
            actual,
        });
    }
    if width == 0 || height == 0 {
        return Err(ImageError::Encode {
            detail: format!("cannot write an empty {width}×{height} image"),
        });
    }
    Ok(())
}

fn encode_err(e: image::ImageError) -> ImageError {
    ImageError::Encode {
        detail: one_line(e),
    }
}

/// Writes interleaved 8-bit RGB (`3 × width × height` bytes, row-major) as PNG.
pub fn write_png_rgb8(
    w: impl Write,
    width: u32,
    height: u32,
    rgb: &[u8],
) -> Result<(), ImageError> {
    check_len(width, height, 3, rgb.len())?;
    PngEncoder::new(w)
        .write_image(rgb, width, height, ExtendedColorType::Rgb8)
        .map_err(encode_err)
}

/// Writes 8-bit grey (`width × height` bytes, row-major) as PNG.
pub fn write_png_gray8(w: impl Write, width: u32, height: u32, v: &[u8]) -> Result<(), ImageError> {
    check_len(width, height, 1, v.len())?;
    PngEncoder::new(w)
        .write_image(v, width, height, ExtendedColorType::L8)
        .map_err(encode_err)
}

/// Writes interleaved 8-bit RGB as baseline JPEG; `quality` is clamped to 1..=100.
///
/// JPEG cannot store images wider or taller than 65535 pixels ([`ImageError::Encode`]).
pub fn write_jpeg_rgb8(
    w: impl Write,
    width: u32,
    height: u32,
    rgb: &[u8],
    quality: u8,
) -> Result<(), ImageError> {
    check_len(width, height, 3, rgb.len())?;
    let mut w = w;
    JpegEncoder::new_with_quality(&mut w, quality.clamp(1, 100))
        .write_image(rgb, width, height, ExtendedColorType::Rgb8)
        .map_err(encode_err)
}

/// Encodes RGB as JPEG at `quality` and decodes it again: the same image with JPEG
/// artefacts (`3 × width × height` bytes).
pub fn jpeg_roundtrip_rgb8(
    width: u32,
    height: u32,
    rgb: &[u8],
    quality: u8,
) -> Result<Vec<u8>, ImageError> {
    let mut buf = Vec::new();
    write_jpeg_rgb8(&mut buf, width, height, rgb, quality)?;
    let img = image::ImageReader::with_format(Cursor::new(buf), image::ImageFormat::Jpeg)
        .decode()
        .map_err(|e| ImageError::Decode {
            path: None,
            detail: one_line(e),
        })?;
    Ok(img.to_rgb8().into_raw())
}
