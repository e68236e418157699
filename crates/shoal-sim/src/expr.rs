//! Formulas in scenario files (leader paths `x = "0.6*t"`, disturbance channels), parsed with
//! `exmex`. Leader paths are differentiated *symbolically* (exmex's partial derivatives), never by
//! finite differences.
//!
//! Operators: `+ - * / ^`, `sin cos tan asin acos atan sinh cosh tanh exp ln log sqrt abs …`,
//! `sgn` (with sgn(0) = 0, as the paper needs; exmex's own `signum` has signum(0) = 1), and the
//! constants `pi`, `PI`, `π`, `TAU`, `E`.

use exmex::prelude::*;
use exmex::{FloatOpsFactory, MakeOperators, Operator};
use shoal_core::disturbance::each_lane;
use shoal_core::lane::{F64x4, Lane, Vec5Of};
use shoal_core::sign::sgn;

mod compiled;
use compiled::Compiled;

/// exmex's float operators plus `sgn` and `pi`.
#[derive(Clone, Debug)]
pub struct ShoalOps;

impl MakeOperators<f64> for ShoalOps {
    fn make<'a>() -> Vec<Operator<'a, f64>> {
        let mut ops = FloatOpsFactory::<f64>::make();
        ops.push(Operator::make_unary("sgn", sgn));
        ops.push(Operator::make_constant("pi", std::f64::consts::PI));
        ops
    }
}

type Ex = FlatEx<f64, ShoalOps>;

/// Why a formula was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FormulaError {
    /// The text is not a formula (exmex's message).
    #[error("cannot parse {text:?}: {message}")]
    Parse {
        /// The formula.
        text: String,
        /// What the parser said.
        message: String,
    },
    /// A variable that is not allowed here.
    #[error("unknown variable {variable:?} in {text:?}; allowed: {}", allowed.join(", "))]
    UnknownVariable {
        /// The variable.
        variable: String,
        /// The formula.
        text: String,
        /// The variables allowed.
        allowed: Vec<String>,
    },
    /// The symbolic derivative failed (exmex's message).
    #[error("cannot differentiate {text:?}: {message}")]
    Derivative {
        /// The formula.
        text: String,
        /// What exmex said.
        message: String,
    },
}

/// A parsed formula over a fixed list of allowed variables.
///
/// It is compiled once when it is parsed, into the operations exmex performs, in exmex's order,
/// on the same functions: it gives exmex's value bit for bit without exmex's walk over nodes and
/// priorities on every call (a formula disturbance used to double the cost of a fleet step). A
/// formula that cannot be compiled (none the scenario syntax allows) is evaluated by exmex.
#[derive(Clone, Debug)]
pub struct Formula {
    text: String,
    expr: Ex,
    /// For each variable of `expr` (exmex's alphabetical order), its index in the allowed list.
    slots: Vec<usize>,
    /// `expr` compiled, reading the allowed list's values directly.
    compiled: Option<compiled::Compiled>,
}

impl Formula {
    /// Parses `text`; every variable must be one of `allowed`. The error says what is wrong.
    pub fn parse(text: &str, allowed: &[&str]) -> Result<Self, FormulaError> {
        let expr = Ex::parse(text).map_err(|e| FormulaError::Parse {
            text: text.to_string(),
            message: e.to_string(),
        })?;
        Self::from_expr(text.to_string(), expr, allowed)
    }

    fn from_expr(text: String, expr: Ex, allowed: &[&str]) -> Result<Self, FormulaError> {
        let mut slots = Vec::new();
        for v in expr.var_names() {
            match allowed.iter().position(|a| a == v) {
                Some(i) => slots.push(i),
                None => {
                    return Err(FormulaError::UnknownVariable {
                        variable: v.to_string(),
                        text,
                        allowed: allowed.iter().map(|a| a.to_string()).collect(),
                    })
                }
            }
        }
        let compiled = compiled::Compiled::compile(&text, &slots);
        Ok(Formula {
            text,
            expr,
            slots,
            compiled,
        })
    }

