//! A run's trace as CSV, one row per control step: SI except Phi in degrees
//! and rotor speeds in rpm. Written with the `csv` crate from [`TraceRow`],
//! whose field names are the header; the rotor columns are those of the
//! vehicle's rotor count.

use serde::Serialize;

use crate::allocation::{MAX_ROTORS, RotorVector};
use crate::report::table::{Fixed, Sci};
use crate::sim::Sample;
use crate::units::RAD_S_TO_RPM;

/// One row of the trace CSV.
#[derive(Debug, Clone, Serialize)]
pub struct TraceRow {
    /// Time (s).
    t: Fixed<4>,
    /// rx
    rx: Fixed<6>,
    /// ry
    ry: Fixed<6>,
    /// rz
    rz: Fixed<6>,
    /// vx
    vx: Fixed<6>,
    /// vy
    vy: Fixed<6>,
    /// vz
    vz: Fixed<6>,
    /// q1
    q1: Fixed<8>,
    /// q2
    q2: Fixed<8>,
    /// q3
    q3: Fixed<8>,
    /// q4
    q4: Fixed<8>,
    /// wx
    wx: Fixed<6>,
    /// wy
    wy: Fixed<6>,
    /// wz
    wz: Fixed<6>,
    /// rdx
    rdx: Fixed<6>,
    /// rdy
    rdy: Fixed<6>,
    /// rdz
    rdz: Fixed<6>,
    /// qd1
    qd1: Fixed<8>,
    /// qd2
    qd2: Fixed<8>,
    /// qd3
    qd3: Fixed<8>,
    /// qd4
    qd4: Fixed<8>,
    /// Phi (deg), eq. 7.
    phi_deg: Fixed<6>,
    /// Commanded thrust (N).
    f: Fixed<6>,
    /// taux
    taux: Sci<6>,
    /// tauy
    tauy: Sci<6>,
    /// tauz
    tauz: Sci<6>,
    /// V2 of the law (eq. 31), NaN if it has none.
    v2: Sci<6>,
    /// 1 when the allocator could not meet the demand.
    saturated: u8,
    #[serde(skip_serializing_if = "Option::is_none")]
    rotor1_rpm: Option<Fixed<2>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    rotor2_rpm: Option<Fixed<2>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    rotor3_rpm: Option<Fixed<2>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    rotor4_rpm: Option<Fixed<2>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    rotor5_rpm: Option<Fixed<2>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    rotor6_rpm: Option<Fixed<2>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    rotor7_rpm: Option<Fixed<2>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    rotor8_rpm: Option<Fixed<2>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    rotor1_cmd_rpm: Option<Fixed<2>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    rotor2_cmd_rpm: Option<Fixed<2>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    rotor3_cmd_rpm: Option<Fixed<2>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    rotor4_cmd_rpm: Option<Fixed<2>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    rotor5_cmd_rpm: Option<Fixed<2>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    rotor6_cmd_rpm: Option<Fixed<2>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    rotor7_cmd_rpm: Option<Fixed<2>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    rotor8_cmd_rpm: Option<Fixed<2>>,
}

impl TraceRow {
    /// The row of sample `s` of a vehicle with `n_rotors` rotors.
    pub fn new(s: &Sample, n_rotors: usize) -> Self {
        let rpm = |i: usize, v: &RotorVector| (i < n_rotors.min(MAX_ROTORS)).then(|| Fixed(v[i] * RAD_S_TO_RPM));
        Self {
            t: Fixed(s.t),
            rx: Fixed(s.r.x),
            ry: Fixed(s.r.y),
            rz: Fixed(s.r.z),
            vx: Fixed(s.v.x),
            vy: Fixed(s.v.y),
            vz: Fixed(s.v.z),
            q1: Fixed(s.q[0]),
            q2: Fixed(s.q[1]),
            q3: Fixed(s.q[2]),
            q4: Fixed(s.q[3]),
            wx: Fixed(s.w.x),
            wy: Fixed(s.w.y),
            wz: Fixed(s.w.z),
            rdx: Fixed(s.r_d.x),
            rdy: Fixed(s.r_d.y),
            rdz: Fixed(s.r_d.z),
            qd1: Fixed(s.q_d[0]),
            qd2: Fixed(s.q_d[1]),
            qd3: Fixed(s.q_d[2]),
            qd4: Fixed(s.q_d[3]),
            phi_deg: Fixed(s.phi.to_degrees()),
            f: Fixed(s.f),
            taux: Sci(s.tau.x),
            tauy: Sci(s.tau.y),
            tauz: Sci(s.tau.z),
            v2: Sci(s.v2),
            saturated: u8::from(s.saturated),
            rotor1_rpm: rpm(0, &s.rotor),
            rotor2_rpm: rpm(1, &s.rotor),
            rotor3_rpm: rpm(2, &s.rotor),
            rotor4_rpm: rpm(3, &s.rotor),
            rotor5_rpm: rpm(4, &s.rotor),
            rotor6_rpm: rpm(5, &s.rotor),
            rotor7_rpm: rpm(6, &s.rotor),
            rotor8_rpm: rpm(7, &s.rotor),
            rotor1_cmd_rpm: rpm(0, &s.rotor_cmd),
            rotor2_cmd_rpm: rpm(1, &s.rotor_cmd),
            rotor3_cmd_rpm: rpm(2, &s.rotor_cmd),
            rotor4_cmd_rpm: rpm(3, &s.rotor_cmd),
            rotor5_cmd_rpm: rpm(4, &s.rotor_cmd),
            rotor6_cmd_rpm: rpm(5, &s.rotor_cmd),
            rotor7_cmd_rpm: rpm(6, &s.rotor_cmd),
            rotor8_cmd_rpm: rpm(7, &s.rotor_cmd),
        }
    }
}

/// Streams a trace into a CSV file.
pub struct TraceWriter<W: std::io::Write> {
    csv: csv::Writer<W>,
    n_rotors: usize,
}

impl<W: std::io::Write> TraceWriter<W> {
    /// A writer for a vehicle with `n_rotors` rotors (the header comes with the first row).
    pub fn new(out: W, n_rotors: usize) -> Self {
        Self { csv: csv::Writer::from_writer(out), n_rotors }
    }

    /// Append one sample.
    pub fn write(&mut self, s: &Sample) -> Result<(), csv::Error> {
        self.csv.serialize(TraceRow::new(s, self.n_rotors))
    }

    /// Flush everything written so far.
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.csv.flush()
    }

    /// Flush and hand back the underlying writer.
    pub fn into_inner(self) -> std::io::Result<W> {
        self.csv.into_inner().map_err(|e| std::io::Error::new(e.error().kind(), e.error().to_string()))
    }
}
