//! The report's section on the certified envelope of the corrected law.

use crate::report::page::Page;
use crate::study::roa::campaign::{E1, E2, EnvelopeCell, PILOT_BOXES, PILOT_SCALE, TRIED_SCALES, TunedEnvelope};
use crate::study::roa::envelope::{DELIVERY_TOLERANCE, MAX_SWITCHES, SEARCH_SWITCHES, SHARD_DEPTH, Z_LEAD};

use super::{ENVELOPE_CERTIFICATE, TUNED_ENVELOPE_CERTIFICATE};

fn converged(states: &[crate::study::roa::sampled::SampledState]) -> (usize, usize) {
    (states.iter().filter(|s| s.converged).count(), states.len())
}

/// The section, with the certificate's size in bytes.
pub(super) fn section(md: &mut Page, cell: &EnvelopeCell, certificate_bytes: usize, threads: usize) {
    let l = &cell.largest;
    let c = &l.certificate;
    let env = c.envelope;
    let k = &cell.checked.claims;
    md.section("The certified envelope");
    md.line(format_args!(
        "**Theorem** (src/study/roa/envelope.rs). Take the corrected law at k5 = {}, k6 = {} with the assumptions of the \
         theorem above (constant `q_d` with `e4 >= 0`, no lag, no noise, the exact model, hover thrust), and the torque \
         the allocator's QP delivers (`{}`: its exact minimiser, to {:e} of each torque axis' full scale; the law's torque \
         exactly where the rotors can give it). Then `V2_dot < 0` at every state of `{{V2 < {:.4e}}}` but the \
         equilibrium, so that set is forward invariant and attracting, and it holds the envelope: **every state with an \
         attitude error of at most {:.2} deg about any axis and body rates of at most {:.3} rad/s on each body axis \
         converges to the desired attitude**.\n",
        c.problem.k5,
        c.problem.k6,
        c.allocator.name(),
        DELIVERY_TOLERANCE,
        c.level,
        env.attitude_deg,
        env.rate
    ));
    md.line(format_args!(
        "How it is proved: a box of the level set is decreasing when the QP's active set, guessed from the float solver \
         at the box's centre, is proved over the whole box (the KKT system's inverse with a rigorous error bound; its \
         multipliers and the other constraints' margins enclosed by the mean-value form), or when up to \
         {SEARCH_SWITCHES} constraints switch inside the box and every set they can form is proved the same way (a \
         lemma on the reduced QP, in src/study/roa/v2/active_set.rs; the search splits a box where more would \
         switch, and the check accepts up to {MAX_SWITCHES}), or, where the rotors are only just saturated, from the demand scaled \
         until the rotors can give it (a feasible point bounds the minimiser's torque error), or, through any number \
         of switches inside the box, from the torque error at the box's centre (proved by its active set there) plus \
         the hull of every active set's derivative of the delivered torque in the demand, times the demand's change \
         over the box (the minimiser is a continuous selection of those affine pieces, so along a segment of demands \
         its derivative is one of theirs almost everywhere). Each set that can switch in is bounded only over the \
         part of the box where its own conditions hold (weak duality: `V2_dot + mu h` for a condition `h >= 0`), and \
         the level set's partition halves each `z_i` {} more times than each `e_i`, since the bound is far more \
         sensitive to the rates. The earlier c*_sat \
         certificate of `exact` enclosed the delivered torque only by its property (each axis between zero and the \
         demand), which allows zero torque, so it could not prove a saturated box decreasing; this one can.\n",
        c.z_lead
    ));
    md.line(format_args!(
        "| envelope certified | V2 level (lower bound) | lowest V2 of a state where V2 rises (upper bound) | boxes | leaves: attainable / decreasing / at level | envelope leaves: inside / outside | search (s) | check (s) | certificate |"
    ));
    md.line(format_args!("|---|---|---|---|---|---|---|---|---|"));
    md.line(format_args!(
        "| {:.2} deg, {:.3} rad/s ({:.1} % of E1's bounds) | {:.4e} | {} | {} | {} / {} / {} | {} / {} | {:.1} | {:.1} | [{ENVELOPE_CERTIFICATE}]({ENVELOPE_CERTIFICATE}) ({} kB) |",
        env.attitude_deg,
        env.rate,
        100.0 * l.scale,
        c.level,
        l.counterexample.map_or(format!("none found below {:.4e}", l.upper), |_| format!("{:.4e}", l.upper)),
        l.boxes,
        k.attainable,
        k.decreasing,
        k.at_level,
        cell.checked.containment_leaves[0],
        cell.checked.containment_leaves[1],
        cell.seconds.0,
        cell.seconds.1,
        certificate_bytes / 1000
    ));
    let (a, n) = converged(&cell.flown);
    let (a1, n1) = converged(&cell.flown_e1);
    let (n1v, n2v) = cell.v2_needed;
    let e2_text = if n2v > l.upper && l.counterexample.is_some() {
        format!(
            "E2 = {{{} deg, {} rad/s}} reaches V2 = {n2v:.4e} and is beyond any level set of V2: V2 rises with the \
             allocator's torque at V2 = {:.4e} (the lowest such state found among rays and random states), so E2 needs \
             a richer Lyapunov function or reachability into this level, which this report does not have.",
            E2.attitude_deg, E2.rate, l.upper
        )
    } else {
        format!(
            "E2 = {{{} deg, {} rad/s}} reaches V2 = {n2v:.4e}, which is not certified here; no state where V2 rises \
             was found below {:.4e}, so a level set of V2 may hold it, with more boxes.",
            E2.attitude_deg, E2.rate, l.upper
        )
    };
    match &cell.e1_refused {
        None => {
            md.line(format_args!(
                "\n**E1 = {{{} deg, {} rad/s}} is certified** (the issue's minimum): the level set that holds it \
             (V2 < {:.4e}, its largest V2 over E1's extreme points raised by 0.2 %; V2 is convex and E1 a ball of \
             attitudes times a box of rates) is proved, each of its {} subtrees closing within {} boxes, in {:.1} s on \
             {threads} threads; the check re-proves every leaf in {:.1} s. Of {} states drawn uniformly in E1 and flown 4 s as the sampled \
             estimate's, {} converge. {e2_text} Larger envelopes are a matter of boxes, which shard: `quadstep roa \
             --envelope DEG:RAD_S --shard i/N` proves every N-th of the level set's subtrees at the level that holds \
             that envelope, and `quadstep roa --merge SHARD...` joins them into one certificate and re-checks it.\n",
                E1.attitude_deg,
                E1.rate,
                c.level,
                1usize << SHARD_DEPTH,
                cell.e1_boxes,
                cell.seconds.0,
                cell.seconds.1,
                n + n1,
                a + a1,
            ));
        }
        Some(why) => {
            md.line(format_args!(
                "\nThe search {} on {threads} threads; its envelope is the largest of E1's shape (attitude and rate \
                 scaled together, to 0.1 %) whose states all lie in the certified level. Of {n} states drawn uniformly \
                 in it and flown 4 s as the sampled estimate's, {a} converge.\n",
                if l.budget_hit {
                    format!("stopped on its budget of {} boxes", l.boxes)
                } else {
                    "closed its gap".to_string()
                }
            ));
            md.line(format_args!(
                "**Not reached: E1 = {{{} deg, {} rad/s}}** (the issue's minimum) is not certified: {why}. Its states \
                 reach V2 = {n1v:.4e} ({:.1} times the level certified here). Of {n1} states drawn in E1 and flown, \
                 {a1} converge. {}{e2_text}\n",
                E1.attitude_deg,
                E1.rate,
                n1v / c.level,
                match cell.yaw_coupling {
                    Some(y) => format!(
                        "Where the rotors saturate the boxes must be small: the proof through any number of switches \
                         bounds the torque's change by the hull of every active set's derivative, which is wide (a \
                         change of roll or pitch demand may move the yaw torque by up to {y:.2} times as much, where \
                         the allocator gives up yaw for roll). "
                    ),
                    None => String::new(),
                },
            ));
        }
    }
}

