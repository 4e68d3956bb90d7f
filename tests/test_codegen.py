"""Evaluator(codegen=True): the C-compiled hot path equals the SX virtual machine's values.

Correctness only (speed is measured in benchmarks/); a tiny grid keeps gcc fast.
"""

import shutil

import numpy as np
import pytest

from cpet import examples
from cpet.evaluate import Evaluator, build_count, clear_cache
from cpet.grid import ControlGrid
from cpet.strategies import strategy_from

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")


def test_codegen_values_and_gradients_equal_sx(tmp_path, monkeypatch):
    monkeypatch.setenv("CPET_CODEGEN_DIR", str(tmp_path))
    ex = examples.get("teo")
    pb = ex.problem()
    strat = strategy_from(ex.strategy, pb)
    layout = ControlGrid(p=3, steps=2, family="linear", time_scaling=True).layout(pb, strat.n_extra)
    fs = strat.functionals(layout)
    sx = Evaluator(fs)
    c = Evaluator(fs, codegen=True)
    rng = np.random.default_rng(3)
    lb, ub = layout.bounds()
    z = np.clip(layout.initial_guess(0.5, extra=strat.extra_bounds()[2]) + 0.2 * rng.normal(size=layout.n), lb, ub)
    z[layout.slices["extra"]] = np.abs(z[layout.slices["extra"]]) + 0.05
    w = rng.uniform(0.1, 1.0, fs.n_w)
    F1, J1 = sx.values_and_jacobian(z, w)
    F2, J2 = c.values_and_jacobian(z, w)
    np.testing.assert_allclose(F2, F1, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(J2, J1, rtol=1e-10, atol=1e-12 * np.abs(J1).max())
    np.testing.assert_allclose(c.values(z, w), sx.values(z, w), rtol=1e-12, atol=1e-14)
    # the library is cached on disk: a cold process-level cache loads it without compiling
    assert list(tmp_path.glob("*.so"))
    clear_cache()
    before = build_count()
    again = Evaluator(fs, codegen=True)
    assert build_count() == before + 1  # the SX structure is rebuilt after clear_cache ...
    np.testing.assert_allclose(again.values(z, w), F1, rtol=1e-12, atol=1e-14)  # ... the C library is reused
