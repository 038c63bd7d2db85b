//! JSON has no NaN: serde_json writes a non-finite `f64` as `null`. These
//! helpers read that `null` back as NaN, so a record with "no value" numbers
//! (an empty comparison's mean, a pose component the targets cannot fix)
//! loads again instead of failing.
//!
//! Use with `#[serde(deserialize_with = "tunnelrecon_geometry::serde_f64::nan_if_null")]`.

use serde::{Deserialize, Deserializer};

/// A number, or `null` read as NaN.
///
/// # Errors
/// Neither a number nor `null`.
pub fn nan_if_null<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// An array of numbers whose `null`s are read as NaN.
///
/// # Errors
/// Not an array of numbers and `null`s.
pub fn nan_if_null_vec<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
    Ok(Vec::<Option<f64>>::deserialize(d)?.into_iter().map(|v| v.unwrap_or(f64::NAN)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Deserialize)]
    struct S {
        #[serde(deserialize_with = "nan_if_null")]
        x: f64,
        #[serde(deserialize_with = "nan_if_null_vec")]
        v: Vec<f64>,
    }

    #[test]
    fn null_reads_as_nan_and_numbers_as_themselves() {
        let s: S = serde_json::from_str(r#"{"x": null, "v": [1.5, null]}"#).unwrap();
        assert!(s.x.is_nan());
        assert_eq!(s.v[0], 1.5);
        assert!(s.v[1].is_nan());
        let s: S = serde_json::from_str(r#"{"x": -2.25, "v": []}"#).unwrap();
        assert_eq!(s.x, -2.25);
        assert!(serde_json::from_str::<S>(r#"{"x": "a", "v": []}"#).is_err());
    }
}
