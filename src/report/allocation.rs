//! `reports/allocation.md`: how each allocator treats saturating demands,
//! on the standard demand set ([`crate::allocation::standard_demands`]),
//! whether it reverses or enlarges a torque, and how the vehicle flies with
//! it across motor lags (the study in [`crate::study::allocation`]).

use crate::allocation::{AllocStatus, AllocatorKind, Wrench};
use crate::control::LawKind;
use crate::params::Scenario;
use crate::report::page::Page;
use crate::report::svg::{Axes, Svg};
use crate::report::{ReportFile, code_block};
use crate::study::allocation::{AllocationStudy, HoverShare, KINDS, LoopCell, LoopTable, SIGN_DEMANDS, SignCounts};
use crate::units::RAD_S_TO_RPM;

const COLORS: [&str; 4] = ["#1f5fbf", "#7fb3ff", "#d2462d", "#2a9d3a"];
const AXES: [&str; 4] = ["thrust f (N)", "roll tau_x (N m)", "pitch tau_y (N m)", "yaw tau_z (N m)"];
const SWEEPS: [&str; 6] = [
    "hover + roll 0..4 N m",
    "hover + yaw 0..12 N m",
    "thrust 11.8..41.8 N",
    "hover + roll and pitch 0..2.5 N m",
    "thrust 11.8..31.8 N + roll 0..2 + yaw 0..4 N m",
    "thrust 3 N + roll/pitch 0..1.5 + yaw 0..3 N m",
];

const AXIS_NAMES: [&str; 4] = ["thrust", "roll", "pitch", "yaw"];

/// The rotor-failure section: each single failure of the scenario's vehicle
/// and of a hexa- and an octocopter ring with the same arms and rotors.
fn failures(md: &mut Page, scenario: &Scenario, st: &AllocationStudy) {
    let v = scenario.vehicle();
    let a = scenario.allocation();
    let hover = v.mass * v.gravity;
    md.line(format_args!("\n## One rotor out\n\nEach rotor in turn held at 0 rpm (`RotorLimits::with_failed`), the others at \
         {:.0}-{:.0} rpm, the weights above, exact allocator (`allocation::ranges`). Thrust: what it delivers for a \
         thrust beyond reach with zero torque demanded (the torques it then delivers need not be zero); torque ranges: delivered at the hover thrust {hover:.2} N for a demand beyond \
         reach on that axis alone; last column: the axes that give way (achieved off the demand by more than 1e-6 \
         of the axis' full scale) when exactly hover is demanded. With the scenario's allocator `{name}`{note}. The hexa- and octocopter are rings with the \
         vehicle's arm length {arm} m and rotor coefficients, spins alternating, rotor 1 on x_b.\n",
        v.speed_min * RAD_S_TO_RPM,
        v.speed_max * RAD_S_TO_RPM,
        arm = v.arm_length,
        name = a.allocator.name(),
        note = if a.allocator.preserves_torque_signs() {
            ", which never invents a torque: where no speeds give zero torque with thrust, hover's thrust gives way \
             instead (a quadrotor with a rotor out has only zero speeds for zero torque; `exact-wls` keeps thrust \
             and gives up yaw, which is what a rotor-failure controller that lets the vehicle spin needs)"
        } else {
            ""
        }));
    md.line(format_args!("| vehicle | rotor out | thrust at full demand (N) | roll (N m) | pitch (N m) | yaw (N m) | at hover, gives way |\n|---|---|---|---|---|---|---|"));
    for row in &st.rotor_out {
        let r = &row.ranges;
        let gave = r.hover_gives_way.to_string();
        md.line(format_args!(
            "| {} ({} rotors) | {} | {:.2} | {:.3} to {:.3} | {:.3} to {:.3} | {:.3} to {:.3} | {} |",
            row.vehicle,
            row.rotors,
            row.out.map_or("none".to_string(), |i| format!("{}", i + 1)),
            r.thrust_max,
            r.roll.0,
            r.roll.1,
            r.pitch.0,
            r.pitch.1,
            r.yaw.0,
            r.yaw.1,
            if gave.is_empty() { "none".to_string() } else { gave }
        ));
    }
    // Which axis carries the loss at hover with rotor 1 out, soft and near-strict weights.
    let share = |h: &HoverShare| -> (String, &'static str) {
        let rel = h.percent;
        let most = (0..4).max_by(|&i, &j| rel[i].total_cmp(&rel[j])).map_or("none", |k| AXIS_NAMES[k]);
        let text =
            format!("thrust {:.2e} %, roll {:.2e} %, pitch {:.2e} %, yaw {:.2e} %", rel[0], rel[1], rel[2], rel[3]);
        (text, most)
    };
    let strict = st.hover_shares[1].weights;
    let ((soft, soft_most), (hard, hard_most)) = (share(&st.hover_shares[0]), share(&st.hover_shares[1]));
    md.line(format_args!("\nWith rotor 1 of the scenario's vehicle out and `exact-wls`, hover's error relative to each axis' full scale is {soft} with \
         the weights above ({soft_most} gives way most; soft priorities let the other axes share the loss). With \
         near-strict weights {strict:?} it is {hard} ({hard_most} gives way most)."));
}

