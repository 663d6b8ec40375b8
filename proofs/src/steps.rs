//! Section 4.2 of the paper, checked step by step, and the corrected law.
//!
//! Every check is an identity `lhs - rhs = 0` in general symbols: `q_b`,
//! `q_d` unit quaternions (`qb1..qb4`, `qd1..qd4`), `w = w_b` (`w1..w3`), `J`
//! symmetric (`Jxx, Jyy, Jzz, Jxy, Jxz, Jyz`), gains `k5`, `k6`. A check is
//! decided by [`crate::reduce::reduce`]: expand, reduce modulo the unit
//! norms, compare with zero. Where a step fails, the residual is kept and the
//! step is re-checked under candidate conditions by exact substitution.

use symbolica::prelude::*;

use crate::reduce::{reduce, substitute_quat, term_count};
use crate::sym::{self, Mat};

/// Outcome of one check.
#[derive(Debug, Clone)]
pub enum Status {
    /// The identity holds for all unit q_b, q_d and all other symbols.
    Holds,
    /// It holds only under the stated condition; the residual otherwise.
    HoldsUnder {
        /// The condition (text).
        condition: String,
        /// The residual `printed - true` in general (reduced).
        residual: String,
        /// Terms in the residual.
        terms: usize,
    },
    /// It fails; no simple condition found.
    Fails {
        /// The residual (reduced).
        residual: String,
        /// Terms in the residual.
        terms: usize,
    },
}

/// One checked step.
#[derive(Debug, Clone)]
pub struct Step {
    /// Short id (H1, E27a, C5, ...).
    pub id: &'static str,
    /// The equation of the paper it concerns.
    pub equation: &'static str,
    /// What is claimed, in words and symbols.
    pub claim: String,
    /// Outcome.
    pub status: Status,
    /// Further notes.
    pub note: String,
}

/// Symbols and matrices of the derivation.
pub struct Ctx {
    /// q_b.
    pub qb: Mat,
    /// q_d.
    pub qd: Mat,
    /// w_b.
    pub w: Mat,
    /// J.
    pub j: Mat,
    /// k5.
    pub k5: Atom,
    /// k6.
    pub k6: Atom,
    /// Q(conj q_d).
    pub q: Mat,
    /// S(q_b).
    pub s: Mat,
    /// P(q_b).
    pub p: Mat,
    /// E = diag(1,1,1,-1).
    pub e_m: Mat,
    /// z1 = E Q(conj q_d) q_b + [0 0 0 1].
    pub z1: Mat,
    /// q_b_dot = -1/2 S(q_b) w (eq. 10).
    pub qb_dot: Mat,
}

fn half() -> Atom {
    Atom::num(1) / Atom::num(2)
}

impl Ctx {
    /// The general symbols.
    pub fn new() -> Self {
        let qb = sym::quat("qb");
        let qd = sym::quat("qd");
        let w = sym::vec3("w");
        let q = sym::q_matrix(&sym::conj(&qd));
        let s = sym::s_matrix(&qb);
        let p = sym::p_matrix(&qb);
        let e_m = sym::e_matrix();
        let e = q.mul(&qb);
        let mut z1 = e_m.mul(&e);
        z1.e[3] = &z1.e[3] + Atom::num(1);
        let qb_dot = s.mul(&w).scale(&-half());
        Self { qb, qd, w, j: sym::inertia(), k5: parse!("k5"), k6: parse!("k6"), q, s, p, e_m, z1, qb_dot }
    }

    /// The paper's alpha1 = k5 P^T Q^T z1.
    pub fn paper_alpha1(&self) -> Mat {
        self.p.t().mul(&self.q.t()).mul(&self.z1).scale(&self.k5)
    }

    /// The paper's z1_dot (eq. 27 with q_d_dot = 0): -1/2 Q P w.
    pub fn paper_z1_dot(&self) -> Mat {
        self.q.mul(&self.p).mul(&self.w).scale(&-half())
    }

    /// The true z1_dot for constant q_d: E Q q_b_dot.
    pub fn true_z1_dot(&self) -> Mat {
        self.e_m.mul(&self.q).mul(&self.qb_dot)
    }

