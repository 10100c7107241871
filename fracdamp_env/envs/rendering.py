"""pygame drawing of the oscillator: guide, mass, spring, damper coloured by q, force arrow, text.

pygame is imported lazily (only when a frame is first drawn), so the environments work
without it; a missing pygame raises :class:`fracdamp_env.util.extras.MissingExtraError` (a Gymnasium
``DependencyNotInstalled``) naming the ``render`` extra.
"""

from __future__ import annotations

import math

import numpy as np

from ..util.extras import require_extra

SCREEN_WIDTH = 600
SCREEN_HEIGHT = 240


def _import_pygame():
    require_extra("render", "rendering the environment")
    import pygame

    return pygame


def order_colour(q: float) -> tuple[int, int, int]:
    """Damper colour: blue at q = 0 (elastic-like), through purple, to red at q = 1 (viscous)."""
    s = min(max(float(q), 0.0), 1.0) if math.isfinite(q) else 0.0
    return int(40 + 200 * s), 60, int(240 - 200 * s)


class OscillatorRenderer:
    """Draws frames of one oscillator; ``human`` mode also shows them in a window at ``fps``.

    Args:
        guide_length: guide half-length L (m), the drawn range of the mass is [-L, L].
        max_force: actuator force (N) at which the arrow has its full length.
        render_mode: ``"rgb_array"`` or ``"human"``.
        fps: frames per second of the human window.
    """

    def __init__(self, guide_length: float, max_force: float, render_mode: str, fps: int) -> None:
        self.guide_length = guide_length
        self.max_force = max_force
        self.render_mode = render_mode
        self.fps = fps
        self.pygame = _import_pygame()
        self.window = None
        self.clock = None
        self.font = None

    def _px(self, x: float) -> int:
        """Screen column of position x (m): [-1.6 L, 1.2 L] fills the width."""
        lo, hi = -1.6 * self.guide_length, 1.2 * self.guide_length
        return int(round((x - lo) / (hi - lo) * SCREEN_WIDTH))

    def frame(self, x: float, q: float, u: float, t: float) -> np.ndarray | None:
        """Draw the state (x in m, order q, control force u in N, time t in s)."""
        pg = self.pygame
        if self.font is None:
            pg.font.init()
            self.font = pg.font.Font(None, 20)
        surf = pg.Surface((SCREEN_WIDTH, SCREEN_HEIGHT))
        surf.fill((255, 255, 255))
        y_guide = 170
        x_clip = float(np.clip(x, -1.2 * self.guide_length, 1.2 * self.guide_length)) if math.isfinite(x) else 0.0
        # the guide |x| <= L and its end stops
        gl, gr = self._px(-self.guide_length), self._px(self.guide_length)
        pg.draw.line(surf, (120, 120, 120), (gl, y_guide), (gr, y_guide), 3)
        for g in (gl, gr):
            pg.draw.line(surf, (120, 120, 120), (g, y_guide - 12), (g, y_guide + 12), 3)
        pg.draw.line(surf, (200, 200, 200), (self._px(0.0), y_guide + 4), (self._px(0.0), y_guide + 16), 1)
        # the wall
        wall = self._px(-1.55 * self.guide_length)
        pg.draw.rect(surf, (90, 90, 90), (wall - 10, 60, 10, y_guide - 55))
        mass_w, mass_h = 50, 50
        mc = self._px(x_clip)
        m_left = mc - mass_w // 2
        # the spring (zig-zag) on top
        ys = 95
        n_zig = 12
        pts = [(wall, ys)]
        span = m_left - wall - 20
        for k in range(n_zig):
            pts.append((wall + 10 + int(span * (k + 0.5) / n_zig), ys + (8 if k % 2 == 0 else -8)))
        pts += [(m_left - 10, ys), (m_left, ys)]
        pg.draw.lines(surf, (30, 30, 30), False, pts, 2)
        # the damper (cylinder + piston) below, coloured by q
        yd = 140
        col = order_colour(q)
        cyl_l, cyl_r = wall + 15, wall + 15 + max(30, span // 2)
        pg.draw.line(surf, (30, 30, 30), (wall, yd), (cyl_l, yd), 2)
        pg.draw.rect(surf, col, (cyl_l, yd - 10, cyl_r - cyl_l, 20))
        piston = max(cyl_l + 5, min(cyl_r - 5, m_left - 20))
        pg.draw.line(surf, (30, 30, 30), (piston, yd - 8), (piston, yd + 8), 3)
        pg.draw.line(surf, (30, 30, 30), (piston, yd), (m_left, yd), 2)
        # the mass
        pg.draw.rect(surf, (60, 60, 60), (m_left, y_guide - mass_h - 2, mass_w, mass_h))
        # the control force arrow
        if math.isfinite(u) and u != 0.0:
            length = int(60 * max(-1.0, min(1.0, u / self.max_force)))
            ya = y_guide - mass_h // 2 - 2
            tip = mc + length
            pg.draw.line(surf, (220, 120, 0), (mc, ya), (tip, ya), 4)
            s = 1 if length > 0 else -1
            pg.draw.polygon(surf, (220, 120, 0), [(tip + 8 * s, ya), (tip, ya - 7), (tip, ya + 7)])
        text = self.font.render(f"t = {t:5.2f} s   q = {q:.3f}", True, (0, 0, 0))
        surf.blit(text, (10, 10))
        if self.render_mode == "human":
            if self.window is None:
                pg.display.init()
                self.window = pg.display.set_mode((SCREEN_WIDTH, SCREEN_HEIGHT))
                self.clock = pg.time.Clock()
            self.window.blit(surf, (0, 0))
            pg.event.pump()
            self.clock.tick(self.fps)
            pg.display.flip()
            return None
        return np.transpose(np.array(pg.surfarray.pixels3d(surf)), axes=(1, 0, 2)).copy()

    def close(self) -> None:
        """Close the human window, if any."""
        if self.window is not None:
            self.pygame.display.quit()
            self.window = None
