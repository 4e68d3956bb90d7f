"""Write docs/reproduction.md from the JSON records of ``cpet reproduce``.

Usage::

    cpet reproduce --all --json reproduction.json
    python scripts/make_reproduction_doc.py reproduction.json [--out docs/reproduction.md]

The table is ``cpet.report.reproduction_markdown`` (the same table that
``cpet reproduce --markdown FILE`` writes); this script adds the page's
heading, how the numbers were produced and what each column means.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
from datetime import datetime, timezone
from pathlib import Path

from cpet import __version__
from cpet.report import reproduction_markdown

INTRO = """\
# Reproduction of the thesis' numbers

Each row is one example of `cpet.examples`, solved by `cpet reproduce` with
the example's reproduction settings and re-simulated by `verify()` (scipy
DOP853, rtol 1e-10, dense-grid constraint check).

- **thesis value**: the number published in the thesis (source in `cpet list`);
- **independent reference**: a value computed without cpet's engine (for
  example the Riccati equation or an analytic solution; each record's
  `reference_source` says which);
- **cpet value**: the cost recomputed by `verify()`; a thesis value may be
  beaten (lower for a minimization, higher for a maxmin);
- **max violation**: the largest violation of any constraint found by `verify()`;
- **seconds**: build + solve + verify wall time on the machine below.

Regenerate with:

    cpet reproduce --all --json reproduction.json
    python scripts/make_reproduction_doc.py reproduction.json
"""


def render(records: list[dict], source: str, note: str = "") -> str:
    """The whole page: introduction, table, and where the numbers came from."""
    stamp = datetime.now(timezone.utc).strftime("%Y-%m-%d")
    machine = f"{platform.machine()}, Python {platform.python_version()}, cpet {__version__}"
    tail = f"\n{note.strip()}\n" if note.strip() else ""
    return (f"{INTRO}\n{reproduction_markdown(records)}\n"
            f"Generated {stamp} from `{source}` ({len(records)} examples; {machine}).\n{tail}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("records", help="JSON file written by cpet reproduce --json")
    parser.add_argument("--out", default="docs/reproduction.md", help="output Markdown file")
    parser.add_argument("--note", default="", help="a paragraph appended to the page (how the run was made)")
    args = parser.parse_args(argv)
    try:
        records = json.loads(Path(args.records).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        print(f"make_reproduction_doc: {args.records}: cannot read the records ({exc})", file=sys.stderr)
        return 2
    if not isinstance(records, list) or not all(isinstance(r, dict) and "name" in r for r in records):
        print(f"make_reproduction_doc: {args.records}: expected the list of records of cpet reproduce --json",
              file=sys.stderr)
        return 2
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(render(records, Path(args.records).name, args.note), encoding="utf-8")
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
