//! The comparison of `quadstep report comparison`: every row flies what it
//! says, the figures agree with each other where two stages measure the same
//! thing, the prover is asked only where it covers the law, and bad input is
//! refused before any work.

use std::process::Command;

use quadstep::control::LawKind;
use quadstep::params::{Override, Scenario};
use quadstep::spec::SpecSet;
use quadstep::study::comparison::{Certified, Entry, GainSource, Settings, compare};
use quadstep::study::summary::summarise;
use quadstep::study::verify::Method;

fn small() -> Settings {
    Settings {
        trials: 2,
        budget: 3,
        samples: 6,
        sweep_taus: vec![0.0, 0.02],
        sweep_runs: 2,
        timing_steps: 200,
        boxes: (3_000, 3_000, 3_000),
        ..Settings::default()
    }
}

fn entry(law: LawKind, tau_m: f64, gains: GainSource, sc: &Scenario) -> Entry {
    let scenario = sc.with(&[Override::Law(law), Override::TauM(tau_m), Override::Runs(2)]).unwrap();
    Entry { law, gains, tau_m, scenario }
}

#[test]
fn rows_fly_what_they_say_and_the_stages_agree() {
    let tuned_path = concat!(env!("CARGO_MANIFEST_DIR"), "/reports/tuning/corrected-20ms.toml");
    let tuned = Scenario::from_file(tuned_path).unwrap();
    let paper = Scenario::paper();
    let entries = vec![
        entry(LawKind::Corrected, 0.02, GainSource::Tuned(tuned_path.into()), &tuned),
        entry(LawKind::Se3, 0.02, GainSource::Hand, &paper),
    ];
    let s = small();
    let c = compare(&entries, &SpecSet::paper().unwrap(), &s, &|| {}).unwrap();
    assert_eq!(c.rows.len(), 2);
    assert_eq!(c.sweeps.len(), 2, "both rows share the first lag");
    for (r, e) in c.rows.iter().zip(&entries) {
        assert_eq!(r.entry.law, e.law);
        assert_eq!(r.sampling.simulations, s.samples);
        for m in Method::ALL {
            let (hit, n, _) = r.falsification(m);
            assert_eq!(n, s.trials);
            assert!(hit <= n);
        }
        assert!(r.control_step_ns > 0.0 && r.control_step_ns.is_finite());
        assert_eq!(r.mc.runs_per_speed, 2);
    }
    // The tuned gains are flown: its margins are the tuned file's, not the paper's.
    let paper_margins = quadstep::study::tune::constraints::margin_summary(
        &paper.with(&[Override::Law(LawKind::Corrected)]).unwrap(),
        LawKind::Corrected,
    );
    assert!((c.rows[0].margins.phase_margin_deg - paper_margins.phase_margin_deg).abs() > 1.0);
    // The sweep at the row's own lag flies the row's scenario (its gains) at
    // the fastest speed alone: the same figures as that study.
    for (sw, r) in c.sweeps.iter().zip(&c.rows) {
        let at = sw.points.iter().find(|p| p.tau_m == r.entry.tau_m).unwrap();
        let alone = r.entry.scenario.edit("mission.speeds = [2.0]", |f| f.mission.speeds = vec![2.0]).unwrap();
        let mc = summarise(&quadstep::study::monte_carlo(&alone, quadstep::study::Shard::ALL, &|| {}).unwrap(), 0);
        assert_eq!(at.runs, mc.runs);
        assert_eq!(at.peak_phi.0, mc.peak_phi.0);
        assert_eq!(at.reached, mc.reached);
    }
    // The prover is asked where it covers the law, and its levels are positive.
    match &c.rows[0].certified {
        Certified::V2 { free, sat, deg, .. } => assert!(*free > 0.0 && *sat >= *free && *deg > 0.0),
        other => panic!("the corrected law should get a V2 level: {other:?}"),
    }
    assert!(matches!(c.rows[1].certified, Certified::NotSupported(_)));
    // The report renders every row and says where backstepping wins and loses.
    let files = quadstep::report::comparison::render(&c, &SpecSet::paper().unwrap(), "test", None, "test").unwrap();
    let md = String::from_utf8(files[0].bytes.clone()).unwrap();
    assert!(md.contains("| corrected | tuned ([corrected-20ms.toml]"), "{md}");
    assert!(md.contains("| se3 | hand |"), "{md}");
    assert!(md.contains("Backstepping wins on") && md.contains("Backstepping loses on"), "{md}");
    assert_eq!(
        files.iter().map(|f| f.name.as_str()).collect::<Vec<_>>(),
        ["README.md", "peak-phi-lag.svg", "comparison.csv"]
    );
}

