//! Source-hygiene checks ("tidy", as in rust-analyzer): run by `cargo test` through the
//! `#[test]` at the bottom, and by `cargo xtask tidy`.
//!
//! - Every `.rs` file under the crates' `src/` has a `//!` module doc before its first item
//!   (inner attributes and plain comments may come first).
//! - `fewha-core/src`, outside `#[cfg(test)]` items: no `std::`, no `extern crate std` or
//!   `extern crate alloc`; no `mul_add` or `reduce_add` (not bit-stable across targets); no
//!   `.unwrap()`, `.expect(`, `panic!(`, `todo!(`, `unimplemented!(`.
//! - Every `.rs` file of the workspace (outside `target/` and hidden directories): no trailing
//!   whitespace, no tabs.
//! - Every text file (`.rs`, `.wgsl`, `.md`, `.toml`, and `.ci/run`): each reference to a
//!   section of the design document (`docs/design.md`, a space, the section sign and a number
//!   such as 3 or 3.7) names a heading of `docs/design.md` that starts with that number
//!   (`## 3. ...`, `### 3.7 ...`); the capitalised name of the design file that used to live
//!   outside the repository is not cited at all.
//! - Every test named in `docs/reliability.md` (a code span `FILE.rs::test_name`, the file
//!   relative to the root) exists: the file is there and defines `fn test_name`.
//!
//! The core checks look at code only: comments (doc comments included, so doc tests may unwrap)
//! and the contents of string and char literals are blanked first. An item marked
//! `#[cfg(test)]` (a test module, an `extern crate std;`, a helper) is blanked up to its `;` or
//! its closing brace; `#![cfg(test)]` blanks the whole file.

use std::fmt;
use std::fs;
use std::path::{Path, PathBuf};

/// Directories (relative to the root) whose `.rs` files need a `//!` module doc.
const DOC_DIRS: &[&str] = &["fewha-core/src", "fewha-host/src", "fewha-cli/src", "fewha-gpu/src", "xtask/src"];

/// The no_std, panic-free core.
const CORE_DIR: &str = "fewha-core/src";

/// The design document, relative to the root.
const DESIGN_DOC: &str = "docs/design.md";

/// A reference to one of its sections: the path, a space and the section sign, then the
/// number. (Built with `concat!` so that this file does not cite a section itself.)
const SECTION_REF: &str = concat!("docs/design.md", " ", "\u{a7}");

/// The capitalised name of the old design file, outside the repository: never cited. (Split
/// so that this file does not match itself.)
const OLD_DESIGN: &str = concat!("DES", "IGN");

/// The reliability catalogue, relative to the root.
const RELIABILITY_DOC: &str = "docs/reliability.md";

/// Extensions of the text files whose design references are checked.
const TEXT_EXTENSIONS: &[&str] = &[".rs", ".wgsl", ".md", ".toml"];

/// Text files without one of those extensions whose references are checked too (hidden
/// directories are not walked).
const EXTRA_TEXT_FILES: &[&str] = &[".ci/run"];

/// One finding, shown as `path:line: message`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Problem {
    /// The file, relative to the workspace root.
    pub path: PathBuf,
    /// 1-based line.
    pub line: usize,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}: {}", self.path.display(), self.line, self.message)
    }
}

/// Runs every check over the workspace at `root`.
pub fn check_all(root: &Path) -> Vec<Problem> {
    let mut files = Vec::new();
    walk(root, &mut files, &|name| name.ends_with(".rs"));
    files.sort();
    let mut problems = check_docs(root);
    for file in files {
        let rel = file.strip_prefix(root).unwrap_or(&file).to_path_buf();
        let text = match fs::read_to_string(&file) {
            Ok(text) => text,
            Err(err) => {
                problems.push(Problem { path: rel, line: 0, message: format!("cannot read: {err}") });
                continue;
            }
        };
        problems.extend(check_whitespace(&rel, &text));
        if DOC_DIRS.iter().any(|dir| rel.starts_with(dir)) {
            problems.extend(check_module_doc(&rel, &text));
        }
        if rel.starts_with(CORE_DIR) {
            problems.extend(check_core(&rel, &text));
        }
    }
    problems
}

