//! The files isac writes: an output folder checked before any work, typed
//! rows as CSV (the header from their field names, through csv's
//! serializer), manifests as JSON with scalar arrays on one line, each
//! written atomically ([`crate::base::atomic`]).

use std::path::Path;

use crate::base::atomic;
use crate::base::error::{Error, Result};

/// Makes sure `dir` exists and is writable, before any work is done.
pub fn prepare_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, "cannot create output folder", e))?;
    let probe = dir.join(format!(".isac-write-test-{}", std::process::id()));
    std::fs::write(&probe, b"").map_err(|e| Error::io(dir, "output folder is not writable", e))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Writes typed `rows` as a CSV (header from their field names) to
/// `csv_path` and `manifest` as pretty JSON to `manifest_path`, each
/// atomically; `what` names the two in errors (`("bound CSV", "bound manifest")`).
pub fn write_typed<R: serde::Serialize, M: serde::Serialize>(
    (csv_path, rows): (&Path, &[R]),
    (manifest_path, manifest): (&Path, &M),
    what: (&'static str, &'static str),
) -> Result<()> {
    let bytes = typed_csv_bytes(rows, what.0)?;
    let json = pretty_json(manifest).map_err(|e| Error::encoding(what.1, e))?;
    write_atomic(csv_path, &bytes)?;
    write_atomic(manifest_path, &json)
}

/// Typed `rows` as CSV bytes, the header from their field names (none
/// without rows); `what` names the file in errors.
pub fn typed_csv_bytes<R: serde::Serialize>(rows: &[R], what: &'static str) -> Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for row in rows {
        w.serialize(row).map_err(|e| Error::encoding(what, e))?;
    }
    w.into_inner().map_err(|e| Error::encoding(what, e.into_error()))
}

/// `value` as pretty-printed JSON, except that an array of numbers,
/// strings or booleans is written on one line (`[0, 0, 0, 0]`): a
/// manifest's per-step series stay one line each. Reads back as the same
/// value as serde_json's own pretty form.
pub fn pretty_json<T: serde::Serialize + ?Sized>(value: &T) -> serde_json::Result<Vec<u8>> {
    let text = String::from_utf8(serde_json::to_vec_pretty(value)?).expect("serde_json writes UTF-8");
    let lines: Vec<&str> = text.lines().collect();
    // A line of pretty JSON that is one scalar array element: the element
    // without its trailing comma.
    let scalar = |line: &str| {
        let item = line.trim();
        let item = item.strip_suffix(',').unwrap_or(item);
        match serde_json::from_str::<serde_json::Value>(item) {
            Ok(v) if !v.is_array() && !v.is_object() => Some(item.to_string()),
            _ => None,
        }
    };
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < lines.len() {
        let line = lines[i];
        let mut items = Vec::new();
        if line.ends_with('[') {
            while let Some(item) = lines.get(i + 1 + items.len()).and_then(|l| scalar(l)) {
                items.push(item);
            }
        }
        let close = lines.get(i + 1 + items.len()).map(|l| l.trim_start());
        match close {
            Some(close) if !items.is_empty() && close.starts_with(']') => {
                out.push_str(line);
                out.push_str(&items.join(", "));
                out.push_str(close);
                i += items.len() + 2;
            }
            _ => {
                out.push_str(line);
                i += 1;
            }
        }
        out.push('\n');
    }
    out.pop();
    Ok(out.into_bytes())
}

/// Writes `bytes` to `path` atomically (see [`crate::base::atomic`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    atomic::write(path, bytes).map_err(|e| Error::write(path, "cannot write", e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pretty_json_puts_scalar_arrays_on_one_line_and_reads_back_the_same() {
        let v = serde_json::json!({
            "state": [0.0, 1.5e-300, -2.0],
            "names": ["a, b", "[c]", "d\\\"e"],
            "empty": [],
            "nested": [[1, 2], [3]],
            "records": [{"budgets": [3, 8, 8], "flag": true}],
            "x": 1
        });
        let text = String::from_utf8(pretty_json(&v).unwrap()).unwrap();
        assert!(text.contains("\"state\": [0.0, 1.5e-300, -2.0],"), "{text}");
        assert!(text.contains("\"budgets\": [3, 8, 8],"), "{text}");
        assert!(text.contains("[\n    [1, 2],\n    [3]\n  ]"), "{text}");
        assert_eq!(serde_json::from_str::<serde_json::Value>(&text).unwrap(), v);
        // Without scalar arrays it is serde_json's pretty form itself.
        let plain = serde_json::json!({"a": {"b": 1}, "c": "[x"});
        assert_eq!(pretty_json(&plain).unwrap(), serde_json::to_vec_pretty(&plain).unwrap());
    }
}
