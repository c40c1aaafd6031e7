//! Grey TIFFs with 32- or 64-bit samples (float or integer), which scientific cameras and
//! ImageJ write and the `image` crate refuses ("color type Unknown(32)"): read with the
//! `tiff` crate and brought to 16-bit grey.

use std::io::{Read, Seek};

use image::metadata::Orientation;
use image::{DynamicImage, ImageBuffer, Luma};
use tiff::decoder::{Decoder, DecodingResult, Limits};
use tiff::tags::Tag;
use tiff::ColorType;

use crate::error::{one_line, ImageError};
use crate::load::check_size;
use crate::LoadOptions;

/// Decodes `r` when it is a one-channel TIFF with 32- or 64-bit samples; `Ok(None)` for every
/// other TIFF, which the `image` crate reads.
///
/// Float samples within [0, 1] map to 0…65535, as the `image` crate maps float RGB; any other
/// range is stretched from its minimum to its maximum, and a note says so.
pub(crate) fn decode<R: Read + Seek>(
    r: R,
    alloc: u64,
    opts: &LoadOptions,
) -> Result<Option<(crate::Image, Vec<String>)>, ImageError> {
    let bad = |e: tiff::TiffError| ImageError::Decode {
        path: None,
        detail: format!("tiff: {}", one_line(e)),
    };
    let Ok(mut dec) = Decoder::new(r) else {
        return Ok(None); // the image crate gives its own message
    };
    let bits = match dec.colortype() {
        Ok(ColorType::Gray(b)) if b == 32 || b == 64 => b,
        _ => return Ok(None),
    };
    let (width, height) = dec.dimensions().map_err(bad)?;
    check_size(width, height, opts)?;
    let mut limits = Limits::default();
    limits.decoding_buffer_size = usize::try_from(alloc).unwrap_or(usize::MAX);
    let mut dec = dec.with_limits(limits);
    let orientation = dec
        .find_tag_unsigned::<u8>(Tag::Orientation)
        .ok()
        .flatten()
        .and_then(Orientation::from_exif)
        .unwrap_or(Orientation::NoTransforms);
    let samples: Vec<f64> = match dec.read_image().map_err(bad)? {
        DecodingResult::F32(v) => v.into_iter().map(f64::from).collect(),
        DecodingResult::F64(v) => v,
        DecodingResult::U32(v) => v.into_iter().map(f64::from).collect(),
        DecodingResult::U64(v) => v.into_iter().map(|x| x as f64).collect(),
        DecodingResult::I32(v) => v.into_iter().map(f64::from).collect(),
        DecodingResult::I64(v) => v.into_iter().map(|x| x as f64).collect(),
        _ => return Ok(None),
    };
    let n = (width as usize) * (height as usize);
    if samples.len() < n {
        return Err(ImageError::Decode {
            path: None,
            detail: format!(
                "tiff: {} of {n} samples decoded (the file is truncated)",
                samples.len()
            ),
        });
    }
    let samples = &samples[..n];
    let non_finite = samples.iter().filter(|v| !v.is_finite()).count();
    if non_finite > 0 {
        return Err(ImageError::Decode {
            path: None,
            detail: format!(
                "{bits}-bit grey tiff holds {non_finite} samples that are NaN or infinite"
            ),
        });
    }
    let (lo, hi) = samples
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let mut notes = Vec::new();
    let (lo, hi) = if lo >= 0.0 && hi <= 1.0 {
        (0.0, 1.0)
    } else {
        notes.push(format!(
            "its {bits}-bit grey samples span {lo} to {hi}: stretched to the full 16-bit range"
        ));
        (lo, hi)
    };
    let span = (hi - lo).max(f64::MIN_POSITIVE);
    let grey: Vec<u16> = samples
        .iter()
        .map(|&v| ((v - lo) / span * 65535.0).round().clamp(0.0, 65535.0) as u16)
        .collect();
    let buf: ImageBuffer<Luma<u16>, Vec<u16>> =
        ImageBuffer::from_raw(width, height, grey).expect("length checked above");
    let mut img = DynamicImage::ImageLuma16(buf);
    if orientation != Orientation::NoTransforms {
        if opts.ignore_orientation {
            notes.push(
                "its TIFF orientation was ignored, as asked: the pixels are used as stored".into(),
            );
        } else {
            img.apply_orientation(orientation);
            notes.push(format!(
                "its TIFF orientation was applied, as an image viewer shows it: {}×{} px",
                img.width(),
                img.height()
            ));
        }
    }
    let DynamicImage::ImageLuma16(b) = img else {
        unreachable!("orientation keeps the pixel layout")
    };
    Ok(Some((
        crate::Image {
            width: b.width(),
            height: b.height(),
            pixels: crate::Pixels::Gray16(b.into_raw()),
        },
        notes,
    )))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;
    use tiff::encoder::{colortype, TiffEncoder};

    fn f32_tiff(w: u32, h: u32, data: &[f32]) -> Vec<u8> {
        let mut out = Cursor::new(Vec::new());
        TiffEncoder::new(&mut out)
            .unwrap()
            .write_image::<colortype::Gray32Float>(w, h, data)
            .unwrap();
        out.into_inner()
    }

    #[test]
    fn float_grey_in_unit_range_maps_to_16_bit() {
        let bytes = f32_tiff(2, 2, &[0.0, 0.5, 1.0, 0.25]);
        let (img, notes) = crate::decode_noted(&bytes, &LoadOptions::default()).unwrap();
        assert_eq!((img.width, img.height), (2, 2));
        let crate::Pixels::Gray16(p) = &img.pixels else {
            panic!("expected 16-bit grey");
        };
        assert_eq!(p, &[0, 32768, 65535, 16384]);
        assert!(notes.is_empty(), "{notes:?}");
    }

    #[test]
    fn float_grey_out_of_range_is_stretched_and_said() {
        let bytes = f32_tiff(2, 2, &[100.0, 200.0, 300.0, 100.0]);
        let (img, notes) = crate::decode_noted(&bytes, &LoadOptions::default()).unwrap();
        let crate::Pixels::Gray16(p) = &img.pixels else {
            panic!("expected 16-bit grey");
        };
        assert_eq!(p, &[0, 32768, 65535, 0]);
        assert!(notes[0].contains("100 to 300"), "{notes:?}");
    }

    #[test]
    fn nan_samples_are_refused_by_name() {
        let bytes = f32_tiff(2, 2, &[0.0, f32::NAN, 1.0, 0.25]);
        let e = crate::decode(&bytes, &LoadOptions::default()).unwrap_err();
        assert!(e.to_string().contains("NaN"), "{e}");
    }

    #[test]
    fn oversized_float_grey_is_refused_before_decoding() {
        let bytes = f32_tiff(4, 4, &[0.5; 16]);
        let opts = LoadOptions {
            max_pixels: 8,
            ..LoadOptions::default()
        };
        let e = crate::decode(&bytes, &opts).unwrap_err();
        assert!(matches!(e, ImageError::TooLarge { .. }), "{e}");
    }
}
