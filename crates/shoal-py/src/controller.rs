//! One follower's controller for a simulator (or vehicle) shoal does not own, and the virtual
//! leaders' states such a simulator hands to it.
//!
//! The controller is the one `shoal run` steps ([`VehicleSim::control_into`]): the estimator
//! (9), the virtual control (21), the tracking differentiator (24), the disturbance observer
//! (26), the saturated law (34) and the auxiliary system (35). The caller owns the plant and the
//! network: it passes the vehicle's measured η, ν and the messages it has (its in-neighbours'
//! broadcast estimates, the leaders' φ, φ̇) and applies the τ returned.

use numpy::ndarray::Array2;
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLikeDyn};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use shoal_core::controller::Measurement;
use shoal_core::leader::{Leader, LeaderState};
use shoal_core::{Estimate, Vec5};
use shoal_sim::vehicle::{VehicleSim, VehicleStep};

use crate::{follower_index, PyScenario};

/// `obj` as f64 values of shape `shape`, row-major; a ValueError naming `what` otherwise
/// (not an array of numbers, another shape, NaN or infinity).
fn values(obj: &Bound<'_, PyAny>, shape: &[usize], what: &str) -> PyResult<Vec<f64>> {
    let array: PyArrayLikeDyn<'_, f64, AllowTypeChange> = obj
        .extract()
        .map_err(|e| PyValueError::new_err(format!("{what} must be an array of numbers: {e}")))?;
    let view = array.as_array();
    if view.shape() != shape {
        return Err(PyValueError::new_err(format!(
            "{what} must have shape {}, got {}",
            shape_text(shape),
            shape_text(view.shape())
        )));
    }
    let v: Vec<f64> = view.iter().copied().collect();
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{what} holds {} at flat index {i}",
            v[i]
        )));
    }
    Ok(v)
}

