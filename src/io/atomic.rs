//! Outputs appear whole or not at all.
//!
//! A single file is written to a temporary file in its target folder and renamed into place.
//! A folder of outputs is staged in a hidden sibling folder and renamed into place when the run
//! succeeds; if the run fails the staging folder is removed, so a failed run never leaves a
//! half-written output and never touches an existing one.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

/// Writes `bytes` to `path` atomically (temporary file in the same folder, then rename).
/// Refuses to replace an existing file unless `force`.
pub fn write_file_atomic(path: &Path, bytes: &[u8], force: bool) -> Result<()> {
    if path.exists() && !force {
        bail!(
            "output {} already exists (use --force to overwrite it)",
            path.display()
        );
    }
    let folder = parent_folder(path);
    fs::create_dir_all(&folder)
        .with_context(|| format!("cannot create folder {}", folder.display()))?;
    let mut tmp = tempfile::Builder::new()
        .prefix(".falltool-")
        .suffix(".tmp")
        .tempfile_in(&folder)
        .with_context(|| format!("cannot create a temporary file in {}", folder.display()))?;
    tmp.write_all(bytes)
        .and_then(|_| tmp.flush())
        .with_context(|| format!("cannot write {}", path.display()))?;
    tmp.persist(path)
        .map_err(|e| e.error)
        .with_context(|| format!("cannot move the finished output to {}", path.display()))?;
    Ok(())
}

/// Serializes `value` as pretty JSON (with a final newline) and writes it atomically.
pub fn write_json_atomic<T: serde::Serialize>(path: &Path, value: &T, force: bool) -> Result<()> {
    let mut bytes = serde_json::to_vec_pretty(value).context("cannot serialize JSON")?;
    bytes.push(b'\n');
    write_file_atomic(path, &bytes, force)
}

/// Files that make one output (a table with its manifest and sidecars): each is staged as a
/// temporary file beside its target and [`FileSet::commit`] renames them into place, the
/// first one added (the table, what Make depends on) last, so that it never exists without
/// the others. Dropped without a commit, nothing appears.
#[derive(Debug)]
pub struct FileSet {
    force: bool,
    staged: Vec<(PathBuf, tempfile::NamedTempFile)>,
}

impl FileSet {
    pub fn new(force: bool) -> Self {
        Self {
            force,
            staged: Vec::new(),
        }
    }

    /// Refuses `path` if it exists (without `force`) or is already in the set.
    pub fn check(&self, path: &Path) -> Result<()> {
        if path.exists() && !self.force {
            bail!(
                "output {} already exists (use --force to overwrite it)",
                path.display()
            );
        }
        if self.staged.iter().any(|(p, _)| p == path) {
            bail!("{} is named as two of the outputs", path.display());
        }
        Ok(())
    }

    pub fn add(&mut self, path: &Path, bytes: &[u8]) -> Result<()> {
        self.check(path)?;
        let folder = parent_folder(path);
        fs::create_dir_all(&folder)
            .with_context(|| format!("cannot create folder {}", folder.display()))?;
        clean_stale_files(&folder);
        let mut tmp = tempfile::Builder::new()
            .prefix(&format!(".falltool-{}-", std::process::id()))
            .suffix(".tmp")
            .tempfile_in(&folder)
            .with_context(|| format!("cannot create a temporary file in {}", folder.display()))?;
        tmp.write_all(bytes)
            .and_then(|_| tmp.flush())
            .with_context(|| format!("cannot write {}", path.display()))?;
        staging_registry().push(tmp.path().to_path_buf());
        self.staged.push((path.to_path_buf(), tmp));
        Ok(())
    }

    pub fn add_json<T: serde::Serialize>(&mut self, path: &Path, value: &T) -> Result<()> {
        let mut bytes = serde_json::to_vec_pretty(value).context("cannot serialize JSON")?;
        bytes.push(b'\n');
        self.add(path, &bytes)
    }

    /// Renames every file into place, the first added last.
    pub fn commit(mut self) -> Result<()> {
        for (path, tmp) in self.staged.drain(..).rev() {
            if path.exists() && !self.force {
                bail!(
                    "output {} appeared while running (use --force to overwrite it)",
                    path.display()
                );
            }
            let staged = tmp.path().to_path_buf();
            // Without --force a file that appeared since the check (another run writing the
            // same output) is never replaced: link-then-unlink fails if the name exists.
            let persisted = if self.force {
                tmp.persist(&path).map(drop)
            } else {
                tmp.persist_noclobber(&path).map(drop)
            };
            persisted.map_err(|e| e.error).with_context(|| {
                format!("cannot move the finished output to {}", path.display())
            })?;
            staging_registry().retain(|p| *p != staged);
        }
        Ok(())
    }
}

