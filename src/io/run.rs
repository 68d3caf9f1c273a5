//! The run helper every subcommand that writes a folder goes through: it owns the staged
//! output folder and the manifest, so a command only says what to write.
//!
//! The manifest is written last and the folder committed whole, so `manifest.json` existing
//! means every file it lists exists too (Make can use it as the target).

use std::path::{Path, PathBuf};

use anyhow::Result;
use serde::Serialize;

use super::{Manifest, OutputDir};

/// One run's output folder and its manifest, staged until [`RunOutput::commit`].
#[derive(Debug)]
pub struct RunOutput {
    dir: OutputDir,
    manifest: Manifest,
}

impl RunOutput {
    /// Prepares `out` (refused if it exists, unless `force`) and starts the manifest with the
    /// subcommand's resolved parameters.
    pub fn create(
        out: &Path,
        force: bool,
        subcommand: &str,
        parameters: impl Serialize,
        seed: Option<u64>,
    ) -> Result<Self> {
        let dir = OutputDir::create(out, force)?;
        Ok(Self {
            dir,
            manifest: Manifest::start(subcommand, parameters, seed),
        })
    }

    /// Wraps a folder and a manifest that were prepared separately (the manifest may already
    /// hold inputs read before the folder was known to be needed).
    pub fn from_parts(dir: OutputDir, manifest: Manifest) -> Self {
        Self { dir, manifest }
    }

    pub fn manifest(&mut self) -> &mut Manifest {
        &mut self.manifest
    }

    pub fn dir(&self) -> &OutputDir {
        &self.dir
    }

    /// The final location of the folder.
    pub fn target(&self) -> &Path {
        self.dir.target()
    }

    /// Where to write a file (for writers that need a path) that ends up at `out/relative`.
    /// The file is listed in the manifest.
    pub fn path_for(&mut self, relative: &str) -> PathBuf {
        self.manifest.add_output(relative);
        self.dir.path(relative)
    }

    /// Writes a whole file and lists it in the manifest.
    pub fn write(&mut self, relative: &str, bytes: &[u8]) -> Result<()> {
        self.dir.write(relative, bytes)?;
        self.manifest.add_output(relative);
        Ok(())
    }

    /// Writes pretty JSON (with a final newline) and lists it in the manifest.
    pub fn write_json<T: Serialize>(&mut self, relative: &str, value: &T) -> Result<()> {
        self.dir.write_json(relative, value)?;
        self.manifest.add_output(relative);
        Ok(())
    }

    /// Records a subcommand-specific fact in the manifest's `details`.
    pub fn detail(&mut self, key: &str, value: impl Serialize) {
        self.manifest.detail(key, value);
    }

    /// Stamps the end time, writes `manifest.json` and moves the folder into place.
    pub fn commit(mut self) -> Result<PathBuf> {
        for input in &self.manifest.inputs {
            self.dir.protect(Path::new(&input.path));
        }
        self.manifest.finish();
        self.dir.write_json("manifest.json", &self.manifest)?;
        self.dir.commit()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commit_writes_listed_files_and_manifest_last() {
        let root = tempfile::tempdir().unwrap();
        let target = root.path().join("out");
        let mut run =
            RunOutput::create(&target, false, "test", serde_json::json!({"k": 1}), Some(7))
                .unwrap();
        run.write("a.txt", b"a").unwrap();
        run.write_json("b.json", &[1, 2]).unwrap();
        run.detail("count", 2);
        assert!(!target.exists(), "nothing appears before commit");
        run.commit().unwrap();
        let manifest: serde_json::Value =
            serde_json::from_slice(&std::fs::read(target.join("manifest.json")).unwrap()).unwrap();
        assert_eq!(manifest["outputs"], serde_json::json!(["a.txt", "b.json"]));
        assert_eq!(manifest["details"]["count"], 2);
        assert_eq!(manifest["seed"], 7);
        assert_eq!(std::fs::read(target.join("a.txt")).unwrap(), b"a");
    }

    #[test]
    fn dropped_run_leaves_nothing() {
        let root = tempfile::tempdir().unwrap();
        let target = root.path().join("out");
        {
            let mut run = RunOutput::create(&target, false, "test", (), None).unwrap();
            run.write("a.txt", b"half").unwrap();
        }
        assert_eq!(std::fs::read_dir(root.path()).unwrap().count(), 0);
    }
}
