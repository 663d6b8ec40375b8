//! `quadstep roa` (certify the region of attraction of one gain cell, or
//! re-check a certificate) and `quadstep report roa`.

use std::io::Read as _;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use quadstep::report::output::{AtomicFile, ReportDir};
use quadstep::study::roa::campaign::{
    CellSettings, StudySettings, certify_cell, certify_lag_cell, certify_lag_sat_cell, plain_terms, roa_study,
};
use quadstep::study::roa::lag::{
    LAG_KIND, LAG_SAT_KIND, LagCertificate, LagProblem, LagSatCertificate, LagSatProblem, check_lag, check_lag_sat,
};
use quadstep::study::roa::saturated::{AllocatorModel, SAT_KIND, SatCertificate, check_sat};
use quadstep::study::roa::{Certificate, FREE_KIND, RoaProblem, SearchSettings, check};

use super::{ConfigArg, StudyArgs, progress_bar, start_threads};

/// The largest certificate file read (bytes).
const MAX_CERTIFICATE_BYTES: u64 = 256 << 20;
/// The most boxes one search may take (memory: about 120 bytes per open box).
const MAX_BOXES: usize = 50_000_000;

/// The options of `quadstep roa`.
#[derive(clap::Args)]
pub struct RoaArgs {
    #[command(flatten)]
    pub config: ConfigArg,
    /// Re-check a certificate file instead (either level), trusting nothing from the search.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["boxes", "sat_boxes", "gap", "out", "law"])]
    pub check: Option<PathBuf>,
    /// Thrust range LO:HI (N) over which the torque must be attainable (default: hover, m g).
    #[arg(long, value_name = "LO:HI")]
    pub thrust: Option<String>,
    /// The law: corrected (c*_free and c*_sat of V2) or lag-aware (c*_lag of V3
    /// and c*_sat of V4 = V3 + beta/2 d^2, at the scenario's k7, gamma and tau_m).
    #[arg(long, value_enum, default_value_t = RoaLaw::Corrected)]
    pub law: RoaLaw,
    /// Box budget of the c*_free search (default 4,000,000), or of the c*_lag
    /// search with --law lag-aware (default 1,000,000: its 9-dimensional boxes
    /// cost about 100 times more each).
    #[arg(long)]
    pub boxes: Option<usize>,
    /// Box budget of the c*_sat search (default 4,000,000; with --law
    /// lag-aware, 1,000,000 ten-dimensional boxes).
    #[arg(long)]
    pub sat_boxes: Option<usize>,
    /// With --law lag-aware: the weight beta (1/N^2, > 0) of the thrust error d in V4 = V3 + beta/2 d^2.
    /// [default: 1]
    #[arg(long)]
    pub beta: Option<f64>,
    /// Stop a search when its certified level is within this fraction of the level of a state found outside.
    #[arg(long, default_value_t = 0.05)]
    pub gap: f64,
    /// Directory the two certificates are written into.
    #[arg(long, default_value = "roa")]
    pub out: PathBuf,
}

/// The laws `quadstep roa` certifies.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RoaLaw {
    /// The corrected law: c*_free and c*_sat of V2.
    Corrected,
    /// The lag-aware law: c*_lag of V3 and c*_sat of V4.
    LagAware,
}

fn parse_thrust(s: &str) -> Result<[f64; 2]> {
    let (a, b) = s.split_once(':').with_context(|| format!("--thrust {s:?}: expected LO:HI in N, e.g. 8:16"))?;
    let num = |t: &str| t.trim().parse::<f64>().with_context(|| format!("--thrust {s:?}: {t:?} is not a number"));
    let (lo, hi) = (num(a)?, num(b)?);
    if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo <= hi) {
        bail!("--thrust {s:?} is not allowed: 0 <= LO <= HI, finite (N)");
    }
    Ok([lo, hi])
}

fn settings(boxes: usize, gap: f64) -> Result<SearchSettings> {
    if !(1..=MAX_BOXES).contains(&boxes) {
        bail!("a box budget of {boxes} is not allowed: 1 to {MAX_BOXES}");
    }
    if !(gap.is_finite() && gap > 0.0 && gap < 1.0) {
        bail!("--gap {gap} is not allowed: a fraction in (0, 1), e.g. 0.05");
    }
    Ok(SearchSettings { rel_gap: gap, max_boxes: boxes })
}

