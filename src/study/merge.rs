//! Shard results are untrusted input: a shard file may be damaged, truncated
//! or edited. Before one is merged, every field is checked against the study
//! it claims to belong to (the scenario it names by hash): its speeds, seeds,
//! bin layout, which runs its shards own, each run's seed, the statistics'
//! counts against the steps flown. Merging itself uses overflow-checked sums.

use std::collections::HashSet;

use crate::control::LawKind;
use crate::params::{Override, Scenario};
use crate::sim::seed::run_seed;
use crate::study::StudyError;
use crate::study::monte_carlo::{StudyResult, audit_run, bin_count, monte_carlo};
use crate::study::shard::{MergeError, Shard, pick_at_random};

/// The largest shard count accepted (one run per shard at the largest study).
pub const MAX_SHARDS: usize = 10_000_000;
/// The largest thread count a shard may record.
pub const MAX_THREADS: usize = 1 << 16;

fn bad(field: impl Into<String>, found: impl std::fmt::Display, expected: impl Into<String>) -> MergeError {
    MergeError::Invalid { field: field.into(), found: found.to_string(), expected: expected.into() }
}

impl StudyResult {
    /// Check a shard result (or a merged one) against the study it claims to
    /// be part of: `scenario` is the configuration it names (law and runs per
    /// speed included), which must hash to its `config_hash`.
    pub fn check_shard(&self, scenario: &Scenario) -> Result<(), MergeError> {
        if self.config_hash != scenario.config_hash() {
            return Err(bad(
                "config_hash",
                &self.config_hash,
                format!("{} (the scenario given)", scenario.config_hash()),
            ));
        }
        let mc = scenario.monte_carlo();
        let speeds = &scenario.mission().speeds;
        if &self.speeds != speeds {
            return Err(bad("speeds", format!("{:?}", self.speeds), format!("{speeds:?}")));
        }
        if self.runs_per_speed != mc.runs {
            return Err(bad("runs_per_speed", self.runs_per_speed, mc.runs.to_string()));
        }
        if self.seed != mc.seed {
            return Err(bad("seed", self.seed, mc.seed.to_string()));
        }
        if self.bin_width != mc.bin_width {
            return Err(bad("bin_width", self.bin_width, mc.bin_width.to_string()));
        }
        let jobs = speeds.len() * mc.runs;
        if self.shard_count == 0 || self.shard_count > MAX_SHARDS.min(jobs.max(1)) {
            return Err(bad("shard_count", self.shard_count, format!("1..={}", MAX_SHARDS.min(jobs.max(1)))));
        }
        let mut seen = HashSet::new();
        for &s in &self.shards {
            if s >= self.shard_count || !seen.insert(s) {
                return Err(bad("shards", format!("{:?}", self.shards), "distinct indices below shard_count"));
            }
        }
        if self.shards.is_empty() {
            return Err(bad("shards", "[]", "at least one shard index"));
        }
        // Job j belongs to shard j mod shard_count.
        let owned = |speed_index: usize, run: usize| seen.contains(&((speed_index * mc.runs + run) % self.shard_count));
        // Bins: one list per speed, of the length the study gives that speed.
        if self.bins.len() != speeds.len() {
            return Err(bad("bins", format!("{} speed lists", self.bins.len()), format!("{}", speeds.len())));
        }
        for (si, (&v, bins)) in speeds.iter().zip(&self.bins).enumerate() {
            let n = bin_count(scenario, v).map_err(|e| bad("speeds", v, e.to_string()))?;
            if bins.len() != n {
                return Err(bad(format!("bins[{si}]"), format!("{} bins", bins.len()), format!("{n} bins")));
            }
        }
        // Runs: exactly the jobs the shards own, each once, with its own seed.
        let expected: usize = self.shards.iter().map(|&i| Shard { index: i, count: self.shard_count }.jobs(jobs)).sum();
        if self.runs.len() != expected {
            return Err(bad(
                "runs",
                format!("{} records", self.runs.len()),
                format!("{expected} (the runs its shards own)"),
            ));
        }
        let mut runs_seen = HashSet::new();
        let mut runs_per_speed = vec![0u64; speeds.len()];
        for (k, r) in self.runs.iter().enumerate() {
            let field = format!("runs[{k}]");
            if r.speed_index >= speeds.len() || r.run >= mc.runs {
                return Err(bad(field, format!("speed {} run {}", r.speed_index, r.run), "a run of this study"));
            }
            if !owned(r.speed_index, r.run) || !runs_seen.insert((r.speed_index, r.run)) {
                return Err(bad(field, format!("speed {} run {}", r.speed_index, r.run), "a run its shards own, once"));
            }
            let seed = run_seed(mc.seed, r.speed_index, r.run);
            if r.seed != seed {
                return Err(bad(format!("{field}.seed"), r.seed, seed.to_string()));
            }
            let figures = [r.peak_phi_deg, r.rms_path_deviation, r.max_path_deviation, r.time_saturated];
            if figures.iter().any(|x| !(x.is_finite() && *x >= 0.0)) || r.time_to_p5.is_some_and(|t| !t.is_finite()) {
                return Err(bad(field, "a negative or non-finite figure", "finite figures >= 0"));
            }
            runs_per_speed[r.speed_index] += 1;
        }
        // Statistics: every bin's three accumulators count the same samples,
        // no bin more than one per run, and all bins together the steps flown.
        let mut samples = 0u64;
        for (si, bins) in self.bins.iter().enumerate() {
            for (b, st) in bins.iter().enumerate() {
                let field = format!("bins[{si}][{b}]");
                let n = st.phi_deg.n;
                if st.position_error.n != n || st.saturated.n != n {
                    return Err(bad(field, "accumulators of different counts", "one count per bin"));
                }
                if [st.phi_deg, st.position_error, st.saturated].iter().any(|m| !m.is_consistent()) {
                    return Err(bad(field, "sums impossible for their count", "sums of clamped samples"));
                }
                let per_bin = (mc.bin_width * scenario.sim().control_rate_hz).ceil() as u64 + 1;
                if n > runs_per_speed[si].saturating_mul(per_bin) {
                    return Err(bad(field, n, format!("at most {per_bin} samples per run")));
                }
                samples = samples.saturating_add(n);
            }
        }
        if samples != self.steps {
            return Err(bad("steps", self.steps, format!("{samples} (the samples in its bins)")));
        }
        for (k, p) in self.paths.iter().enumerate() {
            if p.speed_index >= speeds.len() || p.run != 0 || !owned(p.speed_index, p.run) {
                return Err(bad(
                    format!("paths[{k}]"),
                    format!("speed {} run {}", p.speed_index, p.run),
                    "run 0 of a speed its shards own",
                ));
            }
            if p.points.iter().flatten().any(|x| !x.is_finite()) {
                return Err(bad(format!("paths[{k}]"), "a non-finite point", "finite positions"));
            }
        }
        // Figure 6's paths: run 0 of every speed the shard owns, each once, none dropped.
        let expected: Vec<usize> = (0..speeds.len()).filter(|&si| mc.runs > 0 && owned(si, 0)).collect();
        let mut found: Vec<usize> = self.paths.iter().map(|p| p.speed_index).collect();
        found.sort_unstable();
        if found != expected {
            return Err(bad(
                "paths",
                format!("paths of speeds {found:?}"),
                format!("one path per speed whose run 0 the shard owns: speeds {expected:?}"),
            ));
        }
        if !(self.wall_seconds.is_finite()
            && (0.0..=crate::study::verify::search::MAX_WALL_SECONDS).contains(&self.wall_seconds))
        {
            return Err(bad("wall_seconds", crate::units::readable(self.wall_seconds), "a time from 0 to 1e9 s"));
        }
        if self.threads > MAX_THREADS {
            return Err(bad("threads", self.threads, format!("0 (not recorded) to {MAX_THREADS}")));
        }
        Ok(())
    }
}

