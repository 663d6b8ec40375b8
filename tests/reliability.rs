//! Reliability, one test per class of failure a hostile user found: reports
//! replaced whole or not at all, destinations checked before the work,
//! finite values that would make unbounded work refused with their limit,
//! no panic on large demands, shard files validated field by field, output
//! errors reported, errors printed once and readably.

use std::path::{Path, PathBuf};
use std::process::Command;

use quadstep::allocation::{AllocationError, Allocator, AllocatorKind, Wrench};
use quadstep::control::LawKind;
use quadstep::output::{OutputError, ReportDir};
use quadstep::params::{Override, PAPER_TOML, Scenario};
use quadstep::report::ReportFile;
use quadstep::study::{MergeError, Shard, StudyResult, monte_carlo};

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("quadstep-rel-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn quadstep(dir: &Path, args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_quadstep")).args(args).current_dir(dir).output().expect("run quadstep");
    (out.status.success(), String::from_utf8_lossy(&out.stdout).into(), String::from_utf8_lossy(&out.stderr).into())
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

// 1. Reports are replaced as a whole or not at all.

#[test]
fn a_report_directory_is_replaced_whole_or_not_at_all() {
    let root = temp("atomic");
    let out = root.join("report");
    let old = [ReportFile::text("README.md", "old"), ReportFile::text("runs_paper.csv", "old")];
    ReportDir::prepare(&out, &[]).unwrap().commit(&old).unwrap();
    assert_eq!(names(&out), [".quadstep-report", "README.md", "runs_paper.csv"]);
    // A run that fails after preparing (dropped without a commit) leaves the old report intact.
    drop(ReportDir::prepare(&out, &[]).unwrap());
    assert_eq!(std::fs::read_to_string(out.join("README.md")).unwrap(), "old");
    // A second writer is refused while the first holds the destination.
    let first = ReportDir::prepare(&out, &[]).unwrap();
    match ReportDir::prepare(&out, &[]) {
        Err(OutputError::Locked { lock, .. }) => assert!(lock.ends_with(".report.lock"), "{}", lock.display()),
        other => panic!("expected a refusal, got {other:?}"),
    }
    // The new report replaces everything: no stale file of another law survives.
    first.commit(&[ReportFile::text("README.md", "new"), ReportFile::text("runs_corrected.csv", "new")]).unwrap();
    assert_eq!(names(&out), [".quadstep-report", "README.md", "runs_corrected.csv"]);
    // Nothing of the machinery is left beside it but the (unlocked) lock file.
    assert_eq!(names(&root), [".report.lock", "report"]);
    // The lock is the kernel's: a lock file left by a process that is gone does not block.
    ReportDir::prepare(&out, &[]).unwrap().commit(&old).unwrap();
    // A directory that is not a report is never replaced (or deleted) by one.
    let precious = root.join("precious");
    std::fs::create_dir_all(&precious).unwrap();
    std::fs::write(precious.join("thesis.tex"), "years of work").unwrap();
    match ReportDir::prepare(&precious, &[]) {
        Err(OutputError::NotAReport(p)) => assert_eq!(p, precious),
        other => panic!("expected a refusal, got {other:?}"),
    }
    assert_eq!(std::fs::read_to_string(precious.join("thesis.tex")).unwrap(), "years of work");
    // `dir/.` names dir.
    let dotted = out.join(".");
    ReportDir::prepare(&dotted, &[]).unwrap().commit(&old).unwrap();
    assert_eq!(names(&out), [".quadstep-report", "README.md", "runs_paper.csv"]);
    std::fs::remove_dir_all(&root).ok();
}

#[test]
fn out_can_never_wipe_an_unrelated_directory() {
    let root = temp("wipe");
    std::fs::write(root.join("notes.txt"), "keep").unwrap();
    let (ok, _, err) = quadstep(&root, &["gain-region", "--out", "."]);
    assert!(!ok, "--out . must be refused");
    let (ok, _, err2) = quadstep(&root.join(".."), &["monte-carlo", "--runs", "1", "--out", root.to_str().unwrap()]);
    assert!(!ok && err2.contains("not a quadstep report"), "{err2}");
    assert_eq!(std::fs::read_to_string(root.join("notes.txt")).unwrap(), "keep", "{err}");
    // Shards default to their own directory, never the report's.
    let (ok, out, err) = quadstep(&root, &["monte-carlo", "--runs", "1", "--shard", "1/2", "--quiet"]);
    assert!(ok, "{err}");
    assert!(root.join("shards/shard-1-of-2-paper.json").exists(), "{out}");
    let (ok, _, err) = quadstep(&root, &["monte-carlo", "--runs", "1", "--shard", "4/7", "--quiet"]);
    assert!(!ok && err.contains("at most 3 shards"), "{err}");
    std::fs::remove_dir_all(&root).ok();
}

