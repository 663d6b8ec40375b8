//! The command line: results on good input, a clear error and a non-zero
//! exit on bad input, never a panic.

use std::process::Command;

fn quadstep(args: &[&str]) -> (bool, String, String) {
    quadstep_in(std::path::Path::new(env!("CARGO_MANIFEST_DIR")), args)
}

fn quadstep_in(dir: &std::path::Path, args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_quadstep")).args(args).current_dir(dir).output().expect("run quadstep");
    (out.status.success(), String::from_utf8_lossy(&out.stdout).into(), String::from_utf8_lossy(&out.stderr).into())
}

fn fails_with(args: &[&str], expect: &str) {
    let (ok, _, err) = quadstep(args);
    assert!(!ok, "{args:?} should fail");
    assert!(err.contains(expect), "{args:?}: stderr {err:?} should contain {expect:?}");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
}

#[test]
fn allocate_prints_speeds_and_status() {
    let (ok, out, err) = quadstep(&["allocate", "--thrust", "12", "--torque", "0.1,0,0.02"]);
    assert!(ok, "{err}");
    assert!(out.contains("status    exact"), "{out}");
    let (ok, out, _) = quadstep(&["allocate", "--thrust", "40", "--torque", "0,0,3", "--json"]);
    assert!(ok);
    let v: serde_json::Value = serde_json::from_str(&out).expect("valid JSON");
    assert_eq!(v["status"]["status"], "saturated");
    assert_eq!(v["rotor_speed_rpm"].as_array().unwrap().len(), 4);
    for s in v["rotor_speed_rpm"].as_array().unwrap() {
        assert!(s.as_f64().unwrap() <= 7000.0 + 1e-9);
    }
}

#[test]
fn allocate_refuses_bad_demands() {
    fails_with(&["allocate", "--thrust", "NaN", "--torque", "0,0,0"], "thrust");
    fails_with(&["allocate", "--thrust", "-3", "--torque", "0,0,0"], ">= 0");
    fails_with(&["allocate", "--thrust", "10", "--torque", "0,0"], "three comma-separated");
    fails_with(&["allocate", "--thrust", "10", "--torque", "0,inf,0"], "tau_y");
    fails_with(
        &["allocate", "--thrust", "10", "--torque", "0,0,0", "--allocator", "magic"],
        "possible values: exact, clarabel, exact-wls, clarabel-wls, clip, px4",
    );
}

