//! SIMD evaluation of the nonexp model.