#[test]
fn a_one_law_run_leaves_no_stale_files_of_another_law() {
    let root = temp("stale");
    let out = root.join("mc");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join(quadstep::output::MARKER), "").unwrap();
    std::fs::write(out.join("runs_paper.csv"), "from an older run").unwrap();
    let (ok, _, err) =
        quadstep(&root, &["monte-carlo", "--runs", "1", "--laws", "corrected", "--quiet", "--out", "mc"]);
    assert!(ok, "{err}");
    assert!(!out.join("runs_paper.csv").exists(), "{:?}", names(&out));
    assert!(out.join("runs_corrected.csv").exists() && out.join("README.md").exists());
    std::fs::remove_dir_all(&root).ok();
}

// 2. The destination is checked before the first run.

#[test]
fn bad_destinations_are_refused_before_any_work() {
    let root = temp("dest");
    let config = root.join("my.toml");
    std::fs::write(&config, PAPER_TOML).unwrap();
    let c = config.to_str().unwrap();
    // 300,000 runs would take minutes: each refusal here comes back at once
    // because the destination is checked before the first run (and the error
    // is the destination's, not one from after a study).
    let big = ["monte-carlo", "--runs", "100000", "--quiet", "--config", c, "--out"];
    let refused = |out: &str, expect: &str| {
        let mut args = big.to_vec();
        args.push(out);
        let (ok, _, err) = quadstep(&root, &args);
        assert!(!ok, "--out {out} must be refused");
        assert!(err.contains(expect), "--out {out}: {err}");
    };
    refused(c, "would overwrite the input");
    refused(root.to_str().unwrap(), "would overwrite the input"); // the config lies inside it
    std::fs::write(root.join("afile"), "x").unwrap();
    refused("afile", "is not a directory");
    std::os::unix::fs::symlink(root.join("elsewhere"), root.join("link")).unwrap();
    refused("link", "symbolic link");
    // A trace cannot overwrite the scenario it flies, nor go through a planted link.
    let (ok, _, err) = quadstep(&root, &["simulate", "--config", c, "--out", c]);
    assert!(!ok && err.contains("would overwrite the input"), "{err}");
    let (ok, _, err) = quadstep(&root, &["simulate", "--out", "link"]);
    assert!(!ok && err.contains("symbolic link"), "{err}");
    assert_eq!(std::fs::read_to_string(&config).unwrap(), PAPER_TOML);
    // merge cannot write its report over the shards it reads.
    let shards = root.join("shards");
    let (ok, _, err) = quadstep(&root, &["monte-carlo", "--runs", "1", "--shard", "1/1", "--quiet", "--out", "shards"]);
    assert!(ok, "{err}");
    let shard = shards.join("shard-1-of-1-paper.json");
    let (ok, _, err) = quadstep(&root, &["merge", shard.to_str().unwrap(), "--out", "shards"]);
    assert!(!ok && err.contains("would overwrite the input"), "{err}");
    assert!(shard.exists());
    std::fs::remove_dir_all(&root).ok();
}

// 3. Finite values that would make unbounded work are refused with the limit.

#[test]
fn unbounded_work_is_refused_with_the_limit() {
    let sc = Scenario::paper();
    let refused = |what: &str, edit: &dyn Fn(&mut quadstep::params::ScenarioFile), expect: &[&str]| {
        let e = sc.edit(what, |f| edit(f)).expect_err(what).to_string();
        for x in expect {
            assert!(e.contains(x), "{what}: {e:?} should mention {x:?}");
        }
    };
    refused("settle", &|f| f.simulation.settle_time = 1e9, &["simulation.settle_time", "3600"]);
    refused("slow", &|f| f.mission.speeds = vec![1e-7], &["mission.speeds[0]", "10000000 control steps"]);
    refused("far", &|f| f.mission.waypoints[4] = [1e6, 0.0, 0.0], &["mission.waypoints[4]", "max_position"]);
    refused("f_max", &|f| f.position_control.f_max = 1000.0, &["position_control.f_max", "at most the thrust"]);
    refused("psi", &|f| f.position_control.psi_deg = 1e300, &["position_control.psi_deg = 1e300", "720"]);
    refused("gain", &|f| f.attitude_control.k5 = 1e200, &["attitude_control.k5 = 1e200", "1e6"]);
    refused("bins", &|f| f.mission.speeds = vec![0.001], &["mission.speeds[0]"]);
    refused("runs", &|f| f.monte_carlo.runs = 9_000_000, &["monte_carlo.runs", "10000000 runs in all"]);
    refused(
        "horizon",
        &|f| {
            (f.simulation.control_rate_hz, f.simulation.plant_rate_hz) = (100_000.0, 100_000.0);
            f.gain_region.as_mut().unwrap().horizon = 600.0;
        },
        &["gain_region.horizon", "10000000 control steps"],
    );
    let e = sc.path(1e-9).expect_err("a tiny --speed").to_string();
    assert!(e.contains("speed") && e.contains("control steps"), "{e}");
    let (ok, _, err) = quadstep(&std::env::temp_dir(), &["monte-carlo", "--threads", "100000", "--runs", "1"]);
    assert!(!ok && err.contains("--threads = 100000") && err.contains("256"), "{err}");
}

