//! Validated reachability by conservative linearisation: a zonotope of states
//! carried through the flow of `x_dot = f(x)` one step at a time, every
//! rounding and every linearisation error enclosed.
//!
//! **One step** (the method of Althoff, Stursberg and Buss, "Reachability
//! analysis of nonlinear systems with uncertain parameters using
//! conservative linearization", CDC 2008, with the Lagrange remainder in
//! its first-order form, from an interval Jacobian rather than a Hessian).
//! Let `B` be a box that holds every trajectory from the zonotope `Z` over
//! the step `[0, h]` (an a priori enclosure: `hull(Z) + [0, h] f(B)` inside
//! `B`), `p` a point of `B` and `A` a float matrix (the Jacobian at `p`).
//! On `B`, `f(x) = f(p) + A (x - p) + w` with `w` in
//! `W = ([Df(B)] - A)(B - p)` (the mean-value theorem; for a Lipschitz,
//! piecewise smooth `f` with `[Df(B)]` enclosing every piece's Jacobian
//! over `B`). So `y = x - p` solves `y_dot = A y + f(p) + w(t)` with
//! `w(t)` in `W`, and
//! `x(h) in p + Phi (Z - p) + Gamma f(p) + Gamma w_m + R`,
//! with `Phi = e^(A h)`, `Gamma = int_0^h e^(A s) ds` (both enclosed by their
//! Taylor series and a remainder bound), `w_m` the middle of `W` and `R`
//! the box of radius `int_0^h e^(|A| s) ds rho` for `W`'s radius `rho`
//! (`|e^(A s)| <= e^(|A| s)` entrywise, `|A|` the entrywise absolute value). The zonotope's generators are mapped by `Phi`'s middle;
//! everything else (`Phi`'s radius times the generators, the rounding of the
//! centre, `R`) becomes new axis-aligned generators, and the smallest are
//! boxed when there are too many (Girard's reduction).

// Matrix and vector products over fixed dimensions read best with their indices.
#![allow(clippy::needless_range_loop)]

use super::interval::Interval;

/// A zonotope `{c + sum_j g_j t_j : |t_j| <= 1}` in `N` dimensions.
#[derive(Debug, Clone, PartialEq)]
pub struct Zonotope<const N: usize> {
    /// The centre.
    pub c: [f64; N],
    /// The generators.
    pub g: Vec<[f64; N]>,
}

/// The sum of floats rounded up (each partial sum an enclosure's upper bound).
fn sum_up(it: impl IntoIterator<Item = f64>) -> f64 {
    it.into_iter().fold(0.0, |a, b| (Interval::point(a) + Interval::point(b)).hi)
}

impl<const N: usize> Zonotope<N> {
    /// The box `b` as a zonotope (its centre and one generator per axis).
    pub fn of_box(b: &[Interval; N]) -> Self {
        let c = b.map(|x| x.mid());
        let g = (0..N)
            .map(|k| {
                let r = (b[k] - Interval::point(c[k])).mag();
                std::array::from_fn(|i| if i == k { r } else { 0.0 })
            })
            .collect();
        Self { c, g }
    }

    /// Each coordinate's radius about the centre, rounded up.
    pub fn radius(&self) -> [f64; N] {
        std::array::from_fn(|i| sum_up(self.g.iter().map(|g| g[i].abs())))
    }

    /// The interval hull.
    pub fn hull(&self) -> [Interval; N] {
        let r = self.radius();
        std::array::from_fn(|i| Interval::point(self.c[i]) + Interval::new(-r[i], r[i]))
    }

