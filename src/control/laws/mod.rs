//! The built-in attitude laws of section 4.2, one type per law, each in its
//! own file beside the code `proofs` emits for it ([`generated`]):
//! [`PaperLaw`] (eq. 33 verbatim), [`CorrectedLaw`] (re-derived and proved)
//! and [`LagAwareLaw`] (the corrected law with a third step through the
//! rotor lag). Each implements [`AttitudeController`] on its own, for static
//! dispatch in a user's simulator; [`AttitudeLaw`] is any one of them, made
//! by the factory [`LawKind`] names, for the studies that vary the law.
//!
//! Inputs: `q_b` measured attitude, `w` measured body rate (rad/s, body),
//! `q_d` desired attitude with its sign already chosen
//! ([`crate::control::position::choose_sign`]), `J` the nominal inertia
//! (kg m^2, body). Output: body torque `tau_b` (N m, body frame), or for the
//! lag-aware law a wrench rate.
//!
//! **Adding a built-in law**: one file here with its type (implementing
//! [`AttitudeController`], [`BackstepLaw`] and [`LawProperties`], with
//! `new(k5, k6, &J)` for the two gains that play the part of k5 and k6),
//! its `mod` line, and one
//! line in the `builtin_laws!` table below, which makes its [`LawKind`]
//! variant (its name in scenario files, on the command line with clap's
//! value enum, in Python and in reports), its [`AttitudeLaw`] variant and
//! every dispatch. A law with gains beyond k5 and k6 sets them in
//! [`AttitudeDesign::controller`] as the lag-aware law does.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::allocation::geometry::MixerMatrix;
use crate::control::{AttitudeCommand, AttitudeController, AttitudeDesign, AttitudeInput};
use crate::plant::Vehicle;
use crate::quat::Quat;

pub use corrected::CorrectedLaw;
pub use indi::{INDI_CUTOFF_HZ, IndiLaw};
pub use lag_aware::LagAwareLaw;
pub use paper::PaperLaw;
pub use px4::Px4Law;
pub use se3::Se3Law;

/// The lag-aware law's default k7 (1/s): z3 decays at 1/(10 ms) while the
/// command is attainable. Chosen on two measures, with the simulator's
/// sampled-data conversion: the gain-region sweep (all-converged cells at
/// tau_m = 10 / 20 / 50 / 100 ms; the corrected law has 288 / 166 / 10 / 0)
/// and the share of 500 random points of specs/paper.toml's space that break
/// its requirements (the corrected law: 0.3 %):
/// k7 = 25: 474 / 395 / 109 / 1 and 59.6 %; 50: 376 / 288 / 101 / 0 and
/// 17.4 %; 100: 369 / 289 / 107 / 5 and 8.2 %. A small k7 tracks tau_des
/// slowly, and the mission's corners (where q_d moves, which the proof does
/// not cover) ring; 100 keeps the sweep's goal (10x the corrected law at 50 ms,
/// no fewer cells at 0-20 ms) and breaks the requirements least.
pub const DEFAULT_K7: f64 = 100.0;
/// The lag-aware law's default gamma (1/(N m)^2).
pub const DEFAULT_GAMMA: f64 = 1.0;

/// A law of the backstepping family of section 4.2: the virtual control
/// alpha1, the torque tau_b and the Lyapunov function V2 built on them.
pub trait BackstepLaw {
    /// The control torque tau_b (N m, body).
    fn tau_b(&self, q_b: &Quat, w: &Vector3<f64>, q_d: &Quat) -> Vector3<f64>;

    /// The virtual control alpha1 (rad/s, body).
    fn alpha1(&self, q_b: &Quat, q_d: &Quat) -> Vector3<f64>;

    /// The nominal inertia entries `[Jxx, Jyy, Jzz, Jxy, Jxz, Jyz]` (kg m^2).
    fn inertia(&self) -> &[f64; 6];

    /// V2 = 1/2 |z1|^2 + 1/2 z2^T J z2 (eq. 31), with this law's alpha1 in
    /// `z2 = w - alpha1`.
    #[inline]
    fn v2(&self, q_b: &Quat, w: &Vector3<f64>, q_d: &Quat) -> f64 {
        crate::control::lyapunov::v2(q_b, w, q_d, &self.alpha1(q_b, q_d), self.inertia())
    }

