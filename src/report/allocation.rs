//! `reports/allocation.md`: how each allocator treats saturating demands,
//! on the standard demand set ([`crate::allocation::standard_demands`]).

use std::fmt::Write as _;

use nalgebra::Vector3;

use crate::allocation::{
    AllocStatus, Allocator, AllocatorKind, ExactSolver, Rotor, RotorGeometry, RotorLimits, Spin, Wrench, ranges,
    standard_demands,
};
use crate::params::Scenario;
use crate::report::output::{ReportFile, code_block};
use crate::report::svg::{Axes, Svg};
use crate::units::RAD_S_TO_RPM;

const KINDS: [AllocatorKind; 4] = AllocatorKind::ALL;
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

/// A ring of `n` rotors at the scenario's arm length, alternating spins
/// (rotor 1 on x_b, clockwise), with the scenario's coefficients.
fn ring(scenario: &Scenario, n: usize) -> Result<RotorGeometry, crate::allocation::geometry::GeometryError> {
    let v = scenario.vehicle();
    let (k_f, k_tau) = (v.geometry.rotors()[0].k_f, v.geometry.rotors()[0].k_tau);
    let rotors = (0..n)
        .map(|i| {
            let a = 2.0 * std::f64::consts::PI * i as f64 / n as f64;
            Rotor {
                position: Vector3::new(v.arm_length * a.cos(), v.arm_length * a.sin(), 0.0),
                spin: if i % 2 == 0 { Spin::Cw } else { Spin::Ccw },
                k_f,
                k_tau,
            }
        })
        .collect::<Vec<_>>();
    RotorGeometry::new(&rotors)
}

/// The rotor-failure section: each single failure of the scenario's vehicle
/// and of a hexa- and an octocopter ring with the same arms and rotors.
fn failures(md: &mut String, scenario: &Scenario) -> Result<(), super::RenderError> {
    let v = scenario.vehicle();
    let a = scenario.allocation();
    let hover = v.mass * v.gravity;
    let _ = writeln!(
        md,
        "\n## One rotor out\n\nEach rotor in turn held at 0 rpm (`RotorLimits::with_failed`), the others at \
         {:.0}-{:.0} rpm, the weights above, exact allocator (`allocation::ranges`). Thrust: what it delivers for a \
         thrust beyond reach with zero torque demanded (the torques it then delivers need not be zero); torque ranges: delivered at the hover thrust {hover:.2} N for a demand beyond \
         reach on that axis alone; last column: the axes that give way (achieved off the demand by more than 1e-6 \
         of the axis' full scale) when exactly hover is demanded. The hexa- and octocopter are rings with the \
         vehicle's arm length {} m and rotor coefficients, spins alternating, rotor 1 on x_b.\n",
        v.speed_min * RAD_S_TO_RPM,
        v.speed_max * RAD_S_TO_RPM,
        v.arm_length
    );
    let _ = writeln!(
        md,
        "| vehicle | rotor out | thrust at full demand (N) | roll (N m) | pitch (N m) | yaw (N m) | at hover, gives way |\n|---|---|---|---|---|---|---|"
    );
    let layouts = [
        ("scenario's vehicle", v.geometry.clone()),
        ("hexacopter", ring(scenario, 6)?),
        ("octocopter", ring(scenario, 8)?),
    ];
    for (name, g) in &layouts {
        let all = RotorLimits::uniform(g.len(), v.speed_min, v.speed_max);
        for out in std::iter::once(None).chain((0..g.len()).map(Some)) {
            let limits = out.map_or(all, |i| all.with_failed(i));
            let r = ranges(g, a.weights, a.regularization, &limits, hover)?;
            let gave = r.hover_gives_way.to_string();
            let _ = writeln!(
                md,
                "| {name} ({} rotors) | {} | {:.2} | {:.3} to {:.3} | {:.3} to {:.3} | {:.3} to {:.3} | {} |",
                g.len(),
                out.map_or("none".to_string(), |i| format!("{}", i + 1)),
                r.thrust_max,
                r.roll.0,
                r.roll.1,
                r.pitch.0,
                r.pitch.1,
                r.yaw.0,
                r.yaw.1,
                if gave.is_empty() { "none".to_string() } else { gave }
            );
        }
    }
    // Which axis carries the loss at hover with rotor 1 out, soft and near-strict weights.
    let all = RotorLimits::uniform(v.geometry.len(), v.speed_min, v.speed_max).with_failed(0);
    let share = |w: [f64; 4]| -> Result<(String, &'static str), crate::allocation::AllocationError> {
        let mut s = ExactSolver::with_limits(&v.geometry, w, a.regularization, &all)?;
        let r = s.allocate(&Wrench::new(hover, 0.0, 0.0, 0.0))?;
        let e = r.wrench - r.demanded;
        let rel: Vec<f64> = (0..4).map(|k| 100.0 * e[k].abs() / s.qp().axis_scale[k]).collect();
        let most = (0..4).max_by(|&i, &j| rel[i].total_cmp(&rel[j])).map_or("none", |k| AXIS_NAMES[k]);
        let text =
            format!("thrust {:.2e} %, roll {:.2e} %, pitch {:.2e} %, yaw {:.2e} %", rel[0], rel[1], rel[2], rel[3]);
        Ok((text, most))
    };
    let strict = [a.weights[0] * 10.0, a.weights[1] * 100.0, a.weights[2] * 100.0, a.weights[3] * 0.01];
    let ((soft, soft_most), (hard, hard_most)) = (share(a.weights)?, share(strict)?);
    let _ = writeln!(
        md,
        "\nWith rotor 1 of the scenario's vehicle out, hover's error relative to each axis' full scale is {soft} with \
         the weights above ({soft_most} gives way most; soft priorities let the other axes share the loss). With \
         near-strict weights {strict:?} it is {hard} ({hard_most} gives way most)."
    );
    Ok(())
}