/// The lag-aware law's line.
pub(super) fn lag_note(md: &mut Page) {
    md.line(format_args!(
        "The lag-aware law's envelope is not certified here, at the paper's gains or at the tuned ones \
         (reports/tuning/lag-aware-20ms.toml): its V3 and V4 level sets stop at c*_lag and its c*_sat (below), where \
         the rotors' rate limit binds, and `quadstep roa --envelope` refuses `--law lag-aware`.\n"
    ));
}

/// The subsection on the tuned gains' envelope, with its certificate's size in bytes.
pub(super) fn tuned_section(md: &mut Page, t: &TunedEnvelope, certificate_bytes: usize, threads: usize) {
    md.section("The envelope of the tuned gains");
    let pilot: Vec<String> = t
        .pilot
        .iter()
        .map(|(l, n)| match n {
            Some(n) => format!("{l}: {n} boxes"),
            None => format!("{l}: not within {PILOT_BOXES} boxes per subtree"),
        })
        .collect();
    md.line(format_args!(
        "The corrected law tuned by `quadstep report tuning` ({}: k5 = {:.4}, k6 = {:.4}), under the same theorem (no lag, \
         no noise, the exact model, hover thrust, the default allocator's QP): the tuning judged these gains with a \
         20 ms rotor lag; the certificate is of the lag-free model. The split rule's lead is chosen by a pilot that \
         certifies {PILOT_SCALE} times E1 at each lead ({}): lead {} here, where the paper's gains take {}. Each of \
         E1's scales {} is tried largest first, each of its {} subtrees with at most {} boxes; a scale whose level \
         reaches the lowest state found where V2 rises (V2 = {:.4e}) is refused without a search.\n",
        t.source,
        t.k5,
        t.k6,
        pilot.join(", "),
        t.z_lead,
        Z_LEAD,
        TRIED_SCALES.map(|s| format!("{s}")).join(", "),
        1usize << SHARD_DEPTH,
        t.max_boxes,
        t.rising
    ));
    md.line(format_args!("| scale of E1 | envelope | result |"));
    md.line(format_args!("|---|---|---|"));
    for (scale, why) in &t.tried {
        let env = E1.scaled(*scale);
        md.line(format_args!(
            "| {scale} | {:.2} deg, {:.3} rad/s | {} |",
            env.attitude_deg,
            env.rate,
            why.as_deref().map_or("certified".to_string(), |w| format!("not certified: {w}"))
        ));
    }
    match &t.certified {
        Some(c) => {
            let env = c.certificate.envelope;
            let (a, n) = converged(&c.flown);
            let k = &c.checked.claims;
            md.line(format_args!(
                "\n**Certified for the tuned gains: every state with an attitude error of at most {:.2} deg and body \
                 rates of at most {:.3} rad/s on each axis converges**, in V2 < {:.4e}: {} boxes (leaves {} attainable, \
                 {} decreasing, {} at level), searched in {:.1} s on {threads} threads and re-checked in {:.1} s \
                 ([{TUNED_ENVELOPE_CERTIFICATE}]({TUNED_ENVELOPE_CERTIFICATE}), {} kB; `quadstep roa --check` re-proves \
                 it, and with `--config {}` refuses it for any other problem). Of {n} states drawn uniformly in it \
                 and flown 4 s, {a} converge. {}\n",
                env.attitude_deg,
                env.rate,
                c.certificate.level,
                c.boxes,
                k.attainable,
                k.decreasing,
                k.at_level,
                c.seconds.0,
                c.seconds.1,
                certificate_bytes / 1000,
                t.source,
                // The reason E1 is refused is its row's; the rays' and random states' lowest rising
                // state is named only where it lies inside E1's level set.
                match (t.rising_at, t.tried.first()) {
                    (Some(x), Some((s, Some(_)))) if *s == 1.0 && t.rising < t.e1_level => format!(
                        "E1's level set (V2 < {:.4e}) holds a state where V2 rises with the allocator's torque, at \
                         V2 = {:.4e} and body rates ({:.2}, {:.2}, {:.2}) rad/s.",
                        t.e1_level, t.rising, x[3], x[4], x[5]
                    ),
                    _ => String::new(),
                }
            ));
        }
        None => {
            md.line(format_args!(
                "\n**No envelope of E1's shape is certified for the tuned gains** at the scales tried.\n"
            ));
        }
    }
}
