"""Ctrl-C with real signals: every interrupt path ends the run within 2 s, keeps the best iterate,
saves it (CLI) and exits 1.

Each test starts a fresh interpreter, waits for a marker line that says the run has reached the
stage under test (an NLP solve began; an outer step of a given start; verify() began), sends SIGINT
with ``os.kill`` and measures the time until the process exits.  The 2 s bound is the
requirement of the project's interrupt contract (README, "Ctrl-C").
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

DEADLINE = 2.0   # seconds from SIGINT to exit (the interrupt contract)

# A problem whose solve lasts well over 10 s on a 2-core machine (Bryson–Denham on 80 intervals: the
# cold start alone takes 10-30 s), so that the signal always arrives mid-run.
PROBLEM_FILE = """
from cpet import ControlGrid, zoo

def problem():
    return zoo.get("bryson-denham").problem(), ControlGrid(p=80)
"""

# The cpet command as `cpet` runs it (cli.entry), with one line of instrumentation: a marker on
# stderr when an NLP solve begins, so that the signal is sent at a known stage.
CLI = """
import sys
from cpet.nlp import IPOPT, SLSQP

def announced(solve):
    def wrapper(self, nlp, callback=None):
        print("NLP", file=sys.stderr, flush=True)
        return solve(self, nlp, callback)
    return wrapper

SLSQP.solve, IPOPT.solve = announced(SLSQP.solve), announced(IPOPT.solve)
from cpet.cli import entry
entry()
"""


def _start(args, cwd, env_extra=None) -> subprocess.Popen:
    """The command as a user's terminal starts it: SIGINT at its default, also when this test run was
    itself started with SIGINT ignored (``nohup``, ``cmd &`` in a script), which a child would inherit."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1", **(env_extra or {})}
    return subprocess.Popen(args, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=_default_sigint)


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _wait_for(proc: subprocess.Popen, marker: str, stream: str = "stderr", timeout: float = 240.0) -> list[str]:
    """Lines of ``stream`` up to and including the first that contains ``marker``."""
    pipe = proc.stderr if stream == "stderr" else proc.stdout
    lines, t0 = [], time.monotonic()
    while time.monotonic() - t0 < timeout:
        line = pipe.readline()
        if not line:
            if proc.poll() is not None:
                break
            continue
        lines.append(line)
        if marker in line:
            return lines
    proc.kill()
    pytest.fail(f"marker {marker!r} not seen; the process wrote:\n{''.join(lines)}")


def _interrupt(proc: subprocess.Popen, times: int = 1, gap: float = 0.05) -> tuple[float, str, str]:
    """SIGINT ``times`` times; (seconds from the first signal to exit, rest of stdout, rest of stderr)."""
    t0 = time.monotonic()
    for i in range(times):
        if i:
            time.sleep(gap)
        proc.send_signal(signal.SIGINT)
    try:
        out, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        pytest.fail(f"still running 60 s after SIGINT:\n{err[-3000:]}")
    return time.monotonic() - t0, out, err


@pytest.fixture
def problem_file(tmp_path) -> Path:
    path = tmp_path / "bd.py"
    path.write_text(PROBLEM_FILE)
    return path


def _cli(*args) -> list[str]:
    return [sys.executable, "-c", CLI, *args]


def _saved(directory: Path) -> dict:
    path = directory / "solution.json"
    assert path.is_file(), f"nothing saved in {directory}: {sorted(p.name for p in directory.iterdir())}"
    return json.loads(path.read_text())


@pytest.mark.parametrize("nlp", ["slsqp", "ipopt"])
def test_ctrl_c_inside_the_nlp_saves_and_exits_1(problem_file, tmp_path, nlp):
    out = tmp_path / "out"
    proc = _start(_cli("solve", str(problem_file), "--out", str(out), "--nlp", nlp), tmp_path)
    _wait_for(proc, "NLP")
    time.sleep(1.0)                       # inside the cold start's first NLP solve (10-30 s)
    seconds, stdout, stderr = _interrupt(proc)
    assert proc.returncode == 1, stderr
    assert seconds < DEADLINE, f"{seconds:.2f} s from SIGINT to exit"
    assert "saved to" in stderr and "internal error" not in stderr
    d = _saved(out)
    assert d["status"] == "INTERRUPTED", d["status"]
    assert "interrupted" in stdout


