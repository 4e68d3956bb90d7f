"""The ``cpet`` command: list, reproduce, solve, show, plot, sweep and study.

Exit codes: 0 success; 1 a solve failed (or was interrupted); 2 bad usage or
bad input, with one line on stderr (``--debug`` shows the traceback).

``cpet solve FILE.py[:FACTORY]`` imports FILE.py and calls FACTORY (default
``problem``) with no arguments.  It must return a :class:`cpet.Problem`, or a
pair ``(Problem, ControlGrid)``; ``--p`` overrides the grid's number of
intervals.  Progress (one line per outer step of the strategy) is shown while
solving when stdout is a terminal.  Ctrl-C during a solve keeps the best
iterate, saves it as a Solution file and says where.

This package is the only part of cpet that prints.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import sys

from .. import __version__, interrupts
from ..errors import OptionsError, ProblemError, SolutionFileError
from .common import EXIT_FAILED, EXIT_OK, EXIT_USAGE, Parser, UsageError, error
from .reproduce import cmd_list, cmd_reproduce, selected_examples
from .show import cmd_plot, cmd_show
from .solve import cmd_solve, load_user_problem
from .study import add_study_parsers, cmd_study
from .sweep import cmd_sweep, parse_param
from .progress import format_step
from .outputs import write_outputs

__all__ = ["entry", "main", "build_parser", "UsageError", "load_user_problem", "write_outputs", "format_step",
           "parse_param", "selected_examples"]


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer; give a whole number ≥ 1") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} must be ≥ 1")
    return value


def _solver_options(p) -> None:
    from ..nlp import BACKENDS
    from ..strategies import STRATEGIES

    p.add_argument("--p", type=_positive_int, metavar="N", help="number of control intervals (overrides the default grid)")
    p.add_argument("--strategy", metavar="NAME", help=", ".join(STRATEGIES))
    p.add_argument("--nlp", metavar="NAME", help=f"NLP backend: {', '.join(BACKENDS)} (default {next(iter(BACKENDS))})")
    p.add_argument("--formulation", choices=("auto", "single-shooting", "multiple-shooting"), default="auto",
                   help="how the ODE enters each NLP: single shooting (one sweep), multiple shooting (the boundary "
                        "states are decisions too, block-sparse derivatives) or auto (the default: multiple "
                        "shooting for pointwise solves with IPOPT on equal intervals and where the single-shooting "
                        "sweep from the start is NaN or inf, single shooting otherwise; a continuous-time problem only)")
    p.add_argument("--inner-check", choices=("screened", "full"), default="screened",
                   help="how the outer loop judges its steps: screened (the full verify() only where it decides, "
                        "the default) or full (the full verify() at every step); the same result either way")


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser of ``cpet`` (each subcommand sets ``run``)."""
    common = Parser(add_help=False)
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks")
    parser = Parser(prog="cpet", description="Constrained optimal control by control parameterization "
                    "with time scaling (the thesis' methods).", parents=[common])
    parser.add_argument("--version", action="version", version=f"cpet {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=Parser)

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

    p = sub.add_parser("zoo", parents=[common], help="solve the problem zoo with plain defaults (docs/zoo.md)")
    importlib.import_module("cpet.studies.zoo").parser(p)
    p.set_defaults(run=cmd_study, study="zoo")

    p = sub.add_parser("study", parents=[common], help="run one of the studies (tables of docs/)")
    studies = p.add_subparsers(dest="study", required=True, metavar="STUDY", parser_class=Parser)
    add_study_parsers(studies, [common])
    p.set_defaults(run=cmd_study)
    return parser


def entry() -> None:
    """The ``cpet`` command: ``main()``, then exit with its code.

    After a Ctrl-C the process leaves without the interpreter's teardown (freeing the compiled
    sweep graphs takes seconds on a large problem): everything is saved and flushed by then, and
    the interrupt contract is an exit within 2 s.
    """
    code = main()
    if interrupts.last_run_interrupted():
        import logging
        import os

        sys.stdout.flush()
        sys.stderr.flush()
        logging.shutdown()
        os._exit(code)
    sys.exit(code)


def main(argv=None) -> int:
    """Run ``cpet`` with ``argv`` (default ``sys.argv[1:]``); return the exit code."""
    argv = sys.argv[1:] if argv is None else list(argv)
    with interrupts.guard(exiting=True):
        return _run(argv, "--debug" in argv)


def _run(argv: list, debug: bool) -> int:
    """Parse and run one command; every failure becomes one line and an exit code."""
    try:
        args = build_parser().parse_args(argv)
        args.debug = debug
        return args.run(args)
    except (UsageError, ProblemError, OptionsError, SolutionFileError) as exc:
        if debug:
            raise
        error(exc)
        return EXIT_USAGE
    except BrokenPipeError:                 # `cpet ... | head`: the reader left; the work is done
        _quiet_stdout()
        return EXIT_OK
    except KeyboardInterrupt:
        if debug:
            raise
        error("interrupted by Ctrl-C before a solve had an iterate to keep; nothing was saved")
        return EXIT_FAILED
    except Exception as exc:  # noqa: BLE001 - one line for the user; --debug for the traceback
        if debug:
            raise
        if interrupts.requested():          # a Ctrl-C that surfaced as another exception (CasADi)
            error("interrupted by Ctrl-C before a solve had an iterate to keep; nothing was saved")
            return EXIT_FAILED
        error(f"internal error: {type(exc).__name__}: {exc} (run again with --debug for the traceback)")
        return EXIT_FAILED


def _quiet_stdout() -> None:
    """After a closed pipe, point stdout at /dev/null so the interpreter's final flush stays silent."""
    import os

    with contextlib.suppress(OSError, ValueError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