/// The documentation checks: design references in every text file, the tests named by the
/// reliability catalogue.
fn check_docs(root: &Path) -> Vec<Problem> {
    let mut problems = Vec::new();
    let sections = match fs::read_to_string(root.join(DESIGN_DOC)) {
        Ok(text) => design_sections(&text),
        Err(err) => {
            problems.push(problem(Path::new(DESIGN_DOC), 0, &format!("cannot read: {err}")));
            Vec::new()
        }
    };
    let mut files = Vec::new();
    walk(root, &mut files, &|name| TEXT_EXTENSIONS.iter().any(|ext| name.ends_with(ext)));
    files.extend(EXTRA_TEXT_FILES.iter().map(|f| root.join(f)).filter(|f| f.is_file()));
    files.sort();
    for file in files {
        let rel = file.strip_prefix(root).unwrap_or(&file).to_path_buf();
        match fs::read_to_string(&file) {
            Ok(text) => problems.extend(check_design_references(&rel, &text, &sections)),
            Err(err) => problems.push(Problem { path: rel, line: 0, message: format!("cannot read: {err}") }),
        }
    }
    match fs::read_to_string(root.join(RELIABILITY_DOC)) {
        Ok(text) => problems.extend(check_reliability_tests(Path::new(RELIABILITY_DOC), &text, |file| {
            fs::read_to_string(root.join(file)).ok()
        })),
        Err(err) => problems.push(problem(Path::new(RELIABILITY_DOC), 0, &format!("cannot read: {err}"))),
    }
    problems
}

/// The section numbers of the design document's headings: `## 3. The mathematics` gives
/// `3`, `### 3.7 The system` gives `3.7` (the first word of a markdown heading, without a
/// trailing `.`, when it is dot-separated digits). Fenced code blocks are skipped.
pub fn design_sections(text: &str) -> Vec<String> {
    let mut sections = Vec::new();
    let mut fenced = false;
    for line in text.lines() {
        let t = line.trim_start();
        if t.starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if fenced || !t.starts_with('#') {
            continue;
        }
        let Some(title) = t.trim_start_matches('#').strip_prefix(' ') else {
            continue;
        };
        let word = title.split_whitespace().next().unwrap_or("");
        let number = word.strip_suffix('.').unwrap_or(word);
        if is_section_number(number) {
            sections.push(number.to_string());
        }
    }
    sections
}

/// Dot-separated non-empty runs of digits: `3`, `3.7`, `4.10`.
fn is_section_number(s: &str) -> bool {
    !s.is_empty() && s.split('.').all(|part| !part.is_empty() && part.chars().all(|c| c.is_ascii_digit()))
}

/// Every design-section reference in `text` names one of `sections`; the old design file
/// is not cited.
pub fn check_design_references(path: &Path, text: &str, sections: &[String]) -> Vec<Problem> {
    let mut problems = Vec::new();
    for (i, line) in text.split('\n').enumerate() {
        for (at, _) in line.match_indices(SECTION_REF) {
            let rest = &line[at + SECTION_REF.len()..];
            let end = rest.find(|c: char| !(c.is_ascii_digit() || c == '.')).unwrap_or(rest.len());
            let number = rest[..end].trim_end_matches('.');
            if !is_section_number(number) {
                problems.push(problem(
                    path,
                    i + 1,
                    &format!("`{SECTION_REF}` without a section number (write e.g. `{SECTION_REF}3.7`)"),
                ));
            } else if !sections.iter().any(|s| s == number) {
                problems.push(problem(
                    path,
                    i + 1,
                    &format!("`{SECTION_REF}{number}`: {DESIGN_DOC} has no such heading"),
                ));
            }
        }
        for (at, _) in line.match_indices(OLD_DESIGN) {
            let before = line[..at].chars().next_back();
            let after = line[at + OLD_DESIGN.len()..].chars().next();
            let ident = |c: Option<char>| c.is_some_and(|c| c.is_alphanumeric() || c == '_');
            if !ident(before) && !ident(after) {
                problems.push(problem(
                    path,
                    i + 1,
                    &format!("`{OLD_DESIGN}` cites a file outside the repository (cite `{SECTION_REF}N.M`)"),
                ));
            }
        }
    }
    problems
}

