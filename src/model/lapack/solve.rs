//! The LAPACK routines clarabel calls: Cholesky (?potrf, ?potrs), LU
//! (?gesv), the symmetric eigen-decomposition (?syevr) and the thin SVD
//! (?gesvd, ?gesdd).

#[allow(unused_imports)]
use super::*;

/// The Cholesky factor in the `uplo` triangle of `a` (A = U'U or L L'); info > 0: minor not positive.
pub(super) unsafe fn potrf<T: Real>(uplo: c_char, n: c_int, a: *mut T, lda: c_int, info: *mut c_int) {
    let (n, lda, up) = (n as usize, lda as usize, upper(uplo) == b'U');
    // Element (i, j) of L (i >= j), stored as L or as U = L'.
    let idx = |i: usize, j: usize| if up { at(j, i, lda) } else { at(i, j, lda) };
    *info = 0;
    for j in 0..n {
        let mut d = *a.add(idx(j, j));
        for l in 0..j {
            let v = *a.add(idx(j, l));
            d -= v * v;
        }
        if d <= T::zero() || !d.is_finite() {
            *a.add(idx(j, j)) = d;
            *info = j as c_int + 1;
            return;
        }
        let d = d.sqrt();
        *a.add(idx(j, j)) = d;
        for i in j + 1..n {
            let mut s = *a.add(idx(i, j));
            for l in 0..j {
                s -= *a.add(idx(i, l)) * *a.add(idx(j, l));
            }
            *a.add(idx(i, j)) = s / d;
        }
    }
}

/// Solves A X = B with `potrf`'s factor of A; B is n x nrhs.
pub(super) unsafe fn potrs<T: Real>(
    uplo: c_char,
    n: c_int,
    nrhs: c_int,
    a: *const T,
    lda: c_int,
    b: *mut T,
    ldb: c_int,
    info: *mut c_int,
) {
    let (n, lda, ldb, up) = (n as usize, lda as usize, ldb as usize, upper(uplo) == b'U');
    let l = |i: usize, j: usize| {
        if up {
            *a.add(at(j, i, lda))
        } else {
            *a.add(at(i, j, lda))
        }
    };
    for r in 0..nrhs as usize {
        let x = b.add(r * ldb);
        for i in 0..n {
            let mut s = *x.add(i);
            for j in 0..i {
                s -= l(i, j) * *x.add(j);
            }
            *x.add(i) = s / l(i, i);
        }
        for i in (0..n).rev() {
            let mut s = *x.add(i);
            for j in i + 1..n {
                s -= l(j, i) * *x.add(j);
            }
            *x.add(i) = s / l(i, i);
        }
    }
    *info = 0;
}

/// Solves A X = B by LU with partial pivoting (A is overwritten by its factors).
pub(super) unsafe fn gesv<T: Real>(
    n: c_int,
    nrhs: c_int,
    a: *mut T,
    lda: c_int,
    ipiv: *mut c_int,
    b: *mut T,
    ldb: c_int,
    info: *mut c_int,
) {
    let (n, lda, ldb, nrhs) = (n as usize, lda as usize, ldb as usize, nrhs as usize);
    *info = 0;
    for j in 0..n {
        let p = (j..n)
            .max_by(|&x, &y| {
                let (x, y) = ((*a.add(at(x, j, lda))).abs(), (*a.add(at(y, j, lda))).abs());
                x.partial_cmp(&y).unwrap_or(std::cmp::Ordering::Equal)
            })
            .unwrap_or(j);
        *ipiv.add(j) = p as c_int + 1;
        if p != j {
            for c in 0..n {
                std::ptr::swap(a.add(at(p, c, lda)), a.add(at(j, c, lda)));
            }
            for c in 0..nrhs {
                std::ptr::swap(b.add(at(p, c, ldb)), b.add(at(j, c, ldb)));
            }
        }
        let d = *a.add(at(j, j, lda));
        if d == T::zero() {
            *info = j as c_int + 1;
            return;
        }
        for i in j + 1..n {
            let f = *a.add(at(i, j, lda)) / d;
            *a.add(at(i, j, lda)) = f;
            for c in j + 1..n {
                *a.add(at(i, c, lda)) -= f * *a.add(at(j, c, lda));
            }
            for c in 0..nrhs {
                *b.add(at(i, c, ldb)) -= f * *b.add(at(j, c, ldb));
            }
        }
    }
    for c in 0..nrhs {
        let x = b.add(c * ldb);
        for i in (0..n).rev() {
            let mut s = *x.add(i);
            for j in i + 1..n {
                s -= *a.add(at(i, j, lda)) * *x.add(j);
            }
            *x.add(i) = s / *a.add(at(i, i, lda));
        }
    }
}

