"""Optional C code generation of compiled CasADi functions, cached on disk.

``compiled(key, functions)`` writes the functions to one C file with
CasADi's CodeGenerator, compiles it with the C compiler (``CC``, default
``gcc``; flags ``CPET_CFLAGS``, default ``-O1``) into a shared library named by
the structure hash ``key``, and loads each function back with
``casadi.external``.  A second call with the same key — in this process or a
later one — loads the library without compiling.  The directory is
``CPET_CODEGEN_DIR`` (default ``~/.cache/cpet/codegen``).
"""

from __future__ import annotations

import logging
import os
import shlex
import subprocess
import tempfile

import casadi as ca

__all__ = ["compiled", "cache_dir"]

log = logging.getLogger(__name__)


def cache_dir() -> str:
    """Where compiled libraries live (created on first use)."""
    d = os.environ.get("CPET_CODEGEN_DIR") or os.path.join(os.path.expanduser("~"), ".cache", "cpet", "codegen")
    os.makedirs(d, exist_ok=True)
    return d


def compiled(key: str, functions: dict[str, ca.Function]) -> dict[str, ca.Function]:
    """C-compiled versions of ``functions`` (name -> Function), cached by ``key``.

    Raises RuntimeError with the compiler's message when compilation fails.
    """
    cc = os.environ.get("CC", "gcc")
    flags = shlex.split(os.environ.get("CPET_CFLAGS", "-O1"))
    tag = key[:24] + "_" + "".join(f for f in "".join(flags) if f.isalnum())
    lib = os.path.join(cache_dir(), f"cpet_{tag}.so")
    if not os.path.exists(lib):
        with tempfile.TemporaryDirectory() as tmp:
            cname = f"cpet_{tag}.c"
            gen = ca.CodeGenerator(cname, {"with_header": False})
            for name, fn in functions.items():
                gen.add(fn.rename(name) if hasattr(fn, "rename") else fn)
            gen.generate(tmp + os.sep)
            partial = lib + f".{os.getpid()}.tmp"
            cmd = [cc, *flags, "-fPIC", "-shared", os.path.join(tmp, cname), "-o", partial, "-lm"]
            res = subprocess.run(cmd, capture_output=True, text=True)
            if res.returncode != 0:
                raise RuntimeError(f"codegen: {' '.join(cmd)} failed:\n{res.stderr[-2000:]}")
            os.replace(partial, lib)  # atomic: concurrent processes never load a half-written file
        log.info("codegen: compiled %s", lib)
    return {name: ca.external(name, lib) for name in functions}
