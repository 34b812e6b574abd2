"""Window teleoperation (pygame): the map, robot, lidar and goal (``expertnav.core.env.render``), a
status bar, and keyboard or joystick input.

Keyboard: hold Up / W to drive forward, Left / A and Right / D to turn (both with Up for an
arc); Down / S or Space stops; q / z scale both speeds by +/- 10 %. The command follows the
keys through rate limits (``accel`` m/s^2, ``ang_accel`` rad/s^2), like a joystick, not a
switch. Joystick: the left stick's vertical axis (``axis_linear``, pushed forward) sets v in
[0, speed] (no reverse), its horizontal axis (``axis_angular``, left is +) sets w in
[-turn, turn]; nothing moves unless the dead-man button (``enable_button``, LB on an Xbox-style
pad) is held, and releasing it stops the robot at once. A trajectory the joystick moved is
recorded with source 'joystick', others with 'keyboard'. ESC or closing the window quits.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable, Optional

import numpy as np

from expertnav.core.constants import V_MAX, W_MAX
from expertnav.method.demos.teleop import TeleopSession, Ticker
from expertnav.core.env.render import Renderer

HUD_H = 64  # status bar height, px


@dataclasses.dataclass
class JoystickMap:
    """Joystick layout (pygame / SDL numbering)."""

    axis_linear: int = 1
    """Axis for v; pushing it forward (negative values) drives forward."""
    axis_angular: int = 0
    """Axis for w; pushing it left (negative values) turns left (w > 0)."""
    enable_button: int = 4
    """Dead-man button that must be held for any motion."""
    deadzone: float = 0.08
    """Axis values below this magnitude count as 0."""


class WindowDriver:
    """Turns held keys and joystick state into (v m/s, w rad/s)."""

    def __init__(self, speed: float = 0.8, turn: float = 1.0, accel: float = 1.0, ang_accel: float = 3.0,
                 joymap: Optional[JoystickMap] = None):
        self.speed, self.turn, self.accel, self.ang_accel = speed, turn, accel, ang_accel
        self.joymap = joymap or JoystickMap()
        self.held: set[int] = set()
        self.v = self.w = 0.0
        self.source = "keyboard"

    def _dead(self, x: float) -> float:
        dz = self.joymap.deadzone
        return 0.0 if abs(x) < dz else math.copysign((abs(x) - dz) / (1.0 - dz), x)

    def command(self, pg, joystick=None, dt: float = 0.1) -> tuple[float, float]:
        """The command for this tick; ``pg`` is the pygame module, ``joystick`` an open one."""
        jm = self.joymap
        if joystick is not None and joystick.get_numbuttons() > jm.enable_button and \
                joystick.get_button(jm.enable_button):
            lin = -self._dead(joystick.get_axis(jm.axis_linear)) if joystick.get_numaxes() > jm.axis_linear else 0.0
            ang = -self._dead(joystick.get_axis(jm.axis_angular)) if joystick.get_numaxes() > jm.axis_angular else 0.0
            self.v, self.w = max(lin, 0.0) * self.speed, ang * self.turn
            self.source = "joystick"
            return self.v, self.w
        if self.source == "joystick":  # dead-man released: stop at once
            self.v = self.w = 0.0
        k = self.held
        fwd = bool(k & {pg.K_UP, pg.K_w})
        stop = bool(k & {pg.K_DOWN, pg.K_s, pg.K_SPACE})
        left, right = bool(k & {pg.K_LEFT, pg.K_a}), bool(k & {pg.K_RIGHT, pg.K_d})
        vt = 0.0 if stop or not fwd else self.speed
        wt = 0.0 if stop else self.turn * (float(left) - float(right))
        if stop:
            self.v = self.w = 0.0
        dv, dw = self.accel * dt, self.ang_accel * dt
        self.v = float(np.clip(vt, self.v - dv, self.v + dv))
        self.w = float(np.clip(wt, self.w - dw, self.w + dw))
        self.source = "keyboard"
        return self.v, self.w

    def scale(self, f: float) -> None:
        self.speed = min(self.speed * f, V_MAX)
        self.turn = min(self.turn * f, W_MAX)

    def reset(self) -> None:
        self.v = self.w = 0.0
        self.held.clear()


def run_window(session: TeleopSession, speed: float = 0.8, turn: float = 1.0, px_per_m: Optional[float] = None,
               joymap: Optional[JoystickMap] = None, realtime: bool = True, max_ticks: int = 0,
               on_tick: Optional[Callable[[int], None]] = None) -> None:
    """The pygame front end: loops at 10 Hz until ESC / window close / ``session.finished``.

    ``on_tick(i)`` is called before the events of tick i are read (tests post events from it);
    ``realtime=False`` runs as fast as possible; ``max_ticks`` > 0 stops after that many ticks.
    """
    import pygame

    pygame.display.init()  # not pygame.init(): no audio needed (and no ALSA noise)
    pygame.font.init()
    try:
        w, h = session.world.size
        scale = px_per_m or max(20.0, min(60.0, 1000.0 / max(w, h)))
        renderer = Renderer(session.world, px_per_m=scale)
        screen = pygame.display.set_mode((renderer.w, renderer.h + HUD_H))
        pygame.display.set_caption(f"expertnav teleop: {session.world.name}")
        font = pygame.font.Font(None, 20)
        pygame.joystick.init()
        joystick = pygame.joystick.Joystick(0) if pygame.joystick.get_count() else None
        drv = WindowDriver(speed=speed, turn=turn, joymap=joymap)
        ticker = Ticker(realtime=realtime)
        i = 0
        quit_ = False
        while not quit_ and not session.finished and (max_ticks <= 0 or i < max_ticks):
            if on_tick is not None:
                on_tick(i)
            for ev in pygame.event.get():
                if ev.type == pygame.QUIT:
                    quit_ = True
                elif ev.type == pygame.KEYDOWN:
                    if ev.key == pygame.K_ESCAPE:
                        quit_ = True
                    elif ev.key == pygame.K_q:
                        drv.scale(1.1)
                    elif ev.key == pygame.K_z:
                        drv.scale(0.9)
                    drv.held.add(ev.key)
                elif ev.type == pygame.KEYUP:
                    drv.held.discard(ev.key)
                elif ev.type == getattr(pygame, "JOYDEVICEADDED", -1) and joystick is None:
                    joystick = pygame.joystick.Joystick(ev.device_index)
                elif ev.type == getattr(pygame, "JOYDEVICEREMOVED", -1):
                    joystick = None
                    drv.reset()
            if quit_:
                break
            vw = drv.command(pygame, joystick)
            if session.tick(vw, source=drv.source) is not None:
                drv.reset()
            _draw(screen, font, renderer, session, drv, joystick)
            i += 1
            wait = ticker.wait_time()
            if wait > 0:
                pygame.time.wait(int(wait * 1000))
            ticker.advance()
    finally:
        pygame.display.quit()
        pygame.quit()


def _draw(screen, font, renderer: Renderer, session: TeleopSession, drv: WindowDriver, joystick) -> None:
    import pygame

    frame = renderer.draw(session.sim, 0, trail=session.trail())
    screen.fill((235, 235, 235))
    screen.blit(pygame.surfarray.make_surface(np.transpose(frame, (1, 0, 2))), (0, 0))
    s = session.status()
    total = f"{s['goals']}/{s['episodes']}" if s["episodes"] else f"{s['goals']}"
    pad = f"joystick: hold button {drv.joymap.enable_button}" if joystick is not None else "no joystick"
    lines = [
        f"v {s['v']:.2f} m/s  w {s['w']:+.2f} rad/s  delta {s['delta']:.2f} m  theta "
        f"{math.degrees(s['theta']):+.0f} deg  l_min {s['l_min']:.2f} m  goals {total}  discarded {s['dropped']}",
        f"arrows/WASD drive, Down/S/Space stop, q/z speed {drv.speed:.2f} m/s turn {drv.turn:.2f} rad/s, "
        f"ESC quit; {pad}",
        s["message"],
    ]
    for j, ln in enumerate(lines):
        screen.blit(font.render(ln, True, (20, 20, 20)), (6, renderer.h + 4 + 19 * j))
    pygame.display.flip()
