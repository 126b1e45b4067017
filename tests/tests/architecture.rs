//! The workspace's architecture rules, checked on every `cargo test` so a regression fails CI:
//! acyclic module graphs, no command-line crates under the libraries, a `libm`-only and
//! `no_std` core, and a thin command-line crate. Std only: sources are lexed, not parsed.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Module (`crate::a::b`) to the modules it references.
type Graph = BTreeMap<String, BTreeSet<String>>;
/// The modules of a crate, as paths below its root (`[]` is the root).
type Modules = BTreeSet<Vec<String>>;

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ is in the workspace").into()
}

fn read(path: &Path) -> String {
    fs::read_to_string(path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
}

/// Every `.rs` file under `dir`, recursively, sorted.
fn rs_files(dir: &Path) -> Vec<PathBuf> {
    let entries =
        fs::read_dir(dir).unwrap_or_else(|e| panic!("cannot read {}: {e}", dir.display()));
    let mut out = Vec::new();
    for path in entries.map(|e| e.expect("directory entry").path()) {
        if path.is_dir() {
            out.extend(rs_files(&path));
        } else if path.extension().is_some_and(|x| x == "rs") {
            out.push(path);
        }
    }
    out.sort();
    out
}

/// lib.rs/main.rs = [], foo.rs = [foo], foo/mod.rs = [foo], foo/bar.rs = [foo, bar].
fn module_of(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).expect("file under src").with_extension("");
    let mut parts: Vec<String> = rel.iter().map(|p| p.to_string_lossy().into_owned()).collect();
    if parts == ["lib"] || parts == ["main"] || parts.last().is_some_and(|p| p == "mod") {
        parts.pop();
    }
    parts
}

fn show(module: &[String]) -> String {
    std::iter::once("crate").chain(module.iter().map(String::as_str)).collect::<Vec<_>>().join("::")
}

fn is_ident(ch: char) -> bool {
    ch.is_alphanumeric() || ch == '_'
}

/// End of the raw string (`r".."`, `r#".."#`, `br#".."#`) starting at `c[i]`, if one does.
fn raw_string_end(c: &[char], i: usize) -> Option<usize> {
    let start = i + [&['r'][..], &['b', 'r']].iter().find(|p| c[i..].starts_with(p))?.len();
    let hashes = c[start..].iter().take_while(|&&ch| ch == '#').count();
    (c.get(start + hashes) == Some(&'"')).then_some(())?;
    let close: Vec<char> = std::iter::once('"').chain(std::iter::repeat_n('#', hashes)).collect();
    Some((start + hashes + 1..c.len()).find(|&j| c[j..].starts_with(&close))? + close.len())
}

