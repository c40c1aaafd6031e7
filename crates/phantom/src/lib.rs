//! Realistic synthetic meridional eye-slice photographs with exact ground truth.
#![deny(missing_docs)]
