//! Faults around the outputs: runs killed with SIGKILL at several points leave nothing at
//! `--out` and the next run cleans their staging up; two runs writing one output at once give
//! one whole output and one clean failure; a read-only location or a full disk is exit 2
//! naming the path, with nothing left behind.

use std::ffi::OsString;
use std::os::unix::process::CommandExt as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Instant;

use crate::common::{CliTest, read_json, repo, shared};

fn falltool(dir: &Path, args: &[OsString]) -> Command {
    let mut cmd = Command::new(assert_cmd::cargo::cargo_bin("falltool"));
    cmd.env_clear()
        .current_dir(dir)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    cmd
}

fn with_out(args: &[&str], out: &str) -> Vec<OsString> {
    args.iter()
        .map(OsString::from)
        .chain(["--out".into(), out.into()])
        .collect()
}

/// The entries of `dir` that a falltool run stages (`.NAME.falltool-…`, `.falltool-…tmp`).
fn litter(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("falltool-"))
        .collect()
}

fn assert_complete(out: &Path) {
    let m = read_json(&out.join("manifest.json"));
    let outputs = m["outputs"]
        .as_array()
        .expect("the manifest lists its outputs");
    assert!(
        m["finished_at"].is_string(),
        "{}: unfinished manifest",
        out.display()
    );
    for f in outputs {
        let f = out.join(f.as_str().unwrap());
        assert!(f.is_file(), "{} is missing", f.display());
    }
}

/// Runs `args` once to learn how long it takes, then SIGKILLs it at fractions of that time.
/// Every killed run must leave nothing at `--out`; the next run must succeed, say that it
/// removed what the killed ones staged, and leave no staging behind.
fn kill_at_several_points(dir: &Path, args: &[&str]) {
    let t0 = Instant::now();
    let o = falltool(dir, &with_out(args, "reference"))
        .output()
        .unwrap();
    crate::common::assert_success(&o);
    let full = t0.elapsed();
    let out = dir.join("out");
    let mut killed = 0;
    for fraction in [0.1, 0.3, 0.5, 0.7, 0.9] {
        let mut child = falltool(dir, &with_out(args, "out"))
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(full.mul_f64(fraction));
        // SAFETY: kill(2) on the child we spawned and have not yet reaped.
        unsafe { libc::kill(child.id() as i32, libc::SIGKILL) };
        let status = child.wait().unwrap();
        if status.success() {
            // It finished before the signal: then its output is whole.
            assert_complete(&out);
            std::fs::remove_dir_all(&out).unwrap();
        } else {
            killed += 1;
            assert!(
                !out.exists(),
                "{args:?} killed at {:.0} % of its run left {}",
                fraction * 100.0,
                out.display()
            );
        }
    }
    assert!(
        killed >= 3,
        "only {killed} of 5 kills landed during the run"
    );
    let staged_before = litter(dir);
    let o = falltool(dir, &with_out(args, "out")).output().unwrap();
    crate::common::assert_success(&o);
    assert_complete(&out);
    let stderr = String::from_utf8_lossy(&o.stderr);
    for name in &staged_before {
        assert!(
            stderr.contains(name.as_str()) && stderr.contains("left by a run that was killed"),
            "the next run did not report removing {name}:\n{stderr}"
        );
    }
    assert_eq!(litter(dir), Vec::<String>::new(), "staging left behind");
}

fn sisfall_args() -> Vec<String> {
    vec![
        "sisfall-prep".into(),
        "-q".into(),
        "--split".into(),
        "windows".into(),
        "--input".into(),
        shared("data/sisfall/subset").display().to_string(),
    ]
}

