//! Key expressions: `shoal/<fleet>/<topic>/<name>` with the topics `leader`, `estimate`,
//! `telemetry`, `report`, `measurement` and `command`.

/// What a key carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Topic {
    /// A leader's φ, φ̇.
    Leader,
    /// A follower's x̂1, x̂2.
    Estimate,
    /// A follower's telemetry row.
    Telemetry,
    /// A process's end-of-run link statistics.
    Report,
    /// A vehicle's measured state, for an agent with an external plant.
    Measurement,
    /// An agent's τ for its vehicle.
    Command,
}

impl Topic {
    fn segment(self) -> &'static str {
        match self {
            Topic::Leader => "leader",
            Topic::Estimate => "estimate",
            Topic::Telemetry => "telemetry",
            Topic::Report => "report",
            Topic::Measurement => "measurement",
            Topic::Command => "command",
        }
    }
}

/// Errors in names used in keys.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{what} {name:?} cannot be used in a key expression: only letters, digits, '-' and '_'")]
pub struct BadName {
    /// "fleet" or "vehicle".
    pub what: &'static str,
    /// The name.
    pub name: String,
}

/// Checks that `name` can be a segment of a key expression; `what` names it in the error.
pub fn check(what: &'static str, name: &str) -> Result<(), BadName> {
    let ok = !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
    if ok {
        Ok(())
    } else {
        Err(BadName {
            what,
            name: name.to_string(),
        })
    }
}

/// The key of `vehicle`'s `topic` in `fleet`.
pub fn key(fleet: &str, topic: Topic, vehicle: &str) -> Result<String, BadName> {
    check("fleet", fleet)?;
    check("vehicle", vehicle)?;
    Ok(expr(fleet, topic, vehicle))
}

/// The key expression `shoal/<fleet>/<topic>/<tail>`, where `tail` may also be a wildcard
/// (`*`, `**`): for QoS and access-control patterns. Nothing is checked here; [`key`] checks
/// the names of a concrete key.
pub fn expr(fleet: &str, topic: Topic, tail: &str) -> String {
    format!("shoal/{fleet}/{}/{tail}", topic.segment())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_follow_the_scheme_and_reject_wildcards() {
        assert_eq!(
            key("paper", Topic::Estimate, "F3").unwrap(),
            "shoal/paper/estimate/F3"
        );
        assert_eq!(
            key("a-b", Topic::Leader, "L_6").unwrap(),
            "shoal/a-b/leader/L_6"
        );
        for bad in ["", "F*", "F/3", "F 3", "**", "F$"] {
            assert!(key("paper", Topic::Telemetry, bad).is_err(), "{bad:?}");
        }
        assert!(key("pa/per", Topic::Leader, "L6").is_err());
    }
}
