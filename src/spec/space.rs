//! The uncertainty space a specification is verified over: a box of ranges,
//! one per varied quantity, declared in the spec file's `[space]` table. A
//! point of the box is a complete, replayable scenario (with the file's
//! scenario and law): `study::verify` turns it into a run.
//!
//! ```toml
//! [space]
//! psi_deg = [-180, 180]            # heading (deg)
//! attitude_error_deg = [0, 20]     # initial attitude error angle (deg), about the axis below
//! axis_azimuth_deg = [-180, 180]   # that axis: azimuth in the body x-y plane (deg)
//! axis_elevation_deg = [-90, 90]   # and elevation towards z_b (deg)
//! body_rate = [-0.3, 0.3]          # initial body rate, each axis (rad/s)
//! tau_m = [0.0, 0.05]              # motor time constant (s)
//! k5 = [5, 20]                     # gains
//! k6 = [2, 8]
//! speed = [0.5, 2.0]               # reference speed (m/s)
//! model_error = [0, 0.05]          # half-width of the drawn error on J, k_f, k_tau (-)
//! mass_error = [-0.1, 0.1]         # plant mass over the nominal the controllers assume, minus 1 (-)
//! seed = [0, 1000000]              # noise, disturbance and model-error seed (integers)
//! reference = ["linear", "minsnap"] # the references flown, drawn with equal weight
//! ```
//!
//! `reference` is a choice, not a range: a point holds the index of the
//! reference it flies ([`reference_of`]), 0 for linear and 1 for minsnap.

use serde::Deserialize;

use crate::sim::ReferenceKind;

/// A quantity the space varies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Dim {
    /// Heading psi (deg).
    PsiDeg,
    /// Initial attitude error angle (deg).
    AttitudeErrorDeg,
    /// Azimuth of the attitude error's axis in the body x-y plane (deg).
    AxisAzimuthDeg,
    /// Elevation of that axis towards z_b (deg).
    AxisElevationDeg,
    /// Initial body rate about x_b (rad/s).
    RateX,
    /// Initial body rate about y_b (rad/s).
    RateY,
    /// Initial body rate about z_b (rad/s).
    RateZ,
    /// Motor time constant tau_m (s).
    TauM,
    /// Gain k5.
    K5,
    /// Gain k6.
    K6,
    /// Reference speed (m/s).
    Speed,
    /// Half-width of the drawn relative error on J, k_f, k_tau (-).
    ModelError,
    /// Relative error of the plant's mass over the nominal (-).
    MassError,
    /// Run seed (integer).
    Seed,
    /// The mission's reference, by its index in [`REFERENCES`] (a choice).
    Reference,
}

/// The references a space chooses among, in the order of their indices.
pub const REFERENCES: [ReferenceKind; 2] = [ReferenceKind::Linear, ReferenceKind::MinSnap];

/// The reference of a [`Dim::Reference`] value (its index, rounded; out of range: the nearest end).
pub fn reference_of(value: f64) -> ReferenceKind {
    let i = if value.is_finite() { value.round().clamp(0.0, (REFERENCES.len() - 1) as f64) as usize } else { 0 };
    REFERENCES[i]
}

/// The index of `kind` in [`REFERENCES`].
pub fn reference_index(kind: ReferenceKind) -> f64 {
    REFERENCES.iter().position(|&k| k == kind).unwrap_or(0) as f64
}

impl Dim {
    /// Every quantity, in the order a `[space]` table's ranges are built.
    pub const ALL: [Dim; 15] = [
        Dim::PsiDeg,
        Dim::AttitudeErrorDeg,
        Dim::AxisAzimuthDeg,
        Dim::AxisElevationDeg,
        Dim::RateX,
        Dim::RateY,
        Dim::RateZ,
        Dim::TauM,
        Dim::K5,
        Dim::K6,
        Dim::Speed,
        Dim::ModelError,
        Dim::MassError,
        Dim::Seed,
        Dim::Reference,
    ];

    /// The quantity of a [`Dim::name`].
    pub fn from_name(name: &str) -> Option<Dim> {
        Self::ALL.into_iter().find(|d| d.name() == name)
    }

