//! The table `isac run` prints when a sweep is done: one line per row it
//! computed (method, mode, dims, L1, L2, L3 with standard errors) and, where
//! the paper reports the same point (`results/paper/values.csv`), the
//! paper's number beside ours in brackets.

use crate::base::point::{join, Method};
use crate::experiment::row::PointResult;
use crate::output::paper;
use crate::simulation::metrics::Estimate;

/// `mean ± se`, four significant digits, or `-` when undefined.
fn estimate(e: Option<Estimate>) -> String {
    match e {
        None => "-".to_string(),
        Some(e) => format!("{} ± {}", significant(e.mean), significant(e.std_err)),
    }
}

/// Four significant digits, plain for moderate magnitudes, else scientific.
fn significant(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let a = v.abs();
    if (1e-3..1e5).contains(&a) {
        let decimals = (3 - a.log10().floor() as i32).max(0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v:.3e}")
    }
}

/// A paper value as the paper prints it (plain, or scientific when huge or tiny).
fn as_printed(v: f64) -> String {
    if (1e-3..1e5).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// The summary of `rows` of experiment `name` (the rows this run computed),
/// among `all` the experiment's rows.
pub fn table(name: &str, rows: &[PointResult], all: &[PointResult]) -> String {
    let figure = paper::values(name);
    // The compressed series of a figure run over obs dims when the
    // experiment's rows have more than one (Figs. 4 and 5), over comp dims
    // otherwise (Fig. 3).
    let mut compressed_obs: Vec<&Vec<usize>> = all
        .iter()
        .filter(|r| r.point.method != Method::Uc)
        .map(|r| &r.point.obs_dims)
        .collect();
    compressed_obs.sort();
    compressed_obs.dedup();
    let over_obs = compressed_obs.len() > 1;
    let cell = |r: &PointResult, e: Option<Estimate>, metric: &str| {
        let ours = estimate(e);
        match paper::value(&figure, r, metric, over_obs) {
            Some(p) => format!("{ours} [{}]", as_printed(p)),
            None => ours,
        }
    };
    let mut lines = vec![[
        "method".to_string(),
        "mode".into(),
        "obs".into(),
        "comp".into(),
        "L1 recon_mse".into(),
        "L2 state_mse".into(),
        "L3 lqr_cost".into(),
    ]];
    for r in rows {
        let m = &r.metrics;
        // L1 of a single sensor only: the paper gives two-sensor L1 per sensor.
        let recon = match m.recon_mse[..] {
            [e] => cell(r, e, "recon_mse"),
            _ => m.recon_mse.iter().map(|e| estimate(*e)).collect::<Vec<_>>().join("; "),
        };
        let mut best = String::new();
        if !r.best.is_empty() {
            best = format!(" (best {})", join(&r.best));
        }
        lines.push([
            r.point.method.name().to_string(),
            format!(
                "{}{}",
                r.point.mode.name(),
                r.search.map_or(String::new(), |s| format!(" {}", s.name()))
            ),
            join(&r.point.obs_dims),
            if r.point.bits.is_empty() {
                join(&r.point.comp_dims)
            } else {
                format!("{} ({} bits)", join(&r.point.comp_dims), join(&r.point.bits))
            },
            recon,
            cell(r, m.state_mse, "state_mse"),
            cell(r, m.lqr_cost, "lqr_cost") + &best,
        ]);
    }
    let widths: Vec<usize> = (0..7)
        .map(|c| lines.iter().map(|l| l[c].chars().count()).max().unwrap_or(0))
        .collect();
    let mut out = format!(
        "{name}: {} rows (mean ± standard error over rounds; [the paper's value] where it reports the point)\n",
        rows.len()
    );
    for l in &lines {
        let cells: Vec<String> = l
            .iter()
            .zip(&widths)
            .map(|(c, &w)| format!("{c}{}", " ".repeat(w - c.chars().count())))
            .collect();
        out.push_str("  ");
        out.push_str(cells.join("  ").trim_end());
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::point::{Best, Metric, Mode, Point};
    use crate::simulation::metrics::PointMetrics;

    fn row(method: Method, obs: usize, comp: usize, l3: f64) -> PointResult {
        let e = |mean| Some(Estimate { mean, std_err: 0.25 });
        PointResult::new(
            Point {
                method,
                mode: Mode::Online,
                obs_dims: vec![obs],
                comp_dims: vec![comp],
                bits: Vec::new(),
                loss: None,
                delay: None,
                threshold: None,
                cost_ratio: None,
            },
            PointMetrics {
                recon_mse: vec![e(0.8)],
                state_mse: e(1.5),
                lqr_cost: e(l3),
                ..Default::default()
            },
            0.0,
        )
    }

    #[test]
    fn rows_the_paper_reports_show_its_value_beside_ours() {
        let rows = [
            row(Method::Uc, 20, 20, 31.4),
            row(Method::Pca, 20, 4, 31.41),
            row(Method::Pca, 20, 7, 30.0),
        ];
        let t = table("fig3", &rows, &rows);
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines.len(), 5, "{t}");
        // The paper's Fig. 3: UC at obs 20 costs 32.56; PCA online at k = 4 reconstructs to 0.799.
        assert!(lines[2].contains("31.40 ± 0.2500 [32.56]"), "{t}");
        assert!(lines[3].contains("0.8000 ± 0.2500 [0.799]"), "{t}");
        assert!(lines[2].contains("1.500 ± 0.2500 [1.41]"), "{t}");
        // k = 7 is not in the paper: no bracket.
        assert!(!lines[4].contains('['), "{t}");
        // Another experiment's rows get no paper values.
        assert!(!table("mine", &rows, &rows).lines().skip(1).any(|l| l.contains('[')));
    }

    #[test]
    fn a_budgets_best_split_carries_the_papers_optimum() {
        let mut r = row(Method::Ae, 20, 4, 32.9);
        r.point.obs_dims = vec![20, 20];
        r.point.comp_dims = vec![4, 2];
        r.metrics.recon_mse = vec![None, None];
        let six = Best::of(Metric::LqrCost, 6);
        r.best = vec![six];
        let t = table("table1", std::slice::from_ref(&r), std::slice::from_ref(&r));
        assert!(t.contains("32.90 ± 0.2500 [32.41] (best lqr_cost@6)"), "{t}");
        // The paper's Table I gives no L2.
        assert!(t.contains("1.500 ± 0.2500  "), "{t}");
        // Its optimum (4,2) is shown beside our (4,2) whether or not ours is best.
        r.best.clear();
        assert!(table("table1", std::slice::from_ref(&r), std::slice::from_ref(&r)).contains("32.90 ± 0.2500 [32.41]"));
        // Fig. 7's optimum at budget 6 belongs to the best split only.
        let t = table("fig7", std::slice::from_ref(&r), std::slice::from_ref(&r));
        assert!(!t.lines().skip(2).any(|l| l.contains('[')), "{t}");
        r.best = vec![six];
        assert!(table("fig7", std::slice::from_ref(&r), std::slice::from_ref(&r)).contains("[32.41] (best lqr_cost@6)"));
        // Chosen for budget 7 (a split of 6 under at-most): the paper's optimum at 7, not 6.
        r.best = vec![Best { budget: 7, ..six }];
        let t = table("fig7", std::slice::from_ref(&r), std::slice::from_ref(&r));
        assert!(!t.contains("[32.41]"), "{t}");
    }

    #[test]
    fn significant_digits() {
        assert_eq!(significant(32.5561), "32.56");
        assert_eq!(significant(0.79912), "0.7991");
        assert_eq!(significant(6140.2), "6140");
        assert_eq!(significant(4.06e6), "4.060e6");
    }
}
