"""A catalogue of bad inputs: each fails with a cpet exception (or exit code 2) naming what is wrong.

Four tables: the API (Problem, ControlGrid, solve and backend settings), solution files
(malformed fields, damaged JSON, things that are not regular files), the command line (run
in-process through ``cpet.cli.main``) and Dask scheduler addresses (servers started here on
localhost).  Every case states the exception class or the exit code and a fragment of the
message that names the field.  No case may end in a raw Python exception, a traceback or the
CLI's "internal error".
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from cpet import Canonical, ControlGrid, PathConstraint, Problem, Solution, solve
from cpet.batch.cluster import ClusterError, probe
from cpet.cli import main
from cpet.errors import CpetError, OptionsError, ProblemError, SolutionFileError
from cpet.nlp import SLSQP
from cpet.solution_io import MAX_FILE_BYTES
from cpet.starts import Starts

NAN, INF, HUGE = float("nan"), float("inf"), 10**400


def _dyn(t, x, u, p):
    return [u[0]]


def _cost(t, x, u, p):
    return x[0] ** 2 + u[0] ** 2


BASE = dict(states=["x"], controls=["u"], dynamics=_dyn, x0=[0.0], T=1.0, control_bounds=(-1.0, 1.0),
            running_cost=_cost)


def P(**changes) -> Problem:
    """The tiny problem min ∫ x² + u² dt, x' = u, x(0) = 0, |u| ≤ 1 on [0, 1], with some fields changed."""
    return Problem(**{**BASE, **changes})


