"""The seed paper, reproduced in one place: its own frozen-order method (:mod:`.method`), the free response's
damped frequency and decay (:mod:`.free_response`, :mod:`.damped_frequency`) and the figures
(``python -m fracdamp_env.paper.reproduce``, the ``plots`` extra). See ``docs/paper.md``."""