def test_double_ctrl_c_still_saves(problem_file, tmp_path):
    out = tmp_path / "out"
    proc = _start(_cli("solve", str(problem_file), "--out", str(out)), tmp_path)
    _wait_for(proc, "NLP")
    time.sleep(1.0)
    seconds, _, stderr = _interrupt(proc, times=2, gap=0.05)
    assert proc.returncode == 1, stderr
    assert seconds < DEADLINE, f"{seconds:.2f} s from the first SIGINT to exit"
    assert _saved(out)["status"] == "INTERRUPTED"


PIPELINE_SCRIPT = """
import sys
from cpet import ControlGrid, solve, zoo
from cpet.starts import Starts

def step(s):
    print("STEP", s.label, s.step, file=sys.stderr, flush=True)

sol = solve(zoo.get("bryson-denham").problem(), ControlGrid(p=40), callback=step,
            starts=Starts(parallel=sys.argv[1] == "parallel"))
print("STATUS", sol.status.name, flush=True)
print("COST", repr(sol.cost), flush=True)
print("STARTS", [(r.label, r.status, r.cost, r.chosen) for r in sol.starts], flush=True)
sys.exit(0 if sol.success else 1)
"""


def test_ctrl_c_between_starts_keeps_the_best_verified_start(tmp_path):
    script = tmp_path / "pipeline.py"
    script.write_text(PIPELINE_SCRIPT)
    proc = _start([sys.executable, str(script), "sequential"], tmp_path)
    lines = _wait_for(proc, "STEP equal")           # the cold start has ended, the equal start runs
    seconds, stdout, stderr = _interrupt(proc)
    assert seconds < DEADLINE, f"{seconds:.2f} s"
    assert proc.returncode == 1, stderr
    out = dict(line.split(" ", 1) for line in stdout.splitlines() if " " in line)
    assert out["STATUS"] == "INTERRUPTED"            # never "solved" after a Ctrl-C
    starts = eval(out["STARTS"])                     # noqa: S307 - our own printed list
    assert [s[0] for s in starts] == ["cold", "equal"], starts
    cold = starts[0]
    assert any("STEP cold" in line for line in lines)
    if cold[1] == "SUCCESS":                         # the kept Solution is the cold start's, by value
        assert float(out["COST"]) == pytest.approx(cold[2], rel=0, abs=0)
        assert cold[3]


def test_ctrl_c_while_the_cold_start_runs_beside_the_equal_start_ends_both(tmp_path):
    # Starts.parallel: the cold start runs in a second thread while the equal-interval start runs
    # in the main one; one Ctrl-C ends both within the deadline, both are recorded, in plan order.
    script = tmp_path / "pipeline.py"
    script.write_text(PIPELINE_SCRIPT)
    proc = _start([sys.executable, str(script), "parallel"], tmp_path)
    _wait_for(proc, "STEP equal")                     # the equal start has a step; cold is still running
    seconds, stdout, stderr = _interrupt(proc)
    assert seconds < DEADLINE, f"{seconds:.2f} s"
    assert proc.returncode == 1, stderr
    assert "Traceback" not in stderr, stderr
    out = dict(line.split(" ", 1) for line in stdout.splitlines() if " " in line)
    assert out["STATUS"] == "INTERRUPTED"
    starts = eval(out["STARTS"])                     # noqa: S307 - our own printed list
    assert [s[0] for s in starts] == ["cold", "equal"], starts
    assert "INTERRUPTED" in [s[1] for s in starts]


