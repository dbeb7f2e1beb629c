//! The README's numbers read back from the committed rows: every isac value
//! of the Fig. 3-5 tables ("paper / isac") must be its row's value, rounded
//! as printed, and every paper value the paper's (`results/paper/values.csv`);
//! the `isac bound` table is its committed manifests'.

use crate::util::*;

/// Half a unit in the last printed place of `text` (`3.5e4` -> 500, `0.801` -> 5e-4).
fn half_unit(text: &str) -> f64 {
    let (mantissa, exponent) = match text.split_once('e') {
        Some((m, e)) => (m, e.parse::<i32>().unwrap()),
        None => (text, 0),
    };
    let decimals = mantissa.split_once('.').map_or(0, |(_, d)| d.len()) as i32;
    0.5 * 10f64.powi(exponent - decimals)
}

/// The rows of the README table that follows the line starting with `title`.
fn table(readme: &str, title: &str) -> Vec<Vec<String>> {
    let start = readme.find(title).unwrap_or_else(|| panic!("README has no `{title}`"));
    readme[start..]
        .lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .skip(2)
        .map(|l| l.trim_matches('|').split('|').map(|c| c.trim().to_string()).collect())
        .collect()
}

#[test]
fn the_fig3_to_fig5_tables_are_the_committed_rows_and_the_papers_values() {
    let readme = std::fs::read_to_string(Dir::repo().join("README.md")).unwrap();
    let paper = std::fs::read_to_string(Dir::repo().join("results/paper/values.csv")).unwrap();
    let paper_value = |fig: &str, metric: &str, series: &str, x: usize| -> Option<f64> {
        paper.lines().find_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[0] == fig && f[2] == metric && f[3] == series && f[4] == x.to_string()).then(|| f[5].parse().unwrap())
        })
    };
    // (figure, README title, what the first column is, the fixed dim).
    let figures = [
        ("fig3", "**Fig. 3** (obs 20, online", "comp", 20),
        ("fig4", "**Fig. 4** (comp 4", "obs", 4),
        ("fig5", "**Fig. 5** (comp 3", "obs", 3),
    ];
    let columns = [
        ("pca", "recon_mse"),
        ("ae", "recon_mse"),
        ("pca", "state_mse"),
        ("ae", "state_mse"),
        ("pca", "lqr_cost"),
        ("ae", "lqr_cost"),
    ];
    let mut checked = 0;
    let mut wrong = Vec::new();
    for (fig, title, first, fixed) in figures {
        let rows = committed(fig);
        let lines = table(&readme, title);
        assert_eq!(lines.len(), 5, "{fig}: {lines:?}");
        for line in lines {
            let x: usize = line[0].parse().unwrap();
            let (obs, comp) = if first == "comp" { (fixed, x) } else { (x, fixed) };
            for (cell, (method, metric)) in line[1..].iter().zip(columns) {
                let (theirs, ours) = cell.split_once(" / ").unwrap_or_else(|| panic!("{fig} {x}: `{cell}`"));
                // A config whose AE rows are pending (AE_PENDING) says so in its AE cells.
                let pending = method == "ae" && committed_ae(fig).is_none();
                if pending || ours == "pending" {
                    if !(pending && ours == "pending") {
                        wrong.push(format!(
                            "{fig} {first} {x} {method} {metric}: README says {ours}, AE rows pending: {pending}"
                        ));
                    }
                } else {
                    let value = at(&rows, method, "online", &obs.to_string(), &comp.to_string(), metric);
                    let printed: f64 = ours.parse().unwrap();
                    if (value - printed).abs() > half_unit(ours) * (1.0 + 1e-9) {
                        wrong.push(format!(
                            "{fig} {first} {x} {method} {metric}: README says {ours}, results/{fig}.csv has {value}"
                        ));
                    }
                }
                let series = format!("{method}-online");
                let want = paper_value(fig, metric, &series, x)
                    .unwrap_or_else(|| panic!("{fig} {series} {metric} at {x} is not in values.csv"));
                let printed: f64 = theirs.parse().unwrap();
                if (want - printed).abs() > half_unit(theirs) * (1.0 + 1e-9) {
                    wrong.push(format!(
                        "{fig} {first} {x} {series} {metric}: README says the paper has {theirs}, values.csv {want}"
                    ));
                }
                checked += 1;
            }
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
    assert_eq!(checked, 3 * 5 * 6);
}

#[test]
fn half_units_follow_the_printed_digits() {
    assert_eq!(half_unit("0.801"), 0.0005);
    assert_eq!(half_unit("3.5e4"), 500.0);
    assert_eq!(half_unit("1466"), 0.5);
    assert_eq!(half_unit("17.0"), 0.05);
}

#[test]
fn the_bound_table_is_the_committed_bound_manifests() {
    // Every row of the README's `isac bound` table: J_LQG and the rate at the
    // three milestones, from results/bound/<config>_bound.json, rounded as printed.
    let readme = std::fs::read_to_string(Dir::repo().join("README.md")).unwrap();
    let lines = table(&readme, "| config | obs dims | J_LQG |");
    assert!(lines.len() >= 4, "{lines:?}");
    for line in lines {
        let path = Dir::repo().join(format!("results/bound/{}_bound.json", line[0]));
        let m: isac::bound::BoundManifest = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        let curve = m
            .curves
            .iter()
            .find(|c| isac::point::join(&c.obs_dims) == line[1])
            .unwrap_or_else(|| panic!("{}: no curve at obs dims {}", path.display(), line[1]));
        let values = [curve.j_lqg]
            .into_iter()
            .chain(curve.milestones.iter().map(|ms| ms.bits_per_step));
        for (text, value) in line[2..].iter().zip(values) {
            let printed: f64 = text.parse().unwrap();
            assert!(
                (printed - value).abs() <= half_unit(text) * 1.0001,
                "{line:?}: {text} vs {value}"
            );
        }
    }
}

#[test]
fn the_bits_table_is_computed_from_the_committed_rows_and_bound() {
    // README, "Quantised links": the table `isac plot` writes to
    // results/figures/bits.md, from results/bits.json, the quantiser-trained
    // autoencoders' runs and the Fig. 3 bound.
    let root = Dir::repo();
    let mut runs = vec![manifest(&root.join("results/bits.json"))];
    for name in ["bits_ae_noise", "bits_ae_straight"] {
        let path = root.join(format!("results/{name}.json"));
        if path.exists() {
            runs.push(manifest(&path));
        }
    }
    let runs: Vec<&isac::output::manifest::Manifest> = runs.iter().collect();
    let bound = isac::bound::BoundManifest::read(&root.join("results/bound/fig3_bound.json")).unwrap();
    let table =
        isac::output::rate::RateTable::of(&runs, &bound, &[20]).expect("bits.json has quantised rows at obs 20");
    let text = table.markdown();
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    assert!(readme.contains(&text), "README's bits table is not\n{text}");
    assert_eq!(root.read("results/figures/bits.md"), text);
}
