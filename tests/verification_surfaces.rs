//! The verification surfaces as a hostile user tries them (issue 27), one
//! test per class: a merged claim cannot be forged, no input makes a command
//! panic or abort, no output overwrites an input, every value and destination
//! is checked before the first simulation, nothing is silently read as
//! something else, and messages say what was wrong and what is allowed.
//! Each listed reproduction is here, and the cases of the same class found
//! beside it.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("quadstep-surf-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn quadstep(dir: &Path, args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_quadstep")).args(args).current_dir(dir).output().expect("run quadstep");
    (out.status.success(), String::from_utf8_lossy(&out.stdout).into(), String::from_utf8_lossy(&out.stderr).into())
}

/// Refused with exit 1, an error naming every one of `words`, and no panic.
fn refused(dir: &Path, args: &[&str], words: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_quadstep")).args(args).current_dir(dir).output().expect("run quadstep");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{args:?} must be refused with exit 1: {err}");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    for w in words {
        assert!(err.contains(w), "{args:?}: the error must name {w:?}: {err}");
    }
}

/// The built-in specification with `key = value` set in its `[space]` (or
/// the line replaced if `key` is there).
fn spec_with(dir: &Path, name: &str, key: &str, value: &str) -> PathBuf {
    let text = quadstep::spec::PAPER_SPEC;
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    match lines.iter().position(|l| l.starts_with(&format!("{key} ="))) {
        Some(i) => lines[i] = format!("{key} = {value}"),
        None => lines.push(format!("{key} = {value}")),
    }
    let p = dir.join(name);
    std::fs::write(&p, lines.join("\n")).unwrap();
    p
}

/// The bytes of every file under `dir`, to prove nothing changed.
fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.path().is_file())
        .map(|e| (e.file_name().to_string_lossy().into_owned(), std::fs::read(e.path()).unwrap()))
        .collect();
    v.sort();
    v
}

/// Two shards of a 4-sample search at a 0.5 s horizon (a tiny, fast search).
fn two_shards(dir: &Path) -> Vec<Value> {
    for i in 1..=2 {
        let shard = format!("{i}/2");
        let (ok, _, err) =
            quadstep(dir, &["verify", "--budget", "4", "--horizon", "0.5", "--shard", &shard, "--out", "s", "--quiet"]);
        assert!(ok, "{err}");
    }
    (1..=2)
        .map(|i| {
            let text = std::fs::read_to_string(dir.join(format!("s/verify-shard-{i}-of-2-corrected.json"))).unwrap();
            serde_json::from_str(&text).unwrap()
        })
        .collect()
}

// 1. verify-merge believes nothing a shard file says that it can check.

