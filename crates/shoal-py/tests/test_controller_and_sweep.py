"""shoal.Controller and shoal.Leaders for a plant of one's own, and shoal.sweep.

    SHOAL_BIN=target/debug/shoal python -m pytest crates/shoal-py/tests
"""

import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import shoal

ROOT = Path(__file__).resolve().parents[3]
EXAMPLES = ROOT / "examples" / "python"


def shoal_bin():
    path = os.environ.get("SHOAL_BIN")
    if not path:
        pytest.fail("SHOAL_BIN is not set: the comparison with the shoal command is not evaluated")
    return path


def test_a_numpy_plant_under_shoal_s_controllers_reproduces_shoal_run():
    out = subprocess.run(
        [sys.executable, str(EXAMPLES / "own_plant.py"), "--horizon", "10"],
        capture_output=True, text=True,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    m = re.search(r"(\d+) values compared, largest difference (\S+)", out.stdout)
    assert m, out.stdout
    # 5 followers × 101 rows × (eta, nu, tau)
    assert int(m.group(1)) == 5 * 101 * 15
    assert float(m.group(2)) <= 1e-9


def test_the_example_fails_when_its_plant_differs():
    # the same plant with its disturbance scaled by 1.001: the comparison must notice
    code = (
        "import runpy, sys; sys.argv = ['own_plant.py', '--horizon', '2'];"
        f"sys.path.insert(0, {str(EXAMPLES)!r}); import own_plant;"
        "own_plant.PaperDisturbance.cos_amp = own_plant.PaperDisturbance.cos_amp * 1.001;"
        "sys.exit(own_plant.main())"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 1, out.stdout + out.stderr
    assert "exceeds the tolerance" in out.stderr


def paper_inputs():
    s = shoal.paper()
    leaders = shoal.Leaders(s).at(0.0)
    estimates = {n: shoal.Controller(s, n).estimate for n in s.followers}
    f = s.follower("F2")
    return s, f["eta0"], f["nu0"], estimates, leaders


def test_a_controller_knows_whom_it_hears_and_starts_at_the_paper_s_initial_estimate():
    s = shoal.paper()
    c = shoal.Controller(s, "F2")
    assert c.name == "F2"
    assert c.neighbours_heard == ["F3"] and c.leaders_heard == ["L6", "L9"]
    assert c.last is None
    e = c.estimate
    assert e.shape == (2, 5)
    # the estimator starts where the paper's does: x̂(0) = 0
    assert not e.any()


def test_a_step_saturates_at_tau_max_and_reports_what_it_did():
    s, eta, nu, estimates, leaders = paper_inputs()
    c = shoal.Controller(s, "F2")
    tau = c.step(eta, nu, estimates, leaders)
    assert tau.shape == (5,) and np.all(np.abs(tau) <= 300.0)
    last = c.last
    assert np.array_equal(last["tau"], tau)
    clipped = np.clip(last["tau_cmd"], -300.0, 300.0)
    assert np.array_equal(clipped, tau)
    assert last["saturated"] == [bool(abs(x) > 300.0) for x in last["tau_cmd"]]
    assert any(last["saturated"]), "the first step of the paper saturates"
    # the estimate moved: it is what the controller broadcasts next
    assert not np.array_equal(c.estimate, estimates["F2"])


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(eta=[1.0, 2.0, 3.0]), r"eta must have shape \(5,\), got \(3,\)"),
        (dict(nu=np.full(5, np.nan)), r"nu holds NaN"),
        (dict(eta=["a", "b", "c", "d", "e"]), r"eta must be an array of numbers"),
        (dict(neighbours={"F9": np.zeros((2, 5))}), r'no follower named "F9"'),
        (dict(neighbours={}), r'F2 hears F3, but neighbours has no "F3"'),
        (dict(leaders={"L6": np.zeros((2, 5))}), r'F2 hears L9, but leaders has no "L9"'),
        (dict(leaders={"L6": np.zeros(5), "L9": np.zeros(5)}), r'leaders\["L6"\] must have shape \(2, 5\)'),
        (dict(leaders={"L0": np.zeros((2, 5))}), r'no leader named "L0"'),
        (dict(dt=0.0), r"dt must be positive"),
        (dict(eta=[0.0, 0.0, 0.0, np.pi / 2, 0.0]), r"F2: .*pitch"),
    ],
)
def test_a_bad_input_raises_value_error_and_leaves_the_controller_as_it_was(change, message):
    s, eta, nu, estimates, leaders = paper_inputs()
    args = dict(eta=eta, nu=nu, neighbours=estimates, leaders=leaders, dt=None)
    args.update(change)
    c = shoal.Controller(s, "F2")
    with pytest.raises(ValueError, match=message):
        c.step(**args)
    assert c.last is None
    fresh = shoal.Controller(s, "F2")
    assert np.array_equal(c.step(eta, nu, estimates, leaders), fresh.step(eta, nu, estimates, leaders))


def test_an_unknown_follower_is_a_value_error():
    with pytest.raises(ValueError, match=r'no follower named "F9" \(it has F1, F2, F3, F4, F5\)'):
        shoal.Controller(shoal.paper(), "F9")
    with pytest.raises(ValueError, match="F9"):
        shoal.paper().follower("F9")


