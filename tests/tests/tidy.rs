//! Checks of the source tree itself, in the manner of rust-analyzer's `xtask/src/tidy.rs`:
//!
//! * **layers** — every library crate of the workspace lists its modules in layers in its
//!   `lib.rs` (a ```` ```text ```` block under a `## Layers` heading, top layer first, one line
//!   per layer, optional `group:` lines), and no module names (`crate::…`, in code or in an
//!   attribute's string such as serde's `with`) a module of its own layer or of a layer above it, nor an item defined in
//!   `lib.rs`. Unit tests (`#[cfg(test)]` modules) are exempt. So there is no import cycle.
//! * **function length** — no function of a library crate or of the command line is longer than
//!   [`MAX_FN_LINES`] lines (signature to closing brace).
//! * **typed errors** — no `Result<_, String>` outside tests.
//! * **no printing** — no library crate prints (`print!`, `println!`, `eprint!`, `eprintln!`,
//!   `dbg!`) outside tests: libraries report through callbacks, return values and `log`.
//! * **examples** — every library crate has a doctest and an `examples/` program.
//!
//! The checks read the files as text through a small lexer (comments removed, string contents
//! kept apart), which is enough for the shapes these rules look at; each rule is also run on a
//! synthetic bad input below, so a check that stopped finding anything would fail.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The longest function allowed, in lines.
const MAX_FN_LINES: usize = 120;

/// Crates whose library may print: the command line (its library is the body of its binaries).
const MAY_PRINT: [&str; 2] = ["xtask", "tests"];

/// Crates with a `lib.rs` that are not libraries in the sense of the examples rule, and why.
const NOT_LIBRARIES: [(&str, &str); 3] = [
    (
        "xtask",
        "the command line: its library is the body of its two binaries",
    ),
    (
        "tests",
        "the workspace's integration tests: its library holds their helpers",
    ),
    (
        "crates/phs-py",
        "Python bindings: tested and documented through Python (crates/phs-py/tests, pytest, \
         which also runs the examples of docs/python.md)",
    ),
];

fn root() -> PathBuf {
    phs_integration_tests::root()
}

/// The workspace members (directories relative to the root), from the root `Cargo.toml`.
fn members() -> Vec<String> {
    let text = std::fs::read_to_string(root().join("Cargo.toml")).expect("root Cargo.toml");
    let doc: toml::Value = text.parse().expect("root Cargo.toml parses");
    doc["workspace"]["members"]
        .as_array()
        .expect("workspace.members")
        .iter()
        .map(|m| m.as_str().expect("a member path").to_string())
        .collect()
}

/// The library source directory of a member (`src`, or where `[lib] path` points), if any.
fn lib_dir(member: &str) -> Option<PathBuf> {
    let dir = root().join(member);
    let manifest: toml::Value = std::fs::read_to_string(dir.join("Cargo.toml"))
        .ok()?
        .parse()
        .ok()?;
    let lib_rs = match manifest.get("lib").and_then(|l| l.get("path")) {
        Some(p) => dir.join(p.as_str()?),
        None => dir.join("src/lib.rs"),
    };
    lib_rs
        .exists()
        .then(|| lib_rs.parent().map(Path::to_path_buf))?
}

// ---------------------------------------------------------------------------------------------
// A lexer just good enough for these rules.

/// A source file with comments blanked and string literal contents blanked (newlines kept, so
/// byte offsets and lines are the original's), and the string literals kept apart.
struct Lexed {
    code: String,
    /// (offset of the literal in `code`, its content).
    strings: Vec<(usize, String)>,
}