    /// tau_b of eq. 33, verbatim (P_dot = P(q_b_dot)).
    pub fn paper_tau(&self) -> Mat {
        let pt_qt = self.p.t().mul(&self.q.t());
        let p_dot = sym::p_matrix(&self.qb_dot);
        let jw = self.j.mul(&self.w);
        let c1 = Atom::num(1) / Atom::num(2) + &self.k5 * &self.k6;
        let term1 = pt_qt.scale(&c1).add(&self.j.mul(&p_dot.t()).mul(&self.q.t()).scale(&self.k5)).mul(&self.z1);
        let damp = Mat::identity(3)
            .scale(&self.k6)
            .add(&self.j.mul(&pt_qt).mul(&self.q).mul(&self.p).scale(&(&self.k5 * half())));
        sym::cross(&self.w, &jw).add(&term1).sub(&damp.mul(&self.w))
    }

    /// G = E Q(conj q_d) S(q_b): the true z1_dot is -1/2 G w.
    pub fn g(&self) -> Mat {
        self.e_m.mul(&self.q).mul(&self.s)
    }

    /// eps = S(q_b)^T q_d.
    pub fn eps(&self) -> Mat {
        self.s.t().mul(&self.qd)
    }

    /// Corrected alpha1 = -k5 eps.
    pub fn corrected_alpha1(&self) -> Mat {
        self.eps().scale(&-self.k5.clone())
    }

    /// The time derivative of a vector function of q_b along q_b_dot (exact chain rule).
    pub fn along(&self, x: &Mat) -> Mat {
        x.map(|a| sym::directional(a, "qb", &self.qb_dot))
    }

    /// Corrected tau_b = w x Jw - (1/2 + k5 k6) eps - k6 w - k5 J eps_dot.
    pub fn corrected_tau(&self) -> Mat {
        let eps = self.eps();
        let eps_dot = self.along(&eps);
        let jw = self.j.mul(&self.w);
        let c1 = Atom::num(1) / Atom::num(2) + &self.k5 * &self.k6;
        sym::cross(&self.w, &jw)
            .sub(&eps.scale(&c1))
            .sub(&self.w.scale(&self.k6))
            .sub(&self.j.mul(&eps_dot).scale(&self.k5))
    }

    /// True V2_dot along the rotational dynamics J w_dot = tau - w x Jw with
    /// constant q_d, for a law (alpha1, tau): z1^T z1_dot + z2^T (tau - w x Jw - J alpha1_dot).
    pub fn true_v2_dot(&self, alpha1: &Mat, tau: &Mat) -> Atom {
        let z2 = self.w.sub(alpha1);
        let alpha1_dot = self.along(alpha1);
        let jw = self.j.mul(&self.w);
        let bracket = tau.sub(&sym::cross(&self.w, &jw)).sub(&self.j.mul(&alpha1_dot));
        self.z1.dot(&self.true_z1_dot()) + z2.dot(&bracket)
    }
}

impl Default for Ctx {
    fn default() -> Self {
        Self::new()
    }
}

fn check(id: &'static str, equation: &'static str, claim: &str, residual: &Atom, note: &str) -> Step {
    let r = reduce(residual);
    let status =
        if r.is_zero() { Status::Holds } else { Status::Fails { terms: term_count(&r), residual: r.to_string() } };
    Step { id, equation, claim: claim.into(), status, note: note.into() }
}

/// A failing identity that holds under a substitution: residual in general,
/// and zero after every substitution of `conditions` (prefix, values).
fn check_under(
    id: &'static str,
    equation: &'static str,
    claim: &str,
    residual: &Atom,
    condition: &str,
    substitutions: &[(&str, [i64; 4])],
    note: &str,
) -> Step {
    let r = reduce(residual);
    if r.is_zero() {
        return Step { id, equation, claim: claim.into(), status: Status::Holds, note: note.into() };
    }
    let all_vanish = substitutions.iter().all(|(p, v)| reduce(&substitute_quat(&r, p, *v)).is_zero());
    let status = if all_vanish {
        Status::HoldsUnder { condition: condition.into(), terms: term_count(&r), residual: r.to_string() }
    } else {
        Status::Fails { terms: term_count(&r), residual: r.to_string() }
    };
    Step { id, equation, claim: claim.into(), status, note: note.into() }
}

fn mat_residual(a: &Mat, b: &Mat) -> Atom {
    // Sum of squares would hide sign errors in the report; sum of entries times
    // distinct fresh symbols keeps each entry's residual separately visible.
    let mut s = Atom::num(0);
    for (k, (x, y)) in a.e.iter().zip(&b.e).enumerate() {
        s += (x - y) * parse!(&format!("m{}", k + 1));
    }
    s
}

fn identity_residual(a: &Mat) -> Atom {
    mat_residual(a, &Mat::identity(a.rows))
}

