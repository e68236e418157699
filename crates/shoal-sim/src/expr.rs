//! Formulas in scenario files (leader paths `x = "0.6*t"`, disturbance channels), parsed with
//! `exmex`. Leader paths are differentiated *symbolically* (exmex's partial derivatives), never by
//! finite differences.
//!
//! Operators: `+ - * / ^`, `sin cos tan asin acos atan sinh cosh tanh exp ln log sqrt abs …`,
//! `sgn` (with sgn(0) = 0, as the paper needs; exmex's own `signum` has signum(0) = 1), and the
//! constants `pi`, `PI`, `π`, `TAU`, `E`.

use exmex::prelude::*;
use exmex::{FloatOpsFactory, MakeOperators, Operator};
use shoal_core::sign::sgn;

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

/// A parsed formula over a fixed list of allowed variables.
#[derive(Clone, Debug)]
pub struct Formula {
    text: String,
    expr: Ex,
    /// For each variable of `expr` (exmex's alphabetical order), its index in the allowed list.
    slots: Vec<usize>,
}

impl Formula {
    /// Parses `text`; every variable must be one of `allowed`. The error says what is wrong.
    pub fn parse(text: &str, allowed: &[&str]) -> Result<Self, String> {
        let expr = Ex::parse(text).map_err(|e| format!("cannot parse {text:?}: {e}"))?;
        Self::from_expr(text.to_string(), expr, allowed)
    }

    fn from_expr(text: String, expr: Ex, allowed: &[&str]) -> Result<Self, String> {
        let mut slots = Vec::new();
        for v in expr.var_names() {
            match allowed.iter().position(|a| a == v) {
                Some(i) => slots.push(i),
                None => {
                    return Err(format!(
                        "unknown variable {v:?} in {text:?}; allowed: {}",
                        allowed.join(", ")
                    ))
                }
            }
        }
        Ok(Formula { text, expr, slots })
    }

    /// The source text.
    pub fn text(&self) -> &str {
        &self.text
    }

    /// Evaluates with `values[i]` for `allowed[i]` (at most 8 variables).
    #[inline]
    pub fn eval(&self, values: &[f64]) -> f64 {
        let mut buf = [0.0f64; 8];
        for (k, &slot) in self.slots.iter().enumerate() {
            buf[k] = values[slot];
        }
        self.expr.eval(&buf[..self.slots.len()]).unwrap_or(f64::NAN)
    }

    /// d/d`var`, symbolically; the derivative of a formula without `var` is 0.
    pub fn derivative(&self, var: &str, allowed: &[&str]) -> Result<Formula, String> {
        match self.expr.var_names().iter().position(|v| v == var) {
            None => Formula::parse("0", allowed),
            Some(idx) => {
                let d = self
                    .expr
                    .clone()
                    .partial(idx)
                    .map_err(|e| format!("cannot differentiate {:?}: {e}", self.text))?;
                let text = d.unparse().to_string();
                // re-parse so that the variable list is the derivative's own
                let d = Ex::parse(&text)
                    .map_err(|e| format!("cannot differentiate {:?}: {e}", self.text))?;
                Formula::from_expr(text, d, allowed)
            }
        }
    }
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
    pub fn new(text: &str) -> Result<Self, String> {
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

    /// The derivative formulas as text (for `shoal check`).
    pub fn derivative_texts(&self) -> (&str, &str) {
        (self.v.text(), self.a.text())
    }
}

/// The variables a disturbance formula may use, in this order.
pub const DISTURBANCE_VARS: [&str; 6] = ["t", "u", "v", "w", "q", "r"];

/// τ_d given as one formula per body channel in t, u, v, w, q, r.
#[derive(Clone, Debug)]
pub struct FormulaDisturbance {
    channels: [Formula; 5],
}

impl FormulaDisturbance {
    /// From five formulas (τ_d,u … τ_d,r). Errors carry the channel index.
    pub fn new(channels: [&str; 5]) -> Result<Self, (usize, String)> {
        let mut out: Vec<Formula> = Vec::with_capacity(5);
        for (i, c) in channels.iter().enumerate() {
            out.push(Formula::parse(c, &DISTURBANCE_VARS).map_err(|e| (i, e))?);
        }
        let channels: [Formula; 5] = out
            .try_into()
            .map_err(|_| (0, "five channels".to_string()))?;
        Ok(FormulaDisturbance { channels })
    }
}

impl shoal_core::disturbance::DisturbanceModel for FormulaDisturbance {
    fn force(&self, t: f64, nu: &shoal_core::Vec5) -> shoal_core::Vec5 {
        let vals = [t, nu[0], nu[1], nu[2], nu[3], nu[4]];
        shoal_core::Vec5::from_fn(|i, _| self.channels[i].eval(&vals))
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
    fn constants_and_unknown_variables() {
        assert_eq!(FormulaAxis::new("3").unwrap().eval(2.0), (3.0, 0.0, 0.0));
        assert_eq!(FormulaAxis::new("t^2").unwrap().eval(2.0), (4.0, 4.0, 2.0));
        let msg = FormulaAxis::new("sin(s)").unwrap_err();
        assert!(msg.contains("unknown variable \"s\""), "{msg}");
        let msg = FormulaAxis::new("(t").unwrap_err();
        assert!(msg.contains("cannot parse"), "{msg}");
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
        let (ch, msg) = FormulaDisturbance::new(["0", "0", "x", "0", "0"]).unwrap_err();
        assert_eq!(ch, 2);
        assert!(msg.contains("\"x\""), "{msg}");
    }
}
