//! Image loading (8/16-bit, paletted, grey/RGB) into channels, with limits and clear errors.
#![deny(missing_docs)]