fn lex(src: &str) -> Lexed {
    let b = src.as_bytes();
    let mut code = Vec::with_capacity(b.len());
    let mut strings = Vec::new();
    let blank = |code: &mut Vec<u8>, s: &[u8]| {
        code.extend(s.iter().map(|&c| if c == b'\n' { b'\n' } else { b' ' }));
    };
    let mut i = 0;
    while i < b.len() {
        let rest = &b[i..];
        let end = if rest.starts_with(b"//") {
            i + rest.iter().position(|&c| c == b'\n').unwrap_or(rest.len())
        } else if rest.starts_with(b"/*") {
            block_comment_end(b, i)
        } else if let Some((start, end, close)) = string_at(b, i) {
            code.extend_from_slice(&b[i..start]);
            strings.push((i, String::from_utf8_lossy(&b[start..end]).into_owned()));
            blank(&mut code, &b[start..end]);
            let after = (end + close).min(b.len());
            code.extend_from_slice(&b[end..after]);
            i = after;
            continue;
        } else if let Some(end) = char_literal_end(b, i) {
            end
        } else {
            code.push(b[i]);
            i += 1;
            continue;
        };
        blank(&mut code, &b[i..end]);
        i = end;
    }
    Lexed {
        code: String::from_utf8_lossy(&code).into_owned(),
        strings,
    }
}

/// The end of the (nested) block comment starting at `i`.
fn block_comment_end(b: &[u8], mut i: usize) -> usize {
    let mut depth = 0;
    while i < b.len() {
        if b[i..].starts_with(b"/*") {
            depth += 1;
            i += 2;
        } else if b[i..].starts_with(b"*/") {
            depth -= 1;
            i += 2;
            if depth == 0 {
                return i;
            }
        } else {
            i += 1;
        }
    }
    b.len()
}

/// A string literal starting at `i` (`"…"`, `b"…"`, `r#"…"#`, `br"…"`): the range of its
/// content (after the opening quote, up to the closing one) and the length of the closing
/// delimiter.
fn string_at(b: &[u8], i: usize) -> Option<(usize, usize, usize)> {
    if i > 0 && (b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_') {
        return None;
    }
    let mut j = i;
    if b.get(j) == Some(&b'b') {
        j += 1;
    }
    if b.get(j) == Some(&b'r') {
        j += 1;
        let hashes = b[j..].iter().take_while(|&&c| c == b'#').count();
        if b.get(j + hashes) != Some(&b'"') {
            return None;
        }
        let start = j + hashes + 1;
        let close: Vec<u8> = std::iter::once(b'"')
            .chain(std::iter::repeat_n(b'#', hashes))
            .collect();
        let end = (start..b.len())
            .find(|&k| b[k..].starts_with(&close))
            .unwrap_or(b.len());
        return Some((start, end, close.len()));
    }
    if b.get(j) != Some(&b'"') {
        return None;
    }
    let start = j + 1;
    let mut k = start;
    while k < b.len() && b[k] != b'"' {
        k += if b[k] == b'\\' { 2 } else { 1 };
    }
    Some((start, k.min(b.len()), 1))
}

/// The end of a char literal starting at `i` (`'a'`, `'\n'`, `'\u{1F}'`); `None` for a
/// lifetime or a label.
fn char_literal_end(b: &[u8], i: usize) -> Option<usize> {
    if b[i] != b'\'' {
        return None;
    }
    if b.get(i + 1) == Some(&b'\\') {
        let close = b[i + 2..].iter().position(|&c| c == b'\'')?;
        return Some(i + 2 + close + 1);
    }
    // One character (possibly several bytes of UTF-8), then the closing quote.
    let s = std::str::from_utf8(&b[i + 1..(i + 6).min(b.len())])
        .or_else(|e| std::str::from_utf8(&b[i + 1..i + 1 + e.valid_up_to()]))
        .ok()?;
    let c = s.chars().next()?;
    let after = i + 1 + c.len_utf8();
    (b.get(after) == Some(&b'\'')).then_some(after + 1)
}

/// The offset just after the `}` matching the `{` at `open`.
fn matching_brace(code: &str, open: usize) -> usize {
    let mut depth = 0usize;
    for (k, c) in code[open..].bytes().enumerate() {
        match c {
            b'{' => depth += 1,
            b'}' => {
                depth -= 1;
                if depth == 0 {
                    return open + k + 1;
                }
            }
            _ => {}
        }
    }
    code.len()
}

