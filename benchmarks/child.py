"""One benchmark measurement in its own Python process: cold (nothing compiled), with a time limit."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

SRC = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "src")


def run_child(code: str, limit: float) -> dict:
    """Run ``code`` (which prints one JSON line last) with cpet's sources on the path; its dict, or
    {"status": "TIMEOUT", ...} past ``limit`` seconds, or {"status": "ERROR", ...} when it fails."""
    env = dict(os.environ, PYTHONPATH=SRC)
    start = time.perf_counter()
    try:
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=limit, env=env)
    except subprocess.TimeoutExpired:
        return {"status": "TIMEOUT", "seconds": time.perf_counter() - start, "limit": limit}
    if out.returncode != 0:
        return {"status": "ERROR", "error": out.stderr.strip().splitlines()[-1:]}
    return json.loads(out.stdout.strip().splitlines()[-1])
