//! c*_sat: the largest level below which `V2` decreases with the torque the
//! allocator actually delivers, saturated where it must be.
//!
//! With a torque `tau` applied instead of `tau_b`, the rigid body gives
//! `V2_dot = -k5/2 |e|^2 - k6 |z|^2 + z^T (tau - tau_b)` (the derivation's
//! step L1 with `z3 = tau - tau_b`). Where `tau_b` is attainable the allocator
//! delivers it and the first two terms decide. Elsewhere `tau` is the box
//! QP's solution, which this module encloses over a box of states by the
//! QP's structure: the optimum is the projection, in the Hessian's norm `H`,
//! of the unconstrained optimum `H^-1 B d` (affine in the demand `d`) onto
//! the box of squared speeds, and a projection onto a convex set is
//! non-expansive. So for demands `d` around a centre `d_c`,
//! `|x*(d) - x*(d_c)|_H <= |H^-1 B (d - d_c)|_H = sqrt((d - d_c)^T K (d - d_c))`,
//! `K = B^T H^-1 B`, and each torque component moves by at most that times
//! `sqrt(m_k^T H^-1 m_k)` (`m_k` its row of the scaled mixer). `x*(d_c)` is
//! the exact solver's; its error is bounded from its KKT residual `r` by
//! `(1 + L) / mu r` (`mu`, `L` the extreme eigenvalues of `H`).
//!
//! With the torque-bounded allocator (`exact`, [`TorqueBounds::ZeroToDemand`])
//! the feasible set moves with the demand and that projection argument does
//! not apply. What it gives instead is its defining property: each delivered
//! torque component lies between zero and the demanded one, to the bounds'
//! slack (half the met tolerance) and the solver's acceptance (a quarter
//! more). So `tau_k - tau_b,k` lies in the hull of `-tau_b,k` and 0, widened
//! by `3/4` of `AXIS_TOLERANCE` of the axis' full scale and rounding, over
//! any box of states, with no solve at all. Coarser than the projection
//! bound, and sound for any allocator with the property.
//!
//! Leaves of the partition: outside, attainable (as for c*_free), V2
//! decreasing (`V2_dot < 0` proved on the box), or `V2 >= level`.

use crate::units::Readable as R;
use nalgebra::{Matrix4, SymmetricEigen, Vector4};
use serde::{Deserialize, Serialize};

use crate::allocation::{AXIS_TOLERANCE, ExactSolver, QpData, Rotor, RotorGeometry, Spin, TorqueBounds, Wrench};
use crate::params::Scenario;
use crate::study::roa::bnb::{LeafClaims, Prover, branch_and_bound_from};
use crate::study::roa::interval::Interval;
use crate::study::roa::{Claim, Prepared, RoaError, RoaProblem, StateBox, domain};

/// One rotor of the allocator's geometry.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotorModel {
    /// Hub position, body axes (m).
    pub position: [f64; 3],
    /// Clockwise seen from above.
    pub cw: bool,
    /// k_f (N s^2).
    pub k_f: f64,
    /// k_tau (N m s^2).
    pub k_tau: f64,
}

/// The allocator the torque goes through: the exact box QP's parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AllocatorModel {
    /// The rotors (their mixer must be the problem's).
    pub rotors: Vec<RotorModel>,
    /// Weights `[thrust, roll, pitch, yaw]`.
    pub weights: [f64; 4],
    /// Relative regulariser.
    pub regularization: f64,
    /// Rotor speed limits (rad/s).
    pub speeds: [f64; 2],
    /// The torque bounds of the QP: `unbounded` (`exact-wls`, what the
    /// certificates written before the bounded default prove, so an absent
    /// field reads as that) or `zero-to-demand` (`exact`).
    #[serde(default)]
    pub torque_bounds: TorqueBounds,
}

impl AllocatorModel {
    /// The scenario's allocation QP, with the torque bounds of the
    /// scenario's allocator (clip and px4 are modelled by the unbounded QP,
    /// as before the bounded default: c*_sat does not model them).
    pub fn of(scenario: &Scenario) -> Self {
        let a = scenario.allocation();
        let v = scenario.vehicle();
        let rotors = v
            .geometry
            .rotors()
            .iter()
            .map(|r| RotorModel {
                position: [r.position.x, r.position.y, r.position.z],
                cw: r.spin == Spin::Cw,
                k_f: r.k_f,
                k_tau: r.k_tau,
            })
            .collect();
        Self {
            rotors,
            weights: a.weights,
            regularization: a.regularization,
            speeds: [v.speed_min, v.speed_max],
            torque_bounds: a.allocator.torque_bounds(),
        }
    }

