"""Sweeps on Dask: a worker killed mid-sweep loses nothing, resume runs only what is missing,
failures are recorded with their error, multistart keeps the best feasible start, studies."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")

from cpet import ControlGrid, OptionsError, Problem, ProblemError, Solution  # noqa: E402
from cpet.batch import multistart, point_name, points_from, sweep  # noqa: E402
from cpet.cli import main  # noqa: E402
from cpet.frozen import thaw  # noqa: E402

LQ_FAST = {"grid": ControlGrid(p=6, time_scaling=False)}
GRID12 = {"T": [1.0, 1.5, 2.0, 2.5], "x0": [[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]}


@pytest.fixture(scope="module")
def client():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as c:
        yield c


def result_files(out: Path) -> list[Path]:
    return sorted(p for p in (out / "points").iterdir() if p.name.endswith(".json") and not p.name.endswith(".error.json"))


def assert_one_valid_file_per_point(out: Path, points: list[dict]) -> None:
    files = result_files(out)
    assert sorted(f.name for f in files) == sorted(f"{point_name(p)}.json" for p in points)
    for f in files:
        sol = Solution.load(f)  # a valid, complete solution file
        assert thaw(sol.point) == json.loads(json.dumps(points[[point_name(p) for p in points].index(f.stem)]))
    assert not [p for p in (out / "points").iterdir() if p.suffix == ".tmp" or p.name.endswith(".error.json")]


# -- pure functions ----------------------------------------------------------------------------
def test_points_and_names():
    pts = points_from({"T": [1, 2], "x0": [(1.0, 0.0)]})
    assert pts == [{"T": 1, "x0": (1.0, 0.0)}, {"T": 2, "x0": (1.0, 0.0)}]
    assert points_from({}) == [{}]
    names = [point_name(p) for p in points_from({"a": ["x/y", "x y", "x:y"]})]
    assert len(set(names)) == 3 and all("/" not in n and " " not in n for n in names)
    with pytest.raises(OptionsError, match=r"grid\['T'\]: the list of values is empty"):
        points_from({"T": []})
    with pytest.raises(OptionsError, match="appears twice"):
        points_from([{"T": 1}, {"T": 1}])
    with pytest.raises(OptionsError, match=r"grid\['T'\]: give a list of values"):
        points_from({"T": 1.0})


def test_bad_input_is_caught_before_any_cluster(tmp_path):
    with pytest.raises(OptionsError, match=r"example 'lq' takes no parameter\(s\) \['Tmax'\]"):
        sweep("lq", {"Tmax": [1.0]}, out=tmp_path)
    with pytest.raises(OptionsError, match=r"solve_kwargs: unknown .*\['throw'\]"):
        sweep("lq", {"T": [1.0]}, out=tmp_path, solve_kwargs={"throw": True})
    with pytest.raises(ProblemError, match="no example called 'nope'"):
        sweep("nope", {"T": [1.0]}, out=tmp_path)
    with pytest.raises(OptionsError, match="workers: only applies to the embedded LocalCluster"):
        sweep("lq", {"T": [1.0]}, out=tmp_path, workers=2, address="tcp://127.0.0.1:1")
    assert main(["sweep", "lq", "--param", "Tmax=1", "--workers", "1", "--out", str(tmp_path / "c")]) == 2


# -- the worker kill -----------------------------------------------------------------------------
def test_worker_killed_mid_sweep_loses_nothing(tmp_path, client):
    """2 worker processes, one SIGKILLed while it runs a task of a 12-point sweep.

    The nanny restarts the killed worker, so the shared cluster has 2 workers again afterwards.
    """
    c, killed = client, {}

    def kill_a_busy_worker(row):
        if killed:
            return
        busy = {a: list(keys) for a, keys in c.processing().items() if keys}
        if not busy:
            return  # between tasks: kill at the next result
        addr = sorted(busy)[0]
        pid = c.run(os.getpid, workers=[addr])[addr]
        os.kill(pid, signal.SIGKILL)
        killed.update(addr=addr, pid=pid, keys=busy[addr])

    res = sweep("lq", GRID12, out=tmp_path, solve_kwargs=LQ_FAST, client=c, on_result=kill_a_busy_worker)
    assert killed, "no worker was killed"
    with pytest.raises(ProcessLookupError):
        os.kill(killed["pid"], 0)
    assert res.counts == {"points": 12, "done": 12, "failed": 0, "pending": 0, "ran": 12, "skipped": 0}
    points = points_from(GRID12)
    assert_one_valid_file_per_point(tmp_path, points)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert sorted(r["name"] for r in summary["points"]) == sorted(point_name(p) for p in points)
    assert all(r["state"] == "done" for r in summary["points"])
    assert len((tmp_path / "summary.csv").read_text().strip().splitlines()) == 13
    # the tasks the dead worker held were run again elsewhere
    lost = [r for r in res.rows if any(r["name"] in k for k in killed["keys"])]
    assert lost and all(r["worker"] != killed["addr"] for r in lost)


# -- resume ------------------------------------------------------------------------------------------
def test_interrupted_sweep_resumes_only_missing_points(tmp_path, client):
    grid = {"T": [1.0, 1.5, 2.0], "x0": [[1.0, 0.0], [0.0, 1.0]]}
    seen = []

    def stop_after_two(row):
        seen.append(row["name"])
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sweep("lq", grid, out=tmp_path, solve_kwargs=LQ_FAST, client=client, on_result=stop_after_two)
    assert sorted(f.stem for f in result_files(tmp_path)) == sorted(seen)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["counts"] == {"points": 6, "done": 2, "failed": 0, "pending": 4, "ran": 2, "skipped": 0}

    ran = []
    res = sweep("lq", grid, out=tmp_path, solve_kwargs=LQ_FAST, client=client, on_result=lambda r: ran.append(r["name"]))
    assert len(ran) == 4 and not set(ran) & set(seen)
    assert res.counts == {"points": 6, "done": 6, "failed": 0, "pending": 0, "ran": 4, "skipped": 2}
    assert_one_valid_file_per_point(tmp_path, points_from(grid))

    # a damaged file is not a result: exactly that point runs again
    victim = result_files(tmp_path)[0]
    victim.write_text(victim.read_text()[:100])
    ran.clear()
    res = sweep("lq", grid, out=tmp_path, solve_kwargs=LQ_FAST, client=client, on_result=lambda r: ran.append(r["name"]))
    assert ran == [victim.stem] and res.counts["skipped"] == 5 and res.ok
    assert (victim.parent / (victim.name + ".damaged")).exists()

    # nothing left to do: no task runs; a different sweep in the same directory is refused
    assert sweep("lq", grid, out=tmp_path, solve_kwargs=LQ_FAST, client=client).counts["ran"] == 0
    with pytest.raises(ValueError, match="holds a different sweep"):
        sweep("lq", grid, out=tmp_path, solve_kwargs={"grid": ControlGrid(p=7, time_scaling=False)}, client=client)


def test_the_formulation_reaches_every_point(tmp_path, client):
    """solve_kwargs' formulation is solve()'s: each point's Solution names it; the cost is the lq example's
    zero-order-hold optimum at p = 6 and T = 1 whichever way the ODE enters the NLP (1e-8 relative, as in
    tests/examples)."""
    from cpet.examples.lq import zoh_value

    res = sweep("lq", {"T": [1.0]}, out=tmp_path, client=client,
                solve_kwargs={**LQ_FAST, "nlp": "ipopt", "formulation": "multiple-shooting"})
    (row,) = res.rows
    sol = Solution.load(tmp_path / row["file"])
    assert row["status"] == "SUCCESS" and sol.nlp == "ipopt, multiple shooting"
    assert sol.cost == pytest.approx(zoh_value(6, T=1.0), rel=1e-8)


def test_failures_are_recorded_with_their_error(tmp_path, client):
    pts = [{"T_max": 10.0, "target": [0.0, 0.0]},   # solves
           {"T_max": 5.0, "target": [0.0, 8.0]},    # out of reach: the solve fails
           {"T_max": -1.0, "target": [0.0, 0.0]}]   # the factory raises ProblemError
    res = sweep("robot-min-time", pts, out=tmp_path, solve_kwargs={"grid": ControlGrid(p=2)}, client=client)
    ok, failed_solve, raised = res.rows
    assert ok["state"] == "done" and ok["status"] == "SUCCESS"
    assert failed_solve["state"] == "failed" and failed_solve["status"] != "SUCCESS"
    assert failed_solve["error"].startswith(failed_solve["status"])
    assert Solution.load(tmp_path / failed_solve["file"]).status.name == failed_solve["status"]
    assert raised["state"] == "failed" and raised["status"] == "ERROR" and "ProblemError" in raised["error"]
    err = json.loads((tmp_path / raised["file"]).read_text())
    assert err["params"] == pts[2] and "Traceback" in err["error"]["traceback"]
    assert res.exit_code == 1 and len(res.failed) == 2
    csv_text = (tmp_path / "summary.csv").read_text()
    assert "ProblemError" in csv_text and failed_solve["status"] in csv_text


# -- multistart ------------------------------------------------------------------------------------
def two_wells() -> Problem:
    """x' = u, |u| ≤ 2, cost (x(1)² − 1)² + 0.2 x(1) + 0.01 ∫u²: two local minima, x(1) ≈ ±1."""
    return Problem(states=["x"], controls=["u"], dynamics=lambda t, x, u, p: u, x0=[0.0], T=1.0,
                   control_bounds=(-2.0, 2.0), running_cost=lambda t, x, u, p: 0.01 * u @ u,
                   terminal_cost=lambda T, x, p: (x @ x - 1.0) ** 2 + 0.2 * x[0], name="two-wells")


