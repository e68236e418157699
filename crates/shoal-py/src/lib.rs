//! # shoal-py — shoal from Python
//!
//! The extension module `shoal._shoal` of the Python package `shoal` (built by maturin, one
//! abi3 wheel for CPython ≥ 3.9): scenarios from the embedded paper, a file or a string, their
//! checks, and runs whose recorded columns come back as NumPy arrays with the metrics and the
//! claims of `summary.json`. The Python layer (`python/shoal/__init__.py`) adds
//! `Run.to_pandas`; the API is documented in docs/python.md.

mod controller;
mod sweep;

use numpy::PyArray1;
use pyo3::exceptions::{PyKeyError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use shoal_sim::metrics::claims_table;
use shoal_sim::recorder::{CsvSink, Recorded, Sink};
use shoal_sim::{Model, ScenarioError as SimScenarioError};
use std::io;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

pyo3::create_exception!(
    shoal,
    ScenarioError,
    PyValueError,
    "A scenario that does not parse or is invalid. `field` names the field at fault (a dotted path such as `controller.delta1`, or None), `line` and `column` its place in the scenario text (1-based, or None); the message is the one the shoal command prints."
);

/// The Python error of a scenario error, located in `text`.
pub(crate) fn scenario_error(
    py: Python<'_>,
    e: SimScenarioError,
    text: &str,
    source: &str,
) -> PyErr {
    let e = e.locate_in(text);
    let place = e.line_column(text);
    let err = ScenarioError::new_err(format!("in scenario {source}: {e}"));
    let value = err.value(py);
    let field = e.field().map(str::to_string);
    // setting attributes on a fresh exception object cannot fail short of memory exhaustion
    let _ = value.setattr("field", field);
    let _ = value.setattr("line", place.map(|p| p.0));
    let _ = value.setattr("column", place.map(|p| p.1));
    err
}

/// A scenario: the fleet, its graph, gains, vehicle model, disturbances and claims.
#[pyclass(module = "shoal._shoal", name = "Scenario")]
#[derive(Clone)]
pub struct PyScenario {
    pub(crate) scenario: shoal_sim::Scenario,
    pub(crate) text: String,
    pub(crate) source: String,
}

impl PyScenario {
    fn parse(py: Python<'_>, text: String, source: String) -> PyResult<Self> {
        let scenario = shoal_sim::Scenario::from_toml(&text)
            .map_err(|e| scenario_error(py, e, &text, &source))?;
        let s = PyScenario {
            scenario,
            text,
            source,
        };
        s.model(py)?;
        Ok(s)
    }

    /// The validated model (ScenarioError, located, when invalid).
    pub(crate) fn model(&self, py: Python<'_>) -> PyResult<Model> {
        self.scenario
            .validate()
            .map_err(|e| scenario_error(py, e, &self.text, &self.source))
    }
}

#[pymethods]
impl PyScenario {
    /// The scenario's name.
    #[getter]
    fn name(&self) -> String {
        self.scenario.name.clone()
    }

    /// The followers' names, in scenario order.
    #[getter]
    fn followers(&self) -> Vec<String> {
        self.scenario
            .followers
            .iter()
            .map(|f| f.name.clone())
            .collect()
    }

    /// The leaders' names, in scenario order.
    #[getter]
    fn leaders(&self) -> Vec<String> {
        self.scenario
            .leaders
            .iter()
            .map(|l| l.name.clone())
            .collect()
    }

    /// The simulated horizon (s).
    #[getter]
    fn horizon(&self) -> f64 {
        self.scenario.simulation.horizon
    }

    /// The step dt (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.scenario.simulation.dt
    }

    /// The scenario as TOML (what `shoal scenario` prints for the paper).
    fn to_toml(&self) -> PyResult<String> {
        self.scenario
            .to_toml()
            .map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// The conditions `shoal check` prints: the theorems' and assumptions' conditions, each a
    /// dict with `source`, `text` and `holds`.
    fn check<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v = self.model(py)?;
        let mu = shoal_sim::check::mu_bound(&v);
        let conditions = shoal_sim::check::conditions(&v, &mu);
        json_to_py(py, &serde_json::to_string(&conditions).map_err(runtime)?)
    }

    /// Follower `name` as the scenario sets it up: `eta0`, `nu0` (its initial state, NumPy
    /// arrays) and the parameters of its `truth` (the plant `shoal run` simulates) and of its
    /// `nominal` model (the one its controller believes in), each a dict of `mass`, `damping`
    /// (the diagonals, arrays), `k_theta` and `munk_sign`.
    fn follower<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyDict>> {
        let v = self.model(py)?;
        let f = &v.followers[follower_index(&v, name)?];
        let arr = |x: &shoal_core::Vec5| PyArray1::from_slice(py, x.as_slice());
        let params = |p: &shoal_core::vehicle::VehicleParams| -> PyResult<Bound<'py, PyDict>> {
            let d = PyDict::new(py);
            d.set_item("mass", arr(&p.mass))?;
            d.set_item("damping", arr(&p.damping))?;
            d.set_item("k_theta", p.k_theta)?;
            d.set_item("munk_sign", p.munk_sign)?;
            Ok(d)
        };
        let d = PyDict::new(py);
        d.set_item("eta0", arr(&f.eta0))?;
        d.set_item("nu0", arr(&f.nu0))?;
        d.set_item("truth", params(&f.truth)?)?;
        d.set_item("nominal", params(&f.nominal)?)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario({:?}: {} followers, {} leaders, {} s)",
            self.scenario.name,
            self.scenario.followers.len(),
            self.scenario.leaders.len(),
            self.scenario.simulation.horizon
        )
    }
}