    /// The source text.
    pub fn text(&self) -> &str {
        &self.text
    }

    /// Evaluates with `values[i]` for `allowed[i]` (at most 8 variables).
    #[inline]
    pub fn eval(&self, values: &[f64]) -> f64 {
        match &self.compiled {
            Some(compiled) => compiled.eval(values),
            None => self.eval_exmex(values),
        }
    }

    /// Whether the formula runs compiled (otherwise exmex evaluates it).
    pub fn is_compiled(&self) -> bool {
        self.compiled.is_some()
    }

    /// Evaluates with exmex itself, which the compiled form reproduces.
    pub fn eval_exmex(&self, values: &[f64]) -> f64 {
        let mut buf = [0.0f64; 8];
        for (k, &slot) in self.slots.iter().enumerate() {
            buf[k] = values[slot];
        }
        self.expr.eval(&buf[..self.slots.len()]).unwrap_or(f64::NAN)
    }

    /// d/d`var`, symbolically; the derivative of a formula without `var` is 0.
    pub fn derivative(&self, var: &str, allowed: &[&str]) -> Result<Formula, FormulaError> {
        let failed = |e: exmex::ExError| FormulaError::Derivative {
            text: self.text.clone(),
            message: e.to_string(),
        };
        match self.expr.var_names().iter().position(|v| v == var) {
            None => Formula::parse("0", allowed),
            Some(idx) => {
                let d = self.expr.clone().partial(idx).map_err(failed)?;
                let text = d.unparse().to_string();
                let text = without_subtracted_zeros(&text).to_string();
                // re-parse so that the variable list is the derivative's own
                let d = Ex::parse(&text).map_err(failed)?;
                Formula::from_expr(text, d, allowed)
            }
        }
    }
}

/// `text` less the `- 0.0` that exmex's derivative of `E - c` leaves at its end (as `(E')-0.0`,
/// where that of `E + c` is `E'`), repeatedly: x − 0 is x bit for bit for every x (−0 − 0 is
/// −0, unlike −0 + 0), so the shorter formula evaluates the same. Leaders offset from one
/// another by constants of either sign then have the same derivative formulas, which is what
/// makes them one formation (their `motion_key`). Only a subtraction at the top level goes:
/// one after an operator (`a*-0.0`) is a negation and stays.
fn without_subtracted_zeros(mut text: &str) -> &str {
    loop {
        let Some(rest) = text.strip_suffix("-0.0") else {
            return text;
        };
        // binary only when what comes before ends an operand
        let operand_end = |c: char| c.is_ascii_alphanumeric() || matches!(c, ')' | '}' | '.');
        if !rest.ends_with(operand_end) {
            return text;
        }
        text = unwrapped(rest);
    }
}

/// `text` without parentheses around the whole of it (`(a)*(b)` has none around the whole).
fn unwrapped(mut text: &str) -> &str {
    while let Some(inner) = text.strip_prefix('(').and_then(|t| t.strip_suffix(')')) {
        // the first `(` must close at the very end
        let mut depth = 0usize;
        let closes_at_end = text.char_indices().all(|(i, c)| {
            match c {
                '(' => depth += 1,
                ')' => depth = depth.saturating_sub(1),
                _ => {}
            }
            depth > 0 || i == text.len() - 1
        });
        if !closes_at_end {
            break;
        }
        text = inner;
    }
    text
}

/// One axis of a leader path as a formula of `t`, with its first and second derivatives
/// derived symbolically.
#[derive(Clone, Debug)]
pub struct FormulaAxis {
    p: Formula,
    v: Formula,
    a: Formula,
}

impl FormulaAxis {
    /// Parses and differentiates `text`, a formula of `t`.
    pub fn new(text: &str) -> Result<Self, FormulaError> {
        let allowed = ["t"];
        let p = Formula::parse(text, &allowed)?;
        let v = p.derivative("t", &allowed)?;
        let a = v.derivative("t", &allowed)?;
        Ok(FormulaAxis { p, v, a })
    }

