"""``cpet study NAME ...``: run one of the studies of ``cpet.studies`` and print its table."""

from __future__ import annotations

import importlib
import logging
import sys

from .common import EXIT_FAILED, EXIT_OK, UsageError

__all__ = ["STUDIES", "add_study_parsers", "cmd_study"]

STUDIES = {  # command name -> (module of cpet.studies, one line of help)
    "strategies": ("strategies", "transcription, penalty, exact penalty and pointwise on the examples with path constraints"),
    "exact-penalty-rules": ("exact_penalty_rules", "Algorithm 5.1 as printed against the early stop (teo, crane, "
                                                   "rayleigh; equal and time-scaled)"),
    "four-strategies": ("four_strategies", "transcription, penalty, exact penalty and pointwise enforcement side by "
                                           "side (teo, crane, rayleigh; equal and time-scaled)"),
    "p100": ("p100", "p = 100 against the continuous optima (teo, crane, rayleigh)"),
    "robot-p": ("robot_p", "robot obstacle avoidance: δ vs the number of intervals p"),
    "windshear": ("windshear", "abort landing: minimum altitude vs windshear intensity k"),
    "feedback": ("feedback", "TVLQR and the constraint-aware loop under perturbations (Monte Carlo)"),
    "ship": ("ship", "ship autopilot: tuned PID gains vs the thesis gains over disturbances"),
    "reproduction": ("reproduction", "docs/reproduction.md from the records of cpet reproduce --json"),
    "zoo": ("zoo", "plain solve() on every classic problem of the zoo, against published optima"),
    "extreme": (None, "min or max of a state along the optimal trajectory over a parameter grid (Dask)"),
    "robustness": (None, "verify one saved solution's decision values over a parameter grid (Dask)"),
}


def _batch_parser(name: str, p) -> None:
    p.add_argument("example")
    p.add_argument("--param", action="append", default=[], metavar="NAME=V1,V2", help="grid values (repeat)")
    if name == "extreme":
        p.add_argument("--state", required=True, help="the state whose extreme is tabulated, e.g. h")
        p.add_argument("--sense", default="min", choices=("min", "max"))
    else:
        p.add_argument("--tuned", required=True, help="saved Solution whose values are checked")
    p.add_argument("--out", required=True)
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int)
    where.add_argument("--address")


def add_study_parsers(sub, parents) -> None:
    """One sub-command per study under ``cpet study``."""
    for name, (module, help_) in STUDIES.items():
        p = sub.add_parser(name, help=help_, description=help_, parents=parents)
        if module is None:
            _batch_parser(name, p)
        else:
            importlib.import_module(f"cpet.studies.{module}").parser(p)
        p.set_defaults(study=name)


def _grid(items) -> dict:
    from .sweep import _parse_value, parse_param

    out = {}
    for text in items:
        name, values = parse_param(text)
        if name in out:
            raise UsageError(f"--param {name} is given twice; list all its values once")
        out[name] = [_parse_value(v) for v in values]
    return out


def _batch(args) -> tuple[str, int]:
    from ..studies.batch import extreme_state_study, robustness_study

    kw = {"out": args.out, "workers": args.workers, "address": args.address, "progress": sys.stdout.isatty()}
    if args.study == "extreme":
        study = extreme_state_study(args.example, _grid(args.param), state=args.state, sense=args.sense, **kw)
    else:
        study = robustness_study(args.example, _grid(args.param), tuned=args.tuned, **kw)
    keys = [k for k in study.rows[0] if k not in ("params", "error")] if study.rows else []
    names = list(study.rows[0]["params"]) if study.rows else []
    lines = ["\t".join(names + keys)]
    for r in study.rows:
        cells = [r["params"].get(k) for k in names] + [r.get(k) for k in keys]
        lines.append("\t".join(f"{v:.6g}" if isinstance(v, float) else "" if v is None else str(v) for v in cells))
    lines += [f"failed {r['name']}: {r['error']}" for r in study.sweep.failed]
    return "\n".join(lines), study.sweep.exit_code


def cmd_study(args) -> int:
    """Run the study; print what it returns (progress goes to stderr through logging)."""
    logging.basicConfig(level=logging.INFO, format="%(message)s", stream=sys.stderr)
    module = STUDIES[args.study][0]
    if module is None:
        text, rc = _batch(args)
    else:
        text, rc = importlib.import_module(f"cpet.studies.{module}").run(args), EXIT_OK
    print(text)
    return rc if rc in (EXIT_OK, EXIT_FAILED) else EXIT_FAILED