/// The byte ranges of the `#[cfg(test)]` items of a lexed file (inline modules and functions),
/// and whether the whole file is a test module's (`#![cfg(test)]`).
fn test_ranges(code: &str) -> Vec<(usize, usize)> {
    if code.contains("#![cfg(test)]") {
        return vec![(0, code.len())];
    }
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(k) = code[from..].find("#[cfg(test)]") {
        let at = from + k;
        let item_end = code[at..].find(['{', ';']).map_or(code.len(), |p| at + p);
        let end = if code.as_bytes().get(item_end) == Some(&b'{') {
            matching_brace(code, item_end)
        } else {
            item_end + 1
        };
        out.push((at, end));
        from = end.min(code.len());
    }
    out
}

fn in_ranges(ranges: &[(usize, usize)], at: usize) -> bool {
    ranges.iter().any(|&(a, b)| (a..b).contains(&at))
}

fn is_ident_byte(c: u8) -> bool {
    c.is_ascii_alphanumeric() || c == b'_'
}

/// The first path segment of every `crate::…` (and `super::…` when `super` is the crate root)
/// in `text` outside `skip`, with its offset: `crate::a::b` gives `a`, `crate::{a::X, b}` gives
/// `a` and `b`.
fn crate_paths(text: &str, skip: &[(usize, usize)], super_is_root: bool) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let b = text.as_bytes();
    let prefixes: &[&str] = if super_is_root {
        &["crate::", "super::"]
    } else {
        &["crate::"]
    };
    for prefix in prefixes {
        let mut from = 0;
        while let Some(k) = text[from..].find(prefix) {
            let at = from + k;
            from = at + prefix.len();
            let word_start = at == 0 || !(is_ident_byte(b[at - 1]) && b[at - 1] != b'$');
            if !word_start || in_ranges(skip, at) {
                continue;
            }
            let rest = &text[from..];
            if let Some(group) = rest.strip_prefix('{') {
                out.extend(group_heads(group).into_iter().map(|h| (at, h)));
            } else {
                let head: String = rest
                    .bytes()
                    .take_while(|&c| is_ident_byte(c))
                    .map(char::from)
                    .collect();
                if !head.is_empty() {
                    out.push((at, head));
                }
            }
        }
    }
    out
}

