"""Ctrl-C during a solve: the first one ends the run, the later ones cannot lose what it has.

The first SIGINT raises ``KeyboardInterrupt`` where the work is (an NLP iteration, a
re-simulation, a start of the pipeline); the code that catches it keeps the best verified
iterate and winds down.  While it winds down — the Solution is assembled, the CLI prints and
saves it — further SIGINTs are counted and ignored, so a second Ctrl-C can no longer escape
with nothing saved (the fourth one does: a way out if winding down itself hangs).  ``guard()`` installs this handler in the main thread for the outermost
``solve()`` or CLI command only, and only over Python's default handler: a handler the user
installed is left alone.
"""

from __future__ import annotations

import contextlib
import logging
import signal
import threading

log = logging.getLogger(__name__)


FORCE = 4    # the fourth Ctrl-C of one run leaves at once, whatever it loses


class _State:
    active = False      # a guard owns the SIGINT handler
    fired = False       # the first Ctrl-C has been delivered as KeyboardInterrupt
    last = False        # the last guarded run was ended by a Ctrl-C
    ignored = 0         # Ctrl-C received while the run was winding down


def _handler(signum, frame) -> None:
    if _State.fired and _State.ignored < FORCE - 2:
        _State.ignored += 1
        log.warning("Ctrl-C again: the run is already ending and keeps what it has "
                    "(Ctrl-C %d more times to leave at once, losing it)", FORCE - 1 - _State.ignored)
        return
    _State.fired = True
    raise KeyboardInterrupt


def requested() -> bool:
    """True once a Ctrl-C has ended the run under the current guard."""
    return _State.fired


def last_run_interrupted() -> bool:
    """True when the last guarded run (the outermost ``guard()``) was ended by a Ctrl-C."""
    return _State.last


def guarded() -> bool:
    """True in the main thread while a ``guard()`` owns SIGINT: a Ctrl-C then sets the state every
    thread's ``check()`` reads, so work running in other threads of the run ends with it."""
    return _State.active and threading.current_thread() is threading.main_thread()


def fire() -> None:
    """End the run as a Ctrl-C would, from any thread of it: every thread's next ``check()`` raises.
    For a thread whose work was interrupted by other means (a callback raising KeyboardInterrupt);
    only under a ``guard()``, which resets the state when the run ends."""
    if _State.active:
        _State.fired = True


def check() -> None:
    """Raise KeyboardInterrupt if a Ctrl-C has ended the run.

    The handler's own KeyboardInterrupt can be lost: CasADi's argument conversion runs Python code,
    and an exception raised there makes SWIG try the next overload instead of propagating.  The
    loops of the solve (NLP evaluations, re-simulation pieces, outer steps) call ``check()`` so that
    such a Ctrl-C still ends the run at the next evaluation.
    """
    if _State.fired:
        raise KeyboardInterrupt


@contextlib.contextmanager
def surfaced():
    """Re-raise as KeyboardInterrupt any exception raised once a Ctrl-C has fired.

    CasADi's argument conversion turns a KeyboardInterrupt raised inside it into another error (a
    ``NotImplementedError`` "Wrong number or type of arguments", a failed evaluation); the code that
    keeps the best iterate on an interrupt wraps its work in this, so that such an error still counts
    as the Ctrl-C it is.
    """
    try:
        yield
    except Exception as exc:
        if _State.fired:
            raise KeyboardInterrupt from exc
        raise


@contextlib.contextmanager
def guard(exiting: bool = False):
    """The SIGINT policy of this module for the duration (a no-op when nested, outside the main
    thread, or when SIGINT has a handler other than Python's default).

    ``exiting``: the process ends after the guarded block (the ``cpet`` command); once a Ctrl-C has
    ended the run, SIGINT stays ignored afterwards, so a late second Ctrl-C cannot turn the exit
    status 1 into a death by signal.
    """
    owner = (not _State.active and threading.current_thread() is threading.main_thread()
             and signal.getsignal(signal.SIGINT) is signal.default_int_handler)
    if not owner:
        yield
        return
    _State.active, _State.fired, _State.ignored = True, False, 0
    signal.signal(signal.SIGINT, _handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN if exiting and _State.fired else signal.default_int_handler)
        _State.active, _State.last, _State.fired = False, _State.fired, False