# -- the API -----------------------------------------------------------------------------------
API = [
    # horizon
    ("T-string", lambda: P(T="abc"), ProblemError, r"T: not numeric \(got 'abc', a str\)"),
    ("T-none", lambda: P(T=None), ProblemError, r"T: not numeric \(got None"),
    ("T-huge-int", lambda: P(T=HUGE), ProblemError, r"T: an integer of 401 digits is beyond the float range"),
    ("T-complex", lambda: P(T=1j), ProblemError, r"T: not numeric \(got 1j, a complex\)"),
    ("T-negative", lambda: P(T=-1.0), ProblemError, r"T: got -1.0; the horizon must be a finite number > 0"),
    ("T-nan", lambda: P(T=NAN), ProblemError, r"T: got nan"),
    ("T-inf", lambda: P(T=INF), ProblemError, r"T: got inf"),
    ("T-bool", lambda: P(T=True), ProblemError, r"T: not numeric \(got True, a bool\)"),
    ("T-bounds-swapped", lambda: P(T=(2.0, 1.0)), ProblemError, r"T: free-horizon bounds \(2.0, 1.0\)"),
    ("T-bounds-huge", lambda: P(T=(1.0, HUGE)), ProblemError, r"T \(free horizon bounds\): an entry is beyond the float range"),
    ("T-bounds-three", lambda: P(T=(1.0, 2.0, 3.0)), ProblemError, r"T \(free horizon bounds\): has 3 entries, expected 2"),
    ("T-guess-string", lambda: P(T=(1.0, 2.0), T_guess="abc"), ProblemError, r"T_guess: not numeric"),
    ("T-guess-huge", lambda: P(T=(1.0, 2.0), T_guess=HUGE), ProblemError, r"T_guess: an integer of 401 digits"),
    ("T-guess-outside", lambda: P(T=(1.0, 2.0), T_guess=5.0), ProblemError, r"T_guess: 5.0 lies outside"),
    # initial state
    ("x0-huge", lambda: P(x0=[HUGE]), ProblemError, r"x0: an entry is beyond the float range"),
    ("x0-huge-scalar", lambda: P(x0=HUGE), ProblemError, r"x0: an integer of 401 digits is beyond the float range"),
    ("x0-string", lambda: P(x0="abc"), ProblemError, r"x0: not numeric"),
    ("x0-none", lambda: P(x0=None), ProblemError, r"x0: not numeric"),
    ("x0-dict", lambda: P(x0={"x": 1.0}), ProblemError, r"x0: not numeric"),
    ("x0-length", lambda: P(x0=[1.0, 2.0]), ProblemError, r"x0: has 2 entries, expected 1"),
    ("x0-nan", lambda: P(x0=[NAN]), ProblemError, r"x0: contains NaN or inf"),
    ("x0-matrix", lambda: P(x0=[[0.0]]), ProblemError, r"x0: has shape \(1, 1\), expected a flat list"),
    # bounds
    ("bounds-huge", lambda: P(control_bounds=(-1.0, HUGE)), ProblemError, r"control_bounds upper: an integer of 401 digits"),
    ("bounds-swapped", lambda: P(control_bounds=(1.0, -1.0)), ProblemError, r"control_bounds: lower > upper at entry 0"),
    ("bounds-not-a-pair", lambda: P(control_bounds=5.0), ProblemError, r"control_bounds: give a pair \(lower, upper\)"),
    ("bounds-strings", lambda: P(control_bounds=("a", "b")), ProblemError, r"control_bounds lower: not numeric"),
    ("bounds-nan", lambda: P(control_bounds=(NAN, 1.0)), ProblemError, r"control_bounds lower: contains NaN"),
    ("param-bounds-huge", lambda: P(params=["a"], param_bounds=(0.0, HUGE)), ProblemError, r"param_bounds upper: an integer"),
    ("param-guess-huge", lambda: P(params=["a"], param_guess=[HUGE]), ProblemError, r"param_guess: an entry is beyond"),
    ("param-guess-outside", lambda: P(params=["a"], param_bounds=(0.0, 1.0), param_guess=[2.0]), ProblemError,
     r"param_guess: \[2.0\] lies outside param_bounds"),
    # terminal targets
    ("terminal-huge", lambda: P(terminal={"x": HUGE}), ProblemError, r"terminal\['x'\]: an integer of 401 digits"),
    ("terminal-string", lambda: P(terminal={"x": "a"}), ProblemError, r"terminal\['x'\]: not numeric"),
    ("terminal-none", lambda: P(terminal={"x": None}), ProblemError, r"terminal\['x'\]: not numeric"),
    ("terminal-nan", lambda: P(terminal={"x": NAN}), ProblemError, r"terminal\['x'\]: nan is not finite"),
    ("terminal-unknown", lambda: P(terminal={"y": 1.0}), ProblemError, r"terminal: 'y' is not a state"),
    ("terminal-list", lambda: P(terminal=[1.0]), ProblemError, r"terminal: give a dict"),
    # names
    ("states-huge-count", lambda: P(states=HUGE, x0=0.0), ProblemError, r"states: got an integer of 401 digits"),
    ("states-ten-million", lambda: P(states=10**7, x0=0.0), ProblemError, r"states: got 10000000; give a count from 0 to 100000"),
    ("states-negative", lambda: P(states=-1), ProblemError, r"states: got -1"),
    ("states-string", lambda: P(states="x"), ProblemError, r"states: got the string 'x'"),
    ("states-none", lambda: P(states=None), ProblemError, r"states: got None"),
    ("states-empty", lambda: P(states=[], x0=[]), ProblemError, r"states: a problem needs at least one state"),
    ("states-twice", lambda: P(states=["x", "x"], x0=[0.0, 0.0]), ProblemError, r"states: names must be unique"),
    ("controls-not-strings", lambda: P(controls=[1]), ProblemError, r"controls: every name must be a non-empty string"),
    ("name-empty", lambda: P(name=""), ProblemError, r"name: got ''"),
    ("name-number", lambda: P(name=3), ProblemError, r"name: got 3"),
    ("units-not-string", lambda: P(units={"x": 3}), ProblemError, r"units\['x'\]: got 3"),
    ("units-unknown", lambda: P(units={"zz": "m"}), ProblemError, r"units: 'zz' is not 't' or a state"),
    # functions
    ("dynamics-none", lambda: P(dynamics=None), ProblemError, r"dynamics: must be a function"),
    ("dynamics-length", lambda: P(dynamics=lambda t, x, u, p: [u[0], u[0]]), ProblemError,
     r"dynamics: returned 2 value\(s\), expected 1"),
    ("dynamics-raises", lambda: P(dynamics=lambda t, x, u, p: [x[5]]), ProblemError,
     r"dynamics: calling it on numbers raised IndexError"),
    ("dynamics-nan-at-start", lambda: P(dynamics=lambda t, x, u, p: [x[0] / x[0]]), ProblemError,
     r"dynamics: returns NaN/inf at t=0"),
    ("dynamics-math-exp", lambda: P(dynamics=lambda t, x, u, p: [math.exp(x[0]) * u[0]]), ProblemError,
     r"dynamics: traced on symbols it holds a NaN constant.*np\.exp"),
    ("dynamics-math-sin", lambda: P(dynamics=lambda t, x, u, p: [math.sin(x[0]) + u[0]]), ProblemError,
     r"dynamics: traced on symbols it holds a NaN constant"),
    ("dynamics-float", lambda: P(dynamics=lambda t, x, u, p: [float(x[0]) + u[0]]), ProblemError,
     r"dynamics: traced on symbols it holds a NaN constant.*float\(\)"),
    ("running-cost-math-exp", lambda: P(running_cost=lambda t, x, u, p: math.exp(u[0])), ProblemError,
     r"running_cost: traced on symbols it holds a NaN constant"),
    ("terminal-cost-math-sqrt", lambda: P(terminal_cost=lambda T, x, p: math.sqrt(x[0] ** 2 + 1.0)), ProblemError,
     r"terminal_cost: traced on symbols it holds a NaN constant"),
    ("path-math-cos", lambda: P(path=[PathConstraint("g", lambda t, x, u, p: math.cos(x[0]) - 2.0)]), ProblemError,
     r"path\[g\]: traced on symbols it holds a NaN constant"),
    ("canonical-math-exp", lambda: P(canonical=[Canonical("c", running=lambda t, x, u, p: math.exp(u[0]) - 5.0)]),
     ProblemError, r"canonical\[c\]\.running: traced on symbols it holds a NaN constant"),
    ("running-cost-not-callable", lambda: P(running_cost=3), ProblemError, r"running_cost: must be a function, got int"),
    ("canonical-string", lambda: P(canonical="abc"), ProblemError, r"canonical: entries must be Canonical objects"),
    ("path-strings", lambda: P(path=["abc"]), ProblemError, r"path: entries must be PathConstraint objects"),
    ("canonical-kind", lambda: Canonical("c", running=_cost, kind="ge"), ProblemError, r"canonical\[c\]\.kind: got 'ge'"),
    ("canonical-empty", lambda: Canonical("c"), ProblemError, r"canonical\[c\]: give a terminal part, a running part"),
    ("with-unknown-field", lambda: P().with_(horizon=2.0), ProblemError, r"with_: unknown field\(s\) \['horizon'\]"),
    # the grid
    ("grid-p-string", lambda: ControlGrid(p="3"), OptionsError, r"ControlGrid\.p: got '3'"),
    ("grid-p-zero", lambda: ControlGrid(p=0), OptionsError, r"ControlGrid\.p: got 0"),
    ("grid-p-bool", lambda: ControlGrid(p=True), OptionsError, r"ControlGrid\.p: got True"),
    ("grid-p-huge", lambda: ControlGrid(p=HUGE), OptionsError, r"ControlGrid: p × steps = .* RK steps, more than the 100000"),
    ("grid-p-100000", lambda: ControlGrid(p=10**5), OptionsError, r"ControlGrid: p × steps = 100000 × 4 = 400000 RK steps"),
    ("grid-steps-million", lambda: ControlGrid(p=2, steps=10**6), OptionsError, r"p × steps = 2 × 1000000"),
    ("grid-steps-zero", lambda: ControlGrid(steps=0), OptionsError, r"ControlGrid\.steps: got 0"),
    ("grid-scheme", lambda: ControlGrid(scheme="rk99"), OptionsError, r"scheme: unknown Runge–Kutta scheme 'rk99'"),
    ("grid-family", lambda: ControlGrid(family="cubic"), OptionsError, r"ControlGrid\.family: got 'cubic'"),
    ("grid-time-scaling", lambda: ControlGrid(time_scaling="yes"), OptionsError, r"ControlGrid\.time_scaling: got 'yes'"),
    # solve() settings (checked before anything is compiled)
    ("solve-not-a-problem", lambda: solve("problem"), ProblemError, r"problem: expected a cpet Problem, got str"),
    ("solve-grid", lambda: solve(P(), grid=3), OptionsError, r"grid: expected a ControlGrid, got int"),
    ("solve-tol-nan", lambda: solve(P(), tol=NAN), OptionsError, r"tol: got nan"),
    ("solve-tol-negative", lambda: solve(P(), tol=-1.0), OptionsError, r"tol: got -1.0"),
    ("solve-tol-bool", lambda: solve(P(), tol=True), OptionsError, r"tol: got True"),
    ("solve-verify-points-zero", lambda: solve(P(), verify_points=0), OptionsError, r"verify_points: got 0"),
    ("solve-verify-points-float", lambda: solve(P(), verify_points=1.5), OptionsError, r"verify_points: got 1.5"),
    ("solve-callback", lambda: solve(P(), callback=3), OptionsError, r"callback: got int"),
    ("solve-inner-check-word", lambda: solve(P(), inner_check="fast"), OptionsError,
     r"inner_check: got 'fast'; give 'screened' .* or 'full'"),
    ("solve-inner-check-bool", lambda: solve(P(), inner_check=True), OptionsError, r"inner_check: got True"),
    ("solve-nlp-name", lambda: solve(P(), nlp="foo"), OptionsError, r"nlp: unknown backend 'foo'"),
    ("solve-nlp-object", lambda: solve(P(), nlp=3), OptionsError, r"nlp: 3 is not a backend"),
    ("solve-strategy", lambda: solve(P(), strategy="foo"), OptionsError, r"strategy: unknown strategy 'foo'"),
    ("solve-starts-word", lambda: solve(P(), starts="many"), OptionsError, r"starts: got 'many'"),
    ("solve-starts-negative", lambda: solve(P(), starts=-1), OptionsError, r"Starts\.random: got -1"),
    ("solve-starts-polish-word", lambda: solve(P(), starts=Starts(polish="no")), OptionsError,
     r"Starts\.polish: got 'no'; give True or False"),
    ("solve-slsqp-31-gib", lambda: solve(P(), ControlGrid(p=10**4)), OptionsError,
     r"nlp='slsqp': an NLP of 20000 variables .* GiB of dense SLSQP workspace.*nlp='ipopt'"),
    ("solve-guess-string", lambda: solve(P(), ControlGrid(p=2), guess="abc", starts="single"), ProblemError,
     r"guess: cannot be used"),
    ("solve-guess-huge", lambda: solve(P(), ControlGrid(p=2), guess=HUGE, starts="single"), ProblemError,
     r"guess: cannot be used \(OverflowError"),
    ("solve-guess-nan", lambda: solve(P(), ControlGrid(p=2), guess=NAN, starts="single"), ProblemError,
     r"guess: the initial control contains NaN or inf"),
    ("solve-guess-length", lambda: solve(P(), ControlGrid(p=2), guess=[1.0, 2.0, 3.0], starts="single"), ProblemError,
     r"guess: cannot be used"),
    ("slsqp-ftol", lambda: SLSQP(ftol=0.0), OptionsError, r"SLSQP\.ftol: got 0.0"),
    ("slsqp-maxiter", lambda: SLSQP(maxiter=1.5), OptionsError, r"SLSQP\.maxiter: got 1.5"),
    ("slsqp-restarts", lambda: SLSQP(restarts=-1), OptionsError, r"SLSQP\.restarts: got -1"),
]


