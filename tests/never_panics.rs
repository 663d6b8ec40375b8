//! Nothing panics on any input: arbitrary values in any field of the scenario
//! file (parsed, validated, built and flown a few steps), arbitrary bit
//! patterns as allocation demands for every allocator, damaged Monte Carlo
//! and verify shard files (parsed, checked, merged, the merged best flown
//! again), specification files (parsed, checked against the vehicle, judged
//! on a run), certificates (parsed and re-checked) and counterexample
//! scenario files (replayed). The stable-toolchain companion of the
//! cargo-fuzz targets in tests/fuzz/, run by the normal test command.

use std::sync::OnceLock;

use proptest::prelude::*;
use quadstep::allocation::{Allocator, AllocatorKind, Wrench};
use quadstep::control::LawKind;
use quadstep::params::{Override, PAPER_TOML, Scenario};
use quadstep::study::{Shard, StudyResult, monte_carlo};

/// The lines of the paper's file that set a value (`key = value`).
fn value_lines() -> Vec<usize> {
    PAPER_TOML
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim_start().starts_with('#') && l.contains(" = "))
        .map(|(i, _)| i)
        .collect()
}

/// A value to write into a field: numbers of every kind, and some non-numbers.
fn any_value() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<f64>().prop_map(|x| if x.is_finite() { format!("{x:e}") } else { "nan".into() }),
        prop_oneof![Just(0.0), Just(-0.0), Just(1e-300), Just(1e300), Just(-1.0), Just(1e6), Just(7.0e9)]
            .prop_map(|x: f64| format!("{x:e}")),
        any::<i64>().prop_map(|n| n.to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("\"custom\"".to_string()),
        Just("[]".to_string()),
        Just("[[1e308, 0.0, 0.0], [0.0, 0.0, 1.0]]".to_string()),
        Just("[1e-12]".to_string()),
        Just("true".to_string()),
    ]
}