    /// The key of this quantity in a `[space]` table (the body rate is one
    /// key, `body_rate`, for all three axes).
    pub fn name(self) -> &'static str {
        match self {
            Dim::PsiDeg => "psi_deg",
            Dim::AttitudeErrorDeg => "attitude_error_deg",
            Dim::AxisAzimuthDeg => "axis_azimuth_deg",
            Dim::AxisElevationDeg => "axis_elevation_deg",
            Dim::RateX => "body_rate_x",
            Dim::RateY => "body_rate_y",
            Dim::RateZ => "body_rate_z",
            Dim::TauM => "tau_m",
            Dim::K5 => "k5",
            Dim::K6 => "k6",
            Dim::Speed => "speed",
            Dim::ModelError => "model_error",
            Dim::MassError => "mass_error",
            Dim::Seed => "seed",
            Dim::Reference => "reference",
        }
    }

    /// Whether the quantity is a choice among a few values (it is not
    /// interpolated: a shrink goes straight to its nominal value or stays).
    pub fn is_choice(self) -> bool {
        self == Dim::Reference
    }

    /// `value` as a person reads it: a reference by its name.
    pub fn show(self, value: f64) -> String {
        match self {
            Dim::Reference => reference_of(value).name().to_string(),
            Dim::Seed => format!("{value:.0}"),
            _ => format!("{value:.6}"),
        }
    }
}

/// One range of the box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// What it varies.
    pub dim: Dim,
    /// Lowest value.
    pub lo: f64,
    /// Highest value.
    pub hi: f64,
}

/// The box: the ranges, in a fixed order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Space {
    /// The ranges.
    pub ranges: Vec<Range>,
}

impl serde::Serialize for Dim {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for Dim {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        Dim::from_name(&name).ok_or_else(|| {
            let names: Vec<&str> = Dim::ALL.iter().map(|d| d.name()).collect();
            serde::de::Error::custom(format!("unknown quantity {name:?}: expected one of {}", names.join(", ")))
        })
    }
}

/// A point of the box: one value per range, in the box's order.
#[derive(Debug, Clone, PartialEq, serde::Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Point {
    /// `(quantity, value)`, in the box's order.
    pub values: Vec<(Dim, f64)>,
}

impl Point {
    /// The value of `dim`, if the box varies it.
    pub fn get(&self, dim: Dim) -> Option<f64> {
        self.values.iter().find(|(d, _)| *d == dim).map(|(_, v)| *v)
    }
}

impl std::fmt::Display for Point {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let parts: Vec<String> = self.values.iter().map(|(d, v)| format!("{} = {}", d.name(), d.show(*v))).collect();
        f.write_str(&parts.join(", "))
    }
}

impl Space {
    /// The point at `u` in the unit cube (one coordinate per range, each in
    /// [0, 1]); seeds are rounded down to integers, and a choice takes each
    /// of its values on an equal share of [0, 1].
    pub fn point(&self, u: &[f64]) -> Point {
        let values = self
            .ranges
            .iter()
            .zip(u)
            .map(|(r, &u)| {
                let u = u.clamp(0.0, 1.0);
                let v = if r.dim.is_choice() {
                    (r.lo + (u * (r.hi - r.lo + 1.0)).floor()).min(r.hi)
                } else {
                    r.lo + u * (r.hi - r.lo)
                };
                (r.dim, if r.dim == Dim::Seed { v.floor().min(r.hi) } else { v })
            })
            .collect();
        Point { values }
    }

    /// Number of ranges.
    pub fn len(&self) -> usize {
        self.ranges.len()
    }

    /// Whether the box varies nothing.
    pub fn is_empty(&self) -> bool {
        self.ranges.is_empty()
    }
}