@pytest.mark.parametrize("build, exc, fragment", [c[1:] for c in API], ids=[c[0] for c in API])
def test_api(build, exc, fragment):
    with pytest.raises(exc, match=fragment):
        build()


# Inputs that used to crash and now solve: every decision variable fixed, or no control at all.
def test_every_decision_variable_fixed_is_evaluated_not_optimized():
    # u ≡ 1/2 fixed by its bounds: x = t/2, cost ∫ t²/4 + 1/4 dt = 1/12 + 1/4 = 1/3 (analytic)
    for nlp in ("slsqp", "ipopt"):
        sol = solve(P(control_bounds=(0.5, 0.5)), ControlGrid(p=2, time_scaling=False), starts="single", nlp=nlp)
        assert sol.success and "every decision variable is fixed" in sol.message
        assert sol.cost == pytest.approx(1.0 / 3.0, rel=1e-9)   # RK4 is exact on this quadratic integrand


def test_every_decision_variable_fixed_and_infeasible_fails_cleanly():
    sol = solve(P(control_bounds=(0.5, 0.5), terminal={"x": 1.0}), ControlGrid(p=2, time_scaling=False), starts="single")
    assert not sol.success and "violates the constraints by 0.5" in sol.message   # x(1) = 0.5, target 1


def test_a_problem_without_controls_solves():
    # x' = 1 - x, x(0) = 0: x = 1 - e^{-t}; ∫_0^1 x dt = e^{-1} (analytic), RK4 with 200 steps to 1e-10
    pb = P(controls=0, control_bounds=None, dynamics=lambda t, x, u, p: [1.0 - x[0]], running_cost=lambda t, x, u, p: x[0])
    sol = solve(pb, ControlGrid(p=2, time_scaling=False), starts="single")
    assert sol.success and sol.cost == pytest.approx(math.exp(-1.0), abs=1e-10)


