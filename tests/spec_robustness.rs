//! Robustness of STL formulas (src/spec) against the definition.
//!
//! `brute` below evaluates the space-robustness semantics of
//! src/spec/robustness.rs literally (every window enumerated, every until
//! prefix re-minimised), and `sat` the Boolean semantics. Over random
//! formulas (depth up to 4, every operator, bounded and unbounded intervals)
//! and random traces, the linear-time evaluator agrees with `brute` to 1e-12
//! at every sample (both are min/max over the same numbers, so they agree
//! exactly; the tolerance only guards against a future rewrite's rounding),
//! and where robustness is not zero its sign is the Boolean verdict.

use proptest::prelude::*;
use quadstep::spec::{Cmp, Formula, Interval, Signal, SignalSource, parse, robustness, window};

#[derive(Debug)]
struct Table {
    dt: f64,
    cols: Vec<(Signal, Vec<f64>)>,
}

impl SignalSource for Table {
    fn len(&self) -> usize {
        self.cols[0].1.len()
    }
    fn dt(&self) -> f64 {
        self.dt
    }
    fn column(&self, s: Signal) -> &[f64] {
        &self.cols.iter().find(|(c, _)| *c == s).expect("a signal of the table").1
    }
}

const SIGNALS: [Signal; 3] = [Signal::Phi, Signal::Tilt, Signal::Omega];

/// The window at k by the definition: samples k' whose time offset lies in [lo, hi].
fn in_window(i: &Interval, dt: f64, k: usize, kp: usize) -> bool {
    let off = (kp as f64 - k as f64) * dt;
    kp >= k && off >= i.lo - 1e-9 * dt && off <= i.hi + 1e-9 * dt
}

fn brute(f: &Formula, t: &Table, k: usize) -> f64 {
    let n = t.len();
    match f {
        Formula::Const(b) => {
            if *b {
                f64::INFINITY
            } else {
                f64::NEG_INFINITY
            }
        }
        Formula::Cmp { signal, op, value } => {
            let x = t.column(*signal)[k];
            if x.is_nan() {
                return f64::NEG_INFINITY; // a missing value fails the comparison
            }
            match op {
                Cmp::Lt | Cmp::Le => value - x,
                Cmp::Gt | Cmp::Ge => x - value,
            }
        }
        Formula::Not(a) => -brute(a, t, k),
        Formula::And(a, b) => brute(a, t, k).min(brute(b, t, k)),
        Formula::Or(a, b) => brute(a, t, k).max(brute(b, t, k)),
        Formula::Implies(a, b) => (-brute(a, t, k)).max(brute(b, t, k)),
        Formula::Always(i, a) => {
            (k..n).filter(|&kp| in_window(i, t.dt, k, kp)).map(|kp| brute(a, t, kp)).fold(f64::INFINITY, f64::min)
        }
        Formula::Eventually(i, a) => {
            (k..n).filter(|&kp| in_window(i, t.dt, k, kp)).map(|kp| brute(a, t, kp)).fold(f64::NEG_INFINITY, f64::max)
        }
        Formula::Until(i, a, b) => (k..n)
            .filter(|&kp| in_window(i, t.dt, k, kp))
            .map(|kp| {
                let prefix = (k..=kp).map(|j| brute(a, t, j)).fold(f64::INFINITY, f64::min);
                brute(b, t, kp).min(prefix)
            })
            .fold(f64::NEG_INFINITY, f64::max),
    }
}

fn sat(f: &Formula, t: &Table, k: usize) -> bool {
    let n = t.len();
    match f {
        Formula::Const(b) => *b,
        Formula::Cmp { signal, op, value } => {
            let x = t.column(*signal)[k];
            match op {
                Cmp::Lt => x < *value,
                Cmp::Le => x <= *value,
                Cmp::Gt => x > *value,
                Cmp::Ge => x >= *value,
            }
        }
        Formula::Not(a) => !sat(a, t, k),
        Formula::And(a, b) => sat(a, t, k) && sat(b, t, k),
        Formula::Or(a, b) => sat(a, t, k) || sat(b, t, k),
        Formula::Implies(a, b) => !sat(a, t, k) || sat(b, t, k),
        Formula::Always(i, a) => (k..n).filter(|&kp| in_window(i, t.dt, k, kp)).all(|kp| sat(a, t, kp)),
        Formula::Eventually(i, a) => (k..n).filter(|&kp| in_window(i, t.dt, k, kp)).any(|kp| sat(a, t, kp)),
        Formula::Until(i, a, b) => {
            (k..n).filter(|&kp| in_window(i, t.dt, k, kp)).any(|kp| sat(b, t, kp) && (k..=kp).all(|j| sat(a, t, j)))
        }
    }
}

fn interval() -> impl Strategy<Value = Interval> {
    // On the sample grid (dt = 0.1), off it, and unbounded.
    prop_oneof![
        (0usize..6, 0usize..8).prop_map(|(a, w)| Interval { lo: a as f64 * 0.1, hi: (a + w) as f64 * 0.1 }),
        (0.0..0.6f64, 0.0..0.9f64).prop_map(|(a, w)| Interval { lo: a, hi: a + w }),
        (0usize..4).prop_map(|a| Interval { lo: a as f64 * 0.1, hi: f64::INFINITY }),
    ]
}

