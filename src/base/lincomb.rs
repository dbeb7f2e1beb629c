//! The one kernel the closed loop and PCA share: a sum of scaled rows over
//! the rounds, laid out so that the compiler vectorises it across rounds in
//! whichever instruction set [`crate::base::isa::dispatch!`] compiled the
//! caller for. Every output is the same sum in the same order of rows on
//! every path, so the paths agree bit for bit.

#![allow(clippy::needless_range_loop)]

/// out[j] += sum_r coeffs[r] * rows[r*n + j] for every round j < n, summed
/// in the order of r. Rounds go in blocks of 32 (then 8, then one by one)
/// held in registers, so each output is loaded and stored once however many
/// rows are combined, and each coefficient is broadcast once per block.
#[inline(always)]
pub fn lincomb(out: &mut [f64], coeffs: &[f64], rows: &[f64], n: usize) {
    assert!(out.len() >= n && rows.len() >= coeffs.len() * n);
    let mut j = lincomb_blocks::<32>(out, coeffs, rows, n, 0);
    j = lincomb_blocks::<8>(out, coeffs, rows, n, j);
    for j in j..n {
        let mut acc = out[j];
        for (r, &c) in coeffs.iter().enumerate() {
            acc += c * rows[r * n + j];
        }
        out[j] = acc;
    }
}

/// [`lincomb`] on the whole blocks of `W` rounds from round `j`; returns
/// the first round not done.
#[inline(always)]
fn lincomb_blocks<const W: usize>(out: &mut [f64], coeffs: &[f64], rows: &[f64], n: usize, mut j: usize) -> usize {
    while j + W <= n {
        let o: &mut [f64; W] = (&mut out[j..j + W]).try_into().expect("a block of W");
        let mut acc = *o;
        for (r, &c) in coeffs.iter().enumerate() {
            let row: &[f64; W] = rows[r * n + j..r * n + j + W].try_into().expect("a block of W");
            for q in 0..W {
                acc[q] += c * row[q];
            }
        }
        *o = acc;
        j += W;
    }
    j
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lincomb_matches_the_plain_sum_for_any_length() {
        for n in [1, 7, 8, 13, 32, 45, 64, 128] {
            let rows: Vec<f64> = (0..3 * n).map(|i| (i as f64 * 0.37).sin()).collect();
            let coeffs = [0.5, -2.0, 3.25];
            let mut out: Vec<f64> = (0..n).map(|j| j as f64).collect();
            let want: Vec<f64> = (0..n)
                .map(|j| {
                    let mut a = j as f64;
                    for (r, c) in coeffs.iter().enumerate() {
                        a += c * rows[r * n + j];
                    }
                    a
                })
                .collect();
            lincomb(&mut out, &coeffs, &rows, n);
            assert_eq!(out, want);
        }
    }
}
