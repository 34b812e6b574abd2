"""Record one expert trajectory from a one-env :class:`~expertnav.core.sim.BatchSim` as a :class:`Demo`.

What a sample is (schema version 1, ``expertnav.method.demos.schema``): sample i is the state s_i the
expert saw (t, pose, the 180 noisy ranges of ``sim.scan``, their 20 bags, l_min, delta, theta)
and the command (v_i, w_i) executed from it, clipped exactly as ``BatchSim.step`` clips it
(v in [0, 1] m/s, w in [-1, 1] rad/s). So ``pose_{i+1} = unicycle(pose_i, v_i, w_i)`` holds
exactly (bit for bit) and sample i+1 is the state the command of sample i led to.

**The final sample.** A kept trajectory ends with the sample whose command led *into* the goal:
executing (v_{T-1}, w_{T-1}) from sample T-1 gave delta < eta_delta (0.3 m). No artificial
"arrived" sample with v = w = 0 is appended, so every stored (v, w) is a command the expert
really gave (the feature fits and Table 4 see no fake stops), and every delta in the file is
>= 0.3 m. An expert-buffer builder takes the pairs (h_i, h_{i+1}) for i < T-1 as ordinary
transitions and the last sample as the terminal transition (reward r_g, done); the state that
terminal command reached is stored in ``meta["final"]`` (pose, scan, lidar, l_min, delta,
theta, same units) for a builder that wants the exact next observation. This is the convention
of the ROS bag importer too.

A trajectory that ends in a collision or a timeout (``sim.cfg.max_steps``) is not kept:
:meth:`Recorder.demo` raises for it.
"""

from __future__ import annotations

import math
from typing import Any, Optional, Sequence

import numpy as np

from expertnav.core.constants import DT, V_MAX, V_MIN, W_MAX, W_MIN
from expertnav.method.demos.schema import Demo, obstacle_to_mapping, wrap_angle
from expertnav.core.sim.core import BatchSim, StepResult
from expertnav.core.sim.lidar import bag_scan


class Recorder:
    """Records env ``k`` (default 0) of ``sim`` step by step.

    Usage::

        sim.reset(seeds=[s]); rec = Recorder(sim, source="scripted", world="expert_hall", world_seed=s)
        while rec.outcome is None:
            rec.step(expert.act(rec.state()))
        if rec.outcome == "goal": write_demo(rec.demo(), path)

    Call :meth:`begin` after every ``sim.reset`` (the constructor calls it once).
    """

    def __init__(self, sim: BatchSim, source: str, world: Optional[str] = None, world_seed: Optional[int] = None,
                 k: int = 0):
        self.sim, self.source, self.k = sim, source, int(k)
        self.world = world if world is not None else sim.world.name
        self.begin(world_seed)

    # ------------------------------------------------------------------ episode
    def begin(self, world_seed: Optional[int] = None) -> None:
        """Start a new trajectory from the sim's current (just reset) state of env k."""
        k = self.k
        self.world_seed = None if world_seed is None else int(world_seed)
        self.start = self.sim.pose[k].copy()
        self.goal = self.sim.goal[k].copy()
        self.layout = [obstacle_to_mapping(o) for o in self.sim.layout(k)]
        self._pose: list[np.ndarray] = []
        self._scan: list[np.ndarray] = []
        self._vw: list[tuple[float, float]] = []
        self.outcome: Optional[str] = None  # None while running, then 'goal' | 'collision' | 'timeout'
        self.final: Optional[dict] = None

    def state(self) -> dict[str, Any]:
        """The current state of env k as a sample would record it (no command): t (s), pose
        (3,), scan (180,), lidar (20,), l_min, delta (m), theta (rad), goal (2,). float64."""
        k = self.k
        pose = self.sim.pose[k].astype(np.float64).copy()
        scan = self.sim.scan[k].astype(np.float64).copy()
        lidar = bag_scan(scan)
        d = self.goal - pose[:2]
        return {"t": len(self._vw) * DT, "pose": pose, "scan": scan, "lidar": lidar, "l_min": float(lidar.min()),
                "delta": float(np.hypot(d[0], d[1])),
                "theta": float(wrap_angle(np.arctan2(d[1], d[0]) - pose[2])), "goal": self.goal.copy()}

    def __len__(self) -> int:
        return len(self._vw)

    def step(self, vw: Sequence[float]) -> StepResult:
        """Record the current state with command ``vw`` = (v m/s, w rad/s), clipped as the sim
        clips it, then step the sim (all its envs: only env k gets ``vw``, others get 0)."""
        if self.outcome is not None:
            raise RuntimeError(f"the trajectory already ended ({self.outcome}); call begin() after a reset")
        k = self.k
        if not (math.isfinite(float(vw[0])) and math.isfinite(float(vw[1]))):
            raise ValueError(f"non-finite command {tuple(vw)!r}")
        v = min(max(float(vw[0]), V_MIN), V_MAX)  # the same clip as BatchSim.step
        w = min(max(float(vw[1]), W_MIN), W_MAX)
        self._pose.append(self.sim.pose[k].astype(np.float64).copy())
        self._scan.append(self.sim.scan[k].astype(np.float64).copy())
        self._vw.append((v, w))
        cmd = np.zeros((self.sim.num_envs, 2))
        cmd[k] = (v, w)
        res = self.sim.step(cmd)
        if res.goal[k]:
            self.outcome = "goal"
            s = self.state()
            self.final = {key: s[key] for key in ("pose", "scan", "lidar", "l_min", "delta", "theta")}
        elif res.collision[k]:
            self.outcome = "collision"
        elif res.truncated[k]:
            self.outcome = "timeout"
        return res

    # ------------------------------------------------------------------ output
    def arrays(self) -> dict[str, np.ndarray]:
        """Recorded pose (T, 3), scan (T, 180), v (T,), w (T,) so far."""
        vw = np.asarray(self._vw, dtype=np.float64).reshape(-1, 2)
        return {"pose": np.asarray(self._pose, dtype=np.float64).reshape(-1, 3),
                "scan": np.asarray(self._scan, dtype=np.float64).reshape(-1, self.sim.scan.shape[1]),
                "v": vw[:, 0], "w": vw[:, 1]}

    def demo(self, meta: Optional[dict] = None, source: Optional[str] = None) -> Demo:
        """The recorded trajectory as a :class:`Demo`; only for one that reached the goal.
        ``meta`` is merged into the file's meta (which holds ``final``, ``outcome``)."""
        if self.outcome != "goal":
            raise RuntimeError(f"only a trajectory that reached the goal is kept (outcome: {self.outcome})")
        a = self.arrays()
        fin = {key: (val.tolist() if isinstance(val, np.ndarray) else float(val)) for key, val in self.final.items()}
        m = {"final": fin, "steps": len(self)}
        m.update(meta or {})
        return Demo.from_arrays(world=self.world, source=source or self.source, goal=self.goal, pose=a["pose"],
                                scan=a["scan"], v=a["v"], w=a["w"], world_seed=self.world_seed,
                                start=self.start, layout=self.layout, dt=DT, meta=m)
