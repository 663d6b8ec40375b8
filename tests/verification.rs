//! Verification campaigns over an uncertainty space (src/study/verify.rs):
//! the paper's law is falsified by sampling headings without being pointed
//! at the bad ones, the corrected law is not, the bound is the exact
//! zero-failure Clopper-Pearson bound, and results do not depend on threads.

use quadstep::control::LawKind;
use quadstep::params::Scenario;
use quadstep::spec::SpecSet;
use quadstep::study::verify::{sample, zero_failure_bound};

const HEADINGS: &str = r#"
[[requirement]]
name = "arrival"
formula = "eventually always dist_end < 0.05"

[[requirement]]
name = "tilt"
formula = "always tilt < 30"

[space]
psi_deg = [-180, 180]
seed = [0, 1000]
"#;

fn specs() -> SpecSet {
    SpecSet::from_toml_str(HEADINGS, "headings").unwrap()
}

#[test]
fn sampling_headings_falsifies_the_paper_law_and_not_the_corrected_law() {
    let sc = Scenario::paper();
    let paper = sample(&sc, &specs(), LawKind::Paper, 12, 3, &|| {}).unwrap();
    assert!(paper.violations > 0 && paper.first_violation.is_some(), "{paper:?}");
    let worst = &paper.worst[0];
    assert!(worst.robustness[0] < -1.0, "the paper law misses P5 by metres: {worst:?}");
    let psi = worst.point.get(quadstep::spec::Dim::PsiDeg).unwrap();
    assert!(psi.abs() > 90.0, "the counterexample's heading is beyond 90 deg: {psi}");

    let corrected = sample(&sc, &specs(), LawKind::Corrected, 12, 3, &|| {}).unwrap();
    assert_eq!(corrected.violations, 0, "{:?}", corrected.worst);
    assert!(corrected.worst.iter().all(|w| w.worst() > 0.0));
}

#[test]
fn the_bound_is_exact_for_zero_failures() {
    // 1 - 0.01^(1/10000) = 4.604e-4: the issue's example.
    assert!((zero_failure_bound(10_000, 0.99) - 4.604e-4).abs() < 1e-7);
    // With one sample and no failure, 95 % confidence bounds p by 0.95.
    assert!((zero_failure_bound(1, 0.95) - 0.95).abs() < 1e-12);
    assert_eq!(zero_failure_bound(0, 0.99), 1.0);
}

#[test]
fn a_campaign_is_the_same_on_one_thread_and_on_two() {
    let sc = Scenario::paper();
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| sample(&sc, &specs(), LawKind::Paper, 6, 9, &|| {}).unwrap())
    };
    let (a, b) = (run(1), run(2));
    assert_eq!(a.worst, b.worst);
    assert_eq!((a.violations, a.first_violation, a.steps), (b.violations, b.first_violation, b.steps));
}

#[test]
fn bad_spaces_name_the_key_and_what_is_allowed() {
    for (table, words) in [
        ("psi_deg = [10, -10]", &["space.psi_deg = [10, -10]", "lo <= hi"][..]),
        ("attitude_error_deg = [0, 200]", &["space.attitude_error_deg", "[0, 180]"][..]),
        ("wind = [0, 1]", &["unknown field", "wind"][..]),
    ] {
        let text = format!("[[requirement]]\nname = \"a\"\nformula = \"phi < 1\"\n[space]\n{table}\n");
        let msg = SpecSet::from_toml_str(&text, "s.toml").unwrap_err().to_string();
        for w in words {
            assert!(msg.contains(w), "{table}: {msg:?} lacks {w:?}");
        }
    }
}

#[test]
fn the_verify_command_reports_a_counterexample_and_refuses_bad_input() {
    let run = |args: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_quadstep"))
            .args(args)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .unwrap();
        (
            out.status.success(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let (ok, out, err) = run(&["verify", "--law", "paper", "--budget", "8", "--quiet"]);
    assert!(ok, "{err}");
    assert!(out.contains("FALSIFIED") && out.contains("worst robustness"), "{out}");
    let (ok, _, err) = run(&["verify", "--budget", "0"]);
    assert!(!ok && err.contains("--budget 0") && err.contains("1 to"), "{err}");
    let (ok, _, err) = run(&["verify", "--confidence", "1.5"]);
    assert!(!ok && err.contains("(0, 1)"), "{err}");
    let dir = std::env::temp_dir().join(format!("quadstep-verify-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let spec = dir.join("no_space.toml");
    std::fs::write(&spec, "[[requirement]]\nname = \"a\"\nformula = \"phi < 1\"\n").unwrap();
    let (ok, _, err) = run(&["verify", "--spec", spec.to_str().unwrap()]);
    assert!(!ok && err.contains("no [space] table"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_counterexample_shrinks_toward_the_nominal_heading_and_stays_one() {
    use quadstep::spec::Dim;
    use quadstep::study::verify::shrink;
    let sc = Scenario::paper();
    let c = sample(&sc, &specs(), LawKind::Paper, 12, 3, &|| {}).unwrap();
    let cex = c.worst.iter().min_by(|a, b| a.worst().total_cmp(&b.worst())).unwrap();
    let s = shrink(&sc, &specs(), LawKind::Paper, cex, 6).unwrap();
    assert!(s.judged.worst() <= 0.0, "still a counterexample: {:?}", s.judged);
    let (before, after) = (cex.point.get(Dim::PsiDeg).unwrap(), s.judged.point.get(Dim::PsiDeg).unwrap());
    assert!(after.abs() <= before.abs() && after.abs() > 45.0, "heading {before} shrank to {after}");
    assert!(s.simulations >= 1 && s.simulations <= 1 + 6, "{} simulations", s.simulations);
    // The seed has no nominal value: kept as found.
    assert_eq!(s.judged.point.get(Dim::Seed), cex.point.get(Dim::Seed));
}
