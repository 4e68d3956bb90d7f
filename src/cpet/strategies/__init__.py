"""How continuous inequality constraints enter the NLP: one small class per strategy, one registry."""

from __future__ import annotations

from ..errors import OptionsError
from .base import Context, Outcome, Strategy
from .continuation import ContinuationStrategy
from .direct import Direct
from .exact_penalty import ExactPenalty
from .penalty import Penalty
from .pointwise import Pointwise
from .transcription import Transcription

__all__ = ["Strategy", "Context", "Outcome", "ContinuationStrategy", "Direct", "Transcription", "Penalty",
           "ExactPenalty", "Pointwise", "STRATEGIES", "strategy_from"]

STRATEGIES: dict[str, type[Strategy]] = {cls.name: cls for cls in (Direct, Transcription, Penalty, ExactPenalty, Pointwise)}
"""Name -> Strategy class: read by solve, sweeps, the CLI and its help text."""


def strategy_from(value, problem=None) -> Strategy:
    """Resolve a name, a class or an instance; None picks the default for the problem
    (direct without continuous constraints, exact penalty with them)."""
    if value is None:
        value = "exact-penalty" if (problem is not None and problem.path) else "direct"
    if isinstance(value, Strategy):
        return value
    if isinstance(value, type) and issubclass(value, Strategy):
        return value()
    if isinstance(value, str):
        try:
            return STRATEGIES[value.lower()]()
        except KeyError:
            raise OptionsError(f"strategy: unknown strategy {value!r}; use one of {sorted(STRATEGIES)}.") from None
    raise OptionsError(f"strategy: {value!r} is not a strategy; give a name such as 'direct' or a Strategy.")
