//! One test per class of bad input: the error names the culprit (and, for values, its line).

use shoal_sim::{Scenario, PAPER_TOML};

/// Validates the paper scenario with `from` replaced by `to` and returns the error message.
fn error_of(from: &str, to: &str) -> String {
    assert!(
        PAPER_TOML.contains(from),
        "test edit {from:?} does not apply"
    );
    let text = PAPER_TOML.replacen(from, to, 1);
    match Scenario::validated_from_toml(&text) {
        Ok(_) => panic!("{from:?} -> {to:?} was accepted"),
        Err(e) => e.to_string(),
    }
}

fn line_of(needle: &str) -> usize {
    PAPER_TOML.lines().position(|l| l.contains(needle)).unwrap() + 1
}

fn assert_mentions(msg: &str, needles: &[&str]) {
    for n in needles {
        assert!(msg.contains(n), "{msg:?} does not mention {n:?}");
    }
}

#[test]
fn unknown_or_misspelt_field() {
    let msg = error_of("eps_d = 8.0", "eps_dd = 8.0");
    assert_mentions(
        &msg,
        &["eps_dd", &format!("line {}", line_of("eps_d = 8.0"))],
    );
    let msg = error_of("[disturbance]\nmodel", "[disturbance]\nmodle = 1\nmodel");
    assert_mentions(&msg, &["modle"]);
}

#[test]
fn wrong_type() {
    let msg = error_of("dt = 0.001", "dt = \"fast\"");
    assert_mentions(&msg, &["dt", &format!("line {}", line_of("dt = 0.001"))]);
    let msg = error_of(
        "eta0 = [1.0, 0.5, -8.5, 0.0, 0.0]",
        "eta0 = [1.0, 0.5, -8.5]",
    );
    assert_mentions(&msg, &["eta0"]);
}

#[test]
fn missing_required_field() {
    let msg = error_of("horizon = 550.0", "");
    assert_mentions(&msg, &["horizon"]);
    let msg = error_of("name = \"F2\"\nvehicle = \"auv\"\n", "name = \"F2\"\n");
    assert_mentions(&msg, &["vehicle"]);
    // a vehicle without a preset must give every parameter
    let msg = error_of("preset = \"paper_fit\"", "mass = [1.0, 1.0, 1.0, 1.0, 1.0]");
    assert_mentions(&msg, &["vehicles.auv.damping", "required"]);
}

#[test]
fn duplicate_name() {
    let msg = error_of("name = \"F4\"", "name = \"F2\"");
    assert_mentions(&msg, &["duplicate name \"F2\""]);
    let msg = error_of("name = \"L9\"", "name = \"L8\"");
    assert_mentions(&msg, &["duplicate name \"L8\""]);
}

#[test]
fn edge_naming_an_unknown_vehicle() {
    let msg = error_of("\"F4 <- F3, L8\"", "\"F4 <- F3, L88\"");
    assert_mentions(&msg, &["graph.edges[3]", "unknown vehicle \"L88\"", "line"]);
    let msg = error_of("\"F4 <- F3, L8\"", "\"F44 <- F3, L8\"");
    assert_mentions(&msg, &["unknown vehicle \"F44\""]);
}

#[test]
fn self_loop() {
    let msg = error_of("\"F4 <- F3, L8\"", "\"F4 <- F3, F4, L8\"");
    assert_mentions(&msg, &["self-loop on F4"]);
}

#[test]
fn edge_into_a_leader() {
    let msg = error_of("\"F4 <- F3, L8\",", "\"F4 <- F3, L8\",\n  \"L7 <- F1\",");
    assert_mentions(&msg, &["L7 is a leader", "graph.edges[4]", "line"]);
}

#[test]
fn follower_unreachable_from_every_leader() {
    // F4 and F5 listening only to each other: a cycle no leader reaches
    let text = PAPER_TOML
        .replace("\"F4 <- F3, L8\"", "\"F4 <- F5\"")
        .replace("\"F5 <- F4, L9\"", "\"F5 <- F4\"");
    let msg = Scenario::validated_from_toml(&text)
        .unwrap_err()
        .to_string();
    assert_mentions(&msg, &["Assumption 1", "F4, F5"]);
}