    /// The same QP with torque bounds `bounds`.
    pub fn with_torque_bounds(mut self, bounds: TorqueBounds) -> Self {
        self.torque_bounds = bounds;
        self
    }

    /// The allocator's name: `exact` (bounded) or `exact-wls`.
    pub fn name(&self) -> &'static str {
        match self.torque_bounds {
            TorqueBounds::ZeroToDemand => "exact",
            TorqueBounds::Unbounded => "exact-wls",
        }
    }
}

/// A saturated-level certificate: the free problem, the allocator, the
/// level and the partition (leaves outside, attainable, decreasing or at level).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SatCertificate {
    /// What it certifies.
    pub kind: String,
    /// The law, vehicle and thrust.
    pub problem: RoaProblem,
    /// The allocator.
    pub allocator: AllocatorModel,
    /// Every state with `V2 < level` other than the equilibrium has `V2_dot < 0`.
    pub level: f64,
    /// Half-width of the domain in each `e_i`.
    pub e_bound: f64,
    /// Half-width of the domain in each `z_i` (rad/s).
    pub z_bound: f64,
    /// How many more times the partition halves each `z_i` than each `e_i`
    /// (0 to [`crate::study::roa::MAX_Z_LEAD`]; left out of the file at 0):
    /// its boxes split relative to [`crate::study::roa::split_reference`].
    #[serde(default, skip_serializing_if = "crate::study::roa::is_zero")]
    pub z_lead: u32,
    /// The partition tree in preorder (as [`crate::study::roa::Certificate::tree`]).
    pub tree: String,
}

impl SatCertificate {
    /// A c*_free certificate read as a c*_sat one: its leaves are attainable
    /// (where V2 decreases by the theorem) or at its level, both of which the
    /// saturated checker accepts. A saturated search whose box budget ends
    /// below c*_free keeps this instead, so c*_sat >= c*_free always holds.
    pub fn from_free(free: &crate::study::roa::Certificate, allocator: &AllocatorModel) -> Self {
        Self {
            kind: SAT_KIND.into(),
            problem: free.problem.clone(),
            allocator: allocator.clone(),
            level: free.level,
            e_bound: free.e_bound,
            z_bound: free.z_bound,
            z_lead: free.z_lead,
            tree: free.tree.clone(),
        }
    }
}

/// The kind string of a saturated-level certificate.
pub const SAT_KIND: &str = "quadstep roa c_sat v2";

/// The saturated problem with its derived constants and a solver.
#[derive(Clone)]
pub struct Saturated {
    free: Prepared,
    qp: QpData,
    solver: ExactSolver,
    /// `K = B^T H^-1 B` (4 x 4).
    k: Matrix4<f64>,
    /// Per torque axis, `sqrt(m_k^T H^-1 m_k)`, inflated.
    sigma: [f64; 3],
    /// Per torque axis, `|m_k|`.
    m_norm: [f64; 3],
    /// `(1 + L) / mu` of H, inflated.
    err_gain: f64,
    /// The regulariser's leak `M S H^-1 B - I` (4 x 4, entries ~rho).
    leak: Matrix4<f64>,
}

