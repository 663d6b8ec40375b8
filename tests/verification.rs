//! Verification over an uncertainty space (src/study/verify/): the paper's
//! law is falsified by searching headings without being pointed at the bad
//! ones, the corrected law is not, CMA-ES finds the corrected law's lag
//! failure, counterexamples replay to the bit from their scenario file,
//! shards merge exactly, and results do not depend on threads.

use quadstep::control::LawKind;
use quadstep::params::Scenario;
use quadstep::spec::SpecSet;
use quadstep::study::Shard;
use quadstep::study::verify::{Method, Problem, Search, Stop, falsify, zero_failure_bound};

/// A random search of `budget` points that flies them all.
fn sample(sc: &Scenario, specs: &SpecSet, law: LawKind, budget: usize, seed: u64) -> Search {
    let p = Problem::new(sc, specs, law);
    let scales = vec![1.0; specs.requirements.len()];
    falsify(&p, &scales, Method::Random, budget, seed, Stop::Never, Shard::ALL, &|| {}).unwrap()
}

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
    let paper = sample(&sc, &specs(), LawKind::Paper, 12, 3);
    assert!(paper.violations > 0 && paper.first_falsified.is_some(), "{paper:?}");
    let worst = &paper.worst[0];
    assert!(worst.robustness[0] < -1.0, "the paper law misses P5 by metres: {worst:?}");
    let psi = worst.point.get(quadstep::spec::Dim::PsiDeg).unwrap();
    assert!(psi.abs() > 90.0, "the counterexample's heading is beyond 90 deg: {psi}");

    let corrected = sample(&sc, &specs(), LawKind::Corrected, 12, 3);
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
            .install(|| sample(&sc, &specs(), LawKind::Paper, 6, 9))
    };
    let (a, mut b) = (run(1), run(2));
    b.wall_seconds = a.wall_seconds;
    assert_eq!(a, b);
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
    let dir = std::env::temp_dir().join(format!("quadstep-verify-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cex = dir.join("cex.toml");
    let (ok, out, err) = run(&["verify", "--law", "paper", "--budget", "8", "--quiet", "--cex", cex.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(out.contains("FALSIFIED") && out.contains("worst robustness") && out.contains("Clopper-Pearson"), "{out}");
    // The counterexample file replays to the bit.
    let (ok, out, err) = run(&["simulate", "--scenario", cex.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(out.contains("replayed bit for bit") && !out.contains("DIFFERS"), "{out}");
    // --scenario needs a [flight] table, and flies that file alone.
    let (ok, _, err) = run(&["simulate", "--scenario", "configs/paper.toml"]);
    assert!(!ok && err.contains("no [flight] table"), "{err}");
    let (ok, _, err) = run(&["simulate", "--scenario", cex.to_str().unwrap(), "--speed", "2"]);
    assert!(!ok && err.contains("cannot be used with"), "{err}");
    let (ok, _, err) = run(&["verify", "--method", "cmaes", "--shard", "1/2", "--budget", "4"]);
    assert!(!ok && err.contains("only random searches shard"), "{err}");
    let (ok, _, err) = run(&["verify", "--horizon", "-1"]);
    assert!(!ok && err.contains("--horizon -1"), "{err}");
    let (ok, _, err) = run(&["verify", "--budget", "0"]);
    assert!(!ok && err.contains("--budget 0") && err.contains("1 to"), "{err}");
    let (ok, _, err) = run(&["verify", "--confidence", "1.5"]);
    assert!(!ok && err.contains("(0, 1)"), "{err}");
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
    let c = sample(&sc, &specs(), LawKind::Paper, 12, 3);
    let cex = c.worst.iter().min_by(|a, b| a.worst().total_cmp(&b.worst())).unwrap();
    let specs = specs();
    let s = shrink(&Problem::new(&sc, &specs, LawKind::Paper), cex, 6).unwrap();
    assert!(s.judged.worst() <= 0.0, "still a counterexample: {:?}", s.judged);
    let (before, after) = (cex.point.get(Dim::PsiDeg).unwrap(), s.judged.point.get(Dim::PsiDeg).unwrap());
    assert!(after.abs() <= before.abs() && after.abs() > 45.0, "heading {before} shrank to {after}");
    assert!(s.simulations >= 1 && s.simulations <= 1 + 6, "{} simulations", s.simulations);
    // The seed has no nominal value: kept as found.
    assert_eq!(s.judged.point.get(Dim::Seed), cex.point.get(Dim::Seed));
}

#[test]
fn cmaes_finds_the_corrected_laws_lag_failure_within_a_small_budget() {
    // The corrected law is proved for the ideal attitude loop; with 45-50 ms
    // of motor lag at 2 m/s its body rate passes 3 rad/s at the corners.
    // CMA-ES finds it in a few dozen runs of the 5-dimensional space.
    let text = r#"
[[requirement]]
name = "rate"
formula = "always[2, inf] omega < 3"

[[requirement]]
name = "tilt"
formula = "always tilt < 30"

[space]
psi_deg = [-180, 180]
attitude_error_deg = [0, 20]
tau_m = [0.0, 0.05]
speed = [0.5, 2.0]
seed = [0, 1000]
"#;
    let specs = SpecSet::from_toml_str(text, "lag").unwrap();
    let sc = Scenario::paper();
    let p = Problem::new(&sc, &specs, LawKind::Corrected);
    let scales = p.scales().unwrap();
    let s = falsify(&p, &scales, Method::Cmaes, 150, 1, Stop::AtFirst, Shard::ALL, &|| {}).unwrap();
    let at = s.first_falsified.expect("CMA-ES finds a counterexample in 150 runs");
    assert_eq!(s.simulations, at, "an AtFirst search stops at its first counterexample");
    let best = s.best.as_ref().unwrap();
    assert!(best.robustness[0] <= 0.0, "the rate requirement breaks: {best:?}");
    let tau = best.point.get(quadstep::spec::Dim::TauM).unwrap();
    assert!(tau > 0.03, "at a large motor lag: {tau}");
    // The same search on one thread and on two is the same search.
    let again = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| falsify(&p, &scales, Method::Cmaes, 150, 1, Stop::AtFirst, Shard::ALL, &|| {}).unwrap());
    assert_eq!(
        (again.first_falsified, &again.best, &again.improvements),
        (s.first_falsified, &s.best, &s.improvements)
    );
}

#[test]
fn no_counterexample_in_this_space_within_this_budget() {
    // The property a user's suite asserts: the corrected law meets the
    // heading requirements for every heading sampled, by every method.
    let sc = Scenario::paper();
    let specs = specs();
    let p = Problem::new(&sc, &specs, LawKind::Corrected);
    let scales = p.scales().unwrap();
    for method in [Method::Sobol, Method::Cmaes] {
        let s = falsify(&p, &scales, method, 10, 5, Stop::AtFirst, Shard::ALL, &|| {}).unwrap();
        assert!(!s.falsified(), "{method:?}: {:?}", s.best);
        assert_eq!(s.simulations, 10);
    }
}

#[test]
fn a_counterexample_file_replays_to_the_same_robustness_bit_for_bit() {
    use quadstep::study::verify::{counterexample_toml, replay};
    let sc = Scenario::paper();
    let specs = specs();
    let p = Problem::new(&sc, &specs, LawKind::Paper);
    let c = sample(&sc, &specs, LawKind::Paper, 12, 3);
    let cex = c.best.as_ref().unwrap();
    let text = counterexample_toml(&p, cex, "a test\nsecond line").unwrap();
    assert!(text.starts_with("# a test\n# second line\n"), "{text}");
    let back = Scenario::from_toml_str(&text, "cex.toml").unwrap();
    let r = replay(&back).unwrap();
    assert_eq!(r.len(), 2);
    for (x, rho) in r.iter().zip(&cex.robustness) {
        assert!(x.identical() && x.recorded.to_bits() == rho.to_bits(), "{x:?} vs {rho}");
    }
    // A tampered record is caught.
    let mut done = false;
    let tampered: String = text
        .lines()
        .map(|l| {
            if l.starts_with("robustness = ") && !std::mem::replace(&mut done, true) { "robustness = 123.0" } else { l }
        })
        .collect::<Vec<_>>()
        .join("\n");
    let r = replay(&Scenario::from_toml_str(&tampered, "t.toml").unwrap()).unwrap();
    assert!(r.iter().any(|x| !x.identical()));
}

#[test]
fn shards_of_a_random_search_merge_to_the_whole_search() {
    let sc = Scenario::paper();
    let specs = specs();
    let p = Problem::new(&sc, &specs, LawKind::Paper).with_horizon(Some(15.0));
    let scales = p.scales().unwrap();
    let run = |shard| falsify(&p, &scales, Method::Random, 9, 4, Stop::Never, shard, &|| {}).unwrap();
    let mut whole = run(Shard::ALL);
    let parts: Vec<Search> = (0..3).map(|i| run(Shard { index: i, count: 3 })).collect();
    let mut merged = Search::merge(&parts).unwrap();
    merged.wall_seconds = 0.0;
    whole.wall_seconds = 0.0;
    assert_eq!(merged, whole);
    // Through JSON, as the shard files carry them.
    let back: Vec<Search> =
        parts.iter().map(|s| serde_json::from_str(&serde_json::to_string(s).unwrap()).unwrap()).collect();
    let mut merged = Search::merge(&back).unwrap();
    merged.wall_seconds = 0.0;
    assert_eq!(merged, whole);
    let err = Search::merge(&parts[..2]).unwrap_err().to_string();
    assert!(err.contains("shards 3 of 3 are missing"), "{err}");
    let err = Search::merge(&[parts[0].clone(), parts[0].clone()]).unwrap_err().to_string();
    assert!(err.contains("appears twice"), "{err}");
}

#[test]
fn mass_and_model_error_are_dimensions_of_the_space() {
    use quadstep::spec::Dim;
    let text = "[[requirement]]\nname = \"a\"\nformula = \"always tilt < 30\"\n[space]\nmass_error = [-0.2, 0.2]\nmodel_error = [0, 0.05]\n";
    let specs = SpecSet::from_toml_str(text, "m").unwrap();
    let sc = Scenario::paper();
    let p = Problem::new(&sc, &specs, LawKind::Corrected);
    let point = specs.space.point(&[1.0, 1.0]);
    assert_eq!((point.get(Dim::MassError), point.get(Dim::ModelError)), (Some(0.2), Some(0.05)));
    let s = p.scenario_of(&point).unwrap();
    assert_eq!((s.mass_error(), s.model_error()), (0.2, 0.05));
    // A heavier plant than the controllers assume changes the flight.
    let heavy = p.judge(0, point).unwrap();
    let nominal = p.judge(0, specs.space.point(&[0.5, 0.0])).unwrap();
    assert_ne!(heavy.robustness, nominal.robustness);
    let bad = "[[requirement]]\nname = \"a\"\nformula = \"phi < 1\"\n[space]\nmass_error = [-0.9, 0]\n";
    let msg = SpecSet::from_toml_str(bad, "m").unwrap_err().to_string();
    assert!(msg.contains("space.mass_error") && msg.contains("[-0.5, 1]"), "{msg}");
}

#[test]
fn the_verification_report_writes_a_replayable_counterexample_per_broken_requirement() {
    use quadstep::allocation::AllocatorKind;
    use quadstep::report::verification::{counterexample_name, render};
    use quadstep::study::verify::campaign::{Settings, campaign};
    use quadstep::study::verify::replay;
    let sc = Scenario::paper();
    let specs = specs();
    let settings = Settings { trials: 2, budget: 4, samples: 6, ..Settings::default() };
    let study = campaign(
        &sc,
        &specs,
        &[AllocatorKind::Exact],
        &[LawKind::Paper],
        &settings,
        &|l, a, q| counterexample_name(l.name(), a.name(), q),
        &|| {},
    )
    .unwrap();
    assert!(study.wall_seconds >= 0.0 && study.threads >= 1, "the study records its time and threads");
    let r = &study.results[0];
    assert_eq!(r.trials.len(), 3, "every method");
    assert!(r.trials.iter().all(|(_, t)| t.len() == 2 && t.iter().all(|s| s.simulations <= 4)));
    assert_eq!(r.sampling.simulations, 6);
    // The paper law misses P5 for headings beyond 90 deg: a shrunk, replayable counterexample.
    let arrival = r.requirements[0].counterexample.as_ref().expect("arrival is broken");
    assert_eq!(arrival.file_name, "cex-paper-exact-arrival.toml");
    let back = Scenario::from_toml_str(&arrival.toml, "cex").unwrap();
    assert!(replay(&back).unwrap().iter().all(|x| x.identical()));
    assert!(arrival.shrunk.judged.robustness[0] <= 0.0);
    let files = render(&sc, &specs, &settings, &study, "reports/verification", "test").unwrap();
    let names: Vec<&str> = files.iter().map(|f| f.name.as_str()).collect();
    for want in ["README.md", "budget.svg", "robustness_paper-exact.svg", "trials.csv", "cex-paper-exact-arrival.toml"]
    {
        assert!(names.contains(&want), "{want} missing from {names:?}");
    }
    let md = String::from_utf8(files.iter().find(|f| f.name == "README.md").unwrap().bytes.clone()).unwrap();
    assert!(
        md.contains("**falsified**") && md.contains("quadstep simulate --scenario reports/verification/cex-paper-")
    );
}
