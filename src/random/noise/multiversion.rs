//! `multiversion!`, which compiles a generic noise body once per
//! instruction set and dispatches on a [`Backend`] (chosen by
//! [`crate::base::isa`]).

#[allow(unused_imports)]
use super::*;

/// Compiles a generic body three times (plain, AVX2, AVX-512F) and
/// dispatches on a [`Backend`]. No FMA is enabled, and Rust never contracts
/// `a * b + c`, so the three copies compute bit-identical results. With
/// `[extra, ...]` after the body's name, the body takes those const generics
/// after `R` and then the instruction set (`ISA_PORTABLE`, `ISA_AVX2`,
/// `ISA_AVX512`), so that it can use explicit intrinsics in the copy
/// compiled for them.
macro_rules! multiversion {
    ($name:ident => $generic:ident ($($arg:ident : $ty:ty),* $(,)?)) => {
        multiversion!(@emit $name, $generic, (), ($($arg : $ty),*));
    };
    ($name:ident => $generic:ident [$($extra:tt),*] ($($arg:ident : $ty:ty),* $(,)?)) => {
        multiversion!(@emit $name, $generic, ([$($extra),*]), ($($arg : $ty),*));
    };
    (@call $generic:ident, $isa:ident, (), ($($arg:ident),*)) => { $generic::<R>($($arg),*) };
    (@call $generic:ident, $isa:ident, ([$($extra:tt),*]), ($($arg:ident),*)) => {
        $generic::<R, $($extra,)* $isa>($($arg),*)
    };
    (@emit $name:ident, $generic:ident, ($($with:tt)?), ($($arg:ident : $ty:ty),*)) => {
        mod $name {
            #[allow(unused_imports)]
            use super::*;

            #[inline(never)]
            fn portable<const R: usize>($($arg: $ty),*) {
                multiversion!(@call $generic, ISA_PORTABLE, ($($with)?), ($($arg),*))
            }

            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2")]
            #[inline(never)]
            unsafe fn avx2<const R: usize>($($arg: $ty),*) {
                multiversion!(@call $generic, ISA_AVX2, ($($with)?), ($($arg),*))
            }

            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx512f")]
            #[inline(never)]
            unsafe fn avx512<const R: usize>($($arg: $ty),*) {
                multiversion!(@call $generic, ISA_AVX512, ($($with)?), ($($arg),*))
            }

            #[inline(always)]
            pub(super) fn run<const R: usize>(backend: Backend, $($arg: $ty),*) {
                match backend.0 {
                    Isa::Portable => portable::<R>($($arg),*),
                    // SAFETY: `Backend(Isa::Avx2)` is only built by
                    // `Backend::avx2` after `is_x86_feature_detected!("avx2")`.
                    #[cfg(target_arch = "x86_64")]
                    Isa::Avx2 => unsafe { avx2::<R>($($arg),*) },
                    // SAFETY: likewise, after detecting "avx512f".
                    #[cfg(target_arch = "x86_64")]
                    Isa::Avx512 => unsafe { avx512::<R>($($arg),*) },
                    #[cfg(not(target_arch = "x86_64"))]
                    _ => portable::<R>($($arg),*),
                }
            }
        }
    };
}
