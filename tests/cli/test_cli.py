"""The ``cpet`` command, run as a subprocess: every command and every exit code.

Exit codes: 0 success, 1 a solve failed or was interrupted, 2 bad usage or
bad input (one line on stderr, no traceback unless ``--debug``).  Usage
errors beyond one per command are checked in-process through ``main`` (the
same code path, without the interpreter start-up).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from cpet import Solution, Status
from cpet.cli import format_step, main, parse_param, selected_examples
from cpet.examples import EXAMPLES, fast_set

CPET = [sys.executable, "-m", "cpet.cli"]
RECORD_KEYS = {"name", "sense", "value", "thesis_value", "reference_value", "success", "max_violation",
               "terminal_error", "solve_seconds", "build_seconds", "strategy", "p", "extra"}
ROBOT_T = math.pi - math.acos(1 / 3) + 2 * math.sqrt(2)  # 4.73906: arc + line, thesis Problem E3


def cpet(*args, cwd=None, timeout=300) -> subprocess.CompletedProcess:
    env = {**os.environ, "COLUMNS": "200"}
    return subprocess.run([*CPET, *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=timeout, env=env)


def assert_one_line_error(proc, *fragments) -> None:
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("cpet: error: "), proc.stderr
    assert "Traceback" not in proc.stderr
    for fragment in fragments:
        assert fragment in lines[0]


USER_FILE = '''
from cpet import ControlGrid, Problem


def problem():
    """dx/dt = u, x(0) = 1, minimize ∫_0^1 x² + u² dt: optimum tanh(1) (Riccati P = tanh(1 − t))."""
    return Problem(states=["x"], controls=["u"], x0=[1.0], T=1.0, dynamics=lambda t, x, u, p: [u[0]],
                   running_cost=lambda t, x, u, p: x[0] ** 2 + u[0] ** 2, name="scalar-lq")


def with_grid():
    return problem(), ControlGrid(p=20, family="linear", time_scaling=False)


def unreachable():
    """x(1) = 5 with |u| ≤ 1 cannot be met: the solve fails."""
    return Problem(states=["x"], controls=["u"], x0=[0.0], T=1.0, control_bounds=(-1.0, 1.0),
                   dynamics=lambda t, x, u, p: [u[0]], running_cost=lambda t, x, u, p: u[0] ** 2,
                   terminal={"x": 5.0}, name="unreachable")


def bad_x0():
    return Problem(states=["x"], controls=["u"], x0=[1.0, 2.0], T=1.0, dynamics=lambda t, x, u, p: [u[0]])


def raises():
    raise RuntimeError("boom")


def not_a_problem():
    return 42
'''

# Ctrl-C stand-in: the dynamics raise KeyboardInterrupt the first time verify() calls them
# on floats, i.e. inside the strategy's outer loop, exactly where a real Ctrl-C lands.
INTERRUPT_FILE = '''
import numpy as np
from cpet import Problem

STATE = {"armed": False, "fired": False}


def f(t, x, u, p):
    if STATE["armed"] and not STATE["fired"] and np.asarray(x).dtype == float:
        STATE["fired"] = True
        raise KeyboardInterrupt
    return [u[0]]


def problem():
    pb = Problem(states=["x"], controls=["u"], x0=[1.0], T=1.0, dynamics=f,
                 running_cost=lambda t, x, u, p: x[0] ** 2 + u[0] ** 2, name="interrupted-lq")
    STATE["armed"] = True
    return pb
'''


@pytest.fixture(scope="module")
def user_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("user") / "myproblem.py"
    path.write_text(textwrap.dedent(USER_FILE))
    return path


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    """One ``cpet reproduce robot-min-time`` run with every output option."""
    root = tmp_path_factory.mktemp("repro")
    proc = cpet("reproduce", "robot-min-time", "--out", root / "out", "--json", root / "r.json",
                "--markdown", root / "r.md", cwd=root)
    return proc, root


# -- list -------------------------------------------------------------------------------
def test_list():
    proc = cpet("list")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert [line.split()[0] for line in lines] == list(EXAMPLES)
    for line, ex in zip(lines, EXAMPLES.values()):
        assert line.split()[1] == ("fast" if ex.fast else "slow")


def test_list_takes_no_arguments():
    assert_one_line_error(cpet("list", "extra"), "unrecognized arguments: extra")


# -- reproduce ---------------------------------------------------------------------------
def test_reproduce_writes_records_table_and_outputs(reproduced):
    proc, root = reproduced
    assert proc.returncode == 0, proc.stderr
    assert "robot-min-time" in proc.stdout and "solved" in proc.stdout
    records = json.loads((root / "r.json").read_text())
    assert len(records) == 1 and RECORD_KEYS <= set(records[0])
    rec = records[0]
    assert rec["name"] == "robot-min-time" and rec["success"] is True and rec["sense"] == "min"
    assert abs(rec["value"] - ROBOT_T) < 1e-4  # T within 1e-4 of 4.73906
    assert rec["terminal_error"] <= 1e-8
    table = (root / "r.md").read_text().splitlines()
    assert table[0].startswith("| example | thesis value | independent reference | cpet value |")
    assert table[2].startswith("| robot-min-time | 4.7391 | 4.739060361 |")
    out = root / "out" / "robot-min-time"
    assert {p.name for p in out.iterdir()} == {"solution.json", "report.html", "states.png", "controls.png",
                                               "costates.png", "convergence.png"}
    assert Solution.load(out / "solution.json").cost == rec["value"]


def test_reproduce_default_set_is_the_fast_set():
    from cpet.cli import build_parser

    assert selected_examples(build_parser().parse_args(["reproduce"])) == fast_set()
    assert selected_examples(build_parser().parse_args(["reproduce", "--all"])) == list(EXAMPLES)


@pytest.mark.slow
def test_reproduce_default_set(tmp_path):
    proc = cpet("reproduce", "--json", tmp_path / "r.json", cwd=tmp_path, timeout=900)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert [r["name"] for r in json.loads((tmp_path / "r.json").read_text())] == fast_set()


def test_reproduce_unknown_example():
    assert_one_line_error(cpet("reproduce", "no-such-example"), "no-such-example", "known examples")


def test_progress_only_on_a_terminal(tmp_path, reproduced):
    master, slave = os.openpty()
    proc = subprocess.Popen([*CPET, "reproduce", "robot-min-time"], stdout=slave, stderr=subprocess.PIPE, cwd=tmp_path)
    os.close(slave)
    chunks = []
    while True:
        try:
            chunk = os.read(master, 65536)
        except OSError:  # EIO: the child closed the terminal
            break
        if not chunk:
            break
        chunks.append(chunk)
    os.close(master)
    assert proc.wait(timeout=300) == 0
    shown = b"".join(chunks).decode(errors="replace")
    assert "robot-min-time · start cold · direct · step 1 · cost 4.739" in shown and "iterations" in shown
    assert "robot-min-time · start warm · direct · step 1" in shown            # every start is labelled
    assert "step 1" not in reproduced[0].stdout  # not a TTY: no progress lines


def test_format_step():
    row = {"step": 3, "eps": 0.0123456, "delta": 100.0, "cost": 0.17510180, "violation": 2e-9, "nit": 12,
           "nlp_status": "converged"}
    assert format_step("teo", "exact-penalty", row) == (
        "teo · exact-penalty · step 3 · δ 100 · ε 0.01235 · cost 0.1751 · violation 2e-09 · iterations 12")


# -- solve --------------------------------------------------------------------------------
def test_solve_user_file(user_file, tmp_path):
    proc = cpet("solve", f"{user_file}:with_grid", "--out", tmp_path / "out", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    sol = Solution.load(tmp_path / "out" / "solution.json")
    # Riccati optimum tanh(1); piecewise-linear control on 20 intervals is within 1e-5 of it (measured 2e-9).
    assert -1e-9 <= sol.cost - math.tanh(1.0) <= 1e-5
    assert sol.grid.p == 20 and sol.grid.family.name == "linear"
    assert (tmp_path / "out" / "report.html").is_file() and (tmp_path / "out" / "states.png").is_file()


def test_solve_default_factory_and_p(user_file, tmp_path):
    proc = cpet("solve", user_file, "--p", 5, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "scalar-lq: solved" in proc.stdout and "p = 5" in proc.stdout


POINTWISE_FILE = """
    import cpet
    from cpet import zoo

    def problem():
        return zoo.get("bryson-denham").problem(), cpet.ControlGrid(p=20, time_scaling=False)
