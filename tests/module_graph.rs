//! The crate's modules depend on each other one way: among the children of any module (the
//! top-level modules of `src/`, or the files of a folder such as `src/search/`) the
//! references form no cycle, and the top-level modules respect the pipeline's layers
//! (`LAYERS`). A reference is any `crate::…`, `super::…` or `self::…` path in a file,
//! `use` groups included; a child's references count for each of its ancestors. References
//! to items of the parent module itself (its `mod.rs`) do not count, nor does test code
//! (`#[cfg(test)]` items and the files of test-only modules): tests may use fixtures, such as
//! `synthetic`, that are built from the module under test.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The top-level modules from the bottom of the pipeline to the top: a module may refer only
/// to modules of its own or a lower layer. `synthetic` (test fixtures) sits with the grids and
/// `real_data` (where tests find the real maps) at the bottom; `record` observes, and only the
/// application commands (`app`, `bench`) refer to it.
const LAYERS: &[&[&str]] = &[
    &["geometry", "io", "real_data"],
    &["grid", "synthetic"],
    &["metric"],
    &["search"],
    &["merge"],
    &["score"],
    &["sim"],
    &["scenario", "arena", "eval", "devset"],
    &["record", "plot", "picture"],
    &["bench", "scale", "app"],
];

/// Every `.rs` file under `dir` with its module path (`["search", "branch_and_bound"]`).
fn module_files(root: &Path) -> Vec<(Vec<String>, PathBuf)> {
    fn walk(dir: &Path, prefix: &[String], out: &mut Vec<(Vec<String>, PathBuf)>) {
        let mut entries: Vec<_> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        entries.sort();
        for p in entries {
            let name = p.file_stem().unwrap().to_string_lossy().to_string();
            if p.is_dir() {
                let mut next = prefix.to_vec();
                next.push(name);
                walk(&p, &next, out);
            } else if p.extension().is_some_and(|e| e == "rs") {
                let mut path = prefix.to_vec();
                if name != "mod" && !(prefix.is_empty() && (name == "lib" || name == "main")) {
                    path.push(name);
                }
                out.push((path, p));
            }
        }
    }
    let mut out = Vec::new();
    walk(root, &[], &mut out);
    out
}

/// The source without comments and string literals (a doc line naming `crate::x` is prose).
fn code_only(src: &str) -> String {
    let mut out = String::with_capacity(src.len());
    let b = src.as_bytes();
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'/' && b.get(i + 1) == Some(&b'/') {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if b[i] == b'/' && b.get(i + 1) == Some(&b'*') {
            i += 2;
            while i + 1 < b.len() && !(b[i] == b'*' && b[i + 1] == b'/') {
                i += 1;
            }
            i += 2;
        } else if b[i] == b'"' {
            i += 1;
            while i < b.len() && b[i] != b'"' {
                i += if b[i] == b'\\' { 2 } else { 1 };
            }
            i += 1;
            out.push_str("\"\"");
        } else if b[i] == b'\'' && b.get(i + 2) == Some(&b'\'') {
            // a character literal such as '{' (lifetimes have no closing quote)
            i += 3;
        } else {
            out.push(b[i] as char);
            i += 1;
        }
    }
    out
}

/// The paths a file refers to, expanded from `use` groups: `crate::a::{b, c::d}` gives
/// `crate::a::b` and `crate::a::c::d`.
fn referenced_paths(code: &str) -> Vec<Vec<String>> {
    let chars: Vec<char> = code.chars().collect();
    let mut found = Vec::new();
    let is_ident = |c: char| c.is_alphanumeric() || c == '_';
    let mut i = 0;
    while i < chars.len() {
        let starts = ["crate::", "super::", "self::"]
            .iter()
            .find(|s| code_at(&chars, i, s) && (i == 0 || !is_ident(chars[i - 1])));
        if starts.is_some() {
            let (paths, end) = parse_path(&chars, i);
            found.extend(paths);
            i = end.max(i + 1);
        } else {
            i += 1;
        }
    }
    found
}

fn code_at(chars: &[char], i: usize, s: &str) -> bool {
    s.chars()
        .enumerate()
        .all(|(k, c)| chars.get(i + k) == Some(&c))
}

