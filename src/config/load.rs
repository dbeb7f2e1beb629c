//! Reading a config: the TOML text, the `--set` overrides applied to its
//! parsed tree, and the one-line syntax errors.

#[allow(unused_imports)]
use super::*;

/// Reads, overrides and validates a config file.
pub fn load(path: &Path, overrides: &[String]) -> Result<Experiment> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, "cannot read config", e))?;
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    parse(&text, &file, &stem, overrides)
}

/// Parses config text; `file` names it in errors, `default_name` is used when `name` is absent.
pub fn parse(text: &str, file: &str, default_name: &str, overrides: &[String]) -> Result<Experiment> {
    let mut table: toml::Table = toml::from_str(text).map_err(|e| syntax_error(file, text, &e))?;
    for ov in overrides {
        apply_override(&mut table, ov)?;
    }
    // One sweep is named `sweep` (as validation names it), several `sweep[i]`.
    let sweep_was_table = match table.get("sweep") {
        Some(toml::Value::Table(_)) => true,
        Some(toml::Value::Array(a)) => a.len() == 1,
        _ => false,
    };
    if let Some(toml::Value::Table(t)) = table.get("sweep").cloned() {
        table.insert("sweep".into(), toml::Value::Array(vec![toml::Value::Table(t)]));
    }
    let raw: RawConfig = serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
        let mut key = e.path().to_string();
        if sweep_was_table {
            key = key.replacen("sweep[0]", "sweep", 1);
        }
        let message = e.inner().message().to_string();
        let key = if key == "." { "(top level)".to_string() } else { key };
        Error::config(file, key, message)
    })?;
    let mut raw = raw;
    // Resolved, so the manifest records how many rounds the choices were made on.
    raw.simulation.selection_rounds = Some(raw.simulation.selection_rounds());
    validate(raw, file, default_name, overrides)
}

pub(super) fn syntax_error(file: &str, text: &str, e: &toml::de::Error) -> Error {
    let message = e.message().trim().replace('\n', " ");
    match e.span() {
        Some(span) => {
            let before = &text[..span.start.min(text.len())];
            let line = before.matches('\n').count() + 1;
            let col = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
            Error::config(
                file,
                format!("line {line}, column {col}"),
                format!("invalid TOML: {message}"),
            )
        }
        None => Error::config(file, "(syntax)", format!("invalid TOML: {message}")),
    }
}

/// Applies `KEY=VALUE` to the TOML tree: KEY is dotted (`plant.q_goal`,
/// `sensors.0.noise`), VALUE is a TOML value (`1.0`, `[1, 2]`, `"x"`) or,
/// failing that, a bare string.
pub(super) fn apply_override(table: &mut toml::Table, ov: &str) -> Result<()> {
    let bad = |msg: &str| Error::config("--set", ov, msg);
    let (key, value) = ov
        .split_once('=')
        .ok_or_else(|| bad("expected KEY=VALUE, e.g. plant.q_goal=1.0"))?;
    let key = key.trim();
    let value_text = value.trim();
    let value = match toml::from_str::<toml::Table>(&format!("v = {value_text}")) {
        Ok(mut t) => t.remove("v").expect("parsed table has v"),
        Err(_) => toml::Value::String(value_text.to_string()),
    };
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(bad("empty key segment"));
    }
    let mut node: &mut toml::Value = table
        .entry(parts[0].to_string())
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    for part in &parts[1..] {
        node = match node {
            toml::Value::Table(t) => t
                .entry(part.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new())),
            toml::Value::Array(a) => {
                let i: usize = part
                    .parse()
                    .map_err(|_| bad(&format!("`{part}` indexes a list: use a number")))?;
                let len = a.len();
                a.get_mut(i)
                    .ok_or_else(|| bad(&format!("index {i} out of range (the list has {len} entries)")))?
            }
            _ => return Err(bad(&format!("cannot descend into `{part}`: not a table or list"))),
        };
    }
    *node = value;
    Ok(())
}
