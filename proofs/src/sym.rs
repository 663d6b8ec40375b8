//! Small dense matrices over Symbolica atoms, and the paper's quaternion
//! matrices (eqs. 3, 4 and 28) built from symbols.

use symbolica::prelude::*;

/// A dense `rows x cols` matrix of atoms, row-major.
#[derive(Clone, Debug)]
pub struct Mat {
    /// Row count.
    pub rows: usize,
    /// Column count.
    pub cols: usize,
    /// Entries, row-major.
    pub e: Vec<Atom>,
}

impl Mat {
    /// From rows of atoms.
    pub fn from_rows(rows: Vec<Vec<Atom>>) -> Self {
        let r = rows.len();
        let c = rows.first().map_or(0, Vec::len);
        Self { rows: r, cols: c, e: rows.into_iter().flatten().collect() }
    }

    /// A column vector.
    pub fn col(v: Vec<Atom>) -> Self {
        Self { rows: v.len(), cols: 1, e: v }
    }

    /// All zeros.
    pub fn zeros(rows: usize, cols: usize) -> Self {
        Self { rows, cols, e: vec![Atom::num(0); rows * cols] }
    }

    /// Identity.
    pub fn identity(n: usize) -> Self {
        let mut m = Self::zeros(n, n);
        for i in 0..n {
            m.e[i * n + i] = Atom::num(1);
        }
        m
    }

    /// Entry (i, j).
    pub fn at(&self, i: usize, j: usize) -> &Atom {
        &self.e[i * self.cols + j]
    }

    /// Transpose.
    pub fn t(&self) -> Self {
        let mut e = Vec::with_capacity(self.e.len());
        for j in 0..self.cols {
            for i in 0..self.rows {
                e.push(self.at(i, j).clone());
            }
        }
        Self { rows: self.cols, cols: self.rows, e }
    }

    /// Matrix product.
    pub fn mul(&self, o: &Self) -> Self {
        assert_eq!(self.cols, o.rows, "shape mismatch in product");
        let mut e = Vec::with_capacity(self.rows * o.cols);
        for i in 0..self.rows {
            for j in 0..o.cols {
                let mut s = Atom::num(0);
                for k in 0..self.cols {
                    s += self.at(i, k) * o.at(k, j);
                }
                e.push(s);
            }
        }
        Self { rows: self.rows, cols: o.cols, e }
    }

    /// Sum.
    pub fn add(&self, o: &Self) -> Self {
        assert_eq!((self.rows, self.cols), (o.rows, o.cols));
        Self { rows: self.rows, cols: self.cols, e: self.e.iter().zip(&o.e).map(|(a, b)| a + b).collect() }
    }

    /// Difference.
    pub fn sub(&self, o: &Self) -> Self {
        assert_eq!((self.rows, self.cols), (o.rows, o.cols));
        Self { rows: self.rows, cols: self.cols, e: self.e.iter().zip(&o.e).map(|(a, b)| a - b).collect() }
    }

    /// Scale by an atom.
    pub fn scale(&self, s: &Atom) -> Self {
        Self { rows: self.rows, cols: self.cols, e: self.e.iter().map(|a| a * s).collect() }
    }

    /// Apply `f` to each entry.
    pub fn map(&self, f: impl Fn(&Atom) -> Atom) -> Self {
        Self { rows: self.rows, cols: self.cols, e: self.e.iter().map(f).collect() }
    }

    /// Dot product of two column vectors (or sum of entrywise products).
    pub fn dot(&self, o: &Self) -> Atom {
        let mut s = Atom::num(0);
        for (a, b) in self.e.iter().zip(&o.e) {
            s += a * b;
        }
        s
    }
}

/// A quaternion `[x1 x2 x3 x4]` of symbols `prefix1..prefix4`.
pub fn quat(prefix: &str) -> Mat {
    Mat::col((1..=4).map(|i| parse!(&format!("{prefix}{i}"))).collect())
}

/// A 3-vector of symbols `prefix1..prefix3`.
pub fn vec3(prefix: &str) -> Mat {
    Mat::col((1..=3).map(|i| parse!(&format!("{prefix}{i}"))).collect())
}

fn n(x: i64) -> Atom {
    Atom::num(x)
}

/// Conjugate `[-q1 -q2 -q3 q4]`.
pub fn conj(q: &Mat) -> Mat {
    Mat::col(vec![-q.e[0].clone(), -q.e[1].clone(), -q.e[2].clone(), q.e[3].clone()])
}