fn localizer_args(fingerprint: &Path) -> Vec<String> {
    [
        "train-localizer",
        "-q",
        "--x-col",
        "x",
        "--y-col",
        "y",
        "--rssi-cols",
        "rssi_*",
        "--models",
        "gradient-boosting,decision-tree",
        "--features",
        "raw",
        "--fingerprint",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain([fingerprint.display().to_string()])
    .collect()
}

fn calibration() -> PathBuf {
    repo().join("sample-data/calib2021/calibration_df.csv")
}

fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

#[test]
fn sisfall_prep_killed_anywhere_leaves_nothing() {
    let t = CliTest::new();
    kill_at_several_points(t.dir.path(), &strs(&sisfall_args()));
}

#[test]
fn train_localizer_killed_anywhere_leaves_nothing() {
    let t = CliTest::new();
    kill_at_several_points(t.dir.path(), &strs(&localizer_args(&calibration())));
}

#[test]
fn fl_sim_killed_anywhere_leaves_nothing() {
    let t = CliTest::new();
    let o = falltool(t.dir.path(), &with_out(&strs(&sisfall_args()), "prep"))
        .output()
        .unwrap();
    crate::common::assert_success(&o);
    kill_at_several_points(t.dir.path(), &["fl-sim", "-q", "--quick", "--data", "prep"]);
}

/// Starts the same command twice at once and returns both outputs.
fn race(dir: &Path, args: &[OsString]) -> [Output; 2] {
    let a = falltool(dir, args).spawn().unwrap();
    let b = falltool(dir, args).spawn().unwrap();
    [a.wait_with_output().unwrap(), b.wait_with_output().unwrap()]
}

/// Exactly one run wins; the other exits 2 naming the output.
fn one_wins(outputs: &[Output; 2], out: &str) {
    let codes: Vec<Option<i32>> = outputs.iter().map(|o| o.status.code()).collect();
    let mut sorted = codes.clone();
    sorted.sort();
    assert_eq!(sorted, [Some(0), Some(2)], "exit codes {codes:?}");
    let loser = outputs.iter().find(|o| o.status.code() == Some(2)).unwrap();
    let stderr = String::from_utf8_lossy(&loser.stderr);
    assert!(
        stderr.contains(out),
        "the losing run's error does not name {out}: {stderr}"
    );
}

#[test]
fn two_runs_writing_one_output_give_one_whole_output() {
    let t = CliTest::new();
    let dir = t.dir.path();
    let args = localizer_args(&calibration());
    let o = falltool(dir, &with_out(&strs(&args), "reference"))
        .output()
        .unwrap();
    crate::common::assert_success(&o);
    let files = |d: &Path| {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    };
    for round in 0..3 {
        let out = format!("out{round}");
        one_wins(&race(dir, &with_out(&strs(&args), &out)), &out);
        assert_complete(&dir.join(&out));
        assert_eq!(files(&dir.join(&out)), files(&dir.join("reference")));
        assert_eq!(
            std::fs::read(dir.join(&out).join("model/localizer.json")).unwrap(),
            std::fs::read(dir.join("reference/model/localizer.json")).unwrap()
        );
    }
    // Single-file outputs (a table with its sidecars) race the same way.
    let bag = repo().join("sample-data/ble-bag/calib4_mcap");
    let bag_args: Vec<OsString> = [
        "bag-to-fingerprint",
        "-q",
        "--rssi-topic",
        "/ble_scan",
        "--rssi-id-field",
        "readings[].anchor_id",
        "--rssi-value-field",
        "readings[].rssi",
        "--bag",
    ]
    .iter()
    .map(OsString::from)
    .chain([bag.into_os_string()])
    .collect();
    let mut reference = bag_args.clone();
    reference.extend(["--out".into(), "reference.csv".into()]);
    crate::common::assert_success(&falltool(dir, &reference).output().unwrap());
    for round in 0..3 {
        let out = format!("fp{round}.csv");
        let mut args = bag_args.clone();
        args.extend(["--out".into(), out.clone().into()]);
        one_wins(&race(dir, &args), out.trim_end_matches(".csv"));
        assert_eq!(
            std::fs::read(dir.join(&out)).unwrap(),
            std::fs::read(dir.join("reference.csv")).unwrap()
        );
    }
    assert_eq!(litter(dir), Vec::<String>::new());
}

/// A folder nothing can be written in: permissions for a normal user; for root (whom
/// permissions do not stop) a read-only tmpfs mounted there, or failing that a folder of
/// /proc, where no file can be created.
struct ReadOnly {
    path: PathBuf,
    mounted: bool,
}

impl ReadOnly {
    fn new(t: &CliTest) -> Self {
        use std::os::unix::fs::PermissionsExt as _;
        let path = t.path("ro");
        std::fs::create_dir_all(&path).unwrap();
        // SAFETY: geteuid has no preconditions.
        if unsafe { libc::geteuid() } != 0 {
            std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o555)).unwrap();
            return Self {
                path,
                mounted: false,
            };
        }
        let mounted = Command::new("mount")
            .args(["-t", "tmpfs", "-o", "ro,size=64k", "tmpfs"])
            .arg(&path)
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        if mounted {
            Self { path, mounted }
        } else {
            Self {
                path: PathBuf::from("/proc/self"),
                mounted: false,
            }
        }
    }
}

impl Drop for ReadOnly {
    fn drop(&mut self) {
        if self.mounted {
            let _ = Command::new("umount").arg(&self.path).status();
        }
    }
}

#[test]
fn a_read_only_location_is_exit_2_naming_it() {
    let t = CliTest::new();
    let ro = ReadOnly::new(&t);
    let out = ro.path.join("loc");
    let mut args: Vec<OsString> = localizer_args(&calibration())
        .into_iter()
        .map(OsString::from)
        .collect();
    args.extend(["--out".into(), out.clone().into()]);
    let o = falltool(t.dir.path(), &args).output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains(&ro.path.display().to_string()), "{stderr}");
    assert!(!out.exists());
    let o = falltool(
        t.dir.path(),
        &[
            "combine-reliability".into(),
            "--paper".into(),
            "--out".into(),
            out.clone().into(),
        ],
    )
    .output()
    .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains(&ro.path.display().to_string()));
}

/// A full disk, as a file-size limit: writes past 16 KiB fail with EFBIG (SIGXFSZ ignored).
#[test]
fn a_full_disk_is_exit_2_naming_the_file_and_leaves_nothing() {
    let t = CliTest::new();
    let mut cmd = falltool(t.dir.path(), &with_out(&strs(&sisfall_args()), "prep"));
    // SAFETY: setrlimit and signal are async-signal-safe and touch only the child.
    unsafe {
        cmd.pre_exec(|| {
            let limit = libc::rlimit {
                rlim_cur: 16 << 10,
                rlim_max: 16 << 10,
            };
            libc::setrlimit(libc::RLIMIT_FSIZE, &limit);
            libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
            Ok(())
        });
    }
    let o = cmd.output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("windows.parquet"), "{stderr}");
    assert!(
        stderr.contains("File too large") || stderr.contains("No space"),
        "{stderr}"
    );
    assert!(!t.path("prep").exists());
    assert_eq!(litter(t.dir.path()), Vec::<String>::new());
}