/// All eigenvalues (ascending, into `w`) and, for jobz = 'V', the eigenvectors
/// (columns of `z`) of the symmetric matrix in the `uplo` triangle of `a`.
pub(super) unsafe fn syevr<T: Real>(
    jobz: c_char,
    range: c_char,
    uplo: c_char,
    n: c_int,
    a: *mut T,
    lda: c_int,
    m: *mut c_int,
    w: *mut T,
    z: *mut T,
    ldz: c_int,
    work: *mut T,
    lwork: c_int,
    iwork: *mut c_int,
    liwork: c_int,
    info: *mut c_int,
) {
    *info = 0;
    if upper(range) != b'A' {
        *info = -2;
        return;
    }
    let nn = n as usize;
    if lwork == -1 || liwork == -1 {
        *work = size(26 * nn.max(1));
        *iwork = 10 * n.max(1);
        return;
    }
    let (lda, uplo) = (lda as usize, upper(uplo));
    let s = DMatrix::from_fn(nn, nn, |i, j| sym(a, uplo, i, j, lda));
    let eig = s.symmetric_eigen();
    let mut order: Vec<usize> = (0..nn).collect();
    order.sort_by(|&x, &y| {
        eig.eigenvalues[x]
            .partial_cmp(&eig.eigenvalues[y])
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    for (c, &o) in order.iter().enumerate() {
        *w.add(c) = eig.eigenvalues[o];
        if upper(jobz) == b'V' {
            for r in 0..nn {
                *z.add(at(r, c, ldz as usize)) = eig.eigenvectors[(r, o)];
            }
        }
    }
    *m = n;
}

/// The thin SVD A = U diag(s) V' of an m x n matrix (singular values descending):
/// `gesvd`/`gesdd` with jobu = jobvt = 'S'.
pub(super) unsafe fn gesvd<T: Real>(
    job: c_char,
    m: c_int,
    n: c_int,
    a: *mut T,
    lda: c_int,
    s: *mut T,
    u: *mut T,
    ldu: c_int,
    vt: *mut T,
    ldvt: c_int,
    work: *mut T,
    lwork: c_int,
    info: *mut c_int,
) {
    *info = 0;
    if upper(job) != b'S' {
        *info = -1;
        return;
    }
    let (mm, nn) = (m as usize, n as usize);
    let k = mm.min(nn);
    if lwork == -1 {
        *work = size((5 * k + mm.max(nn)).max(1));
        return;
    }
    let lda = lda as usize;
    let x = DMatrix::from_fn(mm, nn, |i, j| *a.add(at(i, j, lda)));
    let svd = x.svd(true, true);
    let (Some(uu), Some(vv)) = (svd.u, svd.v_t) else {
        *info = 1;
        return;
    };
    for c in 0..k {
        *s.add(c) = svd.singular_values[c];
        for r in 0..mm {
            *u.add(at(r, c, ldu as usize)) = uu[(r, c)];
        }
        for j in 0..nn {
            *vt.add(at(c, j, ldvt as usize)) = vv[(c, j)];
        }
    }
}
