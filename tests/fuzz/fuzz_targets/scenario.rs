//! A scenario file from arbitrary bytes: parse, validate, override, build a
//! simulator and fly a few steps. Nothing may panic; a refused file is fine.
#![no_main]

use libfuzzer_sys::fuzz_target;
use quadstep::params::{Override, Scenario};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(sc) = Scenario::from_toml_str(text, "fuzz.toml") else { return };
    let _ = sc.config_hash();
    let _ = sc.with(&[Override::PsiDeg(180.0), Override::K5(20.0)]);
    for &speed in sc.mission().speeds.iter().take(2) {
        let Ok(builder) = sc.run_builder(speed) else { continue };
        let Ok(mut sim) = builder.seed(1).steps(50).build() else { continue };
        let _ = sim.run(|s| {
            std::hint::black_box(s.phi);
        });
    }
});