    /// V2 for a desired attitude moving at `w_d` (rad/s, desired-frame
    /// axes): `z2 = w - w_r - alpha1` with `w_r = D(q_b) D(q_d)^T w_d`, the
    /// function the feed-forward laws decrease (derivation T5).
    #[inline]
    fn v2_moving(&self, q_b: &Quat, w: &Vector3<f64>, q_d: &Quat, w_d: &Vector3<f64>) -> f64 {
        let w_r = desired_rate(q_b, q_d, w_d);
        crate::control::lyapunov::v2(q_b, w, q_d, &(self.alpha1(q_b, q_d) + w_r), self.inertia())
    }
}

/// What the studies read off a law's type rather than its name: the gains
/// it has beyond k5 and k6, and its hover linearisation. The hover
/// linearisation and the tuner's gains follow from these, so a new law
/// states them once, in its own file.
pub trait LawProperties {
    /// Attitude gains beyond k5 and k6 it reads, by their names in files
    /// (`"k7"`, `"gamma"`): the tuner searches them too.
    const EXTRA_GAINS: &'static [&'static str] = &[];
    /// Whether it commands a torque rate through the rotor lag, which the
    /// simulator converts with the sampled-data `tau_eff` (derivation L4).
    const COMMANDS_RATES: bool = false;
    /// Whether it is a law of the paper's backstepping family (with alpha1,
    /// tau_b and V2: [`BackstepLaw`]).
    const BACKSTEPPING: bool = false;
    /// Whether it has feed-forward terms for a moving `q_d`, which it adds
    /// when [`AttitudeInput::rates`] is given (and flies as for a constant
    /// `q_d` when it is not).
    const FEED_FORWARD: bool = false;
    /// The names of its two gains that play the parts of k5 and k6, as
    /// reports and its table of the scenario file write them.
    const GAIN_NAMES: [&'static str; 2] = ["k5", "k6"];
    /// Their units.
    const GAIN_UNITS: [&'static str; 2] = ["-", "-"];
    /// Its hand gains (the defaults a scenario file may leave out; the
    /// paper's Table 2 for the backstepping laws).
    const HAND_GAINS: [f64; 2] = [12.0, 4.0];

    /// The law as a backstepping law, if it is one.
    fn as_backstep(&self) -> Option<&dyn BackstepLaw> {
        None
    }

    /// One principal axis (`axis`: inertia, body axis, torque unit) of its linearisation about hover
    /// with `q_d` = the reference attitude, for a motor lag `tau_m` (s; 0:
    /// none) it is made for: the feedback `u = F [theta, w, tau_a]` of the
    /// rotor command `u` on the angle, the rate and the delivered torque.
    /// The default is the backstepping laws' `u = -K_p theta - K_d w` with
    /// `K_p = (1/2 + k5 k6) / 2`, `K_d = k6 + k5 j / 2` (derivation F1, C2).
    fn hover_feedback(axis: &HoverAxis, g: &AttitudeGains, _tau_m: f64) -> Vector3<f64> {
        backstep_hover_feedback(axis.j, g)
    }
}

/// One principal axis of a vehicle about hover, as a law's linearisation
/// sees it ([`LawProperties::hover_feedback`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HoverAxis {
    /// Its principal inertia (kg m^2).
    pub j: f64,
    /// The body axis it lies closest to (0 roll, 1 pitch, 2 yaw).
    pub body: usize,
    /// The torque of PX4's unit of normalised torque about it (N m; NaN when unknown).
    pub torque_unit: f64,
}

impl From<f64> for HoverAxis {
    /// A roll-like axis of inertia `j` with no torque unit (enough for every
    /// law but PX4's, whose linearisation is then NaN).
    fn from(j: f64) -> Self {
        Self { j, body: 0, torque_unit: f64::NAN }
    }
}

