"""`expertnav bench sim`: env-steps per second of our single env, our batched env and IR-SIM.

All measured in one process on the same world:

- ``single``: ``gymnasium.make('expertnav/Nav-v0', world=...)`` stepped with uniform random
  actions in [-1, 1]^2, reset when an episode ends (goal, collision or truncation).
- ``batched_N``: ``gymnasium.make_vec('expertnav/Nav-v0', num_envs=N,
  vectorization_mode='vector_entry_point')`` (the native :class:`~expertnav.core.env.NavVectorEnv`
  over one ``BatchSim``, same-step autoreset of finished envs) stepped with uniform random
  actions; one batched step counts N env-steps.
- ``irsim``: IR-SIM on the same obstacles, robot and 180-beam lidar, stepped with a constant
  command (see :mod:`expertnav.bench.irsim_adapter`).

The world is a bundled world (or a world file), or :data:`BUILDING_MAP`: a building-sized
occupancy grid (:func:`building_map_world`, a 60 m x 40 m generated floor rasterized at 0.05 m,
1200 x 800 cells) with no drawn obstacles, which IR-SIM loads as its obstacle map (an image).

Random actions are drawn up front (a fixed block cycled through) so the generator's cost is not
timed. Every contender is built and warmed up first (the Numba kernel compiles on its first
call); then the contenders run in turn for ``rounds`` rounds of ``seconds / rounds`` each, so
each gets about ``seconds`` of wall time and a load that varies over the run (other processes on
a shared machine) weighs on all of them alike. Env resets inside the timed windows are counted
in the time. The rate of a contender is its steps over its timed seconds, all rounds together.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any, Optional, Sequence

import numpy as np

from expertnav.core.worlds import DEFAULT_RESOLUTION, World, generate_building, load_world, rasterize

BATCH_SIZES = (16, 64, 256)
BUILDING_MAP = "building_map"  #: the world name of :func:`building_map_world`
ENV_ID = "expertnav/Nav-v0"
_ACTION_BLOCK = 1024  # random actions drawn up front, cycled through


def building_map_world(seed: int = 0, size: tuple[float, float] = (60.0, 40.0),
                       resolution: float = DEFAULT_RESOLUTION) -> World:
    """A map world the size of a building: the floor :func:`generate_building` draws for ``seed``
    and ``size`` (m), rasterized at ``resolution`` m per cell, as the world's only obstacles (its
    grid), with the floor's spawn regions and plan."""
    floor = generate_building(seed, size=tuple(size))
    grid = rasterize(floor, resolution)
    return dataclasses.replace(floor, name=f"{BUILDING_MAP}_{size[0]:g}x{size[1]:g}", obstacles=(), grid=grid,
                               source=f"<{BUILDING_MAP} seed {seed}>")


def _world_arg(world: World | str) -> World:
    if isinstance(world, World):
        return world
    return building_map_world() if world == BUILDING_MAP else load_world(world)


class _Runner:
    """A contender: ``step()`` advances it; ``per_step`` env-steps per call."""

    per_step = 1

    def __init__(self):
        self.steps = 0
        self.seconds = 0.0

    def step(self) -> None:  # pragma: no cover - overridden
        raise NotImplementedError

    def warmup(self, seconds: float, min_steps: int) -> None:
        t0 = time.perf_counter()
        n = 0
        while n < min_steps or time.perf_counter() - t0 < seconds:
            self.step()
            n += 1

    def run(self, seconds: float) -> None:
        step = self.step
        n = 0
        t0 = time.perf_counter()
        while True:
            step()
            n += 1
            if time.perf_counter() - t0 >= seconds:
                break
        self.seconds += time.perf_counter() - t0
        self.steps += n * self.per_step

    def result(self) -> dict[str, Any]:
        return {"steps_per_s": self.steps / self.seconds, "steps": self.steps, "seconds": self.seconds}

    def close(self) -> None:
        pass


