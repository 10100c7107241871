"""The package's helpers: argument validation (:mod:`.validation`) and the choice of threads for a large batch
(:mod:`.thread_choice`)."""
