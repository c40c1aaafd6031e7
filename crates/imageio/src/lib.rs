//! Image loading (8/16-bit, paletted, grey/RGB) into channels, with limits and clear errors.
//!
//! # Conventions
//!
//! * Image space is pixels, `x` to the right and `y` down; the centre of the pixel in
//!   column `i` and row `j` is the point `(i, j)`. [`Image::channel`] returns a
//!   [`Grid2`] indexed `(row, col)` = `(y, x)`, one cell per pixel.
//! * Pixels are stored interleaved, row-major ([`Pixels`]).
//! * Channel values are in 0..=255 units whatever the bit depth: 16-bit samples are
//!   divided by 257, so 65535 maps to exactly 255.
//! * Alpha is composited over white on load and then dropped.
//! * The format is recognised from the content (magic bytes), never from the file name.
//!   PNG, JPEG, TIFF and BMP are supported, including 16-bit PNG/TIFF and paletted PNG/BMP.
//! * Images whose every pixel is neutral (R = G = B), such as grey-palette BMPs, are stored
//!   as grey ([`Pixels::Gray8`] / [`Pixels::Gray16`]); others as RGB.
//!
//! # Safety against hostile files
//!
//! Before any pixel is decoded the header is read and its dimensions are checked against
//! [`LoadOptions::max_pixels`]; the decoder also runs under [`image::Limits`] (maximum
//! width and height, and an allocation budget) derived from that limit, so a forged
//! header cannot make it allocate gigabytes. No input makes these functions panic.
#![deny(missing_docs)]

mod error;
mod load;
mod pixels;
mod tiff_grey;
mod write;

use std::fmt;
use std::str::FromStr;

pub use error::ImageError;
pub use eyeforge_core::Grid2;
pub use load::{decode, decode_noted, load, load_noted};
pub use pixels::srgb_to_lab;
pub use write::{jpeg_roundtrip_rgb8, write_jpeg_rgb8, write_png_gray8, write_png_rgb8};

/// Interleaved, row-major pixel samples.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Pixels {
    /// 8-bit grey, one sample per pixel.
    Gray8(Vec<u8>),
    /// 16-bit grey, one sample per pixel.
    Gray16(Vec<u16>),
    /// 8-bit colour, `[r, g, b]` per pixel.
    Rgb8(Vec<u8>),
    /// 16-bit colour, `[r, g, b]` per pixel.
    Rgb16(Vec<u16>),
}

/// A decoded image.
///
/// `pixels` should hold `width × height` pixels. The methods never panic: if a hand-built
/// image has fewer samples than that, the missing pixels read as black.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Image {
    /// Width in pixels (number of columns).
    pub width: u32,
    /// Height in pixels (number of rows).
    pub height: u32,
    /// The samples.
    pub pixels: Pixels,
}

/// Options of [`load`] and [`decode`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LoadOptions {
    /// Largest accepted `width × height`; larger images fail with [`ImageError::TooLarge`]
    /// before their pixels are decoded. Default: 200 000 000.
    pub max_pixels: u64,
    /// The memory the caller can still spend on this image, and how much it spends per pixel:
    /// an image whose `width × height × bytes_per_pixel` exceeds `available_bytes` fails with
    /// [`ImageError::OutOfMemory`] before its pixels are decoded (instead of the allocation
    /// aborting the process later). `None` (the default): no check.
    pub memory: Option<MemoryBudget>,
    /// Leave the pixels as stored, ignoring the EXIF orientation (JPEG, PNG eXIf, TIFF,
    /// WebP) that every image viewer applies. Default: `false`, the orientation is applied.
    pub ignore_orientation: bool,
}

/// See [`LoadOptions::memory`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MemoryBudget {
    /// Bytes the process can still allocate.
    pub available_bytes: u64,
    /// Bytes the caller needs per pixel of the image (decoding and all that follows).
    pub bytes_per_pixel: u64,
}

impl Default for LoadOptions {
    fn default() -> Self {
        Self {
            max_pixels: 200_000_000,
            memory: None,
            ignore_orientation: false,
        }
    }
}

/// A scalar view of an image, see [`Image::channel`].
///
/// Serialized (serde), parsed ([`FromStr`]) and displayed with the snake-case names
/// `gray`, `r`, `g`, `b`, `saturation`, `background_distance`, `lab_l`, `lab_a`, `lab_b`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Channel {
    /// Rec. 601 luma `0.299 R + 0.587 G + 0.114 B`; for grey images the grey value itself.
    Gray,
    /// Red (the grey value for grey images).
    R,
    /// Green (the grey value for grey images).
    G,
    /// Blue (the grey value for grey images).
    B,
    /// HSV saturation `(max − min) / max` times 255 (0 for black and for grey pixels).
    Saturation,
    /// Euclidean RGB distance from [`Image::background_colour`], clamped to 0..=255.
    BackgroundDistance,
    /// CIE 1976 lightness L* (sRGB, D65 white), scaled to 0..=255 (`255 L*/100`), as in 8-bit
    /// Lab encodings. Perceptual, so equal steps are about equally visible in dark and light
    /// tissue.
    LabL,
    /// CIE 1976 a* (green −, red/magenta +) plus 128, as in 8-bit Lab encodings. Separates
    /// pink or brown tissue from grey and blue-grey neighbours of the same lightness.
    LabA,
    /// CIE 1976 b* (blue −, yellow +) plus 128. Separates purple (haematoxylin) from pink
    /// (eosin) and from white.
    LabB,
}

impl Channel {
    /// All channels, in declaration order.
    pub const ALL: [Channel; 9] = [
        Channel::Gray,
        Channel::R,
        Channel::G,
        Channel::B,
        Channel::Saturation,
        Channel::BackgroundDistance,
        Channel::LabL,
        Channel::LabA,
        Channel::LabB,
    ];

    /// The snake-case name used by serde, [`FromStr`] and [`Display`](fmt::Display).
    pub fn name(self) -> &'static str {
        match self {
            Channel::Gray => "gray",
            Channel::R => "r",
            Channel::G => "g",
            Channel::B => "b",
            Channel::Saturation => "saturation",
            Channel::BackgroundDistance => "background_distance",
            Channel::LabL => "lab_l",
            Channel::LabA => "lab_a",
            Channel::LabB => "lab_b",
        }
    }
}

impl fmt::Display for Channel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The error of parsing a [`Channel`] from an unknown name.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown channel {name:?}; expected one of gray, r, g, b, saturation, background_distance, lab_l, lab_a, lab_b")]
pub struct ParseChannelError {
    /// The name that was given.
    pub name: String,
}

impl FromStr for Channel {
    type Err = ParseChannelError;

    /// Parses the exact snake-case name (see [`Channel::name`]).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Channel::ALL
            .into_iter()
            .find(|c| c.name() == s)
            .ok_or_else(|| ParseChannelError { name: s.to_owned() })
    }
}