@pytest.mark.parametrize("name, what", [("switching", "switches between phases"),
                                        ("range-limited", "drops edges out of range")])
def test_a_graph_that_changes_is_refused_with_its_reason(name, what):
    s = shoal.load(ROOT / "scenarios" / f"{name}.toml")
    with pytest.raises(ValueError, match=what):
        shoal.Controller(s, s.followers[0])


def test_the_leaders_are_the_run_s_leaders():
    s = shoal.paper()
    run = shoal.run(s, horizon=20, record_every=1.0)
    leaders = shoal.Leaders(s)
    assert leaders.names == ["L6", "L7", "L8", "L9"]
    for k, t in enumerate(run.time):
        states = leaders.at(float(t))
        for name, state in states.items():
            assert state.shape == (2, 5)
            for j, axis in enumerate(["x", "y", "z", "theta", "psi"]):
                assert state[0, j] == run[f"{name}.{axis}"][k], (name, axis, t)
    with pytest.raises(ValueError, match="finite"):
        leaders.at(float("nan"))


def test_the_follower_s_set_up_is_the_scenario_s():
    f = shoal.paper().follower("F4")
    assert list(f["eta0"]) == [11.0, -5.5, -19.5, 0.0, 0.0] and not f["nu0"].any()
    assert list(f["truth"]["mass"]) == [120.0, 300.0, 300.0, 80.0, 80.0]
    assert f["truth"]["k_theta"] == 69.42 and f["truth"]["munk_sign"] == 1.0
    assert list(f["nominal"]["damping"]) == [70.0, 100.0, 100.0, 50.0, 50.0]


def small_sweep_toml(runs=6, horizon=8.0):
    text = (ROOT / "scenarios" / "paper-sweep.toml").read_text()
    text = re.sub(r"(?m)^horizon = .*$", f"horizon = {horizon}", text)
    return re.sub(r"(?m)^runs = .*$", f"runs = {runs}", text)


def test_a_sweep_is_the_command_s_sweep_csv(tmp_path):
    path = tmp_path / "small-sweep.toml"
    path.write_text(small_sweep_toml())
    subprocess.run(
        [shoal_bin(), "sweep", str(path), "--out", str(tmp_path / "out"), "-q", "--threads", "2"],
        check=True, capture_output=True,
    )
    table = shoal.sweep(shoal.load(path), threads=2)
    assert len(table) == 6
    assert table.to_csv() == (tmp_path / "out" / "sweep.csv").read_text()
    assert list(table["seed"]) == list(range(6))
    assert table["seed"].dtype.kind == "u" and table["diverged"].dtype == np.bool_
    assert table.columns[0] == "seed" and "settle_time" in table
    import json

    summary = json.loads((tmp_path / "out" / "sweep_summary.json").read_text())
    assert table.summary == summary
    # the draws differ from seed to seed: the table is not one row repeated
    assert len(set(table["max_initial_offset"])) == 6


def test_sweep_overrides_threads_and_pandas():
    pd = pytest.importorskip("pandas")
    s = shoal.from_toml(small_sweep_toml(runs=50))
    one = shoal.sweep(s, runs=3, first_seed=10, threads=1)
    two = shoal.sweep(s, runs=3, first_seed=10, threads=2)
    assert list(one["seed"]) == [10, 11, 12]
    assert one.to_csv() == two.to_csv(), "the thread count changes no number"
    df = one.to_pandas()
    assert isinstance(df, pd.DataFrame) and list(df.index) == [10, 11, 12]
    assert df.shape == (3, len(one.columns) - 1)


def test_a_sweep_without_runs_or_a_sweep_section_is_a_value_error():
    with pytest.raises(ValueError, match=r"no \[sweep\] section"):
        shoal.sweep(shoal.paper())
    s = shoal.from_toml(small_sweep_toml())
    with pytest.raises(ValueError, match="runs must be at least 1"):
        shoal.sweep(s, runs=0)
    with pytest.raises(ValueError, match="threads"):
        shoal.sweep(s, threads=0)
    with pytest.raises(KeyError, match="no column"):
        shoal.sweep(s, runs=1)["settling"]


def test_ctrl_c_stops_a_sweep_with_keyboard_interrupt():
    s = shoal.from_toml(small_sweep_toml(runs=100_000, horizon=10.0))
    timer = threading.Timer(1.0, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    started = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        shoal.sweep(s, threads=2)
    assert time.monotonic() - started < 15.0
    timer.join()


def test_the_quickstart_runs_and_draws_fig_5(tmp_path):
    out = subprocess.run(
        [sys.executable, str(EXAMPLES / "quickstart.py"), "--horizon", "45", "--out",
         str(tmp_path / "fig5.png")],
        capture_output=True, text=True,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    assert re.search(r"\d+ of \d+ claims pass", out.stdout), out.stdout
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        assert "matplotlib is not installed" in out.stdout
    else:
        png = (tmp_path / "fig5.png").read_bytes()
        assert png.startswith(b"\x89PNG") and len(png) > 10_000