/// The fields (JSON paths) in which two problems differ.
fn differences(found: &serde_json::Value, expected: &serde_json::Value, at: &str, out: &mut Vec<String>) {
    use serde_json::Value;
    match (found, expected) {
        (Value::Object(a), Value::Object(b)) => {
            for (k, v) in b {
                let path = if at.is_empty() { k.clone() } else { format!("{at}.{k}") };
                match a.get(k) {
                    Some(x) => differences(x, v, &path, out),
                    None => out.push(path),
                }
            }
        }
        (a, b) if a != b => out.push(format!("{at} ({a} in the certificate, {b} in the scenario)")),
        _ => {}
    }
}

/// The problem a certificate proves, in words: the law's gains, the
/// inertia, the thrust range, the rotor limits and an identity hash of the
/// whole problem (vehicle and mixer included).
fn describe(p: &quadstep::study::roa::RoaProblem, whole: &impl serde::Serialize) -> String {
    let rpm = |u: f64| u.max(0.0).sqrt() * quadstep::units::RAD_S_TO_RPM;
    let n = quadstep::units::readable;
    let h = quadstep::params::fnv1a_hex(serde_json::to_string(whole).unwrap_or_default().as_bytes());
    let mixer = p
        .mixer
        .iter()
        .map(|row| format!("[{}]", row.iter().map(|&x| n(x)).collect::<Vec<_>>().join(", ")))
        .collect::<Vec<_>>()
        .join(", ");
    format!(
        "k5 = {}, k6 = {}, J = diag [{}, {}, {}] kg m^2 (products {}, {}, {}), thrust [{}, {}] N, rotor speeds {:.1}-{:.1} rpm, mixer [f; tau] = M u with M = [{mixer}] (N, N m per rad^2/s^2), problem hash {h}",
        n(p.k5),
        n(p.k6),
        n(p.j[0]),
        n(p.j[1]),
        n(p.j[2]),
        n(p.j[3]),
        n(p.j[4]),
        n(p.j[5]),
        n(p.thrust[0]),
        n(p.thrust[1]),
        rpm(p.u_min),
        rpm(p.u_max)
    )
}

/// With `--config`, refuse a certificate of another problem than the
/// scenario's (at `--thrust` or hover, and `--beta`), naming the fields.
fn same_problem(
    path: &std::path::Path,
    found: &impl serde::Serialize,
    expected: Option<&impl serde::Serialize>,
) -> Result<()> {
    let Some(expected) = expected else { return Ok(()) };
    let (a, b) = (serde_json::to_value(found)?, serde_json::to_value(expected)?);
    let mut diff = Vec::new();
    differences(&a, &b, "problem", &mut diff);
    if !diff.is_empty() {
        bail!(
            "{}: the certificate proves another problem than the scenario's (with --config, at --thrust or hover thrust, and --beta): it differs in {}",
            path.display(),
            diff.join(", ")
        );
    }
    Ok(())
}

