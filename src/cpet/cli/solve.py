"""``cpet solve FILE.py[:FACTORY]``: the user's own problem, from a Python file."""

from __future__ import annotations

import contextlib
import importlib.util
import sys
from pathlib import Path

from .. import interrupts
from ..errors import ProblemError
from .common import EXIT_FAILED, EXIT_OK, UsageError, console, out_dir, printable
from .outputs import save_interrupted, write_outputs
from .progress import Progress

__all__ = ["cmd_solve", "load_user_problem", "check_solver_names"]


def check_solver_names(args) -> None:
    """Fail early (exit 2) on an unknown --strategy or --nlp."""
    from ..nlp import backend
    from ..strategies import strategy_from

    if getattr(args, "strategy", None) is not None:
        strategy_from(args.strategy)
    if getattr(args, "nlp", None) is not None:
        backend(args.nlp)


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
        interrupts.check()   # a Ctrl-C that CasADi turned into another error
        raise UsageError(f"{path}: importing it raised {type(exc).__name__}: {exc}") from exc
    finally:
        with contextlib.suppress(ValueError):
            sys.path.remove(folder)
    return module


def load_user_problem(spec: str):
    """Import ``FILE.py[:FACTORY]`` and call the factory; return (Problem, ControlGrid or None).

    Raises UsageError naming the file and what to fix.
    """
    from ..grid import ControlGrid
    from ..problem import Problem

    file, factory = _split_spec(spec)
    path = Path(file)
    if not path.is_file():
        what = "not a regular file" if path.exists() else "no such file"
        raise UsageError(f"{file}: {what}; give the path of a Python file that defines {factory}()")
    fn = getattr(_import_file(path), factory, None)
    if not callable(fn):
        raise UsageError(f"{file}: no function {factory!r}; define `def {factory}():` returning a cpet Problem, "
                         f"or name the factory: {file}:NAME")
    try:
        result = fn()
    except ProblemError as exc:
        raise UsageError(f"{file}:{factory}(): {exc}") from exc
    except Exception as exc:
        interrupts.check()   # a Ctrl-C that CasADi turned into another error
        raise UsageError(f"{file}:{factory}() raised {type(exc).__name__}: {exc}") from exc
    if isinstance(result, Problem):
        return result, None
    if (isinstance(result, (tuple, list)) and len(result) == 2 and isinstance(result[0], Problem)
            and isinstance(result[1], ControlGrid)):
        return result[0], result[1]
    raise UsageError(f"{file}:{factory}() returned {type(result).__name__}; return a cpet Problem "
                     "or a pair (Problem, ControlGrid)")


def _grid_for(grid, p):
    from ..grid import ControlGrid

    if grid is None:
        return ControlGrid() if p is None else ControlGrid(p=p)
    return grid if p is None else grid.with_p(p)


def cmd_solve(args) -> int:
    """``cpet solve``: solve the user's problem from a Python file."""
    from ..solution import Status
    from ..solve import solve
    from ..strategies import strategy_from

    problem, grid = load_user_problem(args.file)
    check_solver_names(args)
    directory = out_dir(args.out)
    grid = _grid_for(grid, args.p)
    strategy = strategy_from(args.strategy, problem)
    out = console()
    progress = Progress(out, sys.stdout.isatty())
    with progress.task(problem.name, strategy.name) as callback:
        sol = solve(problem, grid, strategy, args.nlp or "slsqp", callback=callback, inner_check=args.inner_check,
                    formulation=args.formulation)
    out.print(printable(sol.summary()), markup=False)
    if sol.status is Status.INTERRUPTED:
        save_interrupted(sol, directory)
        return EXIT_FAILED
    if directory is not None:
        paths = write_outputs(sol, directory)
        out.print(printable(f"saved {paths['solution']}, {len(paths['figures'])} figures and {paths['report']}"), markup=False)
    else:
        out.print("nothing saved: give --out DIR to keep the solution, its figures and report.html", markup=False)
    return EXIT_OK if sol.success else EXIT_FAILED
