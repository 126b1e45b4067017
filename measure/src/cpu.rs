//! The CPU features a measurement ran with: what the build compiled in and what the machine has.

/// Whether each feature the marchers use is present.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Features {
    /// AVX2: the packet marcher's eight f32 lanes are one 256-bit register and its table
    /// lookups are gather instructions (without it, two SSE halves and loops over the lanes).
    pub avx2: bool,
    /// FMA: `mul_add` in the marchers' lane arithmetic is fused (without it, a multiply and an
    /// add).
    pub fma: bool,
    /// AVX-512F: no code path uses it; listed so that a figure says whether the machine had
    /// wider vectors the build left unused.
    pub avx512f: bool,
}

impl Features {
    /// The features this build was compiled for.
    #[must_use]
    pub fn compiled() -> Features {
        Features {
            avx2: cfg!(target_feature = "avx2"),
            fma: cfg!(target_feature = "fma"),
            avx512f: cfg!(target_feature = "avx512f"),
        }
    }

    /// The features this machine has (`None` off x86).
    #[must_use]
    pub fn detected() -> Option<Features> {
        #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
        {
            Some(Features {
                avx2: std::arch::is_x86_feature_detected!("avx2"),
                fma: std::arch::is_x86_feature_detected!("fma"),
                avx512f: std::arch::is_x86_feature_detected!("avx512f"),
            })
        }
        #[cfg(not(any(target_arch = "x86", target_arch = "x86_64")))]
        {
            None
        }
    }

    /// `(name, present)` in a fixed order.
    #[must_use]
    pub fn list(&self) -> [(&'static str, bool); 3] {
        [("avx2", self.avx2), ("fma", self.fma), ("avx512f", self.avx512f)]
    }
}
