//! Conventions every subcommand shares: exit codes, error format, help.

use crate::common::CliTest;
use predicates::prelude::*;

#[test]
fn top_level_help_lists_subcommands_and_exit_codes() {
    let t = CliTest::new();
    t.cmd()
        .arg("--help")
        .assert()
        .success()
        .stdout(predicate::str::contains("combine-reliability"))
        .stdout(predicate::str::contains("Exit status"));
}

#[test]
fn unknown_flag_is_a_usage_error_with_status_2() {
    let t = CliTest::new();
    t.cmd()
        .args(["combine-reliability", "--no-such-flag"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("--no-such-flag"));
}

#[test]
fn errors_print_cause_chain() {
    let t = CliTest::new();
    t.write(
        "stages.toml",
        "[[stages]]\nrole = \"detector\"\nsensitivity = = 1\n",
    );
    t.cmd()
        .args(["combine-reliability", "--input", "stages.toml"])
        .assert()
        .code(2)
        .stderr(predicate::str::starts_with(
            "error: invalid stages file stages.toml",
        ))
        .stderr(predicate::str::contains("  caused by: "));
}

/// The subset prepared by sisfall-prep into `t`'s `prep`.
fn subset_prep(t: &CliTest) -> std::path::PathBuf {
    let o = t
        .cmd()
        .args(["sisfall-prep", "--quiet", "--split", "windows", "--input"])
        .arg(crate::common::shared("data/sisfall/subset"))
        .args(["--out", "prep"])
        .output()
        .unwrap();
    crate::common::assert_success(&o);
    t.path("prep")
}

/// What is in `t`'s folder, hidden entries included, sorted.
fn entries(t: &CliTest) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(t.path(""))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn ctrl_c_and_sigterm_remove_the_staging_folder_and_exit_130_or_143() {
    use std::time::{Duration, Instant};
    let t = CliTest::new();
    let prep = subset_prep(&t);
    for (signal, status) in [(libc::SIGINT, 130), (libc::SIGTERM, 143)] {
        let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("falltool"))
            .current_dir(t.path(""))
            .args(["fl-sim", "--quiet", "--rounds", "200", "--data"])
            .arg(&prep)
            .args(["--out", "sim"])
            .spawn()
            .unwrap();
        // Interrupt it mid-run: once its staging folder exists.
        let deadline = Instant::now() + Duration::from_secs(60);
        while !entries(&t).iter().any(|e| e.starts_with(".sim.falltool-")) {
            assert!(
                Instant::now() < deadline,
                "no staging folder: {:?}",
                entries(&t)
            );
            assert!(
                child.try_wait().unwrap().is_none(),
                "fl-sim ended before it was interrupted"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        std::thread::sleep(Duration::from_millis(300));
        // SAFETY: kill(2) of the child this test started.
        unsafe { libc::kill(child.id() as i32, signal) };
        let exit = child.wait().unwrap();
        assert_eq!(exit.code(), Some(status), "signal {signal}");
        assert_eq!(entries(&t), ["prep"], "signal {signal} left litter");
    }
}

#[test]
fn force_never_replaces_a_folder_falltool_did_not_write_nor_one_holding_an_input() {
    let t = CliTest::new();
    let prep = subset_prep(&t);
    // Someone's folder: --force does not touch it.
    std::fs::create_dir(t.path("thesis")).unwrap();
    std::fs::write(t.path("thesis/thesis.tex"), "years of work").unwrap();
    let o = t
        .cmd()
        .args(["fl-train-local", "--init", "--force", "--data"])
        .arg(&prep)
        .args(["--out", "thesis"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("thesis exists and is not a falltool output"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(t.path("thesis/thesis.tex")).unwrap(),
        "years of work"
    );
    // --out equal to the input folder (falltool's own output): replacing it would delete the
    // input, so the run is refused and the input stays.
    let before = std::fs::read(prep.join("windows.parquet")).unwrap();
    let o = t
        .cmd()
        .args(["fl-train-local", "--init", "--force", "--data"])
        .arg(&prep)
        .arg("--out")
        .arg(&prep)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("holds the input"), "{err}");
    assert!(err.contains("windows.parquet"), "{err}");
    assert_eq!(std::fs::read(prep.join("windows.parquet")).unwrap(), before);
    assert_eq!(entries(&t), ["prep", "thesis"]);
}