fn formula() -> impl Strategy<Value = Formula> {
    let leaf = prop_oneof![
        8 => (0usize..3, prop_oneof![Just(Cmp::Lt), Just(Cmp::Le), Just(Cmp::Gt), Just(Cmp::Ge)], -2.0..2.0f64)
            .prop_map(|(s, op, value)| Formula::Cmp { signal: SIGNALS[s], op, value }),
        1 => proptest::bool::ANY.prop_map(Formula::Const),
    ];
    leaf.prop_recursive(4, 24, 2, |inner| {
        prop_oneof![
            inner.clone().prop_map(|a| Formula::Not(Box::new(a))),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| Formula::And(Box::new(a), Box::new(b))),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| Formula::Or(Box::new(a), Box::new(b))),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| Formula::Implies(Box::new(a), Box::new(b))),
            (interval(), inner.clone()).prop_map(|(i, a)| Formula::Always(i, Box::new(a))),
            (interval(), inner.clone()).prop_map(|(i, a)| Formula::Eventually(i, Box::new(a))),
            (interval(), inner.clone(), inner).prop_map(|(i, a, b)| Formula::Until(i, Box::new(a), Box::new(b))),
        ]
    })
}

fn table() -> impl Strategy<Value = Table> {
    (1usize..24).prop_flat_map(|n| {
        proptest::collection::vec(proptest::collection::vec(prop_oneof![20 => -3.0..3.0f64, 1 => Just(f64::NAN)], n), 3)
            .prop_map(|cols| Table { dt: 0.1, cols: SIGNALS.iter().copied().zip(cols).collect() })
    })
}

fn close(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 1e-12
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    #[test]
    fn linear_time_robustness_is_the_definition(f in formula(), t in table()) {
        let fast = robustness(&f, &t);
        prop_assert_eq!(fast.len(), t.len());
        for (k, r) in fast.iter().enumerate() {
            let b = brute(&f, &t, k);
            prop_assert!(close(*r, b), "at sample {}: {} vs definition {} for {}", k, r, b, f);
        }
    }

    #[test]
    fn the_sign_is_the_boolean_verdict(f in formula(), t in table()) {
        for (k, r) in robustness(&f, &t).iter().enumerate() {
            if *r > 0.0 {
                prop_assert!(sat(&f, &t, k), "robustness {} > 0 but {} is false at {}", r, f, k);
            } else if *r < 0.0 {
                prop_assert!(!sat(&f, &t, k), "robustness {} < 0 but {} is true at {}", r, f, k);
            }
        }
    }

    #[test]
    fn printing_a_formula_parses_back_to_it(f in formula()) {
        let text = f.to_string();
        let back = parse(&text).map_err(|e| TestCaseError::fail(format!("{text}: {e}")))?;
        prop_assert_eq!(back, f);
    }
}

#[test]
fn windows_cover_the_samples_whose_times_lie_in_the_interval() {
    assert_eq!(window(Interval { lo: 0.0, hi: 0.2 }, 0.001), (0, 200));
    assert_eq!(window(Interval { lo: 0.0005, hi: 0.0015 }, 0.001), (1, 1));
    assert_eq!(window(Interval { lo: 0.3, hi: f64::INFINITY }, 0.1), (3, usize::MAX));
}

#[test]
fn the_text_syntax_reads_as_written() {
    let f = parse("always (since_waypoint < 0.01 -> eventually[0, 3] phi < 2)").unwrap();
    let want = Formula::Always(
        Interval::ALL,
        Box::new(Formula::Implies(
            Box::new(Formula::Cmp { signal: Signal::SinceWaypoint, op: Cmp::Lt, value: 0.01 }),
            Box::new(Formula::Eventually(
                Interval { lo: 0.0, hi: 3.0 },
                Box::new(Formula::Cmp { signal: Signal::Phi, op: Cmp::Lt, value: 2.0 }),
            )),
        )),
    );
    assert_eq!(f, want);
    // Precedence: and binds tighter than or, which binds tighter than ->; 2 > x is x < 2.
    assert_eq!(
        parse("phi < 1 or tilt < 2 and omega < 3 -> 2 > rotor1").unwrap(),
        parse("(phi < 1 or (tilt < 2 and omega < 3)) -> rotor1 < 2").unwrap()
    );
    assert_eq!(parse("G[0,1] F x_never_mind < 1").unwrap_err().column, 10);
    assert_eq!(
        parse("!saturated > 0.5 U[0, 5] pos_err < 0.1").unwrap(),
        parse("(not saturated > 0.5) until[0,5] pos_err < 0.1").unwrap()
    );
}

#[test]
fn bad_formulas_say_where_and_what_is_allowed() {
    let cases: [(&str, usize, &[&str]); 6] = [
        ("always tilt < 30 and", 21, &["expected"]),
        ("always phii < 2", 8, &["unknown signal \"phii\"", "allowed: phi, tilt"]),
        ("eventually[3, 1] phi < 2", 11, &["interval [3, 1]", "0 <= lo <= hi"]),
        ("always phi < 1e999", 14, &["finite number"]),
        ("always rotor9 < 7000", 8, &["unknown signal \"rotor9\""]),
        ("phi << 2", 6, &["expected"]),
    ];
    for (text, column, words) in cases {
        let e = parse(text).unwrap_err();
        assert_eq!(e.column, column, "{text}: {e}");
        for w in words {
            assert!(e.message.contains(w), "{text}: {:?} lacks {w:?}", e.message);
        }
        assert!(e.message.contains('^'), "{text}: the message points at the column: {}", e.message);
    }
    let deep = format!("{}phi < 1", "not ".repeat(100));
    assert!(parse(&deep).unwrap_err().message.contains("at most 64"));
    let long = format!("phi < 1{}", " or phi < 1".repeat(1000));
    assert!(parse(&long).unwrap_err().message.contains("characters"));
}
