"""The Python package against the shoal command: the same numbers, the same errors.

Run with the package installed (pip install ./crates/shoal-py) and SHOAL_BIN naming the shoal
binary to compare with (CI: target/debug/shoal):

    SHOAL_BIN=target/debug/shoal python -m pytest crates/shoal-py/tests
"""

import csv
import math
import os
import signal
import subprocess
import threading
import time

import numpy as np
import pytest

import shoal


def shoal_bin():
    path = os.environ.get("SHOAL_BIN")
    if not path:
        pytest.fail("SHOAL_BIN is not set: the comparison with the shoal command is not evaluated")
    return path


def read_csv(path):
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        rows = [[math.nan if x == "" else float(x) for x in r] for r in reader]
    return header, np.array(rows)


def test_the_paper_run_passes_its_19_claims():
    run = shoal.run(shoal.paper())
    judged = [c for c in run.claims if c["status"] != "info"]
    assert len(judged) == 19
    assert all(c["status"] == "pass" for c in judged), [c for c in judged if c["status"] != "pass"]
    assert len(run) == 5501 and run.time[0] == 0.0 and run.time[-1] == 550.0
    m = run.summary["metrics"]
    assert [f["name"] for f in m["followers"]] == ["F1", "F2", "F3", "F4", "F5"]
    # ‖E_c(0)‖ of F3, the paper's 12.1131
    assert abs(m["followers"][2]["ec0"] - 12.1131) < 1e-4


def test_the_columns_equal_the_command_s_timeseries_csv(tmp_path):
    out = tmp_path / "res"
    subprocess.run(
        [shoal_bin(), "run", "--horizon", "60", "-q", "--no-figures", "--out", str(out)],
        check=True,
        capture_output=True,
    )
    header, rows = read_csv(out / "timeseries.csv")
    run = shoal.run(shoal.paper(), horizon=60)
    assert run.columns == header
    for k, name in enumerate(header):
        a = run[name]
        assert a.dtype == np.float64 and a.shape == (rows.shape[0],)
        assert np.array_equal(a, rows[:, k], equal_nan=True), name


def test_an_invalid_scenario_raises_scenario_error_as_the_command_says_it(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(shoal.paper().to_toml().replace("delta2 = 5.0", "delta2 = -5.0"))
    with pytest.raises(shoal.ScenarioError) as e:
        shoal.load(bad)
    assert isinstance(e.value, ValueError)
    assert e.value.field == "controller.delta2"
    assert e.value.line is not None and e.value.column is not None
    line = bad.read_text().splitlines()[e.value.line - 1]
    assert line[e.value.column - 1:].startswith("-5.0"), line
    cli = subprocess.run([shoal_bin(), "check", str(bad)], capture_output=True, text=True)
    assert cli.returncode == 2
    assert cli.stderr.strip() == f"error: {e.value}"


def test_a_toml_error_has_its_line_and_column():
    with pytest.raises(shoal.ScenarioError) as e:
        shoal.from_toml('name = "x"\n[simulation]\nhorizon = "long"\n')
    assert e.value.line == 3, str(e.value)
    assert e.value.field is None


def test_a_missing_file_and_an_unknown_column_are_clear_errors(tmp_path):
    with pytest.raises(OSError, match="cannot read scenario"):
        shoal.load(tmp_path / "none.toml")
    run = shoal.run(shoal.paper(), horizon=1)
    assert "F1.x" in run and "F9.x" not in run
    with pytest.raises(KeyError, match="F9.x"):
        run["F9.x"]


def test_overrides_and_the_scenario_s_properties():
    s = shoal.paper()
    assert (s.name, s.followers, s.leaders) == ("paper", ["F1", "F2", "F3", "F4", "F5"], ["L6", "L7", "L8", "L9"])
    assert s.horizon == 550.0 and s.dt == 0.001
    run = shoal.run(s, horizon=2, record_every=0.5)
    assert list(run.time) == [0.0, 0.5, 1.0, 1.5, 2.0]
    assert s.horizon == 550.0, "the scenario itself is unchanged"
    with pytest.raises(shoal.ScenarioError):
        shoal.run(s, record_every=0.0015)  # not a whole multiple of dt


def test_check_gives_the_command_s_conditions():
    conditions = shoal.paper().check()
    assert conditions and all(c["holds"] for c in conditions)
    assert {"Assumption 1", "Theorem 1"} <= {c["source"] for c in conditions}
    cli = subprocess.run([shoal_bin(), "check"], capture_output=True, text=True, check=True)
    for c in conditions:
        assert c["text"] in cli.stdout, c


def test_the_gil_is_released_while_a_run_goes_on():
    ticks = []
    done = threading.Event()

    def count():
        while not done.is_set():
            ticks.append(time.monotonic())
            time.sleep(0.01)

    counter = threading.Thread(target=count)
    counter.start()
    started = time.monotonic()
    shoal.run(shoal.paper(), horizon=1500)
    ended = time.monotonic()
    done.set()
    counter.join()
    during = [t for t in ticks if started < t < ended]
    assert ended - started > 0.5, "the run must last long enough to measure"
    assert len(during) > 0.5 * (ended - started) / 0.01, f"{len(during)} ticks in {ended - started:.2f} s"


def test_ctrl_c_stops_a_run_with_keyboard_interrupt():
    timer = threading.Timer(1.0, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    started = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        shoal.run(shoal.paper(), horizon=200_000)  # minutes of work
    assert time.monotonic() - started < 10.0
    timer.join()


def test_to_pandas_is_the_columns_indexed_by_time():
    pd = pytest.importorskip("pandas")
    run = shoal.run(shoal.paper(), horizon=3)
    df = run.to_pandas()
    assert isinstance(df, pd.DataFrame)
    assert df.shape == (31, len(run.columns) - 1)
    assert np.array_equal(df.index.to_numpy(), run.time)
    assert np.array_equal(df["F2.hull_distance"].to_numpy(), run["F2.hull_distance"])