/// The index of follower `name` of `v`, or a ValueError listing the followers it has.
pub(crate) fn follower_index(v: &Model, name: &str) -> PyResult<usize> {
    v.follower_index(name).ok_or_else(|| {
        PyValueError::new_err(format!(
            "the scenario has no follower named {name:?} (it has {})",
            v.follower_names().join(", ")
        ))
    })
}

pub(crate) fn runtime(e: impl std::fmt::Display) -> PyErr {
    PyRuntimeError::new_err(e.to_string())
}

/// JSON text as Python objects (through the json module: dicts, lists, floats, None for NaN).
pub(crate) fn json_to_py<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

/// The paper's scenario (Section 4: five followers, four leaders, Fig. 3's graph, Tables 1–3).
#[pyfunction]
fn paper(py: Python<'_>) -> PyResult<PyScenario> {
    PyScenario::parse(
        py,
        shoal_sim::PAPER_TOML.to_string(),
        "embedded paper scenario".into(),
    )
}

/// A scenario file (TOML, docs/scenario.md).
#[pyfunction]
fn load(py: Python<'_>, path: PathBuf) -> PyResult<PyScenario> {
    let text = std::fs::read_to_string(&path).map_err(|e| {
        pyo3::exceptions::PyOSError::new_err(format!(
            "cannot read scenario {}: {e}",
            path.display()
        ))
    })?;
    PyScenario::parse(py, text, path.display().to_string())
}

/// A scenario from TOML text.
#[pyfunction]
fn from_toml(py: Python<'_>, text: String) -> PyResult<PyScenario> {
    PyScenario::parse(py, text, "text".into())
}

/// A finished run: the recorded columns of `timeseries.csv`, the metrics and the claims.
#[pyclass(module = "shoal._shoal", name = "Run")]
pub struct PyRun {
    names: Vec<String>,
    columns: Vec<Vec<f64>>,
    summary: String,
    claims: String,
}

#[pymethods]
impl PyRun {
    /// A column by its `timeseries.csv` name (`"F1.x"`, `"L6.psi"`, `"time"`) as a NumPy
    /// array; NaN where a follower's data is missing.
    fn __getitem__<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let k = self
            .names
            .iter()
            .position(|n| n == name)
            .ok_or_else(|| PyKeyError::new_err(format!("no column {name:?}")))?;
        Ok(PyArray1::from_slice(py, &self.columns[k]))
    }

    fn __contains__(&self, name: &str) -> bool {
        self.names.iter().any(|n| n == name)
    }

    /// Recorded rows.
    fn __len__(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }

    /// The recorded times (s).
    #[getter]
    fn time<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.columns.first().map_or(&[][..], |c| c.as_slice()))
    }

    /// The column names, in `timeseries.csv` order.
    #[getter]
    fn columns(&self) -> Vec<String> {
        self.names.clone()
    }

    /// What `summary.json` holds of the run: `metrics`, `claims` and `scenario` (as TOML).
    #[getter]
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(py, &self.summary)
    }

    /// The claims table: one dict per row (`quantity`, `expected`, `measured`, `status`,
    /// `pass`, `note`).
    #[getter]
    fn claims<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(py, &self.claims)
    }

    fn __repr__(&self) -> String {
        format!(
            "Run({} rows × {} columns)",
            self.__len__(),
            self.names.len()
        )
    }
}

/// A sink that fails its next row once `stop` is set (Ctrl-C in Python).
struct Stoppable<'a, S> {
    inner: S,
    stop: &'a AtomicBool,
    steps: u64,
    progress: bool,
    horizon: f64,
}

impl<S: Sink> Sink for Stoppable<'_, S> {
    fn begin(&mut self, followers: &[String], leaders: &[String]) -> io::Result<()> {
        self.inner.begin(followers, leaders)
    }
    fn record(&mut self, step: &Recorded) -> io::Result<()> {
        if self.stop.load(Ordering::SeqCst) {
            return Err(io::Error::new(io::ErrorKind::Interrupted, "interrupted"));
        }
        self.steps += 1;
        if self.progress && self.steps % 100 == 0 {
            eprint!("\rshoal: t = {:.1} of {} s", step.t, self.horizon);
        }
        self.inner.record(step)
    }
    fn finish(&mut self) -> io::Result<()> {
        if self.progress {
            eprintln!("\rshoal: t = {} s, done          ", self.horizon);
        }
        self.inner.finish()
    }
}

