//! References `r_d(t)` for the position loop: the [`Reference`] trait with
//! the derivatives a reference may give ([`Flat`]), the paper's waypoint path
//! (section 5: a point moving at constant speed along the polyline P1 -> P2
//! -> ... -> P5, then holding the last waypoint) and a fixed hover point
//! ([`Hold`]).

use nalgebra::Vector3;

/// A reference position `r_d(t)` (inertial, m). Any trajectory a user writes
/// implements this and flies in the simulator.
pub trait Reference {
    /// r_d at time `t` (s).
    fn position(&self, t: f64) -> Vector3<f64>;

    /// Time (s) after which the reference holds still; a run lasts this plus
    /// the settle time unless its length is set.
    fn duration(&self) -> f64;

    /// Where the reference ends (m).
    fn end(&self) -> Vector3<f64>;

    /// Times (s) at which the reference passes its waypoints, ascending,
    /// the first 0 (a reference without waypoints: only the start).
    fn waypoint_times(&self) -> Vec<f64> {
        vec![0.0]
    }

    /// r_d and its time derivatives at `t` (s). The default differentiates
    /// nothing: a reference that knows its derivatives overrides it.
    fn flat(&self, t: f64) -> Flat {
        Flat::at_rest(self.position(t))
    }
}

/// The reference and its time derivatives at one time (inertial, m, m/s, m/s^2, m/s^3, m/s^4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Flat {
    /// r_d (m).
    pub position: Vector3<f64>,
    /// r_d' (m/s).
    pub velocity: Vector3<f64>,
    /// r_d'' (m/s^2).
    pub acceleration: Vector3<f64>,
    /// r_d''' (m/s^3).
    pub jerk: Vector3<f64>,
    /// r_d'''' (m/s^4).
    pub snap: Vector3<f64>,
}

impl Flat {
    /// At rest at `p`.
    pub fn at_rest(p: Vector3<f64>) -> Self {
        let z = Vector3::zeros();
        Self { position: p, velocity: z, acceleration: z, jerk: z, snap: z }
    }

    /// Derivative `n` (0: position .. 4: snap).
    pub fn derivative(&self, n: usize) -> Vector3<f64> {
        match n {
            0 => self.position,
            1 => self.velocity,
            2 => self.acceleration,
            3 => self.jerk,
            _ => self.snap,
        }
    }
}

/// Hold one point (the gain-region sweep's hover).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hold(pub Vector3<f64>);

impl Reference for Hold {
    #[inline]
    fn position(&self, _t: f64) -> Vector3<f64> {
        self.0
    }

    fn duration(&self) -> f64 {
        0.0
    }

    fn end(&self) -> Vector3<f64> {
        self.0
    }
}

impl Reference for WaypointPath {
    #[inline]
    fn position(&self, t: f64) -> Vector3<f64> {
        WaypointPath::position(self, t)
    }

    fn duration(&self) -> f64 {
        WaypointPath::duration(self)
    }

    fn end(&self) -> Vector3<f64> {
        WaypointPath::end(self)
    }

    fn waypoint_times(&self) -> Vec<f64> {
        self.cumulative.iter().map(|s| s / self.speed).collect()
    }

    /// The velocity is the speed along the segment flown (0 before the
    /// start and from the end on; at a corner, the incoming segment's); the
    /// acceleration is an impulse at each corner, which no sample holds: it
    /// and the higher derivatives are 0 between the corners.
    #[inline]
    fn flat(&self, t: f64) -> Flat {
        let (position, k) = self.locate(t);
        let s = self.speed * t;
        let velocity = match k {
            Some(k) if s >= 0.0 && s < self.length() => self.velocities[k],
            _ => Vector3::zeros(),
        };
        let z = Vector3::zeros();
        Flat { position, velocity, acceleration: z, jerk: z, snap: z }
    }
}

