//! Interval arithmetic with outward rounding, for the certified region of
//! attraction.
//!
//! Every operation computes its bounds in round-to-nearest and then widens
//! them past the neighbouring float (at least one unit in the last place, at
//! most three floats: `up` and `down` below, without a branch on the sign). IEEE
//! 754 `+ - * / sqrt` are correctly rounded (error at most half an ulp), so the
//! widened interval always contains the exact result: an enclosure, never
//! too small. This is looser than directed rounding by up to two floats per
//! operation, which is far below what the branch and bound resolves.
//!
//! Why not a crate: inari (the maintained IEEE 1788 implementation) needs a
//! nightly toolchain and a Haswell target CPU; this workbench builds on stable
//! for any x86-64 and aarch64, and needs only these few operations.

use std::ops::{Add, Mul, Neg, Sub};

/// A closed interval `[lo, hi]` of reals (`lo <= hi`, both finite or infinite).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
}

/// A number at or above `x`'s successor `x.next_up()`, at most three floats
/// above `x` (one or two but near the smallest normals, where the added
/// subnormal counts); `+inf` where `x` is NaN, `f64::MIN` where `x` is
/// `-inf` (as `next_up`).
/// Branch-free, where `next_up` branches on the sign of `x`, which the
/// bounds of the branch and bound's intervals take at random: `|x| 2^-52`
/// is at least the gap from `x` to its neighbours (the gap is `2^(e-52)`
/// with `2^e <= |x|`; the smallest subnormal covers `x` near zero), and
/// round-to-nearest of `x + that` cannot fall below `x.next_up()`, a float.
#[inline]
fn up(x: f64) -> f64 {
    let y = x + (x.abs() * f64::EPSILON + f64::from_bits(1));
    if y.is_nan() { if x == f64::NEG_INFINITY { f64::MIN } else { f64::INFINITY } } else { y }
}

/// A number at or below `x.next_down()`: [`up`] mirrored.
#[inline]
fn down(x: f64) -> f64 {
    -up(-x)
}

impl Interval {
    /// `[lo, hi]`.
    #[inline]
    pub fn new(lo: f64, hi: f64) -> Self {
        Self { lo, hi }
    }

    /// The point `x` (exact: a float is a real).
    #[inline]
    pub fn point(x: f64) -> Self {
        Self { lo: x, hi: x }
    }

    /// Width (rounded up).
    #[inline]
    pub fn width(self) -> f64 {
        up(self.hi - self.lo)
    }

    /// The midpoint (a float inside the interval).
    #[inline]
    pub fn mid(self) -> f64 {
        self.lo + 0.5 * (self.hi - self.lo)
    }

    /// The square, tighter than `x * x` (never negative).
    #[inline]
    pub fn sqr(self) -> Self {
        let (a, b) = (self.lo.abs(), self.hi.abs());
        let lo = if self.lo <= 0.0 && self.hi >= 0.0 { 0.0 } else { down(a.min(b) * a.min(b)).max(0.0) };
        Self { lo, hi: up(a.max(b) * a.max(b)) }
    }

    /// The square root of the part at or above zero (`[0, 0]` if none is).
    #[inline]
    pub fn sqrt_nonneg(self) -> Self {
        let lo = if self.lo <= 0.0 { 0.0 } else { down(self.lo.sqrt()).max(0.0) };
        let hi = if self.hi <= 0.0 { 0.0 } else { up(self.hi.sqrt()) };
        Self { lo, hi }
    }

    /// `k * self` for a float `k`.
    #[inline]
    pub fn scale(self, k: f64) -> Self {
        let (a, b) = (k * self.lo, k * self.hi);
        Self { lo: down(a.min(b)), hi: up(a.max(b)) }
    }

    /// `1 / self` for an interval of positive numbers (`None` if it reaches 0).
    #[inline]
    pub fn recip_pos(self) -> Option<Self> {
        (self.lo > 0.0).then(|| Self { lo: down(1.0 / self.hi), hi: up(1.0 / self.lo) })
    }

    /// The intersection with `o` (both enclose the same quantity).
    #[inline]
    pub fn meet(self, o: Self) -> Self {
        Self { lo: self.lo.max(o.lo), hi: self.hi.min(o.hi) }
    }

    /// The smallest interval holding both.
    #[inline]
    pub fn hull(self, o: Self) -> Self {
        Self { lo: self.lo.min(o.lo), hi: self.hi.max(o.hi) }
    }

    /// The largest magnitude.
    #[inline]
    pub fn mag(self) -> f64 {
        self.lo.abs().max(self.hi.abs())
    }