fn fmt_wrench(x: &Wrench) -> String {
    format!("[{:.3}, {:.3}, {:.3}, {:.3}]", x[0], x[1], x[2], x[3])
}

/// The mechanism section: why the unbounded QP buys roll with yaw, with the
/// vehicle's own numbers.
fn mechanism(md: &mut Page, scenario: &Scenario, st: &AllocationStudy) {
    let v = scenario.vehicle();
    let a = scenario.allocation();
    let scale = st.axis_scale;
    let r0 = &v.geometry.rotors()[0];
    let ratio = r0.k_tau / r0.k_f;
    let w = a.weights;
    // Equal cost: w_x e_x^2 = w_z e_z^2, so one N m of roll buys sqrt(w_x / w_z) N m of yaw.
    let exchange = (w[1] / w[3]).sqrt();
    md.line(format_args!("\n## Why weighted least squares reverses a torque\n\n\
         The unbounded QP (`exact-wls`) minimises `sum_k W_k (achieved_k - demanded_k)^2` over the rotor speeds. \
         Its weights are in the axes' own units (N, N m), and the axes' reach differs: on this vehicle \
         k_tau/k_f = {ratio:.3} m against an arm of {:.3} m, so all rotors at full speed span {:.2} N m of yaw \
         against {:.2} N m of roll (full scales, `QpData::axis_scale`: thrust {:.2} N, roll {:.2}, pitch {:.2}, yaw \
         {:.2} N m). With roll weighted {} and yaw {}, a yaw error of {exchange:.0} N m costs what a roll error of 1 N m \
         costs, and the yaw axis has room for errors that large: the QP gives up yaw torque nobody asked for, of \
         either sign, wherever that buys a little roll, pitch or thrust.\n",
        v.arm_length, scale[3], scale[1], scale[0], scale[1], scale[2], scale[3], w[1], w[3]));
    md.line(format_args!(
        "| demand [f; tau_x, tau_y, tau_z] | allocator | delivered | rotor speeds (rpm) |\n|---|---|---|---|"
    ));
    for case in &st.cases {
        let (what, d) = (&case.what, &case.demand);
        for (k, wrench, speeds) in &case.delivered {
            let rpm: Vec<String> = (0..v.geometry.len()).map(|i| format!("{:.0}", speeds[i] * RAD_S_TO_RPM)).collect();
            md.line(format_args!(
                "| {} ({what}) | {} | {} | {} |",
                fmt_wrench(d),
                k.name(),
                fmt_wrench(wrench),
                rpm.join(", ")
            ));
        }
    }
    let first_wls = st.cases[0].delivered.iter().find(|r| r.0 == AllocatorKind::ExactWls).map_or(f64::NAN, |r| r.1[3]);
    md.line(format_args!(
        "\nAt the first demand the rotors that give roll (on the y_b arm) go to their limits, and to hold thrust near \
         hover (weight {}) the QP slows the other pair: the two pairs spin in opposite senses, so the yaw torque \
         `(k_tau/k_f) (f_1 + f_3 - f_2 - f_4)` swings to {:.2} N m. Holding yaw at zero instead would need the \
         other pair to carry as much thrust as the roll pair, and the QP finds thrust error ({}) dearer than yaw \
         error ({}). At the second demand it goes further and reverses the demanded yaw. In the closed loop \
         (below) that yaw torque spins the vehicle up at every saturated corner; the yaw error it leaves is then \
         part of the attitude error the law answers, with more saturated demands, and the rotors sit pinned at \
         their limits while the vehicle's heading runs away.\n\n\
         The default `exact` solves the same QP with each torque axis bounded between zero and its demand \
         (`TorqueBounds::ZeroToDemand`): an axis that gives way keeps its sign and is never enlarged, an \
         attainable demand is still met exactly (it lies inside the bounds), the weights still set the priority \
         among the axes that give way, and thrust may give way either way. Its exact solver is the same active \
         set method with the axes' bounds in the active set (an active bound shifts the demand the box QP sees; \
         crates/alloc/src/exact.rs), checked against clarabel solving the same constrained problem \
         (tests/allocation_sign.rs).\n",
        w[0], first_wls, w[0], w[3]
    ));
}

