//! A run's config as a Flower SuperNode fuses it: the app's defaults (`[tool.flwr.app.config]`
//! of the pyproject.toml inside its FAB, a zip; nested tables flattened with dots) overridden
//! by the run's `override_config` (`flwr run --run-config`).

use std::collections::BTreeMap;
use std::io::Read as _;

use super::objects::Value;
use super::proto;

#[derive(Debug, thiserror::Error)]
pub enum RunConfigError {
    #[error("the run's FAB is not a zip archive: {0}")]
    Zip(String),
    #[error("the run's FAB has no pyproject.toml")]
    NoPyproject,
    #[error("the FAB's pyproject.toml is larger than {MAX_PYPROJECT_BYTES} bytes")]
    PyprojectTooLarge,
    #[error("the FAB the SuperLink sent hashes to {actual}, not to the run's FAB hash {expected}")]
    FabHash { expected: String, actual: String },
    #[error("the FAB's pyproject.toml: {0}")]
    Toml(String),
    #[error("run config key {key}: {why}")]
    Key { key: String, why: String },
}

/// The fused config, by key.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunConfig(pub BTreeMap<String, Value>);

impl RunConfig {
    pub fn fuse(
        fab: &[u8],
        overrides: &BTreeMap<String, proto::Scalar>,
    ) -> Result<Self, RunConfigError> {
        let mut config = defaults(fab)?;
        for (key, scalar) in overrides {
            let value = scalar_value(scalar).ok_or_else(|| RunConfigError::Key {
                key: key.clone(),
                why: "the run overrides it with no value".into(),
            })?;
            config.insert(key.clone(), value);
        }
        Ok(Self(config))
    }

    /// This config with `defaults` for the keys it lacks (a ServerApp other than falltool's
    /// sends none of falltool's keys).
    pub fn with_defaults(&self, defaults: &[(&str, Value)]) -> RunConfig {
        let mut out = self.0.clone();
        for (key, value) in defaults {
            out.entry(key.to_string()).or_insert_with(|| value.clone());
        }
        RunConfig(out)
    }

    fn value(&self, key: &str) -> Result<&Value, RunConfigError> {
        self.0.get(key).ok_or_else(|| RunConfigError::Key {
            key: key.into(),
            why: "missing (the app's pyproject.toml and the run's overrides lack it)".into(),
        })
    }

    pub fn f64(&self, key: &str) -> Result<f64, RunConfigError> {
        let v = self.value(key)?;
        v.as_f64().ok_or_else(|| RunConfigError::Key {
            key: key.into(),
            why: format!("{v:?} is not a number"),
        })
    }

    /// A non-negative integer (Python's `str(int)` round trip the Flower App's flags take).
    pub fn usize(&self, key: &str) -> Result<usize, RunConfigError> {
        let v = self.value(key)?;
        (v.as_i64())
            .and_then(|i| usize::try_from(i).ok())
            .ok_or_else(|| RunConfigError::Key {
                key: key.into(),
                why: format!("{v:?} is not an integer ≥ 0"),
            })
    }

    pub fn u64(&self, key: &str) -> Result<u64, RunConfigError> {
        Ok(self.usize(key)? as u64)
    }

    pub fn str(&self, key: &str) -> Result<&str, RunConfigError> {
        match self.value(key)? {
            Value::Str(s) => Ok(s),
            v => Err(RunConfigError::Key {
                key: key.into(),
                why: format!("{v:?} is not a string"),
            }),
        }
    }
}

fn scalar_value(s: &proto::Scalar) -> Option<Value> {
    use proto::scalar::Scalar as S;
    Some(match s.scalar.as_ref()? {
        S::Double(x) => Value::Double(*x),
        S::Uint64(x) => Value::Uint(*x),
        S::Sint64(x) => Value::Sint(*x),
        S::Bool(x) => Value::Bool(*x),
        S::String(x) => Value::Str(x.clone()),
        S::Bytes(x) => Value::Bytes(x.clone()),
    })
}

/// A Flower App's pyproject.toml is a few KB; reading stops past this, whatever the zip says
/// (a zip bomb inflates one small entry to gigabytes).
pub const MAX_PYPROJECT_BYTES: u64 = 1 << 20;

/// Checks that `fab` is the FAB the run names: flwr's FAB hash is the SHA-256 of its bytes.
pub fn check_fab_hash(fab: &[u8], expected: &str) -> Result<(), RunConfigError> {
    use sha2::Digest;
    let actual: String = sha2::Sha256::digest(fab)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    if actual.eq_ignore_ascii_case(expected) {
        Ok(())
    } else {
        Err(RunConfigError::FabHash {
            expected: expected.to_string(),
            actual,
        })
    }
}