impl Saturated {
    /// Build from the problem and the allocator.
    pub fn new(problem: &RoaProblem, alloc: &AllocatorModel) -> Result<Self, RoaError> {
        let free = problem.prepare()?;
        let qp = qp_of(problem, alloc)?;
        let solver = ExactSolver::from_qp(qp.clone()).map_err(|e| RoaError::Unsupported(e.to_string()))?;
        let h = Matrix4::from_fn(|r, c| qp.h[(r, c)]);
        let b = nalgebra::Matrix4::from_fn(|r, c| qp.b[(r, c)]);
        let hinv = h.try_inverse().ok_or_else(|| RoaError::Unsupported("the allocation Hessian is singular".into()))?;
        let k = b.transpose() * hinv * b;
        // With A = M S, H = A^T W A / c + rho I and B = A^T W / c, so
        // M S H^-1 B - I = -rho A H^-1 A^-1: computed in that form, its entries
        // (about rho) keep their digits instead of cancelling against I.
        let ms = Matrix4::from_fn(|r, c| qp.mixer[(r, c)] * qp.scale[c]);
        let ms_inv = ms.try_inverse().ok_or_else(|| RoaError::Unsupported("the scaled mixer is singular".into()))?;
        let leak = ms * hinv * ms_inv * (-qp.rho);
        let eig = SymmetricEigen::new(h).eigenvalues;
        let (mu, l) = (eig.min(), eig.max());
        if mu.is_nan() || mu <= 0.0 {
            return Err(RoaError::Unsupported("the allocation Hessian is not positive definite".into()));
        }
        // Rows of the scaled mixer: tau_k = m_k^T x.
        let mut sigma = [0.0; 3];
        let mut m_norm = [0.0; 3];
        for a in 0..3 {
            let m = Vector4::from_fn(|i, _| qp.mixer[(1 + a, i)] * qp.scale[i]);
            sigma[a] = (m.dot(&(hinv * m))).max(0.0).sqrt() * (1.0 + 1e-9);
            m_norm[a] = m.norm() * (1.0 + 1e-9);
        }
        Ok(Self {
            free,
            qp,
            solver,
            k: k * (1.0 + 1e-9),
            sigma,
            m_norm,
            err_gain: (1.0 + l) / mu * (1.0 + 1e-6),
            leak: leak.map(|x| x * (1.0 + 1e-6)),
        })
    }

    /// The free problem.
    pub fn free(&self) -> &Prepared {
        &self.free
    }

    /// The allocation QP.
    pub fn qp(&self) -> &QpData {
        &self.qp
    }

    /// The solver's scaled minimiser at demand `d` (its first 4 entries).
    pub fn minimiser(&mut self, d: &Wrench) -> [f64; 4] {
        let x = self.solver.solve_scaled(d);
        [x[0], x[1], x[2], x[3]]
    }

    /// The allocated torque at demand `d` and the bound on its float error per axis.
    fn allocated(&mut self, d: &Wrench) -> ([f64; 3], [f64; 3]) {
        let x = self.solver.solve_scaled(d);
        let r = self.qp.kkt_residual(&x, d);
        // The residual is an infinity norm; the error bound takes its 2-norm (<= sqrt(n) times it).
        let ex = self.err_gain * r * (self.qp.n as f64).sqrt() * (1.0 + 1e-9) + 1e-15;
        let mut tau = [0.0; 3];
        let mut err = [0.0; 3];
        for a in 0..3 {
            let mut t = 0.0;
            for i in 0..self.qp.n {
                t += self.qp.mixer[(1 + a, i)] * self.qp.scale[i] * x[i];
            }
            tau[a] = t;
            // Rounding of the product itself, generously.
            err[a] = ex * self.m_norm[a] + 1e-12 * (t.abs() + self.m_norm[a]);
        }
        (tau, err)
    }

    /// `V2_dot` at the state `(e, w)` with the allocated torque (float).
    pub fn v2_dot_at(&mut self, x: &[f64; 6]) -> f64 {
        let c = self.free.coordinates(x);
        let b = c.map(Interval::point);
        let tb = self.free.tau_b(&b).map(|t| t.mid());
        let p = self.free.problem();
        let (k5, k6) = (p.k5, p.k6);
        let d = Wrench::new(0.5 * (p.thrust[0] + p.thrust[1]), tb[0], tb[1], tb[2]);
        let (ta, _) = self.allocated(&d);
        let e2 = c[0] * c[0] + c[1] * c[1] + c[2] * c[2];
        let z2 = c[3] * c[3] + c[4] * c[4] + c[5] * c[5];
        -0.5 * k5 * e2 - k6 * z2 + (0..3).map(|a| c[3 + a] * (ta[a] - tb[a])).sum::<f64>()
    }