/// A shape as Python writes it: (5,), (2, 5).
fn shape_text(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

fn vec5(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec5> {
    Ok(Vec5::from_column_slice(&values(obj, &[5], what)?))
}

/// A (2, 5) array as two 5-vectors (its rows).
fn pair(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<(Vec5, Vec5)> {
    let v = values(obj, &[2, 5], what)?;
    Ok((
        Vec5::from_column_slice(&v[..5]),
        Vec5::from_column_slice(&v[5..]),
    ))
}

/// Two 5-vectors as the rows of a (2, 5) array.
fn rows<'py>(py: Python<'py>, a: &Vec5, b: &Vec5) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((2, 5), |(i, j)| if i == 0 { a[j] } else { b[j] }).into_pyarray(py)
}

/// The names at `indices`, in that order.
fn names_at(names: &[String], indices: &[usize]) -> Vec<String> {
    indices.iter().map(|&i| names[i].clone()).collect()
}

/// Reads a dict of messages by sender name into `slots` (indexed like `names`): every name in
/// `heard` must be there; a name the scenario does not know is an error, one it knows but this
/// vehicle does not hear is ignored (a caller may hand every controller all broadcasts).
#[allow(clippy::too_many_arguments)]
fn read_messages<T>(
    dict: Option<&Bound<'_, PyDict>>,
    names: &[String],
    heard: &[usize],
    kind: &str,
    noun: &str,
    vehicle: &str,
    slots: &mut [T],
    parse: impl Fn(&Bound<'_, PyAny>, &str) -> PyResult<T>,
) -> PyResult<()> {
    if let Some(d) = dict {
        for key in d.keys() {
            let key: String = key.extract().map_err(|_| {
                PyValueError::new_err(format!("{kind}: keys must be {kind} names (str)"))
            })?;
            if !names.contains(&key) {
                return Err(PyValueError::new_err(format!(
                    "{kind}: the scenario has no {noun} named {key:?} (it has {})",
                    names.join(", ")
                )));
            }
        }
    }
    for &j in heard {
        let name = &names[j];
        let item = dict.map(|d| d.get_item(name)).transpose()?.flatten();
        let item = item.ok_or_else(|| {
            PyValueError::new_err(format!(
                "{vehicle} hears {name}, but {kind} has no {name:?}"
            ))
        })?;
        slots[j] = parse(&item, &format!("{kind}[{name:?}]"))?;
    }
    Ok(())
}

/// One follower's controller, for a plant of your own: `step(eta, nu, neighbours, leaders)`
/// returns the saturated τ to apply; `estimate` is what it broadcasts to the followers that
/// hear it. It runs the same code as `shoal run`, step for step.
#[pyclass(module = "shoal._shoal", name = "Controller")]
pub struct PyController {
    sim: VehicleSim,
    dt: f64,
    follower_names: Vec<String>,
    leader_names: Vec<String>,
    leader_slots: Vec<LeaderState>,
    follower_slots: Vec<Estimate>,
    last: Option<VehicleStep>,
}

#[pymethods]
impl PyController {
    /// The controller of follower `vehicle` of `scenario`, in its initial state, as `shoal run`
    /// starts it (the paper's x̂(0) = 0). A scenario whose graph switches (`[graph] phases`) or
    /// depends on range (`[graph] range`) raises ValueError: the controller runs one fixed graph.
    #[new]
    fn new(py: Python<'_>, scenario: &PyScenario, vehicle: &str) -> PyResult<Self> {
        let v = scenario.model(py)?;
        let changing = if v.schedule.is_some() {
            Some(("switches between phases", "give it one fixed `edges` list"))
        } else if v.range.is_some() {
            Some((
                "drops edges out of range",
                "remove `range` to use every edge",
            ))
        } else {
            None
        };
        if let Some((what, fix)) = changing {
            return Err(PyValueError::new_err(format!(
                "scenario {:?}: its graph {what}, and a Controller runs one fixed graph (it \
                 needs every in-neighbour's message at every step); in its [graph], {fix}",
                v.name
            )));
        }
        let k = follower_index(&v, vehicle)?;
        Ok(PyController {
            sim: VehicleSim::new(&v, k),
            dt: v.simulation.dt,
            follower_names: v.follower_names(),
            leader_names: v.leader_names().to_vec(),
            leader_slots: vec![LeaderState::default(); v.leaders.len()],
            follower_slots: vec![Estimate::default(); v.followers.len()],
            last: None,
        })
    }

    /// The follower's name.
    #[getter]
    fn name(&self) -> String {
        self.sim.name().to_string()
    }

    /// The leaders whose φ, φ̇ `step` needs, in graph order.
    #[getter]
    fn leaders_heard(&self) -> Vec<String> {
        names_at(&self.leader_names, self.sim.leader_in())
    }

    /// The followers whose estimates `step` needs, in graph order.
    #[getter]
    fn neighbours_heard(&self) -> Vec<String> {
        names_at(&self.follower_names, self.sim.follower_in())
    }

    /// The estimate this controller broadcasts at the start of its next step: a (2, 5) array,
    /// x̂1 (its estimate of its desired η_d) and x̂2 (of η̇_d).
    #[getter]
    fn estimate<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let e = self.sim.estimate();
        rows(py, &e.xhat1, &e.xhat2)
    }

    /// What the last step computed, or None before the first: `tau` (applied), `tau_cmd` (before
    /// saturation), `saturated` (per channel), `qhat` (the observer's estimate of the composite
    /// disturbance), `xhat1` (the estimate used), `gamma_norm` (‖γ‖ of the auxiliary system).
    #[getter]
    fn last<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(s) = &self.last else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        let arr = |x: &Vec5| PyArray1::from_slice(py, x.as_slice());
        d.set_item("tau", arr(&s.tau_applied))?;
        d.set_item("tau_cmd", arr(&s.tau_cmd))?;
        d.set_item("saturated", s.saturated.to_vec())?;
        d.set_item("qhat", arr(&s.qhat))?;
        d.set_item("xhat1", arr(&s.xhat1))?;
        d.set_item("gamma_norm", s.gamma_norm)?;
        Ok(Some(d))
    }

    /// One step: the vehicle's measured `eta` (earth frame: x, y, z, θ, ψ) and `nu` (body
    /// frame: u, v, w, q, r) at this step's time; `neighbours`, the estimates (each a (2, 5)
    /// array, as `estimate` gives it) of the followers it hears, by name; `leaders`, the states
    /// (each a (2, 5) array: φ and φ̇, as `Leaders.at` gives them) of the leaders it hears, by
    /// name; `dt`, the step (default: the scenario's). Returns τ = sat(τ_s) (body frame) to
    /// apply over the step. Entries for followers or leaders it does not hear are ignored; a
    /// missing one, a name the scenario does not know, a wrong shape, NaN or a pitch at ±90°
    /// raise ValueError and leave the controller as it was.
    #[pyo3(signature = (eta, nu, neighbours=None, leaders=None, dt=None))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        eta: &Bound<'py, PyAny>,
        nu: &Bound<'py, PyAny>,
        neighbours: Option<&Bound<'py, PyDict>>,
        leaders: Option<&Bound<'py, PyDict>>,
        dt: Option<f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let vehicle = self.sim.name().to_string();
        let meas = Measurement {
            eta_earth: vec5(eta, "eta")?,
            nu_body: vec5(nu, "nu")?,
        };
        let dt = dt.unwrap_or(self.dt);
        if !(dt.is_finite() && dt > 0.0) {
            return Err(PyValueError::new_err(format!(
                "dt must be positive and finite, got {dt}"
            )));
        }
        read_messages(
            neighbours,
            &self.follower_names,
            self.sim.follower_in(),
            "neighbours",
            "follower",
            &vehicle,
            &mut self.follower_slots,
            |o, what| pair(o, what).map(|(xhat1, xhat2)| Estimate { xhat1, xhat2 }),
        )?;
        read_messages(
            leaders,
            &self.leader_names,
            self.sim.leader_in(),
            "leaders",
            "leader",
            &vehicle,
            &mut self.leader_slots,
            |o, what| pair(o, what).map(|(phi, phi_dot)| LeaderState { phi, phi_dot }),
        )?;
        let mut out = VehicleStep::default();
        let tau = self
            .sim
            .control_into(
                &meas,
                &self.leader_slots,
                &self.follower_slots,
                dt,
                None,
                &mut out,
            )
            .map_err(|e| PyValueError::new_err(format!("{vehicle}: {e}")))?
            .tau_applied;
        self.last = Some(out);
        Ok(PyArray1::from_slice(py, tau.as_slice()))
    }

    fn __repr__(&self) -> String {
        format!(
            "Controller({:?} hears {})",
            self.sim.name(),
            self.leaders_heard()
                .into_iter()
                .chain(self.neighbours_heard())
                .collect::<Vec<_>>()
                .join(", ")
        )
    }
}

