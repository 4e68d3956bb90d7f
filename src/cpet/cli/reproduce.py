"""``cpet list`` and ``cpet reproduce``: the thesis examples, solved and compared."""

from __future__ import annotations

import json
import math
import sys

from ..errors import CpetError
from .common import EXIT_FAILED, EXIT_OK, UsageError, console, error, json_safe, out_dir, write_text
from .outputs import save_interrupted, write_outputs
from .progress import Progress

__all__ = ["cmd_list", "cmd_reproduce", "selected_examples", "LEGEND"]

LEGEND = ("thesis: the value the thesis publishes; reference: an independent value of the same parameterized "
          "problem (its source in `cpet list`), on equal intervals unless it says otherwise — with time scaling "
          "cpet may beat both; cpet: the cost recomputed by the independent re-simulation; max violation: the "
          "largest violation it found between grid points.")


def cmd_list(args) -> int:
    """``cpet list``: one line per example (name, fast/slow, published value, summary, source)."""
    from ..examples import EXAMPLES

    width = max((len(n) for n in EXAMPLES), default=8)
    for name, ex in EXAMPLES.items():
        if callable(ex.thesis_value):
            value = "thesis (simulated)"
        elif ex.thesis_value is not None:
            value = f"thesis {ex.thesis_value:.10g}"
        elif ex.reference_value is not None:
            value = f"ref {ex.reference():.10g}"
        else:
            value = "—"
        tag = "fast" if ex.fast else "slow"
        print(f"{name:<{width}}  {tag}  {value:<22}  {ex.summary}  [{ex.source}]")
    return EXIT_OK


def selected_examples(args) -> list[str]:
    """The example names a ``reproduce`` invocation runs, validated."""
    from ..examples import EXAMPLES, fast_set, get

    if args.all and args.names:
        raise UsageError("give example names or --all, not both")
    names = list(EXAMPLES) if args.all else (list(args.names) or fast_set())
    for name in names:
        get(name)  # ProblemError listing the known names
    if len(set(names)) != len(names):
        raise UsageError(f"an example is named twice in {names}")
    return names


def _label(value) -> str | None:
    if value is None:
        return None
    return value if isinstance(value, str) else getattr(value, "name", type(value).__name__)


def _progress_strategy(ex, args) -> str | None:
    """The strategy name shown in progress lines (resolved as ``solve`` will resolve it)."""
    from ..problem import Problem
    from ..strategies import strategy_from

    label = _label(args.strategy or ex.strategy)
    if label is not None:
        return label
    try:
        problem = ex.problem()
    except Exception:  # noqa: BLE001 - only a label; the solve reports real errors
        return None
    return strategy_from(None, problem).name if isinstance(problem, Problem) else None


def _error_record(ex, exc: Exception) -> dict:
    return {"name": ex.name, "sense": ex.sense, "value": None, "thesis_value": None,
            "reference_value": None, "success": False, "status": "ERROR",
            "error": f"{type(exc).__name__}: {exc}", "max_violation": None, "terminal_error": None,
            "solve_seconds": None, "build_seconds": None, "strategy": _label(ex.strategy), "p": None, "extra": {}}


def _reproduce_one(ex, args, progress):
    """(record, Solution or None) of one example; a crash becomes an ERROR record."""
    from ..reproduce import reproduce

    try:
        with progress.task(ex.name, _progress_strategy(ex, args) if progress.enabled else None) as callback:
            return reproduce(ex, p=args.p, strategy=args.strategy, nlp=args.nlp, callback=callback,
                             inner_check=args.inner_check, formulation=args.formulation)
    except CpetError as exc:
        if isinstance(exc, (ValueError,)):
            raise UsageError(f"{ex.name}: {exc}") from exc
        raise
    except Exception as exc:  # noqa: BLE001 - one broken example must not hide the others
        if args.debug:
            raise
        error(f"{ex.name}: {type(exc).__name__}: {exc}")
        return _error_record(ex, exc), None


def cmd_reproduce(args) -> int:
    """``cpet reproduce``: solve examples, print the table, write records and outputs."""
    from ..examples import get
    from ..solution import Status
    from .solve import check_solver_names

    names = selected_examples(args)
    check_solver_names(args)
    out = console()
    progress = Progress(out, sys.stdout.isatty())
    directory = out_dir(args.out)
    records, interrupted = [], False
    for name in names:
        rec, sol = _reproduce_one(get(name), args, progress)
        records.append(rec)
        if sol is not None and sol.status is Status.INTERRUPTED:
            save_interrupted(sol, None if directory is None else directory / name)
            interrupted = True
            break
        if directory is not None and sol is not None:
            write_outputs(sol, directory / name)
    out.print(records_table(records))
    out.print(LEGEND, markup=False)
    _write_record_files(records, args, directory, out)
    if interrupted:
        return EXIT_FAILED
    return EXIT_OK if all(r.get("success") for r in records) else EXIT_FAILED


def _write_record_files(records, args, directory, out) -> None:
    from ..report import reproduction_markdown

    if args.json:
        path = write_text(args.json, json.dumps(json_safe(records), indent=2, ensure_ascii=False) + "\n", "--json")
        out.print(f"records written to {path}")
    if args.markdown:
        path = write_text(args.markdown, reproduction_markdown(json_safe(records)), "--markdown")
        out.print(f"reproduction table written to {path}")
    if directory is not None:
        out.print(f"solutions, figures and reports written under {directory}/<example>/")


def records_table(records):
    from rich.table import Table

    def num(v, digits=8):
        return "—" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{digits}g}"

    table = Table(title="cpet reproduction")
    for col in ("example", "thesis", "reference", "cpet", "max violation", "terminal error", "seconds", "status"):
        table.add_column(col, justify="left" if col in ("example", "status") else "right")
    for r in records:
        ok = r.get("success")
        seconds = r.get("total_seconds") or (r.get("solve_seconds") or 0.0) + (r.get("build_seconds") or 0.0)
        table.add_row(r["name"], num(r.get("thesis_value")), num(r.get("reference_value")), num(r.get("value"), 10),
                      num(r.get("max_violation"), 3), num(r.get("terminal_error"), 3), f"{seconds:.2f}",
                      "[green]solved[/]" if ok else f"[red]{r.get('status', 'failed')}[/]")
    return table