#[test]
fn a_merged_claim_cannot_be_forged() {
    let dir = temp("forge");
    let base = two_shards(&dir);
    let (ok, out, err) = quadstep(
        &dir,
        &[
            "verify-merge",
            "s/verify-shard-1-of-2-corrected.json",
            "s/verify-shard-2-of-2-corrected.json",
            "--cex",
            "/dev/null",
        ],
    );
    assert!(ok && out.contains("flown again and matched to the bit"), "the honest shards merge: {out}{err}");
    type Edit = fn(&mut [Value]);
    let edits: Vec<(&str, Edit, &str)> = vec![
        (
            "simulations inflated",
            |s| {
                for x in s.iter_mut() {
                    x["search"]["simulations"] = 3_333_333.into();
                    x["search"]["violations"] = 0.into();
                }
            },
            "search.simulations",
        ),
        ("more violations than samples", |s| s[0]["search"]["violations"] = 999.into(), "search.violations"),
        (
            "violations hidden",
            |s| {
                for x in s.iter_mut() {
                    x["search"]["violations"] = 0.into();
                }
            },
            "search.",
        ),
        (
            "best point moved outside the space",
            |s| s[0]["search"]["best"]["point"]["values"][0][1] = 85.0.into(),
            "search.best.point",
        ),
        (
            "best point's robustness edited to meet",
            |s| {
                s[0]["search"]["best"]["robustness"] = Value::Array(vec![1.0.into(); 7]);
            },
            "search.best",
        ),
        (
            "histogram too short",
            |s| {
                s[0]["search"]["histograms"][0].as_array_mut().unwrap().pop();
            },
            "search.histograms[0]",
        ),
        (
            "histogram counts above the simulations",
            |s| {
                let c = s[0]["search"]["histograms"][0][70].as_u64().unwrap();
                s[0]["search"]["histograms"][0][70] = (c + 100).into();
            },
            "search.histograms[0]",
        ),
        ("negative wall time", |s| s[0]["search"]["wall_seconds"] = (-1.0).into(), "search.wall_seconds"),
        (
            "first_falsified on another shard's sample",
            |s| s[0]["search"]["first_falsified"] = 2.into(),
            "search.first_falsified",
        ),
        (
            "an improvement invented",
            |s| {
                s[0]["search"]["improvements"].as_array_mut().unwrap().push(serde_json::json!([100, -5.0]));
            },
            "search.improvements",
        ),
        (
            "a worst point without robustness",
            |s| s[0]["search"]["worst"][1]["robustness"] = Value::Array(vec![]),
            "search.worst[1].robustness",
        ),
        ("a worst point of another shard", |s| s[0]["search"]["worst"][2]["index"] = 1.into(), "search.worst[2].index"),
        ("an unknown key", |s| s[0]["search"]["note"] = "hand-made".into(), "unknown field"),
        (
            "one sample recorded twice, differently",
            |s| {
                let i = s[0]["search"]["best"]["index"].clone();
                let w = s[0]["search"]["worst"].as_array_mut().unwrap().iter_mut().find(|w| w["index"] == i).unwrap();
                w["steps"] = 7.into();
            },
            "recorded differently",
        ),
        (
            "histogram counts moved between bins with the violations",
            |s| {
                let h = s[0]["search"]["histograms"][0].as_array_mut().unwrap();
                let from = h.iter().position(|c| c.as_u64().unwrap() > 0).unwrap();
                let c = h[from].as_u64().unwrap();
                h[from] = 0.into();
                h[140] = (h[140].as_u64().unwrap() + c).into();
            },
            "search.",
        ),
        (
            "the first counterexample moved earlier",
            |s| {
                for x in s.iter_mut() {
                    let own = x["search"]["shard"]["index"].as_u64().unwrap() + 1;
                    x["search"]["first_falsified"] = own.into();
                }
                s[0]["search"]["samples"] = Value::String(String::new());
            },
            "search.samples",
        ),
        ("the steps wrapped", |s| s[0]["search"]["steps"] = u64::MAX.into(), "search.steps"),
        ("a wall time of 1e300 s", |s| s[0]["search"]["wall_seconds"] = 1e300.into(), "search.wall_seconds"),
        (
            "a shard written as an array",
            |s| {
                let fields: Vec<Value> = s[0].as_object().unwrap().values().cloned().collect();
                s[0] = Value::Array(fields);
            },
            "not a JSON object",
        ),
        (
            "a shard count beyond the budget",
            |s| {
                for x in s.iter_mut() {
                    x["search"]["shard"]["count"] = u64::MAX.into();
                }
            },
            "search.shard",
        ),
        (
            "a budget beyond the limit",
            |s| {
                for x in s.iter_mut() {
                    x["search"]["budget"] = 100_000_000u64.into();
                }
            },
            "search.budget",
        ),
    ];
    for (what, edit, field) in edits {
        let mut s = base.clone();
        edit(&mut s);
        for (i, x) in s.iter().enumerate() {
            std::fs::write(dir.join(format!("f{i}.json")), x.to_string()).unwrap();
        }
        let _ = std::fs::remove_file(dir.join("cex.toml"));
        let out = Command::new(env!("CARGO_BIN_EXE_quadstep"))
            .args(["verify-merge", "f0.json", "f1.json"])
            .current_dir(&dir)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{what}: must be refused: {err}");
        assert!(err.contains(field) && err.contains("f0.json"), "{what}: the error names the file and {field}: {err}");
        assert!(!dir.join("cex.toml").exists(), "{what}: no counterexample is written from a refused shard");
    }
    // A record edited where no count can see it (the steps its run flew): the flight again catches it.
    let mut s = base.clone();
    for x in s.iter_mut() {
        let n = x["search"]["best"]["steps"].as_u64().unwrap();
        let i = x["search"]["best"]["index"].clone();
        x["search"]["best"]["steps"] = (n + 1).into();
        for w in x["search"]["worst"].as_array_mut().unwrap() {
            if w["index"] == i {
                w["steps"] = (n + 1).into();
            }
        }
    }
    for (i, x) in s.iter().enumerate() {
        std::fs::write(dir.join(format!("f{i}.json")), x.to_string()).unwrap();
    }
    refused(&dir, &["verify-merge", "f0.json", "f1.json"], &["does not replay", "steps", "refused"]);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn certificates_with_unknown_keys_are_refused() {
    let dir = temp("cert-keys");
    let (ok, _, err) = quadstep(&dir, &["roa", "--boxes", "200000", "--sat-boxes", "200000", "--out", "c"]);
    assert!(ok, "{err}");
    for name in ["certificate-free.json", "certificate-sat.json"] {
        let mut v: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("c").join(name)).unwrap()).unwrap();
        v["problem"]["u_max_note"] = 1.0.into();
        std::fs::write(dir.join("e.json"), v.to_string()).unwrap();
        refused(&dir, &["roa", "--check", "e.json"], &["unknown field", "u_max_note"]);
    }
    std::fs::remove_dir_all(&dir).ok();
}