    /// An upper bound of `V2_dot` over the box with the allocated torque.
    ///
    /// The torque error `tau - tau_b` is enclosed directly: with `x_u = H^-1 B d`
    /// the unconstrained optimum and `P` the projection onto the box,
    /// `tau - d_tau = -(M S (I - P) x_u)_tau + (L d)_tau`, `L = M S H^-1 B - I`
    /// (the regulariser's leak). `I - P` is non-expansive in the H-norm too, so
    /// from the centre demand the first term moves by at most `sigma_k rho`.
    pub fn v2_dot_hi(&mut self, b: &StateBox) -> f64 {
        let centre = b.map(|x| Interval::point(x.mid()));
        if b[0].sqr().lo + b[1].sqr().lo + b[2].sqr().lo > 1.0 {
            return f64::INFINITY;
        }
        if self.qp.torque_bounds == TorqueBounds::ZeroToDemand {
            return self.v2_dot_hi_bounded(b);
        }
        let tb_box = self.free.tau_b(b);
        let tb_c = self.free.tau_b(&centre);
        let p = self.free.problem().clone();
        let d_c = Wrench::new(0.5 * (p.thrust[0] + p.thrust[1]), tb_c[0].mid(), tb_c[1].mid(), tb_c[2].mid());
        let (ta, err) = self.allocated(&d_c);
        // The demand's deviation from the centre over the box.
        let dd = [
            Interval::new(p.thrust[0], p.thrust[1]) - Interval::point(d_c[0]),
            tb_box[0] - Interval::point(d_c[1]),
            tb_box[1] - Interval::point(d_c[2]),
            tb_box[2] - Interval::point(d_c[3]),
        ];
        let mut q = Interval::point(0.0);
        for i in 0..4 {
            for j in 0..4 {
                q = q + (dd[i] * dd[j]).scale(self.k[(i, j)]);
            }
        }
        let rho = Interval::new(0.0, q.hi.max(0.0)).sqrt_nonneg().hi;
        let (k5, k6) = (p.k5, p.k6);
        let e2 = b[0].sqr() + b[1].sqr() + b[2].sqr();
        let z2 = b[3].sqr() + b[4].sqr() + b[5].sqr();
        let mut s = -(e2.scale(0.5 * k5)) - z2.scale(k6);
        for a in 0..3 {
            // At the centre: the allocated torque minus the demand (with its float error).
            let at_c = Interval::point(ta[a]) - Interval::point(d_c[1 + a]) + Interval::new(-err[a], err[a]);
            let w = (Interval::point(rho) * Interval::point(self.sigma[a])).hi;
            let mut leak = Interval::point(0.0);
            for (j, ddj) in dd.iter().enumerate() {
                leak = leak + ddj.scale(self.leak[(1 + a, j)]);
            }
            let dtau = at_c + Interval::new(-w, w) + leak;
            s = s + b[3 + a] * dtau;
        }
        s.hi
    }

    /// An upper bound of `V2_dot` over the box for the torque-bounded
    /// allocator, from its property alone (module docs): `tau_k - tau_b,k`
    /// in `[min(-hi_k, 0) - s_k, max(-lo_k, 0) + s_k]` for `tau_b,k` in
    /// `[lo_k, hi_k]`, `s_k` = 3/4 of the met tolerance of axis k's full
    /// scale plus rounding.
    fn v2_dot_hi_bounded(&self, b: &StateBox) -> f64 {
        let tb = self.free.tau_b(b);
        let p = self.free.problem();
        let (k5, k6) = (p.k5, p.k6);
        let e2 = b[0].sqr() + b[1].sqr() + b[2].sqr();
        let z2 = b[3].sqr() + b[4].sqr() + b[5].sqr();
        let mut s = -(e2.scale(0.5 * k5)) - z2.scale(k6);
        for a in 0..3 {
            let slack = (0.75 * AXIS_TOLERANCE * self.qp.axis_scale[1 + a]) * (1.0 + 1e-9)
                + 1e-12 * (self.qp.axis_scale[1 + a] + tb[a].lo.abs().max(tb[a].hi.abs()));
            let dtau = Interval::new((-tb[a].hi).min(0.0) - slack, (-tb[a].lo).max(0.0) + slack);
            s = s + b[3 + a] * dtau;
        }
        s.hi
    }

    /// What can be proved of box `b` at level `level`.
    pub fn classify(&mut self, b: &StateBox, level: f64) -> Option<Claim> {
        if let Some(c) = self.free.classify(b, f64::INFINITY) {
            return Some(c);
        }
        if self.v2_dot_hi(b) < 0.0 {
            return Some(Claim::Decreasing);
        }
        (self.free.v2(b).lo >= level).then_some(Claim::Level)
    }
}

