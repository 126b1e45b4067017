//! Cross-crate tests. The workspace README is this crate's documentation, so its Rust examples
//! run as doctests and cannot drift from the API.
#![doc = include_str!("../../README.md")]
#![forbid(unsafe_code)]