#[test]
fn non_positive_dt_or_horizon() {
    let dt_line = format!("line {}, column 6", line_of("dt = 0.001"));
    assert_mentions(
        &error_of("dt = 0.001", "dt = 0.0"),
        &["simulation.dt", "> 0", &dt_line],
    );
    assert_mentions(&error_of("dt = 0.001", "dt = -0.001"), &["simulation.dt"]);
    assert_mentions(
        &error_of("horizon = 550.0", "horizon = 0.0"),
        &["simulation.horizon"],
    );
    assert_mentions(
        &error_of("record_every = 0.1", "record_every = 0.00015"),
        &["simulation.record_every", "multiple of dt"],
    );
}

#[test]
fn non_positive_gains() {
    assert_mentions(
        &error_of("beta2 = 2.0", "beta2 = 0.0"),
        &["controller.beta2", "> 0"],
    );
    assert_mentions(
        &error_of("h1 = 5.0", "h1 = [5.0, 5.0, -1.0, 5.0, 5.0]"),
        &["controller.h1[2]"],
    );
    assert_mentions(
        &error_of("tau_max = 300.0", "tau_max = -300.0"),
        &["controller.tau_max"],
    );
    assert_mentions(
        &error_of("delta1 = 5.0", "delta1 = -5.0"),
        &["controller.delta1", "line"],
    );
}

#[test]
fn expression_that_does_not_parse_or_uses_an_unknown_variable() {
    let bad_parse = error_of("x = { offset = 21.0, rate = 0.6 }", "x = \"0.6*t + (21\"");
    assert_mentions(&bad_parse, &["leaders[L8].x", "cannot parse", "line"]);
    let unknown = error_of("x = { offset = 21.0, rate = 0.6 }", "x = \"0.6*s + 21\"");
    assert_mentions(&unknown, &["leaders[L8].x", "unknown variable \"s\""]);
    let dist = error_of(
        "model = \"paper\"",
        "model = \"formula\"\nu = \"sin(t) + x\"",
    );
    assert_mentions(&dist, &["disturbance.u", "unknown variable \"x\""]);
}

#[test]
fn nan_or_infinite_numbers() {
    assert_mentions(
        &error_of("delta1 = 5.0", "delta1 = nan"),
        &["controller.delta1", "finite"],
    );
    assert_mentions(
        &error_of(
            "eta0 = [-5.0, -2.0, 0.5, 0.0, 0.0]",
            "eta0 = [-5.0, inf, 0.5, 0.0, 0.0]",
        ),
        &["followers[F1].eta0[1]", "finite"],
    );
    assert_mentions(
        &error_of("x = { rate = 0.6 }", "x = { rate = -inf }"),
        &["leaders[L6].x.rate", "finite"],
    );
}

#[test]
fn nan_or_infinite_numbers_in_claims() {
    // every number [claims] reads, with the line and column of the value
    let column_of = |line: &str, needle: &str| line.find(needle).unwrap() + 1;
    let ec0 = "ec0 = { F1 = 2.6056, F2 = 5.1739";
    let msg = error_of(ec0, "ec0 = { F1 = nan, F2 = 5.1739");
    let at = format!("line {}, column {}", line_of(ec0), column_of(ec0, "2.6056"));
    assert_mentions(&msg, &["claims.ec0.F1", "finite", &at]);
    let reference = "saturation_share_reference = [0.45, 0.11, 0.0]";
    let msg = error_of(reference, "saturation_share_reference = [0.45, inf, 0.0]");
    let at = format!(
        "line {}, column {}",
        line_of(reference),
        column_of(reference, "0.11")
    );
    assert_mentions(
        &msg,
        &["claims.saturation_share_reference[1]", "finite", &at],
    );
    let observer = "observer = { follower = \"F3\", channel = \"x\", after = 20.0, bound = 0.02 }";
    for (from, to, field) in [
        ("after = 20.0", "after = nan", "claims.observer.after"),
        ("bound = 0.02", "bound = -inf", "claims.observer.bound"),
    ] {
        let msg = error_of(observer, &observer.replace(from, to));
        let at = format!("line {}", line_of(observer));
        assert_mentions(&msg, &[field, &at]);
    }
    for (from, to, field) in [
        (
            "containment_bound = 0.01",
            "containment_bound = inf",
            "claims.containment_bound",
        ),
        (
            "estimation_after = 6.0",
            "estimation_after = nan",
            "claims.estimation_after",
        ),
        (
            "ec0_tolerance = 1e-4",
            "ec0_tolerance = nan",
            "claims.ec0_tolerance",
        ),
        (
            "settle_tolerance = 0.02",
            "settle_tolerance = inf",
            "claims.settle_tolerance",
        ),
        (
            "saturation_windows = [0.0, 5.0, 20.0]",
            "saturation_windows = [0.0, nan, 20.0]",
            "claims.saturation_windows",
        ),
    ] {
        let msg = error_of(from, to);
        assert_mentions(&msg, &[field, &format!("line {}", line_of(from))]);
    }
    // a share outside [0, 1] is no share
    let msg = error_of(reference, "saturation_share_reference = [0.45, 1.5, 0.0]");
    assert_mentions(&msg, &["claims.saturation_share_reference[1]", "at most 1"]);
}