impl Drop for FileSet {
    fn drop(&mut self) {
        let mut registry = staging_registry();
        for (_, tmp) in &self.staged {
            registry.retain(|p| p != tmp.path());
        }
    }
}

fn parent_folder(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// The staging folders (and staged files) of the outputs this process is writing, for
/// [`remove_staging_folders`].
static STAGING: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

fn staging_registry() -> std::sync::MutexGuard<'static, Vec<PathBuf>> {
    STAGING.lock().unwrap_or_else(|e| e.into_inner())
}

/// Removes the staging folder of every output still being written: what a run interrupted by
/// SIGINT or SIGTERM does before it exits (main installs the handler).
pub fn remove_staging_folders() {
    let dirs: Vec<PathBuf> = staging_registry().drain(..).collect();
    remove_folders(&dirs);
}

fn remove_folders(dirs: &[PathBuf]) {
    for dir in dirs {
        // The run's own thread may still be adding files: try again if it did meanwhile.
        for _ in 0..5 {
            let removed = if dir.is_dir() {
                fs::remove_dir_all(dir)
            } else {
                fs::remove_file(dir)
            };
            if removed.is_ok() || !dir.exists() {
                break;
            }
        }
    }
}

/// Why `dir` may not be replaced by `--force`, if it may not: only a folder falltool wrote (its
/// manifest.json says `"tool": "falltool"`) or an empty one can be, so nothing else is lost.
fn not_replaceable(dir: &Path) -> Option<String> {
    let empty = fs::read_dir(dir)
        .map(|mut d| d.next().is_none())
        .unwrap_or(false);
    if empty {
        return None;
    }
    let manifest = fs::read(dir.join("manifest.json")).ok();
    let ours = (manifest.as_deref())
        .and_then(|b| serde_json::from_slice::<serde_json::Value>(b).ok())
        .is_some_and(|m| m["tool"] == "falltool");
    (!ours).then(|| {
        format!(
            "output folder {} exists and is not a falltool output (no manifest.json written by \
             falltool in it); --force replaces only falltool's own outputs: choose another \
             output, or move it away yourself",
            dir.display()
        )
    })
}

/// Whether process `pid` is running (or exists under another user).
fn alive(pid: i32) -> bool {
    // SAFETY: kill(2) with signal 0 only checks that the process exists.
    let r = unsafe { libc::kill(pid, 0) };
    r == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}

/// Cleans up after killed runs that wrote `name` in `parent`: their staging folders
/// (`.NAME.falltool-PID-*`, PID no longer running) are removed, and a previous output a killed
/// swap had moved aside (`.NAME.falltool-old-PID-*/old`) is put back if nothing replaced it.
fn clean_stale(parent: &Path, name: &str, target: &Path) {
    let Ok(entries) = fs::read_dir(parent) else {
        return;
    };
    let (staging, old) = (
        format!(".{name}.falltool-"),
        format!(".{name}.falltool-old-"),
    );
    for entry in entries.flatten() {
        let file = entry.file_name().to_string_lossy().into_owned();
        let (is_old, rest) = match file.strip_prefix(&old) {
            Some(rest) => (true, rest),
            None => match file.strip_prefix(&staging) {
                Some(rest) => (false, rest),
                None => continue,
            },
        };
        let Some(pid) = rest.split('-').next().and_then(|p| p.parse::<i32>().ok()) else {
            continue;
        };
        if alive(pid) {
            continue;
        }
        let path = entry.path();
        if is_old && !target.exists() && fs::rename(path.join("old"), target).is_ok() {
            let _ = writeln!(
                std::io::stderr(),
                "note: restored {} from {} (a run killed while replacing it, pid {pid})",
                target.display(),
                path.display()
            );
        }
        if fs::remove_dir_all(&path).is_ok() {
            let _ = writeln!(
                std::io::stderr(),
                "note: removed {}, left by a run that was killed (pid {pid})",
                path.display()
            );
        }
    }
}

/// Removes the staged files (`.falltool-PID-*.tmp`) of killed runs from `folder`.
fn clean_stale_files(folder: &Path) {
    let Ok(entries) = fs::read_dir(folder) else {
        return;
    };
    for entry in entries.flatten() {
        let file = entry.file_name().to_string_lossy().into_owned();
        let Some(rest) = file
            .strip_prefix(".falltool-")
            .filter(|_| file.ends_with(".tmp"))
        else {
            continue;
        };
        let Some(pid) = rest.split('-').next().and_then(|p| p.parse::<i32>().ok()) else {
            continue;
        };
        if !alive(pid) && fs::remove_file(entry.path()).is_ok() {
            let _ = writeln!(
                std::io::stderr(),
                "note: removed {}, left by a run that was killed (pid {pid})",
                entry.path().display()
            );
        }
    }
}

