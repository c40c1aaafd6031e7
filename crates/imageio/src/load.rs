//! Decoding files and byte buffers into [`Image`]s.

use std::fs::File;
use std::io::{BufRead, BufReader, Cursor, Seek};
use std::path::Path;

use image::{DynamicImage, ImageDecoder, ImageReader, Limits};

use crate::error::{one_line, ImageError};
use crate::{Image, LoadOptions, Pixels};

/// Extra decoder allocation budget on top of the output buffer (compression windows,
/// row buffers, metadata).
const ALLOC_SLACK: u64 = 64 << 20;

/// Loads an image file. The format is recognised from the content, not the extension.
///
/// Errors carry the path; see [`ImageError`]. Nothing is decoded before the header's
/// dimensions have passed the [`LoadOptions::max_pixels`] check.
pub fn load(path: &Path, opts: &LoadOptions) -> Result<Image, ImageError> {
    load_noted(path, opts).map(|(img, _)| img)
}

/// [`load`], and what was done to the stored pixels that a user should be told of, one line
/// each: the EXIF orientation applied, an alpha channel composited onto white.
///
/// # Errors
/// As [`load`].
pub fn load_noted(path: &Path, opts: &LoadOptions) -> Result<(Image, Vec<String>), ImageError> {
    let open = || -> Result<BufReader<File>, ImageError> {
        File::open(path)
            .map(BufReader::new)
            .map_err(|source| ImageError::Io {
                path: path.to_path_buf(),
                source,
            })
    };
    // Reading a directory fails only on the first read; report it as an i/o error too.
    if let Ok(meta) = std::fs::metadata(path) {
        if meta.is_dir() {
            return Err(ImageError::Io {
                path: path.to_path_buf(),
                source: std::io::Error::other("is a directory"),
            });
        }
        if meta.len() == 0 {
            return Err(empty().with_path(path));
        }
    }
    decode_with(open, opts).map_err(|e| e.with_path(path))
}

/// Decodes an image held in memory (an upload, a fuzzing input); same rules as [`load`].
pub fn decode(bytes: &[u8], opts: &LoadOptions) -> Result<Image, ImageError> {
    decode_noted(bytes, opts).map(|(img, _)| img)
}

/// [`decode`] with the notes of [`load_noted`].
///
/// # Errors
/// As [`decode`].
pub fn decode_noted(bytes: &[u8], opts: &LoadOptions) -> Result<(Image, Vec<String>), ImageError> {
    if bytes.is_empty() {
        return Err(empty());
    }
    decode_with(|| Ok(Cursor::new(bytes)), opts)
}

fn empty() -> ImageError {
    ImageError::Decode {
        path: None,
        detail: "no data (the file is empty)".into(),
    }
}

/// Opens the source twice: once to read the header, once to decode.
fn decode_with<R: BufRead + Seek>(
    open: impl Fn() -> Result<R, ImageError>,
    opts: &LoadOptions,
) -> Result<(Image, Vec<String>), ImageError> {
    let max_pixels = opts.max_pixels;
    // RGBA16 is the widest intermediate: 8 bytes per pixel.
    let alloc = max_pixels.saturating_mul(8).saturating_add(ALLOC_SLACK);

    let mut header_limits = Limits::default();
    header_limits.max_alloc = Some(alloc);
    let mut probe = reader(open()?)?;
    if probe.format() == Some(image::ImageFormat::Tiff) {
        if let Some(done) = crate::tiff_grey::decode(open()?, alloc, opts)? {
            return Ok(done);
        }
    }
    if probe.format() == Some(image::ImageFormat::Jpeg) && !jpeg_complete(open()?) {
        // The decoder fills the missing rows with grey and reports nothing.
        return Err(ImageError::Decode {
            path: None,
            detail: "the JPEG is truncated (it ends before its end-of-image marker): the file was cut short, copy it again".into(),
        });
    }
    probe.limits(header_limits);
    let (width, height) = probe.into_dimensions().map_err(from_image)?;
    check_size(width, height, opts)?;
    // Both sides are at least 2, so neither can exceed max_pixels / 2.
    let max_side = u32::try_from(max_pixels / 2).unwrap_or(u32::MAX);
    let mut limits = Limits::default();
    limits.max_image_width = Some(max_side);
    limits.max_image_height = Some(max_side);
    limits.max_alloc = Some(alloc);
    let mut full = reader(open()?)?;
    full.limits(limits);
    let mut decoder = full.into_decoder().map_err(from_image)?;
    // A file whose orientation tag cannot be read is shown as stored.
    let orientation = decoder
        .orientation()
        .unwrap_or(image::metadata::Orientation::NoTransforms);
    let mut img = DynamicImage::from_decoder(decoder).map_err(from_image)?;
    if (img.width(), img.height()) != (width, height) {
        return Err(ImageError::Decode {
            path: None,
            detail: format!(
                "header says {width}×{height} but {}×{} pixels were decoded",
                img.width(),
                img.height()
            ),
        });
    }
    let mut notes = Vec::new();
    if orientation != image::metadata::Orientation::NoTransforms {
        if opts.ignore_orientation {
            notes.push(format!(
                "its EXIF orientation ({}) was ignored, as asked: the pixels are used as stored",
                orientation_name(orientation)
            ));
        } else {
            img.apply_orientation(orientation);
            notes.push(format!(
                "its EXIF orientation was applied ({}), as an image viewer shows it: {}×{} px",
                orientation_name(orientation),
                img.width(),
                img.height()
            ));
        }
    }
    if img.color().has_alpha() {
        notes.push("its alpha channel was composited onto white".into());
    }
    Ok((convert(img), notes))
}

