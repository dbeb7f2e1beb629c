//! The instruction sets isac's hot paths are compiled for, and the one
//! run-time choice among them that the closed loop, PCA and the noise share.
//!
//! Batches store each component as a contiguous run over the rounds, so the
//! closed loop and PCA are sums of scaled rows ([`crate::base::lincomb`]).
//! Their hot paths are compiled three times (portable, AVX2, AVX-512F) by
//! [`dispatch!`] (the noise's by its own `multiversion!` macro), and
//! [`backend`] picks one at run time, so the binary stays portable. No FMA
//! is used: the wider copies only widen the vectors, every operation and
//! its order stay the same, so the results are bit-identical to the
//! portable path (tests compare them).
//!
//! `ISAC_SIMD=portable|avx2|avx512f` caps the instruction set (the default
//! is the best this CPU has); `ISAC_PORTABLE=1` is `ISAC_SIMD=portable`.

/// The instruction sets a [`Backend`] is compiled for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Isa {
    /// Baseline code (SSE2 on x86-64).
    Portable,
    /// AVX2 (4 lanes of f64).
    Avx2,
    /// AVX-512F (8 lanes of f64).
    Avx512,
}

/// Which compiled copy of the kernels to run. All give bit-identical results;
/// only the speed differs.
///
/// A `Backend` other than [`Backend::portable`] can only be obtained after the
/// CPU was found to support it, which is what makes the dispatch sound.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Backend(pub(crate) Isa);

impl Backend {
    /// The portable copy (baseline x86-64 SSE2, or any other target).
    pub const fn portable() -> Self {
        Backend(Isa::Portable)
    }

    /// The AVX2 copy, if this CPU has AVX2.
    pub fn avx2() -> Option<Self> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            return Some(Backend(Isa::Avx2));
        }
        None
    }

    /// The AVX-512F copy, if this CPU has AVX-512F.
    pub fn avx512() -> Option<Self> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx512f") {
            return Some(Backend(Isa::Avx512));
        }
        None
    }

    /// The fastest copy this CPU supports (AVX-512F, else AVX2, else portable).
    pub fn best() -> Self {
        Self::avx512().or_else(Self::avx2).unwrap_or(Self::portable())
    }

    /// The instruction set this copy uses; the CPU is known to have it.
    pub fn isa(self) -> Isa {
        self.0
    }

    /// The fastest copy this CPU supports that is at most `cap`.
    pub fn at_most(cap: Isa) -> Self {
        match cap {
            Isa::Avx512 => Self::best(),
            Isa::Avx2 => Self::avx2().unwrap_or(Self::portable()),
            Isa::Portable => Self::portable(),
        }
    }

    /// "portable", "avx2" or "avx512f".
    pub fn name(self) -> &'static str {
        match self.0 {
            Isa::Portable => "portable",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512f",
        }
    }
}

/// Runs `body` with its arguments in the copy compiled for `backend`'s
/// instruction set: `dispatch!(backend, fn(chunk: Chunk = self, spec:
/// &LoopSpec<'_> = spec) -> ChunkOutput { chunk.run_steps(spec) })`. The
/// body becomes an `#[inline(always)]` function that three wrappers call
/// (portable, `#[target_feature(enable = "avx2")]`, `"avx512f"`), so it is
/// compiled inside each instruction set; a closure handed to a
/// target-feature function would not be (its loops stay baseline SSE2).
#[macro_export]
macro_rules! dispatch {
    ($backend:expr, fn($($arg:ident: $ty:ty = $val:expr),* $(,)?) -> $ret:ty $body:block) => {{
        #[inline(always)]
        fn body($($arg: $ty),*) -> $ret $body
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        unsafe fn avx2($($arg: $ty),*) -> $ret {
            body($($arg),*)
        }
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx512f")]
        unsafe fn avx512($($arg: $ty),*) -> $ret {
            body($($arg),*)
        }
        // The arguments are evaluated here, outside the unsafe blocks.
        let ($($arg,)*) = ($($val,)*);
        match $crate::base::isa::Backend::isa($backend) {
            // SAFETY: a `Backend` of an instruction set other than the
            // portable one is only built after the CPU was found to support it.
            #[cfg(target_arch = "x86_64")]
            $crate::base::isa::Isa::Avx512 => unsafe { avx512($($arg),*) },
            // SAFETY: likewise.
            #[cfg(target_arch = "x86_64")]
            $crate::base::isa::Isa::Avx2 => unsafe { avx2($($arg),*) },
            _ => body($($arg),*),
        }
    }};
}
pub use dispatch;

