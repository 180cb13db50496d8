//! The layering of the library is a test: every module of `src/` imports only from
//! the layers below its own (named in the README's layout table), no two modules
//! import each other, no two files of one module import each other, and only the
//! command line prints or exits.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Layers, bottom first. A module may import modules of lower layers only.
const LAYERS: &[&[&str]] = &[
    &["error"],
    &["units", "time", "rng", "progress", "atomic", "version", "stats", "text", "nc", "accuracy", "uncertainty"],
    &["table"],
    &["machine"],
    &["kinematics"],
    &["identify"],
    &["dataset"],
    &["simulate"],
    &["ingest", "fit", "compensate", "plan", "export"],
    &["report"],
    &["calibration"],
    &["pipeline"],
    &["project"],
    &["nightly"],
    &["cmd"],
    &["cli"],
];

fn layer_of(module: &str) -> Option<usize> {
    LAYERS.iter().position(|l| l.contains(&module))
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

/// The code of a file without its comments (line comments and doc comments).
fn code(text: &str) -> String {
    text.lines()
        .map(|l| {
            let t = l.trim_start();
            if t.starts_with("//") {
                ""
            } else {
                match l.find("// ") {
                    Some(i) if !l[..i].contains('"') => &l[..i],
                    _ => l,
                }
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn ident_at(s: &str) -> String {
    s.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect()
}

/// Paths `crate::a::b` (and `crate::{a, b}` groups) in `code`, as their first two
/// segments.
fn crate_paths(code: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find("crate::") {
        let after = &rest[i + 7..];
        if let Some(group) = after.strip_prefix('{') {
            let end = group.find('}').unwrap_or(group.len());
            for item in group[..end].split(',') {
                let item = item.trim();
                let first = ident_at(item);
                let second = item.strip_prefix(first.as_str()).and_then(|r| r.strip_prefix("::")).map(ident_at);
                out.push((first, second.unwrap_or_default()));
            }
        } else {
            let first = ident_at(after);
            let second = after.strip_prefix(first.as_str()).and_then(|r| r.strip_prefix("::")).map(ident_at);
            out.push((first, second.unwrap_or_default()));
        }
        rest = &rest[i + 7..];
    }
    out
}

/// `src/fit/stage.rs` -> ("fit", "stage"); `src/fit/mod.rs` -> ("fit", ""); `src/table.rs` -> ("table", "").
fn module_of(src: &Path, file: &Path) -> Option<(String, String)> {
    let rel: Vec<String> =
        file.strip_prefix(src).ok()?.iter().map(|c| c.to_string_lossy().trim_end_matches(".rs").to_string()).collect();
    match rel.as_slice() {
        [f] if f == "lib" || f == "main" => None,
        [f] => Some((f.clone(), String::new())),
        [m, f, ..] if f == "mod" => Some((m.clone(), String::new())),
        [m, f, ..] => Some((m.clone(), f.clone())),
        _ => None,
    }
}

fn sources() -> (PathBuf, Vec<(PathBuf, String)>) {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    let files = files.into_iter().map(|f| (f.clone(), code(&std::fs::read_to_string(&f).unwrap()))).collect();
    (src, files)
}

#[test]
fn every_module_imports_only_from_the_layers_below() {
    let (src, files) = sources();
    let mut imports: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut problems = Vec::new();
    for (file, code) in &files {
        let Some((module, _)) = module_of(&src, file) else { continue };
        let Some(own) = layer_of(&module) else {
            problems
                .push(format!("{}: module `{module}` is in no layer: add it to LAYERS and the README", file.display()));
            continue;
        };
        for (target, _) in crate_paths(code) {
            if target == module || target.is_empty() {
                continue;
            }
            imports.entry(module.clone()).or_default().insert(target.clone());
            match layer_of(&target) {
                None => problems.push(format!("{}: imports `{target}`, which is in no layer", file.display())),
                Some(l) if l >= own => problems.push(format!(
                    "{}: `{module}` (layer {own}) imports `{target}` (layer {l}), which is not below it",
                    file.display()
                )),
                _ => {}
            }
        }
    }
    for (a, targets) in &imports {
        for b in targets {
            if imports.get(b).is_some_and(|t| t.contains(a)) && a < b {
                problems.push(format!("`{a}` and `{b}` import each other"));
            }
        }
    }
    assert!(problems.is_empty(), "the layers are broken:\n{}", problems.join("\n"));
}

#[test]
fn no_two_files_of_a_module_import_each_other() {
    let (src, files) = sources();
    // (module, file) -> the sibling files it names
    let mut uses: BTreeMap<(String, String), BTreeSet<String>> = BTreeMap::new();
    let siblings: BTreeSet<(String, String)> = files.iter().filter_map(|(f, _)| module_of(&src, f)).collect();
    for (file, code) in &files {
        let Some((module, sub)) = module_of(&src, file) else { continue };
        if sub.is_empty() {
            continue;
        }
        let mut named = BTreeSet::new();
        for (m, s) in crate_paths(code) {
            if m == module && !s.is_empty() {
                named.insert(s);
            }
        }
        for (i, _) in code.match_indices("super::") {
            named.insert(ident_at(&code[i + 7..]));
        }
        named.retain(|s| s != &sub && siblings.contains(&(module.clone(), s.clone())));
        uses.insert((module, sub), named);
    }
    let mut problems = Vec::new();
    for ((m, a), named) in &uses {
        for b in named {
            if uses.get(&(m.clone(), b.clone())).is_some_and(|n| n.contains(a)) && a < b {
                problems.push(format!("src/{m}/{a}.rs and src/{m}/{b}.rs import each other"));
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn only_the_command_line_prints_or_exits() {
    let (src, files) = sources();
    let mut problems = Vec::new();
    for (file, code) in &files {
        let Some((module, sub)) = module_of(&src, file) else { continue };
        if module == "cmd" || module == "cli" || sub == "tests" || sub.ends_with("_tests") {
            continue;
        }
        // unit tests at the end of a file may print what they measured
        let library = code.split("#[cfg(test)]").next().unwrap_or("");
        for bad in
            ["println!", "eprintln!", "print!(", "eprint!(", "say!(", "say_err!(", "process::exit", "indicatif::"]
        {
            if library.contains(bad) {
                problems
                    .push(format!("{}: `{bad}` in the library (pass a Progress, return the outcome)", file.display()));
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn the_checks_see_the_imports() {
    // the parser itself: groups, nested paths, and comments left out
    let c = code("use crate::{fit::x, machine};\n// use crate::cli;\nlet a = crate::units::MM; // crate::report\n");
    let p: Vec<String> = crate_paths(&c).into_iter().map(|(a, _)| a).collect();
    assert_eq!(p, vec!["fit", "machine", "units"]);
}

/// Every error type of the library (a `thiserror` derive) has its kind, and the
/// command line's `kind_of` knows it: an error type left out would exit 1 whatever
/// its variants say.
#[test]
fn every_error_type_has_an_exit_code() {
    let (src, files) = sources();
    let cli = std::fs::read_to_string(src.join("cli.rs")).unwrap();
    let registry = cli.split("classified!(").nth(1).unwrap_or("");
    let registry = &registry[..registry.find(");").unwrap_or(0)];
    let mut problems = Vec::new();
    for (file, code) in &files {
        let code = code.split("#[cfg(test)]").next().unwrap_or("");
        for (i, _) in code.match_indices("thiserror::Error") {
            let rest = &code[i..];
            let at =
                [("pub enum ", 9), ("pub struct ", 11)].iter().filter_map(|(k, n)| rest.find(k).map(|i| i + n)).min();
            let Some(at) = at else { continue };
            let name = ident_at(&rest[at..]);
            if !registry.contains(&format!("::{name},")) {
                problems
                    .push(format!("{}: error type `{name}` is not in cli.rs's classified!(..) list", file.display()));
            }
            if !code.contains(&format!("Classified for {name}")) {
                problems.push(format!("{}: error type `{name}` has no `impl Classified`", file.display()));
            }
        }
    }
    assert!(registry.contains("MachineError"), "the test found no registry in cli.rs");
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

/// The longest a function may be without a reason written above it (`// Long: ...`).
const LONGEST_FUNCTION: usize = 90;

#[test]
fn no_long_function_without_a_reason() {
    let (src, files) = sources();
    let mut problems = Vec::new();
    for (file, code) in &files {
        let Some((_, sub)) = module_of(&src, file) else { continue };
        if sub == "tests" || sub.ends_with("_tests") {
            continue;
        }
        let raw: Vec<String> = std::fs::read_to_string(file).unwrap().lines().map(String::from).collect();
        // unit tests at the end of a file may be long
        let lines: Vec<&str> = code.split("#[cfg(test)]").next().unwrap_or("").lines().collect();
        for (i, l) in lines.iter().enumerate() {
            let t = l.trim_start();
            let t = t.strip_prefix("pub ").or_else(|| t.strip_prefix("pub(crate) ")).unwrap_or(t);
            let t = t.strip_prefix("pub(super) ").unwrap_or(t);
            let Some(name) = t.strip_prefix("fn ").map(ident_at) else { continue };
            let (mut depth, mut started, mut end) = (0i64, false, i);
            'body: for (j, m) in lines.iter().enumerate().skip(i) {
                for c in m.chars() {
                    match c {
                        '{' => (depth, started) = (depth + 1, true),
                        '}' => depth -= 1,
                        _ => {}
                    }
                    if started && depth == 0 {
                        end = j;
                        break 'body;
                    }
                }
                if !started && m.trim_end().ends_with(';') {
                    break;
                }
            }
            let length = end + 1 - i;
            let above = raw[i.saturating_sub(12)..i].join("\n");
            if length > LONGEST_FUNCTION && !above.contains("// Long:") {
                problems.push(format!(
                    "{}:{}: fn {name} is {length} lines: split it along its steps, or say why not above it (`// Long: ...`)",
                    file.display(),
                    i + 1
                ));
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}
