//! The C kernels `proofs` prints into src/control/laws/generated/quadstep_laws.h
//! (issue 33, item 2) against the Rust functions printed from the same
//! derivation, compiled with the machine's C compiler as C99 with warnings as
//! errors: in `double` they agree bit for bit at random states (the same
//! operations in the same order, no contraction); in `float` (`-DQS_REAL=float`)
//! within float's rounding. That the header is what a fresh derivation prints
//! is checked by `cargo test -p proofs` (proofs/tests/generated_up_to_date.rs).

use std::path::{Path, PathBuf};
use std::process::Command;

use quadstep::control::generated::{corrected_law, lag_aware_law, paper_law};
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Compile tests/c/kernels.c with `real` as qs_real; the executable's path.
fn build(real: &str, dir: &Path) -> PathBuf {
    let exe = dir.join(format!("kernels-{real}"));
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let mut cmd = Command::new(&cc);
    cmd.args(["-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-Werror", "-pedantic", "-I"])
        .arg(root().join("src/control/laws/generated"));
    if real == "float" {
        cmd.args(["-DQS_REAL=float", "-Wdouble-promotion"]);
    }
    let out = cmd
        .arg(root().join("tests/c/kernels.c"))
        .arg("-o")
        .arg(&exe)
        .output()
        .unwrap_or_else(|e| panic!("cannot run the C compiler {cc}: {e}"));
    assert!(out.status.success(), "C build ({real}) failed:\n{}", String::from_utf8_lossy(&out.stderr));
    exe
}

/// Random cases: unit quaternions, rates within 5 rad/s, accelerations within
/// 50 rad/s^2, a positive definite inertia near the paper's, gains 0.5-50.
fn cases(n: usize) -> Vec<[f64; 31]> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(33);
    let mut u = |a: f64, b: f64| a + (b - a) * rng.random::<f64>();
    (0..n)
        .map(|_| {
            let mut c = [0.0; 31];
            for q in [0, 4] {
                let v: Vec<f64> = (0..4).map(|_| u(-1.0, 1.0)).collect();
                let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-3);
                for i in 0..4 {
                    c[q + i] = v[i] / norm;
                }
            }
            for (range, bound) in [(8..11, 5.0), (11..14, 50.0), (14..23, 5.0)] {
                for x in &mut c[range] {
                    *x = u(-bound, bound);
                }
            }
            let j = [u(0.015, 0.03), u(0.015, 0.03), u(0.03, 0.05), u(-1e-3, 1e-3), u(-1e-3, 1e-3), u(-1e-3, 1e-3)];
            c[23..29].copy_from_slice(&j);
            c[29] = u(0.5, 50.0);
            c[30] = u(0.5, 50.0);
            c
        })
        .collect()
}

/// The Rust functions' results in the harness's order (48 numbers).
fn rust(c: &[f64; 31]) -> Vec<f64> {
    let a4 = |i: usize| [c[i], c[i + 1], c[i + 2], c[i + 3]];
    let a3 = |i: usize| [c[i], c[i + 1], c[i + 2]];
    let (qb, qd, w, wd, wdes, wdes_dot, wdes_ddot) = (a4(0), a4(4), a3(8), a3(11), a3(14), a3(17), a3(20));
    let j = [c[23], c[24], c[25], c[26], c[27], c[28]];
    let (k5, k6) = (c[29], c[30]);
    let mut out = Vec::new();
    out.extend(paper_law::alpha1(&qb, &qd, k5));
    out.extend(paper_law::alpha1_jacobian(&qb, &qd, k5).concat());
    out.extend(paper_law::tau_b(&qb, &qd, &w, &j, k5, k6));
    out.extend(corrected_law::alpha1(&qb, &qd, k5));
    out.extend(corrected_law::alpha1_jacobian(&qd, k5).concat());
    out.extend(corrected_law::tau_b(&qb, &qd, &w, &j, k5, k6));
    out.extend(corrected_law::desired_rate(&qb, &qd, &wdes));
    out.extend(corrected_law::tau_ff(&qb, &qd, &w, &wdes, &wdes_dot, &j, k5, k6));
    out.extend(lag_aware_law::tau_b_dot(&qb, &qd, &w, &wd, &j, k5, k6));
    out.extend(lag_aware_law::tau_b_dot_ff(&qb, &qd, &w, &wd, &wdes, &wdes_dot, &wdes_ddot, &j, k5, k6));
    out
}

/// Run the harness on `cases`; one row of 48 numbers per case.
fn run(exe: &Path, cases: &[[f64; 31]]) -> Vec<Vec<f64>> {
    // Through a file: a pipe written in full before reading would fill the
    // harness's output pipe and stall both sides.
    let path = exe.with_extension("in");
    let mut input = String::new();
    for c in cases {
        let line: Vec<String> = c.iter().map(|x| format!("{x:?}")).collect();
        input.push_str(&line.join(" "));
        input.push('\n');
    }
    std::fs::write(&path, input).expect("write the cases");
    let stdin = std::fs::File::open(&path).expect("read the cases");
    let out = Command::new(exe).stdin(stdin).output().expect("the harness runs");
    assert!(out.status.success(), "the harness failed: {}", String::from_utf8_lossy(&out.stderr));
    let rows: Vec<Vec<f64>> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| l.split_whitespace().map(|x| x.parse().expect("a number")).collect())
        .collect();
    assert_eq!(rows.len(), cases.len(), "one row per case");
    rows
}

const NAMES: [(&str, usize); 10] = [
    ("paper alpha1", 3),
    ("paper alpha1_jacobian", 12),
    ("paper tau_b", 3),
    ("corrected alpha1", 3),
    ("corrected alpha1_jacobian", 12),
    ("corrected tau_b", 3),
    ("corrected desired_rate", 3),
    ("corrected tau_ff", 3),
    ("lag-aware tau_b_dot", 3),
    ("lag-aware tau_b_dot_ff", 3),
];

#[test]
fn c_kernels_compute_the_rust_kernels() {
    let dir = std::env::temp_dir().join(format!("quadstep-c-kernels-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cases = cases(2000);
    let expect: Vec<Vec<f64>> = cases.iter().map(rust).collect();

    // double: bit for bit.
    let got = run(&build("double", &dir), &cases);
    for (k, (g, e)) in got.iter().zip(&expect).enumerate() {
        assert_eq!(g.len(), 48, "case {k}: 48 outputs");
        for (i, (x, y)) in g.iter().zip(e).enumerate() {
            assert!(x.to_bits() == y.to_bits(), "double, case {k}, output {i}: C {x:?}, Rust {y:?}");
        }
    }

    // float: each function within float rounding of its largest output's scale.
    let got = run(&build("float", &dir), &cases);
    let mut worst = 0.0_f64;
    for (k, (g, e)) in got.iter().zip(&expect).enumerate() {
        let mut at = 0;
        for (name, n) in NAMES {
            let scale = e[at..at + n].iter().fold(1.0_f64, |m, x| m.max(x.abs()));
            for i in at..at + n {
                let rel = (g[i] - e[i]).abs() / scale;
                worst = worst.max(rel);
                assert!(
                    rel < 1e-4,
                    "float, case {k}, {name}[{}]: C {}, Rust {} (relative {rel:.2e})",
                    i - at,
                    g[i],
                    e[i]
                );
            }
            at += n;
        }
    }
    assert!(worst > 0.0, "the float build rounds: it cannot equal double everywhere");
    std::fs::remove_dir_all(&dir).ok();
}