/// The backstepping laws' hover feedback `[-K_p, -K_d, 0]` ([`LawProperties::hover_feedback`]).
pub fn backstep_hover_feedback(j: f64, g: &AttitudeGains) -> Vector3<f64> {
    let kp = 0.5 * (0.5 + g.k5 * g.k6);
    let kd = g.k6 + 0.5 * g.k5 * j;
    Vector3::new(-kp, -kd, 0.0)
}

/// The backstepping gains of section 4.2 (both > 0), and the lag-aware law's third step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeGains {
    /// k5: scales the virtual control alpha1.
    pub k5: f64,
    /// k6: damps z2.
    pub k6: f64,
    /// k7 (1/s): decay of z3 (lag-aware law only).
    pub k7: f64,
    /// gamma (1/(N m)^2): weight of z3 in V3 (lag-aware law only).
    pub gamma: f64,
}

impl AttitudeGains {
    /// k5, k6 with the lag-aware law's defaults for k7 and gamma.
    pub fn new(k5: f64, k6: f64) -> Self {
        Self { k5, k6, k7: DEFAULT_K7, gamma: DEFAULT_GAMMA }
    }
}

/// The six independent entries of a symmetric inertia matrix, `[xx, yy, zz, xy, xz, yz]`.
pub fn inertia_entries(j: &Matrix3<f64>) -> [f64; 6] {
    [j[(0, 0)], j[(1, 1)], j[(2, 2)], j[(0, 1)], j[(0, 2)], j[(1, 2)]]
}

/// The desired rate in body axes, `w_r = D(q_b) D(q_d)^T w_d` (rad/s; derivation T3).
#[inline]
pub fn desired_rate(q_b: &Quat, q_d: &Quat, w_d: &Vector3<f64>) -> Vector3<f64> {
    let a = generated::corrected_law::desired_rate(&arr4(q_b), &arr4(q_d), &arr3(w_d));
    Vector3::new(a[0], a[1], a[2])
}

/// `w_r` and its time derivative `w_r_dot = -w x w_r + R w_d_dot` (body
/// axes; derivation T4) for the desired attitude's `rates`.
#[inline]
pub fn desired_rate_and_acceleration(
    q_b: &Quat,
    w: &Vector3<f64>,
    q_d: &Quat,
    rates: &crate::control::DesiredRates,
) -> (Vector3<f64>, Vector3<f64>) {
    let w_r = desired_rate(q_b, q_d, &rates.w_d);
    (w_r, desired_rate(q_b, q_d, &rates.w_d_dot) - w.cross(&w_r))
}

#[inline]
fn arr4(q: &Quat) -> [f64; 4] {
    [q[0], q[1], q[2], q[3]]
}

#[inline]
fn arr3(w: &Vector3<f64>) -> [f64; 3] {
    [w[0], w[1], w[2]]
}