/// Runs `work` on a thread of its own with the GIL released, while this (the main) thread runs
/// Python's signal handlers every 20 ms: on Ctrl-C it sets `stop`, which `work` must poll, waits
/// for it to return and raises KeyboardInterrupt.
pub(crate) fn interruptible<T: Send>(
    py: Python<'_>,
    stop: &AtomicBool,
    work: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    let mut interrupt: Option<PyErr> = None;
    let result = py.detach(|| {
        std::thread::scope(|scope| {
            let worker = scope.spawn(work);
            // Python's signal handlers run on the main thread, with the GIL
            while !worker.is_finished() {
                std::thread::sleep(Duration::from_millis(20));
                if let Err(e) = Python::attach(|py| py.check_signals()) {
                    interrupt = Some(e);
                    stop.store(true, Ordering::SeqCst);
                    break;
                }
            }
            worker.join()
        })
    });
    if let Some(e) = interrupt {
        return Err(e);
    }
    result.map_err(|_| runtime("the worker thread panicked"))
}

/// Runs a scenario and returns its recorded columns, metrics and claims — what `shoal run`
/// writes into `timeseries.csv` and `summary.json`, with the same numbers. The GIL is
/// released while it runs; Ctrl-C stops it with KeyboardInterrupt.
#[pyfunction]
#[pyo3(signature = (scenario, horizon=None, record_every=None, progress=false))]
fn run(
    py: Python<'_>,
    scenario: &PyScenario,
    horizon: Option<f64>,
    record_every: Option<f64>,
    progress: bool,
) -> PyResult<PyRun> {
    let mut s = scenario.clone();
    if let Some(h) = horizon {
        s.scenario.simulation.horizon = h;
    }
    if let Some(r) = record_every {
        s.scenario.simulation.record_every = r;
    }
    let v = s.model(py)?;
    let stop = AtomicBool::new(false);
    let columns = v.default_columns();
    let (metrics, csv) = interruptible(py, &stop, || {
        let mut sink = Stoppable {
            inner: CsvSink::with_columns(Vec::new(), &columns).with_senders(v.in_neighbour_names()),
            stop: &stop,
            steps: 0,
            progress,
            horizon: v.simulation.horizon,
        };
        let metrics = shoal_sim::run(&v, &mut sink, &mut |_, _| {});
        (metrics, sink.inner.into_inner())
    })?;
    let metrics = metrics.map_err(runtime)?;
    let rows = claims_table(&v, &metrics);
    let (names, columns) = parse_csv(&csv).map_err(runtime)?;
    let summary = serde_json::json!({
        "metrics": metrics,
        "claims": rows,
        "scenario": s.scenario.to_toml().map_err(runtime)?,
    });
    Ok(PyRun {
        names,
        columns,
        summary: summary.to_string(),
        claims: serde_json::to_string(&rows).map_err(runtime)?,
    })
}

/// CSV text as named columns (an empty cell: NaN).
fn parse_csv(bytes: &[u8]) -> Result<(Vec<String>, Vec<Vec<f64>>), String> {
    let text = std::str::from_utf8(bytes).map_err(|e| e.to_string())?;
    let mut lines = text.lines();
    let names: Vec<String> = lines
        .next()
        .ok_or("no header")?
        .split(',')
        .map(String::from)
        .collect();
    let mut columns = vec![Vec::new(); names.len()];
    for (row, line) in lines.enumerate() {
        let cells: Vec<&str> = line.split(',').collect();
        if cells.len() != names.len() {
            return Err(format!("row {} has {} cells", row + 2, cells.len()));
        }
        for (c, cell) in columns.iter_mut().zip(cells) {
            c.push(if cell.is_empty() {
                f64::NAN
            } else {
                cell.parse()
                    .map_err(|_| format!("row {}: {cell:?}", row + 2))?
            });
        }
    }
    Ok((names, columns))
}

/// The extension module.
#[pymodule]
fn _shoal(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyScenario>()?;
    m.add_class::<PyRun>()?;
    m.add_class::<controller::PyController>()?;
    m.add_class::<controller::PyLeaders>()?;
    m.add_class::<sweep::PySweep>()?;
    m.add("ScenarioError", m.py().get_type::<ScenarioError>())?;
    m.add_function(wrap_pyfunction!(paper, m)?)?;
    m.add_function(wrap_pyfunction!(load, m)?)?;
    m.add_function(wrap_pyfunction!(from_toml, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
