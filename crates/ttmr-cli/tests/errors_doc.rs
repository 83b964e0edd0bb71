//! docs/errors.md kept honest: every row of its table is run through the built `ttmr`, in a fresh
//! folder holding the doc's input files, and must exit with the status shown and print exactly
//! the first line of stderr shown. The doc says how to add a row.

mod support;

use std::path::Path;
use std::process::Command;
use support::{read, stderr, temp_dir};

/// One row of the table.
struct Row {
    family: String,
    command: String,
    exit: i32,
    message: String,
}

/// A cell's text: the code span's content (`` `` x `` `` or `` `x` ``), `\|` read as `|`.
fn cell(text: &str) -> String {
    let text = text.trim();
    let inner = text
        .strip_prefix("`` ")
        .and_then(|t| t.strip_suffix(" ``"))
        .or_else(|| text.strip_prefix('`').and_then(|t| t.strip_suffix('`')))
        .unwrap_or(text);
    inner.replace("\\|", "|")
}

/// Splits a table line on the `|` that are not escaped.
fn cells(line: &str) -> Vec<String> {
    let mut cells = Vec::new();
    let mut current = String::new();
    let mut chars = line.trim().trim_start_matches('|').chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '\\' if chars.peek() == Some(&'|') => {
                current.push_str("\\|");
                chars.next();
            }
            '|' => cells.push(std::mem::take(&mut current)),
            c => current.push(c),
        }
    }
    if !current.trim().is_empty() {
        cells.push(current);
    }
    cells
}

/// The rows of the table under `## The table`.
fn rows(doc: &str) -> Vec<Row> {
    let section = &doc[doc.find("## The table").expect("## The table")..];
    let section = &section[..section[3..].find("\n## ").map_or(section.len(), |i| i + 3)];
    section
        .lines()
        .filter(|l| l.starts_with('|'))
        .skip(2) // the header and its rule
        .map(|line| {
            let cells = cells(line);
            assert_eq!(cells.len(), 4, "a row needs 4 cells: {line}");
            Row {
                family: cells[0].trim().to_string(),
                command: cell(&cells[1]),
                exit: cells[2].trim().parse().expect("exit status"),
                message: cell(&cells[3]),
            }
        })
        .collect()
}

/// The input files: (name, text) of every fenced block whose info string has `file=NAME`.
fn input_files(doc: &str) -> Vec<(String, String)> {
    let mut files = Vec::new();
    let mut lines = doc.lines();
    while let Some(line) = lines.next() {
        let Some(info) = line.strip_prefix("```") else {
            continue;
        };
        let Some(name) = info
            .split_whitespace()
            .find_map(|w| w.strip_prefix("file="))
        else {
            // Skip over a block without a name.
            for inner in lines.by_ref() {
                if inner.starts_with("```") {
                    break;
                }
            }
            continue;
        };
        let mut text = String::new();
        for inner in lines.by_ref() {
            if inner.starts_with("```") {
                break;
            }
            text += inner;
            text.push('\n');
        }
        files.push((name.to_string(), text));
    }
    files
}

#[test]
fn every_row_of_the_bad_input_table_is_what_ttmr_prints() {
    let doc = read(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/errors.md"));
    let rows = rows(&doc);
    let files = input_files(&doc);
    assert!(rows.len() >= 25, "{} rows", rows.len());
    assert!(files.len() >= 15, "{} input files", files.len());
    let bin_dir = Path::new(env!("CARGO_BIN_EXE_ttmr"))
        .parent()
        .expect("bin dir")
        .to_path_buf();
    let path = format!(
        "{}:{}",
        bin_dir.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let mut failures = Vec::new();
    for (i, row) in rows.iter().enumerate() {
        let dir = temp_dir("errors-doc", &i.to_string());
        for (name, text) in &files {
            std::fs::write(dir.join(name), text).unwrap();
        }
        let output = Command::new("sh")
            .arg("-c")
            .arg(&row.command)
            .current_dir(&dir)
            .env("PATH", &path)
            .output()
            .unwrap();
        let printed = stderr(&output);
        let first = printed.lines().next().unwrap_or("");
        if output.status.code() != Some(row.exit) || first != row.message {
            failures.push(format!(
                "{}: `{}`\n  doc:   exit {} {:?}\n  ttmr:  exit {:?} {:?}",
                row.family,
                row.command,
                row.exit,
                row.message,
                output.status.code(),
                first
            ));
        }
        assert!(
            !printed.contains("panicked") && !printed.chars().any(|c| c.is_control() && c != '\n'),
            "{}: {printed:?}",
            row.family
        );
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn the_table_parser_reads_escaped_pipes_and_double_backticks() {
    let line = "| a | `` head -c 9 /dev/zero \\| ttmr check - `` | 2 | `` error: `x` \\| y `` |";
    let cells = cells(line);
    assert_eq!(cells.len(), 4);
    assert_eq!(cell(&cells[1]), "head -c 9 /dev/zero | ttmr check -");
    assert_eq!(cell(&cells[3]), "error: `x` | y");
}
