"""shoal from Python: distributed containment control of AUV fleets.

    import shoal
    run = shoal.run(shoal.paper())          # the paper's scenario, 550 s
    print(sum(c["status"] == "pass" for c in run.claims), "claims pass")
    ec = run["F1.ec_norm"]                   # NumPy arrays, as in timeseries.csv
    df = run.to_pandas()                     # with pandas installed

Scenarios come from `paper()`, `load(path)` or `from_toml(text)`; an invalid one raises
`ScenarioError` with the message, field, line and column the shoal command prints.

For a simulator or vehicle of your own, `Controller(scenario, "F3")` is one follower's
controller (`step(eta, nu, neighbours, leaders) -> tau`, and the `estimate` it broadcasts) and
`Leaders(scenario)` the virtual leaders' states. `sweep(scenario, runs=...)` runs the
scenario's Monte Carlo `[sweep]`. The API is documented in docs/python.md of the shoal
repository.
"""

from ._shoal import (
    Controller,
    Leaders,
    Run,
    Scenario,
    ScenarioError,
    Sweep,
    __version__,
    from_toml,
    load,
    paper,
)
from ._shoal import run as _run
from ._shoal import sweep as _sweep

__all__ = [
    "Controller",
    "Leaders",
    "Run",
    "Scenario",
    "ScenarioError",
    "Sweep",
    "from_toml",
    "load",
    "paper",
    "run",
    "sweep",
    "__version__",
]


def run(scenario, horizon=None, record_every=None, progress=False):
    """Run `scenario` and return its `Run`: the recorded columns (`run["F1.x"]`, `run.time`),
    `run.summary` (metrics, claims, the scenario as TOML) and `run.claims`.

    horizon: override the simulated horizon (s). record_every: override the recording interval
    (s, a whole multiple of dt). progress: print the simulated time on stderr as it goes.
    The GIL is released while it runs; Ctrl-C raises KeyboardInterrupt.
    """
    return _run(scenario, horizon=horizon, record_every=record_every, progress=progress)


def sweep(scenario, runs=None, first_seed=None, threads=None, progress=False):
    """Run the scenario's Monte Carlo `[sweep]` and return its `Sweep`: one row per seed with
    the columns of sweep.csv (`table["settle_time"]`, `table.to_pandas()`), and `table.summary`
    (sweep_summary.json: failures by kind, quantiles).

    runs, first_seed: override the `[sweep]` section's. threads: how many threads run it
    (default: one per core). progress: print the runs done on stderr. A scenario without a
    `[sweep]` section raises ValueError. The GIL is released while it runs; Ctrl-C raises
    KeyboardInterrupt.
    """
    return _sweep(scenario, runs=runs, first_seed=first_seed, threads=threads, progress=progress)


def _frame(table, index):
    """`table`'s columns as a pandas DataFrame indexed by its column `index` (needs pandas)."""
    try:
        import pandas as pd
    except ImportError as e:  # pragma: no cover - depends on the environment
        name = type(table).__name__
        raise ImportError(f"{name}.to_pandas needs pandas: pip install pandas") from e
    data = {name: table[name] for name in table.columns if name != index}
    return pd.DataFrame(data, index=pd.Index(table[index], name=index))


def _run_to_pandas(self):
    """The recorded columns as a pandas DataFrame indexed by time (needs pandas)."""
    return _frame(self, "time")


def _sweep_to_pandas(self):
    """The sweep table as a pandas DataFrame indexed by seed (needs pandas)."""
    return _frame(self, "seed")


Run.to_pandas = _run_to_pandas
Sweep.to_pandas = _sweep_to_pandas
