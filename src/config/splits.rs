//! The splits of a budget over sensors: every way of giving each sensor a
//! comp dim (and bits) within the budget, listed or counted.

use super::BudgetRule;

/// Every split of budget `r` over sensors with at most `obs[s]` dims each,
/// in lexicographic order of (dim(z^1), dim(z^2), ...).
pub fn splits(r: usize, obs: &[usize]) -> Vec<Vec<usize>> {
    fn rec(r: usize, obs: &[usize], prefix: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
        match obs {
            [] => {
                if r == 0 {
                    out.push(prefix.clone());
                }
            }
            [o, rest @ ..] => {
                let room: usize = rest.iter().sum();
                for d in r.saturating_sub(room)..=r.min(*o) {
                    prefix.push(d);
                    rec(r - d, rest, prefix, out);
                    prefix.pop();
                }
            }
        }
    }
    let mut out = Vec::new();
    rec(r, obs, &mut Vec::new(), &mut out);
    out
}

/// How many splits of budget `r` there are over sensors with at most
/// `obs[s]` dims each (the length of [`splits`], counted without listing them).
pub fn split_count(r: usize, obs: &[usize]) -> u128 {
    // ways[b]: the splits of b over the sensors so far.
    let mut ways = vec![0u128; r + 1];
    ways[0] = 1;
    for &o in obs {
        let mut next = vec![0u128; r + 1];
        for (b, w) in ways.iter().enumerate().filter(|(_, w)| **w > 0) {
            for d in 0..=o.min(r - b) {
                next[b + d] = next[b + d].saturating_add(*w);
            }
        }
        ways = next;
    }
    ways[r]
}

/// The splits budget `r` allows under `rule`: every split of `r` (`exact`),
/// or of 1, 2, ..., r in that order (`at-most`).
pub fn allowed(r: usize, obs: &[usize], rule: BudgetRule) -> Vec<Vec<usize>> {
    match rule {
        BudgetRule::Exact => splits(r, obs),
        BudgetRule::AtMost => (1..=r).flat_map(|s| splits(s, obs)).collect(),
    }
}

/// A point's comp dims and bits per sensor (empty bits: unquantised).
pub type Setting = (Vec<usize>, Vec<u32>);

/// Every choice of comp dim k_s <= obs[s] and bits b_s (from `bits`) per
/// sensor with sum_s k_s b_s <= `budget` (`at-most`) or = `budget`
/// (`exact`), at least one sensor sending; a silent sensor's bits are 0.
/// In sensor-major order: sensor 0's choice varies slowest.
pub fn bit_splits(budget: usize, obs: &[usize], bits: &[u32], rule: BudgetRule) -> Vec<Setting> {
    fn rec(left: usize, obs: &[usize], bits: &[u32], prefix: &mut Setting, exact: bool, out: &mut Vec<Setting>) {
        let s = prefix.0.len();
        if s == obs.len() {
            if prefix.0.iter().any(|&k| k > 0) && (!exact || left == 0) {
                out.push(prefix.clone());
            }
            return;
        }
        let mut choose = |k: usize, b: u32, spent: usize, prefix: &mut Setting| {
            prefix.0.push(k);
            prefix.1.push(b);
            rec(left - spent, obs, bits, prefix, exact, out);
            prefix.0.pop();
            prefix.1.pop();
        };
        choose(0, 0, 0, prefix);
        for k in 1..=obs[s] {
            for &b in bits {
                let spent = k * b as usize;
                if spent <= left {
                    choose(k, b, spent, prefix);
                }
            }
        }
    }
    let mut out = Vec::new();
    rec(
        budget,
        obs,
        bits,
        &mut (Vec::new(), Vec::new()),
        rule == BudgetRule::Exact,
        &mut out,
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_counts_are_the_number_of_splits() {
        for (r, obs) in [
            (3, vec![20, 20]),
            (8, vec![10, 8, 12, 6, 10, 8, 12, 6]),
            (5, vec![2, 2]),
            (0, vec![3]),
        ] {
            assert_eq!(split_count(r, &obs), splits(r, &obs).len() as u128, "{r} over {obs:?}");
        }
        assert_eq!(split_count(8, &[10, 8, 12, 6, 10, 8, 12, 6]), 6419);
    }

    #[test]
    fn splits_are_every_allocation_of_the_budget() {
        assert_eq!(splits(2, &[1, 2]), vec![vec![0, 2], vec![1, 1]]);
        assert_eq!(splits(6, &[20, 20]).len(), 7);
        assert_eq!(splits(6, &[20, 20])[1], vec![1, 5]);
        // Three sensors of dims 2, 1, 3, budget 3: C(5,2) = 10 unconstrained,
        // minus those with d1 = 3 (1) or d2 >= 2 (3): 6, each summing to 3.
        let s = splits(3, &[2, 1, 3]);
        assert_eq!(s.len(), 6, "{s:?}");
        assert!(s
            .iter()
            .all(|d| d.iter().sum::<usize>() == 3 && d[0] <= 2 && d[1] <= 1 && d[2] <= 3));
        let mut sorted = s.clone();
        sorted.sort();
        sorted.dedup();
        assert_eq!(sorted, s, "lexicographic and without repeats");
        assert!(splits(9, &[2, 3]).is_empty());
    }

    #[test]
    fn bit_splits_are_every_choice_of_dims_and_bits_within_the_budget() {
        // One sensor of 20 rows, bits 1..4, 8 bits per step: k b <= 8.
        let one = bit_splits(8, &[20], &[1, 2, 3, 4], BudgetRule::AtMost);
        let want: usize = [1usize, 2, 3, 4].iter().map(|b| 8 / b).sum();
        assert_eq!(one.len(), want, "{one:?}");
        assert!(one.iter().all(|(k, b)| k[0] * b[0] as usize <= 8 && k[0] >= 1));
        let exact = bit_splits(8, &[20], &[1, 2, 3, 4], BudgetRule::Exact);
        assert_eq!(exact, vec![(vec![2], vec![4]), (vec![4], vec![2]), (vec![8], vec![1])]);
        // Two sensors: a silent sensor sends 0 dims at 0 bits; never both silent.
        let two = bit_splits(4, &[2, 2], &[2, 4], BudgetRule::AtMost);
        assert!(two
            .iter()
            .all(|(k, b)| k.iter().zip(b).all(|(&k, &b)| (k == 0) == (b == 0))));
        assert!(two.iter().all(|(k, _)| k.iter().any(|&k| k > 0)));
        assert!(two.contains(&(vec![1, 1], vec![2, 2])) && two.contains(&(vec![0, 1], vec![0, 4])));
        // Sensor 0 silent: 3 choices of sensor 1; (1, 2 bits): 2; (1, 4) and (2, 2): 1 each.
        assert_eq!(two.len(), 7, "{two:?}");
    }
}
