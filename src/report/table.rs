//! CSV tables written with the `csv` crate from serde records: the header is
//! the record's field names, so header and values cannot drift apart.
//! Numbers keep a fixed number of decimals ([`Fixed`], [`Sci`]) so that a
//! regenerated table diffs cleanly against the committed one.

use serde::{Serialize, Serializer};

/// `f64` written with `D` decimals (`{:.D}`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fixed<const D: usize>(pub f64);

impl<const D: usize> Serialize for Fixed<D> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(&format_args!("{:.*}", D, self.0))
    }
}

/// `f64` in scientific notation with `D` decimals (`{:.De}`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sci<const D: usize>(pub f64);

impl<const D: usize> Serialize for Sci<D> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(&format_args!("{:.*e}", D, self.0))
    }
}

/// `u64` in hexadecimal with a `0x` prefix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hex(pub u64);

impl Serialize for Hex {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(&format_args!("{:#x}", self.0))
    }
}

/// Any `Display` value as written by `{}` (e.g. `f64` in Rust's shortest form).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plain<T>(pub T);

impl<T: std::fmt::Display> Serialize for Plain<T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(&self.0)
    }
}

/// Write `rows` as CSV into `out`, header first (from the record's field names).
pub fn write_rows<W: std::io::Write, T: Serialize>(
    out: W,
    rows: impl IntoIterator<Item = T>,
) -> Result<(), csv::Error> {
    let mut w = csv::Writer::from_writer(out);
    for row in rows {
        w.serialize(row)?;
    }
    w.flush()?;
    Ok(())
}

/// `rows` as a CSV string, header first.
pub fn to_string<T: Serialize>(rows: impl IntoIterator<Item = T>) -> Result<String, csv::Error> {
    let mut buf = Vec::new();
    write_rows(&mut buf, rows)?;
    String::from_utf8(buf).map_err(|e| csv::Error::from(std::io::Error::new(std::io::ErrorKind::InvalidData, e)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Serialize)]
    struct Row {
        a: Fixed<3>,
        b: Sci<2>,
        c: Hex,
        d: Option<Fixed<1>>,
        e: Plain<f64>,
    }

    #[test]
    fn header_from_fields_and_fixed_decimals() {
        let s = to_string([
            Row { a: Fixed(1.0), b: Sci(12345.0), c: Hex(255), d: None, e: Plain(0.1) },
            Row { a: Fixed(-2.5), b: Sci(0.0), c: Hex(0), d: Some(Fixed(2.26)), e: Plain(2.0) },
        ])
        .unwrap();
        assert_eq!(s, "a,b,c,d,e\n1.000,1.23e4,0xff,,0.1\n-2.500,0.00e0,0x0,2.3,2\n");
    }
}
