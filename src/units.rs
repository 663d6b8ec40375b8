//! Unit conversions at the edges (config, CLI, reports). Inside the code
//! everything is SI; rpm and degrees are converted once, with these constants.

/// rpm -> rad/s.
pub const RPM_TO_RAD_S: f64 = std::f64::consts::PI / 30.0;

/// rad/s -> rpm.
pub const RAD_S_TO_RPM: f64 = 30.0 / std::f64::consts::PI;

/// `x` as a person reads it in a message or a report: the shortest text that
/// reads back as `x`, in exponent form outside 1e-4..1e9 (so `1e308` is not
/// 309 digits and `5e-324` is not `0.000...`).
pub fn readable(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || !x.is_finite() || (1e-4..1e9).contains(&a) { format!("{x}") } else { format!("{x:e}") }
}

#[cfg(test)]
mod readable_tests {
    #[test]
    fn extremes_read_short() {
        assert_eq!(super::readable(1e308), "1e308");
        assert_eq!(super::readable(5e-324), "5e-324");
        assert_eq!(super::readable(-0.15), "-0.15");
        assert_eq!(super::readable(1000000.0), "1000000");
        assert_eq!(super::readable(f64::NEG_INFINITY), "-inf");
    }
}

/// A number that displays as [`readable`] does: `format!("{}", Readable(x))`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Readable(pub f64);

impl std::fmt::Display for Readable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&readable(self.0))
    }
}