/// Tokens of `text` without comments (doc comments included) and string and char literals:
/// identifiers (and numbers), `::`, and single punctuation characters.
fn tokens(text: &str) -> Vec<String> {
    let c: Vec<char> = text.chars().collect();
    let at = |k: usize| c.get(k).copied().unwrap_or('\0');
    let (mut out, mut i) = (Vec::new(), 0);
    while i < c.len() {
        let skip_to =
            |from: usize, stop: &dyn Fn(usize) -> bool| (from..c.len()).find(|&j| stop(j));
        if c[i].is_whitespace() {
            i += 1;
        } else if c[i] == '/' && at(i + 1) == '/' {
            i = skip_to(i, &|j| c[j] == '\n').unwrap_or(c.len());
        } else if c[i] == '/' && at(i + 1) == '*' {
            let mut depth = 0;
            while i < c.len() {
                let step = [at(i), at(i + 1)];
                depth += i32::from(step == ['/', '*']) - i32::from(step == ['*', '/']);
                i += if step == ['/', '*'] || step == ['*', '/'] { 2 } else { 1 };
                if depth == 0 {
                    break;
                }
            }
        } else if let Some(end) = raw_string_end(&c, i).filter(|_| i == 0 || !is_ident(c[i - 1])) {
            i = end;
        } else if c[i] == '"' {
            let mut j = i + 1;
            while j < c.len() && c[j] != '"' {
                j += if c[j] == '\\' { 2 } else { 1 };
            }
            i = j + 1;
        } else if c[i] == '\'' && (at(i + 1) == '\\' || at(i + 2) == '\'') {
            // A char literal ('x', '\'', '\u{..}'); a lifetime 'a is punctuation and identifier.
            let from = if at(i + 1) == '\\' { i + 3 } else { i + 2 };
            i = skip_to(from, &|j| c[j] == '\'').map_or(c.len(), |j| j + 1);
        } else if is_ident(c[i]) {
            let end = skip_to(i, &|j| !is_ident(c[j])).unwrap_or(c.len());
            out.push(c[i..end].iter().collect());
            i = end;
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

/// Index just past the bracket that closes the one at `t[open]`.
fn skip_group(t: &[String], open: usize) -> usize {
    let close = match t[open].as_str() {
        "[" => "]",
        "(" => ")",
        _ => "}",
    };
    let mut depth = 0;
    for (k, tok) in t.iter().enumerate().skip(open) {
        depth += i32::from(*tok == t[open]) - i32::from(tok == close);
        if depth == 0 {
            return k + 1;
        }
    }
    t.len()
}

/// Expands the `use` tree at `t[*k]` (`a::b::{c, d::{e as f, *}}`) into full paths.
fn use_tree(t: &[String], k: &mut usize, mut prefix: Vec<String>, out: &mut Vec<Vec<String>>) {
    while let Some(tok) = t.get(*k) {
        *k += 1;
        match tok.as_str() {
            "::" => {}
            "*" => break,
            "{" => {
                while t.get(*k).is_some_and(|x| x != "}") {
                    use_tree(t, k, prefix.clone(), out);
                    *k += usize::from(t.get(*k).is_some_and(|x| x == ","));
                }
                *k += 1;
                return;
            }
            s if s.starts_with(is_ident) => {
                prefix.push(s.to_string());
                if t.get(*k).is_some_and(|x| x == "::") {
                    continue;
                }
                *k += if t.get(*k).is_some_and(|x| x == "as") { 2 } else { 0 };
                break;
            }
            _ => return,
        }
    }
    out.push(prefix);
}

/// The deepest module in `modules` that `path`, written in module `current`, names, if the path
/// is intra-crate (starts with `crate`, `super` or `self`).
fn resolve(path: &[String], current: &[String], mods: &Modules) -> Option<Vec<String>> {
    let mut full = match path.first()?.as_str() {
        "crate" => Vec::new(),
        "self" | "super" => current.to_vec(),
        _ => return None,
    };
    for seg in &path[usize::from(path[0] == "crate")..] {
        match seg.as_str() {
            "super" => drop(full.pop()),
            "self" => {}
            _ => full.push(seg.clone()),
        }
    }
    (0..=full.len()).rev().map(|n| full[..n].to_vec()).find(|m| mods.contains(m))
}

/// The sources of the crate under `src`: each file's module path and text.
fn crate_sources(src: &Path) -> Vec<(Vec<String>, String)> {
    rs_files(src).iter().map(|f| (module_of(src, f), read(f))).collect()
}

/// The path that starts at `t[k]` (`crate`, `super` or `self`), and the index past it.
fn path_at(t: &[String], mut k: usize) -> (Vec<String>, usize) {
    let mut path = vec![t[k].clone()];
    k += 1;
    while t.get(k).is_some_and(|x| x == "::")
        && t.get(k + 1).is_some_and(|x| x.starts_with(is_ident))
    {
        path.push(t[k + 1].clone());
        k += 2;
    }
    (path, k)
}

/// The intra-crate paths (`crate::`, `super::`, `self::`) among `t`: those inside an attribute,
/// such as clap's `#[arg(value_parser = crate::a::parse)]`, are references like any other.
fn inline_paths(t: &[String]) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    let mut k = 0;
    while k < t.len() {
        if ["crate", "super", "self"].contains(&t[k].as_str())
            && t.get(k + 1).is_some_and(|x| x == "::")
        {
            let (path, end) = path_at(t, k);
            out.push(path);
            k = end;
        } else {
            k += 1;
        }
    }
    out
}

/// Whether the attribute whose tokens (inside the brackets) are `inner` sets a module's file
/// (`#[path = ..]`, also under `cfg_attr`): a file the scan would file under another module.
fn sets_module_path(inner: &[String]) -> bool {
    let direct =
        inner.first().is_some_and(|x| x == "path") && inner.get(1).is_some_and(|x| x == "=");
    let under_cfg_attr = inner.first().is_some_and(|x| x == "cfg_attr")
        && inner
            .windows(3)
            .any(|w| [",", "path", "="] == [&w[0], &w[1], &w[2]].map(String::as_str));
    direct || under_cfg_attr
}

/// What the module scan of a crate found: the module graph, and the `#[path]` attributes that
/// would put a file under a module other than the one its place says.
#[derive(Default)]
struct Scan {
    graph: Graph,
    path_attributes: Vec<String>,
}

/// The module graph of a crate's `sources`: an edge for each intra-crate `use` and inline
/// `crate::`/`super::`/`self::` path, attributes included, except in `#[cfg(test)] mod .. { .. }`
/// blocks; `mod x;` declarations and references to a module's own items are no edges.
fn module_graph(sources: &[(Vec<String>, String)]) -> Scan {
    let mods: Modules = sources.iter().map(|(m, _)| m.clone()).collect();
    let mut scan = Scan::default();
    for (me, text) in sources {
        let t = tokens(text);
        let edges = scan.graph.entry(show(me)).or_default();
        let mut add = |path: &[String], scope: &[String]| {
            if let Some(target) = resolve(path, scope, &mods).filter(|m| m != me) {
                edges.insert(show(&target));
            }
        };
        // `scope` is `me` plus the inline modules open; `braces` says which braces open one.
        let (mut scope, mut braces, mut k, mut cfg_test) = (me.clone(), Vec::new(), 0, false);
        let at = |n: usize| t.get(n).map_or("", String::as_str);
        while k < t.len() {
            let tok = at(k);
            if tok == "#" && (at(k + 1) == "[" || (at(k + 1) == "!" && at(k + 2) == "[")) {
                let open = if at(k + 1) == "[" { k + 1 } else { k + 2 };
                k = skip_group(&t, open);
                let inner = &t[open + 1..k.saturating_sub(1).max(open + 1)];
                inline_paths(inner).iter().for_each(|path| add(path, &scope));
                if sets_module_path(inner) {
                    scan.path_attributes.push(format!("{}: #[{}]", show(me), inner.concat()));
                }
                cfg_test |= inner.concat() == "cfg(test)";
                continue; // further attributes and `pub` keep `cfg_test` for the item.
            } else if tok == "pub" {
                k = if at(k + 1) == "(" { skip_group(&t, k + 1) } else { k + 1 };
                continue;
            } else if tok == "mod" && at(k + 2) == "{" && cfg_test {
                k = skip_group(&t, k + 2);
            } else if tok == "mod" && at(k + 2) == "{" {
                scope.push(t[k + 1].clone());
                braces.push(true);
                k += 3;
            } else if tok == "mod" && at(k + 2) == ";" {
                k += 3;
            } else if tok == "use"
                && (k == 0 || [";", "{", "}", "]", ")", "pub"].contains(&at(k - 1)))
            {
                let end = (k..t.len()).find(|&j| t[j] == ";").unwrap_or(t.len());
                let mut paths = Vec::new();
                use_tree(&t[k + 1..end], &mut 0, Vec::new(), &mut paths);
                paths.iter().for_each(|path| add(path, &scope));
                k = end + 1;
            } else if ["crate", "super", "self"].contains(&tok) && at(k + 1) == "::" {
                let (path, end) = path_at(&t, k);
                add(&path, &scope);
                k = end;
            } else {
                if tok == "{" {
                    braces.push(false);
                } else if tok == "}" && braces.pop() == Some(true) {
                    scope.pop();
                }
                k += 1;
            }
            cfg_test = false;
        }
    }
    scan
}

/// A cycle in `graph`, as module paths (first = last).
fn find_cycle(graph: &Graph) -> Option<Vec<String>> {
    fn visit(
        g: &Graph,
        m: &str,
        path: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(at) = path.iter().position(|s| s == m) {
            return Some(path[at..].iter().cloned().chain([m.to_string()]).collect());
        }
        if !done.insert(m.to_string()) {
            return None;
        }
        path.push(m.to_string());
        let cycle = g.get(m).into_iter().flatten().find_map(|n| visit(g, n, path, done));
        path.pop();
        cycle
    }
    let mut done = BTreeSet::new();
    graph.keys().find_map(|m| visit(graph, m, &mut Vec::new(), &mut done))
}

/// What breaks the module rules in a crate's `sources`: an import cycle, and `#[path]`
/// attributes (which move a module's file out of the scan's sight).
fn module_problems(sources: &[(Vec<String>, String)]) -> Vec<String> {
    let scan = module_graph(sources);
    let cycle = find_cycle(&scan.graph).map(|c| format!("import cycle {}", c.join(" -> ")));
    cycle.into_iter().chain(scan.path_attributes).collect()
}

/// Synthetic crates for the checker itself: `(module, source)` pairs.
fn synthetic(files: &[(&str, &str)]) -> Vec<(Vec<String>, String)> {
    let module = |m: &str| m.split("::").filter(|s| !s.is_empty()).map(String::from).collect();
    files.iter().map(|(m, text)| (module(m), text.to_string())).collect()
}

#[test]
fn import_cycles_behind_attributes_are_found() {
    let b = ("b", "use crate::a::A;\npub fn parse(_: &str) -> Result<u8, String> { Ok(1) }\n");
    let hidden = [
        // clap's derive: the path sits inside the attribute's arguments.
        "pub struct A {\n    #[arg(long, value_parser = crate::b::parse)]\n    pub x: u8,\n}\n",
        "#[cfg(feature = \"x\")]\nuse crate::b::parse;\npub struct A;\n",
        "#[cfg(feature = \"x\")]\n#[allow(unused)]\npub(crate) use super::b;\npub struct A;\n",
        "#[doc = \"]\"]\n#[cfg_attr(test, derive(crate::b::Derive))]\npub struct A;\n",
        "#![allow(dead_code)]\npub struct A;\nfn f() -> u8 { crate::b::parse(\"\").unwrap_or(0) }\n",
    ];
    for a in hidden {
        let problems = module_problems(&synthetic(&[("", "mod a;\nmod b;\n"), ("a", a), b]));
        assert_eq!(problems, ["import cycle crate::a -> crate::b -> crate::a"], "a.rs:\n{a}");
    }
}

#[test]
fn attributes_without_a_cycle_pass_and_path_attributes_are_named() {
    let a = "#[derive(Debug)]\npub struct A {\n    #[arg(long, value_parser = crate::b::parse)]\n    pub x: u8,\n}\n#[cfg(test)]\nmod tests {\n    use crate::b;\n}\n";
    let b = "pub fn parse(_: &str) -> Result<u8, String> { Ok(1) }\n#[cfg(test)]\nmod tests {\n    use crate::a::A;\n}\n";
    let sources = synthetic(&[("", "mod a;\nmod b;\n"), ("a", a), ("b", b)]);
    assert_eq!(module_problems(&sources), Vec::<String>::new());
    let scan = module_graph(&sources);
    assert_eq!(scan.graph["crate::a"], BTreeSet::from(["crate::b".to_string()]));

    let moved =
        synthetic(&[("", "#[path = \"elsewhere.rs\"]\nmod a;\n"), ("a", "pub struct A;\n")]);
    assert_eq!(module_problems(&moved), ["crate: #[path=]"]);
    let moved = synthetic(&[("", "#[cfg_attr(unix, path = \"u.rs\")]\nmod a;\n"), ("a", "")]);
    assert_eq!(module_problems(&moved).len(), 1);
}

#[test]
fn no_module_imports_a_module_that_imports_it_back() {
    let cycles: Vec<String> = [
        "core/src",
        "grid/src",
        "simd/src",
        "mesh/src",
        "prefilter/src",
        "render/src",
        "measure/src",
        "cli/src",
    ]
    .iter()
    .flat_map(|src| {
        let sources = crate_sources(&workspace().join(src));
        let scan = module_graph(&sources);
        let edges: usize = scan.graph.values().map(BTreeSet::len).sum();
        assert!(scan.graph.len() > 1 && edges > 0, "{src}: no modules or no references found");
        module_problems(&sources).into_iter().map(move |p| format!("{src}: {p}"))
    })
    .collect();
    assert!(cycles.is_empty(), "module rules broken (fix each one):\n  {}", cycles.join("\n  "));
}

/// Stdout of `cargo <args>` run offline in the workspace root; panics if cargo cannot be run,
/// fails, or prints nothing, so the dependency rules never pass vacuously.
fn cargo(args: &[&str]) -> String {
    let args: Vec<&str> = args.iter().copied().chain(["--offline", "--color", "never"]).collect();
    let shown = format!("cargo {}", args.join(" "));
    let out = Command::new(env!("CARGO"))
        .args(&args)
        .current_dir(workspace())
        .output()
        .unwrap_or_else(|e| panic!("cannot run `{shown}`: {e}"));
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr);
    let ok = out.status.success() && !stdout.trim().is_empty();
    assert!(ok, "`{shown}` failed ({}) or printed nothing:\n{stderr}", out.status);
    stdout
}

/// Crate names listed by `cargo tree -p <package> -e <edges> --prefix none`.
fn cargo_tree(package: &str, edges: &str) -> BTreeSet<String> {
    let stdout = cargo(&["tree", "-p", package, "-e", edges, "--prefix", "none"]);
    let names: BTreeSet<String> =
        stdout.lines().filter_map(|l| l.split_whitespace().next()).map(String::from).collect();
    assert!(names.contains(package), "`cargo tree -p {package}` omits {package}:\n{stdout}");
    names
}

const APPLICATION_CRATES: [&str; 7] =
    ["clap", "plotters", "exr", "png", "indicatif", "anyhow", "serde_json"];

/// `(crate, feature)` for each `crate feature "name"` line of a `cargo tree -e features` listing.
fn enabled_features(tree: &str) -> BTreeSet<(String, String)> {
    tree.lines()
        .filter_map(|l| {
            let (krate, rest) = l.split_once(" feature \"")?;
            Some((krate.trim().to_string(), rest.split('"').next()?.to_string()))
        })
        .collect()
}

/// The workspace features that hold test inputs only; the shipped binary must build without them.
const TEST_ONLY_FEATURES: &[&str] = &["fixtures"];

/// The test-only features of workspace crates among `features`.
fn test_only(features: &BTreeSet<(String, String)>) -> Vec<String> {
    features
        .iter()
        .filter(|(c, f)| c.starts_with("nonexp-") && TEST_ONLY_FEATURES.contains(&f.as_str()))
        .map(|(c, f)| format!("{c}/{f}"))
        .collect()
}

#[test]
fn test_only_features_are_read_from_a_feature_tree() {
    let tree = "nonexp-cli v0.1.0 (/w/cli)\nnonexp-grid feature \"default\"\nnonexp-simd feature \"fixtures\" (*)\nserde feature \"fixtures\"\n";
    assert_eq!(test_only(&enabled_features(tree)), ["nonexp-simd/fixtures"]);
}

#[test]
fn the_binary_is_built_without_test_only_features() {
    let tree = cargo(&["tree", "-p", "nonexp-cli", "-e", "normal,features", "--prefix", "none"]);
    let features = enabled_features(&tree);
    for lib in ["nonexp-grid", "nonexp-simd", "nonexp-measure"] {
        assert!(features.iter().any(|(c, _)| c == lib), "the feature tree omits {lib}:\n{tree}");
    }
    let found = test_only(&features);
    assert!(
        found.is_empty(),
        "the normal build of nonexp-cli enables {found:?}: test inputs ship in the binary; keep \
         them to [dev-dependencies] or move what the product needs to a public module"
    );
}

/// Asserts that `package` depends on no application crate except those in `decoders`.
fn assert_no_application_crates(package: &str, decoders: &[&str]) {
    let names = cargo_tree(package, "normal,build,dev");
    let found: Vec<&str> = APPLICATION_CRATES
        .into_iter()
        .filter(|c| names.contains(*c) && !decoders.contains(c))
        .collect();
    // How each one gets in: the inverted tree from the offending crate up to `package`.
    let edges = "normal,build,dev";
    let how: Vec<String> =
        found.iter().map(|c| cargo(&["tree", "-p", package, "-e", edges, "-i", c])).collect();
    assert!(
        found.is_empty(),
        "{package} depends (normal, build or dev, directly or not) on the command-line crates \
         {found:?}; keep them in the cli crate. They come in through:\n{}",
        how.concat()
    );
}

#[test]
fn the_renderer_needs_meshes_not_the_prefilter() {
    // A renderer that embeds the triangle reference gets the mesh crate, not the voxelizer
    // and the fit.
    let names = cargo_tree("nonexp-render", "normal");
    assert!(names.contains("nonexp-mesh"), "nonexp-render should use nonexp-mesh: {names:?}");
    assert!(
        !names.contains("nonexp-prefilter"),
        "nonexp-render depends on nonexp-prefilter (normal edges); take meshes from nonexp-mesh"
    );
}

#[test]
fn mesh_does_not_depend_on_command_line_crates() {
    assert_no_application_crates("nonexp-mesh", &["png", "serde_json"]);
}

#[test]
fn prefilter_does_not_depend_on_command_line_crates() {
    // `png` and `serde_json` are also the decoders under `image` (PNG textures) and `gltf`
    // (glTF's JSON), which the mesh loaders need: allowed as those, not as output writers.
    assert_no_application_crates("nonexp-prefilter", &["png", "serde_json"]);
}

#[test]
fn core_depends_on_nothing_but_libm() {
    let names = cargo_tree("nonexp-core", "normal");
    let extra: Vec<&String> =
        names.iter().filter(|n| *n != "nonexp-core" && *n != "libm").collect();
    assert!(extra.is_empty(), "nonexp-core's normal dependencies must be libm only, not {extra:?}");
}

/// Lines of code in Rust source: not blank, not comments, not the text of a multi-line string
/// constant (the long `--help` texts, which are documentation the house rules ask for, not
/// logic a library should hold).
fn code_lines(text: &str) -> usize {
    let mut in_text = false;
    let mut count = 0;
    for line in text.lines() {
        let t = line.trim();
        if in_text {
            in_text = !t.ends_with("\";") || t.ends_with("\\\";");
            continue;
        }
        let opens_text = (t.starts_with("pub const ") || t.starts_with("const "))
            && t.contains(": &str = \"")
            && !t.ends_with("\";");
        if opens_text {
            in_text = true;
            continue;
        }
        if !t.is_empty() && !t.starts_with("//") {
            count += 1;
        }
    }
    count
}

#[test]
fn code_lines_skip_help_texts_comments_and_blanks() {
    let text = "//! doc\n\nfn a() {}\npub const H: &str = \"\\\nlong\\\nhelp\";\nconst B: &str = \"x\";\n  // c\nlet x = 1;\n";
    // `fn a() {}`, the one-line constant `B` and `let x = 1;`.
    assert_eq!(code_lines(text), 3);
}

#[test]
fn command_line_crate_stays_thin() {
    const LIMIT: usize = 2960;
    let src = workspace().join("cli/src");
    let files = rs_files(&src).into_iter().filter(|f| !f.starts_with(src.join("chart")));
    let counts: Vec<(String, usize)> = files
        .map(|f| {
            (f.strip_prefix(&src).expect("under src").display().to_string(), code_lines(&read(&f)))
        })
        .collect();
    assert!(counts.iter().any(|c| c.0 == "main.rs"), "cli/src/main.rs not found");
    let total: usize = counts.iter().map(|c| c.1).sum();
    let table: Vec<String> = counts.iter().map(|(f, n)| format!("{n:6} {f}")).collect();
    assert!(
        total < LIMIT,
        "cli/src outside chart/ has {total} lines of code, limit {LIMIT}; move logic to a \
         library:\n{}",
        table.join("\n")
    );
}

#[test]
fn core_is_no_std() {
    let lib = workspace().join("core/src/lib.rs");
    assert!(
        read(&lib).lines().any(|l| l.trim() == "#![no_std]"),
        "{} must keep the line `#![no_std]`: nonexp-core is a no_std crate",
        lib.display()
    );
}

/// `1.89` as `(1, 89, 0)`.
fn version(text: &str) -> (u32, u32, u32) {
    let mut parts = text.split('.').map(|p| p.parse::<u32>().unwrap_or(0));
    (parts.next().unwrap_or(0), parts.next().unwrap_or(0), parts.next().unwrap_or(0))
}

/// The target triple of the toolchain running the tests, from the `rustc` beside `cargo`.
fn host() -> String {
    let rustc = std::path::Path::new(env!("CARGO")).with_file_name("rustc");
    let out = Command::new(&rustc)
        .arg("-vV")
        .output()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", rustc.display()));
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    text.lines()
        .find_map(|l| l.strip_prefix("host: "))
        .map(str::to_string)
        .unwrap_or_else(|| panic!("`rustc -vV` printed no host line:\n{text}"))
}

/// The workspace's `rust-version` is the real minimum toolchain: the newest `rust-version`
/// that any locked dependency of the host platform declares (clippy's `incompatible_msrv`
/// lint, denied in CI, keeps the project's own code within it). Dependencies of other
/// platforms are left out because offline cargo has no sources for them unless something
/// downloaded them before.
#[test]
fn rust_version_is_the_newest_a_dependency_needs() {
    let manifest = std::fs::read_to_string(workspace().join("Cargo.toml")).expect("Cargo.toml");
    let declared = manifest
        .lines()
        .find_map(|l| l.trim().strip_prefix("rust-version = \""))
        .and_then(|rest| rest.strip_suffix('"'))
        .expect("a rust-version line in the workspace Cargo.toml");
    let metadata = cargo(&["metadata", "--format-version", "1", "--filter-platform", &host()]);
    // Every `"rust_version":"X"` of the packages, named by the package `"id"` before it (only
    // packages have ids); no JSON parser needed for that.
    let mut needed: Vec<((u32, u32, u32), String)> = Vec::new();
    let mut rest = metadata.as_str();
    while let Some(at) = rest.find("\"rust_version\":\"") {
        let before = &rest[..at];
        let name =
            before.rsplit("\"id\":\"").next().and_then(|n| n.split('"').next()).unwrap_or("?");
        let after = &rest[at + "\"rust_version\":\"".len()..];
        let v = after.split('"').next().unwrap_or("");
        needed.push((version(v), name.to_string()));
        rest = after;
    }
    needed.sort();
    let newest = needed.last().expect("cargo metadata lists packages with a rust_version");
    assert!(needed.len() > 20, "only {} packages with a rust_version: {needed:?}", needed.len());
    assert_eq!(
        version(declared),
        newest.0,
        "workspace rust-version {declared}, but {} needs {:?}",
        newest.1,
        newest.0
    );
}

/// The crates from the bottom up: a crate may use crates of lower layers only (normal, dev and
/// build dependencies alike), so the layering reads one way and an embedder who takes a crate
/// takes nothing above it.
const LAYERS: [&[&str]; 7] = [
    &["core"],
    &["grid"],
    &["simd", "mesh"],
    &["prefilter", "render", "capi"],
    &["measure"],
    &["cli"],
    &["python", "tests"],
];

/// The `nonexp-*` crates a manifest's `[dependencies]`, `[dev-dependencies]` and
/// `[build-dependencies]` name, without the prefix.
fn nonexp_dependencies(manifest: &str) -> Vec<String> {
    let mut in_deps = false;
    let mut found = Vec::new();
    for line in manifest.lines().map(str::trim) {
        if line.starts_with('[') {
            in_deps =
                matches!(line, "[dependencies]" | "[dev-dependencies]" | "[build-dependencies]");
        } else if in_deps {
            let key = line.split(['=', '.', ' ']).next().unwrap_or("");
            if let Some(name) = key.strip_prefix("nonexp-") {
                found.push(name.to_string());
            }
        }
    }
    found
}

/// Every use of a crate at the same layer or above, as `crate -> dependency` lines.
fn layering_problems(manifests: &[(&str, String)]) -> Vec<String> {
    let layer = |name: &str| LAYERS.iter().position(|l| l.contains(&name));
    let mut problems = Vec::new();
    for (name, manifest) in manifests {
        let Some(own) = layer(name) else {
            problems.push(format!("{name} is in no layer of LAYERS"));
            continue;
        };
        for dep in nonexp_dependencies(manifest) {
            match layer(&dep) {
                Some(l) if l < own => {}
                Some(l) => problems.push(format!("{name} (layer {own}) -> {dep} (layer {l})")),
                None => problems.push(format!("{name} -> {dep}, which is in no layer")),
            }
        }
    }
    problems
}

#[test]
fn a_dependency_on_a_crate_above_is_caught() {
    let manifests = [
        ("grid", "[dependencies]\nnonexp-core.workspace = true\n".to_string()),
        ("simd", "[dev-dependencies]\nnonexp-render = { path = \"../render\" }\n".to_string()),
        ("mesh", "[dependencies]\nnonexp-simd.workspace = true\n".to_string()),
        ("newcomer", "[dependencies]\n".to_string()),
    ];
    assert_eq!(
        layering_problems(&manifests),
        [
            "simd (layer 2) -> render (layer 3)",
            "mesh (layer 2) -> simd (layer 2)",
            "newcomer is in no layer of LAYERS"
        ]
    );
}

#[test]
fn crates_use_only_crates_below_them() {
    let members = read(&workspace().join("Cargo.toml"));
    let listed = members
        .lines()
        .find_map(|l| l.strip_prefix("members = "))
        .expect("the workspace's members line");
    let mut names: Vec<String> = listed.split('"').skip(1).step_by(2).map(String::from).collect();
    names.push("python".into());
    assert!(names.len() >= 10, "too few crates read from the workspace: {names:?}");
    let manifests: Vec<(&str, String)> =
        names.iter().map(|n| (n.as_str(), read(&workspace().join(n).join("Cargo.toml")))).collect();
    let problems = layering_problems(&manifests);
    assert!(problems.is_empty(), "dependencies that do not point down:\n{}", problems.join("\n"));
}
