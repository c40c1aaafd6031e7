//! The error type of image loading and writing.

use std::fmt;
use std::path::{Path, PathBuf};

/// Everything that can go wrong when loading, decoding or writing an image.
///
/// Every message is a single lower-case line. When the image came from a file, the
/// message starts with the file's path, e.g. `scan.png: cannot decode image: ...`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ImageError {
    /// The file could not be opened or read.
    #[error("{}: cannot read file: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },

    /// The data is not in a format this crate can decode (PNG, JPEG, TIFF, BMP), or uses a
    /// feature of such a format that the decoder does not support.
    #[error("{}unsupported or unrecognised image format: {detail}", Prefix(path))]
    UnsupportedFormat {
        /// The file, when loading from a path.
        path: Option<PathBuf>,
        /// What was found.
        detail: String,
    },

    /// The data has a known format but is truncated, corrupt or empty.
    #[error("{}cannot decode image: {detail}", Prefix(path))]
    Decode {
        /// The file, when loading from a path.
        path: Option<PathBuf>,
        /// The decoder's explanation (lower-cased, on one line).
        detail: String,
    },

    /// The image has fewer than 2 rows or 2 columns.
    #[error(
        "{}image is {width}×{height} pixels; at least 2×2 is needed",
        Prefix(path)
    )]
    TooSmall {
        /// The file, when loading from a path.
        path: Option<PathBuf>,
        /// Width in pixels.
        width: u32,
        /// Height in pixels.
        height: u32,
    },

    /// The image has more pixels than [`LoadOptions::max_pixels`](crate::LoadOptions::max_pixels).
    #[error(
        "{}image is {width}×{height} = {}, above the limit of {} (raise it with --max-pixels)",
        Prefix(path),
        Count(u64::from(*width) * u64::from(*height)),
        Count(*limit)
    )]
    TooLarge {
        /// The file, when loading from a path.
        path: Option<PathBuf>,
        /// Width in pixels.
        width: u32,
        /// Height in pixels.
        height: u32,
        /// The limit in force, in pixels.
        limit: u64,
    },

    /// The image would need more memory than the process has ([`crate::LoadOptions::memory`]).
    #[error(
        "{}image is {width}×{height}: working on it needs about {} of memory, more than the {} this process can still allocate (downscale the image, or free memory)",
        Prefix(path),
        Bytes(*need_bytes),
        Bytes(*available_bytes)
    )]
    OutOfMemory {
        /// The file, when loading from a path.
        path: Option<PathBuf>,
        /// Width in pixels.
        width: u32,
        /// Height in pixels.
        height: u32,
        /// Estimated need, bytes.
        need_bytes: u64,
        /// What the process can still allocate, bytes.
        available_bytes: u64,
    },

    /// A writer was given a pixel buffer whose length does not match its dimensions.
    #[error(
        "pixel buffer has {actual} values but {width}×{height}×{channels} = {} are needed",
        u64::from(*width) * u64::from(*height) * u64::from(*channels)
    )]
    DimensionMismatch {
        /// Width in pixels.
        width: u32,
        /// Height in pixels.
        height: u32,
        /// Values per pixel (1 for grey, 3 for RGB).
        channels: u8,
        /// Length of the buffer that was passed.
        actual: usize,
    },

    /// The encoder failed (an I/O error of the writer, or dimensions the format cannot store).
    #[error("cannot encode image: {detail}")]
    Encode {
        /// The encoder's explanation (lower-cased, on one line).
        detail: String,
    },
}

impl ImageError {
    /// Attaches `path` to errors that carry an optional path.
    pub(crate) fn with_path(mut self, p: &Path) -> Self {
        match &mut self {
            ImageError::UnsupportedFormat { path, .. }
            | ImageError::Decode { path, .. }
            | ImageError::TooSmall { path, .. }
            | ImageError::TooLarge { path, .. }
            | ImageError::OutOfMemory { path, .. } => *path = Some(p.to_path_buf()),
            ImageError::Io { .. }
            | ImageError::DimensionMismatch { .. }
            | ImageError::Encode { .. } => {}
        }
        self
    }
}

/// Displays a byte count in MB or GB (decimal), e.g. `3.2 GB`.
struct Bytes(u64);

impl std::fmt::Display for Bytes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let b = self.0 as f64;
        if b >= 1e9 {
            write!(f, "{:.1} GB", b / 1e9)
        } else {
            write!(f, "{:.0} MB", b / 1e6)
        }
    }
}

/// Displays `"<path>: "` or nothing.
struct Prefix<'a>(&'a Option<PathBuf>);

impl fmt::Display for Prefix<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(p) => write!(f, "{}: ", p.display()),
            None => Ok(()),
        }
    }
}

/// Displays a pixel count as `"400 px"` below a megapixel, else `"400 Mpx"` / `"7.5 Mpx"`.
struct Count(u64);

impl fmt::Display for Count {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let n = self.0;
        if n < 1_000_000 {
            return write!(f, "{n} px");
        }
        let m = n as f64 / 1e6;
        let s = if m >= 100.0 {
            format!("{m:.0}")
        } else {
            format!("{m:.1}")
        };
        let s = s.strip_suffix(".0").unwrap_or(&s);
        write!(f, "{s} Mpx")
    }
}

/// One line, first letter lower-case: for embedding a dependency's message in ours.
pub(crate) fn one_line(msg: impl fmt::Display) -> String {
    let s = msg.to_string();
    let s: String = s.split_whitespace().collect::<Vec<_>>().join(" ");
    let mut chars = s.chars();
    match chars.next() {
        Some(c) if c.is_uppercase() && !chars.clone().next().is_some_and(char::is_uppercase) => {
            c.to_lowercase().chain(chars).collect()
        }
        _ => s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_are_human() {
        assert_eq!(Count(400).to_string(), "400 px");
        assert_eq!(Count(400_000_000).to_string(), "400 Mpx");
        assert_eq!(Count(200_000_000).to_string(), "200 Mpx");
        assert_eq!(Count(7_500_000).to_string(), "7.5 Mpx");
        assert_eq!(Count(12_000_000).to_string(), "12 Mpx");
    }

    #[test]
    fn too_large_message_matches_spec() {
        let e = ImageError::TooLarge {
            path: None,
            width: 20000,
            height: 20000,
            limit: 200_000_000,
        };
        assert_eq!(
            e.to_string(),
            "image is 20000×20000 = 400 Mpx, above the limit of 200 Mpx (raise it with --max-pixels)"
        );
        let e = e.with_path(Path::new("scan.png"));
        assert!(e.to_string().starts_with("scan.png: image is 20000×20000"));
    }

    #[test]
    fn one_line_lowercases_and_joins() {
        assert_eq!(
            one_line("Format error\n  decoding Png"),
            "format error decoding Png"
        );
        assert_eq!(one_line("PNG broke"), "PNG broke");
        assert_eq!(one_line(""), "");
    }
}
