//! Reduction modulo the unit-norm constraints `|q_b| = |q_d| = 1`.
//!
//! After expansion, every power `q4^k` of a constrained quaternion's scalar
//! part is rewritten as `q4^(k mod 2) (1 - q1^2 - q2^2 - q3^2)^(k div 2)`.
//! This is division by `q4^2 + q1^2 + q2^2 + q3^2 - 1`, which is monic in
//! `q4`, so the remainder (degree <= 1 in `q4`) is unique: an expression
//! vanishes on the unit sphere exactly when its remainder expands to zero.
//! Doing this for `q_b` and then `q_d` (independent variables) gives a
//! canonical form modulo both constraints.

use symbolica::prelude::*;

/// The quaternions whose norm is constrained, by symbol prefix.
pub const UNIT: [&str; 2] = ["qb", "qd"];

fn reduce_one(x: &Atom, prefix: &str) -> Atom {
    let q4 = parse!(&format!("{prefix}4"));
    let rest = parse!(&format!("1-{prefix}1^2-{prefix}2^2-{prefix}3^2"));
    let list = x.coefficient_list::<i8>(std::slice::from_ref(&q4));
    let mut out = Atom::num(0);
    for (key, coeff) in list {
        let mut k = None;
        for d in 0..32u32 {
            if key == q4.pow(d as i64) || (d == 0 && key == Atom::num(1)) {
                k = Some(d);
                break;
            }
        }
        let k = k.unwrap_or_else(|| panic!("unexpected monomial {key} in {prefix}4"));
        let mut term = coeff;
        if k % 2 == 1 {
            term *= &q4;
        }
        for _ in 0..k / 2 {
            term *= &rest;
        }
        out += term;
    }
    out.expand()
}

/// Canonical form of `x` modulo `|q_b| = |q_d| = 1`.
pub fn reduce(x: &Atom) -> Atom {
    let mut y = x.expand();
    for p in UNIT {
        y = reduce_one(&y, p);
    }
    y
}

/// `x` with the quaternion `prefix` set to the numbers `v` (exact integers).
pub fn substitute_quat(x: &Atom, prefix: &str, v: [i64; 4]) -> Atom {
    let mut y = x.clone();
    for (i, vi) in v.iter().enumerate() {
        y = y.replace(parse!(&format!("{prefix}{}", i + 1))).with(Atom::num(*vi));
    }
    y.expand()
}

/// Number of terms of an expanded expression (for reports).
pub fn term_count(x: &Atom) -> usize {
    let s = x.expand().to_string();
    if s == "0" {
        return 0;
    }
    // Count top-level + and - separators.
    let mut depth = 0i32;
    let mut n = 1;
    let b = s.as_bytes();
    for (i, c) in b.iter().enumerate() {
        match c {
            b'(' => depth += 1,
            b')' => depth -= 1,
            b'+' | b'-' if depth == 0 && i > 0 && b[i - 1] != b'^' && b[i - 1] != b'*' && b[i - 1] != b'/' => n += 1,
            _ => {}
        }
    }
    n
}