fn signs_table(md: &mut Page, counts: &[SignCounts]) {
    md.line(format_args!("\n| allocator | saturating | some axis reversed | some axis enlarged | reversed or enlarged | of them on yaw |\n|---|---|---|---|---|---|"));
    for c in counts {
        md.line(format_args!(
            "| {} | {} | {} | {} | {} ({:.1} %) | {} |",
            c.kind.name(),
            c.saturating,
            c.reversed,
            c.enlarged,
            c.either,
            if c.saturating > 0 { 100.0 * c.either as f64 / c.saturating as f64 } else { 0.0 },
            c.yaw
        ));
    }
}

fn cell_text(c: &LoopCell) -> String {
    match c.peak_phi_deg {
        Some(p) => format!("{p:.1}"),
        None => "diverges".into(),
    }
}

fn loop_section(md: &mut Page, t: &LoopTable) {
    let taus: Vec<String> = t.taus.iter().map(|x| format!("{:.0} ms", x * 1e3)).collect();
    md.line(format_args!(
        "\n## In the closed loop\n\n\
         The paper's mission at {} m/s, seed {}, every uncertainty on (`quadstep simulate --speed {} --seed {} \
         --law L --allocator A` with `rotors.tau_m` set): peak Phi after the first second (deg), or `diverges`; \
         below it the time the demand was not met (s) and the largest yaw rate (rad/s). Only the allocator \
         changes along a column of one law, only the lag along a row.\n",
        t.speed, t.seed, t.speed, t.seed
    ));
    md.line(format_args!("| law | allocator | {} |", taus.join(" | ")));
    md.line(format_args!("|---|---|{}", "---|".repeat(taus.len())));
    for (law, kind, cells) in &t.rows {
        let c: Vec<String> = cells.iter().map(cell_text).collect();
        md.line(format_args!("| {} | {} | {} |", law.name(), kind.name(), c.join(" | ")));
    }
    md.line(format_args!("\n| law | allocator | {} |", taus.join(" | ")));
    md.line(format_args!("|---|---|{}", "---|".repeat(taus.len())));
    for (law, kind, cells) in &t.rows {
        let c: Vec<String> =
            cells.iter().map(|c| format!("{:.2} s, {:.1} rad/s", c.time_saturated, c.max_yaw_rate)).collect();
        md.line(format_args!("| {} | {} | {} |", law.name(), kind.name(), c.join(" | ")));
    }
    // The claim the issue asks to hold: the default no worse than clip (within 1 deg) wherever clip flies.
    let row = |law: LawKind, k: AllocatorKind| t.rows.iter().find(|(l, a, _)| *l == law && *a == k).map(|r| &r.2);
    if let (Some(ex), Some(cl)) =
        (row(LawKind::Corrected, AllocatorKind::Exact), row(LawKind::Corrected, AllocatorKind::Clip))
    {
        let mut worse = Vec::new();
        let mut flown = 0;
        for (i, (e, c)) in ex.iter().zip(cl).enumerate() {
            if let Some(pc) = c.peak_phi_deg {
                flown += 1;
                match e.peak_phi_deg {
                    Some(pe) if pe <= pc + 1.0 => {}
                    _ => worse.push(format!("{} ({} against {pc:.1})", taus[i], cell_text(e))),
                }
            }
        }
        md.line(format_args!(
            "\nThe corrected law with `exact` against `clip` at the {flown} lags where clip flies: {}.",
            if worse.is_empty() {
                "no worse at any (peak Phi within 1 deg of clip's, or lower)".to_string()
            } else {
                format!("**worse** at {}", worse.join(", "))
            }
        ));
    }
}

