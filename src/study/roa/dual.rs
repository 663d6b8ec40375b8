//! Interval dual numbers: a value and its gradient, both enclosed, for the
//! mean-value form `f(X) in f(c) + grad f(X) (X - c)`, which is second-order
//! tight where the natural interval extension is only first-order.
//!
//! The same generic code ([`Num`]) evaluates a function over a box in plain
//! intervals (the natural extension, and the value at the centre) and in
//! duals (the gradient enclosure over the box).

use std::ops::{Add, Mul, Neg, Sub};

use super::interval::{Factor, Interval};

/// The arithmetic the certified evaluations need.
pub trait Num: Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Neg<Output = Self> {
    /// A constant interval.
    fn constant(x: Interval) -> Self;
    /// Times the float `k` (exact constant).
    fn scale(self, k: f64) -> Self;
    /// Times the constant interval `c` (for a dual, its gradient scaled by
    /// `c`: the product rule without the constant's zero gradient).
    fn times(self, c: Interval) -> Self;
    /// Plus the constant interval `c` (for a dual, its gradient unchanged).
    fn add_const(self, c: Interval) -> Self;
    /// The square.
    fn sqr(self) -> Self;
    /// The square root over the part of the value that is `>= 0`; `None`
    /// where it cannot be enclosed (a dual whose value reaches 0: the
    /// derivative is unbounded there).
    fn sqrt(self) -> Option<Self>;
    /// The value's enclosure.
    fn value(&self) -> Interval;
    /// The term `E d` for an unknown matrix row `E` whose entries are at most
    /// `bound` in magnitude: value within `+-bound sum |d_c|`, and so is
    /// each partial derivative with the partials of `d`.
    fn unknown_row(d: &[Self], bound: f64) -> Self;
}

impl Num for Interval {
    fn constant(x: Interval) -> Self {
        x
    }
    fn scale(self, k: f64) -> Self {
        Interval::scale(self, k)
    }
    fn times(self, c: Interval) -> Self {
        self * c
    }
    fn add_const(self, c: Interval) -> Self {
        self + c
    }
    fn sqr(self) -> Self {
        Interval::sqr(self)
    }
    fn sqrt(self) -> Option<Self> {
        Some(self.sqrt_nonneg())
    }
    fn value(&self) -> Interval {
        *self
    }
    fn unknown_row(d: &[Self], bound: f64) -> Self {
        let dmax: f64 = d.iter().map(|x| x.mag()).fold(0.0, |a, b| (Interval::point(a) + Interval::point(b)).hi);
        let s = (Interval::point(bound) * Interval::point(dmax)).hi;
        Interval::new(-s, s)
    }
}

/// A value and its gradient in `N` variables, each enclosed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dual<const N: usize> {
    /// The value.
    pub v: Interval,
    /// The partial derivatives.
    pub g: [Interval; N],
}

impl<const N: usize> Dual<N> {
    /// Variable `k` over `x`.
    pub fn variable(x: Interval, k: usize) -> Self {
        let mut g = [Interval::point(0.0); N];
        g[k] = Interval::point(1.0);
        Self { v: x, g }
    }
}

impl<const N: usize> Dual<N> {
    /// `self` times the variable `k` over `x` (`Dual::variable(x, k)`),
    /// whose gradient is the unit vector `k`: `x g + self.v e_k`.
    #[inline]
    pub fn times_variable(self, x: Interval, k: usize) -> Self {
        let f = Factor::new(x);
        let mut g = self.g.map(|y| f.times(y));
        g[k] = g[k] + self.v;
        Self { v: self.v * x, g }
    }
}

impl<const N: usize> Add for Dual<N> {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self { v: self.v + o.v, g: std::array::from_fn(|k| self.g[k] + o.g[k]) }
    }
}

impl<const N: usize> Sub for Dual<N> {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self { v: self.v - o.v, g: std::array::from_fn(|k| self.g[k] - o.g[k]) }
    }
}

impl<const N: usize> Neg for Dual<N> {
    type Output = Self;
    fn neg(self) -> Self {
        Self { v: -self.v, g: self.g.map(|x| -x) }
    }
}

impl<const N: usize> Mul for Dual<N> {
    type Output = Self;
    // The product rule: (a b)' = a b' + b a'.
    #[allow(clippy::suspicious_arithmetic_impl)]
    fn mul(self, o: Self) -> Self {
        let (a, b) = (Factor::new(self.v), Factor::new(o.v));
        Self { v: self.v * o.v, g: std::array::from_fn(|k| a.times(o.g[k]) + b.times(self.g[k])) }
    }
}