# -- solution files ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def good(tmp_path_factory) -> dict:
    """A real solution file of the tiny problem (p = 2) as a dict."""
    path = tmp_path_factory.mktemp("good") / "solution.json"
    solve(P(name="tiny"), ControlGrid(p=2), starts="single").save(path)
    return json.loads(path.read_text())


def _set(d: dict, dotted: str, value) -> dict:
    d = json.loads(json.dumps(d))
    keys = dotted.split(".")
    target = d
    for k in keys[:-1]:
        target = target[k]
    target[keys[-1]] = value
    return d


def _raw(d: dict, dotted: str, text: str) -> str:
    """The JSON text of d with the value at ``dotted`` replaced by ``text`` verbatim."""
    return json.dumps(_set(d, dotted, "__raw__")).replace('"__raw__"', text)


def _drop(d: dict, key: str) -> dict:
    d = json.loads(json.dumps(d))
    del d[key]
    return d


# (id, text of the file made from the good dict, fragment of the message)
FIELDS = [
    ("format-missing", lambda d: json.dumps(_drop(d, "format")), r"not a cpet solution file"),
    ("format-other", lambda d: json.dumps(_set(d, "format", "other")), r"not a cpet solution file"),
    ("version-99", lambda d: json.dumps(_set(d, "version", 99)), r"format version 99"),
    ("version-string", lambda d: json.dumps(_set(d, "version", "3")), r"format version '3'"),
    ("version-bool", lambda d: json.dumps(_set(d, "version", True)), r"format version True"),
    ("status-missing", lambda d: json.dumps(_drop(d, "status")), r"field \(top level\): 'status' is a required property"),
    ("status-unknown", lambda d: json.dumps(_set(d, "status", "BOGUS")), r"field status: 'BOGUS' is not one of"),
    ("cost-string", lambda d: json.dumps(_set(d, "cost", "abc")), r"field cost"),
    ("cost-nan-string", lambda d: json.dumps(_set(d, "cost", "NaN")), r"field cost"),
    ("cost-huge-int", lambda d: _raw(d, "cost", "1" + "0" * 400),
     r"field cost: 'an integer of 401 digits \(beyond the float range\)'"),
    ("cost-1e400", lambda d: _raw(d, "cost", "1e400"), r"field cost: '1e400"),
    ("cost-bare-nan", lambda d: json.dumps(_set(d, "cost", NAN)), r"field cost: 'NaN \(not JSON"),
    ("cost-bare-infinity", lambda d: json.dumps(_set(d, "cost", INF)), r"field cost: 'Infinity \(not JSON"),
    ("cost-bad-tag", lambda d: json.dumps(_set(d, "cost", {"__float__": "banana"})), r"field cost"),
    ("nit-negative", lambda d: json.dumps(_set(d, "nit", -1)), r"field nit"),
    ("nit-float", lambda d: json.dumps(_set(d, "nit", 1.5)), r"field nit"),
    ("nit-string", lambda d: json.dumps(_set(d, "nit", "3")), r"field nit"),
    ("nit-huge", lambda d: json.dumps(_set(d, "nit", 10**30)), r"field nit"),
    ("z-plain-list", lambda d: json.dumps(_set(d, "z", [1.0, 2.0])), r"field z"),
    ("z-shape-mismatch", lambda d: json.dumps(_set(d, "z.shape", [3])), r"field z: 4 entries do not fill its shape \[3\]"),
    ("z-string-entry", lambda d: json.dumps(_set(d, "z.__array__", ["a"] * len(d["z"]["__array__"]))), r"field z"),
    ("z-three-dims", lambda d: json.dumps(_set(d, "z.shape", [1, 1, len(d["z"]["__array__"])])), r"field z"),
    ("x-transposed", lambda d: json.dumps(_set(d, "x.shape", d["x"]["shape"][::-1])), r"x has shape"),
    ("t-decreasing", lambda d: json.dumps(_set(d, "t.__array__", d["t"]["__array__"][::-1])), r"t is not increasing"),
    ("names-states-string", lambda d: json.dumps(_set(d, "names.states", "x")), r"field names"),
    ("names-states-number", lambda d: json.dumps(_set(d, "names.states", [1])), r"field names"),
    ("grid-p-zero", lambda d: json.dumps(_set(d, "grid.p", 0)), r"field grid"),
    ("grid-p-string", lambda d: json.dumps(_set(d, "grid.p", "2")), r"field grid"),
    ("grid-family-unknown", lambda d: json.dumps(_set(d, "grid.family", "cubic")), r"field grid: ControlGrid\.family: got 'cubic'"),
    ("grid-steps-million", lambda d: json.dumps(_set(d, "grid.steps", 10**6)), r"field grid: ControlGrid: p × steps = 2 × 1000000"),
    ("verification-missing", lambda d: json.dumps(_drop(d, "verification")), r"'verification' is a required property"),
    ("verification-ok-string", lambda d: json.dumps(_set(d, "verification.ok", "yes")), r"field verification"),
    ("outer-not-a-list", lambda d: json.dumps(_set(d, "outer", {"a": 1})), r"field outer"),
    ("starts-entry-empty", lambda d: json.dumps(_set(d, "starts", [{}])), r"field starts"),
    ("timing-list", lambda d: json.dumps(_set(d, "timing", [1, 2])), r"field timing"),
    ("units-number", lambda d: json.dumps(_set(d, "units", {"x": 3})), r"field units"),
    ("terminal-unknown-state", lambda d: json.dumps(_set(d, "terminal", {"nope": 1.0})), r"terminal names \['nope'\]"),
    ("control-bounds-shape", lambda d: json.dumps(_set(d, "control_bounds", {"__array__": [1.0, 2.0, 3.0], "shape": [3]})),
     r"control_bounds has shape"),
    ("problem-name-number", lambda d: json.dumps(_set(d, "problem_name", 3)), r"field problem_name"),
    ("message-object", lambda d: json.dumps(_set(d, "message", {"a": 1})), r"field message"),
    # damaged text
    ("empty", lambda d: "", r"not valid JSON"),
    ("whitespace", lambda d: "  \n\t ", r"not valid JSON"),
    ("truncated-half", lambda d: json.dumps(d)[: len(json.dumps(d)) // 2], r"not valid JSON, the file is damaged or truncated"),
    ("truncated-one-byte", lambda d: json.dumps(d)[:-1], r"not valid JSON"),
    ("null", lambda d: "null", r"not a cpet solution file"),
    ("list", lambda d: "[]", r"not a cpet solution file"),
    ("number", lambda d: "123", r"not a cpet solution file"),
    ("string", lambda d: '"solution"', r"not a cpet solution file"),
    ("object-empty", lambda d: "{}", r"not a cpet solution file"),
    ("deep-nesting", lambda d: json.dumps(d)[:-1] + ', "point": ' + "[" * 100_000 + "]" * 100_000 + "}",
     r"not valid JSON|nested too deeply"),
    ("int-5000-digits", lambda d: _raw(d, "nit", "9" * 5000),
     r"not valid JSON"),
    ("latin-1-bytes", lambda d: json.dumps(d).replace('"tiny"', '"t\u00e9ny"').encode("latin-1"), r"not valid JSON"),
    ("binary-garbage", lambda d: bytes(range(256)) * 4, r"not valid JSON"),
    ("nul-bytes", lambda d: b"\x00" * 1000, r"not valid JSON"),
]


def _write(path: Path, content) -> Path:
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content, encoding="utf-8")
    return path


def _cli(argv, capsys) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def _clean(err: str) -> None:
    """stderr of a failed command: one cpet error line, never an internal error or a traceback."""
    assert "internal error" not in err and "Traceback" not in err, err
    assert err.startswith("cpet: error: "), err
    assert "\x1b" not in err


@pytest.mark.parametrize("make, fragment", [c[1:] for c in FIELDS], ids=[c[0] for c in FIELDS])
def test_malformed_solution_file(good, tmp_path, capsys, make, fragment):
    path = _write(tmp_path / "solution.json", make(good))
    with pytest.raises(SolutionFileError, match=fragment):
        Solution.load(path)
    code, out, err = _cli(["show", path], capsys)
    assert code == 2 and out == ""
    _clean(err)


def _fifo(tmp: Path) -> Path:
    os.mkfifo(tmp / "fifo")
    return tmp / "fifo"


def _loop(tmp: Path) -> Path:
    os.symlink(tmp / "loop", tmp / "loop")
    return tmp / "loop"


def _dangling(tmp: Path) -> Path:
    os.symlink(tmp / "nowhere.json", tmp / "dangling.json")
    return tmp / "dangling.json"


def _link_to_zero(tmp: Path) -> Path:
    os.symlink("/dev/zero", tmp / "zero.json")
    return tmp / "zero.json"


def _too_large(tmp: Path) -> Path:
    path = tmp / "large.json"
    with open(path, "wb") as fh:       # sparse: no disk space is used
        fh.truncate(MAX_FILE_BYTES + 1)
    return path


# (id, make the path, fragment of the message)
NOT_FILES = [
    ("fifo", _fifo, r"fifo: not a regular file"),
    ("dev-zero", lambda tmp: Path("/dev/zero"), r"/dev/zero: not a regular file"),
    ("dev-null", lambda tmp: Path("/dev/null"), r"/dev/null: not a regular file"),
    ("directory", lambda tmp: tmp, r"not a regular file"),
    ("symlink-loop", _loop, r"loop: cannot read \(Too many levels of symbolic links\)"),
    ("symlink-dangling", _dangling, r"dangling.json: cannot read \(No such file or directory\)"),
    ("symlink-to-dev-zero", _link_to_zero, r"zero.json: not a regular file"),
    ("missing", lambda tmp: tmp / "missing.json", r"missing.json: cannot read \(No such file or directory\)"),
    ("too-large", _too_large, rf"large.json: {MAX_FILE_BYTES + 1} bytes, more than a solution file holds "
                              rf"\({MAX_FILE_BYTES} bytes at most\)"),
]


@pytest.mark.parametrize("make, fragment", [c[1:] for c in NOT_FILES], ids=[c[0] for c in NOT_FILES])
def test_not_a_solution_file(tmp_path, capsys, make, fragment):
    path = make(tmp_path)
    start = time.perf_counter()
    with pytest.raises(SolutionFileError, match=fragment):
        Solution.load(path)
    for command in ("show", "plot"):
        code, out, err = _cli([command, path], capsys)
        assert code == 2 and out == ""
        _clean(err)
    assert time.perf_counter() - start < 5.0   # nothing is read from a FIFO or a device


def test_text_from_a_file_is_printed_without_terminal_controls(good, tmp_path, capsys):
    evil = "\x1b[2J\x1b]0;title\x07\x1b[31mred\x1b[0m\x00\u202eevil\x9b"
    d = _set(_set(good, "message", evil), "problem_name", evil)
    path = _write(tmp_path / "solution.json", json.dumps(d))
    code, out, err = _cli(["show", path], capsys)
    assert code == 0
    assert "red" in out and "evil" in out
    for ch in ("\x1b", "\x07", "\x00", "\u202e", "\x9b"):
        assert ch not in out


def test_solution_file_mode_follows_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        path = solve(P(), ControlGrid(p=2), starts="single").save(tmp_path / "solution.json")
        other = tmp_path / "other.txt"
        other.write_text("x")
    finally:
        os.umask(old)
    assert path.stat().st_mode & 0o777 == other.stat().st_mode & 0o777 == 0o644


@pytest.mark.parametrize("name, stem", [
    ("../outside/x", "_outside_x"), ("/etc/passwd", "_etc_passwd"), ("..", "problem"), (".hidden", "hidden"),
    ("a\x00b", "a_b"), ("\x1b[31mred", "__31mred"), ("C:\\temp\\x", "C__temp_x"), ("ok-name_1.2", "ok-name_1.2"),
], ids=["parent", "absolute", "dots", "leading-dot", "nul", "escape", "windows", "plain"])
def test_a_problem_name_is_never_a_path(tmp_path, monkeypatch, capsys, name, stem):
    from cpet.cli.outputs import save_interrupted

    monkeypatch.chdir(tmp_path)
    sol = Solution.load(solve(P(), ControlGrid(p=2), starts="single").save(tmp_path / "s.json"))
    sol = dataclasses.replace(sol, problem_name=name)
    path = save_interrupted(sol, None)
    assert path == Path(f"{stem}-interrupted.json") and (tmp_path / path).is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["s.json", path.name])   # nothing outside, no directory


