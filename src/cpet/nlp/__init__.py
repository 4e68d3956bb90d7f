"""NLP backends: SLSQP (scipy, the default SQP) and IPOPT (through CasADi)."""

from .base import NLP, NLPResult, backend
from .ipopt import IPOPT
from .slsqp import SLSQP

__all__ = ["NLP", "NLPResult", "SLSQP", "IPOPT", "backend"]
