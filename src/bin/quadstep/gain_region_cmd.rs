//! `quadstep gain-region`: the (k5, k6) sweeps of
//! [`quadstep::study::gain_region::campaign`] and their report.

use std::path::PathBuf;

use anyhow::{Context, Result};
use quadstep::control::LawKind;
use quadstep::output::ReportDir;
use quadstep::study::gain_region::campaign;

use crate::args::distinct_laws;
use crate::args::{ConfigArg, StudyArgs};
use crate::console::{Bars, command_line, start_threads};

/// The options of `quadstep gain-region`.
#[derive(clap::Args)]
pub struct GainRegionArgs {
    #[command(flatten)]
    pub config: ConfigArg,
    /// Attitude laws, comma separated.
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = LawKind::BACKSTEPPING)]
    pub laws: Vec<LawKind>,
    /// Output directory.
    #[arg(long, default_value = "reports/gain-region")]
    pub out: PathBuf,
    #[command(flatten)]
    pub study: StudyArgs,
}

pub fn gain_region(a: &GainRegionArgs) -> Result<()> {
    start_threads(a.study.threads)?;
    let laws = distinct_laws(&a.laws)?;
    let sc = a.config.load()?;
    let dir = ReportDir::prepare(&a.out, &a.config.inputs())?;
    let bars = Bars::new(a.study.quiet, "gain region [{bar:40}] {pos}/{len} cells {elapsed_precise} eta {eta}");
    let study = campaign(&sc, &laws, &bars)?;
    bars.finish();
    dir.commit(&quadstep::report::gain_region::render(&sc, &study, &command_line())?)
        .with_context(|| format!("writing the report into {}", a.out.display()))?;
    for s in &study.sweeps {
        let all = s.cells.iter().filter(|c| c.converged == c.total).count();
        let lin = s.cells.iter().filter(|c| c.linear_stable).count();
        say!(
            "{:>9} law, tau_m = {:>4.0} ms: every IC converged in {all}/{} cells; linearly stable {lin}/{}",
            s.law,
            s.tau_m * 1000.0,
            s.cells.len(),
            s.cells.len()
        );
    }
    say!(
        "{} cells x {} initial conditions in {:.1} s wall ({} threads)",
        study.cells,
        sc.gain_region().initial_conditions,
        study.wall_seconds,
        study.threads
    );
    if study.reused > 0 {
        say!("{} sensitivity sweeps repeat a sweep already flown: reused, not flown again", study.reused);
    }
    say!("report: {}", a.out.join("README.md").display());
    Ok(())
}
