//! `quadstep roa` (certify the region of attraction of one gain cell, or
//! re-check a certificate) and `quadstep report roa`.

use std::io::Read as _;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use quadstep::output::{AtomicFile, ReportDir};
use quadstep::study::roa::campaign::{
    CellSettings, StudySettings, certify_cell, certify_lag_cell, certify_lag_sat_cell, plain_terms, roa_study,
};
use quadstep::study::roa::envelope::{
    Envelope, EnvelopeShard, SHARD_DEPTH, certify_envelope, certify_envelope_shard, merge_envelope,
};
use quadstep::study::roa::v2::saturated::AllocatorModel;
use quadstep::study::roa::v3::{DEFAULT_BETA, LAG_SAT_KIND};
use quadstep::study::roa::{AnyCertificate, SearchSettings};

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
    /// Certify an envelope DEG:RAD_S of the corrected law instead: every state with an
    /// attitude error of at most DEG (about any axis) and body rates of at most RAD_S on
    /// each axis converges (a level set of V2 through the allocator's QP). Writes
    /// OUT/envelope.json; --boxes is then each of its 64 subtrees' budget (default 2,000,000).
    #[arg(long, value_name = "DEG:RAD_S", conflicts_with_all = ["check", "sat_boxes", "gap", "merge", "beta"])]
    pub envelope: Option<String>,
    /// With --envelope: prove only shard i of N of the level set's 64 subtrees (a job
    /// array's task i), writing OUT/envelope-shard-i-of-N.json for --merge. With
    /// --check of an envelope certificate: prove the level set's leaves of those
    /// subtrees only, every other check in full (the file is checked once all N are).
    #[arg(long, value_name = "i/N")]
    pub shard: Option<String>,
    /// How many more times the partition halves each body rate than each attitude
    /// coordinate (0 to 16; the certificate states it), for the corrected law's
    /// searches: c*_free and c*_sat (default 0), or an --envelope (default 3).
    /// At the paper's gains 3 suits both (c*_free: 85k boxes against 2.8M at 0);
    /// a law whose torque moves less with the rates (a smaller k6) may close in
    /// fewer boxes with less.
    #[arg(long, value_name = "N", conflicts_with_all = ["check", "merge"])]
    pub z_lead: Option<u32>,
    /// Join the shard files of one --envelope --shard certification into
    /// OUT/envelope.json, re-checked as one certificate before it is written.
    #[arg(long, num_args = 1.., value_name = "SHARD", conflicts_with_all = ["check", "boxes", "sat_boxes", "gap", "law", "thrust", "beta"])]
    pub merge: Vec<PathBuf>,
    /// Directory the certificates are written into.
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

