//! Source-hygiene checks ("tidy", as in rust-analyzer) for what the compiler and clippy cannot
//! see: run by `cargo test` through the `#[test]` at the bottom, and by `cargo xtask tidy`.
//!
//! - Every `.rs` file under the crates' `src/` has a `//!` module doc before its first item
//!   (inner attributes and plain comments may come first).
//! - The no_std crates (`fewha-core`, `fewha-smp`): `extern crate std` or `extern crate alloc`
//!   only directly under `#[cfg(test)]`.
//! - Every `.rs` file of the workspace (outside `target/` and hidden directories): no trailing
//!   whitespace, no tabs.
//! - Every text file (`.rs`, `.wgsl`, `.md`, `.toml`, and `.ci/run`): each reference to a
//!   section of the design document (`docs/design.md`, a space, the section sign and a number
//!   such as 3 or 3.7) names a heading of `docs/design.md` that starts with that number
//!   (`## 3. ...`, `### 3.7 ...`); the capitalised name of the design file that used to live
//!   outside the repository is not cited at all; every `cargo xtask COMMAND --flag` names a
//!   declared command and flag ([`crate::docs::check_command_lines`]).
//! - Every test named in `docs/reliability.md` (a code span `FILE.rs::test_name`, the file
//!   relative to the root) exists: the file is there and defines `fn test_name`.
//! - The generated blocks of the docs (the xtask command table, the arena table) are up to
//!   date ([`crate::docs::check`]).
//!
//! What clippy checks is clippy's, with warnings denied in `cargo xtask test`: no `std::` where
//! `core::` has the item in the no_std crates (`clippy::std_instead_of_core` and its kin, crate
//! attributes); no `unwrap`, `expect` or `panic!` in the core (crate attributes; `todo!` and
//! `unimplemented!` workspace-wide); no `mul_add` (f32, f64, libm, `wide`) or `wide`'s
//! `reduce_add` in the core (`disallowed-methods` in `fewha-core/clippy.toml`). A `std::` path
//! outside the core's tests does not compile at all.

use std::fmt;
use std::fs;
use std::path::{Path, PathBuf};

/// Directories (relative to the root) whose `.rs` files need a `//!` module doc.
const DOC_DIRS: &[&str] = &["fewha-core/src", "fewha-host/src", "fewha-cli/src", "fewha-gpu/src", "xtask/src"];

/// The no_std crates' sources: no `std` or `alloc` outside tests.
const NO_STD_DIRS: &[&str] = &["fewha-core/src", "fewha-smp/src"];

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
        if NO_STD_DIRS.iter().any(|dir| rel.starts_with(dir)) {
            problems.extend(check_no_std(&rel, &text));
        }
    }
    problems.extend(crate::docs::check(root));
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
            Ok(text) => {
                problems.extend(check_design_references(&rel, &text, &sections));
                problems.extend(crate::docs::check_command_lines(&rel, &text));
            }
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
pub fn walk(dir: &Path, out: &mut Vec<PathBuf>, keep: &dyn Fn(&str) -> bool) {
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

/// `extern crate std` and `extern crate alloc` only on the line after `#[cfg(test)]`.
pub fn check_no_std(path: &Path, text: &str) -> Vec<Problem> {
    let mut problems = Vec::new();
    let mut previous = "";
    for (i, line) in text.split('\n').enumerate() {
        let t = line.trim();
        for krate in ["std", "alloc"] {
            let declared = t.strip_prefix("extern crate ").and_then(|rest| rest.strip_prefix(krate));
            if declared.is_some_and(|rest| rest.starts_with([';', ' '])) && previous != "#[cfg(test)]" {
                problems.push(problem(
                    path,
                    i + 1,
                    &format!("`extern crate {krate}` in a no_std crate, not under `#[cfg(test)]`"),
                ));
            }
        }
        if !t.is_empty() {
            previous = t;
        }
    }
    problems
}

fn problem(path: &Path, line: usize, message: &str) -> Problem {
    Problem { path: path.to_path_buf(), line, message: message.to_string() }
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
    fn no_std_crates_declare_std_only_for_tests() {
        let text = "\
#![no_std]
#[cfg(test)]
extern crate std;
extern crate alloc;
mod tests {
    #[cfg(test)]

    extern crate alloc;
}
extern crate std as s;
// extern crate std; in a comment
extern crate stdx;
";
        assert_eq!(lines_of(&check_no_std(p(), text)), vec![4, 10]);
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
