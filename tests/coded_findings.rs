//! The entropy-coded links' findings (docs/quantised-links.md, "Coded
//! bits"): the table of the cheapest coded rows within 5% and 1% of the
//! unquantised loop is computed here from `results/bits_coded.csv`,
//! `results/fig3.csv` and the bits table's bound, and must be in the page.

use crate::util::*;

/// The cheapest coded row of `method` whose L3 is within `tol` of UC's,
/// as the page's table row.
fn table_row(rows: &[Row], method: &str, tol: f64, uc: f64, bound: f64) -> String {
    let best = rows
        .iter()
        .filter(|r| r["method"] == method && num(r, "lqr_cost_vs_uc") <= tol * uc)
        .min_by(|a, b| num(a, "coded_bits_per_step").total_cmp(&num(b, "coded_bits_per_step")))
        .unwrap_or_else(|| panic!("{method} reaches {tol}"));
    let coded = num(best, "coded_bits_per_step");
    format!(
        "| {method} | {}% | {} x {} | {} | {:.2} | {coded:.2} | {:.2} |",
        (tol * 100.0).round(),
        best["comp_dims"],
        best["bits"],
        best["bits_per_step"],
        num(best, "entropy_bits_per_step"),
        coded - bound
    )
}

/// The page's table: per target, the bound's row, then UC, PCA and task.
fn coded_table() -> String {
    let rows = committed("bits_coded");
    let uc = committed("fig3")
        .into_iter()
        .find(|r| r["method"] == "uc" && r["mode"] == "online" && r["obs_dims"] == "20")
        .map(|r| num(&r, "lqr_cost"))
        .expect("Fig. 3's uc online obs 20 row");
    let figure = std::fs::read_to_string(Dir::repo().join("results/figures/bits.md")).unwrap();
    // The bound's bits at each target, as the bits table prints them.
    let bound = |within: &str| -> f64 {
        let line = figure
            .lines()
            .find(|l| l.starts_with(&format!("| bound | {within} |")))
            .unwrap_or_else(|| panic!("results/figures/bits.md has the bound at {within}"));
        line.split('|').nth(5).unwrap().trim().parse().unwrap()
    };
    let mut out = vec![
        "| scheme | within | k x b | fixed-rate | entropy (histogram) | coded | coded minus the bound |".to_string(),
        "|---|---|---|---|---|---|---|".to_string(),
    ];
    for (tol, within) in [(0.05, "5%"), (0.01, "1%")] {
        let b = bound(within);
        out.push(format!("| bound | {within} | | {b:.2} | | | 0 |"));
        for method in ["uc", "pca", "task"] {
            out.push(table_row(&rows, method, tol, uc, b));
        }
    }
    out.join("\n")
}

#[test]
fn a_real_coder_spends_what_the_histogram_promises_but_not_off_the_training_spread() {
    // docs/quantised-links.md, "Coded bits": at the table's rows the coded
    // bits exceed the histogram entropy by at most 0.06 per step (UC at 3
    // bits spends less: 42.26 against 43.24); PCA at k = 2, whose L3 is
    // over 100 times UC's, spends more coded than fixed-rate at every rate.
    let rows = committed("bits_coded");
    let uc = 31.79;
    for (method, comp, bits) in [
        ("uc", "20", "3"),
        ("uc", "20", "4"),
        ("pca", "4", "3"),
        ("pca", "4", "4"),
        ("task", "2", "3"),
        ("task", "2", "4"),
    ] {
        let r = rows
            .iter()
            .find(|r| r["method"] == method && r["comp_dims"] == comp && r["bits"] == bits)
            .unwrap();
        let over = num(r, "coded_bits_per_step") - num(r, "entropy_bits_per_step");
        assert!(over < 0.06, "{method} {comp} x {bits}: {over}");
        if method == "uc" && bits == "3" {
            assert_eq!(
                format!(
                    "{:.2} {:.2}",
                    num(r, "coded_bits_per_step"),
                    num(r, "entropy_bits_per_step")
                ),
                "42.26 43.24"
            );
        }
    }
    let pca2: Vec<&Row> = rows
        .iter()
        .filter(|r| r["method"] == "pca" && r["comp_dims"] == "2")
        .collect();
    assert_eq!(pca2.len(), 12);
    for r in pca2 {
        assert!(num(r, "lqr_cost") > 100.0 * uc, "pca 2 x {}", r["bits"]);
        assert!(
            num(r, "coded_bits_per_step") > num(r, "bits_per_step"),
            "pca 2 x {}",
            r["bits"]
        );
    }
}

#[test]
fn the_coded_bits_table_is_the_committed_rows() {
    let table = coded_table();
    let page = std::fs::read_to_string(Dir::repo().join("docs/quantised-links.md")).unwrap();
    assert!(
        page.contains(&table),
        "docs/quantised-links.md lacks the table:\n{table}"
    );
}

#[test]
fn against_the_limit_at_the_cost_reached_the_innovation_code_is_closest() {
    // docs/quantised-links.md, "Against the limit at the cost reached":
    // the gaps of the coded table in results/figures/bits.md (held to the
    // committed rows by tests/docs.rs), and why the innovation code's
    // cheapest row within 5% is the one designed for 1.02.
    let figure = std::fs::read_to_string(Dir::repo().join("results/figures/bits.md")).unwrap();
    let coded = figure.split("\n\n").nth(1).expect("bits.md's coded table");
    let gap = |scheme: &str, within: &str| -> (String, String) {
        let line = coded
            .lines()
            .find(|l| l.starts_with(&format!("| {scheme} | {within} |")))
            .unwrap_or_else(|| panic!("no {scheme} at {within}"));
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        (cells[4].to_string(), cells[7].to_string())
    };
    for (scheme, within, sends, gap_bits) in [
        ("task", "5%", "2 x 3", "1.28"),
        ("task", "1%", "2 x 4", "1.78"),
        ("pca", "5%", "4 x 3", "5.26"),
        ("pca", "1%", "4 x 4", "7.18"),
        ("innovation", "5%", "design 1.02", "0.60"),
        ("innovation", "1%", "design 1.01", "0.56"),
    ] {
        assert_eq!(
            gap(scheme, within),
            (sends.to_string(), gap_bits.to_string()),
            "{scheme} {within}"
        );
    }
    for within in ["5%", "1%"] {
        assert!(coded.contains(&format!("| ae | {within} | not reached |")));
    }
    let uc = committed("fig3")
        .into_iter()
        .find(|r| r["method"] == "uc" && r["mode"] == "online" && r["obs_dims"] == "20")
        .map(|r| num(&r, "lqr_cost"))
        .unwrap();
    let designed = committed("innovation")
        .into_iter()
        .find(|r| r["method"] == "innovation" && r["obs_dims"] == "20" && r["cost_ratio"] == "1.05")
        .unwrap();
    assert_eq!(format!("{:.4}", num(&designed, "lqr_cost") / uc), "1.0509");
}
