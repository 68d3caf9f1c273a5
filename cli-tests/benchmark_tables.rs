//! BENCHMARKS.md's SF2D tables are `bench/fl/table.py`'s output on the committed run records
//! (`bench/fl/runs/`), block for block. Rewrite them with:
//! FALLTOOL_REGENERATE=1 cargo test --test cli benchmark_tables

use std::process::Command;

use crate::common::repo;

const MARKER: &str = "<!-- table.py ";

/// table.py's blocks: each opened by its marker line, then the table's rows.
fn table_py_blocks() -> Vec<String> {
    let out = Command::new("python3")
        .arg(repo().join("bench/fl/table.py"))
        .output()
        .expect("python3 runs bench/fl/table.py");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let blocks: Vec<String> = text.trim_end().split("\n\n").map(str::to_owned).collect();
    assert!(blocks.iter().all(|b| b.starts_with(MARKER)), "{text}");
    blocks
}

/// The byte range of the block opened by `marker_line` in `doc`: the marker and the table
/// lines that follow it.
fn block_range(doc: &str, marker_line: &str) -> Option<std::ops::Range<usize>> {
    let start = doc.find(&format!("{marker_line}\n"))?;
    let mut end = start + marker_line.len();
    for line in doc[end + 1..].split_inclusive('\n') {
        if !line.starts_with('|') {
            break;
        }
        end += line.len();
    }
    Some(start..end)
}

#[test]
fn benchmarks_md_holds_table_py_output_of_the_committed_records() {
    let path = repo().join("BENCHMARKS.md");
    let mut doc = std::fs::read_to_string(&path).unwrap();
    let blocks = table_py_blocks();
    assert!(blocks.len() >= 3, "{blocks:?}");
    let regenerate = std::env::var_os("FALLTOOL_REGENERATE").is_some();
    for block in &blocks {
        let marker_line = block.lines().next().unwrap();
        let range = block_range(&doc, marker_line)
            .unwrap_or_else(|| panic!("BENCHMARKS.md has no block {marker_line}"));
        if regenerate {
            doc.replace_range(range, block);
        } else {
            assert_eq!(
                &doc[range],
                block.as_str(),
                "BENCHMARKS.md's {marker_line} is not table.py's output (FALLTOOL_REGENERATE=1)"
            );
        }
    }
    if regenerate {
        std::fs::write(&path, &doc).unwrap();
    }
    // No block in BENCHMARKS.md that table.py no longer makes.
    let names: Vec<&str> = blocks.iter().map(|b| b.lines().next().unwrap()).collect();
    for line in doc.lines().filter(|l| l.starts_with(MARKER)) {
        assert!(
            names.contains(&line),
            "BENCHMARKS.md's {line} is not made by table.py"
        );
    }
}

/// The runs table has one row per committed record, with that record's accuracy.
#[test]
fn table_py_reads_every_committed_record() {
    let runs = repo().join("bench/fl/runs");
    let blocks = table_py_blocks();
    let table = blocks
        .iter()
        .find(|b| b.starts_with("<!-- table.py runs -->"))
        .unwrap();
    let mut records = 0;
    for entry in std::fs::read_dir(&runs).unwrap() {
        let dir = entry.unwrap().path();
        let name = dir.file_name().unwrap().to_string_lossy().into_owned();
        let (_, seed) = name.rsplit_once("-s").unwrap();
        let metrics: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("metrics.json")).unwrap()).unwrap();
        let accuracy = 100.0 * metrics["d"]["window"]["accuracy"].as_f64().unwrap();
        let cells = format!("| {seed} | {accuracy:.2} |");
        assert!(
            table.contains(&cells),
            "{name}: no row with {cells} in\n{table}"
        );
        records += 1;
    }
    assert_eq!(table.lines().count(), 3 + records, "{table}");
}