impl<const N: usize> Num for Dual<N> {
    fn constant(x: Interval) -> Self {
        Self { v: x, g: [Interval::point(0.0); N] }
    }
    fn scale(self, k: f64) -> Self {
        Self { v: self.v.scale(k), g: self.g.map(|x| x.scale(k)) }
    }
    fn times(self, c: Interval) -> Self {
        let f = Factor::new(c);
        Self { v: f.times(self.v), g: self.g.map(|x| f.times(x)) }
    }
    fn add_const(self, c: Interval) -> Self {
        Self { v: self.v + c, g: self.g }
    }
    fn sqr(self) -> Self {
        let two_v = Factor::new(self.v.scale(2.0));
        Self { v: self.v.sqr(), g: self.g.map(|x| two_v.times(x)) }
    }
    fn sqrt(self) -> Option<Self> {
        if self.v.lo <= 0.0 {
            return None;
        }
        let r = self.v.sqrt_nonneg();
        let half_inv = Factor::new(r.scale(2.0).recip_pos()?);
        Some(Self { v: r, g: self.g.map(|x| half_inv.times(x)) })
    }
    fn value(&self) -> Interval {
        self.v
    }
    fn unknown_row(d: &[Self], bound: f64) -> Self {
        let sum = |it: &mut dyn Iterator<Item = f64>| it.fold(0.0, |a, b| (Interval::point(a) + Interval::point(b)).hi);
        let spread = |m: f64| {
            let s = (Interval::point(bound) * Interval::point(m)).hi;
            Interval::new(-s, s)
        };
        let v = spread(sum(&mut d.iter().map(|x| x.v.mag())));
        Self { v, g: std::array::from_fn(|k| spread(sum(&mut d.iter().map(|x| x.g[k].mag())))) }
    }
}

/// The mean-value enclosure of `f` over `b` from its dual evaluation `df`
/// over `b` and its value `fc` at the centre `c`: `fc + sum_k df.g_k (b_k - c_k)`.
pub fn centred<const N: usize>(fc: Interval, df: &Dual<N>, b: &[Interval; N], c: &[f64; N]) -> Interval {
    let mut s = fc;
    for k in 0..N {
        s = s + df.g[k] * (b[k] - Interval::point(c[k]));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The gradient of x^2 y - sqrt(x) at a point is the exact one, enclosed.
    #[test]
    fn gradient_of_a_polynomial_and_a_root() {
        let x = Dual::<2>::variable(Interval::point(4.0), 0);
        let y = Dual::<2>::variable(Interval::point(3.0), 1);
        let f = x.sqr() * y - x.sqrt().unwrap();
        // d/dx = 2 x y - 1 / (2 sqrt x) = 24 - 0.25; d/dy = x^2 = 16.
        assert!(f.g[0].lo <= 23.75 && 23.75 <= f.g[0].hi);
        assert!(f.g[1].lo <= 16.0 && 16.0 <= f.g[1].hi);
        assert!(f.v.lo <= 46.0 && 46.0 <= f.v.hi);
    }

    /// A product with a variable lies inside the general product with it
    /// (which rounds its products with the variable's zeros too) and holds
    /// the exact value and partials at sample points.
    #[test]
    fn times_a_variable_is_the_product_with_it() {
        let x = Interval::new(-0.3, 0.7);
        let f = Dual::<3> {
            v: Interval::new(1.0, 2.0),
            g: [Interval::new(-1.0, 0.5), Interval::point(0.0), Interval::new(2.0, 3.0)],
        };
        let inside = |a: Interval, b: Interval| b.lo <= a.lo && a.hi <= b.hi;
        let at = |i: Interval, t: f64| i.lo + t * (i.hi - i.lo);
        for k in 0..3 {
            let (t, general) = (f.times_variable(x, k), f * Dual::variable(x, k));
            assert!(inside(t.v, general.v), "{t:?} against {general:?}");
            for j in 0..3 {
                assert!(inside(t.g[j], general.g[j]), "{t:?} against {general:?}");
                for s in [0.0, 0.3, 1.0] {
                    let (fv, gj, xv) = (at(f.v, s), at(f.g[j], 1.0 - s), at(x, s));
                    let exact = gj * xv + if j == k { fv } else { 0.0 };
                    assert!(t.g[j].lo <= exact && exact <= t.g[j].hi, "partial {j}: {exact} outside {:?}", t.g[j]);
                    assert!(t.v.lo <= fv * xv && fv * xv <= t.v.hi);
                }
            }
        }
    }

    /// The centred form encloses the function over a box and is tighter than
    /// the natural extension for a cancelling expression.
    #[test]
    fn centred_form_encloses_and_tightens() {
        let b = [Interval::new(0.9, 1.1), Interval::new(1.9, 2.1)];
        let c = [1.0, 2.0];
        let f = |x: Interval, y: Interval| x * y - x.scale(2.0);
        let df = {
            let (x, y) = (Dual::<2>::variable(b[0], 0), Dual::<2>::variable(b[1], 1));
            x * y - x.scale(2.0)
        };
        let fc = f(Interval::point(1.0), Interval::point(2.0));
        let cf = centred(fc, &df, &b, &c);
        let natural = f(b[0], b[1]);
        for i in 0..=10 {
            for j in 0..=10 {
                let (x, y) = (0.9 + 0.02 * i as f64, 1.9 + 0.02 * j as f64);
                let v = x * y - 2.0 * x;
                assert!(cf.lo <= v + 1e-12 && v - 1e-12 <= cf.hi);
            }
        }
        assert!(cf.hi - cf.lo < natural.hi - natural.lo);
    }
}
