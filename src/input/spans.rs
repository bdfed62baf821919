//! Map key paths (`disks[1].node`) to lines of the source text and back.

use toml::de::{DeTable, DeValue};
use toml::Spanned;

enum Seg {
    Key(String),
    Index(usize),
}

fn segments(path: &str) -> Vec<Seg> {
    let mut out = Vec::new();
    for part in path.split('.') {
        let (name, rest) = part.split_once('[').map_or((part, ""), |(a, b)| (a, b));
        if !name.is_empty() {
            out.push(Seg::Key(name.to_string()));
        }
        for idx in rest.split('[') {
            if let Ok(i) = idx.trim_end_matches(']').parse() {
                out.push(Seg::Index(i));
            }
        }
    }
    out
}

/// 1-based line and column of a byte offset.
pub fn line_col(src: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(src.len());
    let before = &src[..offset];
    let line = before.matches('\n').count() + 1;
    let col = before.rfind('\n').map_or(offset, |p| offset - p - 1) + 1;
    (line, col)
}

/// Byte span of the deepest part of `path` that exists in `src`.
pub fn span_of(src: &str, path: &str) -> Option<std::ops::Range<usize>> {
    let tree = DeTable::parse(src).ok()?;
    let mut span = None;
    let mut table: Option<&DeTable> = Some(tree.get_ref());
    let mut value: Option<&Spanned<DeValue>> = None;
    for seg in segments(path) {
        match seg {
            Seg::Key(k) => {
                let t = match value.map(|v| v.get_ref()) {
                    Some(DeValue::Table(t)) => t,
                    Some(_) => break,
                    None => match table {
                        Some(t) => t,
                        None => break,
                    },
                };
                let Some((key, v)) = t.get_key_value(k.as_str()) else {
                    break;
                };
                span = Some(key.span());
                value = Some(v);
                table = None;
            }
            Seg::Index(i) => {
                let Some(DeValue::Array(a)) = value.map(|v| v.get_ref()) else {
                    break;
                };
                let Some(v) = a.get(i) else { break };
                span = Some(v.span());
                value = Some(v);
            }
        }
    }
    span
}

/// Dotted key path of the innermost key whose key or value contains `offset`.
pub fn path_at(src: &str, offset: usize) -> String {
    let Ok(tree) = DeTable::parse(src) else {
        return String::new();
    };
    let mut best = (0usize, String::new());
    search_table(tree.get_ref(), offset, "", 0, &mut best);
    best.1
}

fn search_table(
    t: &DeTable,
    offset: usize,
    prefix: &str,
    depth: usize,
    best: &mut (usize, String),
) {
    for (k, v) in t.iter() {
        let path = if prefix.is_empty() {
            k.get_ref().to_string()
        } else {
            format!("{prefix}.{}", k.get_ref())
        };
        if (k.span().contains(&offset) || v.span().contains(&offset)) && depth + 1 > best.0 {
            *best = (depth + 1, path.clone());
        }
        search_value(v, offset, &path, depth + 1, best);
    }
}

fn search_value(
    v: &Spanned<DeValue>,
    offset: usize,
    path: &str,
    depth: usize,
    best: &mut (usize, String),
) {
    match v.get_ref() {
        DeValue::Table(t) => search_table(t, offset, path, depth, best),
        DeValue::Array(a) => {
            for (i, e) in a.iter().enumerate() {
                let p = format!("{path}[{i}]");
                if e.span().contains(&offset) && depth + 1 > best.0 {
                    *best = (depth + 1, p.clone());
                }
                search_value(e, offset, &p, depth + 1, best);
            }
        }
        _ => {}
    }
}