/// The first segment of each item of a `{a::X, b, c::{…}}` group (text after the `{`).
fn group_heads(group: &str) -> Vec<String> {
    let mut heads = Vec::new();
    let mut depth = 0;
    let mut at_item_start = true;
    let mut current = String::new();
    for c in group.chars() {
        match c {
            '{' => {
                depth += 1;
                at_item_start = false;
            }
            '}' if depth == 0 => break,
            '}' => depth -= 1,
            ',' if depth == 0 => at_item_start = true,
            c if at_item_start && (c.is_alphanumeric() || c == '_') => current.push(c),
            _ if at_item_start && !current.is_empty() => {
                heads.push(std::mem::take(&mut current));
                at_item_start = false;
            }
            _ => {}
        }
    }
    if !current.is_empty() {
        heads.push(current);
    }
    heads
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

// ---------------------------------------------------------------------------------------------
// The layers of a crate.

/// A crate's library as read from its `lib.rs`.
struct Library {
    name: String,
    dir: PathBuf,
    /// Declared (non-test) modules and the files of each.
    modules: BTreeMap<String, Vec<PathBuf>>,
    /// Names `lib.rs` re-exports (`pub use m::{A, B}`), mapped to their module.
    reexports: BTreeMap<String, String>,
    /// Names of items defined in `lib.rs` itself.
    root_items: BTreeSet<String>,
    lib_text: String,
}

/// The modules declared in a file (its lexed `code` and its `src`): (name, `#[path]` if given),
/// test modules excluded.
fn declared_modules(code: &str, src: &str) -> Vec<(String, Option<String>)> {
    let skip = test_ranges(code);
    let mut out = Vec::new();
    let mut at = 0;
    let mut prev = "";
    for (line, original) in code.lines().zip(src.lines()) {
        let here = at;
        at += line.len() + 1;
        let t = line.trim();
        let attr = std::mem::replace(&mut prev, original.trim());
        if in_ranges(&skip, here) {
            continue;
        }
        let t = t
            .strip_prefix("pub(crate) ")
            .or_else(|| t.strip_prefix("pub "))
            .unwrap_or(t);
        let Some(name) = t.strip_prefix("mod ").and_then(|r| r.strip_suffix(';')) else {
            continue;
        };
        let path = attr
            .strip_prefix("#[path = \"")
            .and_then(|p| p.strip_suffix("\"]"))
            .map(str::to_string);
        out.push((name.trim().to_string(), path));
    }
    out
}

/// Every `.rs` file of module `name` of the crate at `dir`: `name.rs`, `name/mod.rs`, the files
/// under `name/`, and the files of `#[path]` modules they declare.
fn module_files(dir: &Path, name: &str, path: Option<&str>) -> Vec<PathBuf> {
    let mut files = Vec::new();
    match path {
        Some(p) => files.push(dir.join(p)),
        None => {
            files.push(dir.join(format!("{name}.rs")));
            let sub = dir.join(name);
            if sub.is_dir() {
                files.extend(rs_files(&sub));
            }
        }
    }
    files.retain(|f| f.exists());
    let mut k = 0;
    while k < files.len() {
        let src = std::fs::read_to_string(&files[k]).unwrap_or_default();
        let lexed = lex(&src);
        let here = files[k].parent().map(Path::to_path_buf).unwrap_or_default();
        for (_, p) in declared_modules(&lexed.code, &src) {
            if let Some(p) = p {
                let f = here.join(p);
                if f.exists() && !files.contains(&f) {
                    files.push(f);
                }
            }
        }
        k += 1;
    }
    files
}

fn rs_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// `pub use m::{A, B as C};` and `pub use m::D;` of `lib.rs`: the exported names and their
/// module.
fn reexports(code: &str) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    for stmt in code.split(';') {
        let t = stmt.trim();
        let Some(path) = t.strip_prefix("pub use ") else {
            continue;
        };
        let path = path.trim_start_matches("crate::");
        let Some((module, rest)) = path.split_once("::") else {
            continue;
        };
        let names = rest.trim_start_matches('{').trim_end_matches('}');
        for item in names.split(',') {
            let item = item.trim();
            let exported = item.rsplit(" as ").next().unwrap_or(item);
            let exported = exported.rsplit("::").next().unwrap_or(exported).trim();
            if !exported.is_empty() {
                out.insert(exported.to_string(), module.trim().to_string());
            }
        }
    }
    out
}

/// Names of the items `lib.rs` defines itself (functions, types, constants, statics, macros).
fn root_items(code: &str) -> BTreeSet<String> {
    let kinds = [
        "fn ",
        "struct ",
        "enum ",
        "const ",
        "static ",
        "type ",
        "trait ",
        "macro_rules! ",
    ];
    let mut out = BTreeSet::new();
    for line in code.lines() {
        let mut t = line.trim();
        for vis in ["pub(crate) ", "pub "] {
            t = t.strip_prefix(vis).unwrap_or(t);
        }
        for k in kinds {
            if let Some(rest) = t.strip_prefix(k) {
                let name: String = rest
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                if !name.is_empty() {
                    out.insert(name);
                }
            }
        }
    }
    out
}

fn read_library(member: &str, dir: &Path) -> Library {
    let lib_text = std::fs::read_to_string(dir.join("lib.rs")).expect("lib.rs");
    let lexed = lex(&lib_text);
    let modules = declared_modules(&lexed.code, &lib_text)
        .into_iter()
        .map(|(m, p)| {
            let files = module_files(dir, &m, p.as_deref());
            (m, files)
        })
        .collect();
    Library {
        name: member.to_string(),
        dir: dir.to_path_buf(),
        modules,
        reexports: reexports(&lexed.code),
        root_items: root_items(&lexed.code),
        lib_text,
    }
}

