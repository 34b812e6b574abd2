"""Counter-based Gaussian noise: each environment has its own stream, drawn without a loop.

A sample is a pure function of (the environment's key, its scan counter, the beam index), built
from the splitmix64 hash and the Box-Muller transform, so env k of a batch draws exactly the
numbers a single env with the same seed draws, and a batch step needs no per-env RNG call.
"""

from __future__ import annotations

import numpy as np

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


def splitmix64(x: np.ndarray) -> np.ndarray:
    """The splitmix64 finalizer, elementwise on a uint64 array (wrapping arithmetic)."""
    z = np.asarray(x, dtype=np.uint64) + _GOLDEN
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


def seed_key(seed: int) -> np.uint64:
    """A 64-bit stream key from an integer seed."""
    return np.random.SeedSequence(int(seed)).generate_state(1, dtype=np.uint64)[0]


def gaussian(keys: np.ndarray, counters: np.ndarray, n: int) -> np.ndarray:
    """Standard normals (N, n) for envs with ``keys`` (N,) uint64 at ``counters`` (N,) int."""
    idx = counters.astype(np.uint64)[:, None] * np.uint64(2 * n) + np.arange(2 * n, dtype=np.uint64)[None, :]
    h = splitmix64(keys.astype(np.uint64)[:, None] ^ splitmix64(idx))
    u = ((h >> np.uint64(11)).astype(np.float64) + 0.5) * (1.0 / 9007199254740992.0)  # (0, 1)
    u1, u2 = u[:, :n], u[:, n:]
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)
