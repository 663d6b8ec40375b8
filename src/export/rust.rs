//! The no_std Rust export of a law (`--lang rust`): a crate generic over
//! `f32`/`f64` whose arithmetic is, for the backstepping laws, the generic
//! Rust that `proofs` printed (src/control/laws/generated/generic.rs,
//! verbatim) and, for the peer laws, the workbench's own generic code
//! (src/control/laws/portable.rs, verbatim); whose wrapper, position loop and
//! control step mirror the simulator's; and whose allocators are
//! quadstep-alloc itself, vendored beside it so the directory builds on its
//! own. lib.rs is `rust_lib.rs.in` with each law family's sections
//! (`// @@ NAME` in `rust_<family>.rs.in`) and values filled in.

use super::ExportError;
use super::parts::lit;
use crate::control::laws::{AttitudeLaw, inertia_entries};
use crate::control::{AttitudeDesign, LawKind};
use crate::params::Scenario;
use crate::report::ReportFile;
use quadstep_alloc::Spin;

/// The crate's lib.rs with `@NAME@`-style holes.
const LIB: &str = include_str!("rust_lib.rs.in");
/// The generic kernels as `proofs` printed them.
const KERNELS: &str = include_str!("../control/laws/generated/generic.rs");

/// quadstep-alloc's sources, vendored as they are.
const ALLOC_SOURCES: [(&str, &str); 6] = [
    ("lib.rs", include_str!("../../crates/alloc/src/lib.rs")),
    ("exact.rs", include_str!("../../crates/alloc/src/exact.rs")),
    ("geometry.rs", include_str!("../../crates/alloc/src/geometry.rs")),
    ("problem.rs", include_str!("../../crates/alloc/src/problem.rs")),
    ("rate.rs", include_str!("../../crates/alloc/src/rate.rs")),
    ("real.rs", include_str!("../../crates/alloc/src/real.rs")),
];

/// The backstepping laws' parameters, law and control step.
const BACKSTEPPING: &str = include_str!("rust_backstepping.rs.in");
/// SE(3)'s parameters and law (its control step is the backstepping laws').
const SE3: &str = include_str!("rust_se3.rs.in");
/// PX4's parameters, law with memory and control step.
const PX4: &str = include_str!("rust_px4.rs.in");
/// INDI's.
const INDI: &str = include_str!("rust_indi.rs.in");
/// The peer laws' arithmetic, generic over the scalar type, as the workbench flies it.
const PEERS: &str = include_str!("../control/laws/portable.rs");

/// The lag-aware law's parameters, law and control step (a wrench rate).
const LAG_AWARE: &str = include_str!("rust_lag_aware.rs.in");

/// The laws `--lang rust` writes: every built-in law.
pub const RUST_EXPORTABLE: [LawKind; 6] = LawKind::ALL;

/// The text of a part file between `// @@ name` and the next `// @@` (or its end).
fn section<'a>(part: &'a str, name: &str) -> &'a str {
    let start = part.find(&format!("// @@ {name}\n")).map(|i| i + name.len() + 7).unwrap_or(part.len());
    let rest = &part[start..];
    &rest[..rest.find("// @@ ").unwrap_or(rest.len())]
}

/// What differs between the laws' crates.
struct RustParts {
    law_text: &'static str,
    arithmetic: &'static str,
    torque_doc: &'static str,
    feed_forward: &'static str,
    /// The part files with the law's parameters and law, its control step's output, and its control step.
    part: &'static str,
    output: &'static str,
    controller: &'static str,
    modules: String,
    params_init: String,
    cutoff: String,
    kernels: bool,
    peers: bool,
}

/// The printed kernels' module.
const KERNELS_MOD: &str = "#[rustfmt::skip]
#[allow(clippy::all, clippy::pedantic, unused_parens, unused_variables, missing_docs, dead_code)]
mod kernels;
";

/// The peers' module.
const PEERS_MOD: &str = "/// The law's arithmetic: quadstep's src/control/laws/portable.rs, verbatim
/// (the code the workbench flies, at `T = f64`).
pub mod peers;
";

/// Arrays as nalgebra's vectors.
const VECTOR_FN: &str = "
/// `[x, y, z]` as a vector.
fn vector<T: Real>(a: &[T; 3]) -> Vector3<T> {
    Vector3::new(a[0], a[1], a[2])
}
";

/// Arrays as quaternions.
const QUATERNION_FN: &str = "
use nalgebra::Vector4;

