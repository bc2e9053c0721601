//! The code's structure as docs/design.md §1 states it: the import graph between source
//! files has no cycle, every module imports only modules listed above it in §1.2, the
//! modules below the file formats name none of them, the two renderers never import
//! each other, and every `docs/design.md §N` a comment cites exists.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use crate::util::repo;

/// Every `.rs` file under `dir`.
fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(rust_files(&p));
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
    out.sort();
    out
}

/// The module path of a file under `src/` (`src/a/b.rs` and `src/a/b/mod.rs` are `a::b`;
/// `src/lib.rs` is the crate root, empty).
fn module_of(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).unwrap().with_extension("");
    let mut parts: Vec<String> = rel.iter().map(|c| c.to_string_lossy().into_owned()).collect();
    if parts.last().is_some_and(|l| l == "mod" || l == "lib") {
        parts.pop();
    }
    parts
}

/// The file that defines the longest prefix of module path `path` that is a file.
fn file_of(src: &Path, path: &[String]) -> Option<PathBuf> {
    for n in (1..=path.len()).rev() {
        let dir: PathBuf = path[..n].iter().collect();
        for cand in [src.join(&dir).with_extension("rs"), src.join(&dir).join("mod.rs")] {
            if cand.is_file() {
                return Some(cand);
            }
        }
    }
    None
}