/// Admit a Monte Carlo shard result (read from a file) to the merge of the
/// study of `base`: its law must be a built-in one, and `base` with that
/// law and the shard's runs per speed must hash to the shard's
/// configuration and pass [`StudyResult::check_shard`]. Returns that
/// scenario, the one its runs are flown again on.
pub fn admit(r: &StudyResult, base: &Scenario) -> Result<Scenario, MergeError> {
    let law: LawKind = r.law.builtin().ok_or_else(|| MergeError::NotBuiltin {
        law: r.law.to_string(),
        allowed: LawKind::ALL.map(LawKind::name).join(", "),
    })?;
    let sc = base
        .with(&[Override::Law(law), Override::Runs(r.runs_per_speed)])
        .map_err(|e| MergeError::Runs { runs: r.runs_per_speed, reason: e.to_string() })?;
    if sc.config_hash() != r.config_hash {
        return Err(MergeError::OtherConfiguration {
            law: r.law.to_string(),
            found: r.config_hash.clone(),
            origin: base.origin().to_string(),
            expected: sc.config_hash(),
        });
    }
    r.check_shard(&sc).map_err(|e| MergeError::Damaged(Box::new(e)))?;
    Ok(sc)
}

/// Fly `audit` runs of an admitted shard `r` again on its scenario `sc`
/// ([`admit`]), picked where the shard's writer cannot predict them, and
/// compare each with its record to the bit ([`audit_run`]); an audit that
/// covers the whole shard flies it all again and compares everything, bins
/// and paths included. Returns the runs flown again.
pub fn audit(sc: &Scenario, r: &StudyResult, audit: usize) -> Result<usize, StudyError> {
    if audit > 0 && audit >= r.runs.len() {
        let shard = Shard { index: r.shards.first().copied().unwrap_or(0), count: r.shard_count };
        let again = monte_carlo(sc, shard, &|| {})?;
        if !again.same_statistics(r) {
            return Err(MergeError::DoesNotReplay("runs, bins (Figure 5) or paths (Figure 6)").into());
        }
        return Ok(r.runs.len());
    }
    let picked = pick_at_random(audit, r.runs.len());
    for &k in &picked {
        let rec = &r.runs[k];
        let path = r.paths.iter().find(|p| p.speed_index == rec.speed_index && p.run == rec.run);
        audit_run(sc, rec, path)?;
    }
    Ok(picked.len())
}

/// Merge admitted shard results of one or more laws ([`StudyResult::merge_studies`]),
/// every law flown with the same runs per speed (one report compares laws on the same runs).
pub fn merge_laws(parts: Vec<StudyResult>) -> Result<Vec<StudyResult>, MergeError> {
    let merged = StudyResult::merge_studies(parts)?;
    if let Some(r) = merged.iter().find(|r| r.runs_per_speed != merged[0].runs_per_speed) {
        return Err(MergeError::UnequalRuns {
            first: merged[0].law.to_string(),
            first_runs: merged[0].runs_per_speed,
            other: r.law.to_string(),
            other_runs: r.runs_per_speed,
        });
    }
    Ok(merged)
}