// 2. No panic and no abort on any input.

#[test]
fn huge_counts_and_trees_are_refused_not_panicked_on() {
    let dir = temp("panic");
    refused(&dir, &["verify", "--budget", "3", "--shard", "1/18446744073709551615"], &["--shard", "at most 3 shards"]);
    refused(&dir, &["verify", "--budget", "3", "--shard", "1/100000000"], &["--shard"]);
    // A tree of 32 MiB of split bits: refused by its length before any work.
    let (ok, _, err) = quadstep(&dir, &["roa", "--boxes", "200000", "--sat-boxes", "200000", "--out", "c"]);
    assert!(ok, "{err}");
    let mut v: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("c/certificate-free.json")).unwrap()).unwrap();
    v["tree"] = "f".repeat(32 << 20).into();
    std::fs::write(dir.join("big.json"), v.to_string()).unwrap();
    refused(&dir, &["roa", "--check", "big.json"], &["the tree has", "at most"]);
    // 1 MiB of split bits: refused at the depth limit, without a stack of millions of boxes.
    v["tree"] = "f".repeat(1 << 20).into();
    std::fs::write(dir.join("deep.json"), v.to_string()).unwrap();
    refused(&dir, &["roa", "--check", "deep.json"], &["splits a box more than"]);
    // Hex digits past the end of the partition.
    let mut w: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("c/certificate-free.json")).unwrap()).unwrap();
    let t = format!("{}000", w["tree"].as_str().unwrap());
    w["tree"] = t.into();
    std::fs::write(dir.join("long.json"), w.to_string()).unwrap();
    refused(&dir, &["roa", "--check", "long.json"], &["bits left after the partition closes"]);
    std::fs::remove_dir_all(&dir).ok();
}

// 3. No output ever overwrites an input.

