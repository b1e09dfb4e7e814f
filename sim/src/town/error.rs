//! Errors from loading a town: always say which file, which line and which
//! field, because a town file is edited by hand and by tools alike.

use std::path::PathBuf;

pub use crate::data_error::DataError as TownError;

/// A validation failure before it knows the file it belongs to.
#[derive(Debug, Clone, PartialEq)]
pub struct Invalid {
    /// Top-level list the item is in (`lanes`, `roads`, ...), empty for
    /// town-wide fields.
    pub section: &'static str,
    /// Id (= index) of the item inside that list.
    pub id: Option<usize>,
    /// Field below the item, e.g. `successors`.
    pub field: String,
    /// What is wrong.
    pub message: String,
}

impl Invalid {
    /// A problem with field `field` of item `id` in list `section`.
    pub fn at(section: &'static str, id: usize, field: &str, message: impl Into<String>) -> Self {
        Self {
            section,
            id: Some(id),
            field: field.to_string(),
            message: message.into(),
        }
    }

    /// A problem with a town-wide field.
    pub fn town(field: &str, message: impl Into<String>) -> Self {
        Self {
            section: "",
            id: None,
            field: field.to_string(),
            message: message.into(),
        }
    }

    /// Turns this into a [`TownError`], finding the item's line in `source`.
    pub fn into_error(self, file: PathBuf, source: Option<&str>) -> TownError {
        let line = source.and_then(|src| locate(src, self.section, self.id, &self.field));
        let field = match (self.section, self.id) {
            ("", _) => self.field,
            (s, Some(id)) if self.field.is_empty() => format!("{s}[{id}]"),
            (s, Some(id)) => format!("{s}[{id}].{}", self.field),
            (s, None) => format!("{s}.{}", self.field),
        };
        TownError {
            file,
            line,
            field,
            message: self.message,
        }
    }
}

/// Line of item `id` of list `section` in a RON town file: the line of its
/// `id: N` entry, or of the field itself when it follows in the item.
/// Returns `None` when the layout is not the one our writer produces.
fn locate(src: &str, section: &str, id: Option<usize>, field: &str) -> Option<usize> {
    let lines: Vec<&str> = src.lines().collect();
    let field_key = field.split(['.', '[']).next().unwrap_or("");
    if section.is_empty() {
        let key = format!("{field_key}:");
        return lines
            .iter()
            .position(|l| l.trim_start().starts_with(&key))
            .map(|i| i + 1);
    }
    let start = lines
        .iter()
        .position(|l| l.trim_start().starts_with(&format!("{section}:")))?;
    let Some(id) = id else { return Some(start + 1) };
    let key = format!("id: {id},");
    let item = (start..lines.len()).find(|&i| {
        let t = lines[i].trim_start();
        t.starts_with(&key) || t.contains(&format!("(id: {id},"))
    })?;
    if !field_key.is_empty() {
        let fk = format!("{field_key}:");
        for (i, l) in lines.iter().enumerate().skip(item) {
            let t = l.trim_start();
            if i > item && t.starts_with("id:") {
                break;
            }
            if t.starts_with(&fk) || t.contains(&format!(" {fk}")) || t.contains(&format!("({fk}"))
            {
                return Some(i + 1);
            }
        }
    }
    Some(item + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    const SRC: &str = "Town(\n  name: \"t\",\n  lanes: [\n    (\n      id: 0,\n      points: [],\n    ),\n    (\n      id: 1,\n      kind: Road,\n      successors: [7],\n    ),\n  ],\n)\n";

    #[test]
    fn finds_item_and_field_lines() {
        assert_eq!(locate(SRC, "lanes", Some(1), "successors"), Some(11));
        assert_eq!(locate(SRC, "lanes", Some(0), ""), Some(5));
        assert_eq!(locate(SRC, "", None, "name"), Some(2));
        assert_eq!(locate(SRC, "roads", Some(0), ""), None);
    }

    #[test]
    fn message_names_file_line_and_field() {
        let e = Invalid::at("lanes", 1, "successors", "lane 7 does not exist")
            .into_error("towns/x.ron".into(), Some(SRC));
        assert_eq!(
            e.to_string(),
            "towns/x.ron:11: lanes[1].successors: lane 7 does not exist"
        );
    }
}
