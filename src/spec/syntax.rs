//! The text syntax of specifications (Signal Temporal Logic), parsed with
//! pest (grammar in `stl.pest`), and the formula tree it gives.
//!
//! ```text
//! always tilt < 30                                  G, F, U are short for always, eventually, until
//! eventually[0, 20] always dist_end < 0.05          intervals in seconds, from the current time
//! always (since_waypoint < 0.01 -> eventually[0, 3] phi < 2)
//! always (pinned > 0.5 -> eventually[0, 0.2] pinned < 0.5)
//! not (saturated > 0.5) until[0, 5] pos_err < 0.1
//! ```
//!
//! Precedence, loosest first: `->` / `implies` (right-associative), `or` /
//! `||`, `and` / `&&`, `until` / `U`, then the prefix operators `not` / `!`,
//! `always` / `G` and `eventually` / `F`. A comparison is a signal against a
//! number (`phi < 2`, `2 > phi`; `<`, `<=`, `>`, `>=`). An operator without
//! an interval means `[0, inf]`: to the end of the run.

use std::fmt;

use pest::Parser;
use pest::error::{Error as PestError, ErrorVariant};
use pest::iterators::Pair;

use super::signals::Signal;

mod grammar {
    //! The parser pest derives from `stl.pest` (its `Rule` enum is generated).
    #![allow(missing_docs)]
    #[derive(pest_derive::Parser)]
    #[grammar = "spec/stl.pest"]
    pub(super) struct StlParser;
}
use grammar::{Rule, StlParser};

/// The longest formula text accepted (characters).
pub const MAX_FORMULA_CHARS: usize = 4096;
/// The most operators and parentheses a formula may have (bounds its depth).
pub const MAX_OPERATORS: usize = 64;
/// The largest interval bound (s) other than `inf`.
pub const MAX_INTERVAL_S: f64 = 1e6;

/// A time interval `[lo, hi]` (s) relative to the current time; `hi` may be infinite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Start (s), >= 0.
    pub lo: f64,
    /// End (s), >= lo; `f64::INFINITY` for "to the end of the run".
    pub hi: f64,
}

impl Interval {
    /// `[0, inf]`.
    pub const ALL: Interval = Interval { lo: 0.0, hi: f64::INFINITY };
}

/// A comparison operator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cmp {
    /// `<`
    Lt,
    /// `<=`
    Le,
    /// `>`
    Gt,
    /// `>=`
    Ge,
}

/// A formula of Signal Temporal Logic.
#[derive(Debug, Clone, PartialEq)]
pub enum Formula {
    /// `true` or `false`.
    Const(bool),
    /// `signal op value`.
    Cmp {
        /// The signal compared.
        signal: Signal,
        /// How.
        op: Cmp,
        /// With what (in the signal's unit).
        value: f64,
    },
    /// `not a`.
    Not(Box<Formula>),
    /// `a and b`.
    And(Box<Formula>, Box<Formula>),
    /// `a or b`.
    Or(Box<Formula>, Box<Formula>),
    /// `a -> b`.
    Implies(Box<Formula>, Box<Formula>),
    /// `always[lo, hi] a`.
    Always(Interval, Box<Formula>),
    /// `eventually[lo, hi] a`.
    Eventually(Interval, Box<Formula>),
    /// `a until[lo, hi] b`.
    Until(Interval, Box<Formula>, Box<Formula>),
}

/// Why a formula text was refused: the message, and where (1-based line and column).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct SyntaxError {
    /// What was wrong and what is allowed, with the text and a caret under the column.
    pub message: String,
    /// Line of the error in the formula text (1-based).
    pub line: usize,
    /// Column of the error (1-based).
    pub column: usize,
}

impl SyntaxError {
    fn from_pest(e: PestError<Rule>) -> Self {
        let (line, column) = match e.line_col {
            pest::error::LineColLocation::Pos(p) | pest::error::LineColLocation::Span(p, _) => p,
        };
        let e = e.renamed_rules(|r| rule_name(*r).to_string());
        Self { message: e.to_string(), line, column }
    }

    fn at(pair: &Pair<'_, Rule>, message: String) -> Self {
        Self::from_pest(PestError::new_from_span(ErrorVariant::CustomError { message }, pair.as_span()))
    }
}

