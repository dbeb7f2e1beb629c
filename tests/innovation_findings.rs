//! The innovation codes' findings as they hold in the committed results
//! (docs/innovation-coding.md, "What it says").

use crate::util::*;

#[test]
fn the_innovation_code_comes_within_a_bit_of_the_bound_at_every_committed_cost() {
    // docs/innovation-coding.md: on Fig. 3's sensor at obs 4, 10, 20 and 50
    // and on Table I's two sensors, at every cost ratio from 1.01 to 1.5,
    // the coded streams are 0.5 to 0.61 bits per step above the bound at
    // the cost each row reaches, and reach their designed cost ratio to
    // within 1.1% (the finite horizon's L3 over the uncompressed loop's).
    let mut rows = 0;
    for name in ["innovation", "innovation_two"] {
        let all = committed(name);
        for r in all.iter().filter(|r| r["method"] == "innovation") {
            let num = |k: &str| {
                r[k].parse::<f64>()
                    .unwrap_or_else(|_| panic!("{name} {k} = `{}`", r[k]))
            };
            let uc = all
                .iter()
                .find(|u| u["method"] == "uc" && u["obs_dims"] == r["obs_dims"])
                .unwrap_or_else(|| panic!("{name}: a uc row at obs {}", r["obs_dims"]));
            let uc_cost: f64 = uc["lqr_cost"].parse().unwrap();
            let gap = num("coded_bits_per_step") - num("bound_bits_per_step");
            assert!(
                (0.5..0.61).contains(&gap),
                "{name} obs {} ratio {}: {gap} bits above the bound",
                r["obs_dims"],
                r["cost_ratio"]
            );
            let reached = num("lqr_cost") / uc_cost;
            assert!(
                (reached / num("cost_ratio") - 1.0).abs() < 0.011,
                "{name} obs {} ratio {}: reached {reached}",
                r["obs_dims"],
                r["cost_ratio"]
            );
            rows += 1;
        }
    }
    assert_eq!(rows, 30);
    // Against the best fixed linear code of quantised-links.md's table: the
    // task encoder reaches 5% at 6 bits per step (4.35 entropy-coded); the
    // innovation code at obs 20 at 1.05 sends 2.73.
    let fig3 = committed("innovation");
    let at = fig3
        .iter()
        .find(|r| r["method"] == "innovation" && r["obs_dims"] == "20" && r["cost_ratio"] == "1.05")
        .unwrap();
    let coded: f64 = at["coded_bits_per_step"].parse().unwrap();
    assert_eq!(format!("{coded:.2}"), "2.73");
    assert!(coded < 4.35);
    // Table I's two sensors coded together, at 1.05: 2.74 coded, bound 2.17.
    let two = committed("innovation_two");
    let at = two
        .iter()
        .find(|r| r["method"] == "innovation" && r["cost_ratio"] == "1.05")
        .unwrap();
    let (coded, bound): (f64, f64) = (
        at["coded_bits_per_step"].parse().unwrap(),
        at["bound_bits_per_step"].parse().unwrap(),
    );
    assert_eq!(
        (format!("{coded:.2}"), format!("{bound:.2}")),
        ("2.74".into(), "2.17".into())
    );
}

/// docs/innovation-coding.md's table "One encoder per sensor": per cost
/// ratio, the per-sensor code's L3, coded bits and the bound at the cost
/// it reaches, beside the one-encoder code's coded bits at the same ratio.
fn per_sensor_table() -> String {
    let per = committed("innovation_per_sensor");
    let one = committed("innovation_two");
    let mut out = vec![
        "| cost ratio | per sensor: L3 | reached | coded bits per step | bound at the cost reached | one encoder: coded |".to_string(),
        "|---|---|---|---|---|---|".to_string(),
    ];
    for r in per.iter().filter(|r| r["method"] == "innovation-per-sensor") {
        let joint = one
            .iter()
            .find(|j| j["method"] == "innovation" && j["cost_ratio"] == r["cost_ratio"])
            .map_or("-".to_string(), |j| format!("{:.3}", num(j, "coded_bits_per_step")));
        out.push(format!(
            "| {} | {:.2} | {:.4} | {:.3} | {:.3} | {joint} |",
            r["cost_ratio"],
            num(r, "lqr_cost"),
            cost_ratio_reached(r),
            num(r, "coded_bits_per_step"),
            num(r, "bound_bits_per_step")
        ));
    }
    out.join("\n")
}

