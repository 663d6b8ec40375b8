//! The no_std Rust export of a backstepping law (`--lang rust`): a crate
//! generic over `f32`/`f64` whose kernels are the generic Rust that `proofs`
//! printed (src/control/laws/generated/generic.rs, verbatim), whose wrapper,
//! position loop and control step mirror the simulator's, and whose
//! allocator is quadstep-alloc itself, vendored beside it so the directory
//! builds on its own.

use super::ExportError;
use super::parts::lit;
use crate::control::LawKind;
use crate::control::laws::inertia_entries;
use crate::params::Scenario;
use crate::report::ReportFile;
use quadstep_alloc::Spin;

/// The crate's lib.rs with `@NAME@`-style holes.
const LIB: &str = include_str!("rust_lib.rs.in");
/// The generic kernels as `proofs` printed them.
const KERNELS: &str = include_str!("../control/laws/generated/generic.rs");

/// quadstep-alloc's sources, vendored as they are.
const ALLOC_SOURCES: [(&str, &str); 5] = [
    ("lib.rs", include_str!("../../crates/alloc/src/lib.rs")),
    ("exact.rs", include_str!("../../crates/alloc/src/exact.rs")),
    ("geometry.rs", include_str!("../../crates/alloc/src/geometry.rs")),
    ("problem.rs", include_str!("../../crates/alloc/src/problem.rs")),
    ("real.rs", include_str!("../../crates/alloc/src/real.rs")),
];

/// The laws `--lang rust` writes so far.
pub const RUST_EXPORTABLE: [LawKind; 2] = [LawKind::Paper, LawKind::Corrected];

/// A number as a Rust `f64` literal that reads back to the same value.
fn rlit(x: f64) -> String {
    if x.is_infinite() { if x > 0.0 { "f64::INFINITY".into() } else { "f64::NEG_INFINITY".into() } } else { lit(x) }
}