fn defaults(fab: &[u8]) -> Result<BTreeMap<String, Value>, RunConfigError> {
    let mut zip = zip::ZipArchive::new(std::io::Cursor::new(fab))
        .map_err(|e| RunConfigError::Zip(e.to_string()))?;
    let mut text = String::new();
    let entry = zip
        .by_name("pyproject.toml")
        .map_err(|_| RunConfigError::NoPyproject)?;
    entry
        .take(MAX_PYPROJECT_BYTES + 1)
        .read_to_string(&mut text)
        .map_err(|e| RunConfigError::Zip(e.to_string()))?;
    if text.len() as u64 > MAX_PYPROJECT_BYTES {
        return Err(RunConfigError::PyprojectTooLarge);
    }
    let doc: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| RunConfigError::Toml(e.to_string()))?;
    let config = doc
        .get("tool")
        .and_then(|t| t.get("flwr"))
        .and_then(|t| t.get("app"))
        .and_then(|t| t.get("config"));
    let mut out = BTreeMap::new();
    if let Some(toml::Value::Table(table)) = config {
        flatten("", table, &mut out)?;
    }
    Ok(out)
}

fn flatten(
    prefix: &str,
    table: &toml::Table,
    out: &mut BTreeMap<String, Value>,
) -> Result<(), RunConfigError> {
    for (k, v) in table {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        let value = match v {
            toml::Value::Table(t) => {
                flatten(&key, t, out)?;
                continue;
            }
            toml::Value::String(s) => Value::Str(s.clone()),
            toml::Value::Integer(i) => Value::Sint(*i),
            toml::Value::Float(f) => Value::Double(*f),
            toml::Value::Boolean(b) => Value::Bool(*b),
            other => {
                return Err(RunConfigError::Key {
                    key,
                    why: format!("{other} is not an int, float, bool or string"),
                });
            }
        };
        out.insert(key, value);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write as _;

    fn fab(pyproject: &str) -> Vec<u8> {
        let mut buf = std::io::Cursor::new(Vec::new());
        let mut w = zip::ZipWriter::new(&mut buf);
        let opts = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated);
        w.start_file("pyproject.toml", opts).unwrap();
        w.write_all(pyproject.as_bytes()).unwrap();
        w.finish().unwrap();
        buf.into_inner()
    }

    #[test]
    fn a_zip_bomb_pyproject_is_refused_and_the_fab_hash_is_checked() {
        // 64 MiB of blanks deflate to about 64 KiB; reading stops past 1 MiB.
        let huge = format!("{}[tool.flwr.app.config]\nx = 1\n", " ".repeat(64 << 20));
        let bomb = fab(&huge);
        assert!(bomb.len() < 1 << 20, "{}", bomb.len());
        let err = RunConfig::fuse(&bomb, &BTreeMap::new()).unwrap_err();
        assert!(matches!(err, RunConfigError::PyprojectTooLarge), "{err}");
        let good = fab("[tool.flwr.app.config]\nx = 1\n");
        use sha2::Digest;
        let hash: String = sha2::Sha256::digest(&good)
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        assert!(check_fab_hash(&good, &hash).is_ok());
        let err = check_fab_hash(&bomb, &hash).unwrap_err().to_string();
        assert!(
            err.contains(&format!("not to the run's FAB hash {hash}")),
            "{err}"
        );
    }

    #[test]
    fn overrides_win_over_the_fabs_defaults() {
        let fab = fab(
            "[tool.flwr.app.config]\nlocal-epochs = 1\nlearning-rate = 0.0001\nname = \"x\"\n[tool.flwr.app.config.nested]\nk = true\n",
        );
        let overrides = BTreeMap::from([(
            "local-epochs".to_string(),
            proto::Scalar {
                scalar: Some(proto::scalar::Scalar::Sint64(3)),
            },
        )]);
        let c = RunConfig::fuse(&fab, &overrides).unwrap();
        assert_eq!(c.usize("local-epochs").unwrap(), 3);
        assert_eq!(c.f64("learning-rate").unwrap(), 1e-4);
        assert_eq!(c.str("name").unwrap(), "x");
        assert_eq!(c.0["nested.k"], Value::Bool(true));
        let err = c.usize("batch-size").unwrap_err().to_string();
        assert!(err.contains("run config key batch-size: missing"), "{err}");
    }
}