/// The allocation QP of the allocator's rotors, whose mixer must be the problem's.
pub(in crate::study::roa) fn qp_of(problem: &RoaProblem, alloc: &AllocatorModel) -> Result<QpData, RoaError> {
    let bad = |m: String| RoaError::Unsupported(m);
    let rotors: Vec<Rotor> = alloc
        .rotors
        .iter()
        .map(|r| Rotor {
            position: nalgebra::Vector3::from(r.position),
            spin: if r.cw { Spin::Cw } else { Spin::Ccw },
            k_f: r.k_f,
            k_tau: r.k_tau,
        })
        .collect();
    let g = RotorGeometry::new(&rotors).map_err(|e| bad(e.to_string()))?;
    let m = g.mixer_f64();
    if g.len() != 4 || (0..4).any(|r| (0..4).any(|c| m[(r, c)] != problem.mixer[r][c])) {
        return Err(bad("the allocator's rotors do not give the problem's mixer".into()));
    }
    let (lo, hi) = (alloc.speeds[0], alloc.speeds[1]);
    if (lo * lo).next_up() != problem.u_min || (hi * hi).next_down() != problem.u_max {
        return Err(bad("the allocator's speed limits are not the problem's squared-speed limits".into()));
    }
    Ok(QpData::new(&g, alloc.weights, alloc.regularization, lo, hi)
        .map_err(|e| bad(e.to_string()))?
        .with_torque_bounds(alloc.torque_bounds))
}

/// What the saturated search found.
#[derive(Debug, Clone, PartialEq)]
pub struct SatLevel {
    /// The certificate (its `level` is c*_sat).
    pub certificate: SatCertificate,
    /// The lowest V2 found at a state where `V2_dot >= 0` (float, not certified),
    /// or the search cap if none was found below it.
    pub upper: f64,
    /// Whether a state with `V2_dot >= 0` was found (else `upper` is the cap).
    pub counterexample: Option<[f64; 6]>,
    /// Boxes evaluated.
    pub boxes: usize,
    /// Leaves by claim.
    pub claims: LeafClaims,
    /// Whether the box budget stopped the search.
    pub budget_hit: bool,
    /// Whether the certificate is the c*_free one (the search ended below it).
    pub from_free: bool,
}

/// Search for c*_sat (at most `cap`), with the settings of the free search;
/// its boxes split at lead 0 ([`certify_sat_with_lead`]).
pub fn certify_sat(
    problem: &RoaProblem,
    alloc: &AllocatorModel,
    cap: f64,
    settings: &crate::study::roa::SearchSettings,
) -> Result<SatLevel, RoaError> {
    certify_sat_with_lead(problem, alloc, cap, settings, 0)
}

/// [`certify_sat`] with a partition that halves each `z_i` `z_lead` more
/// times than each `e_i` (0 to [`crate::study::roa::MAX_Z_LEAD`]; the
/// certificate states it).
pub fn certify_sat_with_lead(
    problem: &RoaProblem,
    alloc: &AllocatorModel,
    cap: f64,
    settings: &crate::study::roa::SearchSettings,
    z_lead: u32,
) -> Result<SatLevel, RoaError> {
    crate::study::roa::check_lead(z_lead)?;
    let mut upper = cap.min(crate::study::roa::MAX_LEVEL);
    let mut seeker = SatProver { sat: Saturated::new(problem, alloc)?, at: None };
    for d in 0..6 {
        for sign in [-1.0, 1.0] {
            for k in 1..=400 {
                let mut x = [0.0; 6];
                x[d] = sign * k as f64 * if d < 3 { 1.0 / 400.0 } else { 0.1 };
                seeker.consider(x, &mut upper);
            }
        }
    }
    // And random states: attitude errors of any size, rates up to 10 rad/s.
    let mut seed = 0x5eed_u64;
    let mut next = || {
        seed = crate::sim::seed::splitmix64(seed);
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    for _ in 0..20_000 {
        let x = [next(), next(), next(), 10.0 * next(), 10.0 * next(), 10.0 * next()];
        seeker.consider(x, &mut upper);
    }
    let SatProver { sat, at: counterexample } = seeker;
    let (eb, zb) = sat.free().bounds(upper);
    let dom = domain(eb, zb);
    let mut prover = SatProver { sat, at: counterexample };
    let reference = crate::study::roa::split_reference(eb, zb, z_lead);
    let found = branch_and_bound_from(&mut prover, &dom, &reference, &mut upper, settings);
    let certificate = SatCertificate {
        kind: SAT_KIND.into(),
        problem: problem.clone(),
        allocator: alloc.clone(),
        level: crate::study::roa::bnb::stated_level(found.level),
        e_bound: eb,
        z_bound: zb,
        z_lead,
        tree: found.tree,
    };
    Ok(SatLevel {
        certificate,
        upper,
        counterexample: prover.at,
        boxes: found.boxes,
        claims: found.claims,
        budget_hit: found.budget_hit,
        from_free: false,
    })
}

/// The saturated search's prover: a counterexample is an unattainable
/// state where V2 rises with the allocated torque.
struct SatProver {
    sat: Saturated,
    at: Option<[f64; 6]>,
}

impl SatProver {
    fn consider(&mut self, x: [f64; 6], upper: &mut f64) {
        // Where the torque is attainable V2_dot = -k5/2 |e|^2 - k6 |z|^2: only
        // an unattainable state can be a counterexample.
        if x[0] * x[0] + x[1] * x[1] + x[2] * x[2] < 1.0
            && !self.sat.free().attainable_at(&x)
            && self.sat.v2_dot_at(&x) >= 0.0
        {
            let v = self.sat.free().v2_at(&x);
            if v < *upper {
                *upper = v;
                self.at = Some(x);
            }
        }
    }
}

impl Prover<6> for SatProver {
    fn classify(&mut self, b: &StateBox, level: f64) -> Option<Claim> {
        self.sat.classify(b, level)
    }

    fn probe(&mut self, b: &StateBox, upper: &mut f64) {
        let x = self.sat.free().state_at_centre(b);
        self.consider(x, upper);
    }

    fn v_lo(&self, b: &StateBox) -> f64 {
        self.sat.free().v2(b).lo
    }
}

/// [`certify_sat`] at the lead of `free`, never below the free level `free`
/// certifies: where the search ends lower, the free certificate stands as
/// the saturated one.
pub fn certify_sat_from(
    free: &crate::study::roa::Certificate,
    alloc: &AllocatorModel,
    cap: f64,
    settings: &crate::study::roa::SearchSettings,
) -> Result<SatLevel, RoaError> {
    let mut s = certify_sat_with_lead(&free.problem, alloc, cap, settings, free.z_lead)?;
    if s.certificate.level < free.level {
        s.certificate = SatCertificate::from_free(free, alloc);
        s.from_free = true;
    }
    Ok(s)
}

/// What a successful check of a saturated certificate verified.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SatChecked {
    /// The level certified.
    pub level: f64,
    /// Leaves by claim.
    pub claims: LeafClaims,
}

