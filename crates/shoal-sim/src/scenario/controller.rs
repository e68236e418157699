//! `[controller]`: Table 3's gains and the variant options, read straight into the core's
//! [`ControllerParams`] (declared once, there).

use super::error::{check_num, Domain, ScenarioError};
use shoal_core::params::ControllerParams;

/// Checks every gain: positive and finite, but b ≥ 0 and `alpha_bound` may be `inf`.
pub fn check(p: &ControllerParams) -> Result<(), ScenarioError> {
    for (name, v) in p.numbers() {
        let domain = if name == "b" {
            Domain::NonNegative
        } else if name.starts_with("alpha_bound") {
            Domain::PositiveOrInfinite
        } else {
            Domain::Positive
        };
        check_num(&format!("controller.{name}"), v, domain)?;
    }
    Ok(())
}
