//! Where a problem is: byte spans of every key and value in the TOML document, mapped to
//! `line:column` and to the field paths used in messages (`camera[2].intrinsics.fx`).

use std::collections::BTreeMap;
use std::fmt;
use std::ops::Range;
use toml::de::{DeTable, DeValue};
use toml::Spanned;

/// One problem found in a rig file, located in the source text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Problem {
    /// 1-based line of the offending value (or of its table when the value is missing).
    pub line: usize,
    /// 1-based column, counted in characters.
    pub column: usize,
    /// The field path, for example `camera[2].intrinsics.fx`.
    pub path: String,
    /// What is wrong and, where it helps, what would be right.
    pub message: String,
}

/// Why a rig file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum RigError {
    /// The file could not be read at all.
    #[error("{file}: cannot read the rig file: {source}")]
    Io {
        /// The path as given.
        file: String,
        /// The operating system's reason.
        source: std::io::Error,
    },
    /// The file was read but is not a valid rig; every problem found is listed.
    #[error("{}", format_problems(file, problems))]
    Invalid {
        /// The path as given.
        file: String,
        /// Every problem, in source order.
        problems: Vec<Problem>,
    },
}

impl RigError {
    /// The problems of an invalid rig (empty for an I/O error).
    pub fn problems(&self) -> &[Problem] {
        match self {
            RigError::Io { .. } => &[],
            RigError::Invalid { problems, .. } => problems,
        }
    }
}

fn format_problems(file: &str, problems: &[Problem]) -> String {
    let lines: Vec<String> = problems
        .iter()
        .map(|p| format!("{file}:{}:{}: {}: {}", p.line, p.column, p.path, p.message))
        .collect();
    lines.join("\n")
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}:{}: {}: {}",
            self.line, self.column, self.path, self.message
        )
    }
}

/// The error for text that is not TOML at all, located where the parser gave up.
pub(crate) fn syntax_error(text: &str, file: &str, e: &toml::de::Error) -> RigError {
    let (line, column) = e
        .span()
        .map_or((1, 1), |s| line_column(text.as_bytes(), s.start));
    RigError::Invalid {
        file: file.to_string(),
        problems: vec![Problem {
            line,
            column,
            path: "(file)".to_string(),
            message: format!("not valid TOML: {}", e.message().trim()),
        }],
    }
}

/// 1-based line and character column of byte `offset` in `text`.
pub(crate) fn line_column(text: &[u8], offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text[..offset];
    let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
    let line_start = before
        .iter()
        .rposition(|&b| b == b'\n')
        .map_or(0, |i| i + 1);
    let column = String::from_utf8_lossy(&before[line_start..])
        .chars()
        .count()
        + 1;
    (line, column)
}

/// The spans of every key path in a parsed document.
#[derive(Debug, Default)]
pub(crate) struct SpanIndex {
    /// Path → (key span, value span). Array elements have no key; their key span is the
    /// element's own span.
    entries: BTreeMap<String, (Range<usize>, Range<usize>)>,
}

impl SpanIndex {
    /// Indexes every key of `root`.
    pub(crate) fn build(root: &Spanned<DeTable<'_>>) -> Self {
        let mut index = SpanIndex::default();
        index.add_table("", root.get_ref());
        index
    }

    fn add_table(&mut self, prefix: &str, table: &DeTable<'_>) {
        for (key, value) in table.iter() {
            let path = if prefix.is_empty() {
                key.get_ref().to_string()
            } else {
                format!("{prefix}.{}", key.get_ref())
            };
            self.add_value(&path, key.span(), value);
        }
    }

    fn add_value(&mut self, path: &str, key_span: Range<usize>, value: &Spanned<DeValue<'_>>) {
        self.entries
            .insert(path.to_string(), (key_span, value.span()));
        match value.get_ref() {
            DeValue::Table(t) => self.add_table(path, t),
            DeValue::Array(items) => {
                for (i, item) in items.iter().enumerate() {
                    self.add_value(&format!("{path}[{i}]"), item.span(), item);
                }
            }
            _ => {}
        }
    }

    /// The value span of `path`, or of its nearest ancestor that exists.
    pub(crate) fn value_span(&self, path: &str) -> Option<Range<usize>> {
        let mut p = path;
        loop {
            if let Some((_, v)) = self.entries.get(p) {
                return Some(v.clone());
            }
            p = parent_path(p)?;
        }
    }

    /// The value span of exactly `path`, if it is in the document.
    pub(crate) fn exact_value_span(&self, path: &str) -> Option<Range<usize>> {
        self.entries.get(path).map(|(_, v)| v.clone())
    }

    /// The key span of `path` (where the key is written), or of its nearest ancestor.
    pub(crate) fn key_span(&self, path: &str) -> Option<Range<usize>> {
        let mut p = path;
        loop {
            if let Some((k, _)) = self.entries.get(p) {
                return Some(k.clone());
            }
            p = parent_path(p)?;
        }
    }

    /// The deepest path whose value span contains `span` (used to name the field of a
    /// deserialisation error that only carries a span).
    pub(crate) fn path_at(&self, span: &Range<usize>) -> Option<&str> {
        self.entries
            .iter()
            .filter(|(_, (_, v))| v.start <= span.start && span.end <= v.end)
            .min_by_key(|(path, (_, v))| (v.end - v.start, usize::MAX - path.len()))
            .map(|(path, _)| path.as_str())
    }
}

/// `a.b[2].c` → `a.b[2]` → `a.b` → `a`; `None` at the top.
fn parent_path(path: &str) -> Option<&str> {
    if path.ends_with(']') {
        return path.rfind('[').map(|i| &path[..i]);
    }
    path.rfind(['.', '[']).map(|i| &path[..i])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_and_column_count_from_one() {
        let text = b"a = 1\nbb = 2\n";
        assert_eq!(line_column(text, 0), (1, 1));
        assert_eq!(line_column(text, 6), (2, 1));
        assert_eq!(line_column(text, 11), (2, 6));
    }

    #[test]
    fn parent_paths_walk_up() {
        assert_eq!(
            parent_path("camera[2].intrinsics.fx"),
            Some("camera[2].intrinsics")
        );
        assert_eq!(parent_path("camera[2].intrinsics"), Some("camera[2]"));
        assert_eq!(parent_path("camera[2]"), Some("camera"));
        assert_eq!(parent_path("camera"), None);
    }
}