    /// `self * c` for a factor `c` with `c.lo >= 0`, in two products: for
    /// each `x` of `self` the product is least at `c.lo` where `x >= 0` and
    /// at `c.hi` where `x < 0`, so least at `x = self.lo` (both slopes are
    /// `>= 0`), and mirrored for the largest. The same bounds as `*`, which
    /// takes the least and largest of all four, where no product is
    /// `0 * inf`; unbounded where one of the two it takes is (where only
    /// one of the other two is, `*` is unbounded and this is not).
    #[inline(always)]
    fn mul_nonneg(self, c: Interval) -> Interval {
        let lo = self.lo * if self.lo >= 0.0 { c.lo } else { c.hi };
        let hi = self.hi * if self.hi >= 0.0 { c.hi } else { c.lo };
        if lo.is_nan() || hi.is_nan() {
            return Interval { lo: f64::NEG_INFINITY, hi: f64::INFINITY };
        }
        Interval { lo: down(lo), hi: up(hi) }
    }
}

impl Interval {
    /// An upper bound of `sum_k |g_k| r_k` (`r_k >= 0`): the radius of the
    /// mean-value form's term `sum_k g_k (x_k - c_k)` over `|x_k - c_k| <= r_k`.
    #[inline]
    pub fn radius_sum<const N: usize>(g: &[Interval; N], r: &[f64; N]) -> f64 {
        let mut s = 0.0;
        for k in 0..N {
            s = up(s + up(g[k].mag() * r[k]));
        }
        s
    }
}

/// A factor whose sign is decided once, for many products with it (a
/// dual number's value and gradient times one interval).
#[derive(Debug, Clone, Copy)]
pub enum Factor {
    /// `c.lo >= 0`: [`Interval::mul_nonneg`].
    NonNeg(Interval),
    /// `c.hi <= 0`, held as `-c`: `x c = -(x (-c))` (negation is exact).
    NonPos(Interval),
    /// Zero inside: the four products.
    Mixed(Interval),
}

impl Factor {
    /// The factor `c`.
    #[inline]
    pub fn new(c: Interval) -> Self {
        if c.lo >= 0.0 {
            Factor::NonNeg(c)
        } else if c.hi <= 0.0 {
            Factor::NonPos(-c)
        } else {
            Factor::Mixed(c)
        }
    }

    /// `x` times the factor, enclosed.
    #[inline(always)]
    pub fn times(self, x: Interval) -> Interval {
        match self {
            Factor::NonNeg(c) => x.mul_nonneg(c),
            Factor::NonPos(n) => -x.mul_nonneg(n),
            Factor::Mixed(c) => x * c,
        }
    }
}

/// The error of a float inverse `R` of the `n x n` matrix `K` (entries
/// by index): `beta >= |I - R K|_inf` and `|R|_inf`, both in interval
/// arithmetic; where `beta < 1/2`, `|K^-1 - R|_inf <= beta |R|_inf / (1 -
/// beta) <= 2 beta |R|_inf`, which bounds every entry of `K^-1 - R`:
/// `Ok(that bound)`, else `Err(beta)` (also for a non-finite `R`).
pub fn inverse_error(n: usize, r: impl Fn(usize, usize) -> f64, k: impl Fn(usize, usize) -> f64) -> Result<f64, f64> {
    let p = Interval::point;
    let mut beta: f64 = 0.0;
    let mut norm: f64 = 0.0;
    for i in 0..n {
        let mut row = p(0.0);
        let mut rn = p(0.0);
        for c in 0..n {
            let mut s = p(if i == c { 1.0 } else { 0.0 });
            for l in 0..n {
                s = s - p(r(i, l)) * p(k(l, c));
            }
            row = row + p(s.mag());
            rn = rn + p(r(i, c).abs());
        }
        beta = beta.max(row.hi);
        norm = norm.max(rn.hi);
    }
    if beta.is_nan() || beta >= 0.5 || !norm.is_finite() {
        return Err(beta);
    }
    Ok((p(beta) * p(norm) * p(2.0)).hi)
}

impl Add for Interval {
    type Output = Interval;
    #[inline]
    fn add(self, o: Interval) -> Interval {
        Interval { lo: down(self.lo + o.lo), hi: up(self.hi + o.hi) }
    }
}

impl Sub for Interval {
    type Output = Interval;
    #[inline]
    fn sub(self, o: Interval) -> Interval {
        Interval { lo: down(self.lo - o.hi), hi: up(self.hi - o.lo) }
    }
}

impl Neg for Interval {
    type Output = Interval;
    #[inline]
    fn neg(self) -> Interval {
        Interval { lo: -self.hi, hi: -self.lo }
    }
}