fn check_file(path: &std::path::Path, a: &RoaArgs) -> Result<()> {
    let thrust = a.thrust.as_deref().map(parse_thrust).transpose()?;
    let part = a
        .shard
        .as_deref()
        .map(quadstep::study::shard::Shard::parse)
        .transpose()
        .map_err(|e| anyhow::anyhow!("--shard: {e}"))?
        .unwrap_or(quadstep::study::shard::Shard::ALL);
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
    let cert = AnyCertificate::from_json(&text).with_context(|| format!("{}", path.display()))?;
    // --beta is compared only where it is part of the problem (roa checked its value and --config).
    if let Some(beta) = a.beta
        && cert.kind() != LAG_SAT_KIND
    {
        bail!(
            "--beta {beta} with --check: beta is part of a lag-aware c*_sat certificate's problem only, not of this one"
        );
    }
    // With --config, a certificate of another problem than the scenario's is refused, naming the fields.
    if let Some(sc) = &sc {
        let diff = cert.differences_from(sc, thrust, a.beta.unwrap_or(DEFAULT_BETA))?;
        if !diff.is_empty() {
            bail!(
                "{}: the certificate proves another problem than the scenario's (with --config, at --thrust or hover thrust, and --beta): it differs in {}",
                path.display(),
                diff.join(", ")
            );
        }
    }
    let start = std::time::Instant::now();
    let r = cert.check_part(part).with_context(|| format!("{}", path.display()))?;
    say!("{}: {}, {scenario_note}: {}", path.display(), r.subject, r.problem);
    say!("{}: {} ({}; {:.2} s)", path.display(), r.claim, r.leaves_text, start.elapsed().as_secs_f64());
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
    if let Some(lead) = a.z_lead {
        if a.law == RoaLaw::LagAware {
            bail!(
                "--z-lead applies to the corrected law's searches (c*_free, c*_sat, --envelope): leave it out with --law lag-aware"
            );
        }
        if lead > quadstep::study::roa::MAX_Z_LEAD {
            bail!("--z-lead {lead} is not allowed: 0 to {}", quadstep::study::roa::MAX_Z_LEAD);
        }
    }
    if a.shard.is_some() && a.envelope.is_none() && a.check.is_none() {
        bail!(
            "--shard i/N is a part of an --envelope certification or of a --check of an envelope certificate: give one of them"
        );
    }
    if let Some(p) = &a.check {
        return check_file(p, a);
    }
    if !a.merge.is_empty() {
        return roa_merge(a);
    }
    if let Some(env) = &a.envelope {
        return roa_envelope(a, env);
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
        z_lead: a.z_lead.unwrap_or(0),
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

fn parse_envelope(s: &str) -> Result<Envelope> {
    let (d, r) = s.split_once(':').with_context(|| {
        format!("--envelope {s:?}: expected DEG:RAD_S, e.g. 10:0.3 (attitude error in deg, rate in rad/s)")
    })?;
    let num = |t: &str| t.trim().parse::<f64>().with_context(|| format!("--envelope {s:?}: {t:?} is not a number"));
    let e = Envelope { attitude_deg: num(d)?, rate: num(r)? };
    e.validate().map_err(|err| anyhow::anyhow!("--envelope {s:?}: {err}"))?;
    Ok(e)
}

fn roa_envelope(a: &RoaArgs, env: &str) -> Result<()> {
    let envelope = parse_envelope(env)?;
    if a.law == RoaLaw::LagAware {
        bail!(
            "--envelope certifies the corrected law only: the lag-aware law's envelope is not supported yet (its V3 level sets stop at c*_lag); leave out --law"
        );
    }
    let shard = a
        .shard
        .as_deref()
        .map(quadstep::study::shard::Shard::parse)
        .transpose()
        .map_err(|e| anyhow::anyhow!("--shard: {e}"))?;
    let z_lead = a.z_lead.unwrap_or(quadstep::study::roa::envelope::Z_LEAD);
    let boxes = a.boxes.unwrap_or(2_000_000);
    if !(1..=MAX_BOXES).contains(&boxes) {
        bail!("a box budget of {boxes} is not allowed: 1 to {MAX_BOXES}");
    }
    if let Some(s) = shard
        && s.count > 1usize << SHARD_DEPTH
    {
        bail!(
            "--shard {}/{}: the level set has {} subtrees, so at most {} shards",
            s.index + 1,
            s.count,
            1usize << SHARD_DEPTH,
            1usize << SHARD_DEPTH
        );
    }
    let sc = a.config.load()?;
    let thrust = a.thrust.as_deref().map(parse_thrust).transpose()?;
    let problem = quadstep::study::roa::RoaProblem::of(&sc, thrust)?;
    let alloc = AllocatorModel::of(&sc);
    let path = match shard {
        Some(s) => a.out.join(format!("envelope-shard-{}-of-{}.json", s.index + 1, s.count)),
        None => a.out.join(quadstep::report::roa::ENVELOPE_CERTIFICATE),
    };
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let mut f = AtomicFile::create(&path, &a.config.inputs())?;
    let start = std::time::Instant::now();
    use std::io::Write as _;
    match shard {
        Some(s) => {
            let (part, claims) = certify_envelope_shard(&problem, &alloc, &envelope, s, boxes, z_lead)?;
            say!(
                "shard {}/{}: {} subtrees of {} proved at V2 < {:.6e} ({} decreasing, {} attainable leaves), {:.1} s",
                s.index + 1,
                s.count,
                part.subtrees.len(),
                1usize << SHARD_DEPTH,
                part.level,
                claims.decreasing,
                claims.attainable,
                start.elapsed().as_secs_f64()
            );
            f.write_all(serde_json::to_string(&part)?.as_bytes())?;
        }
        None => {
            let (cert, checked) = certify_envelope(&problem, &alloc, &envelope, boxes, z_lead)?;
            say!(
                "envelope {} deg, {} rad/s certified: V2 < {:.6e} holds it and is invariant and attracting ({} decreasing, {} attainable leaves), {:.1} s with its re-check",
                envelope.attitude_deg,
                envelope.rate,
                cert.level,
                checked.claims.decreasing,
                checked.claims.attainable,
                start.elapsed().as_secs_f64()
            );
            f.write_all(serde_json::to_string(&cert)?.as_bytes())?;
        }
    }
    f.commit()?;
    say!("written: {} (re-check with quadstep roa --check FILE)", path.display());
    Ok(())
}

fn roa_merge(a: &RoaArgs) -> Result<()> {
    let mut shards = Vec::new();
    for p in &a.merge {
        let f = std::fs::File::open(p).with_context(|| format!("cannot read {}", p.display()))?;
        let mut text = String::new();
        f.take(MAX_CERTIFICATE_BYTES + 1)
            .read_to_string(&mut text)
            .with_context(|| format!("reading {}", p.display()))?;
        if text.len() as u64 > MAX_CERTIFICATE_BYTES {
            bail!("{} is larger than {MAX_CERTIFICATE_BYTES} bytes: not an envelope shard", p.display());
        }
        let s: EnvelopeShard = serde_json::from_str(&text).with_context(|| {
            format!("{}: not an envelope shard file (quadstep roa --envelope --shard writes them)", p.display())
        })?;
        shards.push(s);
    }
    if a.config.config.is_some() {
        let sc = a.config.load()?;
        let want = (quadstep::study::roa::RoaProblem::of(&sc, None)?, AllocatorModel::of(&sc));
        if let Some(s) = shards.first()
            && (s.problem != want.0 || s.allocator != want.1)
        {
            bail!(
                "the shards prove another problem than the scenario's (--config): gains, vehicle, thrust or allocator differ"
            );
        }
    }
    let path = a.out.join(quadstep::report::roa::ENVELOPE_CERTIFICATE);
    let mut inputs = a.config.inputs();
    inputs.extend(a.merge.iter().map(PathBuf::as_path));
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let mut f = AtomicFile::create(&path, &inputs)?;
    let start = std::time::Instant::now();
    let (cert, checked) = merge_envelope(&shards)?;
    say!(
        "{} shards joined and re-checked in {:.1} s: envelope {} deg, {} rad/s in V2 < {:.6e} ({} decreasing, {} attainable leaves)",
        shards.len(),
        start.elapsed().as_secs_f64(),
        cert.envelope.attitude_deg,
        cert.envelope.rate,
        cert.level,
        checked.claims.decreasing,
        checked.claims.attainable
    );
    use std::io::Write as _;
    f.write_all(serde_json::to_string(&cert)?.as_bytes())?;
    f.commit()?;
    say!("written: {}", path.display());
    Ok(())
}

fn roa_lag(a: &RoaArgs, sc: &quadstep::params::Scenario, thrust: Option<[f64; 2]>) -> Result<()> {
    let s = settings(a.boxes.unwrap_or(1_000_000), a.gap)?;
    let s_sat = settings(a.sat_boxes.unwrap_or(1_000_000), a.gap)?;
    // Its value was checked by roa before any work.
    let beta = a.beta.unwrap_or(quadstep::study::roa::v3::DEFAULT_BETA);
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
        checked.claims.attainable,
        secs.0,
        secs.1
    );
    // Kept before the saturated search, which can still fail on its own budget.
    use std::io::Write as _;
    f.write_all(serde_json::to_string(&level.certificate)?.as_bytes())?;
    f.commit()?;
    say!("certificate: {} (re-check with quadstep roa --check FILE)", path.display());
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
        sat_checked.claims.attainable,
        sat_checked.claims.decreasing,
        sat_secs.0,
        sat_secs.1
    );
    fs.write_all(serde_json::to_string(&sat.certificate)?.as_bytes())?;
    fs.commit()?;
    say!("certificate: {} (re-check with quadstep roa --check FILE)", sat_path.display());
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
    /// A scenario of tuned gains of the corrected law (`quadstep report tuning`
    /// writes them) whose envelope the report certifies beside the scenario's;
    /// `none` leaves it out. Where the default is not there, it is left out.
    #[arg(long, value_name = "FILE", default_value = TUNED_DEFAULT)]
    pub tuned: PathBuf,
    #[command(flatten)]
    pub study: StudyArgs,
}

