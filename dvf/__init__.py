"""dvf: exact simulation of da Vinci fluids (dense granular flow as Coulomb-friction layers).

Public API: :class:`Scene`, :func:`load_scene`, :func:`simulate`, :func:`cluster_stats`.
"""

__version__ = "0.1.0"

from .api import as_scene, simulate  # noqa: E402
from .errors import InputError, RunError  # noqa: E402
from .observables import cluster_stats  # noqa: E402
from .scene import Scene, load_scene  # noqa: E402

__all__ = ["Scene", "load_scene", "as_scene", "simulate", "cluster_stats", "InputError",
           "RunError", "__version__"]
