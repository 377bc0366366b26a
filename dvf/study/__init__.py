"""Studies of ensembles: sweeps on dask (:mod:`.sweep`), fits (:mod:`.fit`), the
predictions they are judged against (:mod:`.theory`), reports (:mod:`.report`) and
the default job (:mod:`.demo`)."""
