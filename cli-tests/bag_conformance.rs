//! The MCAP container reader against the official MCAP conformance suite
//! (`../shared/data/mcap-conformance`, 416 files in every container layout, each with the
//! upstream `.json` record listing). Through the library, since 416 CLI runs would be slow;
//! one CLI run checks that a non-CDR file fails with exit 2 saying so.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::common::{CliTest, read_json, shared};
use falltool::bag::{Bag, BagError, mcap_message_listing};
use predicates::prelude::*;

fn suite() -> Vec<PathBuf> {
    let root = shared("data/mcap-conformance");
    let mut files = Vec::new();
    for family in std::fs::read_dir(&root).unwrap() {
        let family = family.unwrap().path();
        if !family.is_dir() {
            continue;
        }
        for f in std::fs::read_dir(&family).unwrap() {
            let f = f.unwrap().path();
            if f.extension().is_some_and(|e| e == "mcap") {
                files.push(f);
            }
        }
    }
    files.sort();
    files
}

fn field<'a>(record: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
    record["fields"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f[0] == name)
        .map(|f| &f[1])
        .unwrap_or_else(|| panic!("no field {name} in {record}"))
}

fn number(v: &serde_json::Value) -> u64 {
    v.as_str().unwrap().parse().unwrap()
}

/// The messages the suite's listing holds, as (topic, log time) in file order.
fn expected_messages(json: &Path) -> Vec<(String, u64)> {
    let doc = read_json(json);
    let records = doc["records"].as_array().unwrap();
    let mut topics = BTreeMap::new();
    for r in records.iter().filter(|r| r["type"] == "Channel") {
        topics.insert(
            number(field(r, "id")),
            field(r, "topic").as_str().unwrap().to_string(),
        );
    }
    records
        .iter()
        .filter(|r| r["type"] == "Message")
        .map(|r| {
            (
                topics[&number(field(r, "channel_id"))].clone(),
                number(field(r, "log_time")),
            )
        })
        .collect()
}

#[test]
fn every_conformance_file_opens_and_lists_its_messages() {
    let files = suite();
    assert_eq!(files.len(), 416, "the conformance suite is incomplete");
    let mut failures = Vec::new();
    let mut with_messages = 0;
    for f in &files {
        let name = f.file_name().unwrap().to_string_lossy().into_owned();
        let bag = match Bag::open(f) {
            Ok(b) => b,
            Err(e) => {
                failures.push(format!("{name}: does not open: {e}"));
                continue;
            }
        };
        // The suite's messages are not ROS 2 CDR: a decoder must be refused, saying so.
        for t in &bag.topics {
            match bag.decoder(&t.name) {
                Err(BagError::NotCdr { .. }) => {}
                other => failures.push(format!(
                    "{name}: topic {} ({}) is not refused as non-CDR: {:?}",
                    t.name,
                    t.serialization_format,
                    other.map(|_| ())
                )),
            }
        }
        let expected = expected_messages(&f.with_extension("json"));
        let (listing, cut) = match mcap_message_listing(f) {
            Ok(l) => (l.messages, l.unreadable_tail_bytes),
            Err(e) => {
                failures.push(format!("{name}: messages cannot be read: {e}"));
                continue;
            }
        };
        if cut.is_some() {
            failures.push(format!("{name}: read as cut short: {cut:?}"));
        }
        if listing != expected {
            failures.push(format!(
                "{name}: messages {listing:?}, the suite lists {expected:?}"
            ));
        }
        if !expected.is_empty() {
            with_messages += 1;
            let topics: Vec<&str> = bag.topics.iter().map(|t| t.name.as_str()).collect();
            for (topic, _) in &expected {
                if !topics.contains(&topic.as_str()) {
                    failures.push(format!("{name}: topic {topic} is not listed"));
                }
            }
            let mut counts: BTreeMap<String, usize> = BTreeMap::new();
            bag.for_each_message::<BagError>(&topics, |m| {
                *counts.entry(m.topic.to_string()).or_default() += 1;
                Ok(())
            })
            .unwrap_or_else(|e| panic!("{name}: {e}"));
            let mut want: BTreeMap<String, usize> = BTreeMap::new();
            for (topic, _) in &expected {
                *want.entry(topic.clone()).or_default() += 1;
            }
            if counts != want {
                failures.push(format!("{name}: counts {counts:?}, expected {want:?}"));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} conformance files fail:\n{}",
        failures.len(),
        files.len(),
        failures.join("\n")
    );
    assert!(
        with_messages > 100,
        "only {with_messages} files hold messages"
    );
}

#[test]
fn a_non_cdr_conformance_file_exits_2_naming_the_encoding() {
    let t = CliTest::new();
    t.cmd()
        .args(["bag-to-fingerprint", "--bag"])
        .arg(shared(
            "data/mcap-conformance/TenMessages/TenMessages-ch-chx-mx-rch-st-sum.mcap",
        ))
        .args(["--odom-topic", "example", "--poses-csv", "p.csv"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains(
            "topic example uses serialization `a`; only cdr is supported",
        ));
    assert!(!t.path("p.csv").exists());
}
