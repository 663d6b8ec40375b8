//! `quadstep simulate` and `quadstep monitor`: one flight of the mission (or
//! of a replayable scenario file), its trace, and its requirements judged.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use quadstep::output::trace::TraceWriter;
use quadstep::spec::{Monitor, SignalContext, SignalSource};
use quadstep::study::verify::replay::{compare, replay_specs};

use crate::args::{ConfigArg, FlightArgs, RunArgs, SpecArg};
use crate::console::{open_output, robustness_text};

pub fn simulate(config: &ConfigArg, flight: &FlightArgs, run: &RunArgs, out: Option<&Path>) -> Result<()> {
    let (sc, mut sim) = run.build(config, flight)?;
    // A replayable scenario's requirements are judged on this same run.
    let replay = match run.scenario {
        Some(_) => replay_specs(&sc)?,
        None => None,
    };
    let mut mon = replay.as_ref().map(|specs| Monitor::new(specs.formulas(), SignalContext::of(&sim), sim.dt()));
    let n = sim.n_rotors();
    let mut writer = match out {
        Some(p) => {
            let mut inputs = config.inputs();
            inputs.extend(run.scenario.as_deref());
            Some(TraceWriter::new(open_output(p, &inputs)?, n))
        }
        None => None,
    };
    let (mut peak_phi, mut peak_t, mut saturated, mut steps) = (0.0_f64, 0.0, 0u64, 0u64);
    let mut io_err = None;
    let start = Instant::now();
    let result = sim.run(|s| {
        if s.phi > peak_phi {
            peak_phi = s.phi;
            peak_t = s.t;
        }
        saturated += u64::from(s.saturated);
        steps += 1;
        if let Some(m) = mon.as_mut() {
            m.push(s);
        }
        if let Some(w) = writer.as_mut()
            && io_err.is_none()
            && let Err(e) = w.write(s)
        {
            io_err = Some(e);
        }
    });
    let wall = start.elapsed();
    if let Some(e) = io_err {
        return Err(e).context("writing the trace");
    }
    // The trace is kept even when the run diverged: it is what a replay is for.
    if let Some(w) = writer {
        w.into_inner().context("writing the trace")?.commit()?;
    }
    let diverged = matches!(result, Err(quadstep::sim::SimError::Diverged { .. }));
    if let (Err(e), Some(p)) = (&result, out)
        && !(diverged && mon.is_some())
    {
        bail!("{e}; the trace up to there is in {}", p.display());
    }
    // A counterexample may be a divergence: its replay is judged on the samples up to there.
    match &result {
        Err(e) if diverged && mon.is_some() => say!("{} | run stopped: {e}", run.describe(&sc)),
        _ => {
            result?;
            say!("{}", run.describe(&sc));
        }
    }
    say!("peak Phi              {:.3} deg at t = {:.3} s", peak_phi.to_degrees(), peak_t);
    say!("final distance to P5  {:.4} m", sim.distance_to_end());
    say!("steps saturated       {saturated} of {steps}");
    say!(
        "wall time             {:.3} s ({:.1} simulated s, {:.0} ns per control step)",
        wall.as_secs_f64(),
        steps as f64 * sim.dt(),
        wall.as_nanos() as f64 / steps.max(1) as f64
    );
    if let Some(p) = out {
        say!("trace                 {} ({steps} rows)", p.display());
    }
    if let (Some(specs), Some(m)) = (&replay, &mon) {
        let robustness: Vec<f64> = specs.formulas().map(|f| m.robustness(f)).collect();
        let replayed = compare(&sc, &robustness);
        say!("{:<18}  {:>22}  {:>22}  replay", "requirement", "recorded robustness", "replayed robustness");
        for r in &replayed {
            say!(
                "{:<18}  {:>22.15e}  {:>22.15e}  {}",
                r.name,
                r.recorded,
                r.replayed,
                if r.identical() { "identical" } else { "DIFFERS" }
            );
        }
        let differ = replayed.iter().filter(|r| !r.identical()).count();
        if differ > 0 {
            bail!("{differ} of {} requirements replayed to a different robustness", replayed.len());
        }
        say!("replayed bit for bit: every robustness identical to the recorded one");
    }
    Ok(())
}

pub fn monitor(config: &ConfigArg, flight: &FlightArgs, spec: &SpecArg, run: &RunArgs) -> Result<()> {
    let specs = spec.load()?;
    let (sc, mut sim) = run.build(config, flight)?;
    specs.check_rotors(sim.n_rotors())?;
    // A replayable scenario's own [replay] is checked first, as simulate checks it: its record must replay.
    if run.scenario.is_some() && sc.source().replay.is_some() {
        let replayed = quadstep::study::verify::replay(&sc)?;
        let bad: Vec<String> = replayed
            .iter()
            .filter(|r| !r.identical())
            .map(|r| format!("{} (recorded {}, replayed {})", r.name, r.recorded, r.replayed))
            .collect();
        if !bad.is_empty() {
            bail!(
                "{}: {} of {} requirements replayed to a different robustness: {} (the file was edited, or made by another build)",
                sc.origin(),
                bad.len(),
                replayed.len(),
                bad.join(", ")
            );
        }
    }
    let mut m = Monitor::new(specs.formulas(), SignalContext::of(&sim), sim.dt());
    m.reserve(usize::try_from(sim.steps_total()).unwrap_or(0).min(1 << 24));
    let start = Instant::now();
    let result = sim.run(|s| m.push(s));
    let run_wall = start.elapsed();
    say!(
        "{} | {} samples over {:.3} s{}",
        run.describe(&sc),
        m.len(),
        m.len() as f64 * sim.dt(),
        match &result {
            Ok(_) => String::new(),
            Err(e) => format!(" | run stopped: {e} (requirements judged on the samples up to there)"),
        }
    );
    let width = specs.requirements.iter().map(|r| r.name.len()).max().unwrap_or(4).max(11);
    say!("{:<width$}  {:>12}  verdict    formula", "requirement", "robustness");
    let start = Instant::now();
    let mut violated = 0;
    for r in &specs.requirements {
        let rho = m.robustness(&r.formula);
        let verdict = if rho > 0.0 {
            "met"
        } else if rho < 0.0 {
            violated += 1;
            "VIOLATED"
        } else {
            "boundary"
        };
        say!("{:<width$}  {:>12}  {verdict:<9}  {}", r.name, robustness_text(rho), r.text);
    }
    say!(
        "{violated} of {} requirements violated ({}); run {:.3} s, robustness {:.3} ms",
        specs.requirements.len(),
        specs.origin,
        run_wall.as_secs_f64(),
        start.elapsed().as_secs_f64() * 1e3
    );
    Ok(())
}