#[test]
fn initial_pitch_at_or_beyond_90_degrees() {
    let msg = error_of(
        "eta0 = [1.0, 0.5, -8.5, 0.0, 0.0]",
        "eta0 = [1.0, 0.5, -8.5, 1.5707963267948966, 0.0]",
    );
    assert_mentions(&msg, &["followers[F3].eta0", "90°", "line"]);
    let msg = error_of(
        "eta0 = [1.0, 0.5, -8.5, 0.0, 0.0]",
        "eta0 = [1.0, 0.5, -8.5, -2.0, 0.0]",
    );
    assert_mentions(&msg, &["followers[F3].eta0"]);
}

#[test]
fn unknown_vehicle_model_and_preset() {
    assert_mentions(
        &error_of("vehicle = \"auv\"", "vehicle = \"sub\""),
        &["followers[F1].vehicle", "unknown vehicle \"sub\""],
    );
    assert_mentions(
        &error_of("preset = \"paper_fit\"", "preset = \"torpedo\""),
        &["torpedo"],
    );
    assert_mentions(
        &error_of(
            "preset = \"paper_fit\"",
            "preset = \"paper_fit\"\nmunk_sign = 0.5",
        ),
        &["vehicles.auv.munk_sign"],
    );
}

#[test]
fn vertical_leader_is_rejected_before_the_run() {
    let msg = error_of(
        "x = { rate = 0.6 }\ny = { amplitude = 280.0, period = 1120.0 }",
        "x = 0\ny = 0",
    );
    assert_mentions(&msg, &["leaders[L6]", "vertical"]);
}

/// The paper scenario with `section` appended; the error of validating it.
fn error_with(section: &str) -> (String, String) {
    let text = format!("{PAPER_TOML}\n{section}\n");
    match Scenario::validated_from_toml(&text) {
        Ok(_) => panic!("accepted:\n{section}"),
        Err(e) => (e.to_string(), text),
    }
}

/// Line (1-based) of the first line of `text` containing `needle` after `from_line`.
fn line_in(text: &str, needle: &str) -> usize {
    let start = text
        .lines()
        .position(|l| l.starts_with("[communication"))
        .unwrap_or(0);
    start
        + text
            .lines()
            .skip(start)
            .position(|l| l.contains(needle))
            .unwrap()
        + 1
}

#[test]
fn bad_communication_values_name_their_field_line_and_column() {
    let cases = [
        (
            "[communication]\ndelay = { latency = -0.5 }",
            "communication.delay.latency",
            "latency = -0.5",
        ),
        (
            "[communication]\nloss = { model = \"bernoulli\", p = 1.5 }",
            "communication.loss.p",
            "p = 1.5",
        ),
        (
            "[communication]\nloss = { model = \"gilbert_elliott\", p_good_to_bad = 0.1, p_bad_to_good = -0.2 }",
            "communication.loss.p_bad_to_good",
            "p_bad_to_good",
        ),
        (
            "[communication]\nsend = { mode = \"tdma\", slot = 0.0 }",
            "communication.send.slot",
            "slot = 0.0",
        ),
        (
            "[communication]\nsend = { mode = \"tdma\", slot = 0.0001 }",
            "communication.send.slot",
            "slot = 0.0001",
        ),
        (
            "[communication]\nmax_age = 0.0005",
            "communication.max_age",
            "max_age = 0.0005",
        ),
        (
            "[communication]\nsend = { mode = \"periodic\", period = 1.0, phases = { F9 = 0.5 } }",
            "communication.send.phases.F9",
            "F9 = 0.5",
        ),
        (
            "[communication]\nsend = { mode = \"tdma\", slot = 1.0, order = [\"F2\", \"F3\", \"F4\", \"L6\", \"L7\", \"L99\"] }",
            "communication.send.order",
            "order = [",
        ),
        (
            "[communication]\nloss = { model = \"range\", sure_range = 500.0, max_range = 100.0 }",
            "communication.loss.max_range",
            "max_range = 100.0",
        ),
        (
            "[communication]\ndelay = { payload_bits = 640 }",
            "communication.delay.bit_rate",
            "payload_bits = 640",
        ),
        (
            "[communication]\n\n[[communication.link]]\nedge = \"F1 <- L9\"\nloss = { model = \"none\" }",
            "communication.link[0].edge",
            "edge = \"F1 <- L9\"",
        ),
    ];
    for (section, field, at) in cases {
        let (msg, text) = error_with(section);
        let line = line_in(&text, at);
        assert_mentions(&msg, &[field, &format!("(line {line}, column")]);
    }
    // the link that does not exist says so
    let (msg, _) = error_with("[communication]\n\n[[communication.link]]\nedge = \"F1 <- L9\"");
    assert_mentions(&msg, &["the graph has no edge F1 <- L9"]);
    // a heard vehicle left out of a TDMA order
    let (msg, _) = error_with(
        "[communication]\nsend = { mode = \"tdma\", slot = 1.0, order = [\"F2\", \"F3\", \"L6\", \"L7\", \"L8\", \"L9\"] }",
    );
    assert_mentions(&msg, &["\"F4\" is heard by a follower but has no slot"]);
}