/// A two-step backstepping law whose `tau_b` and `alpha1` `proofs` emits
/// into `generated::$module`: its type (gains k5, k6 and the nominal inertia
/// `[Jxx, Jyy, Jzz, Jxy, Jxz, Jyz]`), its constructor and its
/// [`BackstepLaw`] and [`AttitudeController`] impls (torque `tau_b`,
/// Lyapunov function V2). The paper's and the corrected law differ only in
/// the emitted code.
macro_rules! emitted_law {
    ($(#[$doc:meta])* $law:ident, $module:ident $(, feed_forward = $ff:ident)?) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub struct $law {
            /// k5 > 0 (scales alpha1).
            pub k5: f64,
            /// k6 > 0 (damps z2).
            pub k6: f64,
            /// Nominal inertia entries `[Jxx, Jyy, Jzz, Jxy, Jxz, Jyz]` (kg m^2, body).
            pub j: [f64; 6],
        }

        impl $law {
            /// The law with gains `k5`, `k6` and nominal inertia `j` (kg m^2, body).
            pub fn new(k5: f64, k6: f64, j: &nalgebra::Matrix3<f64>) -> Self {
                Self { k5, k6, j: $crate::control::laws::inertia_entries(j) }
            }
        }

        impl $crate::control::laws::BackstepLaw for $law {
            #[inline]
            fn tau_b(
                &self,
                q_b: &$crate::quat::Quat,
                w: &nalgebra::Vector3<f64>,
                q_d: &$crate::quat::Quat,
            ) -> nalgebra::Vector3<f64> {
                use $crate::control::laws::{arr3, arr4};
                let t = $crate::control::laws::generated::$module::tau_b(
                    &arr4(q_b),
                    &arr4(q_d),
                    &arr3(w),
                    &self.j,
                    self.k5,
                    self.k6,
                );
                nalgebra::Vector3::new(t[0], t[1], t[2])
            }

            #[inline]
            fn alpha1(&self, q_b: &$crate::quat::Quat, q_d: &$crate::quat::Quat) -> nalgebra::Vector3<f64> {
                use $crate::control::laws::arr4;
                let a = $crate::control::laws::generated::$module::alpha1(&arr4(q_b), &arr4(q_d), self.k5);
                nalgebra::Vector3::new(a[0], a[1], a[2])
            }

            #[inline]
            fn inertia(&self) -> &[f64; 6] {
                &self.j
            }
        }

        impl $crate::control::AttitudeController for $law {
            #[inline]
            fn torque(&mut self, input: &$crate::control::AttitudeInput) -> nalgebra::Vector3<f64> {
                let tau = $crate::control::laws::BackstepLaw::tau_b(self, &input.q_b, &input.w, &input.q_d);
                // Without rates the feed-forward terms are not added at all:
                // the law is then the constant-q_d law bit for bit.
                $(if let Some(r) = &input.rates {
                    return tau + self.$ff(input, r);
                })?
                tau
            }

            #[inline]
            fn lyapunov(
                &self,
                q_b: &$crate::quat::Quat,
                w: &nalgebra::Vector3<f64>,
                q_d: &$crate::quat::Quat,
            ) -> f64 {
                $crate::control::laws::BackstepLaw::v2(self, q_b, w, q_d)
            }
        }
    };
}

// After emitted_law!, which paper.rs and corrected.rs use.
mod corrected;
pub mod filter;
pub mod generated;
mod indi;
mod lag_aware;
mod paper;
pub mod portable;
pub mod px4;
mod se3;

