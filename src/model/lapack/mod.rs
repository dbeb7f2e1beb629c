//! The BLAS and LAPACK routines that the conic solver's semidefinite cone
//! calls (clarabel's `sdp` feature, for [`super::sdp`]), in pure Rust, so
//! that isac links no system library.
//!
//! clarabel declares these routines through the `blas` and `lapack` crates
//! and leaves their definitions to the final link; this module defines them
//! with the Fortran names and calling convention (every argument by pointer,
//! column-major storage with leading dimensions). The matrices the rate
//! bound hands them are a few rows square, so plain loops serve the level-2
//! and level-3 products, Cholesky and LU; the symmetric eigen-decomposition
//! and the SVD come from nalgebra (Householder reduction and implicit QR),
//! sorted as LAPACK sorts them (eigenvalues ascending, singular values
//! descending). Only the modes clarabel uses are implemented (all
//! eigenvalues, the thin SVD); any other mode returns a negative `info`
//! naming the argument, as LAPACK does. Both precisions are defined, as
//! clarabel's wrappers reference both.
//!
//! [`link`] is called by the bound so that the linker keeps this module.
//! The level-2 and level-3 products are in `blas`, the factorisations and
//! decompositions in `solve`, the Fortran entry points here.

#![allow(clippy::too_many_arguments, clippy::missing_safety_doc, non_snake_case)]

use std::os::raw::{c_char, c_int};

use nalgebra::{DMatrix, RealField};

mod blas;
mod solve;

use self::blas::*;
use self::solve::*;

/// A real scalar of either precision.
trait Real: RealField + Copy {}
impl Real for f64 {}
impl Real for f32 {}

/// A workspace size as the scalar LAPACK returns it in `work[0]`.
fn size<T: Real>(n: usize) -> T {
    nalgebra::convert(n as f64)
}

/// Column-major element (i, j) of a matrix with leading dimension `ld`.
#[inline]
fn at(i: usize, j: usize, ld: usize) -> usize {
    i + j * ld
}

fn upper(c: c_char) -> u8 {
    (c as u8).to_ascii_uppercase()
}

fn is_trans(c: c_char) -> bool {
    matches!(upper(c), b'T' | b'C')
}

/// `op(M)(i, j)` for a column-major `M` with leading dimension `ld`.
#[inline]
unsafe fn op<T: Real>(m: *const T, trans: bool, i: usize, j: usize, ld: usize) -> T {
    if trans {
        *m.add(at(j, i, ld))
    } else {
        *m.add(at(i, j, ld))
    }
}

/// y <- beta y over `len` entries with stride `inc` (beta = 0 writes zeros, reading nothing).
unsafe fn scale_vec<T: Real>(y: *mut T, len: usize, inc: isize, beta: T) {
    for i in 0..len {
        let p = y.offset(strided(i, len, inc));
        *p = if beta == T::zero() { T::zero() } else { beta * *p };
    }
}

/// The offset of element i of a BLAS vector of `len` entries and stride `inc`
/// (a negative stride walks the vector backwards, as BLAS defines it).
fn strided(i: usize, len: usize, inc: isize) -> isize {
    if inc >= 0 {
        i as isize * inc
    } else {
        (len - 1 - i) as isize * -inc
    }
}

