//! The corrected and lag-aware laws for a moving desired attitude (T1-T9):
//! the desired frame turns with body rate `w_d` (desired-frame axes), so
//! `q_d_dot = -1/2 S(q_d) w_d` (eq. 10 for `q_d`), and `w_d_dot`,
//! `w_d_ddot` are its derivatives. `R = D(q_b) D(q_d)^T` takes desired-frame
//! vectors to body axes, so `w_r = R w_d` is the desired rate in the body
//! frame. The feed-forward law is
//!
//! `alpha1 = w_r - k5 eps`,
//! `tau_b = w x Jw - (1/2 + k5 k6) eps - k6 w - k5 J eps_dot + k6 w_r + J w_r_dot`,
//!
//! with `eps_dot = S(q_b_dot)^T q_d + S(q_b)^T q_d_dot` and `w_r_dot = -w x w_r
//! + R w_d_dot`. Every derivative here is the exact chain rule in `q_b`,
//! `q_d`, `w`, `w_d` and `w_d_dot` ([`Tracking::total_dot`]).

use symbolica::prelude::*;

use crate::steps::{Ctx, Status, Step};
use crate::sym::{self, Mat};

fn half() -> Atom {
    Atom::num(1) / Atom::num(2)
}

/// The symbols of a moving desired attitude and the feed-forward law built on them.
pub struct Tracking<'a> {
    /// The constant-q_d context (q_b, q_d, w, J, k5, k6, ...).
    pub c: &'a Ctx,
    /// w_d (rad/s, desired-frame axes): `wdes1..3`.
    pub wdes: Mat,
    /// w_d_dot: `wdesd1..3`.
    pub wdesd: Mat,
    /// w_d_ddot: `wdesdd1..3`.
    pub wdesdd: Mat,
    /// q_d_dot = -1/2 S(q_d) w_d.
    pub qd_dot: Mat,
    /// R = D(q_b) D(q_d)^T (desired -> body).
    pub r: Mat,
}

impl<'a> Tracking<'a> {
    /// The moving desired attitude over `c`.
    pub fn new(c: &'a Ctx) -> Self {
        let wdes = sym::vec3("wdes");
        let wdesd = sym::vec3("wdesd");
        let wdesdd = sym::vec3("wdesdd");
        let qd_dot = sym::s_matrix(&c.qd).mul(&wdes).scale(&-half());
        let r = sym::dcm(&c.qb).mul(&sym::dcm(&c.qd).t());
        Self { c, wdes, wdesd, wdesdd, qd_dot, r }
    }

    /// The time derivative of `x` along the loop with `q_d` moving: the
    /// chain rule in q_b (along q_b_dot), q_d (along q_d_dot), w_d (along
    /// w_d_dot), w_d_dot (along w_d_ddot) and, if `w_dot` is given, w.
    pub fn total_dot(&self, x: &Atom, w_dot: Option<&Mat>) -> Atom {
        let mut s = sym::directional(x, "qb", &self.c.qb_dot) + sym::directional(x, "qd", &self.qd_dot);
        for i in 0..3 {
            s += x.derivative(symbol!(&format!("wdes{}", i + 1))) * &self.wdesd.e[i];
            s += x.derivative(symbol!(&format!("wdesd{}", i + 1))) * &self.wdesdd.e[i];
            if let Some(wd) = w_dot {
                s += x.derivative(symbol!(&format!("w{}", i + 1))) * &wd.e[i];
            }
        }
        s
    }

    /// [`Tracking::total_dot`] entry by entry.
    pub fn total_dot_mat(&self, x: &Mat, w_dot: Option<&Mat>) -> Mat {
        x.map(|a| self.total_dot(a, w_dot))
    }

    /// w_r = R w_d: the desired rate in body axes.
    pub fn w_r(&self) -> Mat {
        self.r.mul(&self.wdes)
    }

    /// w_r_dot = -w x w_r + R w_d_dot (step T4).
    pub fn w_r_dot(&self) -> Mat {
        sym::cross(&self.c.w, &self.w_r()).scale(&Atom::num(-1)).add(&self.r.mul(&self.wdesd))
    }

