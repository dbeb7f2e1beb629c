//! The platform: the same rows and trainings whatever the CPU's vector units
//! and cache geometry (with qemu-x86_64 and unshare; a missing tool skips,
//! or fails with `ISAC_REQUIRE_TOOLS=1`).

mod util;

mod gemm_kernels;

mod vector_units;
