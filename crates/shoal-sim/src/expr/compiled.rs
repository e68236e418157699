//! A formula compiled once into closures, bit for bit as exmex evaluates it.
//!
//! exmex evaluates a parsed formula by walking its nodes and operator priorities on every call.
//! The compiled form is what that walk does, written down once. exmex parses the same text over
//! a *symbolic* number type ([`Sym`]) whose operators record which operator was applied to what
//! instead of computing; evaluating the symbolic formula returns the very tree of operations
//! exmex performs on `f64`, in its order: its priorities, its associativity, its compositions of
//! unary operators and its folding of constants included, without a second parser to keep in
//! step with exmex's. Each operation of that tree becomes a closure on the same `f64` function
//! exmex calls (the operator list's own function pointers; `+ − · / ^`, `sgn`, `abs`, `sqrt` and
//! the unary `−` written out as the list defines them, so that they inline), monomorphised for
//! where its operands come from (a number, a caller's value, one of those four unary operators
//! of a caller's value, or another closure): `0.5*sgn(u)` is one call computing
//! `0.5 * sgn(v[1])`, not a closure for `sgn(u)` called by one for the product. Sub-trees of
//! numbers are folded with the same functions. The result is exmex's value bit for bit
//! (a NaN is a NaN; its sign is not part of the value, see the tests).
//!
//! A formula that cannot be compiled (an operator list longer than [`MAX_OPERATORS`], a tree
//! deeper than [`MAX_DEPTH`]) is evaluated by exmex, as before.

use std::fmt;
use std::rc::Rc;
use std::str::FromStr;
use std::sync::Arc;

use exmex::prelude::*;
use exmex::{BinOp, MakeOperators, Operator};

use shoal_core::lane::Lane;

use super::ShoalOps;

/// The longest operator list whose operators can be traced.
pub(super) const MAX_OPERATORS: usize = 64;

/// A formula traced through exmex: the operations it performs, its variables already the
/// positions in the caller's values.
#[derive(Clone, Debug)]
pub(super) struct Traced(Sym);

impl Traced {
    /// `text` as exmex parses it with [`ShoalOps`]; `slots[k]` is where exmex's k-th variable
    /// (alphabetical order) is found in the values the compiled form will be given. `None` if
    /// the text does not parse or its operators cannot be traced.
    pub(super) fn new(text: &str, slots: &[usize]) -> Option<Traced> {
        if ShoalOps::make().len() > MAX_OPERATORS {
            return None;
        }
        let symbolic = FlatEx::<Sym, SymOps>::parse(text).ok()?;
        if symbolic.var_names().len() != slots.len() {
            return None;
        }
        let vars: Vec<Sym> = slots.iter().map(|&s| Sym(Rc::new(Node::Var(s)))).collect();
        symbolic.eval(&vars).ok().map(Traced)
    }

    /// `Σ ±term` from 0, in order: `((0 ± t₁) ± t₂) ± …`, as a sum folded over its terms
    /// computes it.
    pub(super) fn signed_sum(terms: Vec<(bool, Traced)>) -> Option<Traced> {
        let ops = ShoalOps::make();
        let index = |repr: &str| ops.iter().position(|o| o.repr() == repr && o.has_bin());
        let (plus, minus) = (index("+")?, index("-")?);
        let zero = Sym(Rc::new(Node::Const(0.0)));
        let sum = terms.into_iter().fold(zero, |sum, (negated, term)| {
            let op = if negated { minus } else { plus };
            Sym(Rc::new(Node::Binary(op, sum, term.0)))
        });
        Some(Traced(sum))
    }
}

/// The deepest formula tree compiled (deeper ones, which nobody writes, stay with exmex).
const MAX_DEPTH: usize = 64;

