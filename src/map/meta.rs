//! The map YAML, read the way nav2's `map_io.cpp` (`loadMapYaml`) reads it.
//!
//! nav2's rules, key by key (yaml-cpp conversions, so a quoted number is still a number):
//! - `image` (string, required, non-empty). A path that does not start with `/` is relative to
//!   the folder holding the YAML (`dirname(yaml) + "/" + image`); an absolute path is used as
//!   is.
//! - `resolution` (double, required): metres per pixel.
//! - `origin` (sequence of exactly 3 doubles, required): the pose `[x, y, yaw]` of the
//!   lower-left corner of the lower-left pixel in the map frame; any other length is an error
//!   ("value of the 'origin' tag should have 3 elements, not N").
//! - `free_thresh`, `occupied_thresh` (doubles, required). nav2 does not check their order on
//!   load.
//! - `mode` (optional, default `trinary`): `trinary`, `scale` or `raw` (case-insensitive);
//!   anything else is an error.
//! - `negate` (required): read as an int (non-zero = true), failing that as a bool.
//! - Every other key (`map_type`, …) is ignored.
//!
//! Two deviations: nav2 accepts any resolution; here it must be finite and positive, because a
//! zero or negative resolution makes every world↔pixel conversion meaningless. And the
//! thresholds must be probabilities with `free_thresh` < `occupied_thresh`: nav2 compares a
//! shade's occupancy against them, so a value outside [0, 1] classes every pixel alike and
//! crossed thresholds make "free" unreachable; both are a typo, not a map.

use serde::Serialize;
use serde_yaml_ng::Value;

use super::MapError;

/// How pixel shades become occupancy values (nav2 `MapMode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum MapMode {
    /// Occupied (100), free (0) or unknown (−1) by the two thresholds.
    Trinary,
    /// Like trinary, but shades between the thresholds become 0..100 linearly, and any pixel
    /// that is not fully opaque is unknown.
    Scale,
    /// The grey value itself (0..100), anything above 100 unknown.
    Raw,
}

impl MapMode {
    pub fn parse(text: &str) -> Result<Self, MapError> {
        match text.to_ascii_lowercase().as_str() {
            "trinary" => Ok(Self::Trinary),
            "scale" => Ok(Self::Scale),
            "raw" => Ok(Self::Raw),
            _ => Err(MapError::BadKey {
                key: "mode",
                reason: format!("'{text}' is not one of trinary, scale, raw"),
            }),
        }
    }
}

/// The contents of a map YAML file.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MapMetadata {
    /// The `image` entry exactly as written (not yet resolved against the YAML's folder).
    pub image: String,
    /// Metres per pixel.
    pub resolution: f64,
    /// `[x, y, yaw]` of the lower-left corner of the lower-left pixel (metres, radians).
    pub origin: [f64; 3],
    pub negate: bool,
    pub occupied_thresh: f64,
    pub free_thresh: f64,
    pub mode: MapMode,
}

impl MapMetadata {
    /// Parses the text of a map YAML file.
    pub fn from_yaml_str(text: &str) -> Result<Self, MapError> {
        let doc: Value =
            serde_yaml_ng::from_str(text).map_err(|e| MapError::Yaml(e.to_string()))?;
        if !doc.is_mapping() {
            return Err(MapError::Yaml(
                "the document is not a mapping of keys".into(),
            ));
        }
        let image = match doc.get("image") {
            None => return Err(MapError::MissingKey("image")),
            Some(v) => scalar_text(v).ok_or_else(|| MapError::BadKey {
                key: "image",
                reason: "not a string".into(),
            })?,
        };
        if image.is_empty() {
            return Err(MapError::BadKey {
                key: "image",
                reason: "the image tag is empty".into(),
            });
        }
        let resolution = get_f64(&doc, "resolution")?;
        if !(resolution.is_finite() && resolution > 0.0) {
            return Err(MapError::BadKey {
                key: "resolution",
                reason: format!("{resolution} is not a positive number of metres per pixel"),
            });
        }
        let origin = match doc.get("origin") {
            None => return Err(MapError::MissingKey("origin")),
            Some(Value::Sequence(items)) => {
                let values = items
                    .iter()
                    .map(as_f64)
                    .collect::<Option<Vec<f64>>>()
                    .ok_or_else(|| MapError::BadKey {
                        key: "origin",
                        reason: "an element is not a number".into(),
                    })?;
                if values.len() != 3 {
                    return Err(MapError::BadKey {
                        key: "origin",
                        reason: format!(
                            "value of the 'origin' tag should have 3 elements, not {}",
                            values.len()
                        ),
                    });
                }
                if let Some(bad) = values.iter().find(|v| !v.is_finite()) {
                    return Err(MapError::BadKey {
                        key: "origin",
                        reason: format!("{bad} is not a finite number of metres or radians"),
                    });
                }
                [values[0], values[1], values[2]]
            }
            Some(_) => {
                return Err(MapError::BadKey {
                    key: "origin",
                    reason: "not a sequence [x, y, yaw]".into(),
                });
            }
        };
        let free_thresh = get_probability(&doc, "free_thresh")?;
        let occupied_thresh = get_probability(&doc, "occupied_thresh")?;
        if free_thresh >= occupied_thresh {
            return Err(MapError::BadKey {
                key: "free_thresh",
                reason: format!(
                    "{free_thresh} is not below occupied_thresh {occupied_thresh}: no shade \
                     would be free"
                ),
            });
        }
        let mode = match doc.get("mode") {
            None => MapMode::Trinary,
            Some(v) => MapMode::parse(&scalar_text(v).ok_or_else(|| MapError::BadKey {
                key: "mode",
                reason: "not a string".into(),
            })?)?,
        };
        let negate = match doc.get("negate") {
            None => return Err(MapError::MissingKey("negate")),
            Some(v) => as_negate(v).ok_or_else(|| MapError::BadKey {
                key: "negate",
                reason: "neither an integer nor a boolean".into(),
            })?,
        };
        Ok(Self {
            image,
            resolution,
            origin,
            negate,
            occupied_thresh,
            free_thresh,
            mode,
        })
    }
}

