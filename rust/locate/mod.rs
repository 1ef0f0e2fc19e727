//! Location estimators: Algorithm 1 (`als_gn`, with its initialiser `init`).
pub mod als_gn;
pub mod init;
