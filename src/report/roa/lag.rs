//! The roa page's lag-aware section: c*_lag of V3 and c*_sat of V4, their
//! certificates, the sampled estimate and the slices at the scenario's lag.

use super::*;

/// The lag-aware law's section; returns its certificate's JSON.
pub(super) fn lag_section(
    md: &mut Page,
    study: &RoaStudy,
    scenario: &Scenario,
) -> Result<Option<(String, String)>, RenderError> {
    md.blank().section("The lag-aware law");
    let Some(lag) = &study.lag else {
        md.line(format_args!(
            "The scenario has no motor lag (tau_m = 0): the lag-aware law is the corrected law there.\n"
        ));
        return Ok(None);
    };
    let json = serde_json::to_string(&lag.level.certificate).map_err(|e| RenderError::Json(e.to_string()))?;
    let sat_json = serde_json::to_string(&lag.sat.certificate).map_err(|e| RenderError::Json(e.to_string()))?;
    let p = &lag.level.certificate.problem;
    let lv = lag.level.certificate.level;
    md.line(format_args!(
        "**Theorem** (reports/derivation.md, L1-L4). Take the lag-aware law at k5 = {}, k6 = {}, k7 = {}, gamma = {} \
         with rotors of time constant tau_m = {} ms (the law's and the plant's), rotor speeds measured, the nominal \
         model exact, no noise, the law in continuous time, `q_d` constant with `e4 >= 0`, and the thrust held at \
         hover. Write `z3 = tau_r - tau_des`, the rotors' torque minus the corrected law's, and `V3 = V2 + gamma/2 \
         |z3|^2`. If at every state of `{{V3 < c}}` whose rotor speeds lie inside their limits the rotor-speed \
         targets `Omega + tau_m y / (2 Omega)` the law commands (`M y = [0; nu]`) lie inside `[{:.0}, {:.0}]` rpm, \
         then `V3_dot = -k5/2 |eps|^2 - k6 |z2|^2 - gamma k7 |z3|^2` holds there, the set is forward invariant (the \
         speeds cannot leave their limits) and every trajectory that starts in it converges. c*_lag is a certified \
         lower bound of the largest such level (levels up to V3 = 1, as for V2). As for c*_free, the allocator is \
         taken to deliver `y = M^-1 [0; nu]` exactly where it lies in the box (its 1e-9 regulariser moves it by \
         about 1e-9 of itself). The simulator runs the law sampled at {} Hz with the held command's effective time \
         constant `h / (1 - exp(-h / tau_m))`, about `tau_m + h/2`, so its targets reach a few per cent further \
         than the continuous law's: the theorem covers the continuous law, and the sampled rows below marked inside \
         c*_lag are flown by the sampled one.\n",
        p.base.k5,
        p.base.k6,
        p.k7,
        p.gamma,
        p.tau_m * 1e3,
        p.speed_min * crate::units::RAD_S_TO_RPM,
        p.speed_max * crate::units::RAD_S_TO_RPM,
        scenario.sim().control_rate_hz
    ));
    let (deg, rate) = plain_terms(scenario, lv);
    let torque = (2.0 * lv / p.gamma).sqrt();
    md.line(format_args!("| level | certified (lower bound) | lowest V3 of a state found outside it (upper bound) | largest attitude error from rest (z3 = 0) | largest rate at zero error (z3 = 0) | largest torque error at rest | boxes | leaves: attainable / at level / outside | search (s) | check (s) | certificate |"));
    md.line(format_args!("|---|---|---|---|---|---|---|---|---|---|---|"));
    md.line(format_args!("| c*_lag | {lv:.4e} | {:.4e} | {deg:.2} deg | {rate:.3} rad/s | {torque:.4} N m | {} | {} / {} / {} | {:.1} | {:.1} | [{LAG_CERTIFICATE}]({LAG_CERTIFICATE}) ({} kB) |",
        lag.level.upper,
        lag.level.boxes,
        lag.check.claims.attainable,
        lag.check.claims.at_level,
        lag.check.claims.outside,
        lag.seconds.0,
        lag.seconds.1,
        json.len() / 1000));
    let x = lag.level.upper_state;
    md.line(format_args!(
        "\nThe search {} on {} threads (the boxes of one round are proved in parallel; the result does not depend on \
         the thread count). c*_lag is {:.2} times the corrected law's c*_free at the same gains: the third step asks \
         the rotors for torque *rates* `nu` that include `-k7 z3` and the derivative of the corrected law's torque, \
         and at hover a rotor's speed can change by at most `(Omega_max - Omega) / tau_m`. The state found just \
         outside: e = ({:.4}, {:.4}, {:.4}), w = ({:.3}, {:.3}, {:.3}) rad/s, z3 = ({:.4}, {:.4}, {:.4}) N m.\n",
        if lag.level.budget_hit {
            format!(
                "stopped on its budget of {} boxes (after {} boxes of short searches that sized its domain, \
                 bnb::size_domain)",
                study.settings.lag.max_boxes, lag.level.sizing_boxes
            )
        } else {
            gap(study.settings.lag.rel_gap)
        },
        study.threads,
        lv / study.cell.free.certificate.level,
        x[0],
        x[1],
        x[2],
        x[3],
        x[4],
        x[5],
        x[6],
        x[7],
        x[8]
    ));
    let sat = &lag.sat;
    let ls = sat.certificate.level;
    let beta = sat.certificate.problem.beta;
    md.line(format_args!(
        "**Under saturation.** Where the rate box is active, the delivered `M y*` has a thrust component, so the \
         rotors' thrust `f_r` leaves the commanded `f`: a tenth state `d = f_r - f`, whose channel the law commands \
         at `-d / tau_m`. Take `V4 = V3 + beta/2 d^2` (beta = {beta} 1/N^2). With the delivered rate `M y* = [-d / \
         tau_m; nu] + r`, `V4_dot = -k5/2 |eps|^2 - k6 |z2|^2 - gamma k7 |z3|^2 - beta/tau_m d^2 + gamma z3 . r_tau + \
         beta d r_f`. If at every state of `{{V4 < c}}` with speeds inside the limits but the equilibrium the targets \
         lie inside the limits or `V4_dot < 0` with the rates the allocator delivers (its box QP in the rate box, \
         saturated where it must be), the set is forward invariant and every trajectory that starts in it converges \
         to the equilibrium, thrust included. c*_sat is a certified lower bound of the largest such level (up to V4 = \
         1). The residual is bounded through the QP's structure rather than sampled: the solver's optimum is no \
         worse than the demand's own rates clipped to the box, so `|r|_W^2 <= |M (clip(y) - y)|_W^2 + c rho |clip(y) \
         / S|^2`, and the residual terms are at most `|(beta d, gamma z3)|_(W^-1) |r|_W` (Cauchy-Schwarz). One more \
         assumption than c*_lag: the solver returns its QP's minimiser (over the box as it computes it in floats, a \
         few ulps from the exact one); where the targets are attainable, the allocator is taken to deliver them \
         exactly, as for c*_lag.\n"
    ));
    let (deg_s, rate_s) = plain_terms(scenario, ls);
    md.line(format_args!("| level | certified (lower bound) | lowest V4 of a state where it rises (upper bound) | largest attitude error from rest (z3 = 0, d = 0) | largest rate at zero error | largest torque error at rest | largest thrust error at rest | boxes | leaves: attainable / decreasing / at level / outside | search (s) | check (s) | certificate |"));
    md.line(format_args!("|---|---|---|---|---|---|---|---|---|---|---|---|"));
    md.line(format_args!("| c*_sat | {ls:.4e} | {} | {deg_s:.2} deg | {rate_s:.3} rad/s | {:.4} N m | {:.4} N | {} | {} / {} / {} / {} | {:.1} | {:.1} | [{LAG_SAT_CERTIFICATE}]({LAG_SAT_CERTIFICATE}) ({} kB) |",
        match sat.counterexample {
            Some(_) => format!("{:.4e}", sat.upper),
            None => format!("none found below {:.4e}", sat.upper),
        },
        (2.0 * ls / p.gamma).sqrt(),
        (2.0 * ls / beta).sqrt(),
        sat.boxes,
        lag.sat_check.claims.attainable,
        lag.sat_check.claims.decreasing,
        lag.sat_check.claims.at_level,
        lag.sat_check.claims.outside,
        lag.sat_seconds.0,
        lag.sat_seconds.1,
        sat_json.len() / 1000));
    md.line(format_args!(
        "\nThe saturated search {} in ten dimensions `(e, z, z3, d)`. c*_sat is {:.2} times c*_lag: its boxes have one \
         more dimension at the same budget, and its set holds thrust errors that c*_lag's (at hover thrust) does \
         not. Of {} states drawn inside it (speeds inside the limits, V4 in the top quarter of the level), {} have an \
         active rate box{}. {} On the slice `d = 0`, `V4 = V3`, so the sampled rows below mark both levels.{}\n",
        if sat.budget_hit {
            format!(
                "stopped on its budget of {} boxes (after {} boxes of short searches that sized its domain)",
                study.settings.lag_sat.max_boxes, sat.sizing_boxes
            )
        } else {
            gap(study.settings.lag_sat.rel_gap)
        },
        ls / lv,
        lag.sat_sampled.0,
        lag.sat_sampled.1,
        if lag.sat_sampled.1 == 0 {
            ": at these gains the certified set appears to lie inside the attainable one, and its decreasing leaves \
             are boxes whose attainability the intervals could not prove but whose `V4_dot < 0` they could"
        } else {
            ""
        },
        if sat.counterexample.is_some() {
            format!(
                "The lowest V4 found where V4 rises with the delivered rates, {:.3e}, is {:.2} times the lowest V3 \
                 found outside c*_lag: past the first active rate box V4 soon stops falling, so no certificate of \
                 this V4 reaches much beyond c*_lag's upper bound, whatever the budget.",
                sat.upper,
                sat.upper / lag.level.upper
            )
        } else {
            String::new()
        },
        sat.counterexample.map_or(String::new(), |x| format!(
            " A state where V4 rises with the delivered rates: e = ({:.4}, {:.4}, {:.4}), w = ({:.3}, {:.3}, {:.3}) \
             rad/s, z3 = ({:.4}, {:.4}, {:.4}) N m, d = {:.4} N.",
            x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], x[8], x[9]
        ))
    ));
    md.line(format_args!("Sampled estimate: {} states drawn at V3 levels log-uniform in [{:e}, {:e}] (directions in `(e, z, z3)`; a state \
         whose rotor speeds would lie outside the limits is dropped), the rotors started at the speeds that give \
         `tau_des + z3` at hover thrust, each flown {} s with the lag-aware law on the full attitude plant with the \
         scenario's motor lag; without noise, and with sensor noise and disturbances:\n",
        lag.samples.samples, lag.samples.levels.0, lag.samples.levels.1, lag.samples.horizon));
    md.line(format_args!("| V3 level | states | converged, lag, no noise | converged, lag and noise | certified |"));
    md.line(format_args!("|---|---|---|---|---|"));
    let bi = bins(lag.ideal.iter().map(|s| (s.v3, s.converged)), lag.samples.levels, 14);
    let br = bins(lag.realistic.iter().map(|s| (s.v3, s.converged)), lag.samples.levels, 14);
    let first_fail = sampled_rows(md, &bi, &br, &[(lv, "c*_lag"), (ls, "c*_sat")]);
    md.line(format_args!(
        "\n{} {} of the {} states drawn had rotor speeds inside the limits and were flown.",
        match first_fail {
            Some(l) => format!("Every sampled state below V3 = {l:.2e} converges: {:.0} times c*_lag.", l / lv),
            None => "Every sampled state converges, with the lag and with the noise.".to_string(),
        },
        lag.ideal.len(),
        lag.samples.samples
    ));
    md.line(format_args!(
        "\nSlices at `z3 = 0` (the rotors started at the corrected law's torque), each point flown {} s with the \
         lag-aware law and the motor lag, without noise; the curves are the certified level sets on the slice:\n\n\
         ![lag-aware slices](slices-lag.svg)",
        crate::study::roa::campaign::FLIGHT_S
    ));
    if let Some(lg) = &study.grid.lag {
        let sw = &lg.sweep;
        let pts: Vec<(usize, f64)> = lg.levels.iter().enumerate().filter_map(|(i, l)| l.map(|l| (i, l))).collect();
        let best = |only_all: bool| {
            pts.iter()
                .filter(|(i, _)| !only_all || sw.cells[*i].converged == sw.cells[*i].total)
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .map_or("none".to_string(), |&(i, l)| {
                    format!(
                        "{l:.3e} at k5 = {:.2}, k6 = {:.2} ({} of {} initial conditions converge there)",
                        sw.cells[i].k5, sw.cells[i].k6, sw.cells[i].converged, sw.cells[i].total
                    )
                })
        };
        let none = pts.iter().filter(|(_, l)| *l <= 0.0).count();
        md.line(format_args!("\nAcross the gains: c*_lag on every {} point of each axis of the gain-region grid ({} cells, budget {} boxes \
             each, so each level is a lower bound; {none} of them certified no positive level at that budget): {:.0} s \
             on {} threads, over the gain-region sweep of the lag-aware law at tau_m = {} ms on the same grid ({:.0} s). \
             The largest c*_lag: {}. Where every initial condition converges: {}.\n\n![gains-lag](gains-lag.svg)\n",
            ordinal(study.grid.sat_every),
            pts.len(),
            study.settings.grid_lag.max_boxes,
            lg.seconds,
            study.threads,
            sw.tau_m * 1e3,
            lg.sweep_seconds,
            best(false),
            best(true)));
    }
    Ok(Some((json, sat_json)))
}
