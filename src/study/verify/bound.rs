//! Exact (Clopper-Pearson) bounds on a violation probability from
//! independent samples of the space.

/// The exact one-sided upper bound on the violation probability at
/// `confidence` after `n` independent samples with no violation:
/// `1 - (1 - confidence)^(1/n)` (1 when `n = 0`).
pub fn zero_failure_bound(n: usize, confidence: f64) -> f64 {
    if n == 0 {
        return 1.0;
    }
    1.0 - (1.0 - confidence).powf(1.0 / n as f64)
}

/// The exact (Clopper-Pearson) one-sided upper bound on the violation
/// probability at `confidence` after `violations` of `n` independent
/// samples violated: the `confidence` quantile of Beta(k + 1, n - k), the
/// p at which seeing at most k violations has probability 1 - confidence.
/// Computed with statrs' inverse regularised incomplete beta function; for
/// k = 0 it is [`zero_failure_bound`] in closed form.
pub fn clopper_pearson_upper(violations: usize, n: usize, confidence: f64) -> f64 {
    let k = violations.min(n);
    if k == n {
        return 1.0;
    }
    if k == 0 {
        return zero_failure_bound(n, confidence);
    }
    statrs::function::beta::inv_beta_reg((k + 1) as f64, (n - k) as f64, confidence.clamp(0.0, 1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// P(X <= k) for X ~ Binomial(n, p), summed directly.
    fn binomial_cdf(k: usize, n: usize, p: f64) -> f64 {
        let mut term = (1.0 - p).powi(n as i32); // P(X = 0)
        let mut sum = term;
        for i in 1..=k {
            term *= (n - i + 1) as f64 / i as f64 * p / (1.0 - p);
            sum += term;
        }
        sum
    }

    #[test]
    fn the_upper_bound_leaves_exactly_one_minus_confidence_below_it() {
        for (k, n) in [(1, 10), (3, 100), (10, 1000), (50, 10_000)] {
            for c in [0.9, 0.95, 0.99] {
                let p = clopper_pearson_upper(k, n, c);
                // At the bound, seeing k or fewer violations has probability 1 - c.
                assert!((binomial_cdf(k, n, p) - (1.0 - c)).abs() < 1e-9, "k {k} n {n} c {c}: p {p}");
            }
        }
        assert_eq!(clopper_pearson_upper(0, 10_000, 0.99), zero_failure_bound(10_000, 0.99));
        assert_eq!(clopper_pearson_upper(5, 5, 0.99), 1.0);
    }
}