#[test]
fn bad_configuration_is_reported_with_field_and_range() {
    let dir = std::env::temp_dir().join(format!("quadstep-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    let text = quadstep::params::PAPER_TOML.replace("k5 = 12.0", "k5 = -1.0");
    std::fs::write(&bad, text).unwrap();
    fails_with(&["simulate", "--config", bad.to_str().unwrap()], "attitude_control.k5 = -1");
    let weights = dir.join("weights.toml");
    std::fs::write(&weights, quadstep::params::PAPER_TOML.replace("weight_roll = 100.0", "weight_roll = 0.0")).unwrap();
    fails_with(
        &["allocate", "--config", weights.to_str().unwrap(), "--thrust", "10", "--torque", "0,0,0"],
        "weight_roll",
    );
    // A degenerate custom geometry: four rotors on one line.
    let line = dir.join("line.toml");
    let rotors: String = [0.3, 0.1, -0.1, -0.3]
        .iter()
        .enumerate()
        .map(|(i, x)| {
            format!(
                "[[vehicle.rotor]]\nposition = [{x}, 0.0, 0.0]\nspin = \"{}\"\n",
                if i % 2 == 0 { "cw" } else { "ccw" }
            )
        })
        .collect();
    let text = quadstep::params::PAPER_TOML.replacen("layout = \"plus\"", "layout = \"custom\"", 1).replacen(
        "[vehicle.inertia]",
        &format!("{rotors}\n[vehicle.inertia]"),
        1,
    );
    std::fs::write(&line, text).unwrap();
    fails_with(&["allocate", "--config", line.to_str().unwrap(), "--thrust", "10", "--torque", "0,0,0"], "degenerate");
    fails_with(&["simulate", "--config", "/nonexistent.toml"], "/nonexistent.toml");
    fails_with(&["simulate", "--speed", "-1"], "--speed");
    fails_with(&["simulate", "--law", "fancy"], "possible values: paper, corrected");
    fails_with(&["monte-carlo", "--shard", "5/4"], "1 <= i <= N");
    fails_with(&["monte-carlo", "--runs", "0", "--out", dir.to_str().unwrap()], "monte_carlo.runs");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn simulate_writes_a_csv_and_a_summary() {
    let dir = std::env::temp_dir().join(format!("quadstep-sim-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("run.csv");
    let (ok, out, err) =
        quadstep(&["simulate", "--speed", "2", "--seed", "7", "--law", "corrected", "--out", csv.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(out.contains("peak Phi") && out.contains("final distance to P5") && out.contains("wall time"), "{out}");
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    assert!(header.starts_with("t,rx,ry,rz"));
    let cols = header.split(',').count();
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 21000, "one row per 1 kHz control step over 16 s + 5 s settle");
    assert!(rows.iter().all(|r| r.split(',').count() == cols));
    std::fs::remove_dir_all(&dir).ok();
}

/// The paper scenario is built in: every command works from a directory
/// without configs/, and `quadstep config` prints (or writes) exactly
/// configs/paper.toml, refusing to overwrite a file.
#[test]
fn works_anywhere_with_the_built_in_scenario() {
    let dir = std::env::temp_dir().join(format!("quadstep-anywhere-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (ok, out, err) = quadstep_in(&dir, &["simulate", "--speed", "2", "--ideal"]);
    assert!(ok, "{err}");
    assert!(out.contains("peak Phi"), "{out}");
    let (ok, out, err) = quadstep_in(&dir, &["allocate", "--thrust", "12", "--torque", "0,0,0"]);
    assert!(ok && out.contains("status    exact"), "{err}");
    let (ok, printed, err) = quadstep_in(&dir, &["config"]);
    assert!(ok, "{err}");
    let file = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/paper.toml")).unwrap();
    assert_eq!(printed, file, "quadstep config prints configs/paper.toml verbatim");
    let copy = dir.join("mine.toml");
    let (ok, _, err) = quadstep_in(&dir, &["config", "--out", copy.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert_eq!(std::fs::read_to_string(&copy).unwrap(), file);
    fails_with(&["config", "--out", copy.to_str().unwrap()], "not overwritten");
    // The copy is a valid starting point.
    let (ok, _, err) = quadstep_in(&dir, &["simulate", "--config", copy.to_str().unwrap(), "--speed", "2", "--ideal"]);
    assert!(ok, "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn report_allocation_is_a_subcommand_and_a_one_of_one_shard_is_a_shard() {
    let dir = std::env::temp_dir().join(format!("quadstep-sub-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (ok, _, err) = quadstep(&["report", "allocation", "--out", dir.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(dir.join("allocation.md").exists() && dir.join("allocation_errors.svg").exists());
    fails_with(&["report", "nothing"], "unrecognized subcommand");
    let shards = dir.join("shards");
    let (ok, out, err) = quadstep(&[
        "monte-carlo",
        "--runs",
        "1",
        "--laws",
        "corrected,corrected",
        "--shard",
        "1/1",
        "--quiet",
        "--out",
        shards.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert_eq!(out.matches("shard result").count(), 1, "a law given twice runs once: {out}");
    assert!(shards.join("shard-1-of-1-corrected.json").exists(), "{out}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn tune_writes_a_marked_scenario_file_and_refuses_bad_options() {
    let dir = std::env::temp_dir().join(format!("quadstep-tune-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("tuned.toml");
    let spec = concat!(env!("CARGO_MANIFEST_DIR"), "/specs/paper.toml");
    let (ok, stdout, err) = quadstep(&[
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
        "3",
        "--held-out-cmaes",
        "0",
        "--horizon",
        "4",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(stdout.contains("tuned:") && stdout.contains("held out"), "{stdout}");
    let text = std::fs::read_to_string(&out).unwrap();
    assert_eq!(text.lines().filter(|l| l.contains("[tuned]")).count(), 3, "law, k5, k6:\n{text}");
    // The provenance is the whole command line, so the file can be made again.
    let note = text.lines().find(|l| l.contains("k5 = ") && l.contains("[tuned]")).unwrap();
    for part in ["--spec", "--gains k5,k6", "--budget 4", "--scenarios 1", "--held-out 3", "--horizon 4", "--out"] {
        assert!(note.contains(part), "the [tuned] note gives {part}: {note}");
    }
    std::fs::remove_dir_all(&dir).ok();
    fails_with(&["tune", "--spec", spec, "--range", "k5=5:1"], "0 < lo <= hi");
    fails_with(&["tune", "--spec", spec, "--range", "k9=1:2"], "unknown gain \"k9\"");
    fails_with(&["tune", "--spec", spec, "--range", "k5"], "expected NAME=LO:HI");
    fails_with(&["tune", "--spec", spec, "--gains", "k7"], "not a gain of the corrected law");
    fails_with(&["tune", "--spec", spec, "--gains", "k5", "--range", "k6=1:2"], "not among the gains tuned");
    fails_with(&["tune", "--spec", spec, "--budget", "0"], "budget 0");
    fails_with(&["tune", "--spec", spec, "--tau-m", "-1"], "--tau-m -1");
    fails_with(&["tune", "--spec", spec, "--tau-m-uncertainty", "5"], "tau_m uncertainty 5");
    fails_with(&["tune", "--spec", spec, "--min-phase-margin", "200"], "phase margin 200");
    fails_with(&["tune", "--spec", spec, "--out", spec], "would overwrite the input");
}

#[test]
fn roa_certifies_checks_and_refuses() {
    let dir = std::env::temp_dir().join(format!("quadstep-roa-{}", std::process::id()));
    let d = dir.to_str().unwrap();
    let (ok, out, err) = quadstep(&["roa", "--boxes", "20000", "--sat-boxes", "20000", "--out", d]);
    assert!(ok, "{err}");
    assert!(out.contains("c*_free = ") && out.contains("c*_sat = "), "{out}");
    let free = dir.join("certificate-free.json");
    let (ok, out, err) = quadstep(&["roa", "--check", free.to_str().unwrap()]);
    assert!(ok && out.contains("holds"), "{out}{err}");
    let (ok, out, err) = quadstep(&["roa", "--check", dir.join("certificate-sat.json").to_str().unwrap()]);
    assert!(ok && out.contains("holds"), "{out}{err}");
    // A raised level is refused, with the leaf that fails.
    let text = std::fs::read_to_string(&free).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["level"] = serde_json::json!(v["level"].as_f64().unwrap() * 2.0);
    let bad = dir.join("bad.json");
    std::fs::write(&bad, v.to_string()).unwrap();
    fails_with(&["roa", "--check", bad.to_str().unwrap()], "certificate refused");
    std::fs::write(&bad, "{\"kind\": \"x\"}").unwrap();
    fails_with(&["roa", "--check", bad.to_str().unwrap()], "is not a certificate");
    // A certificate of an earlier format is named as such, not taken for a forgery.
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["kind"] = serde_json::json!("quadstep roa c_free v1");
    std::fs::write(&bad, v.to_string()).unwrap();
    fails_with(&["roa", "--check", bad.to_str().unwrap()], "written by an earlier build of quadstep");
    std::fs::write(&bad, "not json").unwrap();
    fails_with(&["roa", "--check", bad.to_str().unwrap()], "not a JSON certificate");
    // A rate lead is stated in both certificates, which check as written; out of range or for the lag-aware law it is refused.
    let led = dir.join("led");
    let (ok, out, err) =
        quadstep(&["roa", "--boxes", "20000", "--sat-boxes", "20000", "--z-lead", "3", "--out", led.to_str().unwrap()]);
    assert!(ok, "{out}{err}");
    for name in ["certificate-free.json", "certificate-sat.json"] {
        let f = led.join(name);
        assert!(std::fs::read_to_string(&f).unwrap().contains("\"z_lead\":3"), "{name} states its lead");
        let (ok, out, err) = quadstep(&["roa", "--check", f.to_str().unwrap()]);
        assert!(ok && out.contains("holds"), "{out}{err}");
    }
    fails_with(&["roa", "--z-lead", "17", "--out", d], "--z-lead 17 is not allowed: 0 to 16");
    fails_with(&["roa", "--law", "lag-aware", "--z-lead", "1", "--out", d], "leave it out with --law lag-aware");
    // The lag-aware law's level, and its check.
    fails_with(&["roa", "--law", "lag-aware", "--boxes", "500", "--out", d], "give a larger budget");
    fails_with(&["roa", "--law", "lag-aware", "--beta", "0", "--out", d], "--beta 0 is not allowed");
    let (ok, out, err) =
        quadstep(&["roa", "--law", "lag-aware", "--boxes", "20000", "--sat-boxes", "60000", "--out", d]);
    assert!(ok && out.contains("c*_lag = ") && out.contains("c*_sat = "), "{out}{err}");
    let (ok, out, err) = quadstep(&["roa", "--check", dir.join("certificate-lag.json").to_str().unwrap()]);
    assert!(
        ok && out.contains("holds for the lag-aware law at k5 = 12") && out.contains("every state with V3 <"),
        "{out}{err}"
    );
    let (ok, out, err) = quadstep(&["roa", "--check", dir.join("certificate-lag-sat.json").to_str().unwrap()]);
    assert!(ok && out.contains("beta = 1") && out.contains("V4_dot < 0 with the delivered rates"), "{out}{err}");
    // A saturated search that fails on its budget keeps the c*_lag certificate already proved.
    let kept = dir.join("kept");
    let k = kept.to_str().unwrap();
    fails_with(&["roa", "--law", "lag-aware", "--boxes", "20000", "--sat-boxes", "20000", "--out", k], "larger budget");
    assert!(!kept.join("certificate-lag-sat.json").exists(), "no c*_sat certificate was proved");
    let (ok, out, err) = quadstep(&["roa", "--check", kept.join("certificate-lag.json").to_str().unwrap()]);
    assert!(ok && out.contains("every state with V3 <"), "{out}{err}");
    std::fs::remove_dir_all(&dir).ok();
    fails_with(&["roa", "--thrust", "5"], "expected LO:HI");
    fails_with(&["roa", "--thrust", "9:3"], "0 <= LO <= HI");
    fails_with(&["roa", "--gap", "2"], "--gap 2");
    fails_with(&["roa", "--boxes", "0"], "box budget of 0");
}

/// `quadstep roa --envelope` certifies, in one run or as a job array's shards
/// joined by `--merge`, and `--check` re-checks the file whole or one part
/// at a time (`--shard i/N`): the parts' leaves add up to the whole check's.
#[test]
fn roa_envelope_certifies_shards_and_checks_in_parts() {
    let dir = std::env::temp_dir().join(format!("quadstep-roa-envelope-{}", std::process::id()));
    let d = dir.to_str().unwrap();
    let (ok, out, err) = quadstep(&["roa", "--envelope", "2:0.06", "--out", d]);
    assert!(ok && out.contains("envelope 2 deg, 0.06 rad/s certified"), "{out}{err}");
    let whole = dir.join("envelope.json");
    let w = whole.to_str().unwrap();
    let (ok, out, err) = quadstep(&["roa", "--check", w]);
    assert!(ok && out.contains("holds: every state with an attitude error of at most 2 deg"), "{out}{err}");
    // "level set leaves: A attainable, D decreasing, L at level": the leaves a check proved.
    let leaves = |out: &str| -> [u64; 3] {
        let tail = out.split("level set leaves: ").nth(1).expect("the leaves are printed");
        let n: Vec<u64> =
            tail.split(',').take(3).map(|t| t.split_whitespace().next().unwrap().parse().unwrap()).collect();
        [n[0], n[1], n[2]]
    };
    let all = leaves(&out);
    let mut sum = [0u64; 3];
    for part in ["1/3", "2/3", "3/3"] {
        let (ok, out, err) = quadstep(&["roa", "--check", w, "--shard", part]);
        assert!(
            ok && out.contains(&format!("part {part} proved")) && out.contains("holds once all 3 parts"),
            "{out}{err}"
        );
        assert!(!out.contains("holds: "), "a part is not the claim: {out}");
        for (s, x) in sum.iter_mut().zip(leaves(&out)) {
            *s += x;
        }
    }
    // Each leaf lies in one subtree, so the parts' leaves are the whole check's.
    assert!(sum == all && sum[1] > 0, "parts {sum:?} against the whole {all:?}");
    fails_with(&["roa", "--check", w, "--shard", "1/65"], "at most 64 shards");
    fails_with(&["roa", "--check", w, "--shard", "4/3"], "--shard");
    fails_with(&["roa", "--shard", "1/2"], "give one of them");
    // A job array of two tasks, joined into one certificate.
    for s in ["1/2", "2/2"] {
        let (ok, out, err) = quadstep(&["roa", "--envelope", "2:0.06", "--shard", s, "--out", d]);
        assert!(ok && out.contains("envelope-shard-"), "{out}{err}");
    }
    let joined = dir.join("joined");
    let (ok, out, err) = quadstep(&[
        "roa",
        "--merge",
        dir.join("envelope-shard-1-of-2.json").to_str().unwrap(),
        dir.join("envelope-shard-2-of-2.json").to_str().unwrap(),
        "--out",
        joined.to_str().unwrap(),
    ]);
    assert!(ok && out.contains("2 shards joined and re-checked"), "{out}{err}");
    assert_eq!(
        std::fs::read(joined.join("envelope.json")).unwrap(),
        std::fs::read(&whole).unwrap(),
        "the joined shards are the one run's certificate, byte for byte"
    );
    std::fs::remove_dir_all(&dir).ok();
}