/// Parses a path (with `{…}` groups) starting at `i`; returns the expanded paths and the end.
fn parse_path(chars: &[char], mut i: usize) -> (Vec<Vec<String>>, usize) {
    let mut segments = Vec::new();
    loop {
        while chars.get(i).is_some_and(|c| c.is_whitespace()) {
            i += 1;
        }
        if chars.get(i) == Some(&'{') {
            let mut out = Vec::new();
            i += 1;
            loop {
                while chars.get(i).is_some_and(|c| c.is_whitespace() || *c == ',') {
                    i += 1;
                }
                match chars.get(i) {
                    None => return (out, i),
                    Some('}') => return (out, i + 1),
                    _ => {}
                }
                let (inner, end) = parse_path(chars, i);
                for p in inner {
                    let mut full = segments.clone();
                    full.extend(p);
                    out.push(full);
                }
                if end == i {
                    i += 1;
                } else {
                    i = end;
                }
            }
        }
        let start = i;
        while chars
            .get(i)
            .is_some_and(|c| c.is_alphanumeric() || *c == '_')
        {
            i += 1;
        }
        if i == start {
            return (vec![segments], i);
        }
        segments.push(chars[start..i].iter().collect());
        if code_at(chars, i, "::") {
            i += 2;
        } else {
            return (vec![segments], i);
        }
    }
}

/// Resolves a referenced path, seen from module `from`, to the deepest module it names.
fn resolve(
    from: &[String],
    path: &[String],
    modules: &BTreeSet<Vec<String>>,
) -> Option<Vec<String>> {
    let mut base: Vec<String> = from.to_vec();
    let mut rest = path;
    match rest.first().map(String::as_str) {
        Some("crate") => {
            base.clear();
            rest = &rest[1..];
        }
        Some("self") => rest = &rest[1..],
        Some("super") => {
            while rest.first().map(String::as_str) == Some("super") {
                base.pop()?;
                rest = &rest[1..];
            }
        }
        _ => return None,
    }
    let mut target = base;
    for seg in rest {
        let mut next = target.clone();
        next.push(seg.clone());
        if modules.contains(&next) {
            target = next;
        } else {
            break;
        }
    }
    Some(target)
}

/// The code without its `#[cfg(test)]` items (a braced item to its closing brace, else to its
/// `;`), and the names of the test-only modules it declares (`#[cfg(test)] mod fixtures;`).
fn without_tests(code: &str) -> (String, Vec<String>) {
    let mut out = String::new();
    let mut test_modules = Vec::new();
    let mut rest = code;
    while let Some(at) = rest.find("#[cfg(test)]") {
        out.push_str(&rest[..at]);
        let item = &rest[at + "#[cfg(test)]".len()..];
        let brace = item.find('{');
        let semi = item.find(';');
        let end = match (brace, semi) {
            (Some(b), s) if s.is_none_or(|s| b < s) => {
                let mut depth = 0;
                let mut end = item.len();
                for (k, c) in item[b..].char_indices() {
                    match c {
                        '{' => depth += 1,
                        '}' => {
                            depth -= 1;
                            if depth == 0 {
                                end = b + k + 1;
                                break;
                            }
                        }
                        _ => {}
                    }
                }
                end
            }
            (_, Some(s)) => {
                let decl = item[..s].trim();
                if let Some(name) = decl.strip_prefix("mod ").or(decl.strip_prefix("pub mod ")) {
                    test_modules.push(name.trim().to_string());
                }
                s + 1
            }
            _ => item.len(),
        };
        rest = &item[end..];
    }
    out.push_str(rest);
    (out, test_modules)
}

/// Edges between modules: `from` refers to `to`.
fn edges() -> BTreeSet<(Vec<String>, Vec<String>)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = module_files(&root);
    let mut test_only = BTreeSet::new();
    let mut codes = BTreeMap::new();
    for (module, path) in &files {
        let (code, tests) = without_tests(&code_only(&std::fs::read_to_string(path).unwrap()));
        for t in tests {
            let mut m = module.clone();
            m.push(t);
            test_only.insert(m);
        }
        codes.insert(module.clone(), code);
    }
    files.retain(|(m, _)| !test_only.iter().any(|t| m.starts_with(t)));
    let modules: BTreeSet<Vec<String>> = files.iter().map(|(m, _)| m.clone()).collect();
    let mut out = BTreeSet::new();
    for (module, _) in &files {
        let code = &codes[module];
        for p in referenced_paths(code) {
            if let Some(to) = resolve(module, &p, &modules)
                && &to != module
            {
                out.insert((module.clone(), to));
            }
        }
    }
    out
}

