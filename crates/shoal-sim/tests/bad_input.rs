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