/// The scenario's virtual leaders: `at(t)` gives each leader's state φ, φ̇ at time t, as the
/// leaders of `shoal run` publish it (ψ unwrapped against the previous call, so call it at
/// increasing times).
#[pyclass(module = "shoal._shoal", name = "Leaders")]
pub struct PyLeaders {
    names: Vec<String>,
    leaders: Vec<Leader>,
}

#[pymethods]
impl PyLeaders {
    /// The leaders of `scenario`.
    #[new]
    fn new(py: Python<'_>, scenario: &PyScenario) -> PyResult<Self> {
        let v = scenario.model(py)?;
        Ok(PyLeaders {
            names: v.leader_names().to_vec(),
            leaders: v
                .leaders
                .iter()
                .map(|l| Leader::new(l.path.clone()))
                .collect(),
        })
    }

    /// The leaders' names.
    #[getter]
    fn names(&self) -> Vec<String> {
        self.names.clone()
    }

    /// Every leader's state at time `t` (s), by name: a (2, 5) array, φ = (x, y, z, θ, ψ)
    /// (earth frame) and φ̇.
    fn at<'py>(&mut self, py: Python<'py>, t: f64) -> PyResult<Bound<'py, PyDict>> {
        if !t.is_finite() {
            return Err(PyValueError::new_err(format!("t must be finite, got {t}")));
        }
        let d = PyDict::new(py);
        for (name, leader) in self.names.iter().zip(&mut self.leaders) {
            let s = leader
                .state(t)
                .map_err(|e| PyValueError::new_err(format!("leader {name}: {e}")))?;
            d.set_item(name, rows(py, &s.phi, &s.phi_dot))?;
        }
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!("Leaders({})", self.names.join(", "))
    }
}