/// The code of a file without comments and without its `#[cfg(test)]` module.
fn code(text: &str) -> String {
    let text = text.split("#[cfg(test)]\nmod tests").next().unwrap_or("");
    text.lines()
        .map(|l| match l.find("//") {
            Some(i) => &l[..i],
            None => l,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The module paths `file` imports: every `crate::...` and `super::...` path, with
/// `use` groups `{a, b::c}` expanded one level.
fn imported_paths(file_module: &[String], text: &str) -> Vec<Vec<String>> {
    let text = code(text);
    let mut out = Vec::new();
    let bytes = text.as_bytes();
    let is_ident = |c: u8| c.is_ascii_alphanumeric() || c == b'_';
    let mut i = 0;
    while i < bytes.len() {
        if !text.is_char_boundary(i) {
            i += 1;
            continue;
        }
        let rest = &text[i..];
        let root = if rest.starts_with("crate::") {
            Some(("crate::".len(), Vec::new()))
        } else if rest.starts_with("super::") {
            let mut parent = file_module.to_vec();
            parent.pop();
            Some(("super::".len(), parent))
        } else {
            None
        };
        let boundary = i == 0 || !is_ident(bytes[i - 1]);
        let Some((skip, mut base)) = root.filter(|_| boundary) else {
            i += 1;
            continue;
        };
        let mut j = i + skip;
        loop {
            let start = j;
            while j < bytes.len() && is_ident(bytes[j]) {
                j += 1;
            }
            if j > start {
                base.push(text[start..j].to_string());
            }
            if text[j..].starts_with("::{") {
                let end = j + text[j..].find('}').unwrap_or(text.len() - j);
                for item in text[j + 3..end].split(',') {
                    let mut p = base.clone();
                    p.extend(
                        item.trim()
                            .split("::")
                            .map(|s| s.trim().to_string())
                            .filter(|s| !s.is_empty() && s != "self" && s != "*" && !s.contains('{')),
                    );
                    out.push(p);
                }
                j = end;
                break;
            } else if text[j..].starts_with("::") {
                j += 2;
            } else {
                out.push(base.clone());
                break;
            }
        }
        i = j.max(i + 1);
    }
    out
}

/// Edges file -> file over `src/`.
fn file_graph() -> (PathBuf, BTreeMap<PathBuf, BTreeSet<PathBuf>>) {
    let src = repo().join("src");
    let mut graph = BTreeMap::new();
    for f in rust_files(&src) {
        if f.starts_with(src.join("bin")) {
            continue;
        }
        let module = module_of(&src, &f);
        let text = std::fs::read_to_string(&f).unwrap();
        let mut to = BTreeSet::new();
        for p in imported_paths(&module, &text) {
            if let Some(target) = file_of(&src, &p) {
                if target != f {
                    to.insert(target);
                }
            }
        }
        graph.insert(f, to);
    }
    (src, graph)
}

/// A cycle in `graph`, if there is one.
fn find_cycle<T: Ord + Clone>(graph: &BTreeMap<T, BTreeSet<T>>) -> Option<Vec<T>> {
    fn visit<T: Ord + Clone>(
        n: &T,
        graph: &BTreeMap<T, BTreeSet<T>>,
        state: &mut BTreeMap<T, u8>,
        stack: &mut Vec<T>,
    ) -> Option<Vec<T>> {
        match state.get(n) {
            Some(2) => return None,
            Some(1) => {
                let at = stack.iter().position(|s| s == n).unwrap();
                let mut c = stack[at..].to_vec();
                c.push(n.clone());
                return Some(c);
            }
            _ => {}
        }
        state.insert(n.clone(), 1);
        stack.push(n.clone());
        for m in graph.get(n).into_iter().flatten() {
            if let Some(c) = visit(m, graph, state, stack) {
                return Some(c);
            }
        }
        stack.pop();
        state.insert(n.clone(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for n in graph.keys() {
        if let Some(c) = visit(n, graph, &mut state, &mut Vec::new()) {
            return Some(c);
        }
    }
    None
}

#[test]
fn the_import_graph_between_source_files_has_no_cycle() {
    let (src, graph) = file_graph();
    assert!(graph.len() > 40, "found only {} source files", graph.len());
    if let Some(c) = find_cycle(&graph) {
        let names: Vec<String> = c
            .iter()
            .map(|p| p.strip_prefix(&src).unwrap().display().to_string())
            .collect();
        panic!("import cycle: {}", names.join(" -> "));
    }
}

/// Edges between the top-level modules of `src/` (the crate root left out).
fn module_graph() -> BTreeMap<String, BTreeSet<String>> {
    let (src, graph) = file_graph();
    let top = |p: &Path| module_of(&src, p).first().cloned().unwrap_or_default();
    let mut modules: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (from, tos) in &graph {
        let entry = modules.entry(top(from)).or_default();
        for to in tos {
            if top(to) != top(from) && !top(to).is_empty() {
                entry.insert(top(to));
            }
        }
    }
    modules.remove("");
    modules
}

#[test]
fn top_level_modules_form_a_one_way_graph_and_the_renderers_never_meet() {
    let modules = module_graph();
    if let Some(c) = find_cycle(&modules) {
        panic!("module cycle: {}", c.join(" -> "));
    }
    for (a, b) in [("cpu", "gpu"), ("gpu", "cpu")] {
        assert!(!modules[a].contains(b), "{a} imports {b}");
    }
    for shared in ["image", "shade"] {
        for renderer in ["cpu", "gpu"] {
            assert!(
                !modules[shared].contains(renderer),
                "{shared} (shared by both renderers) imports {renderer}"
            );
        }
    }
    // the binary only dispatches: it never reaches into a renderer
    let bin = std::fs::read_to_string(repo().join("src/bin/drape.rs")).unwrap();
    for inner in ["drape::cpu::", "drape::gpu::", "Tracer::new"] {
        assert!(!code(&bin).contains(inner), "src/bin/drape.rs uses {inner}");
    }
}

/// The top-level modules in the order docs/design.md §1.2 lists them: the first fenced
/// block after its heading, a module name at the start of each entry's first line.
fn documented_order() -> Vec<String> {
    let design = std::fs::read_to_string(repo().join("docs/design.md")).unwrap();
    let section = design
        .split("### 1.2 ")
        .nth(1)
        .expect("docs/design.md has §1.2, the module list");
    let block = section
        .split("```")
        .nth(1)
        .expect("§1.2 has the list in a fenced block");
    block
        .lines()
        .filter(|l| l.starts_with(|c: char| c.is_ascii_lowercase()))
        .map(|l| l.split_whitespace().next().unwrap().trim_end_matches('/').to_string())
        .collect()
}

#[test]
fn every_module_imports_only_modules_the_design_lists_above_it() {
    let order = documented_order();
    let modules = module_graph();
    let listed: BTreeSet<&String> = order.iter().collect();
    assert_eq!(listed.len(), order.len(), "a module is listed twice: {order:?}");
    for m in modules.keys() {
        assert!(listed.contains(m), "src/{m} is not in docs/design.md §1.2");
    }
    for m in &order {
        assert!(
            modules.contains_key(m),
            "docs/design.md §1.2 lists {m}, which src/ does not have"
        );
    }
    let at = |m: &str| order.iter().position(|o| o == m).unwrap();
    let mut against = Vec::new();
    for (from, tos) in &modules {
        for to in tos {
            if at(to) > at(from) {
                against.push(format!("{from} imports {to}, listed below it"));
            }
        }
    }
    assert!(
        against.is_empty(),
        "imports against the order of docs/design.md §1.2:\n{}",
        against.join("\n")
    );
}

/// The modules below the file formats never name them: the shading, the renderers, the
/// perturbation and the terrain kernels take domain types, not the scene file's tables,
/// the command line's or serde's and clap's.
#[test]
fn the_domain_modules_import_no_file_format() {
    let src = repo().join("src");
    for m in [
        "shade",
        "render.rs",
        "terrain",
        "gpu",
        "perturb",
        "cpu",
        "image.rs",
        "spots.rs",
        "data.rs",
    ] {
        let path = src.join(m);
        let files = if path.is_dir() { rust_files(&path) } else { vec![path] };
        for f in files {
            let text = code(&std::fs::read_to_string(&f).unwrap());
            for name in ["crate::scene", "crate::cli", "crate::settings", "serde", "clap", "toml"] {
                assert!(
                    !text.contains(name),
                    "{} uses {name}",
                    f.strip_prefix(&src).unwrap().display()
                );
            }
        }
    }
}

/// The viewer (winit, egui) and the charts (plotters) are features: a build without the
/// default features, and the Python package, link neither.
#[test]
fn the_headless_build_and_the_python_package_link_no_viewer_and_no_charts() {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    for args in [
        vec![
            "tree",
            "-p",
            "drape",
            "--no-default-features",
            "-e",
            "normal",
            "--prefix",
            "none",
        ],
        vec!["tree", "-p", "drape-python", "-e", "normal", "--prefix", "none"],
        vec!["tree", "-p", "drape", "-e", "normal", "--prefix", "none"],
    ] {
        let o = std::process::Command::new(&cargo)
            .args(&args)
            .arg("--offline")
            .current_dir(repo())
            .output()
            .expect("runs cargo tree");
        assert!(
            o.status.success(),
            "cargo {args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let tree = String::from_utf8_lossy(&o.stdout);
        let has = |name: &str| tree.lines().any(|l| l.starts_with(&format!("{name} v")));
        let headless = args.contains(&"--no-default-features") || args.contains(&"drape-python");
        for name in ["winit", "egui", "egui-wgpu", "egui-winit", "plotters"] {
            assert_eq!(has(name), !headless, "cargo {args:?}: {name}");
        }
        // no C compiler needed for any build: no -sys crate that compiles C
        assert!(!has("zstd-sys"), "cargo {args:?}: zstd-sys");
    }
}

/// docs/scene.md is the scene file's reference: every key the file format has
/// (`src/scene/spec.rs`) and every colour map is in it.
#[test]
fn every_scene_key_and_colour_map_is_in_docs_scene_md() {
    let doc = std::fs::read_to_string(repo().join("docs/scene.md")).unwrap();
    let spec = code(&std::fs::read_to_string(repo().join("src/scene/spec.rs")).unwrap());
    let mut keys = 0;
    for line in spec.lines() {
        let Some(field) = line.trim().strip_prefix("pub ") else {
            continue;
        };
        let Some((name, _)) = field.split_once(':') else {
            continue;
        };
        if name.contains(' ') || name.contains('(') {
            continue;
        }
        assert!(
            doc.contains(&format!("`{name}`")),
            "docs/scene.md does not document the key `{name}`"
        );
        keys += 1;
    }
    assert!(keys > 60, "found only {keys} keys in src/scene/spec.rs");
    for name in drape::colormap::NAMES {
        assert!(
            doc.contains(&format!("`{name}`")),
            "docs/scene.md does not list the colour map `{name}`"
        );
    }
}

#[test]
fn every_design_reference_points_at_a_section_that_exists() {
    let design = std::fs::read_to_string(repo().join("docs/design.md")).unwrap();
    let sections: BTreeSet<String> = design
        .lines()
        .filter_map(|l| l.strip_prefix("## "))
        .filter_map(|h| h.split('.').next().map(str::to_string))
        .collect();
    let mut files = rust_files(&repo().join("src"));
    files.extend(rust_files(&repo().join("tests")));
    files.extend(rust_files(&repo().join("examples")));
    files.extend(rust_files(&repo().join("benches")));
    for dir in ["shaders", "tools", "tests/mitsuba", "tests/shape"] {
        for e in std::fs::read_dir(repo().join(dir)).unwrap().flatten() {
            if e.path().is_file() {
                files.push(e.path());
            }
        }
    }
    files.push(repo().join("README.md"));
    let mut cited = 0;
    for f in files {
        let Ok(text) = std::fs::read_to_string(&f) else {
            continue;
        };
        if f.ends_with("tests/structure.rs") {
            continue;
        }
        assert!(
            !text.contains("DESIGN.md"),
            "{} cites DESIGN.md, which is not in the repository",
            f.display()
        );
        for (k, _) in text.match_indices("docs/design.md §") {
            let n: String = text[k + "docs/design.md §".len()..]
                .chars()
                .take_while(|c| c.is_ascii_digit())
                .collect();
            assert!(
                sections.contains(&n),
                "{} cites docs/design.md §{n}, which does not exist",
                f.display()
            );
            cited += 1;
        }
    }
    assert!(cited > 20, "only {cited} references found");
}
