//! The crate's layout holds: data flows one way (the layering documented
//! in lib.rs), and no function outside tests is over 120 lines. Both are
//! read from the source text under src/.
//!
//! Truth: the layering table of lib.rs, written out here by hand, and the
//! project's rule on function length; the source files are read as text,
//! not through anything the crate computes.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Layer of each top-level module (lib.rs's table).
const LAYERS: &[(&str, usize)] = &[
    ("error", 0),
    ("units", 0),
    ("files", 0),
    ("model", 1),
    ("damper", 1),
    ("checkpoint", 1),
    ("input", 2),
    ("analysis", 2),
    ("optimise", 3),
    ("study", 4),
    ("report", 5),
];

/// Imports that the layer order allows but the design forbids: the
/// report reaches results only through the study, the kernels know no
/// store, the optimiser knows no input.
const FORBIDDEN: &[(&str, &str)] = &[
    ("report", "analysis"),
    ("report", "optimise"),
    ("report", "checkpoint"),
    ("report", "model"),
    ("optimise", "input"),
    ("optimise", "checkpoint"),
    ("analysis", "checkpoint"),
    ("input", "checkpoint"),
    ("model", "checkpoint"),
    ("damper", "checkpoint"),
];

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The text with comments, string and char literals blanked (kept as
/// spaces, so line numbers stay).
fn code_only(text: &str) -> String {
    let c: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    let blank = |ch: char| if ch == '\n' { '\n' } else { ' ' };
    while i < c.len() {
        if c[i] == '/' && c.get(i + 1) == Some(&'/') {
            while i < c.len() && c[i] != '\n' {
                out.push(' ');
                i += 1;
            }
        } else if c[i] == '/' && c.get(i + 1) == Some(&'*') {
            while i < c.len() && !(c[i] == '*' && c.get(i + 1) == Some(&'/')) {
                out.push(blank(c[i]));
                i += 1;
            }
            out.push_str("  ");
            i += 2;
        } else if c[i] == 'r' && (c.get(i + 1) == Some(&'"') || c.get(i + 1) == Some(&'#')) {
            // raw string r"..." or r#"..."#
            let mut j = i + 1;
            let mut hashes = 0;
            while c.get(j) == Some(&'#') {
                hashes += 1;
                j += 1;
            }
            if c.get(j) != Some(&'"') {
                out.push(c[i]);
                i += 1;
                continue;
            }
            j += 1;
            loop {
                if j >= c.len() {
                    break;
                }
                if c[j] == '"' && (0..hashes).all(|h| c.get(j + 1 + h) == Some(&'#')) {
                    j += 1 + hashes;
                    break;
                }
                j += 1;
            }
            for &ch in &c[i..j.min(c.len())] {
                out.push(blank(ch));
            }
            i = j;
        } else if c[i] == '"' {
            out.push(' ');
            i += 1;
            while i < c.len() && c[i] != '"' {
                if c[i] == '\\' {
                    out.push(' ');
                    i += 1;
                }
                if i < c.len() {
                    out.push(blank(c[i]));
                    i += 1;
                }
            }
            out.push(' ');
            i += 1;
        } else if c[i] == '\'' {
            // a char literal ('x', '\n', '{'), not a lifetime ('a)
            let end = if c.get(i + 1) == Some(&'\\') {
                (i + 2..c.len().min(i + 12)).find(|&k| c[k] == '\'')
            } else if c.get(i + 2) == Some(&'\'') {
                Some(i + 2)
            } else {
                None
            };
            match end {
                Some(e) => {
                    for _ in i..=e {
                        out.push(' ');
                    }
                    i = e + 1;
                }
                None => {
                    out.push('\'');
                    i += 1;
                }
            }
        } else {
            out.push(c[i]);
            i += 1;
        }
    }
    out
}

/// The file's code before its `#[cfg(test)]` module.
fn non_test(text: &str) -> &str {
    text.split("#[cfg(test)]").next().unwrap_or("")
}

/// The top-level module a file belongs to (None: lib.rs, main.rs, cli.rs).
fn module_of(path: &Path) -> Option<String> {
    let rel = path.strip_prefix(src()).unwrap();
    let first = rel
        .components()
        .next()?
        .as_os_str()
        .to_string_lossy()
        .to_string();
    let name = first.trim_end_matches(".rs").to_string();
    LAYERS.iter().any(|(m, _)| *m == name).then_some(name)
}

/// The top-level modules a file's code names through `crate::` (or, in a
/// module's root file, `super::`, which is the crate root there).
fn imports(path: &Path, code: &str) -> Vec<(String, usize)> {
    let root_file = path.parent() == Some(src().as_path())
        || path.file_name().is_some_and(|n| n == "mod.rs")
            && path.parent().and_then(Path::parent) == Some(src().as_path());
    let mut out = Vec::new();
    for (n, line) in code.lines().enumerate() {
        let mut prefixes = vec!["crate::"];
        if root_file {
            prefixes.push("super::");
        }
        for p in prefixes {
            let mut rest = line;
            while let Some(k) = rest.find(p) {
                let before = rest[..k].chars().last();
                let after = &rest[k + p.len()..];
                rest = after;
                if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == '$') {
                    continue;
                }
                let name: String = after
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                if !name.is_empty() {
                    out.push((name, n + 1));
                }
            }
            // `use crate::{a, b}` names several modules at once
            if let Some(k) = line.find(&format!("{p}{{")) {
                let list = &line[k + p.len() + 1..];
                for name in list[..list.find('}').unwrap_or(list.len())]
                    .split(',')
                    .map(|s| s.trim().split("::").next().unwrap_or("").to_string())
                    .filter(|s| !s.is_empty())
                {
                    out.push((name, n + 1));
                }
            }
        }
    }
    out
}