/// The steps for a constant q_d (H, E, U, C, F, L), in the order of the
/// report; [`crate::all_steps`] adds the moving q_d's.
pub fn constant_qd_steps(c: &Ctx) -> Vec<Step> {
    let mut out = Vec::new();
    let m_note = "Matrix identities are checked entry by entry: the residual is written as sum_k m_k (lhs - rhs)_k with fresh symbols m_k.";
    // --- Helper identities.
    out.push(check(
        "H1",
        "3",
        "Q(p)^T Q(p) = I for unit p (here p = conj q_d)",
        &identity_residual(&c.q.t().mul(&c.q)),
        m_note,
    ));
    out.push(check("H2", "4", "S(q)^T S(q) = I3 for unit q", &identity_residual(&c.s.t().mul(&c.s)), ""));
    out.push(check("H3", "4", "S(q)^T q = 0", &mat_residual(&c.s.t().mul(&c.qb), &Mat::zeros(3, 1)), ""));
    out.push(check("H4", "28", "P(q)^T P(q) = I3 for unit q", &identity_residual(&c.p.t().mul(&c.p)), ""));
    out.push(check("H5", "28", "P(q) = E S(q), E = diag(1,1,1,-1)", &mat_residual(&c.p, &c.e_m.mul(&c.s)), ""));
    let qp = c.q.mul(&c.qb); // q_b (x) conj(q_d)
    let lhs = sym::dcm(&sym::q_matrix(&c.qd).mul(&c.qb));
    let rhs = sym::dcm(&c.qd).mul(&sym::dcm(&c.qb));
    out.push(check(
        "H6",
        "3",
        "composition: D(q (x) p) = D(p) D(q) with q (x) p = Q(p) q (q = q_b, p = q_d)",
        &mat_residual(&lhs, &rhs),
        "Holds as a polynomial identity, unit norm not needed.",
    ));
    let r3 = sym::quat("r");
    let assoc_l = sym::q_matrix(&r3).mul(&sym::q_matrix(&c.qd).mul(&c.qb));
    let assoc_r = sym::q_matrix(&sym::q_matrix(&r3).mul(&c.qd)).mul(&c.qb);
    out.push(check(
        "H7",
        "3",
        "associativity: (q (x) p) (x) r = q (x) (p (x) r)",
        &mat_residual(&assoc_l, &assoc_r),
        "",
    ));
    let d = sym::dcm(&c.qb);
    let d_dot = d.map(|a| sym::directional(a, "qb", &c.qb_dot));
    let kin = sym::skew(&c.w).mul(&d).scale(&Atom::num(-1));
    out.push(check(
        "H8",
        "10",
        "q_b_dot = -1/2 S(q_b) w gives D_dot = -[w x] D (w in body axes)",
        &mat_residual(&d_dot, &kin),
        "",
    ));
    let _ = qp;
    // --- Eq. 27.
    let z1 = &c.z1;
    let v1_true = z1.dot(&c.true_z1_dot());
    let v1_paper = z1.dot(&c.q.mul(&c.p).mul(&c.w)) * (-half());
    let qd_cond = "q_d = +-[0 0 0 1] (the desired attitude is the reference attitude)";
    let subs: [(&str, [i64; 4]); 2] = [("qd", [0, 0, 0, 1]), ("qd", [0, 0, 0, -1])];
    out.push(check(
        "E26",
        "26",
        "V1 = 1/2 z1^T z1 = 1 - e4 with e4 = q_b . q_d",
        &(z1.dot(z1) * half() - (Atom::num(1) - c.qb.dot(&c.qd))),
        "So V1 = 0 only at q_b = q_d, and V1 = 2 at q_b = -q_d: z1 = 0 singles out one of the two quaternions of D_d.",
    ));
    out.push(check(
        "E27t",
        "27",
        "the true V1_dot for constant q_d is z1^T E Q(conj q_d) q_b_dot = 1/2 q_d^T S(q_b) w",
        &(v1_true.clone() - c.qd.dot(&c.s.mul(&c.w)) * half()),
        "This is the reference every printed step is compared with.",
    ));
    out.push(check_under(
        "E27a",
        "27",
        "V1_dot = -1/2 z1^T Q(conj q_d) P(q_b) w (first term of eq. 27), against the true V1_dot",
        &(v1_paper.clone() - v1_true.clone()),
        qd_cond,
        &subs,
        "The printed term differentiates z1 = E e + [0 0 0 1] as if E and Q(conj q_d) commuted: the true z1_dot is -1/2 E Q(conj q_d) S(q_b) w, the paper writes -1/2 Q(conj q_d) E S(q_b) w = -1/2 Q P w. The residual is linear in w (w^T r(q_b, q_d)); it vanishes for every q_b and w exactly when Q(conj q_d) commutes with E, i.e. when the vector part of q_d is zero (step U1).",
    ));
    // Necessity: at q_b = identity the residual is (1 - q_d4) q_dv . w,
    // nonzero for some w whenever q_dv != 0 (then q_d4 < 1).
    let r_id = substitute_quat(&(v1_paper.clone() - v1_true.clone()), "qb", [0, 0, 0, 1]);
    let qdv_w = parse!("qd1*w1+qd2*w2+qd3*w3");
    out.push(check(
        "E27n",
        "27",
        "at q_b = [0 0 0 1] the residual of E27a is (1 - q_d4) (q_dv . w)",
        &(r_id - (Atom::num(1) - parse!("qd4")) * qdv_w),
        "So the condition of E27a is also necessary: for unit q_d with a nonzero vector part, q_d4 < 1 and some w gives a nonzero residual. Eq. 27 holds for all q_b and w exactly when q_d = +-[0 0 0 1].",
    ));
    let commut = mat_residual(&c.e_m.mul(&c.q), &c.q.mul(&c.e_m));
    out.push(check_under(
        "U1",
        "27",
        "unstated assumption behind eq. 27: E Q(conj q_d) = Q(conj q_d) E",
        &commut,
        "vector part of q_d zero, i.e. q_d = +-[0 0 0 1]",
        &subs,
        "E Q(conj q_d) - Q(conj q_d) E has entries +-2 q_d1, +-2 q_d2, +-2 q_d3 in its last row and column.",
    ));
    // q_d_dot term: paper z1^T (q_b (x) conj(q_d_dot)) vs true z1^T E Q(conj q_d_dot) q_b.
    let qdd = sym::quat("qdd");
    let qm_dot = sym::q_matrix(&sym::conj(&qdd));
    let paper_qdd = z1.dot(&qm_dot.mul(&c.qb));
    let true_qdd = z1.dot(&c.e_m.mul(&qm_dot).mul(&c.qb));
    let r_qdd = (paper_qdd - true_qdd).expand();
    let expect = (&z1.e[3] * qm_dot.mul(&c.qb).e[3].clone() * Atom::num(2)).expand();
    let st = if reduce(&(r_qdd.clone() - expect)).is_zero() {
        Status::HoldsUnder {
            condition: "z1_4 (q_b (x) conj(q_d_dot))_4 = 0, e.g. q_d_dot = 0 (the paper's assumption) or e4 = 1".into(),
            residual: "2 z1_4 (Q(conj q_d_dot) q_b)_4 = 2 (1 - e4) (q_b . q_d_dot)".into(),
            terms: term_count(&r_qdd),
        }
    } else {
        Status::Fails { residual: reduce(&r_qdd).to_string(), terms: term_count(&r_qdd) }
    };
    out.push(Step {
        id: "E27b",
        equation: "27",
        claim: "the q_d_dot term of V1_dot is z1^T (q_b (x) conj(q_d_dot))".into(),
        status: st,
        note: "q_d_dot = qdd1..qdd4. The true term is z1^T E (q_b (x) conj(q_d_dot)); the printed one lacks E. The paper then drops the term (q_d_dot ~ 0), which the position controller violates whenever the reference turns.".into(),
    });
    // --- Eqs. 29-30.
    let alpha1 = c.paper_alpha1();
    let z2s = sym::vec3("z2_");
    let w_of_z2 = z2s.add(&alpha1);
    let qp_m = c.q.mul(&c.p);
    let e29_l = z1.dot(&qp_m.mul(&w_of_z2)) * (-half());
    let e29_r = z1.dot(&qp_m.mul(&z2s)) * (-half()) - z1.dot(&qp_m.mul(&alpha1)) * half();
    out.push(check(
        "E29",
        "29",
        "with w = z2 + alpha1, -1/2 z1^T Q P w = -1/2 z1^T Q P z2 - 1/2 z1^T Q P alpha1",
        &(e29_l - e29_r),
        "Algebra; holds given eq. 27.",
    ));
    let ptqtz1 = c.p.t().mul(&c.q.t()).mul(z1);
    let e30_l = z1.dot(&qp_m.mul(&alpha1)) * (-half());
    let e30_r = ptqtz1.dot(&ptqtz1) * (-half()) * &c.k5;
    out.push(check(
        "E30",
        "30",
        "alpha1 = k5 P^T Q^T z1 gives -1/2 z1^T Q P alpha1 = -1/2 k5 |P^T Q^T z1|^2",
        &(e30_l - e30_r.clone()),
        "Algebra; holds given eq. 27.",
    ));
    let v1_true_z2 = v1_true
        .replace(parse!("w1"))
        .with(w_of_z2.e[0].clone())
        .replace(parse!("w2"))
        .with(w_of_z2.e[1].clone())
        .replace(parse!("w3"))
        .with(w_of_z2.e[2].clone());
    let e30_full = z1.dot(&qp_m.mul(&z2s)) * (-half()) + e30_r.clone();
    out.push(check_under(
        "E30t",
        "30",
        "eq. 30 against the true V1_dot (w = z2 + alpha1)",
        &(e30_full - v1_true_z2),
        qd_cond,
        &subs,
        "Inherits the error of eq. 27. Even at z2 = 0 the true V1_dot with the paper's alpha1 is not -1/2 k5 |P^T Q^T z1|^2, and it can be positive: the linearisation (step F1) shows the paper's alpha1 pushes the error the wrong way along the axis of q_d when q_d is more than 90 degrees from the reference attitude.",
    ));
    // --- Eq. 32.
    let tau_s = sym::vec3("tau");
    let ad = sym::vec3("ad");
    let jw = c.j.mul(&c.w);
    let z2 = c.w.sub(&alpha1);
    let ptqt_z1 = ptqtz1.clone();
    let v1_eq30 = z1.dot(&qp_m.mul(&z2)) * (-half()) + ptqt_z1.dot(&ptqt_z1) * (-half()) * &c.k5;
    let e32_l = v1_eq30.clone() + z2.dot(&tau_s.sub(&sym::cross(&c.w, &jw)).sub(&c.j.mul(&ad)));
    let bracket = sym::cross(&jw, &c.w).add(&tau_s).sub(&c.j.mul(&ad)).sub(&ptqt_z1.scale(&half()));
    let e32_r = ptqt_z1.dot(&ptqt_z1) * (-half()) * &c.k5 + z2.dot(&bracket);
    out.push(check(
        "E32",
        "32",
        "V2_dot = -1/2 k5 |P^T Q^T z1|^2 + z2^T [(Jw) x w + tau_b - J alpha1_dot - 1/2 P^T Q^T z1], using eq. 30 for z1^T z1_dot and J w_dot = tau_b - w x Jw (tau_b = tau1..3, alpha1_dot = ad1..3 free)",
        &(e32_l - e32_r),
        "Algebra, and z1^T Q P z2 = z2^T P^T Q^T z1 (J symmetric is not even needed here); holds given eq. 30, so fails with the true V1_dot exactly as E30t does.",
    ));
    // --- Eq. 33 inside the paper's derivation.
    let alpha1_dot_paper = sym::p_matrix(&c.qb_dot)
        .t()
        .mul(&c.q.t())
        .mul(z1)
        .scale(&c.k5)
        .add(&c.p.t().mul(&c.q.t()).mul(&c.paper_z1_dot()).scale(&c.k5));
    let tau33 = c.paper_tau();
    let bracket33 = sym::cross(&jw, &c.w).add(&tau33).sub(&c.j.mul(&alpha1_dot_paper)).sub(&ptqt_z1.scale(&half()));
    let v2_int = ptqt_z1.dot(&ptqt_z1) * (-half()) * &c.k5 + z2.dot(&bracket33);
    let claim33 = ptqt_z1.dot(&ptqt_z1) * (-half()) * &c.k5 - z2.dot(&z2) * &c.k6;
    out.push(check(
        "E33i",
        "33",
        "inside the paper's derivation (eq. 32 with the paper's alpha1_dot = k5 P_dot^T Q^T z1 + k5 P^T Q^T z1_dot, z1_dot from eq. 27, Q_dot = 0), eq. 33 gives V2_dot = -1/2 k5 |P^T Q^T z1|^2 - k6 |z2|^2",
        &(v2_int - claim33.clone()),
        "Eq. 33 is consistent with eqs. 27-32 as printed: the algebra from eq. 32 to eq. 33 is right.",
    ));
    let v2_true = c.true_v2_dot(&alpha1, &tau33);
    out.push(check_under(
        "E33",
        "33",
        "along the true closed loop (J w_dot = tau_b - w x Jw, q_b_dot = -1/2 S w, constant q_d), eq. 33 gives V2_dot = -1/2 k5 |P^T Q^T z1|^2 - k6 |z2|^2",
        &(v2_true - claim33),
        qd_cond,
        &subs,
        "Fails in general: the residual is what eq. 27 left out, carried through alpha1_dot. The paper's stability claim therefore holds only for q_d = +-[0 0 0 1]; elsewhere V2 can rise (tests/lyapunov_decrease.rs prints a shrunk counterexample).",
    ));
    // --- Corrected law.
    let g = c.g();
    let eps = c.eps();
    out.push(check(
        "C1",
        "-",
        "G = E Q(conj q_d) S(q_b) has orthonormal columns: G^T G = I3",
        &identity_residual(&g.t().mul(&g)),
        "",
    ));
    out.push(check(
        "C2",
        "-",
        "G^T z1 = -eps, eps = S(q_b)^T q_d",
        &mat_residual(&g.t().mul(z1), &eps.scale(&Atom::num(-1))),
        "Symbolica reduces the 3 x 4 x 4 product to 4 terms per component; the emitted code uses eps.",
    ));
    out.push(check(
        "C3",
        "27 (corrected)",
        "true z1_dot = -1/2 G w, so V1_dot = -1/2 z1^T G w = 1/2 eps^T w",
        &(v1_true_z2_free(c) - eps.dot(&c.w) * half()),
        "",
    ));
    let a1c = c.corrected_alpha1();
    let w_c = z2s.add(&a1c);
    let v1c = eps.dot(&w_c) * half();
    out.push(check(
        "C4",
        "29-30 (corrected)",
        "alpha1 = k5 G^T z1 = -k5 eps gives V1_dot = 1/2 eps^T z2 - 1/2 k5 |eps|^2",
        &(v1c - (eps.dot(&z2s) * half() - eps.dot(&eps) * half() * &c.k5)),
        "",
    ));
    let tau_c = c.corrected_tau();
    let z2c = c.w.sub(&a1c);
    let claim_c = eps.dot(&eps) * (-half()) * &c.k5 - z2c.dot(&z2c) * &c.k6;
    out.push(check(
        "C5",
        "33 (corrected)",
        "tau_b = w x Jw - (1/2 + k5 k6) eps - k6 w - k5 J eps_dot gives, along the true closed loop, V2_dot = -1/2 k5 |eps|^2 - k6 |z2|^2",
        &(c.true_v2_dot(&a1c, &tau_c) - claim_c),
        "For any constant q_d, any symmetric J, any k5, k6: no unstated assumption. alpha1_dot is the exact chain rule d alpha1/d q_b . q_b_dot (eps_dot = S(q_b_dot)^T q_d).",
    ));
    out.push(check(
        "C6",
        "-",
        "|eps|^2 = 1 - (q_b . q_d)^2 = V1 (2 - V1)",
        &(eps.dot(&eps) - (Atom::num(1) - c.qb.dot(&c.qd) * c.qb.dot(&c.qd))),
        "So V2_dot = 0 only where eps = 0 (q_b = +-q_d) and z2 = 0 (then w = 0): with V2 > 0 away from (q_b = q_d, w = 0), the equilibrium is asymptotically stable; q_b = -q_d (V1 = 2) is the unstable equilibrium the paper mentions.",
    ));
    let gt = g.t();
    let g_dot = c.e_m.mul(&c.q).mul(&sym::s_matrix(&c.qb_dot));
    let c1 = Atom::num(1) / Atom::num(2) + &c.k5 * &c.k6;
    let jw2 = c.j.mul(&c.w);
    let tau33_g = sym::cross(&c.w, &jw2)
        .add(&gt.scale(&c1).add(&c.j.mul(&g_dot.t()).scale(&c.k5)).mul(z1))
        .sub(&Mat::identity(3).scale(&c.k6).add(&c.j.mul(&gt).mul(&g).scale(&(&c.k5 * half()))).mul(&c.w));
    out.push(check(
        "C7",
        "33 (corrected)",
        "the corrected tau_b is eq. 33 with Q(conj q_d) P(q_b) replaced by G = E Q(conj q_d) S(q_b)",
        &mat_residual(&tau_c, &tau33_g),
        "So the gains keep their meaning: k5 scales alpha1, k6 damps z2, and the paper's k5 = 12, k6 = 4 carry over unchanged.",
    ));
    out.push(linearisation(c));
    out.extend(lag_aware_steps(c));
    out
}

