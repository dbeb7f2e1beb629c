use super::*;

fn call_syevr(a: &[f64], n: i32) -> (Vec<f64>, Vec<f64>) {
    let mut a = a.to_vec();
    let (mut w, mut z) = (vec![0.0; n as usize], vec![0.0; (n * n) as usize]);
    let (mut work, mut iwork, mut m, mut info) = (vec![0.0; 1], vec![0; 1], 0, 0);
    let (j, r, u, z0) = (b'V' as c_char, b'A' as c_char, b'U' as c_char, 0.0);
    let mut isuppz = vec![0; 2 * n as usize];
    // A workspace query (lwork = liwork = -1), then the call, as clarabel does.
    let (mut lw, mut liw) = (-1, -1);
    for _ in 0..2 {
        unsafe {
            dsyevr_(
                &j,
                &r,
                &u,
                &n,
                a.as_mut_ptr(),
                &n,
                &z0,
                &z0,
                &0,
                &0,
                &-1.0,
                &mut m,
                w.as_mut_ptr(),
                z.as_mut_ptr(),
                &n,
                isuppz.as_mut_ptr(),
                work.as_mut_ptr(),
                &lw,
                iwork.as_mut_ptr(),
                &liw,
                &mut info,
            );
        }
        assert_eq!(info, 0);
        if lw == -1 {
            (lw, liw) = (work[0] as i32, iwork[0]);
            work.resize(lw as usize, 0.0);
            iwork.resize(liw as usize, 0);
        }
    }
    assert_eq!((info, m), (0, n));
    (w, z)
}

#[test]
fn syevr_decomposes_a_symmetric_matrix_in_ascending_order() {
    // Upper triangle only (the lower holds garbage that must not be read).
    let a = [
        3.0, 99.0, 99.0, 99.0, 2.0, 0.0, 99.0, 99.0, 4.0, 2.0, 3.0, 99.0, 0.0, 0.0, 0.0, 9.0,
    ];
    let (w, z) = call_syevr(&a, 4);
    for (got, want) in w.iter().zip([-1.0, -1.0, 8.0, 9.0]) {
        assert!((got - want).abs() < 1e-12, "{w:?}");
    }
    // Z diag(w) Z' is the matrix.
    let full = [
        [3.0, 2.0, 4.0, 0.0],
        [2.0, 0.0, 2.0, 0.0],
        [4.0, 2.0, 3.0, 0.0],
        [0.0, 0.0, 0.0, 9.0],
    ];
    for (i, row) in full.iter().enumerate() {
        for (j, want) in row.iter().enumerate() {
            let got: f64 = (0..4).map(|c| z[at(i, c, 4)] * w[c] * z[at(j, c, 4)]).sum();
            assert!((got - want).abs() < 1e-12, "({i}, {j}): {got} vs {want}");
        }
    }
}

#[test]
fn gesdd_gives_a_thin_svd_with_descending_values() {
    let a0 = [4.0, 1.0, 0.5, 2.0, 3.0, -1.0, 0.0, 1.0, 5.0];
    let mut a = a0;
    let (mut s, mut u, mut vt, mut work, mut info) = ([0.0; 3], [0.0; 9], [0.0; 9], vec![0.0], 0);
    let mut iwork = [0; 24];
    let mut lw = -1;
    for _ in 0..2 {
        unsafe {
            dgesdd_(
                &(b'S' as c_char),
                &3,
                &3,
                a.as_mut_ptr(),
                &3,
                s.as_mut_ptr(),
                u.as_mut_ptr(),
                &3,
                vt.as_mut_ptr(),
                &3,
                work.as_mut_ptr(),
                &lw,
                iwork.as_mut_ptr(),
                &mut info,
            );
        }
        if lw == -1 {
            lw = work[0] as i32;
            work.resize(lw as usize, 0.0);
        }
    }
    assert_eq!(info, 0);
    assert!(s[0] >= s[1] && s[1] >= s[2] && s[2] > 0.0, "{s:?}");
    for i in 0..3 {
        for j in 0..3 {
            let got: f64 = (0..3).map(|c| u[at(i, c, 3)] * s[c] * vt[at(c, j, 3)]).sum();
            assert!((got - a0[at(i, j, 3)]).abs() < 1e-12);
        }
    }
}

#[test]
fn potrf_and_potrs_solve_a_positive_definite_system() {
    for uplo in [b'U', b'L'] {
        let a0 = [4.0, 2.0, 0.6, 2.0, 5.0, 1.0, 0.6, 1.0, 3.0];
        let mut a = a0;
        let mut info = 0;
        let mut b = [1.0, 2.0, 3.0];
        unsafe {
            dpotrf_(&(uplo as c_char), &3, a.as_mut_ptr(), &3, &mut info);
            assert_eq!(info, 0);
            dpotrs_(&(uplo as c_char), &3, &1, a.as_ptr(), &3, b.as_mut_ptr(), &3, &mut info);
        }
        for i in 0..3 {
            let got: f64 = (0..3).map(|j| a0[at(i, j, 3)] * b[j]).sum();
            assert!((got - [1.0, 2.0, 3.0][i]).abs() < 1e-12, "{}", uplo as char);
        }
    }
    let mut not_pd = [1.0, 2.0, 2.0, 1.0];
    let mut info = 0;
    unsafe { dpotrf_(&(b'L' as c_char), &2, not_pd.as_mut_ptr(), &2, &mut info) };
    assert_eq!(info, 2);
}

#[test]
fn level_3_products_match_their_definitions() {
    // C = 2 A' B + 0.5 C with A 2x3 (so A' is 3x2), B 2x2.
    let a = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
    let b = [1.0, -1.0, 0.5, 2.0];
    let mut c = [1.0; 6];
    unsafe {
        dgemm_(
            &(b'T' as c_char),
            &(b'N' as c_char),
            &3,
            &2,
            &2,
            &2.0,
            a.as_ptr(),
            &2,
            b.as_ptr(),
            &2,
            &0.5,
            c.as_mut_ptr(),
            &3,
        );
    }
    for i in 0..3 {
        for j in 0..2 {
            let want = 2.0 * (0..2).map(|l| a[at(l, i, 2)] * b[at(l, j, 2)]).sum::<f64>() + 0.5;
            assert_eq!(c[at(i, j, 3)], want);
        }
    }
    // syr2k: upper triangle of A B' + B A' (n = 2, k = 3), lower untouched.
    let bb = [0.5, 1.0, -2.0, 0.0, 1.0, 3.0];
    let mut s = [7.0; 4];
    unsafe {
        dsyr2k_(
            &(b'U' as c_char),
            &(b'N' as c_char),
            &2,
            &3,
            &1.0,
            a.as_ptr(),
            &2,
            bb.as_ptr(),
            &2,
            &0.0,
            s.as_mut_ptr(),
            &2,
        );
    }
    let want = |i: usize, j: usize| {
        (0..3)
            .map(|l| a[at(i, l, 2)] * bb[at(j, l, 2)] + bb[at(i, l, 2)] * a[at(j, l, 2)])
            .sum::<f64>()
    };
    assert_eq!([s[0], s[2], s[3]], [want(0, 0), want(0, 1), want(1, 1)]);
    assert_eq!(s[1], 7.0);
}
