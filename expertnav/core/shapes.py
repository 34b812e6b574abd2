"""The obstacle shapes a world is made of: plain frozen dataclasses, below both the world loader
(:mod:`expertnav.core.worlds`) and the geometry that turns them into primitives (:mod:`expertnav.core.geometry`)."""

from __future__ import annotations

import dataclasses
import math
from typing import Optional

DEFAULT_HEIGHT = 2.0  #: obstacle height when a world file gives none, m


@dataclasses.dataclass(frozen=True)
class Obstacle:
    """One static obstacle. Only the fields of its ``type`` are used.

    type: 'wall' | 'segment' | 'box' | 'circle' | 'polygon'
    start, end: wall/segment end points, m. thickness: wall thickness, m (0 = segment).
    center, size, yaw: box centre (m), [width, height] (m) and rotation (rad).
    radius: circle radius, m. points: polygon vertices, m. height: obstacle height, m.
    """

    type: str
    height: float = DEFAULT_HEIGHT
    start: Optional[tuple[float, float]] = None
    end: Optional[tuple[float, float]] = None
    thickness: float = 0.0
    center: Optional[tuple[float, float]] = None
    size: Optional[tuple[float, float]] = None
    yaw: float = 0.0
    radius: float = 0.0
    points: Optional[tuple[tuple[float, float], ...]] = None

    def polygon(self) -> Optional[list[tuple[float, float]]]:
        """Closed outline as a vertex list (box, thick wall, polygon); None for others."""
        if self.type == "polygon":
            return [tuple(p) for p in self.points]
        if self.type == "box":
            cx, cy = self.center
            hw, hh = self.size[0] / 2, self.size[1] / 2
            c, s = math.cos(self.yaw), math.sin(self.yaw)
            return [(cx + c * x - s * y, cy + s * x + c * y) for x, y in ((-hw, -hh), (hw, -hh), (hw, hh), (-hw, hh))]
        if self.type == "wall" and self.thickness > 0:
            (x0, y0), (x1, y1) = self.start, self.end
            length = math.hypot(x1 - x0, y1 - y0)
            nx, ny = -(y1 - y0) / length * self.thickness / 2, (x1 - x0) / length * self.thickness / 2
            return [(x0 + nx, y0 + ny), (x1 + nx, y1 + ny), (x1 - nx, y1 - ny), (x0 - nx, y0 - ny)]
        return None


@dataclasses.dataclass(frozen=True)
class Mover:
    """Objects (cubes) relocated to random free places at every reset (paper section 5.3)."""

    type: str  # 'box' or 'circle'
    size: tuple[float, float] = (0.5, 0.5)
    radius: float = 0.25
    height: float = 0.5
    count: int = 1
