"""prtbake from Python: SH math (:mod:`prtbake.sh`), light probes (:class:`Probe`) and PRT bakes
(:func:`bake`) with numpy arrays in and out, running the code of the ``prtbake`` CLI.

See docs/python.md in the repository for the contract (shapes, dtypes, conventions, errors).
"""

from . import sh
from ._bake import BakeResult, PrimResult, bake
from ._errors import (BakeError, DataError, InputError, InternalError, MissingFileError, OutputError,
                      UsageError)
from ._mesh import Mesh
from ._probe import BAD_PIXELS, CONVENTIONS, LAYOUTS, Probe
from ._prtbake import FEATURES
from ._prtbake import VERSION as __version__

__all__ = [
    "sh", "bake", "BakeResult", "PrimResult", "Mesh", "Probe", "LAYOUTS", "CONVENTIONS", "BAD_PIXELS",
    "BakeError", "UsageError", "InputError", "MissingFileError", "DataError", "OutputError",
    "InternalError", "FEATURES", "__version__",
]