#[test]
fn bad_graph_phases_name_their_field() {
    let phases = |body: &str| {
        PAPER_TOML.replace(
            "[graph]\nedges = [\n  \"F1 <- F2, L6\",\n  \"F2 <- F3, L6, L9\",\n  \"F3 <- L6, L7, L8, L9\",\n  \"F4 <- F3, L8\",\n  \"F5 <- F4, L9\",\n]",
            &format!("[graph]\n{body}"),
        )
    };
    let ok = phases(
        "dwell = 1.0\n\n[[graph.phases]]\nedges = [\"F1 <- F2, L6\", \"F2 <- F3, L6\", \"F3 <- L6\", \"F4 <- F3\", \"F5 <- F4\"]\n\n[[graph.phases]]\nedges = [\"F3 <- L7\", \"F4 <- L8\", \"F5 <- L9\"]",
    );
    assert_ne!(ok, PAPER_TOML, "the test edit does not apply");
    Scenario::validated_from_toml(&ok).unwrap();
    let cases = [
        (
            phases("[[graph.phases]]\nstart = 0.0\nedges = [\"F1 <- F2, L6\", \"F2 <- F3, L66\"]"),
            "graph.phases[0].edges[1]",
            "unknown vehicle \"L66\"",
        ),
        (
            phases("[[graph.phases]]\nstart = 0.0\nedges = [\"F1 <- L6\", \"F2 <- L6\", \"F3 <- L6\", \"F4 <- L6\", \"F5 <- L6\"]\n\n[[graph.phases]]\nstart = 5.0\nedges = [\"F1 <- L7\"]\n\n[[graph.phases]]\nstart = 2.0\nedges = [\"F1 <- L8\"]"),
            "graph.phases[2].start",
            "in order",
        ),
        (
            phases("[[graph.phases]]\nstart = 1.0\nedges = [\"F1 <- L6\", \"F2 <- L6\", \"F3 <- L6\", \"F4 <- L6\", \"F5 <- L6\"]"),
            "graph.phases[0].start",
            "starts at 0",
        ),
        (
            phases("dwell = 1.0\n\n[[graph.phases]]\nedges = [\"F1 <- L6\", \"F2 <- L6\"]\n\n[[graph.phases]]\nedges = [\"F3 <- L7\", \"F4 <- L8\"]"),
            "graph.phases",
            "no leader ever reaches F5",
        ),
        (
            phases("dwell = 1.0\n\n[[graph.phases]]\nedges = [\"F1 <- L6\", \"F2 <- L6\", \"F3 <- L6\", \"F4 <- L6\", \"F5 <- L6\"]\n\n[[graph.phases]]\nedges = [\"F1 <- L6*2\"]"),
            "graph.phases[1].edges",
            "keeps its weight",
        ),
        (
            phases("range = -5.0\nedges = [\"F1 <- L6\", \"F2 <- L6\", \"F3 <- L6\", \"F4 <- L6\", \"F5 <- L6\"]"),
            "graph.range",
            "> 0",
        ),
    ];
    for (text, field, problem) in cases {
        let msg = match Scenario::validated_from_toml(&text) {
            Ok(_) => panic!("accepted: {field}"),
            Err(e) => e.to_string(),
        };
        assert_mentions(&msg, &[field, problem]);
        if field != "graph.phases" {
            assert_mentions(&msg, &["(line "]);
        }
    }
}
