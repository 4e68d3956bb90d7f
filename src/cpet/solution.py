"""The Solution record: identical in shape for every strategy and backend.

Saved as JSON with a format version.  Floats are written with ``repr`` (the
shortest string that round-trips), so ``Solution.load(s.save(path))`` gives
bit-identical numbers.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from dataclasses import MISSING, dataclass, field, fields
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np

from .errors import SolutionFileError

__all__ = ["Solution", "Status", "FORMAT_VERSION"]

FORMAT_VERSION = 1


class Status(Enum):
    """Why a solve ended.  The value is the message a person reads."""

    SUCCESS = "solved: the NLP converged and verify() found every constraint met"
    INFEASIBLE = "infeasible: the outer loop could not meet a constraint"
    VERIFY_FAILED = "not verified: the NLP converged but verify() found a constraint violated"
    MAX_ITER = "stopped: the iteration limit was reached"
    NLP_FAILED = "failed: the NLP solver did not converge"
    NUMERICAL = "numerical failure: NaN or inf during the solve"
    INTERRUPTED = "interrupted: the best iterate so far is kept"


@dataclass(frozen=True)
class Solution:
    """The result of ``solve``.  Arrays are numpy; time series are on the RK step grid."""

    status: Status
    message: str
    cost: float
    z: np.ndarray
    sigma: np.ndarray             # control heights (intervals or nodes) × controls
    theta: np.ndarray             # interval durations in t per unit s (θ_k)
    switching_times: np.ndarray   # τ_0 .. τ_p
    params: np.ndarray            # system parameters
    t: np.ndarray
    x: np.ndarray                 # (n, len(t))
    u: np.ndarray                 # (r, len(t))
    costate: np.ndarray           # (n, len(t)), discrete costate of the objective
    violation: dict               # per constraint: {"max": v, "t": where} (from verify)
    outer: list                   # one dict per outer step of the strategy
    nit: int
    nfev: int
    timing: dict                  # build, solve, verify seconds
    names: dict                   # states, controls, params, constraints
    strategy: str
    nlp: str
    grid: dict                    # p, family, time_scaling, steps, scheme
    verification: dict            # verify(): cost, terminal errors, max violation, settings
    extra: dict = field(default_factory=dict)
    n_extra: int = 0
    problem_name: str = "problem"
    problem: Any = field(default=None, compare=False, repr=False)

    # -- derived -----------------------------------------------------------------
    @property
    def success(self) -> bool:
        return self.status is Status.SUCCESS

    @property
    def max_violation(self) -> float:
        return float(self.verification.get("max_violation", math.nan))

    @property
    def terminal_error(self) -> float:
        errs = self.verification.get("terminal_errors", {})
        return float(max((abs(v) for v in errs.values()), default=0.0))

    @property
    def grid_key(self) -> tuple:
        g = self.grid
        return (g["p"], g["family"], g["time_scaling"], g["steps"], g["scheme"])

    @property
    def problem_params(self) -> np.ndarray:
        return self.params

    @property
    def T(self) -> float:
        return float(self.switching_times[-1])

    def control_function(self):
        """u(t) of this solution as a function of t (array in, (len, r) out)."""
        tau, sig, family = self.switching_times, self.sigma, self.grid["family"]

        def u(t):
            t = np.atleast_1d(np.asarray(t, dtype=float))
            k = np.clip(np.searchsorted(tau, t, side="right") - 1, 0, len(tau) - 2)
            if family == "constant":
                out = sig[k]
            else:
                width = np.where(tau[k + 1] > tau[k], tau[k + 1] - tau[k], 1.0)
                frac = np.clip((t - tau[k]) / width, 0, 1)[:, None]
                out = (1 - frac) * sig[k] + frac * sig[k + 1]
            return out[0] if out.shape[0] == 1 else out

        return u

    def evaluate(self, t) -> dict:
        """States (interpolated on the step grid, cubic) and controls at times t."""
        from scipy.interpolate import CubicSpline

        t = np.atleast_1d(np.asarray(t, dtype=float))
        keep = np.concatenate([[True], np.diff(self.t) > 0])
        spline = CubicSpline(self.t[keep], self.x[:, keep], axis=1)
        return {"t": t, "x": spline(t), "u": np.atleast_2d(self.control_function()(t)).T}

    # -- persistence ----------------------------------------------------------------
    def to_dict(self) -> dict:
        out: dict[str, Any] = {"format": "cpet-solution", "version": FORMAT_VERSION}
        for f in fields(self):
            if f.name == "problem":
                continue
            v = getattr(self, f.name)
            out[f.name] = v.name if isinstance(v, Status) else _encode(v)
        return out

    def save(self, path) -> Path:
        """Write JSON atomically (temporary file, then rename)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
        try:
            with os.fdopen(fd, "w") as fh:
                fh.write(json.dumps(self.to_dict(), allow_nan=True))  # dumps uses the C encoder, dump does not
            os.replace(tmp, path)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise
        return path

    @classmethod
    def load(cls, path) -> "Solution":
        try:
            raw = Path(path).read_bytes()
        except OSError as exc:
            raise SolutionFileError(f"{path}: cannot read ({exc.strerror}).") from exc
        try:
            data = json.loads(raw.decode("utf-8"))
        except (ValueError, RecursionError) as exc:   # JSONDecodeError, UnicodeDecodeError, int digit limit
            raise SolutionFileError(f"{path}: not valid JSON, the file is damaged or truncated ({exc}).") from exc
        return cls.from_dict(data, source=str(path))

    @classmethod
    def from_dict(cls, data, source: str = "solution") -> "Solution":
        if not isinstance(data, dict) or data.get("format") != "cpet-solution":
            raise SolutionFileError(f"{source}: not a cpet solution file (no 'format': 'cpet-solution').")
        if data.get("version") != FORMAT_VERSION:
            raise SolutionFileError(
                f"{source}: format version {data.get('version')!r}, this cpet reads version {FORMAT_VERSION}; "
                "re-solve with this version or load it with the cpet that wrote it."
            )
        kwargs = {}
        try:
            for f in fields(cls):
                if f.name == "problem":
                    continue
                if f.name not in data:
                    if f.default is MISSING and f.default_factory is MISSING:
                        raise KeyError(f.name)
                    continue
                kwargs[f.name] = _decode(data[f.name], f.name)
            kwargs["status"] = Status[data["status"]]
            sol = cls(**kwargs)
            sol._check_shapes()
        except (KeyError, TypeError, ValueError, AttributeError, OverflowError, RecursionError) as exc:
            raise SolutionFileError(f"{source}: field {exc} is missing or malformed; the file is damaged.") from exc
        return sol

    def _check_shapes(self) -> None:
        n = len(self.names.get("states", []))
        if self.x.ndim != 2 or self.x.shape[0] != n or self.x.shape[1] != self.t.size:
            raise ValueError("x")
        if self.switching_times.ndim != 1 or self.z.ndim != 1:
            raise ValueError("switching_times")

    def summary(self) -> str:
        lines = [
            f"{self.problem_name}: {self.status.value}",
            f"  {self.message}" if self.message else "",
            f"  cost {self.cost:.9g}   T {self.T:.9g}   max violation {self.max_violation:.3g}",
            f"  strategy {self.strategy}, nlp {self.nlp}, p = {self.grid['p']}, "
            f"{'time scaling' if self.grid['time_scaling'] else 'fixed grid'}",
            f"  NLP iterations {self.nit}, evaluations {self.nfev}, outer steps {len(self.outer)}",
            f"  seconds: " + ", ".join(f"{k} {v:.3f}" for k, v in self.timing.items()),
        ]
        return "\n".join(line for line in lines if line)

    def plot(self, path=None):
        from .plot import plot_solution

        return plot_solution(self, path)


_ARRAY_FIELDS = {"z", "sigma", "theta", "switching_times", "params", "t", "x", "u", "costate"}


def _encode(v):
    if isinstance(v, np.ndarray):
        flat = v.ravel().tolist()
        if v.dtype.kind == "f" and not np.isfinite(v).all():
            flat = [_encode_float(x) for x in flat]
        return {"__array__": flat, "shape": list(v.shape)}
    if isinstance(v, dict):
        return {str(k): _encode(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_encode(x) for x in v]
    if isinstance(v, (np.floating, float)):
        return _encode_float(float(v))
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.bool_):
        return bool(v)
    return v


def _encode_float(x: float):
    if isinstance(x, float) and not math.isfinite(x):
        return {"__float__": repr(x)}
    return x


def _decode(v, name: str = ""):
    if isinstance(v, dict):
        if "__array__" in v:
            flat = v["__array__"]
            if not isinstance(flat, list) or not all(type(x) in (float, int) for x in flat):
                flat = [_decode(x) for x in flat]
            return np.array(flat, dtype=float).reshape(v["shape"])
        if "__float__" in v:
            return float(v["__float__"])
        return {k: _decode(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_decode(x) for x in v]
    if name in _ARRAY_FIELDS:
        raise TypeError(name)
    return v