/// Constant-speed path along waypoints (inertial, m).
#[derive(Debug, Clone, PartialEq)]
pub struct WaypointPath {
    points: Vec<Vector3<f64>>,
    /// Arc length at each waypoint (m).
    cumulative: Vec<f64>,
    /// Per segment: start, direction (end - start), 1 / |direction|^2 (0 if degenerate).
    segments: Vec<(Vector3<f64>, Vector3<f64>, f64)>,
    /// Per segment: the reference's velocity along it (m/s; 0 if degenerate).
    velocities: Vec<Vector3<f64>>,
    speed: f64,
}

impl WaypointPath {
    /// A path through `points` (at least one) at `speed` m/s (> 0).
    pub fn new(points: &[Vector3<f64>], speed: f64) -> Self {
        let mut cumulative = vec![0.0];
        for w in points.windows(2) {
            let last = *cumulative.last().unwrap_or(&0.0);
            cumulative.push(last + (w[1] - w[0]).norm());
        }
        let segments = points
            .windows(2)
            .map(|w| {
                let d = w[1] - w[0];
                let l2 = d.norm_squared();
                (w[0], d, if l2 > 0.0 { 1.0 / l2 } else { 0.0 })
            })
            .collect::<Vec<_>>();
        let velocities = segments.iter().map(|(_, d, inv)| d * (speed * inv.sqrt())).collect();
        Self { points: points.to_vec(), cumulative, segments, velocities, speed }
    }

    /// Total length (m).
    pub fn length(&self) -> f64 {
        *self.cumulative.last().unwrap_or(&0.0)
    }

    /// Time to reach the last waypoint (s).
    pub fn duration(&self) -> f64 {
        self.length() / self.speed
    }

    /// The last waypoint.
    pub fn end(&self) -> Vector3<f64> {
        *self.points.last().unwrap_or(&Vector3::zeros())
    }

    /// The waypoints.
    pub fn points(&self) -> &[Vector3<f64>] {
        &self.points
    }

    /// r_d(t) (m).
    #[inline(always)]
    pub fn position(&self, t: f64) -> Vector3<f64> {
        self.locate(t).0
    }

    /// r_d(t) and the segment it lies on (None past the last waypoint, or for one point).
    #[inline(always)]
    fn locate(&self, t: f64) -> (Vector3<f64>, Option<usize>) {
        let s = (self.speed * t).clamp(0.0, self.length());
        for k in 1..self.cumulative.len() {
            if s <= self.cumulative[k] {
                let seg = self.cumulative[k] - self.cumulative[k - 1];
                let frac = if seg > 0.0 { (s - self.cumulative[k - 1]) / seg } else { 1.0 };
                return (self.points[k - 1] + (self.points[k] - self.points[k - 1]) * frac, Some(k - 1));
            }
        }
        (self.end(), None)
    }

    /// Distance from `r` to the path polyline (m).
    pub fn distance_to_path(&self, r: &Vector3<f64>) -> f64 {
        if self.points.len() == 1 {
            return (r - self.points[0]).norm();
        }
        let mut best = f64::INFINITY;
        for (a, d, inv) in &self.segments {
            let ra = r - a;
            let t = (ra.dot(d) * inv).clamp(0.0, 1.0);
            best = best.min((ra - d * t).norm_squared());
        }
        best.sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moves_at_constant_speed_and_holds_the_end() {
        let pts = [Vector3::zeros(), Vector3::new(0.0, 0.0, 8.0), Vector3::new(8.0, 0.0, 8.0)];
        let p = WaypointPath::new(&pts, 2.0);
        assert_eq!(p.length(), 16.0);
        assert_eq!(p.duration(), 8.0);
        assert!((p.position(1.0) - Vector3::new(0.0, 0.0, 2.0)).norm() < 1e-12);
        assert!((p.position(5.0) - Vector3::new(2.0, 0.0, 8.0)).norm() < 1e-12);
        assert!((p.position(100.0) - pts[2]).norm() < 1e-12);
        assert!((p.distance_to_path(&Vector3::new(4.0, 1.0, 8.0)) - 1.0).abs() < 1e-12);
    }
}
