//! The BLAS products clarabel calls: ?gemm, ?gemv, ?symv, ?syrk and ?syr2k.

#[allow(unused_imports)]
use super::*;

/// C <- alpha op(A) op(B) + beta C (m x n, inner dimension k).
pub(super) unsafe fn gemm<T: Real>(
    ta: c_char,
    tb: c_char,
    m: c_int,
    n: c_int,
    k: c_int,
    alpha: T,
    a: *const T,
    lda: c_int,
    b: *const T,
    ldb: c_int,
    beta: T,
    c: *mut T,
    ldc: c_int,
) {
    let (m, n, k) = (m as usize, n as usize, k as usize);
    let (lda, ldb, ldc) = (lda as usize, ldb as usize, ldc as usize);
    let (ta, tb) = (is_trans(ta), is_trans(tb));
    for j in 0..n {
        for i in 0..m {
            let mut sum = T::zero();
            if alpha != T::zero() {
                for l in 0..k {
                    sum += op(a, ta, i, l, lda) * op(b, tb, l, j, ldb);
                }
            }
            let p = c.add(at(i, j, ldc));
            let old = if beta == T::zero() { T::zero() } else { beta * *p };
            *p = alpha * sum + old;
        }
    }
}

/// y <- alpha op(A) x + beta y, A m x n.
pub(super) unsafe fn gemv<T: Real>(
    trans: c_char,
    m: c_int,
    n: c_int,
    alpha: T,
    a: *const T,
    lda: c_int,
    x: *const T,
    incx: c_int,
    beta: T,
    y: *mut T,
    incy: c_int,
) {
    let trans = is_trans(trans);
    let (rows, cols) = if trans {
        (n as usize, m as usize)
    } else {
        (m as usize, n as usize)
    };
    let (lda, incx, incy) = (lda as usize, incx as isize, incy as isize);
    let mut out = vec![T::zero(); rows];
    for (i, o) in out.iter_mut().enumerate() {
        for j in 0..cols {
            *o += op(a, trans, i, j, lda) * *x.offset(strided(j, cols, incx));
        }
    }
    scale_vec(y, rows, incy, beta);
    for (i, o) in out.into_iter().enumerate() {
        *y.offset(strided(i, rows, incy)) += alpha * o;
    }
}

/// Element (i, j) of the symmetric matrix stored in the `uplo` triangle of `a`.
#[inline]
pub(super) unsafe fn sym<T: Real>(a: *const T, uplo: u8, i: usize, j: usize, ld: usize) -> T {
    let (r, c) = if (uplo == b'U') == (i <= j) { (i, j) } else { (j, i) };
    *a.add(at(r, c, ld))
}

/// y <- alpha A x + beta y, A symmetric n x n in its `uplo` triangle.
pub(super) unsafe fn symv<T: Real>(
    uplo: c_char,
    n: c_int,
    alpha: T,
    a: *const T,
    lda: c_int,
    x: *const T,
    incx: c_int,
    beta: T,
    y: *mut T,
    incy: c_int,
) {
    let (n, lda, uplo) = (n as usize, lda as usize, upper(uplo));
    let (incx, incy) = (incx as isize, incy as isize);
    let mut out = vec![T::zero(); n];
    for (i, o) in out.iter_mut().enumerate() {
        for j in 0..n {
            *o += sym(a, uplo, i, j, lda) * *x.offset(strided(j, n, incx));
        }
    }
    scale_vec(y, n, incy, beta);
    for (i, o) in out.into_iter().enumerate() {
        *y.offset(strided(i, n, incy)) += alpha * o;
    }
}

/// The `uplo` triangle of C <- alpha (op(A) op(B)' + op(B) op(A)') / (1 + [b is a]) + beta C:
/// `dsyrk` with `b = None`, `dsyr2k` with `b = Some(B)`; op(A) is n x k (A' when `trans`).
pub(super) unsafe fn rank_k<T: Real>(
    uplo: c_char,
    trans: c_char,
    n: c_int,
    k: c_int,
    alpha: T,
    a: *const T,
    lda: c_int,
    b: Option<(*const T, c_int)>,
    beta: T,
    c: *mut T,
    ldc: c_int,
) {
    let (n, k, lda, ldc, uplo) = (n as usize, k as usize, lda as usize, ldc as usize, upper(uplo));
    let trans = is_trans(trans);
    for j in 0..n {
        let rows = if uplo == b'U' { 0..j + 1 } else { j..n };
        for i in rows {
            let mut sum = T::zero();
            for l in 0..k {
                let (ail, ajl) = (op(a, trans, i, l, lda), op(a, trans, j, l, lda));
                sum += match b {
                    None => ail * ajl,
                    Some((b, ldb)) => {
                        let ldb = ldb as usize;
                        ail * op(b, trans, j, l, ldb) + op(b, trans, i, l, ldb) * ajl
                    }
                };
            }
            let p = c.add(at(i, j, ldc));
            let old = if beta == T::zero() { T::zero() } else { beta * *p };
            *p = alpha * sum + old;
        }
    }
}