/// The table of built-in laws: `Variant = "name" => Type`, with the
/// variant's doc. It makes [`LawKind`] (serde and clap spell it `name`),
/// [`AttitudeLaw`] and their dispatch.
macro_rules! builtin_laws {
    ($( $(#[$doc:meta])* $kind:ident = $name:literal => $law:ident ),+ $(,)?) => {
        /// The built-in attitude laws: the factory of [`AttitudeLaw`].
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
        #[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
        #[non_exhaustive]
        pub enum LawKind {
            $(
                $(#[$doc])*
                #[serde(rename = $name)]
                #[cfg_attr(feature = "cli", value(name = $name))]
                $kind,
            )+
        }

        impl LawKind {
            /// Every built-in law.
            pub const ALL: [LawKind; [$(stringify!($kind)),+].len()] = [$(LawKind::$kind),+];

            /// The name used in configs, on the CLI and in reports.
            pub fn name(self) -> &'static str {
                match self {
                    $(LawKind::$kind => $name,)+
                }
            }

            /// Its gains beyond k5 and k6 ([`LawProperties::EXTRA_GAINS`]).
            pub fn extra_gains(self) -> &'static [&'static str] {
                match self {
                    $(LawKind::$kind => <$law as LawProperties>::EXTRA_GAINS,)+
                }
            }

            /// The names of its two gains in the places of k5, k6 ([`LawProperties::GAIN_NAMES`]).
            pub fn gain_names(self) -> [&'static str; 2] {
                match self {
                    $(LawKind::$kind => <$law as LawProperties>::GAIN_NAMES,)+
                }
            }

            /// Their units ([`LawProperties::GAIN_UNITS`]).
            pub fn gain_units(self) -> [&'static str; 2] {
                match self {
                    $(LawKind::$kind => <$law as LawProperties>::GAIN_UNITS,)+
                }
            }

            /// Its hand gains ([`LawProperties::HAND_GAINS`]).
            pub fn hand_gains(self) -> [f64; 2] {
                match self {
                    $(LawKind::$kind => <$law as LawProperties>::HAND_GAINS,)+
                }
            }

            /// Whether it is a law of the paper's backstepping family ([`LawProperties::BACKSTEPPING`]).
            pub fn backstepping(self) -> bool {
                match self {
                    $(LawKind::$kind => <$law as LawProperties>::BACKSTEPPING,)+
                }
            }

            /// Whether it has feed-forward terms ([`LawProperties::FEED_FORWARD`]).
            pub fn feed_forward(self) -> bool {
                match self {
                    $(LawKind::$kind => <$law as LawProperties>::FEED_FORWARD,)+
                }
            }

            /// Whether it commands torque rates ([`LawProperties::COMMANDS_RATES`]).
            pub fn commands_rates(self) -> bool {
                match self {
                    $(LawKind::$kind => <$law as LawProperties>::COMMANDS_RATES,)+
                }
            }

            /// One axis of its hover linearisation ([`LawProperties::hover_feedback`]).
            pub fn hover_feedback(self, axis: &HoverAxis, g: &AttitudeGains, tau_m: f64) -> Vector3<f64> {
                match self {
                    $(LawKind::$kind => <$law as LawProperties>::hover_feedback(axis, g, tau_m),)+
                }
            }
        }

        /// One built-in law, of the kind [`AttitudeLaw::kind`] names.
        // One law per run, held by value in the simulator's hot loop: a box
        // would put every step behind a pointer and an allocation.
        #[allow(clippy::large_enum_variant)]
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub enum AttitudeLaw {
            $(
                $(#[$doc])*
                $kind($law),
            )+
        }

        impl AttitudeLaw {
            /// The law of `kind` with gains `k5`, `k6` and nominal inertia `j`
            /// (kg m^2, body). The lag-aware law needs
            /// [`AttitudeLaw::with_rotors`] too; without it (tau_m = 0) it
            /// flies the corrected law.
            pub fn new(kind: LawKind, k5: f64, k6: f64, j: &Matrix3<f64>) -> Self {
                match kind {
                    $(LawKind::$kind => AttitudeLaw::$kind($law::new(k5, k6, j)),)+
                }
            }

            /// Which law.
            pub fn kind(&self) -> LawKind {
                match self {
                    $(AttitudeLaw::$kind(_) => LawKind::$kind,)+
                }
            }
        }

        impl AttitudeLaw {
            /// The law as a backstepping law (alpha1, tau_b, V2), if it is one
            /// ([`LawProperties::BACKSTEPPING`]).
            pub fn backstep(&self) -> Option<&dyn BackstepLaw> {
                match self {
                    $(AttitudeLaw::$kind(l) => l.as_backstep(),)+
                }
            }
        }

        impl AttitudeController for AttitudeLaw {
            #[inline]
            fn torque(&mut self, input: &AttitudeInput) -> Vector3<f64> {
                match self {
                    $(AttitudeLaw::$kind(l) => l.torque(input),)+
                }
            }

            #[inline]
            fn command(&mut self, input: &AttitudeInput) -> AttitudeCommand {
                match self {
                    $(AttitudeLaw::$kind(l) => l.command(input),)+
                }
            }

            #[inline]
            fn lyapunov(&self, q_b: &Quat, w: &Vector3<f64>, q_d: &Quat) -> f64 {
                match self {
                    $(AttitudeLaw::$kind(l) => AttitudeController::lyapunov(l, q_b, w, q_d),)+
                }
            }
        }
    };
}

builtin_laws! {
    /// Eq. 33 verbatim.
    Paper = "paper" => PaperLaw,
    /// The law re-derived in `proofs/` (negative V2_dot for any constant q_d).
    Corrected = "corrected" => CorrectedLaw,
    /// The corrected law with a third backstepping step through the rotor
    /// lag (negative V3_dot while the rotor command is attainable).
    LagAware = "lag-aware" => LagAwareLaw,
    /// Geometric control on SO(3) (Lee, Leok, McClamroch 2010; RotorPy's SE3Control).
    Se3 = "se3" => Se3Law,
    /// PX4's cascaded attitude P and rate PID (mc_att_control, rate_control).
    Px4 = "px4" => Px4Law,
    /// Incremental nonlinear dynamic inversion (Smeur, Chu, de Croon 2016).
    Indi = "indi" => IndiLaw,
}

impl LawKind {
    /// The paper's backstepping family, the laws every study compares by
    /// default (`--laws`); the peer laws fly where they are named.
    pub const BACKSTEPPING: [LawKind; 3] = [LawKind::Paper, LawKind::Corrected, LawKind::LagAware];
    /// The field's controllers beside the backstepping family.
    pub const PEERS: [LawKind; 3] = [LawKind::Se3, LawKind::Px4, LawKind::Indi];
}

impl std::fmt::Display for LawKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(LawKind::name(*self))
    }
}