/// The layers of a `lib.rs`: the lines of the ```` ```text ```` block under `## Layers`, top
/// first, each the modules of one layer (before an optional ` — description`); `group:` lines
/// name the groups and are not layers.
fn parse_layers(lib_text: &str) -> Result<Vec<Vec<String>>, String> {
    let docs: Vec<&str> = lib_text
        .lines()
        .filter_map(|l| l.trim_start().strip_prefix("//!"))
        .map(|l| l.strip_prefix(' ').unwrap_or(l))
        .collect();
    let heading = docs
        .iter()
        .position(|l| l.trim() == "## Layers")
        .ok_or("no `## Layers` section in the crate docs of lib.rs")?;
    let open = docs[heading..]
        .iter()
        .position(|l| l.trim() == "```text")
        .ok_or("no ```text block under `## Layers`")?
        + heading;
    let mut layers = Vec::new();
    for line in &docs[open + 1..] {
        let t = line.trim();
        if t == "```" {
            return Ok(layers);
        }
        let names = t.split('—').next().unwrap_or("").trim();
        if names.is_empty() || (names.ends_with(':') && !names.contains(' ')) {
            continue;
        }
        layers.push(
            names
                .split([' ', ','])
                .filter(|s| !s.is_empty())
                .map(str::to_string)
                .collect(),
        );
    }
    Err("the ```text block under `## Layers` is not closed".into())
}

/// The layer index (0 = top) of each module, checked against the declared modules.
fn layer_index(
    lib: &Library,
    layers: &[Vec<String>],
) -> Result<BTreeMap<String, usize>, Vec<String>> {
    let mut rank = BTreeMap::new();
    let mut errors = Vec::new();
    for (k, layer) in layers.iter().enumerate() {
        for m in layer {
            if !lib.modules.contains_key(m) {
                errors.push(format!(
                    "{}: the layers list `{m}`, which lib.rs does not declare",
                    lib.name
                ));
            }
            if rank.insert(m.clone(), k).is_some() {
                errors.push(format!("{}: `{m}` is listed in two layers", lib.name));
            }
        }
    }
    for m in lib.modules.keys() {
        if !rank.contains_key(m) {
            errors.push(format!(
                "{}: module `{m}` is in no layer of lib.rs",
                lib.name
            ));
        }
    }
    if errors.is_empty() {
        Ok(rank)
    } else {
        Err(errors)
    }
}

/// Every import against the layers: (file, line, message).
fn layering_violations(lib: &Library) -> Vec<String> {
    let layers = match parse_layers(&lib.lib_text) {
        Ok(l) => l,
        Err(e) => return vec![format!("{}/lib.rs: {e}", lib.dir.display())],
    };
    let rank = match layer_index(lib, &layers) {
        Ok(r) => r,
        Err(e) => return e,
    };
    let mut out = Vec::new();
    for (module, files) in &lib.modules {
        for file in files {
            let text = std::fs::read_to_string(file).unwrap_or_default();
            let top_file = file.parent() == Some(lib.dir.as_path());
            for (line, target) in module_refs(lib, &text, top_file) {
                let at = format!("{}:{line}", file.display());
                match target {
                    Target::Root(item) => out.push(format!(
                        "{at}: `{module}` names `crate::{item}`, defined in lib.rs (the crate root is \
                         above every layer: move `{item}` into a module)"
                    )),
                    Target::Module(t) if t != *module && rank[&t] <= rank[module] => out.push(format!(
                        "{at}: `{module}` (layer {}) names `{t}` (layer {}), which is not below it",
                        rank[module] + 1,
                        rank[&t] + 1
                    )),
                    Target::Module(_) => {}
                }
            }
        }
    }
    out
}

/// Whether offset `at` of a lexed file is inside an attribute (`#[serde(with = "crate::…")]`):
/// after a `#[` with no `;`, `{` or `}` in between.
fn in_attribute(code: &str, at: usize) -> bool {
    let before = &code[..at];
    match (before.rfind("#["), before.rfind([';', '{', '}'])) {
        (Some(a), Some(b)) => a > b,
        (Some(_), None) => true,
        (None, _) => false,
    }
}

/// What a `crate::X` path names.
enum Target {
    Module(String),
    Root(String),
}

