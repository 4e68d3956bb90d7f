"""The ``cpet`` command: list, reproduce, solve, show, plot and sweep.

Exit codes: 0 success; 1 a solve failed (or was interrupted); 2 bad usage or
bad input, with one line on stderr (``--debug`` shows the traceback).

``cpet solve FILE.py[:FACTORY]`` imports FILE.py and calls FACTORY (default
``problem``) with no arguments.  It must return a :class:`cpet.Problem`, or a
pair ``(Problem, ControlGrid)``; ``--p`` overrides the grid's number of
intervals.  Example file::

    from cpet import Problem

    def problem():
        return Problem(states=["x"], controls=["u"], x0=[1.0], T=1.0,
                       dynamics=lambda t, x, u, p: [-x[0] + u[0]],
                       running_cost=lambda t, x, u, p: x[0] ** 2 + u[0] ** 2)

Progress (one line per outer step of the strategy) is shown while solving
when stdout is a terminal.  Ctrl-C during a solve keeps the best iterate,
saves it as a Solution file and says where.

This is the only module of cpet that prints.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import importlib.util
import json
import logging
import math
import re
import sys
from pathlib import Path

from .errors import ProblemError, SolutionFileError

__all__ = ["main", "build_parser", "UsageError", "load_user_problem", "write_outputs", "format_step"]

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2
STEP_KEYS = (("delta", "δ"), ("eps", "ε"), ("gamma", "γ"), ("cost", "cost"), ("violation", "violation"),
             ("nit", "iterations"))  # row keys of the strategies and how progress shows them


class UsageError(Exception):
    """Bad usage or bad input: ``main`` prints the message on one line and exits 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage block
        raise UsageError(f"{message} (see '{self.prog} --help')")


def _console():
    from rich.console import Console

    terminal = sys.stdout.isatty()
    return Console(width=None if terminal else 140, highlight=False, soft_wrap=not terminal)


def _err(message: str) -> None:
    print("cpet: error: " + " ".join(str(message).split()), file=sys.stderr)


# -- progress ------------------------------------------------------------------------------
def format_step(label: str, strategy: str | None, row: dict) -> str:
    """One progress line for an outer-step row: strategy, δ/ε/γ, cost, violation, iterations."""
    parts = [label] + ([strategy] if strategy else []) + [f"step {row.get('step', '?')}"]
    for key, shown in STEP_KEYS:
        v = row.get(key)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            parts.append(f"{shown} {v:.4g}")
    return " · ".join(parts)


class Progress:
    """A spinner while solving and a printed line per outer step; silent when stdout is not a TTY."""

    def __init__(self, console, enabled: bool):
        self.console, self.enabled = console, enabled

    @contextlib.contextmanager
    def task(self, label: str, strategy: str | None):
        """Context yielding the ``callback`` for ``solve`` (None when progress is off)."""
        if not self.enabled:
            yield None
            return

        def callback(row: dict) -> None:
            self.console.print("  " + format_step(label, strategy, row), markup=False)

        with self.console.status(f"solving {label} …"):
            yield callback


class _StepRelay(logging.Handler):
    """Feeds the outer-step rows that ``solve`` logs (logger ``cpet.solve``) to a callback.

    Used by ``reproduce``, whose ``Example.reproduce`` takes no callback.
    """

    def __init__(self, callback):
        super().__init__(logging.INFO)
        self.callback = callback

    def emit(self, record: logging.LogRecord) -> None:
        row = record.args if isinstance(record.args, dict) else None
        if row is not None and str(record.msg).startswith("outer step"):
            self.callback(row)


@contextlib.contextmanager
def _relay(callback):
    if callback is None:
        yield
        return
    logger = logging.getLogger("cpet.solve")
    handler, level = _StepRelay(callback), logger.level
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    try:
        yield
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)


# -- argument types ----------------------------------------------------------------------------
def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer; give a whole number ≥ 1") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} must be ≥ 1")
    return value


def _scalar(text: str):
    """A sweep value: int, float, true/false, or the text itself."""
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(text.lower(), text)


def parse_param(text: str) -> tuple[str, list]:
    """``NAME=V1,V2,...`` -> (NAME, [V1, V2, ...])."""
    name, sep, values = text.partition("=")
    name = name.strip()
    items = [v.strip() for v in values.split(",")]
    if not sep or not name.isidentifier() or not values.strip() or any(v == "" for v in items):
        raise UsageError(f"--param {text!r}: write NAME=V1,V2,... with a name and non-empty values, e.g. --param p=10,20,40")
    return name, [_scalar(v) for v in items]


