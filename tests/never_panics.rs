//! Nothing panics on any input: arbitrary values in any field of the scenario
//! file (parsed, validated, built and flown a few steps), arbitrary bit
//! patterns as allocation demands for every allocator, and damaged shard
//! files (parsed, checked, merged). The stable-toolchain companion of the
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
