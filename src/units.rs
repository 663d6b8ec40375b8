//! Unit conversions at the edges (config, CLI, reports). Inside the code
//! everything is SI; rpm and degrees are converted once, with these constants.

/// rpm -> rad/s.
pub const RPM_TO_RAD_S: f64 = std::f64::consts::PI / 30.0;

/// rad/s -> rpm.
pub const RAD_S_TO_RPM: f64 = 30.0 / std::f64::consts::PI;
