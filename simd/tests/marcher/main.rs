//! The marchers' tests, in one test binary: each binary compiles its own copy of every marcher
//! it calls (the marchers are generic over channel types and counters), so five binaries cost
//! five times the build of one.

mod far_segments;
mod packet;
mod sggx;
mod split;
mod storage;
mod traversal;