/// Every test the reliability catalogue names (a code span `FILE.rs::test_name`, or
/// `FILE.rs::module::test_name`) exists: `read(FILE)` gives the file, which defines
/// `fn test_name`. A catalogue that names no test is a problem too.
pub fn check_reliability_tests(path: &Path, text: &str, read: impl Fn(&str) -> Option<String>) -> Vec<Problem> {
    let mut problems = Vec::new();
    let mut named = 0usize;
    for (i, line) in text.split('\n').enumerate() {
        for (k, span) in line.split('`').enumerate() {
            if k % 2 == 0 {
                continue; // outside a code span
            }
            let Some((file, item)) = span.split_once(".rs::") else {
                continue;
            };
            let file = format!("{file}.rs");
            let name = item.rsplit("::").next().unwrap_or(item);
            let plausible = |s: &str, extra: &[char]| {
                !s.is_empty() && s.chars().all(|c| c.is_alphanumeric() || c == '_' || extra.contains(&c))
            };
            if !plausible(&file, &['/', '.', '-']) || !plausible(item, &[':']) || name.is_empty() {
                continue;
            }
            named += 1;
            match read(&file) {
                None => problems.push(problem(path, i + 1, &format!("`{span}`: no file {file}"))),
                Some(source) if !defines_fn(&source, name) => {
                    problems.push(problem(path, i + 1, &format!("`{span}`: {file} has no `fn {name}`")))
                }
                Some(_) => {}
            }
        }
    }
    if named == 0 {
        problems.push(problem(path, 1, "names no test (`FILE.rs::test_name` in backticks)"));
    }
    problems
}

/// Whether `source` has `fn name` followed by something other than an identifier character.
fn defines_fn(source: &str, name: &str) -> bool {
    let pattern = format!("fn {name}");
    source.match_indices(&pattern).any(|(at, _)| {
        let after = source[at + pattern.len()..].chars().next();
        let before = source[..at].chars().next_back();
        !after.is_some_and(|c| c.is_alphanumeric() || c == '_')
            && !before.is_some_and(|c| c.is_alphanumeric() || c == '_')
    })
}

/// Collects the files under `dir` whose name passes `keep`, skipping `target` and hidden
/// directories.
fn walk(dir: &Path, out: &mut Vec<PathBuf>, keep: &dyn Fn(&str) -> bool) {
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        let name = entry.file_name();
        let name = name.to_string_lossy();
        let Ok(kind) = entry.file_type() else {
            continue;
        };
        if kind.is_dir() {
            if name != "target" && !name.starts_with('.') {
                walk(&path, out, keep);
            }
        } else if kind.is_file() && keep(&name) {
            out.push(path);
        }
    }
}

/// No trailing whitespace, no tabs.
pub fn check_whitespace(path: &Path, text: &str) -> Vec<Problem> {
    let mut problems = Vec::new();
    for (i, line) in text.split('\n').enumerate() {
        if line.contains('\t') {
            problems.push(problem(path, i + 1, "tab character (use spaces; `\\t` in strings)"));
        }
        if line.ends_with([' ', '\t', '\r']) {
            problems.push(problem(path, i + 1, "trailing whitespace"));
        }
    }
    problems
}

