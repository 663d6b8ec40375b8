//! The corrected law's problems over `(e, w)` with the paper's Lyapunov
//! function V2: the problem and its interval enclosures ([`problem`]),
//! c*_free (the torque is attainable below the level: [`search`], its
//! certificate and checker in [`certificate`]) and c*_sat (V2 decreases with
//! the allocator's delivered torque: [`saturated`]).

pub mod active_set;
pub mod certificate;
pub mod problem;
pub mod saturated;
pub mod search;
