//! Formulas are compiled once; the compiled form must give exmex's value bit for bit, for every
//! operator and function a scenario may use, and must actually be used.

use proptest::prelude::*;
use shoal_core::disturbance::DisturbanceModel;
use shoal_core::lane::{F64x4, Vec5Of};
use shoal_core::Vec5;
use shoal_sim::expr::{Formula, FormulaAxis, FormulaDisturbance, DISTURBANCE_VARS};

const UNARY_FUNCTIONS: [&str; 27] = [
    "abs", "signum", "sgn", "sin", "cos", "tan", "asin", "acos", "atan", "sinh", "cosh", "tanh",
    "asinh", "acosh", "atanh", "floor", "round", "ceil", "trunc", "fract", "exp", "sqrt", "cbrt",
    "ln", "log2", "log10", "log",
];

const INFIX: [&str; 8] = ["+", "-", "*", "/", "^", " atan2 ", " min ", " max "];

const CONSTANTS: [&str; 7] = ["pi", "PI", "π", "E", "TAU", "τ", "e"];

fn leaf() -> impl Strategy<Value = String> {
    prop_oneof![
        prop::sample::select(DISTURBANCE_VARS.to_vec()).prop_map(str::to_string),
        prop::sample::select(CONSTANTS.to_vec()).prop_map(str::to_string),
        prop::sample::select(vec![
            "0", "1", "2", "0.5", "3.25", "0.001", "250", "7", "10"
        ])
        .prop_map(str::to_string),
        (0.0f64..100.0).prop_map(|x| format!("{x}")),
    ]
}

fn formula() -> impl Strategy<Value = String> {
    leaf().prop_recursive(6, 40, 2, |inner| {
        prop_oneof![
            (
                prop::sample::select(UNARY_FUNCTIONS.to_vec()),
                inner.clone()
            )
                .prop_map(|(f, x)| format!("{f}({x})")),
            // without parentheses: exmex's priorities and associativity decide
            (
                inner.clone(),
                prop::sample::select(INFIX.to_vec()),
                inner.clone()
            )
                .prop_map(|(a, op, b)| format!("{a}{op}{b}")),
            (
                inner.clone(),
                prop::sample::select(INFIX.to_vec()),
                inner.clone()
            )
                .prop_map(|(a, op, b)| format!("({a}){op}({b})")),
            inner.clone().prop_map(|x| format!("-{x}")),
            inner.clone().prop_map(|x| format!("-({x})")),
            inner.prop_map(|x| format!("+({x})")),
        ]
    })
}

fn value() -> impl Strategy<Value = f64> {
    prop_oneof![
        -3.0f64..3.0,
        -1e3f64..1e3,
        prop::sample::select(vec![0.0, -0.0, 1.0, -1.0, 0.5, f64::INFINITY, f64::NAN]),
    ]
}

/// The same number bit for bit (−0 and +0 told apart), or both NaN. A NaN's sign and payload
/// are not part of the value: IEEE 754 leaves them unspecified, and the compiler may swap the
/// operands of `+` and `·` (on x86 the result carries the first operand's NaN), so exmex's own
/// NaN sign depends on how it was compiled.
fn same_bits(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 3000, ..ProptestConfig::default() })]

    #[test]
    fn the_compiled_formula_equals_exmex_bit_for_bit(
        text in formula(),
        points in prop::collection::vec(prop::collection::vec(value(), 6), 4),
    ) {
        // a generated text exmex refuses is refused by both; one it parses must compile
        let Ok(f) = Formula::parse(&text, &DISTURBANCE_VARS) else {
            return Ok(());
        };
        prop_assert!(f.is_compiled(), "not compiled: {text}");
        for values in &points {
            let (compiled, exmex) = (f.eval(values), f.eval_exmex(values));
            prop_assert!(
                same_bits(compiled, exmex),
                "{text} at {values:?}: compiled {compiled:?} ({:#x}), exmex {exmex:?} ({:#x})",
                compiled.to_bits(),
                exmex.to_bits()
            );
        }
    }
}

