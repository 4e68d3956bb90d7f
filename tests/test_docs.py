"""The documentation site builds with ``mkdocs build --strict`` and documents every public name.

Runs when mkdocs (the ``docs`` extra: ``pip install -e '.[docs]'``) is installed; skipped otherwise.
The build treats every warning as an error: a broken link, a page missing from the navigation,
a docstring griffe cannot parse.
"""

from __future__ import annotations

import importlib
import inspect
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MODULES = ("cpet", "cpet.batch", "cpet.discrete", "cpet.families", "cpet.feedback", "cpet.maxmin", "cpet.nlp",
           "cpet.plot", "cpet.shooting", "cpet.strategies", "cpet.zoo")

pytest.importorskip("mkdocs")
pytest.importorskip("mkdocstrings_handlers.python")


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1", "PYTHONPATH": str(ROOT / "src")}
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=600, env=env)
    assert proc.returncode == 0, f"mkdocs build --strict failed:\n{proc.stderr[-4000:]}"
    return out


def _public(module) -> list[str]:
    names = getattr(module, "__all__", None)
    if names is None:
        names = [n for n in vars(module) if not n.startswith("_") and not inspect.ismodule(getattr(module, n))]
    return list(names)


@pytest.mark.parametrize("name", MODULES)
def test_every_public_name_is_in_the_api_reference(site, name):
    module = importlib.import_module(name)
    page = "cpet" if name == "cpet" else name.split(".", 1)[1]
    html = (site / "api" / page / "index.html").read_text()
    missing = []
    for attr in _public(module):
        obj = getattr(module, attr)
        ids = {f"{name}.{attr}"}
        if hasattr(obj, "__module__") and hasattr(obj, "__qualname__"):
            ids.add(f"{obj.__module__}.{obj.__qualname__}")
        if not any(f'id="{i}"' in html for i in ids):
            missing.append(attr)
    assert not missing, f"api/{page}: no entry for {missing}"


def test_guide_and_results_pages_are_built(site):
    for page in ("guide/problem", "guide/time-scaling", "guide/starts", "guide/strategies", "guide/shooting", "guide/certificate",
                 "guide/discrete", "guide/maxmin", "guide/pid", "guide/sweeps", "guide/feedback",
                 "reproduction", "zoo", "strategies", "performance", "studies", "maxmin", "feedback"):
        assert (site / page / "index.html").exists(), page
    assert "Solution.sample" in (site / "api" / "cpet" / "index.html").read_text()