#[test]
fn no_output_overwrites_an_input() {
    let dir = temp("overwrite");
    let (ok, spec, _) = quadstep(&dir, &["spec"]);
    assert!(ok);
    std::fs::write(dir.join("s.toml"), &spec).unwrap();
    let two = two_shards(&dir);
    assert_eq!(two.len(), 2);
    // A counterexample to replay.
    let (ok, _, err) = quadstep(&dir, &["verify", "--budget", "8", "--horizon", "0.5", "--quiet", "--cex", "cex.toml"]);
    assert!(ok && dir.join("cex.toml").exists(), "{err}");
    let before = snapshot(&dir);
    refused(
        &dir,
        &["verify", "--spec", "s.toml", "--cex", "s.toml", "--budget", "2"],
        &["would overwrite the input s.toml"],
    );
    refused(
        &dir,
        &["verify", "--spec", "./s.toml", "--cex", "s.toml", "--budget", "2"],
        &["would overwrite the input"],
    );
    refused(
        &dir,
        &["simulate", "--scenario", "cex.toml", "--out", "cex.toml"],
        &["would overwrite the input cex.toml"],
    );
    let shard = "s/verify-shard-1-of-2-corrected.json";
    let other = "s/verify-shard-2-of-2-corrected.json";
    refused(&dir, &["verify-merge", shard, other, "--cex", shard], &["would overwrite the input"]);
    refused(
        &dir,
        &["verify-merge", shard, other, "--spec", "s.toml", "--cex", "s.toml"],
        &["would overwrite the input"],
    );
    refused(&dir, &["tune", "--spec", "s.toml", "--out", "s.toml"], &["would overwrite the input"]);
    assert_eq!(snapshot(&dir), before, "no input changed on disk");
    // Monte Carlo and verify shards of the same slice never share a file name.
    let (ok, _, err) = quadstep(
        &dir,
        &["monte-carlo", "--runs", "1", "--laws", "corrected", "--shard", "1/2", "--out", "s", "--quiet"],
    );
    assert!(ok, "{err}");
    assert!(dir.join("s/shard-1-of-2-corrected.json").exists() && dir.join(shard).exists());
    let text: Value = serde_json::from_str(&std::fs::read_to_string(dir.join(shard)).unwrap()).unwrap();
    assert_eq!(text, two[0], "the verify shard is untouched by the Monte Carlo shard");
    std::fs::remove_dir_all(&dir).ok();
}

// 4. Every value and destination is checked before the first simulation.

#[test]
fn values_and_destinations_are_checked_before_the_work() {
    let dir = temp("upfront");
    std::fs::create_dir_all(dir.join("adir")).unwrap();
    std::os::unix::fs::symlink("elsewhere.toml", dir.join("link.toml")).unwrap();
    // A budget that would take minutes if it were flown: the destination is refused first.
    for (cex, word) in [("adir", "is not a regular file"), ("link.toml", "symbolic link")] {
        let (ok, out, err) = quadstep(&dir, &["verify", "--budget", "100000", "--cex", cex, "--quiet"]);
        assert!(!ok && err.contains(word) && !out.contains("simulations over"), "--cex {cex}: {out}{err}");
    }
    std::fs::write(dir.join("cfg.toml"), quadstep::params::PAPER_TOML).unwrap();
    refused(
        &dir,
        &["verify", "--budget", "100000", "--cex", "cfg.toml", "--config", "cfg.toml"],
        &["would overwrite the input cfg.toml"],
    );
    // The whole space with the horizon flown: a speed whose mission is too long is refused up front
    // without a horizon, and flown with one.
    let slow = spec_with(&dir, "slow.toml", "speed", "[0.001, 0.06]");
    refused(
        &dir,
        &["verify", "--spec", slow.to_str().unwrap(), "--budget", "100000"],
        &["cannot be flown at its corner", "speed", "nothing was flown"],
    );
    let (ok, out, err) = quadstep(
        &dir,
        &["verify", "--spec", "slow.toml", "--horizon", "0.2", "--budget", "6", "--quiet", "--cex", "/dev/null"],
    );
    assert!(ok && out.contains("6 random simulations"), "a horizon flies any speed: {out}{err}");
    refused(
        &dir,
        &["tune", "--tau-m", "0.9", "--tau-m-uncertainty", "0.5", "--budget", "100000"],
        &["tau_m", "cannot be flown at its corner"],
    );
    refused(
        &dir,
        &["verify", "--budget", "10000000", "--trials", "10000"],
        &["100000000000 simulations", "at most 10000000"],
    );
    std::fs::remove_dir_all(&dir).ok();
}

// 5. Nothing is silently accepted that means something else.