    /// Reduce to at most `max` generators (`max >= N`): the generators of
    /// least `|g|_1 - |g|_inf` are replaced by the box that holds their sum.
    pub fn reduce(&mut self, max: usize) {
        let max = max.max(N);
        if self.g.len() <= max {
            return;
        }
        let key = |g: &[f64; N]| {
            let l1: f64 = g.iter().map(|x| x.abs()).sum();
            let inf = g.iter().fold(0.0f64, |a, x| a.max(x.abs()));
            l1 - inf
        };
        self.g.sort_by(|a, b| key(b).total_cmp(&key(a)));
        // Keep max - N generators, box the rest into N axis generators.
        let rest = self.g.split_off(max - N);
        let r: [f64; N] = std::array::from_fn(|i| sum_up(rest.iter().map(|g| g[i].abs())));
        for k in 0..N {
            if r[k] > 0.0 {
                self.g.push(std::array::from_fn(|i| if i == k { r[k] } else { 0.0 }));
            }
        }
    }
}

/// An interval matrix.
pub type IMatrix<const N: usize> = [[Interval; N]; N];

fn imul<const N: usize>(a: &IMatrix<N>, b: &IMatrix<N>) -> IMatrix<N> {
    std::array::from_fn(|i| {
        std::array::from_fn(|j| {
            let mut s = Interval::point(0.0);
            for k in 0..N {
                s = s + a[i][k] * b[k][j];
            }
            s
        })
    })
}

/// The infinity norm of a float matrix, rounded up.
pub fn norm_inf<const N: usize>(a: &[[f64; N]; N]) -> f64 {
    a.iter().map(|r| sum_up(r.iter().map(|x| x.abs()))).fold(0.0, f64::max)
}

/// Enclosures of `Phi = e^(A h)` and `Gamma = int_0^h e^(A s) ds` for a
/// float matrix `A` and step `h > 0`: their Taylor series to order
/// `ORDER` in interval arithmetic, plus the remainder bound
/// `|sum_(k > K) (A h)^k / k!|_ij <= (|A| h)^(K+1) / (K+1)! / (1 - |A| h / (K+2))`
/// (infinity norm, which bounds each entry). `None` where `|A| h >= 1`.
pub fn exp_and_integral<const N: usize>(a: &[[f64; N]; N], h: f64) -> Option<(IMatrix<N>, IMatrix<N>)> {
    const ORDER: usize = 8;
    let hi = Interval::point(h);
    let ah: IMatrix<N> = std::array::from_fn(|i| std::array::from_fn(|j| Interval::point(a[i][j]) * hi));
    let nah = (Interval::point(norm_inf(a)) * hi).hi;
    if nah.is_nan() || nah >= 1.0 {
        return None;
    }
    let id: IMatrix<N> = std::array::from_fn(|i| std::array::from_fn(|j| Interval::point(f64::from(i == j))));
    // term_k = (A h)^k / k!; Phi = sum term_k; Gamma = h sum term_k / (k + 1).
    let mut term = id;
    let mut phi = id;
    let mut gam = id;
    for k in 1..=ORDER {
        let inv_k = Interval::point(1.0) * Interval::point(k as f64).recip_pos()?;
        term = imul(&term, &ah).map(|r| r.map(|x| x * inv_k));
        let inv_k1 = Interval::point(k as f64 + 1.0).recip_pos()?;
        for i in 0..N {
            for j in 0..N {
                phi[i][j] = phi[i][j] + term[i][j];
                gam[i][j] = gam[i][j] + term[i][j] * inv_k1;
            }
        }
    }
    // Remainder: (nah)^(K+1) / (K+1)! / (1 - nah / (K+2)); Gamma's is at most the same times h.
    let mut rem = Interval::point(1.0);
    for k in 1..=ORDER + 1 {
        rem = rem * Interval::point(nah) * Interval::point(k as f64).recip_pos()?;
    }
    let tail =
        (Interval::point(1.0) - Interval::point(nah) * Interval::point(ORDER as f64 + 2.0).recip_pos()?).recip_pos()?;
    let r = (rem * tail).hi;
    let rg = (Interval::point(r) * hi).hi;
    let phi = phi.map(|row| row.map(|x| x + Interval::new(-r, r)));
    let gam = gam.map(|row| row.map(|x| x * hi + Interval::new(-rg, rg)));
    Some((phi, gam))
}

