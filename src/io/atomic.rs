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

fn parent_folder(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// An output folder being built. Files go into a hidden staging folder next to the target;
/// [`OutputDir::commit`] moves it into place. Dropping it without committing removes the
/// staging folder and leaves any previous output untouched.
#[derive(Debug)]
pub struct OutputDir {
    target: PathBuf,
    staging: Option<tempfile::TempDir>,
    force: bool,
}

impl OutputDir {
    /// Prepares to write the folder `target`. Fails if it already exists and `force` is false,
    /// before any work is done, so a long run does not end in a refusal.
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
        let parent = parent_folder(target);
        fs::create_dir_all(&parent)
            .with_context(|| format!("cannot create folder {}", parent.display()))?;
        let name = target
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "out".to_string());
        let staging = tempfile::Builder::new()
            .prefix(&format!(".{name}.falltool-"))
            .tempdir_in(&parent)
            .with_context(|| format!("cannot create a staging folder in {}", parent.display()))?;
        Ok(Self {
            target: target.to_path_buf(),
            staging: Some(staging),
            force,
        })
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

    /// Moves the finished folder into place, replacing an old one only when `force` was given.
    pub fn commit(mut self) -> Result<PathBuf> {
        let staging = self.staging.take().expect("commit is called once");
        if self.target.exists() {
            if !self.force {
                bail!(
                    "output folder {} appeared while running (use --force to replace it)",
                    self.target.display()
                );
            }
            // Move the old folder aside first so that the swap is two renames, not a copy.
            let parent = parent_folder(&self.target);
            let trash = tempfile::Builder::new()
                .prefix(".falltool-old-")
                .tempdir_in(&parent)
                .context("cannot create a folder for the replaced output")?;
            let old = trash.path().join("old");
            fs::rename(&self.target, &old)
                .with_context(|| format!("cannot move the old {} aside", self.target.display()))?;
            drop(trash);
        }
        let staged = staging.keep();
        fs::rename(&staged, &self.target).with_context(|| {
            format!(
                "cannot move the finished output into {}",
                self.target.display()
            )
        })?;
        Ok(self.target.clone())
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
}