    /// eps_dot = S(q_b_dot)^T q_d + S(q_b)^T q_d_dot.
    pub fn eps_dot(&self) -> Mat {
        sym::s_matrix(&self.c.qb_dot).t().mul(&self.c.qd).add(&self.c.s.t().mul(&self.qd_dot))
    }

    /// alpha1 = w_r - k5 eps.
    pub fn alpha1(&self) -> Mat {
        self.w_r().add(&self.c.corrected_alpha1())
    }

    /// The feed-forward terms the law adds to the corrected law's torque:
    /// k6 w_r + J w_r_dot - k5 J S(q_b)^T q_d_dot.
    pub fn tau_ff(&self) -> Mat {
        let c = self.c;
        self.w_r().scale(&c.k6).add(&c.j.mul(&self.w_r_dot())).sub(&c.j.mul(&c.s.t().mul(&self.qd_dot)).scale(&c.k5))
    }

    /// The feed-forward law's torque, written out:
    /// w x Jw - (1/2 + k5 k6) eps - k6 w - k5 J eps_dot + k6 w_r + J w_r_dot.
    pub fn tau(&self) -> Mat {
        let c = self.c;
        let jw = c.j.mul(&c.w);
        let c1 = half() + &c.k5 * &c.k6;
        sym::cross(&c.w, &jw)
            .sub(&c.eps().scale(&c1))
            .sub(&c.w.scale(&c.k6))
            .sub(&c.j.mul(&self.eps_dot()).scale(&c.k5))
            .add(&self.w_r().scale(&c.k6))
            .add(&c.j.mul(&self.w_r_dot()))
    }

    /// V2_dot along the true loop with q_d moving, for alpha1 and J w_dot = J wd:
    /// z1^T z1_dot + z2^T J (wd - alpha1_dot).
    pub fn v2_dot(&self, alpha1: &Mat, j_wd: &Mat) -> Atom {
        let c = self.c;
        let z2 = c.w.sub(alpha1);
        let z1_dot = self.total_dot_mat(&c.z1, None);
        c.z1.dot(&z1_dot) + z2.dot(&j_wd.sub(&c.j.mul(&self.total_dot_mat(alpha1, None))))
    }

    /// d tau_b / dt in the staged form the generated code uses: the
    /// constant-q_d part (L2) plus
    /// `-(1/2 + k5 k6) S(q_b)^T q_d_dot - k5 J (2 S(q_b_dot)^T q_d_dot + S(q_b)^T q_d_ddot) + k6 w_r_dot + J w_r_ddot`,
    /// `q_d_ddot = -1/2 (S(q_d_dot) w_d + S(q_d) w_d_dot)`,
    /// `w_r_ddot = -w_dot x w_r - w x w_r_dot - w x R w_d_dot + R (w_d x w_d_dot) + R w_d_ddot`.
    pub fn tau_dot_staged(&self, wd: &Mat) -> Mat {
        crate::steps::tau_des_dot_staged(self.c, wd).add(&self.tau_dot_extra(wd))
    }

    /// The terms of [`Tracking::tau_dot_staged`] beyond the constant-q_d part.
    pub fn tau_dot_extra(&self, wd: &Mat) -> Mat {
        let c = self.c;
        let two = Atom::num(2);
        let c1 = half() + &c.k5 * &c.k6;
        let qd_ddot =
            sym::s_matrix(&self.qd_dot).mul(&self.wdes).add(&sym::s_matrix(&c.qd).mul(&self.wdesd)).scale(&-half());
        let st_qdd = c.s.t().mul(&self.qd_dot);
        let eps_ddot_extra = sym::s_matrix(&c.qb_dot).t().mul(&self.qd_dot).scale(&two).add(&c.s.t().mul(&qd_ddot));
        let w_r = self.w_r();
        let w_r_dot = self.w_r_dot();
        let r_wdd = self.r.mul(&self.wdesd);
        let w_r_ddot = sym::cross(wd, &w_r)
            .add(&sym::cross(&c.w, &w_r_dot))
            .add(&sym::cross(&c.w, &r_wdd))
            .scale(&Atom::num(-1))
            .add(&self.r.mul(&sym::cross(&self.wdes, &self.wdesd)))
            .add(&self.r.mul(&self.wdesdd));
        st_qdd
            .scale(&-c1)
            .sub(&c.j.mul(&eps_ddot_extra).scale(&c.k5))
            .add(&w_r_dot.scale(&c.k6))
            .add(&c.j.mul(&w_r_ddot))
    }
}