/// The size rules every decoder path applies before decoding: at least 2×2, at most
/// [`LoadOptions::max_pixels`], and within the memory budget when one is set.
pub(crate) fn check_size(width: u32, height: u32, opts: &LoadOptions) -> Result<(), ImageError> {
    let max_pixels = opts.max_pixels;
    if width < 2 || height < 2 {
        return Err(ImageError::TooSmall {
            path: None,
            width,
            height,
        });
    }
    if u64::from(width) * u64::from(height) > max_pixels {
        return Err(ImageError::TooLarge {
            path: None,
            width,
            height,
            limit: max_pixels,
        });
    }

    if let Some(m) = opts.memory {
        let need = u64::from(width)
            .saturating_mul(u64::from(height))
            .saturating_mul(m.bytes_per_pixel);
        if need > m.available_bytes {
            return Err(ImageError::OutOfMemory {
                path: None,
                width,
                height,
                need_bytes: need,
                available_bytes: m.available_bytes,
            });
        }
    }
    Ok(())
}

fn orientation_name(o: image::metadata::Orientation) -> &'static str {
    use image::metadata::Orientation as O;
    match o {
        O::NoTransforms => "none",
        O::Rotate90 => "rotated 90° clockwise",
        O::Rotate180 => "rotated 180°",
        O::Rotate270 => "rotated 90° counter-clockwise",
        O::FlipHorizontal => "mirrored left to right",
        O::FlipVertical => "mirrored top to bottom",
        O::Rotate90FlipH => "rotated 90° clockwise and mirrored",
        O::Rotate270FlipH => "rotated 90° counter-clockwise and mirrored",
    }
}

/// Whether a JPEG stream reaches its end-of-image marker: the segments are walked by their
/// lengths from the start of image, and the entropy-coded data after each start of scan up to
/// its next marker (`FF` followed by neither `00` nor a restart marker), so that an `FF D9`
/// inside a segment (an EXIF thumbnail's) does not count. What follows the end of image (a
/// phone's appended video) is not looked at. A stream it cannot walk counts as complete: the
/// decoder judges it then.
fn jpeg_complete<R: BufRead + Seek>(mut r: R) -> bool {
    let mut b = Vec::new();
    if r.read_to_end(&mut b).is_err() || b.len() < 4 || b[0..2] != [0xFF, 0xD8] {
        return true;
    }
    let mut i = 2usize;
    loop {
        // Fill bytes (FF FF ...) may precede a marker.
        while i < b.len() && b[i] == 0xFF && i + 1 < b.len() && b[i + 1] == 0xFF {
            i += 1;
        }
        if i + 1 >= b.len() {
            return false;
        }
        if b[i] != 0xFF {
            return true;
        }
        let m = b[i + 1];
        i += 2;
        match m {
            0xD9 => return true,
            0x01 | 0xD0..=0xD7 => continue,
            _ => {}
        }
        if i + 1 >= b.len() {
            return false;
        }
        let len = usize::from(u16::from_be_bytes([b[i], b[i + 1]]));
        if len < 2 {
            return true;
        }
        i += len;
        if i > b.len() {
            return false;
        }
        if m == 0xDA {
            // Entropy-coded data up to the next real marker.
            loop {
                if i + 1 >= b.len() {
                    return false;
                }
                if b[i] == 0xFF && b[i + 1] != 0x00 && !(0xD0..=0xD7).contains(&b[i + 1]) {
                    break;
                }
                i += 1;
            }
        }
    }
}