/// A `//!` (or `/*!`) module doc before the first item.
pub fn check_module_doc(path: &Path, text: &str) -> Option<Problem> {
    let mut lines = text.lines().enumerate();
    let mut in_block_comment = false;
    while let Some((i, line)) = lines.next() {
        let t = line.trim();
        if in_block_comment {
            in_block_comment = !t.contains("*/");
            continue;
        }
        if t.is_empty() {
            continue;
        }
        if t.starts_with("//!") || t.starts_with("/*!") {
            return None;
        }
        if t.starts_with("#![") {
            // An inner attribute, perhaps over several lines.
            let mut depth = bracket_balance(t);
            while depth > 0 {
                match lines.next() {
                    Some((_, more)) => depth += bracket_balance(more),
                    None => break,
                }
            }
            continue;
        }
        if t.starts_with("//") && !t.starts_with("///") {
            continue;
        }
        if t.starts_with("/*") && !t.starts_with("/**") {
            in_block_comment = !t.contains("*/");
            continue;
        }
        return Some(problem(path, i + 1, "missing `//!` module doc before the first item"));
    }
    Some(problem(path, 1, "missing `//!` module doc (file has no items)"))
}

fn bracket_balance(line: &str) -> i64 {
    line.chars().fold(0, |d, c| match c {
        '[' => d + 1,
        ']' => d - 1,
        _ => d,
    })
}

/// The core's rules, on code outside `#[cfg(test)]` items.
pub fn check_core(path: &Path, text: &str) -> Vec<Problem> {
    let code = blank_test_items(&strip_comments_and_literals(text));
    let mut problems = Vec::new();
    for (i, line) in code.split('\n').enumerate() {
        let n = i + 1;
        if find_word(line, "std::") {
            problems.push(problem(path, n, "`std::` in the no_std core (use `core::`)"));
        }
        let words: Vec<&str> =
            line.split(|c: char| !(c.is_alphanumeric() || c == '_')).filter(|w| !w.is_empty()).collect();
        for pair in words.windows(3) {
            if pair[0] == "extern" && pair[1] == "crate" && (pair[2] == "std" || pair[2] == "alloc") {
                problems.push(problem(
                    path,
                    n,
                    &format!("`extern crate {}` in the core (no std, no alloc outside tests)", pair[2]),
                ));
            }
        }
        for pattern in [".mul_add(", "::mul_add("] {
            if line.contains(pattern) {
                problems.push(problem(path, n, "`mul_add` in the core (fused on some targets only: not bit-stable)"));
            }
        }
        if find_word(line, "reduce_add(") {
            problems.push(problem(
                path,
                n,
                "`reduce_add` in the core (summation order differs by target; sum in the core's fixed order)",
            ));
        }
        for pattern in [".unwrap()", ".expect("] {
            if line.contains(pattern) {
                problems.push(problem(path, n, &format!("`{pattern}` in the core outside tests (return a Result)")));
            }
        }
        for pattern in ["panic!(", "todo!(", "unimplemented!("] {
            if find_word(line, pattern) {
                problems.push(problem(
                    path,
                    n,
                    &format!("`{pattern}` in the core outside tests (the step never panics)"),
                ));
            }
        }
    }
    problems
}

/// Whether `pattern` occurs in `line` not preceded by an identifier character.
fn find_word(line: &str, pattern: &str) -> bool {
    line.match_indices(pattern)
        .any(|(at, _)| !line[..at].chars().next_back().is_some_and(|c| c.is_alphanumeric() || c == '_'))
}

fn problem(path: &Path, line: usize, message: &str) -> Problem {
    Problem { path: path.to_path_buf(), line, message: message.to_string() }
}

