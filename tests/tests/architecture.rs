//! The workspace's architecture rules, checked on every `cargo test` so a regression fails CI:
//! acyclic module graphs, light dependency trees for the library crates, a thin command-line
//! crate and a `no_std` core. Std only: the sources are scanned with a small lexer, not parsed.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

type Graph = BTreeMap<String, BTreeSet<String>>;

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ has a parent").to_path_buf()
}

/// Every `.rs` file under `dir`, recursively, sorted.
fn rs_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let entries = fs::read_dir(dir).unwrap_or_else(|e| panic!("cannot read {}: {e}", dir.display()));
    for entry in entries {
        let path = entry.expect("directory entry").path();
        if path.is_dir() {
            rs_files(&path, out);
        } else if path.extension().is_some_and(|x| x == "rs") {
            out.push(path);
        }
    }
    out.sort();
}

/// lib.rs/main.rs = [], foo.rs = [foo], foo/mod.rs = [foo], foo/bar.rs = [foo, bar].
fn module_of(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).expect("file under src");
    let mut parts: Vec<String> = rel.iter().map(|p| p.to_string_lossy().into_owned()).collect();
    let last = parts.pop().expect("file name");
    let stem = last.trim_end_matches(".rs");
    if !(stem == "mod" || (parts.is_empty() && (stem == "lib" || stem == "main"))) {
        parts.push(stem.to_string());
    }
    parts
}

fn show(module: &[String]) -> String {
    std::iter::once("crate").chain(module.iter().map(String::as_str)).collect::<Vec<_>>().join("::")
}

/// End of the raw string (`r".."`, `r#".."#`, `br#".."#`) starting at `c[i]`, if one does.
fn raw_string_end(c: &[char], i: usize) -> Option<usize> {
    let start = i + [&['r'][..], &['b', 'r'][..]].iter().find(|p| c[i..].starts_with(p))?.len();
    let hashes = c[start..].iter().take_while(|&&ch| ch == '#').count();
    if c.get(start + hashes) != Some(&'"') {
        return None;
    }
    let body = start + hashes + 1;
    let close = (body..c.len()).find(|&j| c[j] == '"' && c[j + 1..].iter().take(hashes).filter(|&&h| h == '#').count() == hashes)?;
    Some(close + 1 + hashes)
}

/// Tokens of `text` with comments, string and char literals removed: identifiers (and numbers),
/// `::`, and single punctuation characters.
fn tokens(text: &str) -> Vec<String> {
    let c: Vec<char> = text.chars().collect();
    let ident = |ch: char| ch.is_alphanumeric() || ch == '_';
    let (mut out, mut i) = (Vec::new(), 0);
    while i < c.len() {
        let at = |k: usize| c.get(k).copied().unwrap_or('\0');
        let prev_ident = i > 0 && ident(c[i - 1]);
        if c[i].is_whitespace() {
            i += 1;
        } else if c[i] == '/' && at(i + 1) == '/' {
            while i < c.len() && c[i] != '\n' {
                i += 1;
            }
        } else if c[i] == '/' && at(i + 1) == '*' {
            let (mut depth, mut j) = (0, i);
            while j < c.len() {
                if c[j] == '/' && at(j + 1) == '*' {
                    depth += 1;
                    j += 2;
                } else if c[j] == '*' && at(j + 1) == '/' {
                    depth -= 1;
                    j += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    j += 1;
                }
            }
            i = j;
        } else if let Some(end) = raw_string_end(&c, i).filter(|_| !prev_ident) {
            i = end;
        } else if c[i] == '"' {
            let mut j = i + 1;
            while j < c.len() && c[j] != '"' {
                j += if c[j] == '\\' { 2 } else { 1 };
            }
            i = j + 1;
        } else if c[i] == '\'' && (at(i + 1) == '\\' || at(i + 2) == '\'') {
            // Char literal ('x', '\n', '\u{..}'); a lifetime 'a falls through to punctuation.
            let mut j = i + 2;
            while j < c.len() && c[j] != '\'' {
                j += 1;
            }
            i = j + 1;
        } else if ident(c[i]) {
            let s = i;
            while i < c.len() && ident(c[i]) {
                i += 1;
            }
            out.push(c[s..i].iter().collect());
        } else if c[i] == ':' && at(i + 1) == ':' {
            out.push("::".into());
            i += 2;
        } else {
            out.push(c[i].to_string());
            i += 1;
        }
    }
    out
}

/// Index just past the bracket matching the opening one at `open`.
fn skip_group(t: &[String], open: usize) -> usize {
    let (o, c) = match t[open].as_str() {
        "[" => ("[", "]"),
        "(" => ("(", ")"),
        _ => ("{", "}"),
    };
    let mut depth = 0;
    for (k, tok) in t.iter().enumerate().skip(open) {
        depth += i32::from(tok == o) - i32::from(tok == c);
        if depth == 0 {
            return k + 1;
        }
    }
    t.len()
}

