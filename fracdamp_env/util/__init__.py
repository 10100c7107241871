"""The package's helpers: argument validation (:mod:`.validation`), the numba cache guard (:mod:`.cache`) and
the choice of threads for a large batch (:mod:`.thread_choice`)."""