/// `[q1, q2, q3, q4]` as a quaternion (scalar last).
fn quaternion<T: Real>(q: &[T; 4]) -> Vector4<T> {
    Vector4::new(q[0], q[1], q[2], q[3])
}
";

/// The inertia matrix of its entries.
const INERTIA_FN: &str = "
use nalgebra::Matrix3;

/// The inertia matrix of its entries `[Jxx, Jyy, Jzz, Jxy, Jxz, Jyz]`.
fn inertia_matrix<T: Real>(j: &[T; 6]) -> Matrix3<T> {
    Matrix3::new(j[0], j[3], j[4], j[3], j[1], j[5], j[4], j[5], j[2])
}
";

const ARITH_BACKSTEPPING: &str = "Its arithmetic is the Rust that quadstep's `proofs/` crate printed from the
//! symbolic derivation, generic over the scalar type (`kernels`, verbatim
//! from src/control/laws/generated/generic.rs), not a re-typing; the wrapper
//! (input checks, the sign of `q_d`), the position loop (eqs. 18-25, a port of
//! src/control/position.rs) and the control step mirror quadstep's simulator.";

const ARITH_PEERS: &str = "Its arithmetic is the code quadstep's workbench flies (`peers`, verbatim
//! from src/control/laws/portable.rs, which the workbench runs at `T = f64`),
//! not a re-typing; the wrapper (input checks, the sign of `q_d`), the
//! position loop (eqs. 18-25, a port of src/control/position.rs) and the
//! control step mirror quadstep's simulator.";