fn check(id: &'static str, claim: &str, residual: &Atom, note: &str) -> Step {
    let r = crate::reduce::reduce(residual);
    let status = if r.is_zero() {
        Status::Holds
    } else {
        Status::Fails { terms: crate::reduce::term_count(&r), residual: r.to_string() }
    };
    Step { id, equation: "33 (moving q_d)", claim: claim.into(), status, note: note.into() }
}

fn entries(a: &Mat, b: &Mat) -> Atom {
    let mut s = Atom::num(0);
    for (k, (x, y)) in a.e.iter().zip(&b.e).enumerate() {
        s += (x - y) * parse!(&format!("m{}", k + 1));
    }
    s
}

fn zero_rates(x: &Atom) -> Atom {
    let mut y = x.clone();
    for p in ["wdes", "wdesd", "wdesdd"] {
        for i in 1..=3 {
            y = y.replace(parse!(&format!("{p}{i}"))).with(Atom::num(0));
        }
    }
    y
}

/// Steps T1-T9.
pub fn tracking_steps(c: &Ctx) -> Vec<Step> {
    let t = Tracking::new(c);
    let mut out = Vec::new();
    let eps = c.eps();
    out.push(check(
        "T1",
        "S(q_d)^T q_b = -S(q_b)^T q_d = -eps",
        &entries(&sym::s_matrix(&c.qd).t().mul(&c.qb), &eps.scale(&Atom::num(-1))),
        "A polynomial identity: the error seen from the desired frame is the reverse of the error seen from the body.",
    ));
    out.push(check(
        "T2",
        "R^T eps = eps with R = D(q_b) D(q_d)^T",
        &entries(&t.r.t().mul(&eps), &eps),
        "eps is the axis of the rotation from the desired frame to the body (times sin of half its angle), which that rotation leaves fixed: so eps^T w_d = eps^T (R w_d), whichever frame w_d is read in.",
    ));
    let v1 = c.z1.dot(&c.z1) * half();
    out.push(check(
        "T3",
        "with q_d moving (q_d_dot = -1/2 S(q_d) w_d), V1_dot = 1/2 eps^T (w - w_r), w_r = R w_d the desired rate in body axes",
        &(t.total_dot(&v1, None) - eps.dot(&c.w.sub(&t.w_r())) * half()),
        "So the attitude error is driven by the rate error w - w_r in the body frame: the constant-q_d identity C3 with w replaced by w - w_r.",
    ));
    out.push(check(
        "T4",
        "d/dt (R w_d) = -w x (R w_d) + R w_d_dot",
        &entries(&t.total_dot_mat(&t.w_r(), None), &t.w_r_dot()),
        "The body-frame desired acceleration: the law needs w_d and w_d_dot, both from the reference (src/control/feedforward.rs).",
    ));
    let a1 = t.alpha1();
    let tau = t.tau();
    let jw = c.j.mul(&c.w);
    let j_wd = tau.sub(&sym::cross(&c.w, &jw));
    let z2 = c.w.sub(&a1);
    let target = eps.dot(&eps) * (-half()) * &c.k5 - z2.dot(&z2) * &c.k6;
    out.push(check(
        "T5",
        "alpha1 = w_r - k5 eps and tau_b = w x Jw - (1/2 + k5 k6) eps - k6 w - k5 J eps_dot + k6 w_r + J w_r_dot (eps_dot = S(q_b_dot)^T q_d + S(q_b)^T q_d_dot) give, along the true loop with q_d moving, V2_dot = -1/2 k5 |eps|^2 - k6 |z2|^2, z2 = w - w_r + k5 eps",
        &(t.v2_dot(&a1, &j_wd) - target.clone()),
        "For any q_d(t) with q_d_dot = -1/2 S(q_d) w_d, any symmetric J, any k5, k6. The law is the corrected law plus k6 w_r + J w_r_dot - k5 J S(q_b)^T q_d_dot (the feed-forward terms): so V2 decreases while the desired attitude moves, provided the w_d and w_d_dot the law is given are the true rate and acceleration of the q_d it is given.",
    ));
    let mut r6 = Atom::num(0);
    for (k, (x, y)) in
        tau.e.iter().zip(&c.corrected_tau().e).chain(a1.e.iter().zip(&c.corrected_alpha1().e)).enumerate()
    {
        r6 += (zero_rates(x) - y) * parse!(&format!("m{}", k + 1));
    }
    let mut ff_split = Atom::num(0);
    for (k, (x, (y, f))) in tau.e.iter().zip(c.corrected_tau().e.iter().zip(&t.tau_ff().e)).enumerate() {
        ff_split += (x - y - f) * parse!(&format!("n{}", k + 1));
    }
    out.push(check(
        "T6",
        "tau_b = corrected tau_b + tau_ff with tau_ff = k6 w_r + J w_r_dot - k5 J S(q_b)^T q_d_dot, and at w_d = w_d_dot = 0 the feed-forward law is the corrected law (alpha1 and tau_b)",
        &(r6 + ff_split),
        "The generated code adds tau_ff (and w_r to alpha1) to the corrected law's outputs only when w_d or w_d_dot is nonzero, so with q_d constant the law is the corrected law bit for bit.",
    ));
    // Lag-aware law, moving q_d: w_dot = wd free, z3 = J wd + w x Jw - tau_des.
    let wd = sym::vec3("wd");
    let z3 = c.j.mul(&wd).add(&sym::cross(&c.w, &jw)).sub(&tau);
    let v2_dot_l = t.v2_dot(&a1, &c.j.mul(&wd));
    out.push(check(
        "T7",
        "with the rotors' torque tau_des + z3 (tau_des the feed-forward law) and q_d moving, V2_dot = -1/2 k5 |eps|^2 - k6 |z2|^2 + z2^T z3",
        &(v2_dot_l.clone() - (target.clone() + z2.dot(&z3))),
        "L1 for a moving q_d.",
    ));
    let chain = t.total_dot_mat(&tau, Some(&wd));
    out.push(check(
        "T8",
        "tau_des_dot with q_d moving = the constant-q_d L2 form + [-(1/2 + k5 k6) S(q_b)^T q_d_dot - k5 J (2 S(q_b_dot)^T q_d_dot + S(q_b)^T q_d_ddot) + k6 w_r_dot + J w_r_ddot], q_d_ddot = -1/2 (S(q_d_dot) w_d + S(q_d) w_d_dot), w_r_ddot = -w_dot x w_r - w x w_r_dot - w x R w_d_dot + R (w_d x w_d_dot) + R w_d_ddot, is the exact chain rule",
        &entries(&t.tau_dot_staged(&wd), &chain),
        "The law needs w_d_ddot as well: the third derivative of q_d, from the position loop's derivatives (src/control/feedforward.rs).",
    ));
    let (k7, gam) = (parse!("k7"), parse!("gam"));
    let gamma_nu = chain.scale(&gam).sub(&z2).sub(&z3.scale(&(&gam * &k7)));
    let v3_dot = v2_dot_l + z3.dot(&gamma_nu.sub(&chain.scale(&gam)));
    out.push(check(
        "T9",
        "nu = tau_des_dot - z2/gamma - k7 z3 (tau_des_dot of T8) gives, with q_d moving, V3_dot = -1/2 k5 |eps|^2 - k6 |z2|^2 - gamma k7 |z3|^2",
        &(v3_dot - (target + z3.dot(&z3) * (-(&gam * &k7)))),
        "L3 for a moving q_d, under L3's assumptions and one more: w_d, w_d_dot and w_d_ddot are the true derivatives of the q_d the law is given.",
    ));
    out
}
