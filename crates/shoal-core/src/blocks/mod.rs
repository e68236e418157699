//! The blocks of the paper's Fig. 2, one file per equation, each built once from its own gains
//! and stepped in two moves: what it hands on from this step's state (rates, outputs), then
//! `advance` by explicit Euler, so that every block is evaluated from the same step's state.
//!
//! | eq. | block | file |
//! |---|---|---|
//! | (9) | distributed estimator of the desired position | [`estimator`] |
//! | (19)–(22) | virtual control α and the errors e1, e2 | [`virtual_control`] |
//! | (24) | linear tracking differentiator (and the backward-difference ablation) | [`tracking_differentiator`] |
//! | (26) | super-twisting disturbance observer | [`disturbance_observer`] |
//! | (34), (3) | saturated control law, saturation | [`control_law`] |
//! | (35) | anti-windup auxiliary system (as printed, and a bounded form) | [`anti_windup`] |
//!
//! [`crate::controller::Controller`] wires them in the order of Fig. 2.

pub mod anti_windup;
pub mod control_law;
pub mod disturbance_observer;
pub mod estimator;
pub mod tracking_differentiator;
pub mod virtual_control;
