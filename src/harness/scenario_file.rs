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

/// The line where the dotted `field` (e.g. `mppi.samples`, `cost.control_weight[2]`,
/// `obstacles[1].radius_m`) is set; for a key of an array of tables left at its default,
/// the line of that table's `[[…]]` header.
pub fn locate_key(text: &str, field: &str) -> Option<usize> {
    if let Some((array, rest)) = field.split_once('[') {
        let index = rest
            .split_once("].")
            .and_then(|(i, key)| Some((i.parse().ok()?, key)));
        if let Some((n, key)) = index {
            if let Some(line) = locate_in_table_array(text, array, n, key) {
                return Some(line);
            }
        }
    }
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
    // An array of tables as a whole (`obstacles` holds too many): its first table.
    locate_in_table_array(text, field, 0, "")
}

/// The line of `key` in the `n`-th (0-based) `[[array]]` table of `text`, or of that
/// table's header when the key is not in it.
fn locate_in_table_array(text: &str, array: &str, n: usize, key: &str) -> Option<usize> {
    let key = key.split('[').next().unwrap_or(key);
    let (mut seen, mut header) = (0, None);
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.starts_with('[') {
            if header.is_some() {
                break;
            }
            let name = line.strip_prefix("[[").and_then(|l| l.strip_suffix("]]"));
            if name.map(str::trim) == Some(array) {
                if seen == n {
                    header = Some(i + 1);
                }
                seen += 1;
            }
            continue;
        }
        if let (Some(_), Some((k, _))) = (header, line.split_once('=')) {
            if k.trim().trim_matches('"') == key {
                return Some(i + 1);
            }
        }
    }
    header
}

/// Where byte `offset` of `text` sits: the dotted path of the key whose value holds it
/// (`mppi.samples`, `obstacles[1].radius_m`), and whether it is an element of an array
/// value rather than the whole value.
pub fn key_path_at(text: &str, offset: usize) -> Option<(String, bool)> {
    let offset = offset.min(text.len());
    let mut table = String::new();
    let mut arrays: std::collections::HashMap<String, usize> = Default::default();
    let mut key: Option<(String, bool)> = None;
    let mut start = 0;
    for raw in text.split_inclusive('\n') {
        if start > offset {
            break;
        }
        let line = raw.trim();
        if let Some(h) = line.strip_prefix("[[").and_then(|l| l.strip_suffix("]]")) {
            let n = arrays.entry(h.trim().to_string()).or_insert(0);
            table = format!("{}[{}]", h.trim(), n);
            *n += 1;
            key = None;
        } else if let Some(h) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            table = h.trim().to_string();
            key = None;
        } else if let Some(eq) = raw.find('=') {
            let k = raw[..eq].trim().trim_matches('"');
            let value = &raw[eq + 1..];
            let full = if table.is_empty() {
                k.to_string()
            } else {
                format!("{table}.{k}")
            };
            // An offset past the value's opening bracket points into the array.
            let element = value.trim_start().starts_with('[')
                && value.find('[').is_some_and(|b| offset > start + eq + 1 + b);
            key = Some((full, element));
        }
        start += raw.len();
    }
    key
}

/// The human name of a serde type in a TOML error: `usize` is "a whole number".
fn human_type(expected: &str) -> String {
    match expected {
        "usize" | "u8" | "u16" | "u32" | "u64" | "isize" | "i8" | "i16" | "i32" | "i64" => {
            "a whole number".to_string()
        }
        "f32" | "f64" => "a number".to_string(),
        "a boolean" => "true or false".to_string(),
        "a sequence" => "an array".to_string(),
        e if e.starts_with("struct ") || e == "a map" => "a table".to_string(),
        e => e.to_string(),
    }
}

/// The human name of the value serde found: `string "500"` is `the string "500"`.
fn human_value(found: &str) -> String {
    let quoted = |rest: &str| rest.trim().trim_matches('`').to_string();
    if let Some(rest) = found.strip_prefix("string ") {
        format!("the string {rest}")
    } else if let Some(rest) = found.strip_prefix("integer ") {
        quoted(rest)
    } else if let Some(rest) = found.strip_prefix("floating point ") {
        quoted(rest)
    } else if let Some(rest) = found.strip_prefix("boolean ") {
        quoted(rest)
    } else if found == "sequence" {
        "an array".to_string()
    } else if found == "map" {
        "a table".to_string()
    } else {
        found.to_string()
    }
}