VERIFY_SCRIPT = """
import sys
import importlib
import numpy as np
from cpet import ControlGrid, Problem, solve

for name in ("cpet.verify", "cpet.screen"):     # the re-simulation of the full and of the screened check
    module = importlib.import_module(name)

    def announced(*args, _original=module.resimulate, **kw):
        print("VERIFY", file=sys.stderr, flush=True)
        return _original(*args, **kw)

    module.resimulate = announced

# A fast forcing term (sin 800t over 30 s): DOP853 at rtol 1e-10 needs ~10^5 steps for the
# certificate, seconds on any machine, while the NLP's RK4 does not resolve it and solves at once.
pb = Problem(states=["x"], controls=["u"], x0=[1.0], T=30.0,
             dynamics=lambda t, x, u, p: [-x[0] + 0.5 * u[0] + 0.1 * np.sin(800 * t)],
             running_cost=lambda t, x, u, p: x[0] ** 2 + u[0] ** 2, control_bounds=([-1.0], [1.0]))
sol = solve(pb, ControlGrid(p=8, time_scaling=False), starts="single")
print("STATUS", sol.status.name, flush=True)
print("CERTIFICATE", sol.verification.certificate, flush=True)
"""


def test_ctrl_c_inside_verify_ends_the_run(tmp_path):
    script = tmp_path / "verify.py"
    script.write_text(textwrap.dedent(VERIFY_SCRIPT))
    proc = _start([sys.executable, str(script)], tmp_path)
    _wait_for(proc, "VERIFY")
    time.sleep(0.3)                                  # inside the re-simulation (it lasts seconds)
    seconds, stdout, stderr = _interrupt(proc)
    assert seconds < DEADLINE, f"{seconds:.2f} s"
    assert "STATUS INTERRUPTED" in stdout, stdout + stderr[-2000:]


@pytest.mark.parametrize("example, delay", [("robot-one-obstacle", 0.5), ("robot-one-obstacle", 2.0), ("abort-landing", 0.5)])
def test_ctrl_c_in_a_maxmin_reproduction_exits_1_and_saves(tmp_path, example, delay):
    out = tmp_path / "out"
    proc = _start(_cli("reproduce", example, "--out", str(out)), tmp_path)
    _wait_for(proc, "NLP")
    time.sleep(delay)                                # under way: robot-one-obstacle's pipeline takes ~4 s, abort-landing's minutes
    seconds, stdout, stderr = _interrupt(proc)
    assert proc.returncode == 1, stderr
    assert seconds < DEADLINE, f"{seconds:.2f} s"
    assert "internal error" not in stderr
    assert _saved(out / example)["status"] == "INTERRUPTED"


# -- the SIGINT policy itself (cpet.interrupts), in this process ---------------------------------

def test_guard_raises_once_then_ignores_and_restores_the_default_handler():
    from cpet import interrupts

    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    with interrupts.guard():
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)
        assert interrupts.requested()
        signal.raise_signal(signal.SIGINT)          # the second Ctrl-C: counted, not raised
        with pytest.raises(KeyboardInterrupt):
            interrupts.check()                      # a swallowed first one is raised at the next check
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert not interrupts.requested()
    interrupts.check()                              # nothing pending outside the guard


def test_guard_leaves_a_user_handler_alone():
    from cpet import interrupts

    seen = []
    previous = signal.signal(signal.SIGINT, lambda *a: seen.append(a))
    try:
        with interrupts.guard():
            signal.raise_signal(signal.SIGINT)
            assert not interrupts.requested()
        assert len(seen) == 1
    finally:
        signal.signal(signal.SIGINT, previous)


def test_an_error_after_a_ctrl_c_counts_as_the_ctrl_c():
    """CasADi turns a KeyboardInterrupt inside its argument conversion into a NotImplementedError;
    under a fired guard, surfaced() gives it back as the KeyboardInterrupt it was."""
    from cpet import interrupts

    with pytest.raises(ValueError):                 # no Ctrl-C: an error stays itself
        with interrupts.surfaced():
            raise ValueError("a genuine error")
    with interrupts.guard():
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)
        with pytest.raises(KeyboardInterrupt):
            with interrupts.surfaced():
                raise NotImplementedError("Wrong number or type of arguments for function 'Function_call'")


def test_fourth_ctrl_c_leaves_at_once():
    from cpet import interrupts

    with interrupts.guard():
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)
        signal.raise_signal(signal.SIGINT)
        signal.raise_signal(signal.SIGINT)
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)
