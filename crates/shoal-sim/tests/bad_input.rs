//! One test per class of bad input: the error names the culprit and where it is written — the
//! line and column of the offending value or key, computed here from the edited text.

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

/// "line L, column C" of `value` inside the replacement `to` of [`error_of`]`(from, to)`, in the
/// edited text (1-based, columns in characters).
fn at(from: &str, to: &str, value: &str) -> String {
    let start = PAPER_TOML.find(from).expect("the edit applies");
    let offset = start + to.find(value).expect("the value is in the replacement");
    let edited = PAPER_TOML.replacen(from, to, 1);
    let before = &edited[..offset];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().unwrap().chars().count() + 1;
    format!("line {line}, column {column}")
}

/// The error of [`error_of`]`(from, to)`, which must name `needles` and the place of `value`.
fn assert_located(from: &str, to: &str, value: &str, needles: &[&str]) {
    let msg = error_of(from, to);
    assert_mentions(&msg, needles);
    assert_mentions(&msg, &[&at(from, to, value)]);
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
    assert_located("eps_d = 8.0", "eps_dd = 8.0", "eps_dd", &["eps_dd"]);
    // in a table read by its `model` tag, the TOML reader places an unknown key at the table
    let (from, to) = ("[disturbance]\nmodel", "[disturbance]\nmodle = 1\nmodel");
    assert_located(from, to, "[disturbance]", &["modle"]);
}

#[test]
fn wrong_type() {
    assert_located("dt = 0.001", "dt = \"fast\"", "\"fast\"", &["dt"]);
    let (from, to) = (
        "eta0 = [1.0, 0.5, -8.5, 0.0, 0.0]",
        "eta0 = [1.0, 0.5, -8.5]",
    );
    assert_located(from, to, "[1.0", &["eta0"]);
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
    let (from, to) = ("name = \"F4\"", "name = \"F2\"");
    assert_located(from, to, "\"F2\"", &["duplicate name \"F2\""]);
    let (from, to) = ("name = \"L9\"", "name = \"L8\"");
    assert_located(from, to, "\"L8\"", &["duplicate name \"L8\""]);
}

#[test]
fn edge_naming_an_unknown_vehicle() {
    let (from, to) = ("\"F4 <- F3, L8\"", "\"F4 <- F3, L88\"");
    assert_located(
        from,
        to,
        "\"F4",
        &["graph.edges[3]", "unknown vehicle \"L88\""],
    );
    let (from, to) = ("\"F4 <- F3, L8\"", "\"F44 <- F3, L8\"");
    assert_located(from, to, "\"F44", &["unknown vehicle \"F44\""]);
}

#[test]
fn self_loop() {
    let (from, to) = ("\"F4 <- F3, L8\"", "\"F4 <- F3, F4, L8\"");
    assert_located(from, to, "\"F4", &["self-loop on F4"]);
}

#[test]
fn duplicate_edge_or_bad_weight() {
    let (from, to) = ("\"F4 <- F3, L8\"", "\"F4 <- F3, L8, F3*2\"");
    assert_located(
        from,
        to,
        "\"F4",
        &["graph.edges[3]", "duplicate edge F4 <- F3"],
    );
    let (from, to) = ("\"F4 <- F3, L8\"", "\"F4 <- F3*0, L8\"");
    assert_located(from, to, "\"F4", &["graph.edges[3]", "weight 0"]);
    let (from, to) = ("\"F4 <- F3, L8\"", "\"F4 <- F3*inf, L8\"");
    assert_located(from, to, "\"F4", &["graph.edges[3]", "positive and finite"]);
}

#[test]
fn edge_into_a_leader() {
    let (from, to) = ("\"F4 <- F3, L8\",", "\"F4 <- F3, L8\",\n  \"L7 <- F1\",");
    assert_located(from, to, "\"L7", &["L7 is a leader", "graph.edges[4]"]);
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
    assert_located("dt = 0.001", "dt = -0.001", "-0.001", &["simulation.dt"]);
    assert_located(
        "horizon = 550.0",
        "horizon = 0.0",
        "0.0",
        &["simulation.horizon"],
    );
    assert_located(
        "record_every = 0.1",
        "record_every = 0.00015",
        "0.00015",
        &["simulation.record_every", "multiple of dt"],
    );
}

#[test]
fn non_positive_gains() {
    assert_located(
        "beta2 = 2.0",
        "beta2 = 0.0",
        "0.0",
        &["controller.beta2", "> 0"],
    );
    assert_located(
        "h1 = 5.0",
        "h1 = [5.0, 5.0, -1.0, 5.0, 5.0]",
        "-1.0",
        &["controller.h1[2]"],
    );
    assert_located(
        "tau_max = 300.0",
        "tau_max = -300.0",
        "-300.0",
        &["controller.tau_max"],
    );
    assert_located(
        "delta1 = 5.0",
        "delta1 = -5.0",
        "-5.0",
        &["controller.delta1"],
    );
}

