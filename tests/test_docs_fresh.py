"""The results pages are fresh: regenerated from their stored JSON, they match what is committed.

Every page (or page section) that a study can rebuild without solving is rebuilt into a temporary
directory and compared with the committed text line by line — so every value must agree to the
digits it is printed with — ignoring only the ``Generated YYYY-MM-DD by …`` line.  A page that
fails here was edited by hand or not regenerated after its generator changed: rerun the command
in the message.

The attainability section of docs/maxmin.md is rebuilt by benchmarks/attainability_tests.py from
benchmarks/results/attainability.json.

docs/reproduction.md is rebuilt from the records ``cpet study reproduction --stored`` kept in
benchmarks/results/reproduction.json, docs/performance.md by benchmarks/make_performance_doc.py from
benchmarks/results.  Not checked here: docs/strategies*.md (their JSON is not stored in the repository),
except the sections that compare the exact penalty's two rules and the four strategies.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import shutil
from pathlib import Path

import pytest

from cpet.studies.pages import without_generated

ROOT = Path(__file__).resolve().parents[1]


def _run(module: str, argv: list[str]) -> str:
    mod = importlib.import_module(f"cpet.studies.{module}")
    ap = argparse.ArgumentParser()
    mod.parser(ap)
    return mod.run(ap.parse_args(argv))


def _same(fresh: Path, committed: Path, command: str) -> None:
    name = committed.relative_to(ROOT) if committed.is_relative_to(ROOT) else committed.name
    new, old = without_generated(fresh.read_text()).splitlines(), without_generated(committed.read_text()).splitlines()
    for i, (a, b) in enumerate(zip(new, old)):
        assert a == b, (f"{name} line {i + 1} differs from its regeneration:\n"
                        f"  committed:   {b}\n  regenerated: {a}\nrun: {command}")
    assert len(new) == len(old), f"{name}: {len(old)} lines, regenerated {len(new)}; run: {command}"


@pytest.fixture
def at_root(monkeypatch):
    monkeypatch.chdir(ROOT)          # the generators read benchmarks/results/ relative to the repository


STUDIES = [
    ("robot_p", "results/robot_p/robot_p_study.json", "results/robot_p", "robot_p_study.md",
     "cpet study robot-p --from-json results/robot_p/robot_p_study.json --markdown docs/maxmin.md"),
    ("windshear", "results/windshear_continuous/windshear_study.json", "results/windshear_continuous",
     "windshear_study.md", "cpet study windshear --from-json results/windshear_continuous/windshear_study.json "
                           "--out results/windshear_continuous --markdown docs/maxmin.md"),
    ("windshear", "results/windshear_as_printed/windshear_study.json", "results/windshear_as_printed",
     "windshear_study.md", "cpet study windshear --from-json results/windshear_as_printed/windshear_study.json "
                           "--out results/windshear_as_printed --markdown docs/maxmin.md"),
]


@pytest.mark.parametrize("module, source, folder, table, command", STUDIES, ids=[s[2] for s in STUDIES])
def test_maxmin_sections_are_fresh(module, source, folder, table, command, tmp_path, at_root):
    page = tmp_path / "maxmin.md"
    shutil.copy(ROOT / "docs" / "maxmin.md", page)
    _run(module, ["--from-json", source, "--out", str(tmp_path / "out"), "--markdown", str(page)])
    _same(page, ROOT / "docs" / "maxmin.md", command)
    _same(tmp_path / "out" / table, ROOT / folder / table, command)


def test_feedback_page_is_fresh(tmp_path, at_root):
    _run("feedback", ["--markdown-only", "--json", "docs/feedback.json", "--md", str(tmp_path / "feedback.md")])
    _same(tmp_path / "feedback.md", ROOT / "docs" / "feedback.md", "cpet study feedback --markdown-only")


def test_performance_page_is_fresh(tmp_path, at_root):
    spec = importlib.util.spec_from_file_location("make_performance_doc", ROOT / "benchmarks" / "make_performance_doc.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    mod.main(["--out", str(tmp_path / "performance.md")])
    _same(tmp_path / "performance.md", ROOT / "docs" / "performance.md", "python benchmarks/make_performance_doc.py")


def test_zoo_page_is_fresh(tmp_path, at_root):
    if not (ROOT / "benchmarks" / "results" / "zoo.json").exists():
        pytest.skip("benchmarks/results/zoo.json is not stored")
    _run("zoo", ["--from-json", "benchmarks/results/zoo.json", "--p-study", "benchmarks/results/zoo_p50.json",
                 "--markdown", str(tmp_path / "zoo.md")])
    _same(tmp_path / "zoo.md", ROOT / "docs" / "zoo.md",
          "cpet zoo --from-json benchmarks/results/zoo.json --p-study benchmarks/results/zoo_p50.json "
          "--markdown docs/zoo.md")


def test_attainability_section_is_fresh(tmp_path, at_root):
    """The docs/maxmin.md section of benchmarks/attainability_tests.py, rebuilt from its stored JSON."""
    spec = importlib.util.spec_from_file_location("attainability_tests", ROOT / "benchmarks" / "attainability_tests.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    page = tmp_path / "maxmin.md"
    shutil.copy(ROOT / "docs" / "maxmin.md", page)
    mod.main(["--json", "benchmarks/results/attainability.json", "--markdown", str(page)])
    _same(page, ROOT / "docs" / "maxmin.md", mod.COMMAND)


def test_reproduction_page_is_fresh(tmp_path, at_root):
    _run("reproduction", ["benchmarks/results/reproduction.json", "--out", str(tmp_path / "reproduction.md")])
    _same(tmp_path / "reproduction.md", ROOT / "docs" / "reproduction.md",
          "cpet study reproduction benchmarks/results/reproduction.json")


def test_a_changed_number_is_caught(tmp_path, at_root):
    """The check itself: one digit changed in a committed page fails with the line and the command."""
    page = tmp_path / "maxmin.md"
    page.write_text((ROOT / "docs" / "maxmin.md").read_text().replace("| 502.29 | 25.97 |", "| 502.30 | 25.97 |"))
    fresh = tmp_path / "fresh.md"
    shutil.copy(page, fresh)
    _run("windshear", ["--from-json", "results/windshear_continuous/windshear_study.json", "--out",
                       str(tmp_path / "out"), "--markdown", str(fresh)])
    with pytest.raises(AssertionError, match=r"maxmin.md line \d+ differs(.|\n)*committed: .*502.30(.|\n)*regenerated: .*502.29"):
        _same(fresh, page, "cpet study windshear ...")


def test_exact_penalty_rules_section_is_fresh(tmp_path, at_root):
    page = tmp_path / "strategies.md"
    shutil.copy(ROOT / "docs" / "strategies.md", page)
    _run("exact_penalty_rules", ["--from-json", "benchmarks/results/exact_penalty_rules.json",
                                 "--markdown", str(page)])
    from cpet.studies.exact_penalty_rules import COMMAND
    _same(page, ROOT / "docs" / "strategies.md", COMMAND)


def test_four_strategies_section_is_fresh(tmp_path, at_root):
    page = tmp_path / "strategies.md"
    shutil.copy(ROOT / "docs" / "strategies.md", page)
    _run("four_strategies", ["--from-json", "benchmarks/results/four_strategies.json", "--markdown", str(page)])
    from cpet.studies.four_strategies import COMMAND
    _same(page, ROOT / "docs" / "strategies.md", COMMAND)