impl std::str::FromStr for LawKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        LawKind::ALL.into_iter().find(|l| l.name() == s).ok_or_else(|| {
            let names: Vec<&str> = LawKind::ALL.iter().map(|l| LawKind::name(*l)).collect();
            format!("unknown attitude law {s:?}; allowed: {}", names.join(", "))
        })
    }
}

/// The law a result was flown with, as results record it: a built-in law,
/// or a user's [`AttitudeDesign`] by its name. Written as the name alone,
/// so a result file reads the same either way.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(from = "String", into = "String")]
pub enum LawName {
    /// A built-in law.
    Builtin(LawKind),
    /// A user's design, by [`AttitudeDesign::name`].
    Design(String),
}

impl LawName {
    /// The name results record for `design`: its built-in law, or its own
    /// name. A user's design may not take a built-in law's name (its results
    /// would read as that law's): `Err` names the clash.
    pub fn of_design<D: AttitudeDesign>(design: &D) -> Result<Self, String> {
        if let Some(k) = design.builtin() {
            return Ok(LawName::Builtin(k));
        }
        let name = design.name();
        match name.parse::<LawKind>() {
            Ok(_) => Err(format!(
                "a design named {name:?} would read as the built-in law of that name in every result: give it another name"
            )),
            Err(_) => Ok(LawName::Design(name)),
        }
    }

    /// The built-in law, if it is one.
    pub fn builtin(&self) -> Option<LawKind> {
        match self {
            LawName::Builtin(k) => Some(*k),
            LawName::Design(_) => None,
        }
    }

    /// Its name.
    pub fn as_str(&self) -> &str {
        match self {
            LawName::Builtin(k) => LawKind::name(*k),
            LawName::Design(n) => n,
        }
    }
}

impl From<String> for LawName {
    fn from(s: String) -> Self {
        s.parse::<LawKind>().map_or(LawName::Design(s), LawName::Builtin)
    }
}

impl From<LawName> for String {
    fn from(n: LawName) -> Self {
        n.as_str().to_string()
    }
}

impl From<LawKind> for LawName {
    fn from(k: LawKind) -> Self {
        LawName::Builtin(k)
    }
}

impl PartialEq<LawKind> for LawName {
    fn eq(&self, k: &LawKind) -> bool {
        self.builtin() == Some(*k)
    }
}

impl std::fmt::Display for LawName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.as_str())
    }
}

impl AttitudeLaw {
    /// The lag-aware law's third step (gains k7, gamma, the nominal mixer,
    /// the motor time constant it assumes, s); the other laws have none and
    /// are returned as they are.
    pub fn with_rotors(self, k7: f64, gamma: f64, mixer: &MixerMatrix, tau_m: f64) -> Self {
        match self {
            AttitudeLaw::LagAware(l) => AttitudeLaw::LagAware(l.with_rotors(k7, gamma, mixer, tau_m)),
            other => other,
        }
    }

    /// What the peer laws read off the vehicle (its nominal mixer and top
    /// rotor speed): INDI's torque from the measured rotor speeds, PX4's
    /// unit of normalised torque. The other laws are returned as they are.
    pub fn with_vehicle(self, vehicle: &Vehicle) -> Self {
        match self {
            AttitudeLaw::Indi(l) => AttitudeLaw::Indi(l.with_mixer(vehicle.geometry.mixer())),
            AttitudeLaw::Px4(l) => AttitudeLaw::Px4(l.with_mixer(vehicle.geometry.mixer(), vehicle.speed_max)),
            other => other,
        }
    }
}