/// Expands a `use` tree (`a::b::{c, d::{e, f}}`) starting at `t[*k]` into full paths.
fn use_tree(t: &[String], k: &mut usize, mut prefix: Vec<String>, out: &mut Vec<Vec<String>>) {
    while *k < t.len() {
        match t[*k].as_str() {
            "::" => *k += 1,
            "{" => {
                *k += 1;
                while *k < t.len() && t[*k] != "}" {
                    use_tree(t, k, prefix.clone(), out);
                    if *k < t.len() && t[*k] == "," {
                        *k += 1;
                    }
                }
                *k += 1;
                return;
            }
            "*" => {
                *k += 1;
                break;
            }
            s if s.starts_with(|ch: char| ch.is_alphanumeric() || ch == '_') => {
                prefix.push(s.to_string());
                *k += 1;
                if t.get(*k).is_some_and(|x| x == "::") {
                    continue;
                }
                if t.get(*k).is_some_and(|x| x == "as") {
                    *k += 2;
                }
                break;
            }
            _ => return,
        }
    }
    out.push(prefix);
}

/// The deepest module in `modules` that `path` (as written in module `current`) names, if the
/// path is intra-crate (starts with `crate`, `super` or `self`).
fn resolve(path: &[String], current: &[String], modules: &BTreeSet<Vec<String>>) -> Option<Vec<String>> {
    let mut full: Vec<String> = match path.first()?.as_str() {
        "crate" => Vec::new(),
        "self" | "super" => current.to_vec(),
        _ => return None,
    };
    for (n, seg) in path.iter().enumerate() {
        match seg.as_str() {
            "crate" if n == 0 => {}
            "super" => {
                full.pop();
            }
            "self" => {}
            _ => full.push(seg.clone()),
        }
    }
    (0..=full.len()).rev().map(|n| full[..n].to_vec()).find(|m| modules.contains(m))
}

/// Module graph of the crate whose sources are under `src`: an edge per intra-crate reference,
/// skipping `#[cfg(test)] mod .. { .. }` blocks, `mod x;` declarations and self-references.
fn module_graph(src: &Path) -> Graph {
    let mut files = Vec::new();
    rs_files(src, &mut files);
    let modules: BTreeSet<Vec<String>> = files.iter().map(|f| module_of(src, f)).collect();
    let mut graph = Graph::new();
    for file in &files {
        let me = module_of(src, file);
        let text = fs::read_to_string(file).unwrap_or_else(|e| panic!("cannot read {}: {e}", file.display()));
        let t = tokens(&text);
        let edges = graph.entry(show(&me)).or_default();
        let mut add = |path: &[String], scope: &[String]| {
            if let Some(target) = resolve(path, scope, &modules).filter(|m| *m != me) {
                edges.insert(show(&target));
            }
        };
        // Braces opened so far: Some(name) for an inline `mod name {`, None for any other.
        let (mut scope, mut braces): (Vec<String>, Vec<Option<String>>) = (me.clone(), Vec::new());
        let (mut k, mut cfg_test) = (0, false);
        while k < t.len() {
            let tok = t[k].as_str();
            let next = |n: usize| t.get(k + n).map_or("", String::as_str);
            if tok == "#" && (next(1) == "[" || (next(1) == "!" && next(2) == "[")) {
                let open = if next(1) == "[" { k + 1 } else { k + 2 };
                let end = skip_group(&t, open);
                cfg_test |= t[open + 1..end - 1].concat() == "cfg(test)";
                k = end;
                continue;
            }
            if tok == "pub" {
                k += if next(1) == "(" { skip_group(&t, k + 1) - k } else { 1 };
                continue;
            }
            if tok == "mod" && next(2) == "{" {
                if cfg_test {
                    k = skip_group(&t, k + 2);
                } else {
                    scope.push(t[k + 1].clone());
                    braces.push(Some(t[k + 1].clone()));
                    k += 3;
                }
            } else if tok == "mod" && next(2) == ";" {
                k += 3;
            } else if tok == "use" && (k == 0 || [";", "{", "}", "]", ")", "pub"].contains(&t[k - 1].as_str())) {
                let mut end = k + 1;
                while end < t.len() && t[end] != ";" {
                    end += 1;
                }
                let (mut paths, mut p) = (Vec::new(), 0);
                use_tree(&t[k + 1..end], &mut p, Vec::new(), &mut paths);
                paths.iter().for_each(|path| add(path, &scope));
                k = end + 1;
            } else if ["crate", "super", "self"].contains(&tok) && next(1) == "::" {
                let mut path = vec![t[k].clone()];
                k += 1;
                while next(0) == "::" && next(1).starts_with(|ch: char| ch.is_alphanumeric() || ch == '_') {
                    path.push(t[k + 1].clone());
                    k += 2;
                }
                add(&path, &scope);
            } else {
                if tok == "{" {
                    braces.push(None);
                } else if tok == "}" && braces.pop().flatten().is_some() {
                    scope.pop();
                }
                k += 1;
            }
            cfg_test = false;
        }
    }
    graph
}

