//! The committed man pages and completions must match the clap definitions.
//! Regenerate them with: FALLTOOL_REGENERATE=1 cargo test --test cli generated

use crate::common::repo;

fn check(folder: &str, files: Vec<(String, Vec<u8>)>) {
    let dir = repo().join(folder);
    let regenerate = std::env::var_os("FALLTOOL_REGENERATE").is_some();
    if regenerate {
        std::fs::create_dir_all(&dir).unwrap();
        for entry in std::fs::read_dir(&dir).unwrap() {
            std::fs::remove_file(entry.unwrap().path()).unwrap();
        }
    }
    let mut stale = Vec::new();
    for (name, contents) in &files {
        let path = dir.join(name);
        if regenerate {
            std::fs::write(&path, contents).unwrap();
        } else if std::fs::read(&path).ok().as_deref() != Some(contents.as_slice()) {
            stale.push(name.clone());
        }
    }
    let expected: std::collections::BTreeSet<_> = files.iter().map(|(n, _)| n.clone()).collect();
    let present: std::collections::BTreeSet<_> = std::fs::read_dir(&dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    let extra: Vec<_> = present.difference(&expected).collect();
    assert!(
        stale.is_empty() && extra.is_empty(),
        "{folder}/ is stale (changed or missing: {stale:?}; no longer generated: {extra:?}); \
         regenerate with: FALLTOOL_REGENERATE=1 cargo test --test cli generated"
    );
}

#[test]
fn man_pages_are_up_to_date() {
    let pages = falltool::docs::man_pages();
    for (name, page) in &pages {
        let text = String::from_utf8_lossy(page);
        assert!(text.contains(".SH FILES"), "{name} has no FILES section");
        assert!(
            text.contains("EXIT STATUS"),
            "{name} has no EXIT STATUS section"
        );
    }
    check("man", pages);
}

#[test]
fn completions_are_up_to_date() {
    let files = falltool::docs::completions();
    for (name, body) in &files {
        let text = String::from_utf8_lossy(body);
        assert!(
            text.contains("combine-reliability"),
            "{name} lacks a subcommand"
        );
    }
    check("completions", files);
}