/// The third backstepping step through the rotor lag (L1-L4): the rotors'
/// torque is a state (rotor speeds measured), `z3 = tau_rotors - tau_des`
/// with `tau_des` the corrected law's torque, `V3 = V2 + gamma/2 |z3|^2`.
/// `w_dot` is the symbol vector `wd` with `J wd = tau_rotors - w x Jw`, so
/// `z3 = J wd + w x Jw - tau_des` and every identity is polynomial.
pub fn lag_aware_steps(c: &Ctx) -> Vec<Step> {
    let mut out = Vec::new();
    let wd = sym::vec3("wd");
    let k7 = parse!("k7");
    let gam = parse!("gam");
    let eps = c.eps();
    let a1 = c.corrected_alpha1();
    let z2 = c.w.sub(&a1);
    let tau_des = c.corrected_tau();
    let jw = c.j.mul(&c.w);
    let z3 = c.j.mul(&wd).add(&sym::cross(&c.w, &jw)).sub(&tau_des);
    // V2 = 1/2 |z1|^2 + 1/2 z2^T J z2 differentiated along q_b_dot and w_dot = wd.
    let v2_dot = c.z1.dot(&c.true_z1_dot()) + z2.dot(&c.j.mul(&wd.sub(&c.along(&a1))));
    let v2_target = eps.dot(&eps) * (-half()) * &c.k5 - z2.dot(&z2) * &c.k6;
    out.push(check(
        "L1",
        "33 + 16",
        "with the rotors' torque tau = tau_des + z3 (J w_dot = tau - w x Jw, tau_des the corrected law), V2_dot = -1/2 k5 |eps|^2 - k6 |z2|^2 + z2^T z3",
        &(v2_dot.clone() - (v2_target.clone() + z2.dot(&z3))),
        "So the rotor lag enters the corrected law's Lyapunov function only through z3 = tau_rotors - tau_des: the cross term z2^T z3 is what the third step cancels.",
    ));
    // tau_des_dot: the exact chain rule, and the staged form the generated code uses.
    let chain = tau_des_dot_chain(c, &tau_des, &wd);
    let staged = tau_des_dot_staged(c, &wd);
    out.push(check(
        "L2",
        "33 + 16",
        "tau_des_dot = w_dot x Jw + w x J w_dot - (1/2 + k5 k6) eps_dot - k6 w_dot - k5 J eps_ddot, with eps_ddot = S(q_b_ddot)^T q_d and q_b_ddot = -1/2 (S(q_b_dot) w + S(q_b) w_dot), is the exact chain rule d tau_des/d q_b q_b_dot + d tau_des/d w w_dot",
        &mat_residual(&staged, &chain),
        "The law needs w_dot: with the rotor speeds measured it is J^-1 (tau_rotors - w x Jw), tau_rotors = M Omega^2 from the nominal mixer; no differentiation of a measured signal.",
    ));
    // nu = tau_des_dot - z2/gamma - k7 z3, written as gamma nu (polynomial).
    let gamma_nu = chain.scale(&gam).sub(&z2).sub(&z3.scale(&(&gam * &k7)));
    let v3_dot = v2_dot + z3.dot(&gamma_nu.sub(&chain.scale(&gam)));
    let v3_target = v2_target + z3.dot(&z3) * (-(&gam * &k7));
    out.push(check(
        "L3",
        "33 + 16",
        "commanding the rotors' torque rate nu = tau_des_dot - z2/gamma - k7 z3 gives, for V3 = V2 + gamma/2 |z3|^2 along the true loop (tau_rotors_dot = nu), V3_dot = -1/2 k5 |eps|^2 - k6 |z2|^2 - gamma k7 |z3|^2",
        &(v3_dot - v3_target),
        "For any constant q_d, symmetric J, k5, k6, k7 and gamma > 0: V3_dot is negative definite in (eps, z2, z3), so (q_b = q_d, w = 0, tau_rotors = tau_des) is asymptotically stable while the command is attainable. Assumptions: rotor speeds measured (ESC telemetry); nominal mixer, J and tau_m exact; no saturation (where the rotor command saturates the proof does not hold, and quadstep counts that time).",
    ));
    // Eq. 16 per rotor: tau_m Omega_dot = k_m u - Omega. The command u = (Omega + tau_m y / (2 Omega)) / k_m
    // gives d(Omega^2)/dt = y, so M y = [f_dot; nu] makes the wrench rate what was asked.
    let (om, y, tm, km) = (parse!("Om"), parse!("y"), parse!("taum"), parse!("km"));
    let u = (&om + &tm * &y / (Atom::num(2) * &om)) / &km;
    let omega_dot = (&km * &u - &om) / &tm;
    out.push(check(
        "L4",
        "16",
        "per rotor, u = (Omega + tau_m y / (2 Omega)) / k_m in tau_m Omega_dot = k_m u - Omega gives d(Omega^2)/dt = y (Omega > 0)",
        &(Atom::num(2) * &om * omega_dot - &y),
        "So the wrench rate d/dt (M Omega^2) = M y: the rotor commands solve M y = [f_dot_cmd; nu] for y, a box-constrained least-squares problem in the same mixer M (the box on u becomes a box on y that moves with Omega), solved by the exact allocator. Thrust: f_dot_cmd = k7 (f_des - f_rotors), a first-order tracking of the position loop's thrust (documented, not part of the attitude proof).",
    ));
    out
}