def _check_address(text: str | None) -> None:
    if text is None:
        return
    m = re.fullmatch(r"tcp://([^:/\s]+):(\d{1,5})", text)
    if m is None or not 0 < int(m.group(2)) < 65536:
        raise UsageError(f"--address {text!r}: give a Dask scheduler address tcp://HOST:PORT, e.g. tcp://127.0.0.1:8786")


def _check_solver_names(args) -> None:
    """Fail early (exit 2) on an unknown --strategy or --nlp."""
    from .nlp import backend
    from .strategies import strategy_from

    if getattr(args, "strategy", None) is not None:
        strategy_from(args.strategy)
    if getattr(args, "nlp", None) is not None:
        backend(args.nlp)


# -- outputs -------------------------------------------------------------------------------------
def write_outputs(solution, directory) -> dict:
    """Write ``solution.json``, the figures (PNG) and ``report.html`` into ``directory``.

    Returns {"solution": path, "figures": [paths], "report": path}.
    """
    from .plot import figures as make_figures
    from .plot import save_figures
    from .report import write_report

    directory = Path(directory)
    sol_path = solution.save(directory / "solution.json")
    figs = make_figures(solution)
    fig_paths = save_figures(figs, directory)
    report = write_report(solution, directory / "report.html", figures=figs)
    return {"solution": sol_path, "figures": fig_paths, "report": report}


def _out_dir(text: str | None) -> Path | None:
    """The --out directory, checked before any solving starts."""
    if text is None:
        return None
    out = Path(text)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {text}: exists and is not a directory; give a directory (it is created if missing)")
    return out


def _save_interrupted(solution, out: Path | None) -> Path:
    """Save the best iterate of an interrupted solve; say where on stderr."""
    target = (out / "solution.json") if out is not None else Path(f"{solution.problem_name}-interrupted.json")
    path = solution.save(target)
    print(f"cpet: interrupted; the best iterate so far is saved to {path}", file=sys.stderr)
    return path