/// Replaces comments and the contents of string and char literals with spaces, keeping the
/// newlines (so line numbers stay) and the quotes.
pub fn strip_comments_and_literals(text: &str) -> String {
    let chars: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let blank = |c: char| if c == '\n' { '\n' } else { ' ' };
    let is_ident = |c: char| c.is_alphanumeric() || c == '_';
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        let next = chars.get(i + 1).copied();
        if c == '/' && next == Some('/') {
            while i < chars.len() && chars[i] != '\n' {
                out.push(' ');
                i += 1;
            }
        } else if c == '/' && next == Some('*') {
            let mut depth = 0usize;
            while i < chars.len() {
                if chars[i] == '/' && chars.get(i + 1) == Some(&'*') {
                    depth += 1;
                    out.push_str("  ");
                    i += 2;
                } else if chars[i] == '*' && chars.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    out.push_str("  ");
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    out.push(blank(chars[i]));
                    i += 1;
                }
            }
        } else if c == 'r'
            && matches!(next, Some('"') | Some('#'))
            && raw_prefix_ok(&chars, i, is_ident)
            && raw_string_hashes(&chars, i + 1).is_some()
        {
            // r"..." or r#"..."#
            let hashes = raw_string_hashes(&chars, i + 1).unwrap_or(0);
            for _ in 0..(1 + hashes) {
                out.push(chars[i]);
                i += 1;
            }
            out.push('"');
            i += 1;
            while i < chars.len() {
                if chars[i] == '"' && (1..=hashes).all(|k| chars.get(i + k) == Some(&'#')) {
                    out.push('"');
                    i += 1;
                    for _ in 0..hashes {
                        out.push('#');
                        i += 1;
                    }
                    break;
                }
                out.push(blank(chars[i]));
                i += 1;
            }
        } else if c == '"' {
            out.push('"');
            i += 1;
            while i < chars.len() {
                if chars[i] == '\\' {
                    out.push(' ');
                    i += 1;
                    if i < chars.len() {
                        out.push(blank(chars[i]));
                        i += 1;
                    }
                } else if chars[i] == '"' {
                    out.push('"');
                    i += 1;
                    break;
                } else {
                    out.push(blank(chars[i]));
                    i += 1;
                }
            }
        } else if c == '\'' {
            // A char literal ('x', '\n', '\u{..}', '\'') or a lifetime / label ('a).
            let end = if next == Some('\\') {
                (i + 3..chars.len()).find(|&k| chars[k] == '\'')
            } else if chars.get(i + 2) == Some(&'\'') {
                Some(i + 2)
            } else {
                None
            };
            match end {
                Some(end) => {
                    out.push('\'');
                    for _ in i + 1..end {
                        out.push(' ');
                    }
                    out.push('\'');
                    i = end + 1;
                }
                None => {
                    out.push('\'');
                    i += 1;
                }
            }
        } else {
            out.push(c);
            i += 1;
        }
    }
    out
}

/// `r` at `i` starts a raw string if it is not the end of an identifier (`br` is fine).
fn raw_prefix_ok(chars: &[char], i: usize, is_ident: impl Fn(char) -> bool) -> bool {
    match i.checked_sub(1).map(|k| chars[k]) {
        None => true,
        Some('b') | Some('c') => !i.checked_sub(2).map(|k| chars[k]).is_some_and(&is_ident),
        Some(p) => !is_ident(p),
    }
}

/// The number of `#` between `r` and the opening quote starting at `i`, if a quote follows.
fn raw_string_hashes(chars: &[char], i: usize) -> Option<usize> {
    let mut k = i;
    while chars.get(k) == Some(&'#') {
        k += 1;
    }
    (chars.get(k) == Some(&'"')).then_some(k - i)
}