/// serde's message for a wrong type or value, reworded for the file's reader with the
/// key it belongs to: `invalid type: string "500", expected usize` at `mppi.samples` is
/// `mppi.samples must be a whole number (got the string "500")`. Other messages pass
/// through unchanged.
fn reword(message: &str, at: Option<(String, bool)>) -> String {
    if let Some(unknown) = reword_unknown(message, at.as_ref().map(|(k, _)| k.as_str())) {
        return unknown;
    }
    let Some((key, element)) = at else {
        return message.to_string();
    };
    if let Some(rest) = message.strip_prefix("invalid length ") {
        if let Some((n, expected)) = rest.split_once(", expected an array of length ") {
            return format!("{key} must hold {expected} values (got {n})");
        }
    }
    let rest = message
        .strip_prefix("invalid type: ")
        .or_else(|| message.strip_prefix("invalid value: "));
    let Some((found, expected)) = rest.and_then(|r| r.rsplit_once(", expected ")) else {
        return message.to_string();
    };
    let mut wanted = human_type(expected);
    if message.starts_with("invalid value: ") && expected.starts_with('u') {
        wanted.push_str(", 0 or more");
    }
    let found = human_value(found);
    if element {
        format!("{key}: each value must be {wanted} (got {found})")
    } else {
        format!("{key} must be {wanted} (got {found})")
    }
}

/// serde's "unknown field" and "unknown variant" messages with the table or key they are
/// in, and the nearest name offered: ``unknown field `sampels`, expected one of `samples`,
/// …`` in `[mppi]` is ``[mppi]: unknown key `sampels`; did you mean `samples`?``, and
/// ``unknown variant `sqaure`, expected one of `circle`, …`` at `reference.shape` is
/// ``reference.shape must be one of `circle`, … (got `sqaure`)``. `None` for other messages.
fn reword_unknown(message: &str, key: Option<&str>) -> Option<String> {
    let (kind, rest) = ["unknown field ", "unknown variant "]
        .into_iter()
        .find_map(|k| message.strip_prefix(k).map(|r| (k, r)))?;
    let names = backquoted(rest);
    let (given, offered) = names.split_first()?;
    let nearest = nearest_name(given, offered);
    if kind == "unknown field " {
        // The key path ends with the unknown key itself; what is before it is its table.
        let table = key.and_then(|k| k.rsplit_once('.')).map(|(t, _)| t);
        let place = match (key, table) {
            // An array's table is named by its index (`obstacles[0]`), a table by its header.
            (_, Some(t)) if t.ends_with(']') => format!("{t}: unknown key"),
            (_, Some(t)) => format!("[{t}]: unknown key"),
            (Some(_), None) => "unknown top-level key".to_string(),
            (None, None) => "unknown key".to_string(),
        };
        return Some(match nearest {
            Some(n) => format!("{place} `{given}`; did you mean `{n}`?"),
            None => format!("{place} `{given}`; expected {}", list_of(offered)),
        });
    }
    let hint = nearest.map_or(String::new(), |n| format!("; did you mean `{n}`?"));
    Some(match key {
        Some(k) => format!("{k} must be {} (got `{given}`{hint})", list_of(offered)),
        None => format!(
            "unknown value `{given}`; expected {}{hint}",
            list_of(offered)
        ),
    })
}

/// The names between backquotes in `text`, in order.
fn backquoted(text: &str) -> Vec<&str> {
    text.split('`').skip(1).step_by(2).collect()
}

/// `` `a` ``, `` `a` or `b` ``, `` one of `a`, `b`, `c` ``: serde's own wording.
fn list_of(names: &[&str]) -> String {
    match names {
        [] => "nothing here".to_string(),
        [one] => format!("`{one}`"),
        [a, b] => format!("`{a}` or `{b}`"),
        _ => format!(
            "one of {}",
            names
                .iter()
                .map(|n| format!("`{n}`"))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// The offered name `given` was most likely meant as: within two edits of it, or one that
/// it starts (`radius` for `radius_m`) or whose first word it starts with (`windd` for
/// `wind_m_s`); the fewest edits first. `None` when none is that close.
fn nearest_name<'a>(given: &str, offered: &[&'a str]) -> Option<&'a str> {
    offered
        .iter()
        .map(|&n| (edit_distance(given, n), n))
        .filter(|&(d, n)| {
            let stem = n.split(['_', '-']).next().unwrap_or(n);
            d <= 2
                || (given.len() >= 3 && n.starts_with(given))
                || (stem.len() >= 3 && given.starts_with(stem))
        })
        .min_by_key(|&(d, _)| d)
        .map(|(_, n)| n)
}

/// Edits (insert, delete, substitute, swap two neighbours) between `a` and `b`: the
/// optimal string alignment distance, by which a misspelt key or flag finds its name.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let (a, b): (Vec<char>, Vec<char>) = (a.chars().collect(), b.chars().collect());
    let mut d = vec![vec![0usize; b.len() + 1]; a.len() + 1];
    for (i, row) in d.iter_mut().enumerate() {
        row[0] = i;
    }
    for (j, first) in d[0].iter_mut().enumerate() {
        *first = j;
    }
    for i in 1..=a.len() {
        for j in 1..=b.len() {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            d[i][j] = (d[i - 1][j] + 1)
                .min(d[i][j - 1] + 1)
                .min(d[i - 1][j - 1] + cost);
            if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                d[i][j] = d[i][j].min(d[i - 2][j - 2] + 1);
            }
        }
    }
    d[a.len()][b.len()]
}

