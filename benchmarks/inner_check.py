"""The screened inner check against verify() in full at every outer step, side by side in one run.

Each example is reproduced twice, with ``solve(inner_check="full")`` and with
``inner_check="screened"`` (``cpet.screen``), in alternating order; recorded per run: the value,
status, max violation, outer steps, total seconds, and the seconds and calls of the three parts of
the judge — the DOP853 re-simulation (``cpet.verify.resimulate``), the full dense check with its
between-sample bound (``cpet.verify.certify``) and the screen (``cpet.screen.screen``).  Per
example: whether both runs took the same outer steps, and gave the same value and the same final
Verification (compared field by field, exactly).

    python benchmarks/inner_check.py --json benchmarks/results/inner_check.json            # the fast set
    python benchmarks/inner_check.py crane --json benchmarks/results/inner_check.json --append

(``--append`` keeps the file's other examples, each with the conditions it was measured under.)

Maxmin examples have their own pipeline and run with the default (screened) in both runs; the
discrete ones have their own exact check: neither belongs here.
"""

from __future__ import annotations

import argparse
import datetime
import importlib
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from machine import machine_info  # noqa: E402

cscreen = importlib.import_module("cpet.screen")
cverify = importlib.import_module("cpet.verify")     # the module (``cpet.verify`` the name is the function)
from cpet.examples import fast_set, get  # noqa: E402
from cpet.problem import Problem  # noqa: E402
from cpet.reproduce import reproduce  # noqa: E402

MODES = ("full", "screened")
NOTE = ("Each example reproduced with solve(inner_check='full') and with 'screened' in one run; seconds are wall "
        "clock on the machine and load of its run (machine.load_average at the start, load_average_end at the end); "
        "judge: seconds and calls of resimulate (DOP853), certify (the full dense check with its bounds) and screen.")


class Meter:
    """Seconds and calls of the judge's parts, counted by wrapping the module functions."""

    def __init__(self):
        self.seconds, self.calls = {}, {}
        self._patch(cverify, "resimulate", "resimulate")
        self._patch(cscreen, "resimulate", "resimulate")
        self._patch(cverify, "certify", "certify")
        self._patch(cscreen, "certify", "certify")
        self._patch(cscreen, "screen", "screen")

    def _patch(self, module, attr, key):
        fn = getattr(module, attr)

        def timed(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                self.seconds[key] = self.seconds.get(key, 0.0) + time.perf_counter() - t0
                self.calls[key] = self.calls.get(key, 0) + 1

        setattr(module, attr, timed)

    def take(self) -> dict:
        out = {k: {"seconds": round(self.seconds[k], 3), "calls": self.calls[k]} for k in sorted(self.seconds)}
        self.seconds, self.calls = {}, {}
        return out


def run(name: str, mode: str, meter: Meter) -> tuple[dict, object]:
    t0 = time.perf_counter()
    rec, sol = reproduce(get(name), inner_check=mode)
    row = {"value": rec["value"], "status": rec["status"], "max_violation": rec["max_violation"],
           "outer_steps": len(sol.outer), "seconds": round(time.perf_counter() - t0, 3), "judge": meter.take()}
    return row, sol


def steps(sol) -> list:
    return [(s.label, s.step, s.cost, s.violation, s.nit, str(s.action), dict(s.values)) for s in sol.outer]


def same_record(a, b) -> bool:
    """The two Verifications agree in every field, exactly (NaN equal to NaN)."""
    return json.dumps(a.to_dict(), sort_keys=True) == json.dumps(b.to_dict(), sort_keys=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", help="examples (default: the fast set of `cpet reproduce`)")
    ap.add_argument("--json", help="write the records here")
    ap.add_argument("--append", action="store_true", help="keep the other examples already in the --json file")
    args = ap.parse_args(argv)
    names = [n for n in (args.names or fast_set()) if isinstance(get(n).problem(), Problem)]
    meter, rows = Meter(), []
    info = machine_info()
    for i, name in enumerate(names):
        order = MODES if i % 2 == 0 else MODES[::-1]
        runs, sols = {}, {}
        for mode in order:
            runs[mode], sols[mode] = run(name, mode, meter)
        a, b = sols["full"], sols["screened"]
        row = {"name": name, **{m: runs[m] for m in MODES},
               "same_steps": repr(steps(a)) == repr(steps(b)), "same_value": a.cost == b.cost,
               "same_verification": same_record(a.verification, b.verification),
               "speedup": round(runs["full"]["seconds"] / runs["screened"]["seconds"], 3)}
        rows.append(row)
        print(f"{name:16s} full {runs['full']['seconds']:8.2f} s  screened {runs['screened']['seconds']:8.2f} s  "
              f"same steps {row['same_steps']}  same value {row['same_value']}  same verification "
              f"{row['same_verification']}", flush=True)
    run_info = {"measured": datetime.date.today().isoformat(), "machine": info, "load_average_end": list(os.getloadavg()),
                "command": " ".join(["python benchmarks/inner_check.py", *sys.argv[1:]])}
    rows = [{**row, "run": run_info} for row in rows]
    if args.json:
        kept = []
        if args.append and os.path.exists(args.json):
            with open(args.json) as f:
                kept = [r for r in json.load(f)["records"] if r["name"] not in names]
        with open(args.json, "w") as f:
            json.dump({"note": NOTE, "records": kept + rows}, f, indent=2, default=float)
    return 0 if all(r["same_steps"] and r["same_value"] and r["same_verification"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
