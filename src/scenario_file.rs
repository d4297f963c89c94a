//! Scenario files: every parameter of a run as TOML (the `Scenario` struct, table by table).
//!
//! Unknown keys and wrong types are errors naming the key and its line; values out of range
//! are caught by `Scenario::validate` and located in the file the same way.

use crate::config::Scenario;
use std::path::Path;

/// A scenario file that cannot be used; `Display` gives `FILE:LINE: message` on one line.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{file}{}: {message}", line.map(|l| format!(":{l}")).unwrap_or_default())]
pub struct ScenarioError {
    /// The file (or a name for text that did not come from a file).
    pub file: String,
    /// 1-based line of the offending key, when known.
    pub line: Option<usize>,
    /// What is wrong.
    pub message: String,
}

/// 1-based line of byte `offset` in `text`.
fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())]
        .bytes()
        .filter(|&b| b == b'\n')
        .count()
        + 1
}

/// The line where the dotted `field` (e.g. `mppi.samples`, `cost.control_weight[2]`) is set.
pub fn locate_key(text: &str, field: &str) -> Option<usize> {
    let field = field.split('[').next().unwrap_or(field);
    let (table, key) = match field.rsplit_once('.') {
        Some((t, k)) => (t, k),
        None => ("", field),
    };
    let mut current = String::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if let Some(h) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            current = h.trim().to_string();
            continue;
        }
        if let Some((k, _)) = line.split_once('=') {
            let k = k.trim().trim_matches('"');
            let full = if current.is_empty() {
                k.to_string()
            } else {
                format!("{current}.{k}")
            };
            if current == table && k == key || full == field {
                return Some(i + 1);
            }
        }
    }
    None
}

/// Parses and validates scenario `text`; `file` names it in errors.
pub fn parse(text: &str, file: &str) -> Result<Scenario, ScenarioError> {
    let scenario: Scenario = toml::from_str(text).map_err(|e| ScenarioError {
        file: file.to_string(),
        line: e.span().map(|s| line_of(text, s.start)),
        message: match e.message().trim() {
            "" => e
                .to_string()
                .lines()
                .find(|l| !l.trim().is_empty())
                .unwrap_or("invalid TOML")
                .trim()
                .to_string(),
            m => m.replace('\n', " "),
        },
    })?;
    scenario.validate().map_err(|e| ScenarioError {
        file: file.to_string(),
        line: locate_key(text, &e.field),
        message: e.to_string(),
    })?;
    Ok(scenario)
}

/// Reads, parses and validates the scenario file at `path`.
pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| ScenarioError {
        file: file.clone(),
        line: None,
        message: format!("cannot read: {e}"),
    })?;
    parse(&text, &file)
}

/// A file of obstacles alone: `[[obstacles]]` tables, as in a scenario file.
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct ObstacleFile {
    obstacles: Vec<crate::config::ObstacleConfig>,
}

/// Reads the `[[obstacles]]` tables of the file at `path` (for `fly --obstacles FILE`).
pub fn load_obstacles(path: &Path) -> Result<Vec<crate::config::ObstacleConfig>, ScenarioError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| ScenarioError {
        file: file.clone(),
        line: None,
        message: format!("cannot read: {e}"),
    })?;
    let parsed: ObstacleFile = toml::from_str(&text).map_err(|e| ScenarioError {
        file: file.clone(),
        line: e.span().map(|s| line_of(&text, s.start)),
        message: e.message().trim().replace('\n', " "),
    })?;
    Ok(parsed.obstacles)
}

/// The scenario as TOML, every field written out.
pub fn to_toml(s: &Scenario) -> String {
    toml::to_string(s).expect("a Scenario always serialises")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::presets::Preset;

    #[test]
    fn every_preset_round_trips() {
        for p in Preset::EVERY {
            let s = p.scenario();
            assert_eq!(parse(&to_toml(&s), "x").unwrap(), s, "{}", p.name());
        }
    }

    #[test]
    fn keys_are_located_by_table() {
        let text = "name = \"a\"\n[mppi]\nhorizon = 3\nsamples = 0\n[cost]\nsamples = 1\n";
        assert_eq!(locate_key(text, "mppi.samples"), Some(4));
        assert_eq!(locate_key(text, "name"), Some(1));
        assert_eq!(locate_key(text, "pid.kp"), None);
    }
}
