//! The layer order of ARCHITECTURE.md, checked against the source: every `crate::` path in
//! `src/` (test code excepted) points to an earlier layer, or to a module its own layer's
//! line names after "uses"; every module of `src/lib.rs` has a layer; and inside each
//! module the files import each other without a circle (`mod.rs`, the module's facade,
//! excepted). Test code (`#[cfg(test)]` items) may use any layer's fixtures.
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Layers as ARCHITECTURE.md lists them: (layer index, module) and the allowed
/// same-layer uses.
struct Layers {
    layer: BTreeMap<String, usize>,
    uses: BTreeSet<(String, String)>,
}

fn backticked(s: &str) -> Vec<String> {
    s.split('`')
        .skip(1)
        .step_by(2)
        .map(str::to_string)
        .collect()
}

fn parse_layers(doc: &str) -> Layers {
    let section = doc
        .split("\n## ")
        .find(|s| s.starts_with("Layers"))
        .expect("ARCHITECTURE.md has a '## Layers' section");
    let mut layers = Layers {
        layer: BTreeMap::new(),
        uses: BTreeSet::new(),
    };
    let mut index = 0;
    for line in section.lines() {
        let Some((num, rest)) = line.split_once(". ") else {
            continue;
        };
        if num.is_empty() || !num.chars().all(|c| c.is_ascii_digit()) {
            continue;
        }
        index += 1;
        let head = rest.split(" — ").next().unwrap();
        let (names, paren) = match head.split_once('(') {
            Some((n, p)) => (n, p.trim_end().trim_end_matches(')')),
            None => (head, ""),
        };
        for m in backticked(names) {
            assert!(
                layers.layer.insert(m.clone(), index).is_none(),
                "{m} is listed twice"
            );
        }
        for clause in paren.split(';').filter(|c| c.contains(" uses ")) {
            let (user, used) = clause.split_once(" uses ").unwrap();
            let user = backticked(user).pop().expect("a `module` before 'uses'");
            for u in backticked(used) {
                layers.uses.insert((user.clone(), u));
            }
        }
    }
    assert!(index >= 2, "no numbered layer list found");
    layers
}

/// The source with `#[cfg(test)]` items removed: the item after the attribute is cut,
/// up to its `;` or its balanced `{ … }` (string and char literals and comments are
/// skipped while counting). Returns the text and the names of `#[cfg(test)] mod X;` files.
fn strip_test_items(src: &str) -> (String, Vec<String>) {
    let mut out = String::with_capacity(src.len());
    let mut test_mods = Vec::new();
    let mut rest = src;
    while let Some(at) = rest.find("#[cfg(test)]") {
        out.push_str(&rest[..at]);
        let item = &rest[at + "#[cfg(test)]".len()..];
        let end = item_end(item);
        let text = item[..end].trim();
        if let Some(name) = text
            .strip_prefix("mod ")
            .or_else(|| text.strip_prefix("pub(crate) mod "))
            .and_then(|t| t.strip_suffix(';'))
        {
            test_mods.push(name.trim().to_string());
        }
        rest = &item[end..];
    }
    out.push_str(rest);
    (out, test_mods)
}

/// The source without `//` and `/* */` comments (doc links are not imports); string and
/// char literals are kept as they are.
fn strip_comments(src: &str) -> String {
    let b = src.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'/' if b.get(i + 1) == Some(&b'/') => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
                continue;
            }
            b'/' if b.get(i + 1) == Some(&b'*') => {
                let end = src[i + 2..].find("*/").map_or(b.len(), |e| i + 2 + e + 2);
                i = end;
                continue;
            }
            b'"' => {
                let start = i;
                i += 1;
                while i < b.len() && b[i] != b'"' {
                    if b[i] == b'\\' {
                        i += 1;
                    }
                    i += 1;
                }
                out.extend_from_slice(&b[start..(i + 1).min(b.len())]);
                i += 1;
                continue;
            }
            b'\'' if b.get(i + 1) == Some(&b'"') && b.get(i + 2) == Some(&b'\'') => {
                out.extend_from_slice(&b[i..i + 3]);
                i += 3;
                continue;
            }
            c => out.push(c),
        }
        i += 1;
    }
    String::from_utf8(out).expect("comments end at ASCII boundaries")
}