/// The crate paths of a module file outside its tests: (line, what they name).
fn module_refs(lib: &Library, text: &str, top_file: bool) -> Vec<(usize, Target)> {
    let lexed = lex(text);
    let skip = test_ranges(&lexed.code);
    let mut refs = crate_paths(&lexed.code, &skip, top_file);
    for (at, s) in &lexed.strings {
        if !in_ranges(&skip, *at) && in_attribute(&lexed.code, *at) {
            refs.extend(
                crate_paths(s, &[], false)
                    .into_iter()
                    .map(|(_, h)| (*at, h)),
            );
        }
    }
    refs.into_iter()
        .filter_map(|(at, head)| {
            let line = line_of(&lexed.code, at);
            if lib.modules.contains_key(&head) {
                Some((line, Target::Module(head)))
            } else if let Some(m) = lib.reexports.get(&head) {
                Some((line, Target::Module(m.clone())))
            } else if lib.root_items.contains(&head) {
                Some((line, Target::Root(head)))
            } else {
                None
            }
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Function length and error types.

/// Functions longer than `max` lines in a lexed file: (line, name, lines).
fn long_functions(code: &str, max: usize) -> Vec<(usize, String, usize)> {
    let b = code.as_bytes();
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(k) = code[from..].find("fn ") {
        let at = from + k;
        from = at + 3;
        if at > 0 && is_ident_byte(b[at - 1]) {
            continue;
        }
        let name: String = code[at + 3..]
            .bytes()
            .take_while(|&c| is_ident_byte(c))
            .map(char::from)
            .collect();
        if name.is_empty() {
            continue;
        }
        let Some(open) = body_start(code, at) else {
            continue;
        };
        let end = matching_brace(code, open);
        let lines = line_of(code, end) - line_of(code, at) + 1;
        if lines > max {
            out.push((line_of(code, at), name, lines));
        }
    }
    out
}

/// The `{` of the body of the function whose `fn` is at `at` (`None` for a declaration ending
/// in `;`): the first brace outside parentheses and brackets.
fn body_start(code: &str, at: usize) -> Option<usize> {
    let mut depth = 0i32;
    for (k, c) in code[at..].bytes().enumerate() {
        match c {
            b'(' | b'[' => depth += 1,
            b')' | b']' => depth -= 1,
            b'{' if depth == 0 => return Some(at + k),
            b';' if depth == 0 => return None,
            _ => {}
        }
    }
    None
}

/// `Result<…, String>` outside tests in a lexed file: the lines.
fn string_errors(code: &str) -> Vec<usize> {
    let skip = test_ranges(code);
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(k) = code[from..].find("Result<") {
        let at = from + k;
        from = at + 7;
        if in_ranges(&skip, at) || (at > 0 && is_ident_byte(code.as_bytes()[at - 1])) {
            continue;
        }
        let args = generic_args(&code[from..]);
        if args.last().is_some_and(|a| a.trim() == "String") && args.len() == 2 {
            out.push(line_of(code, at));
        }
    }
    out
}

/// The printing macros called outside tests in a lexed file: (line, macro).
fn prints(code: &str) -> Vec<(usize, &'static str)> {
    let skip = test_ranges(code);
    let mut out = Vec::new();
    for mac in ["print!", "println!", "eprint!", "eprintln!", "dbg!"] {
        let mut from = 0;
        while let Some(k) = code[from..].find(mac) {
            let at = from + k;
            from = at + mac.len();
            let word = at == 0 || !is_ident_byte(code.as_bytes()[at - 1]);
            if word && !in_ranges(&skip, at) {
                out.push((line_of(code, at), mac));
            }
        }
    }
    out.sort();
    out
}

/// The top-level comma-separated arguments of a generic list (text after its `<`).
fn generic_args(s: &str) -> Vec<String> {
    let mut args = vec![String::new()];
    let mut depth = 0;
    for c in s.chars() {
        match c {
            '<' | '(' | '[' => depth += 1,
            '>' if depth == 0 => return args,
            '>' | ')' | ']' => depth -= 1,
            ',' if depth == 0 => {
                args.push(String::new());
                continue;
            }
            _ => {}
        }
        if let Some(last) = args.last_mut() {
            last.push(c);
        }
    }
    args
}

// ---------------------------------------------------------------------------------------------
// The checks on the workspace.

/// The library crates of the workspace: (member, source directory).
fn libraries() -> Vec<(String, PathBuf)> {
    let libs: Vec<(String, PathBuf)> = members()
        .into_iter()
        .filter_map(|m| lib_dir(&m).map(|d| (m, d)))
        .collect();
    assert!(libs.len() >= 8, "found only {} library crates", libs.len());
    libs
}

#[test]
fn every_library_crate_imports_down_its_layers() {
    let mut errors = Vec::new();
    for (member, dir) in libraries() {
        let lib = read_library(&member, &dir);
        if lib.modules.is_empty() {
            continue;
        }
        errors.extend(layering_violations(&lib));
    }
    assert!(
        errors.is_empty(),
        "imports against the layers:\n{}",
        errors.join("\n")
    );
}

/// `check(lexed code)` on every source file of the library crates but `skip`: the findings,
/// each prefixed with its file.
fn every_file(skip: &[&str], check: impl Fn(&str) -> Vec<String>) -> Vec<String> {
    let mut out = Vec::new();
    for (member, dir) in libraries() {
        if skip.contains(&member.as_str()) {
            continue;
        }
        for file in rs_files(&dir) {
            let lexed = lex(&std::fs::read_to_string(&file).unwrap_or_default());
            out.extend(
                check(&lexed.code)
                    .into_iter()
                    .map(|f| format!("{}:{f}", file.display())),
            );
        }
    }
    out
}

#[test]
fn no_function_is_longer_than_the_limit() {
    let errors = every_file(&["tests"], |code| {
        long_functions(code, MAX_FN_LINES)
            .into_iter()
            .map(|(line, name, n)| format!("{line}: fn {name} has {n} lines"))
            .collect()
    });
    assert!(
        errors.is_empty(),
        "functions over {MAX_FN_LINES} lines:\n{}",
        errors.join("\n")
    );
}

#[test]
fn no_string_errors_outside_tests() {
    let errors = every_file(&["tests"], |code| {
        string_errors(code)
            .into_iter()
            .map(|line| format!("{line}: Result<_, String>"))
            .collect()
    });
    assert!(
        errors.is_empty(),
        "untyped errors (give them an error type):\n{}",
        errors.join("\n")
    );
}

#[test]
fn libraries_do_not_print() {
    let errors = every_file(&MAY_PRINT, |code| {
        prints(code)
            .into_iter()
            .map(|(line, mac)| format!("{line}: {mac}"))
            .collect()
    });
    assert!(
        errors.is_empty(),
        "libraries report through callbacks, never print:\n{}",
        errors.join("\n")
    );
}

#[test]
fn every_library_crate_has_a_doctest_and_an_example() {
    let mut errors = Vec::new();
    for (member, dir) in libraries() {
        if NOT_LIBRARIES.iter().any(|(m, _)| *m == member) {
            continue;
        }
        let examples = rs_files(&root().join(&member).join("examples"));
        if examples.is_empty() {
            errors.push(format!("{member}: no examples/*.rs program"));
        }
        let doctest = rs_files(&dir).iter().any(|f| {
            let text = std::fs::read_to_string(f).unwrap_or_default();
            has_doctest(&text)
        });
        if !doctest {
            errors.push(format!("{member}: no doctest"));
        }
    }
    assert!(errors.is_empty(), "{}", errors.join("\n"));
}

/// Whether a file's doc comments open a Rust code block (```` ``` ````, ```` ```rust ````,
/// ```` ```no_run ````, …; not `text`, `sh`, `toml`, `ignore`, …).
fn has_doctest(text: &str) -> bool {
    let mut inside = false;
    for l in text.lines() {
        let t = l.trim_start();
        let Some(doc) = t.strip_prefix("//!").or_else(|| t.strip_prefix("///")) else {
            continue;
        };
        let Some(info) = doc.trim().strip_prefix("```") else {
            continue;
        };
        if inside {
            inside = false;
            continue;
        }
        inside = true;
        let rust = info
            .split(',')
            .map(str::trim)
            .all(|a| matches!(a, "" | "rust" | "no_run" | "should_panic" | "compile_fail"));
        if rust {
            return true;
        }
    }
    false
}

// ---------------------------------------------------------------------------------------------
// The checks on synthetic input: each must find what it is there to find.

/// A synthetic crate in a temporary directory: `lib.rs` and module files.
fn synthetic(name: &str, files: &[(&str, &str)]) -> Library {
    let dir = std::env::temp_dir().join(format!("phs-tidy-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (f, text) in files {
        let p = dir.join(f);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, text).unwrap();
    }
    read_library(name, &dir)
}

const LIB: &str = "//! A crate.\n//!\n//! ## Layers\n//!\n//! ```text\n//! top:\n//!     high — uses low\n//!     low  — the leaf\n//! ```\n\npub mod high;\npub mod low;\n#[cfg(test)]\nmod tests;\n\npub use low::Leaf;\n\npub fn helper() {}\n";

#[test]
fn an_upward_import_is_found() {
    let lib = synthetic(
        "up",
        &[
            ("lib.rs", LIB),
            ("high.rs", "use crate::low::Leaf;\npub struct High(Leaf);\n"),
            (
                "low.rs",
                "// crate::high in a comment is no import\npub struct Leaf;\nfn f() -> &'static str { \"a 'quoted' crate::high\" }\nuse crate::{high::High};\n#[cfg(test)]\nmod tests { use crate::high::High; }\n",
            ),
        ],
    );
    let v = layering_violations(&lib);
    assert_eq!(v.len(), 1, "{v:?}");
    assert!(
        v[0].contains("low.rs:4") && v[0].contains("names `high`"),
        "{v:?}"
    );
}

#[test]
fn a_serde_attribute_a_reexport_and_the_crate_root_count() {
    let lib = synthetic(
        "attr",
        &[
            ("lib.rs", LIB),
            ("high.rs", "pub fn f() { crate::helper() }\n"),
            (
                "low.rs",
                "#[derive(serde::Deserialize)]\npub struct Leaf(#[serde(deserialize_with = \"crate::high::f\")] f64);\nfn g(_: crate::Leaf) {}\n",
            ),
        ],
    );
    let v = layering_violations(&lib);
    assert_eq!(v.len(), 2, "{v:?}");
    assert!(
        v.iter()
            .any(|e| e.contains("high.rs:1") && e.contains("crate::helper")),
        "{v:?}"
    );
    assert!(
        v.iter()
            .any(|e| e.contains("low.rs:2") && e.contains("names `high`")),
        "{v:?}"
    );
}

#[test]
fn a_missing_or_unknown_module_in_the_layers_is_found() {
    let lib = synthetic(
        "missing",
        &[
            (
                "lib.rs",
                &LIB.replace("//!     low  — the leaf\n", "//!     lowe\n"),
            ),
            ("high.rs", ""),
            ("low.rs", ""),
        ],
    );
    let v = layering_violations(&lib);
    assert!(
        v.iter()
            .any(|e| e.contains("`lowe`, which lib.rs does not declare")),
        "{v:?}"
    );
    assert!(
        v.iter().any(|e| e.contains("module `low` is in no layer")),
        "{v:?}"
    );
    let lib = synthetic("none", &[("lib.rs", "pub mod a;\n"), ("a.rs", "")]);
    assert!(layering_violations(&lib)[0].contains("no `## Layers` section"));
}

#[test]
fn long_functions_and_string_errors_are_found() {
    let body = "    let x = 1;\n".repeat(MAX_FN_LINES);
    let src = format!(
        "fn short() -> Result<(), Error> {{ Ok(()) }}\n\
         pub(crate) fn long(a: &[u8]) -> Result<Vec<u8>, String> {{\n{body}    let s = \"}}\";\n    Ok(a.to_vec())\n}}\n\
         #[cfg(test)]\nmod tests {{ fn t() -> Result<(), String> {{ Ok(()) }} }}\n"
    );
    let lexed = lex(&src);
    let long = long_functions(&lexed.code, MAX_FN_LINES);
    assert_eq!(long, vec![(2, "long".to_string(), MAX_FN_LINES + 4)]);
    assert_eq!(string_errors(&lexed.code), vec![2]);
}

#[test]
fn printing_is_found_outside_tests() {
    let src = "fn f() {\n    eprintln!(\"progress\");\n    let s = \"println!(x)\";\n}\n\
               // println!(\"in a comment\")\n#[cfg(test)]\nmod tests { fn t() { println!(\"ok\"); } }\n";
    assert_eq!(prints(&lex(src).code), vec![(2, "eprintln!")]);
}
