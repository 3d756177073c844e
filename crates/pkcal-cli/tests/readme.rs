//! Every command example in the README runs and prints what the README shows, so that no
//! figure there can drift from the binary.
//!
//! The examples are the README's ```` ```console ```` blocks: `$ ` lines are commands, the
//! lines after one are its output (stdout and stderr as a terminal shows them). Blocks run
//! in README order in one temporary folder holding a copy of the repository's
//! `examples/`, so a file written by one example is there for
//! the next. trycmd runs one binary per command, but the README's examples use the shell
//! (`sed`, `cat`, pipes), so each command goes to `sh -c` here and the comparison, with its
//! `...` (any lines) and `[..]` (any text in a line) wildcards, is left to snapbox, trycmd's
//! engine. Timing-dependent output is written with wildcards in the README itself.

use std::path::Path;
use std::process::Command;

/// One `$ ` command of a console block, with its line in the README and its output.
struct Example {
    line: usize,
    command: String,
    expected: String,
}

fn examples(readme: &str) -> Vec<Example> {
    let mut out: Vec<Example> = Vec::new();
    let mut in_console = false;
    for (k, text) in readme.lines().enumerate() {
        if text.trim_start().starts_with("```") {
            in_console = !in_console && text.trim() == "```console";
            continue;
        }
        if !in_console {
            continue;
        }
        if let Some(command) = text.strip_prefix("$ ") {
            out.push(Example {
                line: k + 1,
                command: command.to_owned(),
                expected: String::new(),
            });
        } else if let Some(last) = out.last_mut() {
            last.expected.push_str(text);
            last.expected.push('\n');
        }
    }
    out
}

fn run(example: &Example, dir: &Path, bin_dir: &Path) -> (bool, String) {
    let path = format!(
        "{}:{}",
        bin_dir.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let output = Command::new("sh")
        .arg("-c")
        .arg(format!("{} 2>&1", example.command))
        .current_dir(dir)
        .env("PATH", path)
        .output()
        .expect("sh runs");
    (
        output.status.success(),
        String::from_utf8_lossy(&output.stdout).into_owned(),
    )
}

/// The repository's `examples/` files, which README examples read as `examples/NAME`.
fn copy_examples(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("examples folder");
    for entry in std::fs::read_dir(from).expect("examples/").flatten() {
        if entry.file_type().is_ok_and(|t| t.is_file()) {
            std::fs::copy(entry.path(), to.join(entry.file_name())).expect("copy an example");
        }
    }
}

#[test]
fn every_readme_example_prints_what_the_readme_shows() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let readme = std::fs::read_to_string(root.join("README.md")).expect("README.md");
    let examples = examples(&readme);
    assert!(
        examples.len() >= 10,
        "only {} console examples found in the README",
        examples.len()
    );
    let dir = tempfile::tempdir().expect("temporary folder");
    copy_examples(&root.join("examples"), &dir.path().join("examples"));
    let bin = Path::new(env!("CARGO_BIN_EXE_pkcal"));
    let bin_dir = bin.parent().expect("the binary's folder");
    let mut failures = Vec::new();
    for example in &examples {
        let (ok, actual) = run(example, dir.path(), bin_dir);
        let name = format!("README.md:{}: $ {}", example.line, example.command);
        let matched = snapbox::Assert::new().try_eq(
            Some(&name),
            actual.clone().into(),
            example.expected.clone().into(),
        );
        if !ok || matched.is_err() {
            failures.push(format!(
                "{name}\n  exit ok: {ok}\n--- README shows ---\n{}--- the binary prints ---\n{actual}",
                example.expected
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} README examples differ:\n\n{}",
        failures.len(),
        examples.len(),
        failures.join("\n")
    );
}
