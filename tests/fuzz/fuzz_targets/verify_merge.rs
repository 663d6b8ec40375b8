//! A `verify --shard` result file from arbitrary bytes, as `quadstep
//! verify-merge` reads it: parse, check it belongs to the search (law, spec,
//! space, configuration), check every count and recorded point against the
//! shard's own share ([`Search::check_shard`]), merge it (alone and with
//! itself), and fly the merged best point again. Nothing may panic or hang;
//! a refused shard is fine. Seeds: `seeds/verify_merge`, shards of
//! `quadstep verify --config tests/fuzz/small.toml --spec tests/fuzz/small_spec.toml
//! --budget 6 --horizon 0.2 --shard i/2`.
#![no_main]

use libfuzzer_sys::fuzz_target;
use quadstep::params::Scenario;
use quadstep::spec::SpecSet;
use quadstep::study::verify::{Problem, Search, VerifyShard, check_record};

const SMALL: &str = include_str!("../small.toml");
const SPEC: &str = include_str!("../small_spec.toml");

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(shard) = VerifyShard::read(text) else { return };
    let Ok(sc) = Scenario::from_toml_str(SMALL, "small.toml") else { panic!("small.toml is valid") };
    let Ok(specs) = SpecSet::from_toml_str(SPEC, "small_spec.toml") else { panic!("small_spec.toml is valid") };
    let Ok(law) = shard.law_of(&sc, &specs) else { return };
    // Flights stay short: a shard of a longer horizon is checked without flying.
    let fly = shard.horizon.is_some_and(|h| h <= 0.2);
    let problem = Problem::new(&sc, &specs, law).with_horizon(shard.horizon);
    let scales = if fly { problem.scales().unwrap_or_else(|_| vec![1.0; 2]) } else { vec![1.0; 2] };
    if shard.search.check_shard(&problem, &scales).is_err() {
        return;
    }
    let _ = Search::merge(&[shard.search.clone(), shard.search.clone()]);
    let Ok(merged) = Search::merge(std::slice::from_ref(&shard.search)) else { return };
    if fly && let Some(b) = &merged.best {
        let _ = check_record(&problem, b);
    }
});
