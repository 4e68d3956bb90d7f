"""How continuous inequality constraints enter the NLP: one small class per strategy."""

from .base import Direct, Strategy, strategy_from


def table() -> dict:
    """Name -> Strategy class, for the CLI and ``strategy_from``."""
    out = {"direct": Direct}
    for modname, cls in (("transcription", "Transcription"), ("penalty", "Penalty"), ("exact_penalty", "ExactPenalty")):
        try:
            mod = __import__(f"{__name__}.{modname}", fromlist=[cls])
        except ImportError:
            continue
        klass = getattr(mod, cls)
        out[klass.name] = klass
    return out


__all__ = ["Strategy", "Direct", "strategy_from", "table"]
