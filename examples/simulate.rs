//! One run of the paper's mission with the corrected law, summarised.
//! Run: `cargo run --release --example simulate`.

use quadstep::control::LawKind;
use quadstep::params::{Override, Scenario};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // The built-in paper scenario (configs/paper.toml), with one validated override.
    let scenario = Scenario::paper().with(&[Override::Law(LawKind::Corrected)])?;
    let mut sim = scenario.simulator(1.0, 7)?;
    let mut peak_phi: f64 = 0.0;
    let trace = sim.run_trace()?;
    for s in &trace.samples {
        peak_phi = peak_phi.max(s.phi);
    }
    println!(
        "{} samples, peak Phi {:.2} deg, ends {:.4} m from P5",
        trace.samples.len(),
        peak_phi.to_degrees(),
        sim.distance_to_end()
    );
    Ok(())
}
