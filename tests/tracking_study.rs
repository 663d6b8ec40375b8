//! Tracking in the studies (issue 32, item 4): the min-snap reference and the
//! feed-forward as overrides, as a dimension of the verification space and as
//! options of the commands that fly the mission; the Monte Carlo report's
//! min-snap section, its figures computed from the runs it wrote.

use std::process::Command;

use quadstep::control::LawKind;
use quadstep::params::{Override, Scenario};
use quadstep::sim::ReferenceKind;
use quadstep::spec::{Dim, SpecSet};
use quadstep::study::verify::Problem;

fn quadstep_in(dir: &std::path::Path, args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_quadstep")).args(args).current_dir(dir).output().expect("run quadstep");
    (out.status.success(), String::from_utf8_lossy(&out.stdout).into(), String::from_utf8_lossy(&out.stderr).into())
}

fn quadstep(args: &[&str]) -> (bool, String, String) {
    quadstep_in(std::path::Path::new(env!("CARGO_MANIFEST_DIR")), args)
}

fn fails_with(args: &[&str], expect: &str) {
    let (ok, _, err) = quadstep(args);
    assert!(!ok, "{args:?} should fail");
    assert!(err.contains(expect), "{args:?}: stderr {err:?} should contain {expect:?}");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
}

fn temp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("quadstep-tracking-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn the_overrides_write_the_defaults_as_absent_and_refuse_feed_forward_where_there_is_none() {
    let paper = Scenario::paper();
    let same = paper.with(&[Override::Reference(ReferenceKind::Linear), Override::FeedForward(false)]).unwrap();
    assert_eq!(same.config_hash(), paper.config_hash(), "a default spelt out is the same scenario");
    let ms = paper.with(&[Override::Reference(ReferenceKind::MinSnap)]).unwrap();
    assert_eq!(ms.mission().reference, ReferenceKind::MinSnap);
    assert_ne!(ms.config_hash(), paper.config_hash());
    let ff = paper.with(&[Override::Law(LawKind::Corrected), Override::FeedForward(true)]).unwrap();
    assert!(ff.attitude().feed_forward);
    let e = paper.with(&[Override::FeedForward(true)]).unwrap_err().to_string();
    assert!(e.contains("attitude_control.feed_forward") && e.contains("corrected, lag-aware, se3"), "{e}");
}

const SPEC: &str = r#"
[[requirement]]
name = "attitude-error"
formula = "always[2, inf] phi < 25"

[space]
speed = [0.5, 2.0]
reference = ["minsnap", "linear"]
"#;

