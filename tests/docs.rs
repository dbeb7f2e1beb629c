//! The documentation held to what it documents: every isac value of
//! docs/paper.md's Fig. 3-5 tables ("paper / isac") is its row's value,
//! rounded as printed, and every paper value the paper's
//! (`results/paper/values.csv`); the `isac bound` table is its committed
//! manifests'; the README's costs are their manifests' and logs', and
//! configs/README.md's its configs' manifests'. The README stays a short
//! user's guide, and no file speaks of the development process.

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

/// The rows of the markdown table that follows the line starting with `title`.
fn table(page: &str, title: &str) -> Vec<Vec<String>> {
    let start = page.find(title).unwrap_or_else(|| panic!("the page has no `{title}`"));
    page[start..]
        .lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .skip(2)
        .map(|l| l.trim_matches('|').split('|').map(|c| c.trim().to_string()).collect())
        .collect()
}

#[test]
fn the_fig3_to_fig5_tables_are_the_committed_rows_and_the_papers_values() {
    let page = doc("paper.md");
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
        let lines = table(&page, title);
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
                            "{fig} {first} {x} {method} {metric}: the docs say {ours}, AE rows pending: {pending}"
                        ));
                    }
                } else {
                    let value = at(&rows, method, "online", &obs.to_string(), &comp.to_string(), metric);
                    let printed: f64 = ours.parse().unwrap();
                    if (value - printed).abs() > half_unit(ours) * (1.0 + 1e-9) {
                        wrong.push(format!(
                            "{fig} {first} {x} {method} {metric}: the docs say {ours}, results/{fig}.csv has {value}"
                        ));
                    }
                }
                let series = format!("{method}-online");
                let want = paper_value(fig, metric, &series, x)
                    .unwrap_or_else(|| panic!("{fig} {series} {metric} at {x} is not in values.csv"));
                let printed: f64 = theirs.parse().unwrap();
                if (want - printed).abs() > half_unit(theirs) * (1.0 + 1e-9) {
                    wrong.push(format!(
                        "{fig} {first} {x} {series} {metric}: the docs say the paper has {theirs}, values.csv {want}"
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
    let page = doc("rate-bound.md");
    let lines = table(&page, "| config | obs dims | J_LQG |");
    assert!(lines.len() >= 4, "{lines:?}");
    for line in lines {
        let path = Dir::repo().join(format!("results/bound/{}_bound.json", line[0]));
        let m: isac::experiment::bound::BoundManifest =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        let curve = m
            .curves
            .iter()
            .find(|c| isac::base::point::join(&c.obs_dims) == line[1])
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
    // README, "Quantised links": the tables `isac plot` writes to
    // results/figures/bits.md, from results/bits.json, the quantiser-trained
    // autoencoders' runs, the coded rows and the Fig. 3 bound.
    let root = Dir::repo();
    let mut runs = vec![manifest(&root.join("results/bits.json"))];
    for name in ["bits_ae_noise", "bits_ae_straight"] {
        let path = root.join(format!("results/{name}.json"));
        if path.exists() {
            runs.push(manifest(&path));
        }
    }
    let runs: Vec<&isac::output::manifest::Manifest> = runs.iter().collect();
    let bound = isac::experiment::bound::BoundManifest::read(&root.join("results/bound/fig3_bound.json")).unwrap();
    let table =
        isac::output::rate::RateTable::of(&runs, &bound, &[20]).expect("bits.json has quantised rows at obs 20");
    let text = table.markdown();
    let page = doc("quantised-links.md");
    assert!(
        page.contains(&text),
        "docs/quantised-links.md's bits table is not\n{text}"
    );
    // Its second table: the coded rows (entropy-coded links and the
    // innovation code) against the bound at the cost each reaches.
    let mut coded = Vec::new();
    for name in ["bits_coded", "innovation"] {
        coded.extend(isac::experiment::row::read(&root.join(format!("results/{name}.csv"))).unwrap());
    }
    let coded = isac::output::rate::CodedTable::of(&coded, &bound, &[20]).expect("coded rows at obs 20");
    let coded = coded.markdown();
    assert!(
        page.contains(&coded),
        "docs/quantised-links.md's coded table is not\n{coded}"
    );
    assert_eq!(root.read("results/figures/bits.md"), format!("{text}\n{coded}"));
}

/// Minutes or seconds as the docs print a duration: whole seconds below two
/// minutes, whole minutes above.
fn duration(seconds: f64) -> String {
    if seconds < 120.0 {
        format!("{seconds:.0} s")
    } else {
        format!("{:.0} min", seconds / 60.0)
    }
}

/// The seconds a log records: its `clean_env: WHAT N s` line, or with no
/// `what` its closing `rc=0 wall=NNNs` line.
fn logged_seconds(path: &str, what: Option<&str>) -> f64 {
    let text = Dir::repo().read(path);
    if let Some(what) = what {
        let prefix = format!("clean_env: {what} ");
        let line = text
            .lines()
            .find(|l| l.starts_with(&prefix))
            .unwrap_or_else(|| panic!("{path}: no `{prefix}` line"));
        return line[prefix.len()..].trim_end_matches(" s").parse().unwrap();
    }
    let last = text
        .lines()
        .rev()
        .find(|l| l.starts_with("rc="))
        .unwrap_or_else(|| panic!("{path}: no rc= line"));
    assert!(last.starts_with("rc=0 "), "{path}: {last}");
    last.split_once("wall=")
        .and_then(|(_, w)| w.trim_end_matches('s').parse().ok())
        .unwrap()
}

#[test]
fn the_readme_is_a_short_guide_whose_costs_are_their_sources() {
    let readme = doc("README.md");
    let lines = readme.lines().count();
    assert!(
        lines <= 250,
        "README.md has {lines} lines; at most 250 (the rest belongs in docs/)"
    );
    // The quick start's cost table: each row's times from the file it names.
    let rows = table(&readme, "| what | CPU |");
    assert!(rows.len() >= 4, "{rows:?}");
    for row in rows {
        let source = row[3].split('`').nth(1).unwrap_or_else(|| panic!("{row:?}: no source"));
        let (whole, training) = if source.ends_with(".json") {
            let m = manifest(&Dir::repo().join(source));
            let simd = &m.provenance.cpu.as_ref().expect("a CPU record").simd;
            assert_eq!(
                row[1].contains(", AVX-512"),
                simd.starts_with("avx512"),
                "{row:?}: the manifest's simd is {simd}"
            );
            let training: f64 = m
                .fits
                .iter()
                .filter_map(|f| f.training.as_ref())
                .map(|t| t.seconds)
                .sum();
            (m.total_seconds, Some(training))
        } else {
            // `path`, what: the line of the log that holds the time.
            let what = row[3].rsplit_once("`, ").map(|(_, w)| w.trim());
            (logged_seconds(source, what), None)
        };
        assert_eq!(row[2].split(", ").next().unwrap(), duration(whole), "{row:?}");
        if let Some(t) = training {
            assert_eq!(
                row[2],
                format!("{}, {} of it training", duration(whole), duration(t)),
                "{row:?}"
            );
        }
    }
}

#[test]
fn no_file_speaks_of_the_development_process() {
    // The words are built here so that this file does not match itself.
    let words = [
        ["ses", "sion"].concat(),
        ["is", "sue "].concat(),
        ["before the ", "fix"].concat(),
    ];
    let root = Dir::repo();
    let mut hits = Vec::new();
    let mut stack = vec![root.path().to_path_buf()];
    let skip = [".git", "target", "vendor", ".isac-cache", "out"];
    let mut files = 0;
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap()) {
            let path = entry.path();
            let name = entry.file_name().to_string_lossy().to_lowercase();
            if path.is_dir() {
                if !(dir == root.path() && skip.contains(&name.as_str())) {
                    stack.push(path);
                }
                continue;
            }
            let shown = path.strip_prefix(root.path()).unwrap().display().to_string();
            if name.contains(words[0].as_str()) {
                hits.push(format!("{shown}: its name"));
            }
            let Ok(text) = std::fs::read_to_string(&path) else {
                continue;
            };
            files += 1;
            for (n, line) in text.lines().enumerate() {
                let lower = line.to_lowercase();
                let numbered = lower.match_indices(words[1].as_str()).any(|(i, w)| {
                    lower[i + w.len()..]
                        .trim_start_matches('#')
                        .starts_with(|c: char| c.is_ascii_digit())
                });
                let s_word = lower.match_indices(words[0].as_str()).any(|(i, w)| {
                    let before = lower[..i].chars().next_back().is_none_or(|c| !c.is_alphanumeric());
                    let after = lower[i + w.len()..].trim_start_matches('s');
                    before && after.chars().next().is_none_or(|c| !c.is_alphanumeric() && c != '_')
                });
                if s_word || numbered || lower.contains(words[2].as_str()) {
                    hits.push(format!("{shown}:{}: {}", n + 1, line.trim()));
                }
            }
        }
    }
    assert!(files > 100, "only {files} files read");
    assert!(
        hits.is_empty(),
        "{} lines speak of the development process:\n{}",
        hits.len(),
        hits.join("\n")
    );
}

#[test]
fn the_configs_readme_lists_every_config_with_its_manifests_cost() {
    let root = Dir::repo();
    let listing = root.read("configs/README.md");
    let rows = table(&listing, "| config | what it computes |");
    // The configs `isac reproduce` runs, in its order.
    let configs: Vec<String> = isac::app::reproduce::config_files(&root.join("configs"), true)
        .unwrap()
        .into_iter()
        .map(|p| {
            p.strip_prefix(root.path().join("configs"))
                .unwrap()
                .display()
                .to_string()
        })
        .collect();
    let listed: Vec<String> = rows
        .iter()
        .map(|r| r[0].split('`').nth(1).unwrap().to_string())
        .collect();
    assert_eq!(listed, configs, "configs/README.md lists every config, in path order");
    for row in &rows {
        let config = root.join("configs").join(row[0].split('`').nth(1).unwrap());
        let exp = isac::config::load(&config, &[]).unwrap();
        let name = &exp.raw.name;
        let results = row[2].split('`').nth(1).unwrap().trim_end_matches('*').to_string();
        // Sweep and schedule manifests alike: read the fields they share.
        let m: serde_json::Value = serde_json::from_str(&root.read(&format!("{results}json"))).unwrap();
        assert_eq!(m["config"]["name"].as_str(), Some(name.as_str()), "{row:?}");
        assert_eq!(row[4], duration(m["total_seconds"].as_f64().unwrap()), "{row:?}");
        let cpu = m["cpu"].as_object().map_or("not recorded".to_string(), |c| {
            format!("{} ({})", c["model"].as_str().unwrap(), c["simd"].as_str().unwrap())
        });
        assert_eq!(row[5], cpu, "{row:?}");
        let page = row[3].split("](../").nth(1).unwrap().trim_end_matches(')');
        let text = root.read(page);
        assert!(text.contains(name.as_str()), "{page} does not mention {name}");
    }
}

/// The numeric tokens of `text` as (text, value): an optional sign (`-`,
/// `+` or `−`), digits, and a fraction or an exponent or both. With
/// `measured`, only tokens that stand alone (not inside a word or a
/// version, not followed by `%`) and carry a fraction or an exponent: the
/// measured values of a table, not its dims and counts.
fn numeric_tokens(text: &str, measured: bool) -> Vec<(String, f64)> {
    let chars: Vec<char> = text.chars().collect();
    let word = |c: char| c.is_alphanumeric() || c == '_' || c == '.';
    let mut out = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        let sign = matches!(chars[i], '-' | '+' | '−') && chars.get(i + 1).is_some_and(|c| c.is_ascii_digit());
        if !(chars[i].is_ascii_digit() || sign) || (i > 0 && word(chars[i - 1])) {
            i += 1;
            continue;
        }
        let start = i;
        i += usize::from(sign);
        let digits = |i: &mut usize| {
            let from = *i;
            while *i < chars.len() && chars[*i].is_ascii_digit() {
                *i += 1;
            }
            *i > from
        };
        digits(&mut i);
        let mut fraction = false;
        if chars.get(i) == Some(&'.') && chars.get(i + 1).is_some_and(|c| c.is_ascii_digit()) {
            i += 1;
            fraction = digits(&mut i);
        }
        let mut exponent = false;
        if matches!(chars.get(i), Some('e' | 'E')) {
            let mut j = i + 1;
            if matches!(chars.get(j), Some('-' | '+' | '−')) {
                j += 1;
            }
            if chars.get(j).is_some_and(|c| c.is_ascii_digit()) {
                i = j;
                exponent = digits(&mut i);
            }
        }
        let token: String = chars[start..i].iter().collect();
        let standalone = chars.get(i).is_none_or(|&c| !word(c) && c != '%');
        if !measured || (standalone && (fraction || exponent)) {
            if let Ok(v) = token.replace('−', "-").parse::<f64>() {
                out.push((token, v));
            }
        }
    }
    out
}

