"""Solution.save / Solution.load: lossless round trip, and clear errors for bad files.

The round trip is checked for every fast example of the registry (the set
``cpet reproduce`` runs by default) solved on a coarse grid (p = 3: the
record has the same fields and shapes whatever p is, and the whole fast set
then costs about 10 CPU-seconds instead of about 100), and — marked slow —
for every example at its reproduction settings.  Every number must come back
bit-identical (compared as raw IEEE-754 bytes, so -0.0, NaN and inf count).
"""

from __future__ import annotations

import json
from dataclasses import fields

import numpy as np
import pytest

from cpet import Solution, SolutionFileError, Status
from cpet.examples import EXAMPLES, fast_set
from cpet.solution import FORMAT_VERSION

ROUND_TRIP_P = 3
_SOLVED: dict = {}


def solved(name: str, p: int | None = ROUND_TRIP_P) -> Solution:
    """Each example is solved once per test session and grid size."""
    if (name, p) not in _SOLVED:
        _SOLVED[name, p] = EXAMPLES[name].reproduce(p=p)[1]
    return _SOLVED[name, p]


def assert_bit_identical(a, b, where: str) -> None:
    """Recursive equality with floats and arrays compared bit for bit."""
    if isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray), where
        assert a.shape == b.shape and a.dtype == b.dtype, where
        assert a.tobytes() == b.tobytes(), where
    elif isinstance(a, float):
        assert isinstance(b, float) and np.float64(a).tobytes() == np.float64(b).tobytes(), f"{where}: {a!r} != {b!r}"
    elif isinstance(a, dict):
        assert list(a) == list(b), where
        for k in a:
            assert_bit_identical(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            assert_bit_identical(x, y, f"{where}[{i}]")
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


def check_round_trip(sol: Solution, tmp_path) -> None:
    path = sol.save(tmp_path / "s.json")
    back = Solution.load(path)
    for f in fields(Solution):
        if f.name == "problem":
            continue
        assert_bit_identical(getattr(sol, f.name), getattr(back, f.name), f.name)
    assert back.status is sol.status and isinstance(back.status, Status)
    assert back.problem is None  # functions are not saved
    again = back.save(tmp_path / "again.json")
    assert again.read_bytes() == path.read_bytes()  # save ∘ load is the identity on files


@pytest.mark.parametrize("name", fast_set())
def test_round_trip_is_bit_identical(name, tmp_path):
    check_round_trip(solved(name), tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("name", list(EXAMPLES))
def test_round_trip_every_example_at_reproduction_settings(name, tmp_path):
    check_round_trip(solved(name, p=None), tmp_path)


def test_non_finite_numbers_round_trip(tmp_path):
    """NaN, ±inf and -0.0 anywhere in the record survive (the file stays strict JSON)."""
    from dataclasses import replace

    sol = solved(fast_set()[0])
    odd = replace(sol, cost=float("-inf"), extra={**sol.extra, "odd": [float("nan"), -0.0, float("inf")]},
                  x=np.where(np.arange(sol.x.size).reshape(sol.x.shape) == 0, np.nan, sol.x))
    path = odd.save(tmp_path / "odd.json")
    json.loads(path.read_text(), parse_constant=lambda c: pytest.fail(f"non-standard JSON constant {c}"))
    back = Solution.load(path)
    assert_bit_identical(odd.extra, back.extra, "extra")
    assert back.cost == float("-inf") and back.x.tobytes() == odd.x.tobytes()


# -- bad files ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def good_text(tmp_path_factory) -> str:
    path = solved(fast_set()[0]).save(tmp_path_factory.mktemp("io") / "good.json")
    return path.read_text()


def _write(tmp_path, text) -> str:
    path = tmp_path / "bad.json"
    path.write_text(text)
    return str(path)


def _edit(good_text, change) -> str:
    data = json.loads(good_text)
    change(data)
    return json.dumps(data)


def test_truncated_file(tmp_path, good_text):
    with pytest.raises(SolutionFileError, match="damaged or truncated"):
        Solution.load(_write(tmp_path, good_text[: len(good_text) // 2]))


def test_empty_file(tmp_path):
    with pytest.raises(SolutionFileError, match="not valid JSON"):
        Solution.load(_write(tmp_path, ""))


def test_binary_garbage_file(tmp_path):
    path = tmp_path / "bin.json"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe")
    with pytest.raises(SolutionFileError, match="not valid JSON"):
        Solution.load(path)


def test_not_a_solution_file(tmp_path):
    with pytest.raises(SolutionFileError, match="not a cpet solution file"):
        Solution.load(_write(tmp_path, json.dumps([1, 2, 3])))
    with pytest.raises(SolutionFileError, match="not a cpet solution file"):
        Solution.load(_write(tmp_path, json.dumps({"format": "something-else", "version": FORMAT_VERSION})))


def test_version_mismatch(tmp_path, good_text):
    text = _edit(good_text, lambda d: d.update(version=FORMAT_VERSION + 1))
    with pytest.raises(SolutionFileError, match=f"format version {FORMAT_VERSION + 1}.*reads version {FORMAT_VERSION}"):
        Solution.load(_write(tmp_path, text))


@pytest.mark.parametrize("damage", [
    lambda d: d.pop("x"),                                         # a required field is missing
    lambda d: d.update(status="NOT_A_STATUS"),                    # an unknown status
    lambda d: d["x"].update(shape=[1, 1]),                        # array data does not fit its shape
    lambda d: d.update(t=3.0),                                    # an array field that is not an array
    lambda d: d["x"].update(shape=[len(d["names"]["states"]) + 1, -1]),  # shape inconsistent with the names
], ids=["missing-field", "bad-status", "bad-shape", "not-an-array", "wrong-state-count"])
def test_damaged_fields(tmp_path, good_text, damage):
    with pytest.raises(SolutionFileError, match="damaged"):
        Solution.load(_write(tmp_path, _edit(good_text, damage)))


def test_missing_file(tmp_path):
    with pytest.raises(SolutionFileError, match="cannot read"):
        Solution.load(tmp_path / "nowhere.json")