/// For each parent module, the edges between its children (a descendant's reference counts
/// for the child it descends from; a reference to the parent's own items does not count).
fn sibling_edges(
    edges: &BTreeSet<(Vec<String>, Vec<String>)>,
) -> BTreeMap<Vec<String>, BTreeSet<(String, String)>> {
    let mut out: BTreeMap<Vec<String>, BTreeSet<(String, String)>> = BTreeMap::new();
    for (from, to) in edges {
        let common = from.iter().zip(to).take_while(|(a, b)| a == b).count();
        if common < from.len() && common < to.len() {
            out.entry(from[..common].to_vec())
                .or_default()
                .insert((from[common].clone(), to[common].clone()));
        }
    }
    out
}

/// A cycle in a directed graph, if there is one.
fn find_cycle(edges: &BTreeSet<(String, String)>) -> Option<Vec<String>> {
    let nodes: BTreeSet<&String> = edges.iter().flat_map(|(a, b)| [a, b]).collect();
    let mut state: BTreeMap<&String, u8> = BTreeMap::new();
    fn visit<'a>(
        n: &'a String,
        edges: &'a BTreeSet<(String, String)>,
        state: &mut BTreeMap<&'a String, u8>,
        stack: &mut Vec<&'a String>,
    ) -> Option<Vec<String>> {
        state.insert(n, 1);
        stack.push(n);
        for (_, m) in edges.iter().filter(|(a, _)| a == n) {
            match state.get(m) {
                Some(1) => {
                    let at = stack.iter().position(|s| *s == m).unwrap();
                    let mut cycle: Vec<String> =
                        stack[at..].iter().map(|s| s.to_string()).collect();
                    cycle.push(m.clone());
                    return Some(cycle);
                }
                Some(_) => {}
                None => {
                    if let Some(c) = visit(m, edges, state, stack) {
                        return Some(c);
                    }
                }
            }
        }
        stack.pop();
        state.insert(n, 2);
        None
    }
    for n in nodes {
        if !state.contains_key(n)
            && let Some(c) = visit(n, edges, &mut state, &mut Vec::new())
        {
            return Some(c);
        }
    }
    None
}

#[test]
fn no_module_depends_on_itself_through_its_siblings() {
    let mut cycles = Vec::new();
    for (parent, edges) in sibling_edges(&edges()) {
        if let Some(c) = find_cycle(&edges) {
            cycles.push(format!(
                "in crate::{}: {}",
                parent.join("::"),
                c.join(" → ")
            ));
        }
    }
    assert!(cycles.is_empty(), "module cycles:\n{}", cycles.join("\n"));
}

#[test]
fn top_level_modules_refer_only_to_their_own_or_lower_layers() {
    let layer = |m: &str| LAYERS.iter().position(|l| l.contains(&m));
    let mut wrong = BTreeSet::new();
    for (from, to) in sibling_edges(&edges())
        .remove(&Vec::new())
        .unwrap_or_default()
    {
        match (layer(&from), layer(&to)) {
            (Some(a), Some(b)) if b <= a => {}
            (None, _) => {
                wrong.insert(format!("{from} is in no layer of LAYERS"));
            }
            (_, None) => {
                wrong.insert(format!("{to} is in no layer of LAYERS"));
            }
            _ => {
                wrong.insert(format!("{from} → {to} points up the pipeline"));
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "{}",
        wrong.into_iter().collect::<Vec<_>>().join("\n")
    );
}

#[test]
fn the_checker_sees_references_and_cycles() {
    let code = code_only(
        "use crate::a::{b, c::{d, e}};\n// crate::x::y\nlet s = \"crate::z\"; super::f::g();",
    );
    let (code, test_modules) = without_tests(&format!(
        "{code}\n#[cfg(test)]\nmod fixtures;\n#[cfg(test)]\nmod tests {{ use crate::t::u; }}"
    ));
    assert_eq!(test_modules, ["fixtures"]);
    let paths = referenced_paths(&code);
    let names: Vec<String> = paths.iter().map(|p| p.join("::")).collect();
    assert_eq!(
        names,
        [
            "crate::a::b",
            "crate::a::c::d",
            "crate::a::c::e",
            "super::f::g"
        ]
    );
    let edges: BTreeSet<(String, String)> = [("a", "b"), ("b", "c"), ("c", "a")]
        .iter()
        .map(|(x, y)| (x.to_string(), y.to_string()))
        .collect();
    assert!(find_cycle(&edges).is_some());
    let dag: BTreeSet<(String, String)> = [("a", "b"), ("b", "c"), ("a", "c")]
        .iter()
        .map(|(x, y)| (x.to_string(), y.to_string()))
        .collect();
    assert!(find_cycle(&dag).is_none());
}