#[test]
fn ranges_points_seeds_and_signals_mean_what_they_say() {
    let dir = temp("strict");
    for (key, value, word) in [
        ("psi_deg", "[100, 200, 300]", "invalid length 3"),
        ("speed", "[1, 2, \"x\"]", "speed"),
        ("tau_m", "[0.1]", "invalid length 1"),
        ("seed", "[0.5, 0.7]", "whole numbers"),
    ] {
        let p = spec_with(&dir, &format!("{key}.toml"), key, value);
        refused(&dir, &["verify", "--spec", p.to_str().unwrap(), "--budget", "2"], &[word]);
    }
    // A point is exactly its dimension: the scenario file's arrays.
    let paper = quadstep::params::PAPER_TOML;
    let waypoints = paper.replace("[8.0, 0.0, 8.0]", "[8.0, 0.0, 8.0, 1.0]");
    assert_ne!(waypoints, paper);
    std::fs::write(dir.join("w.toml"), waypoints).unwrap();
    refused(&dir, &["simulate", "--config", "w.toml"], &["invalid length 4", "exactly 3 numbers"]);
    let (ok, _, err) = quadstep(&dir, &["verify", "--budget", "3", "--horizon", "0.5", "--quiet", "--cex", "cex.toml"]);
    assert!(ok, "{err}");
    let cex = std::fs::read_to_string(dir.join("cex.toml")).unwrap();
    let five = cex
        .lines()
        .map(|l| {
            if l.starts_with("initial_attitude") { format!("{}, 0.0]", l.trim_end_matches(']')) } else { l.to_string() }
        })
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(dir.join("five.toml"), five).unwrap();
    refused(&dir, &["simulate", "--scenario", "five.toml"], &["invalid length 5", "exactly 4 numbers"]);
    // A rotor the vehicle lacks.
    std::fs::write(dir.join("r.toml"), "[[requirement]]\nname = \"r8\"\nformula = \"always rotor8 < 1\"\n").unwrap();
    refused(&dir, &["monitor", "--spec", "r.toml"], &["rotor8", "4 rotors", "rotor1..rotor4"]);
    std::fs::write(dir.join("r5.toml"), "[[requirement]]\nname = \"r5\"\nformula = \"always rotor5_cmd > 100\"\n")
        .unwrap();
    refused(&dir, &["monitor", "--spec", "r5.toml"], &["rotor5_cmd", "4 rotors"]);
    // A gain's range given twice.
    refused(&dir, &["tune", "--range", "k5=2:3", "--range", "k5=4:5"], &["k5 is given a range twice"]);
    // A complete scenario given as a configuration.
    refused(&dir, &["verify", "--config", "cex.toml", "--budget", "2"], &["[flight]", "--scenario"]);
    refused(&dir, &["monte-carlo", "--config", "cex.toml", "--runs", "1"], &["[flight]", "[replay]"]);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_certificate_check_says_which_problem_it_proved() {
    let dir = temp("which");
    let (ok, _, err) = quadstep(&dir, &["roa", "--boxes", "200000", "--sat-boxes", "200000", "--out", "c"]);
    assert!(ok, "{err}");
    let (ok, out, err) = quadstep(&dir, &["roa", "--check", "c/certificate-sat.json"]);
    assert!(ok, "{err}");
    for w in ["k5 = 12", "k6 = 4", "thrust [11.772, 11.772] N", "0.0-7000.0 rpm", "problem hash", "holds"] {
        assert!(out.contains(w), "the check states {w:?}: {out}");
    }
    let mut v: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("c/certificate-free.json")).unwrap()).unwrap();
    let u = v["problem"]["u_max"].as_f64().unwrap();
    v["problem"]["u_max"] = (u * 0.5).into();
    std::fs::write(dir.join("edited.json"), v.to_string()).unwrap();
    // Without --config the edited problem is stated (it may hold for that problem); with it, refused.
    let (_, out, err) = quadstep(&dir, &["roa", "--check", "edited.json"]);
    assert!(out.contains("4949.7 rpm") || err.contains("refused"), "{out}{err}");
    std::fs::write(dir.join("paper.toml"), quadstep::params::PAPER_TOML).unwrap();
    refused(&dir, &["roa", "--check", "edited.json", "--config", "paper.toml"], &["another problem", "problem.u_max"]);
    let (ok, out, err) = quadstep(&dir, &["roa", "--check", "c/certificate-free.json", "--config", "paper.toml"]);
    assert!(ok && out.contains("the scenario's problem"), "{out}{err}");
    refused(
        &dir,
        &["roa", "--check", "c/certificate-free.json", "--config", "paper.toml", "--thrust", "8:16"],
        &["problem.thrust"],
    );
    refused(
        &dir,
        &["roa", "--check", "c/certificate-free.json", "--config", "paper.toml", "--beta", "2"],
        &["lag-aware c*_sat"],
    );
    std::fs::remove_dir_all(&dir).ok();
}