#[test]
fn expression_that_does_not_parse_or_uses_an_unknown_variable() {
    let from = "x = { offset = 21.0, rate = 0.6 }";
    let to = "x = \"0.6*t + (21\"";
    assert_located(from, to, "\"0.6", &["leaders[L8].x", "cannot parse"]);
    let to = "x = \"0.6*s + 21\"";
    assert_located(
        from,
        to,
        "\"0.6",
        &["leaders[L8].x", "unknown variable \"s\""],
    );
    let (from, to) = (
        "model = \"paper\"",
        "model = \"formula\"\nu = \"sin(t) + x\"",
    );
    assert_located(
        from,
        to,
        "\"sin",
        &["disturbance.u", "unknown variable \"x\""],
    );
}

#[test]
fn nan_or_infinite_numbers() {
    assert_located(
        "delta1 = 5.0",
        "delta1 = nan",
        "nan",
        &["controller.delta1", "finite"],
    );
    assert_located(
        "eta0 = [-5.0, -2.0, 0.5, 0.0, 0.0]",
        "eta0 = [-5.0, inf, 0.5, 0.0, 0.0]",
        "inf",
        &["followers[F1].eta0[1]", "finite"],
    );
    assert_located(
        "x = { rate = 0.6 }",
        "x = { rate = -inf }",
        "-inf",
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
    for (from, to, value, field) in [
        (
            "after = 20.0",
            "after = nan",
            "nan",
            "claims.observer.after",
        ),
        (
            "bound = 0.02",
            "bound = -inf",
            "-inf",
            "claims.observer.bound",
        ),
    ] {
        assert_located(observer, &observer.replace(from, to), value, &[field]);
    }
    for (from, to, value, field) in [
        (
            "containment_bound = 0.01",
            "containment_bound = inf",
            "inf",
            "claims.containment_bound",
        ),
        (
            "estimation_after = 6.0",
            "estimation_after = nan",
            "nan",
            "claims.estimation_after",
        ),
        (
            "ec0_tolerance = 1e-4",
            "ec0_tolerance = nan",
            "nan",
            "claims.ec0_tolerance",
        ),
        (
            "settle_tolerance = 0.02",
            "settle_tolerance = inf",
            "inf",
            "claims.settle_tolerance",
        ),
        // a fault of the list as a whole ("strictly increasing"): the place of the list
        (
            "saturation_windows = [0.0, 5.0, 20.0]",
            "saturation_windows = [0.0, nan, 20.0]",
            "[0.0",
            "claims.saturation_windows",
        ),
    ] {
        assert_located(from, to, value, &[field]);
    }
    // a share outside [0, 1] is no share
    let to = "saturation_share_reference = [0.45, 1.5, 0.0]";
    assert_located(
        reference,
        to,
        "1.5",
        &["claims.saturation_share_reference[1]", "at most 1"],
    );
}

#[test]
fn initial_pitch_at_or_beyond_90_degrees() {
    let from = "eta0 = [1.0, 0.5, -8.5, 0.0, 0.0]";
    let to = "eta0 = [1.0, 0.5, -8.5, 1.5707963267948966, 0.0]";
    assert_located(from, to, "1.57", &["followers[F3].eta0", "90°"]);
    let to = "eta0 = [1.0, 0.5, -8.5, -2.0, 0.0]";
    assert_located(from, to, "-2.0", &["followers[F3].eta0"]);
}

#[test]
fn unknown_vehicle_model_and_preset() {
    assert_located(
        "vehicle = \"auv\"",
        "vehicle = \"sub\"",
        "\"sub\"",
        &["followers[F1].vehicle", "unknown vehicle \"sub\""],
    );
    assert_located(
        "preset = \"paper_fit\"",
        "preset = \"torpedo\"",
        "\"torpedo\"",
        &["torpedo"],
    );
    assert_located(
        "preset = \"paper_fit\"",
        "preset = \"paper_fit\"\nmunk_sign = 0.5",
        "0.5",
        &["vehicles.auv.munk_sign"],
    );
}

#[test]
fn vertical_leader_is_rejected_before_the_run() {
    let msg = error_of(
        "x = { rate = 0.6 }\ny = { amplitude = 280.0, period = 1120.0 }",
        "x = 0\ny = 0",
    );
    // a property of the whole path, not of one value: named, without a place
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