/// The highest instruction set the environment allows: `ISAC_PORTABLE=1`
/// forces the portable path, `ISAC_SIMD` caps it (unset: no cap; a value
/// [`check_env`] refuses means no cap here; `isac bench` prints the choice).
pub fn simd_cap() -> Isa {
    if std::env::var_os("ISAC_PORTABLE").is_some_and(|v| v == "1") {
        return Isa::Portable;
    }
    match std::env::var("ISAC_SIMD").as_deref() {
        Ok("portable") => Isa::Portable,
        Ok("avx2") => Isa::Avx2,
        _ => Isa::Avx512,
    }
}

/// Refuses an `ISAC_SIMD` that is none of `portable`, `avx2`, `avx512f`
/// (checked once when a command starts, so that a typo is not a silent
/// fallback to the fastest path).
pub fn check_env() -> crate::base::error::Result<()> {
    match std::env::var_os("ISAC_SIMD") {
        None => Ok(()),
        Some(v) if ["portable", "avx2", "avx512f"].iter().any(|ok| v == *ok) => Ok(()),
        Some(v) => Err(crate::base::error::Error::config(
            "environment",
            "ISAC_SIMD",
            format!("`{}` is not one of portable, avx2, avx512f", v.to_string_lossy()),
        )),
    }
}

/// The copy of the kernels to run: the best this CPU has within [`simd_cap`].
/// The closed loop, PCA and the counter-based noise all use it. Chosen once
/// per process (PCA asks at every step), so the environment is read once.
pub fn backend() -> Backend {
    static CHOSEN: std::sync::OnceLock<Backend> = std::sync::OnceLock::new();
    *CHOSEN.get_or_init(|| Backend::at_most(simd_cap()))
}

/// The vector extensions isac dispatches on that this CPU has, of `avx2`,
/// `fma`, `avx512f` (empty off x86-64).
pub fn cpu_features() -> Vec<&'static str> {
    #[cfg(target_arch = "x86_64")]
    {
        let has = [
            ("avx2", std::is_x86_feature_detected!("avx2")),
            ("fma", std::is_x86_feature_detected!("fma")),
            ("avx512f", std::is_x86_feature_detected!("avx512f")),
        ];
        has.iter().filter(|(_, on)| *on).map(|(f, _)| *f).collect()
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        Vec::new()
    }
}

/// The first value of `key` in `/proc/cpuinfo`.
fn cpuinfo(key: &str) -> Option<String> {
    let text = std::fs::read_to_string("/proc/cpuinfo").ok()?;
    let line = text
        .lines()
        .find(|l| l.split_once(':').is_some_and(|(k, _)| k.trim() == key))?;
    Some(line.split_once(':')?.1.trim().to_string())
}

/// The CPU's model name (`/proc/cpuinfo`), or `unknown`.
pub fn cpu_model() -> String {
    cpuinfo("model name").unwrap_or_else(|| "unknown".into())
}

/// The CPU's family and model numbers (`/proc/cpuinfo`), e.g. `family 25
/// model 17`, or `unknown`: what tells CPU generations apart under one model name.
pub fn cpu_family_model() -> String {
    match (cpuinfo("cpu family"), cpuinfo("model")) {
        (Some(f), Some(m)) => format!("family {f} model {m}"),
        _ => "unknown".into(),
    }
}
