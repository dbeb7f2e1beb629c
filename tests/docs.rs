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
pub fn duration(seconds: f64) -> String {
    if seconds < 120.0 {
        format!("{seconds:.0} s")
    } else {
        format!("{:.0} min", seconds / 60.0)
    }
}

/// The seconds a log records: its `clean_env: WHAT N s` line, the closing
/// `reproduced N configs in T s: ...` line of `isac reproduce`'s log (`what`
/// = `reproduced`), or with no `what` its closing `rc=0 wall=NNNs` line.
fn logged_seconds(path: &str, what: Option<&str>) -> f64 {
    let text = Dir::repo().read(path);
    if what == Some("reproduced") {
        let last = text.lines().last().unwrap_or_default();
        assert!(last.starts_with("reproduced "), "{path}: its last line is {last}");
        let (_, after) = last.split_once(" configs in ").unwrap();
        return after.split_once(" s").unwrap().0.parse().unwrap();
    }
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
pub fn numeric_tokens(text: &str, measured: bool) -> Vec<(String, f64)> {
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