/// Blanks every item marked `#[cfg(test)]` (up to its `;` or its closing brace); blanks the
/// whole text when it has `#![cfg(test)]`. Works on stripped code.
pub fn blank_test_items(code: &str) -> String {
    let mut chars: Vec<char> = code.chars().collect();
    let blank = |c: &mut char| {
        if *c != '\n' {
            *c = ' ';
        }
    };
    if code.contains("#![cfg(test)]") {
        chars.iter_mut().for_each(blank);
        return chars.into_iter().collect();
    }
    let marker: Vec<char> = "#[cfg(test)]".chars().collect();
    let mut i = 0;
    while i + marker.len() <= chars.len() {
        if chars[i..i + marker.len()] != marker[..] {
            i += 1;
            continue;
        }
        // Skip the marker, whitespace and further outer attributes.
        let mut k = i + marker.len();
        loop {
            while k < chars.len() && chars[k].is_whitespace() {
                k += 1;
            }
            if chars.get(k) == Some(&'#') && chars.get(k + 1) == Some(&'[') {
                let mut depth = 0i64;
                while k < chars.len() {
                    match chars[k] {
                        '[' => depth += 1,
                        ']' => depth -= 1,
                        _ => {}
                    }
                    k += 1;
                    if depth == 0 {
                        break;
                    }
                }
            } else {
                break;
            }
        }
        // The item: to a `;` outside braces, or to the brace that closes its first `{`.
        let mut depth = 0i64;
        let mut end = chars.len();
        while k < chars.len() {
            match chars[k] {
                '{' => depth += 1,
                '}' => {
                    depth -= 1;
                    if depth == 0 {
                        end = k + 1;
                        break;
                    }
                    if depth < 0 {
                        // The attribute was on something inside a block (a field, a
                        // statement); stop at the enclosing block's end.
                        end = k;
                        break;
                    }
                }
                ';' if depth == 0 => {
                    end = k + 1;
                    break;
                }
                _ => {}
            }
            k += 1;
        }
        chars[i..end].iter_mut().for_each(blank);
        i = end;
    }
    chars.into_iter().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The gate: the workspace is tidy.
    #[test]
    fn workspace_is_tidy() {
        let root = crate::workspace_root();
        let problems = check_all(&root);
        let listed: Vec<String> = problems.iter().map(ToString::to_string).collect();
        assert!(
            problems.is_empty(),
            "tidy found {} problem(s) in {}:\n{}",
            problems.len(),
            root.display(),
            listed.join("\n")
        );
    }

    fn p() -> &'static Path {
        Path::new("fewha-core/src/x.rs")
    }

    fn lines_of(problems: &[Problem]) -> Vec<usize> {
        problems.iter().map(|q| q.line).collect()
    }

    #[test]
    fn module_doc_after_attributes_and_comments() {
        let ok = "// SPDX\n#![no_std]\n#![cfg_attr(\n    test,\n    allow(x)\n)]\n\n//! Doc.\nfn f() {}\n";
        assert_eq!(check_module_doc(p(), ok), None);
        assert_eq!(check_module_doc(p(), "/*! Doc. */\nfn f() {}\n"), None);
    }

    #[test]
    fn module_doc_missing() {
        let bad = "#![no_std]\n/// An item doc is not a module doc.\nfn f() {}\n//! late\n";
        assert_eq!(check_module_doc(p(), bad).map(|q| q.line), Some(2));
        assert_eq!(check_module_doc(p(), "").map(|q| q.line), Some(1));
    }

    #[test]
    fn whitespace() {
        let text = "fn f() {}\nfn g() {} \n\tfn h() {}\r\nok\n";
        assert_eq!(lines_of(&check_whitespace(p(), text)), vec![2, 3, 3]);
    }

    #[test]
    fn stripping_keeps_lines_and_blanks_literals() {
        let text = "let s = \"a.unwrap() // b\"; // c.unwrap()\n/* std::x\n*/ let c = '\"'; let l: &'a u8;\nlet r = r#\"std::\"#;\n";
        let code = strip_comments_and_literals(text);
        assert_eq!(code.lines().count(), text.lines().count());
        assert!(!code.contains("unwrap"));
        assert!(!code.contains("std"));
        assert!(code.contains("&'a u8"));
        assert!(code.contains("let r = r#\""));
    }

    #[test]
    fn core_rules() {
        let text = "\
use std::vec::Vec;
use core::f32;
extern crate alloc;
let y = a.mul_add(b, c);
let z = f32::mul_add(a, b, c);
let s = v.reduce_add();
let q = x.unwrap();
let r = x.expect(\"msg\");
panic!(\"no\");
todo!();
unimplemented!();
let ok = x.unwrap_or(0) + y.unwrap_or_default();
/// x.unwrap() in a doc test is fine
";
        assert_eq!(lines_of(&check_core(p(), text)), vec![1, 3, 4, 5, 6, 7, 8, 9, 10, 11]);
    }

    #[test]
    fn core_rules_skip_cfg_test_items() {
        let text = "\
#![no_std]
#[cfg(test)]
extern crate std;

pub fn f(x: Option<u8>) -> u8 {
    x.unwrap_or(0)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use std::vec::Vec;
    #[test]
    fn t() {
        let v: Vec<u8> = Vec::new();
        assert!(v.first().is_none());
        Some(1).unwrap();
    }
}

pub fn g(x: Option<u8>) -> u8 {
    x.unwrap()
}
";
        assert_eq!(lines_of(&check_core(p(), text)), vec![22]);
        assert!(check_core(p(), "#![cfg(test)]\nuse std::x;\n").is_empty());
    }

    #[test]
    fn design_sections_are_numbered_headings() {
        let doc = "\
# fewha - design
## 1. The problem
## 3. The mathematics
### 3.7 The system in three phases
### 3.10 More
#### Notes
```text
## 9. inside a fence
```
##no space
Text ## 8. not a heading
";
        assert_eq!(design_sections(doc), vec!["1", "3", "3.7", "3.10"]);
    }

    #[test]
    fn design_references_resolve() {
        let sections: Vec<String> = ["2", "3", "3.7"].iter().map(|s| s.to_string()).collect();
        let r = SECTION_REF;
        let text = format!(
            "\
//! The phases of {r}3.7 and the grid of {r}2.
//! ({r}3; {r}3.7.)
//! {r}3.8 is not a heading.
//! {r}4 neither, and {r}2 is fine.
//! {r} has no number.
//! See {old}.md, {old} 3.7 and the {old}'s phases.
let {old}_REF = 1; // an identifier is not a citation
",
            old = OLD_DESIGN
        );
        assert_eq!(lines_of(&check_design_references(p(), &text, &sections)), vec![3, 4, 5, 6, 6, 6]);
        assert!(check_design_references(p(), "no references\n", &[]).is_empty());
    }

    #[test]
    fn reliability_tests_exist() {
        let doc = "\
| fault | result | test |
|---|---|---|
| a | `Ok` | `tests/tests/a.rs::first_test`, `tests/tests/a.rs::missing_test` |
| b | `Err(X)` | `tests/tests/gone.rs::any_test` |
| c | ok | `crate/src/m.rs::tests::unit_test` and `tests/tests/a.rs::first` |
| d | plain `code` and `tests/tests/a.rs` alone are not test names | |
";
        let read = |file: &str| match file {
            "tests/tests/a.rs" => Some("#[test]\nfn first_test() {}\nfn first_test_helper() {}\n".to_string()),
            "crate/src/m.rs" => Some("mod tests {\n    #[test]\n    fn unit_test() {}\n}\n".to_string()),
            _ => None,
        };
        let problems = check_reliability_tests(p(), doc, read);
        assert_eq!(lines_of(&problems), vec![3, 4, 5], "{problems:?}");
        assert!(problems[0].message.contains("missing_test"));
        assert!(problems[1].message.contains("no file"));
        assert!(problems[2].message.contains("fn first`"), "a prefix of another name does not count");
        assert_eq!(lines_of(&check_reliability_tests(p(), "no tests here\n", read)), vec![1]);
    }
}