/// The `[space]` table as written.
#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(crate) struct SpaceFile {
    #[serde(default, deserialize_with = "crate::strict::option_array")]
    psi_deg: Option<[f64; 2]>,
    #[serde(default, deserialize_with = "crate::strict::option_array")]
    attitude_error_deg: Option<[f64; 2]>,
    #[serde(default, deserialize_with = "crate::strict::option_array")]
    axis_azimuth_deg: Option<[f64; 2]>,
    #[serde(default, deserialize_with = "crate::strict::option_array")]
    axis_elevation_deg: Option<[f64; 2]>,
    #[serde(default, deserialize_with = "crate::strict::option_array")]
    body_rate: Option<[f64; 2]>,
    #[serde(default, deserialize_with = "crate::strict::option_array")]
    tau_m: Option<[f64; 2]>,
    #[serde(default, deserialize_with = "crate::strict::option_array")]
    k5: Option<[f64; 2]>,
    #[serde(default, deserialize_with = "crate::strict::option_array")]
    k6: Option<[f64; 2]>,
    #[serde(default, deserialize_with = "crate::strict::option_array")]
    speed: Option<[f64; 2]>,
    #[serde(default, deserialize_with = "crate::strict::option_array")]
    model_error: Option<[f64; 2]>,
    #[serde(default, deserialize_with = "crate::strict::option_array")]
    mass_error: Option<[f64; 2]>,
    #[serde(default, deserialize_with = "crate::strict::option_array")]
    seed: Option<[f64; 2]>,
    #[serde(default)]
    reference: Option<Vec<ReferenceKind>>,
}

impl SpaceFile {
    /// Validate the ranges; the message names the key and what is allowed.
    pub(crate) fn build(&self) -> Result<Space, String> {
        let mut ranges = Vec::new();
        let mut add = |key: &str, dims: &[Dim], r: Option<[f64; 2]>, allowed: (f64, f64)| -> Result<(), String> {
            let Some([lo, hi]) = r else { return Ok(()) };
            let n = crate::units::readable;
            if !(lo.is_finite() && hi.is_finite() && lo <= hi && lo >= allowed.0 && hi <= allowed.1) {
                return Err(format!(
                    "space.{key} = [{}, {}] is not allowed: need lo <= hi inside [{}, {}]",
                    n(lo),
                    n(hi),
                    n(allowed.0),
                    n(allowed.1)
                ));
            }
            if dims == [Dim::Seed] && (lo.fract() != 0.0 || hi.fract() != 0.0) {
                return Err(format!(
                    "space.seed = [{}, {}] is not allowed: seeds are whole numbers, so give an integer range, e.g. [0, 1000000]",
                    n(lo),
                    n(hi)
                ));
            }
            for &dim in dims {
                ranges.push(Range { dim, lo, hi });
            }
            Ok(())
        };
        add("psi_deg", &[Dim::PsiDeg], self.psi_deg, (-720.0, 720.0))?;
        add("attitude_error_deg", &[Dim::AttitudeErrorDeg], self.attitude_error_deg, (0.0, 180.0))?;
        add("axis_azimuth_deg", &[Dim::AxisAzimuthDeg], self.axis_azimuth_deg, (-360.0, 360.0))?;
        add("axis_elevation_deg", &[Dim::AxisElevationDeg], self.axis_elevation_deg, (-90.0, 90.0))?;
        add("body_rate", &[Dim::RateX, Dim::RateY, Dim::RateZ], self.body_rate, (-20.0, 20.0))?;
        add("tau_m", &[Dim::TauM], self.tau_m, (0.0, 1.0))?;
        add("k5", &[Dim::K5], self.k5, (1e-6, 1e6))?;
        add("k6", &[Dim::K6], self.k6, (1e-6, 1e6))?;
        add("speed", &[Dim::Speed], self.speed, (1e-3, 50.0))?;
        add("model_error", &[Dim::ModelError], self.model_error, (0.0, 0.49))?;
        add("mass_error", &[Dim::MassError], self.mass_error, (-0.5, 1.0))?;
        add("seed", &[Dim::Seed], self.seed, (0.0, 9.0e15))?;
        if let Some(list) = &self.reference {
            let names: Vec<&str> = REFERENCES.iter().map(|k| k.name()).collect();
            let mut idx: Vec<f64> = list.iter().map(|&k| reference_index(k)).collect();
            idx.sort_by(f64::total_cmp);
            let distinct = idx.windows(2).all(|w| w[0] != w[1]);
            let (Some(&lo), Some(&hi)) = (idx.first(), idx.last()) else {
                return Err(format!("space.reference = [] is not allowed: name one or more of {}", names.join(", ")));
            };
            if !distinct {
                return Err(format!(
                    "space.reference names a reference twice: give each of {} at most once",
                    names.join(", ")
                ));
            }
            ranges.push(Range { dim: Dim::Reference, lo, hi });
        }
        Ok(Space { ranges })
    }
}
