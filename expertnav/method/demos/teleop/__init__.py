"""Human teleoperation: a person drives the simulated robot to random goals and it is recorded.

``run_teleop(world, out, backend)`` steps the simulator at 10 Hz in real time. Two front ends:

- ``terminal`` (:mod:`.terminal`): works over SSH; teleop_twist_keyboard keys. Source 'keyboard'.
- ``window`` (:mod:`.window`): a pygame window with the map, robot, lidar and goal; keyboard
  (arrows / WASD) or a joystick with a dead-man button. Source 'keyboard' or 'joystick'.

``backend='auto'`` picks the window when a display exists (``DISPLAY`` / ``WAYLAND_DISPLAY``
set, or macOS / Windows) and pygame imports, else the terminal. ``backend='window'`` without a
display is refused unless ``SDL_VIDEODRIVER`` is set (e.g. ``dummy``: headless on purpose).

Recording is exactly :class:`expertnav.method.demos.record.Recorder`'s: each sample is the state the
driver saw and the command executed from it; the last sample's command reached the goal. Each
reached goal writes ``OUT/demo_NNNN.json`` (numbering continues after the files already there)
and spawns a new episode. A trajectory starts with the driver's first non-zero command
(the simulator waits, unrecorded, until then); after that every tick is a sample, stops
included. A collision or a timeout (500 steps) discards the trajectory and
respawns. Episode k of a session resets the simulator with ``world_seed = seed * 100000 + k``
(recorded in the header), so a world with a fixed ``start``/``goal`` (a world file given by path)
gives the same episode every time.
"""

from __future__ import annotations

import os
import re
import sys
import time
from pathlib import Path
from typing import Optional

import numpy as np

from expertnav.core.constants import DT
from expertnav.method.demos.io import write_demo
from expertnav.method.demos.record import Recorder
from expertnav.core.sim import BatchSim
from expertnav.core.worlds import load_world

SEED_STRIDE = 100_000
_DEMO_RE = re.compile(r"^demo_(\d+)\.json$")


