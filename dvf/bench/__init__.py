"""Measuring dvf: the event benchmark (:mod:`.event`), work-precision against other
solvers (:mod:`.workprec`, with the peers of :mod:`.peers`) and the catalogue of
stiff and extreme cases (:mod:`.catalogue`, run by ``dvf check``). Nothing here
computes a result that a sweep stores."""
