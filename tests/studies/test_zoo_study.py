"""``cpet zoo --update``: one problem's row solved again in the stored run, every other row kept."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

from cpet.errors import OptionsError
from cpet.studies import zoo as study

STORED = Path(__file__).resolve().parents[2] / "benchmarks" / "results" / "zoo.json"


def _row(name: str, cost: float) -> dict:
    result = {"status": "SUCCESS", "cost": cost, "max_violation": 0.0, "terminal_error": 0.0, "T": 1.0, "nit": 1,
              "seconds": 0.5, "message": "", "starts": []}
    return {"name": name, "P": 20, "published": 1.0, "features": [], "default": result, "equal": dict(result)}


def test_update_replaces_the_rows_of_the_solved_problems_only():
    earlier = {"p": None, "measured": "2026-01-01", "note": "n", "rows": [_row("a", 1.0), _row("b", 2.0), _row("c", 3.0)]}
    out = study.updated(earlier, [_row("b", 1.5), _row("d", 4.0)], None, "2026-02-02")
    assert [r["name"] for r in out["rows"]] == ["a", "b", "c", "d"]
    assert [r["default"]["cost"] for r in out["rows"]] == [1.0, 1.5, 3.0, 4.0]
    assert [r.get("measured") for r in out["rows"]] == [None, "2026-02-02", None, "2026-02-02"]
    assert (out["measured"], out["note"], out["p"]) == ("2026-01-01", "n", None)
    assert [r["default"]["cost"] for r in earlier["rows"]] == [1.0, 2.0, 3.0]      # the stored run is not changed
    with pytest.raises(OptionsError, match=r"--update: the stored run was made with --p None, this one with --p 50"):
        study.updated(earlier, [_row("b", 1.5)], 50, "2026-02-02")


def test_the_page_names_a_row_measured_on_another_date():
    data = json.loads(STORED.read_text())
    name = data["rows"][0]["name"]
    out = study.updated(data, [dict(data["rows"][0], measured="2099-01-01")], data["p"], "2099-01-01")
    page = study.markdown(out["rows"], run={k: out[k] for k in ("measured", "python", "machine")})
    assert f"Measured on another date: {name} (2099-01-01)." in page
    assert "Measured on another date" not in study.markdown(data["rows"], run={"measured": data["measured"]})


def test_update_without_a_stored_run_fails_before_any_solve(tmp_path):
    args = study.parser(argparse.ArgumentParser()).parse_args(
        ["--only", "goddard", "--update", "--json", str(tmp_path / "none.json")])
    with pytest.raises(OptionsError, match=r"--update: no stored run at .*none.json"):
        study.run(args)
    (tmp_path / "p50.json").write_text(json.dumps({"p": 50, "rows": []}))
    args = study.parser(argparse.ArgumentParser()).parse_args(
        ["--only", "goddard", "--update", "--json", str(tmp_path / "p50.json")])
    with pytest.raises(OptionsError, match=r"stored run was made with --p 50, this one with --p None"):
        study.run(args)