fn get_probability(doc: &Value, key: &'static str) -> Result<f64, MapError> {
    let v = get_f64(doc, key)?;
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(MapError::BadKey {
            key,
            reason: format!("{v} is not a probability in [0, 1]"),
        })
    }
}

fn get_f64(doc: &Value, key: &'static str) -> Result<f64, MapError> {
    let v = doc.get(key).ok_or(MapError::MissingKey(key))?;
    as_f64(v).ok_or_else(|| MapError::BadKey {
        key,
        reason: "not a number".into(),
    })
}

/// yaml-cpp's `as<double>`: a number, or a (quoted) scalar whose text is one.
fn as_f64(v: &Value) -> Option<f64> {
    match v {
        Value::Number(n) => n.as_f64(),
        Value::String(s) => s.trim().parse().ok(),
        _ => None,
    }
}

fn scalar_text(v: &Value) -> Option<String> {
    match v {
        Value::String(s) => Some(s.clone()),
        Value::Number(n) => Some(n.to_string()),
        Value::Bool(b) => Some(b.to_string()),
        _ => None,
    }
}

/// nav2 reads `negate` as an int first (non-zero is true), then as a bool.
fn as_negate(v: &Value) -> Option<bool> {
    match v {
        Value::Number(n) => n.as_i64().map(|i| i != 0),
        Value::Bool(b) => Some(*b),
        Value::String(s) => {
            let s = s.trim();
            if let Ok(i) = s.parse::<i64>() {
                return Some(i != 0);
            }
            // yaml-cpp's bool spellings.
            match s.to_ascii_lowercase().as_str() {
                "true" | "yes" | "on" | "y" => Some(true),
                "false" | "no" | "off" | "n" => Some(false),
                _ => None,
            }
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_testmap_yaml() {
        let m = MapMetadata::from_yaml_str(
            "image: \"testmap.png\"\nresolution: 0.1\norigin: [2.0, 3.0, 1.0]\n\
             occupied_thresh: 0.65\nfree_thresh: 0.196\nnegate: 0\nmode: \"trinary\"\n",
        )
        .unwrap();
        assert_eq!(m.image, "testmap.png");
        assert_eq!(m.origin, [2.0, 3.0, 1.0]);
        assert_eq!(m.mode, MapMode::Trinary);
        assert!(!m.negate);
    }

    #[test]
    fn mode_defaults_to_trinary_and_negate_may_be_bool() {
        let m = MapMetadata::from_yaml_str(
            "image: a.pgm\nresolution: '0.05'\norigin: [0, 0, 0]\nnegate: true\n\
             occupied_thresh: 0.65\nfree_thresh: 0.196\nmap_type: occupancy\n",
        )
        .unwrap();
        assert_eq!(m.mode, MapMode::Trinary);
        assert!(m.negate);
        assert_eq!(m.resolution, 0.05);
    }

    #[test]
    fn every_number_must_be_finite() {
        for origin in ["[.inf, 0.0, 0.0]", "[0, -.inf, 0]", "[0, 0, .nan]"] {
            let e = MapMetadata::from_yaml_str(&format!(
                "image: a.pgm\nresolution: 0.05\norigin: {origin}\nnegate: 0\n\
                 occupied_thresh: 0.65\nfree_thresh: 0.196\n"
            ))
            .unwrap_err();
            assert!(e.to_string().contains("'origin'"), "{origin}: {e}");
            assert!(
                e.to_string().contains("not a finite number"),
                "{origin}: {e}"
            );
        }
        let e = MapMetadata::from_yaml_str(
            "image: a.pgm\nresolution: .inf\norigin: [0, 0, 0]\nnegate: 0\n\
             occupied_thresh: 0.65\nfree_thresh: 0.196\n",
        )
        .unwrap_err();
        assert!(e.to_string().contains("'resolution'"), "{e}");
    }

    #[test]
    fn origin_must_have_three_elements() {
        let e = MapMetadata::from_yaml_str(
            "image: a.pgm\nresolution: 0.05\norigin: [0, 0]\nnegate: 0\n\
             occupied_thresh: 0.65\nfree_thresh: 0.196\n",
        )
        .unwrap_err();
        assert!(
            e.to_string().contains("should have 3 elements, not 2"),
            "{e}"
        );
    }

    #[test]
    fn missing_and_bad_keys_are_named() {
        let e = MapMetadata::from_yaml_str("image: a.pgm\nresolution: 0.05\n").unwrap_err();
        assert!(e.to_string().contains("'origin'"), "{e}");
        let e = MapMetadata::from_yaml_str(
            "image: a.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\n\
             occupied_thresh: 0.65\nfree_thresh: 0.196\nmode: fancy\n",
        )
        .unwrap_err();
        assert!(e.to_string().contains("fancy"), "{e}");
        let e = MapMetadata::from_yaml_str(
            "image: a.pgm\nresolution: 0\norigin: [0, 0, 0]\nnegate: 0\n\
             occupied_thresh: 0.65\nfree_thresh: 0.196\n",
        )
        .unwrap_err();
        assert!(e.to_string().contains("resolution"), "{e}");
    }
}