def has_display() -> bool:
    """True where a window can be opened (X11 / Wayland display set, or macOS / Windows)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")) or sys.platform in ("darwin", "win32")


def pick_backend(backend: str = "auto") -> str:
    """'window' or 'terminal' for ``backend`` ('auto' | 'window' | 'terminal').

    'window' named without a display is refused (RuntimeError), as 'terminal' is without a TTY:
    SDL would run an invisible window until killed. A set ``SDL_VIDEODRIVER`` (``dummy`` or
    ``offscreen`` for a headless run on purpose, as the tests do; ``kmsdrm`` on a console) is the
    user's choice and is trusted, as in :meth:`expertnav.core.env.render.Renderer.show`.
    """
    if backend not in ("auto", "window", "terminal"):
        raise ValueError(f"backend must be 'auto', 'window' or 'terminal', got {backend!r}")
    if backend == "window" and not has_display() and not os.environ.get("SDL_VIDEODRIVER"):
        raise RuntimeError("the window backend needs a display (DISPLAY and WAYLAND_DISPLAY are not set); "
                           "use --backend terminal, or set SDL_VIDEODRIVER=dummy for a headless run")
    if backend != "auto":
        return backend
    if has_display():
        try:
            import pygame  # noqa: F401
        except ImportError:
            return "terminal"
        return "window"
    return "terminal"


def next_index(out: Path) -> int:
    """1 + the largest N of the ``demo_NNNN.json`` files in ``out`` (0 for none)."""
    idx = [int(m.group(1)) for p in out.glob("demo_*.json") if (m := _DEMO_RE.match(p.name))]
    return max(idx) + 1 if idx else 0


class Ticker:
    """Real-time pacing at ``dt`` s: ``wait_time()`` is the time left to the next tick (s);
    ``advance()`` schedules the next one (resyncing when more than a tick late)."""

    def __init__(self, dt: float = DT, realtime: bool = True):
        self.dt, self.realtime = dt, realtime
        self.next = time.monotonic() + dt

    def wait_time(self) -> float:
        return max(0.0, self.next - time.monotonic()) if self.realtime else 0.0

    def advance(self) -> None:
        self.next += self.dt
        now = time.monotonic()
        if self.next < now - self.dt:
            self.next = now + self.dt


class TeleopSession:
    """The simulator, the recorder, episode seeds and the files of a teleoperation session.

    ``tick((v, w), source)`` executes one 0.1 s step with the driver's command (m/s, rad/s) and
    returns None or the event that ended the trajectory: {'outcome': 'goal' | 'collision' |
    'timeout', 'path': written file or None, 'steps': int}. After an event the next episode has
    already been spawned.
    """

    def __init__(self, world: str = "expert_hall", out: str | Path = "demos", seed: int = 0, episodes: int = 0):
        self.world_arg = str(world)
        self.world = load_world(world)
        self.out = Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        self.seed, self.episodes = int(seed), int(episodes)
        self.sim = BatchSim(self.world, num_envs=1)
        self.goals = self.dropped = self.attempt = 0
        self.paths: list[Path] = []
        self.message = "drive to the goal"
        self.rec: Optional[Recorder] = None
        self.sources: set[str] = set()
        self.new_episode()

    @property
    def finished(self) -> bool:
        """True once ``episodes`` goals are reached (never for episodes = 0)."""
        return self.episodes > 0 and self.goals >= self.episodes

    def new_episode(self) -> None:
        ws = self.seed * SEED_STRIDE + self.attempt
        self.attempt += 1
        self.sim.reset(seeds=[ws])
        if self.rec is None:
            self.rec = Recorder(self.sim, source="keyboard", world=self.world_arg, world_seed=ws)
        else:
            self.rec.begin(ws)
        self.sources = set()

    def tick(self, vw: tuple[float, float], source: str = "keyboard") -> Optional[dict]:
        v, w = float(vw[0]), float(vw[1])
        moving = v > 0 or w != 0
        if moving:
            self.sources.add(source)
        if not moving and len(self.rec) == 0:
            return None  # the trajectory starts with the driver's first command: no idle samples
        self.rec.step((v, w))
        outcome = self.rec.outcome
        if outcome is None:
            return None
        steps = len(self.rec)
        path = None
        if outcome == "goal":
            src = "joystick" if "joystick" in self.sources else "keyboard"
            demo = self.rec.demo(source=src, meta={"teleop": True})
            path = write_demo(demo, self.out / f"demo_{next_index(self.out):04d}.json")
            self.paths.append(path)
            self.goals += 1
            self.message = f"goal reached in {steps} steps: saved {path.name}; new goal"
        else:
            self.dropped += 1
            self.message = f"{outcome} after {steps} steps: trajectory discarded; respawned"
        self.new_episode()
        return {"outcome": outcome, "path": path, "steps": steps}

    def status(self) -> dict:
        """What the front ends show: v, w (last command, m/s, rad/s), delta (m), theta (rad),
        l_min (m), goals, dropped, steps, episodes, message."""
        s = self.rec.state()
        last = self.sim.last_cmd[0]
        return {"v": float(last[0]), "w": float(last[1]), "delta": s["delta"], "theta": s["theta"],
                "l_min": s["l_min"], "goals": self.goals, "dropped": self.dropped, "steps": len(self.rec),
                "episodes": self.episodes, "message": self.message}

    def trail(self) -> np.ndarray:
        """(T, 2) positions of the current trajectory, m."""
        return np.vstack([self.rec.arrays()["pose"][:, :2], self.sim.pose[:1, :2]])


def run_teleop(world: str = "expert_hall", out: str | Path = "demos", backend: str = "auto", seed: int = 0,
               episodes: int = 0, **options) -> list[Path]:
    """Drive and record until quit (ESC / Ctrl-C / window close) or ``episodes`` goals (0: no
    limit). ``world`` is a bundled name or a world-file path (its ``start`` / ``goal`` are used
    when given). ``options`` go to the backend (see :func:`.terminal.run_terminal`,
    :func:`.window.run_window`). Returns the written files."""
    which = pick_backend(backend)
    session = TeleopSession(world=world, out=out, seed=seed, episodes=episodes)
    if which == "window":
        from expertnav.method.demos.teleop.window import run_window

        run_window(session, **options)
    else:
        from expertnav.method.demos.teleop.terminal import run_terminal

        run_terminal(session, **options)
    print(f"teleop: {session.goals} goal(s) saved to {session.out}, {session.dropped} trajectory(ies) discarded")
    return session.paths


__all__ = ["TeleopSession", "Ticker", "has_display", "next_index", "pick_backend", "run_teleop"]
