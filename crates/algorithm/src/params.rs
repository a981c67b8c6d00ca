//! Reading an algorithm's parameters and a robot's private input from the scenario's TOML
//! tables, with errors that name the key: the helpers every plug-in uses, so that each parses
//! the same way. No algorithm's keys are named here.

use grid::Point;
use thiserror::Error;

/// A TOML table as the scenario has it (`[algorithm]`, `[model]`, one `[[robots]]` entry).
pub type Table = toml::Table;

/// Coordinates in scenarios lie in [-MAX_COORD, MAX_COORD], so that every sum, difference and
/// λ key computed from them fits an `i64` with room to spare.
pub const MAX_COORD: i64 = 1_000_000;

/// A parameter, input or option the algorithm refuses: which key, and why.
#[derive(Clone, Debug, Error, PartialEq, Eq)]
#[error("{field}: {reason}")]
pub struct ParamError {
    /// The key, with an index where it helps (`pattern[2]`).
    pub field: String,
    pub reason: String,
}

impl ParamError {
    pub fn new(field: impl Into<String>, reason: impl Into<String>) -> ParamError {
        ParamError {
            field: field.into(),
            reason: reason.into(),
        }
    }
}

/// One key a plug-in understands, for `launch algorithms` and for refusing unknown keys.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct ParamInfo {
    pub key: &'static str,
    pub help: &'static str,
    pub required: bool,
}

/// Refuses any key of `table` that `known` does not list (a typo never means a default).
pub fn refuse_unknown(table: &Table, known: &[ParamInfo]) -> Result<(), ParamError> {
    for key in table.keys() {
        if !known.iter().any(|k| k.key == key) {
            let names: Vec<&str> = known.iter().map(|k| k.key).collect();
            let expected = if names.is_empty() {
                "this algorithm takes none".to_string()
            } else {
                format!("expected {}", names.join(", "))
            };
            return Err(ParamError::new(key, format!("unknown key; {expected}")));
        }
    }
    for k in known.iter().filter(|k| k.required) {
        if !table.contains_key(k.key) {
            return Err(ParamError::new(k.key, format!("missing: {}", k.help)));
        }
    }
    Ok(())
}

/// Whether a coordinate pair lies in the scenario range (no `abs` that could wrap).
pub fn in_range(x: i64, y: i64) -> bool {
    x.unsigned_abs() <= MAX_COORD as u64 && y.unsigned_abs() <= MAX_COORD as u64
}

/// A point written `[x, y]`, in range.
pub fn point(v: &toml::Value, field: &str) -> Result<Point, ParamError> {
    let pair = v
        .as_array()
        .filter(|a| a.len() == 2)
        .and_then(|a| Some((a[0].as_integer()?, a[1].as_integer()?)));
    let Some((x, y)) = pair else {
        return Err(ParamError::new(field, format!("{v} is not a point [x, y]")));
    };
    if !in_range(x, y) {
        return Err(ParamError::new(
            field,
            format!(
                "[{x}, {y}] is out of range: coordinates must lie in [-{MAX_COORD}, {MAX_COORD}]"
            ),
        ));
    }
    Ok(Point::new(x, y))
}

/// A list of distinct points `[[x, y], ...]`, in range, at most `max` of them.
pub fn distinct_points(table: &Table, key: &str, max: usize) -> Result<Vec<Point>, ParamError> {
    let Some(v) = table.get(key) else {
        return Err(ParamError::new(
            key,
            "missing: a list of points [[x, y], ...]",
        ));
    };
    let Some(list) = v.as_array() else {
        return Err(ParamError::new(key, format!("{v} is not a list of points")));
    };
    if list.len() > max {
        return Err(ParamError::new(
            key,
            format!("{} points; at most {max} are allowed", list.len()),
        ));
    }
    let mut seen = std::collections::HashMap::new();
    let mut points = Vec::with_capacity(list.len());
    for (i, p) in list.iter().enumerate() {
        let field = format!("{key}[{i}]");
        let q = point(p, &field)?;
        if let Some(j) = seen.insert(q, i) {
            return Err(ParamError::new(
                field,
                format!("{q} repeats {key}[{j}]: points must be distinct"),
            ));
        }
        points.push(q);
    }
    Ok(points)
}

/// The points as a TOML list `[[x, y], ...]`.
pub fn points_value(points: &[Point]) -> toml::Value {
    toml::Value::Array(
        points
            .iter()
            .map(|p| toml::Value::Array(vec![p.x.into(), p.y.into()]))
            .collect(),
    )
}

/// A string key that must be one of `choices`.
pub fn choice<'a>(
    table: &Table,
    key: &str,
    choices: &[&'a str],
) -> Result<Option<&'a str>, ParamError> {
    let Some(v) = table.get(key) else {
        return Ok(None);
    };
    let found = v.as_str().and_then(|s| choices.iter().find(|c| **c == s));
    match found {
        Some(c) => Ok(Some(c)),
        None => Err(ParamError::new(
            key,
            format!("{v} is not one of {}", choices.join(", ")),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(s: &str) -> Table {
        toml::from_str(s).unwrap()
    }

    #[test]
    fn points_are_checked_without_wrapping() {
        let t = table("p = [[0, 0], [-9223372036854775808, 1]]");
        let e = distinct_points(&t, "p", 10).unwrap_err();
        assert_eq!(e.field, "p[1]");
        assert!(e.reason.contains("out of range"));
        let t = table("p = [[0, 0], [0, 0]]");
        assert_eq!(distinct_points(&t, "p", 10).unwrap_err().field, "p[1]");
        let t = table("p = [[0, 0], [1]]");
        assert_eq!(distinct_points(&t, "p", 10).unwrap_err().field, "p[1]");
        let t = table("p = [[0, 0], [1, 2]]");
        assert_eq!(distinct_points(&t, "p", 1).unwrap_err().field, "p");
        assert_eq!(distinct_points(&t, "p", 10).unwrap().len(), 2);
    }

    #[test]
    fn unknown_and_missing_keys_are_named() {
        let known = [ParamInfo {
            key: "pattern",
            help: "the pattern",
            required: true,
        }];
        assert_eq!(
            refuse_unknown(&table("patern = 1"), &known)
                .unwrap_err()
                .field,
            "patern"
        );
        assert_eq!(
            refuse_unknown(&table(""), &known).unwrap_err().field,
            "pattern"
        );
        assert!(refuse_unknown(&table("pattern = 1"), &known).is_ok());
    }
}