"""


def test_solve_with_the_pointwise_strategy(tmp_path):
    """``--strategy pointwise`` on Bryson–Denham, 20 equal intervals: CasADi + IPOPT collocation's optimum of
    the same grid is 4.0225025 (benchmarks/results/zoo_reference.json; 2e-5 relative, as in tests/zoo)."""
    (tmp_path / "bd.py").write_text(textwrap.dedent(POINTWISE_FILE))
    proc = cpet("solve", "bd.py", "--strategy", "pointwise", "--out", tmp_path / "out", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    sol = Solution.load(tmp_path / "out" / "solution.json")
    assert sol.strategy == "pointwise" and sol.success and sol.max_violation <= 1e-6
    assert sol.cost == pytest.approx(4.022502547739485, rel=2e-5)


def test_solve_with_multiple_shooting(tmp_path):
    """``--nlp ipopt --formulation multiple-shooting``: the same Bryson–Denham grid, the same collocation optimum
    4.0225025 (benchmarks/results/zoo_reference.json; 2e-5 relative), and the Solution names the formulation."""
    (tmp_path / "bd.py").write_text(textwrap.dedent(POINTWISE_FILE))
    proc = cpet("solve", "bd.py", "--strategy", "pointwise", "--nlp", "ipopt", "--formulation", "multiple-shooting",
                "--out", tmp_path / "out", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    sol = Solution.load(tmp_path / "out" / "solution.json")
    assert sol.nlp == "ipopt, multiple shooting" and sol.success and sol.max_violation <= 1e-6
    assert sol.cost == pytest.approx(4.022502547739485, rel=2e-5)


def test_solve_failed_exits_1(user_file, tmp_path):
    proc = cpet("solve", f"{user_file}:unreachable", "--p", 4, cwd=tmp_path)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "unreachable:" in proc.stdout and "solved" not in proc.stdout.splitlines()[0]


@pytest.mark.parametrize("factory, fragments", [
    ("nope", ["no function 'nope'"]),
    ("bad_x0", ["bad_x0()", "x0"]),
    ("raises", ["raises() raised RuntimeError: boom"]),
    ("not_a_problem", ["returned int", "(Problem, ControlGrid)"]),
])
def test_solve_bad_factory(user_file, factory, fragments):
    assert_one_line_error(cpet("solve", f"{user_file}:{factory}"), *fragments)


def test_solve_missing_and_broken_files(tmp_path):
    assert_one_line_error(cpet("solve", tmp_path / "missing.py"), "no such file")
    broken = tmp_path / "broken.py"
    broken.write_text("def problem(:\n")
    assert_one_line_error(cpet("solve", broken), "syntax error")


def test_interrupt_saves_best_iterate(tmp_path):
    path = tmp_path / "stop.py"
    path.write_text(textwrap.dedent(INTERRUPT_FILE))
    proc = cpet("solve", path, "--p", 4, cwd=tmp_path)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    saved = tmp_path / "interrupted-lq-interrupted.json"
    assert f"saved to {saved.name}" in proc.stderr
    assert Solution.load(saved).status is Status.INTERRUPTED


# -- show / plot --------------------------------------------------------------------------
def test_show(reproduced):
    _, root = reproduced
    proc = cpet("show", root / "out" / "robot-min-time" / "solution.json")
    assert proc.returncode == 0, proc.stderr
    assert "robot-min-time: solved" in proc.stdout and "x(T) − target" in proc.stdout


def test_show_damaged_file(tmp_path, reproduced):
    text = (reproduced[1] / "out" / "robot-min-time" / "solution.json").read_text()
    bad = tmp_path / "bad.json"
    bad.write_text(text[: len(text) // 3])
    assert_one_line_error(cpet("show", bad), "damaged or truncated")


def test_plot(tmp_path, reproduced):
    proc = cpet("plot", reproduced[1] / "out" / "robot-min-time" / "solution.json", "--out", tmp_path / "figs")
    assert proc.returncode == 0, proc.stderr
    written = [Path(line) for line in proc.stdout.split()]
    assert [p.name for p in written] == ["states.png", "controls.png", "costates.png", "convergence.png"]
    assert all(p.read_bytes()[:4] == b"\x89PNG" for p in written)


def test_plot_bad_input(tmp_path):
    assert_one_line_error(cpet("plot", tmp_path / "missing.json"), "cannot read")


# -- sweep ---------------------------------------------------------------------------------
def test_sweep_bad_param():
    assert_one_line_error(cpet("sweep", "lq", "--param", "T", "--out", "x"), "--param 'T'", "NAME=V1,V2")


def test_sweep_passes_parsed_arguments(monkeypatch, tmp_path):
    import cpet.batch

    calls = []

    class Result:
        counts = {"points": 2, "done": 2, "failed": 0, "ran": 2, "skipped": 0}
        summary_csv, failed, exit_code = tmp_path / "summary.csv", [], 0

    monkeypatch.setattr(cpet.batch, "sweep", lambda factory, grid, **kw: calls.append((factory, grid, kw)) or Result())
    rc = main(["sweep", "lq", "--param", "T=1,2.5", "--param", "mode=a,true", "--workers", "3", "--out", str(tmp_path)])
    assert rc == 0
    (factory, grid, kw), = calls
    assert factory == "lq" and grid == {"T": [1, 2.5], "mode": ["a", True]}
    assert kw["workers"] == 3 and kw["address"] is None and kw["out"] == str(tmp_path)
    Result.exit_code = 1
    assert main(["sweep", "lq", "--param", "T=1", "--address", "tcp://127.0.0.1:8786", "--out", str(tmp_path)]) == 1


def test_sweep_without_dask(monkeypatch, capsys, tmp_path):
    """Without Dask installed: exit 2, one line, and an install command that works from PyPI or a clone."""
    monkeypatch.setitem(sys.modules, "distributed", None)
    assert main(["sweep", "lq", "--param", "T=1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "needs Dask" in err and "pip install 'dask[distributed]" in err and "internal error" not in err


def test_sweep_at_an_address_that_is_not_a_scheduler(tmp_path, capsys):
    """A port where something listens but sends no Dask handshake: a clear error within seconds, exit 2."""
    import socket
    import time

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    port = server.getsockname()[1]
    start = time.monotonic()
    try:
        assert main(["sweep", "lq", "--param", "T=1", "--address", f"tcp://127.0.0.1:{port}", "--out", str(tmp_path)]) == 2
    finally:
        server.close()
    assert time.monotonic() - start < 15
    assert "sent no Dask handshake" in capsys.readouterr().err


# -- usage errors, in-process ----------------------------------------------------------------
@pytest.mark.parametrize("argv, fragment", [
    ([], "required: COMMAND"),
    (["frobnicate"], "invalid choice: 'frobnicate'"),
    (["reproduce", "--p", "0"], "--p: 0 must be ≥ 1"),
    (["reproduce", "--p", "x"], "'x' is not an integer"),
    (["reproduce", "--strategy", "nope"], "unknown strategy 'nope'"),
    (["reproduce", "--nlp", "nope"], "unknown backend 'nope'"),
    (["reproduce", "lq", "--all"], "not both"),
    (["reproduce", "lq", "lq"], "named twice"),
    (["solve"], "required: FILE.py[:FACTORY]"),
    (["show"], "required: SOLUTION.json"),
    (["sweep", "lq", "--out", "d"], "required: --param"),
    (["sweep", "lq", "--param", "T=1"], "required: --out"),
    (["sweep", "no-such-example", "--param", "T=1", "--out", "d"], "no example called"),
    (["sweep", "lq", "--param", "T=1", "--param", "T=2", "--out", "d"], "given twice"),
    (["sweep", "lq", "--param", "T=1,", "--out", "d"], "non-empty values"),
    (["sweep", "lq", "--param", "T=1", "--address", "localhost", "--out", "d"], "tcp://HOST:PORT"),
    (["sweep", "lq", "--param", "T=1", "--workers", "2", "--address", "tcp://h:1", "--out", "d"], "not allowed with"),
])
def test_usage_errors(argv, fragment, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("cpet: error: ") and fragment in err[0], err


def test_out_must_be_a_directory(tmp_path, capsys, user_file):
    occupied = tmp_path / "file"
    occupied.write_text("x")
    for argv in (["reproduce", fast_set()[0], "--out", str(occupied)], ["solve", str(user_file), "--out", str(occupied)]):
        assert main(argv) == 2
        assert "exists and is not a directory" in capsys.readouterr().err


def test_parse_param():
    assert parse_param("p=10,20") == ("p", [10, 20])
    assert parse_param("gain = 0.5, 1e-3 ,x") == ("gain", [0.5, 1e-3, "x"])


def test_debug_shows_the_traceback(tmp_path):
    proc = cpet("--debug", "show", tmp_path / "missing.json")
    assert proc.returncode == 1 and "Traceback" in proc.stderr and "SolutionFileError" in proc.stderr


def test_console_script():
    script = shutil.which("cpet", path=str(Path(sys.executable).parent))
    if script is None:
        pytest.skip("the cpet entry point is not installed next to this interpreter")
    proc = subprocess.run([script, "list"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and fast_set()[0] in proc.stdout


def test_readme_example(tmp_path):
    """The README's own-problem example, through ``cpet solve`` exactly as the README says.

    Exact optimum 3.92·7/18 = 1.52444 (accelerate to the speed limit, cruise, brake); the
    README quotes 1.540 for p = 10, which a piecewise-constant control cannot beat.  The
    minimum-time variant: T* = 2·0.7 + (1 − 0.49)/0.7 = 2.1285714 (bang, cruise, bang; by hand),
    which three time-scaled intervals represent exactly.
    """
    import re

    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", readme.split("## Your own problem", 1)[1], re.S)
    (tmp_path / "cart.py").write_text(blocks[0] + "\n" + blocks[1])
    proc = cpet("solve", "cart.py", "--p", 10, "--out", "cart", cwd=tmp_path, timeout=900)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "starts: cold SUCCESS" in proc.stdout and "(chosen)" in proc.stdout
    sol = Solution.load(tmp_path / "cart" / "solution.json")
    assert 3.92 * 7 / 18 - 1e-6 <= sol.cost <= 1.5405 and sol.max_violation <= 1e-6
    proc = cpet("solve", "cart.py:min_time", "--p", 3, "--out", "fast", cwd=tmp_path, timeout=900)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    fast = Solution.load(tmp_path / "fast" / "solution.json")
    assert abs(fast.T - (1.4 + 0.51 / 0.7)) <= 1e-6 and fast.max_violation <= 1e-6
