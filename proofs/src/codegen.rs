//! Emitting plain Rust from derived expressions.
//!
//! An expression is printed by Symbolica in infix form (`-1/2*k5*qb1^2+...`),
//! parsed here into a small syntax tree (numbers, symbols, `+ - * / ^`,
//! parentheses) and written back as Rust `f64` arithmetic with explicit
//! parentheses; integer powers become repeated products. A function is a
//! list of stages: each stage binds names to expressions in the inputs and
//! in earlier stages' names, so the emitted code is straight-line `let`s.

use std::fmt::Write;

use symbolica::prelude::*;

#[derive(Debug, Clone, PartialEq)]
enum Expr {
    Num(String),
    Sym(String),
    Neg(Box<Expr>),
    Bin(char, Box<Expr>, Box<Expr>),
    Pow(Box<Expr>, i64),
}

struct Parser<'a> {
    s: &'a [u8],
    i: usize,
}

impl Parser<'_> {
    fn peek(&self) -> Option<u8> {
        self.s.get(self.i).copied()
    }

    fn expr(&mut self) -> Result<Expr, String> {
        let mut lhs = self.term()?;
        while let Some(c) = self.peek() {
            if c == b'+' || c == b'-' {
                self.i += 1;
                let rhs = self.term()?;
                lhs = Expr::Bin(c as char, Box::new(lhs), Box::new(rhs));
            } else {
                break;
            }
        }
        Ok(lhs)
    }

    fn term(&mut self) -> Result<Expr, String> {
        let mut lhs = self.unary()?;
        while let Some(c) = self.peek() {
            if c == b'*' || c == b'/' {
                self.i += 1;
                let rhs = self.unary()?;
                lhs = Expr::Bin(c as char, Box::new(lhs), Box::new(rhs));
            } else {
                break;
            }
        }
        Ok(lhs)
    }

    fn unary(&mut self) -> Result<Expr, String> {
        if self.peek() == Some(b'-') {
            self.i += 1;
            return Ok(Expr::Neg(Box::new(self.unary()?)));
        }
        self.power()
    }

    fn power(&mut self) -> Result<Expr, String> {
        let base = self.atom()?;
        if self.peek() == Some(b'^') {
            self.i += 1;
            let neg = if self.peek() == Some(b'(') {
                // ^(-n)
                self.i += 1;
                let r = self.int()?;
                if self.peek() != Some(b')') {
                    return Err(format!("expected ) at {}", self.i));
                }
                self.i += 1;
                r
            } else {
                self.int()?
            };
            return Ok(Expr::Pow(Box::new(base), neg));
        }
        Ok(base)
    }

    fn int(&mut self) -> Result<i64, String> {
        let start = self.i;
        if self.peek() == Some(b'-') {
            self.i += 1;
        }
        while self.peek().is_some_and(|c| c.is_ascii_digit()) {
            self.i += 1;
        }
        std::str::from_utf8(&self.s[start..self.i]).unwrap_or("").parse().map_err(|e| format!("bad exponent: {e}"))
    }

    fn atom(&mut self) -> Result<Expr, String> {
        match self.peek() {
            Some(b'(') => {
                self.i += 1;
                let e = self.expr()?;
                if self.peek() != Some(b')') {
                    return Err(format!("expected ) at {}", self.i));
                }
                self.i += 1;
                Ok(e)
            }
            Some(c) if c.is_ascii_digit() => {
                let start = self.i;
                while self.peek().is_some_and(|c| c.is_ascii_digit()) {
                    self.i += 1;
                }
                Ok(Expr::Num(String::from_utf8_lossy(&self.s[start..self.i]).into_owned()))
            }
            Some(c) if c.is_ascii_alphabetic() || c == b'_' => {
                let start = self.i;
                while self.peek().is_some_and(|c| c.is_ascii_alphanumeric() || c == b'_') {
                    self.i += 1;
                }
                Ok(Expr::Sym(String::from_utf8_lossy(&self.s[start..self.i]).into_owned()))
            }
            other => Err(format!("unexpected {:?} at {}", other.map(|c| c as char), self.i)),
        }
    }
}