#[test]
fn bad_sizes_are_refused_before_any_flight() {
    let bad = [
        Settings { samples: 0, ..small() },
        Settings { sweep_taus: vec![0.05, 0.02], ..small() },
        Settings { sweep_taus: vec![f64::NAN], ..small() },
        Settings { confidence: 1.0, ..small() },
        Settings { boxes: (0, 1, 1), ..small() },
        Settings { sweep_runs: 0, ..small() },
    ];
    for s in bad {
        assert!(s.check().is_err(), "{s:?} should be refused");
    }
    assert!(small().check().is_ok());
}

fn quadstep(dir: &std::path::Path, args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_quadstep")).args(args).current_dir(dir).output().unwrap();
    (out.status.success(), String::from_utf8_lossy(&out.stderr).into())
}

#[test]
fn the_command_refuses_missing_and_mislabelled_tuned_files() {
    let dir = std::env::temp_dir().join(format!("quadstep-comparison-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("tuned")).unwrap();
    let src = concat!(env!("CARGO_MANIFEST_DIR"), "/reports/tuning/corrected-20ms.toml");
    // A corrected file under the se3 name.
    std::fs::copy(src, dir.join("tuned/se3-20ms.toml")).unwrap();
    let (ok, err) = quadstep(&dir, &["report", "comparison", "--laws", "se3", "--tau-m", "0.02", "--tuned", "tuned"]);
    assert!(!ok && err.contains("se3-20ms.toml") && err.contains("it is the corrected law"), "{err}");
    let (ok, err) = quadstep(&dir, &["report", "comparison", "--laws", "indi", "--tau-m", "0.02", "--tuned", "tuned"]);
    assert!(!ok && err.contains("indi-20ms.toml: no such file") && err.contains("report tuning"), "{err}");
    let (ok, err) = quadstep(&dir, &["report", "comparison", "--boxes", "1,2", "--tuned", "tuned"]);
    assert!(!ok && err.contains("three box budgets"), "{err}");
    let (ok, err) = quadstep(&dir, &["report", "comparison", "--samples", "0", "--tuned", "tuned"]);
    assert!(!ok && err.contains("samples"), "{err}");
    // A tuned file flying other speeds than the input scenario.
    let other = std::fs::read_to_string(src).unwrap().replace("speeds = [0.5, 1.0, 2.0]", "speeds = [0.5, 1.0]");
    std::fs::write(dir.join("tuned/se3-20ms.toml"), other.replace("law = \"corrected\"", "law = \"se3\"")).unwrap();
    let (ok, err) = quadstep(&dir, &["report", "comparison", "--laws", "se3", "--tau-m", "0.02", "--tuned", "tuned"]);
    assert!(!ok && err.contains("mission.speeds") && err.contains("same speeds"), "{err}");
    // The output may not replace an input: the tuned directory is not a report.
    std::fs::copy(src, dir.join("tuned/corrected-20ms.toml")).unwrap();
    let (ok, err) = quadstep(
        &dir,
        &["report", "comparison", "--laws", "corrected", "--tau-m", "0.02", "--tuned", "tuned", "--out", "tuned"],
    );
    assert!(!ok && !err.contains("panicked"), "{err}");
    assert!(dir.join("tuned/corrected-20ms.toml").is_file() && !dir.join("tuned/README.md").exists());
    assert!(!dir.join("reports").exists(), "nothing written on refusal");
    let _ = std::fs::remove_dir_all(&dir);
}