    /// (value, first derivative, second derivative) at t.
    #[inline]
    pub fn eval(&self, t: f64) -> (f64, f64, f64) {
        let tv = [t];
        (self.p.eval(&tv), self.v.eval(&tv), self.a.eval(&tv))
    }

    /// The value at t alone: `eval(t).0`.
    #[inline]
    pub fn position(&self, t: f64) -> f64 {
        self.p.eval(&[t])
    }

    /// The derivative formulas as text (for `shoal check`).
    pub fn derivative_texts(&self) -> (&str, &str) {
        (self.v.text(), self.a.text())
    }
}

/// The variables a disturbance formula may use, in this order.
pub const DISTURBANCE_VARS: [&str; 6] = ["t", "u", "v", "w", "q", "r"];

/// τ_d given as one formula per body channel in t, u, v, w, q, r.
///
/// Each channel is also split at its top-level `+` and `−` into the terms of t alone and the
/// others, so that a simulator evaluates the time terms once per step for every vehicle sharing
/// the model ([`DisturbanceModel::time_part`], computed ahead with the leaders), not once per
/// vehicle: `0.5*sgn(u) + 1.8*cos(t/60) + 2.1*sin(t/70)` has the time part
/// `1.8*cos(t/60) + 2.1*sin(t/70)`. The split sums the same terms in another order (time part
/// first), so it agrees with the whole formula to rounding; it is used only when it does so at
/// sample points (checked when the model is built), and otherwise every vehicle evaluates the
/// whole formula.
///
/// [`DisturbanceModel::time_part`]: shoal_core::disturbance::DisturbanceModel::time_part
#[derive(Clone, Debug)]
pub struct FormulaDisturbance {
    channels: [Formula; 5],
    /// The channels split into time terms and the rest, when that is faithful.
    split: Option<[SplitChannel; 5]>,
}

/// One channel as ±term ± term …, its terms of t alone apart.
#[derive(Clone, Debug, Default)]
struct SplitChannel {
    /// (negated, term) of the terms that use no variable but t.
    time_terms: Vec<(bool, Formula)>,
    /// The other terms.
    rest_terms: Vec<(bool, Formula)>,
    /// [`signed_sum`] of the time terms, compiled as one formula.
    time_compiled: Option<compiled::Compiled>,
    /// [`signed_sum`] of the other terms, compiled as one formula.
    rest_compiled: Option<compiled::Compiled>,
    /// The same over the four followers of a lane set.
    rest_lanes: Option<compiled::Compiled<F64x4>>,
}

/// Σ ±term from 0, in order, each term evaluated by `eval` (normally [`Formula::eval`]).
fn signed_sum(
    terms: &[(bool, Formula)],
    values: &[f64],
    eval: impl Fn(&Formula, &[f64]) -> f64,
) -> f64 {
    terms.iter().fold(0.0, |sum, (negated, term)| {
        let v = eval(term, values);
        if *negated {
            sum - v
        } else {
            sum + v
        }
    })
}

