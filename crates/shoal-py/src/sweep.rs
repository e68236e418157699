//! Monte Carlo sweeps from Python: the scenario's `[sweep]`, run in parallel, as the table
//! `shoal sweep` writes into sweep.csv and the summary of sweep_summary.json.

use numpy::PyArray1;
use pyo3::exceptions::{PyKeyError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyList;
use shoal_sim::sweep::{
    run_seeds, shard_seeds, summarise, validate_spec, Shard, SweepError, SweepRow,
    CSV_COLUMNS as COLUMNS,
};
use std::sync::atomic::{AtomicBool, Ordering};

use crate::{interruptible, json_to_py, runtime, scenario_error, PyScenario};

/// The table of a sweep, one row per seed (sorted by seed), with the columns of sweep.csv.
#[pyclass(module = "shoal._shoal", name = "Sweep")]
pub struct PySweep {
    rows: Vec<SweepRow>,
    summary: String,
}

#[pymethods]
impl PySweep {
    /// A column by its sweep.csv name: numbers as a float array (NaN where sweep.csv has an
    /// empty cell), `seed` as an integer array, `diverged` as a bool array, `failed_vehicle`
    /// and `failure` as a list of str or None.
    fn __getitem__<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
        let f = |get: fn(&SweepRow) -> Option<f64>| {
            let v: Vec<f64> = self
                .rows
                .iter()
                .map(|r| get(r).unwrap_or(f64::NAN))
                .collect();
            PyArray1::from_vec(py, v).into_any()
        };
        let s = |get: fn(&SweepRow) -> Option<String>| -> PyResult<Bound<'py, PyAny>> {
            Ok(PyList::new(py, self.rows.iter().map(get))?.into_any())
        };
        Ok(match name {
            "seed" => PyArray1::from_vec(py, self.rows.iter().map(|r| r.seed).collect()).into_any(),
            "max_initial_offset" => f(|r| Some(r.max_initial_offset)),
            "disturbance_scale" => f(|r| Some(r.disturbance_scale)),
            "mass_scale" => f(|r| Some(r.mass_scale)),
            "loss" => f(|r| r.loss),
            "latency" => f(|r| r.latency),
            "settle_time" => f(|r| r.settle_time),
            "max_ec_after" => f(|r| Some(r.max_ec_after)),
            "saturated_share" => f(|r| Some(r.saturated_share)),
            "diverged" => {
                PyArray1::from_vec(py, self.rows.iter().map(|r| r.diverged).collect()).into_any()
            }
            "failed_vehicle" => s(|r| r.failed_vehicle.clone())?,
            "failed_at" => f(|r| r.failed_at),
            "failure" => s(|r| r.failure.clone())?,
            _ => {
                return Err(PyKeyError::new_err(format!(
                    "no column {name:?} (the columns: {})",
                    COLUMNS.join(", ")
                )))
            }
        })
    }

    fn __contains__(&self, name: &str) -> bool {
        COLUMNS.contains(&name)
    }

    /// Runs (rows).
    fn __len__(&self) -> usize {
        self.rows.len()
    }

    /// The column names, in sweep.csv order.
    #[getter]
    fn columns(&self) -> Vec<&'static str> {
        COLUMNS.to_vec()
    }

    /// What sweep_summary.json holds: the runs, the failures by kind, the quantiles of the
    /// settling time, of max ‖E_c‖ and of the saturated share.
    #[getter]
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(py, &self.summary)
    }

    /// The table as sweep.csv text, byte for byte what `shoal sweep` writes.
    fn to_csv(&self) -> PyResult<String> {
        shoal_sim::sweep::rows_to_csv(&self.rows).map_err(runtime)
    }

    fn __repr__(&self) -> String {
        format!("Sweep({} runs)", self.rows.len())
    }
}

/// Runs the scenario's Monte Carlo `[sweep]` (docs/scenario.md): `runs` and `first_seed`
/// override its own; `threads` runs it on that many threads (default: one per core). The GIL
/// is released while it runs; Ctrl-C raises KeyboardInterrupt.
#[pyfunction]
#[pyo3(signature = (scenario, runs=None, first_seed=None, threads=None, progress=false))]
pub fn sweep(
    py: Python<'_>,
    scenario: &PyScenario,
    runs: Option<u64>,
    first_seed: Option<u64>,
    threads: Option<usize>,
    progress: bool,
) -> PyResult<PySweep> {
    let mut s = scenario.scenario.clone();
    let Some(spec) = s.sweep.as_mut() else {
        return Err(PyValueError::new_err(SweepError::NoSweep.to_string()));
    };
    if let Some(n) = runs {
        spec.runs = n;
    }
    if let Some(k) = first_seed {
        spec.first_seed = k;
    }
    if threads == Some(0) {
        return Err(PyValueError::new_err("threads must be at least 1"));
    }
    if runs == Some(0) {
        return Err(PyValueError::new_err(
            "runs must be at least 1: a sweep of 0 runs measures nothing",
        ));
    }
    let spec = validate_spec(&s).map_err(|e| match e {
        SweepError::Scenario(e) => scenario_error(py, e, &scenario.text, &scenario.source),
        e => PyValueError::new_err(e.to_string()),
    })?;
    let seeds = shard_seeds(&spec, Shard::ALL);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(runtime)?;
    let stop = AtomicBool::new(false);
    let rows = interruptible(py, &stop, || {
        pool.install(|| {
            run_seeds(
                &s,
                &spec,
                &seeds,
                &|| stop.load(Ordering::SeqCst),
                &|n, total| {
                    if progress {
                        eprint!("\rshoal: {n} of {total} runs");
                    }
                },
            )
        })
    })?;
    if progress {
        eprintln!();
    }
    let rows = rows.map_err(|e| PyValueError::new_err(e.to_string()))?;
    let summary = summarise(&s.name, &spec, Shard::ALL, &rows);
    Ok(PySweep {
        summary: serde_json::to_string(&summary).map_err(runtime)?,
        rows,
    })
}