// 4. No panic on input: large demands, hand-built parts.

#[test]
fn large_demands_are_refused_or_allocated_never_a_panic() {
    let sc = Scenario::paper();
    let (v, a) = (sc.vehicle(), sc.allocation());
    for kind in AllocatorKind::ALL {
        let mut alloc =
            Allocator::new(kind, &v.geometry, a.weights, a.regularization, v.speed_min, v.speed_max).unwrap();
        for t in [1e3, 1e5, 1e7, 1e20, 1e300, -1e300] {
            match alloc.allocate(&Wrench::new(12.0, t, -t, t)) {
                Ok(r) => {
                    assert!(r.speeds.iter().all(|&w| w >= v.speed_min && w <= v.speed_max), "{kind:?} {t}");
                    // Saturated roll torque keeps the demanded sign (not zero, as px4 gave past 1e20).
                    assert!(r.wrench[1].signum() == t.signum() && r.wrench[1].abs() > 0.1, "{kind:?} {t}: {r:?}");
                }
                Err(AllocationError::DemandTooLarge { axis, .. }) => assert_eq!(axis, "tau_x", "{kind:?} {t}"),
                Err(e) => panic!("{kind:?} {t}: {e}"),
            }
        }
    }
}

#[test]
fn hand_built_parts_are_refused_not_panicked_on() {
    let sc = Scenario::paper();
    let mut v = sc.vehicle().clone();
    (v.speed_min, v.speed_max) = (800.0, 100.0);
    let b = quadstep::sim::RunBuilder::new(v, sc.attitude_law(), sc.position_controller(), sc.path(1.0).unwrap());
    let e = b.build().err().expect("min > max refused").to_string();
    assert!(e.contains("speed_max"), "{e}");
    let mut p = *sc.position();
    (p.f_min, p.f_max) = (20.0, 2.0);
    let c = quadstep::control::position_control(
        &p,
        1.2,
        9.81,
        &Default::default(),
        &Default::default(),
        &Default::default(),
    );
    assert!(c.f.is_finite());
    let empty = quadstep::report::monte_carlo::render(&sc, &[], "quadstep");
    assert!(empty.is_err());
}

// 5. Shard files are untrusted input.

fn shard(sc: &Scenario, i: usize, n: usize) -> StudyResult {
    monte_carlo(sc, Shard::parse(&format!("{i}/{n}")).unwrap(), &|| {}).unwrap()
}

#[test]
fn damaged_or_edited_shards_are_refused_by_field() {
    let sc = Scenario::paper().with(&[Override::Runs(2), Override::Law(LawKind::Corrected)]).unwrap();
    let good = shard(&sc, 1, 2);
    good.check_shard(&sc).unwrap();
    let refused = |what: &str, edit: &dyn Fn(&mut StudyResult), field: &str| {
        let mut r = good.clone();
        edit(&mut r);
        match r.check_shard(&sc) {
            Err(MergeError::Invalid { field: f, .. }) => assert!(f.starts_with(field), "{what}: field {f}"),
            other => panic!("{what}: expected a refusal of {field}, got {other:?}"),
        }
    };
    refused("a run's seed", &|r| r.runs[0].seed ^= 1, "runs[0].seed");
    refused(
        "a missing run",
        &|r| {
            let _ = r.runs.pop();
        },
        "runs",
    );
    refused("a run of another shard", &|r| r.runs[0].run = 1, "runs[0]");
    refused(
        "a truncated bin list",
        &|r| {
            let _ = r.bins[1].pop();
        },
        "bins[1]",
    );
    refused("an inflated count", &|r| r.bins[0][3].phi_deg.n += 1_000_000, "bins[0][3]");
    refused("a speed index past the speeds", &|r| r.runs[0].speed_index = 99, "runs[0]");
    refused("a shard index past the count", &|r| r.shards = vec![7], "shards");
    refused("a zero shard count", &|r| r.shard_count = 0, "shard_count");
    refused("the steps", &|r| r.steps += 1, "steps");
    refused("another speed list", &|r| r.speeds[0] = 0.7, "speeds");
    refused("a NaN figure", &|r| r.runs[0].peak_phi_deg = f64::NAN, "runs[0]");
    // Complete and valid: merges to the unsharded study, in any order.
    let parts = vec![shard(&sc, 2, 2), good.clone()];
    let whole = monte_carlo(&sc, Shard::ALL, &|| {}).unwrap();
    assert!(StudyResult::merge_studies(parts).unwrap()[0].same_statistics(&whole));
}

