//! The run manifest: what produced an output, from what, with which parameters.

use std::fs::File;
use std::io::{BufReader, Read};
use std::path::Path;

use anyhow::{Context, Result};
use serde::Serialize;
use sha2::{Digest, Sha256};

/// One input file, identified by content so that a rerun can be checked against it.
#[derive(Debug, Clone, Serialize)]
pub struct InputFile {
    pub path: String,
    pub bytes: u64,
    pub sha256: String,
}

impl InputFile {
    /// Reads the file once to measure and hash it.
    pub fn hash(path: &Path) -> Result<Self> {
        let file =
            File::open(path).with_context(|| format!("cannot open input {}", path.display()))?;
        let mut reader = BufReader::with_capacity(1 << 16, file);
        let mut hasher = Sha256::new();
        let mut buf = vec![0u8; 1 << 16];
        let mut bytes = 0u64;
        loop {
            let n = reader
                .read(&mut buf)
                .with_context(|| format!("cannot read input {}", path.display()))?;
            if n == 0 {
                break;
            }
            bytes += n as u64;
            hasher.update(&buf[..n]);
        }
        Ok(Self {
            path: path.display().to_string(),
            bytes,
            sha256: hex(&hasher.finalize()),
        })
    }

    /// For inputs already in memory (avoids reading a file twice).
    pub fn from_bytes(path: &Path, bytes: &[u8]) -> Self {
        Self {
            path: path.display().to_string(),
            bytes: bytes.len() as u64,
            sha256: hex(&Sha256::digest(bytes)),
        }
    }
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// `manifest.json`, written next to every run's outputs.
///
/// Times are the only fields that differ between two runs with the same inputs and seed; they
/// are kept out of the other outputs so that those stay byte-identical.
#[derive(Debug, Clone, Serialize)]
pub struct Manifest {
    pub tool: &'static str,
    pub version: &'static str,
    pub subcommand: String,
    pub command_line: Vec<String>,
    pub parameters: serde_json::Value,
    pub seed: Option<u64>,
    pub inputs: Vec<InputFile>,
    pub outputs: Vec<String>,
    pub started_at: String,
    pub finished_at: Option<String>,
    /// Subcommand-specific facts about the run (counts, skipped files, warnings).
    pub details: serde_json::Map<String, serde_json::Value>,
}

impl Manifest {
    /// Starts a manifest now; `parameters` is the subcommand's full argument set.
    pub fn start(subcommand: &str, parameters: impl Serialize, seed: Option<u64>) -> Self {
        Self {
            tool: env!("CARGO_PKG_NAME"),
            version: env!("CARGO_PKG_VERSION"),
            subcommand: subcommand.to_string(),
            command_line: std::env::args().collect(),
            parameters: serde_json::to_value(parameters).unwrap_or(serde_json::Value::Null),
            seed,
            inputs: Vec::new(),
            outputs: Vec::new(),
            started_at: now(),
            finished_at: None,
            details: serde_json::Map::new(),
        }
    }

    /// Records an input file (size and SHA-256).
    pub fn add_input(&mut self, path: &Path) -> Result<()> {
        self.inputs.push(InputFile::hash(path)?);
        Ok(())
    }

    pub fn add_output(&mut self, relative: impl Into<String>) {
        self.outputs.push(relative.into());
    }

    pub fn detail(&mut self, key: &str, value: impl Serialize) {
        self.details.insert(
            key.to_string(),
            serde_json::to_value(value).unwrap_or(serde_json::Value::Null),
        );
    }

    /// Stamps the end time; call just before writing.
    pub fn finish(&mut self) {
        self.finished_at = Some(now());
    }
}

fn now() -> String {
    chrono::Utc::now().to_rfc3339_opts(chrono::SecondsFormat::Millis, true)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hashes_match_known_sha256() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("abc.txt");
        std::fs::write(&p, b"abc").unwrap();
        let f = InputFile::hash(&p).unwrap();
        assert_eq!(f.bytes, 3);
        assert_eq!(
            f.sha256,
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        assert_eq!(InputFile::from_bytes(&p, b"abc").sha256, f.sha256);
    }
}
