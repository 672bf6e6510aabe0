//! No cycle between the top-level modules of `src/`: every `crate::MODULE` path (in `use`
//! lines, `use crate::{a, b}` groups and paths in code) of a module's files is an edge from
//! that module to MODULE, and the graph of those edges must have no circle — so each layer can
//! be read, tested and changed knowing only those below it. Test modules (`#[cfg(test)]` to the
//! end of a file) and comments are left out: a test may build its fixtures from anything.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Top-level module → the top-level modules it names, each with one file that does.
type Graph = BTreeMap<String, BTreeMap<String, String>>;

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

/// The code of a file without its comments and its test module.
fn code_of(text: &str) -> String {
    let mut out = String::new();
    let mut lines = text.lines().peekable();
    while let Some(line) = lines.next() {
        let t = line.trim_start();
        if t.starts_with("#[cfg(test)]")
            && lines
                .peek()
                .is_some_and(|n| n.trim_start().starts_with("mod "))
        {
            break;
        }
        // `//` in a string literal (a URL) only cuts a line short, never adds an edge.
        let code = t.split("//").next().unwrap_or("");
        out.push_str(code);
        out.push('\n');
    }
    out
}

/// The identifier a path starts with.
fn first_name(path: &str) -> String {
    path.trim()
        .chars()
        .take_while(|c| c.is_alphanumeric() || *c == '_')
        .collect()
}

/// The identifiers after `crate::`, and inside a `crate::{…}` group its first-level names.
fn named_modules(code: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find("crate::") {
        // Not part of a longer path such as `my_crate::`.
        let before = rest[..i].chars().next_back();
        rest = &rest[i + "crate::".len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue;
        }
        if let Some(group) = rest.strip_prefix('{') {
            // The group's first-level items, up to its matching brace.
            let mut depth = 0;
            let mut item = String::new();
            for c in group.chars() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        out.push(first_name(&item));
                        item.clear();
                        continue;
                    }
                    _ => {}
                }
                item.push(c);
            }
            out.push(first_name(&item));
        } else {
            out.push(first_name(rest));
        }
    }
    out
}

/// The graph of `src/`'s top-level modules.
fn graph(src: &Path) -> Graph {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let top = |p: &Path| -> Option<String> {
        let rel = p.strip_prefix(src).ok()?;
        let first = rel.components().next()?.as_os_str().to_str()?.to_string();
        let name = first.strip_suffix(".rs").unwrap_or(&first).to_string();
        (name != "lib" && name != "main").then_some(name)
    };
    let modules: BTreeSet<String> = files.iter().filter_map(|p| top(p)).collect();
    let mut g = Graph::new();
    for p in &files {
        let Some(from) = top(p) else { continue };
        let code = code_of(&std::fs::read_to_string(p).unwrap());
        for to in named_modules(&code) {
            if to != from && modules.contains(&to) {
                let file = p.strip_prefix(src).unwrap().display().to_string();
                g.entry(from.clone()).or_default().entry(to).or_insert(file);
            }
        }
    }
    g
}

/// The first cycle found, as the modules around it with the file behind each edge, e.g.
/// `link -> sim (link/client.rs) -> link (sim/device.rs)`.
fn find_cycle(g: &Graph) -> Option<String> {
    fn visit(
        g: &Graph,
        m: &str,
        path: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(i) = path.iter().position(|p| p == m) {
            let mut cycle = path[i..].to_vec();
            cycle.push(m.to_string());
            return Some(cycle);
        }
        if done.contains(m) {
            return None;
        }
        path.push(m.to_string());
        for next in g.get(m).into_iter().flat_map(|e| e.keys()) {
            if let Some(c) = visit(g, next, path, done) {
                return Some(c);
            }
        }
        path.pop();
        done.insert(m.to_string());
        None
    }
    let mut done = BTreeSet::new();
    for m in g.keys() {
        if let Some(c) = visit(g, m, &mut Vec::new(), &mut done) {
            let mut text = c[0].clone();
            for w in c.windows(2) {
                text += &format!(" -> {} ({})", w[1], g[&w[0]][&w[1]]);
            }
            return Some(text);
        }
    }
    None
}

#[test]
fn the_top_level_modules_of_src_form_no_cycle() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let g = graph(&src);
    // The graph was read: the link depends on the unit's constants, the simulator on the link.
    assert!(g["link"].contains_key("unit"), "{g:?}");
    assert!(g["sim"].contains_key("link"), "{g:?}");
    if let Some(cycle) = find_cycle(&g) {
        panic!("the modules of src/ form a cycle: {cycle}");
    }
}

#[test]
fn a_cycle_is_found_and_named() {
    let mut g = Graph::new();
    let edge = |g: &mut Graph, a: &str, b: &str| {
        g.entry(a.into())
            .or_default()
            .insert(b.into(), format!("{a}/x.rs"));
    };
    edge(&mut g, "cli", "link");
    edge(&mut g, "link", "unit");
    edge(&mut g, "sim", "link");
    assert_eq!(find_cycle(&g), None);
    edge(&mut g, "link", "sim");
    assert_eq!(
        find_cycle(&g).as_deref(),
        Some("link -> sim (link/x.rs) -> link (sim/x.rs)")
    );
}

#[test]
fn paths_are_read_from_use_lines_groups_and_code_but_not_comments_or_tests() {
    let code = code_of(
        "use crate::link::Client;\n\
         use crate::{error::Result, sim::{axis, unit}};\n\
         // crate::review in a comment\n\
         fn f() { let _ = crate::unit::TS; }\n\
         #[cfg(test)]\n\
         mod tests { use crate::gui; }\n",
    );
    assert_eq!(named_modules(&code), ["link", "error", "sim", "unit"]);
}