/// A compiled formula: closures calling closures, one per operation of the traced tree, each
/// monomorphised for its operator and for where its operands come from (a number, one of the
/// caller's values, `sgn`, `abs`, `sqrt` or `−` of one, or another closure), so that
/// `0.5*sgn(u)` is one call doing `0.5 * sgn(v[1])`.
/// Over `f64` (one follower) or `F64x4` (the four followers of a lane set, each lane the
/// `f64` evaluation of that lane's values bit for bit: every operation is the `f64` one of each
/// lane, numbers are folded in `f64` and then put in every lane).
#[derive(Clone)]
pub(super) struct Compiled<T: Value = f64> {
    eval: Eval<T>,
}

impl<T: Value> fmt::Debug for Compiled<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("Compiled")
    }
}

type Eval<T> = Arc<dyn Fn(&[T]) -> T + Send + Sync>;

/// The numbers a compiled formula evaluates over: `f64`, or four of them in lanes.
pub(super) trait Value: Lane + 'static {}

impl<T: Lane + 'static> Value for T {}

/// A compiled sub-tree: a number (folded in `f64`) or a caller's value (read in place by the
/// operation that uses it), one of the unary operators written out applied to a caller's
/// value (computed in place by the operation that uses it: `0.5*sgn(u)` is one call), or a
/// closure.
#[derive(Clone)]
enum Part<T> {
    Const(f64),
    Var(usize),
    OfVar(Inline, usize),
    Call(Eval<T>),
}

/// The unary operators exmex's list defines as expressions, written out.
#[derive(Clone, Copy)]
enum Inline {
    Neg,
    Sgn,
    Abs,
    Sqrt,
}

impl Inline {
    #[inline(always)]
    fn apply<T: Lane>(self, x: T) -> T {
        match self {
            Inline::Neg => -x,
            Inline::Sgn => x.sgn(),
            Inline::Abs => x.abs(),
            Inline::Sqrt => x.sqrt(),
        }
    }
}

impl Compiled {
    /// Compiles `text` (see [`Traced::new`]).
    pub(super) fn compile(text: &str, slots: &[usize]) -> Option<Compiled> {
        Compiled::new(&Traced::new(text, slots)?)
    }
}

impl<T: Value> Compiled<T> {
    /// The compiled form of a traced formula; `None` if it names an operator the `f64` list
    /// lacks or is deeper than [`MAX_DEPTH`].
    pub(super) fn new(traced: &Traced) -> Option<Compiled<T>> {
        let f64_ops = ShoalOps::make();
        let eval: Eval<T> = match compile::<T>(&traced.0, &f64_ops, 0)? {
            Part::Const(c) => {
                let c = T::splat(c);
                Arc::new(move |_: &[T]| c)
            }
            Part::Var(slot) => Arc::new(move |v: &[T]| v[slot]),
            Part::OfVar(u, slot) => Arc::new(move |v: &[T]| u.apply(v[slot])),
            Part::Call(f) => f,
        };
        Some(Compiled { eval })
    }

    /// The formula's value, `values[slot]` standing for each variable.
    #[inline]
    pub(super) fn eval(&self, values: &[T]) -> T {
        (self.eval)(values)
    }
}