// 6. Messages and conventions.

#[test]
fn inputs_are_judged_before_the_search_in_their_own_terms() {
    let dir = temp("messages");
    for thrust in ["0:0", "0:1000", "1e308:1e308"] {
        refused(&dir, &["roa", "--thrust", thrust, "--out", "c"], &["thrust", "the rotors give"]);
    }
    refused(&dir, &["roa", "--boxes", "1", "--out", "c"], &["certified no level > 0", "raise the box budget"]);
    assert!(!dir.join("c").join("certificate-free.json").exists());
    // Extreme numbers read short.
    std::fs::write(dir.join("big.toml"), "[[requirement]]\nname = \"t\"\nformula = \"always tilt < 1e308\"\n").unwrap();
    let (ok, out, err) = quadstep(&dir, &["monitor", "--spec", "big.toml", "--ideal"]);
    assert!(ok, "{err}");
    assert!(out.lines().all(|l| l.len() < 200) && out.contains("e308"), "{out}");
    let p = spec_with(&dir, "huge.toml", "k5", "[1e-300, 1e308]");
    let (_, _, err) = quadstep(&dir, &["verify", "--spec", p.to_str().unwrap()]);
    assert!(err.contains("1e-300") && err.contains("1e308") && err.len() < 400, "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn every_command_works_from_any_directory_and_takes_the_usual_destinations() {
    let dir = temp("anywhere");
    // The default specification is built in.
    let (ok, out, err) = quadstep(&dir, &["monitor", "--ideal"]);
    assert!(ok && out.contains("tilt"), "{out}{err}");
    let (ok, out, _) = quadstep(&dir, &["spec"]);
    assert!(ok && out == quadstep::spec::PAPER_SPEC);
    let (ok, _, _) = quadstep(&dir, &["spec", "--out", "s.toml"]);
    assert!(ok && std::fs::read_to_string(dir.join("s.toml")).unwrap() == quadstep::spec::PAPER_SPEC);
    refused(&dir, &["spec", "--out", "s.toml"], &["not overwritten"]);
    // `-` is standard output (the messages go to standard error), /dev/null discards.
    let (ok, out, err) = quadstep(&dir, &["simulate", "--ideal", "--speed", "2", "--out", "-"]);
    assert!(ok && out.starts_with("t,") && err.contains("peak Phi"), "{}{err}", &out[..out.len().min(300)]);
    let (ok, _, err) = quadstep(&dir, &["simulate", "--ideal", "--speed", "2", "--out", "/dev/null"]);
    assert!(ok, "{err}");
    let (ok, out, err) = quadstep(&dir, &["verify", "--budget", "3", "--horizon", "0.5", "--quiet", "--cex", "-"]);
    assert!(ok && out.contains("[flight]"), "{out}{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_killed_run_leaves_no_temporary_files() {
    let dir = temp("killed");
    for args in [
        vec!["verify", "--budget", "1000000", "--shard", "1/1", "--out", "s", "--quiet"],
        vec!["tune", "--budget", "100000", "--out", "t.toml", "--quiet"],
        vec!["verify", "--budget", "1000000", "--quiet", "--cex", "c.toml"],
    ] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_quadstep"))
            .args(&args)
            .current_dir(&dir)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(1500));
        // SIGKILL: no handler runs, so nothing may have been left to clean up.
        child.kill().unwrap();
        child.wait().unwrap();
        let left: Vec<String> = walk(&dir).into_iter().filter(|n| n.contains(".tmp.")).collect();
        assert!(left.is_empty(), "{args:?} left {left:?}");
    }
    // A temporary file a killed writer left in the commit window is removed by the next write.
    std::fs::write(dir.join(".c.toml.tmp.999999999.1"), "partial").unwrap();
    let (ok, _, err) = quadstep(&dir, &["verify", "--budget", "2", "--horizon", "0.5", "--quiet", "--cex", "c.toml"]);
    assert!(ok, "{err}");
    assert!(!dir.join(".c.toml.tmp.999999999.1").exists());
    std::fs::remove_dir_all(&dir).ok();
}

