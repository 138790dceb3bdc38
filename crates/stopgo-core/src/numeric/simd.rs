//! Which vector instructions the engine's loops run with, chosen once per process.
//!
//! Binaries are built for baseline x86-64 (so they run on any machine); the hot
//! loops are compiled three times, for baseline SSE2, AVX2 and AVX-512F, and
//! [`level`] picks the widest the CPU has. The loops use no fused multiply-add and
//! only IEEE-exact operations, so the three give the same bits (tested:
//! `engine_runs_are_bit_identical_at_every_simd_level`). `STOPGO_SIMD=baseline`,
//! `avx2` or `avx512` forces a level (lower than the CPU's only).

use std::sync::OnceLock;

/// A vector instruction set the hot loops are compiled for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    /// SSE2 (every x86-64; any other architecture's default).
    Baseline,
    /// AVX2: 4 doubles per instruction.
    Avx2,
    /// AVX-512F: 8 doubles per instruction.
    Avx512,
}

impl Level {
    /// The level's name as `STOPGO_SIMD` takes it.
    pub fn name(self) -> &'static str {
        match self {
            Level::Baseline => "baseline",
            Level::Avx2 => "avx2",
            Level::Avx512 => "avx512",
        }
    }
}

/// The widest level this CPU supports.
pub fn detected() -> Level {
    #[cfg(target_arch = "x86_64")]
    {
        // Every feature the AVX-512 loops are compiled with (avx512f implies fma and
        // f16c besides avx2).
        if std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512dq")
            && std::arch::is_x86_feature_detected!("avx512vl")
            && std::arch::is_x86_feature_detected!("fma")
            && std::arch::is_x86_feature_detected!("f16c")
            && std::arch::is_x86_feature_detected!("avx2")
        {
            return Level::Avx512;
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            return Level::Avx2;
        }
    }
    Level::Baseline
}

static LEVEL: OnceLock<Level> = OnceLock::new();

/// The level in use: [`detected`], lowered by `STOPGO_SIMD` if set (an unknown value or
/// a level the CPU lacks is ignored).
pub fn level() -> Level {
    *LEVEL.get_or_init(|| {
        let cpu = detected();
        let want = match std::env::var("STOPGO_SIMD").as_deref() {
            Ok("baseline") => Level::Baseline,
            Ok("avx2") => Level::Avx2,
            Ok("avx512") => Level::Avx512,
            _ => cpu,
        };
        want.min(cpu)
    })
}

/// Defines `pub fn $name(args)` that runs `$body` compiled for the [`level`] in use.
/// The body is written once, as a closure-free block over the arguments.
macro_rules! dispatched {
    (
        $(#[$doc:meta])*
        $vis:vis fn $name:ident $(<$($g:ident : $bound:path),*>)? ($($arg:ident : $ty:ty),* $(,)?) $(-> $ret:ty)? $body:block
    ) => {
        $(#[$doc])*
        #[allow(clippy::too_many_arguments)]
        $vis fn $name $(<$($g: $bound),*>)? ($($arg: $ty),*) $(-> $ret)? {
            #[inline(always)]
            #[allow(clippy::too_many_arguments)]
            fn body $(<$($g: $bound),*>)? ($($arg: $ty),*) $(-> $ret)? $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2")]
                #[allow(clippy::too_many_arguments)]
                fn avx2 $(<$($g: $bound),*>)? ($($arg: $ty),*) $(-> $ret)? { body $(::<$($g),*>)? ($($arg),*) }
                #[target_feature(enable = "avx512f,avx512dq,avx512vl")]
                #[allow(clippy::too_many_arguments)]
                fn avx512 $(<$($g: $bound),*>)? ($($arg: $ty),*) $(-> $ret)? { body $(::<$($g),*>)? ($($arg),*) }
                match $crate::numeric::simd::level() {
                    // SAFETY: `level` returns a level only when the CPU has its features.
                    $crate::numeric::simd::Level::Avx512 => unsafe { avx512 $(::<$($g),*>)? ($($arg),*) },
                    $crate::numeric::simd::Level::Avx2 => unsafe { avx2 $(::<$($g),*>)? ($($arg),*) },
                    $crate::numeric::simd::Level::Baseline => body $(::<$($g),*>)? ($($arg),*),
                }
            }
            #[cfg(not(target_arch = "x86_64"))]
            body $(::<$($g),*>)? ($($arg),*)
        }
    };
}
pub(crate) use dispatched;
