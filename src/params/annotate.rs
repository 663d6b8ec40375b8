//! Write changed values into a scenario file's own text, keeping its
//! comments and layout, with a note on every changed line saying where the
//! value came from (a tuned scenario file, `quadstep tune`).

use toml_edit::{DocumentMut, Item, Value};

use super::{ConfigError, Override, Scenario};

/// `text` (the scenario file that `origin` names) with each override written
/// into its line, followed by `# <note> (was <old value>: <old comment>)`.
/// A key the file lacks is added to its table. The
/// result is parsed and validated as a scenario before it is returned.
pub fn annotated(text: &str, origin: &str, edits: &[(Override, String)]) -> Result<String, ConfigError> {
    let parse = |message: String| ConfigError::Parse { path: origin.to_string(), message };
    let mut doc: DocumentMut = text.parse().map_err(|e: toml_edit::TomlError| parse(e.to_string()))?;
    for (o, note) in edits {
        // An override displays as its line in the file: "table.key = value".
        let line = o.to_string();
        let (path, value) = line.split_once(" = ").ok_or_else(|| parse(format!("override {line:?} has no value")))?;
        let (table, key) = path.rsplit_once('.').ok_or_else(|| parse(format!("override {line:?} has no table")))?;
        let mut value: Value =
            value.parse().map_err(|e: toml_edit::TomlError| parse(format!("override {line:?}: {e}")))?;
        // The top table must be in the file; a sub-table (a peer law's
        // gains, `[attitude_control.se3]`) is added when it is not.
        let mut segments = table.split('.');
        let top = segments.next().unwrap_or(table);
        let mut t = doc
            .get_mut(top)
            .and_then(Item::as_table_mut)
            .ok_or_else(|| parse(format!("no [{top}] table to write {key} into")))?;
        for sub in segments {
            if t.get(sub).is_none() {
                t[sub] = toml_edit::table();
            }
            t = t.get_mut(sub).and_then(Item::as_table_mut).ok_or_else(|| parse(format!("{table} is not a table")))?;
        }
        let old = t.get(key).and_then(Item::as_value);
        let old_value = old.map(|v| v.clone().decorated("", "").to_string());
        let old_comment = old
            .and_then(|v| v.decor().suffix())
            .and_then(|s| s.as_str())
            .map(|s| s.trim().trim_start_matches('#').split_whitespace().collect::<Vec<_>>().join(" "))
            .filter(|s| !s.is_empty());
        let suffix = match (old_value, old_comment) {
            (Some(v), Some(c)) => format!("  # {note} (was {v}: {c})"),
            (Some(v), None) => format!("  # {note} (was {v})"),
            _ => format!("  # {note} (not in the input file)"),
        };
        value.decor_mut().set_suffix(suffix);
        value.decor_mut().set_prefix(" ");
        t[key] = Item::Value(value);
    }
    let out = doc.to_string();
    Scenario::from_toml_str(&out, origin)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::PAPER_TOML;

    #[test]
    fn changed_lines_carry_their_note_and_parse_back() {
        let out = annotated(
            PAPER_TOML,
            "configs/paper.toml",
            &[(Override::K5(7.5), "tuned".into()), (Override::K7(80.0), "tuned k7".into())],
        )
        .unwrap();
        let s = Scenario::from_toml_str(&out, "out").unwrap();
        assert_eq!(s.attitude().k5, 7.5);
        assert_eq!(s.attitude().gains().k7, 80.0);
        let k5_line = out.lines().find(|l| l.starts_with("k5 ")).unwrap();
        assert!(k5_line.ends_with("# tuned (was 12.0: - [paper, Table 2])"), "{k5_line}");
        assert!(
            out.lines().any(|l| l.starts_with("k7 = 80") && l.ends_with("# tuned k7 (not in the input file)")),
            "{out}"
        );
        // Everything else is the file as it was.
        let other = |t: &str| -> Vec<String> {
            t.lines().filter(|l| !l.starts_with("k5 ") && !l.starts_with("k7 ")).map(String::from).collect()
        };
        assert_eq!(other(&out), other(PAPER_TOML), "only the k5 line changes and the k7 line is added");
    }

    #[test]
    fn an_invalid_value_is_refused() {
        let e = annotated(PAPER_TOML, "p", &[(Override::K5(-1.0), "x".into())]).unwrap_err();
        assert!(e.to_string().contains("k5"), "{e}");
    }
}