/// `text` cut at its top-level binary `+` and `−` (outside parentheses, not a unary sign, not
/// the sign of a number's exponent such as `1e-3`): (negated, term text) in order. `None` if
/// a piece is empty (the parser then reports the formula as it is).
fn top_level_terms(text: &str) -> Option<Vec<(bool, &str)>> {
    // a character of a number or a name (`π` included)
    let word = |c: char| c.is_alphanumeric() || c == '_' || c == '.' || !c.is_ascii();
    let mut terms = Vec::new();
    let mut depth = 0i32;
    let mut start = 0;
    let mut negated = false;
    // the last non-blank character before the current one, and where its token started
    let mut prev: Option<char> = None;
    let mut token_start: Option<usize> = None;
    for (i, c) in text.char_indices() {
        match c {
            '(' => depth += 1,
            ')' => depth -= 1,
            '+' | '-' if depth == 0 => {
                let after_operand = prev.is_some_and(|p| p == ')' || word(p));
                let exponent = matches!(prev, Some('e' | 'E'))
                    && token_start
                        .is_some_and(|ts| text[ts..].starts_with(|d: char| d.is_ascii_digit()));
                if after_operand && !exponent {
                    let piece = text[start..i].trim();
                    if piece.is_empty() {
                        return None;
                    }
                    terms.push((negated, piece));
                    negated = c == '-';
                    start = i + c.len_utf8();
                    prev = Some(c);
                    token_start = None;
                    continue;
                }
            }
            _ => {}
        }
        if !c.is_whitespace() {
            if !(word(c) && prev.is_some_and(word)) {
                token_start = word(c).then_some(i);
            }
            prev = Some(c);
        }
    }
    let piece = text[start..].trim();
    if piece.is_empty() {
        return None;
    }
    terms.push((negated, piece));
    Some(terms)
}

impl SplitChannel {
    /// The split of `text`, if each piece parses on its own.
    fn new(text: &str) -> Option<Self> {
        let mut split = SplitChannel::default();
        for (negated, piece) in top_level_terms(text)? {
            let term = Formula::parse(piece, &DISTURBANCE_VARS).ok()?;
            if term.expr.var_names().iter().all(|v| v == "t") {
                split.time_terms.push((negated, term));
            } else {
                split.rest_terms.push((negated, term));
            }
        }
        split.time_compiled = summed_traced(&split.time_terms)
            .as_ref()
            .and_then(Compiled::new);
        let rest = summed_traced(&split.rest_terms);
        split.rest_compiled = rest.as_ref().and_then(Compiled::new);
        split.rest_lanes = rest.as_ref().and_then(Compiled::new);
        Some(split)
    }

    /// [`signed_sum`] of the time terms at `values`.
    #[inline]
    fn time_sum(&self, values: &[f64]) -> f64 {
        match &self.time_compiled {
            Some(compiled) => compiled.eval(values),
            None => signed_sum(&self.time_terms, values, Formula::eval),
        }
    }

    /// [`signed_sum`] of the other terms at `values`.
    #[inline]
    fn rest_sum(&self, values: &[f64]) -> f64 {
        match &self.rest_compiled {
            Some(compiled) => compiled.eval(values),
            None => signed_sum(&self.rest_terms, values, Formula::eval),
        }
    }
}

/// [`signed_sum`] of `terms` traced as one formula, to be compiled: the same operations in the
/// same order.
fn summed_traced(terms: &[(bool, Formula)]) -> Option<compiled::Traced> {
    let traced = terms
        .iter()
        .map(|(negated, f)| Some((*negated, compiled::Traced::new(&f.text, &f.slots)?)))
        .collect::<Option<Vec<_>>>()?;
    compiled::Traced::signed_sum(traced)
}

impl FormulaDisturbance {
    /// From five formulas (τ_d,u … τ_d,r). Errors carry the channel index.
    pub fn new(channels: [&str; 5]) -> Result<Self, (usize, FormulaError)> {
        let parse = |i: usize| Formula::parse(channels[i], &DISTURBANCE_VARS).map_err(|e| (i, e));
        let channels = [parse(0)?, parse(1)?, parse(2)?, parse(3)?, parse(4)?];
        let split = faithful_split(&channels);
        Ok(FormulaDisturbance { channels, split })
    }

    /// Whether the four followers of a lane set sharing this model are evaluated at once
    /// (given the time part, [`DisturbanceModel::force_in_lanes`]): every channel split into its
    /// terms of t alone and the rest, and the rest compiled. Otherwise lane by lane.
    ///
    /// [`DisturbanceModel::force_in_lanes`]: shoal_core::disturbance::DisturbanceModel::force_in_lanes
    pub fn evaluates_in_lanes(&self) -> bool {
        self.lanes_form().is_some()
    }

