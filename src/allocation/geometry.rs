//! Rotor geometry and the mixing matrix it implies (eqs. 14, 15 and a correct
//! eq. 17): the `f64` face of [`quadstep_alloc::geometry`], where the frames,
//! the rotor numbering and the wrench map are documented.

pub use quadstep_alloc::geometry::{GeometryError, MAX_ROTORS, Spin};

/// A body wrench `[f, tau_x, tau_y, tau_z]` (N, N m, body axes).
pub type Wrench = quadstep_alloc::Wrench<f64>;
/// Rotor-space vector (one entry per rotor, unused entries zero).
pub type RotorVector = quadstep_alloc::RotorVector<f64>;
/// The mixing matrix type: wrench = M u.
pub type MixerMatrix = quadstep_alloc::MixerMatrix<f64>;
/// One rotor (eqs. 14-15), in `f64`.
pub type Rotor = quadstep_alloc::Rotor<f64>;
/// A validated rotor layout with its mixing matrix, in `f64`.
pub type RotorGeometry = quadstep_alloc::RotorGeometry<f64>;