/// An upper bound of `int_0^h e^(|A| s) ds rho` for `rho >= 0` (`|A|`
/// entrywise), which bounds `int_0^h |e^(A s)| ds rho` since
/// `|e^(A s)| <= e^(|A| s)` entrywise: the series `h sum_k (|A| h)^k rho / (k + 1)!`
/// to order `ORDER`, rounded up, plus its tail in the infinity norm.
fn integral_abs<const N: usize>(a: &[[f64; N]; N], h: f64, rho: &[f64; N]) -> Option<[f64; N]> {
    const ORDER: usize = 8;
    let nah = (Interval::point(norm_inf(a)) * Interval::point(h)).hi;
    if nah.is_nan() || nah >= 1.0 {
        return None;
    }
    let hi = Interval::point(h);
    // term_k = (|A| h)^k rho / (k + 1)!, all entries >= 0: upper bounds throughout.
    let mut term: [f64; N] = std::array::from_fn(|i| rho[i]);
    let mut sum = term;
    for k in 1..=ORDER {
        let div = Interval::point((k + 1) as f64).recip_pos()?;
        term = std::array::from_fn(|i| {
            let t = sum_up((0..N).map(|j| (Interval::point(a[i][j].abs()) * hi * Interval::point(term[j])).hi));
            (Interval::point(t) * div).hi
        });
        for i in 0..N {
            sum[i] = (Interval::point(sum[i]) + Interval::point(term[i])).hi;
        }
    }
    // Tail: |sum_(k > K) (|A| h)^k rho / (k+1)!|_inf <= nah^(K+1) / (K+2)! / (1 - nah) |rho|_inf.
    let mut tail = Interval::point(rho.iter().fold(0.0f64, |m, x| m.max(*x)));
    for k in 1..=ORDER + 2 {
        tail =
            tail * Interval::point(if k <= ORDER + 1 { nah } else { 1.0 }) * Interval::point(k as f64).recip_pos()?;
    }
    let tail = (tail * (Interval::point(1.0) - Interval::point(nah)).recip_pos()?).hi;
    Some(std::array::from_fn(|i| (hi * (Interval::point(sum[i]) + Interval::point(tail))).hi))
}

/// What a vector field gives the step: its value and Jacobian at a point,
/// and over a box.
pub trait Field<const N: usize> {
    /// `f` at the point `x` (enclosed) and a float Jacobian there (any
    /// matrix is sound; the closer to `Df(x)`, the tighter the step).
    fn at_point(&self, x: &[f64; N]) -> Option<([Interval; N], [[f64; N]; N])>;
    /// `f` over the box `b` (enclosed) and an enclosure of every Jacobian of
    /// `f` over `b` (every piece's, where `f` is piecewise smooth).
    fn over_box(&self, b: &[Interval; N]) -> Option<([Interval; N], IMatrix<N>)>;
}

/// Why a step failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepFailure {
    /// The field could not be enclosed somewhere the step reaches (the
    /// enclosure left the field's domain).
    Field,
    /// No a priori enclosure was found within the step.
    APriori,
    /// `|A| h >= 1`: the step is too long for the matrix exponential's bound.
    Exponential,
    /// The step `h` is not a positive finite number of seconds.
    Step,
}