/// Q(p) of eq. 3: `q (x) p = Q(p) q`.
pub fn q_matrix(p: &Mat) -> Mat {
    let (p1, p2, p3, p4) = (&p.e[0], &p.e[1], &p.e[2], &p.e[3]);
    Mat::from_rows(vec![
        vec![p4.clone(), p3.clone(), -p2.clone(), p1.clone()],
        vec![-p3.clone(), p4.clone(), p1.clone(), p2.clone()],
        vec![p2.clone(), -p1.clone(), p4.clone(), p3.clone()],
        vec![-p1.clone(), -p2.clone(), -p3.clone(), p4.clone()],
    ])
}

/// S(q) of eq. 4.
pub fn s_matrix(q: &Mat) -> Mat {
    let (q1, q2, q3, q4) = (&q.e[0], &q.e[1], &q.e[2], &q.e[3]);
    Mat::from_rows(vec![
        vec![-q4.clone(), q3.clone(), -q2.clone()],
        vec![-q3.clone(), -q4.clone(), q1.clone()],
        vec![q2.clone(), -q1.clone(), -q4.clone()],
        vec![q1.clone(), q2.clone(), q3.clone()],
    ])
}

/// P(q) of eq. 28.
pub fn p_matrix(q: &Mat) -> Mat {
    let (q1, q2, q3, q4) = (&q.e[0], &q.e[1], &q.e[2], &q.e[3]);
    Mat::from_rows(vec![
        vec![-q4.clone(), q3.clone(), -q2.clone()],
        vec![-q3.clone(), -q4.clone(), q1.clone()],
        vec![q2.clone(), -q1.clone(), -q4.clone()],
        vec![-q1.clone(), -q2.clone(), -q3.clone()],
    ])
}

/// E = diag(1, 1, 1, -1): z1 = E e + [0 0 0 1].
pub fn e_matrix() -> Mat {
    let mut m = Mat::identity(4);
    m.e[15] = n(-1);
    m
}

/// The attitude matrix D(q) (reference -> body): (q4^2 - |v|^2) I + 2 v v^T - 2 q4 [v x].
pub fn dcm(q: &Mat) -> Mat {
    let (q1, q2, q3, q4) = (&q.e[0], &q.e[1], &q.e[2], &q.e[3]);
    let two = n(2);
    let s = q4 * q4 - q1 * q1 - q2 * q2 - q3 * q3;
    let v = [q1, q2, q3];
    let mut rows = Vec::new();
    for i in 0..3 {
        let mut row = Vec::new();
        for j in 0..3 {
            let mut x = &two * v[i] * v[j];
            if i == j {
                x += &s;
            }
            // -2 q4 [v x]_{ij}; [v x] = [[0,-v3,v2],[v3,0,-v1],[-v2,v1,0]]
            let cross = match (i, j) {
                (0, 1) => -v[2].clone(),
                (0, 2) => v[1].clone(),
                (1, 0) => v[2].clone(),
                (1, 2) => -v[0].clone(),
                (2, 0) => -v[1].clone(),
                (2, 1) => v[0].clone(),
                _ => n(0),
            };
            x -= &two * q4 * cross;
            row.push(x);
        }
        rows.push(row);
    }
    Mat::from_rows(rows)
}

/// Skew matrix [w x].
pub fn skew(w: &Mat) -> Mat {
    let (a, b, c) = (&w.e[0], &w.e[1], &w.e[2]);
    Mat::from_rows(vec![
        vec![n(0), -c.clone(), b.clone()],
        vec![c.clone(), n(0), -a.clone()],
        vec![-b.clone(), a.clone(), n(0)],
    ])
}

/// Symmetric inertia from symbols Jxx, Jyy, Jzz, Jxy, Jxz, Jyz.
pub fn inertia() -> Mat {
    let s = |x: &str| parse!(x);
    Mat::from_rows(vec![
        vec![s("Jxx"), s("Jxy"), s("Jxz")],
        vec![s("Jxy"), s("Jyy"), s("Jyz")],
        vec![s("Jxz"), s("Jyz"), s("Jzz")],
    ])
}

/// Cross product of 3-vectors.
pub fn cross(a: &Mat, b: &Mat) -> Mat {
    skew(a).mul(b)
}

/// Time derivative of an expression in the quaternion symbols `prefix1..4`
/// along `rate` (a 4-vector): sum of d/dq_i times rate_i.
pub fn directional(x: &Atom, prefix: &str, rate: &Mat) -> Atom {
    let mut s = Atom::num(0);
    for i in 0..4 {
        let sym = symbol!(&format!("{prefix}{}", i + 1));
        s += x.derivative(sym) * &rate.e[i];
    }
    s
}
