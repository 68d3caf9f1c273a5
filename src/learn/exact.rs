//! Bit-exact `f64` in JSON: values are written as strings in Rust's shortest round-trip form
//! and parsed back with `str::parse`, because serde_json's default float parser is
//! best-effort (it may miss the last bit), and a saved model must score exactly as it did
//! when fitted.

use serde::{Deserialize, Deserializer, Serializer};

fn parse<E: serde::de::Error>(s: &str) -> Result<f64, E> {
    s.parse::<f64>()
        .map_err(|_| E::custom(format!("`{s}` is not a number")))
}

/// `#[serde(with = "crate::learn::exact::scalar")]` for an `f64`.
pub mod scalar {
    use super::*;

    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&format!("{v:?}"))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        let s = String::deserialize(d)?;
        parse(&s)
    }
}

/// `#[serde(with = "crate::learn::exact::vec")]` for a `Vec<f64>`.
pub mod vec {
    use super::*;
    use serde::ser::SerializeSeq;

    pub fn serialize<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
        let mut seq = s.serialize_seq(Some(v.len()))?;
        for x in v {
            seq.serialize_element(&format!("{x:?}"))?;
        }
        seq.end()
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        Vec::<String>::deserialize(d)?
            .iter()
            .map(|s| parse(s))
            .collect()
    }
}

/// `#[serde(with = "crate::learn::exact::matrix")]` for a `Vec<Vec<f64>>`.
pub mod matrix {
    use super::*;
    use serde::ser::SerializeSeq;

    pub fn serialize<S: Serializer>(v: &[Vec<f64>], s: S) -> Result<S::Ok, S::Error> {
        let mut seq = s.serialize_seq(Some(v.len()))?;
        for row in v {
            let cells: Vec<String> = row.iter().map(|x| format!("{x:?}")).collect();
            seq.serialize_element(&cells)?;
        }
        seq.end()
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Vec<f64>>, D::Error> {
        Vec::<Vec<String>>::deserialize(d)?
            .iter()
            .map(|row| row.iter().map(|s| parse(s)).collect())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    #[derive(serde::Serialize, serde::Deserialize, PartialEq, Debug)]
    struct Holder {
        #[serde(with = "super::scalar")]
        a: f64,
        #[serde(with = "super::vec")]
        b: Vec<f64>,
        #[serde(with = "super::matrix")]
        c: Vec<Vec<f64>>,
    }

    #[test]
    fn floats_round_trip_bit_exactly() {
        let awkward = [
            0.1 + 0.2,
            1.0 / 3.0,
            f64::MIN_POSITIVE,
            -0.0,
            1e300 * 7.0,
            f64::INFINITY,
            f64::from_bits(1),
        ];
        let h = Holder {
            a: std::f64::consts::PI,
            b: awkward.to_vec(),
            c: vec![awkward.to_vec(), vec![]],
        };
        let text = serde_json::to_string(&h).unwrap();
        let back: Holder = serde_json::from_str(&text).unwrap();
        for (x, y) in h.b.iter().zip(&back.b) {
            assert_eq!(x.to_bits(), y.to_bits());
        }
        assert_eq!(h.a.to_bits(), back.a.to_bits());
        assert_eq!(back.c[0].len(), awkward.len());
        assert!(serde_json::from_str::<Holder>(r#"{"a":"x","b":[],"c":[]}"#).is_err());
    }
}
