"""dvf: exact simulation of da Vinci fluids (dense granular flow as Coulomb-friction layers).

Public API: :class:`Scene`, :func:`load_scene`, :func:`simulate`, :func:`cluster_stats`.
"""

__version__ = "0.1.0"