class _Single(_Runner):
    def __init__(self, world: World, seed: int):
        super().__init__()
        import gymnasium

        import expertnav  # noqa: F401  (registers expertnav/Nav-v0)

        self.env = gymnasium.make(ENV_ID, world=world)
        self.actions = np.random.default_rng(seed).uniform(-1.0, 1.0, (_ACTION_BLOCK, 2)).astype(np.float32)
        self.i = 0
        self.env.reset(seed=seed)

    def step(self) -> None:
        _, _, terminated, truncated, _ = self.env.step(self.actions[self.i % _ACTION_BLOCK])
        self.i += 1
        if terminated or truncated:
            self.env.reset()

    def close(self) -> None:
        self.env.close()


class _Batched(_Runner):
    def __init__(self, world: World, num_envs: int, seed: int):
        super().__init__()
        import gymnasium

        import expertnav  # noqa: F401  (registers expertnav/Nav-v0)

        self.per_step = int(num_envs)
        self.envs = gymnasium.make_vec(ENV_ID, num_envs=self.per_step, vectorization_mode="vector_entry_point",
                                       world=world)
        self.actions = np.random.default_rng(seed).uniform(-1.0, 1.0, (64, self.per_step, 2)).astype(np.float32)
        self.i = 0
        self.envs.reset(seed=seed)

    def step(self) -> None:
        self.envs.step(self.actions[self.i % len(self.actions)])  # finished envs autoreset in the step
        self.i += 1

    def close(self) -> None:
        self.envs.close()


class _Irsim(_Runner):
    def __init__(self, world: World, seed: int):
        super().__init__()
        from expertnav.bench.irsim_adapter import IrsimRunner, make_irsim_env

        self.scene = make_irsim_env(world, seed=seed)
        self.runner = IrsimRunner(self.scene, world)

    def warmup(self, seconds: float, min_steps: int) -> None:
        self.runner.warmup(min_steps)

    def run(self, seconds: float) -> None:
        self.runner.run(seconds=seconds)

    def result(self) -> dict[str, Any]:
        return self.runner.result()

    def close(self) -> None:
        self.scene.close()


def run_sim_bench(seconds: float = 3.0, include_irsim: bool = True, world: World | str = "training_arena",
                  batch_sizes: Sequence[int] = BATCH_SIZES, seed: int = 0, rounds: int = 3,
                  details: Optional[dict] = None) -> dict[str, dict[str, Optional[float]]]:
    """Measure env-steps/s side by side and return
    ``{"steps_per_s": {"irsim", "single", "batched_16", ...}, "ratio_to_irsim": {"single", ...}}``
    (rates rounded to 4 significant digits).

    ``irsim`` and every ratio are None when ``include_irsim`` is False. ``details``, when given a
    dict, is filled with each contender's raw counts (steps, seconds; for IR-SIM also resets and
    lidar checks).
    """
    if seconds <= 0:
        raise ValueError(f"seconds must be > 0, got {seconds}")
    rounds = max(1, int(rounds))
    w = _world_arg(world)
    ours = ["single"] + [f"batched_{int(n)}" for n in batch_sizes]
    runners: dict[str, _Runner] = {}
    try:
        if include_irsim:
            runners["irsim"] = _Irsim(w, seed)
        runners["single"] = _Single(w, seed)
        for n in batch_sizes:
            runners[f"batched_{int(n)}"] = _Batched(w, int(n), seed)
        for name, r in runners.items():
            r.warmup(seconds=min(0.5, seconds), min_steps=20)
        for _ in range(rounds):
            for r in runners.values():
                r.run(seconds / rounds)
        raw = {name: r.result() for name, r in runners.items()}
    finally:
        for r in runners.values():
            r.close()

    if include_irsim and (raw["irsim"]["beams"] != 180 or raw["irsim"]["scan_changes"] < raw["irsim"]["steps"] // 2):
        raise RuntimeError(f"IR-SIM's lidar did not update every step: {raw['irsim']}")
    irsim = raw["irsim"]["steps_per_s"] if include_irsim else None
    steps = {"irsim": irsim, **{k: raw[k]["steps_per_s"] for k in ours}}
    ratio = {k: (steps[k] / irsim if irsim else None) for k in ours}
    if details is not None:
        details.update(raw)
    return {"steps_per_s": {k: _round(v) for k, v in steps.items()},
            "ratio_to_irsim": {k: _round(v) for k, v in ratio.items()}}


def _round(x: Optional[float]) -> Optional[float]:
    return None if x is None else float(f"{x:.4g}")
