//! Truncated Taylor jets in time: a quantity and its first three time
//! derivatives, `[x, x', x'', x''']`, carried through arithmetic by the
//! Leibniz rule (forward-mode automatic differentiation of order 3). The
//! position loop is written once over [`Real`], so that the same code gives
//! the command (`f64`) and its exact time derivatives ([`Jet`]) for the
//! attitude feed-forward ([`crate::control::feedforward`]).
//!
//! A branch (a `max`, a limit) follows the value: a jet at a switching point
//! carries the derivative of the branch taken, i.e. a one-sided derivative.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// The scalar the position loop is written over: `f64`, or a [`Jet`].
pub trait Real:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self>
{
    /// A constant.
    fn cst(x: f64) -> Self;
    /// The value (the jet's zeroth coefficient).
    fn value(self) -> f64;
    /// The square root.
    fn sqrt(self) -> Self;
    /// The larger by value (as `f64::max`: a NaN loses).
    fn max(self, o: Self) -> Self;
    /// The smaller by value (as `f64::min`: a NaN loses).
    fn min(self, o: Self) -> Self;
    /// The square of a norm `root = sqrt(sum)` of a sum of squares `sum`:
    /// `f64` squares the root (the position loop's arithmetic as the
    /// committed studies ran it), a jet takes the sum, whose derivatives
    /// exist where the root's do not (at zero).
    fn square_of_root(root: Self, sum: Self) -> Self;
}