/// The crate's files for `law` with `scenario`'s gains.
pub fn rust_files(scenario: &Scenario, law: LawKind, command: &str) -> Result<Vec<ReportFile>, ExportError> {
    if !RUST_EXPORTABLE.contains(&law) {
        return Err(ExportError::Language {
            law: law.name(),
            language: "rust",
            allowed: RUST_EXPORTABLE.iter().map(|l| l.name()).collect::<Vec<_>>().join(", "),
        });
    }
    // The same checks as the C export's allocator (the exact QP, 4 rotors, its dual
    // method), and the dual method in f32 too: the crate is generic, so both must hold
    // (the C export refuses a float build of such a QP with #error instead).
    let qp = super::allocator::checked_qp(scenario)?;
    if !super::allocator::f32_has_dual(&qp)? {
        return Err(ExportError::Allocator(
            "this vehicle's allocation QP is too ill-conditioned for the f32 solver's dual method (condition number times f32's epsilon above 1e-4), whose fallback paths are not checked in f32: give allocation weights relative to each axis' full scale (weight = priority / full_scale^2), or export --lang c and build it in double".into(),
        ));
    }
    let id = law.name().replace('-', "_");
    let gains = scenario.attitude().gains_for(Some(law));
    let v = scenario.vehicle();
    let alloc = scenario.allocation();
    let pos = scenario.position();
    let pc = scenario.position_controller();
    let (s_max, c_max) = pos.phi_max.sin_cos();
    let q_psi = pc.q_psi();
    let (mass, g) = pc.mass_and_gravity();
    let t = |x: f64| format!("T::of({})", rlit(x));
    let j: Vec<String> = inertia_entries(&v.inertia).iter().map(|x| t(*x)).collect();
    let position_init = format!(
        "Self {{\n            k1: {},\n            k2: {},\n            k3: {},\n            k4: {},\n            f_min: {},\n            f_max: {},\n            sin_phi_max: {},\n            cos_phi_max: {},\n            q_psi: [{}],\n            mass: {},\n            g: {},\n        }}",
        t(pos.k1),
        t(pos.k2),
        t(pos.k3),
        t(pos.k4),
        t(pos.f_min),
        t(pos.f_max),
        t(s_max),
        t(c_max),
        q_psi.iter().map(|x| t(*x)).collect::<Vec<_>>().join(", "),
        t(mass),
        t(g)
    );
    let rotors: String = v
        .geometry
        .rotors()
        .iter()
        .map(|r| {
            let spin = match r.spin {
                Spin::Cw => "Spin::Cw",
                Spin::Ccw => "Spin::Ccw",
            };
            format!(
                "        Rotor {{ position: at({}, {}, {}), spin: {spin}, k_f: {}, k_tau: {} }},\n",
                rlit(r.position.x),
                rlit(r.position.y),
                rlit(r.position.z),
                rlit(r.k_f),
                rlit(r.k_tau)
            )
        })
        .collect();
    let (law_text, torque_doc, feed_forward) = if law == LawKind::Corrected {
        (
            "The law: the corrected backstepping law (reports/derivation.md, C1-C7),\n//! `tau_b = w x Jw - (1/2 + k5 k6) eps - k6 w - k5 J eps_dot`, `eps = S(q_b)^T q_d`,\n//! which gives `V2_dot = -1/2 k5 |eps|^2 - k6 |z2|^2` for a constant `q_d`; with\n//! rates (a moving `q_d`, steps T1-T9) it adds\n//! `k6 w_r + J w_r_dot - k5 J S(q_b)^T q_d_dot`, `w_r = D(q_b) D(q_d)^T w_d`.",
            "with rates, the feed-forward terms for a moving `q_d` are added.",
            "    if let Some((w_d, w_d_dot)) = &input.rates {\n        // Derivation T6: the feed-forward terms for a moving q_d, added as the Rust law adds them.\n        let f = kernels::corrected_law::tau_ff(qb, &qd, &input.w, w_d, w_d_dot, &p.j, p.k5, p.k6);\n        for i in 0..3 {\n            t[i] = t[i] + f[i];\n        }\n    }\n",
        )
    } else {
        (
            "The law: the paper's eq. 33 as printed (Costa & dos Santos), with its\n//! `alpha1 = k5 P(q_b)^T Q(conj q_d)^T z1` (reports/derivation.md, E26-E33).\n//! It is stable only near `q_d = +-identity` (E33); prefer the corrected law.",
            "this law has no feed-forward: rates are refused.",
            "    if input.rates.is_some() {\n        return Err(Error::NoFeedForward);\n    }\n",
        )
    };
    let weights = format!("[{}]", alloc.weights.iter().map(|w| rlit(*w)).collect::<Vec<_>>().join(", "));
    let lib = LIB
        .replace("@NAME@", law.name())
        .replace("@HASH@", &scenario.config_hash().to_string())
        .replace("@LAW_TEXT@", law_text)
        .replace("@TORQUE_DOC@", torque_doc)
        .replace("@FEED_FORWARD@", feed_forward)
        .replace("@MODULE@", &format!("{id}_law"))
        .replace("@K5@", &rlit(gains.k5))
        .replace("@K6@", &rlit(gains.k6))
        .replace("@J@", &j.join(", "))
        .replace("@PSI_DEG@", &lit(pos.psi.to_degrees()))
        .replace("@PHI_MAX_DEG@", &lit(pos.phi_max.to_degrees()))
        .replace("@POSITION_INIT@", &position_init)
        .replace("@WEIGHTS@", &weights)
        .replace("@RHO@", &rlit(alloc.regularization))
        .replace("@SPEED_MIN@", &rlit(v.speed_min))
        .replace("@SPEED_MAX@", &rlit(v.speed_max))
        .replace("@ROTORS@", &rotors)
        // Last, so that nothing in a path or a command line is taken for a hole.
        .replace("@COMMAND@", &command.replace(['\n', '\r'], " "))
        .replace("@ORIGIN@", &scenario.origin().replace(['\n', '\r'], " "));
    let package = format!("quadstep-{}", law.name());
    let cargo = format!(
        "# Generated by `{cmd}`: do not edit, export again.
[package]
name = \"{package}\"
version = \"0.1.0\"
edition = \"2024\"
rust-version = \"1.95\"
license = \"MIT OR Apache-2.0\"
description = \"The {name} attitude law with its position loop and allocator, exported by quadstep (no_std, f32 or f64)\"
publish = false

[dependencies]
quadstep-alloc = {{ path = \"quadstep-alloc\" }}
nalgebra = {{ version = \"0.35\", default-features = false, features = [\"libm\"] }}

# No [workspace] table: build it on its own, or make it (and quadstep-alloc/)
# members of your firmware's workspace and depend on it by path.
",
        cmd = command.replace(['\n', '\r'], " "),
        name = law.name(),
    );
    let alloc_cargo = "# quadstep-alloc, vendored by `quadstep export --lang rust` (crates/alloc of quadstep).
[package]
name = \"quadstep-alloc\"
version = \"0.1.0\"
edition = \"2024\"
rust-version = \"1.95\"
license = \"MIT OR Apache-2.0\"
description = \"no_std rotor allocation: rotor geometry, the box-constrained allocation QP and its exact solver, over f32 or f64\"
publish = false

[features]
default = []
serde = [\"dep:serde\"]
alloc = []

[dependencies]
nalgebra = { version = \"0.35\", default-features = false, features = [\"libm\"] }
thiserror = { version = \"2\", default-features = false }
serde = { version = \"1\", default-features = false, features = [\"derive\"], optional = true }

[dev-dependencies]
approx = \"0.5\"
proptest = \"1.12\"
";
    let mut files = vec![
        ReportFile::text("Cargo.toml", cargo),
        ReportFile::text("src/lib.rs", lib),
        ReportFile::text("src/kernels.rs", KERNELS.to_string()),
        ReportFile::text("quadstep-alloc/Cargo.toml", alloc_cargo.to_string()),
    ];
    for (name, text) in ALLOC_SOURCES {
        files.push(ReportFile::text(format!("quadstep-alloc/src/{name}"), text.to_string()));
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use crate::control::laws::generated::{corrected_law, generic, lag_aware_law, paper_law};

    /// The generic kernels the Rust export carries, at `T = f64`, are the f64
    /// kernels the workbench flies, to the bit, on random inputs.
    #[test]
    fn the_generic_kernels_are_the_f64_kernels() {
        let mut s = 0x2545_f491_4f6c_dd1du64;
        let mut x = || {
            s = s.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            (s >> 11) as f64 / 9_007_199_254_740_992.0 * 2.0 - 1.0
        };
        for _ in 0..2000 {
            let q4 = |x: &mut dyn FnMut() -> f64| {
                let q = [x(), x(), x(), x()];
                let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
                q.map(|v| v / n)
            };
            let (qb, qd) = (q4(&mut x), q4(&mut x));
            let (w, wd, w1, w2, w3) =
                ([x(), x(), x()], [x(), x(), x()], [x(), x(), x()], [x(), x(), x()], [x(), x(), x()]);
            let j = [0.08 + 0.01 * x(), 0.08 + 0.01 * x(), 0.15 + 0.01 * x(), 0.001 * x(), 0.001 * x(), 0.001 * x()];
            let (k5, k6) = (10.0 + x(), 2.0 + x());
            assert_eq!(generic::paper_law::alpha1(&qb, &qd, k5), paper_law::alpha1(&qb, &qd, k5));
            assert_eq!(generic::paper_law::alpha1_jacobian(&qb, &qd, k5), paper_law::alpha1_jacobian(&qb, &qd, k5));
            assert_eq!(generic::paper_law::tau_b(&qb, &qd, &w, &j, k5, k6), paper_law::tau_b(&qb, &qd, &w, &j, k5, k6));
            assert_eq!(generic::corrected_law::alpha1(&qb, &qd, k5), corrected_law::alpha1(&qb, &qd, k5));
            assert_eq!(generic::corrected_law::alpha1_jacobian(&qd, k5), corrected_law::alpha1_jacobian(&qd, k5));
            assert_eq!(
                generic::corrected_law::tau_b(&qb, &qd, &w, &j, k5, k6),
                corrected_law::tau_b(&qb, &qd, &w, &j, k5, k6)
            );
            assert_eq!(generic::corrected_law::desired_rate(&qb, &qd, &w1), corrected_law::desired_rate(&qb, &qd, &w1));
            assert_eq!(
                generic::corrected_law::tau_ff(&qb, &qd, &w, &w1, &w2, &j, k5, k6),
                corrected_law::tau_ff(&qb, &qd, &w, &w1, &w2, &j, k5, k6)
            );
            assert_eq!(
                generic::lag_aware_law::tau_b_dot(&qb, &qd, &w, &wd, &j, k5, k6),
                lag_aware_law::tau_b_dot(&qb, &qd, &w, &wd, &j, k5, k6)
            );
            assert_eq!(
                generic::lag_aware_law::tau_b_dot_ff(&qb, &qd, &w, &wd, &w1, &w2, &w3, &j, k5, k6),
                lag_aware_law::tau_b_dot_ff(&qb, &qd, &w, &wd, &w1, &w2, &w3, &j, k5, k6)
            );
        }
    }
}
