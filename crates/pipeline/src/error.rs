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
    /// The model stage refused its input; `at` names the file or option it came from.
    #[error("{}{source}", prefix(at))]
    Model {
        /// Where: a file, an option or a step (`surfaces`).
        at: Option<String>,
        /// The model's error.
        source: Box<eyeforge_model::ModelError>,
    },
    /// The mesher refused its input, or failed ([`eyeforge_mesh::MeshError::Internal`]).
    #[error("{}{source}", prefix(at))]
    Mesh {
        /// Where: the model file or the option.
        at: Option<String>,
        /// The mesher's error.
        source: Box<eyeforge_mesh::MeshError>,
    },
    /// The simulator refused a surface, a scenario or a step, or the simulation diverged.
    #[error("{}{source}", prefix(at))]
    Sim {
        /// Where: the input file or the option.
        at: Option<String>,
        /// The simulator's error.
        source: Box<eyeforge_sim::SimError>,
    },
    /// The CAD export or the gmsh backend failed.
    #[error("{}{source}", prefix(at))]
    Cad {
        /// Where: the model file or the option.
        at: Option<String>,
        /// The CAD crate's error.
        source: Box<eyeforge_cad::CadError>,
    },
    /// A finite-element analysis could not be set up or solved.
    #[error("{}{source}", prefix(at))]
    Analysis {
        /// Where: the model file.
        at: Option<String>,
        /// The analysis' error.
        source: Box<eyeforge_analysis::AnalysisError>,
    },
    /// No initialisation could be proposed from the image.
    #[error("{at}: {source}{hint}")]
    Init {
        /// The image, or the step that read it.
        at: String,
        /// Why.
        source: crate::init::InitError,
        /// What was written to help (the figure of the failure), or empty.
        hint: String,
    },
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

/// `"at: "`, or nothing without a place.
fn prefix(at: &Option<String>) -> String {
    at.as_ref().map(|a| format!("{a}: ")).unwrap_or_default()
}

impl Error {
    /// Whether the user can fix this by changing their input (exit code 2), rather than a run
    /// failure (1): a write that failed, a cancelled run, a bug of the mesher.
    pub fn is_bad_input(&self) -> bool {
        match self {
            Error::Io { .. } | Error::Cancelled => false,
            Error::Mesh { source, .. } => source.is_bad_input(),
            // gmsh missing or failing is the user's to fix (another gmsh, a coarser size).
            Error::Cad { source, .. } => !matches!(**source, eyeforge_cad::CadError::Io(_)),
            _ => true,
        }
    }

    /// The error with `label` (the spec a command read, say) in front of its place.
    pub fn within(mut self, label: &str) -> Self {
        match &mut self {
            Error::Usage(m) => *m = format!("{label}: {m}"),
            Error::Model { at, .. }
            | Error::Mesh { at, .. }
            | Error::Sim { at, .. }
            | Error::Cad { at, .. }
            | Error::Analysis { at, .. } => {
                *at = Some(match at.take() {
                    Some(a) => format!("{label}: {a}"),
                    None => label.to_string(),
                });
            }
            _ => {}
        }
        self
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

/// For each stage error: `From` (no place) and the constructor that names its place.
macro_rules! from_stage {
    ($($variant:ident($ty:ty), $ctor:ident, $doc:literal;)*) => {
        $(
            impl From<$ty> for Error {
                fn from(source: $ty) -> Self {
                    Error::$variant {
                        at: None,
                        source: Box::new(source),
                    }
                }
            }
        )*
        impl Error {
            $(
                #[doc = $doc]
                pub fn $ctor(at: impl std::fmt::Display, source: $ty) -> Self {
                    Error::$variant {
                        at: Some(at.to_string()),
                        source: Box::new(source),
                    }
                }
            )*
        }
    };
}
from_stage!(
    Model(eyeforge_model::ModelError), model, "A model error at `at` (a file, an option or a step).";
    Mesh(eyeforge_mesh::MeshError), mesh, "A mesher error at `at`.";
    Sim(eyeforge_sim::SimError), sim, "A simulator error at `at`.";
    Cad(eyeforge_cad::CadError), cad, "A CAD error at `at`.";
    Analysis(eyeforge_analysis::AnalysisError), analysis, "An analysis error at `at`.";
);

/// Result with the pipeline's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

#[cfg(test)]
mod tests {
    use super::*;
    use eyeforge_mesh::MeshError;

    #[test]
    fn stage_errors_keep_their_type_and_choose_the_exit_code() {
        let bug = Error::mesh("m.json", MeshError::Internal("a lost node".into()));
        assert!(!bug.is_bad_input(), "a mesher bug is a run failure");
        assert_eq!(
            bug.to_string(),
            "m.json: internal meshing error: a lost node"
        );
        let bad = Error::from(MeshError::BadDomain("no lens".into()));
        assert!(bad.is_bad_input());
        assert_eq!(bad.to_string(), "no lens");
        assert!(
            matches!(&bad, Error::Mesh { source, .. } if matches!(**source, MeshError::BadDomain(_)))
        );
        let io = Error::cad(
            "m.json",
            eyeforge_cad::CadError::Io(std::io::Error::other("full")),
        );
        assert!(
            !io.is_bad_input(),
            "a failed write is the run's, not the input's"
        );
    }

    #[test]
    fn within_puts_the_label_in_front_of_the_place() {
        let e = Error::from(MeshError::BadDomain("no lens".into())).within("spec.toml");
        assert_eq!(e.to_string(), "spec.toml: no lens");
        let e = Error::mesh("surfaces", MeshError::BadDomain("open".into())).within("spec.toml");
        assert_eq!(e.to_string(), "spec.toml: surfaces: open");
        assert_eq!(Error::Usage("bad".into()).within("a").to_string(), "a: bad");
        assert!(matches!(Error::Cancelled.within("a"), Error::Cancelled));
    }
}