/// An output folder being built. Files go into a hidden staging folder next to the target;
/// [`OutputDir::commit`] moves it into place. Dropping it without committing removes the
/// staging folder and leaves any previous output untouched.
#[derive(Debug)]
pub struct OutputDir {
    target: PathBuf,
    name: String,
    staging: Option<tempfile::TempDir>,
    force: bool,
    /// Files the run read: the swap refuses to delete a folder holding one of them.
    inputs: Vec<PathBuf>,
}

impl OutputDir {
    /// Prepares to write the folder `target`. Fails if it already exists and `force` is false,
    /// or if it is not a folder falltool wrote, before any work is done, so a long run does not
    /// end in a refusal.
    pub fn create(target: &Path, force: bool) -> Result<Self> {
        if target.exists() && !force {
            bail!(
                "output folder {} already exists (use --force to replace it)",
                target.display()
            );
        }
        if target.exists() && !target.is_dir() {
            bail!("output {} exists and is not a folder", target.display());
        }
        if target.exists()
            && let Some(why) = not_replaceable(target)
        {
            bail!(why);
        }
        let parent = parent_folder(target);
        fs::create_dir_all(&parent)
            .with_context(|| format!("cannot create folder {}", parent.display()))?;
        let name = target
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "out".to_string());
        clean_stale(&parent, &name, target);
        let staging = tempfile::Builder::new()
            .prefix(&format!(".{name}.falltool-{}-", std::process::id()))
            .tempdir_in(&parent)
            .with_context(|| format!("cannot create a staging folder in {}", parent.display()))?;
        staging_registry().push(staging.path().to_path_buf());
        Ok(Self {
            target: target.to_path_buf(),
            name,
            staging: Some(staging),
            force,
            inputs: Vec::new(),
        })
    }

    /// Records a file the run read: committing refuses to replace a folder that holds it
    /// (`--out` equal to, or containing, an input).
    pub fn protect(&mut self, input: &Path) {
        self.inputs.push(input.to_path_buf());
    }

    /// The final location of the folder (for messages and manifests).
    pub fn target(&self) -> &Path {
        &self.target
    }
    /// Where to write a file that will end up at `target/relative`.
    pub fn path(&self, relative: impl AsRef<Path>) -> PathBuf {
        self.staging_path().join(relative)
    }

    /// The staging folder itself.
    pub fn staging_path(&self) -> &Path {
        self.staging
            .as_ref()
            .map(|s| s.path())
            .expect("staging folder exists until commit")
    }

    /// Creates a sub-folder inside the staged output and returns its staging path.
    pub fn subdir(&self, relative: impl AsRef<Path>) -> Result<PathBuf> {
        let p = self.path(relative);
        fs::create_dir_all(&p).with_context(|| format!("cannot create {}", p.display()))?;
        Ok(p)
    }

    /// Writes a whole file into the staged output.
    pub fn write(&self, relative: impl AsRef<Path>, bytes: &[u8]) -> Result<()> {
        let p = self.path(relative.as_ref());
        if let Some(parent) = p.parent() {
            fs::create_dir_all(parent)
                .with_context(|| format!("cannot create {}", parent.display()))?;
        }
        fs::write(&p, bytes).with_context(|| {
            format!(
                "cannot write {}",
                self.target.join(relative.as_ref()).display()
            )
        })
    }

    /// Writes pretty JSON (with a final newline) into the staged output.
    pub fn write_json<T: serde::Serialize>(
        &self,
        relative: impl AsRef<Path>,
        value: &T,
    ) -> Result<()> {
        let mut bytes = serde_json::to_vec_pretty(value).context("cannot serialize JSON")?;
        bytes.push(b'\n');
        self.write(relative, &bytes)
    }

    /// Moves the finished folder into place, replacing an old one only when `force` was given
    /// and it is falltool's and holds none of the run's inputs. The old folder is renamed
    /// aside, the new one renamed in, and only then the old one deleted: a kill between the
    /// steps leaves the old output aside, and the next run to that target puts it back.
    pub fn commit(mut self) -> Result<PathBuf> {
        let staging = self.staging.take().expect("commit is called once");
        let staged_path = staging.path().to_path_buf();
        let unregister = || staging_registry().retain(|p| *p != staged_path);
        if self.target.exists() {
            if !self.force {
                bail!(
                    "output folder {} appeared while running (use --force to replace it)",
                    self.target.display()
                );
            }
            if let Some(why) = not_replaceable(&self.target) {
                bail!(why);
            }
            let target = self.target.canonicalize().unwrap_or(self.target.clone());
            for input in &self.inputs {
                let input = input.canonicalize().unwrap_or(input.clone());
                if input.starts_with(&target) {
                    bail!(
                        "output folder {} holds the input {}: replacing it would delete the \
                         input; write to another folder",
                        self.target.display(),
                        input.display()
                    );
                }
            }
            let parent = parent_folder(&self.target);
            let trash = tempfile::Builder::new()
                .prefix(&format!(
                    ".{}.falltool-old-{}-",
                    self.name,
                    std::process::id()
                ))
                .tempdir_in(&parent)
                .context("cannot create a folder for the replaced output")?;
            let old = trash.path().join("old");
            fs::rename(&self.target, &old)
                .with_context(|| format!("cannot move the old {} aside", self.target.display()))?;
            let staged = staging.keep();
            unregister();
            let moved = self.rename_in(&staged);
            if moved.is_err() {
                let _ = fs::rename(&old, &self.target);
            }
            moved?;
            drop(trash);
            return Ok(self.target.clone());
        }
        let staged = staging.keep();
        unregister();
        self.rename_in(&staged)?;
        Ok(self.target.clone())
    }

    /// Renames the staged folder to the target; on failure the staged copy is removed.
    fn rename_in(&self, staged: &Path) -> Result<()> {
        fs::rename(staged, &self.target).or_else(|e| {
            let _ = fs::remove_dir_all(staged);
            Err(e).with_context(|| {
                format!(
                    "cannot move the finished output into {}",
                    self.target.display()
                )
            })
        })
    }
}

