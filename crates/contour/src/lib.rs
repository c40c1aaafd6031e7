//! Sub-pixel zero contours of level-set functions by marching squares.
#![deny(missing_docs)]
