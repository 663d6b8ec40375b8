//! A shard result file from arbitrary bytes, as `quadstep merge` reads it:
//! parse, check against the study it names, merge. Nothing may panic or hang;
//! a refused shard is fine. Seeds: `seeds/shard_merge`, shards of
//! `quadstep monte-carlo --config tests/fuzz/small.toml --shard 2/3` (and 1/1).
#![no_main]

use libfuzzer_sys::fuzz_target;
use quadstep::params::Scenario;
use quadstep::study::{StudyResult, merge};

/// The study the seed shards belong to: a short mission, so shard files are small.
const SMALL: &str = include_str!("../small.toml");

fuzz_target!(|data: &[u8]| {
    let Ok(r) = serde_json::from_slice::<StudyResult>(data) else { return };
    let Ok(base) = Scenario::from_toml_str(SMALL, "small.toml") else { panic!("small.toml is valid") };
    // As `quadstep merge` admits it: the law, the configuration, every field.
    if merge::admit(&r, &base).is_err() {
        return;
    }
    let _ = merge::merge_laws(vec![r.clone()]);
    let _ = merge::merge_laws(vec![r.clone(), r]);
});