#[test]
fn merge_reads_shards_as_untrusted_files() {
    let root = temp("merge");
    let (ok, _, err) = quadstep(&root, &["monte-carlo", "--runs", "1", "--shard", "1/2", "--quiet", "--out", "s"]);
    assert!(ok, "{err}");
    let (ok, _, err) = quadstep(&root, &["monte-carlo", "--runs", "1", "--shard", "2/2", "--quiet", "--out", "s"]);
    assert!(ok, "{err}");
    let f = root.join("s/shard-1-of-2-paper.json");
    // Edit the first run's seed in the text (the file's i128 sums do not survive a serde_json::Value).
    let text = std::fs::read_to_string(&f).unwrap();
    let at = text.find("\"runs\":[").unwrap();
    let seed = at + text[at..].find("\"seed\":").unwrap() + "\"seed\":".len();
    let end = seed + text[seed..].find(',').unwrap();
    std::fs::write(&f, format!("{}12345{}", &text[..seed], &text[end..])).unwrap();
    let (ok, _, err) =
        quadstep(&root, &["merge", "s/shard-1-of-2-paper.json", "s/shard-2-of-2-paper.json", "--out", "r"]);
    assert!(!ok && err.contains("runs[0].seed") && err.contains("shard-1-of-2-paper.json"), "{err}");
    assert!(!root.join("r").exists(), "no report from a damaged shard");
    std::fs::remove_dir_all(&root).ok();
}

// 6. Lost output on stdout; command text cannot break out of its code block.

#[test]
fn a_failed_write_to_stdout_is_an_error() {
    let full = std::fs::OpenOptions::new().write(true).open("/dev/full").expect("/dev/full");
    let out = Command::new(env!("CARGO_BIN_EXE_quadstep"))
        .args(["allocate", "--thrust", "12", "--torque", "0,0,0", "--json"])
        .stdout(full)
        .output()
        .unwrap();
    assert!(!out.status.success(), "exit 0 with its output lost");
    assert!(String::from_utf8_lossy(&out.stderr).contains("writing to standard output"));
}

#[test]
fn command_text_stays_inside_its_code_block() {
    let root = temp("fence");
    let evil = root.join("x```\n# injected heading\n```");
    let (ok, _, err) = quadstep(&root, &["report", "allocation", "--out", evil.to_str().unwrap()]);
    assert!(ok, "{err}");
    let md = std::fs::read_to_string(evil.join("allocation.md")).unwrap();
    // The block opens with a fence longer than the backtick run inside, and
    // closes only after the injected text: the heading stays code.
    let open = md.find("````sh\n").expect("a longer fence");
    let inside = &md[open + 7..];
    let close = inside.find("\n````").expect("closed");
    assert!(inside[..close].contains("# injected heading"), "{md}");
    std::fs::remove_dir_all(&root).ok();
}

// 7. Errors print their cause once and numbers readably; no -0 rpm.

#[test]
fn errors_read_well() {
    let (ok, _, err) = quadstep(&std::env::temp_dir(), &["simulate", "--config", "/nonexistent/q.toml"]);
    assert!(!ok);
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
    let (_, out, err) = quadstep(&std::env::temp_dir(), &["allocate", "--thrust", "0", "--torque", "0,0,0"]);
    assert!(!out.contains("-0.0"), "{out}{err}");
    let e = Scenario::paper().with(&[Override::PsiDeg(1e300)]).unwrap_err().to_string();
    assert!(e.contains("1e300") && e.len() < 300, "{e}");
}
