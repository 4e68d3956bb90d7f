"""Threads of one solve take turns, except while a compiled function evaluates.

Evaluating a compiled CasADi Function is thread-safe and releases the GIL; building one is not:
the symbolic graph (SX nodes and their shared constants, ``ca.jacobian``, ``Function`` creation)
is process-wide state, and two threads building at once abort the process (measured: the start
pipeline's cold start taking the Jacobian of its sweep while the equal-interval start created its
own).  The starts that ``cpet.starts`` runs side by side therefore hold ``TURN`` for all their
work (``taking_turns``) and let go of it only around an evaluation (``evaluating``, in
``cpet.buffered``): the sweeps of both threads run at once, everything else — tracing,
compilation, verify(), SLSQP's own steps — one thread at a time.

A thread that does not take turns (every solve outside the side-by-side starts) is not affected:
``evaluating`` does nothing for it.
"""

from __future__ import annotations

import contextlib
import threading

__all__ = ["taking_turns", "evaluating"]

TURN = threading.Lock()
_held = threading.local()     # depth: how many taking_turns() blocks of this thread hold TURN


@contextlib.contextmanager
def taking_turns():
    """Hold the turn for the block (re-entrant in one thread)."""
    depth = getattr(_held, "depth", 0)
    if depth == 0:
        TURN.acquire()
    _held.depth = depth + 1
    try:
        yield
    finally:
        _held.depth = depth
        if depth == 0:
            TURN.release()


@contextlib.contextmanager
def evaluating():
    """Let the other thread have its turn while this one evaluates a compiled function."""
    if getattr(_held, "depth", 0) == 0:
        yield
        return
    TURN.release()
    try:
        yield
    finally:
        _reacquire()


def _reacquire() -> None:
    """Take the turn back; a Ctrl-C while waiting for it is raised once the turn is held again, so the
    code that catches it still holds the turn it believes it holds."""
    interrupted = None
    while True:
        try:
            TURN.acquire()
            break
        except KeyboardInterrupt as exc:
            interrupted = exc
    if interrupted is not None:
        raise interrupted