/// Readable names of the grammar's rules, for "expected ..." messages.
fn rule_name(r: Rule) -> &'static str {
    match r {
        Rule::signal => "a signal name",
        Rule::number => "a number",
        Rule::cmp_op => "a comparison (<, <=, >, >=)",
        Rule::interval => "an interval [lo, hi]",
        Rule::implies_op => "->",
        Rule::or_op => "or",
        Rule::and_op => "and",
        Rule::until_op => "until",
        Rule::not_op => "not",
        Rule::always_op => "always",
        Rule::eventually_op => "eventually",
        Rule::bool_lit => "true or false",
        Rule::inf => "inf",
        Rule::EOI => "the end of the formula",
        Rule::formula | Rule::disjunction | Rule::conjunction | Rule::until_expr | Rule::unary => "a formula",
        Rule::primary | Rule::comparison => "a comparison or a parenthesised formula",
        _ => "a formula",
    }
}

/// Parse a formula.
pub fn parse(text: &str) -> Result<Formula, SyntaxError> {
    if text.chars().count() > MAX_FORMULA_CHARS {
        return Err(SyntaxError {
            message: format!(
                "formula of {} characters is not allowed: at most {MAX_FORMULA_CHARS}",
                text.chars().count()
            ),
            line: 1,
            column: 1,
        });
    }
    let ops = operator_count(text);
    if ops > MAX_OPERATORS {
        return Err(SyntaxError {
            message: format!("formula with {ops} operators and parentheses is not allowed: at most {MAX_OPERATORS}"),
            line: 1,
            column: 1,
        });
    }
    let mut pairs = StlParser::parse(Rule::spec, text).map_err(SyntaxError::from_pest)?;
    let spec = pairs.next().ok_or_else(|| SyntaxError { message: "empty formula".into(), line: 1, column: 1 })?;
    let f =
        spec.into_inner().next().ok_or_else(|| SyntaxError { message: "empty formula".into(), line: 1, column: 1 })?;
    build(f)
}

/// Operators and opening parentheses in `text` (an upper bound on the
/// nesting the parser recurses through).
fn operator_count(text: &str) -> usize {
    let words = text
        .split(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
        .filter(|w| {
            matches!(*w, "implies" | "or" | "and" | "until" | "U" | "not" | "always" | "G" | "eventually" | "F")
        })
        .count();
    let symbols = text.matches("->").count()
        + text.matches("||").count()
        + text.matches("&&").count()
        + text.chars().filter(|&c| c == '!' || c == '(').count();
    words + symbols
}

fn children<'a>(p: Pair<'a, Rule>) -> Vec<Pair<'a, Rule>> {
    p.into_inner().collect()
}

fn build(p: Pair<'_, Rule>) -> Result<Formula, SyntaxError> {
    match p.as_rule() {
        Rule::formula => {
            let mut c = children(p);
            let lhs = build(c.remove(0))?;
            if c.len() == 2 {
                let rhs = build(c.remove(1))?;
                return Ok(Formula::Implies(Box::new(lhs), Box::new(rhs)));
            }
            Ok(lhs)
        }
        Rule::disjunction | Rule::conjunction => {
            let or = p.as_rule() == Rule::disjunction;
            let mut acc: Option<Formula> = None;
            for c in p.into_inner().filter(|c| !matches!(c.as_rule(), Rule::or_op | Rule::and_op)) {
                let f = build(c)?;
                acc = Some(match acc {
                    None => f,
                    Some(a) if or => Formula::Or(Box::new(a), Box::new(f)),
                    Some(a) => Formula::And(Box::new(a), Box::new(f)),
                });
            }
            acc.ok_or_else(|| SyntaxError { message: "empty formula".into(), line: 1, column: 1 })
        }
        Rule::until_expr => {
            let whole = p.clone();
            let mut c = children(p);
            let lhs = build(c.remove(0))?;
            if c.is_empty() {
                return Ok(lhs);
            }
            // until_op, optional interval, rhs
            let interval = if c.len() == 3 { interval(c.remove(1))? } else { Interval::ALL };
            let rhs = c.pop().ok_or_else(|| SyntaxError::at(&whole, "until needs a formula on its right".into()))?;
            let rhs = build(rhs)?;
            Ok(Formula::Until(interval, Box::new(lhs), Box::new(rhs)))
        }
        Rule::unary => {
            let mut c = children(p);
            let head = c.remove(0);
            match head.as_rule() {
                Rule::not_op => Ok(Formula::Not(Box::new(build(c.remove(0))?))),
                Rule::always_op | Rule::eventually_op => {
                    let i = if c.len() == 2 { interval(c.remove(0))? } else { Interval::ALL };
                    let f = Box::new(build(c.remove(0))?);
                    Ok(if head.as_rule() == Rule::always_op {
                        Formula::Always(i, f)
                    } else {
                        Formula::Eventually(i, f)
                    })
                }
                _ => build(head),
            }
        }
        Rule::primary => {
            let whole = p.clone();
            let inner = p.into_inner().next().ok_or_else(|| SyntaxError::at(&whole, "expected a formula".into()))?;
            build(inner)
        }
        Rule::bool_lit => Ok(Formula::Const(p.as_str() == "true")),
        Rule::comparison => {
            let c = children(p);
            let (sig, op, num, flipped) =
                if c[0].as_rule() == Rule::signal { (&c[0], &c[1], &c[2], false) } else { (&c[2], &c[1], &c[0], true) };
            let signal = Signal::parse(sig.as_str()).ok_or_else(|| {
                SyntaxError::at(sig, format!("unknown signal {:?}; allowed: {}", sig.as_str(), Signal::ALL_NAMES))
            })?;
            let value = number(num)?;
            let mut op = match op.as_str() {
                "<" => Cmp::Lt,
                "<=" => Cmp::Le,
                ">" => Cmp::Gt,
                _ => Cmp::Ge,
            };
            if flipped {
                // `c < x` is `x > c`.
                op = match op {
                    Cmp::Lt => Cmp::Gt,
                    Cmp::Le => Cmp::Ge,
                    Cmp::Gt => Cmp::Lt,
                    Cmp::Ge => Cmp::Le,
                };
            }
            Ok(Formula::Cmp { signal, op, value })
        }
        _ => Err(SyntaxError::at(&p, "unexpected text".into())),
    }
}