# -- the command line --------------------------------------------------------------------------
USER_FILE = '''
import math
from cpet import ControlGrid, Problem


def _p(**kw):
    base = dict(states=["x"], controls=["u"], dynamics=lambda t, x, u, p: [u[0]], x0=[0.0], T=1.0,
                control_bounds=(-1.0, 1.0), running_cost=lambda t, x, u, p: x[0] ** 2 + u[0] ** 2)
    return Problem(**{**base, **kw})


def problem():
    return _p()


def three():
    return 3


def raises():
    raise RuntimeError("the factory failed")


def needs_argument(x):
    return _p()


def math_exp():
    return _p(dynamics=lambda t, x, u, p: [math.exp(x[0]) * u[0]])


def huge_T():
    return _p(T=10**400)


def evil_name():
    return _p(T="\\x1b[2Jabc")


def pair_with_bad_grid():
    return _p(), "grid"


def big_grid():
    return _p(), ControlGrid(p=10**4)
'''

CLI = [
    ("no-command", [], r"the following arguments are required: COMMAND"),
    ("unknown-command", ["bogus"], r"invalid choice: 'bogus'"),
    ("unknown-option", ["list", "--bogus"], r"unrecognized arguments: --bogus"),
    ("list-extra", ["list", "extra"], r"unrecognized arguments: extra"),
    ("solve-missing-file", ["solve"], r"the following arguments are required: FILE.py"),
    ("solve-nonexistent", ["solve", "{tmp}/nofile.py"], r"nofile.py: no such file"),
    ("solve-directory", ["solve", "{tmp}"], r": not a regular file; give the path of a Python file"),
    ("solve-unknown-factory", ["solve", "{user}:nofactory"], r"user.py: no function 'nofactory'"),
    ("solve-factory-returns-int", ["solve", "{user}:three"], r"three\(\) returned int; return a cpet Problem"),
    ("solve-factory-raises", ["solve", "{user}:raises"], r"the factory failed"),
    ("solve-factory-needs-argument", ["solve", "{user}:needs_argument"], r"needs_argument\(\) raised TypeError"),
    ("solve-math-exp", ["solve", "{user}:math_exp"], r"dynamics: traced on symbols it holds a NaN constant"),
    ("solve-huge-T", ["solve", "{user}:huge_T"], r"T: an integer of 401 digits"),
    ("solve-escape-in-message", ["solve", "{user}:evil_name"], r"T: not numeric"),
    ("solve-bad-grid", ["solve", "{user}:pair_with_bad_grid"], r"pair_with_bad_grid\(\) returned tuple"),
    ("solve-slsqp-workspace", ["solve", "{user}:big_grid"], r"GiB of dense SLSQP workspace"),
    ("solve-syntax-error", ["solve", "{tmp}/broken.py"], r"broken.py:1: syntax error"),
    ("solve-p-zero", ["solve", "{user}", "--p", "0"], r"--p: 0 must be ≥ 1"),
    ("solve-p-word", ["solve", "{user}", "--p", "abc"], r"--p: 'abc' is not an integer"),
    ("solve-p-400-digits", ["solve", "{user}", "--p", "1" + "0" * 400],
     r"p × steps = a number of 401 digits × 4 = a number of 401 digits RK steps, more than the 100000"),
    ("solve-p-100000", ["solve", "{user}", "--p", "100000"], r"RK steps, more than the 100000"),
    ("solve-strategy", ["solve", "{user}", "--strategy", "foo"], r"strategy: unknown strategy 'foo'"),
    ("solve-nlp", ["solve", "{user}", "--nlp", "foo"], r"nlp: unknown backend 'foo'"),
    ("solve-inner-check", ["solve", "{user}", "--inner-check", "fast"],
     r"argument --inner-check: invalid choice: 'fast' \(choose from '?screened'?, '?full'?\)"),
    ("reproduce-inner-check", ["reproduce", "teo", "--inner-check", "fast"], r"argument --inner-check: invalid choice"),
    ("solve-out-is-a-file", ["solve", "{user}", "--out", "{user}"], r"--out .*exists and is not a directory"),
    ("show-missing-argument", ["show"], r"the following arguments are required: SOLUTION.json"),
    ("plot-out-is-a-file", ["plot", "{good}", "--out", "{user}"], r"--out .*exists and is not a directory"),
    ("reproduce-unknown", ["reproduce", "nosuch"], r"example: no example called 'nosuch'"),
    ("reproduce-p-zero", ["reproduce", "lq", "--p", "0"], r"--p: 0 must be ≥ 1"),
    ("sweep-no-param", ["sweep", "lq", "--out", "{tmp}/s"], r"the following arguments are required: --param"),
    ("sweep-bad-param", ["sweep", "lq", "--param", "bad", "--out", "{tmp}/s"], r"--param 'bad': write NAME=V1,V2"),
    ("sweep-param-twice", ["sweep", "lq", "--param", "T=1", "--param", "T=2", "--out", "{tmp}/s"], r"--param T is given twice"),
    ("sweep-unknown-example", ["sweep", "nosuch", "--param", "T=1", "--out", "{tmp}/s"], r"example: no example called 'nosuch'"),
    ("sweep-workers-zero", ["sweep", "lq", "--param", "T=1", "--out", "{tmp}/s", "--workers", "0"], r"--workers: 0 must be ≥ 1"),
    ("sweep-address-http", ["sweep", "lq", "--param", "T=1", "--out", "{tmp}/s", "--address", "http://127.0.0.1:8786"],
     r"--address 'http://127.0.0.1:8786': give a Dask scheduler address"),
    ("sweep-address-no-port", ["sweep", "lq", "--param", "T=1", "--out", "{tmp}/s", "--address", "tcp://127.0.0.1"],
     r"give a Dask scheduler address tcp://HOST:PORT"),
    ("sweep-address-port-range", ["sweep", "lq", "--param", "T=1", "--out", "{tmp}/s", "--address", "tcp://h:99999"],
     r"give a Dask scheduler address"),
    ("sweep-address-closed-port", ["sweep", "lq", "--param", "T=1", "--out", "{tmp}/s", "--address", "tcp://127.0.0.1:{closed}"],
     r"address tcp://127.0.0.1:\d+: cannot connect"),
    ("study-unknown", ["study", "nosuch"], r"invalid choice: 'nosuch'"),
]


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]      # nothing listens there once the socket is closed


