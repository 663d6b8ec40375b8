//! Specification files and the run monitor: the default set for the paper's
//! mission parses, bad files are refused with the field and what is allowed,
//! and on real runs the verdicts are the ones the paper and the corrected law
//! earn (the paper's law breaks at heading 180 deg, the corrected law holds).

use quadstep::control::LawKind;
use quadstep::params::{Override, Scenario};
use quadstep::sim::Uncertainty;
use quadstep::spec::{Monitor, SignalContext, SpecError, SpecSet};

fn paper_specs() -> SpecSet {
    SpecSet::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/specs/paper.toml")).expect("specs/paper.toml parses")
}

/// Robustness of every requirement on one ideal run at `speed` m/s and heading `psi` deg.
fn judge(law: LawKind, speed: f64, psi: f64) -> Vec<(String, f64)> {
    let specs = paper_specs();
    let sc = Scenario::paper().with(&[Override::Law(law), Override::PsiDeg(psi)]).unwrap();
    let mut sim = sc.run_builder(speed).unwrap().uncertainty(Uncertainty::NONE).seed(1).build().unwrap();
    let mut m = Monitor::new(specs.formulas(), SignalContext::of(&sim), sim.dt());
    let _ = sim.run(|s| m.push(s)); // a diverged run is judged on its samples up to there
    specs.requirements.iter().map(|r| (r.name.clone(), m.robustness(&r.formula))).collect()
}

#[test]
fn the_paper_law_breaks_the_default_requirements_at_heading_180_and_the_corrected_law_holds() {
    for (name, rho) in judge(LawKind::Corrected, 1.0, 180.0) {
        assert!(rho > 0.0, "corrected law, psi 180: {name} robustness {rho}");
    }
    for (name, rho) in judge(LawKind::Paper, 1.0, 0.0) {
        assert!(rho > 0.0, "paper law, psi 0: {name} robustness {rho}");
    }
    let broken = judge(LawKind::Paper, 1.0, 180.0);
    let arrival = broken.iter().find(|(n, _)| n == "arrival").unwrap().1;
    // It never reaches P5: violated by tens of metres, not by a rounding.
    assert!(arrival < -1.0, "paper law, psi 180: arrival robustness {arrival}");
}

#[test]
fn bad_specification_files_name_what_is_wrong() {
    let cases: [(&str, &[&str]); 6] = [
        (
            "[[requirement]]\nname = \"a\"\nformula = \"always phi < \"\n",
            &["requirement \"a\"", "^", "expected a number"],
        ),
        ("[[requirement]]\nname = \"a\"\nformula = \"always phi < 1\"\ncolour = 3\n", &["unknown field", "colour"]),
        ("[[requirement]]\nname = \"a b\"\nformula = \"phi < 1\"\n", &["name \"a b\"", "letters, digits"]),
        (
            "[[requirement]]\nname = \"a\"\nformula = \"phi < 1\"\n[[requirement]]\nname = \"a\"\nformula = \"phi < 2\"\n",
            &["appears twice"],
        ),
        ("requirement = []\n", &["0 requirements", "1 to 256"]),
        ("[[requirement]]\nname = \"a\"\n", &["missing field", "formula"]),
    ];
    for (text, words) in cases {
        let e = SpecSet::from_toml_str(text, "test.toml").unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with("test.toml"), "{msg}");
        for w in words {
            assert!(msg.contains(w), "{text:?}: {msg:?} lacks {w:?}");
        }
    }
    assert!(matches!(SpecSet::from_file("/nonexistent/spec.toml"), Err(SpecError::Io { .. })));
}

#[test]
fn the_monitor_command_prints_each_requirement_and_its_verdict() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_quadstep"))
        .args(["monitor", "--speed", "1", "--psi", "180", "--law", "paper", "--ideal"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for r in paper_specs().requirements {
        assert!(text.contains(&r.name), "{} missing from:\n{text}", r.name);
    }
    assert!(text.contains("VIOLATED") && text.contains("requirements violated"), "{text}");
    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_quadstep"))
        .args(["monitor", "--spec", "/nonexistent.toml"])
        .output()
        .unwrap();
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("/nonexistent.toml"));
}
