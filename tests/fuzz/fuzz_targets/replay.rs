//! A counterexample scenario file from arbitrary bytes, as `quadstep
//! simulate --scenario` reads it: parse and validate the scenario with its
//! `[flight]` and `[replay]` tables, fly the flight and compare each
//! requirement's robustness with the file's. Nothing may panic; a refused
//! file is fine. Runs are kept short: a flight longer than 0.3 s is
//! validated, not flown. Seeds: `seeds/replay`, counterexamples of `quadstep
//! verify --horizon 0.2`.
#![no_main]

use libfuzzer_sys::fuzz_target;
use quadstep::params::Scenario;
use quadstep::study::verify::replay;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(sc) = Scenario::from_toml_str(text, "fuzz.toml") else { return };
    let Some(f) = sc.flight() else { return };
    if !f.steps.is_some_and(|n| n as f64 <= 0.3 * sc.sim().control_rate_hz) {
        return;
    }
    let _ = replay(&sc);
});