#[test]
fn no_module_imports_one_above_it() {
    let layer: BTreeMap<&str, usize> = LAYERS.iter().copied().collect();
    let mut files = Vec::new();
    rust_files(&src(), &mut files);
    let mut faults = Vec::new();
    let mut edges = 0;
    for f in &files {
        let Some(m) = module_of(f) else { continue };
        let text = std::fs::read_to_string(f).unwrap();
        for (to, line) in imports(f, &code_only(non_test(&text))) {
            if to == m || !layer.contains_key(to.as_str()) {
                continue;
            }
            edges += 1;
            let rel = f.strip_prefix(src()).unwrap().display();
            if layer[to.as_str()] >= layer[m.as_str()] {
                faults.push(format!(
                    "src/{rel}:{line}: {m} (layer {}) imports {to} (layer {})",
                    layer[m.as_str()],
                    layer[to.as_str()]
                ));
            }
            if FORBIDDEN.contains(&(m.as_str(), to.as_str())) {
                faults.push(format!("src/{rel}:{line}: {m} must not import {to}"));
            }
        }
    }
    assert!(edges > 40, "only {edges} imports found: the scan is broken");
    assert!(faults.is_empty(), "{}", faults.join("\n"));
}

/// `(file, line, name, length)` of every function in `code`.
fn functions(code: &str) -> Vec<(usize, String, usize)> {
    let c: Vec<char> = code.chars().collect();
    let line_at = |k: usize| c[..k].iter().filter(|&&x| x == '\n').count() + 1;
    let mut out = Vec::new();
    let mut i = 0;
    while i + 3 < c.len() {
        let word_start = i == 0 || !(c[i - 1].is_alphanumeric() || c[i - 1] == '_');
        if !(word_start && c[i] == 'f' && c[i + 1] == 'n' && c[i + 2].is_whitespace()) {
            i += 1;
            continue;
        }
        let name: String = c[i + 3..]
            .iter()
            .skip_while(|x| x.is_whitespace())
            .take_while(|x| x.is_alphanumeric() || **x == '_')
            .collect();
        // the body's `{`, unless a `;` ends a declaration first
        let (mut k, mut parens) = (i + 3, 0i32);
        while k < c.len() {
            match c[k] {
                '(' => parens += 1,
                ')' => parens -= 1,
                '{' | ';' if parens == 0 => break,
                _ => {}
            }
            k += 1;
        }
        if k >= c.len() || c[k] == ';' || name.is_empty() {
            i += 3;
            continue;
        }
        let mut depth = 0;
        let mut end = k;
        while end < c.len() {
            match c[end] {
                '{' => depth += 1,
                '}' => {
                    depth -= 1;
                    if depth == 0 {
                        break;
                    }
                }
                _ => {}
            }
            end += 1;
        }
        let (l0, l1) = (line_at(i), line_at(end.min(c.len() - 1)));
        out.push((l0, name, l1 - l0 + 1));
        i += 3;
    }
    out
}

#[test]
fn no_function_over_120_lines_outside_tests() {
    let mut files = Vec::new();
    rust_files(&src(), &mut files);
    let mut long = Vec::new();
    let mut count = 0;
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        for (line, name, len) in functions(&code_only(non_test(&text))) {
            count += 1;
            if len > 120 {
                let rel = f.strip_prefix(src()).unwrap().display();
                long.push(format!("src/{rel}:{line}: {name} is {len} lines"));
            }
        }
    }
    assert!(
        count > 200,
        "only {count} functions found: the scan is broken"
    );
    assert!(long.is_empty(), "{}", long.join("\n"));
}

// Truth: hand-counted examples for the two scanners themselves.
#[test]
fn the_scanners_read_code_as_code() {
    let code = code_only(
        "fn a() {\n    let s = \"}\"; // }\n    let c = '{';\n}\nfn b<'x>(v: &'x str) -> usize;\n",
    );
    let f = functions(&code);
    assert_eq!(f, vec![(1, "a".to_string(), 4)]);
    let p = src().join("report").join("charts.rs");
    let i = imports(
        &p,
        &code_only(
            "use crate::study::{A, B};\nlet x = crate::units::m_to_um(1.0); // crate::analysis\n",
        ),
    );
    let names: Vec<&str> = i.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, vec!["study", "units"]);
    let i = imports(&p, &code_only("use crate::{files, units};\n"));
    assert_eq!(
        i.iter().map(|(n, _)| n.as_str()).collect::<Vec<_>>(),
        vec!["files", "units"]
    );
}