/// d tau_des / dt by the chain rule: along q_b_dot in q_b and along `wd` in w.
pub fn tau_des_dot_chain(c: &Ctx, tau_des: &Mat, wd: &Mat) -> Mat {
    tau_des.map(|a| {
        let mut s = sym::directional(a, "qb", &c.qb_dot);
        for i in 0..3 {
            s += a.derivative(symbol!(&format!("w{}", i + 1))) * &wd.e[i];
        }
        s
    })
}

/// d tau_des / dt in the staged form of the generated code.
pub fn tau_des_dot_staged(c: &Ctx, wd: &Mat) -> Mat {
    let eps_dot = sym::s_matrix(&c.qb_dot).t().mul(&c.qd);
    let qb_ddot = sym::s_matrix(&c.qb_dot).mul(&c.w).add(&c.s.mul(wd)).scale(&-half());
    let eps_ddot = sym::s_matrix(&qb_ddot).t().mul(&c.qd);
    let jw = c.j.mul(&c.w);
    let c1 = Atom::num(1) / Atom::num(2) + &c.k5 * &c.k6;
    sym::cross(wd, &jw)
        .add(&sym::cross(&c.w, &c.j.mul(wd)))
        .sub(&eps_dot.scale(&c1))
        .sub(&wd.scale(&c.k6))
        .sub(&c.j.mul(&eps_ddot).scale(&c.k5))
}