#[test]
fn most_generated_formulas_parse_so_the_property_is_not_vacuous() {
    use proptest::strategy::ValueTree;
    use proptest::test_runner::TestRunner;
    let mut runner = TestRunner::deterministic();
    let strategy = formula();
    let total = 2000;
    let mut parsed = 0;
    for _ in 0..total {
        let text = strategy.new_tree(&mut runner).unwrap().current();
        if let Ok(f) = Formula::parse(&text, &DISTURBANCE_VARS) {
            assert!(f.is_compiled(), "{text}");
            parsed += 1;
        } else if std::env::var_os("SHOW").is_some() {
            eprintln!("REFUSED {text}");
        }
    }
    assert!(parsed * 10 >= total * 9, "only {parsed} of {total} parse");
}

#[test]
fn priorities_associativity_and_folding_follow_exmex() {
    // each is compared with exmex and with the value exmex is documented to give
    for (text, expected) in [
        ("2^3^2", None),
        ("-2^2", None),
        ("2*-3", Some(-6.0)),
        ("8/4/2", Some(1.0)),
        ("10-4-3", Some(3.0)),
        ("1+2*3^2", Some(19.0)),
        ("--sin(0)", Some(0.0)),
        ("sgn(0)", Some(0.0)),
        ("sgn(-0.2)*3", Some(-3.0)),
        ("2 min 3", Some(2.0)),
        ("2*3*t", Some(6.0)),
        ("t*2*3", Some(6.0)),
        ("sqrt(4)*cos(0)+t", Some(3.0)),
    ] {
        let f = Formula::parse(text, &["t"]).unwrap();
        assert!(f.is_compiled(), "{text}");
        let (compiled, exmex) = (f.eval(&[1.0]), f.eval_exmex(&[1.0]));
        assert!(same_bits(compiled, exmex), "{text}: {compiled} vs {exmex}");
        if let Some(v) = expected {
            assert_eq!(compiled, v, "{text}");
        }
    }
}

#[test]
fn shipped_formulas_run_compiled() {
    // the leader paths' derivatives are exmex's unparsed texts: they compile too
    for text in [
        "280*sin(pi*t/560) - 7*sqrt(3)",
        "30*cos(t/50)",
        "5 - 0.1*t",
        "0.6*t + 21",
    ] {
        let axis = FormulaAxis::new(text).unwrap();
        let (v, a) = axis.derivative_texts();
        for t in [v, a] {
            assert!(Formula::parse(t, &["t"]).unwrap().is_compiled(), "{t}");
        }
    }
    let f = Formula::parse(
        "0.5*sgn(u) + 1.8*cos(t/60) + 2.1*sin(t/70)",
        &DISTURBANCE_VARS,
    )
    .unwrap();
    assert!(f.is_compiled());
}

#[test]
fn a_tree_deeper_than_the_bound_runs_on_exmex_and_one_at_the_bound_compiles() {
    // each shape with k operations puts a `t` k levels below the root; the compiler takes trees
    // of depth 64 and leaves deeper ones to exmex, which must give the same value either way
    type TextOf = fn(usize) -> String;
    let shapes: [(&str, TextOf); 3] = [
        ("calls", |k| {
            format!("{}t{}", "sin(".repeat(k), ")".repeat(k))
        }),
        ("left sums", |k| format!("t{}", "+t".repeat(k))),
        ("right sums", |k| {
            format!("{}t{}", "t+(".repeat(k), ")".repeat(k))
        }),
    ];
    for (shape, text_of) in shapes {
        for (k, compiled) in [(1, true), (63, true), (64, true), (65, false), (80, false)] {
            let text = text_of(k);
            let f = Formula::parse(&text, &["t"]).unwrap();
            assert_eq!(f.is_compiled(), compiled, "{k} {shape}");
            for t in [0.3, -1.7, 2.0] {
                assert!(
                    same_bits(f.eval(&[t]), f.eval_exmex(&[t])),
                    "{k} {shape} at {t}"
                );
            }
        }
    }
}

/// A disturbance channel of terms ± term ± …, some of t alone: the split a lane set's shared
/// model evaluates its time terms once a step from, the other terms over the lanes.
fn channel() -> impl Strategy<Value = String> {
    let term = prop_oneof![
        formula(),
        // a term of t alone, split off as the time part
        (
            0.1f64..3.0,
            prop::sample::select(UNARY_FUNCTIONS.to_vec()),
            prop::sample::select(vec!["60", "70", "7", "1"]),
        )
            .prop_map(|(a, f, p)| format!("{a}*{f}(t/{p})")),
    ];
    prop::collection::vec((prop::sample::select(vec![" + ", " - "]), term), 1..4).prop_map(
        |terms| {
            terms
                .into_iter()
                .enumerate()
                .map(|(i, (sign, t))| if i == 0 { t } else { format!("{sign}{t}") })
                .collect::<String>()
        },
    )
}