fn parse_printed(s: &str) -> Result<Expr, String> {
    let cleaned: String = s.chars().filter(|c| !c.is_whitespace()).collect();
    let mut p = Parser { s: cleaned.as_bytes(), i: 0 };
    let e = p.expr()?;
    if p.i != cleaned.len() {
        return Err(format!("trailing input at {} in {cleaned}", p.i));
    }
    Ok(e)
}

/// The tree as source with explicit parentheses, integer powers as repeated
/// products and `p/q` rationals folded into one constant; `lit` writes each
/// numeric literal (given as Rust prints an `f64`, `2.0` or `-0.5`).
fn print(e: &Expr, lit: fn(&str) -> String) -> String {
    match e {
        Expr::Num(n) => lit(&format!("{n}.0")),
        Expr::Sym(s) => s.clone(),
        Expr::Neg(x) => format!("-({})", print(x, lit)),
        Expr::Bin(op, a, b) => {
            if let (Expr::Num(p), '/', Expr::Num(q)) = (a.as_ref(), *op, b.as_ref()) {
                let v = p.parse::<f64>().unwrap_or(f64::NAN) / q.parse::<f64>().unwrap_or(f64::NAN);
                return lit(&format!("{v:?}"));
            }
            if let (Expr::Neg(p), '/', Expr::Num(q)) = (a.as_ref(), *op, b.as_ref())
                && let Expr::Num(p) = p.as_ref()
            {
                let v = p.parse::<f64>().unwrap_or(f64::NAN) / q.parse::<f64>().unwrap_or(f64::NAN);
                return format!("({})", lit(&format!("{:?}", -v)));
            }
            format!("({} {op} {})", print(a, lit), print(b, lit))
        }
        Expr::Pow(b, n) => {
            let base = print(b, lit);
            match *n {
                0 => lit("1.0"),
                k if k > 0 => format!("({})", vec![base; k as usize].join(" * ")),
                k => format!("({} / ({}))", lit("1.0"), vec![base; (-k) as usize].join(" * ")),
            }
        }
    }
}

/// Rust `f64` arithmetic.
fn rust(e: &Expr) -> String {
    print(e, |l| l.to_string())
}

/// Rust generic over `T: Real` (quadstep-alloc's scalar trait, `f32` or
/// `f64`): each literal is `T::of(..)`, the same tree and parentheses as
/// [`rust`], so `T = f64` evaluates the same operations in the same order.
fn rust_generic(e: &Expr) -> String {
    print(e, |l| format!("T::of({l})"))
}

/// C99 on `qs_real` (the emitted header's `float` or `double`): each
/// literal cast by `QS_R` so a `float` build stays in `float`. Compiled
/// without floating-point contraction (`-ffp-contract=off`, ISO C's
/// default), a `double` build evaluates the same operations in the same
/// order as the Rust code, bit for bit.
fn c(e: &Expr) -> String {
    print(e, |l| format!("QS_R({l})"))
}

fn symbols(e: &Expr, out: &mut Vec<String>) {
    match e {
        Expr::Num(_) => {}
        Expr::Sym(s) => out.push(s.clone()),
        Expr::Neg(x) | Expr::Pow(x, _) => symbols(x, out),
        Expr::Bin(_, a, b) => {
            symbols(a, out);
            symbols(b, out);
        }
    }
}

fn parsed(a: &Atom) -> Expr {
    let printed = a.to_string();
    match parse_printed(&printed) {
        Ok(e) => e,
        Err(err) => panic!("cannot translate {printed}: {err}"),
    }
}

/// `name: &[f64; N]` -> (name, Some(N)); `name: f64` -> (name, None).
fn c_param(p: &str) -> (&str, Option<usize>) {
    let (name, ty) = p.split_once(':').unwrap_or_else(|| panic!("parameter without a type: {p}"));
    let ty = ty.trim();
    if ty == "f64" {
        return (name.trim(), None);
    }
    let n = ty
        .strip_prefix("&[f64;")
        .and_then(|r| r.strip_suffix(']'))
        .and_then(|n| n.trim().parse().ok())
        .unwrap_or_else(|| panic!("no C form for parameter type {ty}"));
    (name.trim(), Some(n))
}