/// The text of the file at `path` and its name for errors (the path as displayed).
fn read(path: &Path) -> Result<(String, String), ScenarioError> {
    let file = path.display().to_string();
    match std::fs::read_to_string(path) {
        Ok(text) => Ok((file, text)),
        Err(e) => Err(ScenarioError {
            file,
            line: None,
            message: format!("cannot read: {e}"),
        }),
    }
}

/// A value of file `text` that its check refused, at the line of the key `e` names.
fn refused(text: &str, file: &str, e: &crate::config::ConfigError) -> ScenarioError {
    ScenarioError {
        file: file.to_string(),
        line: locate_key(text, &e.field),
        message: e.to_string(),
    }
}

/// Parses and validates scenario `text`; `file` names it in errors.
pub fn parse(text: &str, file: &str) -> Result<Scenario, ScenarioError> {
    let scenario: Scenario = toml::from_str(text).map_err(|e| toml_error(text, file, &e))?;
    scenario.validate().map_err(|e| refused(text, file, &e))?;
    Ok(scenario)
}

/// Reads, parses and validates the scenario file at `path`. A file without a top-level
/// `name` is named after itself (`my-course.toml` is `my-course`) rather than after the
/// default scenario, so that summaries never call a line course "circle".
pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
    let (file, text) = read(path)?;
    let mut scenario = parse(&text, &file)?;
    let named = text
        .parse::<toml::Table>()
        .is_ok_and(|t| t.contains_key("name"));
    if let (false, Some(stem)) = (named, path.file_stem()) {
        scenario.name = stem.to_string_lossy().into_owned();
    }
    Ok(scenario)
}

/// A file of obstacles alone: `[[obstacles]]` tables, as in a scenario file.
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct ObstacleFile {
    obstacles: Vec<crate::config::ObstacleConfig>,
}

/// Reads the `[[obstacles]]` tables of the file at `path` (for `fly --obstacles FILE`).
pub fn load_obstacles(path: &Path) -> Result<Vec<crate::config::ObstacleConfig>, ScenarioError> {
    let (file, text) = read(path)?;
    let parsed: ObstacleFile = toml::from_str(&text).map_err(|e| toml_error(&text, &file, &e))?;
    crate::config::validate_obstacles(&parsed.obstacles).map_err(|e| refused(&text, &file, &e))?;
    Ok(parsed.obstacles)
}

/// A vehicle file (`vehicles/*.toml`): one `[vehicle]` table.
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct VehicleFile {
    vehicle: crate::config::VehicleConfig,
}

/// Parses and checks vehicle-file `text` (a `[vehicle]` table); `file` names it in errors.
pub fn parse_vehicle(
    text: &str,
    file: &str,
) -> Result<crate::config::VehicleConfig, ScenarioError> {
    let parsed: VehicleFile = toml::from_str(text).map_err(|e| toml_error(text, file, &e))?;
    parsed
        .vehicle
        .validate()
        .map_err(|e| refused(text, file, &e))?;
    Ok(parsed.vehicle)
}

/// Reads the vehicle file at `path` (for `fly --vehicle FILE`).
pub fn load_vehicle(path: &Path) -> Result<crate::config::VehicleConfig, ScenarioError> {
    let (file, text) = read(path)?;
    parse_vehicle(&text, &file)
}

/// A vehicle as a vehicle file, every field written out.
pub fn vehicle_to_toml(v: &crate::config::VehicleConfig) -> String {
    #[derive(serde::Serialize)]
    struct Out<'a> {
        vehicle: &'a crate::config::VehicleConfig,
    }
    toml::to_string(&Out { vehicle: v }).expect("a VehicleConfig always serialises")
}

/// A TOML or type error of `text` as a one-line [`ScenarioError`], reworded by [`reword`].
fn toml_error(text: &str, file: &str, e: &toml::de::Error) -> ScenarioError {
    let message = match e.message().trim() {
        "" => e
            .to_string()
            .lines()
            .find(|l| !l.trim().is_empty())
            .unwrap_or("invalid TOML")
            .trim()
            .to_string(),
        m => m.replace('\n', " "),
    };
    ScenarioError {
        file: file.to_string(),
        line: e.span().map(|s| line_of(text, s.start)),
        message: reword(&message, e.span().and_then(|s| key_path_at(text, s.start))),
    }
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

    #[test]
    fn keys_of_an_array_of_tables_are_located_in_their_table() {
        let text = "[[obstacles]]\nradius_m = 1.0\n\n[[obstacles]]\nkind = \"sphere\"\nradius_m = -1.0\n[mppi]\nradius_m = 2\n";
        assert_eq!(locate_key(text, "obstacles[1].radius_m"), Some(6));
        assert_eq!(locate_key(text, "obstacles[0].radius_m"), Some(2));
        assert_eq!(locate_key(text, "obstacles[1].position_m[2]"), Some(4));
        assert_eq!(locate_key(text, "obstacles"), Some(1));
    }
}
