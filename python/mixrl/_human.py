"""``render_mode="human"``: the world's RGB frames shown in a pygame window.

pygame is an optional dependency (``pip install pygame``, or ``pip install
'mixrl[human]'``); ``render_mode="rgb_array"`` needs nothing beyond the package.
"""

from __future__ import annotations

import os
import sys

from ._mixrl import MixrlError


def display_problem():
    """Why no window can open here, or None. On Linux and the BSDs a window needs an X11
    or Wayland display (``DISPLAY``/``WAYLAND_DISPLAY``) or an SDL video driver that
    needs none (``SDL_VIDEODRIVER=dummy``/``offscreen``); macOS and Windows have one."""
    if sys.platform.startswith(("win", "darwin", "cygwin")):
        return None
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return None
    if os.environ.get("SDL_VIDEODRIVER") in ("dummy", "offscreen"):
        return None
    return (
        "render_mode='human': no display to open a window on (neither DISPLAY nor "
        "WAYLAND_DISPLAY is set); run under a desktop session or `xvfb-run`, or use "
        "render_mode='rgb_array' for the frames as arrays"
    )


class Window:
    """A pygame window that shows each frame it is given, at most ``fps`` a second.
    Construction checks that pygame imports and that a display exists (a clear
    MixrlError otherwise); the window itself opens at the first frame, at its size."""

    def __init__(self, title: str, fps: float):
        try:
            import pygame
        except ImportError:
            raise MixrlError(
                "render_mode='human' needs pygame, which is not installed: pip install "
                "pygame (or pip install 'mixrl[human]'); render_mode='rgb_array' needs nothing"
            ) from None
        problem = display_problem()
        if problem is not None:
            raise MixrlError(problem)
        self._pg = pygame
        self._title = title
        self._fps = fps
        self._screen = None
        self._clock = None

    def show(self, frame) -> None:
        """Draw ``frame`` (height x width x 3 uint8) and wait out the frame period."""
        pg = self._pg
        h, w = frame.shape[0], frame.shape[1]
        if self._screen is None or self._screen.get_size() != (w, h):
            pg.display.init()
            try:
                self._screen = pg.display.set_mode((w, h))
            except pg.error as e:
                raise MixrlError(f"render_mode='human': cannot open a window: {e}") from None
            pg.display.set_caption(self._title)
            self._clock = pg.time.Clock()
        pg.event.pump()
        surface = pg.surfarray.make_surface(frame.swapaxes(0, 1))
        self._screen.blit(surface, (0, 0))
        pg.display.flip()
        self._clock.tick(self._fps)

    def shown(self):
        """The window's pixels now (height x width x 3 uint8), or None before the first
        frame: what a person looking at it sees."""
        if self._screen is None:
            return None
        return self._pg.surfarray.array3d(self._screen).swapaxes(0, 1)

    def close(self) -> None:
        if self._screen is not None:
            self._pg.display.quit()
            self._screen = None
