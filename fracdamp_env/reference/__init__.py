"""Independent references the solver is checked against: the exact constant-order solution (:mod:`.exact`) and
the direct full-history discretisation (:mod:`.direct`)."""
