//! Reproducibility: one seed gives a bit-identical run; a study does not
//! depend on the thread count or on how it is sharded; a divergence is an
//! error carrying the time and the seed, and a study records it and goes on.

use quadstep::params::{Override, Scenario};
use quadstep::sim::{Divergence, SimError};
use quadstep::study::{RunOutcome, Shard, StudyResult, monte_carlo};

fn small(runs: usize) -> Scenario {
    Scenario::paper().with(&[Override::Runs(runs)]).unwrap()
}

#[test]
fn one_seed_gives_a_bit_identical_trace() {
    let sc = Scenario::paper();
    let trace = |seed| {
        let mut sim = sc.run_builder(2.0).unwrap().seed(seed).steps(4000).build().unwrap();
        let mut v = Vec::new();
        sim.run(|s| v.push(*s)).unwrap();
        v
    };
    let (a, b, c) = (trace(11), trace(11), trace(12));
    assert_eq!(a.len(), 4000);
    assert!(a.iter().zip(&b).all(|(x, y)| x == y), "same seed, different trace");
    assert!(a.iter().zip(&c).any(|(x, y)| x != y), "different seeds, same trace");
}

#[test]
fn study_is_independent_of_thread_count() {
    let sc = small(3);
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| monte_carlo(&sc, Shard::ALL, &|| {}).unwrap())
    };
    let (one, two, four) = (run(1), run(2), run(4));
    assert!(one.same_statistics(&two));
    assert!(one.same_statistics(&four));
    assert_eq!(one.runs.len(), 9);
}

#[test]
fn merged_shards_equal_the_unsharded_study() {
    let sc = small(3);
    let whole = monte_carlo(&sc, Shard::ALL, &|| {}).unwrap();
    let parts: Vec<StudyResult> =
        (1..=4).map(|i| monte_carlo(&sc, Shard::parse(&format!("{i}/4")).unwrap(), &|| {}).unwrap()).collect();
    // Through JSON, as `quadstep merge` reads them.
    let parts: Vec<StudyResult> =
        parts.iter().map(|p| serde_json::from_str(&serde_json::to_string(p).unwrap()).unwrap()).collect();
    let merged = StudyResult::merge(parts.clone()).unwrap();
    assert!(merged.is_complete());
    assert!(merged.same_statistics(&whole));
    // Order of merging does not matter either.
    let mut rev = parts.clone();
    rev.reverse();
    assert!(StudyResult::merge(rev).unwrap().same_statistics(&whole));
    // A shard twice is refused; a missing shard leaves the result incomplete.
    let mut dup = parts.clone();
    dup.push(parts[0].clone());
    assert!(StudyResult::merge(dup).is_err());
    assert!(!StudyResult::merge(parts[..3].to_vec()).unwrap().is_complete());
    assert!(StudyResult::merge_studies(parts[..3].to_vec()).is_err(), "an incomplete study is refused");
    // Two laws' shards given in any order come out in one order (paper, corrected).
    let corrected = sc.with(&[Override::Law(quadstep::control::LawKind::Corrected)]).unwrap();
    let c_parts: Vec<StudyResult> =
        (1..=2).map(|i| monte_carlo(&corrected, Shard::parse(&format!("{i}/2")).unwrap(), &|| {}).unwrap()).collect();
    let mut mixed: Vec<StudyResult> = c_parts.iter().cloned().chain(parts.iter().cloned()).collect();
    let a = StudyResult::merge_studies(mixed.clone()).unwrap();
    mixed.reverse();
    let b = StudyResult::merge_studies(mixed).unwrap();
    assert_eq!(a.iter().map(|r| r.law.as_str()).collect::<Vec<_>>(), ["paper", "corrected"]);
    assert!(a.iter().zip(&b).all(|(x, y)| x.same_statistics(y)));
}

#[test]
fn shard_syntax_is_checked() {
    assert_eq!(Shard::parse("2/5").unwrap(), Shard { index: 1, count: 5 });
    for bad in ["0/4", "5/4", "3", "a/b", "1/0"] {
        assert!(Shard::parse(bad).is_err(), "{bad}");
    }
}

#[test]
fn divergence_is_an_error_with_time_and_seed_and_the_study_goes_on() {
    // A body-rate bound below what the mission's corners need: every run leaves it.
    let sc = small(2).edit("simulation.max_rate = 0.3", |f| f.simulation.max_rate = 0.3).unwrap();
    let mut sim = sc.simulator(1.0, 99).unwrap();
    match sim.run(|_| {}) {
        Err(SimError::Diverged { time, seed, reason }) => {
            assert_eq!(seed, 99);
            assert!(time > 0.0 && time < 20.0, "t = {time}");
            assert!(matches!(reason, Divergence::RateBound { limit, .. } if limit == 0.3), "{reason}");
            assert!(reason.to_string().contains("max_rate"), "{reason}");
        }
        other => panic!("expected a divergence, got {other:?}"),
    }
    let r = monte_carlo(&sc, Shard::ALL, &|| {}).unwrap();
    assert_eq!(r.runs.len(), 6);
    assert!(r.runs.iter().all(|x| matches!(x.outcome, RunOutcome::Diverged { .. })));
}