/// The parts of `law`'s crate.
fn law_parts(scenario: &Scenario, law: LawKind) -> Result<RustParts, ExportError> {
    let gains = scenario.attitude().gains_for(Some(law));
    let built = law.controller(&gains, scenario.vehicle());
    let none = RustParts {
        law_text: "",
        arithmetic: ARITH_PEERS,
        torque_doc: "",
        feed_forward: "",
        part: BACKSTEPPING,
        output: BACKSTEPPING,
        controller: BACKSTEPPING,
        modules: String::new(),
        params_init: String::new(),
        cutoff: String::new(),
        kernels: false,
        peers: true,
    };
    Ok(match (law, built) {
        (LawKind::Corrected | LawKind::Paper, _) => {
            let corrected = law == LawKind::Corrected;
            RustParts {
                law_text: if corrected {
                    "The law: the corrected backstepping law (reports/derivation.md, C1-C7),\n//! `tau_b = w x Jw - (1/2 + k5 k6) eps - k6 w - k5 J eps_dot`, `eps = S(q_b)^T q_d`,\n//! which gives `V2_dot = -1/2 k5 |eps|^2 - k6 |z2|^2` for a constant `q_d`; with\n//! rates (a moving `q_d`, steps T1-T9) it adds\n//! `k6 w_r + J w_r_dot - k5 J S(q_b)^T q_d_dot`, `w_r = D(q_b) D(q_d)^T w_d`."
                } else {
                    "The law: the paper's eq. 33 as printed (Costa & dos Santos), with its\n//! `alpha1 = k5 P(q_b)^T Q(conj q_d)^T z1` (reports/derivation.md, E26-E33).\n//! It is stable only near `q_d = +-identity` (E33); prefer the corrected law."
                },
                arithmetic: ARITH_BACKSTEPPING,
                torque_doc: if corrected {
                    "with rates, the feed-forward terms for a moving `q_d` are added."
                } else {
                    "this law has no feed-forward: rates are refused."
                },
                feed_forward: if corrected {
                    "    if let Some((w_d, w_d_dot)) = &input.rates {\n        // Derivation T6: the feed-forward terms for a moving q_d, added as the Rust law adds them.\n        let f = kernels::corrected_law::tau_ff(qb, &qd, &input.w, w_d, w_d_dot, &p.j, p.k5, p.k6);\n        for i in 0..3 {\n            t[i] = t[i] + f[i];\n        }\n    }\n"
                } else {
                    "    if input.rates.is_some() {\n        return Err(Error::NoFeedForward);\n    }\n"
                },
                modules: KERNELS_MOD.into(),
                kernels: true,
                peers: false,
                ..none
            }
        }
        (LawKind::LagAware, _) => RustParts {
            law_text: "The law: the lag-aware law (reports/derivation.md, L1-L4): the corrected\n//! law's torque `tau_des` is the virtual control of a third backstepping step\n//! through the rotors' lag (eq. 16); with the rotors' torque `tau_r` measured,\n//! `z3 = tau_r - tau_des` and `V3 = V2 + gamma/2 |z3|^2`, it commands the torque\n//! rate `nu = tau_des_dot - z2 / gamma - k7 z3`, which gives\n//! `V3_dot = -k5/2 |eps|^2 - k6 |z2|^2 - gamma k7 |z3|^2` while the command is\n//! attainable; the rate is allocated through the rotors' lag. Its feed-forward\n//! (T8-T9, which needs `w_d_ddot`) is not exported: rates are refused.",
            arithmetic: ARITH_BACKSTEPPING,
            part: LAG_AWARE,
            output: LAG_AWARE,
            controller: LAG_AWARE,
            modules: format!(
                "{KERNELS_MOD}{VECTOR_FN}{INERTIA_FN}\nuse quadstep_alloc::{{MixerMatrix, RateAllocation, RotorVector}};\n"
            ),
            kernels: true,
            peers: false,
            ..none
        },
        (LawKind::Se3, _) => RustParts {
            law_text: "The law: geometric attitude control on SO(3) (Lee, Leok and McClamroch,\n//! CDC 2010, eqs. 10-16) in RotorPy's form, gains as angular accelerations:\n//! `tau = J (-k_R e_R - k_w e_w) + w x Jw`, `e_R = 1/2 (R_d^T R - R^T R_d)^vee`;\n//! with rates, the feed-forward `J (k_w w_r + w_r_dot)`, `w_r = R^T R_d w_d`.",
            part: SE3,
            modules: format!("{KERNELS_MOD}{PEERS_MOD}{VECTOR_FN}{QUATERNION_FN}{INERTIA_FN}"),
            kernels: true,
            ..none
        },
        (LawKind::Px4, AttitudeLaw::Px4(l)) => {
            let v = |x: nalgebra::Vector3<f64>| {
                format!("[{}]", x.iter().map(|e| format!("T::of({})", rlit(*e))).collect::<Vec<_>>().join(", "))
            };
            let (gyro, dgyro) = l.filter_cutoffs_hz();
            RustParts {
                law_text: "The law: PX4's cascaded attitude P (AttitudeControl::update: tilt first,\n//! yaw weighted by `MC_YAW_WEIGHT`, rates clipped to `MC_*RATE_MAX`) and rate PID\n//! (RateControl::update: P on the rate error, I with PX4's anti-windup factor\n//! and limit, D on the filtered angular acceleration), the gyro through a\n//! 2nd-order Butterworth at `IMU_GYRO_CUTOFF` and its difference at\n//! `IMU_DGYRO_CUTOFF`. Its output, a normalised torque, is scaled to N m by\n//! `torque_unit`. It keeps memory between steps ([`Law`]) and has no feed-forward.",
                part: PX4,
                controller: PX4,
                modules: format!("{PEERS_MOD}{VECTOR_FN}{QUATERNION_FN}\nuse nalgebra::Matrix3;\n"),
                params_init: format!(
                    "Self {{\n            att_p: {},\n            yaw_weight: T::of({}),\n            rate_p: {},\n            rate_i: {},\n            rate_d: {},\n            int_lim: {},\n            rate_max: {},\n            torque_unit: {},\n            gyro_cutoff_hz: T::of({}),\n            dgyro_cutoff_hz: T::of({}),\n        }}",
                    v(l.att_p),
                    rlit(l.yaw_weight),
                    v(l.rate_p),
                    v(l.rate_i),
                    v(l.rate_d),
                    v(l.int_lim),
                    v(l.rate_max),
                    v(l.torque_unit),
                    rlit(gyro),
                    rlit(dgyro)
                ),
                ..none
            }
        }
        (LawKind::Indi, AttitudeLaw::Indi(l)) => RustParts {
            law_text: "The law: incremental nonlinear dynamic inversion (Smeur, Chu and de Croon,\n//! JGCD 2016, eq. 9, without the adaptation of the control effectiveness):\n//! `tau = tau_f + J (nu - w_dot_f)`, `nu = k_att eq - k_rate w`, `tau_f` the\n//! torque of the measured rotor speeds (nominal mixer) and `w_dot_f` the\n//! measured rates' difference, both through the same 2nd-order Butterworth;\n//! its first step inverts the model, `J nu + w x Jw`. It keeps memory between\n//! steps ([`Law`]) and has no feed-forward.",
            part: INDI,
            controller: INDI,
            modules: format!(
                "{PEERS_MOD}{VECTOR_FN}{QUATERNION_FN}{INERTIA_FN}\nuse quadstep_alloc::{{MixerMatrix, RotorVector}};\n"
            ),
            cutoff: rlit(l.cutoff_hz()),
            ..none
        },
        _ => {
            return Err(ExportError::Language {
                law: law.name(),
                language: "rust",
                allowed: RUST_EXPORTABLE.iter().map(|l| l.name()).collect::<Vec<_>>().join(", "),
            });
        }
    })
}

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
    let parts = law_parts(scenario, law)?;
    let weights = format!("[{}]", alloc.weights.iter().map(|w| rlit(*w)).collect::<Vec<_>>().join(", "));
    let lib = LIB
        .replace("@LAW_PARAMS@", section(parts.part, "LAW_PARAMS"))
        .replace("@LAW@", section(parts.part, "LAW"))
        .replace("@OUTPUT@", section(parts.output, "OUTPUT"))
        .replace("@CONTROLLER@", section(parts.controller, "CONTROLLER"))
        .replace("@MODULES@", &parts.modules)
        .replace("@ARITHMETIC@", parts.arithmetic)
        .replace(
            "@ALLOCATION_DOC@",
            if law == LawKind::LagAware {
                "Its control step allocates the law's wrench\n//! rate in the box of rates the rotors' limits leave (the same QP without\n//! the torque bounds: a rate has no demand whose sign to keep);\n//! `Controller::allocate` delivers each torque axis of a wrench between zero\n//! and its demand (never reversed, never enlarged)."
            } else {
                "Each torque axis is delivered between zero and its demand (never\n//! reversed, never enlarged)."
            },
        )
        .replace("@NAME@", law.name())
        .replace("@HASH@", &scenario.config_hash().to_string())
        .replace("@LAW_TEXT@", parts.law_text)
        .replace("@TORQUE_DOC@", parts.torque_doc)
        .replace("@FEED_FORWARD@", parts.feed_forward)
        .replace("@MODULE@", &format!("{id}_law"))
        .replace("@PARAMS_INIT@", &parts.params_init)
        .replace("@CUTOFF@", &parts.cutoff)
        .replace("@K7@", &rlit(gains.k7))
        .replace("@GAMMA@", &rlit(gains.gamma))
        .replace("@TAU_M@", &rlit(v.tau_m))
        .replace("@DT@", &rlit(scenario.sim().control_dt()))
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
        ReportFile::text("quadstep-alloc/Cargo.toml", alloc_cargo.to_string()),
    ];
    if parts.kernels {
        files.push(ReportFile::text("src/kernels.rs", KERNELS.to_string()));
    }
    if parts.peers {
        files.push(ReportFile::text("src/peers.rs", PEERS.to_string()));
    }
    for (name, text) in ALLOC_SOURCES {
        files.push(ReportFile::text(format!("quadstep-alloc/src/{name}"), text.to_string()));
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use crate::control::laws::generated::{corrected_law, generic, lag_aware_law, paper_law};

    /// Every law's crate has every hole of the template filled, and the parts
    /// its template takes from the part files.
    #[test]
    fn every_law_fills_its_template() {
        let sc = crate::params::Scenario::paper();
        for law in super::RUST_EXPORTABLE {
            let files = super::rust_files(&sc, law, "quadstep export").unwrap();
            let lib = files.iter().find(|f| f.name == "src/lib.rs").unwrap();
            let text = String::from_utf8(lib.bytes.clone()).unwrap();
            let holes: Vec<&str> = text
                .split('@')
                .skip(1)
                .step_by(2)
                .filter(|h| {
                    !h.is_empty()
                        && h.len() < 20
                        && h.chars().all(|c| c.is_ascii_uppercase() || c == '_' || c.is_ascii_digit())
                })
                .collect();
            assert!(holes.is_empty(), "{law}: holes left {holes:?}");
            for item in ["pub struct LawParams", "pub struct Output", "pub struct Controller", "pub fn geometry"] {
                assert!(text.contains(item), "{law}: no {item}");
            }
            let parts = super::law_parts(&sc, law).unwrap();
            for (file, name) in [
                (parts.part, "LAW_PARAMS"),
                (parts.part, "LAW"),
                (parts.output, "OUTPUT"),
                (parts.controller, "CONTROLLER"),
            ] {
                assert!(!super::section(file, name).trim().is_empty(), "{law}: its part has no section {name}");
            }
        }
    }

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