def _json_safe(value):
    """Records as strict JSON: non-finite floats become null."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if hasattr(value, "tolist"):
        return _json_safe(value.tolist())
    return value


def _write_text(path: str, text: str, what: str) -> Path:
    target = Path(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise UsageError(f"{what} {path}: cannot write ({exc.strerror}); give a writable path") from exc
    return target


# -- cpet list ---------------------------------------------------------------------------------------
def cmd_list(args) -> int:
    """``cpet list``: one line per example (name, fast/slow, published value, summary, source)."""
    from .examples import EXAMPLES

    width = max((len(n) for n in EXAMPLES), default=8)
    for name, ex in EXAMPLES.items():
        reference = ex.reference() if ex.thesis_value is None else None
        if ex.thesis_value is not None:
            value = f"thesis {ex.thesis_value:.10g}"
        elif reference is not None:
            value = f"ref {reference:.10g}"
        else:
            value = "—"
        tag = "fast" if ex.fast else "slow"
        print(f"{name:<{width}}  {tag}  {value:<22}  {ex.summary}  [{ex.source}]")
    return EXIT_OK


# -- cpet reproduce ------------------------------------------------------------------------------------
def selected_examples(args) -> list[str]:
    """The example names a ``reproduce`` invocation runs, validated."""
    from .examples import EXAMPLES, fast_set, get

    if args.all and args.names:
        raise UsageError("give example names or --all, not both")
    names = list(EXAMPLES) if args.all else (list(args.names) or fast_set())
    for name in names:
        get(name)  # ProblemError listing the known names
    if len(set(names)) != len(names):
        raise UsageError(f"an example is named twice in {names}")
    return names


def _strategy_label(value) -> str | None:
    if value is None:
        return None
    return value if isinstance(value, str) else getattr(value, "name", type(value).__name__)


def _error_record(ex, exc: Exception) -> dict:
    return {"name": ex.name, "sense": ex.sense, "value": None, "thesis_value": ex.thesis_value,
            "reference_value": ex.reference_value, "success": False, "status": "ERROR",
            "error": f"{type(exc).__name__}: {exc}", "max_violation": None, "terminal_error": None,
            "solve_seconds": None, "build_seconds": None, "strategy": _strategy_label(ex.strategy),
            "p": None, "extra": {}}


def _progress_strategy(ex, args) -> str | None:
    """The strategy name shown in progress lines (resolved as ``solve`` will resolve it)."""
    label = _strategy_label(args.strategy or ex.strategy)
    if label is not None or ex.runner is not None:
        return label
    from .strategies import strategy_from

    try:
        return strategy_from(None, ex.problem()).name
    except Exception:  # noqa: BLE001 - only a label; the solve reports real errors
        return None


def _reproduce_one(ex, args, progress):
    """(record, Solution or None) of one example; a crash becomes an ERROR record."""
    label = _progress_strategy(ex, args) if progress.enabled else None
    try:
        with progress.task(ex.name, label) as callback, _relay(callback):
            return ex.reproduce(p=args.p, strategy=args.strategy, nlp=args.nlp)
    except ProblemError as exc:
        raise UsageError(f"{ex.name}: {exc}") from exc
    except Exception as exc:  # noqa: BLE001 - one broken example must not hide the others
        if args.debug:
            raise
        _err(f"{ex.name}: {type(exc).__name__}: {exc}")
        return _error_record(ex, exc), None


def cmd_reproduce(args) -> int:
    """``cpet reproduce``: solve examples, print the table, write records and outputs."""
    from .examples import get
    from .solution import Status

    names = selected_examples(args)
    _check_solver_names(args)
    console = _console()
    progress = Progress(console, sys.stdout.isatty())
    out = _out_dir(args.out)
    records, interrupted = [], False
    for name in names:
        rec, sol = _reproduce_one(get(name), args, progress)
        records.append(rec)
        if sol is not None and sol.status is Status.INTERRUPTED:
            _save_interrupted(sol, None if out is None else out / name)
            interrupted = True
            break
        if out is not None and sol is not None:
            write_outputs(sol, out / name)
    console.print(_records_table(records))
    _write_record_files(records, args, out, console)
    if interrupted:
        return EXIT_FAILED
    return EXIT_OK if all(r.get("success") for r in records) else EXIT_FAILED


def _write_record_files(records, args, out, console) -> None:
    from .report import reproduction_markdown

    if args.json:
        path = _write_text(args.json, json.dumps(_json_safe(records), indent=2, ensure_ascii=False) + "\n", "--json")
        console.print(f"records written to {path}")
    if args.markdown:
        path = _write_text(args.markdown, reproduction_markdown(_json_safe(records)), "--markdown")
        console.print(f"reproduction table written to {path}")
    if out is not None:
        console.print(f"solutions, figures and reports written under {out}/<example>/")


def _records_table(records):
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


# -- cpet solve ----------------------------------------------------------------------------------------
def _split_spec(spec: str) -> tuple[str, str]:
    head, sep, tail = spec.rpartition(":")
    if sep and head and tail.isidentifier():
        return head, tail
    return spec, "problem"


def _import_file(path: Path):
    spec = importlib.util.spec_from_file_location(f"cpet_user_{abs(hash(str(path.resolve())))}", path)
    if spec is None or spec.loader is None:
        raise UsageError(f"{path}: not a Python file; give a .py file that defines the problem factory")
    module = importlib.util.module_from_spec(spec)
    folder = str(path.resolve().parent)
    sys.path.insert(0, folder)
    try:
        spec.loader.exec_module(module)
    except SyntaxError as exc:
        raise UsageError(f"{path}:{exc.lineno}: syntax error: {exc.msg}") from exc
    except ProblemError as exc:
        raise UsageError(f"{path}: {exc}") from exc
    except Exception as exc:
        raise UsageError(f"{path}: importing it raised {type(exc).__name__}: {exc}") from exc
    finally:
        with contextlib.suppress(ValueError):
            sys.path.remove(folder)
    return module


def load_user_problem(spec: str):
    """Import ``FILE.py[:FACTORY]`` and call the factory; return (Problem, ControlGrid or None).

    Raises UsageError naming the file and what to fix.
    """
    from .grid import ControlGrid
    from .problem import Problem

    file, factory = _split_spec(spec)
    path = Path(file)
    if not path.is_file():
        raise UsageError(f"{file}: no such file; give the path of a Python file that defines {factory}()")
    fn = getattr(_import_file(path), factory, None)
    if not callable(fn):
        raise UsageError(f"{file}: no function {factory!r}; define `def {factory}():` returning a cpet Problem, "
                         f"or name the factory: {file}:NAME")
    try:
        result = fn()
    except ProblemError as exc:
        raise UsageError(f"{file}:{factory}(): {exc}") from exc
    except Exception as exc:
        raise UsageError(f"{file}:{factory}() raised {type(exc).__name__}: {exc}") from exc
    if isinstance(result, Problem):
        return result, None
    if (isinstance(result, (tuple, list)) and len(result) == 2 and isinstance(result[0], Problem)
            and isinstance(result[1], ControlGrid)):
        return result[0], result[1]
    raise UsageError(f"{file}:{factory}() returned {type(result).__name__}; return a cpet Problem "
                     "or a pair (Problem, ControlGrid)")


def _grid_for(grid, p):
    from .grid import ControlGrid

    if grid is None:
        return ControlGrid() if p is None else ControlGrid(p=p)
    if p is None:
        return grid
    return ControlGrid(p=p, family=grid.family, time_scaling=grid.time_scaling, scheme=grid.scheme)


def cmd_solve(args) -> int:
    """``cpet solve``: solve the user's problem from a Python file."""
    from .solution import Status
    from .solve import solve
    from .strategies import strategy_from

    problem, grid = load_user_problem(args.file)
    _check_solver_names(args)
    out = _out_dir(args.out)
    grid = _grid_for(grid, args.p)
    strategy = strategy_from(args.strategy, problem)
    console = _console()
    progress = Progress(console, sys.stdout.isatty())
    with progress.task(problem.name, strategy.name) as callback:
        sol = solve(problem, grid, strategy, args.nlp or "slsqp", callback=callback)
    console.print(sol.summary(), markup=False)
    if sol.status is Status.INTERRUPTED:
        _save_interrupted(sol, out)
        return EXIT_FAILED
    if out is not None:
        paths = write_outputs(sol, out)
        console.print(f"saved {paths['solution']}, {len(paths['figures'])} figures and {paths['report']}", markup=False)
    return EXIT_OK if sol.success else EXIT_FAILED


