//! The error type of this crate.

use std::path::PathBuf;

/// Why an export, a gmsh run or a mesh read failed. Messages are one line that says what is
/// wrong and, where it helps, what to do.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CadError {
    /// The model cannot be exported as it is (a broken chain reference, an open region, a
    /// spline that leaves the half-plane, ...).
    #[error("model: {what}: {message}")]
    BadModel {
        /// The tissue or chain concerned.
        what: String,
        /// What is wrong.
        message: String,
    },
    /// A bad option value (mesh size, element order, ...).
    #[error("option {name}: {message}")]
    BadOption {
        /// Option name.
        name: String,
        /// What is wrong.
        message: String,
    },
    /// Writing the output failed.
    #[error("write failed: {0}")]
    Io(#[from] std::io::Error),
    /// No gmsh executable was found.
    #[error("gmsh not found ({searched}); install it with `pip install gmsh` (then set EYEFORGE_GMSH to the `gmsh` script of that environment) or `apt install gmsh`, or set EYEFORGE_GMSH to the gmsh executable")]
    GmshNotFound {
        /// Where it was looked for.
        searched: String,
    },
    /// gmsh ran but failed.
    #[error("gmsh {exe} failed ({status}) on {input}: {last_lines}")]
    GmshFailed {
        /// The executable.
        exe: PathBuf,
        /// The .geo file.
        input: PathBuf,
        /// Exit status, or `timeout after N s`.
        status: String,
        /// The last lines of its log (errors first).
        last_lines: String,
    },
    /// A MSH file could not be parsed ([`crate::read_msh41_file`] adds the file).
    #[error("{}:{line}: {message}", file.display())]
    MshFile {
        /// The file.
        file: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// MSH text could not be parsed.
    #[error("msh line {line}: {message}")]
    Msh {
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
}

impl CadError {
    /// Whether the error is the caller's input (a bad model, option or mesh file) rather than
    /// the environment (I/O, gmsh missing or failing): the CLI maps these to exit code 2.
    pub fn is_bad_input(&self) -> bool {
        matches!(
            self,
            CadError::BadModel { .. }
                | CadError::BadOption { .. }
                | CadError::Msh { .. }
                | CadError::MshFile { .. }
        )
    }

    pub(crate) fn model(what: impl Into<String>, message: impl Into<String>) -> Self {
        CadError::BadModel {
            what: what.into(),
            message: message.into(),
        }
    }
}