fn number(p: &Pair<'_, Rule>) -> Result<f64, SyntaxError> {
    match p.as_str().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(SyntaxError::at(p, format!("number {} is not allowed: a finite number", p.as_str()))),
    }
}

fn interval(p: Pair<'_, Rule>) -> Result<Interval, SyntaxError> {
    let whole = p.clone();
    let c = children(p);
    let lo = number(&c[0])?;
    let hi = if c[1].as_rule() == Rule::inf { f64::INFINITY } else { number(&c[1])? };
    if !(0.0..=MAX_INTERVAL_S).contains(&lo) || !(hi >= lo && (hi.is_infinite() || hi <= MAX_INTERVAL_S)) {
        return Err(SyntaxError::at(
            &whole,
            format!("interval [{lo}, {hi}] is not allowed: need 0 <= lo <= hi <= {MAX_INTERVAL_S:e} s, or hi = inf"),
        ));
    }
    Ok(Interval { lo, hi })
}

impl fmt::Display for Interval {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.hi.is_infinite() { write!(f, "[{}, inf]", self.lo) } else { write!(f, "[{}, {}]", self.lo, self.hi) }
    }
}

impl fmt::Display for Formula {
    /// The formula in the text syntax, fully parenthesised (parses back to itself).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Formula::Const(b) => write!(f, "{b}"),
            Formula::Cmp { signal, op, value } => {
                let op = match op {
                    Cmp::Lt => "<",
                    Cmp::Le => "<=",
                    Cmp::Gt => ">",
                    Cmp::Ge => ">=",
                };
                write!(f, "{} {op} {value:?}", signal.name())
            }
            Formula::Not(a) => write!(f, "not ({a})"),
            Formula::And(a, b) => write!(f, "({a}) and ({b})"),
            Formula::Or(a, b) => write!(f, "({a}) or ({b})"),
            Formula::Implies(a, b) => write!(f, "({a}) -> ({b})"),
            Formula::Always(i, a) => write!(f, "always{i} ({a})"),
            Formula::Eventually(i, a) => write!(f, "eventually{i} ({a})"),
            Formula::Until(i, a, b) => write!(f, "({a}) until{i} ({b})"),
        }
    }
}

impl Formula {
    /// Every signal the formula reads, sorted, without repeats.
    pub fn signals(&self) -> Vec<Signal> {
        let mut v = Vec::new();
        self.collect(&mut v);
        v.sort();
        v.dedup();
        v
    }

    fn collect(&self, v: &mut Vec<Signal>) {
        match self {
            Formula::Const(_) => {}
            Formula::Cmp { signal, .. } => v.push(*signal),
            Formula::Not(a) | Formula::Always(_, a) | Formula::Eventually(_, a) => a.collect(v),
            Formula::And(a, b) | Formula::Or(a, b) | Formula::Implies(a, b) | Formula::Until(_, a, b) => {
                a.collect(v);
                b.collect(v);
            }
        }
    }
}
