//! Maps a field path of a validation error (`followers[F3].eta0`, `controller.h2[2]`,
//! `graph.edges[0]`) to its line and column in the scenario's TOML text.

use toml_edit::{ImDocument, Item, Value};

/// Line and column (1-based) of `field` in `text`, or of its deepest existing ancestor.
pub fn locate(text: &str, field: &str) -> Option<(usize, usize)> {
    let doc = ImDocument::parse(text).ok()?;
    let mut span = None;
    let mut cur = Node::Item(doc.as_item());
    for seg in segments(field) {
        let next = match (&cur, &seg) {
            (Node::Item(item), Seg::Key(k)) => match item {
                Item::Table(t) => t.get(k).map(Node::Item),
                Item::Value(Value::InlineTable(t)) => t.get(k).map(Node::Value),
                _ => None,
            },
            (Node::Value(Value::InlineTable(t)), Seg::Key(k)) => t.get(k).map(Node::Value),
            (Node::Item(Item::ArrayOfTables(a)), Seg::Index(i)) => a.get(*i).map(Node::Table),
            (Node::Item(Item::ArrayOfTables(a)), Seg::Name(n)) => a
                .iter()
                .find(|t| t.get("name").and_then(|v| v.as_str()) == Some(n.as_str()))
                .map(Node::Table),
            (Node::Item(Item::Value(Value::Array(a))), Seg::Index(i))
            | (Node::Value(Value::Array(a)), Seg::Index(i)) => a.get(*i).map(Node::Value),
            (Node::Table(t), Seg::Key(k)) => t.get(k).map(Node::Item),
            _ => None,
        };
        match next {
            Some(n) => {
                if let Some(s) = n.span() {
                    span = Some(s);
                }
                cur = n;
            }
            None => break,
        }
    }
    Some(line_column(text, span?.start))
}

/// Line and column (1-based, columns in characters) of byte offset `at` of `text`.
pub fn line_column(text: &str, at: usize) -> (usize, usize) {
    let mut at = at.min(text.len());
    while !text.is_char_boundary(at) {
        at -= 1;
    }
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

enum Node<'a> {
    Item(&'a Item),
    Value(&'a Value),
    Table(&'a toml_edit::Table),
}

impl Node<'_> {
    fn span(&self) -> Option<std::ops::Range<usize>> {
        match self {
            Node::Item(i) => i.span(),
            Node::Value(v) => v.span(),
            Node::Table(t) => t.span(),
        }
    }
}

#[derive(Debug, PartialEq)]
enum Seg {
    Key(String),
    Index(usize),
    Name(String),
}

fn segments(field: &str) -> Vec<Seg> {
    let mut out = Vec::new();
    for part in field.split('.') {
        let (key, rest) = part.split_once('[').map_or((part, ""), |(k, r)| (k, r));
        if !key.is_empty() {
            out.push(Seg::Key(key.to_string()));
        }
        for b in rest.split('[') {
            let b = b.trim_end_matches(']');
            if b.is_empty() {
                continue;
            }
            out.push(match b.parse::<usize>() {
                Ok(i) => Seg::Index(i),
                Err(_) => Seg::Name(b.trim_matches('"').to_string()),
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_fields_by_path() {
        let text = crate::scenario::PAPER_TOML;
        let line_of = |needle: &str| {
            text.lines()
                .position(|l| l.starts_with(needle))
                .map(|i| i + 1)
                .unwrap()
        };
        assert_eq!(
            locate(text, "controller.delta2").unwrap().0,
            line_of("delta2")
        );
        let (l, c) = locate(text, "followers[F3].eta0").unwrap();
        let f3 = text.lines().position(|l| l == "name = \"F3\"").unwrap() + 1;
        assert!(l > f3 && l <= f3 + 3, "line {l}, F3 at {f3}");
        assert_eq!(c, 8);
        let (l, _) = locate(text, "followers[F3].eta0[3]").unwrap();
        assert!(l > f3);
        assert_eq!(
            locate(text, "graph.edges[2]").unwrap().0,
            line_of("  \"F3 <- L6")
        );
        assert_eq!(
            locate(text, "leaders[L7].y").unwrap().0,
            line_of("y = { offset = 24.2")
        );
        // an unknown tail falls back to its deepest existing ancestor
        assert_eq!(
            locate(text, "controller.nonexistent").unwrap().0,
            line_of("[controller]")
        );
    }
}