/// `let [a, b, c] = *x;` -> ([a, b, c], x).
fn c_prelude(p: &str) -> (Vec<&str>, &str) {
    let inner = p.strip_prefix("let [").unwrap_or_else(|| panic!("no C form for {p}"));
    let (names, src) = inner.split_once("] = *").unwrap_or_else(|| panic!("no C form for {p}"));
    (names.split(',').map(str::trim).collect(), src.trim_end_matches(';').trim())
}

/// Rust source for an expanded atom.
pub fn to_rust(a: &Atom) -> String {
    rust(&parsed(a))
}

/// One generated function.
pub struct Function {
    /// Rust name.
    pub name: &'static str,
    /// Doc comment lines.
    pub doc: Vec<String>,
    /// Parameter list as written in Rust, e.g. `qb: &[f64; 4]`.
    pub params: Vec<&'static str>,
    /// Destructuring lines at the top, e.g. `let [qb1, qb2, qb3, qb4] = *qb;`.
    pub prelude: Vec<&'static str>,
    /// Stages of named expressions.
    pub stages: Vec<Vec<(String, Atom)>>,
    /// Return type.
    pub ret: &'static str,
    /// Return expression (names of the last stage), e.g. `[t1, t2, t3]`.
    pub ret_expr: String,
}

impl Function {
    /// Rust source of the function.
    pub fn emit(&self) -> String {
        let mut s = String::new();
        for d in &self.doc {
            let _ = writeln!(s, "/// {d}");
        }
        let _ = writeln!(s, "#[inline]");
        let _ = writeln!(s, "pub fn {}({}) -> {} {{", self.name, self.params.join(", "), self.ret);
        for p in &self.prelude {
            let _ = writeln!(s, "    {p}");
        }
        for stage in &self.stages {
            for (name, atom) in stage {
                let _ = writeln!(s, "    let {name} = {};", to_rust(&atom.expand()));
            }
        }
        let _ = writeln!(s, "    {}", self.ret_expr);
        let _ = writeln!(s, "}}");
        s
    }

    /// Rust source of the function generic over `T: Real` (the exported
    /// no_std crate's kernels): `f64` in the parameter and return types is `T`.
    pub fn emit_generic(&self) -> String {
        let mut s = String::new();
        for d in &self.doc {
            let _ = writeln!(s, "/// {d}");
        }
        let params: Vec<String> = self.params.iter().map(|p| p.replace("f64", "T")).collect();
        let _ = writeln!(s, "#[inline]");
        let _ =
            writeln!(s, "pub fn {}<T: Real>({}) -> {} {{", self.name, params.join(", "), self.ret.replace("f64", "T"));
        for p in &self.prelude {
            let _ = writeln!(s, "    {p}");
        }
        for stage in &self.stages {
            for (name, atom) in stage {
                let _ = writeln!(s, "    let {name} = {};", rust_generic(&parsed(&atom.expand())));
            }
        }
        let _ = writeln!(s, "    {}", self.ret_expr);
        let _ = writeln!(s, "}}");
        s
    }

