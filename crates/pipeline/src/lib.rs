//! The one API over the eyeforge stages.
#![deny(missing_docs)]
