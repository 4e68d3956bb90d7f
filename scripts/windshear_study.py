"""Abort landing: maximal minimum altitude vs windshear intensity k (thesis Ch. 3.5 model).

    python scripts/windshear_study.py [--k 0.6 0.8 1.0 1.2] [--p 20] [--example abort-landing] [--out DIR]

Runs the example's reproduction (several starts, Algorithm 3.1, epigraph cross-check) at each k
and writes DIR/windshear_study.json and DIR/windshear_study.md (a markdown table).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from cpet.examples import get


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--k", type=float, nargs="+", default=[0.6, 0.8, 1.0, 1.2])
    ap.add_argument("--p", type=int, default=None)
    ap.add_argument("--example", default="abort-landing")
    ap.add_argument("--out", default="results/windshear")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    ex, rows = get(args.example), []
    for k in args.k:
        cpu = time.process_time()
        rec, sol = ex.reproduce(p=args.p, k=k)
        rows.append({"k": k, "min_altitude_ft": rec["value"], "t_min": rec["extra"].get("t_min"),
                     "success": rec["success"], "max_violation": rec["max_violation"],
                     "epigraph_ft": rec["extra"].get("epigraph_same_start"), "p": rec["p"],
                     "cpu_seconds": time.process_time() - cpu})
        (out / "windshear_study.json").write_text(json.dumps({"example": args.example, "rows": rows}, indent=1))
    lines = ["| k | min altitude (ft) | at t (s) | epigraph (ft) | drop from h0 = 600 ft | max violation | CPU s |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['k']} | {r['min_altitude_ft']:.2f} | {r['t_min']:.2f} | {r['epigraph_ft']:.2f} | "
                     f"{600 - r['min_altitude_ft']:.2f} | {r['max_violation']:.1e} | {r['cpu_seconds']:.0f} |")
    (out / "windshear_study.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
