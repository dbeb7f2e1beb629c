//! The source tree's structure: each layer of src/ imports only the layers
//! below it (read from every `crate::` path outside test code), and no file
//! passes 800 lines.

use std::path::{Path, PathBuf};

/// src/'s top-level modules, bottom up; a module may use only those at or
/// below its own position.
const LAYERS: [&str; 11] = [
    "base",
    "random",
    "model",
    "config",
    "system",
    "compress",
    "simulation",
    "experiment",
    "output",
    "bench",
    "app",
];

/// The longest a source file may be.
const MAX_LINES: usize = 800;

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// Every `.rs` file under `dir`, sorted.
fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            out.extend(rust_files(&path));
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
    out.sort();
    out
}

/// The layer a file of src/ belongs to (`None` for lib.rs and main.rs).
fn layer_of(path: &Path) -> Option<&'static str> {
    let rel = path.strip_prefix(src()).unwrap();
    let first = rel.components().next()?.as_os_str().to_str()?;
    let name = first.strip_suffix(".rs").unwrap_or(first);
    if rel.components().count() == 1 && (name == "lib" || name == "main") {
        return None;
    }
    Some(
        LAYERS
            .iter()
            .find(|l| **l == name)
            .unwrap_or_else(|| panic!("src/{first} is in no layer: add it to LAYERS in tests/layers.rs")),
    )
}

/// The child modules a file declares under `#[cfg(test)]` (`mod tests;`):
/// files that are test code whole.
fn test_children(path: &Path, text: &str) -> Vec<PathBuf> {
    let dir = match path.file_name().and_then(|n| n.to_str()) {
        Some("mod.rs") | Some("lib.rs") => path.parent().unwrap().to_path_buf(),
        _ => path.with_extension(""),
    };
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(at) = rest.find("#[cfg(test)]") {
        rest = &rest[at + "#[cfg(test)]".len()..];
        let item = rest.trim_start();
        if let Some(decl) = item.strip_prefix("mod ") {
            let name: String = decl.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
            if decl[name.len()..].trim_start().starts_with(';') {
                out.push(dir.join(format!("{name}.rs")));
            }
        }
    }
    out
}

/// `text` without comments, string and char literals, and the bodies of
/// `#[cfg(test)]` items (a test module, a test-only function or import).
fn production_code(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    // Depth at which a `#[cfg(test)]` item's body began, while inside one.
    let mut skip_from: Option<usize> = None;
    let mut pending_test = false;
    let mut depth = 0usize;
    while i < b.len() {
        let rest = &text[i..];
        if rest.starts_with("//") {
            i += rest.find('\n').unwrap_or(rest.len());
            continue;
        }
        if rest.starts_with("/*") {
            i += rest.find("*/").map_or(rest.len(), |e| e + 2);
            continue;
        }
        if rest.starts_with("#[cfg(test)]") {
            pending_test = true;
            i += "#[cfg(test)]".len();
            continue;
        }
        // Raw strings r"..." and r#"..."#.
        if (rest.starts_with("r\"") || rest.starts_with("r#")) && (i == 0 || !is_ident(b[i - 1])) {
            let hashes = rest[1..].chars().take_while(|&c| c == '#').count();
            if rest[1 + hashes..].starts_with('"') {
                let close = format!("\"{}", "#".repeat(hashes));
                let body = &rest[2 + hashes..];
                i += 2 + hashes + body.find(&close).map_or(body.len(), |e| e + close.len());
                continue;
            }
        }
        let c = b[i];
        if c == b'"' {
            let mut j = i + 1;
            while j < b.len() && b[j] != b'"' {
                j += if b[j] == b'\\' { 2 } else { 1 };
            }
            i = j + 1;
            continue;
        }
        // A char literal ('x', '\n', '{'); a lifetime ('a) has no closing quote.
        if c == b'\'' {
            if rest.len() > 2 && b[i + 1] == b'\\' {
                i += rest[2..].find('\'').map_or(rest.len(), |e| e + 3);
                continue;
            }
            if let Some(ch) = rest[1..].chars().next() {
                if rest[1 + ch.len_utf8()..].starts_with('\'') {
                    i += 2 + ch.len_utf8();
                    continue;
                }
            }
        }
        match c {
            b'{' => {
                if pending_test && skip_from.is_none() {
                    skip_from = Some(depth);
                }
                pending_test = false;
                depth += 1;
            }
            b'}' => {
                depth -= 1;
                if skip_from == Some(depth) {
                    skip_from = None;
                    i += 1;
                    continue;
                }
            }
            // A test-only item without a body (`use ...;`, `mod tests;`).
            b';' if pending_test && skip_from.is_none() => {
                pending_test = false;
                i += 1;
                continue;
            }
            _ => {}
        }
        if skip_from.is_none() && !pending_test {
            out.push(c as char);
        }
        i += 1;
    }
    out
}