impl AttitudeDesign for LawKind {
    type Controller = AttitudeLaw;

    fn name(&self) -> String {
        LawKind::name(*self).to_string()
    }

    fn linearisation(&self) -> LawKind {
        *self
    }

    fn builtin(&self) -> Option<LawKind> {
        Some(*self)
    }

    fn controller(&self, gains: &AttitudeGains, vehicle: &Vehicle) -> AttitudeLaw {
        AttitudeLaw::new(*self, gains.k5, gains.k6, &vehicle.inertia)
            .with_rotors(gains.k7, gains.gamma, vehicle.geometry.mixer(), vehicle.tau_m)
            .with_vehicle(vehicle)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quat;

    /// A user's design that takes a built-in law's name.
    struct Impostor;

    impl AttitudeDesign for Impostor {
        type Controller = CorrectedLaw;
        fn name(&self) -> String {
            "corrected".into()
        }
        fn controller(&self, g: &AttitudeGains, v: &Vehicle) -> CorrectedLaw {
            CorrectedLaw::new(g.k5, g.k6, &v.inertia)
        }
    }

    #[test]
    fn law_names_round_trip_and_a_design_cannot_pose_as_a_built_in_law() {
        for k in LawKind::ALL {
            let n = LawName::of_design(&k).unwrap();
            assert_eq!(n, LawName::Builtin(k));
            let json = serde_json::to_string(&n).unwrap();
            assert_eq!(json, format!("\"{}\"", k.name()));
            assert_eq!(serde_json::from_str::<LawName>(&json).unwrap(), n);
            assert_eq!(format!("{:>12}|", n), format!("{:>12}|", k.name()), "Display pads like the name");
        }
        let pd = LawName::Design("pd".into());
        assert_eq!(serde_json::from_str::<LawName>(&serde_json::to_string(&pd).unwrap()).unwrap(), pd);
        let e = LawName::of_design(&Impostor).unwrap_err();
        assert!(e.contains("\"corrected\"") && e.contains("another name"), "{e}");
    }

    /// The hand-written family lists agree with each law's own BACKSTEPPING flag.
    #[test]
    fn the_family_lists_split_every_law_by_its_flag() {
        let family: Vec<LawKind> = LawKind::ALL.into_iter().filter(|l| l.backstepping()).collect();
        let peers: Vec<LawKind> = LawKind::ALL.into_iter().filter(|l| !l.backstepping()).collect();
        assert_eq!(family, LawKind::BACKSTEPPING);
        assert_eq!(peers, LawKind::PEERS);
    }

    /// At the equilibrium (q_b = q_d, w = 0) both laws command zero torque,
    /// for either sign of q_d and any desired attitude.
    #[test]
    fn zero_torque_at_equilibrium() {
        let j = Matrix3::new(0.0226, 0.0, 0.0, 0.0, 0.0222, 0.0, 0.0, 0.0, 0.0376);
        for kind in [LawKind::Paper, LawKind::Corrected] {
            let law = AttitudeLaw::new(kind, 12.0, 4.0, &j);
            for q_d in [quat::identity(), quat::from_axis_angle(&Vector3::new(0.2, -0.4, 1.0), 0.7)] {
                for sign in [1.0, -1.0] {
                    let t = law.backstep().unwrap().tau_b(&(q_d * sign), &Vector3::zeros(), &(q_d * sign));
                    // z1 = 0 up to rounding of a unit-quaternion product (~1e-16),
                    // scaled by gains up to k5 k6 = 48: 1e-13 is the rounding bound.
                    assert!(t.norm() < 1e-13, "{kind:?}: {t}");
                    assert!(law.backstep().unwrap().v2(&(q_d * sign), &Vector3::zeros(), &(q_d * sign)).abs() < 1e-15);
                }
            }
        }
    }
}