def test_multistart_returns_the_best_feasible(client):
    pb, grid = two_wells(), ControlGrid(p=5)
    res = multistart(pb, grid, n=8, seed=1, client=client)
    feasible = res.costs[res.feasible]
    assert res.best is not None and res.best.success and res.best.problem is pb
    assert res.best.cost == feasible.min() == res.costs[res.best_index]
    assert res.best.x[0, -1] < 0  # the lower well
    assert feasible.max() > feasible.min() + 0.3  # some starts ended in the other well: a real spread
    assert res.spread["feasible"] == feasible.size and len(res.statuses) == 8
    again = multistart(pb, grid, n=8, seed=1, client=client)
    np.testing.assert_array_equal(again.starts, res.starts)
    with pytest.raises(OptionsError, match="n: got 0"):
        multistart(pb, grid, n=0, client=client)


# -- a real Ctrl-C (slow: two embedded clusters in subprocesses) ------------------------------------------------------------------------------------
SCRIPT = """
import sys
from cpet.cli import main
sys.exit(main(["sweep", "lq", "--param", "T=1,1.5,2,2.5,3,3.5,4,4.5", "--workers", "1", "--out", sys.argv[1]]))
"""


@pytest.mark.slow
def test_sigint_writes_the_summary_and_resume_finishes(tmp_path):
    proc = subprocess.Popen([sys.executable, "-c", SCRIPT, str(tmp_path)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not ((tmp_path / "points").exists() and result_files(tmp_path)):
        assert proc.poll() is None and time.monotonic() < deadline, "no point finished"
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode in (1, 0), err  # 0 only if the sweep had finished before the signal
    summary = json.loads((tmp_path / "summary.json").read_text())
    done = summary["counts"]["done"]
    assert done == len(result_files(tmp_path)) >= 1 and summary["counts"]["points"] == 8
    if proc.returncode == 1:
        assert summary["counts"]["pending"] == 8 - done
    rc = subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert rc.returncode == 0, rc.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["counts"] == {"points": 8, "done": 8, "failed": 0, "pending": 0, "ran": 8 - done, "skipped": done}



# -- sweep (caught before any cluster starts) ---------------------------------------------------------------------
@pytest.mark.parametrize("solve_kwargs, match", [
    ({"strategy": "magic"}, r"solve_kwargs\['strategy'\]: unknown strategy 'magic'; use one of"),
    ({"nlp": "snopt"}, r"solve_kwargs\['nlp'\]: unknown backend 'snopt'; use one of \['ipopt', 'slsqp'\]"),
    ({"tol": -1.0}, r"solve_kwargs\['tol'\]: got -1.0; give a positive feasibility tolerance"),
    ({"verify_points": 0}, r"solve_kwargs\['verify_points'\]: got 0; give an integer ≥ 1"),
    ({"grid": {"p": 3}}, r"solve_kwargs\['grid'\]: expected a ControlGrid, got dict"),
    ({"formulation": "lifted"}, r"solve_kwargs\['formulation'\]: got 'lifted'; use one of \['auto', "),
], ids=["strategy", "nlp", "tol", "verify-points", "grid", "formulation"])
def test_sweep_solve_kwargs(tmp_path, solve_kwargs, match):
    with pytest.raises(OptionsError, match=match):
        sweep("lq", {"T": [1.0]}, out=tmp_path, solve_kwargs=solve_kwargs)


def test_sweep_bad_values_and_keywords(tmp_path):
    with pytest.raises(OptionsError, match=r"grid\['T'\]: nan is not finite; give finite numbers"):
        sweep("lq", {"T": [np.nan]}, out=tmp_path)
    with pytest.raises(OptionsError, match=r"factory: expected an example name, an Example or a callable"):
        sweep(42, {"T": [1.0]}, out=tmp_path)
    with pytest.raises(TypeError, match="unexpected keyword argument 'processes'"):
        sweep("lq", {"T": [1.0]}, out=tmp_path, processes=2)
