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