impl Real for f64 {
    #[inline(always)]
    fn cst(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn value(self) -> f64 {
        self
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        f64::max(self, o)
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        f64::min(self, o)
    }
    #[inline(always)]
    fn square_of_root(root: Self, _sum: Self) -> Self {
        root * root
    }
}

/// `[x, dx/dt, d2x/dt2, d3x/dt3]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Jet(pub [f64; 4]);

/// Binomial coefficients C(k, i) for k <= 3.
const C: [[f64; 4]; 4] = [[1.0, 0.0, 0.0, 0.0], [1.0, 1.0, 0.0, 0.0], [1.0, 2.0, 1.0, 0.0], [1.0, 3.0, 3.0, 1.0]];

impl Add for Jet {
    type Output = Jet;
    #[inline]
    fn add(self, o: Jet) -> Jet {
        Jet(std::array::from_fn(|k| self.0[k] + o.0[k]))
    }
}

impl Sub for Jet {
    type Output = Jet;
    #[inline]
    fn sub(self, o: Jet) -> Jet {
        Jet(std::array::from_fn(|k| self.0[k] - o.0[k]))
    }
}

impl Neg for Jet {
    type Output = Jet;
    #[inline]
    fn neg(self) -> Jet {
        Jet(self.0.map(|x| -x))
    }
}

impl Mul for Jet {
    type Output = Jet;
    /// Leibniz: `(fg)^(k) = sum_i C(k, i) f^(i) g^(k-i)`.
    #[inline]
    fn mul(self, o: Jet) -> Jet {
        let (f, g) = (self.0, o.0);
        Jet(std::array::from_fn(|k| (0..=k).map(|i| C[k][i] * f[i] * g[k - i]).sum()))
    }
}

impl Div for Jet {
    type Output = Jet;
    /// `h = f / g` from `g h = f`: `h^(k) = (f^(k) - sum_{i>=1} C(k, i) g^(i) h^(k-i)) / g`.
    #[inline]
    fn div(self, o: Jet) -> Jet {
        let (f, g) = (self.0, o.0);
        let mut h = [0.0; 4];
        for k in 0..4 {
            let s: f64 = (1..=k).map(|i| C[k][i] * g[i] * h[k - i]).sum();
            h[k] = (f[k] - s) / g[0];
        }
        Jet(h)
    }
}

impl Mul<f64> for Jet {
    type Output = Jet;
    #[inline]
    fn mul(self, s: f64) -> Jet {
        Jet(self.0.map(|x| x * s))
    }
}

impl Jet {
    /// A quantity `x` with derivatives `d = [x', x'', x''']`.
    pub fn new(x: f64, d: [f64; 3]) -> Self {
        Jet([x, d[0], d[1], d[2]])
    }
}

impl Real for Jet {
    #[inline]
    fn cst(x: f64) -> Self {
        Jet([x, 0.0, 0.0, 0.0])
    }
    #[inline]
    fn value(self) -> f64 {
        self.0[0]
    }
    /// `h^2 = f`: `h^(k) = (f^(k) - sum_{0<i<k} C(k, i) h^(i) h^(k-i)) / (2 h)`.
    #[inline]
    fn sqrt(self) -> Self {
        let f = self.0;
        let mut h = [f[0].sqrt(), 0.0, 0.0, 0.0];
        for k in 1..4 {
            let s: f64 = (1..k).map(|i| C[k][i] * h[i] * h[k - i]).sum();
            h[k] = (f[k] - s) / (2.0 * h[0]);
        }
        Jet(h)
    }
    #[inline]
    fn max(self, o: Self) -> Self {
        if o.0[0] > self.0[0] || self.0[0].is_nan() { o } else { self }
    }
    #[inline]
    fn min(self, o: Self) -> Self {
        if o.0[0] < self.0[0] || self.0[0].is_nan() { o } else { self }
    }
    #[inline]
    fn square_of_root(root: Self, sum: Self) -> Self {
        let mut s = sum;
        s.0[0] = root.0[0] * root.0[0];
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// x(t) = t0 + t: jets of sin-free rational and sqrt expressions against
    /// their closed-form derivatives at t0.
    #[test]
    fn jets_carry_exact_derivatives() {
        let t0 = 0.7;
        let x = Jet::new(t0, [1.0, 0.0, 0.0]);
        // p = x^3 / (1 + x^2), q = sqrt(1 + x^2) p.
        let one = Jet::cst(1.0);
        let p = x * x * x / (one + x * x);
        let q = (one + x * x).sqrt() * p;
        let f = |t: f64| t * t * t / (1.0 + t * t);
        let g = |t: f64| (1.0 + t * t).sqrt() * f(t);
        // Central finite differences of order 1-3 (h = 1e-3): agreement to ~1e-5.
        let h = 1e-3;
        for (jet, fun) in [(p, &f as &dyn Fn(f64) -> f64), (q, &g)] {
            let d1 = (fun(t0 + h) - fun(t0 - h)) / (2.0 * h);
            let d2 = (fun(t0 + h) - 2.0 * fun(t0) + fun(t0 - h)) / (h * h);
            let d3 =
                (fun(t0 + 2.0 * h) - 2.0 * fun(t0 + h) + 2.0 * fun(t0 - h) - fun(t0 - 2.0 * h)) / (2.0 * h * h * h);
            assert!((jet.0[0] - fun(t0)).abs() < 1e-15);
            assert!((jet.0[1] - d1).abs() < 1e-5, "{} vs {d1}", jet.0[1]);
            assert!((jet.0[2] - d2).abs() < 1e-4, "{} vs {d2}", jet.0[2]);
            assert!((jet.0[3] - d3).abs() < 1e-3, "{} vs {d3}", jet.0[3]);
        }
    }

    #[test]
    fn max_and_min_follow_the_value_as_f64_does() {
        let (a, b) = (Jet::new(1.0, [5.0, 0.0, 0.0]), Jet::new(2.0, [-1.0, 0.0, 0.0]));
        assert_eq!(a.max(b), b);
        assert_eq!(a.min(b), a);
        let nan = Jet::cst(f64::NAN);
        assert_eq!(nan.max(a), a);
        assert_eq!(a.max(nan), a);
        assert_eq!(f64::NEG_INFINITY.max(1.0), 1.0);
        assert_eq!(Jet::cst(f64::NEG_INFINITY).max(Jet::cst(1.0)), Jet::cst(1.0));
    }
}
