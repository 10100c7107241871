"""training.gallery, the manual's task pages: the best controller read from a table, the films rendered by the
env's ``rgb_array`` mode, the stacked GIF and the page."""

from __future__ import annotations

import numpy as np
import pytest
from _extras import need


def test_the_best_controller_is_the_tables_highest_causal_s(tmp_path):
    """``best_controller`` returns the row with the highest mean S, leaving out the optimum, the passive
    controller and residual entries, with that S."""
    from training.gallery import best_controller

    (tmp_path / "X-v0.csv").write_text("algo,S_mean\npassive,0.0\npd,0.7\noptimal,1.0\nmpc,0.9\nsac+lqr,0.95\n"
                                       "sac,0.8\n")
    assert best_controller("X-v0", tmp_path) == ("mpc", 0.9)
    with pytest.raises(ValueError, match="'env_id'"):
        best_controller("Y-v0", tmp_path)


def test_a_film_is_one_rgb_frame_per_decision_and_the_gif_stacks_two(tmp_path):
    """``film`` of the passive controller on the impulse task gives the reset's frame and one per step (600 x 240
    RGB); ``write_gif`` stacks two films (the shorter holding its last frame) into a GIF of every second frame, and
    the page names both controllers and the GIF."""
    need("pygame", "render")
    need("PIL", "plots")
    from PIL import Image

    from training.gallery import film, page, write_gif

    frames, rec = film("FracVarOrderImpulse-v0", "passive")
    assert len(frames) == rec.u.size + 1 == 121
    assert frames[0].shape == (240, 600, 3) and frames[0].dtype == np.uint8
    short = frames[:50]
    path = write_gif(tmp_path / "x.gif", frames, short, fps=20.0, every=2)
    with Image.open(path) as im:
        assert im.n_frames == 61 and im.size == (600, 480)
    text = page("FracVarOrderImpulse-v0", "passive", 0.0, rec, rec)
    assert "FracVarOrderImpulse-v0.gif" in text and "python -m training.gallery --env FracVarOrderImpulse-v0" in text
