//! What this CPU can do, detected once per process: the twin's engines and the Allan kernel
//! take their fused multiply-add paths from here, so every hot loop selects its path the same
//! way.

use std::sync::OnceLock;

/// Instruction-set extensions the hot loops use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Features {
    /// Fused multiply-add (x86-64 FMA3).
    pub fma: bool,
    /// 256-bit integer and float vectors (x86-64 AVX2).
    pub avx2: bool,
}

/// This CPU's features, detected at the first call.
pub fn features() -> Features {
    static FEATURES: OnceLock<Features> = OnceLock::new();
    *FEATURES.get_or_init(detect)
}

#[cfg(target_arch = "x86_64")]
fn detect() -> Features {
    Features {
        fma: std::arch::is_x86_feature_detected!("fma"),
        avx2: std::arch::is_x86_feature_detected!("avx2"),
    }
}

#[cfg(not(target_arch = "x86_64"))]
fn detect() -> Features {
    Features {
        fma: false,
        avx2: false,
    }
}