# -- cpet show / plot ---------------------------------------------------------------------------------------
def _load(path: str):
    from .solution import Solution

    try:
        return Solution.load(path)  # SolutionFileError -> exit 2
    except UnicodeDecodeError as exc:  # a binary file; Solution.load lets this through
        raise UsageError(f"{path}: not a text file, so not a cpet solution file ({exc.reason})") from exc


def cmd_show(args) -> int:
    """``cpet show``: summary and verification table of a saved solution."""
    from rich.table import Table

    sol = _load(args.solution)
    console = _console()
    console.print(sol.summary(), markup=False)
    ver = sol.verification
    table = Table(title="verification (independent re-simulation)")
    for col in ("item", "value", "at t"):
        table.add_column(col, justify="left" if col == "item" else "right")
    for name, c in ver.get("constraints", {}).items():
        table.add_row(f"max {name}(t)", f"{c.get('max', math.nan):.6g}", f"{c.get('t', math.nan):.6g}")
    for name, e in ver.get("terminal_errors", {}).items():
        table.add_row(f"{name}(T) − target", f"{e:.3g}", f"{ver.get('T', math.nan):.6g}")
    for name, v in ver.get("canonical", {}).items():
        table.add_row(f"canonical {name}", f"{v:.6g}", "")
    table.add_row("max violation", f"{sol.max_violation:.3g}", "")
    console.print(table)
    return EXIT_OK


def cmd_plot(args) -> int:
    """``cpet plot``: the figures of a saved solution as PNG files."""
    sol = _load(args.solution)
    from .plot import plot_solution  # matplotlib only once the file is known to be good

    out = _out_dir(args.out) or Path(args.solution).resolve().parent
    for path in plot_solution(sol, out):
        print(path)
    return EXIT_OK


# -- cpet sweep -------------------------------------------------------------------------------------------------
def cmd_sweep(args) -> int:
    """``cpet sweep``: parse the parameter grid and hand it to ``cpet.sweep.run_cli``."""
    from .examples import get

    get(args.example)
    params: dict[str, list] = {}
    for text in args.param:
        name, values = parse_param(text)
        if name in params:
            raise UsageError(f"--param {name} is given twice; list all its values once: --param {name}=V1,V2")
        params[name] = values
    _check_address(args.address)
    try:
        sweep = importlib.import_module("cpet.sweep")
    except ModuleNotFoundError as exc:
        if exc.name == "cpet.sweep":
            raise UsageError("cpet sweep: this installation has no cpet.sweep module; update cpet") from exc
        raise UsageError(f"cpet sweep needs the {exc.name!r} package; install it with: pip install 'cpet[dask]'") from exc
    return int(sweep.run_cli(example=args.example, params=params, workers=args.workers,
                             address=args.address, out=args.out))


