//! Distance-regularized level set evolution (DRLSE, Li et al. 2010), reference and production modes.
#![deny(missing_docs)]