@pytest.mark.parametrize("argv, fragment", [c[1:] for c in CLI], ids=[c[0] for c in CLI])
def test_cli(good, tmp_path, capsys, argv, fragment):
    user = tmp_path / "user.py"
    user.write_text(USER_FILE)
    (tmp_path / "broken.py").write_text("def problem(:\n")
    good_path = _write(tmp_path / "good.json", json.dumps(good))
    subs = {"tmp": tmp_path, "user": user, "good": good_path, "closed": _closed_port()}
    argv = [a.format(**subs) for a in argv]
    code, out, err = _cli(argv, capsys)
    assert code == 2, (code, out, err)
    _clean(err)
    assert len(err.strip().splitlines()) == 1
    if fragment:
        assert __import__("re").search(fragment, err), err


# -- Dask scheduler addresses ------------------------------------------------------------------
class _Server:
    """A TCP server on localhost that answers every connection with ``reply`` (None: stays silent)
    and then keeps or closes it."""

    def __init__(self, reply: bytes | None, close: bool = False):
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(8)
        self.address = f"tcp://127.0.0.1:{self.sock.getsockname()[1]}"
        self.reply, self.close, self.conns = reply, close, []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(conn)
            if self.reply:
                conn.sendall(self.reply)
            if self.close:
                conn.close()

    def stop(self):
        self.sock.close()
        for c in self.conns:
            c.close()