/// docs/innovation-coding.md's table of the best coded split of each bit
/// budget (`bits_alloc_coded`) against the row of each innovation code
/// nearest to it in cost ratio.
fn split_table() -> String {
    let splits = committed("bits_alloc_coded");
    let per = committed("innovation_per_sensor");
    let one = committed("innovation_two");
    let nearest = |rows: &[Row], method: &str, target: f64| -> (f64, f64) {
        let r = rows
            .iter()
            .filter(|r| r["method"] == method)
            .min_by(|a, b| {
                (cost_ratio_reached(a) - target)
                    .abs()
                    .total_cmp(&(cost_ratio_reached(b) - target).abs())
            })
            .unwrap();
        (num(r, "coded_bits_per_step"), cost_ratio_reached(r))
    };
    let mut out = vec![
        "| budget (fixed-rate bits) | best split, PCA | coded | reached | per sensor: coded | reached | one encoder: coded | reached |"
            .to_string(),
        "|---|---|---|---|---|---|---|---|".to_string(),
    ];
    for budget in ["8", "16", "32"] {
        let best = splits
            .iter()
            .find(|r| r["best"].split(';').any(|b| b == format!("lqr_cost@{budget}bits")))
            .unwrap_or_else(|| panic!("a best split of {budget} bits"));
        let target = cost_ratio_reached(best);
        let (p, o) = (
            nearest(&per, "innovation-per-sensor", target),
            nearest(&one, "innovation", target),
        );
        out.push(format!(
            "| {budget} | {} x {} | {:.2} | {target:.4} | {:.2} | {:.4} | {:.2} | {:.4} |",
            best["comp_dims"].replace(';', " + "),
            best["bits"].replace(';', " + "),
            num(best, "coded_bits_per_step"),
            p.0,
            p.1,
            o.0,
            o.1
        ));
    }
    out.join("\n")
}

#[test]
fn the_per_sensor_tables_are_the_committed_rows() {
    let page = std::fs::read_to_string(Dir::repo().join("docs/innovation-coding.md")).unwrap();
    for table in [per_sensor_table(), split_table()] {
        assert!(
            page.contains(&table),
            "docs/innovation-coding.md lacks the table:\n{table}"
        );
    }
}

#[test]
fn one_encoder_per_sensor_pays_for_each_sensors_noise_and_beats_the_best_split() {
    // docs/innovation-coding.md, "One encoder per sensor": every row reaches
    // its designed ratio within 1.1% and stays above the centralised bound
    // by more than half a bit; it codes 1.4 to 3.2 times the one-encoder
    // code's bits at the same ratio (more, the finer the cost), and the best
    // coded PCA split of each budget spends more coded bits than the
    // per-sensor row nearest it in cost.
    let per = committed("innovation_per_sensor");
    let one = committed("innovation_two");
    let rows: Vec<&Row> = per.iter().filter(|r| r["method"] == "innovation-per-sensor").collect();
    assert_eq!(rows.len(), 7);
    let mut multiples = Vec::new();
    for r in &rows {
        let designed = num(r, "cost_ratio");
        assert!(
            (cost_ratio_reached(r) / designed - 1.0).abs() < 0.011,
            "{designed}: reached {}",
            cost_ratio_reached(r)
        );
        assert!(num(r, "coded_bits_per_step") > num(r, "bound_bits_per_step") + 0.5);
        if let Some(j) = one
            .iter()
            .find(|j| j["method"] == "innovation" && j["cost_ratio"] == r["cost_ratio"])
        {
            let times = num(r, "coded_bits_per_step") / num(j, "coded_bits_per_step");
            assert!(
                (1.4..3.2).contains(&times),
                "{designed}: {times} times the one-encoder code"
            );
            multiples.push(times);
        }
    }
    // The rows run from the finest cost ratio to the coarsest.
    assert!(multiples.windows(2).all(|w| w[0] > w[1]), "{multiples:?}");
    assert_eq!(
        (
            format!("{:.2}", multiples[multiples.len() - 1]),
            format!("{:.1}", multiples[0])
        ),
        ("1.45".to_string(), "3.2".to_string())
    );
    // The split beaten by 0.8, 1.1 and 5.8 bits per step, at cost ratios
    // above the split's by at most 0.0022.
    let splits = committed("bits_alloc_coded");
    for (budget, saved) in [("8", "0.8"), ("16", "1.1"), ("32", "5.8")] {
        let best = splits
            .iter()
            .find(|r| r["best"].split(';').any(|b| b == format!("lqr_cost@{budget}bits")))
            .unwrap();
        let near = rows
            .iter()
            .min_by(|a, b| {
                (cost_ratio_reached(a) - cost_ratio_reached(best))
                    .abs()
                    .total_cmp(&(cost_ratio_reached(b) - cost_ratio_reached(best)).abs())
            })
            .unwrap();
        let less = num(best, "coded_bits_per_step") - num(near, "coded_bits_per_step");
        assert_eq!(format!("{less:.1}"), saved, "{budget} bits");
        let above = cost_ratio_reached(near) - cost_ratio_reached(best);
        assert!(above > 0.0 && above <= 0.00225, "{budget} bits: {above}");
    }
}
