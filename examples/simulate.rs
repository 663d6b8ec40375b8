//! One run of the paper's mission with the corrected law, summarised.
//! Run: `cargo run --release --example simulate`.

use quadstep::params::{LawKind, Scenario};
use quadstep::sim::Simulator;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut scenario = Scenario::from_file("configs/paper.toml")?;
    scenario.attitude.law = LawKind::Corrected;
    let mut sim = Simulator::new(&scenario, 1.0, 7)?;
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