/// Defines the Fortran entry points of one precision.
macro_rules! entry_points {
    ($t:ty, $gemm:ident, $gemv:ident, $symv:ident, $syrk:ident, $syr2k:ident, $potrf:ident, $potrs:ident,
     $gesv:ident, $syevr:ident, $gesvd:ident, $gesdd:ident) => {
        /// BLAS `?gemm`.
        #[no_mangle]
        pub unsafe extern "C" fn $gemm(
            ta: *const c_char,
            tb: *const c_char,
            m: *const c_int,
            n: *const c_int,
            k: *const c_int,
            alpha: *const $t,
            a: *const $t,
            lda: *const c_int,
            b: *const $t,
            ldb: *const c_int,
            beta: *const $t,
            c: *mut $t,
            ldc: *const c_int,
        ) {
            gemm(*ta, *tb, *m, *n, *k, *alpha, a, *lda, b, *ldb, *beta, c, *ldc)
        }
        /// BLAS `?gemv`.
        #[no_mangle]
        pub unsafe extern "C" fn $gemv(
            trans: *const c_char,
            m: *const c_int,
            n: *const c_int,
            alpha: *const $t,
            a: *const $t,
            lda: *const c_int,
            x: *const $t,
            incx: *const c_int,
            beta: *const $t,
            y: *mut $t,
            incy: *const c_int,
        ) {
            gemv(*trans, *m, *n, *alpha, a, *lda, x, *incx, *beta, y, *incy)
        }
        /// BLAS `?symv`.
        #[no_mangle]
        pub unsafe extern "C" fn $symv(
            uplo: *const c_char,
            n: *const c_int,
            alpha: *const $t,
            a: *const $t,
            lda: *const c_int,
            x: *const $t,
            incx: *const c_int,
            beta: *const $t,
            y: *mut $t,
            incy: *const c_int,
        ) {
            symv(*uplo, *n, *alpha, a, *lda, x, *incx, *beta, y, *incy)
        }
        /// BLAS `?syrk`.
        #[no_mangle]
        pub unsafe extern "C" fn $syrk(
            uplo: *const c_char,
            trans: *const c_char,
            n: *const c_int,
            k: *const c_int,
            alpha: *const $t,
            a: *const $t,
            lda: *const c_int,
            beta: *const $t,
            c: *mut $t,
            ldc: *const c_int,
        ) {
            rank_k(*uplo, *trans, *n, *k, *alpha, a, *lda, None, *beta, c, *ldc)
        }
        /// BLAS `?syr2k`.
        #[no_mangle]
        pub unsafe extern "C" fn $syr2k(
            uplo: *const c_char,
            trans: *const c_char,
            n: *const c_int,
            k: *const c_int,
            alpha: *const $t,
            a: *const $t,
            lda: *const c_int,
            b: *const $t,
            ldb: *const c_int,
            beta: *const $t,
            c: *mut $t,
            ldc: *const c_int,
        ) {
            rank_k(
                *uplo,
                *trans,
                *n,
                *k,
                *alpha,
                a,
                *lda,
                Some((b, *ldb)),
                *beta,
                c,
                *ldc,
            )
        }
        /// LAPACK `?potrf`.
        #[no_mangle]
        pub unsafe extern "C" fn $potrf(
            uplo: *const c_char,
            n: *const c_int,
            a: *mut $t,
            lda: *const c_int,
            info: *mut c_int,
        ) {
            potrf(*uplo, *n, a, *lda, info)
        }
        /// LAPACK `?potrs`.
        #[no_mangle]
        pub unsafe extern "C" fn $potrs(
            uplo: *const c_char,
            n: *const c_int,
            nrhs: *const c_int,
            a: *const $t,
            lda: *const c_int,
            b: *mut $t,
            ldb: *const c_int,
            info: *mut c_int,
        ) {
            potrs(*uplo, *n, *nrhs, a, *lda, b, *ldb, info)
        }
        /// LAPACK `?gesv`.
        #[no_mangle]
        pub unsafe extern "C" fn $gesv(
            n: *const c_int,
            nrhs: *const c_int,
            a: *mut $t,
            lda: *const c_int,
            ipiv: *mut c_int,
            b: *mut $t,
            ldb: *const c_int,
            info: *mut c_int,
        ) {
            gesv(*n, *nrhs, a, *lda, ipiv, b, *ldb, info)
        }
        /// LAPACK `?syevr` (range = 'A').
        #[no_mangle]
        pub unsafe extern "C" fn $syevr(
            jobz: *const c_char,
            range: *const c_char,
            uplo: *const c_char,
            n: *const c_int,
            a: *mut $t,
            lda: *const c_int,
            _vl: *const $t,
            _vu: *const $t,
            _il: *const c_int,
            _iu: *const c_int,
            _abstol: *const $t,
            m: *mut c_int,
            w: *mut $t,
            z: *mut $t,
            ldz: *const c_int,
            _isuppz: *mut c_int,
            work: *mut $t,
            lwork: *const c_int,
            iwork: *mut c_int,
            liwork: *const c_int,
            info: *mut c_int,
        ) {
            syevr(
                *jobz, *range, *uplo, *n, a, *lda, m, w, z, *ldz, work, *lwork, iwork, *liwork, info,
            )
        }
        /// LAPACK `?gesvd` (jobu = jobvt = 'S').
        #[no_mangle]
        pub unsafe extern "C" fn $gesvd(
            jobu: *const c_char,
            jobvt: *const c_char,
            m: *const c_int,
            n: *const c_int,
            a: *mut $t,
            lda: *const c_int,
            s: *mut $t,
            u: *mut $t,
            ldu: *const c_int,
            vt: *mut $t,
            ldvt: *const c_int,
            work: *mut $t,
            lwork: *const c_int,
            info: *mut c_int,
        ) {
            if *jobu != *jobvt {
                *info = -2;
                return;
            }
            gesvd(*jobu, *m, *n, a, *lda, s, u, *ldu, vt, *ldvt, work, *lwork, info)
        }
        /// LAPACK `?gesdd` (jobz = 'S'), computed as `?gesvd`.
        #[no_mangle]
        pub unsafe extern "C" fn $gesdd(
            jobz: *const c_char,
            m: *const c_int,
            n: *const c_int,
            a: *mut $t,
            lda: *const c_int,
            s: *mut $t,
            u: *mut $t,
            ldu: *const c_int,
            vt: *mut $t,
            ldvt: *const c_int,
            work: *mut $t,
            lwork: *const c_int,
            _iwork: *mut c_int,
            info: *mut c_int,
        ) {
            gesvd(*jobz, *m, *n, a, *lda, s, u, *ldu, vt, *ldvt, work, *lwork, info)
        }
    };
}

entry_points!(f64, dgemm_, dgemv_, dsymv_, dsyrk_, dsyr2k_, dpotrf_, dpotrs_, dgesv_, dsyevr_, dgesvd_, dgesdd_);
entry_points!(f32, sgemm_, sgemv_, ssymv_, ssyrk_, ssyr2k_, spotrf_, spotrs_, sgesv_, ssyevr_, sgesvd_, sgesdd_);

/// Keeps the entry points in the final link: the static linker pulls an
/// object out of a library only for a symbol already asked for, and
/// clarabel's references come after this crate's on the command line.
#[inline(never)]
pub fn link() {
    let used: [*const (); 4] = [
        dgemm_ as *const (),
        dsyevr_ as *const (),
        dgesdd_ as *const (),
        sgemm_ as *const (),
    ];
    std::hint::black_box(used);
}

#[cfg(test)]
mod tests;
