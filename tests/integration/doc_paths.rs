//! Every repository path the documentation cites exists: `tests/…`, `src/…`, `benches/…`,
//! `docs/…` and `assets/…` anywhere in `README.md` and `docs/**/*.md` (read from the repository
//! root; a `*` matches within one path component and must match at least one entry), and
//! every relative Markdown link target (resolved from the file that holds it). One failure
//! lists every missing path.

use std::path::{Path, PathBuf};

const ROOTS: [&str; 5] = ["tests/", "src/", "benches/", "docs/", "assets/"];

fn is_path_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || matches!(c, '_' | '.' | '/' | '-' | '*')
}

/// The Markdown files the test reads: README.md and every `.md` under docs/, recursively.
fn markdown_files(root: &Path) -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .map(|e| e.unwrap().path())
            .collect();
        entries.sort();
        for p in entries {
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x == "md") {
                out.push(p);
            }
        }
    }
    let mut files = vec![root.join("README.md")];
    walk(&root.join("docs"), &mut files);
    files
}

/// Repository paths cited in `text`: a token of path characters that starts with one of
/// [`ROOTS`] and is not itself the tail of a longer path or word (so `foo/src/x` and URLs
/// are not taken), without trailing sentence punctuation.
fn cited_paths(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let chars: Vec<(usize, char)> = text.char_indices().collect();
    for (k, &(i, c)) in chars.iter().enumerate() {
        if k > 0 && is_path_char(chars[k - 1].1) {
            continue;
        }
        if !c.is_ascii_alphabetic() || !ROOTS.iter().any(|r| text[i..].starts_with(r)) {
            continue;
        }
        let end = text[i..]
            .char_indices()
            .find(|&(_, c)| !is_path_char(c))
            .map_or(text.len(), |(j, _)| i + j);
        let token = text[i..end].trim_end_matches(['.', ',', ':', ';']);
        out.push(token.to_string());
    }
    out
}

/// Relative Markdown link targets `](target)` in `text` (URLs, mail and in-page anchors
/// excepted), without their `#anchor`.
fn link_targets(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(p) = rest.find("](") {
        rest = &rest[p + 2..];
        let Some(end) = rest.find(')') else { break };
        let target = rest[..end].split('#').next().unwrap_or("").trim();
        if !target.is_empty() && !target.contains("://") && !target.starts_with("mailto:") {
            out.push(target.to_string());
        }
    }
    out
}

/// Whether `pattern` names something under `base`: literally, or with `*` in a component
/// matching at least one directory entry.
fn exists(base: &Path, pattern: &str) -> bool {
    if !pattern.contains('*') {
        return base.join(pattern).exists();
    }
    let mut candidates = vec![base.to_path_buf()];
    for comp in pattern.split('/').filter(|c| !c.is_empty()) {
        let mut next = Vec::new();
        for dir in &candidates {
            if !comp.contains('*') {
                let p = dir.join(comp);
                if p.exists() {
                    next.push(p);
                }
                continue;
            }
            let Ok(rd) = std::fs::read_dir(dir) else {
                continue;
            };
            for e in rd.flatten() {
                if glob_match(comp, &e.file_name().to_string_lossy()) {
                    next.push(e.path());
                }
            }
        }
        candidates = next;
    }
    !candidates.is_empty()
}

/// `*` matches any run of characters (within one component); everything else literally.
fn glob_match(pattern: &str, name: &str) -> bool {
    let parts: Vec<&str> = pattern.split('*').collect();
    let (first, last) = (parts[0], parts[parts.len() - 1]);
    if !name.starts_with(first) || name.len() < first.len() + last.len() {
        return false;
    }
    let mut pos = first.len();
    for mid in &parts[1..parts.len() - 1] {
        match name[pos..].find(mid) {
            Some(j) => pos += j + mid.len(),
            None => return false,
        }
    }
    name.len() - pos >= last.len() && name.ends_with(last)
}

#[test]
fn the_scanner_finds_what_it_should() {
    let t = "see `tests/session_e2e.rs`, src/sim/ and (docs/cli/sim.md). Not foo/src/x, \
             https://x.org/docs/y or a tests folder; glob tests/integration/sim_*.rs.";
    assert_eq!(
        cited_paths(t),
        [
            "tests/session_e2e.rs",
            "src/sim/",
            "docs/cli/sim.md",
            "tests/integration/sim_*.rs"
        ]
    );
    assert_eq!(
        link_targets("[a](cli/sim.md#x) [b](https://x.org) [c](#top) [d](../protocol.md)"),
        ["cli/sim.md", "../protocol.md"]
    );
    assert!(glob_match("sim_*.rs", "sim_frf.rs"));
    assert!(!glob_match("sim_*.rs", "sim_frf.rs.bak"));
    assert!(!glob_match("sim_*.rs", "session.rs"));
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    assert!(exists(root, "tests/integration/sim_*.rs"));
    assert!(!exists(root, "tests/sim_*.rs"));
}

#[test]
fn every_path_the_docs_cite_exists() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let files = markdown_files(root);
    assert!(files.len() > 10, "found only {files:?}");
    let mut missing = Vec::new();
    let mut checked = 0;
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        let rel = f.strip_prefix(root).unwrap().display().to_string();
        for p in cited_paths(&text) {
            checked += 1;
            if !exists(root, &p) {
                missing.push(format!("{rel}: {p}"));
            }
        }
        let dir = f.parent().unwrap();
        for p in link_targets(&text) {
            checked += 1;
            if !exists(dir, &p) {
                missing.push(format!("{rel}: link ({p})"));
            }
        }
    }
    missing.sort();
    missing.dedup();
    assert!(checked > 50, "only {checked} paths found in the docs");
    assert!(
        missing.is_empty(),
        "{} cited path(s) do not exist:\n  {}",
        missing.len(),
        missing.join("\n  ")
    );
}
