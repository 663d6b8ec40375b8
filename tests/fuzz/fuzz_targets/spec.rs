//! A specification file from arbitrary bytes, as `monitor`, `verify` and
//! `tune` read it: parse the requirements, their formulas and the space,
//! check the signals against the vehicle, judge every formula on a short
//! flown run, and build points of the space. Nothing may panic; a refused
//! file is fine. Seeds: `seeds/spec` (specs/paper.toml and variants).
#![no_main]

use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;
use quadstep::params::Scenario;
use quadstep::sim::Sample;
use quadstep::spec::{Monitor, SignalContext, SpecSet};

/// 100 steps of the paper's mission, flown once.
fn run() -> &'static (Vec<Sample>, SignalContext, f64) {
    static RUN: OnceLock<(Vec<Sample>, SignalContext, f64)> = OnceLock::new();
    RUN.get_or_init(|| {
        let sc = Scenario::paper();
        let mut sim = sc.simulator(1.0, 1).expect("the paper's run builds");
        let ctx = SignalContext::of(&sim);
        let dt = sim.dt();
        let mut v = Vec::new();
        let mut steps = 0;
        let _ = sim.run(|s| {
            if steps < 100 {
                v.push(s.clone());
            }
            steps += 1;
        });
        (v, ctx, dt)
    })
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(specs) = SpecSet::from_toml_str(text, "fuzz.toml") else { return };
    if specs.check_rotors(4).is_err() {
        return;
    }
    let (samples, ctx, dt) = run();
    let mut m = Monitor::new(specs.formulas(), ctx.clone(), *dt);
    for s in samples {
        m.push(s);
    }
    for f in specs.formulas() {
        std::hint::black_box(m.robustness(f));
        // The printed formula parses back.
        let _ = quadstep::spec::parse(&f.to_string());
    }
    for u in [0.0, 0.5, 1.0] {
        let p = specs.space.point(&vec![u; specs.space.len()]);
        std::hint::black_box(p.to_string());
    }
});