/// Lane i of a 5-vector of lanes.
fn lane_of(v: &Vec5Of<F64x4>, i: usize) -> Vec5 {
    Vec5::from_fn(|r, _| v[r].0[i])
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1500, ..ProptestConfig::default() })]

    #[test]
    fn a_formula_disturbance_over_four_lanes_is_each_lanes_own_bit_for_bit(
        channels in prop::collection::vec(channel(), 5),
        t in value(),
        nus in prop::collection::vec(prop::collection::vec(value(), 5), 4),
    ) {
        let texts: [&str; 5] = std::array::from_fn(|i| channels[i].as_str());
        let Ok(d) = FormulaDisturbance::new(texts) else {
            return Ok(());
        };
        let nu = Vec5Of::from_fn(|r, _| F64x4(std::array::from_fn(|i| nus[i][r])));
        let time_part = d.time_part(t);
        let lanes = d.force_in_lanes(time_part.as_ref(), t, &nu);
        for i in 0..4 {
            let nu_i = lane_of(&nu, i);
            let alone = match &time_part {
                Some(tp) => d.force_with_time_part(tp, t, &nu_i),
                None => d.force(t, &nu_i),
            };
            let lane = lane_of(&lanes, i);
            for c in 0..5 {
                prop_assert!(
                    same_bits(lane[c], alone[c]),
                    "{texts:?} channel {c}, lane {i}, t = {t}, ν = {nu_i:?}: lanes {:?}, alone {:?} (in lanes: {})",
                    lane[c],
                    alone[c],
                    d.evaluates_in_lanes()
                );
            }
        }
    }
}

#[test]
fn most_generated_disturbances_evaluate_in_lanes_so_the_property_is_not_vacuous() {
    use proptest::strategy::ValueTree;
    use proptest::test_runner::TestRunner;
    let mut runner = TestRunner::deterministic();
    let strategy = prop::collection::vec(channel(), 5);
    let (total, mut parsed, mut in_lanes) = (400, 0, 0);
    for _ in 0..total {
        let channels = strategy.new_tree(&mut runner).unwrap().current();
        let texts: [&str; 5] = std::array::from_fn(|i| channels[i].as_str());
        if let Ok(d) = FormulaDisturbance::new(texts) {
            parsed += 1;
            in_lanes += usize::from(d.evaluates_in_lanes());
        }
    }
    // the split is refused for the whole model where one channel's terms summed differ from
    // it at a sample point (an infinity, a cancellation): those are evaluated lane by lane.
    // (67 of these 400 sets split; the paper disturbance written as formulas always does)
    assert!(parsed * 2 >= total, "only {parsed} of {total} parse");
    assert!(
        in_lanes * 10 >= parsed,
        "only {in_lanes} of {parsed} in lanes ({total} drawn)"
    );
}

#[test]
fn the_paper_disturbance_as_formulas_evaluates_in_lanes() {
    let d = FormulaDisturbance::new([
        "0.5*sgn(u) + 0.6*cos(t/60) + 0.7*sin(t/70)",
        "0.3*sgn(v) + 0.2*cos(t/60) + 0.3*sin(t/70)",
        "0.2*sgn(w) + 0.6*cos(t/60) + 0.8*sin(t/70)",
        "0.6*sgn(q) + 0.5*cos(t/60) + 0.5*sin(t/70)",
        "0.4*sgn(r) + 0.5*cos(t/60) + 0.2*sin(t/70)",
    ])
    .unwrap();
    assert!(d.evaluates_in_lanes());
    // and is then the built-in model's value, lane by lane
    let paper = shoal_core::disturbance::Disturbance::paper();
    let t = 123.4;
    let nu = Vec5Of::from_fn(|r, _| F64x4([0.3, -0.2, 0.0, -0.0].map(|x| x * (r as f64 + 1.0))));
    let lanes = d.force_in_lanes(d.time_part(t).as_ref(), t, &nu);
    for i in 0..4 {
        let want = paper.force(t, &lane_of(&nu, i));
        let got = lane_of(&lanes, i);
        assert!((got - want).norm() < 1e-12, "lane {i}: {got:?} vs {want:?}");
    }
}