/// The compiled sub-tree `node`; sub-trees of numbers are folded with the same `f64`
/// functions. `None` if the tree names an operator the `f64` list lacks or is too deep.
fn compile<T: Value>(node: &Sym, f64_ops: &[Operator<'_, f64>], depth: usize) -> Option<Part<T>> {
    if depth > MAX_DEPTH {
        return None;
    }
    Some(match &*node.0 {
        Node::Const(c) => Part::Const(*c),
        Node::Var(slot) => Part::Var(*slot),
        Node::Unary(k, arg) => {
            let op = f64_ops.get(*k)?;
            let f = op.unary().ok()?;
            let arg = compile(arg, f64_ops, depth + 1)?;
            // exmex's own functions for these, written out so that they inline (and, in
            // lanes, are one operation over the four)
            let inline = match op.repr() {
                "-" => Some(Inline::Neg),
                "sgn" => Some(Inline::Sgn),
                "abs" => Some(Inline::Abs),
                "sqrt" => Some(Inline::Sqrt),
                _ => None,
            };
            match (inline, arg) {
                (Some(u), Part::Var(s)) => Part::OfVar(u, s),
                (Some(u), arg) => unary(|x: f64| u.apply(x), move |x: T| u.apply(x), arg),
                (None, arg) => unary(f, move |x: T| x.map_lanes(f), arg),
            }
        }
        Node::Binary(k, a, b) => {
            let op = f64_ops.get(*k)?;
            let f = op.bin().ok()?.apply;
            let a = compile(a, f64_ops, depth + 1)?;
            let b = compile(b, f64_ops, depth + 1)?;
            // exmex's float list defines these as these very expressions
            match op.repr() {
                "+" => binary(|x: f64, y: f64| x + y, |x: T, y: T| x + y, a, b),
                "-" => binary(|x: f64, y: f64| x - y, |x: T, y: T| x - y, a, b),
                "*" => binary(|x: f64, y: f64| x * y, |x: T, y: T| x * y, a, b),
                "/" => binary(|x: f64, y: f64| x / y, |x: T, y: T| x / y, a, b),
                "^" => binary(f64::powf, |x: T, y: T| x.zip_lanes(y, f64::powf), a, b),
                _ => binary(f, move |x: T, y: T| x.zip_lanes(y, f), a, b),
            }
        }
    })
}

/// `f(arg)` (`fold` of a number, `f` of the others: the same function, of `f64` and of `T`),
/// folded if `arg` is a number.
fn unary<T, G, F>(fold: G, f: F, arg: Part<T>) -> Part<T>
where
    T: Value,
    G: Fn(f64) -> f64,
    F: Fn(T) -> T + Copy + Send + Sync + 'static,
{
    match arg {
        Part::Const(c) => Part::Const(fold(c)),
        Part::Var(s) => Part::Call(Arc::new(move |v: &[T]| f(v[s]))),
        Part::OfVar(u, s) => Part::Call(Arc::new(move |v: &[T]| f(u.apply(v[s])))),
        Part::Call(g) => Part::Call(Arc::new(move |v: &[T]| f(g(v)))),
    }
}

/// `f(a, b)` (`fold` of two numbers, `f` otherwise), folded if both are numbers; `a` is
/// evaluated before `b`, as exmex does.
fn binary<T, G, F>(fold: G, f: F, a: Part<T>, b: Part<T>) -> Part<T>
where
    T: Value,
    G: Fn(f64, f64) -> f64,
    F: Fn(T, T) -> T + Copy + Send + Sync + 'static,
{
    use Part::{Call, Const, OfVar, Var};
    let call = |e: Eval<T>| Call(e);
    match (a, b) {
        (Const(x), OfVar(u, s)) => {
            let x = T::splat(x);
            call(Arc::new(move |v: &[T]| f(x, u.apply(v[s]))))
        }
        (OfVar(u, s), Const(y)) => {
            let y = T::splat(y);
            call(Arc::new(move |v: &[T]| f(u.apply(v[s]), y)))
        }
        (Var(r), OfVar(u, s)) => call(Arc::new(move |v: &[T]| f(v[r], u.apply(v[s])))),
        (OfVar(u, s), Var(r)) => call(Arc::new(move |v: &[T]| f(u.apply(v[s]), v[r]))),
        (OfVar(u, s), OfVar(w, r)) => {
            call(Arc::new(move |v: &[T]| f(u.apply(v[s]), w.apply(v[r]))))
        }
        (OfVar(u, s), Call(g)) => call(Arc::new(move |v: &[T]| {
            let x = u.apply(v[s]);
            f(x, g(v))
        })),
        (Call(g), OfVar(u, s)) => call(Arc::new(move |v: &[T]| f(g(v), u.apply(v[s])))),
        (Const(x), Const(y)) => Const(fold(x, y)),
        (Const(x), Var(s)) => {
            let x = T::splat(x);
            call(Arc::new(move |v: &[T]| f(x, v[s])))
        }
        (Var(s), Const(y)) => {
            let y = T::splat(y);
            call(Arc::new(move |v: &[T]| f(v[s], y)))
        }
        (Var(s), Var(r)) => call(Arc::new(move |v: &[T]| f(v[s], v[r]))),
        (Const(x), Call(g)) => {
            let x = T::splat(x);
            call(Arc::new(move |v: &[T]| f(x, g(v))))
        }
        (Call(g), Const(y)) => {
            let y = T::splat(y);
            call(Arc::new(move |v: &[T]| f(g(v), y)))
        }
        (Var(s), Call(g)) => call(Arc::new(move |v: &[T]| f(v[s], g(v)))),
        (Call(g), Var(s)) => call(Arc::new(move |v: &[T]| f(g(v), v[s]))),
        (Call(g), Call(h)) => call(Arc::new(move |v: &[T]| {
            let x = g(v);
            f(x, h(v))
        })),
    }
}

/// A symbolic number: the tree of operations that produced it.
#[derive(Clone, Debug)]
struct Sym(Rc<Node>);

#[derive(Debug)]
enum Node {
    Const(f64),
    /// The caller's value at this position.
    Var(usize),
    /// Operator `k` of the list, applied as a unary function.
    Unary(usize, Sym),
    /// Operator `k` of the list, applied as a binary operator.
    Binary(usize, Sym, Sym),
}

impl Default for Sym {
    /// exmex moves values out of its buffer with `mem::take`; the placeholder is never read.
    fn default() -> Self {
        Sym(Rc::new(Node::Const(0.0)))
    }
}

impl FromStr for Sym {
    type Err = std::num::ParseFloatError;

    /// A literal reads as exmex reads it for `f64`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        f64::from_str(s).map(|c| Sym(Rc::new(Node::Const(c))))
    }
}