/// One step of length `h`: the zonotope that holds every state the flow
/// takes `z`'s states to at time `h`, and the box `B` that holds every state
/// in between. Generators beyond `max_gens` are reduced.
pub fn step<const N: usize, F: Field<N>>(
    f: &F,
    z: &Zonotope<N>,
    h: f64,
    max_gens: usize,
) -> Result<(Zonotope<N>, [Interval; N]), StepFailure> {
    if !(h.is_finite() && h > 0.0) {
        return Err(StepFailure::Step);
    }
    let x0 = z.hull();
    let th = Interval::new(0.0, h);
    // The linearisation point: half a step along the field from the centre.
    let (fc, _) = f.at_point(&z.c).ok_or(StepFailure::Field)?;
    let p: [f64; N] = std::array::from_fn(|i| z.c[i] + 0.5 * h * fc[i].mid());
    let (fp, a) = f.at_point(&p).ok_or(StepFailure::Field)?;
    // A priori enclosure: B = hull(Z) + [0, h] f(B), grown until it holds.
    let (f0, _) = f.over_box(&x0).ok_or(StepFailure::Field)?;
    let mut b: [Interval; N] = std::array::from_fn(|i| x0[i] + th * f0[i]);
    let mut found = None;
    for _ in 0..8 {
        // Inflate by a tenth of each width and a little more than rounding.
        let grown: [Interval; N] = std::array::from_fn(|i| {
            let r = 0.1 * b[i].width() + 1e-15 * b[i].mag() + f64::MIN_POSITIVE;
            let bi = b[i].hull(Interval::point(p[i]));
            Interval::new(bi.lo - r, bi.hi + r)
        });
        let (fb, jb) = f.over_box(&grown).ok_or(StepFailure::Field)?;
        let next: [Interval; N] = std::array::from_fn(|i| x0[i] + th * fb[i]);
        if (0..N).all(|i| next[i].lo >= grown[i].lo && next[i].hi <= grown[i].hi) {
            // Every trajectory stays in `grown` over the step, so in `next`;
            // `jb` holds over `grown`, which holds `p` and `next`.
            found = Some((next, jb));
            break;
        }
        b = next;
    }
    let (bb, jb) = found.ok_or(StepFailure::APriori)?;
    // W = ([Df(B)] - A)(B - p) + (f(p) - mid f(p)).
    let w: [Interval; N] = std::array::from_fn(|i| {
        let mut s = fp[i] - Interval::point(fp[i].mid());
        for j in 0..N {
            s = s + (jb[i][j] - Interval::point(a[i][j])) * (bb[j] - Interval::point(p[j]));
        }
        s
    });
    let (phi, gam) = exp_and_integral(&a, h).ok_or(StepFailure::Exponential)?;
    // The centre: p + Phi (c - p) + Gamma (mid f(p) + mid W).
    let drive: [Interval; N] = std::array::from_fn(|i| Interval::point(fp[i].mid()) + Interval::point(w[i].mid()));
    let centre: [Interval; N] = std::array::from_fn(|i| {
        let mut s = Interval::point(p[i]);
        for j in 0..N {
            s = s + phi[i][j] * (Interval::point(z.c[j]) - Interval::point(p[j])) + gam[i][j] * drive[j];
        }
        s
    });
    let c: [f64; N] = centre.map(|x| x.mid());
    let mut err: [f64; N] = std::array::from_fn(|i| (centre[i] - Interval::point(c[i])).mag());
    // The generators through Phi: the middle of each product, its radius to the error box.
    let mut g = Vec::with_capacity(z.g.len() + N);
    for gj in &z.g {
        let mut out = [0.0; N];
        for i in 0..N {
            let mut s = Interval::point(0.0);
            for k in 0..N {
                s = s + phi[i][k] * Interval::point(gj[k]);
            }
            out[i] = s.mid();
            err[i] = (Interval::point(err[i]) + Interval::point((s - Interval::point(out[i])).mag())).hi;
        }
        g.push(out);
    }
    // W's radius: int_0^h |e^(A s)| ds rho <= int_0^h e^(|A| s) ds rho (|A| entrywise).
    let rho: [f64; N] = std::array::from_fn(|i| (w[i] - Interval::point(w[i].mid())).mag());
    let spread = integral_abs(&a, h, &rho).ok_or(StepFailure::Exponential)?;
    for i in 0..N {
        err[i] = (Interval::point(err[i]) + Interval::point(spread[i])).hi;
    }
    for k in 0..N {
        if err[k] > 0.0 {
            g.push(std::array::from_fn(|i| if i == k { err[k] } else { 0.0 }));
        }
    }
    let mut out = Zonotope { c, g };
    out.reduce(max_gens);
    Ok((out, bb))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A damped rotation with a quadratic term: `x_dot = -x + 3 y + 0.5 x^2`,
    /// `y_dot = -3 x - y`.
    struct Spiral;

    impl Field<2> for Spiral {
        fn at_point(&self, x: &[f64; 2]) -> Option<([Interval; 2], [[f64; 2]; 2])> {
            let b = x.map(Interval::point);
            let (f, _) = self.over_box(&b)?;
            Some((f, [[-1.0 + x[0], 3.0], [-3.0, -1.0]]))
        }
        fn over_box(&self, b: &[Interval; 2]) -> Option<([Interval; 2], IMatrix<2>)> {
            let p = Interval::point;
            let f = [-b[0] + p(3.0) * b[1] + p(0.5) * b[0].sqr(), p(-3.0) * b[0] - b[1]];
            let j = [[p(-1.0) + b[0], p(3.0)], [p(-3.0), p(-1.0)]];
            Some((f, j))
        }
    }

    fn flow(mut x: [f64; 2], t: f64) -> [f64; 2] {
        let n = 20_000;
        let h = t / n as f64;
        let f = |x: [f64; 2]| [-x[0] + 3.0 * x[1] + 0.5 * x[0] * x[0], -3.0 * x[0] - x[1]];
        for _ in 0..n {
            let k1 = f(x);
            let k2 = f([x[0] + 0.5 * h * k1[0], x[1] + 0.5 * h * k1[1]]);
            let k3 = f([x[0] + 0.5 * h * k2[0], x[1] + 0.5 * h * k2[1]]);
            let k4 = f([x[0] + h * k3[0], x[1] + h * k3[1]]);
            for i in 0..2 {
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        x
    }

    /// Points of the initial box, flown by a fine RK4, lie inside the
    /// zonotope the steps give, and the zonotope stays narrow (the flow
    /// contracts it).
    #[test]
    fn the_steps_hold_the_flow() {
        let b = [Interval::new(0.2, 0.3), Interval::new(-0.1, 0.0)];
        let mut z = Zonotope::of_box(&b);
        let h = 0.01;
        let steps = 100;
        for _ in 0..steps {
            z = step(&Spiral, &z, h, 8).expect("a step").0;
        }
        let hull = z.hull();
        for k in 0..25 {
            let x0 = [0.2 + 0.1 * (k % 5) as f64 / 4.0, -0.1 + 0.1 * (k / 5) as f64 / 4.0];
            let x = flow(x0, h * steps as f64);
            for i in 0..2 {
                assert!(hull[i].lo <= x[i] && x[i] <= hull[i].hi, "{x0:?} -> {x:?} outside {hull:?}");
            }
        }
        // The initial box has radius 0.05; after 1 s at rate -1 the flow's is about 0.02.
        let r = z.radius();
        assert!(r[0] < 0.03 && r[1] < 0.03, "{r:?}");
    }

    /// The exponential's enclosure holds the exact one of a rotation.
    #[test]
    fn the_exponential_encloses_a_rotation() {
        let (phi, gam) = exp_and_integral(&[[0.0, 2.0], [-2.0, 0.0]], 0.1).unwrap();
        let (c, s) = (0.2f64.cos(), 0.2f64.sin());
        for (e, v) in [(phi[0][0], c), (phi[0][1], s), (phi[1][0], -s), (phi[1][1], c)] {
            assert!(e.lo <= v && v <= e.hi && e.width() < 1e-11, "{e:?} {v}");
        }
        // int_0^h cos(2 s) ds = sin(2 h) / 2.
        let g00 = gam[0][0];
        assert!(g00.lo <= s / 2.0 && s / 2.0 <= g00.hi, "{g00:?}");
    }
}
