//! Controllers: position control (section 4.1), the attitude laws (section
//! 4.2) and the Lyapunov functions they are built on.

pub mod attitude;
pub mod desired;
pub mod feedforward;
pub mod jet;
pub mod laws;
pub mod lyapunov;
pub mod position;
pub mod reference;

pub use attitude::{AttitudeCommand, AttitudeController, AttitudeDesign, AttitudeInput, AttitudeParams, PeerGains};
pub use desired::{BodyMotion, DesiredRates};
pub use laws::generated;
pub use laws::{
    AttitudeGains, AttitudeLaw, BackstepLaw, CorrectedLaw, HoverAxis, IndiLaw, LagAwareLaw, LawKind, LawName,
    LawProperties, PaperLaw, Px4Law, Se3Law,
};
pub use position::{
    PositionCommand, PositionControl, PositionController, PositionInput, PositionParams, choose_sign, desired_attitude,
    position_control,
};