# -- the parser and main ----------------------------------------------------------------------------------------
def _solver_options(p) -> None:
    p.add_argument("--p", type=_positive_int, metavar="N", help="number of control intervals (overrides the default grid)")
    p.add_argument("--strategy", metavar="NAME", help="direct, transcription, penalty or exact-penalty")
    p.add_argument("--nlp", metavar="NAME", help="NLP backend: slsqp (default) or ipopt")


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser of ``cpet`` (each subcommand sets ``run``)."""
    common = _Parser(add_help=False)
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks")
    parser = _Parser(prog="cpet", description="Constrained optimal control by control parameterization "
                     "with time scaling (the thesis' methods).", parents=[common])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser("list", parents=[common], help="the examples, with source and published value")
    p.set_defaults(run=cmd_list)

    p = sub.add_parser("reproduce", parents=[common], help="solve thesis examples and compare with published values")
    p.add_argument("names", nargs="*", metavar="NAME", help="examples to run (default: the fast set)")
    p.add_argument("--all", action="store_true", help="run every example, slow ones included")
    p.add_argument("--out", metavar="DIR", help="write DIR/<example>/solution.json, figures and report.html")
    p.add_argument("--json", metavar="FILE", help="write the list of records as JSON")
    p.add_argument("--markdown", metavar="FILE", help="write the reproduction table as Markdown")
    _solver_options(p)
    p.set_defaults(run=cmd_reproduce)

    p = sub.add_parser("solve", parents=[common], help="solve your own problem defined in a Python file")
    p.add_argument("file", metavar="FILE.py[:FACTORY]", help="file and factory (default: problem) returning a Problem "
                   "or (Problem, ControlGrid)")
    _solver_options(p)
    p.add_argument("--out", metavar="DIR", help="write DIR/solution.json, figures and report.html")
    p.set_defaults(run=cmd_solve)

    p = sub.add_parser("show", parents=[common], help="summary of a saved solution")
    p.add_argument("solution", metavar="SOLUTION.json")
    p.set_defaults(run=cmd_show)

    p = sub.add_parser("plot", parents=[common], help="figures (PNG) of a saved solution")
    p.add_argument("solution", metavar="SOLUTION.json")
    p.add_argument("--out", metavar="DIR", help="directory for the figures (default: the file's directory)")
    p.set_defaults(run=cmd_plot)

    p = sub.add_parser("sweep", parents=[common], help="solve an example over a grid of parameter values (Dask)")
    p.add_argument("example", metavar="EXAMPLE")
    p.add_argument("--param", action="append", default=[], metavar="NAME=V1,V2,...", required=True,
                   help="a parameter and its values; repeat for a grid")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=_positive_int, metavar="N", help="local cluster with N workers")
    where.add_argument("--address", metavar="tcp://HOST:PORT", help="an existing Dask scheduler")
    p.add_argument("--out", metavar="DIR", required=True, help="directory for the results")
    p.set_defaults(run=cmd_sweep)
    return parser


def main(argv=None) -> int:
    """Run ``cpet`` with ``argv`` (default ``sys.argv[1:]``); return the exit code."""
    argv = sys.argv[1:] if argv is None else list(argv)
    debug = "--debug" in argv
    try:
        args = build_parser().parse_args(argv)
        args.debug = debug
        return args.run(args)
    except (UsageError, ProblemError, SolutionFileError) as exc:
        if debug:
            raise
        _err(exc)
        return EXIT_USAGE
    except KeyboardInterrupt:
        if debug:
            raise
        _err("interrupted by Ctrl-C outside a solve; nothing more was saved")
        return EXIT_FAILED
    except Exception as exc:  # noqa: BLE001 - one line for the user; --debug for the traceback
        if debug:
            raise
        _err(f"internal error: {type(exc).__name__}: {exc} (run again with --debug for the traceback)")
        return EXIT_FAILED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
