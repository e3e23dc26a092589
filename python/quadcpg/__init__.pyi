"""Type stubs of ``quadcpg``: the functions of the extension and the Gymnasium environments
(which the package imports on first use, so that ``import quadcpg`` needs no gymnasium)."""

from . import env as env
from ._core import __version__ as __version__
from ._core import design as design
from ._core import run as run
from ._core import sweep as sweep
from ._core import tune as tune
from ._core import keywords as keywords
from .env import CpgEnv as CpgEnv
from .env import CpgVecEnv as CpgVecEnv

__all__ = ["design", "run", "sweep", "tune", "keywords", "CpgEnv", "CpgVecEnv", "__version__"]