/// The markdown tables of `text`: (line number of the header, the nearest
/// non-blank line above it, the body rows).
fn markdown_tables(text: &str) -> Vec<(usize, String, Vec<String>)> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i + 1 < lines.len() {
        let separator = lines[i + 1]
            .trim_start_matches('|')
            .trim_start()
            .trim_start_matches(':')
            .starts_with('-');
        if lines[i].starts_with('|') && lines[i + 1].starts_with('|') && separator {
            let mut j = i + 2;
            while j < lines.len() && lines[j].starts_with('|') {
                j += 1;
            }
            let above = lines[..i].iter().rev().find(|l| !l.trim().is_empty()).unwrap_or(&"");
            out.push((
                i + 1,
                above.to_string(),
                lines[i + 2..j].iter().map(|l| l.to_string()).collect(),
            ));
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

/// `text` without its `code` spans.
fn without_code(text: &str) -> String {
    text.split('`').step_by(2).collect::<Vec<_>>().join(" ")
}

#[test]
fn every_table_of_numbers_names_its_sources_and_holds_their_values() {
    // A table whose cells hold measured values (a number with a fraction or
    // an exponent, outside `code`) is preceded by `<!-- source: PATH, ... -->`,
    // and each such value is some number of those files rounded as printed;
    // or, when a test builds the table itself from the committed rows, by
    // `<!-- held by: TEST_FILE TEST_NAME -->`.
    let root = Dir::repo();
    let mut sources: std::collections::HashMap<String, Vec<f64>> = Default::default();
    let mut wrong = Vec::new();
    let mut checked = 0;
    for path in root.list("docs") {
        let page = path.strip_prefix(root.path()).unwrap().display().to_string();
        for (line, above, body) in markdown_tables(&std::fs::read_to_string(&path).unwrap()) {
            let values: Vec<(String, f64)> = body
                .iter()
                .flat_map(|r| numeric_tokens(&without_code(r), true))
                .collect();
            if values.is_empty() {
                continue;
            }
            // A table another test builds from the committed rows names that test.
            if let Some(held) = above
                .trim()
                .strip_prefix("<!-- held by: ")
                .and_then(|s| s.strip_suffix(" -->"))
            {
                let (file, test) = held.split_once(' ').unwrap_or((held, ""));
                let text = std::fs::read_to_string(root.join(file)).unwrap_or_default();
                if test.is_empty() || !text.contains(&format!("fn {test}()")) {
                    wrong.push(format!("{page}:{line}: `{held}` names no test"));
                }
                continue;
            }
            let Some(list) = above
                .trim()
                .strip_prefix("<!-- source: ")
                .and_then(|s| s.strip_suffix(" -->"))
            else {
                wrong.push(format!(
                    "{page}:{line}: a table of numbers with no `<!-- source: ... -->` line above it"
                ));
                continue;
            };
            let files: Vec<String> = list.split(',').map(|s| s.trim().to_string()).collect();
            for file in &files {
                if !sources.contains_key(file) {
                    let Ok(text) = std::fs::read_to_string(root.join(file)) else {
                        wrong.push(format!("{page}:{line}: no source {file}"));
                        continue;
                    };
                    let mut numbers: Vec<f64> = numeric_tokens(&text, false).into_iter().map(|(_, v)| v).collect();
                    numbers.sort_by(f64::total_cmp);
                    sources.insert(file.clone(), numbers);
                }
            }
            for (text, value) in values {
                let half = half_unit(&text.replace('−', "-").replace('+', "")) * (1.0 + 1e-9);
                let held = files.iter().filter_map(|f| sources.get(f)).any(|numbers| {
                    [value, -value].iter().any(|&v| {
                        let i = numbers.partition_point(|&n| n < v - half);
                        numbers.get(i).is_some_and(|&n| n <= v + half)
                    })
                });
                checked += 1;
                if !held {
                    wrong.push(format!("{page}:{line}: {text} is in none of {files:?}"));
                }
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "{} table values without a source:\n{}",
        wrong.len(),
        wrong.join("\n")
    );
    assert!(checked > 500, "only {checked} table values checked");
}

#[test]
fn numeric_tokens_are_the_printed_measurements() {
    let got: Vec<String> = numeric_tokens("31.79 ± 0.1971, −0.25, 3.5e4, +4.72, k = 4, 20.8%, v0.22.1, x1.5", true)
        .into_iter()
        .map(|(t, _)| t)
        .collect();
    assert_eq!(got, ["31.79", "0.1971", "−0.25", "3.5e4", "+4.72"]);
    assert_eq!(without_code("a `1.5` b 2.5"), "a   b 2.5");
}

#[test]
fn the_ekf_cost_claims_are_the_bench_log() {
    // docs/nonlinear-ekf.md, "Cost": the per-pair speed-up of the EKF loop
    // across rounds, and the profile's shares.
    let log = Dir::repo().read("results/logs/bench/ekf-lanes-vs-per-round-epyc-zen4.log");
    let ns: Vec<f64> = log
        .lines()
        .filter(|l| l.contains("ekf array"))
        .map(|l| {
            let at = l.find(" ns per round-step").unwrap();
            l[..at].rsplit('(').next().unwrap().trim().parse().unwrap()
        })
        .collect();
    assert_eq!(ns.len(), 6, "3 pairs, A then B");
    let ratios: Vec<f64> = ns.chunks(2).map(|p| p[0] / p[1]).collect();
    let (lo, hi) = (
        ratios.iter().copied().fold(f64::INFINITY, f64::min),
        ratios.iter().copied().fold(0.0, f64::max),
    );
    assert_eq!((format!("{lo:.2}"), format!("{hi:.2}")), ("1.29".into(), "1.32".into()));
    let share = |symbols: &[&str]| -> f64 {
        log.lines()
            .filter(|l| symbols.iter().any(|s| l.ends_with(s)))
            .map(|l| l.trim().split('%').next().unwrap().parse::<f64>().unwrap())
            .sum()
    };
    let trig = share(&["__sincos_fma", "__sin_fma", "__cos_fma"]);
    let entries = share(&["ArraySensor::entries"]);
    let update = share(&[
        "lanes::mul",
        "EkfModel>::update_lanes",
        "lanes::inverse",
        "lanes::cholesky",
    ]);
    assert_eq!(
        (format!("{trig:.1}"), format!("{entries:.1}"), format!("{update:.1}")),
        ("30.6".into(), "8.3".into(), "27.3".into())
    );
    let page = doc("nonlinear-ekf.md");
    assert!(page.contains("1.29 to 1.32 times") && page.contains("30.6%") && page.contains("27.3%"));
}

#[test]
fn the_fused_step_claims_are_the_bench_log() {
    // docs/performance.md, "The fused training step against burn's graph":
    // run by run (sitting 3's counted runs), the fused step's share of the
    // graph's forward and Adam times, and the median per-step ratios.
    let log = Dir::repo().read("results/logs/bench/ae-fused-step-epyc-zen4.log");
    let sitting = &log[log.find("## sitting 3").unwrap()..];
    let counted = &sitting[sitting.find("# run 1").unwrap()..];
    let ms = |line: &str, phase: &str| -> f64 {
        let at = line.find(phase).unwrap() + phase.len();
        line[at..].split_whitespace().next().unwrap().parse().unwrap()
    };
    let profile = |step: &str| -> Vec<(f64, f64)> {
        counted
            .lines()
            .filter(|l| l.starts_with(&format!("ae step profile batch 1024 {step}")))
            .map(|l| (ms(l, "forward+loss "), ms(l, "adam ")))
            .collect()
    };
    let (graph, fused) = (profile("burn graph"), profile("fused"));
    assert_eq!((graph.len(), fused.len()), (3, 3), "three counted runs");
    let range = |v: Vec<f64>| {
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(0.0, f64::max);
        format!("{lo:.0}-{hi:.0}%")
    };
    let forward = range(graph.iter().zip(&fused).map(|(g, f)| 100.0 * f.0 / g.0).collect());
    let adam = range(graph.iter().zip(&fused).map(|(g, f)| 100.0 * f.1 / g.1).collect());
    let ratios: Vec<String> = counted
        .lines()
        .filter(|l| l.starts_with("ae step fused vs burn graph"))
        .map(|l| l.split_whitespace().nth(6).unwrap().trim_end_matches('x').to_string())
        .collect();
    let mut sorted: Vec<f64> = ratios.iter().map(|r| r.parse().unwrap()).collect();
    sorted.sort_by(f64::total_cmp);
    let steps = format!("{:.2}-{:.2}×", sorted[0], sorted[sorted.len() - 1]);
    let page = doc("performance.md").replace('\n', " ");
    for claim in [
        format!("{forward} of the graph's time on the forward pass"),
        format!("{adam} of its time on Adam"),
        format!("runs {steps} as fast"),
    ] {
        assert!(page.contains(&claim), "performance.md does not say \"{claim}\"");
    }
    // The profile's shares: gemm's micro-kernels, its packing, the fused passes.
    let profile = &log[log.find("## perf:").unwrap()..];
    let share = |symbol: &str| -> f64 {
        profile
            .lines()
            .filter(|l| l.contains(symbol))
            .map(|l| l.trim().split('%').next().unwrap().parse::<f64>().unwrap())
            .sum()
    };
    let shares = [
        share("gemm_f32::microkernel::"),
        share("gemm_common::simd::x86::V4::vectorize"),
        share("fused_step::FusedStep::"),
    ];
    let claim = format!(
        "micro-kernels take {:.2}% of the samples and its packing {:.2}%, the fused step's own passes {:.2}%",
        shares[0], shares[1], shares[2]
    );
    assert!(page.contains(&claim), "performance.md does not say \"{claim}\"");
}

#[test]
fn the_whole_paper_claims_are_the_committed_manifests_and_the_torch_log() {
    // docs/performance.md, "The whole paper on two cores": the distinct
    // models of the paper's manifests (by model file) and their training
    // flops, and the least time that takes at the log's FMA peaks;
    // "Autoencoder training against PyTorch": 1.5x PyTorch on Zen 4.
    let mut models: std::collections::HashMap<String, f64> = Default::default();
    for fig in ["fig3", "fig4", "fig5", "fig6", "fig7", "table1"] {
        let m = manifest(&Dir::repo().join(format!("results/{fig}.json")));
        let hidden = &m.provenance.config.autoencoder.hidden;
        for f in &m.fits {
            let (Some(t), Some(file)) = (&f.training, f.cache.as_ref().and_then(|c| c.file.as_ref())) else {
                continue;
            };
            let name = file.file_name().unwrap().to_string_lossy().into_owned();
            let (obs, k) = (f.key.obs_dims[f.key.sensor], f.key.comp_dim);
            models.insert(name, isac::compress::autoencoder::training_flops(obs, k, hidden, t));
        }
    }
    let tflop = models.values().sum::<f64>() / 1e12;
    let log = Dir::repo().read("results/logs/bench/ae-vs-torch-epyc-zen4-fused.log");
    let last = log.lines().last().unwrap();
    let after = |what: &str| -> Vec<f64> {
        let at = last.find(what).unwrap_or_else(|| panic!("{what} not in {last}")) + what.len();
        last[at..]
            .split_whitespace()
            .next()
            .unwrap()
            .split('-')
            .map(|v| v.parse().unwrap())
            .collect()
    };
    let peak = after("2-thread AVX-512 FMA peak ");
    let minutes = |gflops: f64| tflop * 1e3 / gflops / 60.0;
    let page = doc("performance.md").replace('\n', " ");
    let needed = after("samples/s = ")[0];
    let gemm = after("1024^3 gemm ");
    for claim in [
        format!("train {} distinct autoencoders", models.len()),
        format!("is {tflop:.0} TFLOP"),
        format!("{:.1}-{:.1} GFLOP/s (`isac bench --ae`", peak[0], peak[1]),
        format!(
            "arithmetic alone takes {:.0}-{:.0} min",
            minutes(peak[1]),
            minutes(peak[0])
        ),
        format!("that needs {:.0} GFLOP/s sustained", tflop * 1e3 / 3600.0),
        format!("{needed:.1} GFLOP/s at {:.2} MFLOP per sample", after("GFLOP/s at ")[0]),
        format!("1.5 × {:.0} = {:.0} samples/s", after("1.5 x ")[0], after("= ")[0]),
        format!("same runs ({:.1}-{:.1} GFLOP/s)", gemm[0], gemm[1]),
    ] {
        assert!(page.contains(&claim), "performance.md does not say \"{claim}\"");
    }
    assert_eq!(models.len(), 38);
}

#[test]
fn the_side_by_side_claims_are_the_bench_log() {
    // docs/performance.md, "Trainings side by side": the models' training
    // seconds over the counted runs of each binary, and the median wall ratio.
    let log = Dir::repo().read("results/logs/bench/ae-side-by-side-epyc-zen3.log");
    let seconds = |binary: &str| -> Vec<f64> {
        let runs: Vec<&str> = log
            .lines()
            .filter(|l| l.starts_with(&format!("{binary} total ")))
            .collect();
        assert_eq!(runs.len(), 4, "a warm-up and three counted runs of {binary}");
        runs[1..]
            .iter()
            .flat_map(|l| {
                let at = l.find("trainings ").unwrap() + "trainings ".len();
                l[at..]
                    .split(" s")
                    .next()
                    .unwrap()
                    .split_whitespace()
                    .map(|v| v.parse::<f64>().unwrap())
            })
            .collect()
    };
    let range = |v: Vec<f64>| {
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(0.0, f64::max);
        format!("{lo:.0}-{hi:.0} s")
    };
    let wall = log.lines().find(|l| l.starts_with("A/B wall")).unwrap();
    let median: f64 = wall.split_whitespace().nth(3).unwrap().parse().unwrap();
    let page = doc("performance.md").replace('\n', " ");
    for claim in [
        format!("each model trains {} on one thread's products", range(seconds("A"))),
        format!("it trains {} on two", range(seconds("B"))),
        format!("finish in {median:.2}× the time"),
    ] {
        assert!(page.contains(&claim), "performance.md does not say \"{claim}\"");
    }
}