/// The page and its figure (`allocation.md`, `allocation_errors.svg`).
pub fn render(scenario: &Scenario, st: &AllocationStudy, command: &str) -> Result<Vec<ReportFile>, super::RenderError> {
    let res = &st.sweeps;
    let n = res[0].1.len();
    // Figure: one panel per axis, error (achieved - demanded) against demand index.
    let (pw, ph) = (520.0, 200.0);
    let mut svg = Svg::new(pw + 110.0, 4.0 * (ph + 60.0) + 60.0);
    for (k, name) in AXES.iter().enumerate() {
        let mut lo: f64 = -1e-3;
        let mut hi: f64 = 1e-3;
        for (_, rows) in res {
            for (d, w, _) in rows {
                lo = lo.min(w[k] - d[k]);
                hi = hi.max(w[k] - d[k]);
            }
        }
        let pad = 0.05 * (hi - lo);
        let ax = Axes {
            left: 80.0,
            top: 30.0 + k as f64 * (ph + 60.0),
            width: pw,
            height: ph,
            x: (0.0, (n - 1) as f64),
            y: (lo - pad, hi + pad),
            log_x: false,
            log_y: false,
        };
        svg.axes(&ax, &format!("{name}: achieved - demanded"), "demand index (6 sweeps of 8, see table)", "error");
        for (i, (_, rows)) in res.iter().enumerate() {
            let pts: Vec<(f64, f64)> = rows.iter().enumerate().map(|(j, (d, w, _))| (j as f64, w[k] - d[k])).collect();
            let dash = if i == 1 { Some("4,3") } else { None };
            svg.line(&ax, &pts, COLORS[i], if i == 1 { 1.2 } else { 1.6 }, dash);
        }
    }
    for (i, kind) in KINDS.iter().enumerate() {
        svg.legend(90.0 + i as f64 * 130.0, 4.0 * (ph + 60.0) + 40.0, COLORS[i], kind.name());
    }
    let figure = ReportFile::text("allocation_errors.svg", svg.finish());
    let mut md = Page::new();
    md.line(format_args!("# Rotor allocation under saturation\n\nGenerated by:\n\n{}\n", code_block("sh", command)));
    let gaps: Vec<String> =
        st.reference_gap.iter().map(|(e, c, g)| format!("`{}` and `{}` {:.1e}", e.name(), c.name(), g)).collect();
    md.line(format_args!(
        "Configuration hash `{}`. {} rotors, rotor speeds {:.0}-{:.0} rpm, weights thrust {}, roll {}, pitch {}, \
         yaw {} (roll and pitch over thrust over yaw), regularisation {:e}; the scenario's allocator is `{}`. \
         `exact` (the default) solves the box-constrained weighted least-squares QP in u = w^2 with each torque axis \
         bounded between zero and its demand; `exact-wls` the same QP without those bounds (the default before); \
         `clarabel` and `clarabel-wls` solve the same two problems by interior point, as references (largest \
         achieved-wrench difference relative to full scale over the standard demands and every 50th demand of the \
         sign study: {}); `clip` is the inverse of the mixing matrix clipped to the limits; `px4` is PX4's \
         sequential desaturation with airmode off, PX4's default (ported from PX4-Autopilot's \
         `ControlAllocationSequentialDesaturation::mixAirmodeDisabled` and `mixYaw`: thrust only ever reduced, \
         roll and pitch shifted by unbounded gains, yaw added against limits raised 15 % and taken back out of \
         thrust, then clipped; its own unit tests pass, src/allocation/baselines.rs). This page took \
         {:.1} s on {} threads.\n",
        scenario.config_hash(),
        scenario.vehicle().geometry.len(),
        scenario.vehicle().speed_min * crate::units::RAD_S_TO_RPM,
        scenario.vehicle().speed_max * crate::units::RAD_S_TO_RPM,
        scenario.allocation().weights[0],
        scenario.allocation().weights[1],
        scenario.allocation().weights[2],
        scenario.allocation().weights[3],
        scenario.allocation().regularization,
        scenario.allocation().allocator.name(),
        gaps.join(", "),
        st.wall,
        st.threads
    ));
    mechanism(&mut md, scenario, st);
    md.line(format_args!(
        "\n## Reversed or enlarged torques\n\n\
         Uniform random demands, thrust 2-30 N, roll and pitch torque within +-4 N m, yaw within +-6 N m (a fixed \
         stream, `study::allocation::sign_demands`). Of the demands an allocator cannot meet: how many had a torque \
         axis that gave way (off its demand by more than 1e-6 of full scale) delivered with the opposite sign or \
         non-zero where zero was asked (reversed), or larger than asked, same sign (enlarged). The first 400 \
         demands:"
    ));
    signs_table(&mut md, &st.signs_400);
    md.line(format_args!("\nAll {SIGN_DEMANDS} demands:"));
    signs_table(&mut md, &st.signs);
    loop_section(&mut md, &st.table);
    md.line(format_args!("\n![wrench error per axis](allocation_errors.svg)\n"));
    md.section("RMS wrench error per sweep and axis (achieved - demanded)");
    md.line(format_args!(
        "| sweep | allocator | thrust (N) | roll (N m) | pitch (N m) | yaw (N m) | weighted cost | saturated |"
    ));
    md.line(format_args!("|---|---|---|---|---|---|---|---|"));
    let w = scenario.allocation().weights;
    for (s, sweep) in SWEEPS.iter().enumerate() {
        for (kind, rows) in res {
            let seg = &rows[s * 8..(s + 1) * 8];
            let mut rms = [0.0; 4];
            let mut cost = 0.0;
            for (d, a, _) in seg {
                for k in 0..4 {
                    let e = a[k] - d[k];
                    rms[k] += e * e / 8.0;
                    cost += 0.5 * w[k] * e * e / 8.0;
                }
            }
            let sat = seg.iter().filter(|(_, _, st)| *st != AllocStatus::Exact).count();
            md.line(format_args!(
                "| {sweep} | {} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {sat}/8 |",
                kind.name(),
                rms[0].sqrt(),
                rms[1].sqrt(),
                rms[2].sqrt(),
                rms[3].sqrt(),
                cost
            ));
        }
    }
    // The largest demand of sweep 4 (roll and pitch): what each scheme gives up there.
    let last = 4 * 8 - 1;
    let loss = |k: usize, axis: usize| (res[k].1[last].1[axis] - res[k].1[last].0[axis]).abs();
    md.line(format_args!("\n`exact-wls` gives the lowest weighted cost on every sweep by construction (it minimises it); `exact` \
         minimises the same cost under the torque bounds, so its cost is at least `exact-wls`'s and it never \
         pays for it in a reversed or enlarged torque. Clipping spreads the loss over all axes including roll and \
         pitch; PX4's desaturation protects roll and pitch by lowering thrust (never raising it), which costs \
         altitude authority when thrust is what saturates. The weights are soft priorities: at the largest demand of sweep 4 `exact` \
         gives up {:.2} N m of roll and {:.2} N of thrust, where PX4's sequential scheme gives up {:.2} N m of roll \
         and {:.2} N of thrust. For a near-strict priority raise the roll and pitch weights (e.g. 1e4) in \
         `[allocation]`.\n",
        loss(0, 1),
        loss(0, 0),
        loss(3, 1),
        loss(3, 0)));
    failures(&mut md, scenario, st);
    md.blank().section("Every demand");
    md.line(format_args!(
        "| # | demand [f, tx, ty, tz] | exact | exact-wls | clip | px4 | exact status |\n|---|---|---|---|---|---|---|"
    ));
    for j in 0..n {
        let (d, e, st) = &res[0].1[j];
        let f = |x: &Wrench| format!("[{:.2}, {:.3}, {:.3}, {:.3}]", x[0], x[1], x[2], x[3]);
        let status = match st {
            AllocStatus::Exact => "exact".to_string(),
            AllocStatus::Saturated { axes } => format!("saturated ({})", axes),
        };
        md.line(format_args!(
            "| {j} | {} | {} | {} | {} | {} | {status} |",
            f(d),
            f(e),
            f(&res[1].1[j].1),
            f(&res[2].1[j].1),
            f(&res[3].1[j].1)
        ));
    }
    Ok(vec![figure, ReportFile::text("allocation.md", md)])
}