SERVERS = [
    ("silent", None, False, r"sent no Dask handshake within 1 s"),
    ("http-banner", b"HTTP/1.1 400 Bad Request\r\n\r\n", False, r"does not speak Dask's protocol"),
    ("ssh-banner", b"SSH-2.0-OpenSSH_9.6\r\n", False, r"does not speak Dask's protocol"),
    ("huge-frame-count", (2**62).to_bytes(8, "little"), False, r"does not speak Dask's protocol"),
    ("zero-frames", bytes(8), False, r"does not speak Dask's protocol"),
    ("closes-at-once", None, True, r"does not speak Dask's protocol"),
    ("three-bytes-then-close", b"abc", True, r"does not speak Dask's protocol"),
]


@pytest.mark.parametrize("reply, close, fragment", [c[1:] for c in SERVERS], ids=[c[0] for c in SERVERS])
def test_address_that_is_not_a_scheduler(reply, close, fragment):
    server = _Server(reply, close)
    try:
        start = time.perf_counter()
        with pytest.raises(ClusterError, match=fragment):
            probe(server.address, timeout=1.0)
        assert time.perf_counter() - start < 3.0
    finally:
        server.stop()


def test_cli_sweep_at_a_silent_server(tmp_path, capsys):
    server = _Server(None)
    try:
        start = time.perf_counter()
        code, out, err = _cli(["sweep", "lq", "--param", "T=1", "--out", tmp_path / "s", "--address", server.address], capsys)
        assert time.perf_counter() - start < 10.0      # the handshake is bounded (5 s)
    finally:
        server.stop()
    assert code == 2
    _clean(err)
    assert server.address in err and "no Dask handshake" in err