fn walk(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        if e.path().is_dir() {
            out.extend(walk(&e.path()));
        } else {
            out.push(e.file_name().to_string_lossy().into_owned());
        }
    }
    out
}

// Found by hostile testing beside the listed cases.

#[test]
fn options_that_would_be_ignored_or_mean_nothing_are_refused() {
    let dir = temp("ignored");
    std::fs::write(dir.join("ff"), "a file").unwrap();
    for args in [
        vec!["verify", "--budget", "100000", "--cex", "ff/x.toml"],
        vec!["tune", "--out", "ff/t.toml", "--budget", "100000"],
    ] {
        refused(&dir, &args, &["ff exists and is not a directory"]);
    }
    refused(&dir, &["verify", "--budget", "4", "--horizon", "1e-300"], &["flight.duration", "one control period"]);
    refused(&dir, &["verify", "--budget", "4", "--horizon", "1e300"], &["1e300"]);
    refused(&dir, &["tune", "--tau-m", "0.02", "--tau-m-uncertainty", "0.05"], &["at most tau_m", "below zero"]);
    refused(&dir, &["roa", "--beta", "2"], &["--beta", "--law lag-aware"]);
    refused(&dir, &["roa", "--check", "x.json", "--out", "y"], &["cannot be used with"]);
    refused(&dir, &["roa", "--check", "x.json", "--boxes", "5"], &["cannot be used with"]);
    refused(&dir, &["roa", "--check", "x.json", "--law", "lag-aware"], &["cannot be used with"]);
    refused(&dir, &["roa", "--check", "x.json", "--thrust", "1:30"], &["--thrust with --check", "--config"]);
    refused(&dir, &["roa", "--check", "x.json", "--beta=-1"], &["--beta -1 is not allowed"]);
    refused(&dir, &["verify", "--budget", "4", "--shard", "1/2", "--cex", "x.toml"], &["cannot be used with"]);
    refused(&dir, &["verify", "--budget", "4", "--shard", "1/2", "--confidence", "0.5"], &["cannot be used with"]);
    refused(&dir, &["tune", "--gains", "k1,k1"], &["k1 is tuned twice"]);
    let (ok, _, err) = quadstep(&dir, &["spec", "--out", "/dev/null"]);
    assert!(ok, "{err}");
    let (ok, _, err) = quadstep(&dir, &["config", "--out", "newd/x/y.toml"]);
    assert!(ok && dir.join("newd/x/y.toml").exists(), "{err}");
    // A replayable scenario's [replay] is checked by monitor as by simulate.
    let (ok, _, err) = quadstep(&dir, &["verify", "--budget", "6", "--horizon", "0.5", "--quiet", "--cex", "cex.toml"]);
    assert!(ok, "{err}");
    let cex = std::fs::read_to_string(dir.join("cex.toml")).unwrap();
    let at = cex.find("robustness = ").unwrap() + "robustness = ".len();
    let end = at + cex[at..].find('\n').unwrap();
    let r: f64 = cex[at..end].parse().unwrap();
    std::fs::write(dir.join("edited.toml"), format!("{}{}{}", &cex[..at], r + 0.125, &cex[end..])).unwrap();
    refused(&dir, &["monitor", "--scenario", "edited.toml"], &["replayed to a different robustness"]);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_monte_carlo_merge_flies_runs_of_each_shard_again() {
    let dir = temp("mc-audit");
    for i in 1..=2 {
        let shard = format!("{i}/2");
        let (ok, _, err) = quadstep(
            &dir,
            &["monte-carlo", "--runs", "1", "--laws", "corrected", "--shard", &shard, "--out", "m", "--quiet"],
        );
        assert!(ok, "{err}");
    }
    let (ok, out, err) =
        quadstep(&dir, &["merge", "m/shard-1-of-2-corrected.json", "m/shard-2-of-2-corrected.json", "--out", "r"]);
    assert!(ok && out.contains("3 runs picked at random flown again"), "{out}{err}");
    // Every run of this small study is audited, so an edited record is always caught.
    let path = dir.join("m/shard-1-of-2-corrected.json");
    // Edited as text: the file's integer accumulators exceed what serde_json's Value holds.
    let text = std::fs::read_to_string(&path).unwrap();
    let at = text.find("\"peak_phi_deg\":").unwrap() + "\"peak_phi_deg\":".len();
    let end = at + text[at..].find(',').unwrap();
    let p: f64 = text[at..end].parse().unwrap();
    std::fs::write(dir.join("edited.json"), format!("{}{}{}", &text[..at], p * 0.5, &text[end..])).unwrap();
    refused(
        &dir,
        &["merge", "edited.json", "m/shard-2-of-2-corrected.json", "--out", "r2"],
        &["does not replay", "edited.json"],
    );
    // Figure 5's sums: the whole shard is flown again when the audit covers it.
    let at = text.find("\"s1\":").unwrap() + 5;
    let end = at + text[at..].find(',').unwrap();
    let s1: u128 = text[at..end].parse().unwrap();
    std::fs::write(dir.join("bins.json"), format!("{}{}{}", &text[..at], s1 + 1, &text[end..])).unwrap();
    refused(
        &dir,
        &["merge", "bins.json", "m/shard-2-of-2-corrected.json", "--out", "r3"],
        &["does not replay", "bins"],
    );
    // Figure 6's paths: none may be dropped.
    let at = text.find("\"paths\":[").unwrap() + "\"paths\":[".len();
    let close = at + text[at..].find("]]}").unwrap() + 3;
    let rest = text[close..].trim_start_matches(',');
    std::fs::write(dir.join("paths.json"), format!("{}{}", &text[..at], rest)).unwrap();
    refused(&dir, &["merge", "paths.json", "m/shard-2-of-2-corrected.json", "--out", "r4"], &["paths"]);
    // With a smaller audit than the shard, runs picked at random are flown with their paths.
    let (ok, out, err) = quadstep(
        &dir,
        &["merge", "m/shard-1-of-2-corrected.json", "m/shard-2-of-2-corrected.json", "--out", "r5", "--audit", "1"],
    );
    assert!(ok && out.contains("2 runs picked at random"), "{out}{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_long_output_spills_to_its_temporary_file_and_commits_whole() {
    use quadstep::output::{AtomicFile, SPILL_BYTES};
    use std::io::Write as _;
    let dir = temp("spill");
    let path = dir.join("trace.csv");
    std::fs::write(&path, "old").unwrap();
    let chunk = vec![b'x'; 1 << 20];
    // Dropped without a commit after spilling: the old file stays, no temporary file is left.
    let mut f = AtomicFile::create(&path, &[]).unwrap();
    for _ in 0..(SPILL_BYTES >> 20) + 2 {
        f.write_all(&chunk).unwrap();
    }
    assert!(walk(&dir).iter().any(|n| n.contains(".tmp.")), "past the limit the contents go on into the file");
    drop(f);
    assert_eq!(std::fs::read(&path).unwrap(), b"old");
    assert_eq!(walk(&dir), vec!["trace.csv".to_string()]);
    // Committed: every byte, in order.
    let mut f = AtomicFile::create(&path, &[]).unwrap();
    let n = (SPILL_BYTES >> 20) + 2;
    for _ in 0..n {
        f.write_all(&chunk).unwrap();
    }
    f.write_all(b"end").unwrap();
    f.commit().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(bytes.len(), n * chunk.len() + 3);
    assert!(bytes.ends_with(b"xend"));
    assert_eq!(walk(&dir), vec!["trace.csv".to_string()]);
    std::fs::remove_dir_all(&dir).ok();
}
