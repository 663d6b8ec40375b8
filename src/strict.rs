//! Exact-length arrays in input files: serde's fixed-size arrays take the
//! first N elements of a longer TOML array and drop the rest (`psi_deg =
//! [100, 200, 300]` would read as `[100, 200]`). A range is exactly two
//! numbers and a point exactly its dimension, so these read the whole array
//! and refuse any other length, naming the length found and the one allowed.

use serde::de::{Deserialize, Deserializer, Error};

fn exact<E: Error, const N: usize>(v: &[f64]) -> Result<[f64; N], E> {
    <[f64; N]>::try_from(v).map_err(|_| {
        let what = if N == 2 { "exactly 2 numbers [lo, hi]".to_string() } else { format!("exactly {N} numbers") };
        E::invalid_length(v.len(), &what.as_str())
    })
}

/// `[f64; N]`, refusing an array of any other length.
pub fn array<'de, D: Deserializer<'de>, const N: usize>(d: D) -> Result<[f64; N], D::Error> {
    exact(&Vec::<f64>::deserialize(d)?)
}

/// `Option<[f64; N]>` (with `#[serde(default)]`), refusing an array of any other length.
pub fn option_array<'de, D: Deserializer<'de>, const N: usize>(d: D) -> Result<Option<[f64; N]>, D::Error> {
    Option::<Vec<f64>>::deserialize(d)?.map(|v| exact(&v)).transpose()
}

/// `Vec<[f64; N]>`, refusing an element of any other length.
pub fn vec_of_arrays<'de, D: Deserializer<'de>, const N: usize>(d: D) -> Result<Vec<[f64; N]>, D::Error> {
    Vec::<Vec<f64>>::deserialize(d)?.iter().map(|v| exact(v)).collect()
}

/// Refuse a JSON file in which a value at one of `paths` is not an object
/// (`a.b` a nested key, `a[]` every element of the array `a`, `""` the
/// root; a missing or null value is left to the parser): serde reads a
/// struct from an array of its fields in order too, which no writer here
/// produces and a reader should not guess at.
pub fn objects_at(v: &serde_json::Value, paths: &[&str]) -> Result<(), String> {
    fn at<'a>(v: &'a serde_json::Value, path: &str, shown: &str, out: &mut Vec<(String, &'a serde_json::Value)>) {
        if path.is_empty() {
            out.push((shown.to_string(), v));
            return;
        }
        let (head, rest) = path.split_once('.').unwrap_or((path, ""));
        let (key, each) = head.strip_suffix("[]").map_or((head, false), |k| (k, true));
        let Some(x) = v.get(key) else { return };
        let name = if shown.is_empty() { key.to_string() } else { format!("{shown}.{key}") };
        if each {
            for (i, e) in x.as_array().into_iter().flatten().enumerate() {
                at(e, rest, &format!("{name}[{i}]"), out);
            }
        } else {
            at(x, rest, &name, out);
        }
    }
    for p in paths {
        let mut found = Vec::new();
        at(v, p, "", &mut found);
        for (name, x) in found {
            if !(x.is_object() || x.is_null()) {
                let name = if name.is_empty() { "the file".to_string() } else { name };
                return Err(format!(
                    "{name} is not a JSON object with named fields: write it as {{\"key\": value, ...}}"
                ));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #[derive(serde::Deserialize, Debug)]
    struct T {
        #[serde(deserialize_with = "super::array")]
        a: [f64; 2],
        #[serde(default, deserialize_with = "super::option_array")]
        b: Option<[f64; 3]>,
        #[serde(default, deserialize_with = "super::vec_of_arrays")]
        c: Vec<[f64; 3]>,
    }

    #[test]
    fn only_the_exact_length_is_read() {
        let t: T = toml::from_str("a = [1, 2]\nb = [1, 2, 3]\nc = [[1, 2, 3]]").unwrap();
        assert_eq!((t.a, t.b, t.c), ([1.0, 2.0], Some([1.0, 2.0, 3.0]), vec![[1.0, 2.0, 3.0]]));
        for bad in ["a = [1, 2, 3]", "a = [1]", "a = [1, 2]\nb = [1, 2, 3, 4]", "a = [1, 2]\nc = [[1, 2, 3, 4]]"] {
            let e = toml::from_str::<T>(bad).unwrap_err().to_string();
            assert!(e.contains("invalid length") && e.contains("exactly"), "{bad}: {e}");
        }
        assert!(toml::from_str::<T>("a = [1, 2, \"x\"]").is_err());
    }
}
