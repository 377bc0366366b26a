"""Measuring dvf: the event benchmark (:mod:`.event`) and work-precision against other
solvers (:mod:`.workprec`, with the peers of :mod:`.peers`). Nothing here computes a
result that a sweep stores; verification (``dvf check``) is :mod:`dvf.check`."""