ADDRESSES = [
    ("no-scheme", "127.0.0.1:8786"),
    ("udp", "udp://127.0.0.1:8786"),
    ("empty", ""),
    ("scheme-only", "tcp://"),
    ("no-host", "tcp://:8786"),
    ("port-zero", "tcp://127.0.0.1:0"),
    ("port-word", "tcp://127.0.0.1:abc"),
    ("port-out-of-range", "tcp://127.0.0.1:99999"),
    ("broken-ipv6", "tcp://[::1"),
    ("not-a-string", 8786),
]


@pytest.mark.parametrize("address", [c[1] for c in ADDRESSES], ids=[c[0] for c in ADDRESSES])
def test_malformed_address(address):
    with pytest.raises(ClusterError, match=r"give a Dask scheduler address tcp://HOST:PORT"):
        probe(address, timeout=1.0)


def test_closed_port():
    address = f"tcp://127.0.0.1:{_closed_port()}"
    with pytest.raises(ClusterError, match=rf"address {address}: cannot connect"):
        probe(address, timeout=1.0)


def test_catalogue_size():
    """The catalogue holds at least 100 bad inputs, and every table entry has a unique id."""
    tables = [API, FIELDS, NOT_FILES, CLI, SERVERS, ADDRESSES]   # and the eight problem names above
    ids = [c[0] for t in tables for c in t]
    assert len(ids) >= 100
    for t in tables:
        assert len({c[0] for c in t}) == len(t)
    assert issubclass(ClusterError, CpetError) and np.isfinite(MAX_FILE_BYTES)
