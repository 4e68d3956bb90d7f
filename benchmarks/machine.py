"""The machine a benchmark ran on: CPU (lscpu), load, library versions."""

from __future__ import annotations

import os
import platform
import subprocess


def machine_info() -> dict:
    """CPU model and count, load average at the start, Python/numpy/scipy/casadi versions."""
    import casadi
    import numpy
    import scipy

    info = {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
        "casadi": casadi.__version__,
        "cpus": os.cpu_count(),
        "load_average": list(os.getloadavg()),
    }
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        keep = ("Model name", "CPU(s)", "Thread(s) per core", "L1d cache", "L2 cache", "L3 cache", "Hypervisor vendor")
        info["lscpu"] = {k.strip(): v.strip() for k, v in (line.split(":", 1) for line in out.splitlines() if ":" in line) if k.strip() in keep}
    except (OSError, subprocess.CalledProcessError):
        info["lscpu"] = {}
    return info