impl Drop for OutputDir {
    fn drop(&mut self) {
        if let Some(staging) = &self.staging {
            let path = staging.path().to_path_buf();
            staging_registry().retain(|p| *p != path);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dropped_output_dir_leaves_nothing_behind() {
        let root = tempfile::tempdir().unwrap();
        let target = root.path().join("out");
        {
            let out = OutputDir::create(&target, false).unwrap();
            out.write("a.txt", b"half").unwrap();
        }
        assert!(!target.exists());
        assert_eq!(fs::read_dir(root.path()).unwrap().count(), 0);
    }

    #[test]
    fn existing_output_needs_force() {
        let root = tempfile::tempdir().unwrap();
        let target = root.path().join("out");
        fs::create_dir(&target).unwrap();
        fs::write(target.join("old.txt"), b"old").unwrap();
        fs::write(target.join("manifest.json"), br#"{"tool": "falltool"}"#).unwrap();
        assert!(OutputDir::create(&target, false).is_err());
        let out = OutputDir::create(&target, true).unwrap();
        out.write("new.txt", b"new").unwrap();
        out.commit().unwrap();
        assert!(target.join("new.txt").exists());
        assert!(!target.join("old.txt").exists());
        assert_eq!(fs::read_dir(root.path()).unwrap().count(), 1);
    }

    #[test]
    fn atomic_file_refuses_overwrite_without_force() {
        let root = tempfile::tempdir().unwrap();
        let p = root.path().join("f.csv");
        write_file_atomic(&p, b"1", false).unwrap();
        assert!(write_file_atomic(&p, b"2", false).is_err());
        write_file_atomic(&p, b"2", true).unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"2");
    }

    #[test]
    fn force_replaces_only_falltools_own_or_empty_folders() {
        let root = tempfile::tempdir().unwrap();
        let theirs = root.path().join("thesis");
        fs::create_dir(&theirs).unwrap();
        fs::write(theirs.join("thesis.tex"), b"years of work").unwrap();
        let err = OutputDir::create(&theirs, true).unwrap_err().to_string();
        assert!(err.contains("is not a falltool output"), "{err}");
        assert_eq!(
            fs::read(theirs.join("thesis.tex")).unwrap(),
            b"years of work"
        );
        // Another tool's manifest is not ours either.
        fs::write(theirs.join("manifest.json"), br#"{"tool": "other"}"#).unwrap();
        assert!(OutputDir::create(&theirs, true).is_err());
        let empty = root.path().join("empty");
        fs::create_dir(&empty).unwrap();
        let out = OutputDir::create(&empty, true).unwrap();
        out.write("manifest.json", br#"{"tool": "falltool"}"#)
            .unwrap();
        out.commit().unwrap();
        // Now it is ours: replaced, and nothing else is left beside it.
        let out = OutputDir::create(&empty, true).unwrap();
        out.write("manifest.json", br#"{"tool": "falltool", "n": 2}"#)
            .unwrap();
        out.commit().unwrap();
        assert!(
            fs::read_to_string(empty.join("manifest.json"))
                .unwrap()
                .contains("\"n\": 2")
        );
        assert_eq!(fs::read_dir(root.path()).unwrap().count(), 2);
    }

    #[test]
    fn an_output_holding_an_input_is_not_replaced() {
        let root = tempfile::tempdir().unwrap();
        let target = root.path().join("prep");
        fs::create_dir(&target).unwrap();
        fs::write(target.join("manifest.json"), br#"{"tool": "falltool"}"#).unwrap();
        fs::write(target.join("windows.parquet"), b"data").unwrap();
        let mut out = OutputDir::create(&target, true).unwrap();
        out.protect(&target.join("windows.parquet"));
        let err = out.commit().unwrap_err().to_string();
        assert!(err.contains("holds the input"), "{err}");
        assert_eq!(fs::read(target.join("windows.parquet")).unwrap(), b"data");
        assert_eq!(fs::read_dir(root.path()).unwrap().count(), 1);
    }

    #[test]
    fn what_a_killed_run_left_is_cleaned_or_put_back_by_the_next() {
        let root = tempfile::tempdir().unwrap();
        let target = root.path().join("out");
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let dead = child.id();
        child.wait().unwrap();
        // A killed run's staging folder, and a previous output a killed swap moved aside.
        fs::create_dir(root.path().join(format!(".out.falltool-{dead}-abc"))).unwrap();
        let aside = root.path().join(format!(".out.falltool-old-{dead}-def"));
        fs::create_dir_all(aside.join("old")).unwrap();
        fs::write(aside.join("old/manifest.json"), br#"{"tool": "falltool"}"#).unwrap();
        // A live run's staging folder (this process) is left alone.
        let live = root
            .path()
            .join(format!(".out.falltool-{}-xyz", std::process::id()));
        fs::create_dir(&live).unwrap();
        let out = OutputDir::create(&target, true).unwrap();
        assert!(
            target.join("manifest.json").exists(),
            "the old output was put back"
        );
        assert!(live.exists());
        drop(out);
        let mut left: Vec<String> = (fs::read_dir(root.path()).unwrap())
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        left.sort();
        assert_eq!(
            left,
            [
                live.file_name().unwrap().to_string_lossy().into_owned(),
                "out".into()
            ]
        );
    }

    #[test]
    fn interrupted_runs_remove_their_staging_folders() {
        let root = tempfile::tempdir().unwrap();
        let out = OutputDir::create(&root.path().join("out"), false).unwrap();
        out.write("a.txt", b"half").unwrap();
        let staging = out.staging_path().to_path_buf();
        // (Not remove_staging_folders itself: it would take the other tests' folders too.)
        assert!(staging_registry().contains(&staging));
        remove_folders(std::slice::from_ref(&staging));
        assert!(!staging.exists());
        drop(out);
        assert!(!staging_registry().contains(&staging));
        assert_eq!(fs::read_dir(root.path()).unwrap().count(), 0);
    }

    #[test]
    fn a_file_set_appears_whole_with_its_first_file_last() {
        let root = tempfile::tempdir().unwrap();
        let (table, manifest) = (
            root.path().join("t.csv"),
            root.path().join("t.manifest.json"),
        );
        {
            let mut set = FileSet::new(false);
            set.add(&table, b"a,b\n").unwrap();
            set.add_json(&manifest, &[1]).unwrap();
            // Dropped: a failed run leaves neither.
        }
        assert_eq!(fs::read_dir(root.path()).unwrap().count(), 0);
        let mut set = FileSet::new(false);
        set.add(&table, b"a,b\n").unwrap();
        assert!(set.add(&table, b"again").is_err(), "one path, two outputs");
        set.add_json(&manifest, &[1]).unwrap();
        set.commit().unwrap();
        // A rename sets the file's ctime: the table was renamed in after its manifest.
        use std::os::unix::fs::MetadataExt as _;
        let renamed = |p: &Path| {
            let m = fs::metadata(p).unwrap();
            (m.ctime(), m.ctime_nsec())
        };
        assert!(renamed(&table) >= renamed(&manifest));
        assert_eq!(fs::read_dir(root.path()).unwrap().count(), 2);
        let mut set = FileSet::new(false);
        assert!(set.add(&manifest, b"x").is_err(), "exists, no --force");
    }
}