impl Mul for Interval {
    type Output = Interval;
    #[inline]
    fn mul(self, o: Interval) -> Interval {
        let p = [self.lo * o.lo, self.lo * o.hi, self.hi * o.lo, self.hi * o.hi];
        let (mut lo, mut hi) = (p[0], p[0]);
        for &x in &p[1..] {
            lo = lo.min(x);
            hi = hi.max(x);
        }
        // 0 * inf is NaN: an unbounded factor gives an unbounded product.
        if p.iter().any(|x| x.is_nan()) {
            return Interval { lo: f64::NEG_INFINITY, hi: f64::INFINITY };
        }
        Interval { lo: down(lo), hi: up(hi) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `up` and `down` step past the neighbouring float of every finite
    /// number (normal, subnormal, zero, either sign, the largest), by at
    /// most three floats, and send NaN outward.
    #[test]
    fn outward_steps_pass_the_neighbour_and_stay_close() {
        let mut seed = 3u64;
        let mut xs = vec![0.0, -0.0, 1.0, -1.0, 0.5, -2.0, f64::MIN_POSITIVE, -f64::MIN_POSITIVE, 5e-324, -5e-324];
        xs.extend([f64::MAX, f64::MIN, 1e-310, -3e-320, 2f64.powi(-1022) * 3.0]);
        for _ in 0..100_000 {
            seed = crate::sim::seed::splitmix64(seed);
            xs.push(f64::from_bits(seed));
        }
        for x in xs.into_iter().filter(|x| x.is_finite()) {
            let (u, d) = (up(x), down(x));
            assert!(u >= x.next_up() && d <= x.next_down(), "{x:e}: up {u:e}, down {d:e}");
            assert!(u <= x.next_up().next_up().next_up(), "{x:e}: up {u:e} is more than three floats above");
            assert!(d >= x.next_down().next_down().next_down(), "{x:e}: down {d:e} is more than three floats below");
        }
        assert_eq!(up(f64::NAN), f64::INFINITY);
        assert_eq!(down(f64::NAN), f64::NEG_INFINITY);
        assert_eq!(up(f64::INFINITY), f64::INFINITY);
        assert_eq!(down(f64::NEG_INFINITY), f64::NEG_INFINITY);
        assert_eq!(up(f64::NEG_INFINITY), f64::MIN);
        assert_eq!(down(f64::INFINITY), f64::MAX);
    }

    #[test]
    fn enclosures_contain_the_exact_results_of_sample_points() {
        let a = Interval::new(-0.3, 0.7);
        let b = Interval::new(1.1, 2.5);
        for &x in &[-0.3, 0.0, 0.1, 0.7] {
            for &y in &[1.1, 1.7, 2.5] {
                let (s, d, p) = (a + b, a - b, a * b);
                assert!(s.lo <= x + y && x + y <= s.hi);
                assert!(d.lo <= x - y && x - y <= d.hi);
                assert!(p.lo <= x * y && x * y <= p.hi);
            }
            assert!(a.sqr().lo <= x * x && x * x <= a.sqr().hi);
        }
        assert_eq!(a.sqr().lo, 0.0);
        // Against the exact rounding error of a sum (TwoSum) and a product (FMA):
        // the real result s + err lies inside, strictly beyond s when err != 0.
        let mut x = 0.1f64;
        for _ in 0..1000 {
            x = (x * 3.7 + 0.123).fract() - 0.5;
            let y = (x * 1e3).sin() * 7.0;
            let (a, b) = (Interval::point(x), Interval::point(y));
            let s = x + y;
            let bb = s - x;
            let err = (x - (s - bb)) + (y - bb);
            let sum = a + b;
            assert!(sum.lo <= s && s <= sum.hi && (err <= 0.0 || sum.hi > s) && (err >= 0.0 || sum.lo < s));
            let p = x * y;
            let err = x.mul_add(y, -p);
            let prod = a * b;
            assert!(prod.lo <= p && p <= prod.hi && (err <= 0.0 || prod.hi > p) && (err >= 0.0 || prod.lo < p));
        }
        // A factor of either sign, or none, gives the four products' bounds.
        let mut r = 0.37f64;
        let mut draw = || {
            r = (r * 7.13 + 0.311).fract();
            (r - 0.5) * 10.0
        };
        for _ in 0..10_000 {
            let (a, b, c, d) = (draw(), draw(), draw(), draw());
            let (x, y) = (Interval::new(a.min(b), a.max(b)), Interval::new(c.min(d), c.max(d)));
            for y in [y, Interval::point(c), Interval::new(0.0, d.abs()), Interval::new(-d.abs(), 0.0)] {
                assert_eq!(Factor::new(y).times(x), x * y, "{x:?} * {y:?}");
            }
        }
        // Unbounded where a product it takes is 0 * inf; where `*` meets
        // one it does not take, the factor's bound is finite and still holds.
        let unbounded = Interval::new(f64::NEG_INFINITY, f64::INFINITY);
        assert_eq!(Factor::new(Interval::new(0.0, f64::INFINITY)).times(Interval::new(-1.0, 0.0)), unbounded);
        let half = Factor::new(Interval::new(0.0, 1.0)).times(Interval::new(f64::NEG_INFINITY, 0.0));
        assert!(half.lo == f64::NEG_INFINITY && half.hi >= 0.0 && half.hi <= 1e-300, "{half:?}");
        assert_eq!(Interval::new(-1.0, 4.0).sqrt_nonneg().lo, 0.0);
        assert!(Interval::new(-1.0, 4.0).sqrt_nonneg().hi >= 2.0);
    }
}
