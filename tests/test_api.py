"""The public surface: every public name documented, every public callable rejecting an unknown keyword.

Modeled on python-control's ``kwargs_test.py``: a callable that takes ``**kwargs`` must be listed in
``KWARGS_TESTS`` with a call showing that an unknown keyword is an error, never silently ignored.
"""

from __future__ import annotations

import importlib
import inspect

import numpy as np
import pytest

import cpet
import cpet.maxmin

PUBLIC = ["cpet", "cpet.batch", "cpet.discrete", "cpet.families", "cpet.feedback", "cpet.maxmin", "cpet.nlp",
          "cpet.plot", "cpet.strategies", "cpet.zoo"]


def public_names():
    for mod_name in PUBLIC:
        mod = importlib.import_module(mod_name)
        names = getattr(mod, "__all__", None) or [n for n in vars(mod) if not n.startswith("_")]
        for name in names:
            obj = getattr(mod, name)
            if inspect.ismodule(obj) or not (callable(obj) or inspect.isclass(obj)):
                continue
            yield f"{mod_name}.{name}", obj


def _lq():
    from cpet.examples import get

    return get("lq").problem()


def _tube():
    from cpet import Problem
    from cpet.maxmin import Clearance, MaxMin

    pb = Problem(states=["x"], controls=["u"], dynamics=lambda t, x, u, p: [u[0]], x0=[0.0], T=1.0,
                 control_bounds=(-1, 1))
    return MaxMin(pb, [Clearance("c", lambda t, x, u, p: 1.0 - x[0])])


# callables with **kwargs, and a call with an unknown keyword that must raise (type, message fragment)
KWARGS_TESTS = {
    "cpet.maxmin.bisection": (lambda: cpet.maxmin.bisection(_tube(), cpet.ControlGrid(p=2), bogus=1), TypeError, "bogus"),
    "cpet.maxmin.epigraph": (lambda: cpet.maxmin.epigraph(_tube(), cpet.ControlGrid(p=2), delta_guess=0.0, bogus=1),
                             TypeError, "bogus"),
    "cpet.maxmin.resume_bisection": (lambda: cpet.maxmin.resume_bisection(_tube(), GRID2, _solved_tube(), VA, bogus=1),
                                     TypeError, "bogus"),
    "cpet.maxmin.resume_if_beaten": (lambda: cpet.maxmin.resume_if_beaten(_tube(), GRID2, _solved_tube(0.1), _solved_tube(),
                                                                          VA, bogus=1), TypeError, "bogus"),
    "cpet.maxmin.confirm_bisection": (lambda: cpet.maxmin.confirm_bisection(_tube(), GRID2, _solved_tube().z, 1.0, VA,
                                                                            bogus=1), TypeError, "bogus"),
}
GRID2 = cpet.ControlGrid(p=2, time_scaling=False)
VA = cpet.maxmin.ViolationAvoidance(delta1=0.0, delta2=0.5, c0=0.5, rtol=1e-3)


def _solved_tube(cap: float | None = None):
    """A verified bisection of the 1-D tube (δ* = 1: x ≡ 0 keeps 1 − x ≥ 1); ``cap`` lowers the reported δ."""
    sol = cpet.maxmin.bisection(_tube(), GRID2, VA, guess=0.0)
    return sol if cap is None else sol.with_(cost=cap)


@pytest.mark.parametrize("name, obj", list(public_names()), ids=lambda v: v if isinstance(v, str) else "")
def test_every_public_name_is_documented(name, obj):
    doc = inspect.getdoc(obj)
    assert doc and doc.strip() and doc != inspect.getdoc(object), f"{name} has no docstring"
    if inspect.isclass(obj):
        for attr, member in vars(obj).items():
            if attr.startswith("_") or not callable(member) or isinstance(member, type):
                continue
            assert inspect.getdoc(member) or _inherited_doc(obj, attr), f"{name}.{attr} has no docstring"


def _inherited_doc(cls, attr) -> bool:
    return any(inspect.getdoc(getattr(base, attr, None)) for base in cls.__mro__[1:] if hasattr(base, attr))


@pytest.mark.parametrize("name, obj", list(public_names()), ids=lambda v: v if isinstance(v, str) else "")
def test_no_public_callable_ignores_a_keyword(name, obj):
    from typing import Protocol

    if inspect.isclass(obj) and Protocol in obj.__mro__:
        return                                   # a protocol describes methods; it is never called
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return
    if any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values()):
        assert name in KWARGS_TESTS, f"{name} takes **kwargs: add a test that an unknown keyword is an error"


@pytest.mark.parametrize("name", sorted(KWARGS_TESTS))
def test_kwargs_callables_reject_unknown_keywords(name):
    call, error, fragment = KWARGS_TESTS[name]
    with pytest.raises(error, match=fragment):
        call()


def test_solve_and_reproduce_reject_unknown_keywords():
    from cpet.examples import get
    from cpet.reproduce import reproduce

    with pytest.raises(TypeError, match="max_iter"):
        cpet.solve(_lq(), max_iter=3)
    with pytest.raises(cpet.ProblemError, match=r"unknown argument\(s\) \['bogus'\]"):
        reproduce(get("lq"), bogus=1)
    assert np.isfinite(cpet.solve(_lq(), cpet.ControlGrid(p=2, time_scaling=False)).cost)
