"""Frames of the map, robot, lidar rays, goal and trail (PIL), and a pygame window for 'human'.

Without a display (no ``DISPLAY`` or ``WAYLAND_DISPLAY`` on Linux, no ``SDL_VIDEODRIVER``; or SDL
cannot open a window) 'human' warns once (:class:`NoDisplayWarning`) and shows nothing: the env
steps as it would with a window, so a headless machine can run a human-mode env (e.g. Gymnasium's
``check_env``). ``SDL_VIDEODRIVER=dummy`` opens an invisible window instead.
"""

from __future__ import annotations

import os
import sys
import warnings
from typing import Optional

import numpy as np
from PIL import Image, ImageDraw

from expertnav.core.constants import ROBOT_RADIUS
from expertnav.core.sim.lidar import BEAM_ANGLES
from expertnav.core.worlds import World


class NoDisplayWarning(UserWarning):
    """render_mode='human' without a display: nothing is shown."""


def display_available() -> bool:
    """Whether SDL may open a window: a video driver is named, or a display is set, or the platform
    draws without one (Windows, macOS)."""
    if sys.platform in ("win32", "darwin") or os.environ.get("SDL_VIDEODRIVER"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


class Renderer:
    """Draws env k of a BatchSim at ``px_per_m`` pixels per metre (y up): the world's bounds
    (``World.bounds``, whose lower-left corner, a map's origin, may be anywhere) fill the frame,
    with the env's occupancy grid (a map's blocked cells) under the obstacles."""

    def __init__(self, world: World, px_per_m: float = 40.0):
        self.world = world
        self.s = px_per_m
        self.x0, self.y0 = (float(v) for v in world.bounds[:2])
        self.w, self.h = int(world.size[0] * px_per_m), int(world.size[1] * px_per_m)
        self._window = None
        self._headless = False  #: 'human' without a display: warned once, shows nothing
        self._layers: dict = {}  #: grid -> its frame-sized image (grids compare by identity)

    def _p(self, x, y):
        return ((float(x) - self.x0) * self.s, self.h - (float(y) - self.y0) * self.s)

    def _grid_layer(self, grid) -> Image.Image:
        """The frame with ``grid``'s blocked cells dark, each pixel the cell under its centre
        (a turned map stays turned); cached per grid."""
        got = self._layers.get(grid)
        if got is None:
            xs = self.x0 + (np.arange(self.w) + 0.5) / self.s
            ys = self.y0 + (self.h - np.arange(self.h) - 0.5) / self.s
            xy = np.stack(np.meshgrid(xs, ys), axis=-1)
            blocked = grid.lookup(grid.blocked, xy, grid.outside_blocks)
            rgb = np.where(blocked[..., None], np.uint8(90), np.uint8(250)).repeat(3, axis=-1)
            got = Image.fromarray(np.ascontiguousarray(rgb.astype(np.uint8)))
            if len(self._layers) > 64:  # generated floors: a new grid every reset
                self._layers.clear()
            self._layers[grid] = got
        return got.copy()

    def draw(self, sim, k: int = 0, trail: Optional[np.ndarray] = None) -> np.ndarray:
        """An (H, W, 3) uint8 frame of env k."""
        slot = int(sim.grids.maps.env_grid[k])
        grid = sim.grids.grids[slot] if slot >= 0 else None
        img = Image.new("RGB", (self.w, self.h), (250, 250, 250)) if grid is None else self._grid_layer(grid)
        d = ImageDraw.Draw(img)
        prims = sim.primitives(k)
        x, y, yaw = sim.pose[k]
        ang = yaw + BEAM_ANGLES
        for r, a in zip(sim.scan[k][::2], ang[::2]):  # every other ray keeps the frame readable
            d.line([self._p(x, y), self._p(x + r * np.cos(a), y + r * np.sin(a))], fill=(255, 190, 190), width=1)
        for s, sid in zip(prims.segs, prims.shape):
            d.line([self._p(s[0], s[1]), self._p(s[2], s[3])], fill=(60, 60, 60), width=3)
        for cx, cy, rad in prims.circles:
            d.ellipse([self._p(cx - rad, cy + rad), self._p(cx + rad, cy - rad)], fill=(120, 120, 120))
        if trail is not None and len(trail) > 1:
            d.line([self._p(*p) for p in trail], fill=(40, 110, 220), width=2)
        gx, gy = sim.goal[k]
        g = 0.3
        d.ellipse([self._p(gx - g, gy + g), self._p(gx + g, gy - g)], outline=(20, 160, 60), width=3)
        r = ROBOT_RADIUS
        d.ellipse([self._p(x - r, y + r), self._p(x + r, y - r)], fill=(40, 110, 220))
        d.line([self._p(x, y), self._p(x + r * np.cos(yaw), y + r * np.sin(yaw))], fill=(255, 255, 255), width=3)
        return np.asarray(img)

    def show(self, frame: np.ndarray) -> None:
        """Show a frame in a pygame window; without a display, warn once and show nothing (see the
        module doc)."""
        if self._window is None and not self._open_window(frame.shape[1], frame.shape[0]):
            return
        import pygame

        surf = pygame.surfarray.make_surface(np.transpose(frame, (1, 0, 2)))
        self._window.blit(surf, (0, 0))
        pygame.event.pump()
        pygame.display.flip()

    def _open_window(self, width: int, height: int) -> bool:
        """Open the window; False (after one :class:`NoDisplayWarning`) where there is no display."""
        if self._headless:
            return False
        why = None if display_available() else "no DISPLAY, WAYLAND_DISPLAY or SDL_VIDEODRIVER is set"
        if why is None:
            try:
                import pygame
            except ImportError as e:
                raise ImportError(f"render_mode='human' draws with pygame ({e}): pip install "
                                  "'expertnav[teleop]', or use render_mode='rgb_array'") from None
            pygame.init()
            try:
                self._window = pygame.display.set_mode((width, height))
                pygame.display.set_caption(f"expertnav: {self.world.name}")
                return True
            except pygame.error as e:  # a display that SDL cannot open
                pygame.display.quit()
                why = f"SDL cannot open a window: {e}"
        self._headless = True
        warnings.warn(f"render_mode='human' has no display ({why}): nothing is shown; use render_mode='rgb_array' "
                      "for frames, or SDL_VIDEODRIVER=dummy", NoDisplayWarning, stacklevel=5)
        return False

    def close(self) -> None:
        if self._window is not None:
            import pygame

            pygame.display.quit()
            self._window = None