/// A cycle in the module graph of the crate under `src`, as module paths (first = last).
fn find_cycle(src: &Path) -> Option<Vec<String>> {
    fn visit(g: &Graph, m: &str, stack: &mut Vec<String>, done: &mut BTreeSet<String>) -> Option<Vec<String>> {
        if let Some(at) = stack.iter().position(|s| s == m) {
            return Some(stack[at..].iter().cloned().chain([m.to_string()]).collect());
        }
        if !done.insert(m.to_string()) {
            return None;
        }
        stack.push(m.to_string());
        for n in g.get(m).into_iter().flatten() {
            if let Some(cycle) = visit(g, n, stack, done) {
                return Some(cycle);
            }
        }
        stack.pop();
        None
    }
    let graph = module_graph(src);
    let edges: usize = graph.values().map(BTreeSet::len).sum();
    assert!(graph.len() > 1 && edges > 0, "{}: found no modules or no module references", src.display());
    let mut done = BTreeSet::new();
    graph.keys().find_map(|m| visit(&graph, m, &mut Vec::new(), &mut done))
}

#[test]
fn no_module_imports_a_module_that_imports_it_back() {
    let cycles: Vec<String> = ["core/src", "grid/src", "simd/src", "prefilter/src", "cli/src"]
        .iter()
        .filter_map(|src| find_cycle(&workspace().join(src)).map(|c| format!("{src}: {}", c.join(" -> "))))
        .collect();
    assert!(cycles.is_empty(), "module import cycles (break each one):\n  {}", cycles.join("\n  "));
}

/// Crate names in `cargo tree -p <package> -e <edges> --prefix none`; panics if cargo fails or
/// prints nothing.
fn cargo_tree(package: &str, edges: &str) -> BTreeSet<String> {
    let args = ["tree", "--offline", "--color", "never", "-p", package, "-e", edges, "--prefix", "none"];
    let out = Command::new(env!("CARGO"))
        .args(args)
        .current_dir(workspace())
        .output()
        .unwrap_or_else(|e| panic!("cannot run `cargo {}`: {e}", args.join(" ")));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && !stdout.trim().is_empty(),
        "`cargo {}` failed ({}) or printed nothing:\n{}",
        args.join(" "),
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let names: BTreeSet<String> = stdout.lines().filter_map(|l| l.split_whitespace().next()).map(String::from).collect();
    assert!(names.contains(package), "`cargo {}` does not list {package} itself:\n{stdout}", args.join(" "));
    names
}

const APPLICATION_CRATES: [&str; 7] = ["clap", "plotters", "exr", "png", "indicatif", "anyhow", "serde_json"];

fn assert_no_application_crates(package: &str) {
    let names = cargo_tree(package, "normal,build,dev");
    let found: Vec<&str> = APPLICATION_CRATES.into_iter().filter(|c| names.contains(*c)).collect();
    assert!(found.is_empty(), "{package} depends (normal, build or dev) on command-line crates {found:?}; keep them in nonexp-cli");
}

#[test]
fn prefilter_does_not_depend_on_command_line_crates() {
    assert_no_application_crates("nonexp-prefilter");
}

#[test]
fn core_depends_on_nothing_but_libm() {
    assert_no_application_crates("nonexp-core");
    let names = cargo_tree("nonexp-core", "normal");
    let extra: Vec<&String> = names.iter().filter(|n| !["nonexp-core", "libm"].contains(&n.as_str())).collect();
    assert!(extra.is_empty(), "nonexp-core's normal dependencies must be libm only; also found {extra:?}");
}

/// Line counts of the `.rs` files under `src`, outside `src/chart/`.
fn line_counts(src: &Path) -> Vec<(String, usize)> {
    let mut files = Vec::new();
    rs_files(src, &mut files);
    files
        .iter()
        .filter(|f| !f.starts_with(src.join("chart")))
        .map(|f| {
            let text = fs::read_to_string(f).unwrap_or_else(|e| panic!("cannot read {}: {e}", f.display()));
            (f.strip_prefix(src).expect("under src").display().to_string(), text.lines().count())
        })
        .collect()
}

#[test]
fn command_line_crate_stays_thin() {
    const LIMIT: usize = 3000;
    let counts = line_counts(&workspace().join("cli/src"));
    let total: usize = counts.iter().map(|c| c.1).sum();
    assert!(counts.iter().any(|c| c.0 == "main.rs"), "cli/src/main.rs not found");
    let table: Vec<String> = counts.iter().map(|(f, n)| format!("{n:6} {f}")).collect();
    assert!(
        total < LIMIT,
        "cli/src (outside chart/) has {total} lines, limit {LIMIT}; move logic into a library crate:\n{}",
        table.join("\n")
    );
}

#[test]
fn core_is_no_std() {
    let lib = workspace().join("core/src/lib.rs");
    let text = fs::read_to_string(&lib).unwrap_or_else(|e| panic!("cannot read {}: {e}", lib.display()));
    assert!(
        text.lines().any(|l| l.trim() == "#![no_std]"),
        "{} must contain the line `#![no_std]`: nonexp-core is a no_std crate",
        lib.display()
    );
}