    /// Each channel's terms other than those of t alone, compiled over lanes.
    fn lanes_form(&self) -> Option<[&Compiled<F64x4>; 5]> {
        let split = self.split.as_ref()?;
        Some([
            split[0].rest_lanes.as_ref()?,
            split[1].rest_lanes.as_ref()?,
            split[2].rest_lanes.as_ref()?,
            split[3].rest_lanes.as_ref()?,
            split[4].rest_lanes.as_ref()?,
        ])
    }
}

/// The split of every channel, if each one splits and agrees with its whole formula to
/// rounding (relative 1e-12) at sample points.
fn faithful_split(channels: &[Formula; 5]) -> Option<[SplitChannel; 5]> {
    let split: [SplitChannel; 5] = channels
        .iter()
        .map(|c| SplitChannel::new(c.text()))
        .collect::<Option<Vec<_>>>()?
        .try_into()
        .ok()?;
    let points = [
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [1.7, 0.3, -0.2, 0.1, -0.05, 0.02],
        [123.4, -1.1, 0.7, -0.4, 0.3, -0.6],
        [987.6, 2.0, -2.0, 1.5, -0.9, 0.8],
    ];
    for values in &points {
        for (whole, s) in channels.iter().zip(&split) {
            let a = whole.eval(values);
            let b = s.time_sum(values) + s.rest_sum(values);
            let agree = (a.is_nan() && b.is_nan()) || (a - b).abs() <= 1e-12 * (1.0 + a.abs());
            if !agree {
                return None;
            }
        }
    }
    Some(split)
}

/// The values of [`DISTURBANCE_VARS`] at (t, ν), in that order.
fn disturbance_values(t: f64, nu: &shoal_core::Vec5) -> [f64; 6] {
    [t, nu[0], nu[1], nu[2], nu[3], nu[4]]
}

impl shoal_core::disturbance::DisturbanceModel for FormulaDisturbance {
    fn force(&self, t: f64, nu: &shoal_core::Vec5) -> shoal_core::Vec5 {
        let vals = disturbance_values(t, nu);
        shoal_core::Vec5::from_fn(|i, _| self.channels[i].eval(&vals))
    }

    fn time_part(&self, t: f64) -> Option<shoal_core::Vec5> {
        let split = self.split.as_ref()?;
        // the time terms read only t: the other slots are never looked at
        let vals = [t, 0.0, 0.0, 0.0, 0.0, 0.0];
        Some(shoal_core::Vec5::from_fn(|i, _| split[i].time_sum(&vals)))
    }

    fn force_with_time_part(
        &self,
        time_part: &shoal_core::Vec5,
        t: f64,
        nu: &shoal_core::Vec5,
    ) -> shoal_core::Vec5 {
        let Some(split) = &self.split else {
            return self.force(t, nu);
        };
        let vals = disturbance_values(t, nu);
        shoal_core::Vec5::from_fn(|i, _| time_part[i] + split[i].rest_sum(&vals))
    }

