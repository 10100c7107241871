"""fracdamp_env.util.warm: the warm-up runs for both schemes (from the cache the session's warm-up filled, so in
seconds), and refuses what it does not know."""

from __future__ import annotations

import pytest

from fracdamp_env.util import warm as w


@pytest.mark.parametrize("scheme", w.SCHEMES)
def test_warm_runs_through_every_entry_point_of_a_scheme(scheme):
    """``warm(scheme)`` runs without an error for each scheme of ``SCHEMES``."""
    w.warm(scheme)


def test_warm_refuses_an_unknown_scheme_and_bad_jobs(capsys):
    """``warm("rk4")`` raises ValueError ("'scheme' must be one of"); the command line exits with code 2 for --jobs 0
    (an ``argument --jobs`` error) and for --scheme rk4."""
    with pytest.raises(ValueError, match="'scheme' must be one of"):
        w.warm("rk4")
    with pytest.raises(SystemExit) as exc:
        w.main(["--jobs", "0"])
    assert exc.value.code == 2 and "argument --jobs" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        w.main(["--scheme", "rk4"])
    assert exc.value.code == 2
