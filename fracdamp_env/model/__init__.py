"""The plant as data: its physical parameters (:mod:`.params`), the order laws q(x, v) (:mod:`.laws`) and the
meaning of each column of a solver's state and parameter rows (:mod:`.layout`). No numerics here."""