fn check_file(path: &std::path::Path, a: &RoaArgs) -> Result<()> {
    let thrust = a.thrust.as_deref().map(parse_thrust).transpose()?;
    let sc = match &a.config.config {
        Some(_) => Some(a.config.load()?),
        None => None,
    };
    let scenario_note = if sc.is_some() {
        "the scenario's problem"
    } else {
        "the problem the file states (give --config to check it is the scenario's)"
    };
    let f = std::fs::File::open(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut text = String::new();
    f.take(MAX_CERTIFICATE_BYTES + 1)
        .read_to_string(&mut text)
        .with_context(|| format!("reading {}", path.display()))?;
    if text.len() as u64 > MAX_CERTIFICATE_BYTES {
        bail!("{} is larger than {MAX_CERTIFICATE_BYTES} bytes: not a certificate", path.display());
    }
    let kind: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{}: not a JSON certificate", path.display()))?;
    quadstep::strict::objects_at(
        &kind,
        &[
            "",
            "problem",
            "problem.base",
            "problem.lag",
            "problem.lag.base",
            "problem.allocator",
            "problem.allocator.rotors[]",
            "allocator",
            "allocator.rotors[]",
        ],
    )
    .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    let kind_name = kind.get("kind").and_then(|k| k.as_str());
    // --beta is compared only where it is part of the problem (roa checked its value and --config).
    if let Some(beta) = a.beta
        && kind_name != Some(LAG_SAT_KIND)
    {
        bail!(
            "--beta {beta} with --check: beta is part of a lag-aware c*_sat certificate's problem only, not of this one"
        );
    }
    let start = std::time::Instant::now();
    match kind_name {
        Some(FREE_KIND) => {
            let c: Certificate = serde_json::from_str(&text)
                .with_context(|| format!("{}: not a c*_free certificate", path.display()))?;
            let expected = sc.as_ref().map(|sc| RoaProblem::of(sc, thrust)).transpose()?;
            same_problem(path, &c.problem, expected.as_ref())?;
            let r = check(&c).with_context(|| format!("{}", path.display()))?;
            say!("{}: corrected law, {scenario_note}: {}", path.display(), describe(&c.problem, &c.problem));
            say!(
                "{}: holds: every state with V2 < {:.6e} commands an attainable torque ({} leaves: {} attainable, {} at level, {} outside; {:.2} s)",
                path.display(),
                r.level,
                r.leaves,
                r.attainable,
                r.at_level,
                r.outside,
                start.elapsed().as_secs_f64()
            );
        }
        Some(SAT_KIND) => {
            let c: SatCertificate =
                serde_json::from_str(&text).with_context(|| format!("{}: not a c*_sat certificate", path.display()))?;
            let expected =
                sc.as_ref().map(|sc| RoaProblem::of(sc, thrust).map(|p| (p, AllocatorModel::of(sc)))).transpose()?;
            same_problem(path, &(&c.problem, &c.allocator), expected.as_ref())?;
            let r = check_sat(&c).with_context(|| format!("{}", path.display()))?;
            say!(
                "{}: corrected law with the allocator's QP ({} rotors, torque bounds {:?}, weights {:?}, regularization {}), {scenario_note}: {}",
                path.display(),
                c.allocator.rotors.len(),
                c.allocator.torque_bounds,
                c.allocator.weights,
                quadstep::units::readable(c.allocator.regularization),
                describe(&c.problem, &(&c.problem, &c.allocator))
            );
            say!(
                "{}: holds: V2_dot < 0 with the allocated torque at every state with V2 < {:.6e} but the equilibrium (leaves: {} attainable, {} decreasing, {} at level; {:.2} s)",
                path.display(),
                r.level,
                r.claims[1],
                r.claims[3],
                r.claims[2],
                start.elapsed().as_secs_f64()
            );
        }
        Some(LAG_KIND) => {
            let c: LagCertificate =
                serde_json::from_str(&text).with_context(|| format!("{}: not a c*_lag certificate", path.display()))?;
            let expected = sc.as_ref().map(|sc| LagProblem::of(sc, thrust)).transpose()?;
            same_problem(path, &c.problem, expected.as_ref())?;
            let r = check_lag(&c).with_context(|| format!("{}", path.display()))?;
            say!("{}: lag-aware law, {scenario_note}: {}", path.display(), describe(&c.problem.base, &c.problem));
            say!(
                "{}: holds for the lag-aware law at k5 = {}, k6 = {}, k7 = {}, gamma = {}, tau_m = {} s, speeds {}-{} rad/s: every state with V3 < {:.6e} (rotor speeds inside their limits) commands rotor targets inside the limits (leaves: {} attainable, {} at level, {} outside; {:.2} s)",
                path.display(),
                c.problem.base.k5,
                c.problem.base.k6,
                c.problem.k7,
                c.problem.gamma,
                c.problem.tau_m,
                c.problem.speed_min,
                c.problem.speed_max,
                r.level,
                r.claims[1],
                r.claims[2],
                r.claims[0],
                start.elapsed().as_secs_f64()
            );
        }
        Some(LAG_SAT_KIND) => {
            let c: LagSatCertificate = serde_json::from_str(&text)
                .with_context(|| format!("{}: not a lag-aware c*_sat certificate", path.display()))?;
            let beta = a.beta.unwrap_or(quadstep::study::roa::lag::DEFAULT_BETA);
            let expected = sc.as_ref().map(|sc| LagSatProblem::of(sc, thrust, beta)).transpose()?;
            same_problem(path, &c.problem, expected.as_ref())?;
            let r = check_lag_sat(&c).with_context(|| format!("{}", path.display()))?;
            say!("{}: lag-aware law, {scenario_note}: {}", path.display(), describe(&c.problem.lag.base, &c.problem));
            let p = &c.problem.lag;
            say!(
                "{}: holds for the lag-aware law at k5 = {}, k6 = {}, k7 = {}, gamma = {}, tau_m = {} s, speeds {}-{} rad/s, beta = {}: at every state with V4 = V3 + beta/2 d^2 < {:.6e} (rotor speeds inside their limits) but the equilibrium, the rotor targets lie inside the limits or V4_dot < 0 with the delivered rates (leaves: {} attainable, {} decreasing, {} at level, {} outside; {:.2} s)",
                path.display(),
                p.base.k5,
                p.base.k6,
                p.k7,
                p.gamma,
                p.tau_m,
                p.speed_min,
                p.speed_max,
                c.problem.beta,
                r.level,
                r.claims[1],
                r.claims[3],
                r.claims[2],
                r.claims[0],
                start.elapsed().as_secs_f64()
            );
        }
        other => bail!(
            "{}: kind {:?} is not a certificate: expected {FREE_KIND:?}, {SAT_KIND:?}, {LAG_KIND:?} or {LAG_SAT_KIND:?}",
            path.display(),
            other.unwrap_or("(none)")
        ),
    }
    Ok(())
}

pub fn roa(a: &RoaArgs) -> Result<()> {
    // An option that would be ignored is refused (clap refuses the search options beside --check).
    if a.check.is_some() && a.thrust.is_some() && a.config.config.is_none() {
        bail!(
            "--thrust with --check compares the certificate with a scenario's problem at that thrust: give --config too"
        );
    }
    if let Some(beta) = a.beta
        && !(beta.is_finite() && beta > 0.0)
    {
        bail!("--beta {beta} is not allowed: the thrust error's weight in V4 must be finite and > 0 (1/N^2)");
    }
    if a.beta.is_some() && a.check.is_some() && a.config.config.is_none() {
        bail!("--beta with --check compares the certificate with a scenario's problem at that beta: give --config too");
    }
    if a.beta.is_some() && a.law == RoaLaw::Corrected && a.check.is_none() {
        bail!("--beta weighs the thrust error of the lag-aware law's V4: give --law lag-aware, or leave --beta out");
    }
    if let Some(p) = &a.check {
        return check_file(p, a);
    }
    let sc = a.config.load()?;
    let thrust = a.thrust.as_deref().map(parse_thrust).transpose()?;
    if a.law == RoaLaw::LagAware {
        return roa_lag(a, &sc, thrust);
    }
    let s = CellSettings {
        free: settings(a.boxes.unwrap_or(4_000_000), a.gap)?,
        sat: settings(a.sat_boxes.unwrap_or(4_000_000), a.gap)?,
        sat_cap: quadstep::study::roa::MAX_LEVEL,
    };
    let free_path = a.out.join(quadstep::report::roa::FREE_CERTIFICATE);
    let sat_path = a.out.join(quadstep::report::roa::SAT_CERTIFICATE);
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let (mut ff, mut fs) =
        (AtomicFile::create(&free_path, &a.config.inputs())?, AtomicFile::create(&sat_path, &a.config.inputs())?);
    let c = certify_cell(&sc, thrust, &s)?;
    for (level, name, up, secs, boxes) in [
        (c.free.certificate.level, "c*_free", c.free.upper, c.free_seconds, c.free.boxes),
        (c.sat.certificate.level, "c*_sat", c.sat.upper, c.sat_seconds, c.sat.boxes),
    ] {
        let (deg, rate) = plain_terms(&sc, level);
        say!(
            "{name} = {level:.6e} (a state outside at V2 = {up:.4e}): from rest up to {deg:.2} deg of attitude error, at zero error up to {rate:.3} rad/s; {boxes} boxes, {:.1} s, re-checked in {:.1} s",
            secs.0,
            secs.1
        );
    }
    use std::io::Write as _;
    ff.write_all(serde_json::to_string(&c.free.certificate)?.as_bytes())?;
    fs.write_all(serde_json::to_string(&c.sat.certificate)?.as_bytes())?;
    ff.commit()?;
    fs.commit()?;
    say!("certificates: {} and {} (re-check with quadstep roa --check FILE)", free_path.display(), sat_path.display());
    Ok(())
}

fn roa_lag(a: &RoaArgs, sc: &quadstep::params::Scenario, thrust: Option<[f64; 2]>) -> Result<()> {
    let s = settings(a.boxes.unwrap_or(1_000_000), a.gap)?;
    let s_sat = settings(a.sat_boxes.unwrap_or(1_000_000), a.gap)?;
    // Its value was checked by roa before any work.
    let beta = a.beta.unwrap_or(quadstep::study::roa::lag::DEFAULT_BETA);
    if sc.vehicle().tau_m <= 0.0 {
        bail!(
            "the scenario's vehicle.tau_m is 0: the lag-aware law needs a motor lag (give a scenario with tau_m > 0)"
        );
    }
    let path = a.out.join(quadstep::report::roa::LAG_CERTIFICATE);
    let sat_path = a.out.join(quadstep::report::roa::LAG_SAT_CERTIFICATE);
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let mut f = AtomicFile::create(&path, &a.config.inputs())?;
    let mut fs = AtomicFile::create(&sat_path, &a.config.inputs())?;
    let (level, checked, secs) = certify_lag_cell(sc, thrust, &s)?;
    let lv = level.certificate.level;
    let (deg, rate) = plain_terms(sc, lv);
    say!(
        "c*_lag = {lv:.6e} (a state outside at V3 = {:.4e}): with z3 = 0, from rest up to {deg:.2} deg of attitude error, at zero error up to {rate:.3} rad/s; {} boxes ({} leaves attainable), {:.1} s, re-checked in {:.1} s",
        level.upper,
        level.boxes,
        checked.claims[1],
        secs.0,
        secs.1
    );
    let (sat, sat_checked, sat_secs) = certify_lag_sat_cell(sc, thrust, beta, quadstep::study::roa::MAX_LEVEL, &s_sat)?;
    let ls = sat.certificate.level;
    let (deg, rate) = plain_terms(sc, ls);
    say!(
        "c*_sat = {ls:.6e} of V4 = V3 + {}/2 d^2 ({}): with z3 = 0 and d = 0, from rest up to {deg:.2} deg, at zero error up to {rate:.3} rad/s; {} boxes ({} leaves attainable, {} decreasing), {:.1} s, re-checked in {:.1} s",
        beta,
        match sat.counterexample {
            Some(_) => format!("a state where V4 rises at V4 = {:.4e}", sat.upper),
            None => format!("no state where V4 rises found below {:.4e}", sat.upper),
        },
        sat.boxes,
        sat_checked.claims[1],
        sat_checked.claims[3],
        sat_secs.0,
        sat_secs.1
    );
    use std::io::Write as _;
    f.write_all(serde_json::to_string(&level.certificate)?.as_bytes())?;
    fs.write_all(serde_json::to_string(&sat.certificate)?.as_bytes())?;
    f.commit()?;
    fs.commit()?;
    say!("certificates: {} and {} (re-check with quadstep roa --check FILE)", path.display(), sat_path.display());
    Ok(())
}

/// The options of `quadstep report roa`.
#[derive(clap::Args)]
pub struct ReportArgs {
    #[command(flatten)]
    pub config: ConfigArg,
    /// Output directory.
    #[arg(long, default_value = "reports/roa")]
    pub out: PathBuf,
    #[command(flatten)]
    pub study: StudyArgs,
}

pub fn report_roa(a: &ReportArgs) -> Result<()> {
    let sc = a.config.load()?;
    let dir = ReportDir::prepare(&a.out, &a.config.inputs())?;
    start_threads(a.study.threads)?;
    let s = StudySettings::default();
    let g = sc.gain_region();
    // The cell, the samples, two slices, the lag-aware cell with its slices; two sweeps and the certified cells; the
    // lag-aware sweep and its sub-grid.
    let (n, sub) = (g.k5_points * g.k6_points, g.k5_points.div_ceil(s.sat_every) * g.k6_points.div_ceil(s.sat_every));
    let bar = progress_bar(a.study.quiet, (6 + 3 * n + sub) as u64, "{bar:40} {pos}/{len} steps, eta {eta}");
    let start = std::time::Instant::now();
    let study = roa_study(&sc, &s, &|| bar.inc(1))?;
    bar.finish_and_clear();
    let wall = start.elapsed().as_secs_f64();
    let files = quadstep::report::roa::render(&sc, &study, wall, &super::command_line())?;
    dir.commit(&files).with_context(|| format!("writing the report into {}", a.out.display()))?;
    say!(
        "c*_free = {:.4e}, c*_sat = {:.4e}{}; report: {} ({wall:.1} s)",
        study.cell.free.certificate.level,
        study.cell.sat.certificate.level,
        study.lag.as_ref().map_or(String::new(), |l| format!(", lag-aware c*_lag = {:.4e}", l.level.certificate.level)),
        a.out.join("README.md").display()
    );
    Ok(())
}