/// True V1_dot with w free (constant q_d).
fn v1_true_z2_free(c: &Ctx) -> Atom {
    c.z1.dot(&c.true_z1_dot())
}

/// F1: first-order behaviour of the paper's alpha1 near q_b = q_d.
fn linearisation(c: &Ctx) -> Step {
    // q_b = q_d - 1/2 S(q_d) dth (a small body rotation dth), to first order.
    let dth = sym::vec3("dth");
    let qb_of = c.qd.sub(&sym::s_matrix(&c.qd).mul(&dth).scale(&half()));
    let sub = |x: &Atom| -> Atom {
        let mut y = x.clone();
        for i in 0..4 {
            y = y.replace(parse!(&format!("qb{}", i + 1))).with(qb_of.e[i].clone());
        }
        y
    };
    let alpha1 = c.paper_alpha1();
    // First-order part in dth: derivative at dth = 0.
    let lin: Vec<Atom> = alpha1
        .e
        .iter()
        .map(|a| {
            let y = sub(a).expand();
            let mut s = Atom::num(0);
            for k in 0..3 {
                let d = y.derivative(symbol!(&format!("dth{}", k + 1)));
                let mut d0 = d;
                for kk in 0..3 {
                    d0 = d0.replace(parse!(&format!("dth{}", kk + 1))).with(Atom::num(0));
                }
                s += d0 * &dth.e[k];
            }
            s
        })
        .collect();
    let v = Mat::col(vec![c.qd.e[0].clone(), c.qd.e[1].clone(), c.qd.e[2].clone()]);
    let vv = v.mul(&v.t()).scale(&Atom::num(2));
    let m = Mat::identity(3).sub(&vv);
    let expect = m.mul(&dth).scale(&(-half() * &c.k5));
    let mut resid = Atom::num(0);
    for (k, (l, e)) in lin.iter().zip(&expect.e).enumerate() {
        resid += (l - e) * parse!(&format!("m{}", k + 1));
    }
    let mut st = check(
        "F1",
        "30",
        "near q_b = q_d (q_b = q_d - 1/2 S(q_d) dth), the paper's alpha1 = -1/2 k5 (I - 2 v v^T) dth + O(|dth|^2), v = vector part of q_d",
        &resid,
        "(I - 2 v v^T) has eigenvalue 1 - 2|v|^2 = cos(Phi_d) along v, where Phi_d is the angle of D_d from the reference attitude: for Phi_d > 90 degrees (e.g. heading psi = 180 degrees) the paper's alpha1 drives the error along v away from zero, and the loop is unstable there. The corrected alpha1 = -k5 eps = -1/2 k5 dth + O(|dth|^2) for every q_d.",
    );
    st.equation = "29-30";
    st
}