/// Re-verify a saturated certificate box by box, as [`crate::study::roa::check`] does.
pub fn check_sat(c: &SatCertificate) -> Result<SatChecked, RoaError> {
    let refuse = |m: String| Err(RoaError::Refused(m));
    if c.kind != SAT_KIND {
        return refuse(crate::study::roa::wrong_kind(&c.kind, SAT_KIND));
    }
    if c.z_lead > crate::study::roa::MAX_Z_LEAD {
        return refuse(format!("z_lead {} is not allowed: 0 to {}", c.z_lead, crate::study::roa::MAX_Z_LEAD));
    }
    let mut sat = Saturated::new(&c.problem, &c.allocator)?;
    if !(c.level.is_finite() && c.level > 0.0 && c.level <= crate::study::roa::MAX_LEVEL) {
        return refuse(format!(
            "level {} is not allowed: in (0, {}] (V2 < 1 keeps e4 > 0, where the sign choice of q_d holds)",
            R(c.level),
            crate::study::roa::MAX_LEVEL
        ));
    }
    let (eb, zb) = sat.free().bounds(c.level);
    if !(c.e_bound >= eb && c.z_bound >= zb && c.e_bound.is_finite() && c.z_bound.is_finite()) {
        return refuse(format!(
            "domain |e_i| <= {}, |z_i| <= {} is smaller than the level set needs ({}, {})",
            R(c.e_bound),
            R(c.z_bound),
            R(eb),
            R(zb)
        ));
    }
    let dom = domain(c.e_bound, c.z_bound);
    let mut claims = LeafClaims::default();
    let mut leaves = 0usize;
    let reference = crate::study::roa::split_reference(c.e_bound, c.z_bound, c.z_lead);
    crate::study::roa::bnb::walk_split(&c.tree, &dom, &reference, |b| {
        leaves += 1;
        match sat.classify(b, c.level) {
            Some(k) => {
                claims.add(k);
                Ok(())
            }
            None => Err(format!(
                "leaf {leaves} (box {:?}) is neither outside, attainable, decreasing nor at V2 >= {}",
                b.map(|x| [x.lo, x.hi]),
                c.level
            )),
        }
    })
    .map_err(RoaError::Refused)?;
    Ok(SatChecked { level: c.level, claims })
}