proptest! {
    // A fixed seed: the same 256 cases every run, so CI is reproducible; the
    // fuzz targets in tests/fuzz/ explore beyond them.
    #![proptest_config(ProptestConfig {
        cases: 256,
        failure_persistence: None,
        rng_seed: proptest::test_runner::RngSeed::Fixed(2026),
        ..ProptestConfig::default()
    })]

    /// Any value in any one or two fields: refused with an error, or a
    /// scenario whose simulator builds and flies without a panic.
    #[test]
    fn any_scenario_file(picks in proptest::collection::vec((any::<prop::sample::Index>(), any_value()), 1..3)) {
        let lines = value_lines();
        let mut text: Vec<String> = PAPER_TOML.lines().map(str::to_string).collect();
        for (index, value) in &picks {
            let i = lines[index.index(lines.len())];
            let key = text[i].split(" = ").next().unwrap_or("").to_string();
            text[i] = format!("{key} = {value}");
        }
        if let Ok(sc) = Scenario::from_toml_str(&text.join("\n"), "mutated.toml") {
            let _ = sc.with(&[Override::PsiDeg(90.0)]);
            for &v in sc.mission().speeds.iter().take(1) {
                if let Ok(b) = sc.run_builder(v)
                    && let Ok(mut sim) = b.seed(3).steps(30).build()
                {
                    let _ = sim.run(|_| {});
                }
            }
        }
    }

    /// A replayable scenario (the paper's file with `model_error.mass`, a
    /// `[flight]` and a `[replay]` table, as `quadstep verify` writes one)
    /// with any value in one or two of the added fields: refused with an
    /// error, or replayed without a panic.
    #[test]
    fn any_replayable_scenario(picks in proptest::collection::vec((any::<prop::sample::Index>(), any_value()), 1..3)) {
        let base = PAPER_TOML.replacen("relative = 0.01", "relative = 0.01\nmass = 0.0", 1);
        let mut added: Vec<String> = [
            "[flight]",
            "speed = 1.0",
            "seed = 3",
            "initial_attitude = [0.0, 0.0, 0.0, 1.0]",
            "initial_body_rate = [0.0, 0.0, 0.0]",
            "duration = 0.05",
            "[[replay.requirement]]",
            "name = \"a\"",
            "formula = \"always tilt < 30\"",
            "robustness = 1.0",
        ]
        .map(str::to_string)
        .to_vec();
        let value_lines: Vec<usize> = (0..added.len()).filter(|&i| added[i].contains(" = ")).collect();
        let mut mass = String::from("mass = 0.0");
        for (index, value) in &picks {
            let k = index.index(value_lines.len() + 1);
            if k == value_lines.len() {
                mass = format!("mass = {value}");
            } else {
                let i = value_lines[k];
                let key = added[i].split(" = ").next().unwrap_or("").to_string();
                added[i] = format!("{key} = {value}");
            }
        }
        let text = format!("{}\n{}\n", base.replacen("mass = 0.0", &mass, 1), added.join("\n"));
        if let Ok(sc) = Scenario::from_toml_str(&text, "cex.toml")
            && let Some(Ok(sim)) = sc.flight_simulator()
            && sim.steps_total() <= 2_000
        {
            let _ = quadstep::study::verify::replay(&sc);
        }
    }

    /// Any bit pattern as a demand, every allocator: an error, or speeds in
    /// the limits and a finite wrench.
    #[test]
    fn any_allocation_demand(bits in any::<[u64; 4]>(), small in any::<[f64; 4]>(), use_bits in any::<bool>()) {
        let d = if use_bits {
            Wrench::new(f64::from_bits(bits[0]), f64::from_bits(bits[1]), f64::from_bits(bits[2]), f64::from_bits(bits[3]))
        } else {
            Wrench::from(small)
        };
        let sc = Scenario::paper();
        let (v, a) = (sc.vehicle(), sc.allocation());
        for kind in [AllocatorKind::Exact, AllocatorKind::ExactWls, AllocatorKind::Clip, AllocatorKind::Px4] {
            let mut alloc = Allocator::new(kind, &v.geometry, a.weights, a.regularization, v.speed_min, v.speed_max).unwrap();
            if let Ok(r) = alloc.allocate(&d) {
                prop_assert!(r.speeds.iter().all(|&w| w >= v.speed_min && w <= v.speed_max), "{kind:?} {d:?}");
                prop_assert!(r.wrench.iter().all(|x| x.is_finite()), "{kind:?} {d:?}");
            }
        }
    }

    /// A shard file with bytes changed, inserted or cut: refused, or checked
    /// and merged, never a panic or a hang.
    #[test]
    fn any_damaged_shard(edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>(), 0u8..3), 1..6)) {
        let (sc, json) = shard();
        let mut bytes = json.as_bytes().to_vec();
        for (at, byte, op) in edits {
            let i = at.index(bytes.len() + 1);
            match op {
                0 if i < bytes.len() => bytes[i] = byte,
                1 => bytes.insert(i, byte),
                _ => bytes.truncate(i),
            }
        }
        if let Ok(r) = serde_json::from_slice::<StudyResult>(&bytes)
            && r.check_shard(sc).is_ok()
        {
            // A shard that passes the check merges alone and renders a report.
            let _ = StudyResult::merge_studies(vec![r.clone(), r.clone()]);
            if let Ok(merged) = StudyResult::merge(vec![r]) {
                let _ = quadstep::report::monte_carlo::render(sc, &[merged], "quadstep merge");
            }
        }
    }
}

/// `bytes` with bytes changed, inserted or cut.
fn damaged(text: &str, edits: &[(prop::sample::Index, u8, u8)]) -> Vec<u8> {
    let mut bytes = text.as_bytes().to_vec();
    for (at, byte, op) in edits {
        let i = at.index(bytes.len() + 1);
        match op {
            0 if i < bytes.len() => bytes[i] = *byte,
            1 => bytes.insert(i, *byte),
            _ => bytes.truncate(i),
        }
    }
    bytes
}