fn record_unary<const K: usize>(a: Sym) -> Sym {
    Sym(Rc::new(Node::Unary(K, a)))
}

fn record_binary<const K: usize>(a: Sym, b: Sym) -> Sym {
    Sym(Rc::new(Node::Binary(K, a, b)))
}

/// `[f::<0>, f::<1>, …]`: one function per operator index, since exmex's operators are plain
/// function pointers and cannot carry the index themselves.
macro_rules! indexed {
    ($f:ident, $t:ty; $($k:literal)*) => {
        [$($f::<$k> as $t),*]
    };
}

const UNARY: [fn(Sym) -> Sym; MAX_OPERATORS] = indexed!(record_unary, fn(Sym) -> Sym;
    0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20 21 22 23 24 25 26 27 28 29 30 31
    32 33 34 35 36 37 38 39 40 41 42 43 44 45 46 47 48 49 50 51 52 53 54 55 56 57 58 59 60 61 62 63);

const BINARY: [fn(Sym, Sym) -> Sym; MAX_OPERATORS] = indexed!(record_binary, fn(Sym, Sym) -> Sym;
    0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20 21 22 23 24 25 26 27 28 29 30 31
    32 33 34 35 36 37 38 39 40 41 42 43 44 45 46 47 48 49 50 51 52 53 54 55 56 57 58 59 60 61 62 63);

/// [`ShoalOps`] over [`Sym`]: the same names, priorities and kinds, each recording its index.
#[derive(Clone, Debug)]
struct SymOps;

impl MakeOperators<Sym> for SymOps {
    fn make<'a>() -> Vec<Operator<'a, Sym>> {
        ShoalOps::make()
            .into_iter()
            .take(MAX_OPERATORS)
            .enumerate()
            .map(|(k, op)| {
                let repr = op.repr();
                if let Some(c) = op.constant() {
                    return Operator::make_constant(repr, Sym(Rc::new(Node::Const(c))));
                }
                let bin = op.bin().ok().map(|b| BinOp {
                    apply: BINARY[k],
                    prio: b.prio,
                    is_commutative: b.is_commutative,
                });
                match (bin, op.has_unary()) {
                    (Some(b), true) => Operator::make_bin_unary(repr, b, UNARY[k]),
                    (Some(b), false) => Operator::make_bin(repr, b),
                    (None, _) => Operator::make_unary(repr, UNARY[k]),
                }
            })
            .collect()
    }
}
