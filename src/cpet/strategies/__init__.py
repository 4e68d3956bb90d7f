"""How continuous inequality constraints enter the NLP: one small class per strategy."""

from .base import Direct, Strategy, strategy_from
from .exact_penalty import ExactPenalty
from .penalty import Penalty
from .transcription import Transcription


def table() -> dict:
    """Name -> Strategy class, for the CLI and ``strategy_from``."""
    return {cls.name: cls for cls in (Direct, Transcription, Penalty, ExactPenalty)}


__all__ = ["Strategy", "Direct", "Transcription", "Penalty", "ExactPenalty", "strategy_from", "table"]
