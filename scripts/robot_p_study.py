"""Robot obstacle avoidance: δ vs the number of control intervals p (thesis Ch. 3.4).

    python scripts/robot_p_study.py [--p 10 20 40 80] [--out DIR]

Compares with the independent collocation ceilings 0.5563 (one obstacle) and 0.1681 (two).
Writes DIR/robot_p_study.json and .md.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from cpet.examples import get

CEILING = {"robot-one-obstacle": 0.5563, "robot-two-obstacles": 0.1681}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--p", type=int, nargs="+", default=[10, 20, 40, 80])
    ap.add_argument("--examples", nargs="+", default=list(CEILING))
    ap.add_argument("--out", default="results/robot_p")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for name in args.examples:
        for p in args.p:
            cpu = time.process_time()
            rec, _ = get(name).reproduce(p=p)
            ex = rec["extra"]
            rows.append({"example": name, "p": p, "bisection": rec["value"], "epigraph_best": ex["epigraph_best"],
                         "epigraph_warm": ex["epigraph_warm"], "ceiling": CEILING[name],
                         "max_violation": rec["max_violation"], "T": ex["T"], "cpu_seconds": time.process_time() - cpu})
            (out / "robot_p_study.json").write_text(json.dumps(rows, indent=1))
    lines = ["| example | p | δ bisection | δ epigraph (best start) | δ epigraph (warm) | ceiling | T | max viol. | CPU s |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['example']} | {r['p']} | {r['bisection']:.5f} | {r['epigraph_best']:.5f} | {r['epigraph_warm']:.5f} | "
                     f"{r['ceiling']} | {r['T']:.5f} | {r['max_violation']:.1e} | {r['cpu_seconds']:.0f} |")
    (out / "robot_p_study.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
