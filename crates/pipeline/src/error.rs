//! Errors of the pipeline, split by who can fix them.
//!
//! [`Error::is_bad_input`] tells the CLI which exit code to use: `2` for input the user can
//! correct (a spec, an image, a parameter), `1` for failures of the run itself (disk full…).

use std::path::PathBuf;

/// A spec that does not parse or validate. Messages are one line, lower-case, and name the key.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SpecError {
    /// TOML syntax or a key/type mismatch.
    #[error("{}{message}", line.map(|l| format!("line {l}: ")).unwrap_or_default())]
    Syntax {
        /// 1-based line of the offending text, when known.
        line: Option<usize>,
        /// The parser's message (unknown key, missing field, wrong type…).
        message: String,
    },
    /// A key whose value is not allowed.
    #[error("{key}: {why}")]
    Invalid {
        /// Dotted path of the key, e.g. `structure "lens".alpha`.
        key: String,
        /// What is wrong and what is allowed.
        why: String,
    },
}

/// Any pipeline error.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The spec file at `path` is invalid.
    #[error("{}: {source}", path.display())]
    Spec {
        /// The spec file.
        path: PathBuf,
        /// What is wrong with it.
        source: SpecError,
    },
    /// An input image could not be used (unreadable, corrupt, too large…).
    #[error("{0}")]
    Image(#[from] eyeforge_imageio::ImageError),
    /// Phantom parameters out of range.
    #[error("phantom: {0}")]
    Phantom(#[from] eyeforge_phantom::PhantomError),
    /// A structure could not be segmented as specified (init outside the image, bad parameters…).
    #[error("{}: structure {structure:?}: {why}", path.display())]
    Structure {
        /// The spec file.
        path: PathBuf,
        /// The structure's name.
        structure: String,
        /// What is wrong.
        why: String,
    },
    /// A bad argument or option value not tied to a file.
    #[error("{0}")]
    Usage(String),
    /// An input file could not be read (missing, unreadable).
    #[error("{}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The system's error.
        source: std::io::Error,
    },
    /// Writing an output failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The system's error.
        source: std::io::Error,
    },
    /// The model could not be assembled, at a place of the image (issue 19 §5): the message
    /// names it in millimetres and pixels, and `at_px` holds it on each side of the axis.
    #[error("{message}")]
    ModelAt {
        /// The whole message, as [`Error::Usage`]'s.
        message: String,
        /// The place, image pixels.
        at_px: Vec<eyeforge_core::Point2>,
        /// The segmentation whose model failed, for the figure of the place.
        segmentation: Option<Box<crate::segment::Segmentation>>,
    },
    /// The run was cancelled by the caller.
    #[error("cancelled")]
    Cancelled,
}

impl Error {
    /// Whether the user can fix this by changing their input (exit code 2), rather than a run failure (1).
    pub fn is_bad_input(&self) -> bool {
        !matches!(self, Error::Io { .. } | Error::Cancelled)
    }

    /// An error reading the input `path`.
    pub fn read(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Read {
            path: path.into(),
            source,
        }
    }

    /// An I/O error writing `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}

/// Result with the pipeline's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