/// Length of the item at the start of `s`: through the first `;` at depth 0 or the
/// closing brace of the first block.
fn item_end(s: &str) -> usize {
    let b = s.as_bytes();
    let (mut i, mut depth) = (0, 0usize);
    while i < b.len() {
        match b[i] {
            b'/' if b.get(i + 1) == Some(&b'/') => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
            }
            b'r' if matches!(b.get(i + 1), Some(b'"') | Some(b'#'))
                && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_')) =>
            {
                let hashes = b[i + 1..].iter().take_while(|&&c| c == b'#').count();
                if b.get(i + 1 + hashes) != Some(&b'"') {
                    i += 1;
                    continue;
                }
                let close: Vec<u8> = std::iter::once(b'"')
                    .chain(std::iter::repeat_n(b'#', hashes))
                    .collect();
                let start = i + 2 + hashes;
                let found = b[start..]
                    .windows(close.len())
                    .position(|w| w == close.as_slice())
                    .expect("raw string closes");
                i = start + found + close.len() - 1;
            }
            b'"' => {
                i += 1;
                while i < b.len() && b[i] != b'"' {
                    if b[i] == b'\\' {
                        i += 1;
                    }
                    i += 1;
                }
            }
            b'\'' => {
                // A char literal ('{', '\n', '\'') or a lifetime ('a): skip the literal only.
                if b.get(i + 1) == Some(&b'\\') {
                    i += 3;
                    while i < b.len() && b[i] != b'\'' {
                        i += 1;
                    }
                } else if b.get(i + 2) == Some(&b'\'') {
                    i += 2;
                }
            }
            b'{' => depth += 1,
            b'}' => {
                depth -= 1;
                if depth == 0 {
                    return i + 1;
                }
            }
            b';' if depth == 0 => return i + 1,
            _ => {}
        }
        i += 1;
    }
    s.len()
}

/// First path segments after `prefix` (e.g. `crate::`, `super::`): `prefix a::…` gives
/// `a`; `prefix {a, b::{c}}` gives `a`, `b`.
fn segments_after(src: &str, prefix: &str) -> Vec<String> {
    let mut out = Vec::new();
    let ident = |s: &str| -> String {
        s.chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect()
    };
    for (at, _) in src.match_indices(prefix) {
        if at > 0 {
            let prev = src.as_bytes()[at - 1];
            if prev.is_ascii_alphanumeric() || prev == b'_' || prev == b':' {
                continue;
            }
        }
        let rest = &src[at + prefix.len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let mut depth = 1;
            let mut start = 0;
            for (i, c) in group.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' => {
                        depth -= 1;
                        if depth == 0 {
                            out.push(ident(group[start..].trim_start()));
                            break;
                        }
                    }
                    ',' if depth == 1 => {
                        out.push(ident(group[start..].trim_start()));
                        start = i + 1;
                    }
                    _ => {}
                }
            }
        } else {
            out.push(ident(rest));
        }
    }
    out.retain(|s| !s.is_empty());
    out
}