    /// With the time part given and every channel's other terms compiled, those terms over the
    /// four lanes at once (each lane `force_with_time_part` of its ν, bit for bit);
    /// otherwise lane by lane.
    fn force_in_lanes(
        &self,
        time_part: Option<&shoal_core::Vec5>,
        t: f64,
        nu: &Vec5Of<F64x4>,
    ) -> Vec5Of<F64x4> {
        let Some((time_part, rest)) = time_part.zip(self.lanes_form()) else {
            return each_lane(self, time_part, t, nu);
        };
        let vals = [F64x4::splat(t), nu[0], nu[1], nu[2], nu[3], nu[4]];
        let at = |i: usize| F64x4::splat(time_part[i]) + rest[i].eval(&vals);
        Vec5Of::new(at(0), at(1), at(2), at(3), at(4))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shoal_core::disturbance::{Disturbance, DisturbanceModel};
    use shoal_core::leader::{Path, SinePath};
    use shoal_core::Vec5;

    #[test]
    fn paper_leaders_as_formulas_equal_the_built_in_paths() {
        let axes = [
            FormulaAxis::new("0.6*t + 21").unwrap(),
            FormulaAxis::new("280*sin(pi*t/560) - 7*sqrt(3)").unwrap(),
            FormulaAxis::new("-0.25*t - 31").unwrap(),
        ];
        let builtin = SinePath::paper_leaders()[2];
        for &t in &[0.0, 1.0, 99.5, 280.0, 550.0] {
            let b = builtin.sample(t);
            for (i, ax) in axes.iter().enumerate() {
                let (p, v, a) = ax.eval(t);
                assert!((p - b.p[i]).abs() < 1e-11, "p at {t}");
                assert!((v - b.v[i]).abs() < 1e-13, "v at {t}");
                assert!((a - b.a[i]).abs() < 1e-15, "a at {t}");
            }
        }
    }

    #[test]
    fn derivatives_are_symbolic_and_exact_on_a_helix() {
        let x = FormulaAxis::new("30*cos(t/50)").unwrap();
        let y = FormulaAxis::new("30*sin(t/50)").unwrap();
        let z = FormulaAxis::new("5 - 0.1*t").unwrap();
        let t = 17.0f64;
        assert!((x.eval(t).1 - (-30.0 / 50.0 * (t / 50.0).sin())).abs() < 1e-15);
        assert!((y.eval(t).2 - (-30.0 / 2500.0 * (t / 50.0).sin())).abs() < 1e-15);
        assert_eq!(z.eval(t), (5.0 - 1.7, -0.1, 0.0));
    }

    #[test]
    fn a_subtracted_zero_at_the_top_level_is_dropped_and_nothing_else() {
        for (text, want) in [
            ("(cos({t})-0.0)-0.0", "cos({t})"),
            ("-(sin({t}))-0.0", "-(sin({t}))"),
            ("(a)*(b)-0.0", "(a)*(b)"),
            ("((a)*(b))-0.0", "(a)*(b)"),
            ("2.0-0.0", "2.0"),
            ("a*-0.0", "a*-0.0"),
            ("0.0--(sin({t}))", "0.0--(sin({t}))"),
            ("a-10.0", "a-10.0"),
            ("-0.0", "-0.0"),
            ("(a)", "(a)"),
        ] {
            assert_eq!(without_subtracted_zeros(text), want, "{text}");
        }
    }

    /// The derivatives of a path offset by a constant of either sign are one formula, and it
    /// evaluates as exmex's own derivative (with its `- 0.0`) bit for bit.
    #[test]
    fn offsets_of_either_sign_differentiate_alike_and_as_exmex_does() {
        let allowed = ["t"];
        for base in [
            "50*sin(2*pi*t/600)",
            "sin(t)*2",
            "cos(t)*sin(t)",
            "t^2",
            "0.5*t",
        ] {
            let plus = FormulaAxis::new(&format!("{base} + 3.25")).unwrap();
            let minus = FormulaAxis::new(&format!("{base} - 3.25")).unwrap();
            assert_eq!(plus.derivative_texts(), minus.derivative_texts(), "{base}");
            // exmex's derivatives of the subtracted offset, as it writes them
            let raw = |f: &Formula| {
                let d = match f.expr.var_names().is_empty() {
                    true => "0".to_string(),
                    false => f.expr.clone().partial(0).unwrap().unparse().to_string(),
                };
                Formula::parse(&d, &allowed).unwrap()
            };
            let p = Formula::parse(&format!("{base} - 3.25"), &allowed).unwrap();
            let (v, a) = (raw(&p), raw(&raw(&p)));
            for i in 0..2000 {
                let t = i as f64 * 0.731;
                let (_, dv, da) = minus.eval(t);
                assert_eq!(dv.to_bits(), v.eval(&[t]).to_bits(), "{base}: v at {t}");
                assert_eq!(da.to_bits(), a.eval(&[t]).to_bits(), "{base}: a at {t}");
            }
        }
    }

    #[test]
    fn constants_and_unknown_variables() {
        assert_eq!(FormulaAxis::new("3").unwrap().eval(2.0), (3.0, 0.0, 0.0));
        assert_eq!(FormulaAxis::new("t^2").unwrap().eval(2.0), (4.0, 4.0, 2.0));
        let msg = FormulaAxis::new("sin(s)").unwrap_err().to_string();
        assert!(msg.contains("unknown variable \"s\""), "{msg}");
        let err = FormulaAxis::new("(t").unwrap_err();
        assert!(matches!(err, FormulaError::Parse { .. }), "{err}");
        assert!(err.to_string().contains("cannot parse"), "{err}");
    }

    #[test]
    fn formula_disturbance_reproduces_the_paper_model_with_sgn_of_zero_zero() {
        let f = FormulaDisturbance::new([
            "0.5*sgn(u) + 0.6*cos(t/60) + 0.7*sin(t/70)",
            "0.3*sgn(v) + 0.2*cos(t/60) + 0.3*sin(t/70)",
            "0.2*sgn(w) + 0.6*cos(t/60) + 0.8*sin(t/70)",
            "0.6*sgn(q) + 0.5*cos(t/60) + 0.5*sin(t/70)",
            "0.4*sgn(r) + 0.5*cos(t/60) + 0.2*sin(t/70)",
        ])
        .unwrap();
        let paper = Disturbance::paper();
        for (t, nu) in [
            (0.0, Vec5::zeros()),
            (13.0, Vec5::new(0.2, -0.1, 0.0, 0.3, -0.4)),
            (400.0, Vec5::new(-1.0, 1.0, 2.0, -0.1, 0.0)),
        ] {
            assert!((f.force(t, &nu) - paper.force(t, &nu)).abs().max() < 1e-15);
        }
        let (ch, err) = FormulaDisturbance::new(["0", "0", "x", "0", "0"]).unwrap_err();
        assert_eq!(ch, 2);
        assert!(
            matches!(&err, FormulaError::UnknownVariable { variable, .. } if variable == "x"),
            "{err}"
        );
    }

    #[test]
    fn top_level_terms_cut_only_binary_signs_outside_parentheses() {
        fn cut(s: &str) -> Vec<(bool, &str)> {
            top_level_terms(s).unwrap()
        }
        assert_eq!(
            cut("-0.5*sgn(u) + 1.8*cos(t/60) - 2.1*sin(t/70)"),
            vec![
                (false, "-0.5*sgn(u)"),
                (false, "1.8*cos(t/60)"),
                (true, "2.1*sin(t/70)")
            ]
        );
        // exponents of numbers, unary signs and parentheses are not cut
        assert_eq!(
            cut("1e-3*t - 2.5E+2*u"),
            vec![(false, "1e-3*t"), (true, "2.5E+2*u")]
        );
        assert_eq!(cut("t*-1 + u^-2"), vec![(false, "t*-1"), (false, "u^-2")]);
        assert_eq!(
            cut("sin(t-1) - (u+v)"),
            vec![(false, "sin(t-1)"), (true, "(u+v)")]
        );
        // a name ending in e is not a number's exponent
        assert_eq!(cut("2*E-1"), vec![(false, "2*E"), (true, "1")]);
        assert_eq!(cut("2π-t"), vec![(false, "2π"), (true, "t")]);
        assert_eq!(cut("0"), vec![(false, "0")]);
    }

    #[test]
    fn formula_time_parts_split_off_agree_with_the_whole_formula() {
        let f = FormulaDisturbance::new([
            "0.5*sgn(u) + 1.8*cos(t/60) + 2.1*sin(t/70)",
            "0.3*sgn(v) - 0.6*cos(t/60) + 0.9*sin(t/70)",
            "-0.2*w^2 + 1.8*cos(t/60) - 2.4*sin(t/70) + 0.1",
            "0",
            "0.4*sgn(r)*cos(t)",
        ])
        .unwrap();
        assert!(f.time_part(0.0).is_some());
        let tp = f.time_part(100.0).unwrap();
        // the time part is the terms of t alone; a channel without any has 0
        let expected_u = 1.8 * (100.0f64 / 60.0).cos() + 2.1 * (100.0f64 / 70.0).sin();
        assert!((tp[0] - expected_u).abs() < 1e-15, "{tp}");
        assert_eq!(tp[4], 0.0);
        for (t, nu) in [
            (0.0, Vec5::zeros()),
            (13.0, Vec5::new(0.2, -0.1, 0.0, 0.3, -0.4)),
            (400.0, Vec5::new(-1.0, 1.0, 2.0, -0.1, 0.5)),
        ] {
            let whole = f.force(t, &nu);
            let split = f.force_with_time_part(&f.time_part(t).unwrap(), t, &nu);
            assert!((whole - split).abs().max() < 1e-14, "{whole} {split}");
        }
    }

    #[test]
    fn the_split_channels_compiled_sums_equal_the_terms_summed_bit_for_bit() {
        // what the time part and the rest computed before they were compiled: each term by
        // exmex, summed from 0 in order
        let by_exmex = |terms: &[(bool, Formula)], values: &[f64]| {
            signed_sum(terms, values, Formula::eval_exmex)
        };
        let f = FormulaDisturbance::new([
            "0.5*sgn(u) + 1.8*cos(t/60) + 2.1*sin(t/70)",
            "-0.3*sgn(v) - 0.6*cos(t/60) + 0.9*sin(t/70) - v*abs(v)",
            "-0.2*w^2 + 1.8*cos(t/60) - 2.4*sin(t/70) + 0.1",
            "-q",
            "0.4*sgn(r)*cos(t) - t/3 + 2^(-r) - (u+v)*w",
        ])
        .unwrap();
        let split = f.split.as_ref().unwrap();
        for channel in split {
            assert!(channel.time_compiled.is_some() && channel.rest_compiled.is_some());
        }
        for k in 0..500 {
            let x = k as f64;
            let values = [
                x * 1.37,
                (x * 0.31).sin() * 2.0,
                (x * 0.17).cos() - 0.5,
                if k % 7 == 0 { 0.0 } else { (x * 0.05).sin() },
                -(x * 0.11).cos(),
                if k % 5 == 0 {
                    -0.0
                } else {
                    (x * 0.07).sin() * 0.3
                },
            ];
            for channel in split {
                let compiled = (channel.time_sum(&values), channel.rest_sum(&values));
                let exmex = (
                    by_exmex(&channel.time_terms, &values),
                    by_exmex(&channel.rest_terms, &values),
                );
                assert_eq!(
                    compiled.0.to_bits(),
                    exmex.0.to_bits(),
                    "time part at {values:?}"
                );
                assert_eq!(
                    compiled.1.to_bits(),
                    exmex.1.to_bits(),
                    "rest at {values:?}"
                );
            }
        }
    }

    #[test]
    fn a_split_that_would_change_the_value_is_not_used() {
        // ((10²⁰ cos t + u) − 10²⁰ cos t) loses u to rounding; summing the time terms first
        // would not: the two disagree, so every vehicle evaluates the whole formula
        let big = "100000000000000000000*cos(t)";
        let text = format!("{big} + u - {big}");
        let f = FormulaDisturbance::new([&text, "0", "0", "0", "0"]).unwrap();
        assert_eq!(f.time_part(1.0), None);
        let nu = Vec5::new(0.3, 0.0, 0.0, 0.0, 0.0);
        assert_eq!(
            f.force_with_time_part(&Vec5::zeros(), 1.0, &nu),
            f.force(1.0, &nu)
        );
    }
}