/// `text` with the value of one or two `key = value` lines replaced.
fn with_values(text: &str, picks: &[(prop::sample::Index, String)]) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let value_lines: Vec<usize> =
        (0..lines.len()).filter(|&i| !lines[i].trim_start().starts_with('#') && lines[i].contains(" = ")).collect();
    for (index, value) in picks {
        let i = value_lines[index.index(value_lines.len())];
        let key = lines[i].split(" = ").next().unwrap_or("").to_string();
        lines[i] = format!("{key} = {value}");
    }
    lines.join("\n")
}

/// The small verification problem of tests/fuzz (a short mission, two
/// requirements, a 3-D space), its two verify shards of a 6-sample search at
/// a 0.2 s horizon as JSON, and a certificate of each kind (small budgets).
struct Verification {
    scenario: Scenario,
    specs: quadstep::spec::SpecSet,
    shards: Vec<String>,
    certificates: Vec<String>,
}

fn verification() -> &'static Verification {
    use quadstep::study::roa::campaign::{CellSettings, certify_cell, certify_lag_cell};
    use quadstep::study::verify::{Problem, Search, Stop, VerifyShard, falsify};
    static V: OnceLock<Verification> = OnceLock::new();
    V.get_or_init(|| {
        let scenario =
            Scenario::from_toml_str(include_str!("fuzz/small.toml"), "small.toml").expect("small.toml is valid");
        let specs = quadstep::spec::SpecSet::from_toml_str(include_str!("fuzz/small_spec.toml"), "small_spec.toml")
            .expect("small_spec.toml is valid");
        let problem = Problem::new(&scenario, &specs, LawKind::Corrected).with_horizon(Some(0.2));
        let scales = problem.scales().unwrap();
        let shards = (1..=2)
            .map(|i| {
                let shard = Shard::parse(&format!("{i}/2")).unwrap();
                let s: Search = falsify(
                    &problem,
                    &scales,
                    quadstep::study::verify::Method::Random,
                    6,
                    1,
                    Stop::Never,
                    shard,
                    &|| {},
                )
                .unwrap();
                serde_json::to_string(&VerifyShard::new(&problem, s)).unwrap()
            })
            .collect();
        let paper = Scenario::paper();
        let search = |boxes| quadstep::study::roa::SearchSettings { rel_gap: 0.05, max_boxes: boxes };
        let cell = certify_cell(
            &paper,
            None,
            &CellSettings { free: search(3000), sat: search(3000), sat_cap: 1.0, z_lead: 0 },
        )
        .unwrap();
        let (lag, _, _) = certify_lag_cell(&paper, None, &search(30000)).unwrap();
        let certificates = vec![
            serde_json::to_string(&cell.free.certificate).unwrap(),
            serde_json::to_string(&cell.sat.certificate).unwrap(),
            serde_json::to_string(&lag.certificate).unwrap(),
        ];
        Verification { scenario, specs, shards, certificates }
    })
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 128,
        failure_persistence: None,
        rng_seed: proptest::test_runner::RngSeed::Fixed(2027),
        ..ProptestConfig::default()
    })]

    /// A specification file with any value in one or two fields (formulas,
    /// names, ranges): refused with an error, or checked against the vehicle,
    /// judged on a short run and its space sampled, never a panic.
    #[test]
    fn any_specification_file(picks in proptest::collection::vec((any::<prop::sample::Index>(), prop_oneof![
        any_value(),
        Just("\"always rotor8 < 1\"".to_string()),
        Just("\"(eventually[0, 1e308] phi < 1e308) until[0, inf] not tilt >= -1e-300\"".to_string()),
        Just("\"always[5, 1] phi < 1\"".to_string()),
        Just("[0.5, 0.7]".to_string()),
        Just("[1, 2, 3]".to_string()),
        Just("[1e308, -1e308]".to_string()),
    ]), 1..3)) {
        let text = with_values(quadstep::spec::PAPER_SPEC, &picks);
        if let Ok(specs) = quadstep::spec::SpecSet::from_toml_str(&text, "mutated.toml")
            && specs.check_rotors(4).is_ok()
        {
            let sc = Scenario::paper();
            let mut sim = sc.run_builder(1.0).unwrap().seed(1).steps(40).build().unwrap();
            let mut m = quadstep::spec::Monitor::new(specs.formulas(), quadstep::spec::SignalContext::of(&sim), sim.dt());
            let _ = sim.run(|s| m.push(s));
            for f in specs.formulas() {
                let _ = m.robustness(f);
            }
            let _ = specs.space.point(&vec![1.0; specs.space.len()]);
        }
    }

    /// A verify shard file damaged anywhere: refused, or checked, merged and
    /// its merged best flown again, never a panic or a hang.
    #[test]
    fn any_damaged_verify_shard(edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>(), 0u8..3), 1..6), which in 0usize..2) {
        use quadstep::study::verify::{Problem, Search, VerifyShard, check_record};
        let v = verification();
        let bytes = damaged(&v.shards[which], &edits);
        let Ok(text) = std::str::from_utf8(&bytes) else { return Ok(()) };
        let Ok(shard) = VerifyShard::read(text) else { return Ok(()) };
        let Ok(law) = shard.law_of(&v.scenario, &v.specs) else { return Ok(()) };
        let problem = Problem::new(&v.scenario, &v.specs, law).with_horizon(shard.horizon);
        let fly = shard.horizon.is_some_and(|h| h <= 0.2);
        let scales = if fly { problem.scales().unwrap_or_else(|_| vec![1.0; 2]) } else { vec![1.0; 2] };
        if shard.search.check_shard(&problem, &scales).is_ok() {
            let _ = Search::merge(&[shard.search.clone(), shard.search.clone()]);
            if let Ok(m) = Search::merge(std::slice::from_ref(&shard.search))
                && fly
                && let Some(b) = &m.best
            {
                let _ = check_record(&problem, b);
            }
        }
    }

    /// A certificate damaged anywhere: refused, or re-checked, never a panic,
    /// an abort or an unbounded allocation.
    #[test]
    fn any_damaged_certificate(edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>(), 0u8..3), 1..6), which in 0usize..3) {
        use quadstep::study::roa::v3::{LagCertificate, check_lag};
        use quadstep::study::roa::v2::saturated::{SatCertificate, check_sat};
        use quadstep::study::roa::{Certificate, check};
        let bytes = damaged(&verification().certificates[which], &edits);
        if let Ok(c) = serde_json::from_slice::<Certificate>(&bytes) {
            let _ = check(&c);
        }
        if let Ok(c) = serde_json::from_slice::<SatCertificate>(&bytes) {
            let _ = check_sat(&c);
        }
        if let Ok(c) = serde_json::from_slice::<LagCertificate>(&bytes) {
            let _ = check_lag(&c);
        }
    }
}

/// A small study's shard 2 of 3, as JSON, and the scenario it belongs to.
fn shard() -> &'static (Scenario, String) {
    static SHARD: OnceLock<(Scenario, String)> = OnceLock::new();
    SHARD.get_or_init(|| {
        let sc = Scenario::paper()
            .edit("a short mission", |f| {
                f.mission.waypoints = vec![[0.0, 0.0, 0.0], [0.0, 0.0, 0.5]];
                f.mission.speeds = vec![1.0, 2.0];
                f.simulation.settle_time = 0.1;
                f.monte_carlo.bin_width = 0.1;
            })
            .and_then(|s| s.with(&[Override::Runs(2), Override::Law(LawKind::Corrected)]))
            .unwrap();
        let r = monte_carlo(&sc, Shard::parse("2/3").unwrap(), &|| {}).unwrap();
        r.check_shard(&sc).unwrap();
        let json = serde_json::to_string(&r).unwrap();
        (sc, json)
    })
}