struct SourceFile {
    /// Top-level module (`mesh` for src/mesh/obj.rs and for src/mesh.rs).
    top: String,
    /// File stem inside its module (`obj`; `mod` for the facade; the module itself for a
    /// one-file module).
    stem: String,
    /// The module the file is (`["mesh", "obj"]`; `["mesh", "holes"]` for
    /// src/mesh/holes/mod.rs; `["vec3"]` for src/vec3.rs).
    module: Vec<String>,
    text: String,
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// Every non-test source file of the library (src/main.rs is the binary's, on top).
fn sources(src: &Path) -> Vec<SourceFile> {
    let mut paths = Vec::new();
    rust_files(src, &mut paths);
    let mut texts = BTreeMap::new();
    let mut test_files = BTreeSet::new();
    for p in &paths {
        let rel = p.strip_prefix(src).unwrap().to_path_buf();
        if rel == Path::new("main.rs") || rel == Path::new("lib.rs") {
            continue;
        }
        let raw = std::fs::read_to_string(p).unwrap();
        let (text, test_mods) = strip_test_items(&strip_comments(&raw));
        let dir = rel.parent().unwrap().to_path_buf();
        for m in test_mods {
            test_files.insert(dir.join(format!("{m}.rs")));
        }
        texts.insert(rel, text);
    }
    texts
        .into_iter()
        .filter(|(rel, _)| !test_files.contains(rel))
        .map(|(rel, text)| {
            let parts: Vec<String> = rel
                .with_extension("")
                .components()
                .map(|c| c.as_os_str().to_string_lossy().into_owned())
                .collect();
            let top = parts[0].clone();
            let stem = parts.last().unwrap().clone();
            let mut module = parts;
            if stem == "mod" {
                module.pop();
            }
            SourceFile {
                top,
                stem,
                module,
                text,
            }
        })
        .collect()
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn imports_follow_the_layer_order_of_architecture_md() {
    let doc = std::fs::read_to_string(root().join("ARCHITECTURE.md")).unwrap();
    let layers = parse_layers(&doc);
    let lib = std::fs::read_to_string(root().join("src/lib.rs")).unwrap();
    for line in lib.lines() {
        if let Some(m) = line.strip_prefix("pub mod ").or(line.strip_prefix("mod ")) {
            let m = m.trim_end_matches(';');
            assert!(
                layers.layer.contains_key(m),
                "src/lib.rs declares `{m}`, which ARCHITECTURE.md's Layers list does not place"
            );
        }
    }
    let mut wrong = Vec::new();
    for f in sources(&root().join("src")) {
        let mine = layers.layer[&f.top];
        let mut used: BTreeSet<String> = segments_after(&f.text, "crate::").into_iter().collect();
        // As many `super::` as the module is deep reach the crate root.
        used.extend(segments_after(&f.text, &"super::".repeat(f.module.len())));
        for u in used {
            let Some(&theirs) = layers.layer.get(&u) else {
                continue; // an item of the crate root, not a module
            };
            let allowed =
                u == f.top || theirs < mine || layers.uses.contains(&(f.top.clone(), u.clone()));
            if !allowed {
                wrong.push(format!(
                    "{}/{}.rs uses crate::{u} (layer {theirs}, its own is {mine})",
                    f.top, f.stem
                ));
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "imports against ARCHITECTURE.md's layers:\n{}",
        wrong.join("\n")
    );
}

#[test]
fn files_inside_a_module_import_each_other_without_a_circle() {
    let files = sources(&root().join("src"));
    // Per folder module (`mesh`, `mesh::holes`): its files and sub-folders as nodes.
    let mut by_module: BTreeMap<Vec<String>, BTreeMap<String, BTreeSet<String>>> = BTreeMap::new();
    for f in &files {
        for depth in 1..f.module.len() {
            by_module
                .entry(f.module[..depth].to_vec())
                .or_default()
                .insert(f.module[depth].clone(), BTreeSet::new());
        }
    }
    for f in &files {
        // In each enclosing folder the file belongs to the node of its own file or
        // sub-folder; a folder's facade (its mod.rs) is excepted in that folder itself.
        for depth in 1..f.module.len() {
            let folder = &f.module[..depth];
            let node = &f.module[depth];
            let ups = f.module.len() - depth;
            let mut used = segments_after(&f.text, &"super::".repeat(ups));
            used.extend(segments_after(
                &f.text,
                &format!("crate::{}::", folder.join("::")),
            ));
            let graph = by_module.get_mut(folder).unwrap();
            let edges: Vec<String> = used
                .into_iter()
                .filter(|u| u != "mod" && u != node && graph.contains_key(u))
                .collect();
            graph.get_mut(node).unwrap().extend(edges);
        }
    }
    let mut circles = Vec::new();
    for (module, graph) in &by_module {
        // Depth-first search with colours; a grey successor closes a circle.
        let mut colour: BTreeMap<&str, u8> = graph.keys().map(|k| (k.as_str(), 0)).collect();
        fn visit<'a>(
            n: &'a str,
            graph: &'a BTreeMap<String, BTreeSet<String>>,
            colour: &mut BTreeMap<&'a str, u8>,
            path: &mut Vec<&'a str>,
            found: &mut Vec<String>,
        ) {
            colour.insert(n, 1);
            path.push(n);
            for m in &graph[n] {
                match colour[m.as_str()] {
                    0 => visit(m, graph, colour, path, found),
                    1 => {
                        let at = path.iter().position(|p| p == m).unwrap();
                        let mut c: Vec<&str> = path[at..].to_vec();
                        c.push(m);
                        found.push(c.join(" → "));
                    }
                    _ => {}
                }
            }
            path.pop();
            colour.insert(n, 2);
        }
        let mut found = Vec::new();
        for n in graph.keys() {
            if colour[n.as_str()] == 0 {
                visit(n, graph, &mut colour, &mut Vec::new(), &mut found);
            }
        }
        let module = module.join("::");
        circles.extend(found.into_iter().map(|c| format!("{module}: {c}")));
    }
    assert!(
        circles.is_empty(),
        "import circles between files:\n{}",
        circles.join("\n")
    );
}

#[test]
fn the_checks_see_what_they_check() {
    // The parsers on known text, so a broken parser cannot pass the checks vacuously.
    let layers = parse_layers(
        "x\n## Layers\n\n1. `a`, `b` — base.\n2. `c`, `d` (`d` uses `c`) — top.\n## Next\n",
    );
    assert_eq!(layers.layer["a"], 1);
    assert_eq!(layers.layer["d"], 2);
    assert!(layers.uses.contains(&("d".into(), "c".into())));
    assert_eq!(
        segments_after(
            "use crate::{a, b::{c, d}};\nlet x = crate::e::f();",
            "crate::"
        ),
        ["a", "b", "e"]
    );
    let (text, mods) = strip_test_items(
        "use crate::a;\n#[cfg(test)]\nmod tests {\n    let s = \"}\";\n    use crate::z;\n}\n\
         #[cfg(test)]\nmod more;\nuse crate::b;\n",
    );
    assert_eq!(segments_after(&text, "crate::"), ["a", "b"]);
    assert_eq!(mods, ["more"]);
    let code =
        strip_comments("/// [`super::x`]\nlet s = \"// crate::y\"; // crate::z\nuse crate::w;");
    assert_eq!(segments_after(&code, "crate::"), ["y", "w"]);
    let real = sources(&root().join("src"));
    assert!(real
        .iter()
        .any(|f| f.top == "spectral" && f.stem == "eigen"));
    let eigen = real.iter().find(|f| f.stem == "eigen").unwrap();
    assert!(segments_after(&eigen.text, "super::").contains(&"lanczos".to_string()));
    // A nested folder: mesh::holes::refinement reaches its sibling `loops` by `super::`.
    let refinement = real
        .iter()
        .find(|f| f.module == ["mesh", "holes", "refinement"])
        .unwrap();
    assert!(segments_after(&refinement.text, "super::").contains(&"loops".to_string()));
}