/// One allocator's results: per demand (demanded, achieved, status).
pub type AllocatorRows = (AllocatorKind, Vec<(Wrench, Wrench, AllocStatus)>);

/// Allocation results: per allocator, per demand, the achieved wrench.
pub fn evaluate(scenario: &Scenario) -> Result<Vec<AllocatorRows>, crate::allocation::AllocationError> {
    let v = scenario.vehicle();
    let a = scenario.allocation();
    let mut out = Vec::new();
    for kind in KINDS {
        let mut alloc = Allocator::new(kind, &v.geometry, a.weights, a.regularization, v.speed_min, v.speed_max)?;
        let mut rows = Vec::new();
        for d in standard_demands() {
            let r = alloc.allocate(&d)?;
            rows.push((d, r.wrench, r.status));
        }
        out.push((kind, rows));
    }
    Ok(out)
}

/// The page and its figure (`allocation.md`, `allocation_errors.svg`).
pub fn render(scenario: &Scenario, command: &str) -> Result<Vec<ReportFile>, super::RenderError> {
    let res = evaluate(scenario)?;
    let n = res[0].1.len();
    // Figure: one panel per axis, error (achieved - demanded) against demand index.
    let (pw, ph) = (520.0, 200.0);
    let mut svg = Svg::new(pw + 110.0, 4.0 * (ph + 60.0) + 60.0);
    for (k, name) in AXES.iter().enumerate() {
        let mut lo: f64 = -1e-3;
        let mut hi: f64 = 1e-3;
        for (_, rows) in &res {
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
    let mut md = String::new();
    let _ = writeln!(md, "# Rotor allocation under saturation\n\nGenerated by:\n\n{}\n", code_block("sh", command));
    let _ = writeln!(
        md,
        "Configuration hash `{}`. {} rotors, rotor speeds {:.0}-{:.0} rpm, weights thrust {}, roll {}, pitch {}, \
         yaw {} (roll and pitch over thrust over yaw), regularisation {:e}. `exact` and `clarabel` solve the same \
         box-constrained weighted least-squares QP in u = w^2 (src/allocation/problem.rs); `clip` is the inverse of \
         the mixing matrix clipped to the limits; `px4` is PX4-style sequential desaturation (thrust shifted first, \
         then roll/pitch reduced, yaw reduced last).\n",
        scenario.config_hash(),
        scenario.vehicle().geometry.len(),
        scenario.vehicle().speed_min * crate::units::RAD_S_TO_RPM,
        scenario.vehicle().speed_max * crate::units::RAD_S_TO_RPM,
        scenario.allocation().weights[0],
        scenario.allocation().weights[1],
        scenario.allocation().weights[2],
        scenario.allocation().weights[3],
        scenario.allocation().regularization
    );
    let _ = writeln!(md, "![wrench error per axis](allocation_errors.svg)\n");
    let _ = writeln!(md, "## RMS wrench error per sweep and axis (achieved - demanded)\n");
    let _ = writeln!(
        md,
        "| sweep | allocator | thrust (N) | roll (N m) | pitch (N m) | yaw (N m) | weighted cost | saturated |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|");
    let w = scenario.allocation().weights;
    for (s, sweep) in SWEEPS.iter().enumerate() {
        for (kind, rows) in &res {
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
            let _ = writeln!(
                md,
                "| {sweep} | {} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {sat}/8 |",
                kind.name(),
                rms[0].sqrt(),
                rms[1].sqrt(),
                rms[2].sqrt(),
                rms[3].sqrt(),
                cost
            );
        }
    }
    // The largest demand of sweep 4 (roll and pitch): what each scheme gives up there.
    let last = 4 * 8 - 1;
    let loss = |k: usize, axis: usize| (res[k].1[last].1[axis] - res[k].1[last].0[axis]).abs();
    let _ = writeln!(
        md,
        "\nThe QP allocators give the lowest weighted cost on every sweep by construction (they minimise it); \
         `exact` and `clarabel` agree (tests/allocation_optimality.rs). Clipping spreads the loss over all axes \
         including roll and pitch; PX4-style desaturation protects roll and pitch by moving thrust, which costs \
         altitude authority when thrust is what saturates. The QP's weights are soft priorities: it minimises \
         `w_f e_f^2 + w_x e_x^2 + ...` in N and N m, so with weights {} : {} at the largest demand of sweep 4 it \
         gives up {:.2} N m of roll and {:.2} N of thrust, where PX4's sequential scheme gives up {:.2} N m of roll \
         and {:.2} N of thrust. For a near-strict priority raise the roll and pitch weights (e.g. 1e4) in \
         `[allocation]`.\n",
        w[0],
        w[1],
        loss(0, 1),
        loss(0, 0),
        loss(3, 1),
        loss(3, 0)
    );
    failures(&mut md, scenario)?;
    let _ = writeln!(md, "\n## Every demand\n");
    let _ =
        writeln!(md, "| # | demand [f, tx, ty, tz] | exact | clip | px4 | exact status |\n|---|---|---|---|---|---|");
    for j in 0..n {
        let (d, e, st) = &res[0].1[j];
        let f = |x: &Wrench| format!("[{:.2}, {:.3}, {:.3}, {:.3}]", x[0], x[1], x[2], x[3]);
        let status = match st {
            AllocStatus::Exact => "exact".to_string(),
            AllocStatus::Saturated { axes } => format!("saturated ({})", axes),
        };
        let _ =
            writeln!(md, "| {j} | {} | {} | {} | {} | {status} |", f(d), f(e), f(&res[2].1[j].1), f(&res[3].1[j].1));
    }
    Ok(vec![figure, ReportFile::text("allocation.md", md)])
}