/// The tuned corrected law at 20 ms of `quadstep report tuning`.
const TUNED_DEFAULT: &str = "reports/tuning/corrected-20ms.toml";

pub fn report_roa(a: &ReportArgs) -> Result<()> {
    let sc = a.config.load()?;
    let tuned_path = (a.tuned.as_os_str() != "none" && (a.tuned.exists() || a.tuned.as_os_str() != TUNED_DEFAULT))
        .then_some(a.tuned.as_path());
    let tuned = match tuned_path {
        Some(p) => {
            let t = quadstep::params::Scenario::configuration_or_paper(Some(p))
                .with_context(|| format!("--tuned {}", p.display()))?;
            if t.attitude().law != quadstep::control::LawKind::Corrected {
                bail!(
                    "--tuned {}: its law is {}; the envelope is certified for the corrected law only (give a corrected law's gains, or none)",
                    p.display(),
                    t.attitude().law
                );
            }
            Some(t)
        }
        None => None,
    };
    let mut inputs = a.config.inputs();
    inputs.extend(tuned_path);
    let dir = ReportDir::prepare(&a.out, &inputs)?;
    start_threads(a.study.threads)?;
    let s = StudySettings::default();
    let g = sc.gain_region();
    // The cell, the samples, two slices, the envelope, the lag-aware cell with its slices; two sweeps and the certified cells; the
    // lag-aware sweep and its sub-grid.
    let (n, sub) = (g.k5_points * g.k6_points, g.k5_points.div_ceil(s.sat_every) * g.k6_points.div_ceil(s.sat_every));
    let bar = progress_bar(a.study.quiet, (8 + 3 * n + sub) as u64, "{bar:40} {pos}/{len} steps, eta {eta}");
    let source = tuned_path.map(|p| p.display().to_string()).unwrap_or_default();
    let study = roa_study(&sc, tuned.as_ref().map(|t| (t, source.as_str())), &s, &|| bar.inc(1))?;
    bar.finish_and_clear();
    let wall = study.wall_seconds;
    let files = quadstep::report::roa::render(&sc, &study, &super::command_line())?;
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