    /// C99 source of the function, named `{prefix}_{name}`: arrays in as
    /// `const qs_real x[N]`, the result written to `out` (`out[3]`, or
    /// `out[3][4]` for a matrix), the stages as `const` locals.
    pub fn emit_c(&self, prefix: &str) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "/*");
        for d in &self.doc {
            let _ = writeln!(s, " * {}", d.replace("*/", "* /"));
        }
        let _ = writeln!(s, " */");
        let mut params: Vec<String> = self
            .params
            .iter()
            .map(|p| match c_param(p) {
                (n, Some(k)) => format!("const qs_real {n}[{k}]"),
                (n, None) => format!("qs_real {n}"),
            })
            .collect();
        let ret = self.ret.replace(' ', "");
        let (rows, cols) = if let Some(n) = ret.strip_prefix("[f64;").and_then(|r| r.strip_suffix(']')) {
            (n.parse::<usize>().unwrap_or_else(|_| panic!("no C form for {ret}")), None)
        } else if let Some(r) = ret.strip_prefix("[[f64;").and_then(|r| r.strip_suffix(']')) {
            let (c, n) = r.split_once("];").unwrap_or_else(|| panic!("no C form for {ret}"));
            (n.parse().unwrap_or_else(|_| panic!("no C form for {ret}")), c.parse().ok())
        } else {
            panic!("no C form for return type {ret}")
        };
        params.push(match cols {
            None => format!("qs_real out[{rows}]"),
            Some(k) => format!("qs_real out[{rows}][{k}]"),
        });
        let _ = writeln!(s, "static inline void {prefix}_{}({}) {{", self.name, params.join(", "));
        let bodies: Vec<(String, Expr)> =
            self.stages.iter().flatten().map(|(n, a)| (n.clone(), parsed(&a.expand()))).collect();
        let mut used = Vec::new();
        for (_, e) in &bodies {
            symbols(e, &mut used);
        }
        let mut read = Vec::new();
        for p in &self.prelude {
            let (names, src) = c_prelude(p);
            for (i, n) in names.iter().enumerate() {
                if used.iter().any(|u| u == n) {
                    let _ = writeln!(s, "    const qs_real {n} = {src}[{i}];");
                    read.push(src);
                }
            }
        }
        for p in &self.params {
            let n = c_param(p).0;
            if !read.contains(&n) && !used.iter().any(|u| u == n) {
                // An input this function does not need (the corrected law's Jacobian does not read q_b).
                let _ = writeln!(s, "    (void){n};");
            }
        }
        for (name, e) in &bodies {
            let _ = writeln!(s, "    const qs_real {name} = {};", c(e));
        }
        let flat: String = self.ret_expr.chars().filter(|ch| !ch.is_whitespace()).collect();
        let names: Vec<&str> = flat.split([',', '[', ']']).filter(|n| !n.is_empty()).collect();
        for (i, n) in names.iter().enumerate() {
            match cols {
                None => {
                    let _ = writeln!(s, "    out[{i}] = {n};");
                }
                Some(k) => {
                    let _ = writeln!(s, "    out[{}][{}] = {n};", i / k, i % k);
                }
            }
        }
        assert_eq!(names.len(), rows * cols.unwrap_or(1), "{}: {} outputs for {ret}", self.name, names.len());
        let _ = writeln!(s, "}}");
        s
    }

    /// The function's outputs with every stage name substituted back: what
    /// the emitted code computes, as one expression per output.
    pub fn inline(&self, outputs: &[&str]) -> Vec<Atom> {
        let mut defs: Vec<(String, Atom)> = Vec::new();
        for stage in &self.stages {
            for (name, atom) in stage {
                let mut a = atom.clone();
                for (n, d) in defs.iter().rev() {
                    a = a.replace(parse!(n)).with(d.clone());
                }
                defs.push((name.clone(), a.expand()));
            }
        }
        outputs
            .iter()
            .map(|o| {
                defs.iter().find(|(n, _)| n == o).map(|(_, a)| a.clone()).unwrap_or_else(|| panic!("no output {o}"))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn eval(e: &Expr, var: &dyn Fn(&str) -> f64) -> f64 {
        match e {
            Expr::Num(n) => n.parse().unwrap(),
            Expr::Sym(s) => var(s),
            Expr::Neg(x) => -eval(x, var),
            Expr::Bin(op, a, b) => {
                let (a, b) = (eval(a, var), eval(b, var));
                match op {
                    '+' => a + b,
                    '-' => a - b,
                    '*' => a * b,
                    _ => a / b,
                }
            }
            Expr::Pow(b, n) => eval(b, var).powi(*n as i32),
        }
    }

    #[test]
    fn parses_with_the_usual_precedence() {
        let e = parse_printed("-1/2*k5*qb1^2+x*y-3-x^(-2)").unwrap();
        let var = |s: &str| match s {
            "k5" => 2.0,
            "qb1" => 3.0,
            "x" => 5.0,
            _ => 7.0,
        };
        let expect = -0.5 * 2.0 * 9.0 + 35.0 - 3.0 - 1.0 / 25.0;
        assert!((eval(&e, &var) - expect).abs() < 1e-12);
        assert!(rust(&e).contains("0.5"));
    }
}