#[test]
fn the_verification_space_has_the_reference_as_a_choice() {
    let specs = SpecSet::from_toml_str(SPEC, "test").unwrap();
    let r = specs.space.ranges.iter().find(|r| r.dim == Dim::Reference).expect("a reference range");
    assert_eq!((r.lo, r.hi), (0.0, 1.0), "both references, in their fixed order");
    let sc = Scenario::paper();
    let problem = Problem::new(&sc, &specs, LawKind::Corrected);
    // Each reference on an equal share of the unit interval, both ends included.
    for (u, kind) in [
        (0.0, ReferenceKind::Linear),
        (0.49, ReferenceKind::Linear),
        (0.51, ReferenceKind::MinSnap),
        (1.0, ReferenceKind::MinSnap),
    ] {
        let point = specs.space.point(&[0.5, u]);
        let flown = problem.scenario_of(&point).unwrap();
        assert_eq!(flown.mission().reference, kind, "u = {u}: {point}");
        assert!(point.to_string().contains(&format!("reference = {}", kind.name())), "{point}");
    }
    assert_eq!(problem.nominal_point().get(Dim::Reference), Some(0.0), "the scenario's own reference is nominal");
    problem.check_space().expect("both references fly at every corner");
    // One reference only: every point flies it.
    let one = SpecSet::from_toml_str(&SPEC.replace(r#"["minsnap", "linear"]"#, r#"["minsnap"]"#), "test").unwrap();
    let p = Problem::new(&sc, &one, LawKind::Corrected);
    for u in [0.0, 0.5, 1.0] {
        assert_eq!(p.scenario_of(&one.space.point(&[0.5, u])).unwrap().mission().reference, ReferenceKind::MinSnap);
    }
    for (bad, expect) in [
        (r#"[]"#, "space.reference = [] is not allowed"),
        (r#"["minsnap", "minsnap"]"#, "names a reference twice"),
        (r#"["spline"]"#, "expected `linear` or `minsnap`"),
        (r#""minsnap""#, "expected a sequence"),
    ] {
        let e = SpecSet::from_toml_str(&SPEC.replace(r#"["minsnap", "linear"]"#, bad), "test").unwrap_err().to_string();
        assert!(e.contains(expect), "{bad}: {e}");
    }
}

#[test]
fn the_flight_commands_take_the_reference_and_the_feed_forward() {
    let peak = |args: &[&str]| -> f64 {
        let (ok, out, err) = quadstep(args);
        assert!(ok, "{args:?}: {err}");
        let line = out.lines().find(|l| l.starts_with("peak Phi")).unwrap_or_else(|| panic!("{out}"));
        line.split_whitespace().nth(2).unwrap().parse().unwrap()
    };
    let base = ["simulate", "--law", "corrected", "--speed", "2", "--ideal", "--reference", "minsnap"];
    let without = peak(&base);
    let with = peak(&[&base[..], &["--feed-forward"]].concat());
    // Noiseless, the feed-forward removes the reference's share (1.10 deg against 0.0004 when measured).
    assert!(without > 0.5 && with < 0.01, "peak Phi {without} deg without, {with} with");
    let (_, out, _) = quadstep(&[&base[..], &["--feed-forward"]].concat());
    assert!(out.contains("with feed-forward") && out.contains("reference minsnap"), "{out}");
    fails_with(&["simulate", "--feed-forward"], "attitude_control.feed_forward");
    fails_with(&["simulate", "--reference", "spline"], "invalid value 'spline'");
    fails_with(&["monte-carlo", "--runs", "1", "--shard", "1/2", "--reference", "minsnap"], "--shard with --reference");
    fails_with(&["monte-carlo", "--runs", "1", "--feed-forward"], "with the paper law");
    // The comparison refuses the feed-forward for a law without one, naming it, before any work.
    fails_with(&["report", "comparison", "--feed-forward", "--out", "/nonexistent/x"], "with the px4 law");
}

#[test]
fn tune_writes_the_reference_it_tuned_on_into_the_file() {
    let dir = temp("tune");
    let out = dir.join("tuned.toml");
    let spec = concat!(env!("CARGO_MANIFEST_DIR"), "/specs/paper.toml");
    let (ok, _, err) = quadstep(&[
        "tune",
        "--spec",
        spec,
        "--gains",
        "k5,k6",
        "--budget",
        "4",
        "--scenarios",
        "1",
        "--held-out",
        "2",
        "--held-out-cmaes",
        "0",
        "--horizon",
        "3",
        "--quiet",
        "--reference",
        "minsnap",
        "--feed-forward",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let tuned = Scenario::from_file(&out).unwrap();
    assert_eq!(tuned.mission().reference, ReferenceKind::MinSnap);
    assert!(tuned.attitude().feed_forward && tuned.attitude().law == LawKind::Corrected);
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.lines().any(|l| l.starts_with("reference = \"minsnap\"") && l.contains("--reference")), "{text}");
    std::fs::remove_dir_all(&dir).ok();
}

/// `peak_phi_deg` of the run at `speed` in a `runs_*.csv` (one run per speed).
fn csv_peak(path: &std::path::Path, speed: &str) -> f64 {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    let (s, p) = (col("speed_m_s"), col("peak_phi_deg"));
    let row: Vec<&str> = lines.map(|l| l.split(',').collect::<Vec<_>>()).find(|r| r[s] == speed).unwrap();
    row[p].parse().unwrap()
}

#[test]
fn the_monte_carlo_report_has_the_min_snap_section_computed_from_its_runs() {
    let root = temp("mc");
    let (ok, _, err) =
        quadstep_in(&root, &["monte-carlo", "--runs", "1", "--laws", "corrected", "--quiet", "--out", "mc"]);
    assert!(ok, "{err}");
    let mc = root.join("mc");
    for f in [
        "fig5_minsnap_phi.svg",
        "fig6_minsnap_paths.svg",
        "runs_minsnap_corrected.csv",
        "runs_minsnap_corrected-ff.csv",
        "runs_minsnap_se3.csv",
        "runs_minsnap_se3-ff.csv",
    ] {
        assert!(mc.join(f).exists(), "{f}");
    }
    let md = std::fs::read_to_string(mc.join("README.md")).unwrap();
    assert!(md.contains("## The min-snap mission"), "{md}");
    for svg in ["fig5_minsnap_phi.svg", "fig6_minsnap_paths.svg"] {
        let s = std::fs::read_to_string(mc.join(svg)).unwrap();
        assert!(s.contains("corrected law + ff") && s.contains("se3 law"), "{svg} has a legend of every curve");
    }
    // The ratio the report states at 2 m/s is the one of the runs it wrote.
    let with = csv_peak(&mc.join("runs_minsnap_corrected-ff.csv"), "2");
    let without = csv_peak(&mc.join("runs_minsnap_corrected.csv"), "2");
    let row = md.lines().find(|l| l.starts_with("| corrected | ") && l.matches(", ").count() >= 4).expect("ratio row");
    let stated: f64 = row.split('|').nth(2).unwrap().split(',').nth(2).unwrap().trim().parse().unwrap();
    assert!((stated - with / without).abs() <= 0.006, "stated {stated}, runs give {with} / {without}");
    assert!(with < without, "the feed-forward lowers the peak Phi at 2 m/s: {with} against {without}");
    std::fs::remove_dir_all(&root).ok();
}

#[test]
fn the_comparison_says_which_reference_and_feed_forward_its_rows_fly() {
    let dir = temp("cmp");
    let out = dir.join("cmp");
    let (ok, _, err) = quadstep(&[
        "report",
        "comparison",
        "--reference",
        "minsnap",
        "--feed-forward",
        "--laws",
        "corrected",
        "--hand",
        "corrected",
        "--tau-m",
        "0.02",
        "--trials",
        "1",
        "--budget",
        "2",
        "--samples",
        "2",
        "--sweep-tau-m",
        "0.02",
        "--sweep-runs",
        "1",
        "--runs",
        "1",
        "--timing-steps",
        "100",
        "--boxes",
        "100,100,100",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let md = std::fs::read_to_string(out.join("README.md")).unwrap();
    let line = md.lines().find(|l| l.starts_with("- Every law flies")).expect("the rows' reference line");
    assert!(
        line.contains("on the minsnap reference")
            && line.contains("with attitude feed-forward: corrected (tuned), corrected (hand)"),
        "{line}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// Counts the runs a campaign flies.
struct Count(std::sync::atomic::AtomicU64);

impl quadstep::study::Progress for Count {
    fn stage(&self, _: &str, _: u64) {}
    fn step(&self) {
        self.0.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    }
}

#[test]
fn a_mission_the_min_snap_planner_cannot_fly_is_refused_before_the_first_run() {
    // Valid for the paper's linear reference; the min-snap planner drops a waypoint 5 cm from the last.
    let text = quadstep::params::PAPER_TOML.replacen("[8.0, 8.0, 0.0]]", "[8.0, 8.0, 0.0], [8.0, 8.0, 0.05]]", 1);
    assert_ne!(text, quadstep::params::PAPER_TOML);
    let sc = Scenario::from_toml_str(&text, "slow.toml").unwrap();
    let count = Count(0.into());
    let laws = [LawKind::Paper, LawKind::Corrected];
    let e = quadstep::study::paper::campaign(&sc, &laws, None, &count).unwrap_err().to_string();
    assert!(e.contains("min-snap section") && e.contains("mission.waypoints[5]"), "{e}");
    assert_eq!(count.0.into_inner(), 0, "refused before the first run");
    // And from the command line, with nothing written.
    let dir = temp("refuse");
    let config = dir.join("slow.toml");
    std::fs::write(&config, &text).unwrap();
    let (ok, _, err) =
        quadstep_in(&dir, &["monte-carlo", "--config", config.to_str().unwrap(), "--quiet", "--out", "mc"]);
    assert!(!ok && err.contains("min-snap section") && !err.contains("panicked"), "{err}");
    assert!(!dir.join("mc").join("README.md").exists(), "nothing written");
    std::fs::remove_dir_all(&dir).ok();
}
