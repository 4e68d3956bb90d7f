"""cpet: constrained optimal control by control parameterization with time scaling.

The public surface, explicit re-exports only.
"""

from .errors import CpetError as CpetError
from .errors import OptionsError as OptionsError
from .errors import ProblemError as ProblemError
from .errors import SolveError as SolveError
from .errors import SolutionFileError as SolutionFileError
from .evaluate import Evaluator as Evaluator
from .evaluate import build_count as build_count
from .families import ControlFamily as ControlFamily
from .functionals import FunctionalSet as FunctionalSet
from .grid import ControlGrid as ControlGrid
from .nlp import IPOPT as IPOPT
from .nlp import SLSQP as SLSQP
from .nlp import NLPBackend as NLPBackend
from .nlp import NLPStatus as NLPStatus
from .problem import Canonical as Canonical
from .problem import PathConstraint as PathConstraint
from .problem import Problem as Problem
from .records import OuterStep as OuterStep
from .solution import Solution as Solution
from .solution import Status as Status
from .solve import solve as solve
from .strategies import Direct as Direct
from .strategies import ExactPenalty as ExactPenalty
from .strategies import Penalty as Penalty
from .strategies import Pointwise as Pointwise
from .strategies import Strategy as Strategy
from .strategies import Transcription as Transcription
from .verification import Verification as Verification
from .verify import verify as verify
from .waypoints import Waypoint as Waypoint

__version__ = "0.2.0"
