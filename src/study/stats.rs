//! Streamed statistics that merge exactly.
//!
//! Welford's update is mergeable (Chan et al.), but its floating-point merge
//! is not associative: the result would depend on how rayon splits the
//! runs and on how a study is sharded. These accumulators instead quantise
//! each sample to a fixed point of 2^-32 (2.3e-10 in the sample's unit, far
//! below any figure a report prints) and keep the count, sum and sum of
//! squares as integers. Integer addition is exact, so any split, order or
//! sharding of the same runs gives bit-identical statistics, and the variance
//! `(n S2 - S1^2) / (n (n - 1))` is computed without cancellation error.
//! Samples are clamped to +-2^31 units; 10^12 samples fit in i128.

use serde::{Deserialize, Serialize};

const SCALE: f64 = 4_294_967_296.0; // 2^32
const LIMIT: f64 = 2_147_483_647.0; // 2^31 - 1

/// `y.round() as i64` (half away from zero; NaN gives 0) for |y| < 2^63,
/// without libm's `round`: baseline x86-64 has no rounding instruction, so
/// `f64::round` is a library call, three per Monte Carlo step. `y as i64`
/// truncates toward zero; `y - t` is exact (for |y| >= 2^52, y is an
/// integer and `t as f64 == y`), so the comparisons decide the rounding
/// exactly as `round` does.
#[inline]
fn round_half_away(y: f64) -> i64 {
    let t = y as i64;
    let f = y - t as f64;
    // Without branches: the remainder of a noisy sample is as likely above a
    // half as below, so a branch on it would be mispredicted half the time.
    t + i64::from(f >= 0.5) - i64::from(f <= -0.5)
}

/// Exact count / sum / sum-of-squares accumulator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct ExactMoments {
    /// Number of samples.
    pub n: u64,
    /// Sum of quantised samples (units of 2^-32).
    pub s1: i128,
    /// Sum of squared quantised samples (units of 2^-64).
    pub s2: i128,
}

impl ExactMoments {
    /// Add one sample.
    #[inline]
    pub fn push(&mut self, x: f64) {
        let q = round_half_away(x.clamp(-LIMIT, LIMIT) * SCALE) as i128;
        self.n += 1;
        self.s1 += q;
        self.s2 += q * q;
    }

    /// Add another accumulator (exact).
    #[inline]
    pub fn merge(&mut self, o: &Self) {
        self.n += o.n;
        self.s1 += o.s1;
        self.s2 += o.s2;
    }

    /// Add another accumulator, or `None` if a count or sum would overflow
    /// (only a damaged or edited shard file can get there).
    pub fn checked_merge(&self, o: &Self) -> Option<Self> {
        Some(Self { n: self.n.checked_add(o.n)?, s1: self.s1.checked_add(o.s1)?, s2: self.s2.checked_add(o.s2)? })
    }

    /// Whether the sums are possible for `n` quantised samples: none when
    /// `n = 0`, |s1| <= n 2^63 (each sample is clamped), s2 >= 0, and
    /// s1^2 <= n s2 (Cauchy-Schwarz), with the variance's `n S2 - S1^2`
    /// computable. What a damaged or edited shard file may break.
    pub fn is_consistent(&self) -> bool {
        let n = i128::from(self.n);
        if self.n == 0 {
            return self.s1 == 0 && self.s2 == 0;
        }
        let s1_ok = n.checked_mul(1i128 << 63).is_some_and(|b| self.s1.checked_abs().is_some_and(|a| a <= b));
        match (n.checked_mul(self.s2), self.s1.checked_mul(self.s1)) {
            (Some(ns2), Some(s1s1)) => s1_ok && self.s2 >= 0 && s1s1 <= ns2,
            _ => false,
        }
    }

    /// Mean (NaN when empty).
    pub fn mean(&self) -> f64 {
        if self.n == 0 { f64::NAN } else { self.s1 as f64 / self.n as f64 / SCALE }
    }

    /// Sample standard deviation (0 for one sample, NaN when empty).
    pub fn std(&self) -> f64 {
        match self.n {
            0 => f64::NAN,
            1 => 0.0,
            n => {
                let n = n as i128;
                // Checked: sums merged from damaged shards must not wrap into a plausible number.
                let num = n.checked_mul(self.s2).zip(self.s1.checked_mul(self.s1)).and_then(|(a, b)| a.checked_sub(b));
                match num {
                    Some(num) => ((num as f64) / ((n * (n - 1)) as f64)).max(0.0).sqrt() / SCALE,
                    None => f64::NAN,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rounding gives what `f64::round` gives on the halves, their
    /// neighbours one ulp away, the integers above 2^52, the clamp's ends,
    /// NaN, and two million values: any bit pattern, and ones with a fraction.
    #[test]
    fn round_half_away_is_f64_round() {
        let reference = |y: f64| y.round() as i64;
        let mut edge = vec![0.0, -0.0, f64::NAN, 2f64.powi(52), 2f64.powi(53) + 2.0, LIMIT * SCALE, -LIMIT * SCALE];
        for k in -4..=4 {
            let half = k as f64 + 0.5;
            edge.extend([half, half.next_up(), half.next_down(), -half, (-half).next_up(), (-half).next_down()]);
        }
        edge.extend([0.49999999999999994, -0.49999999999999994, 4503599627370495.5, -4503599627370495.5]);
        for y in edge {
            assert_eq!(round_half_away(y), reference(y), "y = {y:e}");
        }
        let mut bits = 0x9E37_79B9_7F4A_7C15u64;
        for _ in 0..1_000_000 {
            bits ^= bits << 13;
            bits ^= bits >> 7;
            bits ^= bits << 17;
            // Any bit pattern, and one with its exponent moved into [2^-1, 2^53],
            // where values have a fractional part to round.
            let fractional = (bits & 0x800F_FFFF_FFFF_FFFF) | ((1022 + (bits >> 52) % 54) << 52);
            for y in [f64::from_bits(bits), f64::from_bits(fractional)] {
                if y.abs() < LIMIT * SCALE {
                    assert_eq!(round_half_away(y), reference(y), "y = {y:e}");
                }
            }
        }
    }

    #[test]
    fn matches_two_pass_and_merges_exactly() {
        let xs: Vec<f64> = (0..1000).map(|i| ((i * 37 % 101) as f64).sin() * 3.0 + 1.0).collect();
        let mut all = ExactMoments::default();
        xs.iter().for_each(|&x| all.push(x));
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (xs.len() - 1) as f64;
        assert!((all.mean() - mean).abs() < 1e-9);
        assert!((all.std() - var.sqrt()).abs() < 1e-9);
        // Any split merges to the identical accumulator.
        for cut in [1, 17, 500, 999] {
            let (mut a, mut b) = (ExactMoments::default(), ExactMoments::default());
            xs[..cut].iter().for_each(|&x| a.push(x));
            xs[cut..].iter().rev().for_each(|&x| b.push(x));
            b.merge(&a);
            assert_eq!(b, all);
        }
    }
}