fn reader<R: BufRead + Seek>(r: R) -> Result<ImageReader<R>, ImageError> {
    let reader = ImageReader::new(r)
        .with_guessed_format()
        .map_err(|e| ImageError::Decode {
            path: None,
            detail: format!("cannot read data: {}", one_line(e)),
        })?;
    if reader.format().is_none() {
        return Err(ImageError::UnsupportedFormat {
            path: None,
            detail: "not a png, jpeg, tiff, bmp or webp image".into(),
        });
    }
    Ok(reader)
}

fn from_image(e: image::ImageError) -> ImageError {
    use image::ImageError as E;
    match e {
        E::Unsupported(u) => ImageError::UnsupportedFormat {
            path: None,
            detail: one_line(u),
        },
        E::IoError(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => ImageError::Decode {
            path: None,
            detail: format!("data is truncated ({})", one_line(io)),
        },
        E::Limits(l) => ImageError::Decode {
            path: None,
            detail: format!("decoder limit exceeded: {}", one_line(l)),
        },
        other => ImageError::Decode {
            path: None,
            detail: one_line(other),
        },
    }
}

/// Composites over white (`max`): `v·a/max + max·(1 − a/max)`, rounded.
fn over_white8(v: u8, a: u8) -> u8 {
    let (v, a) = (u32::from(v), u32::from(a));
    ((v * a + 255 * (255 - a) + 127) / 255) as u8
}

fn over_white16(v: u16, a: u16) -> u16 {
    let (v, a) = (u64::from(v), u64::from(a));
    ((v * a + 65535 * (65535 - a) + 32767) / 65535) as u16
}

/// Converts a decoded image into our representation (alpha over white; neutral → grey).
fn convert(img: DynamicImage) -> Image {
    let (width, height) = (img.width(), img.height());
    let pixels = match img {
        DynamicImage::ImageLuma8(b) => Pixels::Gray8(b.into_raw()),
        DynamicImage::ImageLuma16(b) => Pixels::Gray16(b.into_raw()),
        DynamicImage::ImageLumaA8(b) => Pixels::Gray8(
            b.into_raw()
                .chunks_exact(2)
                .map(|p| over_white8(p[0], p[1]))
                .collect(),
        ),
        DynamicImage::ImageLumaA16(b) => Pixels::Gray16(
            b.into_raw()
                .chunks_exact(2)
                .map(|p| over_white16(p[0], p[1]))
                .collect(),
        ),
        DynamicImage::ImageRgb8(b) => grey_if_neutral8(b.into_raw()),
        DynamicImage::ImageRgb16(b) => grey_if_neutral16(b.into_raw()),
        DynamicImage::ImageRgba8(b) => {
            grey_if_neutral8(rgba_over_white(&b.into_raw(), over_white8))
        }
        DynamicImage::ImageRgba16(b) => {
            grey_if_neutral16(rgba_over_white(&b.into_raw(), over_white16))
        }
        // Float (and any future) layouts: through 16-bit RGBA.
        other => grey_if_neutral16(rgba_over_white(&other.to_rgba16().into_raw(), over_white16)),
    };
    Image {
        width,
        height,
        pixels,
    }
}

fn rgba_over_white<T: Copy>(v: &[T], f: impl Fn(T, T) -> T) -> Vec<T> {
    v.chunks_exact(4)
        .flat_map(|p| [f(p[0], p[3]), f(p[1], p[3]), f(p[2], p[3])])
        .collect()
}

fn is_neutral<T: PartialEq>(v: &[T]) -> bool {
    v.chunks_exact(3).all(|p| p[0] == p[1] && p[1] == p[2])
}

fn grey_if_neutral8(v: Vec<u8>) -> Pixels {
    if is_neutral(&v) {
        Pixels::Gray8(v.into_iter().step_by(3).collect())
    } else {
        Pixels::Rgb8(v)
    }
}

fn grey_if_neutral16(v: Vec<u16>) -> Pixels {
    if is_neutral(&v) {
        Pixels::Gray16(v.into_iter().step_by(3).collect())
    } else {
        Pixels::Rgb16(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compositing_over_white() {
        assert_eq!(over_white8(0, 255), 0);
        assert_eq!(over_white8(0, 0), 255);
        assert_eq!(over_white8(0, 128), 127);
        assert_eq!(over_white8(100, 255), 100);
        assert_eq!(over_white16(0, 0), 65535);
        assert_eq!(over_white16(1234, 65535), 1234);
    }

    #[test]
    fn neutral_rgb_becomes_grey() {
        assert_eq!(
            grey_if_neutral8(vec![5, 5, 5, 9, 9, 9]),
            Pixels::Gray8(vec![5, 9])
        );
        assert_eq!(
            grey_if_neutral8(vec![5, 5, 5, 9, 9, 8]),
            Pixels::Rgb8(vec![5, 5, 5, 9, 9, 8])
        );
    }

    /// A JPEG whose EXIF says "rotate 90° clockwise to display" (orientation 6), as a phone
    /// writes a portrait photo: loaded as displayed, with a note; as stored when asked.
    #[test]
    fn exif_orientation_is_applied_unless_ignored() {
        // 40 × 20, dark on the left half, light on the right.
        let rgb: Vec<u8> = (0..20 * 40)
            .flat_map(|i| {
                if i % 40 < 20 {
                    [20u8, 40, 60]
                } else {
                    [230, 220, 200]
                }
            })
            .collect();
        let mut jpeg = Vec::new();
        crate::write_jpeg_rgb8(&mut jpeg, 40, 20, &rgb, 95).unwrap();
        // APP1: "Exif\0\0", a little-endian TIFF header, one IFD entry: Orientation = 6.
        let mut exif = b"Exif\0\0II*\0".to_vec();
        exif.extend(8u32.to_le_bytes());
        exif.extend(1u16.to_le_bytes());
        exif.extend([0x12, 0x01, 3, 0, 1, 0, 0, 0, 6, 0, 0, 0]);
        exif.extend(0u32.to_le_bytes());
        let mut app1 = vec![0xFF, 0xE1];
        app1.extend(((exif.len() + 2) as u16).to_be_bytes());
        app1.extend(exif);
        let mut file = jpeg[..2].to_vec();
        file.extend(app1);
        file.extend(&jpeg[2..]);
        let (img, notes) = decode_noted(&file, &LoadOptions::default()).unwrap();
        assert_eq!((img.width, img.height), (20, 40));
        assert!(
            notes.iter().any(|n| n.contains("rotated 90° clockwise")),
            "{notes:?}"
        );
        // Rotated clockwise, the stored left (dark) half is now the top.
        let g = img.channel(crate::Channel::Gray);
        assert!(g[(2, 10)] < 100.0 && g[(37, 10)] > 150.0);
        let opts = LoadOptions {
            ignore_orientation: true,
            ..LoadOptions::default()
        };
        let (img, notes) = decode_noted(&file, &opts).unwrap();
        assert_eq!((img.width, img.height), (40, 20));
        assert!(notes.iter().any(|n| n.contains("ignored")), "{notes:?}");
    }

    /// A JPEG cut short (a copy interrupted) was decoded with its missing rows grey and no
    /// word: now refused, naming the cause; the whole file still loads.
    #[test]
    fn a_truncated_jpeg_is_refused() {
        let rgb: Vec<u8> = (0..64 * 64 * 3).map(|i| (i * 7 % 251) as u8).collect();
        let mut jpeg = Vec::new();
        crate::write_jpeg_rgb8(&mut jpeg, 64, 64, &rgb, 90).unwrap();
        assert!(decode(&jpeg, &LoadOptions::default()).is_ok());
        let cut = &jpeg[..jpeg.len() * 2 / 3];
        let e = decode(cut, &LoadOptions::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("truncated"), "{e}");
    }

    /// WebP, common for slides published on the web, loads (lossless here, so exactly).
    #[test]
    fn webp_loads() {
        let img = image::RgbImage::from_fn(12, 9, |x, y| {
            image::Rgb([(x * 20) as u8, (y * 25) as u8, 77])
        });
        let mut buf = Vec::new();
        image::codecs::webp::WebPEncoder::new_lossless(&mut buf)
            .encode(img.as_raw(), 12, 9, image::ExtendedColorType::Rgb8)
            .unwrap();
        let got = decode(&buf, &LoadOptions::default()).unwrap();
        assert_eq!((got.width, got.height), (12, 9));
        assert_eq!(got.pixels, Pixels::Rgb8(img.into_raw()));
    }
}