fn is_ident(c: u8) -> bool {
    c.is_ascii_alphanumeric() || c == b'_'
}

/// The first segment of every `crate::` path in `code`, with those inside a
/// group (`crate::{a::b, c}`).
fn crate_roots(code: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(at) = rest.find("crate::") {
        let before = code.len() - rest.len() + at;
        rest = &rest[at + "crate::".len()..];
        if before > 0 && is_ident(code.as_bytes()[before - 1]) {
            continue; // `$crate::` or an identifier ending in `crate`
        }
        if let Some(group) = rest.strip_prefix('{') {
            let mut depth = 1;
            let end = group
                .char_indices()
                .find(|&(_, c)| {
                    depth += (c == '{') as i32 - (c == '}') as i32;
                    depth == 0
                })
                .map_or(group.len(), |(e, _)| e);
            let mut level = 0;
            let mut item = String::new();
            for c in group[..end].chars().chain(std::iter::once(',')) {
                match c {
                    '{' => level += 1,
                    '}' => level -= 1,
                    ',' if level == 0 => {
                        let root: String = item.trim().chars().take_while(|c| is_ident(*c as u8)).collect();
                        if !root.is_empty() && root != "self" {
                            out.push(root);
                        }
                        item.clear();
                        continue;
                    }
                    _ => {}
                }
                if level == 0 {
                    item.push(c);
                }
            }
        } else {
            let root: String = rest.chars().take_while(|c| is_ident(*c as u8)).collect();
            out.push(root);
        }
    }
    out
}

#[test]
fn each_layer_imports_only_the_layers_below_it() {
    let files = rust_files(&src());
    let mut test_files = Vec::new();
    for f in &files {
        test_files.extend(test_children(f, &std::fs::read_to_string(f).unwrap()));
    }
    let mut upward = Vec::new();
    for f in files.iter().filter(|f| !test_files.contains(f)) {
        let Some(layer) = layer_of(f) else { continue };
        let own = LAYERS.iter().position(|l| *l == layer).unwrap();
        let code = production_code(&std::fs::read_to_string(f).unwrap());
        for root in crate_roots(&code) {
            // `crate::Error` and `crate::Result`: lib.rs's re-exports of base's.
            let target = if root == "Error" || root == "Result" {
                "base"
            } else {
                root.as_str()
            };
            let Some(pos) = LAYERS.iter().position(|l| *l == target) else {
                panic!("{}: crate::{root} is in no layer", f.display());
            };
            if pos > own {
                upward.push(format!(
                    "{} ({layer}) uses crate::{root}",
                    f.strip_prefix(src()).unwrap().display()
                ));
            }
        }
    }
    upward.sort();
    upward.dedup();
    assert!(upward.is_empty(), "imports from a layer above:\n{}", upward.join("\n"));
}

#[test]
fn no_source_file_passes_800_lines() {
    let long: Vec<String> = rust_files(&src())
        .iter()
        .filter_map(|f| {
            let n = std::fs::read_to_string(f).unwrap().lines().count();
            (n > MAX_LINES).then(|| format!("{}: {n} lines", f.display()))
        })
        .collect();
    assert!(long.is_empty(), "files over {MAX_LINES} lines:\n{}", long.join("\n"));
}

#[test]
fn the_reader_strips_test_code_comments_and_literals() {
    let text = r##"
use crate::base::error::Result;
// use crate::app::Cli;
/* crate::output */
const S: &str = "crate::experiment";
const R: &str = r#"crate::experiment"#;
const C: char = '{';
fn f<'a>(x: &'a str) -> &'a str { x }
#[cfg(test)]
use crate::app::Cli;
#[cfg(test)]
mod tests {
    use crate::output::plot;
    fn g() { let s = "}"; }
}
use crate::{model::{lqr, Plant}, config};
"##;
    let code = production_code(text);
    assert_eq!(crate_roots(&code), ["base", "model", "config"], "{code}");
}
